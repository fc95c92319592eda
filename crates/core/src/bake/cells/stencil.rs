//! How a texel reads the cells (`Stencil`), and the stencils of an atlas: bilinear weights
//! over the centres of the four squares of the texel's own leaf side around it, each taken
//! from the cell with texels in that square that continues the texel's surface (same mesh,
//! same facing, within reach, in sight), renormalised over the corners that have one and
//! stored as fixed point summing to one exactly.

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::grouping::Grouping;
use super::texel_surface::TexelPoints;
use super::{NO_CELL, SAME_FACING};
use crate::bake::cell_split::Leaf;
use crate::bake::raster::{TexelMap, NO_TEXEL};
use crate::bake::ray_tracer::Tracer;
use crate::scene::AtlasSpec;

/// How a texel reads a cell field: up to four cells and their weights (fixed point, summing
/// to `STENCIL_ONE`; unused corners have weight 0 and cell `NO_CELL`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Stencil {
    /// The cells read, indices into the field's cells (`NO_CELL` at an unused corner).
    pub cells: [u32; 4],
    /// Each cell's weight in fixed point, `u16::MAX` being 1: the four sum to exactly
    /// `u16::MAX`, or to 0 for a texel that reads no cell.
    pub weights: [u16; 4],
}

pub(crate) const STENCIL_ONE: u16 = u16::MAX;

impl Stencil {
    pub(crate) const EMPTY: Stencil = Stencil {
        cells: [NO_CELL; 4],
        weights: [0; 4],
    };

    /// Σ_i w_i · field[cell_i]: the texel's value of a per-cell RGB field.
    #[inline]
    pub fn read(&self, field: &[[f32; 3]]) -> [f32; 3] {
        weighted_sum(&self.weights, |slot| field[self.cells[slot] as usize])
    }
}

/// Σ_i w_i · value(i) over the slots i with a weight, in slot order, from +0: the sum every
/// stencil read makes (`Stencil::read`, and the live session's per-tile copy of the reads),
/// so that all of them give the same bits.
#[inline(always)]
pub fn weighted_sum(weights: &[u16; 4], mut value: impl FnMut(usize) -> [f32; 3]) -> [f32; 3] {
    let mut sum = [0.0f32; 3];
    for (slot, &weight) in weights.iter().enumerate() {
        if weight == 0 {
            continue;
        }
        let w = weight as f32 * (1.0 / STENCIL_ONE as f32);
        let value = value(slot);
        sum[0] += w * value[0];
        sum[1] += w * value[1];
        sum[2] += w * value[2];
    }
    sum
}

/// The cells with a texel in each square of one side, as one list per square in square
/// order (row-major), each in the order of its texels: square i's are
/// `cells[start[i]..start[i + 1]]`. One offset per square, not one `Vec` (an atlas of
/// 16 M texels has 16 M squares of side 1).
struct SquareLists {
    start: Vec<u32>,
    cells: Vec<u32>,
}

impl SquareLists {
    fn square(&self, square: usize) -> &[u32] {
        &self.cells[self.start[square] as usize..self.start[square + 1] as usize]
    }
}

/// Per leaf side met, its squares' cells.
type SquareCells = Vec<(u32, SquareLists)>;

/// The cells of `grouping` found in each square of every leaf side of `leaves`, one row of
/// squares at a time.
fn square_cells(atlas: AtlasSpec, leaves: &[Leaf], texel_cell: &[u32]) -> SquareCells {
    let width = atlas.width as usize;
    let mut square_cells: SquareCells = Vec::new();
    let mut sides: Vec<u32> = leaves.iter().map(|l| l.size).collect();
    sides.sort_unstable();
    sides.dedup();
    for &side in &sides {
        let side_texels = side as usize;
        let squares_x = atlas.width.div_ceil(side) as usize;
        let squares_y = atlas.height.div_ceil(side) as usize;
        let mut lists = SquareLists {
            start: Vec::with_capacity(squares_x * squares_y + 1),
            cells: Vec::new(),
        };
        lists.start.push(0);
        let mut row: Vec<Vec<u32>> = vec![Vec::new(); squares_x];
        for square_y in 0..squares_y {
            let rows =
                square_y * side_texels..((square_y + 1) * side_texels).min(atlas.height as usize);
            for texel in rows.start * width..rows.end * width {
                let cell = texel_cell[texel];
                if cell != NO_CELL {
                    let list = &mut row[(texel % width) / side_texels];
                    if !list.contains(&cell) {
                        list.push(cell);
                    }
                }
            }
            for list in &mut row {
                lists.cells.extend_from_slice(list);
                lists.start.push(lists.cells.len() as u32);
                list.clear();
            }
        }
        square_cells.push((side, lists));
    }
    square_cells
}

/// What every texel's stencil is made from.
pub(super) struct StencilInputs<'a> {
    pub texels: &'a TexelMap,
    pub points: &'a [Option<TexelPoints>],
    pub cells: &'a Grouping,
    pub leaves: &'a [Leaf],
    /// Per mesh, how far (world length) a cell's texels may lie from a texel reading it.
    pub mesh_reach: &'a [f32],
    pub tracer: &'a dyn Tracer,
    pub ray_offset: f32,
}

/// Every texel's stencil (`Stencil::EMPTY` where it reads none). Each depends on nothing but
/// the cells: rows in parallel. A dilated texel reads as its source texel reads.
pub(super) fn stencils(inputs: &StencilInputs) -> Vec<Stencil> {
    let atlas = inputs.texels.atlas;
    let (width, height) = (atlas.width as usize, atlas.height as usize);
    // The side of the leaf each texel lies in.
    let mut leaf_size = vec![inputs.cells.cell_size; width * height];
    for leaf in inputs.leaves {
        for y in leaf.y..(leaf.y + leaf.size).min(atlas.height) {
            for x in leaf.x..(leaf.x + leaf.size).min(atlas.width) {
                leaf_size[y as usize * width + x as usize] = leaf.size;
            }
        }
    }
    let squares = square_cells(atlas, inputs.leaves, &inputs.cells.texel_cell);
    let mut stencils = vec![Stencil::EMPTY; width * height];
    stencils
        .par_chunks_mut(width)
        .enumerate()
        .for_each(|(y, row)| {
            for (x, stencil) in row.iter_mut().enumerate() {
                let side = leaf_size[y * width + x];
                if let Some((_, squares)) = squares.iter().find(|(s, _)| *s == side) {
                    *stencil = texel_stencil(inputs, squares, side, x, y);
                }
            }
        });
    let texels = inputs.texels;
    for texel in 0..width * height {
        let source = texels.source[texel];
        if source != NO_TEXEL && source as usize != texel && inputs.points[texel].is_none() {
            stencils[texel] = stencils[source as usize];
        }
    }
    stencils
}

/// Texel (x, y)'s stencil, in a leaf of side `side` whose squares hold the cells `squares`:
/// bilinear over the centres of the four squares around it (for an uncut atlas, the block
/// centres).
fn texel_stencil(
    inputs: &StencilInputs,
    squares: &SquareLists,
    side: u32,
    x: usize,
    y: usize,
) -> Stencil {
    let atlas = inputs.texels.atlas;
    let texel = y * atlas.width as usize + x;
    let Some(texel_points) = inputs.points[texel] else {
        return Stencil::EMPTY;
    };
    let cells = inputs.cells;
    let (surface, cell) = (texel_points.surface(), cells.texel_cell[texel]);
    let mesh = inputs.texels.owner_mesh[texel];
    let reach = inputs.mesh_reach[mesh as usize];
    let squares_x = atlas.width.div_ceil(side) as f32;
    let squares_y = atlas.height.div_ceil(side) as f32;
    // Square coordinates of the texel centre, relative to square centres.
    let u = (x as f32 + 0.5) / side as f32 - 0.5;
    let v = (y as f32 + 0.5) / side as f32 - 0.5;
    let (bx0, by0) = (u.floor(), v.floor());
    let (fx, fy) = (u - bx0, v - by0);
    let own = (x / side as usize, y / side as usize);
    let mut corners = [(NO_CELL, 0.0f32); 4];
    for (i, corner) in corners.iter_mut().enumerate() {
        let (dx, dy) = ((i % 2) as f32, (i / 2) as f32);
        let (cbx, cby) = (bx0 + dx, by0 + dy);
        if cbx < 0.0 || cby < 0.0 || cbx >= squares_x || cby >= squares_y {
            continue;
        }
        let (cbx, cby) = (cbx as usize, cby as usize);
        let weight =
            (if dx == 0.0 { 1.0 - fx } else { fx }) * (if dy == 0.0 { 1.0 - fy } else { fy });
        let chosen = if (cbx, cby) == own && cell != NO_CELL {
            Some(cell)
        } else {
            squares
                .square(cby * squares_x as usize + cbx)
                .iter()
                .copied()
                .filter(|&c| {
                    let centre = cells.centroids[c as usize];
                    cells.cell_mesh[c as usize] == mesh
                        && centre.normal.dot(surface.normal) > SAME_FACING
                        && centre.position.distance(surface.position) <= reach
                })
                .min_by(|&a, &b| {
                    let da = cells.centroids[a as usize]
                        .position
                        .distance(surface.position);
                    let db = cells.centroids[b as usize]
                        .position
                        .distance(surface.position);
                    da.total_cmp(&db).then(a.cmp(&b))
                })
                .filter(|&c| {
                    cells.cell_first[c as usize].sees(&surface, inputs.tracer, inputs.ray_offset)
                })
        };
        if let Some(c) = chosen {
            *corner = (c, weight);
        }
    }
    fixed_point_stencil(corners, cell)
}

/// Bilinear corner weights as fixed point summing to exactly `STENCIL_ONE`; with no corner,
/// the texel's own cell alone.
fn fixed_point_stencil(corners: [(u32, f32); 4], own: u32) -> Stencil {
    let total: f32 = corners.iter().map(|c| c.1).sum();
    if total <= 0.0 && own == NO_CELL {
        return Stencil::EMPTY;
    }
    if total <= 0.0 {
        return Stencil {
            cells: [own, NO_CELL, NO_CELL, NO_CELL],
            weights: [STENCIL_ONE, 0, 0, 0],
        };
    }
    let mut stencil = Stencil::EMPTY;
    let mut given = 0u32;
    let mut largest = 0;
    for (i, &(cell, weight)) in corners.iter().enumerate() {
        if cell == NO_CELL || weight <= 0.0 {
            continue;
        }
        let fixed = (weight / total * STENCIL_ONE as f32).round() as u32;
        stencil.cells[i] = cell;
        stencil.weights[i] = fixed.min(STENCIL_ONE as u32) as u16;
        given += stencil.weights[i] as u32;
        if stencil.weights[i] > stencil.weights[largest] || stencil.cells[largest] == NO_CELL {
            largest = i;
        }
    }
    // Rounding leftovers go to the heaviest corner, so the weights sum to one exactly.
    let rest = STENCIL_ONE as i64 - given as i64;
    stencil.weights[largest] =
        (stencil.weights[largest] as i64 + rest).clamp(0, STENCIL_ONE as i64) as u16;
    stencil
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stencil_weights_sum_to_one_exactly() {
        let stencil = fixed_point_stencil([(0, 0.3), (1, 0.3), (NO_CELL, 0.0), (2, 0.1)], 0);
        let sum: u32 = stencil.weights.iter().map(|&w| w as u32).sum();
        assert_eq!(sum, STENCIL_ONE as u32);
        assert_eq!(stencil.cells[2], NO_CELL);
        let alone = fixed_point_stencil([(NO_CELL, 0.0); 4], 7);
        assert_eq!(alone.cells[0], 7);
        assert_eq!(
            alone.read(
                &[[0.0; 3]; 7]
                    .iter()
                    .chain(&[[2.0, 3.0, 4.0]])
                    .copied()
                    .collect::<Vec<_>>()
            ),
            [2.0, 3.0, 4.0]
        );
    }
}

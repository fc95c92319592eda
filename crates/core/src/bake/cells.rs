//! Cells: the coarse grid bounced light is gathered on.
//!
//! Bounced light is mostly smooth, so it is estimated per cell rather than per texel: a cell
//! is the set of covered texels of one square of the atlas that belong to one mesh, face one
//! way (normals within ≈45°) and lie together in the world (within two block widths). The
//! squares are `cell_size × cell_size` blocks, cut into quarters down to single texels where
//! the light changes sharply (`cell_split`). Two sides of a thin wall, or two charts of a mesh packed side by side, therefore
//! never share a cell, so bounced light does not bleed across them; nor do texels that
//! cannot see each other (the floor on either side of a wall one texel thick). A cell's
//! bounce rays start from its texels' sub-texel slots.
//!
//! Each texel reads a cell field back through its `Stencil`: bilinear weights over the
//! centres of the four squares of its own square's side around it, each taken from the cell
//! with texels in that square that continues the texel's own surface (same mesh, same facing, near in the world, in sight), renormalised
//! over the corners that have one. A dilated gutter texel reads as its source texel reads.
//!
//! A double-sided surface has two sides that light reaches and leaves by, and one light map
//! (its front's). Each cell on a double-sided triangle therefore gets a **back cell**: the
//! same texels seen from behind, with bounce rays of its own into the back half-space. Rays
//! that reach the back of a double-sided surface read its back cell; the back of a
//! one-sided surface stays black. No texel reads a back cell and none holds direct light
//! (the light map has only the front's), so a back cell carries only bounced light: the
//! light a ceiling throws onto the back of a panel hung under it, and back. Direct light
//! that falls on the back side itself is not bounced (docs/architecture.md, "Bounced light").
//!
//! The layout is shared by the term bake and by `rebake`, as the texel map is: both gather
//! on the same cells with the same rays, so they can be compared to float rounding.

use glam::{Vec2, Vec3, Vec3A};
use obvhs::ray::Ray;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::cell_split;
use super::raster::{TexelMap, NO_TEXEL, NO_TRIANGLE};
use super::ray_tracer::Tracer;
use super::sampled_light::ShadingPoint;
use super::sampler;
use crate::scene::{AtlasSpec, Scene};

pub const NO_CELL: u32 = u32::MAX;

/// Where a bounce ray's hit lands.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Landing {
    Cell(u32),
    /// The back of a one-sided surface: black.
    OneSidedBack,
    /// A surface with no cell near the hit (a texel no clean cell reaches, or no texel).
    NoCell,
}

/// Normals of texels in one cell, and of a texel and the cells it reads, agree at least this
/// much (cos 45°).
const SAME_FACING: f32 = 0.7;
/// Texels of one cell lie within this many cell widths (world length) of its first texel.
const CELL_REACH: f32 = 2.0;

/// How a texel reads a cell field: up to four cells and their weights (fixed point, summing
/// to `STENCIL_ONE`; unused corners have weight 0 and cell `NO_CELL`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Stencil {
    pub cells: [u32; 4],
    pub weights: [u16; 4],
}

pub const STENCIL_ONE: u16 = u16::MAX;

impl Stencil {
    pub const EMPTY: Stencil = Stencil {
        cells: [NO_CELL; 4],
        weights: [0; 4],
    };

    /// Σ_i w_i · field[cell_i]: the texel's value of a per-cell RGB field.
    #[inline]
    pub fn read(&self, field: &[[f32; 3]]) -> [f32; 3] {
        let mut sum = [0.0f32; 3];
        for (&cell, &weight) in self.cells.iter().zip(&self.weights) {
            if weight == 0 {
                continue;
            }
            let w = weight as f32 * (1.0 / STENCIL_ONE as f32);
            let value = field[cell as usize];
            sum[0] += w * value[0];
            sum[1] += w * value[1];
            sum[2] += w * value[2];
        }
        sum
    }
}

/// What the compositor needs of the cells, and what a bake stores.
#[derive(Clone, Debug, PartialEq)]
pub struct CellField {
    pub cell_size: u32,
    /// Mesh of each cell.
    pub cell_mesh: Vec<u32>,
    /// Cell of each covered texel (`NO_CELL` for uncovered and dilated texels).
    pub texel_cell: Vec<u32>,
    /// Per texel, how it reads the cells (`Stencil::EMPTY` for texels of no mesh).
    pub stencils: Vec<Stencil>,
    /// The front cell of each back cell; back cell i is cell `front_count() + i`.
    pub back_of: Vec<u32>,
}

impl CellField {
    pub fn cell_count(&self) -> usize {
        self.cell_mesh.len()
    }

    /// Cells on the front side (the ones texels read); back cells follow them.
    pub fn front_count(&self) -> usize {
        self.cell_mesh.len() - self.back_of.len()
    }

    /// The front cell `cell` is the back of, or None for a front cell.
    pub fn front_of(&self, cell: u32) -> Option<u32> {
        let front = self.front_count() as u32;
        (cell >= front).then(|| self.back_of[(cell - front) as usize])
    }

    /// Per cell, the mean of `value(texel)` over its covered texels: X(c) = 1/|c| Σ_{t∈c} v(t).
    pub fn cell_means(&self, value: impl Fn(usize) -> [f32; 3]) -> Vec<[f32; 3]> {
        let mut sums = vec![[0.0f64; 3]; self.cell_count()];
        let mut counts = vec![0u32; self.cell_count()];
        for (texel, &cell) in self.texel_cell.iter().enumerate() {
            if cell == NO_CELL {
                continue;
            }
            let v = value(texel);
            let sum = &mut sums[cell as usize];
            sum[0] += v[0] as f64;
            sum[1] += v[1] as f64;
            sum[2] += v[2] as f64;
            counts[cell as usize] += 1;
        }
        sums.iter()
            .zip(&counts)
            .map(|(sum, &count)| mean(*sum, count))
            .collect()
    }

    /// The mean of `value` over the given texels of one cell, in the order given (ascending,
    /// as `cell_means` visits them): the same bits as `cell_means` gives for that cell.
    pub fn cell_mean(
        &self,
        texels: impl Iterator<Item = usize>,
        value: impl Fn(usize) -> [f32; 3],
    ) -> [f32; 3] {
        let mut sum = [0.0f64; 3];
        let mut count = 0u32;
        for texel in texels {
            let v = value(texel);
            sum[0] += v[0] as f64;
            sum[1] += v[1] as f64;
            sum[2] += v[2] as f64;
            count += 1;
        }
        mean(sum, count)
    }
}

/// Σ / n in f64, rounded to f32 (0 for an empty cell).
#[inline]
fn mean(sum: [f64; 3], count: u32) -> [f32; 3] {
    let inverse = 1.0 / count.max(1) as f64;
    sum.map(|s| (s * inverse) as f32)
}

/// The cells of a scene's atlas with what baking them needs: where each cell's bounce rays
/// start and how they are drawn.
pub struct CellLayout<'a> {
    pub field: CellField,
    /// Per front cell, its (texel, slot) ray origins, in texel then slot order (a back
    /// cell's rays start from its front cell's).
    origins: Vec<Vec<(u32, u32)>>,
    /// Per front cell, its back cell (`NO_CELL` when none of its texels is double-sided).
    back_cell: Vec<u32>,
    /// Per covered texel, its surface points (for mapping hits onto cells).
    points: Vec<Option<TexelPoints>>,
    /// The whole scene's geometry, for visibility between surface points.
    tracer: &'a dyn Tracer,
    atlas: AtlasSpec,
    seed: u32,
    ray_offset: f32,
    far: f32,
}

/// A point on a surface and the geometric normal (turned to the shading side) it is lifted
/// along for visibility tests: a texel's mean or one of its slots, or a ray's hit.
#[derive(Clone, Copy)]
struct TexelSurface {
    position: Vec3,
    normal: Vec3,
}

/// A covered texel's surface: its mean point, its first slot's point, and whether all its
/// slots see each other. A texel that a wall crosses (slots on both sides) is not clean: it
/// joins no cell, casts no bounce ray and is no source, so it cannot carry light across.
#[derive(Clone, Copy)]
struct TexelPoints {
    mean: TexelSurface,
    first: TexelSurface,
    clean: bool,
}

impl TexelPoints {
    /// The point the texel is represented by: its mean if clean, else its first slot.
    fn surface(&self) -> TexelSurface {
        if self.clean {
            self.mean
        } else {
            self.first
        }
    }
}

impl TexelSurface {
    /// Whether the segment between two surface points, each lifted off its surface by
    /// `offset`, is clear of all geometry (toggleable included, so the layout is the same in
    /// every state).
    fn sees(&self, other: &TexelSurface, tracer: &dyn Tracer, offset: f32) -> bool {
        let from = self.position + self.normal * offset;
        let to = other.position + other.normal * offset;
        let span = to - from;
        let length = span.length();
        if length <= offset {
            return true;
        }
        let ray = Ray::new(Vec3A::from(from), Vec3A::from(span / length), 0.0, length);
        !tracer.any_blocked(ray)
    }
}

impl<'a> CellLayout<'a> {
    /// The cells of the atlas. `light` is each texel's unshadowed direct light
    /// (`cell_split::unshadowed_luminance`): where it changes sharply, blocks are cut into
    /// smaller cells (`cell_split::leaves`).
    #[allow(clippy::too_many_arguments)]
    pub fn build(
        scene: &Scene,
        texels: &TexelMap,
        tracer: &'a dyn Tracer,
        cell_size: u32,
        seed: u32,
        ray_offset: f32,
        far: f32,
        light: &[f32],
    ) -> CellLayout<'a> {
        let atlas = texels.atlas;
        let (width, height) = (atlas.width as usize, atlas.height as usize);
        let points = texel_points(scene, texels, tracer, ray_offset);
        let surfaces: Vec<Option<TexelSurface>> = points
            .iter()
            .map(|p| p.filter(|p| p.clean).map(|p| p.mean))
            .collect();
        let texel_length = mesh_texel_lengths(scene, &points, &texels.owner_mesh);
        let cs = cell_size.max(1) as usize;
        let member = |texel: usize| surfaces[texel].map(|_| texels.owner_mesh[texel]);
        let leaves = cell_split::leaves(atlas, cs as u32, &member, light);
        // The side of the leaf each texel lies in.
        let mut leaf_size = vec![cs as u32; width * height];
        for leaf in &leaves {
            for y in leaf.y..(leaf.y + leaf.size).min(atlas.height) {
                for x in leaf.x..(leaf.x + leaf.size).min(atlas.width) {
                    leaf_size[y as usize * width + x as usize] = leaf.size;
                }
            }
        }

        // Cells, leaf by leaf: each covered texel joins the first cell of its leaf that
        // continues its surface, or starts one.
        let mut cell_mesh = Vec::new();
        let mut cell_first: Vec<TexelSurface> = Vec::new();
        let mut cell_sum: Vec<(Vec3, Vec3, u32)> = Vec::new();
        let mut texel_cell = vec![NO_CELL; width * height];
        let mut origins: Vec<Vec<(u32, u32)>> = Vec::new();
        let slots = texels.slots_per_texel();
        for leaf in &leaves {
            let first = cell_mesh.len() as u32;
            let side = leaf.size as usize;
            // The reach of a cell is that of a whole block, as before cells were cut: a
            // smaller cell's texels are nearer each other anyway.
            for y in leaf.y as usize..(leaf.y as usize + side).min(height) {
                for x in leaf.x as usize..(leaf.x as usize + side).min(width) {
                    let texel = y * width + x;
                    let Some(surface) = surfaces[texel] else {
                        continue;
                    };
                    let mesh = texels.owner_mesh[texel];
                    let reach = CELL_REACH * cs as f32 * texel_length[mesh as usize];
                    let joined = (first..cell_mesh.len() as u32).find(|&c| {
                        let start = cell_first[c as usize];
                        cell_mesh[c as usize] == mesh
                            && start.normal.dot(surface.normal) > SAME_FACING
                            && start.position.distance(surface.position) <= reach
                            && start.sees(&surface, tracer, ray_offset)
                    });
                    let cell = joined.unwrap_or_else(|| {
                        cell_mesh.push(mesh);
                        cell_first.push(surface);
                        cell_sum.push((Vec3::ZERO, Vec3::ZERO, 0));
                        origins.push(Vec::new());
                        cell_mesh.len() as u32 - 1
                    });
                    texel_cell[texel] = cell;
                    let sum = &mut cell_sum[cell as usize];
                    sum.0 += surface.position;
                    sum.1 += surface.normal;
                    sum.2 += 1;
                    let cell_origins = &mut origins[cell as usize];
                    for k in 0..slots {
                        if texels.slot_triangle[texel * slots + k] != NO_TRIANGLE {
                            cell_origins.push((texel as u32, k as u32));
                        }
                    }
                }
            }
        }
        let centroids: Vec<TexelSurface> = cell_sum
            .iter()
            .map(|&(position, normal, count)| TexelSurface {
                position: position / count.max(1) as f32,
                normal: normal.normalize_or_zero(),
            })
            .collect();
        // Per leaf side met, per square of that side: the cells with a texel in it.
        let mut square_cells: Vec<(u32, Vec<Vec<u32>>)> = Vec::new();
        let mut sides: Vec<u32> = leaves.iter().map(|l| l.size).collect();
        sides.sort_unstable();
        sides.dedup();
        for &side in &sides {
            let squares_x = atlas.width.div_ceil(side) as usize;
            let mut lists = vec![Vec::new(); squares_x * atlas.height.div_ceil(side) as usize];
            for (texel, &cell) in texel_cell.iter().enumerate() {
                if cell != NO_CELL {
                    let (x, y) = (texel % width, texel / width);
                    let list: &mut Vec<u32> =
                        &mut lists[(y / side as usize) * squares_x + x / side as usize];
                    if !list.contains(&cell) {
                        list.push(cell);
                    }
                }
            }
            square_cells.push((side, lists));
        }

        // Stencils: bilinear over the centres of the four squares of the texel's own leaf
        // side around it (for an uncut atlas, the block centres).
        // Each texel's stencil depends on nothing but the cells: rows in parallel.
        let mut stencils = vec![Stencil::EMPTY; width * height];
        stencils
            .par_chunks_mut(width)
            .enumerate()
            .for_each(|(y, row)| {
                for (x, stencil) in row.iter_mut().enumerate() {
                    let texel = y * width + x;
                    let Some(texel_points) = points[texel] else {
                        continue;
                    };
                    let (surface, cell) = (texel_points.surface(), texel_cell[texel]);
                    let mesh = texels.owner_mesh[texel];
                    let reach = CELL_REACH * cs as f32 * texel_length[mesh as usize];
                    let side = leaf_size[texel];
                    let Some((_, squares)) = square_cells.iter().find(|(s, _)| *s == side) else {
                        continue;
                    };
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
                        let weight = (if dx == 0.0 { 1.0 - fx } else { fx })
                            * (if dy == 0.0 { 1.0 - fy } else { fy });
                        let chosen = if (cbx, cby) == own && cell != NO_CELL {
                            Some(cell)
                        } else {
                            squares[cby * squares_x as usize + cbx]
                                .iter()
                                .copied()
                                .filter(|&c| {
                                    let centre = centroids[c as usize];
                                    cell_mesh[c as usize] == mesh
                                        && centre.normal.dot(surface.normal) > SAME_FACING
                                        && centre.position.distance(surface.position) <= reach
                                })
                                .min_by(|&a, &b| {
                                    let da =
                                        centroids[a as usize].position.distance(surface.position);
                                    let db =
                                        centroids[b as usize].position.distance(surface.position);
                                    da.total_cmp(&db).then(a.cmp(&b))
                                })
                                .filter(|&c| {
                                    cell_first[c as usize].sees(&surface, tracer, ray_offset)
                                })
                        };
                        if let Some(c) = chosen {
                            *corner = (c, weight);
                        }
                    }
                    *stencil = fixed_point_stencil(corners, cell);
                }
            });
        // Dilated texels read as their source texel reads.
        for texel in 0..width * height {
            let source = texels.source[texel];
            if source != NO_TEXEL && source as usize != texel && points[texel].is_none() {
                stencils[texel] = stencils[source as usize];
            }
        }
        // Back cells: one behind each cell a ray origin of which is on a double-sided
        // triangle, numbered after the front cells in front-cell order.
        let front_count = cell_mesh.len();
        let mut back_cell = vec![NO_CELL; front_count];
        let mut back_of = Vec::new();
        for (cell, cell_origins) in origins.iter().enumerate() {
            let double_sided = cell_origins.iter().any(|&(texel, slot)| {
                let triangle = texels.slot_triangle[texel as usize * slots + slot as usize];
                scene.triangles[triangle as usize].double_sided
            });
            if double_sided {
                back_cell[cell] = (front_count + back_of.len()) as u32;
                back_of.push(cell as u32);
            }
        }
        for &front in &back_of {
            cell_mesh.push(cell_mesh[front as usize]);
        }
        CellLayout {
            field: CellField {
                cell_size: cs as u32,
                cell_mesh,
                texel_cell,
                stencils,
                back_of,
            },
            origins,
            back_cell,
            points,
            tracer,
            atlas,
            seed,
            ray_offset,
            far,
        }
    }

    /// Bounce ray `j` of `cell`: from one of the cell's slots (cycled through from a per-cell
    /// start), cosine-distributed about the shading normal (pdf cos θ / π), the direction an
    /// R2 point with a per-cell rotation. A back cell's rays start from its front cell's
    /// slots, about the reversed normals, off the back. None when the direction dips under
    /// the surface or the slot has no shading point: such a sample carries nothing but
    /// still counts.
    pub fn bounce_ray(&self, scene: &Scene, texels: &TexelMap, cell: u32, j: u32) -> Option<Ray> {
        let (front, side) = match self.field.front_of(cell) {
            Some(front) => (front, -1.0),
            None => (cell, 1.0),
        };
        let origins = &self.origins[front as usize];
        if origins.is_empty() {
            return None;
        }
        let start = sampler::hash(&[self.seed, 0xce11_0000, cell]) as usize;
        let (texel, slot) = origins[(start + j as usize) % origins.len()];
        let triangle =
            texels.slot_triangle[texel as usize * texels.slots_per_texel() + slot as usize];
        let width = self.atlas.width;
        let at = texels.slot_position(texel % width, texel / width, slot);
        let point =
            ShadingPoint::at_atlas_position(&scene.triangles[triangle as usize], self.atlas, at)?;
        let rotation = sampler::unit_pair(&[self.seed, 0xb0b0_0001, cell]);
        let (normal, offset_normal) = (point.normal * side, point.offset_normal * side);
        let direction = cosine_direction(normal, sampler::r2(j, rotation));
        if direction.dot(offset_normal) <= 0.0 {
            return None;
        }
        let origin = point.position + offset_normal * self.ray_offset;
        Some(Ray::new(
            Vec3A::from(origin),
            Vec3A::from(direction),
            0.0,
            self.far,
        ))
    }

    /// The cell a ray's hit on `triangle` at distance `t` reads from: on a front, the cell
    /// there; on the back of a double-sided surface, that cell's back cell. None on the back
    /// of a one-sided surface (black) or on no cell of its mesh.
    pub fn hit_cell(
        &self,
        scene: &Scene,
        texels: &TexelMap,
        ray: &Ray,
        triangle: u32,
        t: f32,
    ) -> Option<u32> {
        match self.landing(scene, texels, ray, triangle, t) {
            Landing::Cell(cell) => Some(cell),
            Landing::OneSidedBack | Landing::NoCell => None,
        }
    }

    /// Where a ray's hit on `triangle` at distance `t` lands, and if on no cell, why.
    pub fn landing(
        &self,
        scene: &Scene,
        texels: &TexelMap,
        ray: &Ray,
        triangle: u32,
        t: f32,
    ) -> Landing {
        let surface = &scene.triangles[triangle as usize];
        let point = Vec3::from(ray.origin + ray.direction * t);
        let weights = surface.barycentric(point);
        let Some(shading) = ShadingPoint::on_triangle(surface, weights) else {
            return Landing::NoCell;
        };
        let back = Vec3::from(ray.direction).dot(shading.offset_normal) >= 0.0;
        if back && !surface.double_sided {
            return Landing::OneSidedBack;
        }
        let side = if back { -1.0 } else { 1.0 };
        let uv = surface.atlas_uv_at(weights);
        let hit = TexelSurface {
            position: shading.position,
            normal: shading.offset_normal * side,
        };
        let cell = self
            .cell_near(texels, surface.mesh, uv, &hit, side)
            .map(|cell| {
                if back {
                    self.back_cell[cell as usize]
                } else {
                    cell
                }
            });
        match cell {
            Some(cell) if cell != NO_CELL => Landing::Cell(cell),
            _ => Landing::NoCell,
        }
    }

    /// The (front) cell of mesh `mesh` for a hit at atlas UV `uv`: the texel's own if the hit
    /// point sees its surface; else (a texel a wall crosses, or a gutter) the cell of the
    /// nearest texel within two texels, in the world, that the hit point sees. `side` is −1
    /// for a hit on the back: texels' surfaces are then lifted off their back.
    fn cell_near(
        &self,
        texels: &TexelMap,
        mesh: u32,
        uv: Vec2,
        hit: &TexelSurface,
        side: f32,
    ) -> Option<u32> {
        let (width, height) = (self.atlas.width as i64, self.atlas.height as i64);
        let x = ((uv.x * width as f32).floor() as i64).clamp(0, width - 1);
        let y = ((uv.y * height as f32).floor() as i64).clamp(0, height - 1);
        let field = &self.field;
        let of = |texel: usize| {
            let cell = field.texel_cell[texel];
            (cell != NO_CELL && field.cell_mesh[cell as usize] == mesh).then_some(cell)
        };
        // The texel under the hit, if its surface is in sight of the hit point: a texel a
        // wall crosses may have all its slots on the far side of it.
        let in_sight = |texel: usize| {
            self.points[texel].is_some_and(|p| {
                let surface = TexelSurface {
                    position: p.mean.position,
                    normal: p.mean.normal * side,
                };
                hit.sees(&surface, self.tracer, self.ray_offset)
            })
        };
        let under = (y * width + x) as usize;
        if let Some(cell) = of(under).filter(|_| in_sight(under)) {
            return Some(cell);
        }
        let mut candidates: Vec<(f32, usize, u32)> = Vec::new();
        for dy in -2..=2i64 {
            for dx in -2..=2i64 {
                let (nx, ny) = (x + dx, y + dy);
                if nx < 0 || ny < 0 || nx >= width || ny >= height {
                    continue;
                }
                let texel = (ny * width + nx) as usize;
                let texel = match texels.source[texel] {
                    NO_TEXEL => continue,
                    source => source as usize,
                };
                if let (Some(cell), Some(points)) = (of(texel), self.points[texel]) {
                    let distance = points.mean.position.distance(hit.position);
                    candidates.push((distance, texel, cell));
                }
            }
        }
        candidates.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        candidates.dedup_by_key(|c| c.1);
        candidates
            .into_iter()
            .find(|&(_, texel, _)| texel != under && in_sight(texel))
            .map(|(_, _, cell)| cell)
    }
}

/// Cosine-weighted direction about `normal`: (√u·cos 2πv, √u·sin 2πv, √(1−u)) in its frame.
fn cosine_direction(normal: Vec3, u: Vec2) -> Vec3 {
    let radius = u.x.sqrt();
    let phi = std::f32::consts::TAU * u.y;
    let (tangent, bitangent) = normal.any_orthonormal_pair();
    (tangent * (radius * phi.cos())
        + bitangent * (radius * phi.sin())
        + normal * (1.0 - u.x).max(0.0).sqrt())
    .normalize()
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

/// Every covered texel's surface points over its slots (None where uncovered or where no
/// slot has a shading point), with whether every slot sees the first one.
fn texel_points(
    scene: &Scene,
    texels: &TexelMap,
    tracer: &dyn Tracer,
    offset: f32,
) -> Vec<Option<TexelPoints>> {
    let atlas = texels.atlas;
    let slots = texels.slots_per_texel();
    (0..atlas.texel_count())
        .into_par_iter()
        .map(|texel| {
            if texels.source[texel] as usize != texel {
                return None;
            }
            let width = atlas.width as usize;
            let (x, y) = ((texel % width) as u32, (texel / width) as u32);
            let mut surfaces: Vec<TexelSurface> = Vec::with_capacity(slots);
            for k in 0..slots {
                let triangle = texels.slot_triangle[texel * slots + k];
                if triangle == NO_TRIANGLE {
                    continue;
                }
                let at = texels.slot_position(x, y, k as u32);
                if let Some(point) =
                    ShadingPoint::at_atlas_position(&scene.triangles[triangle as usize], atlas, at)
                {
                    surfaces.push(TexelSurface {
                        position: point.position,
                        normal: point.offset_normal,
                    });
                }
            }
            let first = *surfaces.first()?;
            let count = surfaces.len() as f32;
            let mean = TexelSurface {
                position: surfaces.iter().map(|s| s.position).sum::<Vec3>() / count,
                normal: surfaces
                    .iter()
                    .map(|s| s.normal)
                    .sum::<Vec3>()
                    .normalize_or_zero(),
            };
            let clean = surfaces[1..].iter().all(|s| first.sees(s, tracer, offset));
            Some(TexelPoints { mean, first, clean })
        })
        .collect()
}

/// Per mesh, the world length of one texel side: √(area / covered texels).
fn mesh_texel_lengths(
    scene: &Scene,
    points: &[Option<TexelPoints>],
    owner_mesh: &[u32],
) -> Vec<f32> {
    let mut counts = vec![0u64; scene.meshes.len()];
    for (surface, &mesh) in points.iter().zip(owner_mesh) {
        if surface.is_some() {
            counts[mesh as usize] += 1;
        }
    }
    scene
        .meshes
        .iter()
        .zip(&counts)
        .map(|(mesh, &count)| {
            (mesh.area / count.max(1) as f32)
                .sqrt()
                .max(f32::MIN_POSITIVE)
        })
        .collect()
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

    #[test]
    fn cosine_directions_stay_in_the_hemisphere_with_mean_cosine_two_thirds() {
        let normal = Vec3::new(0.3, -0.5, 0.8).normalize();
        let n = 4096;
        let mut mean = 0.0;
        for j in 0..n {
            let d = cosine_direction(normal, sampler::r2(j, Vec2::new(0.1, 0.2)));
            let c = d.dot(normal);
            assert!(c >= -1e-6, "{c}");
            mean += c / n as f32;
        }
        // E[cos θ] under pdf cos θ/π is 2/3.
        assert!((mean - 2.0 / 3.0).abs() < 0.01, "{mean}");
    }
}

//! What each tile's texels read of the bounced light, held tile by tile: per tile the cells
//! its texels' stencils read (ascending), and per texel the indices into them and the
//! stencil's weights.
//!
//! The bake keeps one stencil per texel in atlas order, so a tile's rows of stencils lie an
//! atlas row apart (24 KB on a 1024² atlas) and reading a tile's bounced light through them
//! waits on memory. Held per tile, the same reads are one short run of memory: the live
//! session adds a tile's bounced light from them (`add_bounced`, the same sums in the same
//! order as `compose::bounce::add_bounced_to_tile`, so the same bits), and the PNG band reads
//! the same indices (`TileReads`).

use rayon::prelude::*;

use super::png_band::{TileReads, NO_READ};
use crate::bake::cells::{weighted_sum, CellField};
use crate::scene::AtlasSpec;

/// Every tile's reads of the bounced light (module doc).
pub struct ReadMap {
    atlas: AtlasSpec,
    /// Per tile, the cells its texels' stencils read with weight > 0 (ascending).
    read_cells: Vec<Vec<u32>>,
    /// Per tile, per texel (tile order), the indices into `read_cells` of the cells its
    /// stencil reads (`NO_READ` where its weight is 0, and past the atlas's edge).
    texel_reads: Vec<Vec<[u16; 4]>>,
    /// Per tile, per texel, the stencil's weights, slot for slot with `texel_reads`.
    texel_weights: Vec<Vec<[u16; 4]>>,
}

impl ReadMap {
    /// The reads of every tile of `atlas` through `field`'s stencils.
    pub fn new(atlas: AtlasSpec, field: &CellField) -> ReadMap {
        let tiles: Vec<TileMap> = (0..atlas.tile_count() as u32)
            .into_par_iter()
            .map(|tile| tile_map(atlas, field, tile))
            .collect();
        let mut map = ReadMap {
            atlas,
            read_cells: Vec::with_capacity(tiles.len()),
            texel_reads: Vec::with_capacity(tiles.len()),
            texel_weights: Vec::with_capacity(tiles.len()),
        };
        for (cells, reads, weights) in tiles {
            map.read_cells.push(cells);
            map.texel_reads.push(reads);
            map.texel_weights.push(weights);
        }
        map
    }

    /// Tiles of the atlas.
    pub fn tile_count(&self) -> usize {
        self.read_cells.len()
    }

    /// The cells tile `tile`'s texels read, ascending.
    pub fn read_cells(&self, tile: u32) -> &[u32] {
        &self.read_cells[tile as usize]
    }

    /// What tile `tile`'s texels read, as the PNG band takes it.
    pub fn tile_reads(&self, tile: u32) -> TileReads<'_> {
        TileReads {
            tile,
            cells: &self.read_cells[tile as usize],
            texels: &self.texel_reads[tile as usize],
        }
    }

    /// Tile `tile`'s `direct` light (RGBA) plus what its visible texels (alpha > 0) read of
    /// the per-cell bounced light `cells`: bit for bit `add_bounced_to_tile`'s.
    pub fn add_bounced(&self, tile: u32, cells: &[[f32; 3]], direct: &[f32]) -> Vec<f32> {
        let size = self.atlas.tile_size as usize;
        let (x0, y0) = self.atlas.tile_origin(tile);
        // Only the texels inside the atlas, as there: the others are left as they are.
        let columns = size.min((self.atlas.width as usize).saturating_sub(x0 as usize));
        let rows = size.min((self.atlas.height as usize).saturating_sub(y0 as usize));
        // The tile's cells' values in one small array (read once, not once per texel), and a
        // zero past them where the unused slots (`NO_READ`) point.
        let tile_cells = &self.read_cells[tile as usize];
        let mut values: Vec<[f32; 3]> = tile_cells
            .iter()
            .map(|&cell| cells.get(cell as usize).copied().unwrap_or_default())
            .collect();
        values.push([0.0; 3]);
        let unused = tile_cells.len();
        let reads = &self.texel_reads[tile as usize];
        let weights = &self.texel_weights[tile as usize];
        let mut rgba = direct.to_vec();
        for (row, texels) in rgba.chunks_exact_mut(4 * size).take(rows).enumerate() {
            let start = row * size;
            let row_reads = reads.get(start..start + columns).unwrap_or_default();
            let row_weights = weights.get(start..start + columns).unwrap_or_default();
            for ((texel, slots), weights) in
                texels.chunks_exact_mut(4).zip(row_reads).zip(row_weights)
            {
                if texel[3] == 0.0 {
                    continue;
                }
                // Σ_i w_i · cells[c_i], slot by slot as the stencil's own read.
                let bounced =
                    weighted_sum(weights, |slot| values[(slots[slot] as usize).min(unused)]);
                texel[0] += bounced[0];
                texel[1] += bounced[1];
                texel[2] += bounced[2];
            }
        }
        rgba
    }
}

/// One tile's cells, and per texel its indices into them and its weights.
type TileMap = (Vec<u32>, Vec<[u16; 4]>, Vec<[u16; 4]>);

/// Tile `tile`'s reads (`ReadMap`'s fields for one tile).
fn tile_map(atlas: AtlasSpec, field: &CellField, tile: u32) -> TileMap {
    let size = atlas.tile_size as usize;
    let (x0, y0) = atlas.tile_origin(tile);
    let (width, height) = (atlas.width as usize, atlas.height as usize);
    let stencil_at = |local: usize| {
        let (x, y) = (x0 as usize + local % size, y0 as usize + local / size);
        (x < width && y < height).then(|| &field.stencils[y * width + x])
    };
    let mut cells: Vec<u32> = (0..size * size)
        .filter_map(stencil_at)
        .flat_map(|stencil| {
            let weighted = stencil.cells.iter().zip(&stencil.weights);
            weighted.filter(|pair| *pair.1 > 0).map(|(&cell, _)| cell)
        })
        .collect();
    cells.sort_unstable();
    cells.dedup();
    let (reads, weights) = (0..size * size)
        .map(|local| {
            let mut reads = [NO_READ; 4];
            let Some(stencil) = stencil_at(local) else {
                return (reads, [0; 4]);
            };
            for (slot, (cell, &weight)) in reads
                .iter_mut()
                .zip(stencil.cells.iter().zip(&stencil.weights))
            {
                if weight > 0 {
                    // Every cell a texel reads is in its tile's list, at an index a tile's few
                    // dozen cells keep far below NO_READ.
                    if let Ok(index) = cells.binary_search(cell) {
                        *slot = index.min(NO_READ as usize - 1) as u16;
                    }
                }
            }
            (reads, stencil.weights)
        })
        .unzip();
    (cells, reads, weights)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::bake::cells::{Stencil, NO_CELL};
    use crate::compose::bounce::add_bounced_to_tile;

    /// A field of `cells` cells over a 13 × 11 atlas (tiles of 4, cut short at the edges),
    /// each texel reading up to four cells with uneven weights, some texels reading none.
    fn field(cells: u32) -> (AtlasSpec, CellField) {
        let atlas = AtlasSpec {
            width: 13,
            height: 11,
            tile_size: 4,
            pages: 1,
        };
        let texels = (atlas.width * atlas.height) as usize;
        let stencils = (0..texels)
            .map(|texel| {
                let t = texel as u32;
                match t % 5 {
                    0 => Stencil::EMPTY,
                    1 => Stencil {
                        cells: [t % cells, NO_CELL, NO_CELL, NO_CELL],
                        weights: [u16::MAX, 0, 0, 0],
                    },
                    _ => Stencil {
                        cells: [t % cells, (t * 7 + 1) % cells, NO_CELL, (t * 3) % cells],
                        weights: [20_000, 30_000, 0, 15_535],
                    },
                }
            })
            .collect();
        let field = CellField {
            cell_size: 8,
            cell_mesh: vec![0; cells as usize],
            texel_cell: vec![NO_CELL; texels],
            stencils,
            back_of: Vec::new(),
        };
        (atlas, field)
    }

    #[test]
    fn a_tiles_bounced_light_from_its_own_reads_is_the_stencils_bit_for_bit() {
        let (atlas, field) = field(9);
        let map = ReadMap::new(atlas, &field);
        let cells: Vec<[f32; 3]> = (0..9)
            .map(|c| {
                [
                    0.1 * c as f32 + 1e-3,
                    3.0 / (c as f32 + 1.0),
                    7.77e-5 * c as f32,
                ]
            })
            .collect();
        let size = (atlas.tile_size * atlas.tile_size) as usize;
        for tile in 0..atlas.tile_count() as u32 {
            // Direct light with hidden texels and a negative zero among the visible ones.
            let direct: Vec<f32> = (0..size)
                .flat_map(|t| {
                    let alpha = if t % 7 == 3 { 0.0 } else { 1.0 };
                    let red = if t % 4 == 0 { -0.0 } else { 0.25 * t as f32 };
                    [red, 1.0 / (t as f32 + 2.0), 0.0, alpha]
                })
                .collect();
            let ours = map.add_bounced(tile, &cells, &direct);
            let stencils = add_bounced_to_tile(atlas, &field, &cells, tile, &direct);
            let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
            assert_eq!(bits(&ours), bits(&stencils), "tile {tile}");
            let reads = map.tile_reads(tile);
            assert!(reads.cells.windows(2).all(|pair| pair[0] < pair[1]));
        }
    }
}

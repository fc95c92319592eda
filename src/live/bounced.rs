//! Bounced light kept live: the current direct light map, the current bounced light per
//! cell, and which tiles read each cell.
//!
//! A change first recomposites the direct light of its dirty tiles (as without bounces);
//! then the bounced light is propagated again from the new direct light in the new
//! visibility state (`compose::bounce`, every bounce, every cell: it is a few passes over the
//! gather table) and the tiles to recomposite grow by every tile that reads a cell whose
//! bounced light changed. `plan` computes all of that without touching the current state;
//! `commit` takes it, so a refused or failed change leaves nothing half-applied.

use rayon::prelude::*;

use crate::bake::cells::{CellField, NO_CELL};
use crate::bake::Bake;
use crate::compose::bounce;
use crate::lightmap::LightMap;

pub struct LiveBounce {
    /// The direct light of the current state, whole atlas.
    direct: LightMap,
    /// X_0: the current direct light's mean per cell.
    direct_cells: Vec<[f32; 3]>,
    /// The bounced light of the current state, per cell.
    cells: Vec<[f32; 3]>,
    /// Per cell, the tiles with a texel whose stencil reads it (ascending).
    cell_tiles: Vec<Vec<u32>>,
    /// Per cell, its covered texels (ascending): `cell_texels[cell_start[c]..cell_start[c+1]]`.
    cell_start: Vec<u32>,
    cell_texels: Vec<u32>,
    /// Per tile, the cells with a covered texel in it (ascending).
    tile_cells: Vec<Vec<u32>>,
}

/// A change's bounced light, computed but not yet current.
pub struct BouncePlan {
    direct_cells: Vec<[f32; 3]>,
    cells: Vec<[f32; 3]>,
    /// Tiles whose bounced light changed (ascending).
    pub dirty_tiles: Vec<u32>,
}

impl LiveBounce {
    /// From the initial state's direct tiles (RGBA, tile order).
    pub fn new(bake: &Bake, direct_tiles: &[Vec<f32>], visible: &[bool]) -> Option<LiveBounce> {
        let indirect = bake.indirect.as_ref()?;
        let direct = crate::compose::assemble(bake.atlas, direct_tiles);
        let direct_cells = bounce::direct_cells(&indirect.field, &direct);
        let mask = bounce::condition_mask(indirect, visible);
        let cells = bounce::propagate(indirect, &mask, &direct_cells);
        let (cell_start, cell_texels, tile_cells) = cell_texels(bake, &indirect.field);
        Some(LiveBounce {
            direct,
            direct_cells,
            cells,
            cell_tiles: cell_tiles(bake, &indirect.field),
            cell_start,
            cell_texels,
            tile_cells,
        })
    }

    /// The bounced light after replacing `new_direct` tiles of the direct light, in
    /// visibility state `visible`, and the tiles it changes.
    pub fn plan(
        &self,
        bake: &Bake,
        new_direct: &[(u32, Vec<f32>)],
        visible: &[bool],
    ) -> BouncePlan {
        let Some(indirect) = bake.indirect.as_ref() else {
            return BouncePlan {
                direct_cells: Vec::new(),
                cells: Vec::new(),
                dirty_tiles: Vec::new(),
            };
        };
        let atlas = bake.atlas;
        let mut replaced: Vec<Option<&[f32]>> = vec![None; atlas.tile_count()];
        for (tile, rgba) in new_direct {
            replaced[*tile as usize] = Some(rgba);
        }
        let size = atlas.tile_size as usize;
        let width = atlas.width as usize;
        let direct_value = |texel: usize| {
            let (x, y) = (texel % width, texel / width);
            let tile = atlas.tile_of(x as u32, y as u32) as usize;
            let i = match replaced[tile] {
                Some(rgba) => {
                    let local = ((y % size) * size + x % size) * 4;
                    return [rgba[local], rgba[local + 1], rgba[local + 2]];
                }
                None => texel * 4,
            };
            [
                self.direct.rgba[i],
                self.direct.rgba[i + 1],
                self.direct.rgba[i + 2],
            ]
        };
        // X_0 changes only in cells with a texel in a recomposited tile: recompute those (in
        // parallel, each over its texels in the order `cell_means` takes them, so the bits are
        // those of a full recompute).
        let mut touched: Vec<u32> = new_direct
            .iter()
            .flat_map(|(tile, _)| self.tile_cells[*tile as usize].iter().copied())
            .collect();
        touched.sort_unstable();
        touched.dedup();
        let means: Vec<(u32, [f32; 3])> = touched
            .par_iter()
            .map(|&cell| {
                let range = self.cell_start[cell as usize] as usize
                    ..self.cell_start[cell as usize + 1] as usize;
                let texels = self.cell_texels[range].iter().map(|&t| t as usize);
                (cell, indirect.field.cell_mean(texels, direct_value))
            })
            .collect();
        let mut direct_cells = self.direct_cells.clone();
        for (cell, value) in means {
            direct_cells[cell as usize] = value;
        }
        let mask = bounce::condition_mask(indirect, visible);
        let cells = bounce::propagate(indirect, &mask, &direct_cells);
        let mut dirty: Vec<u32> = cells
            .iter()
            .zip(&self.cells)
            .enumerate()
            .filter(|(_, (new, old))| new.map(f32::to_bits) != old.map(f32::to_bits))
            .flat_map(|(cell, _)| self.cell_tiles[cell].iter().copied())
            .collect();
        dirty.sort_unstable();
        dirty.dedup();
        BouncePlan {
            direct_cells,
            cells,
            dirty_tiles: dirty,
        }
    }

    /// Makes a plan and its direct tiles current.
    pub fn commit(&mut self, bake: &Bake, plan: BouncePlan, new_direct: &[(u32, Vec<f32>)]) {
        let atlas = bake.atlas;
        for (tile, rgba) in new_direct {
            let (x0, y0) = atlas.tile_origin(*tile);
            self.direct.put_tile(x0, y0, atlas.tile_size, rgba);
        }
        self.cells = plan.cells;
        self.direct_cells = plan.direct_cells;
    }

    /// Tile `tile`'s final RGBA: its direct light (`direct`, or the current direct light map
    /// when None) plus the bounced light of `plan` (or of the current state).
    pub fn tile(
        &self,
        bake: &Bake,
        tile: u32,
        direct: Option<&[f32]>,
        plan: Option<&BouncePlan>,
    ) -> Vec<f32> {
        let atlas = bake.atlas;
        let size = atlas.tile_size as usize;
        let (x0, y0) = atlas.tile_origin(tile);
        let mut rgba = match direct {
            Some(rgba) => rgba.to_vec(),
            None => self.direct.tile(x0, y0, atlas.tile_size),
        };
        let Some(indirect) = bake.indirect.as_ref() else {
            return rgba;
        };
        let cells = plan.map_or(&self.cells, |p| &p.cells);
        for local in 0..size * size {
            let (x, y) = (x0 as usize + local % size, y0 as usize + local / size);
            if x >= atlas.width as usize || y >= atlas.height as usize || rgba[local * 4 + 3] == 0.0
            {
                continue;
            }
            let bounced = indirect.field.stencils[y * atlas.width as usize + x].read(cells);
            for channel in 0..3 {
                rgba[local * 4 + channel] += bounced[channel];
            }
        }
        rgba
    }
}

/// Every cell's covered texels, ascending, as (offsets, texels); and every tile's cells.
fn cell_texels(bake: &Bake, field: &CellField) -> (Vec<u32>, Vec<u32>, Vec<Vec<u32>>) {
    let atlas = bake.atlas;
    let width = atlas.width as usize;
    let mut counts = vec![0u32; field.cell_count() + 1];
    for &cell in &field.texel_cell {
        if cell != NO_CELL {
            counts[cell as usize + 1] += 1;
        }
    }
    for i in 1..counts.len() {
        counts[i] += counts[i - 1];
    }
    let start = counts.clone();
    let mut next = counts;
    let mut texels = vec![0u32; start.last().copied().unwrap_or(0) as usize];
    let mut tile_cells: Vec<Vec<u32>> = vec![Vec::new(); atlas.tile_count()];
    for (texel, &cell) in field.texel_cell.iter().enumerate() {
        if cell == NO_CELL {
            continue;
        }
        texels[next[cell as usize] as usize] = texel as u32;
        next[cell as usize] += 1;
        let tile = atlas.tile_of((texel % width) as u32, (texel / width) as u32);
        tile_cells[tile as usize].push(cell);
    }
    tile_cells.par_iter_mut().for_each(|cells| {
        cells.sort_unstable();
        cells.dedup();
    });
    (start, texels, tile_cells)
}

/// For every cell, the tiles that read it.
fn cell_tiles(bake: &Bake, field: &CellField) -> Vec<Vec<u32>> {
    let atlas = bake.atlas;
    let width = atlas.width as usize;
    let mut tiles: Vec<Vec<u32>> = vec![Vec::new(); field.cell_count()];
    for (texel, stencil) in field.stencils.iter().enumerate() {
        let tile = atlas.tile_of((texel % width) as u32, (texel / width) as u32);
        for (&cell, &weight) in stencil.cells.iter().zip(&stencil.weights) {
            if weight > 0 && tiles[cell as usize].last() != Some(&tile) {
                tiles[cell as usize].push(tile);
            }
        }
    }
    tiles.par_iter_mut().for_each(|list| {
        list.sort_unstable();
        list.dedup();
    });
    tiles
}

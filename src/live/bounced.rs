//! Bounced light kept live: the current direct light map, the current bounced light per
//! cell, and which tiles read each cell.
//!
//! A change first recomposites the direct light of its dirty tiles (as without bounces);
//! then the bounced light is propagated again from the new direct light in the new
//! visibility state (`compose::bounce`, every bounce, every cell: a few passes over the
//! gather table resolved for that state, resolved again only when the visibility changes),
//! and every tile that reads a cell whose bounced light changed has new linear values.
//! Which of those must be looked at, and re-sent, is `png_band`'s business. `plan` computes
//! all of that without touching the current state; `commit` takes it, so a refused or failed
//! change leaves nothing half-applied.

use std::sync::Arc;

use rayon::prelude::*;

use super::png_band::{TileReads, NO_READ};
use crate::bake::cells::{CellField, NO_CELL};
use crate::bake::Bake;
use crate::compose::bounce::{self, ResolvedGather};

pub struct LiveBounce {
    /// X_0: the current direct light's mean per cell.
    direct_cells: Vec<[f32; 3]>,
    /// The gather table resolved for the current visibility state, and that state.
    gather: Arc<ResolvedGather>,
    visible: Vec<bool>,
    /// The bounced light of the current state, per cell.
    cells: Arc<Vec<[f32; 3]>>,
    /// Per cell, the tiles with a texel whose stencil reads it (ascending).
    cell_tiles: Vec<Vec<u32>>,
    /// Per tile, the cells its texels' stencils read (ascending).
    read_cells: Vec<Vec<u32>>,
    /// Per tile, per texel (tile order), the indices into `read_cells` of what it reads.
    texel_reads: Vec<Vec<[u16; 4]>>,
    /// Per cell, its covered texels (ascending): `cell_texels[cell_start[c]..cell_start[c+1]]`.
    cell_start: Vec<u32>,
    cell_texels: Vec<u32>,
    /// Per tile, the cells with a covered texel in it (ascending).
    tile_cells: Vec<Vec<u32>>,
    /// Per object, the cells whose gather rows its visibility changes (`bounce::object_cells`).
    object_cells: Vec<Vec<u32>>,
}

/// A change's bounced light, computed but not yet current.
pub struct BouncePlan {
    direct_cells: Vec<[f32; 3]>,
    /// The table resolved for the new visibility, when it changed.
    gather: Option<(Arc<ResolvedGather>, Vec<bool>)>,
    /// The bounced light of the new state, per cell.
    pub cells: Arc<Vec<[f32; 3]>>,
    /// Tiles whose bounced light changed (ascending).
    pub dirty_tiles: Vec<u32>,
}

impl LiveBounce {
    /// From the initial state's direct tiles (RGBA, tile order).
    pub fn new(bake: &Bake, direct_tiles: &[&[f32]], visible: &[bool]) -> Option<LiveBounce> {
        let indirect = bake.indirect.as_ref()?;
        let direct = crate::compose::assemble(bake.atlas, direct_tiles);
        let direct_cells = bounce::direct_cells(&indirect.field, &direct);
        let gather = bounce::resolve(indirect, visible);
        let cells = bounce::propagate(indirect, &gather, &direct_cells);
        let (cell_start, cell_texels, tile_cells) = cell_texels(bake, &indirect.field);
        let cell_tiles = cell_tiles(bake, &indirect.field);
        let mut read_cells: Vec<Vec<u32>> = vec![Vec::new(); bake.atlas.tile_count()];
        for (cell, tiles) in cell_tiles.iter().enumerate() {
            for &tile in tiles {
                read_cells[tile as usize].push(cell as u32);
            }
        }
        let texel_reads = texel_reads(bake, &indirect.field, &read_cells);
        Some(LiveBounce {
            texel_reads,
            direct_cells,
            gather: Arc::new(gather),
            visible: visible.to_vec(),
            cells: Arc::new(cells),
            cell_tiles,
            read_cells,
            cell_start,
            cell_texels,
            tile_cells,
            object_cells: bounce::object_cells(indirect, visible.len()),
        })
    }

    /// The bounced light of the current state, per cell.
    pub fn cells(&self) -> &Arc<Vec<[f32; 3]>> {
        &self.cells
    }

    /// What tile `tile`'s texels read of the bounced light.
    pub fn tile_reads(&self, tile: u32) -> TileReads<'_> {
        TileReads {
            tile,
            cells: &self.read_cells[tile as usize],
            texels: &self.texel_reads[tile as usize],
        }
    }

    /// The bounced light after replacing `new_direct` tiles of the direct light `direct`
    /// (every tile's, current), in visibility state `visible`, and the tiles it changes.
    pub fn plan(
        &self,
        bake: &Bake,
        direct: &[Arc<Vec<f32>>],
        new_direct: &[(u32, Arc<Vec<f32>>)],
        visible: &[bool],
    ) -> BouncePlan {
        let Some(indirect) = bake.indirect.as_ref() else {
            return BouncePlan {
                direct_cells: Vec::new(),
                gather: None,
                cells: self.cells.clone(),
                dirty_tiles: Vec::new(),
            };
        };
        let atlas = bake.atlas;
        let mut replaced: Vec<&[f32]> = direct.iter().map(|t| t.as_slice()).collect();
        for (tile, rgba) in new_direct {
            replaced[*tile as usize] = rgba;
        }
        let size = atlas.tile_size as usize;
        let width = atlas.width as usize;
        let direct_value = |texel: usize| {
            let (x, y) = (texel % width, texel / width);
            let tile = atlas.tile_of(x as u32, y as u32) as usize;
            let rgba = replaced[tile];
            let local = ((y % size) * size + x % size) * 4;
            [rgba[local], rgba[local + 1], rgba[local + 2]]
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
        // The table is resolved again only where the visibility changed: the rows of the
        // cells with an entry conditioned on a toggled object.
        let mut rows: Vec<u32> = (0..visible.len())
            .filter(|&object| visible[object] != self.visible[object])
            .flat_map(|object| self.object_cells[object].iter().copied())
            .collect();
        rows.sort_unstable();
        rows.dedup();
        let gather = (visible != self.visible.as_slice()).then(|| {
            let resolved = self.gather.with_rows(indirect, visible, &rows);
            (Arc::new(resolved), visible.to_vec())
        });
        let resolved = gather.as_ref().map_or(&self.gather, |(g, _)| g);
        let cells = bounce::propagate(indirect, resolved, &direct_cells);
        let mut dirty: Vec<u32> = cells
            .iter()
            .zip(self.cells.iter())
            .enumerate()
            .filter(|(_, (new, old))| new.map(f32::to_bits) != old.map(f32::to_bits))
            .flat_map(|(cell, _)| self.cell_tiles[cell].iter().copied())
            .collect();
        dirty.sort_unstable();
        dirty.dedup();
        BouncePlan {
            direct_cells,
            gather,
            cells: Arc::new(cells),
            dirty_tiles: dirty,
        }
    }

    /// Makes a plan current.
    pub fn commit(&mut self, plan: BouncePlan) {
        self.cells = plan.cells;
        self.direct_cells = plan.direct_cells;
        if let Some((gather, visible)) = plan.gather {
            self.gather = gather;
            self.visible = visible;
        }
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

/// Per tile, per texel, the indices into the tile's `read_cells` of the cells its stencil
/// reads with weight > 0 (`NO_READ` elsewhere, and past the atlas's edge).
fn texel_reads(bake: &Bake, field: &CellField, read_cells: &[Vec<u32>]) -> Vec<Vec<[u16; 4]>> {
    let atlas = bake.atlas;
    let size = atlas.tile_size as usize;
    (0..atlas.tile_count() as u32)
        .into_par_iter()
        .map(|tile| {
            let cells = &read_cells[tile as usize];
            let (x0, y0) = atlas.tile_origin(tile);
            (0..size * size)
                .map(|local| {
                    let (x, y) = (x0 as usize + local % size, y0 as usize + local / size);
                    let mut reads = [NO_READ; 4];
                    if x >= atlas.width as usize || y >= atlas.height as usize {
                        return reads;
                    }
                    let stencil = &field.stencils[y * atlas.width as usize + x];
                    for (slot, (cell, &weight)) in reads
                        .iter_mut()
                        .zip(stencil.cells.iter().zip(&stencil.weights))
                    {
                        if weight > 0 {
                            // Every cell a texel reads is in its tile's list, at an index a
                            // tile's few dozen cells keep far below NO_READ.
                            if let Ok(index) = cells.binary_search(cell) {
                                *slot = index.min(NO_READ as usize - 1) as u16;
                            }
                        }
                    }
                    reads
                })
                .collect()
        })
        .collect()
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

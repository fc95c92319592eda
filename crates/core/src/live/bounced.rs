//! Bounced light kept live: the current direct light map, the current bounced light per
//! cell, and which tiles read each cell.
//!
//! A change first recomposites the direct light of its dirty tiles (as without bounces);
//! then the bounced light is propagated again from the new direct light in the new
//! visibility state (`compose::bounce`, every bounce, every cell: a few passes over the
//! gather table resolved for that state, resolved again only when the visibility changes),
//! and every tile that reads a cell whose bounced light changed has new linear values. The
//! passes are recomputed only in the cells that differ from the last exactly propagated
//! state's or read such cells (`changed_passes`), with the bits of whole passes.
//! A change of light factors alone, where the PNG tolerance allows, skips the passes: its
//! bounced light is a sum of per-light vectors (`light_vectors`), within a stated bound of
//! the exact cells, which are then computed only when an EXR (or another exposure's PNG)
//! asks for them (`ExactCells`).
//! Which of those must be looked at, and re-sent, is `png_band`'s business. `plan` computes
//! all of that without touching the current state; `commit` takes it, so a refused or failed
//! change leaves nothing half-applied.

use std::sync::{Arc, OnceLock};

use rayon::prelude::*;

use super::light_vectors::{bound_gamma, LightVector, LightVectors, Summed};
use super::png_band::TileReads;
use super::tile_reads::ReadMap;
use crate::bake::cells::{CellField, NO_CELL};
use crate::bake::indirect::Indirect;
use crate::bake::Bake;
use crate::compose::bounce::{self, Passes, ResolvedGather};
use crate::compose::changed_passes::{self, Readers};

/// The exact bounced light of one state, per cell: known, or propagated on first need from
/// the state's resolved table and direct light (one pass set, shared by every tile of it).
pub struct ExactCells {
    cells: OnceLock<Arc<Vec<[f32; 3]>>>,
    inputs: Option<PassInputs>,
}

/// What the passes of one state start from: its resolved table and its X_0.
type PassInputs = (Arc<ResolvedGather>, Arc<Vec<[f32; 3]>>);

impl ExactCells {
    fn known(cells: Arc<Vec<[f32; 3]>>) -> ExactCells {
        ExactCells {
            cells: OnceLock::from(cells),
            inputs: None,
        }
    }

    fn pending(gather: Arc<ResolvedGather>, direct_cells: Arc<Vec<[f32; 3]>>) -> ExactCells {
        ExactCells {
            cells: OnceLock::new(),
            inputs: Some((gather, direct_cells)),
        }
    }

    /// The cells, propagated now if they were not yet. Tiles read them from rayon's pool (a
    /// whole atlas assembled in parallel), so the passes run outside it: a pool worker
    /// waiting here must not be the one they need.
    pub fn get(&self, indirect: &Indirect) -> &Arc<Vec<[f32; 3]>> {
        self.cells.get_or_init(|| match &self.inputs {
            Some((gather, direct_cells)) => Arc::new(bounce::propagate_outside_pool(
                indirect,
                gather,
                direct_cells,
            )),
            None => Arc::new(Vec::new()),
        })
    }
}

/// The last state whose bounced light was propagated exactly: its passes, its X_0 and its
/// visibility. A later propagated change recomputes only what differs from it
/// (`changed_passes`), however many summed changes came between.
struct ExactBase {
    passes: Passes,
    direct_cells: Arc<Vec<[f32; 3]>>,
    visible: Vec<bool>,
}

/// How a change's bounced light was found.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum BounceMethod {
    /// The gather passes from the new direct light: the exact cells.
    Propagated,
    /// The passes over the direct light's change, kept as the light's vector, and summed.
    NewVector,
    /// Summed from light vectors already kept: no pass.
    Summed,
}

impl BounceMethod {
    /// The name the HTTP API reports the method by (`bounce_method`): `propagated`,
    /// `new_vector` or `summed`.
    pub fn name(self) -> &'static str {
        match self {
            BounceMethod::Propagated => "propagated",
            BounceMethod::NewVector => "new_vector",
            BounceMethod::Summed => "summed",
        }
    }
}

/// What a change does to the light vectors when it is committed.
enum VectorUpdate {
    /// Nothing: the change was summed from vectors already kept.
    None,
    /// A light's first change in this visibility state made its vector.
    Keep(u32, Arc<LightVector>),
    /// Propagated exactly in the same visibility state: the new base.
    Rebase(Arc<Vec<[f32; 3]>>, Vec<[f32; 3]>),
    /// Propagated exactly in another visibility state.
    Switch(Arc<Vec<[f32; 3]>>, Vec<[f32; 3]>),
    /// Summed in another visibility state, met before.
    Restore,
}

impl VectorUpdate {
    /// How the cells of a change making this update were found.
    fn method(&self) -> BounceMethod {
        match self {
            VectorUpdate::None | VectorUpdate::Restore => BounceMethod::Summed,
            VectorUpdate::Keep(..) => BounceMethod::NewVector,
            VectorUpdate::Rebase(..) | VectorUpdate::Switch(..) => BounceMethod::Propagated,
        }
    }
}

/// The gather table resolved for a change's new visibility state, with that state (`None`:
/// the visibility is the current one).
type NewGather = Option<(Arc<ResolvedGather>, Vec<bool>)>;

/// A change's bounced light per cell, before the tiles it changes are known.
struct NewCells {
    /// The bounced light of the new state as served, per cell.
    cells: Arc<Vec<[f32; 3]>>,
    /// Per cell, a bound on |cells − exact cells| (None: `cells` are exact).
    margins: Option<Arc<Vec<f32>>>,
    exact: ExactCells,
    /// The new state as an exact base, when `cells` were propagated.
    exact_base: Option<Arc<ExactBase>>,
    gather: NewGather,
    vectors: VectorUpdate,
}

/// The bounced light of the session's current state, kept with what a change needs to
/// update it: the direct light per cell (X_0), the gather table resolved for the current
/// visibility, the light vectors, and the cell↔tile↔texel maps of who reads what.
pub(crate) struct LiveBounce {
    /// X_0: the current direct light's mean per cell.
    direct_cells: Arc<Vec<[f32; 3]>>,
    /// The gather table resolved for the current visibility state, and that state.
    gather: Arc<ResolvedGather>,
    visible: Vec<bool>,
    /// The bounced light of the current state as served, per cell.
    cells: Arc<Vec<[f32; 3]>>,
    /// The last exactly propagated state: what the next propagated change recomputes only
    /// where it differs.
    exact_base: Arc<ExactBase>,
    /// Per cell, the cells whose gather rows read it.
    readers: Readers,
    /// Per-light vectors of the current visibility state.
    vectors: LightVectors,
    /// Per tile, the cells its texels read and how (shared with the texels of deferred
    /// tiles, which are made from it).
    reads: Arc<ReadMap>,
    /// Per cell, its covered texels (ascending in the atlas) as (tile, index of the texel's
    /// first channel in the tile's RGBA): `cell_texels[cell_start[c]..cell_start[c+1]]`.
    cell_start: Vec<u32>,
    cell_texels: Vec<(u32, u32)>,
    /// Per tile, the cells with a covered texel in it (ascending).
    tile_cells: Vec<Vec<u32>>,
    /// Per object, the cells whose gather rows its visibility changes (`bounce::object_cells`).
    object_cells: Vec<Vec<u32>>,
}

/// A change's bounced light, computed but not yet current.
pub(crate) struct BouncePlan {
    direct_cells: Arc<Vec<[f32; 3]>>,
    /// The table resolved for the new visibility, when it changed.
    gather: Option<(Arc<ResolvedGather>, Vec<bool>)>,
    /// The bounced light of the new state as served, per cell.
    pub cells: Arc<Vec<[f32; 3]>>,
    /// Per cell, a bound on |cells − exact cells| (None: `cells` are exact).
    pub margins: Option<Arc<Vec<f32>>>,
    /// The new state's exact cells (to be computed when `margins` is Some).
    pub exact: Arc<ExactCells>,
    /// The new state as an exact base, when `cells` were propagated.
    exact_base: Option<Arc<ExactBase>>,
    vectors: VectorUpdate,
    /// How `cells` were found (what `Applied::bounce_method` reports).
    pub method: BounceMethod,
    /// Tiles whose bounced light changed (ascending).
    pub dirty_tiles: Vec<u32>,
}

impl LiveBounce {
    /// From the initial state's direct tiles (RGBA, tile order), whose texels sum at most
    /// `direct_terms` terms each, with light factors `factors`.
    pub fn new(
        bake: &Bake,
        direct_tiles: &[&[f32]],
        direct_terms: usize,
        visible: &[bool],
        factors: Vec<[f32; 3]>,
    ) -> Option<LiveBounce> {
        let indirect = bake.indirect.as_ref()?;
        let direct = crate::compose::assemble(bake.atlas, direct_tiles);
        let direct_cells = bounce::direct_cells(&indirect.field, &direct);
        let gather = Arc::new(bounce::resolve(indirect, visible));
        let passes = bounce::propagate_passes(indirect, &gather, &direct_cells);
        let cells = passes.total.clone();
        // A resolved row is never longer than the cell's whole row.
        let longest_row = (0..indirect.field.cell_count())
            .map(|cell| indirect.cell_entries(cell).len())
            .max()
            .unwrap_or(0);
        let gamma = bound_gamma(indirect.bounces, longest_row, direct_terms);
        let (cell_start, cell_texels, tile_cells) = cell_texels(bake, &indirect.field);
        let reads = Arc::new(ReadMap::new(bake.atlas, &indirect.field));
        let direct_cells = Arc::new(direct_cells);
        Some(LiveBounce {
            reads,
            exact_base: Arc::new(ExactBase {
                passes,
                direct_cells: direct_cells.clone(),
                visible: visible.to_vec(),
            }),
            readers: Readers::new(indirect),
            direct_cells,
            gather: gather.clone(),
            visible: visible.to_vec(),
            vectors: LightVectors::new(gamma, cells.clone(), factors, gather.clone()),
            cells,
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
        self.reads.tile_reads(tile)
    }

    /// Every tile's reads of the bounced light.
    pub fn reads(&self) -> &Arc<ReadMap> {
        &self.reads
    }

    /// The bounced light of the direct light `direct` (every tile's, after the change, which
    /// recomposited `new_direct`), in visibility state `visible` with light factors `factors`
    /// (now `factors_before`), and the tiles it changes. With `approximate`, a change of
    /// light factors alone may be served from the light vectors (within `margins`).
    #[allow(clippy::too_many_arguments)]
    pub fn plan(
        &self,
        bake: &Bake,
        direct: &[Arc<Vec<f32>>],
        new_direct: &[(u32, Arc<Vec<f32>>)],
        visible: &[bool],
        factors_before: &[[f32; 3]],
        factors: &[[f32; 3]],
        approximate: bool,
    ) -> BouncePlan {
        let Some(indirect) = bake.indirect.as_ref() else {
            return self.unchanged();
        };
        let direct_cells = Arc::new(self.direct_cells_after(indirect, direct, new_direct));
        let same_visibility = visible == self.visible.as_slice();
        let summed = match (approximate, same_visibility) {
            (false, _) => None,
            (true, true) => self
                .sum(indirect, factors_before, factors, &direct_cells)
                .map(|(summed, update)| (summed, None, update)),
            // A visibility state met before: its base and vectors.
            (true, false) => self
                .vectors
                .sum_visited(visible, factors)
                .map(|(summed, gather)| {
                    (
                        summed,
                        Some((gather, visible.to_vec())),
                        VectorUpdate::Restore,
                    )
                }),
        };
        let new = match summed {
            Some((summed, gather, update)) => {
                self.summed_cells(summed, gather, update, &direct_cells)
            }
            None => {
                self.propagated_cells(indirect, visible, same_visibility, factors, &direct_cells)
            }
        };
        let dirty = self.dirty_tiles(&new.cells);
        let method = new.vectors.method();
        BouncePlan {
            direct_cells,
            gather: new.gather,
            cells: new.cells,
            margins: new.margins,
            exact: Arc::new(new.exact),
            exact_base: new.exact_base,
            vectors: new.vectors,
            method,
            dirty_tiles: dirty,
        }
    }

    /// The plan of a bake without bounced light: everything stays as it is.
    fn unchanged(&self) -> BouncePlan {
        BouncePlan {
            direct_cells: self.direct_cells.clone(),
            gather: None,
            cells: self.cells.clone(),
            margins: None,
            exact: Arc::new(ExactCells::known(self.cells.clone())),
            exact_base: None,
            vectors: VectorUpdate::None,
            method: BounceMethod::Propagated,
            dirty_tiles: Vec::new(),
        }
    }

    /// The new cells as `summed` from the light vectors (in the new visibility's table
    /// `gather`, if it changed), their exact values left pending.
    fn summed_cells(
        &self,
        summed: Summed,
        gather: NewGather,
        update: VectorUpdate,
        direct_cells: &Arc<Vec<[f32; 3]>>,
    ) -> NewCells {
        let resolved = gather.as_ref().map_or(&self.gather, |(g, _)| g);
        let exact = ExactCells::pending(resolved.clone(), direct_cells.clone());
        let margins = Some(summed.margins);
        NewCells {
            cells: summed.cells,
            margins,
            exact,
            exact_base: None,
            gather,
            vectors: update,
        }
    }

    /// The new cells propagated exactly from `direct_cells` in visibility state `visible`
    /// with light factors `factors`: the new base of the light vectors.
    fn propagated_cells(
        &self,
        indirect: &Indirect,
        visible: &[bool],
        same_visibility: bool,
        factors: &[[f32; 3]],
        direct_cells: &Arc<Vec<[f32; 3]>>,
    ) -> NewCells {
        // The table is resolved again only where the visibility changed: the rows of
        // the cells with an entry conditioned on a toggled object.
        let gather = (!same_visibility).then(|| {
            let rows = self.rows_toggled(&self.visible, visible);
            let resolved = self.gather.with_rows(indirect, visible, &rows);
            (Arc::new(resolved), visible.to_vec())
        });
        let resolved = gather.as_ref().map_or(&self.gather, |(g, _)| g);
        // Only where X_0 or a row differs from the last exact state's, and what reads those
        // cells, bounce by bounce.
        let base = &self.exact_base;
        let base_rows = self.rows_toggled(&base.visible, visible);
        let passes = changed_passes::propagate_changed(
            indirect,
            resolved,
            direct_cells,
            &base.passes,
            &base.direct_cells,
            &base_rows,
            &self.readers,
        );
        let cells = passes.total.clone();
        let update = if same_visibility {
            VectorUpdate::Rebase(cells.clone(), factors.to_vec())
        } else {
            VectorUpdate::Switch(cells.clone(), factors.to_vec())
        };
        let exact = ExactCells::known(cells.clone());
        NewCells {
            cells,
            margins: None,
            exact,
            exact_base: Some(Arc::new(ExactBase {
                passes,
                direct_cells: direct_cells.clone(),
                visible: visible.to_vec(),
            })),
            gather,
            vectors: update,
        }
    }

    /// The cells whose gather rows resolve differently in visibility `to` than in `from`:
    /// those with an entry conditioned on an object that differs (ascending).
    fn rows_toggled(&self, from: &[bool], to: &[bool]) -> Vec<u32> {
        let mut rows: Vec<u32> = (0..to.len())
            .filter(|&object| to[object] != from[object])
            .flat_map(|object| self.object_cells[object].iter().copied())
            .collect();
        rows.sort_unstable();
        rows.dedup();
        rows
    }

    /// The tiles that the new `cells` change, ascending.
    fn dirty_tiles(&self, cells: &[[f32; 3]]) -> Vec<u32> {
        // The cells whose bounced light changed (bit for bit), then every tile that reads
        // one: with bounced light nearly every cell moves, so a tile's first cell mostly
        // settles it.
        let changed: Vec<bool> = cells
            .iter()
            .zip(self.cells.iter())
            .map(|(new, old)| new.map(f32::to_bits) != old.map(f32::to_bits))
            .collect();
        (0..self.reads.tile_count() as u32)
            .filter(|&tile| {
                self.reads
                    .read_cells(tile)
                    .iter()
                    .any(|&cell| changed[cell as usize])
            })
            .collect()
    }

    /// X_0 of the direct light `direct` (every tile's), which differs from the current one
    /// in the `new_direct` tiles.
    fn direct_cells_after(
        &self,
        indirect: &Indirect,
        direct: &[Arc<Vec<f32>>],
        new_direct: &[(u32, Arc<Vec<f32>>)],
    ) -> Vec<[f32; 3]> {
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
                let direct_value = |at: usize| {
                    let (tile, first) = self.cell_texels[at];
                    let rgba = &direct[tile as usize];
                    let first = first as usize;
                    [rgba[first], rgba[first + 1], rgba[first + 2]]
                };
                (cell, indirect.field.cell_mean(range, direct_value))
            })
            .collect();
        let mut direct_cells = (*self.direct_cells).clone();
        for (cell, value) in means {
            direct_cells[cell as usize] = value;
        }
        direct_cells
    }

    /// The bounced light of a change of light factors alone (from `factors_before` to
    /// `factors`, direct light now `direct_cells`) from the light vectors: summed from those
    /// kept, or, for the first change of one light here, from its new vector (one set of
    /// passes over ΔX_0). None when neither serves.
    fn sum(
        &self,
        indirect: &Indirect,
        factors_before: &[[f32; 3]],
        factors: &[[f32; 3]],
        direct_cells: &[[f32; 3]],
    ) -> Option<(Summed, VectorUpdate)> {
        if let Some(summed) = self.vectors.sum(factors) {
            return Some((summed, VectorUpdate::None));
        }
        let mut changed = (0..factors.len()).filter(|&l| factors[l] != factors_before[l]);
        let light = changed.next()?;
        if changed.next().is_some() {
            return None;
        }
        let delta: [f32; 3] =
            std::array::from_fn(|channel| factors[light][channel] - factors_before[light][channel]);
        // ΔX_0 = X_0' − X_0; V = P_E(ΔX_0).
        let change_direct: Vec<[f32; 3]> = direct_cells
            .iter()
            .zip(self.direct_cells.iter())
            .map(|(new, old)| std::array::from_fn(|channel| new[channel] - old[channel]))
            .collect();
        let change = bounce::propagate(indirect, &self.gather, &change_direct);
        let (vector, summed) =
            self.vectors
                .sum_with_new(factors, light as u32, delta, change, &self.cells)?;
        Some((summed, VectorUpdate::Keep(light as u32, vector)))
    }

    /// Makes a plan current.
    pub fn commit(&mut self, plan: BouncePlan) {
        self.cells = plan.cells;
        self.direct_cells = plan.direct_cells;
        if let Some(base) = plan.exact_base {
            self.exact_base = base;
        }
        match plan.vectors {
            VectorUpdate::None => {}
            VectorUpdate::Keep(light, vector) => self.vectors.keep(light, vector),
            VectorUpdate::Rebase(base, factors) => self.vectors.rebase(base, factors),
            VectorUpdate::Switch(base, factors) => {
                if let Some((gather, visible)) = &plan.gather {
                    let gather = gather.clone();
                    self.vectors
                        .switch(&self.visible, visible, base, factors, gather);
                }
            }
            VectorUpdate::Restore => {
                if let Some((gather, visible)) = &plan.gather {
                    self.vectors.restore(&self.visible, visible, gather.clone());
                }
            }
        }
        if let Some((gather, visible)) = plan.gather {
            self.gather = gather;
            self.visible = visible;
        }
    }
}

/// Every cell's covered texels, ascending, as (offsets, (tile, first channel in the tile));
/// and every tile's cells.
type CellTexels = (Vec<u32>, Vec<(u32, u32)>, Vec<Vec<u32>>);

/// Every cell's covered texels and every tile's cells (`CellTexels`).
fn cell_texels(bake: &Bake, field: &CellField) -> CellTexels {
    let atlas = bake.atlas;
    let (width, size) = (atlas.width as usize, atlas.tile_size as usize);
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
    let mut texels = vec![(0u32, 0u32); start.last().copied().unwrap_or(0) as usize];
    let mut tile_cells: Vec<Vec<u32>> = vec![Vec::new(); atlas.tile_count()];
    for (texel, &cell) in field.texel_cell.iter().enumerate() {
        if cell == NO_CELL {
            continue;
        }
        let (x, y) = (texel % width, texel / width);
        let tile = atlas.tile_of(x as u32, y as u32);
        let first = (((y % size) * size + x % size) * 4) as u32;
        texels[next[cell as usize] as usize] = (tile, first);
        next[cell as usize] += 1;
        tile_cells[tile as usize].push(cell);
    }
    tile_cells.par_iter_mut().for_each(|cells| {
        cells.sort_unstable();
        cells.dedup();
    });
    (start, texels, tile_cells)
}

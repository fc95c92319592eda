//! Bounced light of a state: the bake's gather table run N bounces from the direct light.
//!
//! With X_0(c) the direct light map's mean over cell c, each bounce is
//! X_{k+1}(c) = 1/M Σ_{e ∈ entries(c)} h_E(e) · n_e · ρ(s_e) ⊙ X_k(s_e), where h_E(e) is 1
//! when entry e's condition holds in visibility state E, else 0, n_e its ray count and s_e
//! its source cell. The bounced light is I = Σ_{k=1..N} X_k, per cell; a texel reads it
//! through its stencil and adds it to its direct light (hidden texels stay masked).

use std::sync::Arc;

use rayon::prelude::*;

use crate::bake::cells::{CellField, Stencil};
use crate::bake::indirect::Indirect;
use crate::lightmap::LightMap;
use crate::scene::AtlasSpec;

/// One cell's entries that hold: (source cell, ray count).
type GatherRow = Arc<[(u32, f32)]>;

/// The gather table resolved for one visibility state E: per cell, the entries whose
/// condition holds, as (source cell, ray count). Entries that do not hold add exactly +0 to a
/// bounce's sum, so leaving them out changes no bit; a state's passes then read 8 bytes an
/// entry and no condition. Built once per visibility state (`resolve`), read by every pass.
#[derive(Clone, Debug, Default)]
pub struct ResolvedGather {
    /// Per cell, its entries that hold: (source cell, ray count). A row is shared between
    /// the states it is the same in, so re-resolving a few cells copies no other row.
    rows: Vec<GatherRow>,
}

impl ResolvedGather {
    /// Entries that hold in this state.
    pub fn len(&self) -> usize {
        self.rows.iter().map(|row| row.len()).sum()
    }

    /// Whether no entry holds in this state.
    pub fn is_empty(&self) -> bool {
        self.rows.iter().all(|row| row.is_empty())
    }

    /// This table with the rows of `cells` resolved again for `visible` (the other rows are
    /// taken as they are: their conditions do not tell the two states apart).
    pub fn with_rows(
        &self,
        indirect: &Indirect,
        visible: &[bool],
        cells: &[u32],
    ) -> ResolvedGather {
        let holds = holding(indirect, visible);
        let mut rows = self.rows.clone();
        let fresh: Vec<(u32, GatherRow)> = cells
            .par_iter()
            .map(|&cell| (cell, resolve_row(indirect, &holds, cell as usize)))
            .collect();
        for (cell, row) in fresh {
            rows[cell as usize] = row;
        }
        ResolvedGather { rows }
    }
}

/// Whether each condition of `indirect` holds in `visible`.
fn holding(indirect: &Indirect, visible: &[bool]) -> Vec<bool> {
    indirect
        .conditions
        .iter()
        .map(|condition| condition.holds(visible))
        .collect()
}

fn resolve_row(indirect: &Indirect, holds: &[bool], cell: usize) -> GatherRow {
    indirect
        .cell_entries(cell)
        .iter()
        .filter(|entry| holds[entry.condition as usize])
        .map(|entry| (entry.source, entry.count as f32))
        .collect()
}

/// The entries of `indirect` whose condition holds in `visible`, in table order.
pub fn resolve(indirect: &Indirect, visible: &[bool]) -> ResolvedGather {
    let holds = holding(indirect, visible);
    let rows = (0..indirect.field.cell_count())
        .into_par_iter()
        .with_min_len(256)
        .map(|cell| resolve_row(indirect, &holds, cell))
        .collect();
    ResolvedGather { rows }
}

/// Per object, the cells with an entry whose condition names it (ascending): the rows a
/// toggle of that object resolves differently.
pub fn object_cells(indirect: &Indirect, objects: usize) -> Vec<Vec<u32>> {
    let mut cells: Vec<Vec<u32>> = vec![Vec::new(); objects];
    for cell in 0..indirect.field.cell_count() {
        for entry in indirect.cell_entries(cell) {
            let condition = &indirect.conditions[entry.condition as usize];
            for &object in condition.present.iter().chain(&condition.absent) {
                let list = &mut cells[object as usize];
                if list.last() != Some(&(cell as u32)) {
                    list.push(cell as u32);
                }
            }
        }
    }
    cells
}

/// X_0: each cell's mean of the direct light map's RGB.
pub fn direct_cells(field: &CellField, direct: &LightMap) -> Vec<[f32; 3]> {
    field.cell_means(|texel| {
        let i = texel * 4;
        [direct.rgba[i], direct.rgba[i + 1], direct.rgba[i + 2]]
    })
}

/// I = Σ_{k=1..N} X_k per cell, from X_0 = `direct`, through the state's resolved table
/// (the passes on rayon's pool).
pub fn propagate(
    indirect: &Indirect,
    gather: &ResolvedGather,
    direct: &[[f32; 3]],
) -> Vec<[f32; 3]> {
    Arc::unwrap_or_clone(propagate_on(indirect, gather, direct, Workers::Pool).total)
}

/// `propagate`, keeping every bounce's X_k beside their sum (for `changed_passes`).
pub fn propagate_passes(
    indirect: &Indirect,
    gather: &ResolvedGather,
    direct: &[[f32; 3]],
) -> Passes {
    propagate_on(indirect, gather, direct, Workers::Pool)
}

/// `propagate` on threads of its own, not rayon's pool, with the same bits: for a caller that
/// may hold a lock rayon's workers could be waiting on (a value computed once on first read,
/// which pool tasks read too), where handing the passes to the pool would deadlock.
pub fn propagate_outside_pool(
    indirect: &Indirect,
    gather: &ResolvedGather,
    direct: &[[f32; 3]],
) -> Vec<[f32; 3]> {
    Arc::unwrap_or_clone(propagate_on(indirect, gather, direct, Workers::Scoped).total)
}

/// One state's passes: X_1 … X_N per cell, and I = Σ_k X_k summed in bounce order.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Passes {
    /// X_k for k = 1..=N.
    pub bounces: Vec<Vec<[f32; 3]>>,
    /// I, per cell: ((0 + X_1) + X_2) + … in f32 (shared with the cells served from it).
    pub total: Arc<Vec<[f32; 3]>>,
}

/// Who runs a pass's cells.
#[derive(Clone, Copy)]
enum Workers {
    Pool,
    Scoped,
}

/// ρ ⊙ X_k per cell, padded to 4 lanes (one load per entry).
pub(crate) fn reflected(indirect: &Indirect, previous: &[[f32; 3]]) -> Vec<[f32; 4]> {
    previous
        .iter()
        .zip(&indirect.cell_albedo)
        .map(|(x, rho)| [x[0] * rho[0], x[1] * rho[1], x[2] * rho[2], 0.0])
        .collect()
}

/// X_{k+1}(c) = 1/M Σ_e n_e · (ρ ⊙ X_k)(s_e), the cell's sum in row order: the one
/// arithmetic every pass (whole or of changed cells) uses, so their bits agree.
#[inline]
pub(crate) fn gathered_cell(
    gather: &ResolvedGather,
    reflected: &[[f32; 4]],
    inverse_samples: f32,
    cell: usize,
) -> [f32; 3] {
    let mut sum = [0.0f32; 4];
    for &(source, weight) in gather.rows[cell].iter() {
        let y = reflected[source as usize];
        for lane in 0..4 {
            sum[lane] += weight * y[lane];
        }
    }
    [sum[0], sum[1], sum[2]].map(|s| s * inverse_samples)
}

/// I = Σ_k X_k accumulated as `propagate` does: from +0, bounce by bounce.
pub(crate) fn summed<'a>(bounces: impl Iterator<Item = &'a [f32; 3]>) -> [f32; 3] {
    let mut total = [0.0f32; 3];
    for x in bounces {
        total[0] += x[0];
        total[1] += x[1];
        total[2] += x[2];
    }
    total
}

fn propagate_on(
    indirect: &Indirect,
    gather: &ResolvedGather,
    direct: &[[f32; 3]],
    workers: Workers,
) -> Passes {
    let cells = indirect.field.cell_count();
    let mut bounces: Vec<Vec<[f32; 3]>> = Vec::with_capacity(indirect.bounces as usize);
    let inverse_samples = 1.0 / indirect.samples_per_cell.max(1) as f32;
    for _ in 0..indirect.bounces {
        let previous = bounces.last().map_or(direct, |x| x.as_slice());
        let reflected = reflected(indirect, previous);
        let gathered = |cell: usize| gathered_cell(gather, &reflected, inverse_samples, cell);
        let next: Vec<[f32; 3]> = match workers {
            Workers::Pool => (0..cells)
                .into_par_iter()
                .with_min_len(256)
                .map(gathered)
                .collect(),
            Workers::Scoped => scoped_map(cells, &gathered),
        };
        bounces.push(next);
    }
    let total = (0..cells)
        .map(|cell| summed(bounces.iter().map(|x| &x[cell])))
        .collect();
    Passes {
        bounces,
        total: Arc::new(total),
    }
}

/// `value(i)` for i in 0..count, in order, on as many scoped threads as the machine has cores.
fn scoped_map(count: usize, value: &(dyn Fn(usize) -> [f32; 3] + Sync)) -> Vec<[f32; 3]> {
    let threads = std::thread::available_parallelism().map_or(1, |n| n.get());
    let chunk = count.div_ceil(threads.max(1)).max(1);
    std::thread::scope(|scope| {
        let parts: Vec<_> = (0..count)
            .step_by(chunk)
            .map(|start| {
                let end = (start + chunk).min(count);
                scope.spawn(move || (start..end).map(value).collect::<Vec<_>>())
            })
            .collect();
        parts
            .into_iter()
            .flat_map(|part| {
                part.join()
                    .unwrap_or_else(|panic| std::panic::resume_unwind(panic))
            })
            .collect()
    })
}

/// The bounced light of a state per cell, from its direct light map.
pub fn bounced_cells(indirect: &Indirect, direct: &LightMap, visible: &[bool]) -> Vec<[f32; 3]> {
    propagate(
        indirect,
        &resolve(indirect, visible),
        &direct_cells(&indirect.field, direct),
    )
}

/// Tile `tile` of `atlas` with the per-cell bounced light added to its direct light `direct`
/// (RGBA, tile order) at every visible texel (alpha > 0), as `add_bounced` does for the atlas.
pub fn add_bounced_to_tile(
    atlas: AtlasSpec,
    field: &CellField,
    cells: &[[f32; 3]],
    tile: u32,
    direct: &[f32],
) -> Vec<f32> {
    let size = atlas.tile_size as usize;
    let (x0, y0) = atlas.tile_origin(tile);
    let (x0, y0, width) = (x0 as usize, y0 as usize, atlas.width as usize);
    let mut rgba = direct.to_vec();
    // Row by row: the texels of a tile row inside the atlas, and their stencils.
    let columns = size.min(width.saturating_sub(x0));
    for (row, texels) in rgba.chunks_exact_mut(4 * size).enumerate() {
        let y = y0 + row;
        if y >= atlas.height as usize {
            break;
        }
        let stencils = &field.stencils[y * width + x0..y * width + x0 + columns];
        for (texel, stencil) in texels.chunks_exact_mut(4).zip(stencils) {
            add_read(texel, stencil, cells);
        }
    }
    rgba
}

/// Adds the per-cell bounced light to every visible texel of `map` (alpha > 0).
pub fn add_bounced(field: &CellField, cells: &[[f32; 3]], map: &mut LightMap) {
    map.rgba
        .par_chunks_exact_mut(4)
        .zip(field.stencils.par_iter())
        .for_each(|(texel, stencil)| add_read(texel, stencil, cells));
}

/// Adds what `stencil` reads of `cells` to `texel` (RGBA), if it is visible (alpha > 0).
#[inline]
fn add_read(texel: &mut [f32], stencil: &Stencil, cells: &[[f32; 3]]) {
    if texel[3] == 0.0 {
        return;
    }
    let bounced = stencil.read(cells);
    texel[0] += bounced[0];
    texel[1] += bounced[1];
    texel[2] += bounced[2];
}

/// The share of a state's first-bounce energy that bounce rays meeting no cell lose:
/// L / (L + G), with G = Σ_c |c| Σ_{e holding} n_e ρ(s_e)·X_0(s_e) over the entries that
/// hold in `visible` and L = Σ_lost |c| ρ(y)·E_0(y) over the `lost` rays (E_0 the direct
/// light at the texel under the hit, 0 off every chart), each summed over R, G and B and
/// weighted by the size |c| of the cell the ray left (so a cell counts as its surface does).
pub fn lost_energy_share(
    indirect: &Indirect,
    direct: &LightMap,
    visible: &[bool],
    lost: &[crate::bake::indirect::LostHit],
) -> f64 {
    let field = &indirect.field;
    let mut size = vec![0u32; field.cell_count()];
    for &cell in &field.texel_cell {
        if cell != crate::bake::cells::NO_CELL {
            size[cell as usize] += 1;
        }
    }
    // A back cell's rays leave the surface its front cell covers.
    for (back, &front) in field.back_of.iter().enumerate() {
        size[field.front_count() + back] = size[front as usize];
    }
    let level = direct_cells(field, direct);
    let gathered = resolve(indirect, visible);
    let energy = |albedo: [f32; 3], light: [f32; 3]| -> f64 {
        (0..3).map(|k| albedo[k] as f64 * light[k] as f64).sum()
    };
    let landed: f64 = gathered
        .rows
        .iter()
        .enumerate()
        .map(|(cell, row)| {
            let weight = size[cell] as f64;
            row.iter()
                .map(|&(source, count)| {
                    count as f64
                        * energy(
                            indirect.cell_albedo[source as usize],
                            level[source as usize],
                        )
                })
                .sum::<f64>()
                * weight
        })
        .sum();
    let lost: f64 = lost
        .iter()
        .map(|hit| {
            let texel = hit.texel as usize;
            let light = if hit.texel == crate::bake::raster::NO_TEXEL {
                [0.0; 3]
            } else {
                [
                    direct.rgba[texel * 4],
                    direct.rgba[texel * 4 + 1],
                    direct.rgba[texel * 4 + 2],
                ]
            };
            size.get(hit.cell as usize).copied().unwrap_or(0) as f64 * energy(hit.albedo, light)
        })
        .fold(0.0, |sum, energy| sum + energy);
    if landed + lost > 0.0 {
        lost / (landed + lost)
    } else {
        0.0
    }
}

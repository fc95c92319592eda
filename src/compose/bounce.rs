//! Bounced light of a state: the bake's gather table run N bounces from the direct light.
//!
//! With X_0(c) the direct light map's mean over cell c, each bounce is
//! X_{k+1}(c) = 1/M Σ_{e ∈ entries(c)} h_E(e) · n_e · ρ(s_e) ⊙ X_k(s_e), where h_E(e) is 1
//! when entry e's condition holds in visibility state E, else 0, n_e its ray count and s_e
//! its source cell. The bounced light is I = Σ_{k=1..N} X_k, per cell; a texel reads it
//! through its stencil and adds it to its direct light (hidden texels stay masked).

use rayon::prelude::*;

use crate::bake::cells::CellField;
use crate::bake::indirect::Indirect;
use crate::lightmap::LightMap;

/// h_E per condition: 1.0 where it holds in `visible`, else 0.0.
pub fn condition_mask(indirect: &Indirect, visible: &[bool]) -> Vec<f32> {
    indirect
        .conditions
        .iter()
        .map(|condition| condition.holds(visible) as u32 as f32)
        .collect()
}

/// X_0: each cell's mean of the direct light map's RGB.
pub fn direct_cells(field: &CellField, direct: &LightMap) -> Vec<[f32; 3]> {
    field.cell_means(|texel| {
        let i = texel * 4;
        [direct.rgba[i], direct.rgba[i + 1], direct.rgba[i + 2]]
    })
}

/// I = Σ_{k=1..N} X_k per cell, from X_0 = `direct`.
pub fn propagate(indirect: &Indirect, mask: &[f32], direct: &[[f32; 3]]) -> Vec<[f32; 3]> {
    let cells = indirect.field.cell_count();
    let mut total = vec![[0.0f32; 3]; cells];
    let mut previous = direct.to_vec();
    let inverse_samples = 1.0 / indirect.samples_per_cell.max(1) as f32;
    for _ in 0..indirect.bounces {
        // ρ ⊙ X_k once per cell, then every entry reads it.
        let reflected: Vec<[f32; 3]> = previous
            .iter()
            .zip(&indirect.cell_albedo)
            .map(|(x, rho)| [x[0] * rho[0], x[1] * rho[1], x[2] * rho[2]])
            .collect();
        let next: Vec<[f32; 3]> = (0..cells)
            .into_par_iter()
            .with_min_len(256)
            .map(|cell| {
                let mut sum = [0.0f32; 3];
                for entry in indirect.cell_entries(cell) {
                    let weight = mask[entry.condition as usize] * entry.count as f32;
                    let y = reflected[entry.source as usize];
                    sum[0] += weight * y[0];
                    sum[1] += weight * y[1];
                    sum[2] += weight * y[2];
                }
                sum.map(|s| s * inverse_samples)
            })
            .collect();
        for (t, n) in total.iter_mut().zip(&next) {
            t[0] += n[0];
            t[1] += n[1];
            t[2] += n[2];
        }
        previous = next;
    }
    total
}

/// The bounced light of a state per cell, from its direct light map.
pub fn bounced_cells(indirect: &Indirect, direct: &LightMap, visible: &[bool]) -> Vec<[f32; 3]> {
    let mask = condition_mask(indirect, visible);
    propagate(indirect, &mask, &direct_cells(&indirect.field, direct))
}

/// Adds the per-cell bounced light to every visible texel of `map` (alpha > 0).
pub fn add_bounced(field: &CellField, cells: &[[f32; 3]], map: &mut LightMap) {
    map.rgba
        .par_chunks_exact_mut(4)
        .zip(field.stencils.par_iter())
        .for_each(|(texel, stencil)| {
            if texel[3] == 0.0 {
                return;
            }
            let bounced = stencil.read(cells);
            texel[0] += bounced[0];
            texel[1] += bounced[1];
            texel[2] += bounced[2];
        });
}

//! The indirect axis of the evaluation: how many bounces, at what bake time, memory and
//! error, and where bounced light lies.
//!
//! Every bounce count N of the plan's sweep is baked in full (timed) and its initial state is
//! composed and compared with one reference: a rebake of that state with twice the plan's
//! most bounces, cells half as wide with four times the bounce rays, and the references' seed. The service's bake
//! also yields a heat map of each texel's bounced share, (E − E_direct) / E.
//!
//! Object toggles are exact for every bounce (docs/architecture.md): their error against the
//! same-samples rebake is the per-state "exact" error the ways-to-a-state runs already
//! measure with bounced light included; this module adds the error bounced light itself
//! carries (noise and the cell approximation) against a finer reference.

use std::path::Path;

use anyhow::Result;
use serde::{Deserialize, Serialize};

use super::heatmap;
use super::metrics::{self, ErrorStats};
use super::plan::Plan;
use relight_core::bake::{self, Bake, BakeOptions};
use relight_core::cache::{term_weights, Model, TileIndex};
use relight_core::compose;
use relight_core::scene::Scene;
use relight_core::state::LightingState;

/// One bounce count of the sweep.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct BounceRow {
    pub bounces: u32,
    pub bake_seconds: f64,
    /// Direct light's term data and bounced light's cells and table, bytes.
    pub direct_bytes: u64,
    pub indirect_bytes: u64,
    /// The initial state against the many-bounce reference.
    pub error: ErrorStats,
    /// Mean over lit texels of the bounced share of their light, (E − E_direct) / E.
    pub mean_bounced_share: f64,
}

/// The sweep's reference: twice the plan's most bounces, cells half as wide with 4× the rays
/// each, the references' sample counts and seed. Its difference from a bake is what too few
/// bounces, the noise and the cell size cost together.
pub fn reference_options(plan: &Plan) -> BakeOptions {
    BakeOptions {
        bounces: (plan.sweep_bounces.iter().copied().max().unwrap_or(0).max(1) * 2).min(16),
        indirect_samples: (plan.bake.indirect_samples * 4).min(16384),
        indirect_cell: (plan.bake.indirect_cell / 2).max(1),
        ..plan.state_reference.clone()
    }
}

/// Bakes every bounce count of the sweep and compares it with the reference.
pub fn bounce_sweep(scene: &Scene, plan: &Plan, step: &mut dyn FnMut(&str)) -> Vec<BounceRow> {
    let initial = LightingState::initial(scene.lights.len(), scene.objects.len());
    step("bounced light: the many-bounce reference");
    let reference = bake::rebake(scene, &reference_options(plan), &initial);
    plan.sweep_bounces
        .iter()
        .map(|&bounces| {
            step(&format!("bounced light: bake with {bounces} bounces"));
            let options = BakeOptions {
                bounces,
                ..plan.bake.clone()
            };
            let started = std::time::Instant::now();
            let baked = bake::bake(scene, &options, &|_| {});
            let bake_seconds = started.elapsed().as_secs_f64();
            let (total, direct) = total_and_direct(&baked, &initial);
            BounceRow {
                bounces,
                bake_seconds,
                direct_bytes: baked.data.len() as u64 * 4,
                indirect_bytes: baked.indirect.as_ref().map_or(0, |i| i.data_bytes()),
                error: metrics::compare(&reference, &total),
                mean_bounced_share: mean_share(&bounced_share(&total, &direct)),
            }
        })
        .collect()
}

/// A state's light map and its direct part alone.
fn total_and_direct(
    baked: &Bake,
    state: &LightingState,
) -> (
    relight_core::lightmap::LightMap,
    relight_core::lightmap::LightMap,
) {
    let index = TileIndex::new(baked);
    let total = compose::compose_state(baked, &index, state, Model::Exact);
    let weights = term_weights(baked, state, Model::Exact);
    let direct = compose::compose_atlas(baked, &index, &weights, &state.visible);
    (total, direct)
}

/// Per texel, (E − E_direct) / E on the brightest channel (NaN where E is 0).
fn bounced_share(
    total: &relight_core::lightmap::LightMap,
    direct: &relight_core::lightmap::LightMap,
) -> Vec<f32> {
    total
        .rgba
        .chunks_exact(4)
        .zip(direct.rgba.chunks_exact(4))
        .map(|(t, d)| {
            let all = t[0].max(t[1]).max(t[2]);
            let direct = d[0].max(d[1]).max(d[2]);
            if all > 0.0 {
                ((all - direct) / all).clamp(0.0, 1.0)
            } else {
                f32::NAN
            }
        })
        .collect()
}

fn mean_share(shares: &[f32]) -> f64 {
    let lit: Vec<f64> = shares
        .iter()
        .filter(|s| s.is_finite())
        .map(|&s| s as f64)
        .collect();
    lit.iter().sum::<f64>() / lit.len().max(1) as f64
}

/// Writes `bounced_share.png`: each texel's bounced share of its light on a linear ramp from
/// 0 (black) to 1 (pale yellow); texels with no surface or no light grey. Returns the file name.
pub fn write_share_map(out: &Path, baked: &Bake) -> Result<String> {
    let initial = LightingState::initial(baked.lights.len(), baked.objects.len());
    let (total, direct) = total_and_direct(baked, &initial);
    let shares = bounced_share(&total, &direct);
    let rgb: Vec<u8> = baked
        .texel_mesh
        .iter()
        .zip(&shares)
        .flat_map(|(&mesh, &share)| {
            if mesh == u32::MAX || !share.is_finite() {
                heatmap::EMPTY_COLOUR
            } else {
                heatmap::ramp(share)
            }
        })
        .collect();
    let name = "bounced_share.png";
    super::charts::write_rgb_png(&out.join(name), total.width, total.height, &rgb)?;
    Ok(name.to_string())
}

//! The four experiments, each returning plain rows (`report` writes them out):
//!
//! 1. `bake_quality`: full bakes over area-light × sub-texel sample counts, timed, against a
//!    converged rebake of the initial state.
//! 2. `ways_to_a_state`: per random state, the service's dirty-tile recomposite (a real
//!    `live::Session`, exact and poster's model), a whole-atlas recomposite, and rebakes at
//!    several sample counts, timed, against a converged rebake of that state and against a
//!    rebake with the bake's own samples.
//! 3. `pruning`: bakes pruned at several thresholds against the unpruned exact compose.
//! 4. `failure_state`: the state where the poster's model is furthest from rebake.

use std::path::Path;
use std::time::Instant;

use anyhow::{Context, Result};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::cycles;
use super::metrics::{compare, ErrorStats};
use super::plan::Plan;
use super::states::{changes_between, EvalState};
use relight_core::bake::{self, Bake, BakeOptions};
use relight_core::cache::weights::light_factors;
use relight_core::cache::{Model, TileIndex};
use relight_core::compose;
use relight_core::encode;
use relight_core::lightmap::LightMap;
use relight_core::live::Session;
use relight_core::scene::Scene;
use relight_core::state::LightingState;

/// Seconds a closure takes, and its result.
pub fn timed<T>(f: impl FnOnce() -> T) -> (f64, T) {
    let started = Instant::now();
    let value = f();
    (started.elapsed().as_secs_f64(), value)
}

/// min, median, mean and max of some values (all 0 for none).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Spread {
    pub min: f64,
    pub median: f64,
    pub mean: f64,
    pub max: f64,
}

impl Spread {
    pub fn of(values: impl IntoIterator<Item = f64>) -> Spread {
        let mut v: Vec<f64> = values.into_iter().collect();
        if v.is_empty() {
            return Spread::default();
        }
        v.sort_by(f64::total_cmp);
        let n = v.len();
        let median = if n % 2 == 1 {
            v[n / 2]
        } else {
            0.5 * (v[n / 2 - 1] + v[n / 2])
        };
        Spread {
            min: v[0],
            median,
            mean: v.iter().sum::<f64>() / n as f64,
            max: v[n - 1],
        }
    }
}

fn median_of(mut values: Vec<f64>) -> f64 {
    Spread::of(values.drain(..)).median
}

/// The initial state's light map from a bake, exact model.
pub fn compose_state(
    bake: &Bake,
    index: &TileIndex,
    state: &LightingState,
    model: Model,
) -> LightMap {
    compose::compose_state(bake, index, state, model)
}

// ---- 1. Bake quality against bake time ----

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct BakeQualityRow {
    pub subsamples: u32,
    pub area_samples: u32,
    pub bake_seconds: f64,
    pub shadow_rays: u64,
    /// Initial state, exact compose, against the converged reference.
    pub error: ErrorStats,
}

/// Bakes every sweep point and compares it with `reference`; with `keep`, also writes each
/// one's light map there as `relight_s{subsamples}_a{area samples}.exr` (for the Cycles
/// comparison), returned with the rows.
pub fn bake_quality(
    scene: &Scene,
    plan: &Plan,
    reference: &LightMap,
    keep: Option<&Path>,
    step: &mut dyn FnMut(&str),
) -> Result<(Vec<BakeQualityRow>, Vec<cycles::RelightAtlas>)> {
    let mut kept = Vec::new();
    let initial = LightingState::initial(scene.lights.len(), scene.objects.len());
    let mut rows = Vec::new();
    for &subsamples in &plan.sweep_subsamples {
        for &area_samples in &plan.sweep_area_samples {
            step(&format!(
                "bake: {area_samples} area samples, {subsamples}² sub-texel samples"
            ));
            let options = BakeOptions {
                subsamples,
                area_samples,
                ..plan.bake.clone()
            };
            let (seconds, baked) = timed(|| bake::bake(scene, &options, &|_| {}));
            let index = TileIndex::new(&baked);
            let map = compose_state(&baked, &index, &initial, Model::Exact);
            if let Some(dir) = keep {
                let exr = dir.join(format!("relight_s{subsamples}_a{area_samples}.exr"));
                encode::write_lightmap(&map, &exr, false, 1.0)
                    .with_context(|| format!("writing {}", exr.display()))?;
                kept.push(cycles::RelightAtlas {
                    subsamples,
                    area_samples,
                    seconds,
                    exr,
                });
            }
            rows.push(BakeQualityRow {
                subsamples,
                area_samples,
                bake_seconds: seconds,
                shadow_rays: baked.report.shadow_rays,
                error: compare(reference, &map),
            });
        }
    }
    Ok((rows, kept))
}

// ---- 2. Ways to reach a new state ----

/// A way to reach a state's light map. Written as its identifier (`dirty_exact`,
/// `dirty_paper`, `whole_exact`, `rebake_<area samples>`) in the CSV and JSON.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Method {
    /// `Session::apply` of the change, exact model: only the dirty tiles.
    DirtyExact,
    /// The same in the poster's model.
    DirtyPoster,
    /// Every tile recomposited and encoded, exact model.
    WholeExact,
    /// `rebake` of the state at this many area-light samples.
    Rebake { area_samples: u32 },
}

impl Method {
    /// The identifier in CSV and JSON.
    pub fn id(self) -> String {
        match self {
            Method::DirtyExact => "dirty_exact".into(),
            Method::DirtyPoster => "dirty_paper".into(),
            Method::WholeExact => "whole_exact".into(),
            Method::Rebake { area_samples } => format!("rebake_{area_samples}"),
        }
    }

    /// The identifier read back.
    pub fn from_id(id: &str) -> Option<Method> {
        match id {
            "dirty_exact" => Some(Method::DirtyExact),
            "dirty_paper" => Some(Method::DirtyPoster),
            "whole_exact" => Some(Method::WholeExact),
            other => other
                .strip_prefix("rebake_")
                .and_then(|n| n.parse().ok())
                .map(|area_samples| Method::Rebake { area_samples }),
        }
    }

    /// How the report names it.
    pub fn label(self) -> String {
        match self {
            Method::DirtyExact => "dirty tiles, exact model".into(),
            Method::DirtyPoster => "dirty tiles, poster's model".into(),
            Method::WholeExact => "whole atlas, exact model".into(),
            Method::Rebake { area_samples: 1 } => "rebake, 1 area sample".into(),
            Method::Rebake { area_samples } => format!("rebake, {area_samples} area samples"),
        }
    }
}

impl std::fmt::Display for Method {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.id())
    }
}

impl Serialize for Method {
    fn serialize<S: serde::Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        serializer.serialize_str(&self.id())
    }
}

impl<'de> Deserialize<'de> for Method {
    fn deserialize<D: serde::Deserializer<'de>>(deserializer: D) -> Result<Method, D::Error> {
        let id = String::deserialize(deserializer)?;
        Method::from_id(&id)
            .ok_or_else(|| serde::de::Error::custom(format!("unknown method {id:?}")))
    }
}

/// One method's way to a state's light map.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct MethodRun {
    pub state: String,
    pub method: Method,
    pub seconds: f64,
    /// Tiles recomposited (recomposite methods only).
    pub tiles: Option<usize>,
    pub vs_reference: ErrorStats,
    /// Against a rebake with the bake's own samples (recomposite methods only).
    pub vs_same_samples: Option<ErrorStats>,
}

/// Per state, each method's time and error. `bake` must have been made with `plan.bake`.
pub fn ways_to_a_state(
    scene: &Scene,
    plan: &Plan,
    bake: &Bake,
    states: &[EvalState],
    step: &mut dyn FnMut(&str),
) -> Result<Vec<MethodRun>> {
    let index = TileIndex::new(bake);
    let initial = LightingState::initial(bake.lights.len(), bake.objects.len());
    let exact = Session::new(bake.clone(), Model::Exact, None)
        .context("starting the exact-model session")?;
    let poster = Session::new(bake.clone(), Model::Poster, None)
        .context("starting the paper-model session")?;
    let exposure = exact.default_exposure();
    let mut runs = Vec::new();
    for eval_state in states {
        step(&format!(
            "state {}: {}",
            eval_state.name, eval_state.description
        ));
        let state = &eval_state.state;
        let reference = bake::rebake(scene, &plan.state_reference, state);
        let mut rebakes: Vec<(u32, f64, LightMap)> = Vec::new();
        for &area_samples in &plan.rebake_area_samples {
            let options = BakeOptions {
                area_samples,
                ..plan.bake.clone()
            };
            let (seconds, map) = timed(|| bake::rebake(scene, &options, state));
            rebakes.push((area_samples, seconds, map));
        }
        let same_samples = match rebakes
            .iter()
            .find(|(n, _, _)| *n == plan.bake.area_samples)
        {
            Some((_, _, map)) => map.clone(),
            None => bake::rebake(scene, &plan.bake, state),
        };

        for (method, session) in [(Method::DirtyExact, &exact), (Method::DirtyPoster, &poster)] {
            let (seconds, tiles, map) =
                through_session(session, bake, &initial, state, plan.timing_repeats)
                    .with_context(|| format!("{method} to state {}", eval_state.name))?;
            runs.push(MethodRun {
                state: eval_state.name.clone(),
                method,
                seconds,
                tiles: Some(tiles),
                vs_reference: compare(&reference, &map),
                vs_same_samples: Some(compare(&same_samples, &map)),
            });
        }

        let mut times = Vec::new();
        let mut whole = None;
        for _ in 0..plan.timing_repeats.max(1) {
            let (seconds, map) = timed(|| whole_atlas(bake, &index, state, exposure));
            times.push(seconds);
            whole = Some(map?);
        }
        if let Some(map) = whole {
            runs.push(MethodRun {
                state: eval_state.name.clone(),
                method: Method::WholeExact,
                seconds: median_of(times),
                tiles: Some(bake.atlas.tile_count()),
                vs_reference: compare(&reference, &map),
                vs_same_samples: Some(compare(&same_samples, &map)),
            });
        }

        for (area_samples, seconds, map) in &rebakes {
            runs.push(MethodRun {
                state: eval_state.name.clone(),
                method: Method::Rebake {
                    area_samples: *area_samples,
                },
                seconds: *seconds,
                tiles: None,
                vs_reference: compare(&reference, map),
                vs_same_samples: None,
            });
        }
    }
    Ok(runs)
}

/// Takes `session` from `initial` to `state` with `Session::apply` (what `PATCH /state` does:
/// weights, dirty set, recomposite and PNG-encode the dirty tiles in parallel, commit), timed,
/// reads back the light map it now serves, and returns it to `initial` (untimed). Median
/// seconds over `repeats`, dirty tiles, the map.
fn through_session(
    session: &Session,
    bake: &Bake,
    initial: &LightingState,
    state: &LightingState,
    repeats: usize,
) -> Result<(f64, usize, LightMap)> {
    let forward = changes_between(bake, initial, state);
    let back = changes_between(bake, state, initial);
    let mut times = Vec::new();
    let mut result = None;
    for _ in 0..repeats.max(1) {
        let (seconds, applied) = timed(|| session.apply(&forward));
        let applied = applied?;
        times.push(seconds);
        if result.is_none() {
            let snapshot = session.tiles().snapshot();
            let tiles: Vec<&[f32]> = snapshot.tiles.iter().map(|t| t.rgba()).collect();
            result = Some((
                applied.dirty_tiles.len(),
                compose::assemble(bake.atlas, &tiles),
            ));
        }
        session.apply(&back)?;
    }
    let (tiles, map) = result.context("no run")?;
    Ok((median_of(times), tiles, map))
}

/// Every tile recomposited (with its bounced light) and PNG-encoded, as the service would
/// without a dirty set.
fn whole_atlas(
    bake: &Bake,
    index: &TileIndex,
    state: &LightingState,
    exposure: f32,
) -> Result<LightMap> {
    let map = compose::compose_state(bake, index, state, Model::Exact);
    let size = bake.atlas.tile_size;
    (0..bake.atlas.tile_count() as u32)
        .into_par_iter()
        .map(|tile| {
            let (x0, y0) = bake.atlas.tile_origin(tile);
            encode::encode_png(size, size, &map.tile(x0, y0, size), exposure).map(|_| ())
        })
        .collect::<Result<(), encode::EncodeError>>()
        .context("encoding the whole atlas")?;
    Ok(map)
}

// ---- 3. Memory against accuracy ----

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PruneRow {
    pub threshold: f32,
    pub bake_seconds: f64,
    /// Bytes of term data (every kept block and the base map), f32.
    pub term_bytes: u64,
    pub blocks: u64,
    pub pruned_blocks: u64,
    /// `BakeReport::pruned_error_bound`: lux at authored intensities.
    pub error_bound: f64,
    /// Over the states: the largest texel error (lux), and the largest allowed by the bound
    /// (bound × the state's largest intensity multiplier).
    pub worst_abs: f64,
    pub allowed_abs: f64,
    pub worst_relative: f64,
    /// Mean over the states of each state's mean relative error.
    pub mean_relative: f64,
    pub bound_holds: bool,
}

pub fn pruning(
    scene: &Scene,
    plan: &Plan,
    unpruned: &Bake,
    states: &[EvalState],
    step: &mut dyn FnMut(&str),
) -> Vec<PruneRow> {
    let unpruned_index = TileIndex::new(unpruned);
    let exact: Vec<LightMap> = states
        .iter()
        .map(|s| compose_state(unpruned, &unpruned_index, &s.state, Model::Exact))
        .collect();
    let mut rows = Vec::new();
    for &threshold in &plan.prune_thresholds {
        step(&format!("bake pruned at {threshold}"));
        let options = BakeOptions {
            prune_threshold: threshold,
            ..plan.bake.clone()
        };
        let (seconds, baked) = timed(|| bake::bake(scene, &options, &|_| {}));
        let index = TileIndex::new(&baked);
        let bound = baked.report.pruned_error_bound as f64;
        let mut row = PruneRow {
            threshold,
            bake_seconds: seconds,
            term_bytes: baked.data.len() as u64 * 4,
            blocks: (baked.terms.iter().map(|t| t.blocks.len()).sum::<usize>() + baked.base.len())
                as u64,
            pruned_blocks: baked.report.pruned_blocks,
            error_bound: bound,
            worst_abs: 0.0,
            allowed_abs: 0.0,
            worst_relative: 0.0,
            mean_relative: 0.0,
            bound_holds: true,
        };
        for (eval_state, reference) in states.iter().zip(&exact) {
            let map = compose_state(&baked, &index, &eval_state.state, Model::Exact);
            let stats = compare(reference, &map);
            let multiplier = light_factors(&baked, &eval_state.state)
                .iter()
                .flatten()
                .fold(0.0f32, |m, c| m.max(*c)) as f64;
            let allowed = bound * multiplier;
            // Float rounding of the shorter sum: a few ulps of the texel's own value.
            let peak = reference
                .rgba
                .chunks_exact(4)
                .map(|t| t[0].max(t[1]).max(t[2]))
                .fold(0.0f32, f32::max) as f64;
            row.bound_holds &= stats.max_abs <= allowed * (1.0 + 1e-5) + 1e-6 * peak;
            row.worst_abs = row.worst_abs.max(stats.max_abs);
            row.allowed_abs = row.allowed_abs.max(allowed);
            row.worst_relative = row.worst_relative.max(stats.worst_relative);
            row.mean_relative += stats.mean_relative / states.len().max(1) as f64;
        }
        rows.push(row);
    }
    rows
}

// ---- 4. Where the poster's model fails ----

/// The poster's and exact models of one state against rebake with the bake's own samples.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ModelErrors {
    pub state: String,
    pub paper: ErrorStats,
    pub exact: ErrorStats,
}

/// The two models' maps and the same-samples rebake of one state.
pub struct StateMaps {
    pub rebake: LightMap,
    pub paper: LightMap,
    pub exact: LightMap,
}

pub fn state_maps(
    scene: &Scene,
    plan: &Plan,
    bake: &Bake,
    index: &TileIndex,
    state: &LightingState,
) -> StateMaps {
    StateMaps {
        rebake: bake::rebake(scene, &plan.bake, state),
        paper: compose_state(bake, index, state, Model::Poster),
        exact: compose_state(bake, index, state, Model::Exact),
    }
}

/// Both models' errors in a state that figure 2 does not visit (the designed state).
pub fn model_errors(name: &str, maps: &StateMaps) -> ModelErrors {
    ModelErrors {
        state: name.into(),
        paper: compare(&maps.rebake, &maps.paper),
        exact: compare(&maps.rebake, &maps.exact),
    }
}

/// The state whose poster's-model RMSE against the same-samples rebake is largest.
pub fn failure_state(candidates: &[ModelErrors]) -> Option<&ModelErrors> {
    candidates
        .iter()
        .max_by(|a, b| a.paper.rmse.total_cmp(&b.paper.rmse))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn spreads() {
        let s = Spread::of([3.0, 1.0, 2.0, 10.0]);
        assert_eq!((s.min, s.median, s.mean, s.max), (1.0, 2.5, 4.0, 10.0));
        assert_eq!(Spread::of([]), Spread::default());
        // Methods are an enum now; the labels are read from their identifiers as before.
        let method_label = |id: &str| Method::from_id(id).map(Method::label).unwrap_or_default();
        assert_eq!(method_label("rebake_16"), "rebake, 16 area samples");
        assert_eq!(method_label("rebake_1"), "rebake, 1 area sample");
    }

    #[test]
    fn method_identifiers_read_back() {
        for method in [
            Method::DirtyExact,
            Method::DirtyPoster,
            Method::WholeExact,
            Method::Rebake { area_samples: 64 },
        ] {
            assert_eq!(Method::from_id(&method.id()), Some(method));
            let json = serde_json::to_string(&method).expect("JSON");
            assert_eq!(json, format!("\"{method}\""));
            assert_eq!(serde_json::from_str::<Method>(&json).expect("back"), method);
        }
        assert_eq!(Method::DirtyPoster.id(), "dirty_paper");
    }
}

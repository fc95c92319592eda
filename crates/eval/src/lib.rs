//! `relight eval`: speed against accuracy, measured and drawn.
//!
//! One run bakes and rebakes a scene many times and writes, into one directory, `report.md`
//! (the figures, the commands that reproduce them, what the charts mean), the charts as PNG and
//! SVG, heat maps of where the poster's model fails, and every number as CSV and in
//! `results.json`. `plan` chooses the sample counts, `states` the lighting states, `runs` does
//! the four experiments, `metrics` measures errors, `charts` and `heatmap` draw, `figures`
//! turns results into charts, `report` writes the text and the raw numbers, `results` holds
//! what a run measured.
//!
//! `measure` is the one comparison of light maps every figure uses (`two_references` its
//! bias estimate through two noisy references), and `cycles` runs Blender
//! Cycles beside relight (opt-in). It sits at the end of the pipeline beside the server and
//! uses the service's own `Session` for the dirty-tile recomposite, so the time measured is
//! the time the service takes.

#![deny(missing_docs)]

mod bounces;
pub mod chart_channels;
mod charts;
pub mod cycles;
mod figures;
mod heatmap;
pub mod measure;
mod metrics;
mod plan;
mod report;
mod results;
mod runs;
mod states;
pub mod two_references;

use std::path::Path;

use anyhow::{anyhow, Context, Result};

pub use plan::{EvalOptions, Plan};
pub use results::{Failure, Headline, MethodSummary, Results, StateRecord};

use cycles::{CyclesComparison, CyclesLayout, CyclesOptions};
use metrics::ErrorStats;
use relight_core::bake::{self, Bake};
use relight_core::cache::TileIndex;
use relight_core::scene::{self, Scene, SceneOverrides};
use relight_core::state::LightingState;
use runs::{timed, BakeQualityRow, Method, MethodRun, ModelErrors};
use states::EvalState;

/// The command line that reproduces a run.
pub fn command_line(scene_path: &Path, out: &Path, options: &EvalOptions, plan: &Plan) -> String {
    let mut words = vec![
        "relight eval".to_string(),
        scene_path.display().to_string(),
        "-o".into(),
        out.display().to_string(),
        format!("--atlas-size {}", plan.atlas_size),
        format!("--states {}", plan.states),
    ];
    let o = &options.overrides;
    if o.tile_size.is_some() {
        words.push(format!("--tile-size {}", plan.tile_size));
    }
    if let Some(list) = &o.toggleable {
        words.push(format!("--toggleable {}", list.join(",")));
    }
    if let Some(list) = &o.static_lights {
        words.push(format!("--static {}", list.join(",")));
    }
    if let Some(layout) = o.uv_layout {
        words.push(format!(
            "--uv-layout {}",
            serde_json::to_value(layout)
                .ok()
                .and_then(|v| v.as_str().map(String::from))
                .unwrap_or_default()
        ));
    }
    if let Some(bounces) = options.bounces {
        words.push(format!("--bounces {bounces}"));
    }
    if plan.quick {
        words.push("--quick".into());
    }
    if let Some(cycles) = &options.cycles {
        words.push(format!("--cycles-python {}", cycles.python.display()));
        words.push(format!("--oracle {}", cycles.oracle.display()));
        words.push(format!("--cycles-layout {}", cycles.layout.name()));
        if cycles.inner_cones_only {
            words.push("--cycles-inner-cones".into());
        }
    }
    words.join(" ")
}

/// Runs every experiment on `scene_path` and writes the report into `out`.
/// `progress(done, total, what)` is called before each step.
pub fn run(
    scene_path: &Path,
    out: &Path,
    options: &EvalOptions,
    progress: &dyn Fn(u64, u64, &str),
) -> Result<Results> {
    let mut plan = checked_plan(options)?;
    let (scene, overrides) = lay_out_scene(scene_path, &options.overrides, &mut plan)?;
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;

    let total = step_count(&plan, options.cycles.as_ref());
    let mut done = 0u64;
    let mut step = |what: &str| {
        progress(done, total, what);
        done += 1;
    };

    // 1. Bake quality against bake time.
    let BakeQuality {
        reference_seconds,
        rows: bake_quality,
        cycles,
        state_reference_check,
    } = bake_quality(
        scene_path, out, options, &plan, &scene, &overrides, &mut step,
    )?;

    // 2. Ways to reach a new state.
    step("the service's bake");
    let (bake_seconds, baked) = timed(|| bake::bake(&scene, &plan.bake, &|_| {}));
    let random = states::random_states(&baked, plan.states, plan.state_seed);
    let methods = runs::ways_to_a_state(&scene, &plan, &baked, &random, &mut step)?;

    // 3. Memory against accuracy, over the random states and the designed one.
    let designed = states::all_on(&baked);
    let mut every_state = random.clone();
    every_state.push(designed.clone());
    let pruning = runs::pruning(&scene, &plan, &baked, &every_state, &mut step);

    // 4. Where the poster's model fails.
    step("where the poster's model fails");
    let (model_errors, failure) =
        where_the_poster_fails(out, &scene, &plan, &baked, &random, &designed, &methods)?;

    // 5. Bounced light: how many bounces, at what cost, and where it lies.
    let bounce_rows = bounces::bounce_sweep(&scene, &plan, &mut step);
    let bounced_share_map = bounces::write_share_map(out, &baked)?;

    let results = Results {
        scene: scene_path.display().to_string(),
        command: command_line(scene_path, out, options, &plan),
        atlas: baked.atlas,
        threads: rayon::current_num_threads(),
        lights: baked.lights.len(),
        modifiable_lights: baked.lights.iter().filter(|l| !l.is_static).count(),
        objects: baked.objects.len(),
        terms: baked.terms.len(),
        bake_seconds,
        bake_report: baked.report.clone(),
        reference_seconds,
        state_reference_check,
        states: state_records(&baked, &every_state),
        method_summary: report::summarise(&methods, &plan),
        headline: report::headline(&plan, &bake_quality, &methods, &pruning, &model_errors),
        bake_quality,
        methods,
        pruning,
        model_errors,
        failure,
        bounces: bounce_rows,
        bounced_share_map,
        cycles,
        files: Vec::new(),
        plan,
    };
    report::write(out, results)
}

/// The run's plan, its bake and reference options checked; with Cycles, its options checked
/// too and, on the atlas layout, relight's texel footprint set to Cycles'.
fn checked_plan(options: &EvalOptions) -> Result<Plan> {
    let mut plan = Plan::new(options);
    for (what, o) in [
        ("bake", &plan.bake),
        ("reference", &plan.reference),
        ("state reference", &plan.state_reference),
    ] {
        o.validate().map_err(|e| anyhow!("{what} options: {e}"))?;
    }
    if let Some(cycles) = &options.cycles {
        cycles.check(plan.bake.bounces, plan.atlas_size)?;
        // Cycles' texels are the mean over their central half: bake that too, so both
        // bakers estimate the same values (`eval::cycles`).
        if cycles.layout == cycles::CyclesLayout::Atlas {
            plan.set_texel_footprint(cycles::CYCLES_TEXEL_FOOTPRINT);
        }
    }
    Ok(plan)
}

/// The scene laid out at the plan's atlas size and tile size (a tile size that follows the
/// scene's own atlas is resolved into `plan` first), and the overrides it was laid out with.
fn lay_out_scene(
    scene_path: &Path,
    overrides: &SceneOverrides,
    plan: &mut Plan,
) -> Result<(Scene, SceneOverrides)> {
    let loading = || format!("loading {}", scene_path.display());
    let mut overrides = overrides.clone();
    // Parsed once; laid out at the scene's own atlas size first if the tile size follows it.
    let parsed = scene::gltf::parse(scene_path, &overrides).with_context(loading)?;
    if overrides.tile_size.is_none() {
        let native = SceneOverrides {
            atlas_size: None,
            ..overrides.clone()
        };
        plan.resolve_tile_size(parsed.clone().lay_out(&native).with_context(loading)?.atlas);
    }
    overrides.atlas_size = Some(plan.atlas_size);
    overrides.tile_size = Some(plan.tile_size);
    let scene = parsed.lay_out(&overrides).with_context(loading)?;
    Ok((scene, overrides))
}

/// Steps the progress callback counts: the plan's, and with Cycles the atlas scene's (atlas
/// layout), the reference's, one per relight sweep atlas and one per Cycles sample count.
fn step_count(plan: &Plan, cycles: Option<&CyclesOptions>) -> u64 {
    let sweep = plan.sweep_area_samples.len() * plan.sweep_subsamples.len();
    plan.steps()
        + cycles.map_or(0, |c| {
            let rewrite = usize::from(c.layout == CyclesLayout::Atlas);
            (1 + rewrite + sweep + c.samples.len()) as u64
        })
}

/// Figure 1 and what is measured beside it.
struct BakeQuality {
    /// The converged reference's rebake time, seconds.
    reference_seconds: f64,
    /// One row per sweep bake.
    rows: Vec<BakeQualityRow>,
    /// The sweep against Blender Cycles (`--cycles-python`).
    cycles: Option<CyclesComparison>,
    /// The per-state references' options in the initial state against the reference.
    state_reference_check: ErrorStats,
}

/// Figure 1: the initial state's converged reference, the sweep against it (kept as EXR in
/// `out/cycles` for the Cycles comparison, which runs next), then the per-state references'
/// own error against it.
fn bake_quality(
    scene_path: &Path,
    out: &Path,
    options: &EvalOptions,
    plan: &Plan,
    scene: &Scene,
    overrides: &SceneOverrides,
    step: &mut dyn FnMut(&str),
) -> Result<BakeQuality> {
    let initial = LightingState::initial(scene.lights.len(), scene.objects.len());
    step("converged reference of the initial state");
    let (reference_seconds, reference) = timed(|| bake::rebake(scene, &plan.reference, &initial));
    let cycles_work = out.join("cycles");
    let keep = options.cycles.as_ref().map(|_| cycles_work.as_path());
    if let Some(dir) = keep {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    }
    let (rows, relight_atlases) = runs::bake_quality(scene, plan, &reference, keep, step)?;
    let cycles = match &options.cycles {
        Some(cycles_options) => Some(cycles::compare(
            cycles_options,
            scene_path,
            scene,
            overrides,
            &plan.bake,
            &relight_atlases,
            &cycles_work,
            step,
        )?),
        None => None,
    };
    step("the per-state references' own error");
    let check = bake::rebake(scene, &plan.state_reference, &initial);
    let state_reference_check = metrics::compare(&reference, &check);
    drop((reference, check));
    Ok(BakeQuality {
        reference_seconds,
        rows,
        cycles,
        state_reference_check,
    })
}

/// Figure 4: both models against the same-samples rebake in every state tried (the random
/// states' from figure 2's runs, the designed one's measured here), and the failure figures
/// of the state where the poster's model is furthest from it.
fn where_the_poster_fails(
    out: &Path,
    scene: &Scene,
    plan: &Plan,
    baked: &Bake,
    random: &[EvalState],
    designed: &EvalState,
    methods: &[MethodRun],
) -> Result<(Vec<ModelErrors>, Failure)> {
    let index = TileIndex::new(baked);
    let designed_maps = runs::state_maps(scene, plan, baked, &index, &designed.state);
    let mut model_errors = same_samples_model_errors(random, methods);
    model_errors.push(runs::model_errors(&designed.name, &designed_maps));
    let worst = runs::failure_state(&model_errors)
        .context("no state was evaluated")?
        .clone();
    let worst_state = random
        .iter()
        .chain(std::iter::once(designed))
        .find(|s| s.name == worst.state)
        .context("the failure state")?;
    let failure_maps = if worst_state.name == designed.name {
        designed_maps
    } else {
        runs::state_maps(scene, plan, baked, &index, &worst_state.state)
    };
    let failure = figures::failure_figures(out, baked, worst_state, &worst, &failure_maps)?;
    Ok((model_errors, failure))
}

/// Both models' errors against the same-samples rebake in each random state, from figure 2's
/// dirty-tile runs (states missing either are left out).
fn same_samples_model_errors(random: &[EvalState], methods: &[MethodRun]) -> Vec<ModelErrors> {
    random
        .iter()
        .filter_map(|s| {
            let of = |method: Method| {
                methods
                    .iter()
                    .find(|r| r.state == s.name && r.method == method)
                    .and_then(|r| r.vs_same_samples)
            };
            Some(ModelErrors {
                state: s.name.clone(),
                paper: of(Method::DirtyPoster)?,
                exact: of(Method::DirtyExact)?,
            })
        })
        .collect()
}

/// Every state visited with the `--set` arguments that make it from the initial state.
fn state_records(baked: &Bake, states: &[EvalState]) -> Vec<StateRecord> {
    states
        .iter()
        .map(|s| StateRecord {
            state: s.clone(),
            sets: states::set_arguments(baked, &s.state),
        })
        .collect()
}

//! `relight eval`: speed against accuracy, measured and drawn.
//!
//! One run bakes and rebakes a scene many times and writes, into one directory, `report.md`
//! (the figures, the commands that reproduce them, what the charts mean), the charts as PNG and
//! SVG, heat maps of where the poster's model fails, and every number as CSV and in
//! `results.json`. `plan` chooses the sample counts, `states` the lighting states, `runs` does
//! the four experiments, `metrics` measures errors, `charts` and `heatmap` draw, `figures`
//! turns results into charts, `report` writes the text and the raw numbers.
//!
//! `measure` is the one comparison of light maps every figure uses, and `cycles` runs Blender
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
mod runs;
mod states;

use std::path::Path;

use anyhow::{anyhow, Context, Result};
use serde::{Deserialize, Serialize};

pub use plan::{EvalOptions, Plan};

use metrics::ErrorStats;
use relight_core::bake::{self, BakeReport};
use relight_core::cache::TileIndex;
use relight_core::scene::{self, AtlasSpec, SceneOverrides};
use relight_core::state::LightingState;
use runs::{timed, BakeQualityRow, Method, MethodRun, ModelErrors, PruneRow, Spread};
use states::EvalState;

/// A state with the `--set` arguments that reproduce it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct StateRecord {
    /// The state: its name, what changed, and its lights and objects (flattened into this
    /// record in JSON).
    #[serde(flatten)]
    pub state: EvalState,
    /// The `--set` arguments that make it from the initial state.
    pub sets: Vec<String>,
}

/// One method over every state: spreads of its time and errors.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct MethodSummary {
    /// The method summarised.
    pub method: Method,
    /// How the report names it (`Method::label`).
    pub label: String,
    /// Time to reach each state, seconds.
    pub seconds: Spread,
    /// Tiles recomposited per state (recomposite methods only).
    pub tiles: Option<Spread>,
    /// RMSE against each state's converged reference, lux.
    pub rmse: Spread,
    /// Each state's mean relative error against its converged reference.
    pub mean_relative: Spread,
    /// Each state's worst relative error against its converged reference.
    pub worst_relative: Spread,
    /// Each state's 99th-percentile relative error against its converged reference.
    pub p99_relative: Spread,
    /// Against the rebake with the bake's own samples (recomposite methods only).
    pub same_samples_worst_relative: Option<f64>,
    /// The mean over the states of each state's mean relative error against that rebake
    /// (recomposite methods only).
    pub same_samples_mean_relative: Option<f64>,
}

/// The state of figure 4 and its heat maps.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Failure {
    /// The state's name.
    pub state: String,
    /// What changed from the initial state, in words.
    pub description: String,
    /// The `--set` arguments that make it from the initial state.
    pub sets: Vec<String>,
    /// The poster's model against the rebake with the bake's own samples.
    pub paper: ErrorStats,
    /// The exact model against the same rebake.
    pub exact: ErrorStats,
    /// The logarithmic colour scale all the heat maps share, lux.
    pub scale: heatmap::HeatScale,
    /// The images written, relative to the output directory: the panel, both heat maps,
    /// the rebake and the colour bar (PNG and SVG).
    pub files: Vec<String>,
}

/// The figures the README and the issue ask for.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Headline {
    /// Exact model (dirty tiles and whole atlas) against rebake with the same samples, over
    /// every state tried: float rounding.
    pub exact_worst_relative_same_samples: f64,
    /// The same comparison's largest texel difference, lux.
    pub exact_max_abs_same_samples: f64,
    /// Poster's model against rebake with the same samples, over every state tried.
    pub paper_worst_relative_same_samples: f64,
    /// The same comparison's mean over the states of each state's mean relative error.
    pub paper_mean_relative_same_samples: f64,
    /// Against the converged references (figure 2's states).
    /// Exact model (dirty tiles): the mean over the states of each state's mean relative
    /// error.
    pub exact_mean_relative_converged: f64,
    /// The poster's model's (dirty tiles) worst relative error, over figure 2's states.
    pub paper_worst_relative_converged: f64,
    /// The poster's model's (dirty tiles) mean over the states of each state's mean
    /// relative error.
    pub paper_mean_relative_converged: f64,
    /// Per state, dirty-tile time over whole-atlas time.
    pub dirty_over_whole: Spread,
    /// Per rebake sample count, per state, dirty-tile time over rebake time.
    pub dirty_over_rebake: Vec<(u32, Spread)>,
    /// Figure 1, the bake's sub-texel count: RMSE ∝ time^slope (least squares in log–log).
    pub rebake_rmse_time_slope: f64,
    /// The same for the mean relative error: mean relative error ∝ time^slope.
    pub rebake_mean_relative_time_slope: f64,
    /// Figure 2's rebakes: (area samples, median seconds, median mean relative error).
    pub rebake_error_by_samples: Vec<(u32, f64, f64)>,
    /// Every pruned bake's measured worst error is within its bound.
    pub prune_bounds_hold: bool,
}

/// Everything one run measured: what `results.json` holds and `report.md` is written from.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Results {
    /// The scene file, as given.
    pub scene: String,
    /// The command line that reproduces the run (`command_line`).
    pub command: String,
    /// The atlas, states, sample counts and thresholds the run used.
    pub plan: Plan,
    /// The atlas the scene was laid out in.
    pub atlas: AtlasSpec,
    /// Threads the bakes and recomposites ran on (rayon's pool).
    pub threads: usize,
    /// Lights in the scene, static ones included.
    pub lights: usize,
    /// Lights that are not static: those a state may change.
    pub modifiable_lights: usize,
    /// Toggleable objects.
    pub objects: usize,
    /// Terms of the service's bake (one per light and toggle condition).
    pub terms: usize,
    /// The service's bake's time, seconds.
    pub bake_seconds: f64,
    /// The service's bake's own report (texels, rays, pruning, bounced light).
    pub bake_report: BakeReport,
    /// Figure 1's converged reference's rebake time, seconds.
    pub reference_seconds: f64,
    /// Figures 2–4's reference options in the initial state against figure 1's reference:
    /// how far the per-state references themselves are from converged.
    pub state_reference_check: ErrorStats,
    /// Every state visited: the random ones, then the designed one.
    pub states: Vec<StateRecord>,
    /// Figure 1: one row per sweep bake.
    pub bake_quality: Vec<BakeQualityRow>,
    /// Figure 2: each method's run to each random state.
    pub methods: Vec<MethodRun>,
    /// Figure 2: one summary per method, in the report's order.
    pub method_summary: Vec<MethodSummary>,
    /// Figure 3: one row per prune threshold.
    pub pruning: Vec<PruneRow>,
    /// Both models against the same-samples rebake, every state tried (random and designed).
    pub model_errors: Vec<ModelErrors>,
    /// Figure 4: the state where the poster's model is furthest from rebake.
    pub failure: Failure,
    /// The indirect axis: bounce counts against bake time, memory and error.
    pub bounces: Vec<bounces::BounceRow>,
    /// Heat map of the service's bake's bounced share of each texel's light.
    pub bounced_share_map: String,
    /// relight against Blender Cycles at equal error (`--cycles-python`; None without it).
    pub cycles: Option<cycles::CyclesComparison>,
    /// The headline figures of the report's first section.
    pub headline: Headline,
    /// Every file written, relative to the output directory.
    pub files: Vec<String>,
}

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
    let loading = || format!("loading {}", scene_path.display());
    let mut overrides = options.overrides.clone();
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
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;

    let sweep = plan.sweep_area_samples.len() * plan.sweep_subsamples.len();
    let total = plan.steps()
        + options.cycles.as_ref().map_or(0, |c| {
            let rewrite = usize::from(c.layout == cycles::CyclesLayout::Atlas);
            (1 + rewrite + sweep + c.samples.len()) as u64
        });
    let mut done = 0u64;
    let mut step = |what: &str| {
        progress(done, total, what);
        done += 1;
    };
    let initial = LightingState::initial(scene.lights.len(), scene.objects.len());

    // 1. Bake quality against bake time.
    step("converged reference of the initial state");
    let (reference_seconds, reference) = timed(|| bake::rebake(&scene, &plan.reference, &initial));
    let cycles_work = out.join("cycles");
    let keep = options.cycles.as_ref().map(|_| cycles_work.as_path());
    if let Some(dir) = keep {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    }
    let (bake_quality, relight_atlases) =
        runs::bake_quality(&scene, &plan, &reference, keep, &mut step)?;
    let cycles = match &options.cycles {
        Some(cycles_options) => Some(cycles::compare(
            cycles_options,
            scene_path,
            &scene,
            &overrides,
            &plan.bake,
            &relight_atlases,
            &cycles_work,
            &mut step,
        )?),
        None => None,
    };
    step("the per-state references' own error");
    let check = bake::rebake(&scene, &plan.state_reference, &initial);
    let state_reference_check = metrics::compare(&reference, &check);
    drop((reference, check));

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
    let index = TileIndex::new(&baked);
    let designed_maps = runs::state_maps(&scene, &plan, &baked, &index, &designed.state);
    let mut model_errors: Vec<ModelErrors> = random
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
        .collect();
    model_errors.push(runs::model_errors(&designed.name, &designed_maps));
    let worst = runs::failure_state(&model_errors)
        .context("no state was evaluated")?
        .clone();
    let worst_state = every_state
        .iter()
        .find(|s| s.name == worst.state)
        .context("the failure state")?;
    let failure_maps = if worst_state.name == designed.name {
        designed_maps
    } else {
        runs::state_maps(&scene, &plan, &baked, &index, &worst_state.state)
    };
    let failure = figures::failure_figures(out, &baked, worst_state, &worst, &failure_maps)?;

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
        states: every_state
            .iter()
            .map(|s| StateRecord {
                state: s.clone(),
                sets: states::set_arguments(&baked, &s.state),
            })
            .collect(),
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

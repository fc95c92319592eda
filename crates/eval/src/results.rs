//! The records of one run: everything `results.json` holds and `report.md` is written from
//! (`Results`), and the parts it is made of: the states visited, each method's summary, the
//! failure figure's state and the headline figures.

use serde::{Deserialize, Serialize};

use relight_core::bake::BakeReport;
use relight_core::scene::AtlasSpec;

use crate::metrics::ErrorStats;
use crate::plan::Plan;
use crate::runs::{BakeQualityRow, Method, MethodRun, ModelErrors, PruneRow, Spread};
use crate::states::EvalState;
use crate::{bounces, cycles, heatmap};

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

//! What the Cycles comparison measured: relight's curves and Cycles' against one converged
//! Cycles reference, the equal-error rows, the per-chart channel ratios, and the commands that
//! reproduce the Cycles side (`results.json`'s `cycles`).

use serde::{Deserialize, Serialize};

use super::layout::CyclesLayout;

/// One point of a curve: a bake's time and its error against the Cycles reference.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CurvePoint {
    /// The setting: relight's area-light samples, or Cycles' samples per texel
    /// (`pareto_front` relabels relight's points "n×n sub-texel, a area").
    pub label: String,
    /// Bake time, seconds: relight's whole term bake, or Cycles' own bake time (import and
    /// set-up excluded).
    pub seconds: f64,
    /// Relative RMSE of luminance over chart interiors, every mesh pooled.
    pub rel_rmse: f64,
    /// Σ candidate / Σ reference of luminance over the same texels (1: the means agree).
    pub ratio_of_means: f64,
}

/// Everything the Cycles comparison measured.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct CyclesComparison {
    /// Which texels Cycles baked.
    pub layout: CyclesLayout,
    /// The converged reference's samples per texel (a reused reference's own).
    pub reference_samples: u32,
    /// Texels per side: per mesh, or of the whole atlas.
    pub reference_resolution: u32,
    /// Cycles' bake time of the reference, seconds (a reused one's from its `bake.json`, 0
    /// if it gives none).
    pub reference_seconds: f64,
    /// Bounces of every Cycles bake: the service's bake's (0 bakes direct light only).
    pub bounces: u32,
    /// relight's sweep, per sub-texel count: (subsamples, points labelled by area samples).
    pub relight: Vec<(u32, Vec<CurvePoint>)>,
    /// Cycles on the reference's texels.
    pub cycles: Vec<CurvePoint>,
    /// Per Cycles point, in the same order: the time relight needs for its error.
    pub equal_error: Vec<EqualError>,
    /// The atlas layout's per-chart, per-mesh and whole-scene ratios of means per colour
    /// channel of `channels_of` against the reference (`eval::chart_channels`).
    #[serde(default)]
    pub channels: Vec<crate::chart_channels::ChannelRatios>,
    /// Which relight atlas `channels` measures (its sweep setting).
    #[serde(default)]
    pub channels_of: String,
    /// What was skipped and why.
    pub notes: Vec<String>,
    /// The commands that reproduce the Cycles side.
    pub commands: Vec<String>,
}

impl CyclesComparison {
    /// relight's curve at `subsamples`² sub-texel samples (empty if the sweep had none).
    pub fn relight_curve(&self, subsamples: u32) -> &[CurvePoint] {
        self.relight
            .iter()
            .find(|(n, _)| *n == subsamples)
            .map(|(_, points)| points.as_slice())
            .unwrap_or_default()
    }
}

/// relight's bake against Cycles at equal error.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct EqualError {
    /// The Cycles point's samples per texel.
    pub cycles_samples: u32,
    /// Its relative RMSE of luminance: the error relight must match.
    pub rel_rmse: f64,
    /// Its bake time, seconds.
    pub cycles_seconds: f64,
    /// On the front of relight's whole sweep (`pareto_front`: the fastest setting for each
    /// error); None where it does not reach that error.
    pub relight_seconds: Option<f64>,
    /// Cycles' time over `relight_seconds`: how many times faster relight is at that error.
    pub speed_up: Option<f64>,
    /// The two sweep settings around that error on the front ("n×n sub-texel, a area").
    pub relight_settings: Option<(String, String)>,
    /// The same on the curve of the service's own sub-texel count alone.
    pub service_seconds: Option<f64>,
    /// Cycles' time over `service_seconds`.
    pub service_speed_up: Option<f64>,
    /// Where even relight's fastest setting has less error than this Cycles point (no
    /// neighbours bracket it): that setting, and the speed-up it bounds from below
    /// (Cycles' time over its time).
    pub fastest_is_better: Option<(String, f64)>,
}

//! How a scene is baked: the options stored with every bake, their defaults, and the one
//! check that every option is in range (`BakeOptions::validate`).

use serde::{Deserialize, Serialize};

/// How a scene is baked: sub-texel and light samples, gutters, the seed, ray offsets, pruning
/// and bounced light. Stored with the bake; `validate` checks that every option is in range.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct BakeOptions {
    /// Sub-texel samples per side: n² jittered slots per texel.
    pub subsamples: u32,
    /// Samples per slot of each area light.
    pub area_samples: u32,
    /// Samples per slot of a directional light with a non-zero angular radius.
    pub directional_samples: u32,
    /// How many texels charts are dilated into their gutters.
    pub dilation: u32,
    /// Seed of every random choice (the slots' jitter, the light samples' rotations, the cells'
    /// bounce rays): the same scene, options and seed give the same bake, bit for bit.
    pub seed: u32,
    /// Start offset of bounce rays and of the cells' visibility tests, as a fraction of the
    /// scene's bounding-box diagonal. Shadow rays do not use it (since near-field emitters):
    /// they start and stop off the surfaces at their ends by those points' float error
    /// (`ray_spawn`), which scales with the coordinates, not the scene.
    pub ray_offset: f32,
    /// Closest distance at which a point or spot light's 1/d² is evaluated, as a fraction of
    /// the diagonal (default 1e-6: only a light practically on the surface is clamped). Area
    /// lights are sampled by solid angle and have no 1/d² to clamp, except triangles small and
    /// far enough to be sampled by area, which are never that close.
    pub min_light_distance: f32,
    /// Term blocks whose largest value is at most this fraction of their light's peak texel
    /// are dropped (0: keep everything). The error this implies is bounded and reported.
    #[serde(default)]
    pub prune_threshold: f32,
    /// Diffuse bounces of indirect light (0: direct light only). Bakes made before bounced
    /// light existed read as 0.
    #[serde(default)]
    pub bounces: u32,
    /// Bounce rays per cell (M).
    #[serde(default = "default_indirect_samples")]
    pub indirect_samples: u32,
    /// Side of the blocks cells are cut from, in texels.
    #[serde(default = "default_indirect_cell")]
    pub indirect_cell: u32,
    /// Side of the square, centred on the texel, over which its sub-texel slots are spread,
    /// as a fraction of the texel (1: the whole texel, a box filter over its area). Blender's
    /// bake spreads its samples over the central half (its barycentric differentials carry a
    /// factor ½), so matching Cycles texel for texel takes 0.5 (the eval's
    /// `cycles::CYCLES_TEXEL_FOOTPRINT`).
    #[serde(default = "default_texel_footprint")]
    pub texel_footprint: f32,
}

fn default_texel_footprint() -> f32 {
    1.0
}

/// Three bounces: in a room of albedo 0.5 they hold 1 − 0.5³ = 87.5 % of all bounced light
/// (the limit is ρ/(1 − ρ) of the direct light), and each further one costs a full gather
/// pass on every change for an eighth of what is left.
pub const DEFAULT_BOUNCES: u32 = 3;

fn default_indirect_samples() -> u32 {
    256
}

fn default_indirect_cell() -> u32 {
    8
}

impl Default for BakeOptions {
    fn default() -> Self {
        BakeOptions {
            subsamples: 2,
            area_samples: 16,
            directional_samples: 8,
            dilation: 2,
            seed: 1,
            ray_offset: 1e-4,
            min_light_distance: 1e-6,
            prune_threshold: 0.0,
            bounces: DEFAULT_BOUNCES,
            indirect_samples: default_indirect_samples(),
            indirect_cell: default_indirect_cell(),
            texel_footprint: default_texel_footprint(),
        }
    }
}

/// Bake options out of range: the option, its value and the range it must lie in.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error("{0}")]
pub struct InvalidOptions(pub String);

impl BakeOptions {
    /// Every option in its range, or the first that is not.
    pub fn validate(&self) -> Result<(), InvalidOptions> {
        self.check().map_err(InvalidOptions)
    }

    fn check(&self) -> Result<(), String> {
        if !(1..=8).contains(&self.subsamples) {
            return Err(format!(
                "subsamples {} must be 1..=8 per texel side",
                self.subsamples
            ));
        }
        if !(1..=4096).contains(&self.area_samples) {
            return Err(format!(
                "area samples {} must be 1..=4096",
                self.area_samples
            ));
        }
        if !(1..=4096).contains(&self.directional_samples) {
            return Err(format!(
                "directional samples {} must be 1..=4096",
                self.directional_samples
            ));
        }
        if self.dilation > 16 {
            return Err(format!(
                "dilation {} must be at most 16 texels",
                self.dilation
            ));
        }
        if !(self.ray_offset.is_finite() && self.ray_offset > 0.0 && self.ray_offset < 0.01) {
            return Err(format!(
                "ray offset {} must be in (0, 0.01) of the scene size",
                self.ray_offset
            ));
        }
        if !(self.min_light_distance.is_finite()
            && self.min_light_distance > 0.0
            && self.min_light_distance < 0.1)
        {
            return Err(format!(
                "min light distance {} must be in (0, 0.1) of the scene size",
                self.min_light_distance
            ));
        }
        if !(self.texel_footprint > 0.0 && self.texel_footprint <= 1.0) {
            return Err(format!(
                "texel footprint {} must be in (0, 1] of a texel",
                self.texel_footprint
            ));
        }
        if self.bounces > 16 {
            return Err(format!("bounces {} must be at most 16", self.bounces));
        }
        if !(1..=16384).contains(&self.indirect_samples) {
            return Err(format!(
                "indirect samples {} must be 1..=16384 per cell",
                self.indirect_samples
            ));
        }
        if !(1..=32).contains(&self.indirect_cell) {
            return Err(format!(
                "indirect cell {} must be 1..=32 texels",
                self.indirect_cell
            ));
        }
        if !(self.prune_threshold.is_finite() && (0.0..1.0).contains(&self.prune_threshold)) {
            return Err(format!(
                "prune threshold {} must be in [0, 1)",
                self.prune_threshold
            ));
        }
        Ok(())
    }
}

//! What one evaluation run does: the atlas, the states, the sample counts of every sweep and of
//! the references, and the prune thresholds, chosen from the command's few options.
//!
//! The references are independent of what they judge: they use another seed (so another set
//! of sub-texel positions and light-sample rotations), more sub-texel samples and many more
//! light samples. Sharing the seed would make a 64-sample rebake the first quarter of a
//! 256-sample reference (the R2 sequence is nested) and understate its error.

use serde::{Deserialize, Serialize};

use relight_core::bake::BakeOptions;
use relight_core::scene::MIN_TILE_SIZE;
use relight_core::scene::{AtlasSpec, SceneOverrides};

/// The command's options.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct EvalOptions {
    /// Scene overrides (toggleable objects, static lights, tile size, layout); `atlas_size`
    /// here replaces the evaluation's default atlas.
    pub overrides: SceneOverrides,
    /// Random states to reach (default 24; quick 4).
    pub states: Option<usize>,
    /// Tiny sizes and counts, for tests.
    pub quick: bool,
    /// Bounces of the service's bake (default `bake::DEFAULT_BOUNCES`).
    pub bounces: Option<u32>,
    /// Blender Cycles as a second baker in figure 1 (`--cycles-python`); None skips it.
    pub cycles: Option<super::cycles::CyclesOptions>,
}

/// Seed of the references' samples: anything far from the bakes' seed.
pub const REFERENCE_SEED: u32 = 0x00c0_ffee;
/// Seed of the random states.
pub const STATE_SEED: u64 = 2017;

/// What one run does: the atlas, the states, and the bake options, sample counts and
/// thresholds of every experiment, chosen from `EvalOptions`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Plan {
    /// Tiny sizes and counts, for tests (`--quick`).
    pub quick: bool,
    /// Atlas side, texels (default 256; quick 64).
    pub atlas_size: u32,
    /// Tile side: the override, else the scene's own tile scaled with the atlas (so a tile
    /// covers the same part of the scene as in the scene's own atlas), at least 4 texels.
    pub tile_size: u32,
    /// Random states to reach (default 24; quick 4).
    pub states: usize,
    /// Seed of the random states (`STATE_SEED`).
    pub state_seed: u64,
    /// The bake the service would use: `BakeOptions::default()` (the states are reached from it).
    pub bake: BakeOptions,
    /// Figure 1: area-light samples × sub-texel samples per side, each a full bake.
    pub sweep_area_samples: Vec<u32>,
    /// Figure 1's sub-texel samples per side (n is n × n per texel).
    pub sweep_subsamples: Vec<u32>,
    /// Figure 1's converged reference of the initial state.
    pub reference: BakeOptions,
    /// Figures 2–4: each state's converged reference.
    pub state_reference: BakeOptions,
    /// Figure 2: rebake at these area-light sample counts (the bake's sub-texel samples).
    pub rebake_area_samples: Vec<u32>,
    /// Figure 3.
    pub prune_thresholds: Vec<f32>,
    /// Recomposite timings are the median of this many runs (they take milliseconds).
    pub timing_repeats: usize,
    /// The indirect axis: bounce counts, each a full bake.
    pub sweep_bounces: Vec<u32>,
}

impl Plan {
    /// The plan for `options`: the full evaluation, or tiny sizes and counts with `quick`.
    /// Without a tile-size override `tile_size` is 0 until `resolve_tile_size`.
    pub fn new(options: &EvalOptions) -> Plan {
        let bake = BakeOptions {
            bounces: options
                .bounces
                .unwrap_or(relight_core::bake::DEFAULT_BOUNCES),
            ..BakeOptions::default()
        };
        let reference = |area_samples, subsamples| BakeOptions {
            area_samples,
            directional_samples: area_samples,
            subsamples,
            seed: REFERENCE_SEED,
            ..bake.clone()
        };
        if options.quick {
            let bake = BakeOptions {
                area_samples: 4,
                ..bake
            };
            Plan {
                quick: true,
                atlas_size: options.overrides.atlas_size.unwrap_or(64),
                tile_size: options.overrides.tile_size.unwrap_or(0),
                states: options.states.unwrap_or(4),
                state_seed: STATE_SEED,
                sweep_area_samples: vec![1, 4, 16],
                sweep_subsamples: vec![1, 2],
                reference: reference(64, 4),
                state_reference: reference(16, 4),
                rebake_area_samples: vec![1, 4, 16],
                prune_thresholds: vec![0.0, 1e-3, 1e-2, 1e-1],
                timing_repeats: 2,
                sweep_bounces: vec![0, 1, 3],
                bake,
            }
        } else {
            Plan {
                quick: false,
                atlas_size: options.overrides.atlas_size.unwrap_or(256),
                tile_size: options.overrides.tile_size.unwrap_or(0),
                states: options.states.unwrap_or(24),
                state_seed: STATE_SEED,
                sweep_area_samples: vec![1, 2, 4, 8, 16, 32, 64],
                // 4 × 4: at shadow edges the texel's area, not the light, is what is left
                // to sample once the light samples are many.
                sweep_subsamples: vec![1, 2, 4],
                reference: reference(256, 4),
                state_reference: reference(64, 4),
                rebake_area_samples: vec![1, 4, 16, 64],
                prune_thresholds: vec![0.0, 1e-4, 1e-3, 1e-2, 3e-2, 1e-1],
                timing_repeats: 5,
                sweep_bounces: vec![0, 1, 2, 3, 4, 6],
                bake,
            }
        }
    }

    /// Every bake of the plan spreads its sub-texel samples over `footprint` of the texel
    /// (`BakeOptions::texel_footprint`): to estimate the same texel values as another baker.
    pub fn set_texel_footprint(&mut self, footprint: f32) {
        for options in [
            &mut self.bake,
            &mut self.reference,
            &mut self.state_reference,
        ] {
            options.texel_footprint = footprint;
        }
    }

    /// Without a tile-size override: the scene's own tile (in its own atlas `native`) scaled
    /// to this plan's atlas, so the atlas keeps its number of tiles.
    pub fn resolve_tile_size(&mut self, native: AtlasSpec) {
        if self.tile_size == 0 {
            let scaled = (native.tile_size as u64 * self.atlas_size as u64
                / native.width.max(1) as u64) as u32;
            self.tile_size = scaled.clamp(MIN_TILE_SIZE, self.atlas_size.max(MIN_TILE_SIZE));
        }
    }

    /// The steps `run` reports progress over.
    pub fn steps(&self) -> u64 {
        let sweep = (self.sweep_area_samples.len() * self.sweep_subsamples.len()) as u64;
        1 + sweep
            + 1
            + 1
            + self.states as u64
            + self.prune_thresholds.len() as u64
            + 1
            + 1
            + self.sweep_bounces.len() as u64
    }
}

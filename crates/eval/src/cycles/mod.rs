//! Blender Cycles as a second baker in `relight eval` (`--cycles-python PATH`, opt-in): the
//! bake-quality chart gains Cycles' own time-against-error curve beside relight's, both
//! measured against one converged Cycles reference, so "relight is N× faster at equal error"
//! is a measurement, not a claim.
//!
//! The oracle's scripts (`cycles_bake.py`, `atlas_vs_meshes.py`; `../shared/oracle` unless
//! `--oracle DIR`) run under the given python with `bpy`. They are not part of relight and not
//! copied into it: this module only starts them and reads what they print.
//!
//! Two layouts (`CyclesLayout`):
//!
//! - **atlas** (the default: equal footprint). The scene is written back with relight's own
//!   atlas UVs as TEXCOORD_1 (`scene::rewrite`, as `relight unwrap` does) and Cycles bakes
//!   that atlas in one image (`cycles_bake.py --out`) at the atlas size. Every baker's texel
//!   is then the same patch of surface. Cycles jitters its samples over the central half of
//!   each texel (Blender's bake differentials carry a factor ½), so `eval::run` bakes relight
//!   with `CYCLES_TEXEL_FOOTPRINT` too: both estimate the same mean, compared texel by texel
//!   with no resampling (`compare_atlases`).
//! - **per-mesh** (issue 13's own set-up). `cycles_bake.py --per-mesh`, `resolution`² per
//!   mesh over its TEXCOORD_1; relight's atlases are compared by the oracle's
//!   `atlas_vs_meshes.py` (bilinear resampling onto the reference's texels), so relight's
//!   texels and Cycles' cover different patches: its error floors near 1 % at shadow edges
//!   whatever its samples, a difference of footprint, not of accuracy.
//!
//! In both, the reference has `reference_samples` (1024) at the bake's bounce count
//! (`--direct-only` for 0), emitters kept as lights; Cycles' curve is the same bake with
//! another seed at each of `samples`, timed by Cycles' own bake time (import and set-up
//! excluded, as issue 13 timed it); all errors are over chart interiors (reference coverage
//! eroded by 2 texels), relative RMSE of luminance Y pooled over every mesh.
//!
//! Equal error: for each Cycles point, the time relight needs for the same error on the front
//! of its whole sweep (`pareto_front`), interpolated in log–log between its two neighbours;
//! the ratio of the two times is the speed-up (and the service's own curve beside it).

mod atlas_scene;
mod compare;
mod comparison;
mod cycles_bake;
mod equal_error;
#[cfg(test)]
mod fixtures;
mod layout;
mod options;
mod per_mesh;
mod reference;
mod spot_penumbra;
mod texel;

pub use compare::{compare, RelightAtlas};
pub use comparison::{CurvePoint, CyclesComparison, EqualError};
pub use equal_error::{pareto_front, time_at_error};
pub use layout::CyclesLayout;
pub use options::CyclesOptions;
pub use per_mesh::compare_per_mesh;
pub use spot_penumbra::spot_penumbra_texels;
pub use texel::{CYCLES_TEXEL_FOOTPRINT, LUX_PER_CYCLES_TEXEL};

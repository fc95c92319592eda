//! relight: bake a glTF scene's light maps once, then relight them live.
//!
//! The data flows one way: `scene` (glTF → triangles, lights, marks) → `bake` (texels,
//! shadow rays, condition-keyed terms) → `store` (the bake on disk) → `cache` (tiles, the
//! term↔tile index, weights, dirty sets, versions) → `compose` (a tile for a state) →
//! `live` (the session: a state, its dirty tiles, the versioned tile store) → `encode` (EXR,
//! PNG) → `server` (HTTP over a live session); `eval` sits beside `server` and measures speed
//! against accuracy with all of them. `state` and `lightmap` are the shared vocabulary. The
//! command line (`src/cli/`, part of the binary) decides where bakes come from and go.
//! docs/architecture.md describes the model, the data flow, the module map and the
//! invariants.

pub mod bake;
pub mod cache;
pub mod compose;
pub mod encode;
pub mod eval;
pub mod files;
pub mod lightmap;
pub mod live;
pub mod scene;
pub mod server;
pub mod state;
pub mod store;

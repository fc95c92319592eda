//! relight's core: bake a glTF scene's light maps once, then relight them live.
//!
//! The data flows one way: `scene` (glTF → triangles, lights, marks) → `bake` (texels,
//! shadow rays, condition-keyed terms) → `store` (the bake on disk) → `cache` (tiles, the
//! term↔tile index, weights, dirty sets, versions) → `compose` (a tile for a state) →
//! `live` (the session: a state, its dirty tiles, the versioned tile store) → `encode` (EXR,
//! PNG). `state` and `lightmap` are the shared vocabulary, `files` the careful reads and
//! writes, `error_chain` an error and its causes on one line. The crates beside this one
//! take it from there: `relight-server` (HTTP over a live session) and `relight-eval`
//! (speed against accuracy); this crate knows neither. The `relight` binary's command line
//! decides where bakes come from and go.
//! docs/architecture.md describes the model, the data flow, the crates, the module map and
//! the invariants.

#![deny(missing_docs)]

pub mod bake;
pub mod cache;
pub mod compose;
pub mod encode;
pub mod files;
pub mod lightmap;
pub mod live;
pub mod scene;
pub mod state;
pub mod store;

/// `error`'s message and every cause under it, joined by ": ", as `anyhow`'s `{:#}` prints
/// them: each error of this crate that wraps another says only where it happened.
pub fn error_chain(error: &dyn std::error::Error) -> String {
    let mut message = error.to_string();
    let mut cause = error.source();
    while let Some(inner) = cause {
        message = format!("{message}: {inner}");
        cause = inner.source();
    }
    message
}

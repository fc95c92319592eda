//! `relight rebake SCENE --set ... -o FILE`: the reference. One state baked from scratch, with
//! the same samples as a bake but no terms.
//!
//! On purpose this goes straight from the scene to `bake::rebake` and never through the
//! store, the cache or compose: it is what those are checked against, so it must not share
//! their code paths.

use std::path::Path;

use anyhow::Result;

use relight_core::bake;
use relight_core::scene::load_scene;
use relight_core::state::{apply_sets, LightingState};

use super::args::{BakeArgs, SceneArgs, StateOutput};

pub fn run(
    scene: &Path,
    scene_args: &SceneArgs,
    bake_args: &BakeArgs,
    state_output: &StateOutput,
) -> Result<()> {
    state_output.check()?;
    let overrides = scene_args.overrides();
    let options = bake_args.options();
    options.validate()?;
    let scene_data = load_scene(scene, &overrides)?;
    let initial = LightingState::initial(scene_data.lights.len(), scene_data.objects.len());
    let state = apply_sets(&scene_data, &initial, &state_output.sets)?;
    let started = std::time::Instant::now();
    let map = bake::rebake(&scene_data, &options, &state);
    eprintln!(
        "rebaked {}×{} in {:.2} s",
        map.width,
        map.height,
        started.elapsed().as_secs_f64()
    );
    state_output.write(&map)
}

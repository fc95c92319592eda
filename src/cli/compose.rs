//! `relight compose BAKE --set ... -o FILE`: the light map of one state, composed from a bake.

use std::path::Path;

use anyhow::Result;

use relight::cache::{Model, TileIndex};
use relight::state::{apply_sets, LightingState};
use relight::{compose, store};

use super::args::StateOutput;

pub fn run(bake_dir: &Path, model: Model, state_output: &StateOutput) -> Result<()> {
    let (baked, _) = store::load(bake_dir)?;
    let initial = LightingState::initial(baked.lights.len(), baked.objects.len());
    let state = apply_sets(&baked, &initial, &state_output.sets)?;
    let map = compose::compose_state(&baked, &TileIndex::new(&baked), &state, model);
    state_output.write(&map)
}

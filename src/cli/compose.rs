//! `relight compose BAKE --set ... -o FILE`: the light map of one state, composed from a bake.

use std::path::Path;

use anyhow::Result;

use relight::cache::{Model, TileIndex};
use relight::state::{apply_sets, LightingState};
use relight::{compose, store};

use super::args::StateOutput;

pub fn run(bake_dir: &Path, model: Model, state_output: &StateOutput) -> Result<()> {
    state_output.check()?;
    let (baked, _) = store::load(bake_dir)?;
    let initial = LightingState::initial(baked.lights.len(), baked.objects.len());
    let state = apply_sets(&baked, &initial, &state_output.sets)?;
    let index = TileIndex::new(&baked);
    let started = std::time::Instant::now();
    let map = compose::compose_state(&baked, &index, &state, model);
    eprintln!(
        "composed {}×{} ({} terms) in {:.1} ms",
        map.width,
        map.height,
        baked.terms.len(),
        started.elapsed().as_secs_f64() * 1e3
    );
    state_output.write(&map)
}

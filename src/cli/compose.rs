//! `relight compose BAKE --set ... -o FILE`: the light map of one state, composed from a bake.

use std::path::Path;

use anyhow::{bail, Context, Result};

use relight_core::cache::{Model, TileIndex};
use relight_core::lightmap::LightMap;
use relight_core::state::{apply_sets, LightingState};
use relight_core::{compose, store};

use super::args::StateOutput;

pub fn run(
    bake_dir: &Path,
    model: Model,
    page: Option<u32>,
    state_output: &StateOutput,
) -> Result<()> {
    state_output.check()?;
    let (baked, _) = store::load(bake_dir)?;
    let atlas = baked.atlas;
    if let Some(page) = page.filter(|&p| p >= atlas.pages) {
        bail!(
            "--page {page}: the bake has {} page{} (pages count from 0)",
            atlas.pages,
            if atlas.pages == 1 { "" } else { "s" }
        );
    }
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
    match page {
        None => state_output.write(&map),
        // Page p is rows [p·h, (p + 1)·h) of the stacked atlas.
        Some(page) => {
            let rows = atlas.page_height() as usize;
            let row_floats = map.width as usize * 4;
            let start = page as usize * rows * row_floats;
            let rgba = map
                .rgba
                .get(start..start + rows * row_floats)
                .context("the page's rows are past the light map")?
                .to_vec();
            state_output.write(&LightMap {
                width: map.width,
                height: rows as u32,
                rgba,
            })
        }
    }
}

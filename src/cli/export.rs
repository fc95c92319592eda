//! `relight export BAKE -o FILE`: the poster's B, C(l) and S(m→l) as layers of one EXR.

use std::path::Path;

use anyhow::Result;

use relight_core::store;

pub fn run(bake: &Path, output: &Path) -> Result<()> {
    let (baked, _) = store::load(bake)?;
    let layers = store::export::export_poster_exr(&baked, output)?;
    eprintln!(
        "wrote {layers} layers (B, C(light), S(object->light)) to {}",
        output.display()
    );
    Ok(())
}

//! The scene the atlas layout's Cycles bakes: the input written again as a .glb with relight's
//! own atlas as TEXCOORD_1 (`scene::rewrite`, as `relight unwrap` does), so both bakers' texels
//! are the same patches of surface.

use std::path::{Path, PathBuf};

use anyhow::{ensure, Context, Result};

use relight_core::scene::rewrite::{self, Container};
use relight_core::scene::{load_scene_with_source, Scene, SceneOverrides};

/// Writes `scene_path` again as a .glb at `output` with `scene`'s atlas UVs as TEXCOORD_1
/// (`scene::rewrite`), after checking that loading it with `overrides` gives that atlas.
pub(super) fn write_atlas_scene(
    scene_path: &Path,
    scene: &Scene,
    overrides: &SceneOverrides,
    output: &Path,
) -> Result<PathBuf> {
    let (loaded, source) = load_scene_with_source(scene_path, overrides)
        .with_context(|| format!("loading {} with its source", scene_path.display()))?;
    ensure!(
        loaded.atlas == scene.atlas && loaded.triangles.len() == scene.triangles.len(),
        "{} laid out again is not the atlas the bake uses",
        scene_path.display()
    );
    let written = rewrite::rewrite(&loaded, &source, Container::Glb)
        .with_context(|| format!("writing {} with relight's atlas UVs", scene_path.display()))?;
    relight_core::files::write_atomic(output, &written.bytes)
        .map_err(|e| anyhow::anyhow!("cannot write {}: {}", e.path.display(), e.source))?;
    Ok(output.to_path_buf())
}

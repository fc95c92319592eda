//! The steps a command runs end to end: load a scene, bake it into a bake directory, and
//! decide whether an existing bake is still current for a scene file and options (so that
//! `serve` can reuse it).

use std::path::Path;

use anyhow::{Context, Result};

use crate::bake::{self, Bake, BakeOptions};
use crate::scene::{load_scene, Scene, SceneOverrides};
use crate::store::{self, Manifest, SceneRecord};

impl crate::state::StateNames for Scene {
    fn light_names(&self) -> Vec<(&str, bool)> {
        self.lights
            .iter()
            .map(|l| (l.name.as_str(), l.is_static))
            .collect()
    }
    fn object_names(&self) -> Vec<&str> {
        self.objects.iter().map(|o| o.name.as_str()).collect()
    }
}

pub fn scene_record(scene_path: &Path, scene: &Scene, overrides: &SceneOverrides) -> SceneRecord {
    SceneRecord {
        path: scene_path.display().to_string(),
        hash: scene.content_hash.clone(),
        overrides: serde_json::to_value(overrides).unwrap_or_default(),
    }
}

/// Bakes `scene_path` into the directory `out`; returns the bake, its manifest and seconds.
pub fn bake_to_dir(
    scene_path: &Path,
    overrides: &SceneOverrides,
    options: &BakeOptions,
    out: &Path,
    progress: &(dyn Fn(u64) + Sync),
) -> Result<(Bake, Manifest, f64)> {
    options
        .validate()
        .map_err(anyhow::Error::msg)
        .context("bad bake options")?;
    let scene = load_scene(scene_path, overrides)?;
    let started = std::time::Instant::now();
    let baked = bake::bake(&scene, options, progress);
    let seconds = started.elapsed().as_secs_f64();
    let manifest = store::save(&baked, scene_record(scene_path, &scene, overrides), out)
        .with_context(|| format!("writing the bake to {}", out.display()))?;
    Ok((baked, manifest, seconds))
}

/// Whether the bake at `bake_dir` was made from this very scene content, overrides and options.
pub fn bake_is_current(
    bake_dir: &Path,
    scene: &Scene,
    overrides: &SceneOverrides,
    options: &BakeOptions,
) -> bool {
    match store::read_manifest(bake_dir) {
        Ok(manifest) => {
            manifest.scene.hash == scene.content_hash
                && manifest.options == *options
                && manifest.scene.overrides == serde_json::to_value(overrides).unwrap_or_default()
        }
        Err(_) => false,
    }
}

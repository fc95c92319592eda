//! Baking a scene into a bake directory, and reusing that bake while it is current.
//!
//! A bake records where it came from (`SceneRecord`: the scene path, the content hash of the
//! scene file and everything it references, the overrides, the unwrapper if one made UVs) and
//! its options; it is current for
//! a scene as long as all of those are unchanged. These functions know no default paths: the
//! command line (`src/cli/`) decides which scene and which directory.

use std::path::{Path, PathBuf};

use crate::bake::{self, Bake, BakeOptions, BakeTimings, InvalidOptions};
use crate::scene::{load_scene, Scene, SceneError, SceneOverrides};
use crate::store::{self, Manifest, SceneRecord, StoreError};

/// Why a scene could not be baked into (or reused from) a bake directory.
#[derive(Debug, thiserror::Error)]
pub enum ReuseError {
    /// The bake options are out of range.
    #[error("bad bake options: {0}")]
    Options(#[from] InvalidOptions),
    /// The scene file did not load.
    #[error("loading {}", path.display())]
    Scene {
        /// The scene file.
        path: PathBuf,
        /// Why it was refused (boxed: a scene error is large, and rare).
        #[source]
        source: Box<SceneError>,
    },
    /// The bake could not be written.
    #[error("writing the bake to {}", path.display())]
    Save {
        /// The bake directory.
        path: PathBuf,
        /// What failed.
        #[source]
        source: StoreError,
    },
}

/// How a bake of a scene came to be.
#[derive(Clone, Debug, PartialEq)]
pub enum Provenance {
    /// The cached bake was current and was reused.
    Reused,
    /// Baked now (there was no current bake), in this many seconds.
    Baked {
        /// Wall-clock seconds the whole bake took.
        seconds: f64,
    },
}

/// A scene loaded once, and its bake.
pub struct Obtained {
    /// The scene as loaded from the scene path.
    pub scene: Scene,
    /// Its bake, reused or made now.
    pub bake: Bake,
    /// The bake's manifest, as on disk in the bake directory.
    pub manifest: Manifest,
    /// Whether the bake was reused or made now.
    pub provenance: Provenance,
}

/// What a bake of `scene`, loaded from `scene_path` with `overrides`, records about its origin.
pub fn scene_record(scene_path: &Path, scene: &Scene, overrides: &SceneOverrides) -> SceneRecord {
    SceneRecord {
        path: scene_path.display().to_string(),
        hash: scene.content_hash.clone(),
        overrides: serde_json::to_value(overrides).unwrap_or_default(),
        unwrapper: unwrapper_of(scene),
    }
}

/// The unwrapper that made `scene`'s UVs, if any mesh was unwrapped: part of a bake's record,
/// so a bake by another unwrapper (version) is not reused.
fn unwrapper_of(scene: &Scene) -> Option<String> {
    scene
        .report
        .unwrap
        .as_ref()
        .map(|_| crate::scene::unwrap::UNWRAPPER.to_string())
}

/// Bakes `scene` (loaded from `scene_path` with `overrides`) into the directory `out`;
/// returns the bake, its manifest and how long the bake's phases took.
pub fn bake_into(
    scene_path: &Path,
    scene: &Scene,
    overrides: &SceneOverrides,
    options: &BakeOptions,
    out: &Path,
    progress: &(dyn Fn(u64) + Sync),
) -> Result<(Bake, Manifest, BakeTimings), ReuseError> {
    options.validate()?;
    let (baked, timings) = bake::bake_timed(scene, options, progress);
    let manifest =
        store::save(&baked, scene_record(scene_path, scene, overrides), out).map_err(|source| {
            ReuseError::Save {
                path: out.to_path_buf(),
                source,
            }
        })?;
    Ok((baked, manifest, timings))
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
                && manifest.scene.unwrapper == unwrapper_of(scene)
        }
        Err(_) => false,
    }
}

/// Loads `scene_path` once, then loads the bake in `bake_dir` if it is current for it, or
/// bakes it there (also when the cached bake is damaged). `progress` gets the number of tiles
/// just baked.
pub fn bake_or_reuse(
    scene_path: &Path,
    bake_dir: &Path,
    overrides: &SceneOverrides,
    options: &BakeOptions,
    progress: &(dyn Fn(u64) + Sync),
) -> Result<Obtained, ReuseError> {
    options.validate()?;
    let scene = load_scene(scene_path, overrides).map_err(|source| ReuseError::Scene {
        path: scene_path.to_path_buf(),
        source: Box::new(source),
    })?;
    if bake_is_current(bake_dir, &scene, overrides, options) {
        match store::load(bake_dir) {
            Ok((bake, manifest)) => {
                return Ok(Obtained {
                    scene,
                    bake,
                    manifest,
                    provenance: Provenance::Reused,
                })
            }
            Err(error) => {
                tracing::warn!("the cached bake cannot be used ({error}); baking again")
            }
        }
    }
    let (bake, manifest, timings) =
        bake_into(scene_path, &scene, overrides, options, bake_dir, progress)?;
    Ok(Obtained {
        scene,
        bake,
        manifest,
        provenance: Provenance::Baked {
            seconds: timings.total,
        },
    })
}

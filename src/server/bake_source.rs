//! Where `relight serve` gets its bake. A `.bake` directory is loaded as it is. A scene file
//! is baked into a cache directory (`out/<scene>.bake` by default), and that bake is reused
//! for as long as it is current: same scene content (the scene file and everything it
//! references, by hash), same overrides, same bake options (`workflow::bake_is_current`).
//! With no argument the default scene is served, `scenes/cornell.gltf`, cached in
//! `out/cornell.bake`.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};

use crate::bake::{Bake, BakeOptions};
use crate::scene::{load_scene, SceneOverrides};
use crate::{store, workflow};

/// The scene `relight serve` serves when given none.
pub const DEFAULT_SCENE: &str = "scenes/cornell.gltf";
/// Where bakes of scene files are cached.
pub const DEFAULT_CACHE_DIR: &str = "out";

#[derive(Clone, Debug, PartialEq, Eq)]
pub enum BakeSource {
    /// A finished bake directory, loaded as it is.
    Bake(PathBuf),
    /// A scene file, baked into `bake_dir` unless the bake there is current.
    Scene { scene: PathBuf, bake_dir: PathBuf },
}

/// How the bake came to be.
#[derive(Clone, Debug, PartialEq)]
pub enum Provenance {
    /// Loaded from a bake directory given directly.
    Loaded,
    /// The cached bake was current and was reused.
    Reused,
    /// Baked now (there was no current bake), in this many seconds.
    Baked { seconds: f64 },
}

impl BakeSource {
    /// `relight serve [SCENE_OR_BAKE]`: no argument → the default scene; a path ending in
    /// `.bake` or naming a directory → that bake; any other path → that scene, cached in
    /// `cache_dir/<stem>.bake` (`<stem>-<ext>.bake` for an extension other than `.gltf`, so
    /// `x.gltf` and `x.glb` do not evict each other).
    pub fn from_argument(argument: Option<&Path>, cache_dir: &Path) -> BakeSource {
        let Some(path) = argument else {
            return BakeSource::Scene {
                scene: DEFAULT_SCENE.into(),
                bake_dir: cache_dir.join("cornell.bake"),
            };
        };
        let extension = path
            .extension()
            .and_then(|e| e.to_str())
            .map(str::to_ascii_lowercase);
        if extension.as_deref() == Some("bake") || path.is_dir() {
            return BakeSource::Bake(path.to_path_buf());
        }
        let stem = path
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_else(|| "scene".into());
        let name = match extension.as_deref() {
            Some("gltf") | None => format!("{stem}.bake"),
            Some(other) => format!("{stem}-{other}.bake"),
        };
        BakeSource::Scene {
            scene: path.to_path_buf(),
            bake_dir: cache_dir.join(name),
        }
    }
}

/// Loads or bakes. `overrides` and `options` apply to a scene source only (a finished bake
/// carries its own). `progress` gets the number of tiles just baked.
pub fn obtain_bake(
    source: &BakeSource,
    overrides: &SceneOverrides,
    options: &BakeOptions,
    progress: &(dyn Fn(u64) + Sync),
) -> Result<(Bake, Provenance)> {
    match source {
        BakeSource::Bake(dir) => {
            let (bake, _) =
                store::load(dir).with_context(|| format!("loading the bake {}", dir.display()))?;
            Ok((bake, Provenance::Loaded))
        }
        BakeSource::Scene {
            scene: scene_path,
            bake_dir,
        } => {
            options
                .validate()
                .map_err(anyhow::Error::msg)
                .context("bad bake options")?;
            let scene = load_scene(scene_path, overrides)
                .with_context(|| format!("loading {}", scene_path.display()))?;
            if workflow::bake_is_current(bake_dir, &scene, overrides, options) {
                match store::load(bake_dir) {
                    Ok((bake, _)) => return Ok((bake, Provenance::Reused)),
                    Err(error) => {
                        tracing::warn!("the cached bake cannot be used ({error}); baking again")
                    }
                }
            }
            drop(scene);
            let (bake, _, seconds) =
                workflow::bake_to_dir(scene_path, overrides, options, bake_dir, progress)?;
            Ok((bake, Provenance::Baked { seconds }))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn arguments_name_their_source() {
        let out = Path::new("out");
        assert_eq!(
            BakeSource::from_argument(None, out),
            BakeSource::Scene {
                scene: DEFAULT_SCENE.into(),
                bake_dir: "out/cornell.bake".into()
            }
        );
        assert_eq!(
            BakeSource::from_argument(Some(Path::new("x/gallery.bake")), out),
            BakeSource::Bake("x/gallery.bake".into())
        );
        assert_eq!(
            BakeSource::from_argument(Some(Path::new("scenes/gallery.gltf")), out),
            BakeSource::Scene {
                scene: "scenes/gallery.gltf".into(),
                bake_dir: "out/gallery.bake".into()
            }
        );
        assert_eq!(
            BakeSource::from_argument(Some(Path::new("scenes/cornell.glb")), out),
            BakeSource::Scene {
                scene: "scenes/cornell.glb".into(),
                bake_dir: "out/cornell-glb.bake".into()
            }
        );
    }
}

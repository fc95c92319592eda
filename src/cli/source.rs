//! Where `relight serve` gets its bake. A `.bake` directory is loaded as it is. A scene file
//! is baked into a cache directory (`out/<scene>.bake` by default), and that bake is reused
//! for as long as it is current: same scene content (the scene file and everything it
//! references, by hash), same overrides, same bake options (`store::reuse::bake_or_reuse`).
//! With no argument the default scene is served, `scenes/cornell.gltf`, cached in
//! `out/cornell.bake`.

use std::path::{Path, PathBuf};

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

    /// Moved here from the integration test of bake reuse, which can no longer reach
    /// `BakeSource` (it belongs to the binary): an existing directory is a bake whatever its
    /// name, and a scene's cache is named by its stem.
    #[test]
    fn a_directory_is_a_bake_and_a_scene_is_cached_by_its_stem() {
        let dir = tempfile::tempdir().expect("temp dir");
        let scene = dir.path().join("scenes/cornell.gltf");
        let source = BakeSource::from_argument(Some(&scene), &dir.path().join("out"));
        let BakeSource::Scene { bake_dir, .. } = &source else {
            panic!("a scene source")
        };
        assert_eq!(bake_dir, &dir.path().join("out/cornell.bake"));
        let direct = BakeSource::from_argument(Some(dir.path()), Path::new("unused"));
        assert_eq!(direct, BakeSource::Bake(dir.path().to_path_buf()));
    }
}

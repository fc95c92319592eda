//! The scene a bake was made from, as it was baked: the bake's manifest records the scene
//! file (`manifest.scene.path`, relative to the directory `relight serve` started in), the
//! overrides it was loaded with and its content hash; the file is loaded with those
//! overrides and must still hash to what was baked, or its geometry would not match the
//! light map.

use std::path::Path;

use super::scene_glb_error::SceneGlbError;
use relight_core::scene::{load_scene, Scene, SceneOverrides};
use relight_core::store;

/// The scene a bake was made from, as it was baked (or an error naming why not).
pub(super) fn load_recorded_scene(dir: &Path) -> Result<Scene, SceneGlbError> {
    let manifest = store::read_manifest(dir).map_err(|error| SceneGlbError::Manifest {
        dir: dir.to_path_buf(),
        error,
    })?;
    let record = manifest.scene;
    let overrides: SceneOverrides =
        serde_json::from_value(record.overrides).map_err(|error| SceneGlbError::Overrides {
            dir: dir.to_path_buf(),
            error,
        })?;
    let path = Path::new(&record.path);
    if !path.is_file() {
        return Err(SceneGlbError::SceneMissing {
            scene: path.to_path_buf(),
            dir: dir.to_path_buf(),
        });
    }
    let scene = load_scene(path, &overrides).map_err(|error| SceneGlbError::LoadScene {
        scene: path.to_path_buf(),
        error: Box::new(error),
    })?;
    if scene.content_hash != record.hash {
        return Err(SceneGlbError::SceneChanged {
            scene: path.to_path_buf(),
            dir: dir.to_path_buf(),
            hash: scene.content_hash,
            baked: record.hash,
        });
    }
    Ok(scene)
}

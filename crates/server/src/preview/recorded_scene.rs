//! The scene a bake was made from, as it was baked: the bake's manifest records the scene
//! file (`manifest.scene.path`, relative to the directory `relight serve` started in), the
//! overrides it was loaded with and its content hash; the file is loaded with those
//! overrides and must still hash to what was baked, or its geometry would not match the
//! light map.

use std::path::Path;

use super::scene_glb::SceneGlbError;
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

#[cfg(test)]
mod tests {
    use axum::extract::State;
    use axum::response::IntoResponse;

    use super::*;
    use crate::preview::{scene_glb, SceneGlb};
    use crate::AppState;

    /// A small cornell baked from a copy of the scene files in a temp dir, so they can be
    /// changed and removed.
    fn baked_copy() -> (
        tempfile::TempDir,
        std::path::PathBuf,
        relight_core::bake::Bake,
    ) {
        let dir = tempfile::tempdir().expect("temp dir");
        let scenes = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenes");
        for file in ["cornell.gltf", "cornell.bin"] {
            std::fs::copy(scenes.join(file), dir.path().join(file)).expect("copy the scene");
        }
        let overrides = SceneOverrides {
            atlas_size: Some(64),
            tile_size: Some(16),
            ..Default::default()
        };
        let options = relight_core::bake::BakeOptions {
            subsamples: 1,
            area_samples: 1,
            ..Default::default()
        };
        let bake_dir = dir.path().join("cornell.bake");
        let scene_path = dir.path().join("cornell.gltf");
        let scene = load_scene(&scene_path, &overrides).expect("load");
        let (bake, _, _) = relight_core::store::reuse::bake_into(
            &scene_path,
            &scene,
            &overrides,
            &options,
            &bake_dir,
            &|_| {},
        )
        .expect("bake");
        (dir, bake_dir, bake)
    }

    async fn answer(bake: relight_core::bake::Bake, glb: SceneGlb) -> (u16, Vec<u8>) {
        let session =
            relight_core::live::Session::new(bake, relight_core::cache::Model::Exact, None)
                .expect("session");
        let app = AppState::with_scene_glb(session, glb);
        let response = scene_glb(State(app)).await.into_response();
        let status = response.status().as_u16();
        let body = axum::body::to_bytes(response.into_body(), 1 << 24)
            .await
            .expect("body");
        (status, body.to_vec())
    }

    #[test]
    fn scene_glb_is_refused_with_the_reason_when_the_scene_is_changed_or_gone() {
        let runtime = tokio::runtime::Builder::new_current_thread()
            .build()
            .expect("runtime");
        let (dir, bake_dir, bake) = baked_copy();
        let ready = SceneGlb::for_bake_dir(&bake_dir);
        assert!(matches!(ready, SceneGlb::Ready(_)), "{ready:?}");
        let (status, body) = runtime.block_on(answer(bake.clone(), ready));
        assert_eq!(status, 200);
        assert_eq!(&body[0..4], b"glTF");

        // A changed buffer changes the content hash.
        let bin = dir.path().join("cornell.bin");
        let mut bytes = std::fs::read(&bin).expect("read bin");
        bytes[0] ^= 0xff;
        std::fs::write(&bin, bytes).expect("write bin");
        let changed = SceneGlb::for_bake_dir(&bake_dir);
        let (status, body) = runtime.block_on(answer(bake.clone(), changed));
        assert_eq!(status, 404);
        let error: serde_json::Value = serde_json::from_slice(&body).expect("JSON");
        let text = error["error"].as_str().expect("error text");
        assert!(text.contains("has changed since the bake"), "{text}");

        std::fs::remove_file(dir.path().join("cornell.gltf")).expect("remove the scene");
        let SceneGlb::Unavailable(text) = SceneGlb::for_bake_dir(&bake_dir) else {
            panic!("a missing scene must make the geometry unavailable");
        };
        assert!(text.contains("is missing"), "{text}");

        let (status, _) = runtime.block_on(answer(bake, SceneGlb::unavailable("none")));
        assert_eq!(status, 404);
    }
}

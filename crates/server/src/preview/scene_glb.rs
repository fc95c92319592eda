//! `SceneGlb`: the scene geometry for the page's 3D view, built once at start-up from the
//! scene just baked or from the scene file the bake records, or why there is none
//! (`SceneGlbError`, whole as `error_chain` gives it); and `GET /api/scene.glb`, which
//! answers it, or 404 with the reason (the page then still shows the flat atlas).

use std::path::Path;
use std::sync::Arc;

use axum::extract::State;
use axum::http::{header, HeaderValue};
use axum::response::{IntoResponse, Response};
use bytes::Bytes;

use super::geometry::scene_glb_bytes;
use super::recorded_scene::load_recorded_scene;
use crate::error::ApiError;
use crate::AppState;
use relight_core::error_chain;
use relight_core::scene::Scene;

/// The content type of binary glTF.
const GLB: &str = "model/gltf-binary";

/// The scene geometry for the 3D view, built once at start-up, or why there is none.
#[derive(Clone, Debug)]
pub enum SceneGlb {
    /// The binary glTF `GET /api/scene.glb` answers.
    Ready(Bytes),
    /// Why there is no geometry: `/api/scene.glb` answers 404 naming it.
    Unavailable(String),
}

impl SceneGlb {
    /// The geometry of `scene`, already known to be the scene a bake was made from (it was
    /// just baked from it, or the bake was checked to be current for it).
    pub fn for_scene(scene: &Scene) -> SceneGlb {
        match scene_glb_bytes(scene) {
            Ok(bytes) => SceneGlb::Ready(Bytes::from(bytes)),
            Err(error) => SceneGlb::Unavailable(error_chain(&error)),
        }
    }

    /// Reads the bake's manifest, loads the scene file it records with the recorded
    /// overrides, checks that its content hash is the baked one, and builds the GLB.
    pub fn for_bake_dir(dir: &Path) -> SceneGlb {
        match load_recorded_scene(dir).and_then(|scene| scene_glb_bytes(&scene)) {
            Ok(bytes) => SceneGlb::Ready(Bytes::from(bytes)),
            Err(error) => SceneGlb::Unavailable(error_chain(&error)),
        }
    }

    /// No geometry, for `reason`.
    pub fn unavailable(reason: impl Into<String>) -> SceneGlb {
        SceneGlb::Unavailable(reason.into())
    }
}

/// `GET /api/scene.glb`: the geometry built at start-up, or 404 naming why there is none.
pub async fn scene_glb(State(app): State<Arc<AppState>>) -> Result<Response, ApiError> {
    match &app.scene_glb {
        SceneGlb::Ready(bytes) => Ok((
            [
                (header::CONTENT_TYPE, HeaderValue::from_static(GLB)),
                (header::CACHE_CONTROL, HeaderValue::from_static("no-cache")),
            ],
            bytes.clone(),
        )
            .into_response()),
        SceneGlb::Unavailable(reason) => {
            Err(ApiError::not_found(format!("no scene geometry: {reason}")))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::super::scene_glb_error::SceneGlbError;
    use super::*;
    use crate::glb::GlbError;
    use relight_core::scene::{load_scene, SceneOverrides};

    #[test]
    fn unavailable_geometry_reads_as_it_always_did() {
        let missing = SceneGlbError::SceneMissing {
            scene: "scenes/x.gltf".into(),
            dir: "x.bake".into(),
        };
        assert_eq!(
            error_chain(&missing),
            "the scene file scenes/x.gltf that the bake x.bake was made from is missing \
             (relative paths are taken from the directory relight serve was started in)"
        );
        let changed = SceneGlbError::SceneChanged {
            scene: "x.gltf".into(),
            dir: "x.bake".into(),
            hash: "ab".into(),
            baked: "cd".into(),
        };
        assert_eq!(
            error_chain(&changed),
            "the scene file x.gltf has changed since the bake x.bake was made (content hash ab, \
             baked cd): its geometry would not match the light map"
        );
        let glb = SceneGlbError::Glb(GlbError::Mesh {
            mesh: "floor".into(),
            error: crate::glb::GlbMeshError::NoVertices,
        });
        assert_eq!(
            error_chain(&glb),
            "writing the scene geometry as glTF: mesh \"floor\": has no vertices"
        );
        let gone = SceneGlb::for_bake_dir(Path::new("/nonexistent/relight.bake"));
        let SceneGlb::Unavailable(text) = gone else {
            panic!("no bake, no geometry");
        };
        assert!(
            text.starts_with("reading the manifest of the bake /nonexistent/relight.bake: "),
            "{text}"
        );
    }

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

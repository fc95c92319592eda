//! `SceneGlb`: the scene geometry for the page's 3D view, built once at start-up from the
//! scene just baked or from the scene file the bake records, or why there is none
//! (`SceneGlbError`, whole as `error_chain` gives it); and `GET /api/scene.glb`, which
//! answers it, or 404 with the reason (the page then still shows the flat atlas).

use std::path::{Path, PathBuf};
use std::sync::Arc;

use axum::extract::State;
use axum::http::{header, HeaderValue};
use axum::response::{IntoResponse, Response};
use bytes::Bytes;
use thiserror::Error;

use super::geometry::scene_glb_bytes;
use super::recorded_scene::load_recorded_scene;
use crate::error::ApiError;
use crate::glb::GlbError;
use crate::AppState;
use relight_core::error_chain;
use relight_core::scene::{Scene, SceneError};
use relight_core::store::StoreError;

/// The content type of binary glTF.
const GLB: &str = "model/gltf-binary";

/// Why there is no scene geometry for the 3D view: the bake's record of its scene cannot be
/// read, the scene file is gone or changed, or its meshes cannot be written as glTF. A
/// variant that wraps another error says where it happened; `error_chain` gives the whole
/// reason.
#[derive(Debug, Error)]
pub enum SceneGlbError {
    /// The bake's manifest could not be read.
    #[error("reading the manifest of the bake {dir}")]
    Manifest {
        /// The bake directory.
        dir: PathBuf,
        /// Why the manifest could not be read.
        #[source]
        error: StoreError,
    },
    /// The scene overrides the manifest records are not ones this build reads.
    #[error("the overrides recorded in the bake {dir}")]
    Overrides {
        /// The bake directory.
        dir: PathBuf,
        /// Why the overrides could not be read.
        #[source]
        error: serde_json::Error,
    },
    /// The scene file the bake records is not there.
    #[error(
        "the scene file {scene} that the bake {dir} was made from is missing (relative paths \
         are taken from the directory relight serve was started in)"
    )]
    SceneMissing {
        /// The scene file, as the manifest records it.
        scene: PathBuf,
        /// The bake directory.
        dir: PathBuf,
    },
    /// The scene file the bake records could not be loaded.
    #[error("loading the scene file {scene}")]
    LoadScene {
        /// The scene file, as the manifest records it.
        scene: PathBuf,
        /// Why it could not be loaded (boxed: a `SceneError` is large).
        #[source]
        error: Box<SceneError>,
    },
    /// The scene file no longer hashes to what was baked.
    #[error(
        "the scene file {scene} has changed since the bake {dir} was made (content hash \
         {hash}, baked {baked}): its geometry would not match the light map"
    )]
    SceneChanged {
        /// The scene file, as the manifest records it.
        scene: PathBuf,
        /// The bake directory.
        dir: PathBuf,
        /// The scene's content hash now.
        hash: String,
        /// The content hash the bake records.
        baked: String,
    },
    /// The scene's meshes could not be written as binary glTF.
    #[error("writing the scene geometry as glTF")]
    Glb(#[source] GlbError),
}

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
    use super::*;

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
}

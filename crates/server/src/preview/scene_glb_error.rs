//! `SceneGlbError`: why there is no scene geometry for the preview's 3D view, shared by the
//! files that build it (`recorded_scene`, `geometry`) and the one that answers it
//! (`scene_glb`).

use std::path::PathBuf;

use thiserror::Error;

use crate::glb::GlbError;
use relight_core::scene::SceneError;
use relight_core::store::StoreError;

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

//! The preview page: a thin client that follows the light map tile by tile, and the scene
//! geometry its 3D view draws.
//!
//! `page` serves the page's files, compiled into the binary from `web/` (`GET /`,
//! `GET /web/{file}`); `scene_glb` answers `GET /api/scene.glb` with `SceneGlb`, the geometry
//! built once at start-up (or why there is none); `recorded_scene` loads the scene a bake
//! records and checks it is the one baked; `geometry` writes a scene's light-mapped meshes as
//! the binary glTF the view draws; `scene_glb_error` says why there is none.

mod geometry;
mod page;
mod recorded_scene;
mod scene_glb;
mod scene_glb_error;

pub use page::{index, web_file};
pub use scene_glb::{scene_glb, SceneGlb};

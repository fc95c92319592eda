//! Scene generation for relight's development (not part of the product, not published): a
//! small glTF 2.0 writer (`SceneBuilder`), the flat-faced shapes the project's test scenes
//! are built of, the shared light-map atlas layout, and the two scenes the project ships
//! (`cornell`, `gallery`; `cargo run --example make_scenes` writes them); and the scale scene
//! `atrium` and the big scene `interior` (procedural shapes, instanced furniture, generated on
//! demand by the `relight-scenegen` binary, never checked in). relight's tests and examples use it as a dev-dependency.
//!
//! Scenes follow the conventions of docs/architecture.md and the README: metres, KHR_lights_punctual lights (candela,
//! lux), emissive meshes as area lights (cd/m²), TEXCOORD_1 as the light-map UV, and marks in
//! node `extras` (`relight_toggleable`, `relight_static`).

#![deny(missing_docs)]

mod atlas_layout;
mod atrium;
mod builder;
mod cornell;
mod cornell_box;
mod gallery;
mod glb;
mod interior;
mod light_colors;
mod marks;
mod procedural;
#[cfg(test)]
mod scene_checks;
mod shapes;
mod standing_box;
mod studio;
#[cfg(test)]
mod test_support;
mod transform;

pub use atlas_layout::{AtlasLayout, ChartPlacement};
pub use atrium::{atrium, AtriumSize};
pub use builder::{
    DirectionalLight, MaterialId, MeshId, NodeId, PointLight, SceneBuilder, SpotLight,
    KHR_LIGHTS_PUNCTUAL, KHR_MATERIALS_EMISSIVE_STRENGTH,
};
pub use cornell::cornell;
pub use cornell_box::{cornell_box, CORNELL_BOX_PANEL_GAP, CORNELL_BOX_SIZE};
pub use gallery::{gallery, gallery_per_mesh};
pub use interior::{interior, InteriorSize};
pub use marks::{static_extras, toggleable_extras};
pub use procedural::{arch, cylinder, foliage_cards, ground_grid, Scatter};
pub use shapes::{
    box_mesh, open_room, quad, quad_facing, room, wall_with_opening, MeshData, RoomMeshes, UvChart,
    UvRect, CHART_MARGIN,
};
pub use studio::{studio, STUDIO_SIZE};
pub use transform::{rotation_from_direction, Transform};

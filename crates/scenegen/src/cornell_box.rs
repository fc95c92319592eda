//! `cornell-box`: the classic Cornell box, built the way third-party files build it, to
//! measure bounced light against Cycles where it is hardest: the five walls are **one mesh
//! of three materials** (white, red, green), so colour bleed depends on per-triangle albedo;
//! the only light is a **double-sided** emissive panel 1 cm under the ceiling, so light
//! bounces between the panel's back and the ceiling; two white boxes (toggleable) stand in
//! the light. Open at +Z, as the original. Per-mesh square light-map UVs.
//!
//! ```text
//! cargo run -p relight-scenegen --release -- cornell-box /tmp/cornell_box.gltf
//! ```

use serde_json::json;

use super::builder::SceneBuilder;
use super::marks::toggleable_extras;
use super::shapes::{open_room, quad_facing};
use super::standing_box::{add_box, standing};
use super::transform::Transform;

/// Side of the box's cube, in metres.
pub const CORNELL_BOX_SIZE: f32 = 2.0;
/// How far below the ceiling the panel hangs, in metres.
pub const CORNELL_BOX_PANEL_GAP: f32 = 0.01;

/// The Cornell box. Nodes: `walls` (floor, ceiling and back white, left red, right green),
/// the emitter `panel` (0.5 × 0.5 m, both faces emit, facing down), toggleable `tall_box`
/// and `short_box`.
pub fn cornell_box() -> SceneBuilder {
    let mut scene = SceneBuilder::new();
    scene.scene_extras(json!({"relight_atlas_size": 512, "relight_tile_size": 32}));
    let white = scene.material("white", [0.73, 0.73, 0.73, 1.0]);
    let red = scene.material("red", [0.63, 0.065, 0.05, 1.0]);
    let green = scene.material("green", [0.14, 0.45, 0.091, 1.0]);
    // 4000 cd/m² over 0.25 m² at 1.99 m: ≈ 250 lux on the floor below it.
    let light = scene.emissive_material("panel", [0.78, 0.78, 0.78, 1.0], [1.0; 3], 4000.0, true);

    let s = CORNELL_BOX_SIZE;
    // Faces in `open_room` order: floor, ceiling, back (white), left (red), right (green).
    let walls = scene.mesh_of_materials(
        "walls",
        &open_room([s, s, s]),
        &[(0..18, white), (18..24, red), (24..30, green)],
    );
    scene.node("walls", walls, Transform::IDENTITY, None);

    let panel = scene.mesh("panel", &quad_facing(0.5, 0.5, [0.0, -1.0, 0.0]), light);
    scene.node(
        "panel",
        panel,
        Transform::at([0.0, s - CORNELL_BOX_PANEL_GAP, 0.0]),
        None,
    );

    for (name, size, x, z, degrees) in [
        ("tall_box", [0.6, 1.2, 0.6], -0.35, -0.3, 17.0),
        ("short_box", [0.6, 0.6, 0.6], 0.4, 0.3, -18.0),
    ] {
        add_box(
            &mut scene,
            name,
            size,
            white,
            standing(size, x, 0.0, z, degrees),
            toggleable_extras(),
        );
    }
    scene
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_support::ParsedScene;

    #[test]
    fn the_walls_are_one_mesh_of_three_materials_and_the_panel_is_double_sided() {
        let parsed = ParsedScene::new(&cornell_box());
        let meshes = parsed.json["meshes"].as_array().expect("meshes");
        let walls = meshes.iter().find(|m| m["name"] == "walls").expect("walls");
        let materials: Vec<u64> = walls["primitives"]
            .as_array()
            .expect("primitives")
            .iter()
            .map(|p| p["material"].as_u64().expect("material"))
            .collect();
        assert_eq!(materials.len(), 3);
        let names: Vec<&str> = materials
            .iter()
            .map(|&m| {
                parsed.json["materials"][m as usize]["name"]
                    .as_str()
                    .expect("name")
            })
            .collect();
        assert_eq!(names, ["white", "red", "green"]);
        let panel_material = parsed.json["materials"]
            .as_array()
            .expect("materials")
            .iter()
            .find(|m| m["name"] == "panel")
            .expect("panel");
        assert_eq!(panel_material["doubleSided"], true);
        let panel = parsed
            .nodes
            .iter()
            .find(|n| n.name == "panel")
            .expect("panel node");
        let height = panel.world.w_axis.y;
        assert!((height - (CORNELL_BOX_SIZE - CORNELL_BOX_PANEL_GAP)).abs() < 1e-6);
    }
}

//! `studio`: a room lit by area lights alone, the case where sampling a light by area goes
//! worst. A 2 × 1.2 m panel on the west wall stands 0.6 m from a desk, so the desk, the floor
//! below and the wall around see it under a wide solid angle, and a ceiling strip lights the
//! rest of the room from 2 m. No punctual light at all. Three toggleable objects sit in the
//! panel's light: a desk, a screen on it and a shelf, so the desk's and the screen's
//! shadows overlap on the floor. Per-mesh square light-map UVs, as in `cornell`.
//!
//! ```text
//! cargo run -p relight-scenegen --release -- studio /tmp/studio.gltf
//! ```

use serde_json::json;

use super::builder::SceneBuilder;
use super::marks::toggleable_extras;
use super::shapes::{quad_facing, room};
use super::standing_box::{add_box, standing};
use super::transform::Transform;

/// Room size `[X, Y, Z]`, in metres.
pub const STUDIO_SIZE: [f32; 3] = [6.0, 3.0, 5.0];

/// The studio. Nodes: `room_floor`, `room_ceiling`, `room_back`, `room_front`, `room_left`
/// (the panel's wall), `room_right`; emitters `wall_panel` (facing +X, 5 cm off the west
/// wall) and `ceiling_strip`; toggleable `desk`, `screen`, `shelf`.
pub fn studio() -> SceneBuilder {
    let mut scene = SceneBuilder::new();
    scene.scene_extras(json!({"relight_atlas_size": 512, "relight_tile_size": 32}));
    let wall = scene.material("wall_white", [0.75, 0.75, 0.75, 1.0]);
    let floor = scene.material("floor_oak", [0.55, 0.42, 0.3, 1.0]);
    let accent = scene.material("wall_teal", [0.25, 0.5, 0.5, 1.0]);
    let desk_top = scene.material("desk_white", [0.8, 0.8, 0.78, 1.0]);
    let dark = scene.material("screen_black", [0.08, 0.08, 0.09, 1.0]);
    let shelf_wood = scene.material("shelf_walnut", [0.35, 0.22, 0.14, 1.0]);
    // 600 cd/m² over 2.4 m² seen from 0.6 m: ≈ 1000 lx on the desk below the panel's centre.
    let panel = scene.emissive_material(
        "wall_panel",
        [0.8, 0.8, 0.8, 1.0],
        [1.0, 0.95, 0.9],
        600.0,
        false,
    );
    // 2500 cd/m² over 1.2 m² at 2.5–3 m: ≈ 300 lx on the floor below.
    let strip = scene.emissive_material(
        "ceiling_strip",
        [0.8, 0.8, 0.8, 1.0],
        [1.0, 1.0, 1.0],
        2500.0,
        false,
    );

    let [w, h, d] = STUDIO_SIZE;
    let surfaces = room(STUDIO_SIZE);
    for (name, mesh, material) in [
        ("room_floor", &surfaces.floor, floor),
        ("room_ceiling", &surfaces.ceiling, wall),
        ("room_back", &surfaces.back, accent),
        ("room_front", &surfaces.front, wall),
        ("room_left", &surfaces.left, wall),
        ("room_right", &surfaces.right, wall),
    ] {
        let mesh = scene.mesh(name, mesh, material);
        scene.node(name, mesh, Transform::IDENTITY, None);
    }

    let panel_mesh = scene.mesh("wall_panel", &quad_facing(2.0, 1.2, [1.0, 0.0, 0.0]), panel);
    scene.node(
        "wall_panel",
        panel_mesh,
        Transform::at([-0.5 * w + 0.05, 1.4, -0.3]),
        None,
    );
    let strip_mesh = scene.mesh(
        "ceiling_strip",
        &quad_facing(3.0, 0.4, [0.0, -1.0, 0.0]),
        strip,
    );
    scene.node(
        "ceiling_strip",
        strip_mesh,
        Transform::at([0.8, h - 0.03, 0.6]),
        None,
    );

    // The desk stands 0.6 m from the panel, the screen on it, the shelf across the room.
    let desk = [0.8, 0.75, 1.6];
    add_box(
        &mut scene,
        "desk",
        desk,
        desk_top,
        standing(desk, -0.5 * w + 1.05, 0.0, -0.3, 0.0),
        toggleable_extras(),
    );
    let screen = [0.05, 0.45, 0.7];
    add_box(
        &mut scene,
        "screen",
        screen,
        dark,
        standing(screen, -0.5 * w + 1.2, desk[1], -0.2, 8.0),
        toggleable_extras(),
    );
    let shelf = [0.4, 1.9, 1.2];
    add_box(
        &mut scene,
        "shelf",
        shelf,
        shelf_wood,
        standing(shelf, 0.5 * w - 0.3, 0.0, -0.5 * d + 1.2, 0.0),
        toggleable_extras(),
    );
    scene
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_studio_has_two_emitters_three_toggleables_and_no_punctual_light() {
        let (json, _) = studio().to_gltf_json(Some("studio.bin")).expect("json");
        let gltf: serde_json::Value = serde_json::from_str(&json).expect("parses");
        assert!(gltf["extensions"]["KHR_lights_punctual"].is_null());
        let emissive = gltf["materials"]
            .as_array()
            .expect("materials")
            .iter()
            .filter(|m| m.get("emissiveFactor").is_some())
            .count();
        assert_eq!(emissive, 2);
        let toggleable: Vec<&str> = gltf["nodes"]
            .as_array()
            .expect("nodes")
            .iter()
            .filter(|n| n["extras"]["relight_toggleable"] == true)
            .filter_map(|n| n["name"].as_str())
            .collect();
        assert_eq!(toggleable, ["desk", "screen", "shelf"]);
    }
}

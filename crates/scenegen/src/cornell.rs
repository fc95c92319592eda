//! `cornell`, one of the two scenes the project ships (scenes/cornell.gltf, .glb), built in
//! code so it can be regenerated exactly: a closed 5 m room with coloured side walls, an
//! emissive ceiling panel, a point lamp, a spot and four toggleable boxes whose shadows
//! overlap; per-mesh square light-map UVs (the baker packs them).

use super::builder::{PointLight, SceneBuilder, SpotLight};
use super::light_colors::{LAMP_COLOR, WARM_WHITE, WHITE};
use super::marks::toggleable_extras;
use super::shapes::{quad_facing, room};
use super::standing_box::{add_box, standing};
use super::transform::Transform;
use serde_json::json;

/// Size of the Cornell room's cube, in metres.
pub const CORNELL_SIZE: f32 = 5.0;

/// The Cornell-style test room. Nodes:
/// `room_floor`, `room_ceiling`, `room_back`, `room_front`, `room_left` (red),
/// `room_right` (green); the area light `ceiling`; lights `lamp` and `spot`; toggleable
/// boxes `box_a` … `box_d`.
pub fn cornell() -> SceneBuilder {
    let mut scene = SceneBuilder::new();
    scene.scene_extras(json!({"relight_atlas_size": 512, "relight_tile_size": 32}));

    let wall = scene.material("wall_white", [0.7, 0.7, 0.7, 1.0]);
    let floor = scene.material("floor_grey", [0.5, 0.5, 0.5, 1.0]);
    let red = scene.material("wall_red", [0.63, 0.065, 0.05, 1.0]);
    let green = scene.material("wall_green", [0.14, 0.45, 0.091, 1.0]);
    // Luminance 5000 × WARM_WHITE cd/m² (≈ 4300 cd/m² luma) over 1.44 m² at 4.95 m: the
    // floor below gets ≈ 250 lux.
    let panel = scene.emissive_material(
        "ceiling_panel",
        [0.8, 0.8, 0.8, 1.0],
        WARM_WHITE,
        5000.0,
        false,
    );
    let box_grey = scene.material("box_grey", [0.72, 0.72, 0.72, 1.0]);
    let box_blue = scene.material("box_blue", [0.45, 0.55, 0.75, 1.0]);
    let box_ochre = scene.material("box_ochre", [0.8, 0.65, 0.35, 1.0]);

    let s = CORNELL_SIZE;
    let surfaces = room([s, s, s]);
    for (name, mesh, material) in [
        ("room_floor", &surfaces.floor, floor),
        ("room_ceiling", &surfaces.ceiling, wall),
        ("room_back", &surfaces.back, wall),
        ("room_front", &surfaces.front, wall),
        ("room_left", &surfaces.left, red),
        ("room_right", &surfaces.right, green),
    ] {
        let mesh = scene.mesh(name, mesh, material);
        scene.node(name, mesh, Transform::IDENTITY, None);
    }

    let panel_mesh = scene.mesh("ceiling", &quad_facing(1.2, 1.2, [0.0, -1.0, 0.0]), panel);
    scene.node(
        "ceiling",
        panel_mesh,
        Transform::at([0.0, s - 0.05, 0.0]),
        None,
    );

    scene.point_light(
        "lamp",
        &PointLight {
            color: LAMP_COLOR,
            intensity_cd: 1500.0,
            range: None,
            position: [-1.9, 3.5, -1.7],
        },
        None,
    );
    let spot_position = [1.9, 4.6, 1.9];
    let spot_target = [-0.15, 0.0, -0.1];
    scene.spot_light(
        "spot",
        &SpotLight {
            color: WHITE,
            intensity_cd: 4000.0,
            range: Some(12.0),
            position: spot_position,
            direction: [0, 1, 2].map(|k| spot_target[k] - spot_position[k]),
            inner_cone: 0.3,
            outer_cone: 0.5,
        },
        None,
    );

    // Four boxes around the room's centre. box_a (tall) and box_b lie on one line from the
    // lamp, so behind box_b the lamp's shadow rays cross both.
    let boxes = [
        ("box_a", [0.6, 2.2, 0.6], -0.7, -0.6, 20.0, box_grey),
        ("box_b", [0.9, 0.9, 0.9], 0.5, 0.5, -15.0, box_blue),
        ("box_c", [0.5, 0.5, 0.5], -0.6, 0.6, 10.0, box_ochre),
        ("box_d", [0.4, 1.3, 0.4], 0.7, -0.7, 35.0, box_grey),
    ];
    for (name, size, x, z, degrees, material) in boxes {
        add_box(
            &mut scene,
            name,
            size,
            material,
            standing(size, x, 0.0, z, degrees),
            toggleable_extras(),
        );
    }
    scene
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene_checks::{
        assert_accepted_by_gltf_crate, assert_objects_fit, floor_grid, most_occluders_on_one_ray,
        names, toggleable_names,
    };
    use crate::test_support::ParsedScene;
    use glam::Vec3;

    #[test]
    fn cornell_holds_the_named_lights_and_objects() {
        let scene = cornell();
        assert_accepted_by_gltf_crate(&scene);
        let parsed = ParsedScene::new(&scene);
        assert_eq!(
            parsed.json["scenes"][0]["extras"],
            json!({"relight_atlas_size": 512, "relight_tile_size": 32})
        );
        let all = names(&parsed);
        assert_eq!(all.len(), parsed.nodes.len(), "node names are unique");
        for name in [
            "room_floor",
            "room_ceiling",
            "room_back",
            "room_front",
            "room_left",
            "room_right",
            "ceiling",
            "lamp",
            "spot",
        ] {
            assert!(all.contains(name), "{name}");
        }
        assert_eq!(
            toggleable_names(&parsed),
            ["box_a", "box_b", "box_c", "box_d"]
        );

        let (lamp, lamp_at, _) = parsed.light("lamp");
        assert_eq!(lamp["type"], "point");
        let lamp_cd = lamp["intensity"].as_f64().expect("intensity");
        assert!((1000.0..=2000.0).contains(&lamp_cd));
        assert!((lamp_at.y - 3.5).abs() < 0.2);
        assert_spot_is_aimed_at_the_boxes(&parsed);
        assert_ceiling_panel_lights_the_floor(&parsed);

        assert_objects_fit(&parsed, [CORNELL_SIZE; 3]);
        // Behind box_b, one shadow ray to the lamp passes through box_a and box_b.
        let grid = floor_grid(-2.4, 2.4, -2.4, 2.4, 96);
        let boxes = ["box_a", "box_b", "box_c", "box_d"];
        assert!(most_occluders_on_one_ray(&parsed, lamp_at, &boxes, &grid) >= 2);
    }

    /// The spot is aimed at the floor between the boxes, and all boxes are in its cone.
    fn assert_spot_is_aimed_at_the_boxes(parsed: &ParsedScene) {
        let (spot, spot_at, spot_dir) = parsed.light("spot");
        assert_eq!(spot["type"], "spot");
        assert_eq!(spot["intensity"], 4000.0);
        assert_eq!(spot["range"], 12.0);
        assert_eq!(
            spot["spot"],
            json!({"innerConeAngle": 0.3, "outerConeAngle": 0.5})
        );
        let t = -spot_at.y / spot_dir.y;
        let hit = spot_at + t * spot_dir;
        assert!(
            hit.x.abs() < 0.5 && hit.z.abs() < 0.5,
            "spot aims at {hit:?}"
        );
        for name in ["box_a", "box_b", "box_c", "box_d"] {
            let center = parsed.node(name).world.transform_point3(Vec3::ZERO);
            let angle = (center - spot_at).normalize().dot(spot_dir).acos();
            assert!(angle < 0.5, "{name} outside the spot cone ({angle} rad)");
        }
    }

    /// The area light: single-sided emissive quad facing down just below the ceiling, lighting
    /// the floor below.
    fn assert_ceiling_panel_lights_the_floor(parsed: &ParsedScene) {
        let panel = parsed.node("ceiling");
        let mesh = &parsed.json["meshes"][panel.mesh.expect("mesh")];
        let material = &parsed.json["materials"][mesh["primitives"][0]["material"]
            .as_u64()
            .expect("material") as usize];
        assert!(material.get("doubleSided").is_none());
        let strength = material["extensions"]["KHR_materials_emissive_strength"]["emissiveStrength"]
            .as_f64()
            .expect("strength") as f32;
        let factor: Vec<f32> = material["emissiveFactor"]
            .as_array()
            .expect("emissive")
            .iter()
            .map(|v| v.as_f64().expect("f") as f32)
            .collect();
        let (lo, hi) = parsed.world_bounds(panel);
        assert!((hi.y - lo.y).abs() < 1e-6 && hi.y < CORNELL_SIZE && hi.y > CORNELL_SIZE - 0.2);
        let normal = parsed.accessor_f32(
            mesh["primitives"][0]["attributes"]["NORMAL"]
                .as_u64()
                .expect("normal") as usize,
        );
        assert_eq!(&normal[..3], &[0.0, -1.0, 0.0]);
        // Irradiance at the floor centre from the panel (red channel): "a few hundred lux".
        let luminance = factor[0] * strength;
        let irradiance = irradiance_at_origin(lo, hi, luminance);
        assert!(
            (150.0..=500.0).contains(&irradiance),
            "floor gets {irradiance} lux"
        );
    }

    /// Irradiance at the origin (the floor centre) from a horizontal panel of `luminance`
    /// cd/m² spanning `lo`–`hi`, by numeric integration of L·cosθ·cosθ'/d² over the panel.
    fn irradiance_at_origin(lo: Vec3, hi: Vec3, luminance: f32) -> f32 {
        let steps = 40;
        let (mut irradiance, cell) = (
            0.0f32,
            (hi.x - lo.x) * (hi.z - lo.z) / (steps * steps) as f32,
        );
        for i in 0..steps {
            for j in 0..steps {
                let p = Vec3::new(
                    lo.x + (hi.x - lo.x) * (i as f32 + 0.5) / steps as f32,
                    hi.y,
                    lo.z + (hi.z - lo.z) * (j as f32 + 0.5) / steps as f32,
                );
                let cos = p.y / p.length();
                irradiance += luminance * cos * cos / p.length_squared() * cell;
            }
        }
        irradiance
    }

    #[test]
    fn cornell_meshes_fill_their_own_squares() {
        let scene = cornell();
        for (mesh_index, mesh) in scene.meshes().enumerate() {
            assert_eq!(mesh.uv1.len(), mesh.positions.len());
            assert!(mesh.uv1.iter().flatten().all(|v| (0.0..=1.0).contains(v)));
            let spread = |axis: usize| {
                let values = mesh.uv1.iter().map(|uv| uv[axis]);
                values.clone().fold(f32::NEG_INFINITY, f32::max)
                    - values.fold(f32::INFINITY, f32::min)
            };
            assert!(
                spread(0) > 0.9 && spread(1) > 0.9,
                "mesh {mesh_index} does not fill its square"
            );
        }
        assert_eq!(scene.meshes().count(), 11);
    }

    #[test]
    fn cornell_is_deterministic() {
        let a = cornell().to_gltf_json(Some("a.bin")).expect("valid");
        let b = cornell().to_gltf_json(Some("a.bin")).expect("valid");
        assert!(a == b);
    }
}

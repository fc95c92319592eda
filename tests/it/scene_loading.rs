//! Scene loading beyond the happy path of the shipped scenes: a .glb and its .gltf twin load
//! to the same scene, node transforms compose through the hierarchy, base colour textures
//! contribute their mean (decoded from sRGB), CLI marks replace file marks, and per-mesh UV
//! squares are packed with their scale and offset recorded. Files as exporters write them
//! (required extensions, quantized attributes, strips and fans, instancing) in `real_world`.

mod real_world;

use crate::support;

use base64::Engine as _;
use relight_core::scene::{load_scene, LightKind, SceneOverrides, UvLayout};
use relight_scenegen::{box_mesh, quad, PointLight, SceneBuilder, Transform};

fn two_boxes() -> SceneBuilder {
    let mut builder = SceneBuilder::new();
    let grey = builder.material("grey", [0.5, 1.0, 1.0, 1.0]);
    let floor = builder.mesh("floor", &quad(4.0, 4.0), grey);
    builder.node("floor", floor, Transform::IDENTITY, None);
    let parent = builder.group(
        "shelf",
        Transform::at([1.0, 2.0, 0.0]).scaled([2.0, 2.0, 2.0]),
        None,
    );
    let cube = builder.mesh("cube", &box_mesh([0.5, 0.5, 0.5]), grey);
    let child = builder.node(
        "cube",
        cube,
        Transform::at([0.5, 0.0, 0.0]),
        Some(serde_json::json!({"relight_toggleable": true})),
    );
    builder.child_of(parent, child);
    builder.point_light(
        "bulb",
        &PointLight {
            color: [1.0; 3],
            intensity_cd: 10.0,
            range: None,
            position: [0.0, 3.0, 0.0],
        },
        Some(serde_json::json!({"relight_static": true})),
    );
    builder
}

#[test]
fn glb_and_gltf_load_to_the_same_scene_with_hierarchy() {
    let dir = support::temp_dir();
    let (gltf, glb) = (dir.path().join("s.gltf"), dir.path().join("s.glb"));
    two_boxes().write_gltf(&gltf).unwrap();
    two_boxes().write_glb(&glb).unwrap();
    let a = load_scene(&gltf, &SceneOverrides::default()).unwrap();
    let b = load_scene(&glb, &SceneOverrides::default()).unwrap();
    assert_eq!(a.triangles.len(), b.triangles.len());
    for (x, y) in a.triangles.iter().zip(&b.triangles) {
        assert_eq!(x.positions, y.positions);
        assert_eq!(x.atlas_uv, y.atlas_uv);
    }
    // The cube sits at shelf (1,2,0) + 2·(0.5,0,0) = (2,2,0), scaled ×2: 1 m on a side.
    let cube = a.meshes.iter().position(|m| m.name == "cube").unwrap();
    let cube_triangles = a.triangles.iter().filter(|t| t.mesh == cube as u32);
    let (lo, hi) = cube_triangles.flat_map(|t| t.positions).fold(
        (glam::Vec3::splat(f32::MAX), glam::Vec3::splat(f32::MIN)),
        |(lo, hi), p| (lo.min(p), hi.max(p)),
    );
    assert!(
        (lo - glam::Vec3::new(1.5, 1.5, -0.5)).abs().max_element() < 1e-5,
        "{lo}"
    );
    assert!(
        (hi - glam::Vec3::new(2.5, 2.5, 0.5)).abs().max_element() < 1e-5,
        "{hi}"
    );
    assert_eq!(a.objects.len(), 1);
    assert!(a.lights[0].is_static);
    assert!(
        (a.meshes[cube].area - 6.0).abs() < 1e-4,
        "world area after scaling"
    );
}

#[test]
fn per_mesh_squares_are_packed_and_reported() {
    let dir = support::temp_dir();
    let path = dir.path().join("s.gltf");
    two_boxes().write_gltf(&path).unwrap();
    let scene = load_scene(
        &path,
        &SceneOverrides {
            atlas_size: Some(256),
            ..Default::default()
        },
    )
    .unwrap();
    assert!(
        scene.report.uv_layout.starts_with("PerMesh"),
        "{}",
        scene.report.uv_layout
    );
    let [floor, cube] = [0, 1].map(|i| scene.meshes[i].uv_scale_offset);
    // Side ∝ √area: the floor (16 m²) against the cube (6 m²).
    let ratio = floor[0] / cube[0];
    assert!(
        (ratio - (16.0f32 / 6.0).sqrt()).abs() < 0.1,
        "ratio {ratio}"
    );
    for t in &scene.triangles {
        assert!(t
            .atlas_uv
            .iter()
            .all(|uv| uv.min_element() >= 0.0 && uv.max_element() <= 1.0));
    }
    let forced = load_scene(
        &path,
        &SceneOverrides {
            uv_layout: Some(UvLayout::SharedAtlas),
            ..Default::default()
        },
    )
    .unwrap();
    assert_eq!(forced.meshes[1].uv_scale_offset, [1.0, 1.0, 0.0, 0.0]);
}

#[test]
fn flags_replace_the_files_marks() {
    let dir = support::temp_dir();
    let path = dir.path().join("s.gltf");
    two_boxes().write_gltf(&path).unwrap();
    let overrides = SceneOverrides {
        toggleable: Some(vec!["floor".into()]),
        static_lights: Some(vec![]),
        ..Default::default()
    };
    let scene = load_scene(&path, &overrides).unwrap();
    assert_eq!(
        scene
            .objects
            .iter()
            .map(|o| o.name.as_str())
            .collect::<Vec<_>>(),
        ["floor"]
    );
    assert!(!scene.lights[0].is_static);
    assert!(matches!(scene.lights[0].kind, LightKind::Point { .. }));
}

#[test]
fn base_colour_texture_contributes_its_linear_mean() {
    let dir = support::temp_dir();
    let path = dir.path().join("s.gltf");
    two_boxes().write_gltf(&path).unwrap();
    // A 2×1 sRGB texture: pure white and sRGB 128 grey (linear ≈ 0.2158).
    let mut png = Vec::new();
    image::ImageEncoder::write_image(
        image::codecs::png::PngEncoder::new(&mut png),
        &[255, 255, 255, 128, 128, 128],
        2,
        1,
        image::ExtendedColorType::Rgb8,
    )
    .unwrap();
    let uri = format!(
        "data:image/png;base64,{}",
        base64::engine::general_purpose::STANDARD.encode(&png)
    );
    let mut json: serde_json::Value =
        serde_json::from_slice(&std::fs::read(&path).unwrap()).unwrap();
    json["images"] = serde_json::json!([{ "uri": uri }]);
    json["textures"] = serde_json::json!([{ "source": 0 }]);
    json["materials"][0]["pbrMetallicRoughness"]["baseColorTexture"] =
        serde_json::json!({ "index": 0 });
    std::fs::write(&path, serde_json::to_vec(&json).unwrap()).unwrap();
    let scene = load_scene(&path, &SceneOverrides::default()).unwrap();
    let grey = ((128.0f32 / 255.0 + 0.055) / 1.055).powf(2.4);
    let mean = (1.0 + grey) / 2.0;
    let albedo = scene.meshes[0].albedo;
    assert!(
        (albedo[0] - 0.5 * mean).abs() < 1e-4 && (albedo[1] - mean).abs() < 1e-4,
        "{albedo:?} vs factor × {mean}"
    );
}

/// A chain of 100 000 nodes, each one metre further along x, loads: the walk keeps its own
/// stack, so depth costs heap, not the thread's 2 MiB stack (the recursive walk overflowed).
#[test]
fn a_chain_of_a_hundred_thousand_nodes_loads() {
    const DEPTH: usize = 100_000;
    let mut json = support::handmade::triangle();
    let mut nodes: Vec<serde_json::Value> = (0..DEPTH - 1)
        .map(|i| serde_json::json!({ "translation": [1.0, 0.0, 0.0], "children": [i + 1] }))
        .collect();
    nodes.push(serde_json::json!({ "name": "tri", "mesh": 0, "translation": [1.0, 0.0, 0.0] }));
    json["nodes"] = serde_json::Value::Array(nodes);
    let scene = support::handmade::load_json(&json).unwrap();
    let xs = scene.triangles[0].positions.map(|p| p.x);
    assert_eq!(
        (
            xs.iter().copied().fold(f32::MAX, f32::min),
            xs.iter().copied().fold(f32::MIN, f32::max)
        ),
        (DEPTH as f32, DEPTH as f32 + 1.0)
    );
}

/// A file Blender wrote with its exporter's defaults (no punctual lights, no custom
/// properties) gets notes naming the options to tick; the same file from elsewhere, or from
/// Blender with a lamp and a mark, gets none.
#[test]
fn a_blender_export_without_lamps_or_marks_is_told_which_options_to_tick() {
    let dir = support::temp_dir();
    let path = dir.path().join("scene.gltf");
    let notes_for = |generator: &str, strip: bool| -> Vec<String> {
        two_boxes().write_gltf(&path).expect("write");
        let mut json: serde_json::Value =
            serde_json::from_slice(&std::fs::read(&path).expect("read")).expect("json");
        json["asset"]["generator"] = serde_json::json!(generator);
        if strip {
            for node in json["nodes"].as_array_mut().expect("nodes") {
                if let Some(node) = node.as_object_mut() {
                    node.remove("extras");
                    node.remove("extensions");
                }
            }
        }
        std::fs::write(&path, serde_json::to_vec(&json).expect("json")).expect("write");
        let scene = load_scene(&path, &SceneOverrides::default()).expect("loads");
        scene
            .report
            .notes
            .into_iter()
            .filter(|n| n.contains("exported by Blender"))
            .collect()
    };
    let stripped = notes_for("Khronos glTF Blender I/O v4.2.69", true);
    assert_eq!(stripped.len(), 2, "{stripped:?}");
    assert!(stripped[0].contains("Punctual Lights"), "{stripped:?}");
    assert!(stripped[1].contains("Custom Properties"), "{stripped:?}");
    assert!(notes_for("Khronos glTF Blender I/O v4.2.69", false).is_empty());
    assert!(notes_for("some other tool", true).is_empty());
}

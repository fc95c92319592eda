//! glTF files as real exporters write them, built by hand byte by byte: required extensions
//! that do not change what is baked load (a texture only given as KTX2 is noted once, a WebP
//! one is decoded),
//! unknown required extensions are refused by name (compressed geometry: `compressed.rs`), and
//! KHR_mesh_quantization attributes load to the same triangles as their float twin, strips
//! and fans become triangles of the right winding (points and lines are noted), and every
//! EXT_mesh_gpu_instancing instance is a mesh instance with its own texels.

use relight_core::scene::{Scene, SceneError};
use serde_json::{json, Value};

use crate::support::handmade::{data_uri, load_json, triangle};

const I8: u32 = 5120;
const U8: u32 = 5121;
const I16: u32 = 5122;
const U16: u32 = 5123;

fn with_required(extensions: &[&str]) -> Value {
    let mut json = triangle();
    json["extensionsUsed"] = json!(extensions);
    json["extensionsRequired"] = json!(extensions);
    json
}

#[test]
fn required_extensions_that_do_not_change_the_bake_are_accepted() {
    let accepted = [
        "KHR_texture_transform",
        "KHR_materials_variants",
        "KHR_materials_unlit",
        "KHR_materials_emissive_strength",
        "KHR_lights_punctual",
        "KHR_texture_basisu",
        "EXT_texture_webp",
        "KHR_mesh_quantization",
        "EXT_mesh_gpu_instancing",
        // Decoded where used; a file that requires them and uses none still loads.
        "KHR_draco_mesh_compression",
        "EXT_meshopt_compression",
        "KHR_meshopt_compression",
    ];
    for extension in accepted {
        let scene =
            load_json(&with_required(&[extension])).unwrap_or_else(|e| panic!("{extension}: {e}"));
        assert_eq!(scene.triangles.len(), 1, "{extension}");
    }
    let scene = load_json(&with_required(&accepted)).unwrap();
    assert_eq!(scene.triangles.len(), 1);
}

#[test]
fn unknown_required_extensions_are_refused_by_name() {
    let error = load_json(&with_required(&["EXT_made_up"])).unwrap_err();
    let text = error.to_string();
    assert!(
        text.contains("EXT_made_up") && text.contains("KHR_mesh_quantization"),
        "{text}"
    );
}

#[test]
fn a_texture_only_given_as_ktx2_falls_back_to_the_factor_noted_once() {
    let mut json = with_required(&["KHR_texture_basisu"]);
    json["images"] = json!([{ "uri": "albedo.ktx2", "mimeType": "image/ktx2" }]);
    json["textures"] = json!([{ "extensions": { "KHR_texture_basisu": { "source": 0 } } }]);
    let material = |name: &str| {
        json!({ "name": name, "pbrMetallicRoughness": {
            "baseColorFactor": [0.5, 0.25, 1.0, 1.0], "baseColorTexture": { "index": 0 } } })
    };
    json["materials"] = json!([material("a"), material("b")]);
    // Two primitives with two materials on the one texture.
    let mut second = json["meshes"][0]["primitives"][0].clone();
    second["material"] = json!(1);
    json["meshes"][0]["primitives"][0]["material"] = json!(0);
    json["meshes"][0]["primitives"]
        .as_array_mut()
        .unwrap()
        .push(second);
    let scene = load_json(&json).unwrap();
    assert_eq!(scene.meshes[0].albedo, [0.5, 0.25, 1.0]);
    let notes: Vec<&String> = scene
        .report
        .notes
        .iter()
        .filter(|n| n.contains("KHR_texture_basisu"))
        .collect();
    assert_eq!(notes.len(), 1, "{:?}", scene.report.notes);
    assert!(
        notes[0].contains("texture 0") && notes[0].contains("factor"),
        "{}",
        notes[0]
    );
}

/// EXT_texture_webp: the WebP image is decoded and preferred over the texture's fallback PNG
/// source (here a white one), so the albedo is the WebP's colour.
#[test]
fn a_webp_texture_is_decoded_in_preference_to_its_fallback() {
    let encode = |rgb: [u8; 3], webp: bool| {
        let mut bytes = Vec::new();
        let pixels = [rgb, rgb, rgb, rgb].concat();
        let colour = image::ExtendedColorType::Rgb8;
        if webp {
            image::codecs::webp::WebPEncoder::new_lossless(&mut bytes)
                .encode(&pixels, 2, 2, colour)
                .expect("encode webp");
        } else {
            image::ImageEncoder::write_image(
                image::codecs::png::PngEncoder::new(&mut bytes),
                &pixels,
                2,
                2,
                colour,
            )
            .expect("encode png");
        }
        bytes
    };
    let mut json = with_required(&["EXT_texture_webp"]);
    json["images"] = json!([
        { "uri": data_uri(&encode([255, 255, 255], false)).replace("application/octet-stream", "image/png") },
        { "uri": data_uri(&encode([255, 0, 0], true)).replace("application/octet-stream", "image/webp") },
    ]);
    json["textures"] =
        json!([{ "source": 0, "extensions": { "EXT_texture_webp": { "source": 1 } } }]);
    json["materials"] = json!([{ "pbrMetallicRoughness": { "baseColorTexture": { "index": 0 } } }]);
    json["meshes"][0]["primitives"][0]["material"] = json!(0);
    let scene = load_json(&json).unwrap_or_else(|e| panic!("{e}"));
    let [r, g, b] = scene.meshes[0].albedo;
    assert!(
        (r - 1.0).abs() < 1e-3 && g < 1e-3 && b < 1e-3,
        "albedo {:?}",
        scene.meshes[0].albedo
    );
    assert!(
        !scene
            .report
            .notes
            .iter()
            .any(|n| n.contains("webp") || n.contains("WebP")),
        "{:?}",
        scene.report.notes
    );
}

/// Little-endian bytes of `values` of component type `T`, each element padded to `stride`.
fn packed<T: Copy>(
    values: &[T],
    per_element: usize,
    stride: usize,
    bytes: fn(T) -> Vec<u8>,
) -> Vec<u8> {
    let mut out = Vec::new();
    for element in values.chunks(per_element) {
        let start = out.len();
        for v in element {
            out.extend(bytes(*v));
        }
        out.resize(start + stride, 0);
    }
    out
}

/// The handmade triangle with its POSITION, NORMAL and TEXCOORD_1 replaced by the given
/// (componentType, normalized, bytes, byteStride) accessors, KHR_mesh_quantization required,
/// and the node scaled by `scale` (the dequantization transform); `max` is POSITION's max.
fn quantized_triangle(
    attributes: [(u32, bool, Vec<u8>, usize); 3],
    max: [f32; 3],
    scale: f32,
) -> Value {
    let mut json = with_required(&["KHR_mesh_quantization"]);
    let mut buffer = Vec::new();
    let mut views = Vec::new();
    let mut accessors = Vec::new();
    for (i, (component, normalized, bytes, stride)) in attributes.into_iter().enumerate() {
        while buffer.len() % 4 != 0 {
            buffer.push(0);
        }
        views.push(
            json!({ "buffer": 0, "byteOffset": buffer.len(), "byteLength": bytes.len(),
                           "byteStride": stride }),
        );
        let kind = if i == 2 { "VEC2" } else { "VEC3" };
        accessors.push(json!({ "bufferView": i, "componentType": component,
                               "normalized": normalized, "count": 3, "type": kind }));
        buffer.extend(bytes);
    }
    json["bufferViews"] = json!(views);
    accessors[0]["min"] = json!([0.0, 0.0, 0.0]);
    accessors[0]["max"] = json!(max);
    json["accessors"] = json!(accessors);
    json["buffers"] = json!([{ "byteLength": buffer.len(), "uri": data_uri(&buffer) }]);
    json["meshes"][0]["primitives"][0] =
        json!({ "attributes": { "POSITION": 0, "NORMAL": 1, "TEXCOORD_1": 2 } });
    json["nodes"][0]["scale"] = json!([scale, scale, scale]);
    json
}

fn assert_same_triangles(a: &Scene, b: &Scene) {
    assert_eq!(a.triangles.len(), b.triangles.len());
    for (s, t) in a.triangles.iter().zip(&b.triangles) {
        for k in 0..3 {
            assert!(
                (s.positions[k] - t.positions[k]).abs().max_element() < 1e-6,
                "{s:?} {t:?}"
            );
            assert!(
                (s.normals[k] - t.normals[k]).abs().max_element() < 1e-6,
                "{s:?} {t:?}"
            );
            assert!(
                (s.atlas_uv[k] - t.atlas_uv[k]).abs().max_element() < 1e-6,
                "{s:?} {t:?}"
            );
        }
    }
}

#[test]
fn quantized_attributes_load_to_the_same_triangles_as_floats() {
    // The float triangle (0,0,0) (1,0,0) (0,0,1) with UVs (0,0) (1,0) (0,1); its geometric
    // normal is −y.
    let float = load_json(&triangle()).unwrap();
    assert!((float.triangles[0].normals[0] - glam::Vec3::NEG_Y).length() < 1e-6);
    let le16 = |v: u16| v.to_le_bytes().to_vec();
    let le16s = |v: i16| v.to_le_bytes().to_vec();
    let byte = |v: u8| vec![v];
    let sbyte = |v: i8| vec![v as u8];
    // u16 positions at twice the size, the node scaled by ½; i8 normalized normals; plain u8
    // TEXCOORD_1.
    let a = quantized_triangle(
        [
            (
                U16,
                false,
                packed(&[0u16, 0, 0, 2, 0, 0, 0, 0, 2], 3, 8, le16),
                8,
            ),
            (
                I8,
                true,
                packed(&[0i8, -127, 0, 0, -127, 0, 0, -127, 0], 3, 4, sbyte),
                4,
            ),
            (U8, false, packed(&[0u8, 0, 1, 0, 0, 1], 2, 4, byte), 4),
        ],
        [2.0, 0.0, 2.0],
        0.5,
    );
    assert_same_triangles(&load_json(&a).unwrap(), &float);
    // i8 normalized positions (127 → 1), i16 normalized normals (−32768 → −1), i16
    // normalized TEXCOORD_1.
    let b = quantized_triangle(
        [
            (
                I8,
                true,
                packed(&[0i8, 0, 0, 127, 0, 0, 0, 0, 127], 3, 4, sbyte),
                4,
            ),
            (
                I16,
                true,
                packed(&[0i16, -32768, 0, 0, -32767, 0, 0, -32767, 0], 3, 8, le16s),
                8,
            ),
            (
                I16,
                true,
                packed(&[0i16, 0, 32767, 0, 0, 32767], 2, 4, le16s),
                4,
            ),
        ],
        [1.0, 0.0, 1.0],
        1.0,
    );
    assert_same_triangles(&load_json(&b).unwrap(), &float);
    // And the same bake: a point lamp below the triangle (it faces −y) lights both alike.
    let baked = |mut json: Value| {
        let mut used = json["extensionsUsed"]
            .as_array()
            .cloned()
            .unwrap_or_default();
        used.push(json!("KHR_lights_punctual"));
        json["extensionsUsed"] = Value::Array(used);
        json["extensions"] = json!({ "KHR_lights_punctual": { "lights": [
            { "type": "point", "intensity": 5.0 } ] } });
        json["nodes"]
            .as_array_mut()
            .unwrap()
            .push(json!({ "name": "lamp", "translation": [0.3, -1.0, 0.3],
                          "extensions": { "KHR_lights_punctual": { "light": 0 } } }));
        json["scenes"][0]["nodes"] = json!([0, 1]);
        json["scenes"][0]["extras"] = json!({ "relight_atlas_size": 32, "relight_tile_size": 8 });
        let scene = load_json(&json).unwrap();
        let bake = crate::support::bake_scene(&scene, &crate::support::fast_options());
        let state = relight_core::state::LightingState::initial(scene.lights.len(), 0);
        crate::support::compose_state(&bake, &state, relight_core::cache::Model::Exact)
    };
    let reference = baked(triangle());
    assert!(
        reference.rgba.iter().any(|v| *v > 0.0),
        "the lamp lights the triangle"
    );
    for quantized in [a.clone(), b] {
        let (error, texel) =
            crate::support::worst_relative_error(&reference, &baked(quantized), 1e-3);
        assert!(error < 1e-4, "texel {texel}: relative error {error}");
    }
    // The same file without the extension is refused, naming it.
    let mut c = a.clone();
    c["extensionsUsed"] = json!([]);
    c["extensionsRequired"] = json!([]);
    let text = load_json(&c).unwrap_err().to_string();
    assert!(
        text.contains("POSITION") && text.contains("KHR_mesh_quantization"),
        "{text}"
    );
}

/// The unit square (0,0,0) (1,0,0) (0,0,1) (1,0,1), front face −y, as a strip (mesh and node
/// "strip", indices 0 1 2 3) and as a fan around its first corner ("fan", 0 1 3 2), the fan's
/// mesh also carrying a LINES and a LINE_STRIP primitive.
fn strip_and_fan() -> Value {
    let mut buffer = Vec::new();
    for v in [
        0.0f32, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 1.0, 0.0, 1.0,
    ] {
        buffer.extend(v.to_le_bytes());
    }
    for v in [0.0f32, 0.0, 1.0, 0.0, 0.0, 1.0, 1.0, 1.0] {
        buffer.extend(v.to_le_bytes());
    }
    for i in [0u16, 1, 2, 3, 0, 1, 3, 2] {
        buffer.extend(i.to_le_bytes());
    }
    let primitive = |mode: u32, indices: u32| json!({ "attributes": { "POSITION": 0, "TEXCOORD_1": 1 }, "indices": indices, "mode": mode });
    json!({
        "asset": { "version": "2.0" },
        "scene": 0,
        "scenes": [{ "nodes": [0, 1] }],
        "nodes": [{ "name": "strip", "mesh": 0 }, { "name": "fan", "mesh": 1 }],
        "meshes": [
            { "name": "strip", "primitives": [primitive(5, 2)] },
            { "name": "fan", "primitives": [primitive(6, 3), primitive(1, 2), primitive(3, 3)] }
        ],
        "accessors": [
            { "bufferView": 0, "componentType": 5126, "count": 4, "type": "VEC3",
              "min": [0.0, 0.0, 0.0], "max": [1.0, 0.0, 1.0] },
            { "bufferView": 1, "componentType": 5126, "count": 4, "type": "VEC2" },
            { "bufferView": 2, "byteOffset": 0, "componentType": U16, "count": 4, "type": "SCALAR" },
            { "bufferView": 2, "byteOffset": 8, "componentType": U16, "count": 4, "type": "SCALAR" }
        ],
        "bufferViews": [
            { "buffer": 0, "byteOffset": 0, "byteLength": 48 },
            { "buffer": 0, "byteOffset": 48, "byteLength": 32 },
            { "buffer": 0, "byteOffset": 80, "byteLength": 16 }
        ],
        "buffers": [{ "byteLength": buffer.len(), "uri": data_uri(&buffer) }]
    })
}

#[test]
fn strips_and_fans_become_front_facing_triangles_and_lines_are_noted() {
    let scene = load_json(&strip_and_fan()).unwrap();
    for (m, name) in ["strip", "fan"].iter().enumerate() {
        let mesh = &scene.meshes[m];
        assert_eq!((mesh.name.as_str(), mesh.triangle_count), (*name, 2));
        assert!((mesh.area - 1.0).abs() < 1e-6, "{name}: area {}", mesh.area);
        let range = mesh.first_triangle as usize..(mesh.first_triangle + 2) as usize;
        for triangle in &scene.triangles[range] {
            // Winding decides the front face: every triangle faces −y, as the square does.
            let facing = triangle.cross().normalize();
            assert!(
                (facing - glam::Vec3::NEG_Y).length() < 1e-6,
                "{name}: {facing}"
            );
        }
    }
    let notes: Vec<&String> = scene
        .report
        .notes
        .iter()
        .filter(|n| n.contains("mode"))
        .collect();
    assert_eq!(notes.len(), 1, "{:?}", scene.report.notes);
    assert!(
        notes[0].contains("'fan'") && notes[0].contains("Lines") && notes[0].contains("LineStrip"),
        "{}",
        notes[0]
    );
}

/// The handmade triangle's node instanced by EXT_mesh_gpu_instancing: TRANSLATION (accessor
/// 3) `translations`, and ROTATION (accessor 4) a quarter turn about y for the last instance.
fn instanced_triangle(translations: &[[f32; 3]], rotations: usize) -> Value {
    let mut json = with_required(&["EXT_mesh_gpu_instancing"]);
    let mut extra = Vec::new();
    for v in translations.iter().flatten() {
        extra.extend(v.to_le_bytes());
    }
    let half = std::f32::consts::FRAC_1_SQRT_2;
    for i in 0..rotations {
        let q = if i + 1 == rotations {
            [0.0, half, 0.0, half]
        } else {
            [0.0, 0.0, 0.0, 1.0]
        };
        for v in q {
            extra.extend(v.to_le_bytes());
        }
    }
    let views = json["bufferViews"].as_array_mut().unwrap();
    views.push(json!({ "buffer": 1, "byteOffset": 0, "byteLength": 12 * translations.len() }));
    views.push(json!({ "buffer": 1, "byteOffset": 12 * translations.len(),
                       "byteLength": 16 * rotations.max(1) }));
    let accessors = json["accessors"].as_array_mut().unwrap();
    accessors.push(json!({ "bufferView": 5, "componentType": 5126,
                           "count": translations.len(), "type": "VEC3" }));
    accessors.push(
        json!({ "bufferView": 6, "componentType": 5126, "count": rotations.max(1),
                           "type": "VEC4" }),
    );
    extra.resize(12 * translations.len() + 16 * rotations.max(1), 0);
    json["buffers"]
        .as_array_mut()
        .unwrap()
        .push(json!({ "byteLength": extra.len(), "uri": data_uri(&extra) }));
    json["nodes"][0]["extensions"] = json!({ "EXT_mesh_gpu_instancing": {
        "attributes": { "TRANSLATION": 3, "ROTATION": 4 } } });
    json
}

#[test]
fn every_gpu_instance_is_a_mesh_instance_with_its_own_texels() {
    let translations = [[0.0, 0.0, 0.0], [2.0, 0.0, 0.0], [4.0, 1.0, 0.0]];
    let scene = load_json(&instanced_triangle(&translations, 3)).unwrap();
    let names: Vec<&str> = scene.meshes.iter().map(|m| m.name.as_str()).collect();
    assert_eq!(names, ["tri[0]", "tri[1]", "tri[2]"]);
    assert_eq!(scene.triangles.len(), 3);
    // Instance 1 is moved by (2, 0, 0); instance 2 turned a quarter about y (x → −z), then
    // moved by (4, 1, 0).
    let p = |t: usize, k: usize| scene.triangles[t].positions[k];
    assert!((p(1, 1) - glam::Vec3::new(3.0, 0.0, 0.0)).length() < 1e-6);
    assert!(
        (p(2, 1) - glam::Vec3::new(4.0, 1.0, -1.0)).length() < 1e-5,
        "{}",
        p(2, 1)
    );
    // The instances share TEXCOORD_1, so each gets its own square of the atlas.
    assert!(
        scene.report.uv_layout.starts_with("PerMesh"),
        "{}",
        scene.report.uv_layout
    );
    let squares: Vec<[f32; 4]> = scene.meshes.iter().map(|m| m.uv_scale_offset).collect();
    assert!(
        squares[0] != squares[1] && squares[1] != squares[2],
        "{squares:?}"
    );
}

#[test]
fn gpu_instances_with_mismatched_counts_are_refused_naming_the_node() {
    let error = load_json(&instanced_triangle(&[[0.0; 3], [1.0, 0.0, 0.0]], 3)).unwrap_err();
    let text = error.to_string();
    assert!(
        matches!(&error, SceneError::BadNode { name, .. } if name == "tri"),
        "{text}"
    );
    assert!(
        text.contains("EXT_mesh_gpu_instancing") && text.contains("counts"),
        "{text}"
    );
}

/// A floor and a 1 m² emissive panel of `luminance` cd/m² (unless 0), beside a point lamp of
/// `lamp_cd` candela (unless 0).
fn lamp_and_panel(lamp_cd: f32, luminance: f32) -> Scene {
    use relight_scenegen::{quad, PointLight, SceneBuilder, Transform};
    let mut builder = SceneBuilder::new();
    let grey = builder.material("grey", [0.5, 0.5, 0.5, 1.0]);
    let floor = builder.mesh("floor", &quad(2.0, 2.0), grey);
    builder.node("floor", floor, Transform::IDENTITY, None);
    if luminance > 0.0 {
        let glow = builder.emissive_material("glow", [1.0; 4], [1.0; 3], luminance, false);
        let panel = builder.mesh("panel", &quad(1.0, 1.0), glow);
        builder.node("panel", panel, Transform::at([0.0, 1.0, 0.0]), None);
    }
    if lamp_cd > 0.0 {
        let lamp = PointLight {
            color: [1.0; 3],
            intensity_cd: lamp_cd,
            range: None,
            position: [0.0, 2.0, 0.0],
        };
        builder.point_light("lamp", &lamp, None);
    }
    let dir = crate::support::temp_dir();
    let path = dir.path().join("s.glb");
    builder.write_glb(&path).unwrap();
    relight_core::scene::load_scene(&path, &Default::default()).unwrap()
}

#[test]
fn no_light_and_emitters_a_millionth_of_the_lamps_are_noted() {
    let notes = |scene: &Scene| scene.report.notes.join("\n");
    let dark = lamp_and_panel(0.0, 0.0);
    assert!(notes(&dark).contains("no light"), "{}", notes(&dark));
    // 1 cd/m² over 1 m² beside 10^7 cd: a ten-millionth.
    let faint = lamp_and_panel(1e7, 1.0);
    let text = notes(&faint);
    assert!(
        text.contains("emissive mesh 'panel'") && text.contains("lamp 'lamp'"),
        "{text}"
    );
    // 100 cd/m² beside the same lamp: a hundred-thousandth, bright enough to be meant.
    for scene in [lamp_and_panel(1e7, 100.0), lamp_and_panel(100.0, 0.0)] {
        let text = notes(&scene);
        assert!(
            !text.contains("emissive") && !text.contains("no light"),
            "{text}"
        );
    }
}

#[test]
fn more_gpu_instances_than_the_limit_are_refused_naming_the_node() {
    // A sparse TRANSLATION accessor of 70 000 zeros (one substituted): a few bytes of file.
    let mut json = instanced_triangle(&[[0.0; 3]], 0);
    json["nodes"][0]["extensions"]["EXT_mesh_gpu_instancing"]["attributes"] =
        json!({ "TRANSLATION": 3 });
    json["accessors"][3] = json!({ "componentType": 5126, "count": 70_000, "type": "VEC3",
        "sparse": { "count": 1, "indices": { "bufferView": 3, "componentType": U8 },
                    "values": { "bufferView": 4 } } });
    let text = load_json(&json).unwrap_err().to_string();
    assert!(
        text.contains("'tri'") && text.contains("70000 instances") && text.contains("65536"),
        "{text}"
    );
}

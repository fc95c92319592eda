//! A glTF file written by hand, small enough to see whole: one triangle (mesh and node
//! "tri") whose buffer is a data URI, for tests that break one accessor, view or node at a
//! time, and `load_json` to load an edited copy.

use std::path::{Path, PathBuf};

use base64::Engine as _;
use relight_core::scene::{load_scene, Scene, SceneError, SceneOverrides};
use serde_json::{json, Value};

/// componentType codes.
pub const U8: u32 = 5121;
pub const U16: u32 = 5123;
pub const F32: u32 = 5126;

/// The triangle's buffer: positions (36 bytes at 0), TEXCOORD_1 (24 at 36), u16 `indices`
/// (6 at 60, padded to 68), a u8 sparse index 2 (at 68, padded to 72) and a sparse VEC3
/// value (0, 0, 5) (12 at 72): 84 bytes.
pub fn triangle_buffer(indices: [u16; 3]) -> Vec<u8> {
    let mut bytes = Vec::new();
    for v in [0.0f32, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0] {
        bytes.extend_from_slice(&v.to_le_bytes());
    }
    for v in [0.0f32, 0.0, 1.0, 0.0, 0.0, 1.0] {
        bytes.extend_from_slice(&v.to_le_bytes());
    }
    for i in indices {
        bytes.extend_from_slice(&i.to_le_bytes());
    }
    bytes.extend_from_slice(&[0, 0, 2, 0, 0, 0]);
    for v in [0.0f32, 0.0, 5.0] {
        bytes.extend_from_slice(&v.to_le_bytes());
    }
    assert_eq!(bytes.len(), 84);
    bytes
}

pub fn data_uri(bytes: &[u8]) -> String {
    format!(
        "data:application/octet-stream;base64,{}",
        base64::engine::general_purpose::STANDARD.encode(bytes)
    )
}

/// The triangle scene. Accessors: 0 POSITION, 1 TEXCOORD_1, 2 indices; views 0..=2 hold
/// them, 3 and 4 the sparse index and value (unused until a test adds `sparse`).
pub fn triangle() -> Value {
    json!({
        "asset": { "version": "2.0" },
        "scene": 0,
        "scenes": [{ "nodes": [0] }],
        "nodes": [{ "name": "tri", "mesh": 0 }],
        "meshes": [{
            "name": "tri",
            "primitives": [{
                "attributes": { "POSITION": 0, "TEXCOORD_1": 1 },
                "indices": 2
            }]
        }],
        "accessors": [
            { "bufferView": 0, "componentType": F32, "count": 3, "type": "VEC3",
              "min": [0.0, 0.0, 0.0], "max": [1.0, 0.0, 1.0] },
            { "bufferView": 1, "componentType": F32, "count": 3, "type": "VEC2" },
            { "bufferView": 2, "componentType": U16, "count": 3, "type": "SCALAR" }
        ],
        "bufferViews": [
            { "buffer": 0, "byteOffset": 0, "byteLength": 36 },
            { "buffer": 0, "byteOffset": 36, "byteLength": 24 },
            { "buffer": 0, "byteOffset": 60, "byteLength": 6 },
            { "buffer": 0, "byteOffset": 68, "byteLength": 1 },
            { "buffer": 0, "byteOffset": 72, "byteLength": 12 }
        ],
        "buffers": [{ "byteLength": 84, "uri": data_uri(&triangle_buffer([0, 1, 2])) }]
    })
}

/// Writes `json` as `dir/name` and returns the path.
pub fn write_json(dir: &Path, name: &str, json: &Value) -> PathBuf {
    let path = dir.join(name);
    std::fs::write(&path, serde_json::to_vec_pretty(json).expect("JSON")).expect("write");
    path
}

/// Loads `json` written to a fresh temporary directory.
pub fn load_json(json: &Value) -> Result<Scene, SceneError> {
    let dir = super::temp_dir();
    let path = write_json(dir.path(), "scene.gltf", json);
    load_scene(&path, &SceneOverrides::default())
}

/// The triangle, edited by `edit`, loaded: the error it must give.
pub fn edited_triangle_error(edit: impl FnOnce(&mut Value)) -> SceneError {
    let mut json = triangle();
    edit(&mut json);
    match load_json(&json) {
        Ok(_) => panic!("the edited triangle should not load"),
        Err(error) => error,
    }
}

/// Gives mesh `mesh`'s primitives the COLOR_0 `bytes` (normalized UNSIGNED_BYTE of `kind`),
/// in a buffer of their own (a data URI).
pub fn add_colour_accessor(gltf: &mut serde_json::Value, mesh: &str, bytes: &[u8], kind: &str) {
    let components = match kind {
        "VEC2" => 2,
        "VEC3" => 3,
        _ => 4,
    };
    let buffers = gltf["buffers"].as_array_mut().expect("buffers");
    buffers.push(json!({
        "byteLength": bytes.len(),
        "uri": data_uri(bytes),
    }));
    let buffer = buffers.len() - 1;
    let views = gltf["bufferViews"].as_array_mut().expect("views");
    views.push(json!({ "buffer": buffer, "byteLength": bytes.len() }));
    let view = views.len() - 1;
    let accessors = gltf["accessors"].as_array_mut().expect("accessors");
    accessors.push(json!({
        "bufferView": view,
        "componentType": 5121,
        "normalized": true,
        "count": bytes.len() / components,
        "type": kind,
    }));
    let accessor = accessors.len() - 1;
    let meshes = gltf["meshes"].as_array_mut().expect("meshes");
    let entry = meshes
        .iter_mut()
        .find(|m| m["name"] == mesh)
        .expect("the mesh");
    for primitive in entry["primitives"].as_array_mut().expect("primitives") {
        primitive["attributes"]["COLOR_0"] = json!(accessor);
    }
}

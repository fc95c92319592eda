//! A minimal binary glTF writer for `GET /api/scene.glb`: triangle meshes (POSITION, NORMAL,
//! TEXCOORD_0, TEXCOORD_1, u32 indices), one material and one root node each, node extras.
//!
//! Hand-written rather than through `gltf-json`: building `gltf_json::Root` takes as much code
//! (every accessor, view and `Checked` field spelled out) and would not write the same bytes
//! as the scene generator's writer, which this one matches exactly for what it writes (JSON
//! keys sorted, floats as the shortest decimal that reads back as the same f32, 4-byte
//! aligned views), so the page gets the file it always got.

use anyhow::{ensure, Context, Result};
use serde_json::{json, Map, Value};
use std::collections::HashSet;

use relight_core::scene::glb::{BufferViews, ARRAY_BUFFER, ELEMENT_ARRAY_BUFFER};

const FLOAT: u32 = 5126;
const UNSIGNED_INT: u32 = 5125;
const KHR_MATERIALS_EMISSIVE_STRENGTH: &str = "KHR_materials_emissive_strength";

/// One mesh's vertex data, world space.
#[derive(Clone, Debug, Default)]
pub struct GlbMesh {
    pub positions: Vec<[f32; 3]>,
    pub normals: Vec<[f32; 3]>,
    pub uv0: Vec<[f32; 2]>,
    pub uv1: Vec<[f32; 2]>,
    pub indices: Vec<u32>,
}

/// A fully rough dielectric: base colour, emission (factor × strength), sidedness.
#[derive(Clone, Copy, Debug)]
pub struct GlbMaterial {
    pub base_color: [f32; 4],
    pub emissive_factor: [f32; 3],
    pub emissive_strength: f32,
    pub double_sided: bool,
}

/// A node showing one mesh with its own material, both named like the node.
#[derive(Clone, Debug)]
pub struct GlbNode {
    pub name: String,
    pub mesh: GlbMesh,
    pub material: GlbMaterial,
    pub extras: Value,
}

/// `nodes` as one binary glTF file. Fails, naming the cause, on an empty or repeated node
/// name or unusable vertex data.
pub fn glb_bytes(nodes: &[GlbNode]) -> Result<Vec<u8>> {
    validate(nodes)?;
    let mut buffer = Buffer::default();
    let mut accessors = Vec::new();
    let meshes: Vec<Value> = nodes
        .iter()
        .enumerate()
        .map(|(index, node)| mesh_json(index, node, &mut buffer, &mut accessors))
        .collect();
    let mut root = Map::new();
    root.insert(
        "asset".into(),
        json!({"version": "2.0", "generator": concat!("relight scenegen ", env!("CARGO_PKG_VERSION"))}),
    );
    if nodes.iter().any(|n| n.material.emissive_strength != 1.0) {
        root.insert(
            "extensionsUsed".into(),
            json!([KHR_MATERIALS_EMISSIVE_STRENGTH]),
        );
    }
    root.insert("scene".into(), json!(0));
    root.insert(
        "scenes".into(),
        json!([{"name": "scene", "nodes": (0..nodes.len()).collect::<Vec<_>>()}]),
    );
    root.insert(
        "nodes".into(),
        nodes
            .iter()
            .enumerate()
            .map(|(index, node)| json!({"name": node.name, "mesh": index, "extras": node.extras}))
            .collect(),
    );
    root.insert(
        "materials".into(),
        nodes.iter().map(material_json).collect(),
    );
    root.insert("meshes".into(), Value::Array(meshes));
    root.insert("accessors".into(), Value::Array(accessors));
    root.insert("bufferViews".into(), Value::Array(buffer.0.views));
    root.insert(
        "buffers".into(),
        json!([{"byteLength": buffer.0.bytes.len()}]),
    );
    let text = serde_json::to_string_pretty(&Value::Object(root))?;
    container(&text, &buffer.0.bytes)
}

fn validate(nodes: &[GlbNode]) -> Result<()> {
    let mut names = HashSet::new();
    for node in nodes {
        ensure!(!node.name.is_empty(), "a node has an empty name");
        ensure!(
            names.insert(node.name.as_str()),
            "node name {:?} is used more than once",
            node.name
        );
    }
    for node in nodes {
        let m = &node.material;
        let name = &node.name;
        ensure!(
            m.base_color.iter().all(|c| (0.0..=1.0).contains(c)),
            "material {name:?}: base colour must lie in [0,1]"
        );
        ensure!(
            m.emissive_factor.iter().all(|c| (0.0..=1.0).contains(c)),
            "material {name:?}: emissive factor must lie in [0,1] (use the strength for more)"
        );
        ensure!(
            m.emissive_strength.is_finite() && m.emissive_strength >= 0.0,
            "material {name:?}: emissive strength must be finite and non-negative"
        );
    }
    for node in nodes {
        validate_mesh(&node.mesh).with_context(|| format!("mesh {:?}", node.name))?;
    }
    Ok(())
}

fn validate_mesh(data: &GlbMesh) -> Result<()> {
    let n = data.positions.len();
    ensure!(n > 0, "has no vertices");
    for (what, count) in [
        ("normals", data.normals.len()),
        ("TEXCOORD_0", data.uv0.len()),
        ("TEXCOORD_1", data.uv1.len()),
    ] {
        ensure!(count == n, "has {count} {what} for {n} vertices");
    }
    ensure!(n <= u32::MAX as usize, "has too many vertices");
    ensure!(
        !data.indices.is_empty() && data.indices.len().is_multiple_of(3),
        "has {} indices, not a positive multiple of 3",
        data.indices.len()
    );
    ensure!(
        data.indices.iter().all(|&i| (i as usize) < n),
        "has an index out of range"
    );
    let finite = |values: &[f32]| values.iter().all(|v| v.is_finite());
    ensure!(
        data.positions.iter().all(|p| finite(p))
            && data.uv0.iter().all(|p| finite(p))
            && data.uv1.iter().all(|p| finite(p)),
        "has a non-finite vertex attribute"
    );
    for normal in &data.normals {
        let length = normal.iter().map(|v| v * v).sum::<f32>().sqrt();
        ensure!(
            (length - 1.0).abs() < 1e-3,
            "has a normal of length {length}"
        );
    }
    Ok(())
}

fn mesh_json(
    index: usize,
    node: &GlbNode,
    buffer: &mut Buffer,
    accessors: &mut Vec<Value>,
) -> Value {
    let data = &node.mesh;
    let mut accessor = |view: usize,
                        count: usize,
                        kind: &str,
                        component: u32,
                        bounds: Option<(Value, Value)>| {
        let mut a =
            json!({"bufferView": view, "componentType": component, "count": count, "type": kind});
        if let Some((min, max)) = bounds {
            a["min"] = min;
            a["max"] = max;
        }
        accessors.push(a);
        accessors.len() - 1
    };
    let mut min = [f32::INFINITY; 3];
    let mut max = [f32::NEG_INFINITY; 3];
    for p in &data.positions {
        for axis in 0..3 {
            min[axis] = min[axis].min(p[axis]);
            max[axis] = max[axis].max(p[axis]);
        }
    }
    let n = data.positions.len();
    let view = buffer.push(
        data.positions.iter().flatten().map(|v| v.to_bits()),
        ARRAY_BUFFER,
    );
    let position = accessor(
        view,
        n,
        "VEC3",
        FLOAT,
        Some((json_f32s(&min), json_f32s(&max))),
    );
    let view = buffer.push(
        data.normals.iter().flatten().map(|v| v.to_bits()),
        ARRAY_BUFFER,
    );
    let normal = accessor(view, n, "VEC3", FLOAT, None);
    let view = buffer.push(data.uv0.iter().flatten().map(|v| v.to_bits()), ARRAY_BUFFER);
    let uv0 = accessor(view, n, "VEC2", FLOAT, None);
    let view = buffer.push(data.uv1.iter().flatten().map(|v| v.to_bits()), ARRAY_BUFFER);
    let uv1 = accessor(view, n, "VEC2", FLOAT, None);
    let view = buffer.push(data.indices.iter().copied(), ELEMENT_ARRAY_BUFFER);
    let indices = accessor(view, data.indices.len(), "SCALAR", UNSIGNED_INT, None);
    json!({
        "name": node.name,
        "primitives": [{
            "attributes": {"POSITION": position, "NORMAL": normal, "TEXCOORD_0": uv0, "TEXCOORD_1": uv1},
            "indices": indices,
            "material": index,
            "mode": 4,
        }],
    })
}

fn material_json(node: &GlbNode) -> Value {
    let material = &node.material;
    let mut m = json!({
        "name": node.name,
        "pbrMetallicRoughness": {
            "baseColorFactor": json_f32s(&material.base_color),
            "metallicFactor": 0.0,
            "roughnessFactor": 1.0,
        },
    });
    if material.emissive_factor != [0.0; 3] {
        m["emissiveFactor"] = json_f32s(&material.emissive_factor);
    }
    if material.emissive_strength != 1.0 {
        m["extensions"] = json!({
            KHR_MATERIALS_EMISSIVE_STRENGTH: {"emissiveStrength": json_f32(material.emissive_strength)}
        });
    }
    if material.double_sided {
        m["doubleSided"] = json!(true);
    }
    m
}

/// A JSON number with the shortest decimal that reads back as the same `f32`.
fn json_f32(value: f32) -> Value {
    value
        .to_string()
        .parse::<f64>()
        .ok()
        .and_then(serde_json::Number::from_f64)
        .map_or(Value::Null, Value::Number)
}

fn json_f32s(values: &[f32]) -> Value {
    Value::Array(values.iter().map(|&v| json_f32(v)).collect())
}

/// The binary buffer and its views (`scene::glb`), filled with 32-bit words.
#[derive(Default)]
struct Buffer(BufferViews);

impl Buffer {
    /// Appends little-endian 32-bit words in a new view; returns the view's index.
    fn push(&mut self, words: impl Iterator<Item = u32>, target: u32) -> usize {
        let bytes: Vec<u8> = words.flat_map(u32::to_le_bytes).collect();
        self.0.push(&bytes, Some(target), None)
    }
}

/// The GLB container (`scene::glb`).
fn container(json: &str, bin: &[u8]) -> Result<Vec<u8>> {
    relight_core::scene::glb::container(json, bin)
        .context("the scene is larger than a GLB can hold")
}

//! A minimal binary glTF writer for `GET /api/scene.glb`: triangle meshes (POSITION, NORMAL,
//! TEXCOORD_0, TEXCOORD_1, u32 indices), one material and one root node each, node extras.
//!
//! Hand-written rather than through `gltf-json`: building `gltf_json::Root` takes as much code
//! (every accessor, view and `Checked` field spelled out) and would not write the same bytes
//! as the scene generator's writer, which this one matches exactly for what it writes (JSON
//! keys sorted, floats as the shortest decimal that reads back as the same f32, 4-byte
//! aligned views), so the page gets the file it always got.

use serde_json::{json, Map, Value};
use std::collections::HashSet;
use thiserror::Error;

use relight_core::scene::glb::{BufferViews, ARRAY_BUFFER, ELEMENT_ARRAY_BUFFER};

const FLOAT: u32 = 5126;
const UNSIGNED_INT: u32 = 5125;
const KHR_MATERIALS_EMISSIVE_STRENGTH: &str = "KHR_materials_emissive_strength";

/// Why `glb_bytes` refused the nodes it was given.
#[derive(Debug, Error)]
pub enum GlbError {
    /// A node's name is empty.
    #[error("a node has an empty name")]
    EmptyNodeName,
    /// Two nodes have the same name.
    #[error("node name {name:?} is used more than once")]
    RepeatedNodeName {
        /// The repeated name.
        name: String,
    },
    /// A component of a material's base colour is outside [0, 1] (or not a number).
    #[error("material {material:?}: base colour must lie in [0,1]")]
    BaseColour {
        /// The material's name, which is its node's.
        material: String,
    },
    /// A component of a material's emissive factor is outside [0, 1] (or not a number).
    #[error(
        "material {material:?}: emissive factor must lie in [0,1] (use the strength for more)"
    )]
    EmissiveFactor {
        /// The material's name, which is its node's.
        material: String,
    },
    /// A material's emissive strength is negative, infinite or not a number.
    #[error("material {material:?}: emissive strength must be finite and non-negative")]
    EmissiveStrength {
        /// The material's name, which is its node's.
        material: String,
    },
    /// A node's vertex data cannot be written.
    #[error("mesh {mesh:?}")]
    Mesh {
        /// The mesh's name, which is its node's.
        mesh: String,
        /// What is wrong with its vertex data.
        #[source]
        error: GlbMeshError,
    },
    /// The file's JSON could not be written out.
    #[error(transparent)]
    Json(#[from] serde_json::Error),
    /// The file would not fit the GLB container's 32-bit lengths.
    #[error("the scene is larger than a GLB can hold")]
    TooLarge,
}

/// What is wrong with a mesh's vertex data (`GlbError::Mesh` names the mesh).
#[derive(Debug, Error)]
pub enum GlbMeshError {
    /// The mesh has no vertices.
    #[error("has no vertices")]
    NoVertices,
    /// A vertex attribute has another count than the positions.
    #[error("has {count} {attribute} for {vertices} vertices")]
    AttributeCount {
        /// How many values the attribute has.
        count: usize,
        /// The attribute: `normals`, `TEXCOORD_0` or `TEXCOORD_1`.
        attribute: &'static str,
        /// How many positions the mesh has.
        vertices: usize,
    },
    /// More vertices than 32-bit indices can name.
    #[error("has too many vertices")]
    TooManyVertices,
    /// No indices, or a count that is not a whole number of triangles.
    #[error("has {count} indices, not a positive multiple of 3")]
    IndexCount {
        /// How many indices the mesh has.
        count: usize,
    },
    /// An index names a vertex the mesh does not have.
    #[error("has an index out of range")]
    IndexOutOfRange,
    /// A position or UV is infinite or not a number.
    #[error("has a non-finite vertex attribute")]
    NonFinite,
    /// A normal is not of unit length.
    #[error("has a normal of length {length}")]
    NormalLength {
        /// The normal's length.
        length: f32,
    },
}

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
pub fn glb_bytes(nodes: &[GlbNode]) -> Result<Vec<u8>, GlbError> {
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

fn validate(nodes: &[GlbNode]) -> Result<(), GlbError> {
    let mut names = HashSet::new();
    for node in nodes {
        if node.name.is_empty() {
            return Err(GlbError::EmptyNodeName);
        }
        if !names.insert(node.name.as_str()) {
            return Err(GlbError::RepeatedNodeName {
                name: node.name.clone(),
            });
        }
    }
    for node in nodes {
        let m = &node.material;
        let material = || node.name.clone();
        if !m.base_color.iter().all(|c| (0.0..=1.0).contains(c)) {
            return Err(GlbError::BaseColour {
                material: material(),
            });
        }
        if !m.emissive_factor.iter().all(|c| (0.0..=1.0).contains(c)) {
            return Err(GlbError::EmissiveFactor {
                material: material(),
            });
        }
        if !(m.emissive_strength.is_finite() && m.emissive_strength >= 0.0) {
            return Err(GlbError::EmissiveStrength {
                material: material(),
            });
        }
    }
    for node in nodes {
        validate_mesh(&node.mesh).map_err(|error| GlbError::Mesh {
            mesh: node.name.clone(),
            error,
        })?;
    }
    Ok(())
}

fn validate_mesh(data: &GlbMesh) -> Result<(), GlbMeshError> {
    let n = data.positions.len();
    if n == 0 {
        return Err(GlbMeshError::NoVertices);
    }
    for (attribute, count) in [
        ("normals", data.normals.len()),
        ("TEXCOORD_0", data.uv0.len()),
        ("TEXCOORD_1", data.uv1.len()),
    ] {
        if count != n {
            return Err(GlbMeshError::AttributeCount {
                count,
                attribute,
                vertices: n,
            });
        }
    }
    if n > u32::MAX as usize {
        return Err(GlbMeshError::TooManyVertices);
    }
    if data.indices.is_empty() || !data.indices.len().is_multiple_of(3) {
        return Err(GlbMeshError::IndexCount {
            count: data.indices.len(),
        });
    }
    if !data.indices.iter().all(|&i| (i as usize) < n) {
        return Err(GlbMeshError::IndexOutOfRange);
    }
    let finite = |values: &[f32]| values.iter().all(|v| v.is_finite());
    if !(data.positions.iter().all(|p| finite(p))
        && data.uv0.iter().all(|p| finite(p))
        && data.uv1.iter().all(|p| finite(p)))
    {
        return Err(GlbMeshError::NonFinite);
    }
    for normal in &data.normals {
        let length = normal.iter().map(|v| v * v).sum::<f32>().sqrt();
        let unit = (length - 1.0).abs() < 1e-3; // false for a NaN length too
        if !unit {
            return Err(GlbMeshError::NormalLength { length });
        }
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
fn container(json: &str, bin: &[u8]) -> Result<Vec<u8>, GlbError> {
    relight_core::scene::glb::container(json, bin).ok_or(GlbError::TooLarge)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn triangle(name: &str) -> GlbNode {
        GlbNode {
            name: name.into(),
            mesh: GlbMesh {
                positions: vec![[0.0; 3], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]],
                normals: vec![[0.0, 0.0, 1.0]; 3],
                uv0: vec![[0.0; 2]; 3],
                uv1: vec![[0.0; 2]; 3],
                indices: vec![0, 1, 2],
            },
            material: GlbMaterial {
                base_color: [1.0; 4],
                emissive_factor: [0.0; 3],
                emissive_strength: 1.0,
                double_sided: false,
            },
            extras: json!({}),
        }
    }

    #[test]
    fn refusals_name_the_node_and_the_cause() {
        assert!(glb_bytes(&[triangle("a"), triangle("b")]).is_ok());
        let error = glb_bytes(&[triangle("a"), triangle("a")]).expect_err("repeated");
        assert_eq!(error.to_string(), "node name \"a\" is used more than once");
        let mut bright = triangle("lamp");
        bright.material.emissive_strength = f32::NAN;
        let error = glb_bytes(&[bright]).expect_err("NaN strength");
        assert_eq!(
            error.to_string(),
            "material \"lamp\": emissive strength must be finite and non-negative"
        );
        let mut bent = triangle("bent");
        bent.mesh.normals[1] = [f32::NAN; 3];
        let error = glb_bytes(&[bent]).expect_err("NaN normal");
        assert_eq!(
            relight_core::error_chain(&error),
            "mesh \"bent\": has a normal of length NaN"
        );
        let mut short = triangle("short");
        short.mesh.uv1.pop();
        let error = glb_bytes(&[short]).expect_err("short UVs");
        assert_eq!(
            relight_core::error_chain(&error),
            "mesh \"short\": has 2 TEXCOORD_1 for 3 vertices"
        );
    }
}

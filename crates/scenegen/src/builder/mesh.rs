//! Meshes of a `SceneBuilder`: the calls that add them (one material, or several over runs of
//! the indices), what is checked of their vertex data and parts on writing, and their glTF
//! JSON with the vertex data written into the binary buffer.

use super::{MaterialId, MeshId, SceneBuilder};
use crate::glb::{json_f32s, BufferBuilder, ARRAY_BUFFER, ELEMENT_ARRAY_BUFFER};
use crate::shapes::MeshData;
use anyhow::{ensure, Context, Result};
use serde_json::{json, Value};

#[derive(Clone, Debug)]
pub(super) struct Mesh {
    pub(super) name: String,
    pub(super) data: MeshData,
    material: MaterialId,
    /// Runs of `data.indices`, each written as a primitive of its own material over the same
    /// vertices; empty: one primitive of `material`.
    parts: Vec<(std::ops::Range<usize>, MaterialId)>,
}

impl SceneBuilder {
    /// A mesh of one triangle-list primitive. A mesh with TEXCOORD_1 may be used by one node
    /// only; one without may be instanced by many.
    pub fn mesh(
        &mut self,
        name: impl Into<String>,
        data: &MeshData,
        material: MaterialId,
    ) -> MeshId {
        self.meshes.push(Mesh {
            name: name.into(),
            data: data.clone(),
            material,
            parts: Vec::new(),
        });
        MeshId(self.meshes.len() - 1)
    }

    /// A mesh of several materials: one primitive per run of `data.indices` in `parts`
    /// (which must cover the indices in order, whole triangles each), all over the same
    /// vertices and light-map charts (a Cornell box's walls as one mesh).
    pub fn mesh_of_materials(
        &mut self,
        name: impl Into<String>,
        data: &MeshData,
        parts: &[(std::ops::Range<usize>, MaterialId)],
    ) -> MeshId {
        let material = parts.first().map_or(MaterialId(0), |(_, m)| *m);
        self.meshes.push(Mesh {
            name: name.into(),
            data: data.clone(),
            material,
            parts: parts.to_vec(),
        });
        MeshId(self.meshes.len() - 1)
    }

    /// The vertex data of `mesh` as it will be written.
    pub fn mesh_data(&self, mesh: MeshId) -> Option<&MeshData> {
        self.meshes.get(mesh.0).map(|m| &m.data)
    }

    /// The vertex data of every mesh, in `MeshId` order.
    pub fn meshes(&self) -> impl Iterator<Item = &MeshData> {
        self.meshes.iter().map(|m| &m.data)
    }
}

/// Checks `mesh`'s vertex data, that its materials exist (of `material_count`), and that its
/// parts cover its indices.
pub(super) fn validate_mesh(mesh: &Mesh, material_count: usize) -> Result<()> {
    validate_vertex_data(&mesh.data).with_context(|| format!("mesh {:?}", mesh.name))?;
    ensure!(
        mesh.material.0 < material_count && mesh.parts.iter().all(|(_, m)| m.0 < material_count),
        "mesh {:?} uses a material that does not exist",
        mesh.name
    );
    validate_parts(mesh)
}

fn validate_vertex_data(data: &MeshData) -> Result<()> {
    let n = data.positions.len();
    ensure!(n > 0, "has no vertices");
    ensure!(
        data.normals.len() == n,
        "has {} normals for {n} vertices",
        data.normals.len()
    );
    ensure!(
        data.uv0.len() == n,
        "has {} TEXCOORD_0 for {n} vertices",
        data.uv0.len()
    );
    ensure!(
        data.uv1.is_empty() || data.uv1.len() == n,
        "has {} TEXCOORD_1 for {n} vertices",
        data.uv1.len()
    );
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

/// A mesh of several materials: its parts cover the indices in order, whole triangles each.
fn validate_parts(mesh: &Mesh) -> Result<()> {
    if mesh.parts.is_empty() {
        return Ok(());
    }
    let mut next = 0;
    for (range, _) in &mesh.parts {
        ensure!(
            range.start == next && range.end > range.start && range.len() % 3 == 0,
            "mesh {:?}: parts must cover the indices in order, whole triangles each",
            mesh.name
        );
        next = range.end;
    }
    ensure!(
        next == mesh.data.indices.len(),
        "mesh {:?}: parts cover {next} of {} indices",
        mesh.name,
        mesh.data.indices.len()
    );
    Ok(())
}

/// Writes the vertex data of `mesh` into `buffer`, its accessors into `accessors`, and returns
/// the glTF mesh.
pub(super) fn mesh_json(
    mesh: &Mesh,
    buffer: &mut BufferBuilder,
    accessors: &mut Vec<Value>,
) -> Value {
    let data = &mesh.data;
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
    const FLOAT: u32 = 5126;
    const UNSIGNED_INT: u32 = 5125;
    let mut min = [f32::INFINITY; 3];
    let mut max = [f32::NEG_INFINITY; 3];
    for p in &data.positions {
        for axis in 0..3 {
            min[axis] = min[axis].min(p[axis]);
            max[axis] = max[axis].max(p[axis]);
        }
    }
    let n = data.positions.len();
    let view = buffer.push_f32s(data.positions.iter().flatten().copied(), ARRAY_BUFFER);
    let position = accessor(
        view,
        n,
        "VEC3",
        FLOAT,
        Some((json_f32s(&min), json_f32s(&max))),
    );
    let view = buffer.push_f32s(data.normals.iter().flatten().copied(), ARRAY_BUFFER);
    let normal = accessor(view, n, "VEC3", FLOAT, None);
    let view = buffer.push_f32s(data.uv0.iter().flatten().copied(), ARRAY_BUFFER);
    let uv0 = accessor(view, n, "VEC2", FLOAT, None);
    let mut attributes = json!({"POSITION": position, "NORMAL": normal, "TEXCOORD_0": uv0});
    if !data.uv1.is_empty() {
        let view = buffer.push_f32s(data.uv1.iter().flatten().copied(), ARRAY_BUFFER);
        attributes["TEXCOORD_1"] = json!(accessor(view, n, "VEC2", FLOAT, None));
    }
    let whole = [(0..data.indices.len(), mesh.material)];
    let parts = if mesh.parts.is_empty() {
        &whole[..]
    } else {
        &mesh.parts[..]
    };
    let primitives: Vec<Value> = parts
        .iter()
        .map(|(range, material)| {
            let slice = &data.indices[range.clone()];
            let view = buffer.push_u32s(slice.iter().copied(), ELEMENT_ARRAY_BUFFER);
            let indices = accessor(view, slice.len(), "SCALAR", UNSIGNED_INT, None);
            json!({
                "attributes": attributes,
                "indices": indices,
                "material": material.0,
                "mode": 4,
            })
        })
        .collect();
    json!({
        "name": mesh.name,
        "primitives": primitives,
    })
}

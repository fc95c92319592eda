//! `SceneBuilder`: collects materials, meshes, nodes and KHR_lights_punctual lights in code and
//! writes them as glTF 2.0, either `.gltf` with a `.bin` beside it or a single `.glb`.
//!
//! Building never fails; everything is checked when the scene is written (unique node names,
//! an acyclic hierarchy, one node per light-mapped mesh, consistent vertex data, sane lights),
//! so a mistake surfaces as one error message instead of a broken file.

use super::atlas_layout::AtlasLayout;
use super::glb::{
    glb_bytes, json_f32, json_f32s, uri_escape, BufferBuilder, ARRAY_BUFFER, ELEMENT_ARRAY_BUFFER,
};
use super::shapes::MeshData;
use super::transform::{rotation_from_direction, Transform};
use anyhow::{bail, ensure, Context, Result};
use glam::Mat4;
use serde_json::{json, Map, Value};
use std::collections::HashMap;
use std::path::Path;

/// The glTF extension for lights.
pub const KHR_LIGHTS_PUNCTUAL: &str = "KHR_lights_punctual";
/// The glTF extension that lets emissive colour exceed 1.
pub const KHR_MATERIALS_EMISSIVE_STRENGTH: &str = "KHR_materials_emissive_strength";

#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct MaterialId(usize);
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct MeshId(usize);
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct NodeId(usize);

impl MaterialId {
    /// Index into the glTF `materials` array.
    pub fn index(self) -> usize {
        self.0
    }
}

impl MeshId {
    /// Index into the glTF `meshes` array.
    pub fn index(self) -> usize {
        self.0
    }
}

impl NodeId {
    /// Index into the glTF `nodes` array.
    pub fn index(self) -> usize {
        self.0
    }
}

/// A point light (KHR_lights_punctual `point`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PointLight {
    /// Linear RGB in [0,1].
    pub color: [f32; 3],
    /// Luminous intensity in candela.
    pub intensity_cd: f32,
    /// Distance beyond which the light may be cut off; `None` is unlimited.
    pub range: Option<f32>,
    /// Position in the parent's frame (the world, unless made a child).
    pub position: [f32; 3],
}

/// A spot light (KHR_lights_punctual `spot`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SpotLight {
    pub color: [f32; 3],
    /// Luminous intensity on the axis, in candela.
    pub intensity_cd: f32,
    pub range: Option<f32>,
    pub position: [f32; 3],
    /// Where the cone points, in the parent's frame; need not be normalized.
    pub direction: [f32; 3],
    /// Radians from the axis where the falloff starts.
    pub inner_cone: f32,
    /// Radians from the axis where the light ends; `inner_cone < outer_cone <= π/2`.
    pub outer_cone: f32,
}

/// A directional light (KHR_lights_punctual `directional`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DirectionalLight {
    pub color: [f32; 3],
    /// Illuminance in lux on a surface facing the light.
    pub illuminance_lux: f32,
    /// Direction the light travels in; need not be normalized.
    pub direction: [f32; 3],
}

#[derive(Clone, Debug)]
struct Material {
    name: String,
    base_color: [f32; 4],
    emissive_factor: [f32; 3],
    emissive_strength: f32,
    double_sided: bool,
}

#[derive(Clone, Debug)]
struct Mesh {
    name: String,
    data: MeshData,
    material: MaterialId,
    /// Runs of `data.indices`, each written as a primitive of its own material over the same
    /// vertices; empty: one primitive of `material`.
    parts: Vec<(std::ops::Range<usize>, MaterialId)>,
}

#[derive(Clone, Copy, Debug)]
enum LightKind {
    Point,
    Spot { inner_cone: f32, outer_cone: f32 },
    Directional,
}

#[derive(Clone, Debug)]
struct Light {
    name: String,
    kind: LightKind,
    color: [f32; 3],
    intensity: f32,
    range: Option<f32>,
}

#[derive(Clone, Debug)]
enum NodeContent {
    Group,
    Mesh(MeshId),
    /// A light, and the direction its node's -Z has to point to (`None` for point lights).
    Light(usize, Option<[f32; 3]>),
}

#[derive(Clone, Debug)]
struct Node {
    name: String,
    transform: Transform,
    content: NodeContent,
    extras: Option<Value>,
}

/// A glTF 2.0 scene under construction. See the module docs for the checks made on writing.
#[derive(Clone, Debug, Default)]
pub struct SceneBuilder {
    materials: Vec<Material>,
    meshes: Vec<Mesh>,
    lights: Vec<Light>,
    nodes: Vec<Node>,
    /// `(parent, child)` pairs, in the order `child_of` was called.
    links: Vec<(NodeId, NodeId)>,
    scene_extras: Option<Value>,
}

impl SceneBuilder {
    pub fn new() -> Self {
        Self::default()
    }

    /// Sets `scenes[0].extras`.
    pub fn scene_extras(&mut self, extras: Value) -> &mut Self {
        self.scene_extras = Some(extras);
        self
    }

    /// A non-emissive, single-sided, fully rough dielectric material.
    pub fn material(&mut self, name: impl Into<String>, base_color: [f32; 4]) -> MaterialId {
        self.emissive_material(name, base_color, [0.0; 3], 1.0, false)
    }

    /// An emissive material: luminance = `emissive_factor` × `emissive_strength` cd/m²
    /// (`emissive_factor` in [0,1]; a strength other than 1 is written with
    /// KHR_materials_emissive_strength).
    pub fn emissive_material(
        &mut self,
        name: impl Into<String>,
        base_color: [f32; 4],
        emissive_factor: [f32; 3],
        emissive_strength: f32,
        double_sided: bool,
    ) -> MaterialId {
        self.materials.push(Material {
            name: name.into(),
            base_color,
            emissive_factor,
            emissive_strength,
            double_sided,
        });
        MaterialId(self.materials.len() - 1)
    }

    /// A mesh of one triangle-list primitive. A light-mapped mesh may be used by one node only.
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

    /// A node showing `mesh`. `extras` go on the node, e.g. `{"relight_toggleable": true}`.
    pub fn node(
        &mut self,
        name: impl Into<String>,
        mesh: MeshId,
        transform: Transform,
        extras: Option<Value>,
    ) -> NodeId {
        self.push_node(name.into(), transform, NodeContent::Mesh(mesh), extras)
    }

    /// A node without content, to parent others under a common transform.
    pub fn group(
        &mut self,
        name: impl Into<String>,
        transform: Transform,
        extras: Option<Value>,
    ) -> NodeId {
        self.push_node(name.into(), transform, NodeContent::Group, extras)
    }

    /// Makes `child` a child of `parent`: its transform becomes relative to the parent's.
    pub fn child_of(&mut self, parent: NodeId, child: NodeId) -> &mut Self {
        self.links.push((parent, child));
        self
    }

    /// A point light on a node of its own named `name`; the light gets the same name.
    pub fn point_light(
        &mut self,
        name: impl Into<String>,
        light: &PointLight,
        extras: Option<Value>,
    ) -> NodeId {
        let name = name.into();
        let index = self.push_light(
            &name,
            LightKind::Point,
            light.color,
            light.intensity_cd,
            light.range,
        );
        let transform = Transform::at(light.position);
        self.push_node(name, transform, NodeContent::Light(index, None), extras)
    }

    /// A spot light on a node of its own, rotated so that its -Z points along `direction`.
    pub fn spot_light(
        &mut self,
        name: impl Into<String>,
        light: &SpotLight,
        extras: Option<Value>,
    ) -> NodeId {
        let name = name.into();
        let kind = LightKind::Spot {
            inner_cone: light.inner_cone,
            outer_cone: light.outer_cone,
        };
        let index = self.push_light(&name, kind, light.color, light.intensity_cd, light.range);
        let transform = Transform::at(light.position);
        let content = NodeContent::Light(index, Some(light.direction));
        self.push_node(name, transform, content, extras)
    }

    /// A directional light on a node of its own at the origin, rotated so that its -Z points
    /// along `direction`.
    pub fn directional_light(
        &mut self,
        name: impl Into<String>,
        light: &DirectionalLight,
        extras: Option<Value>,
    ) -> NodeId {
        let name = name.into();
        let kind = LightKind::Directional;
        let index = self.push_light(&name, kind, light.color, light.illuminance_lux, None);
        let content = NodeContent::Light(index, Some(light.direction));
        self.push_node(name, Transform::IDENTITY, content, extras)
    }

    fn push_light(
        &mut self,
        name: &str,
        kind: LightKind,
        color: [f32; 3],
        intensity: f32,
        range: Option<f32>,
    ) -> usize {
        self.lights.push(Light {
            name: name.to_string(),
            kind,
            color,
            intensity,
            range,
        });
        self.lights.len() - 1
    }

    fn push_node(
        &mut self,
        name: String,
        transform: Transform,
        content: NodeContent,
        extras: Option<Value>,
    ) -> NodeId {
        self.nodes.push(Node {
            name,
            transform,
            content,
            extras,
        });
        NodeId(self.nodes.len() - 1)
    }

    /// Moves every mesh's light-map charts into one shared `atlas_size`² atlas (see
    /// `AtlasLayout`), measuring each mesh in the world frame of the node that shows it.
    pub fn pack_shared_atlas(&mut self, atlas_size: u32, gap_texels: u32) -> Result<AtlasLayout> {
        let worlds = self.world_matrices()?;
        let mut mesh_world = vec![Mat4::IDENTITY; self.meshes.len()];
        for (node, world) in self.nodes.iter().zip(&worlds) {
            if let NodeContent::Mesh(mesh) = node.content {
                if let Some(slot) = mesh_world.get_mut(mesh.0) {
                    *slot = *world;
                }
            }
        }
        let items: Vec<(&MeshData, Mat4)> = self
            .meshes
            .iter()
            .map(|m| &m.data)
            .zip(mesh_world)
            .collect();
        let layout = AtlasLayout::pack(&items, atlas_size, gap_texels)?;
        for (index, mesh) in self.meshes.iter_mut().enumerate() {
            layout.apply(index, &mut mesh.data);
        }
        Ok(layout)
    }

    /// The world matrix of every node, in node order. Fails on a broken hierarchy.
    pub fn world_matrices(&self) -> Result<Vec<Mat4>> {
        let parents = self.parents()?;
        let mut worlds: Vec<Option<Mat4>> = vec![None; self.nodes.len()];
        for start in 0..self.nodes.len() {
            // Walk up to a root or to a node whose world matrix is known, then back down.
            let mut chain = Vec::new();
            let mut at = Some(start);
            while let Some(index) = at {
                if worlds[index].is_some() {
                    break;
                }
                chain.push(index);
                at = parents[index];
            }
            for &index in chain.iter().rev() {
                let parent_world = parents[index]
                    .and_then(|parent| worlds[parent])
                    .unwrap_or(Mat4::IDENTITY);
                worlds[index] = Some(parent_world * self.nodes[index].transform.matrix());
            }
        }
        Ok(worlds
            .into_iter()
            .map(|w| w.unwrap_or(Mat4::IDENTITY))
            .collect())
    }

    /// Each node's parent; fails on a child with two parents, a dangling id or a cycle.
    fn parents(&self) -> Result<Vec<Option<usize>>> {
        let mut parents: Vec<Option<usize>> = vec![None; self.nodes.len()];
        for &(parent, child) in &self.links {
            let count = self.nodes.len();
            ensure!(
                parent.0 < count && child.0 < count,
                "child_of({}, {}) names a node that does not exist (of {count})",
                parent.0,
                child.0
            );
            if let Some(other) = parents[child.0] {
                bail!(
                    "node {:?} is a child of both {:?} and {:?}",
                    self.nodes[child.0].name,
                    self.nodes[other].name,
                    self.nodes[parent.0].name
                );
            }
            parents[child.0] = Some(parent.0);
        }
        // Every node must reach a root within `nodes.len()` steps.
        for (index, node) in self.nodes.iter().enumerate() {
            let mut at = index;
            for _ in 0..=self.nodes.len() {
                match parents[at] {
                    Some(parent) => at = parent,
                    None => break,
                }
            }
            ensure!(
                parents[at].is_none(),
                "node {:?} is part of a parent cycle",
                node.name
            );
        }
        Ok(parents)
    }

    /// Checks everything that could make the written file invalid or useless for light maps.
    fn validate(&self) -> Result<Vec<Option<usize>>> {
        let parents = self.parents()?;
        let mut names: HashMap<&str, usize> = HashMap::new();
        let mut mesh_users: HashMap<usize, &str> = HashMap::new();
        for node in &self.nodes {
            ensure!(!node.name.is_empty(), "a node has an empty name");
            let count = names.entry(&node.name).or_default();
            *count += 1;
            ensure!(
                *count == 1,
                "node name {:?} is used more than once",
                node.name
            );
            let t = &node.transform;
            ensure!(
                t.translation
                    .iter()
                    .chain(&t.rotation)
                    .chain(&t.scale)
                    .all(|v| v.is_finite()),
                "node {:?} has a non-finite transform",
                node.name
            );
            let q_len = t.rotation.iter().map(|v| v * v).sum::<f32>().sqrt();
            ensure!(
                (q_len - 1.0).abs() < 1e-4,
                "node {:?} has a rotation of length {q_len}",
                node.name
            );
            match node.content {
                NodeContent::Group => {}
                NodeContent::Mesh(mesh) => {
                    ensure!(
                        mesh.0 < self.meshes.len(),
                        "node {:?} shows a mesh that does not exist",
                        node.name
                    );
                    if let Some(other) = mesh_users.insert(mesh.0, &node.name) {
                        bail!(
                            "mesh {:?} is shown by nodes {other:?} and {:?}; a light-mapped mesh needs a node of its own",
                            self.meshes[mesh.0].name,
                            node.name
                        );
                    }
                }
                NodeContent::Light(_, direction) => {
                    if let Some(direction) = direction {
                        ensure!(
                            rotation_from_direction(direction).is_some(),
                            "light {:?} has no direction ({direction:?})",
                            node.name
                        );
                    }
                }
            }
        }
        for material in &self.materials {
            let name = &material.name;
            ensure!(
                material.base_color.iter().all(|c| (0.0..=1.0).contains(c)),
                "material {name:?}: base colour must lie in [0,1]"
            );
            ensure!(
                material
                    .emissive_factor
                    .iter()
                    .all(|c| (0.0..=1.0).contains(c)),
                "material {name:?}: emissive factor must lie in [0,1] (use the strength for more)"
            );
            ensure!(
                material.emissive_strength.is_finite() && material.emissive_strength >= 0.0,
                "material {name:?}: emissive strength must be finite and non-negative"
            );
        }
        for mesh in &self.meshes {
            validate_mesh(mesh).with_context(|| format!("mesh {:?}", mesh.name))?;
            ensure!(
                mesh.material.0 < self.materials.len()
                    && mesh.parts.iter().all(|(_, m)| m.0 < self.materials.len()),
                "mesh {:?} uses a material that does not exist",
                mesh.name
            );
            if !mesh.parts.is_empty() {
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
            }
        }
        for light in &self.lights {
            let name = &light.name;
            ensure!(
                light.color.iter().all(|c| (0.0..=1.0).contains(c)),
                "light {name:?}: colour must lie in [0,1]"
            );
            ensure!(
                light.intensity.is_finite() && light.intensity >= 0.0,
                "light {name:?}: intensity must be finite and non-negative"
            );
            if let Some(range) = light.range {
                ensure!(
                    range.is_finite() && range > 0.0,
                    "light {name:?}: range must be positive"
                );
            }
            if let LightKind::Spot {
                inner_cone,
                outer_cone,
            } = light.kind
            {
                ensure!(
                    0.0 <= inner_cone
                        && inner_cone < outer_cone
                        && outer_cone <= std::f32::consts::FRAC_PI_2,
                    "spot {name:?}: need 0 <= inner ({inner_cone}) < outer ({outer_cone}) <= π/2"
                );
            }
        }
        Ok(parents)
    }

    /// The glTF JSON text and the binary buffer it refers to. `bin_uri` is written as
    /// `buffers[0].uri` (already URI-escaped); `None` leaves the uri out, as GLB wants.
    pub fn to_gltf_json(&self, bin_uri: Option<&str>) -> Result<(String, Vec<u8>)> {
        let parents = self.validate()?;
        let mut buffer = BufferBuilder::default();
        let mut accessors = Vec::new();
        let mut meshes = Vec::new();
        for mesh in &self.meshes {
            meshes.push(mesh_json(mesh, &mut buffer, &mut accessors));
        }
        let mut root = Map::new();
        root.insert(
            "asset".into(),
            json!({"version": "2.0", "generator": concat!("relight scenegen ", env!("CARGO_PKG_VERSION"))}),
        );
        let mut used = Vec::new();
        if !self.lights.is_empty() {
            used.push(KHR_LIGHTS_PUNCTUAL);
        }
        if self.materials.iter().any(|m| m.emissive_strength != 1.0) {
            used.push(KHR_MATERIALS_EMISSIVE_STRENGTH);
        }
        if !used.is_empty() {
            root.insert("extensionsUsed".into(), json!(used));
        }
        if !self.lights.is_empty() {
            let lights: Vec<Value> = self.lights.iter().map(light_json).collect();
            root.insert(
                "extensions".into(),
                json!({ KHR_LIGHTS_PUNCTUAL: { "lights": lights } }),
            );
        }
        let roots: Vec<usize> = (0..self.nodes.len())
            .filter(|&i| parents[i].is_none())
            .collect();
        let mut scene = json!({"name": "scene", "nodes": roots});
        if let Some(extras) = &self.scene_extras {
            scene["extras"] = extras.clone();
        }
        root.insert("scene".into(), json!(0));
        root.insert("scenes".into(), json!([scene]));
        root.insert(
            "nodes".into(),
            Value::Array(
                self.nodes
                    .iter()
                    .enumerate()
                    .map(|(index, node)| {
                        let children: Vec<usize> = self
                            .links
                            .iter()
                            .filter(|(parent, _)| parent.0 == index)
                            .map(|(_, child)| child.0)
                            .collect();
                        node_json(node, &children)
                    })
                    .collect::<Result<_>>()?,
            ),
        );
        root.insert(
            "materials".into(),
            Value::Array(self.materials.iter().map(material_json).collect()),
        );
        root.insert("meshes".into(), Value::Array(meshes));
        root.insert("accessors".into(), Value::Array(accessors));
        let mut buffer_json = json!({"byteLength": buffer.bytes.len()});
        if let Some(uri) = bin_uri {
            buffer_json["uri"] = json!(uri);
        }
        root.insert(
            "bufferViews".into(),
            Value::Array(std::mem::take(&mut buffer.views)),
        );
        root.insert("buffers".into(), json!([buffer_json]));
        let text = serde_json::to_string_pretty(&Value::Object(root))?;
        Ok((text, buffer.bytes))
    }

    /// Writes `path` (glTF JSON) and the buffer beside it, named like `path` with extension
    /// `.bin` and referenced by a relative URI.
    pub fn write_gltf(&self, path: impl AsRef<Path>) -> Result<()> {
        let path = path.as_ref();
        let bin_path = path.with_extension("bin");
        ensure!(
            bin_path != path,
            "{} would be overwritten by its own buffer",
            path.display()
        );
        let bin_name = bin_path
            .file_name()
            .and_then(|name| name.to_str())
            .with_context(|| format!("{} has no file name usable as a URI", bin_path.display()))?;
        let (json, bin) = self.to_gltf_json(Some(&uri_escape(bin_name)))?;
        std::fs::write(path, json).with_context(|| format!("writing {}", path.display()))?;
        std::fs::write(&bin_path, bin)
            .with_context(|| format!("writing {}", bin_path.display()))?;
        Ok(())
    }

    /// The scene as the bytes of one binary glTF file, in memory.
    pub fn to_glb_bytes(&self) -> Result<Vec<u8>> {
        let (json, bin) = self.to_gltf_json(None)?;
        Ok(glb_bytes(&json, &bin))
    }

    /// Writes the scene as one binary glTF file.
    pub fn write_glb(&self, path: impl AsRef<Path>) -> Result<()> {
        let path = path.as_ref();
        std::fs::write(path, self.to_glb_bytes()?)
            .with_context(|| format!("writing {}", path.display()))
    }
}

fn validate_mesh(mesh: &Mesh) -> Result<()> {
    let data = &mesh.data;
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

/// Writes the vertex data of `mesh` into `buffer`, its accessors into `accessors`, and returns
/// the glTF mesh.
fn mesh_json(mesh: &Mesh, buffer: &mut BufferBuilder, accessors: &mut Vec<Value>) -> Value {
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

fn material_json(material: &Material) -> Value {
    let mut m = json!({
        "name": material.name,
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

fn light_json(light: &Light) -> Value {
    let kind = match light.kind {
        LightKind::Point => "point",
        LightKind::Spot { .. } => "spot",
        LightKind::Directional => "directional",
    };
    let mut l = json!({
        "name": light.name,
        "type": kind,
        "color": json_f32s(&light.color),
        "intensity": json_f32(light.intensity),
    });
    if let Some(range) = light.range {
        l["range"] = json_f32(range);
    }
    if let LightKind::Spot {
        inner_cone,
        outer_cone,
    } = light.kind
    {
        l["spot"] =
            json!({"innerConeAngle": json_f32(inner_cone), "outerConeAngle": json_f32(outer_cone)});
    }
    l
}

fn node_json(node: &Node, children: &[usize]) -> Result<Value> {
    let mut n = json!({"name": node.name});
    let mut transform = node.transform;
    match node.content {
        NodeContent::Group => {}
        NodeContent::Mesh(mesh) => n["mesh"] = json!(mesh.0),
        NodeContent::Light(index, direction) => {
            if let Some(direction) = direction {
                transform.rotation = rotation_from_direction(direction)
                    .with_context(|| format!("light {:?} has no direction", node.name))?;
            }
            n["extensions"] = json!({ KHR_LIGHTS_PUNCTUAL: {"light": index} });
        }
    }
    if !children.is_empty() {
        n["children"] = json!(children);
    }
    let identity = Transform::IDENTITY;
    if transform.translation != identity.translation {
        n["translation"] = json_f32s(&transform.translation);
    }
    if transform.rotation != identity.rotation {
        n["rotation"] = json_f32s(&transform.rotation);
    }
    if transform.scale != identity.scale {
        n["scale"] = json_f32s(&transform.scale);
    }
    if let Some(extras) = &node.extras {
        n["extras"] = extras.clone();
    }
    Ok(n)
}

#[cfg(test)]
mod tests {
    use super::super::shapes::{box_mesh, quad};
    use super::super::test_support::ParsedScene;
    use super::*;

    fn small_scene() -> SceneBuilder {
        let mut scene = SceneBuilder::new();
        scene.scene_extras(json!({"relight_atlas_size": 64}));
        let grey = scene.material("grey", [0.5, 0.5, 0.5, 1.0]);
        let glow = scene.emissive_material("glow", [1.0; 4], [1.0, 0.5, 0.25], 40.0, true);
        let cube = scene.mesh("cube", &box_mesh([1.0, 2.0, 3.0]), grey);
        let panel = scene.mesh("panel", &quad(1.0, 1.0), glow);
        let group = scene.group(
            "group",
            Transform::at([1.0, 0.0, 0.0]).scaled([2.0; 3]),
            None,
        );
        let cube = scene.node(
            "cube",
            cube,
            Transform::at([0.0, 1.0, 0.0]).rotated_y(0.5),
            Some(json!({"relight_toggleable": true})),
        );
        scene.child_of(group, cube);
        scene.node("panel", panel, Transform::at([0.0, 3.0, 0.0]), None);
        let light = PointLight {
            color: [1.0; 3],
            intensity_cd: 100.0,
            range: Some(10.0),
            position: [0.0, 2.0, 0.0],
        };
        scene.point_light("bulb", &light, None);
        let spot = SpotLight {
            color: [1.0; 3],
            intensity_cd: 50.0,
            range: None,
            position: [0.0, 4.0, 0.0],
            direction: [0.0, -1.0, 0.0],
            inner_cone: 0.2,
            outer_cone: 0.4,
        };
        scene.spot_light("spot", &spot, None);
        let sun = DirectionalLight {
            color: [1.0; 3],
            illuminance_lux: 1000.0,
            direction: [0.0, 0.0, 1.0],
        };
        scene.directional_light("sun", &sun, Some(json!({"relight_static": true})));
        scene
    }

    #[test]
    fn gltf_json_has_the_expected_structure() {
        let scene = small_scene();
        let parsed = ParsedScene::new(&scene);
        let json = &parsed.json;
        assert_eq!(json["asset"]["version"], "2.0");
        assert_eq!(json["scene"], 0);
        assert_eq!(json["scenes"][0]["extras"]["relight_atlas_size"], 64);
        // Roots: the group, the panel and the three lights; the cube hangs under the group.
        assert_eq!(json["scenes"][0]["nodes"], json!([0, 2, 3, 4, 5]));
        assert_eq!(json["nodes"][0]["children"], json!([1]));
        assert_eq!(json["nodes"][1]["extras"]["relight_toggleable"], true);
        assert_eq!(json["nodes"][5]["extras"]["relight_static"], true);
        let used = json["extensionsUsed"].as_array().expect("extensionsUsed");
        assert!(used.contains(&json!(KHR_LIGHTS_PUNCTUAL)));
        assert!(used.contains(&json!(KHR_MATERIALS_EMISSIVE_STRENGTH)));
        assert!(json.get("extensionsRequired").is_none());

        let lights = json["extensions"][KHR_LIGHTS_PUNCTUAL]["lights"]
            .as_array()
            .expect("lights");
        assert_eq!(lights.len(), 3);
        assert_eq!(lights[0]["type"], "point");
        assert_eq!(lights[0]["range"], 10.0);
        assert_eq!(lights[1]["type"], "spot");
        assert_eq!(lights[1]["spot"]["outerConeAngle"], 0.4);
        assert!(lights[1].get("range").is_none());
        assert_eq!(lights[2]["type"], "directional");
        assert_eq!(lights[2]["intensity"], 1000.0);
        let (_, _, down) = parsed.light("spot");
        assert!(down.distance(glam::Vec3::NEG_Y) < 1e-5);
        let (_, _, sun) = parsed.light("sun");
        assert!(sun.distance(glam::Vec3::Z) < 1e-5);

        let glow = &json["materials"][1];
        assert_eq!(glow["emissiveFactor"], json!([1.0, 0.5, 0.25]));
        assert_eq!(
            glow["extensions"][KHR_MATERIALS_EMISSIVE_STRENGTH]["emissiveStrength"],
            40.0
        );
        assert_eq!(glow["doubleSided"], true);
        let grey = &json["materials"][0];
        assert!(grey.get("emissiveFactor").is_none() && grey.get("extensions").is_none());
        assert!(grey.get("doubleSided").is_none());

        let world = parsed.node("cube").world.transform_point3(glam::Vec3::ZERO);
        assert!(
            world.distance(glam::Vec3::new(1.0, 2.0, 0.0)) < 1e-5,
            "{world:?}"
        );
    }

    #[test]
    fn accessors_describe_the_buffer() {
        let scene = small_scene();
        let parsed = ParsedScene::new(&scene);
        let json = &parsed.json;
        assert_eq!(
            json["buffers"][0]["byteLength"].as_u64(),
            Some(parsed.bin.len() as u64)
        );
        assert_eq!(json["buffers"][0]["uri"], "scene.bin");
        for view in json["bufferViews"].as_array().expect("views") {
            let offset = view["byteOffset"].as_u64().expect("offset");
            let length = view["byteLength"].as_u64().expect("length");
            assert_eq!(offset % 4, 0);
            assert!(offset + length <= parsed.bin.len() as u64);
        }
        let primitive = &json["meshes"][0]["primitives"][0];
        let attributes = primitive["attributes"].as_object().expect("attributes");
        for name in ["POSITION", "NORMAL", "TEXCOORD_0", "TEXCOORD_1"] {
            let accessor = &json["accessors"][attributes[name].as_u64().expect("index") as usize];
            assert_eq!(accessor["count"], 24, "{name}");
        }
        let indices = &json["accessors"][primitive["indices"].as_u64().expect("indices") as usize];
        assert_eq!(indices["count"], 36);
        assert_eq!(indices["componentType"], 5125);
        let position = parsed.position_accessor(0);
        assert_eq!(position["min"], json!([-0.5, -1.0, -1.5]));
        assert_eq!(position["max"], json!([0.5, 1.0, 1.5]));
        // The data read back from the buffer matches the mesh and the stated min/max.
        let index = attributes["POSITION"].as_u64().expect("index") as usize;
        let data = parsed.accessor_f32(index);
        let want: Vec<f32> = box_mesh([1.0, 2.0, 3.0])
            .positions
            .into_iter()
            .flatten()
            .collect();
        assert_eq!(data, want);
        let uv1 = parsed.accessor_f32(attributes["TEXCOORD_1"].as_u64().expect("index") as usize);
        assert!(uv1.iter().all(|v| (0.0..=1.0).contains(v)));
    }

    #[test]
    fn written_files_parse_with_the_gltf_crate() {
        let dir = tempfile::tempdir().expect("tempdir");
        let scene = small_scene();
        let gltf_path = dir.path().join("my scene.gltf");
        scene.write_gltf(&gltf_path).expect("write gltf");
        let text = std::fs::read(&gltf_path).expect("read gltf");
        let bin = std::fs::read(dir.path().join("my scene.bin")).expect("read bin");
        let json: Value = serde_json::from_slice(&text).expect("JSON");
        assert_eq!(json["buffers"][0]["uri"], "my%20scene.bin");
        assert_eq!(
            json["buffers"][0]["byteLength"].as_u64(),
            Some(bin.len() as u64)
        );
        let document = gltf::Gltf::from_slice(&text).expect("gltf crate accepts the .gltf");
        assert_eq!(document.meshes().count(), 2);
        assert_eq!(document.lights().map(|l| l.count()), Some(3));
        let emissive = document.materials().nth(1).expect("material");
        assert_eq!(emissive.emissive_strength(), Some(40.0));

        let glb_path = dir.path().join("scene.glb");
        scene.write_glb(&glb_path).expect("write glb");
        let glb = std::fs::read(&glb_path).expect("read glb");
        let word = |at: usize| u32::from_le_bytes(glb[at..at + 4].try_into().expect("4 bytes"));
        assert_eq!(&glb[0..4], b"glTF");
        assert_eq!(word(4), 2);
        assert_eq!(word(8) as usize, glb.len());
        let json_len = word(12) as usize;
        assert_eq!(json_len % 4, 0);
        assert_eq!(&glb[16..20], b"JSON");
        let bin_at = 20 + json_len;
        let bin_len = word(bin_at) as usize;
        assert_eq!(bin_len % 4, 0);
        assert_eq!(&glb[bin_at + 4..bin_at + 8], b"BIN\0");
        assert_eq!(bin_at + 8 + bin_len, glb.len());
        assert_eq!(&glb[bin_at + 8..], &bin[..]);
        let json: Value = serde_json::from_slice(&glb[20..bin_at]).expect("GLB JSON");
        assert!(json["buffers"][0].get("uri").is_none());
        let document = gltf::Gltf::from_slice(&glb).expect("gltf crate accepts the .glb");
        assert_eq!(document.blob.as_ref().map(|b| b.len()), Some(bin.len()));
    }

    #[test]
    fn strength_one_needs_no_extension_and_uv1_may_be_left_out() {
        let mut scene = SceneBuilder::new();
        let glow = scene.emissive_material("glow", [1.0; 4], [1.0; 3], 1.0, false);
        let mut mesh = quad(1.0, 1.0);
        mesh.uv1.clear();
        let mesh = scene.mesh("no_lightmap_uv", &mesh, glow);
        scene.node("plain", mesh, Transform::IDENTITY, None);
        let (text, _) = scene.to_gltf_json(None).expect("valid");
        let json: Value = serde_json::from_str(&text).expect("JSON");
        assert!(json.get("extensionsUsed").is_none());
        assert!(json["materials"][0].get("extensions").is_none());
        let attributes = &json["meshes"][0]["primitives"][0]["attributes"];
        assert!(attributes.get("TEXCOORD_0").is_some());
        assert!(attributes.get("TEXCOORD_1").is_none());
        gltf::Gltf::from_slice(text.as_bytes()).expect("still valid glTF");
    }

    #[test]
    fn mistakes_are_reported_on_writing() {
        let error = |scene: &SceneBuilder| {
            format!(
                "{:#}",
                scene.to_gltf_json(None).expect_err("should be rejected")
            )
        };
        let mut scene = SceneBuilder::new();
        let grey = scene.material("grey", [0.5; 4]);
        let a = scene.mesh("a", &quad(1.0, 1.0), grey);
        let b = scene.mesh("b", &quad(1.0, 1.0), grey);
        let na = scene.node("same", a, Transform::IDENTITY, None);
        let nb = scene.node("same", b, Transform::IDENTITY, None);
        assert!(error(&scene).contains("used more than once"));

        let mut shared = SceneBuilder::new();
        let grey = shared.material("grey", [0.5; 4]);
        let mesh = shared.mesh("mesh", &quad(1.0, 1.0), grey);
        shared.node("first", mesh, Transform::IDENTITY, None);
        shared.node("second", mesh, Transform::IDENTITY, None);
        assert!(error(&shared).contains("node of its own"));

        let mut cycle = SceneBuilder::new();
        let x = cycle.group("x", Transform::IDENTITY, None);
        let y = cycle.group("y", Transform::IDENTITY, None);
        cycle.child_of(x, y).child_of(y, x);
        assert!(error(&cycle).contains("cycle"));
        assert!(cycle.pack_shared_atlas(64, 3).is_err());

        let mut two_parents = scene.clone();
        let g = two_parents.group("g", Transform::IDENTITY, None);
        two_parents.child_of(na, nb).child_of(g, nb);
        assert!(error(&two_parents).contains("child of both"));

        let mut dangling = SceneBuilder::new();
        let real = dangling.group("real", Transform::IDENTITY, None);
        dangling.child_of(NodeId(7), real);
        assert!(error(&dangling).contains("does not exist"));

        let mut dark = SceneBuilder::new();
        let sun = DirectionalLight {
            color: [1.0; 3],
            illuminance_lux: 1.0,
            direction: [0.0; 3],
        };
        dark.directional_light("sun", &sun, None);
        assert!(error(&dark).contains("no direction"));

        let mut cones = SceneBuilder::new();
        let spot = SpotLight {
            color: [1.0; 3],
            intensity_cd: 1.0,
            range: None,
            position: [0.0; 3],
            direction: [0.0, -1.0, 0.0],
            inner_cone: 0.5,
            outer_cone: 0.3,
        };
        cones.spot_light("spot", &spot, None);
        assert!(error(&cones).contains("inner"));

        let mut broken = SceneBuilder::new();
        let grey = broken.material("grey", [0.5; 4]);
        let mut mesh = quad(1.0, 1.0);
        mesh.indices.push(7);
        let mesh = broken.mesh("broken", &mesh, grey);
        broken.node("broken", mesh, Transform::IDENTITY, None);
        assert!(error(&broken).contains("broken"));

        let mut bright = SceneBuilder::new();
        bright.emissive_material("hot", [1.0; 4], [2.0, 1.0, 1.0], 1.0, false);
        assert!(error(&bright).contains("emissive factor"));
    }

    #[test]
    fn shared_atlas_uses_world_sizes() {
        let mut scene = SceneBuilder::new();
        let grey = scene.material("grey", [0.5; 4]);
        let small = scene.mesh("small", &quad(1.0, 1.0), grey);
        let large = scene.mesh("large", &quad(1.0, 1.0), grey);
        scene.node("small", small, Transform::IDENTITY, None);
        let group = scene.group("group", Transform::IDENTITY.scaled([2.0; 3]), None);
        let node = scene.node("large", large, Transform::IDENTITY, None);
        scene.child_of(group, node);
        let layout = scene.pack_shared_atlas(256, 3).expect("fits");
        let width = |mesh: usize| {
            layout
                .placements
                .iter()
                .find(|p| p.mesh == mesh)
                .map(|p| p.texels[2])
                .expect("placed")
        };
        let (s, l) = (width(0), width(1));
        assert!(
            (i64::from(l) - 2 * i64::from(s)).abs() <= 2,
            "small {s}, large {l}"
        );
        let uv = &scene.mesh_data(MeshId(1)).expect("mesh").uv1;
        assert!(uv.iter().flatten().all(|v| (0.0..=1.0).contains(v)));
    }
}

//! `SceneBuilder`: collects materials, meshes, nodes and KHR_lights_punctual lights in code and
//! writes them as glTF 2.0, either `.gltf` with a `.bin` beside it or a single `.glb`.
//!
//! Building never fails; everything is checked when the scene is written (unique node names,
//! an acyclic hierarchy, one node per mesh with TEXCOORD_1, consistent vertex data, sane lights),
//! so a mistake surfaces as one error message instead of a broken file.
//!
//! One file per part of the scene: `material`, `mesh`, `node`, `lights` (each with the calls
//! that add it, its checks and its glTF JSON), `hierarchy` (parents and world matrices),
//! `shared_atlas`, `validation` (the checks on writing) and `gltf_writer` (the output).

mod gltf_writer;
mod hierarchy;
mod lights;
mod material;
mod mesh;
mod node;
mod shared_atlas;
mod validation;

pub use lights::{DirectionalLight, PointLight, SpotLight};

use lights::Light;
use material::Material;
use mesh::Mesh;
use node::Node;
use serde_json::Value;

/// The glTF extension for lights.
pub const KHR_LIGHTS_PUNCTUAL: &str = "KHR_lights_punctual";
/// The glTF extension that lets emissive colour exceed 1.
pub const KHR_MATERIALS_EMISSIVE_STRENGTH: &str = "KHR_materials_emissive_strength";

/// A material added to a `SceneBuilder` (`material`, `emissive_material`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct MaterialId(usize);
/// A mesh added to a `SceneBuilder` (`mesh`, `mesh_of_materials`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct MeshId(usize);
/// A node added to a `SceneBuilder` (`node`, or a light's own node).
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
    /// An empty scene: no materials, meshes, nodes or lights.
    pub fn new() -> Self {
        Self::default()
    }

    /// Sets `scenes[0].extras`.
    pub fn scene_extras(&mut self, extras: Value) -> &mut Self {
        self.scene_extras = Some(extras);
        self
    }
}

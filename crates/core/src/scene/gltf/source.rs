//! Where a loaded scene came from in its glTF file, kept only when asked for
//! (`load_scene_with_source`, used by `relight unwrap` to write the file back with the
//! scene's light-map UVs): per mesh instance its node and glTF mesh, per triangle its
//! primitive and the three vertex indices it was made of, and the file's JSON and buffers.
//! A bake never asks, so it carries none of this.

use std::path::PathBuf;

/// The node and glTF mesh a `MeshInstance` (same index) was made from.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct MeshOrigin {
    /// Index in the file's `nodes`.
    pub node: u32,
    /// Index in the file's `meshes`.
    pub mesh: u32,
    /// For a node with EXT_mesh_gpu_instancing: which of its instances.
    pub gpu_instance: Option<u32>,
    /// Whether the node's world transform mirrors (determinant < 0): the loader then swaps
    /// corners 1 and 2 of every triangle to keep it front-facing.
    pub mirrored: bool,
}

/// The primitive and vertices a `SceneTriangle` (same index) was made from.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct TriangleOrigin {
    /// Index in its glTF mesh's `primitives`.
    pub primitive: u32,
    /// The primitive's vertex indices in file order, after strip and fan conversion (for a
    /// mirrored mesh the triangle's corners 1 and 2 are these swapped).
    pub vertices: [u32; 3],
}

impl TriangleOrigin {
    /// The file vertex of each of the scene triangle's corners.
    pub fn corner_vertices(&self, mirrored: bool) -> [u32; 3] {
        let [a, b, c] = self.vertices;
        if mirrored {
            [a, c, b]
        } else {
            [a, b, c]
        }
    }
}

/// The scene's file as read: its JSON, its buffers (declared length or more), the folder its
/// relative URIs resolve in, and where every mesh instance and triangle came from.
#[derive(Clone, Debug)]
pub struct SceneSource {
    /// The file's own glTF JSON, with any decoded compressed geometry attached as a new
    /// buffer and views (as the parsed document has it).
    pub json: serde_json::Value,
    /// The parsed document, whose accessors read `buffers`.
    pub document: gltf::Document,
    /// Every buffer's bytes, by index in `buffers`.
    pub buffers: Vec<Vec<u8>>,
    /// The folder the file's relative URIs resolve in.
    pub base_dir: PathBuf,
    /// Per `Scene::meshes` entry (same index), where it came from.
    pub meshes: Vec<MeshOrigin>,
    /// Per `Scene::triangles` entry (same index), where it came from.
    pub triangles: Vec<TriangleOrigin>,
}

/// What the loader records while walking, when asked.
#[derive(Clone, Debug, Default)]
pub(super) struct Origins {
    pub meshes: Vec<MeshOrigin>,
    pub triangles: Vec<TriangleOrigin>,
}

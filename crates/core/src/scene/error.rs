//! Every way a scene file can be refused, each naming its cause (the file, buffer, mesh or
//! light, and what is wrong with it).

use std::path::PathBuf;

use thiserror::Error;

#[derive(Debug, Error)]
pub enum SceneError {
    #[error("cannot read {path}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{path}: {reason}")]
    BadSceneFile { path: PathBuf, reason: String },
    #[error("{path} is not valid glTF 2.0")]
    Parse { path: PathBuf, source: gltf::Error },
    #[error("{path}: extensionsRequired names {extension}: {reason}")]
    UnsupportedExtension {
        path: PathBuf,
        extension: String,
        reason: String,
    },
    #[error("{path} is a truncated .glb: {actual} bytes, {declared}")]
    TruncatedGlb {
        path: PathBuf,
        actual: usize,
        declared: String,
    },
    #[error("{path}: buffer {buffer} is truncated: {actual} bytes present, {declared} declared")]
    TruncatedBuffer {
        path: PathBuf,
        buffer: usize,
        actual: usize,
        declared: usize,
    },
    #[error("{path}: buffer {buffer}: {reason}")]
    BadBuffer {
        path: PathBuf,
        buffer: usize,
        reason: String,
    },
    #[error("{path}: buffer view {view} ({extension}): {reason}")]
    BadCompressedView {
        path: PathBuf,
        view: usize,
        extension: String,
        reason: String,
    },
    #[error("{path}: mesh '{mesh}', primitive {primitive} (KHR_draco_mesh_compression): {reason}")]
    BadDracoPrimitive {
        path: PathBuf,
        mesh: String,
        primitive: usize,
        reason: String,
    },
    #[error("{path}: image {image}: {reason}")]
    BadImage {
        path: PathBuf,
        image: usize,
        reason: String,
    },
    #[error("mesh '{mesh}': {attribute} accessor {accessor}: {reason}")]
    BadAccessor {
        mesh: String,
        attribute: String,
        accessor: usize,
        reason: String,
    },
    #[error("node {node} ('{name}'): {reason}")]
    BadNode {
        node: usize,
        name: String,
        reason: String,
    },
    /// Every (mesh name, node name) without TEXCOORD_1, in the order the walk met them.
    #[error("{} no TEXCOORD_1 (the light-map UV set): {}; unwrap each a second UV map and export again",
        if .meshes.len() == 1 { "a mesh has" } else { "meshes have" },
        .meshes.iter().map(|(mesh, node)| format!("mesh '{mesh}' (node '{node}')")).collect::<Vec<_>>().join(", "))]
    MissingLightmapUv { meshes: Vec<(String, String)> },
    #[error("mesh '{mesh}' has TEXCOORD_1 outside [0,1] (range {min:?} .. {max:?})")]
    UvOutOfRange {
        mesh: String,
        min: [f32; 2],
        max: [f32; 2],
    },
    #[error("mesh '{mesh}': {reason}")]
    BadMesh { mesh: String, reason: String },
    #[error("light '{light}': {reason}")]
    BadLight { light: String, reason: String },
    #[error("names must be unique among lights and toggleable objects; duplicated: {}", .0.join(", "))]
    DuplicateNames(Vec<String>),
    #[error("{flag} names {name:?}, which is not {expected} in the scene{hint}")]
    UnknownName {
        flag: &'static str,
        name: String,
        expected: &'static str,
        /// The nearest names, or all of them if there are few.
        hint: crate::state::NameHint,
    },
    #[error("toggleable node '{inner}' is inside toggleable node '{outer}'; nested toggleable objects are not supported")]
    NestedToggleable { inner: String, outer: String },
    #[error("invalid atlas: {0}")]
    InvalidAtlas(String),
    #[error("light-map layout: {0}")]
    Layout(String),
    #[error("the scene has no triangles with TEXCOORD_1")]
    Empty,
}

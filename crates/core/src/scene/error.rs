//! Every way a scene file can be refused, each naming its cause (the file, buffer, mesh or
//! light, and what is wrong with it).

use std::path::PathBuf;

use thiserror::Error;

/// Why a scene file could not be loaded (`load_scene`): the file could not be read, is not
/// glTF 2.0 the baker can use, or the overrides do not fit it. Each variant names the file,
/// buffer, mesh, node or light at fault and, where it helps, what to do.
#[derive(Debug, Error)]
pub enum SceneError {
    /// The scene file could not be opened or read.
    #[error("cannot read {path}")]
    Io {
        /// The scene file.
        path: PathBuf,
        /// The operating system's error.
        source: std::io::Error,
    },
    /// The scene file is not one the loader reads (not a regular file, too large), or its
    /// JSON could not be kept or rebuilt.
    #[error("{path}: {reason}")]
    BadSceneFile {
        /// The scene file.
        path: PathBuf,
        /// What is wrong with it.
        reason: String,
    },
    /// The glTF parser refused the file, or the document rebuilt after decompression.
    #[error("{path} is not valid glTF 2.0")]
    Parse {
        /// The scene file.
        path: PathBuf,
        /// The parser's error.
        source: gltf::Error,
    },
    /// The file requires a glTF extension relight does not support.
    #[error("{path}: extensionsRequired names {extension}: {reason}")]
    UnsupportedExtension {
        /// The scene file.
        path: PathBuf,
        /// The extension's name, as in `extensionsRequired`.
        extension: String,
        /// Which extensions are accepted, and what to do.
        reason: String,
    },
    /// A .glb shorter than the length its header declares (or than the header itself).
    #[error("{path} is a truncated .glb: {actual} bytes, {declared}")]
    TruncatedGlb {
        /// The scene file.
        path: PathBuf,
        /// Bytes the file has.
        actual: usize,
        /// What the header declares, in words.
        declared: String,
    },
    /// A buffer has fewer bytes than its `byteLength`.
    #[error("{path}: buffer {buffer} is truncated: {actual} bytes present, {declared} declared")]
    TruncatedBuffer {
        /// The scene file.
        path: PathBuf,
        /// The buffer's index in `buffers`.
        buffer: usize,
        /// Bytes read.
        actual: usize,
        /// Its `byteLength`.
        declared: usize,
    },
    /// A buffer's bytes could not be had: a missing GLB binary chunk, a URI refused or
    /// unreadable, or meshopt fallback buffers too large.
    #[error("{path}: buffer {buffer}: {reason}")]
    BadBuffer {
        /// The scene file.
        path: PathBuf,
        /// The buffer's index in `buffers`.
        buffer: usize,
        /// What is wrong with it.
        reason: String,
    },
    /// A meshopt-compressed buffer view (EXT_ or KHR_meshopt_compression) that does not
    /// decode.
    #[error("{path}: buffer view {view} ({extension}): {reason}")]
    BadCompressedView {
        /// The scene file.
        path: PathBuf,
        /// The view's index in `bufferViews`.
        view: usize,
        /// The compression extension's name.
        extension: String,
        /// Why it does not decode.
        reason: String,
    },
    /// A KHR_draco_mesh_compression primitive that does not decode.
    #[error("{path}: mesh '{mesh}', primitive {primitive} (KHR_draco_mesh_compression): {reason}")]
    BadDracoPrimitive {
        /// The scene file.
        path: PathBuf,
        /// The glTF mesh's name (`mesh<index>` if unnamed).
        mesh: String,
        /// The primitive's index in the mesh.
        primitive: usize,
        /// Why it does not decode.
        reason: String,
    },
    /// A texture's image the loader refuses to read (outside the scene's folder, too large,
    /// not a regular file). An image that merely fails to decode is a note instead.
    #[error("{path}: image {image}: {reason}")]
    BadImage {
        /// The scene file.
        path: PathBuf,
        /// The image's index in `images`.
        image: usize,
        /// Why it is refused.
        reason: String,
    },
    /// A vertex attribute's or the indices' accessor that does not exist, has the wrong type
    /// or does not lie in its buffer.
    #[error("mesh '{mesh}': {attribute} accessor {accessor}: {reason}")]
    BadAccessor {
        /// The mesh instance's name (its node's), or the glTF mesh's before the node walk.
        mesh: String,
        /// The attribute read through it (POSITION, TEXCOORD_1, indices, …).
        attribute: String,
        /// The accessor's index in `accessors`.
        accessor: usize,
        /// What is wrong with it.
        reason: String,
    },
    /// A node the walk cannot use: the hierarchy is not a forest, its world transform is not
    /// finite, or its EXT_mesh_gpu_instancing data is bad.
    #[error("node {node} ('{name}'): {reason}")]
    BadNode {
        /// The node's index in `nodes`.
        node: usize,
        /// The node's name.
        name: String,
        /// What is wrong with it.
        reason: String,
    },
    /// Every (mesh name, node name) without TEXCOORD_1, in the order the walk met them.
    #[error("{} no TEXCOORD_1 (the light-map UV set): {}; unwrap each a second UV map and export again",
        if .meshes.len() == 1 { "a mesh has" } else { "meshes have" },
        .meshes.iter().map(|(mesh, node)| format!("mesh '{mesh}' (node '{node}')")).collect::<Vec<_>>().join(", "))]
    MissingLightmapUv {
        /// (glTF mesh name, node name) of each mesh instance lacking TEXCOORD_1.
        meshes: Vec<(String, String)>,
    },
    /// A light-map UV (TEXCOORD_1) outside [0,1] beyond a small tolerance, or not finite.
    #[error("mesh '{mesh}' has TEXCOORD_1 outside [0,1] (range {min:?} .. {max:?})")]
    UvOutOfRange {
        /// The mesh instance's name.
        mesh: String,
        /// Smallest (u, v) of the primitive (NaN if one is NaN).
        min: [f32; 2],
        /// Largest (u, v) of the primitive.
        max: [f32; 2],
    },
    /// A mesh the baker cannot use: mismatched attribute lengths, indices out of range,
    /// positions not finite, or too many triangles or vertex elements for one scene.
    #[error("mesh '{mesh}': {reason}")]
    BadMesh {
        /// The mesh instance's name.
        mesh: String,
        /// What is wrong with it.
        reason: String,
    },
    /// A light the baker cannot use: a negative or non-finite intensity, colour or emission,
    /// a bad range, spot cone or angular radius, or a transform that collapses its direction.
    #[error("light '{light}': {reason}")]
    BadLight {
        /// The light's name (its node's, or the emissive mesh's).
        light: String,
        /// What is wrong with it.
        reason: String,
    },
    /// Names shared by several lights or toggleable objects, which would make them
    /// ambiguous to address (an emissive toggleable object may be both).
    #[error("names must be unique among lights and toggleable objects; duplicated: {}", .0.join(", "))]
    DuplicateNames(Vec<String>),
    /// A name given on the command line that the scene does not have.
    #[error("{flag} names {name:?}, which is not {expected} in the scene{hint}")]
    UnknownName {
        /// The flag that gave it (`--toggleable`, `--static`).
        flag: &'static str,
        /// The name given.
        name: String,
        /// What the flag names (`a mesh node`, `a light`).
        expected: &'static str,
        /// The nearest names, or all of them if there are few.
        hint: crate::state::NameHint,
    },
    /// A toggleable node inside another toggleable node's subtree.
    #[error("toggleable node '{inner}' is inside toggleable node '{outer}'; nested toggleable objects are not supported")]
    NestedToggleable {
        /// The inner node's name.
        inner: String,
        /// The enclosing toggleable node's name.
        outer: String,
    },
    /// Atlas, tile or page settings out of range (`validate_atlas`, `--pages`).
    #[error("invalid atlas: {0}")]
    InvalidAtlas(String),
    /// The light-map UVs could not be unwrapped or laid out in the atlas (a bad
    /// `--texels-per-unit`, charts that do not fit, too many pages).
    #[error("light-map layout: {0}")]
    Layout(String),
    /// The scene has no triangles to bake (every mesh skipped, or none at all).
    #[error("the scene has no triangles with TEXCOORD_1")]
    Empty,
}

//! Why a scene file could not be written back with its light-map UVs (`rewrite`): the file
//! as loaded does not fit the scene (`RewriteError`), a mesh of it cannot be re-indexed
//! (`MeshError`), or an accessor of it cannot be gathered (`AccessorError`). Each message is
//! one link of the chain a caller prints (`{:#}` of `anyhow`, or every `source` in turn):
//! an error that wraps another says only where it happened and gives the rest as its source.

use thiserror::Error;

/// Why `rewrite` refused to write the scene file back.
#[derive(Debug, Error)]
pub enum RewriteError {
    /// A buffer of the file does not say how long it is.
    #[error("buffer {index} has no byteLength")]
    BufferLength {
        /// The buffer's index in the file's `buffers`.
        index: usize,
    },
    /// A buffer of the file was loaded shorter than its `byteLength`.
    #[error("buffer {index} was not read whole")]
    BufferNotRead {
        /// The buffer's index in the file's `buffers`.
        index: usize,
    },
    /// A buffer view names a buffer the file does not have (or none).
    #[error("buffer view {index} names no buffer")]
    ViewWithoutBuffer {
        /// The view's index in the file's `bufferViews`.
        index: usize,
    },
    /// An image file beside the scene was refused by the loader's rules (outside the scene's
    /// folder, not a regular file, …), so it cannot be embedded.
    #[error("image {index}: {reason}")]
    ImageRefused {
        /// The image's index in the file's `images`.
        index: usize,
        /// Why it was refused.
        reason: String,
    },
    /// An image file is larger than an embedded image may be (`MAX_IMAGE_BYTES`).
    #[error("image {index} ('{uri}') is larger than {max_mib} MiB")]
    ImageTooLarge {
        /// The image's index in the file's `images`.
        index: usize,
        /// The image's URI, as the file gives it.
        uri: String,
        /// The largest image embedded, in MiB.
        max_mib: u64,
    },
    /// An image has no `mimeType`, and neither its first bytes nor its name say one.
    #[error(
        "image {index} ('{uri}') has no mimeType and is neither PNG, JPEG, WebP nor KTX2, so \
         it cannot be embedded"
    )]
    ImageType {
        /// The image's index in the file's `images`.
        index: usize,
        /// The image's URI, as the file gives it.
        uri: String,
    },
    /// An entry of the file's `images` is not a JSON object.
    #[error("image {index} is not an object")]
    ImageNotObject {
        /// The image's index in the file's `images`.
        index: usize,
    },
    /// The scene has fewer mesh instances than its source records.
    #[error("the scene and its source disagree on the mesh instances")]
    InstancesDisagree {
        /// The instance the scene does not have.
        instance: usize,
    },
    /// A mesh instance's triangles are not all in the scene, or not all in its source.
    #[error("the scene and its source disagree on the triangles")]
    TrianglesDisagree {
        /// The scene mesh whose triangles are missing.
        mesh: String,
    },
    /// A node draws its mesh with EXT_mesh_gpu_instancing, whose instances each have their
    /// own charts in the atlas but would share the one TEXCOORD_1 of the mesh.
    #[error(
        "node '{node}' uses EXT_mesh_gpu_instancing: each of its instances has its own charts \
         in the atlas, but one glTF mesh holds one TEXCOORD_1; expand the instances into \
         nodes first"
    )]
    GpuInstancing {
        /// The node's name (`node<index>` where it has none).
        node: String,
    },
    /// A node shows a mesh the file's `meshes` does not have.
    #[error("node '{node}' shows mesh {mesh}, which is missing")]
    MissingMesh {
        /// The scene mesh's name, which is its node's.
        node: String,
        /// The mesh's index in the file's `meshes`.
        mesh: u32,
    },
    /// The mesh a node shows could not be rewritten.
    #[error("mesh of node '{node}'")]
    Mesh {
        /// The scene mesh's name, which is its node's.
        node: String,
        /// What is wrong with the mesh.
        #[source]
        error: MeshError,
    },
    /// A node given a copy of a shared mesh is not in the file's `nodes` (or not an object).
    #[error("node {node} is missing")]
    MissingNode {
        /// The node's index in the file's `nodes`.
        node: u32,
    },
    /// The file has no scene to record the atlas in (`scene`, or the first of `scenes`).
    #[error("the file has no scene {index} to record the atlas in")]
    NoScene {
        /// The index of the scene looked for.
        index: usize,
    },
    /// The scene to record the atlas in is not a JSON object.
    #[error("the scene is not a JSON object")]
    SceneNotObject,
    /// The scene's `extras` are neither absent, null nor a JSON object.
    #[error(
        "the scene's extras are not a JSON object, so relight_atlas_size and \
         relight_uv_layout cannot be recorded in them"
    )]
    SceneExtras,
    /// The file written would not fit the GLB container's 32-bit lengths.
    #[error("the scene is larger than a GLB can hold (4 GiB)")]
    TooLargeForGlb,
    /// The file's JSON could not be written out.
    #[error(transparent)]
    Json(#[from] serde_json::Error),
}

/// Why a mesh could not be rewritten (re-indexed over its split vertices).
#[derive(Debug, Error)]
pub enum MeshError {
    /// The mesh has no `primitives` list.
    #[error("has no primitives")]
    NoPrimitives,
    /// A primitive has no `attributes` object.
    #[error("primitive {primitive} has no attributes")]
    NoAttributes {
        /// The primitive's index in the mesh.
        primitive: usize,
    },
    /// A primitive lacks an attribute it needs.
    #[error("primitive {primitive} has no {name}")]
    MissingAttribute {
        /// The primitive's index in the mesh.
        primitive: usize,
        /// The attribute, as glTF names it (`POSITION`).
        name: String,
    },
    /// A primitive's attribute is not an accessor index.
    #[error("primitive {primitive}: {name} is not an accessor index")]
    AttributeNotAccessor {
        /// The primitive's index in the mesh.
        primitive: usize,
        /// The attribute, as glTF names it.
        name: String,
    },
    /// A primitive's attribute could not be gathered onto the split vertices.
    #[error("primitive {primitive}, {name}")]
    Attribute {
        /// The primitive's index in the mesh.
        primitive: usize,
        /// The attribute, as glTF names it.
        name: String,
        /// What is wrong with its accessor.
        #[source]
        error: AccessorError,
    },
    /// A morph target of a primitive is not a JSON object.
    #[error("primitive {primitive}: morph target {target} is not an object")]
    TargetNotObject {
        /// The primitive's index in the mesh.
        primitive: usize,
        /// The target's index in the primitive's `targets`.
        target: usize,
    },
    /// An attribute of a morph target is not an accessor index.
    #[error("primitive {primitive}: morph target {target} {name} is not an accessor")]
    TargetNotAccessor {
        /// The primitive's index in the mesh.
        primitive: usize,
        /// The target's index in the primitive's `targets`.
        target: usize,
        /// The attribute, as glTF names it.
        name: String,
    },
    /// An attribute of a morph target could not be gathered onto the split vertices.
    #[error("primitive {primitive}, morph target {target} {name}")]
    TargetAttribute {
        /// The primitive's index in the mesh.
        primitive: usize,
        /// The target's index in the primitive's `targets`.
        target: usize,
        /// The attribute, as glTF names it.
        name: String,
        /// What is wrong with its accessor.
        #[source]
        error: AccessorError,
    },
    /// A primitive came out with no triangles to index.
    #[error("a primitive has no triangles left to index")]
    NoTriangles,
    /// The scene's triangles name a primitive the mesh does not have.
    #[error("triangles name primitive {primitive}, which the mesh does not have")]
    UnknownPrimitive {
        /// The primitive's index the triangles give.
        primitive: u32,
    },
}

/// Why an accessor could not be gathered onto a primitive's split vertices.
#[derive(Debug, Error)]
pub enum AccessorError {
    /// The file has no accessor of this index.
    #[error("accessor {index} does not exist")]
    Missing {
        /// The accessor's index in the file's `accessors`.
        index: usize,
    },
    /// The accessor's elements could not be read from its buffer.
    #[error("accessor {index} {reason}")]
    Unreadable {
        /// The accessor's index in the file's `accessors`.
        index: usize,
        /// Why, as the reader says it.
        reason: String,
    },
    /// A vertex of the primitive is past the accessor's last element.
    #[error("vertex {vertex} is past accessor {index} ({count})")]
    PastEnd {
        /// The vertex (old index) asked for.
        vertex: u32,
        /// The accessor's index in the file's `accessors`.
        index: usize,
        /// How many elements the accessor has.
        count: usize,
    },
    /// The accessor's entry in the file's `accessors` is not a JSON object.
    #[error("accessor {index} is not an object")]
    NotObject {
        /// The accessor's index in the file's `accessors`.
        index: usize,
    },
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::error_chain;

    #[test]
    fn messages_read_as_they_always_did() {
        let instancing = RewriteError::GpuInstancing { node: "a".into() };
        assert_eq!(
            instancing.to_string(),
            "node 'a' uses EXT_mesh_gpu_instancing: each of its instances has its own charts in \
             the atlas, but one glTF mesh holds one TEXCOORD_1; expand the instances into nodes \
             first"
        );
        let image = RewriteError::ImageType {
            index: 2,
            uri: "x.bin".into(),
        };
        assert_eq!(
            image.to_string(),
            "image 2 ('x.bin') has no mimeType and is neither PNG, JPEG, WebP nor KTX2, so it \
             cannot be embedded"
        );
        assert_eq!(
            RewriteError::SceneExtras.to_string(),
            "the scene's extras are not a JSON object, so relight_atlas_size and \
             relight_uv_layout cannot be recorded in them"
        );
        let large = RewriteError::ImageTooLarge {
            index: 0,
            uri: "big.png".into(),
            max_mib: 256,
        };
        assert_eq!(
            large.to_string(),
            "image 0 ('big.png') is larger than 256 MiB"
        );
    }

    #[test]
    fn a_wrapped_error_says_where_and_gives_the_rest_as_its_source() {
        let error = RewriteError::Mesh {
            node: "floor".into(),
            error: MeshError::TargetAttribute {
                primitive: 1,
                target: 0,
                name: "POSITION".into(),
                error: AccessorError::PastEnd {
                    vertex: 7,
                    index: 3,
                    count: 5,
                },
            },
        };
        assert_eq!(error.to_string(), "mesh of node 'floor'");
        assert_eq!(
            error_chain(&error),
            "mesh of node 'floor': primitive 1, morph target 0 POSITION: vertex 7 is past \
             accessor 3 (5)"
        );
    }
}

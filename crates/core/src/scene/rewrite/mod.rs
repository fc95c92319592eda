//! A scene file written back with the loaded scene's light-map UVs as TEXCOORD_1
//! (`relight unwrap`): the input's JSON with everything kept (materials, textures, nodes,
//! extras, extensions, animations, skins), every triangle primitive re-indexed over a new
//! vertex set, and one binary buffer (`binary`) in a .glb, or as a data URI in a .gltf.
//!
//! TEXCOORD_1 of a corner is its triangle's atlas UV, mapping included (`atlas = uv · s + o`
//! with s = 1, o = 0), so loading the output with `--uv texcoord1 --uv-layout atlas` gives
//! the same atlas UVs bit for bit; the scene's extras say `relight_uv_layout: "atlas"` and
//! keep the atlas and tile size. Unwrapping splits vertices at chart seams: a new vertex is
//! an (old vertex, atlas UV) pair, and every attribute is re-gathered through the new → old
//! map (`gather`). A mesh used by several nodes has one chart set per node in the atlas but
//! a glTF mesh holds one TEXCOORD_1, so the first node keeps the mesh and every other node
//! gets a copy of it. EXT_mesh_gpu_instancing instances cannot each carry UVs in one mesh and
//! are refused. A primitive without TEXCOORD_0 gets one of zeros (glTF wants set 0 before
//! set 1; zeros are what its textures read without one). The old accessors stay in the file,
//! unreferenced by the rewritten meshes.

mod binary;
mod error;
mod gather;

use std::collections::{BTreeMap, HashMap, HashSet};

use base64::Engine as _;
use serde_json::{json, Value};

use crate::scene::gltf::{
    MeshOrigin, SceneSource, TriangleOrigin, DRACO_EXTENSION, MESHOPT_EXTENSIONS,
};
use crate::scene::{MeshInstance, Scene};
use binary::Binary;
pub use error::{AccessorError, MeshError, RewriteError};
use gather::Accessors;

/// Whether the output is one binary file or glTF JSON with the buffer as a data URI.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Container {
    /// A binary .glb: JSON chunk and BIN chunk in one file.
    Glb,
    /// A .gltf: JSON with the binary buffer embedded as a base64 data URI.
    Gltf,
}

/// What was written.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Rewritten {
    /// The whole output file, in the chosen container.
    pub bytes: Vec<u8>,
    /// Triangle primitives given a new TEXCOORD_1 (one per node using them).
    pub primitives: usize,
    /// Meshes copied for a second or later node using them.
    pub copied_meshes: usize,
    /// Vertices of the rewritten primitives, before (per node) and after the seams split them.
    pub vertices_before: usize,
    /// Vertices of the rewritten primitives after the seams split them.
    pub vertices_after: usize,
    /// Triangles written in the rewritten primitives.
    pub triangles: usize,
    /// Images read from files beside the input and embedded.
    pub embedded_images: usize,
    /// Images that could not be read (missing, unreadable), kept as references: one note each.
    pub image_notes: Vec<String>,
    /// Materials of rewritten primitives whose textures read TEXCOORD_1, which now holds the
    /// light-map UVs (their textures will read those).
    pub materials_reading_texcoord1: Vec<String>,
}

/// The file of `scene` (loaded with `load_scene_with_source`) with TEXCOORD_1 = its atlas
/// UVs, as `container` says.
pub fn rewrite(
    scene: &Scene,
    source: &SceneSource,
    container: Container,
) -> Result<Rewritten, RewriteError> {
    let mut json = source.json.clone();
    let mut binary = Binary::merge(&mut json, &source.buffers)?;
    let (embedded_images, image_notes) = binary.embed_images(&mut json, &source.base_dir)?;
    let mut summary = Rewritten {
        embedded_images,
        image_notes,
        ..Rewritten::default()
    };
    let mut accessors_json = match json.get_mut("accessors").map(Value::take) {
        Some(Value::Array(list)) => list,
        _ => Vec::new(),
    };
    let mut accessors = Accessors {
        source,
        binary: &mut binary,
        list: &mut accessors_json,
    };
    let RewrittenMeshes { meshes, copies } =
        rewrite_meshes(scene, &json, &mut accessors, &mut summary)?;
    summary.materials_reading_texcoord1 = materials_reading_texcoord1(&json, &meshes);
    json["meshes"] = Value::Array(meshes);
    json["accessors"] = Value::Array(accessors_json);
    point_nodes_at_copies(&mut json, copies)?;
    drop_decoded_compression(&mut json);
    mark_scene(&mut json, scene)?;
    let bytes = container_bytes(json, binary, container)?;
    Ok(Rewritten { bytes, ..summary })
}

/// The file's meshes once rewritten, and the nodes that are to use a copy.
struct RewrittenMeshes {
    /// The file's `meshes`, each rewritten for its first node, the copies for later nodes
    /// appended.
    meshes: Vec<Value>,
    /// Each node given a copy, and the copy's index in `meshes`.
    copies: Vec<(u32, usize)>,
}

/// The file's meshes with every mesh instance's rewritten (a copy for every later node).
fn rewrite_meshes(
    scene: &Scene,
    json: &Value,
    accessors: &mut Accessors,
    summary: &mut Rewritten,
) -> Result<RewrittenMeshes, RewriteError> {
    let source = accessors.source;
    let meshes_json: &[Value] = json
        .get("meshes")
        .and_then(Value::as_array)
        .map_or(&[], Vec::as_slice);
    let mut out = RewrittenMeshes {
        meshes: meshes_json.to_vec(),
        copies: Vec::new(),
    };
    let mut kept: HashSet<u32> = HashSet::new();
    for (instance, origin) in source.meshes.iter().enumerate() {
        let mesh = scene
            .meshes
            .get(instance)
            .ok_or(RewriteError::InstancesDisagree { instance })?;
        if origin.gpu_instance.is_some() {
            return Err(gpu_instancing(json, origin.node));
        }
        let Some(original) = meshes_json.get(origin.mesh as usize) else {
            return Err(RewriteError::MissingMesh {
                node: mesh.name.clone(),
                mesh: origin.mesh,
            });
        };
        let rewritten = rewrite_instance(scene, mesh, origin, original, accessors, summary)?;
        if kept.insert(origin.mesh) {
            out.meshes[origin.mesh as usize] = rewritten;
        } else {
            out.meshes.push(rewritten);
            out.copies.push((origin.node, out.meshes.len() - 1));
            summary.copied_meshes += 1;
        }
    }
    Ok(out)
}

/// The refusal of node `node` (EXT_mesh_gpu_instancing), named as the file names it.
fn gpu_instancing(json: &Value, node: u32) -> RewriteError {
    let node = json["nodes"][node as usize]["name"]
        .as_str()
        .map_or_else(|| format!("node{node}"), str::to_string);
    RewriteError::GpuInstancing { node }
}

/// The glTF mesh `original` rewritten over the triangles of the mesh instance `mesh`.
fn rewrite_instance(
    scene: &Scene,
    mesh: &MeshInstance,
    origin: &MeshOrigin,
    original: &Value,
    accessors: &mut Accessors,
    summary: &mut Rewritten,
) -> Result<Value, RewriteError> {
    let range = mesh.first_triangle as usize..(mesh.first_triangle + mesh.triangle_count) as usize;
    let disagree = || RewriteError::TrianglesDisagree {
        mesh: mesh.name.clone(),
    };
    let atlas_uvs: Vec<[[f32; 2]; 3]> = scene
        .triangles
        .get(range.clone())
        .ok_or_else(disagree)?
        .iter()
        .map(|t| t.atlas_uv.map(|uv| uv.to_array()))
        .collect();
    let origins = accessors.source.triangles.get(range).ok_or_else(disagree)?;
    rewrite_mesh(
        original,
        &atlas_uvs,
        origins,
        origin.mirrored,
        accessors,
        summary,
    )
    .map_err(|error| RewriteError::Mesh {
        node: mesh.name.clone(),
        error,
    })
}

/// Points every node given a copy of its mesh at that copy (`copies`: node, copy).
fn point_nodes_at_copies(json: &mut Value, copies: Vec<(u32, usize)>) -> Result<(), RewriteError> {
    for (node, mesh) in copies {
        let node = json
            .get_mut("nodes")
            .and_then(|nodes| nodes.get_mut(node as usize))
            .and_then(Value::as_object_mut)
            .ok_or(RewriteError::MissingNode { node })?;
        node.insert("mesh".into(), json!(mesh));
    }
    Ok(())
}

/// The whole output file: `json` with `binary` as its one buffer, in `container`.
fn container_bytes(
    mut json: Value,
    binary: Binary,
    container: Container,
) -> Result<Vec<u8>, RewriteError> {
    Ok(match container {
        Container::Glb => {
            let bin = binary.finish(&mut json, |_| None);
            let text = serde_json::to_string(&json)?;
            crate::scene::glb::container(&text, &bin).ok_or(RewriteError::TooLargeForGlb)?
        }
        Container::Gltf => {
            binary.finish(&mut json, |bytes| {
                Some(format!(
                    "data:application/octet-stream;base64,{}",
                    base64::engine::general_purpose::STANDARD.encode(bytes)
                ))
            });
            serde_json::to_vec(&json)?
        }
    })
}

/// The output's buffer holds decoded geometry: meshopt views were decoded in place by the
/// loader, and Draco accessors were given views of the decoded data (in the file's JSON as in
/// the parser's), and both merged into the one buffer like any other. So no primitive, view
/// or buffer needs its compression extension any more: they go, from every item and from
/// the file's lists (the compressed bytes stay in the buffer, unreferenced, as the old
/// accessors of rewritten primitives do).
fn drop_decoded_compression(json: &mut Value) {
    let strip = |item: &mut Value| {
        let Some(extensions) = item.get_mut("extensions").and_then(Value::as_object_mut) else {
            return;
        };
        for name in MESHOPT_EXTENSIONS.iter().chain([&DRACO_EXTENSION]) {
            extensions.remove(*name);
        }
        if extensions.is_empty() {
            if let Some(item) = item.as_object_mut() {
                item.remove("extensions");
            }
        }
    };
    let each = |json: &mut Value, list: &str, strip: &dyn Fn(&mut Value)| {
        if let Some(items) = json.get_mut(list).and_then(Value::as_array_mut) {
            items.iter_mut().for_each(strip);
        }
    };
    each(json, "bufferViews", &strip);
    each(json, "buffers", &strip);
    each(json, "meshes", &|mesh: &mut Value| {
        each(mesh, "primitives", &strip);
    });
    for list in ["extensionsUsed", "extensionsRequired"] {
        if let Some(names) = json.get_mut(list).and_then(Value::as_array_mut) {
            names.retain(|name| {
                let name = name.as_str().unwrap_or_default();
                !MESHOPT_EXTENSIONS.contains(&name) && name != DRACO_EXTENSION
            });
        }
    }
}

/// A copy of the glTF mesh `original` for one node: each triangle primitive re-indexed over
/// (old vertex, atlas UV) pairs, given the node's `atlas_uvs` (per scene triangle, corner
/// order) and `origins` (the same triangles' primitive and file vertices).
fn rewrite_mesh(
    original: &Value,
    atlas_uvs: &[[[f32; 2]; 3]],
    origins: &[TriangleOrigin],
    mirrored: bool,
    accessors: &mut Accessors,
    summary: &mut Rewritten,
) -> Result<Value, MeshError> {
    let mut by_primitive: BTreeMap<u32, Vec<usize>> = BTreeMap::new();
    for (t, origin) in origins.iter().enumerate() {
        by_primitive.entry(origin.primitive).or_default().push(t);
    }
    let mut mesh = original.clone();
    let primitives = mesh
        .get_mut("primitives")
        .and_then(Value::as_array_mut)
        .ok_or(MeshError::NoPrimitives)?;
    for (index, primitive) in primitives.iter_mut().enumerate() {
        let mode = primitive.get("mode").and_then(Value::as_u64).unwrap_or(4);
        if !(4..=6).contains(&mode) {
            continue; // points and lines: not surfaces, kept as they are.
        }
        let triangles = by_primitive.remove(&(index as u32)).unwrap_or_default();
        let attributes = primitive
            .get("attributes")
            .and_then(Value::as_object)
            .cloned()
            .ok_or(MeshError::NoAttributes { primitive: index })?;
        if triangles.is_empty() {
            // No triangle with area came of it: zero light-map UVs, so it still loads.
            give_zero_uvs(primitive, &attributes, index, accessors)?;
            continue;
        }
        let split = split_at_seams(&triangles, atlas_uvs, origins, mirrored);
        summary.vertices_before += distinct(&split.new_to_old);
        summary.vertices_after += split.new_to_old.len();
        summary.triangles += triangles.len();
        summary.primitives += 1;
        reindex_primitive(primitive, &attributes, &split, index, accessors)?;
    }
    if let Some((primitive, _)) = by_primitive.into_iter().next() {
        return Err(MeshError::UnknownPrimitive { primitive });
    }
    Ok(mesh)
}

/// Gives primitive `index` (no triangle of area) zero TEXCOORD_1, and TEXCOORD_0 if none.
fn give_zero_uvs(
    primitive: &mut Value,
    attributes: &serde_json::Map<String, Value>,
    index: usize,
    accessors: &mut Accessors,
) -> Result<(), MeshError> {
    let position = attribute(attributes, "POSITION", index)?;
    let count = accessors
        .list
        .get(position)
        .and_then(|a| a.get("count"))
        .and_then(Value::as_u64)
        .unwrap_or(0) as usize;
    let zeros = vec![[0.0; 2]; count];
    primitive["attributes"]["TEXCOORD_1"] = json!(accessors.texcoords(&zeros));
    if !attributes.contains_key("TEXCOORD_0") {
        primitive["attributes"]["TEXCOORD_0"] = json!(accessors.texcoords(&zeros));
    }
    Ok(())
}

/// A primitive's vertices split at chart seams: one new vertex per (old vertex, atlas UV).
struct SplitVertices {
    /// The old (file) vertex of each new vertex.
    new_to_old: Vec<u32>,
    /// The atlas UV of each new vertex.
    uvs: Vec<[f32; 2]>,
    /// The triangles over the new vertices, corners in file order.
    indices: Vec<u32>,
}

/// The vertices of `triangles` split: one per (old vertex, atlas UV bits), in corner order.
fn split_at_seams(
    triangles: &[usize],
    atlas_uvs: &[[[f32; 2]; 3]],
    origins: &[TriangleOrigin],
    mirrored: bool,
) -> SplitVertices {
    let mut new_index: HashMap<(u32, [u32; 2]), u32> = HashMap::new();
    let (mut new_to_old, mut uvs, mut indices) = (Vec::new(), Vec::new(), Vec::new());
    for &t in triangles {
        let corners = origins[t].corner_vertices(mirrored);
        let mut file_order = [0u32; 3];
        for (k, &old) in corners.iter().enumerate() {
            let uv = atlas_uvs[t][k];
            let next = new_to_old.len() as u32;
            let index = *new_index.entry((old, uv.map(f32::to_bits))).or_insert(next);
            if index == next {
                new_to_old.push(old);
                uvs.push(uv);
            }
            // Corner k of a mirrored triangle is file corner [0, 2, 1][k].
            file_order[if mirrored { [0, 2, 1][k] } else { k }] = index;
        }
        indices.extend(file_order);
    }
    SplitVertices {
        new_to_old,
        uvs,
        indices,
    }
}

/// Rewrites primitive `index` over `split`: attributes, morph targets, indices, triangle mode.
fn reindex_primitive(
    primitive: &mut Value,
    attributes: &serde_json::Map<String, Value>,
    split: &SplitVertices,
    index: usize,
    accessors: &mut Accessors,
) -> Result<(), MeshError> {
    let rewritten = gathered_attributes(attributes, split, index, accessors)?;
    primitive["attributes"] = Value::Object(rewritten);
    primitive["indices"] = json!(accessors.indices(&split.indices)?);
    primitive["mode"] = json!(4);
    if let Some(targets) = primitive.get_mut("targets").and_then(Value::as_array_mut) {
        for (t, target) in targets.iter_mut().enumerate() {
            gather_target(target, t, &split.new_to_old, index, accessors)?;
        }
    }
    Ok(())
}

/// The `attributes` over `split`, TEXCOORD_1 the atlas UVs (and TEXCOORD_0 zeros if none).
fn gathered_attributes(
    attributes: &serde_json::Map<String, Value>,
    split: &SplitVertices,
    index: usize,
    accessors: &mut Accessors,
) -> Result<serde_json::Map<String, Value>, MeshError> {
    let mut rewritten = serde_json::Map::new();
    for (name, value) in attributes {
        if name == "TEXCOORD_1" {
            continue;
        }
        let old = value
            .as_u64()
            .ok_or_else(|| MeshError::AttributeNotAccessor {
                primitive: index,
                name: name.clone(),
            })?;
        let new = accessors
            .gathered(old as usize, &split.new_to_old, name == "POSITION")
            .map_err(|error| MeshError::Attribute {
                primitive: index,
                name: name.clone(),
                error,
            })?;
        rewritten.insert(name.clone(), json!(new));
    }
    rewritten.insert("TEXCOORD_1".into(), json!(accessors.texcoords(&split.uvs)));
    // glTF wants TEXCOORD_0 wherever TEXCOORD_1 is. Zeros: what a texture of the
    // material reads where a primitive has no TEXCOORD_0, so nothing looks different.
    if !rewritten.contains_key("TEXCOORD_0") {
        let zeros = vec![[0.0; 2]; split.uvs.len()];
        rewritten.insert("TEXCOORD_0".into(), json!(accessors.texcoords(&zeros)));
    }
    Ok(rewritten)
}

/// Gathers every attribute of morph target `t` of primitive `index` through `new_to_old`.
fn gather_target(
    target: &mut Value,
    t: usize,
    new_to_old: &[u32],
    index: usize,
    accessors: &mut Accessors,
) -> Result<(), MeshError> {
    let Some(target) = target.as_object_mut() else {
        return Err(MeshError::TargetNotObject {
            primitive: index,
            target: t,
        });
    };
    for (name, value) in target.iter_mut() {
        let old = value.as_u64().ok_or_else(|| MeshError::TargetNotAccessor {
            primitive: index,
            target: t,
            name: name.clone(),
        })?;
        let new = accessors
            .gathered(old as usize, new_to_old, name == "POSITION")
            .map_err(|error| MeshError::TargetAttribute {
                primitive: index,
                target: t,
                name: name.clone(),
                error,
            })?;
        *value = json!(new);
    }
    Ok(())
}

/// The accessor index of attribute `name` of primitive `primitive`, or why there is none.
fn attribute(
    attributes: &serde_json::Map<String, Value>,
    name: &str,
    primitive: usize,
) -> Result<usize, MeshError> {
    attributes
        .get(name)
        .and_then(Value::as_u64)
        .map(|a| a as usize)
        .ok_or_else(|| MeshError::MissingAttribute {
            primitive,
            name: name.to_string(),
        })
}

/// How many different old vertices `new_to_old` names.
fn distinct(new_to_old: &[u32]) -> usize {
    new_to_old.iter().collect::<HashSet<_>>().len()
}

/// Sets the default scene's `relight_uv_layout` to "atlas" and its `relight_atlas_size` and
/// `relight_tile_size` to the scene's, so a later bake of the file lays it out the same.
fn mark_scene(json: &mut Value, scene: &Scene) -> Result<(), RewriteError> {
    let index = json.get("scene").and_then(Value::as_u64).unwrap_or(0) as usize;
    let Some(target) = json.get_mut("scenes").and_then(|s| s.get_mut(index)) else {
        return Err(RewriteError::NoScene { index });
    };
    let extras = target
        .as_object_mut()
        .ok_or(RewriteError::SceneNotObject)?
        .entry("extras")
        .or_insert_with(|| json!({}));
    if extras.is_null() {
        *extras = json!({});
    }
    let Some(extras) = extras.as_object_mut() else {
        return Err(RewriteError::SceneExtras);
    };
    extras.insert("relight_uv_layout".into(), json!("atlas"));
    extras.insert("relight_atlas_size".into(), json!(scene.atlas.width));
    extras.insert("relight_tile_size".into(), json!(scene.atlas.tile_size));
    if scene.atlas.pages > 1 {
        // TEXCOORD_1 is then the stacked atlas's: the bake must stack as many pages.
        extras.insert("relight_atlas_pages".into(), json!(scene.atlas.pages));
    }
    Ok(())
}

/// The names of materials used by a rewritten mesh that read TEXCOORD_1 in any texture
/// (`texCoord: 1` anywhere in the material, extensions included).
fn materials_reading_texcoord1(json: &Value, meshes: &[Value]) -> Vec<String> {
    fn reads_set_1(value: &Value) -> bool {
        match value {
            Value::Object(map) => map
                .iter()
                .any(|(key, v)| (key == "texCoord" && v.as_u64() == Some(1)) || reads_set_1(v)),
            Value::Array(list) => list.iter().any(reads_set_1),
            _ => false,
        }
    }
    let used: HashSet<u64> = meshes
        .iter()
        .filter_map(|m| m.get("primitives").and_then(Value::as_array))
        .flatten()
        .filter_map(|p| p.get("material").and_then(Value::as_u64))
        .collect();
    let materials = json.get("materials").and_then(Value::as_array);
    let mut names: Vec<String> = materials
        .into_iter()
        .flatten()
        .enumerate()
        .filter(|(i, m)| used.contains(&(*i as u64)) && reads_set_1(m))
        .map(|(i, m)| {
            m.get("name")
                .and_then(Value::as_str)
                .map_or_else(|| format!("material{i}"), str::to_string)
        })
        .collect();
    names.sort();
    names
}

//! glTF 2.0 (.gltf with external or data-URI buffers, or .glb) → `Scene`, in two steps.
//!
//! `parse` reads the file (a regular file, at most 2 GiB): it checks that the node hierarchy
//! is a forest (`hierarchy`) and walks the default scene's nodes with world transforms, with
//! its own stack, and reads every triangle primitive (`mesh`: POSITION, NORMAL, TEXCOORD_1,
//! the light-map UV, through `accessor`, which checks every range before it reads a byte), its
//! material (`material`: base colour; emissive × KHR_materials_emissive_strength), the
//! KHR_lights_punctual lights (`lights`), EXT_mesh_gpu_instancing instances (`instancing`:
//! each one a mesh instance of its own), the buffers they live in (`buffers`: the GLB
//! chunk, data URIs, or regular files inside the scene's folder) and the `relight_*` marks,
//! and checks the names (`names`) and, first, the required extensions (`extensions`). `ParsedScene::lay_out` then places it in the atlas (`layout`).
//! `load_scene` does both; `load_scene_with_source` also keeps the file and where each mesh
//! instance and triangle came from in it (`source`), for writing it back (`scene::rewrite`). Every problem with the input is a `SceneError` naming its cause;
//! none panics, hangs or recurses with the input's depth.

mod accessor;
mod blender_hint;
mod buffers;
mod draco;
mod extensions;
mod hierarchy;
mod instancing;
mod layout;
mod lights;
mod material;
mod mesh;
mod meshopt;
mod names;
mod primitive;
mod source;
mod unique_names;

use std::collections::{HashMap, HashSet};
use std::path::Path;

use glam::{Mat4, Vec3};

use super::light::Light;
use super::unwrap::UvSource;
use super::uv_layout::UvLayout;
use super::{marks, MeshInstance, Scene, SceneError, SceneReport, ToggleableObject};
pub(crate) use accessor::{element_size, read_element_bytes, stored_value};
pub(crate) use buffers::{read_uri, MAX_IMAGE_BYTES};
pub(crate) use draco::DRACO_EXTENSION;
pub use layout::validate_atlas;
use mesh::RawTriangle;
pub(crate) use meshopt::MESHOPT_EXTENSIONS;
pub use source::{MeshOrigin, SceneSource, TriangleOrigin};

/// Command-line overrides of what the file says.
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct SceneOverrides {
    /// Replaces the file's `relight_toggleable` marks: exactly these mesh nodes are toggleable.
    pub toggleable: Option<Vec<String>>,
    /// Replaces the file's `relight_static` marks: exactly these lights are static.
    pub static_lights: Option<Vec<String>>,
    /// `--atlas-size`: the atlas side in texels (`None`: the scene's `relight_atlas_size`
    /// mark, else 512).
    pub atlas_size: Option<u32>,
    /// `--tile-size`: the tile side in texels (`None`: the scene's `relight_tile_size` mark,
    /// else 32).
    pub tile_size: Option<u32>,
    /// `--uv-layout`: how TEXCOORD_1 maps to the atlas (`None`: the scene's
    /// `relight_uv_layout` mark, else detected from the UVs).
    pub uv_layout: Option<UvLayout>,
    /// `--uv`: where light-map UVs come from (`None`: the file's where every mesh has them,
    /// else unwrapped for the meshes that lack them). Left out of the record when `None`, so
    /// bakes made before the option existed stay current.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub uv: Option<UvSource>,
    /// `--texels-per-unit`: the texel density of unwrapped meshes (`None`: the highest that
    /// fits the atlas). Left out of the record when `None`, like `uv`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub texels_per_unit: Option<f32>,
    /// `--pages K`: unwrapped meshes on K pages at the highest density that fits them
    /// (`None`: one page, or as many as `texels_per_unit` needs). Left out when `None`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub pages: Option<u32>,
}

/// Reads `path` and lays it out in its atlas, both with `overrides`.
pub fn load_scene(path: &Path, overrides: &SceneOverrides) -> Result<Scene, SceneError> {
    parse(path, overrides)?.lay_out(overrides)
}

/// `load_scene`, and the file it came from with where every mesh instance and triangle
/// came from in it (for writing the file back, `relight unwrap`).
pub fn load_scene_with_source(
    path: &Path,
    overrides: &SceneOverrides,
) -> Result<(Scene, SceneSource), SceneError> {
    let (parsed, source) = read(path, overrides, true)?;
    let source = source.ok_or_else(|| SceneError::BadSceneFile {
        path: path.into(),
        reason: "its glTF JSON could not be read".into(),
    })?;
    Ok((parsed.lay_out(overrides)?, source))
}

/// A scene file read and checked, not yet placed in an atlas: triangles still carry their
/// TEXCOORD_1 (zero for the meshes in `missing_uv`, which `lay_out` unwraps).
#[derive(Clone)]
pub struct ParsedScene {
    meshes: Vec<MeshInstance>,
    raw_triangles: Vec<RawTriangle>,
    /// Meshes with a primitive without TEXCOORD_1, by index, with (mesh, node) names.
    missing_uv: Vec<u32>,
    missing_uv_names: Vec<(String, String)>,
    objects: Vec<ToggleableObject>,
    lights: Vec<Light>,
    report: SceneReport,
    materials: Vec<crate::scene::SurfaceMaterial>,
    surfaces: Vec<crate::scene::TriangleSurface>,
    scene_extras: serde_json::Value,
    content_hash: String,
}

/// Reads `path` with the marks `overrides` replace (toggleable objects, static lights); the
/// atlas settings are `lay_out`'s.
pub fn parse(path: &Path, overrides: &SceneOverrides) -> Result<ParsedScene, SceneError> {
    Ok(read(path, overrides, false)?.0)
}

/// `parse`, and with `record` the file's source and origins.
fn read(
    path: &Path,
    overrides: &SceneOverrides,
    record: bool,
) -> Result<(ParsedScene, Option<SceneSource>), SceneError> {
    let mut file = read_file(path)?;
    let (node_names, renamed) = unique_names::unique_node_names(&file.gltf);
    file.notes.extend(renamed);
    let mut loader = Loader::new(path, overrides, record, &mut file, node_names);
    let scene_extras = loader.walk_default_scene()?;
    loader.check_walked()?;
    let recorded = (loader.origins.take(), loader.raw_json.take());
    let parsed = loader.into_parsed(scene_extras);
    let source = match recorded {
        (Some(origins), Some(json)) => Some(SceneSource {
            json,
            document: file.gltf.document,
            buffers: file.buffers,
            base_dir: file.base_dir.to_path_buf(),
            meshes: origins.meshes,
            triangles: origins.triangles,
        }),
        _ => None,
    };
    Ok((parsed, source))
}

/// A scene file read, before its nodes are walked: its glTF (compressed geometry decoded),
/// buffers and own JSON, the folder its URIs are resolved in, the notes made so far, and the
/// hash of its bytes and buffers.
struct SceneFile<'p> {
    base_dir: &'p Path,
    gltf: gltf::Gltf,
    buffers: Vec<Vec<u8>>,
    raw_json: Option<serde_json::Value>,
    /// Whether the file uses KHR_mesh_quantization.
    quantized: bool,
    notes: Vec<String>,
    hasher: xxhash_rust::xxh3::Xxh3,
}

/// Reads the scene file `path`: its bytes checked, its glTF parsed and validated, its
/// buffers loaded and its compressed geometry decoded.
fn read_file(path: &Path) -> Result<SceneFile<'_>, SceneError> {
    let bytes = buffers::read_scene_file(path)?;
    buffers::check_glb_length(path, &bytes)?;
    let mut raw_json = json_of(&bytes);
    if let Some(root) = &raw_json {
        lights::check_light_numbers(root)?;
    }
    let (gltf, accepted) = parse_document(path, &bytes, raw_json.as_ref())?;
    let mut notes = accepted.notes;
    let base_dir = base_dir_of(path);
    let mut hasher = xxhash_rust::xxh3::Xxh3::new();
    hasher.update(&bytes);
    let fallbacks = meshopt::fallback_buffers(raw_json.as_ref());
    let mut buffers = buffers::load_buffers(&gltf, path, base_dir, &fallbacks, &mut hasher)?;
    let gltf = decompress(
        path,
        gltf,
        raw_json.as_mut(),
        &fallbacks,
        &mut buffers,
        &mut notes,
    )?;
    Ok(SceneFile {
        base_dir,
        gltf,
        buffers,
        raw_json,
        quantized: accepted.quantized,
        notes,
        hasher,
    })
}

/// The file's glTF parsed, checked where the parser's own validation would panic, and
/// validated (a file with Draco primitives once they are decoded, by `decompress`); with
/// what `extensions::accept_required` found.
fn parse_document(
    path: &Path,
    bytes: &[u8],
    raw_json: Option<&serde_json::Value>,
) -> Result<(gltf::Gltf, extensions::Accepted), SceneError> {
    let parse_error = |source| SceneError::Parse {
        path: path.into(),
        source,
    };
    // Parsed, checked where the parser's own validation would panic, then validated.
    let gltf::Gltf { document, blob } =
        gltf::Gltf::from_slice_without_validation(bytes).map_err(parse_error)?;
    let mut json = document.into_json();
    let accepted = extensions::accept_required(path, &mut json)?;
    primitive::check_position_references(&json)?;
    // A Draco primitive's accessors have no buffer view until it is decoded, which the
    // validator refuses; such a file is validated once they have one (`decompress`).
    let document = if raw_json.is_some_and(draco::uses_draco) {
        gltf::Document::from_json_without_validation(json)
    } else {
        gltf::Document::from_json(json).map_err(parse_error)?
    };
    Ok((gltf::Gltf { document, blob }, accepted))
}

/// The folder a scene file's relative URIs are resolved in.
fn base_dir_of(path: &Path) -> &Path {
    match path.parent() {
        Some(dir) if !dir.as_os_str().is_empty() => dir,
        _ => Path::new("."),
    }
}

/// Compressed geometry decoded: meshopt views into their fallback buffers, Draco primitives
/// into a new buffer their accessors get views of. The document is rebuilt (and validated)
/// to say so, and `raw_json`, the file's own JSON kept for `relight unwrap`, is given the same
/// buffer and views. A note says what was decoded, once per file.
fn decompress(
    path: &Path,
    gltf: gltf::Gltf,
    raw_json: Option<&mut serde_json::Value>,
    fallbacks: &HashSet<usize>,
    buffers: &mut Vec<Vec<u8>>,
    notes: &mut Vec<String>,
) -> Result<gltf::Gltf, SceneError> {
    let views = meshopt::decode_views(path, raw_json.as_deref(), fallbacks, buffers)?;
    if views > 0 {
        notes.push(format!(
            "{views} meshopt-compressed buffer views decoded (meshoptimizer's decoder)"
        ));
    }
    let decoded = draco::decode_primitives(path, raw_json.as_deref(), buffers)?;
    let accessors = decoded.len();
    let Some(packed) = draco::DecodedBuffer::pack(decoded) else {
        return Ok(gltf);
    };
    notes.push(format!(
        "{accessors} Draco-compressed accessors decoded (draco-core)"
    ));
    let bad_file = |reason| SceneError::BadSceneFile {
        path: path.into(),
        reason,
    };
    let gltf::Gltf { document, blob } = gltf;
    let mut json = serde_json::to_value(document.into_json())
        .map_err(|e| bad_file(format!("its glTF JSON cannot be rebuilt: {e}")))?;
    packed.attach_to(&mut json).map_err(bad_file)?;
    if let Some(raw) = raw_json {
        packed.attach_to(raw).map_err(bad_file)?;
    }
    buffers.push(packed.into_data());
    let json: gltf::json::Root = serde_json::from_value(json)
        .map_err(|e| bad_file(format!("its decoded glTF JSON does not parse: {e}")))?;
    let document = gltf::Document::from_json(json).map_err(|source| SceneError::Parse {
        path: path.into(),
        source,
    })?;
    Ok(gltf::Gltf { document, blob })
}

/// The JSON of a .gltf or .glb, for the checks made before the glTF parser sees it; `None` if
/// it is not JSON (the parser then says why).
fn json_of(bytes: &[u8]) -> Option<serde_json::Value> {
    if bytes.starts_with(b"glTF") {
        let glb = gltf::binary::Glb::from_slice(bytes).ok()?;
        serde_json::from_slice(&glb.json).ok()
    } else {
        serde_json::from_slice(bytes).ok()
    }
}

/// The walk over the node hierarchy and what it has gathered so far.
struct Loader<'a> {
    path: &'a Path,
    base_dir: &'a Path,
    buffers: &'a [Vec<u8>],
    gltf: &'a gltf::Gltf,
    overrides: &'a SceneOverrides,
    meshes: Vec<MeshInstance>,
    raw_triangles: Vec<RawTriangle>,
    objects: Vec<ToggleableObject>,
    lights: Vec<Light>,
    /// Mean linear albedo per image index.
    albedo_cache: HashMap<usize, Vec3>,
    /// Textures whose only image is KTX2 or WebP (by texture index), with the extension; each
    /// is noted once and the factor alone is used.
    undecodable_textures: HashMap<usize, String>,
    /// (mesh, node) pairs with a primitive without TEXCOORD_1, refused together after the walk.
    missing_uv: Vec<(String, String)>,
    /// Meshes (by index) with a primitive without TEXCOORD_1, when they may be unwrapped.
    unwrap_meshes: Vec<u32>,
    /// Nodes with EXT_mesh_gpu_instancing, by index: the extension's JSON.
    instanced: HashMap<usize, serde_json::Value>,
    /// Textures already noted as not used.
    noted_textures: HashSet<usize>,
    /// The file's JSON as parsed by serde (extension fields the gltf crate does not read).
    raw_json: Option<serde_json::Value>,
    /// Alpha-tested materials by glTF material index: index in `materials` and TEXCOORD set.
    alpha_materials: HashMap<usize, Option<(u32, u32)>>,
    /// Plain materials made for vertex-coloured primitives (`plain_material`), by material.
    plain_materials: HashMap<Option<usize>, u32>,
    /// Decoded images kept for alpha tests, by image index.
    textures: HashMap<usize, std::sync::Arc<crate::scene::surface::Texture>>,
    /// Encoded images read so far, by image index: each is read and hashed once, though both
    /// the mean albedo and the sampled texture decode it.
    image_bytes: HashMap<usize, std::sync::Arc<[u8]>>,
    materials: Vec<crate::scene::SurfaceMaterial>,
    surfaces: Vec<crate::scene::TriangleSurface>,
    /// Whether the file uses KHR_mesh_quantization (integer vertex attributes).
    quantized: bool,
    report: SceneReport,
    used_toggleable: HashSet<String>,
    /// Vertex elements read so far, against `mesh::MAX_ELEMENTS_READ`.
    elements_read: usize,
    hasher: &'a mut xxhash_rust::xxh3::Xxh3,
    /// Where each mesh instance and triangle came from, when asked (`load_scene_with_source`).
    origins: Option<source::Origins>,
    /// Per node, its name made unique (`unique_names`).
    node_names: Vec<String>,
}

/// A node's name, or `node<index>` for an unnamed node.
fn node_name(node: &gltf::Node) -> String {
    node.name()
        .map(str::to_string)
        .unwrap_or_else(|| format!("node{}", node.index()))
}

impl<'a> Loader<'a> {
    /// The walk over `file` (its node names made unique: `node_names`) about to begin, with
    /// the marks `overrides` replace; with `record`, noting where everything comes from. The
    /// file's JSON and notes move to the loader.
    fn new(
        path: &'a Path,
        overrides: &'a SceneOverrides,
        record: bool,
        file: &'a mut SceneFile,
        node_names: Vec<String>,
    ) -> Loader<'a> {
        let raw_json = file.raw_json.take();
        Loader {
            path,
            base_dir: file.base_dir,
            buffers: &file.buffers,
            gltf: &file.gltf,
            overrides,
            meshes: Vec::new(),
            raw_triangles: Vec::new(),
            objects: Vec::new(),
            lights: Vec::new(),
            albedo_cache: HashMap::new(),
            undecodable_textures: extensions::undecodable_textures(raw_json.as_ref()),
            noted_textures: HashSet::new(),
            instanced: instancing::instanced_nodes(raw_json.as_ref()),
            raw_json,
            alpha_materials: HashMap::new(),
            plain_materials: HashMap::new(),
            textures: HashMap::new(),
            image_bytes: HashMap::new(),
            materials: Vec::new(),
            surfaces: Vec::new(),
            missing_uv: Vec::new(),
            unwrap_meshes: Vec::new(),
            quantized: file.quantized,
            report: SceneReport {
                notes: std::mem::take(&mut file.notes),
                ..SceneReport::default()
            },
            used_toggleable: HashSet::new(),
            elements_read: 0,
            hasher: &mut file.hasher,
            origins: record.then(source::Origins::default),
            node_names,
        }
    }

    /// Whether meshes without TEXCOORD_1 get unwrapped UVs (everything but `--uv texcoord1`).
    fn unwrap_allowed(&self) -> bool {
        self.overrides.uv != Some(UvSource::Texcoord1)
    }

    /// Whether the file's TEXCOORD_1 is the light-map UV (everything but `--uv auto`, which
    /// unwraps every mesh and reads TEXCOORD_1 only to check the file).
    fn file_uv_used(&self) -> bool {
        self.overrides.uv != Some(UvSource::Auto)
    }

    fn is_toggleable(&mut self, node: &gltf::Node, name: &str) -> bool {
        let marked = match &self.overrides.toggleable {
            Some(list) => list.iter().any(|n| n == name),
            None => marks::flag(&marks::extras_value(node.extras()), "relight_toggleable"),
        };
        if marked {
            self.used_toggleable.insert(name.to_string());
        }
        marked
    }

    /// Visits the scene's nodes depth first, parents before children and children in order,
    /// with an explicit stack (`hierarchy::check` has made sure the nodes form a forest, so
    /// every node is visited once however deep the hierarchy).
    fn walk(&mut self, scene: &gltf::Scene) -> Result<(), SceneError> {
        let mut stack: Vec<(gltf::Node, Mat4, Option<u32>)> = scene
            .nodes()
            .map(|node| (node, Mat4::IDENTITY, None))
            .collect();
        stack.reverse();
        while let Some((node, parent, object)) = stack.pop() {
            let (world, object) = self.visit(&node, parent, object)?;
            let first_child = stack.len();
            stack.extend(node.children().map(|child| (child, world, object)));
            stack[first_child..].reverse();
        }
        Ok(())
    }

    /// One node's own content: its toggleable mark, mesh and light. Returns its world matrix
    /// and the toggleable object its children belong to.
    fn visit(
        &mut self,
        node: &gltf::Node,
        parent: Mat4,
        object: Option<u32>,
    ) -> Result<(Mat4, Option<u32>), SceneError> {
        let world = parent * Mat4::from_cols_array_2d(&node.transform().matrix());
        let name = self
            .node_names
            .get(node.index())
            .cloned()
            .unwrap_or_else(|| node_name(node));
        if !world.is_finite() {
            return Err(SceneError::BadNode {
                node: node.index(),
                name,
                reason: "its world transform is not finite (NaN or infinity)".into(),
            });
        }
        let mut object = object;
        let has_geometry = node.mesh().is_some() || node.children().len() > 0;
        if has_geometry && self.is_toggleable(node, &name) {
            if let Some(outer) = object {
                return Err(SceneError::NestedToggleable {
                    inner: name,
                    outer: self.objects[outer as usize].name.clone(),
                });
            }
            self.objects.push(ToggleableObject {
                name: name.clone(),
                meshes: Vec::new(),
            });
            object = Some(self.objects.len() as u32 - 1);
        }
        if let Some(mesh) = node.mesh() {
            match self.instances(node, &name)? {
                None => {
                    self.record_mesh_origin(node, &mesh, None, world);
                    self.add_mesh(&name, &mesh, world, object)?
                }
                Some(instances) => {
                    for (i, instance) in instances.iter().enumerate() {
                        let world = world * *instance;
                        self.record_mesh_origin(node, &mesh, Some(i as u32), world);
                        self.add_mesh(&format!("{name}[{i}]"), &mesh, world, object)?;
                    }
                }
            }
        }
        if let Some(light) = node.light() {
            self.add_light(node, &name, &light, world)?;
        }
        Ok((world, object))
    }
}

impl Loader<'_> {
    /// Notes the node and glTF mesh of the mesh instance about to be added, when recording.
    fn record_mesh_origin(
        &mut self,
        node: &gltf::Node,
        mesh: &gltf::Mesh,
        gpu_instance: Option<u32>,
        world: Mat4,
    ) {
        if let Some(origins) = &mut self.origins {
            origins.meshes.push(MeshOrigin {
                node: node.index() as u32,
                mesh: mesh.index() as u32,
                gpu_instance,
                mirrored: mesh::mirrors(&world),
            });
        }
    }
}

impl Loader<'_> {
    /// Walks the file's default scene (else its first), its hierarchy checked first; returns
    /// the scene's extras (its marks).
    fn walk_default_scene(&mut self) -> Result<serde_json::Value, SceneError> {
        let gltf = self.gltf;
        let scene = gltf.default_scene().or_else(|| gltf.scenes().next());
        let scene_extras = scene
            .as_ref()
            .map(|s| marks::extras_value(s.extras()))
            .unwrap_or_default();
        if let Some(scene) = &scene {
            hierarchy::check(gltf, scene)?;
            self.walk(scene)?;
        }
        Ok(scene_extras)
    }

    /// What the walk found, checked: meshes without TEXCOORD_1 refused together where they
    /// may not be unwrapped, the names checked, the light balance and a Blender export
    /// noted, and a scene without triangles refused.
    fn check_walked(&mut self) -> Result<(), SceneError> {
        if !self.missing_uv.is_empty() && !self.unwrap_allowed() {
            return Err(SceneError::MissingLightmapUv {
                meshes: std::mem::take(&mut self.missing_uv),
            });
        }
        self.check_names()?;
        self.note_light_balance();
        self.note_blender_export();
        if self.raw_triangles.is_empty() {
            return Err(SceneError::Empty);
        }
        Ok(())
    }

    /// The scene the walk gathered, with the scene's extras and the hash of everything read.
    fn into_parsed(self, scene_extras: serde_json::Value) -> ParsedScene {
        ParsedScene {
            meshes: self.meshes,
            raw_triangles: self.raw_triangles,
            missing_uv: self.unwrap_meshes,
            missing_uv_names: self.missing_uv,
            objects: self.objects,
            lights: self.lights,
            report: self.report,
            materials: self.materials,
            surfaces: self.surfaces,
            scene_extras,
            content_hash: format!("{:016x}", self.hasher.digest()),
        }
    }
}

//! glTF 2.0 (.gltf with external or data-URI buffers, or .glb) → `Scene`.
//!
//! Walks the default scene's node hierarchy with world transforms, reads every triangle
//! primitive's POSITION, NORMAL and TEXCOORD_1 (the light-map UV), materials (base colour,
//! emissive × KHR_materials_emissive_strength), KHR_lights_punctual lights and the
//! `relight_*` marks. Every problem with the input is a `SceneError` naming its cause.

use std::collections::{BTreeMap, HashMap, HashSet};
use std::path::{Path, PathBuf};

use base64::Engine as _;
use glam::{Mat3, Mat4, Vec2, Vec3, Vec4};
use thiserror::Error;

use super::light::{Light, LightKind};
use super::marks;
use super::uv_layout::{self, UvLayout};
use super::{AtlasSpec, MeshInstance, Scene, SceneReport, SceneTriangle, ToggleableObject};

/// Largest atlas side the baker accepts; larger ones are refused before any allocation.
pub const MAX_ATLAS_SIZE: u32 = 4096;
/// Smallest atlas side and tile side.
pub const MIN_ATLAS_SIZE: u32 = 8;
pub const MIN_TILE_SIZE: u32 = 4;
/// How far outside [0,1] a TEXCOORD_1 value may stray (float noise from exporters).
const UV_TOLERANCE: f32 = 1e-4;

#[derive(Debug, Error)]
pub enum SceneError {
    #[error("cannot read {path}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{path} is not valid glTF 2.0")]
    Parse { path: PathBuf, source: gltf::Error },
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
    #[error("mesh '{mesh}' has no TEXCOORD_1 (the light-map UV set); unwrap it a second UV map and export again")]
    MissingLightmapUv { mesh: String },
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
    #[error("{flag} names {name:?}, which is not {expected} in the scene")]
    UnknownName {
        flag: &'static str,
        name: String,
        expected: &'static str,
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

/// Command-line overrides of what the file says.
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct SceneOverrides {
    /// Replaces the file's `relight_toggleable` marks: exactly these mesh nodes are toggleable.
    pub toggleable: Option<Vec<String>>,
    /// Replaces the file's `relight_static` marks: exactly these lights are static.
    pub static_lights: Option<Vec<String>>,
    pub atlas_size: Option<u32>,
    pub tile_size: Option<u32>,
    pub uv_layout: Option<UvLayout>,
}

/// Texels of gutter around every packed per-mesh square: 4 from 256² up, fewer below, so that
/// tiny atlases still hold a few meshes.
pub fn pack_gutter(atlas_size: u32) -> u32 {
    match atlas_size {
        256.. => 4,
        64.. => 2,
        _ => 1,
    }
}

pub fn load_scene(path: &Path, overrides: &SceneOverrides) -> Result<Scene, SceneError> {
    let bytes = std::fs::read(path).map_err(|source| SceneError::Io {
        path: path.into(),
        source,
    })?;
    check_glb_length(path, &bytes)?;
    check_light_numbers(&bytes)?;
    let gltf = gltf::Gltf::from_slice(&bytes).map_err(|source| SceneError::Parse {
        path: path.into(),
        source,
    })?;
    let base_dir = path.parent().unwrap_or(Path::new("."));
    let mut hasher = xxhash_rust::xxh3::Xxh3::new();
    hasher.update(&bytes);
    let buffers = load_buffers(&gltf, path, base_dir, &mut hasher)?;
    let mut loader = Loader {
        base_dir,
        buffers: &buffers,
        gltf: &gltf,
        overrides,
        meshes: Vec::new(),
        raw_triangles: Vec::new(),
        objects: Vec::new(),
        lights: Vec::new(),
        albedo_cache: HashMap::new(),
        report: SceneReport::default(),
        used_toggleable: HashSet::new(),
        hasher: &mut hasher,
    };
    let scene = gltf.default_scene().or_else(|| gltf.scenes().next());
    let scene_extras = scene
        .as_ref()
        .map(|s| marks::extras_value(s.extras()))
        .unwrap_or_default();
    if let Some(scene) = &scene {
        for node in scene.nodes() {
            loader.visit(&node, Mat4::IDENTITY, None)?;
        }
    }
    loader.finish(&scene_extras)
}

/// A .glb header states the file's length: a shorter file was cut off.
fn check_glb_length(path: &Path, bytes: &[u8]) -> Result<(), SceneError> {
    if !bytes.starts_with(b"glTF") {
        return Ok(());
    }
    let declared = bytes
        .get(8..12)
        .map(|b| u32::from_le_bytes([b[0], b[1], b[2], b[3]]) as usize);
    match declared {
        Some(declared) if declared <= bytes.len() => Ok(()),
        _ => Err(SceneError::TruncatedGlb {
            path: path.into(),
            actual: bytes.len(),
            declared: declared
                .map(|d| format!("its header declares {d}"))
                .unwrap_or_else(|| "shorter than the 12-byte header".into()),
        }),
    }
}

/// Light intensities the glTF parser would only call "invalid type" (a string "NaN", say)
/// are reported by light name before parsing.
fn check_light_numbers(bytes: &[u8]) -> Result<(), SceneError> {
    let json_bytes = if bytes.starts_with(b"glTF") {
        match gltf::binary::Glb::from_slice(bytes) {
            Ok(glb) => glb.json.into_owned(),
            Err(_) => return Ok(()),
        }
    } else {
        bytes.to_vec()
    };
    let Ok(root) = serde_json::from_slice::<serde_json::Value>(&json_bytes) else {
        return Ok(());
    };
    let Some(lights) = root
        .pointer("/extensions/KHR_lights_punctual/lights")
        .and_then(|l| l.as_array())
    else {
        return Ok(());
    };
    for (index, light) in lights.iter().enumerate() {
        let Some(intensity) = light.get("intensity") else {
            continue;
        };
        if intensity
            .as_f64()
            .is_some_and(|v| v.is_finite() && v >= 0.0)
        {
            continue;
        }
        let node_name = root["nodes"].as_array().and_then(|nodes| {
            nodes.iter().enumerate().find_map(|(i, node)| {
                (node
                    .pointer("/extensions/KHR_lights_punctual/light")
                    .and_then(|l| l.as_u64())
                    == Some(index as u64))
                .then(|| {
                    node["name"]
                        .as_str()
                        .map(str::to_string)
                        .unwrap_or_else(|| format!("node{i}"))
                })
            })
        });
        return Err(SceneError::BadLight {
            light: node_name.unwrap_or_else(|| format!("light {index}")),
            reason: format!("intensity {intensity} is negative or not a number"),
        });
    }
    Ok(())
}

fn load_buffers(
    gltf: &gltf::Gltf,
    path: &Path,
    base_dir: &Path,
    hasher: &mut xxhash_rust::xxh3::Xxh3,
) -> Result<Vec<Vec<u8>>, SceneError> {
    let mut buffers = Vec::new();
    for buffer in gltf.buffers() {
        let data = match buffer.source() {
            gltf::buffer::Source::Bin => {
                gltf.blob.clone().ok_or_else(|| SceneError::BadBuffer {
                    path: path.into(),
                    buffer: buffer.index(),
                    reason: "refers to the GLB binary chunk, which is missing".into(),
                })?
            }
            gltf::buffer::Source::Uri(uri) => {
                read_uri(uri, base_dir).map_err(|reason| SceneError::BadBuffer {
                    path: path.into(),
                    buffer: buffer.index(),
                    reason,
                })?
            }
        };
        if data.len() < buffer.length() {
            return Err(SceneError::TruncatedBuffer {
                path: path.into(),
                buffer: buffer.index(),
                actual: data.len(),
                declared: buffer.length(),
            });
        }
        hasher.update(&data);
        buffers.push(data);
    }
    Ok(buffers)
}

/// Reads a `data:` URI (base64) or a file relative to the glTF file.
fn read_uri(uri: &str, base_dir: &Path) -> Result<Vec<u8>, String> {
    if let Some(rest) = uri.strip_prefix("data:") {
        let (_, payload) = rest
            .split_once(";base64,")
            .ok_or_else(|| "data URI is not base64".to_string())?;
        return base64::engine::general_purpose::STANDARD
            .decode(payload)
            .map_err(|e| format!("bad base64 in data URI: {e}"));
    }
    if uri.contains("://") {
        return Err(format!(
            "'{uri}' is not a local file; only relative paths and data URIs are read"
        ));
    }
    let decoded = percent_decode(uri);
    let file = base_dir.join(&decoded);
    std::fs::read(&file).map_err(|e| format!("cannot read {}: {e}", file.display()))
}

/// glTF URIs are percent-encoded (spaces as %20).
fn percent_decode(uri: &str) -> String {
    let bytes = uri.as_bytes();
    let mut out = Vec::with_capacity(bytes.len());
    let mut i = 0;
    while i < bytes.len() {
        if bytes[i] == b'%' && i + 2 < bytes.len() {
            let hex = std::str::from_utf8(&bytes[i + 1..i + 3]).ok();
            if let Some(value) = hex.and_then(|h| u8::from_str_radix(h, 16).ok()) {
                out.push(value);
                i += 3;
                continue;
            }
        }
        out.push(bytes[i]);
        i += 1;
    }
    String::from_utf8_lossy(&out).into_owned()
}

/// A triangle before the light-map layout is known: UVs are still TEXCOORD_1.
struct RawTriangle {
    positions: [Vec3; 3],
    normals: [Vec3; 3],
    uv: [Vec2; 3],
    mesh: u32,
    emission: Vec3,
    double_sided: bool,
}

struct Loader<'a> {
    base_dir: &'a Path,
    buffers: &'a [Vec<u8>],
    gltf: &'a gltf::Gltf,
    overrides: &'a SceneOverrides,
    meshes: Vec<MeshInstance>,
    raw_triangles: Vec<RawTriangle>,
    objects: Vec<ToggleableObject>,
    lights: Vec<Light>,
    albedo_cache: HashMap<usize, Vec3>,
    report: SceneReport,
    used_toggleable: HashSet<String>,
    hasher: &'a mut xxhash_rust::xxh3::Xxh3,
}

fn node_name(node: &gltf::Node) -> String {
    node.name()
        .map(str::to_string)
        .unwrap_or_else(|| format!("node{}", node.index()))
}

impl Loader<'_> {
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

    fn visit(
        &mut self,
        node: &gltf::Node,
        parent: Mat4,
        object: Option<u32>,
    ) -> Result<(), SceneError> {
        let world = parent * Mat4::from_cols_array_2d(&node.transform().matrix());
        let name = node_name(node);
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
            self.add_mesh(&name, &mesh, world, object)?;
        }
        if let Some(light) = node.light() {
            self.add_light(node, &name, &light, world)?;
        }
        for child in node.children() {
            self.visit(&child, world, object)?;
        }
        Ok(())
    }

    fn add_mesh(
        &mut self,
        name: &str,
        mesh: &gltf::Mesh,
        world: Mat4,
        object: Option<u32>,
    ) -> Result<(), SceneError> {
        let mesh_index = self.meshes.len() as u32;
        let first_triangle = self.raw_triangles.len() as u32;
        let normal_matrix = Mat3::from_mat4(world).inverse().transpose();
        let mirrored = Mat3::from_mat4(world).determinant() < 0.0;
        let mut albedo_sum = Vec3::ZERO;
        let mut area_sum = 0.0f32;
        let mut emission_triangles = Vec::new();
        let buffers = self.buffers;
        for primitive in mesh.primitives() {
            if primitive.mode() != gltf::mesh::Mode::Triangles {
                self.report.notes.push(format!(
                    "mesh '{name}': a primitive of mode {:?} is not triangles and is ignored",
                    primitive.mode()
                ));
                continue;
            }
            let reader = primitive.reader(|buffer| buffers.get(buffer.index()).map(Vec::as_slice));
            let positions: Vec<Vec3> = reader
                .read_positions()
                .ok_or_else(|| SceneError::BadMesh {
                    mesh: name.into(),
                    reason: "a primitive has no POSITION".into(),
                })?
                .map(Vec3::from)
                .collect();
            let uvs: Vec<Vec2> = reader
                .read_tex_coords(1)
                .ok_or_else(|| SceneError::MissingLightmapUv { mesh: name.into() })?
                .into_f32()
                .map(Vec2::from)
                .collect();
            let normals: Option<Vec<Vec3>> =
                reader.read_normals().map(|n| n.map(Vec3::from).collect());
            let indices: Vec<u32> = match reader.read_indices() {
                Some(indices) => indices.into_u32().collect(),
                None => (0..positions.len() as u32).collect(),
            };
            if uvs.len() != positions.len() {
                return Err(SceneError::BadMesh {
                    mesh: name.into(),
                    reason: format!(
                        "TEXCOORD_1 has {} entries for {} positions",
                        uvs.len(),
                        positions.len()
                    ),
                });
            }
            if let Some(bad) = indices.iter().find(|&&i| i as usize >= positions.len()) {
                return Err(SceneError::BadMesh {
                    mesh: name.into(),
                    reason: format!(
                        "index {bad} is out of range for {} vertices",
                        positions.len()
                    ),
                });
            }
            let (uv_min, uv_max) = uvs.iter().fold(
                (Vec2::splat(f32::INFINITY), Vec2::splat(f32::NEG_INFINITY)),
                |(lo, hi), uv| (lo.min(*uv), hi.max(*uv)),
            );
            if !uvs.is_empty()
                && (uv_min.min_element() < -UV_TOLERANCE
                    || uv_max.max_element() > 1.0 + UV_TOLERANCE
                    || !uv_min.is_finite()
                    || !uv_max.is_finite())
            {
                return Err(SceneError::UvOutOfRange {
                    mesh: name.into(),
                    min: uv_min.to_array(),
                    max: uv_max.to_array(),
                });
            }
            if positions.iter().any(|p| !p.is_finite()) {
                return Err(SceneError::BadMesh {
                    mesh: name.into(),
                    reason: "POSITION holds NaN or infinity".into(),
                });
            }
            let material = primitive.material();
            let albedo = self.albedo(&material);
            let emission = Vec3::from(material.emissive_factor())
                * material.emissive_strength().unwrap_or(1.0);
            if !emission.is_finite() || emission.min_element() < 0.0 {
                return Err(SceneError::BadLight {
                    light: name.into(),
                    reason: format!("emission {emission} is negative or not finite"),
                });
            }
            let world_positions: Vec<Vec3> = positions
                .iter()
                .map(|p| world.transform_point3(*p))
                .collect();
            let world_normals: Option<Vec<Vec3>> = normals.map(|ns| {
                ns.iter()
                    .map(|n| (normal_matrix * *n).normalize_or_zero())
                    .collect()
            });
            for corner in indices.chunks_exact(3) {
                let mut order = [corner[0] as usize, corner[1] as usize, corner[2] as usize];
                if mirrored {
                    order.swap(1, 2);
                }
                let p = order.map(|i| world_positions[i]);
                let geometric = (p[1] - p[0]).cross(p[2] - p[0]).normalize_or_zero();
                let n = match &world_normals {
                    Some(ns) => order.map(|i| {
                        if ns[i] == Vec3::ZERO {
                            geometric
                        } else {
                            ns[i]
                        }
                    }),
                    None => [geometric; 3],
                };
                let triangle = RawTriangle {
                    positions: p,
                    normals: n,
                    uv: order.map(|i| uvs[i]),
                    mesh: mesh_index,
                    emission,
                    double_sided: material.double_sided(),
                };
                let area = 0.5 * (p[1] - p[0]).cross(p[2] - p[0]).length();
                area_sum += area;
                albedo_sum += albedo * area;
                if emission.max_element() > 0.0 && area > 0.0 {
                    emission_triangles.push(self.raw_triangles.len() as u32);
                }
                self.raw_triangles.push(triangle);
            }
        }
        let triangle_count = self.raw_triangles.len() as u32 - first_triangle;
        let albedo = if area_sum > 0.0 {
            albedo_sum / area_sum
        } else {
            Vec3::splat(0.8)
        };
        self.meshes.push(MeshInstance {
            name: name.to_string(),
            object,
            albedo: albedo.to_array(),
            uv_scale_offset: [1.0, 1.0, 0.0, 0.0],
            area: area_sum,
            first_triangle,
            triangle_count,
        });
        if let Some(object) = object {
            self.objects[object as usize].meshes.push(mesh_index);
        }
        if !emission_triangles.is_empty() {
            let area = emission_triangles
                .iter()
                .map(|&t| {
                    let p = self.raw_triangles[t as usize].positions;
                    0.5 * (p[1] - p[0]).cross(p[2] - p[0]).length()
                })
                .sum();
            self.lights.push(Light {
                name: name.to_string(),
                kind: LightKind::Area {
                    mesh: mesh_index,
                    triangles: emission_triangles,
                    area,
                },
                emission: [1.0, 1.0, 1.0],
                is_static: false,
            });
        }
        Ok(())
    }

    /// Base colour factor × the mean of the base colour texture (decoded, sRGB → linear).
    fn albedo(&mut self, material: &gltf::Material) -> Vec3 {
        let pbr = material.pbr_metallic_roughness();
        let factor = Vec4::from(pbr.base_color_factor()).truncate();
        let Some(info) = pbr.base_color_texture() else {
            return factor;
        };
        let image_index = info.texture().source().index();
        if let Some(mean) = self.albedo_cache.get(&image_index) {
            return factor * *mean;
        }
        let mean = match self.texture_mean(image_index) {
            Ok(mean) => mean,
            Err(reason) => {
                self.report.notes.push(format!(
                    "base colour texture of material '{}' not used ({reason}); using the factor alone",
                    material.name().unwrap_or("?")
                ));
                Vec3::ONE
            }
        };
        self.albedo_cache.insert(image_index, mean);
        factor * mean
    }

    fn texture_mean(&mut self, image_index: usize) -> Result<Vec3, String> {
        let image = self
            .gltf
            .images()
            .nth(image_index)
            .ok_or("image index out of range")?;
        let bytes: Vec<u8> = match image.source() {
            gltf::image::Source::View { view, .. } => {
                let buffer = self
                    .buffers
                    .get(view.buffer().index())
                    .ok_or("missing buffer")?;
                buffer
                    .get(view.offset()..view.offset() + view.length())
                    .ok_or("image view outside its buffer")?
                    .to_vec()
            }
            gltf::image::Source::Uri { uri, .. } => read_uri(uri, self.base_dir)?,
        };
        self.hasher.update(&bytes);
        let decoded = image::load_from_memory(&bytes)
            .map_err(|e| e.to_string())?
            .to_rgb32f();
        let pixel_count = (decoded.width() as usize * decoded.height() as usize).max(1);
        // Texels are sRGB-encoded: decode to linear before averaging.
        let sum = decoded.pixels().fold(Vec3::ZERO, |sum, pixel| {
            sum + Vec3::new(
                srgb_to_linear(pixel[0]),
                srgb_to_linear(pixel[1]),
                srgb_to_linear(pixel[2]),
            )
        });
        Ok(sum / pixel_count as f32)
    }

    fn add_light(
        &mut self,
        node: &gltf::Node,
        name: &str,
        light: &gltf::khr_lights_punctual::Light,
        world: Mat4,
    ) -> Result<(), SceneError> {
        let bad = |reason: String| SceneError::BadLight {
            light: name.into(),
            reason,
        };
        let intensity = light.intensity();
        if !intensity.is_finite() || intensity < 0.0 {
            return Err(bad(format!(
                "intensity {intensity} is negative or not a number"
            )));
        }
        let color = Vec3::from(light.color());
        if !color.is_finite() || color.min_element() < 0.0 {
            return Err(bad(format!("colour {color} is negative or not a number")));
        }
        let range = light.range();
        if let Some(range) = range {
            if !(range.is_finite() && range > 0.0) {
                return Err(bad(format!("range {range} must be a positive number")));
            }
        }
        let position = world.transform_point3(Vec3::ZERO).to_array();
        let direction = world.transform_vector3(Vec3::NEG_Z).normalize_or_zero();
        if direction == Vec3::ZERO
            && !matches!(light.kind(), gltf::khr_lights_punctual::Kind::Point)
        {
            return Err(bad(
                "its node transform collapses the light's direction".into()
            ));
        }
        let extras = marks::extras_value(node.extras());
        let kind = match light.kind() {
            gltf::khr_lights_punctual::Kind::Point => LightKind::Point { position, range },
            gltf::khr_lights_punctual::Kind::Spot {
                inner_cone_angle,
                outer_cone_angle,
            } => {
                if !(0.0..=std::f32::consts::FRAC_PI_2).contains(&outer_cone_angle)
                    || !(0.0..=outer_cone_angle).contains(&inner_cone_angle)
                {
                    return Err(bad(format!(
                        "spot cone angles inner {inner_cone_angle}, outer {outer_cone_angle} must satisfy 0 ≤ inner ≤ outer ≤ π/2"
                    )));
                }
                LightKind::Spot {
                    position,
                    direction: direction.to_array(),
                    inner_cone_angle,
                    outer_cone_angle,
                    range,
                }
            }
            gltf::khr_lights_punctual::Kind::Directional => {
                let angular_radius = extras
                    .get("relight_angular_radius")
                    .and_then(serde_json::Value::as_f64)
                    .unwrap_or(0.0) as f32;
                if !(0.0..0.5).contains(&angular_radius) {
                    return Err(bad(format!(
                        "relight_angular_radius {angular_radius} must be in [0, 0.5) radians"
                    )));
                }
                LightKind::Directional {
                    direction: direction.to_array(),
                    angular_radius,
                }
            }
        };
        let is_static = match &self.overrides.static_lights {
            Some(list) => list.iter().any(|n| n == name),
            None => marks::flag(&extras, "relight_static"),
        };
        self.lights.push(Light {
            name: name.to_string(),
            kind,
            emission: (color * intensity).to_array(),
            is_static,
        });
        Ok(())
    }

    fn finish(mut self, scene_extras: &serde_json::Value) -> Result<Scene, SceneError> {
        // Names given on the command line must exist.
        if let Some(list) = &self.overrides.toggleable {
            if let Some(name) = list.iter().find(|n| !self.used_toggleable.contains(*n)) {
                return Err(SceneError::UnknownName {
                    flag: "--toggleable",
                    name: name.clone(),
                    expected: "a mesh node",
                });
            }
        }
        if let Some(list) = &self.overrides.static_lights {
            for name in list {
                match self.lights.iter_mut().find(|l| &l.name == name) {
                    Some(light) => light.is_static = true,
                    None => {
                        return Err(SceneError::UnknownName {
                            flag: "--static",
                            name: name.clone(),
                            expected: "a light",
                        })
                    }
                }
            }
        }
        let mut counts: BTreeMap<&str, usize> = BTreeMap::new();
        for name in self
            .lights
            .iter()
            .map(|l| l.name.as_str())
            .chain(self.objects.iter().map(|o| o.name.as_str()))
        {
            *counts.entry(name).or_default() += 1;
        }
        // An emissive toggleable object is legitimately both a light and an object.
        let emissive_objects: HashSet<&str> = self
            .lights
            .iter()
            .filter_map(|l| match &l.kind {
                LightKind::Area { mesh, .. } => {
                    self.meshes[*mesh as usize].object.map(|_| l.name.as_str())
                }
                _ => None,
            })
            .collect();
        let duplicates: Vec<String> = counts
            .iter()
            .filter(|(name, count)| **count > 1 + emissive_objects.contains(*name) as usize)
            .map(|(name, _)| name.to_string())
            .collect();
        if !duplicates.is_empty() {
            return Err(SceneError::DuplicateNames(duplicates));
        }
        if self.raw_triangles.is_empty() {
            return Err(SceneError::Empty);
        }

        let atlas = self.atlas_spec(scene_extras)?;
        let layout = match self.overrides.uv_layout {
            Some(layout) => (layout, "chosen by --uv-layout".to_string()),
            None => match marks::text(scene_extras, "relight_uv_layout") {
                Some(text) => (
                    text.parse().map_err(SceneError::Layout)?,
                    "chosen by the scene's relight_uv_layout".to_string(),
                ),
                None => {
                    let per_mesh: Vec<Vec<[Vec2; 3]>> = self
                        .meshes
                        .iter()
                        .map(|m| {
                            let range = m.first_triangle as usize
                                ..(m.first_triangle + m.triangle_count) as usize;
                            self.raw_triangles[range].iter().map(|t| t.uv).collect()
                        })
                        .collect();
                    uv_layout::detect(&per_mesh)
                }
            },
        };
        if layout.0 == UvLayout::PerMesh {
            let areas: Vec<f32> = self.meshes.iter().map(|m| m.area).collect();
            let packed = uv_layout::pack_per_mesh(&areas, atlas, pack_gutter(atlas.width))
                .map_err(SceneError::Layout)?;
            for (mesh, scale_offset) in self.meshes.iter_mut().zip(packed) {
                mesh.uv_scale_offset = scale_offset;
            }
        }
        self.report.uv_layout = format!("{:?}: {}", layout.0, layout.1);

        let mut bounds_min = Vec3::splat(f32::INFINITY);
        let mut bounds_max = Vec3::splat(f32::NEG_INFINITY);
        let mut triangles = Vec::with_capacity(self.raw_triangles.len());
        for raw in &self.raw_triangles {
            let [su, sv, ou, ov] = self.meshes[raw.mesh as usize].uv_scale_offset;
            let atlas_uv = raw.uv.map(|uv| Vec2::new(uv.x * su + ou, uv.y * sv + ov));
            for p in raw.positions {
                bounds_min = bounds_min.min(p);
                bounds_max = bounds_max.max(p);
            }
            let triangle = SceneTriangle {
                positions: raw.positions,
                normals: raw.normals,
                atlas_uv,
                mesh: raw.mesh,
                emission: raw.emission,
                double_sided: raw.double_sided,
            };
            if triangle.area()
                <= f32::EPSILON * triangle.positions[0].abs().max_element().max(1.0).powi(2)
            {
                self.report.degenerate_triangles += 1;
            }
            let uv_area = (atlas_uv[1] - atlas_uv[0]).perp_dot(atlas_uv[2] - atlas_uv[0]);
            if uv_area.abs() * (atlas.width as f32 * atlas.height as f32) < 1e-9 {
                self.report.zero_uv_area_triangles += 1;
            }
            triangles.push(triangle);
        }
        for light in &self.lights {
            if let LightKind::Point { position, .. } | LightKind::Spot { position, .. } =
                &light.kind
            {
                bounds_min = bounds_min.min(Vec3::from(*position));
                bounds_max = bounds_max.max(Vec3::from(*position));
            }
        }
        Ok(Scene {
            triangles,
            meshes: self.meshes,
            objects: self.objects,
            lights: self.lights,
            atlas,
            bounds_min,
            bounds_max,
            content_hash: format!("{:016x}", self.hasher.digest()),
            report: self.report,
        })
    }

    fn atlas_spec(&self, scene_extras: &serde_json::Value) -> Result<AtlasSpec, SceneError> {
        let size = match self.overrides.atlas_size {
            Some(size) => size as u64,
            None => marks::positive_integer(scene_extras, "relight_atlas_size").unwrap_or(512),
        };
        let tile = match self.overrides.tile_size {
            Some(tile) => tile as u64,
            None => marks::positive_integer(scene_extras, "relight_tile_size").unwrap_or(32),
        };
        validate_atlas(size, tile)?;
        Ok(AtlasSpec {
            width: size as u32,
            height: size as u32,
            tile_size: tile as u32,
        })
    }
}

/// Refuses atlas and tile sizes the baker cannot honour, before anything is allocated.
pub fn validate_atlas(size: u64, tile: u64) -> Result<(), SceneError> {
    if !(MIN_ATLAS_SIZE as u64..=MAX_ATLAS_SIZE as u64).contains(&size) {
        return Err(SceneError::InvalidAtlas(format!(
            "atlas size {size} is outside {MIN_ATLAS_SIZE}..={MAX_ATLAS_SIZE} texels"
        )));
    }
    if tile < MIN_TILE_SIZE as u64 || tile > size {
        return Err(SceneError::InvalidAtlas(format!(
            "tile size {tile} must be between {MIN_TILE_SIZE} and the atlas size {size}"
        )));
    }
    Ok(())
}

/// sRGB transfer function, decoded: c ≤ 0.04045 → c/12.92, else ((c + 0.055)/1.055)^2.4.
pub fn srgb_to_linear(c: f32) -> f32 {
    if c <= 0.04045 {
        c / 12.92
    } else {
        ((c + 0.055) / 1.055).powf(2.4)
    }
}

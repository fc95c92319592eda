//! The preview page: a thin client that follows the light map tile by tile.
//!
//! The page's files live in `web/` and are compiled into the binary (`include_bytes!`), so
//! `relight serve` needs nothing beside it and no network: `GET /` answers `index.html` and
//! `GET /web/{file}` the scripts and style it loads. `GET /api/scene.glb` is the scene's
//! geometry for the page's 3D view, as binary glTF: one mesh per light-mapped mesh instance,
//! named by its node name, in world space, with TEXCOORD_0 and TEXCOORD_1 both set to the
//! *atlas* UV (TEXCOORD_1 already mapped by the mesh's scale and offset), base colour = the
//! mesh's albedo, and emissive meshes with their emission. Node `extras` say which toggleable
//! object (`relight_object`) and which area light (`relight_area_light`) a mesh belongs to.
//!
//! The geometry comes from the scene file the bake records (`manifest.scene.path`), loaded
//! once at start-up with the bake's recorded overrides; if that file is gone or no longer
//! hashes to what was baked, `/api/scene.glb` answers 404 with the reason, and the page still
//! shows the flat atlas.

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use axum::extract::rejection::PathRejection;
use axum::extract::{Path as UrlPath, State};
use axum::http::{header, HeaderValue};
use axum::response::{IntoResponse, Response};
use bytes::Bytes;
use glam::Vec3;
use serde_json::json;
use thiserror::Error;

use super::error::ApiError;
use super::glb::{glb_bytes, GlbError, GlbMaterial, GlbMesh, GlbNode};
use super::AppState;
use relight_core::error_chain;
use relight_core::scene::{load_scene, LightKind, Scene, SceneError, SceneOverrides};
use relight_core::store::{self, StoreError};

/// One file of the page, embedded at build time.
struct Asset {
    name: &'static str,
    content_type: &'static str,
    bytes: &'static [u8],
}

const HTML: &str = "text/html; charset=utf-8";
const JS: &str = "text/javascript; charset=utf-8";
const CSS: &str = "text/css; charset=utf-8";
const GLB: &str = "model/gltf-binary";

/// An `Asset` of the file `web/NAME`, embedded at build time.
macro_rules! web_asset {
    ($name:literal, $content_type:expr) => {
        Asset {
            name: $name,
            content_type: $content_type,
            bytes: include_bytes!(concat!("../../../web/", $name)),
        }
    };
}

/// Every file under `web/` the page loads; `index.html` is also served at `/`.
const ASSETS: &[Asset] = &[
    web_asset!("index.html", HTML),
    web_asset!("style.css", CSS),
    web_asset!("main.js", JS),
    web_asset!("api.js", JS),
    web_asset!("viewer.js", JS),
    web_asset!("atlas.js", JS),
    web_asset!("panel.js", JS),
    web_asset!("canvas.js", JS),
    web_asset!("glb.js", JS),
];

/// Why there is no scene geometry for the 3D view: the bake's record of its scene cannot be
/// read, the scene file is gone or changed, or its meshes cannot be written as glTF. A
/// variant that wraps another error says where it happened; `error_chain` gives the whole
/// reason.
#[derive(Debug, Error)]
pub enum SceneGlbError {
    /// The bake's manifest could not be read.
    #[error("reading the manifest of the bake {dir}")]
    Manifest {
        /// The bake directory.
        dir: PathBuf,
        /// Why the manifest could not be read.
        #[source]
        error: StoreError,
    },
    /// The scene overrides the manifest records are not ones this build reads.
    #[error("the overrides recorded in the bake {dir}")]
    Overrides {
        /// The bake directory.
        dir: PathBuf,
        /// Why the overrides could not be read.
        #[source]
        error: serde_json::Error,
    },
    /// The scene file the bake records is not there.
    #[error(
        "the scene file {scene} that the bake {dir} was made from is missing (relative paths \
         are taken from the directory relight serve was started in)"
    )]
    SceneMissing {
        /// The scene file, as the manifest records it.
        scene: PathBuf,
        /// The bake directory.
        dir: PathBuf,
    },
    /// The scene file the bake records could not be loaded.
    #[error("loading the scene file {scene}")]
    LoadScene {
        /// The scene file, as the manifest records it.
        scene: PathBuf,
        /// Why it could not be loaded (boxed: a `SceneError` is large).
        #[source]
        error: Box<SceneError>,
    },
    /// The scene file no longer hashes to what was baked.
    #[error(
        "the scene file {scene} has changed since the bake {dir} was made (content hash \
         {hash}, baked {baked}): its geometry would not match the light map"
    )]
    SceneChanged {
        /// The scene file, as the manifest records it.
        scene: PathBuf,
        /// The bake directory.
        dir: PathBuf,
        /// The scene's content hash now.
        hash: String,
        /// The content hash the bake records.
        baked: String,
    },
    /// The scene's meshes could not be written as binary glTF.
    #[error("writing the scene geometry as glTF")]
    Glb(#[source] GlbError),
}

/// The scene geometry for the 3D view, built once at start-up, or why there is none.
#[derive(Clone, Debug)]
pub enum SceneGlb {
    /// The binary glTF `GET /api/scene.glb` answers.
    Ready(Bytes),
    /// Why there is no geometry: `/api/scene.glb` answers 404 naming it.
    Unavailable(String),
}

impl SceneGlb {
    /// The geometry of `scene`, already known to be the scene a bake was made from (it was
    /// just baked from it, or the bake was checked to be current for it).
    pub fn for_scene(scene: &Scene) -> SceneGlb {
        match scene_glb_bytes(scene) {
            Ok(bytes) => SceneGlb::Ready(Bytes::from(bytes)),
            Err(error) => SceneGlb::Unavailable(error_chain(&error)),
        }
    }

    /// Reads the bake's manifest, loads the scene file it records with the recorded
    /// overrides, checks that its content hash is the baked one, and builds the GLB.
    pub fn for_bake_dir(dir: &Path) -> SceneGlb {
        match load_recorded_scene(dir).and_then(|scene| scene_glb_bytes(&scene)) {
            Ok(bytes) => SceneGlb::Ready(Bytes::from(bytes)),
            Err(error) => SceneGlb::Unavailable(error_chain(&error)),
        }
    }

    /// No geometry, for `reason`.
    pub fn unavailable(reason: impl Into<String>) -> SceneGlb {
        SceneGlb::Unavailable(reason.into())
    }
}

/// The scene a bake was made from, as it was baked (or an error naming why not).
fn load_recorded_scene(dir: &Path) -> Result<Scene, SceneGlbError> {
    let manifest = store::read_manifest(dir).map_err(|error| SceneGlbError::Manifest {
        dir: dir.to_path_buf(),
        error,
    })?;
    let record = manifest.scene;
    let overrides: SceneOverrides =
        serde_json::from_value(record.overrides).map_err(|error| SceneGlbError::Overrides {
            dir: dir.to_path_buf(),
            error,
        })?;
    let path = Path::new(&record.path);
    if !path.is_file() {
        return Err(SceneGlbError::SceneMissing {
            scene: path.to_path_buf(),
            dir: dir.to_path_buf(),
        });
    }
    let scene = load_scene(path, &overrides).map_err(|error| SceneGlbError::LoadScene {
        scene: path.to_path_buf(),
        error: Box::new(error),
    })?;
    if scene.content_hash != record.hash {
        return Err(SceneGlbError::SceneChanged {
            scene: path.to_path_buf(),
            dir: dir.to_path_buf(),
            hash: scene.content_hash,
            baked: record.hash,
        });
    }
    Ok(scene)
}

/// The scene's light-mapped meshes as a binary glTF (see the module docs for its layout).
pub fn scene_glb_bytes(scene: &Scene) -> Result<Vec<u8>, SceneGlbError> {
    let area_lights: HashMap<u32, &str> = scene
        .lights
        .iter()
        .filter_map(|light| match light.kind {
            LightKind::Area { mesh, .. } => Some((mesh, light.name.as_str())),
            _ => None,
        })
        .collect();
    let mut nodes = Vec::new();
    for (index, mesh) in scene.meshes.iter().enumerate() {
        let first = mesh.first_triangle as usize;
        let Some(triangles) = scene
            .triangles
            .get(first..first + mesh.triangle_count as usize)
            .filter(|t| !t.is_empty())
        else {
            continue;
        };
        let mut data = GlbMesh::default();
        let mut emission = Vec3::ZERO;
        let mut double_sided = false;
        for triangle in triangles {
            let face = triangle.cross().normalize_or(Vec3::Y);
            for k in 0..3 {
                data.positions.push(triangle.positions[k].to_array());
                data.normals
                    .push(triangle.normals[k].normalize_or(face).to_array());
                let uv = triangle.atlas_uv[k].to_array();
                data.uv0.push(uv);
                data.uv1.push(uv);
            }
            let base = data.indices.len() as u32;
            data.indices.extend([base, base + 1, base + 2]);
            emission = emission.max(triangle.emission);
            double_sided |= triangle.double_sided;
        }
        let [r, g, b] = mesh.albedo.map(|c| {
            if c.is_finite() {
                c.clamp(0.0, 1.0)
            } else {
                0.0
            }
        });
        let strength = emission.max_element();
        let material = if strength.is_finite() && strength > 0.0 {
            GlbMaterial {
                base_color: [r, g, b, 1.0],
                emissive_factor: (emission / strength)
                    .clamp(Vec3::ZERO, Vec3::ONE)
                    .to_array(),
                emissive_strength: strength,
                double_sided,
            }
        } else {
            GlbMaterial {
                base_color: [r, g, b, 1.0],
                emissive_factor: [0.0; 3],
                emissive_strength: 1.0,
                double_sided: false,
            }
        };
        let mut extras = json!({ "relight_mesh": index });
        if let Some(object) = mesh.object.and_then(|o| scene.objects.get(o as usize)) {
            extras["relight_object"] = json!(object.name);
        }
        if let Some(light) = area_lights.get(&(index as u32)) {
            extras["relight_area_light"] = json!(light);
        }
        // TEXCOORD_1 is the stacked atlas's UV; with pages, say which pages the mesh is on
        // (page p holds v in [p/K, (p + 1)/K)).
        let pages = scene.atlas.pages;
        if pages > 1 {
            let mut on: Vec<u32> = triangles
                .iter()
                .map(|t| {
                    let v = (t.atlas_uv[0].y + t.atlas_uv[1].y + t.atlas_uv[2].y) / 3.0;
                    ((v * pages as f32).floor().max(0.0) as u32).min(pages - 1)
                })
                .collect();
            on.sort_unstable();
            on.dedup();
            extras["relight_pages"] = json!(on);
        }
        nodes.push(GlbNode {
            name: mesh.name.clone(),
            mesh: data,
            material,
            extras,
        });
    }
    glb_bytes(&nodes).map_err(SceneGlbError::Glb)
}

fn asset_response(asset: &Asset) -> Response {
    (
        [
            (
                header::CONTENT_TYPE,
                HeaderValue::from_static(asset.content_type),
            ),
            (header::CACHE_CONTROL, HeaderValue::from_static("no-cache")),
        ],
        Bytes::from_static(asset.bytes),
    )
        .into_response()
}

/// `GET /`: the page.
pub async fn index() -> Result<Response, ApiError> {
    web_asset("index.html")
}

/// `GET /web/{file}`: one of the page's scripts or its style sheet.
pub async fn web_file(file: Result<UrlPath<String>, PathRejection>) -> Result<Response, ApiError> {
    let UrlPath(file) = file?;
    web_asset(&file)
}

fn web_asset(file: &str) -> Result<Response, ApiError> {
    ASSETS
        .iter()
        .find(|asset| asset.name == file)
        .map(asset_response)
        .ok_or_else(|| {
            ApiError::not_found(format!(
                "no page file {file:?}: the page has {}",
                ASSETS
                    .iter()
                    .map(|asset| asset.name)
                    .collect::<Vec<_>>()
                    .join(", ")
            ))
        })
}

/// `GET /api/scene.glb`: the geometry built at start-up, or 404 naming why there is none.
pub async fn scene_glb(State(app): State<Arc<AppState>>) -> Result<Response, ApiError> {
    match &app.scene_glb {
        SceneGlb::Ready(bytes) => Ok((
            [
                (header::CONTENT_TYPE, HeaderValue::from_static(GLB)),
                (header::CACHE_CONTROL, HeaderValue::from_static("no-cache")),
            ],
            bytes.clone(),
        )
            .into_response()),
        SceneGlb::Unavailable(reason) => {
            Err(ApiError::not_found(format!("no scene geometry: {reason}")))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_asset_is_embedded_and_named_once() {
        for asset in ASSETS {
            assert!(!asset.bytes.is_empty(), "{} is empty", asset.name);
            assert_eq!(
                ASSETS.iter().filter(|a| a.name == asset.name).count(),
                1,
                "{}",
                asset.name
            );
        }
        assert!(web_asset("index.html").is_ok());
        assert!(web_asset("../Cargo.toml").is_err());
    }

    /// A small cornell baked from a copy of the scene files in a temp dir, so they can be
    /// changed and removed.
    fn baked_copy() -> (
        tempfile::TempDir,
        std::path::PathBuf,
        relight_core::bake::Bake,
    ) {
        let dir = tempfile::tempdir().expect("temp dir");
        let scenes = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenes");
        for file in ["cornell.gltf", "cornell.bin"] {
            std::fs::copy(scenes.join(file), dir.path().join(file)).expect("copy the scene");
        }
        let overrides = SceneOverrides {
            atlas_size: Some(64),
            tile_size: Some(16),
            ..Default::default()
        };
        let options = relight_core::bake::BakeOptions {
            subsamples: 1,
            area_samples: 1,
            ..Default::default()
        };
        let bake_dir = dir.path().join("cornell.bake");
        let scene_path = dir.path().join("cornell.gltf");
        let scene = load_scene(&scene_path, &overrides).expect("load");
        let (bake, _, _) = relight_core::store::reuse::bake_into(
            &scene_path,
            &scene,
            &overrides,
            &options,
            &bake_dir,
            &|_| {},
        )
        .expect("bake");
        (dir, bake_dir, bake)
    }

    async fn answer(bake: relight_core::bake::Bake, glb: SceneGlb) -> (u16, Vec<u8>) {
        let session =
            relight_core::live::Session::new(bake, relight_core::cache::Model::Exact, None)
                .expect("session");
        let app = AppState::with_scene_glb(session, glb);
        let response = scene_glb(State(app)).await.into_response();
        let status = response.status().as_u16();
        let body = axum::body::to_bytes(response.into_body(), 1 << 24)
            .await
            .expect("body");
        (status, body.to_vec())
    }

    #[test]
    fn scene_glb_is_refused_with_the_reason_when_the_scene_is_changed_or_gone() {
        let runtime = tokio::runtime::Builder::new_current_thread()
            .build()
            .expect("runtime");
        let (dir, bake_dir, bake) = baked_copy();
        let ready = SceneGlb::for_bake_dir(&bake_dir);
        assert!(matches!(ready, SceneGlb::Ready(_)), "{ready:?}");
        let (status, body) = runtime.block_on(answer(bake.clone(), ready));
        assert_eq!(status, 200);
        assert_eq!(&body[0..4], b"glTF");

        // A changed buffer changes the content hash.
        let bin = dir.path().join("cornell.bin");
        let mut bytes = std::fs::read(&bin).expect("read bin");
        bytes[0] ^= 0xff;
        std::fs::write(&bin, bytes).expect("write bin");
        let changed = SceneGlb::for_bake_dir(&bake_dir);
        let (status, body) = runtime.block_on(answer(bake.clone(), changed));
        assert_eq!(status, 404);
        let error: serde_json::Value = serde_json::from_slice(&body).expect("JSON");
        let text = error["error"].as_str().expect("error text");
        assert!(text.contains("has changed since the bake"), "{text}");

        std::fs::remove_file(dir.path().join("cornell.gltf")).expect("remove the scene");
        let SceneGlb::Unavailable(text) = SceneGlb::for_bake_dir(&bake_dir) else {
            panic!("a missing scene must make the geometry unavailable");
        };
        assert!(text.contains("is missing"), "{text}");

        let (status, _) = runtime.block_on(answer(bake, SceneGlb::unavailable("none")));
        assert_eq!(status, 404);
    }

    #[test]
    fn unavailable_geometry_reads_as_it_always_did() {
        let missing = SceneGlbError::SceneMissing {
            scene: "scenes/x.gltf".into(),
            dir: "x.bake".into(),
        };
        assert_eq!(
            error_chain(&missing),
            "the scene file scenes/x.gltf that the bake x.bake was made from is missing \
             (relative paths are taken from the directory relight serve was started in)"
        );
        let changed = SceneGlbError::SceneChanged {
            scene: "x.gltf".into(),
            dir: "x.bake".into(),
            hash: "ab".into(),
            baked: "cd".into(),
        };
        assert_eq!(
            error_chain(&changed),
            "the scene file x.gltf has changed since the bake x.bake was made (content hash ab, \
             baked cd): its geometry would not match the light map"
        );
        let glb = SceneGlbError::Glb(GlbError::Mesh {
            mesh: "floor".into(),
            error: crate::glb::GlbMeshError::NoVertices,
        });
        assert_eq!(
            error_chain(&glb),
            "writing the scene geometry as glTF: mesh \"floor\": has no vertices"
        );
        let gone = SceneGlb::for_bake_dir(Path::new("/nonexistent/relight.bake"));
        let SceneGlb::Unavailable(text) = gone else {
            panic!("no bake, no geometry");
        };
        assert!(
            text.starts_with("reading the manifest of the bake /nonexistent/relight.bake: "),
            "{text}"
        );
    }

    /// The library's minimal GLB writer writes, byte for byte, what the scene generator's
    /// `SceneBuilder` wrote for the same meshes (it did, before the generators left the
    /// library).
    #[test]
    fn served_geometry_is_what_the_scene_generator_writes() {
        use relight_scenegen::{MeshData, SceneBuilder, Transform};
        for name in ["cornell", "gallery"] {
            let path =
                Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("../../scenes/{name}.gltf"));
            let scene = load_scene(&path, &SceneOverrides::default()).expect("scene loads");
            let area_lights: HashMap<u32, &str> = scene
                .lights
                .iter()
                .filter_map(|light| match light.kind {
                    LightKind::Area { mesh, .. } => Some((mesh, light.name.as_str())),
                    _ => None,
                })
                .collect();
            let mut builder = SceneBuilder::new();
            for (index, mesh) in scene.meshes.iter().enumerate() {
                let first = mesh.first_triangle as usize;
                let triangles = &scene.triangles[first..first + mesh.triangle_count as usize];
                if triangles.is_empty() {
                    continue;
                }
                let mut data = MeshData::default();
                let mut emission = Vec3::ZERO;
                let mut double_sided = false;
                for triangle in triangles {
                    let face = triangle.cross().normalize_or(Vec3::Y);
                    for k in 0..3 {
                        data.positions.push(triangle.positions[k].to_array());
                        data.normals
                            .push(triangle.normals[k].normalize_or(face).to_array());
                        data.uv0.push(triangle.atlas_uv[k].to_array());
                        data.uv1.push(triangle.atlas_uv[k].to_array());
                    }
                    let base = data.indices.len() as u32;
                    data.indices.extend([base, base + 1, base + 2]);
                    emission = emission.max(triangle.emission);
                    double_sided |= triangle.double_sided;
                }
                let [r, g, b] = mesh.albedo.map(|c| c.clamp(0.0, 1.0));
                let strength = emission.max_element();
                let material = if strength > 0.0 {
                    let factor = (emission / strength)
                        .clamp(Vec3::ZERO, Vec3::ONE)
                        .to_array();
                    builder.emissive_material(
                        &mesh.name,
                        [r, g, b, 1.0],
                        factor,
                        strength,
                        double_sided,
                    )
                } else {
                    builder.material(&mesh.name, [r, g, b, 1.0])
                };
                let mut extras = json!({ "relight_mesh": index });
                if let Some(object) = mesh.object.and_then(|o| scene.objects.get(o as usize)) {
                    extras["relight_object"] = json!(object.name);
                }
                if let Some(light) = area_lights.get(&(index as u32)) {
                    extras["relight_area_light"] = json!(light);
                }
                let id = builder.mesh(&mesh.name, &data, material);
                builder.node(&mesh.name, id, Transform::IDENTITY, Some(extras));
            }
            let generated = builder.to_glb_bytes().expect("SceneBuilder GLB");
            let served = scene_glb_bytes(&scene).expect("served GLB");
            assert!(
                served == generated,
                "{name}: the served GLB differs from SceneBuilder's"
            );
        }
    }

    #[test]
    fn cornell_geometry_has_atlas_uvs_and_node_names() {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenes/cornell.gltf");
        let scene = load_scene(&path, &SceneOverrides::default()).expect("cornell loads");
        let glb = scene_glb_bytes(&scene).expect("GLB");
        let document = gltf::Gltf::from_slice(&glb).expect("valid GLB");
        let blob = document.blob.as_deref().expect("binary chunk");
        let drawn: Vec<_> = scene
            .meshes
            .iter()
            .filter(|m| m.triangle_count > 0)
            .collect();
        assert_eq!(document.nodes().count(), drawn.len());
        for (node, mesh) in document.nodes().zip(&drawn) {
            assert_eq!(node.name(), Some(mesh.name.as_str()));
            let primitive = node
                .mesh()
                .and_then(|m| m.primitives().next())
                .expect("mesh");
            let reader = primitive.reader(|_| Some(blob));
            let uv1: Vec<[f32; 2]> = reader
                .read_tex_coords(1)
                .expect("TEXCOORD_1")
                .into_f32()
                .collect();
            let first = mesh.first_triangle as usize;
            let want: Vec<[f32; 2]> = scene.triangles[first..first + mesh.triangle_count as usize]
                .iter()
                .flat_map(|t| t.atlas_uv.map(|uv| uv.to_array()))
                .collect();
            assert_eq!(uv1, want, "{}", mesh.name);
            let object = node.extras().as_ref().map(|e| e.get().to_string());
            assert_eq!(
                object.is_some_and(|e| e.contains("relight_object")),
                mesh.object.is_some(),
                "{}",
                mesh.name
            );
        }
    }
}

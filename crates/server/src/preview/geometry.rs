//! The scene geometry the page's 3D view draws, as binary glTF: one mesh per light-mapped
//! mesh instance, named by its node name, in world space, with TEXCOORD_0 and TEXCOORD_1
//! both set to the *atlas* UV (TEXCOORD_1 already mapped by the mesh's scale and offset),
//! base colour = the mesh's albedo, and emissive meshes with their emission. Node `extras`
//! say which toggleable object (`relight_object`) and which area light
//! (`relight_area_light`) a mesh belongs to, and with several atlas pages which pages it is
//! on (`relight_pages`).

use std::collections::HashMap;

use glam::Vec3;
use serde_json::{json, Value};

use super::scene_glb_error::SceneGlbError;
use crate::glb::{glb_bytes, GlbMaterial, GlbMesh, GlbNode};
use relight_core::scene::{LightKind, Scene, SceneTriangle};

/// The scene's light-mapped meshes as a binary glTF (the module docs say its layout).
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
        let (data, emission, double_sided) = drawn_mesh(triangles);
        nodes.push(GlbNode {
            name: mesh.name.clone(),
            mesh: data,
            material: material(mesh.albedo, emission, double_sided),
            extras: node_extras(scene, index, triangles, &area_lights),
        });
    }
    glb_bytes(&nodes).map_err(SceneGlbError::Glb)
}

/// `triangles` as one mesh of their own corners (atlas UV in both sets), with their
/// brightest emission and whether any of them is double-sided.
fn drawn_mesh(triangles: &[SceneTriangle]) -> (GlbMesh, Vec3, bool) {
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
    (data, emission, double_sided)
}

/// A mesh's material in the view: its albedo (clamped, 0 if not finite), and its emission
/// as factor × strength, double-sided as its triangles where it emits.
fn material(albedo: [f32; 3], emission: Vec3, double_sided: bool) -> GlbMaterial {
    let [r, g, b] = albedo.map(|c| {
        if c.is_finite() {
            c.clamp(0.0, 1.0)
        } else {
            0.0
        }
    });
    let strength = emission.max_element();
    if strength.is_finite() && strength > 0.0 {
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
    }
}

/// Mesh `index`'s node `extras`: the mesh, its toggleable object, its area light, its pages.
fn node_extras(
    scene: &Scene,
    index: usize,
    triangles: &[SceneTriangle],
    area_lights: &HashMap<u32, &str>,
) -> Value {
    let mesh = &scene.meshes[index];
    let mut extras = json!({ "relight_mesh": index });
    if let Some(object) = mesh.object.and_then(|o| scene.objects.get(o as usize)) {
        extras["relight_object"] = json!(object.name);
    }
    if let Some(light) = area_lights.get(&(index as u32)) {
        extras["relight_area_light"] = json!(light);
    }
    // TEXCOORD_1 is the stacked atlas's UV; with pages, say which pages the mesh is on.
    let pages = scene.atlas.pages;
    if pages > 1 {
        extras["relight_pages"] = json!(pages_of(triangles, pages));
    }
    extras
}

/// The atlas pages of `pages` that `triangles` lie on, ascending (page p holds v in
/// [p/K, (p + 1)/K)).
fn pages_of(triangles: &[SceneTriangle], pages: u32) -> Vec<u32> {
    let mut on: Vec<u32> = triangles
        .iter()
        .map(|t| {
            let v = (t.atlas_uv[0].y + t.atlas_uv[1].y + t.atlas_uv[2].y) / 3.0;
            ((v * pages as f32).floor().max(0.0) as u32).min(pages - 1)
        })
        .collect();
    on.sort_unstable();
    on.dedup();
    on
}

#[cfg(test)]
mod tests {
    use std::path::Path;

    use super::*;
    use relight_core::scene::{load_scene, SceneOverrides};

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

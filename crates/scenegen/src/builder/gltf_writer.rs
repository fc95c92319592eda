//! Writing a `SceneBuilder` out, once it has passed its checks: the glTF JSON document and
//! the binary buffer it refers to, as `.gltf` with a `.bin` beside it, or as one `.glb`.

use super::lights::light_json;
use super::material::material_json;
use super::mesh::mesh_json;
use super::node::node_json;
use super::{SceneBuilder, KHR_LIGHTS_PUNCTUAL, KHR_MATERIALS_EMISSIVE_STRENGTH};
use crate::glb::{glb_bytes, uri_escape, BufferBuilder};
use anyhow::{ensure, Context, Result};
use serde_json::{json, Map, Value};
use std::path::Path;

impl SceneBuilder {
    /// The glTF JSON text and the binary buffer it refers to. `bin_uri` is written as
    /// `buffers[0].uri` (already URI-escaped); `None` leaves the uri out, as GLB wants.
    pub fn to_gltf_json(&self, bin_uri: Option<&str>) -> Result<(String, Vec<u8>)> {
        let parents = self.validate()?;
        let mut buffer = BufferBuilder::default();
        let mut accessors = Vec::new();
        let mut meshes = Vec::new();
        for mesh in &self.meshes {
            meshes.push(mesh_json(mesh, &mut buffer, &mut accessors));
        }
        let mut root = Map::new();
        root.insert(
            "asset".into(),
            json!({"version": "2.0", "generator": concat!("relight scenegen ", env!("CARGO_PKG_VERSION"))}),
        );
        let mut used = Vec::new();
        if !self.lights.is_empty() {
            used.push(KHR_LIGHTS_PUNCTUAL);
        }
        if self.materials.iter().any(|m| m.emissive_strength != 1.0) {
            used.push(KHR_MATERIALS_EMISSIVE_STRENGTH);
        }
        if !used.is_empty() {
            root.insert("extensionsUsed".into(), json!(used));
        }
        if !self.lights.is_empty() {
            let lights: Vec<Value> = self.lights.iter().map(light_json).collect();
            root.insert(
                "extensions".into(),
                json!({ KHR_LIGHTS_PUNCTUAL: { "lights": lights } }),
            );
        }
        let roots: Vec<usize> = (0..self.nodes.len())
            .filter(|&i| parents[i].is_none())
            .collect();
        let mut scene = json!({"name": "scene", "nodes": roots});
        if let Some(extras) = &self.scene_extras {
            scene["extras"] = extras.clone();
        }
        root.insert("scene".into(), json!(0));
        root.insert("scenes".into(), json!([scene]));
        root.insert(
            "nodes".into(),
            Value::Array(
                self.nodes
                    .iter()
                    .enumerate()
                    .map(|(index, node)| {
                        let children: Vec<usize> = self
                            .links
                            .iter()
                            .filter(|(parent, _)| parent.0 == index)
                            .map(|(_, child)| child.0)
                            .collect();
                        node_json(node, &children)
                    })
                    .collect::<Result<_>>()?,
            ),
        );
        root.insert(
            "materials".into(),
            Value::Array(self.materials.iter().map(material_json).collect()),
        );
        root.insert("meshes".into(), Value::Array(meshes));
        root.insert("accessors".into(), Value::Array(accessors));
        let mut buffer_json = json!({"byteLength": buffer.bytes.len()});
        if let Some(uri) = bin_uri {
            buffer_json["uri"] = json!(uri);
        }
        root.insert(
            "bufferViews".into(),
            Value::Array(std::mem::take(&mut buffer.views)),
        );
        root.insert("buffers".into(), json!([buffer_json]));
        let text = serde_json::to_string_pretty(&Value::Object(root))?;
        Ok((text, buffer.bytes))
    }

    /// Writes `path` (glTF JSON) and the buffer beside it, named like `path` with extension
    /// `.bin` and referenced by a relative URI.
    pub fn write_gltf(&self, path: impl AsRef<Path>) -> Result<()> {
        let path = path.as_ref();
        let bin_path = path.with_extension("bin");
        ensure!(
            bin_path != path,
            "{} would be overwritten by its own buffer",
            path.display()
        );
        let bin_name = bin_path
            .file_name()
            .and_then(|name| name.to_str())
            .with_context(|| format!("{} has no file name usable as a URI", bin_path.display()))?;
        let (json, bin) = self.to_gltf_json(Some(&uri_escape(bin_name)))?;
        std::fs::write(path, json).with_context(|| format!("writing {}", path.display()))?;
        std::fs::write(&bin_path, bin)
            .with_context(|| format!("writing {}", bin_path.display()))?;
        Ok(())
    }

    /// The scene as the bytes of one binary glTF file, in memory.
    pub fn to_glb_bytes(&self) -> Result<Vec<u8>> {
        let (json, bin) = self.to_gltf_json(None)?;
        Ok(glb_bytes(&json, &bin))
    }

    /// Writes the scene as one binary glTF file.
    pub fn write_glb(&self, path: impl AsRef<Path>) -> Result<()> {
        let path = path.as_ref();
        std::fs::write(path, self.to_glb_bytes()?)
            .with_context(|| format!("writing {}", path.display()))
    }
}

#[cfg(test)]
mod tests {
    use super::super::{DirectionalLight, PointLight, SpotLight};
    use super::*;
    use crate::shapes::{box_mesh, quad};
    use crate::test_support::ParsedScene;
    use crate::transform::Transform;

    fn small_scene() -> SceneBuilder {
        let mut scene = SceneBuilder::new();
        scene.scene_extras(json!({"relight_atlas_size": 64}));
        let grey = scene.material("grey", [0.5, 0.5, 0.5, 1.0]);
        let glow = scene.emissive_material("glow", [1.0; 4], [1.0, 0.5, 0.25], 40.0, true);
        let cube = scene.mesh("cube", &box_mesh([1.0, 2.0, 3.0]), grey);
        let panel = scene.mesh("panel", &quad(1.0, 1.0), glow);
        let group = scene.group(
            "group",
            Transform::at([1.0, 0.0, 0.0]).scaled([2.0; 3]),
            None,
        );
        let cube = scene.node(
            "cube",
            cube,
            Transform::at([0.0, 1.0, 0.0]).rotated_y(0.5),
            Some(json!({"relight_toggleable": true})),
        );
        scene.child_of(group, cube);
        scene.node("panel", panel, Transform::at([0.0, 3.0, 0.0]), None);
        let light = PointLight {
            color: [1.0; 3],
            intensity_cd: 100.0,
            range: Some(10.0),
            position: [0.0, 2.0, 0.0],
        };
        scene.point_light("bulb", &light, None);
        let spot = SpotLight {
            color: [1.0; 3],
            intensity_cd: 50.0,
            range: None,
            position: [0.0, 4.0, 0.0],
            direction: [0.0, -1.0, 0.0],
            inner_cone: 0.2,
            outer_cone: 0.4,
        };
        scene.spot_light("spot", &spot, None);
        let sun = DirectionalLight {
            color: [1.0; 3],
            illuminance_lux: 1000.0,
            direction: [0.0, 0.0, 1.0],
        };
        scene.directional_light("sun", &sun, Some(json!({"relight_static": true})));
        scene
    }

    #[test]
    fn gltf_json_has_the_expected_structure() {
        let scene = small_scene();
        let parsed = ParsedScene::new(&scene);
        let json = &parsed.json;
        assert_eq!(json["asset"]["version"], "2.0");
        assert_eq!(json["scene"], 0);
        assert_eq!(json["scenes"][0]["extras"]["relight_atlas_size"], 64);
        // Roots: the group, the panel and the three lights; the cube hangs under the group.
        assert_eq!(json["scenes"][0]["nodes"], json!([0, 2, 3, 4, 5]));
        assert_eq!(json["nodes"][0]["children"], json!([1]));
        assert_eq!(json["nodes"][1]["extras"]["relight_toggleable"], true);
        assert_eq!(json["nodes"][5]["extras"]["relight_static"], true);
        let used = json["extensionsUsed"].as_array().expect("extensionsUsed");
        assert!(used.contains(&json!(KHR_LIGHTS_PUNCTUAL)));
        assert!(used.contains(&json!(KHR_MATERIALS_EMISSIVE_STRENGTH)));
        assert!(json.get("extensionsRequired").is_none());

        let lights = json["extensions"][KHR_LIGHTS_PUNCTUAL]["lights"]
            .as_array()
            .expect("lights");
        assert_eq!(lights.len(), 3);
        assert_eq!(lights[0]["type"], "point");
        assert_eq!(lights[0]["range"], 10.0);
        assert_eq!(lights[1]["type"], "spot");
        assert_eq!(lights[1]["spot"]["outerConeAngle"], 0.4);
        assert!(lights[1].get("range").is_none());
        assert_eq!(lights[2]["type"], "directional");
        assert_eq!(lights[2]["intensity"], 1000.0);
        let (_, _, down) = parsed.light("spot");
        assert!(down.distance(glam::Vec3::NEG_Y) < 1e-5);
        let (_, _, sun) = parsed.light("sun");
        assert!(sun.distance(glam::Vec3::Z) < 1e-5);

        let glow = &json["materials"][1];
        assert_eq!(glow["emissiveFactor"], json!([1.0, 0.5, 0.25]));
        assert_eq!(
            glow["extensions"][KHR_MATERIALS_EMISSIVE_STRENGTH]["emissiveStrength"],
            40.0
        );
        assert_eq!(glow["doubleSided"], true);
        let grey = &json["materials"][0];
        assert!(grey.get("emissiveFactor").is_none() && grey.get("extensions").is_none());
        assert!(grey.get("doubleSided").is_none());

        let world = parsed.node("cube").world.transform_point3(glam::Vec3::ZERO);
        assert!(
            world.distance(glam::Vec3::new(1.0, 2.0, 0.0)) < 1e-5,
            "{world:?}"
        );
    }

    #[test]
    fn accessors_describe_the_buffer() {
        let scene = small_scene();
        let parsed = ParsedScene::new(&scene);
        let json = &parsed.json;
        assert_eq!(
            json["buffers"][0]["byteLength"].as_u64(),
            Some(parsed.bin.len() as u64)
        );
        assert_eq!(json["buffers"][0]["uri"], "scene.bin");
        for view in json["bufferViews"].as_array().expect("views") {
            let offset = view["byteOffset"].as_u64().expect("offset");
            let length = view["byteLength"].as_u64().expect("length");
            assert_eq!(offset % 4, 0);
            assert!(offset + length <= parsed.bin.len() as u64);
        }
        let primitive = &json["meshes"][0]["primitives"][0];
        let attributes = primitive["attributes"].as_object().expect("attributes");
        for name in ["POSITION", "NORMAL", "TEXCOORD_0", "TEXCOORD_1"] {
            let accessor = &json["accessors"][attributes[name].as_u64().expect("index") as usize];
            assert_eq!(accessor["count"], 24, "{name}");
        }
        let indices = &json["accessors"][primitive["indices"].as_u64().expect("indices") as usize];
        assert_eq!(indices["count"], 36);
        assert_eq!(indices["componentType"], 5125);
        let position = parsed.position_accessor(0);
        assert_eq!(position["min"], json!([-0.5, -1.0, -1.5]));
        assert_eq!(position["max"], json!([0.5, 1.0, 1.5]));
        // The data read back from the buffer matches the mesh and the stated min/max.
        let index = attributes["POSITION"].as_u64().expect("index") as usize;
        let data = parsed.accessor_f32(index);
        let want: Vec<f32> = box_mesh([1.0, 2.0, 3.0])
            .positions
            .into_iter()
            .flatten()
            .collect();
        assert_eq!(data, want);
        let uv1 = parsed.accessor_f32(attributes["TEXCOORD_1"].as_u64().expect("index") as usize);
        assert!(uv1.iter().all(|v| (0.0..=1.0).contains(v)));
    }

    #[test]
    fn written_files_parse_with_the_gltf_crate() {
        let dir = tempfile::tempdir().expect("tempdir");
        let scene = small_scene();
        let gltf_path = dir.path().join("my scene.gltf");
        scene.write_gltf(&gltf_path).expect("write gltf");
        let text = std::fs::read(&gltf_path).expect("read gltf");
        let bin = std::fs::read(dir.path().join("my scene.bin")).expect("read bin");
        let json: Value = serde_json::from_slice(&text).expect("JSON");
        assert_eq!(json["buffers"][0]["uri"], "my%20scene.bin");
        assert_eq!(
            json["buffers"][0]["byteLength"].as_u64(),
            Some(bin.len() as u64)
        );
        let document = gltf::Gltf::from_slice(&text).expect("gltf crate accepts the .gltf");
        assert_eq!(document.meshes().count(), 2);
        assert_eq!(document.lights().map(|l| l.count()), Some(3));
        let emissive = document.materials().nth(1).expect("material");
        assert_eq!(emissive.emissive_strength(), Some(40.0));

        let glb_path = dir.path().join("scene.glb");
        scene.write_glb(&glb_path).expect("write glb");
        let glb = std::fs::read(&glb_path).expect("read glb");
        let word = |at: usize| u32::from_le_bytes(glb[at..at + 4].try_into().expect("4 bytes"));
        assert_eq!(&glb[0..4], b"glTF");
        assert_eq!(word(4), 2);
        assert_eq!(word(8) as usize, glb.len());
        let json_len = word(12) as usize;
        assert_eq!(json_len % 4, 0);
        assert_eq!(&glb[16..20], b"JSON");
        let bin_at = 20 + json_len;
        let bin_len = word(bin_at) as usize;
        assert_eq!(bin_len % 4, 0);
        assert_eq!(&glb[bin_at + 4..bin_at + 8], b"BIN\0");
        assert_eq!(bin_at + 8 + bin_len, glb.len());
        assert_eq!(&glb[bin_at + 8..], &bin[..]);
        let json: Value = serde_json::from_slice(&glb[20..bin_at]).expect("GLB JSON");
        assert!(json["buffers"][0].get("uri").is_none());
        let document = gltf::Gltf::from_slice(&glb).expect("gltf crate accepts the .glb");
        assert_eq!(document.blob.as_ref().map(|b| b.len()), Some(bin.len()));
    }

    #[test]
    fn strength_one_needs_no_extension_and_uv1_may_be_left_out() {
        let mut scene = SceneBuilder::new();
        let glow = scene.emissive_material("glow", [1.0; 4], [1.0; 3], 1.0, false);
        let mut mesh = quad(1.0, 1.0);
        mesh.uv1.clear();
        let mesh = scene.mesh("no_lightmap_uv", &mesh, glow);
        scene.node("plain", mesh, Transform::IDENTITY, None);
        let (text, _) = scene.to_gltf_json(None).expect("valid");
        let json: Value = serde_json::from_str(&text).expect("JSON");
        assert!(json.get("extensionsUsed").is_none());
        assert!(json["materials"][0].get("extensions").is_none());
        let attributes = &json["meshes"][0]["primitives"][0]["attributes"];
        assert!(attributes.get("TEXCOORD_0").is_some());
        assert!(attributes.get("TEXCOORD_1").is_none());
        gltf::Gltf::from_slice(text.as_bytes()).expect("still valid glTF");
    }
}

//! Compressed geometry, decoded in-process: Draco (`KHR_draco_mesh_compression`) and meshopt
//! (`EXT_meshopt_compression`, `KHR_meshopt_compression`) files made from the Cornell box by
//! the real encoders (glTF Transform, gltfpack: `tests/data/compressed/make.sh`) load to the
//! same scene, bit for bit, as the reference decoders' uncompressed output (Google's Draco
//! decoder, meshoptimizer's, through glTF Transform); they bake to the same light map; a
//! damaged stream is refused naming the view or primitive; and `relight unwrap` writes a
//! file without the compression that loads to the same triangles.

use std::path::{Path, PathBuf};

use relight_core::scene::{load_scene, Scene, SceneError, SceneOverrides};
use serde_json::Value;

use crate::support;

fn fixture(name: &str) -> PathBuf {
    support::repo_path("tests/data/compressed").join(name)
}

fn load(path: &Path) -> Scene {
    load_scene(path, &SceneOverrides::default())
        .unwrap_or_else(|e| panic!("loading {}: {e}", path.display()))
}

/// Same meshes, triangles (positions, normals, atlas UVs bit for bit), lights and objects.
fn assert_same_scene(what: &str, a: &Scene, b: &Scene) {
    let names = |s: &Scene| s.meshes.iter().map(|m| m.name.clone()).collect::<Vec<_>>();
    assert_eq!(names(a), names(b), "{what}: meshes");
    assert_eq!(
        a.triangles.len(),
        b.triangles.len(),
        "{what}: triangle count"
    );
    for (i, (x, y)) in a.triangles.iter().zip(&b.triangles).enumerate() {
        assert_eq!(x.positions, y.positions, "{what}: triangle {i} positions");
        assert_eq!(x.normals, y.normals, "{what}: triangle {i} normals");
        assert_eq!(x.atlas_uv, y.atlas_uv, "{what}: triangle {i} atlas UVs");
        assert_eq!(x.mesh, y.mesh, "{what}: triangle {i} mesh");
    }
    assert_eq!(
        format!("{:?}", a.lights),
        format!("{:?}", b.lights),
        "{what}: lights"
    );
    assert_eq!(
        format!("{:?}", a.objects),
        format!("{:?}", b.objects),
        "{what}: objects"
    );
}

/// The file's required extensions (a .glb's JSON chunk).
fn required(path: &Path) -> Vec<String> {
    let bytes = std::fs::read(path).expect("read");
    let glb = gltf::binary::Glb::from_slice(&bytes).expect("GLB");
    let json: Value = serde_json::from_slice(&glb.json).expect("JSON");
    json["extensionsRequired"]
        .as_array()
        .into_iter()
        .flatten()
        .filter_map(|e| e.as_str().map(str::to_string))
        .collect()
}

#[test]
fn compressed_files_load_to_the_reference_decoders_scene_bit_for_bit() {
    let cornell = load(&support::repo_path("scenes/cornell.gltf"));
    for (name, extension) in [
        ("draco", "KHR_draco_mesh_compression"),
        ("meshopt", "EXT_meshopt_compression"),
        ("gltfpack-ext", "EXT_meshopt_compression"),
    ] {
        let compressed_path = fixture(&format!("cornell.{name}.glb"));
        let reference_path = fixture(&format!("cornell.{name}.decoded.glb"));
        assert!(
            required(&compressed_path).iter().any(|e| e == extension),
            "{name} requires {extension}"
        );
        assert!(
            !required(&reference_path).iter().any(|e| e == extension),
            "{name}'s reference decode is uncompressed"
        );
        let compressed = load(&compressed_path);
        let reference = load(&reference_path);
        assert_same_scene(name, &compressed, &reference);
        let decoded_note = compressed
            .report
            .notes
            .iter()
            .any(|n| n.contains("decoded"));
        assert!(decoded_note, "{name}: {:?}", compressed.report.notes);
        // The encoders kept the scene: the same meshes, lights and toggleable objects.
        assert_eq!(compressed.meshes.len(), cornell.meshes.len(), "{name}");
        assert_eq!(compressed.lights.len(), cornell.lights.len(), "{name}");
        assert_eq!(compressed.objects.len(), cornell.objects.len(), "{name}");
    }
    // KHR_meshopt_compression (gltfpack's KHR output) is the same geometry as its EXT twin.
    let khr_path = fixture("cornell.gltfpack-khr.glb");
    assert!(required(&khr_path)
        .iter()
        .any(|e| e == "KHR_meshopt_compression"));
    assert_same_scene(
        "KHR against EXT",
        &load(&khr_path),
        &load(&fixture("cornell.gltfpack-ext.glb")),
    );
}

#[test]
fn a_draco_file_bakes_to_the_light_map_of_its_reference_decode() {
    let dir = tempfile::tempdir().expect("tempdir");
    let compose = |scene: &Path, name: &str| -> Vec<u8> {
        let bake = dir.path().join(format!("{name}.bake"));
        let exr = dir.path().join(format!("{name}.exr"));
        let (bake, exr) = (bake.to_str().expect("utf-8"), exr.to_str().expect("utf-8"));
        let scene = scene.to_str().expect("utf-8");
        for args in [
            vec![
                "bake",
                scene,
                "-o",
                bake,
                "--atlas-size",
                "64",
                "--bounces",
                "1",
            ],
            vec!["compose", bake, "-o", exr],
        ] {
            let output = support::run_relight(&args);
            assert!(
                output.status.success(),
                "relight {args:?}:\n{}",
                String::from_utf8_lossy(&output.stderr)
            );
        }
        std::fs::read(exr).expect("composed EXR")
    };
    let compressed = compose(&fixture("cornell.draco.glb"), "draco");
    let reference = compose(&fixture("cornell.draco.decoded.glb"), "reference");
    assert!(compressed == reference, "the light maps differ");
}

/// A fixture's JSON and binary chunk, to damage.
fn parts(name: &str) -> (Value, Vec<u8>) {
    let bytes = std::fs::read(fixture(name)).expect("read");
    let glb = gltf::binary::Glb::from_slice(&bytes).expect("GLB");
    (
        serde_json::from_slice(&glb.json).expect("JSON"),
        glb.bin.map(|b| b.into_owned()).unwrap_or_default(),
    )
}

#[test]
fn damaged_streams_are_refused_naming_the_view_or_the_primitive() {
    let dir = tempfile::tempdir().expect("tempdir");
    let refuse = |name: &str, json: &Value, bin: &[u8]| -> SceneError {
        let path = dir.path().join(name);
        let text = serde_json::to_string(json).expect("JSON");
        std::fs::write(
            &path,
            relight_core::scene::glb::container(&text, bin).expect("GLB"),
        )
        .expect("write");
        match load_scene(&path, &SceneOverrides::default()) {
            Ok(_) => panic!("{name} loaded"),
            Err(e) => e,
        }
    };
    // Draco: every byte of the first primitive's stream after its header overwritten.
    let (json, mut bin) = parts("cornell.draco.glb");
    let view = json["meshes"][0]["primitives"][0]["extensions"]["KHR_draco_mesh_compression"]
        ["bufferView"]
        .as_u64()
        .expect("view") as usize;
    let offset = json["bufferViews"][view]["byteOffset"]
        .as_u64()
        .unwrap_or(0) as usize;
    let length = json["bufferViews"][view]["byteLength"]
        .as_u64()
        .expect("length") as usize;
    for byte in &mut bin[offset + 8..offset + length] {
        *byte = 0xff;
    }
    let error = refuse("draco.glb", &json, &bin);
    let text = error.to_string();
    assert!(
        matches!(error, SceneError::BadDracoPrimitive { .. }) && text.contains("room_floor"),
        "{text}"
    );

    // meshopt: a vertex stream cut to half its length.
    let (mut json, bin) = parts("cornell.meshopt.glb");
    let (index, _) = json["bufferViews"]
        .as_array()
        .expect("views")
        .iter()
        .enumerate()
        .find(|(_, v)| v["extensions"]["EXT_meshopt_compression"]["mode"] == "ATTRIBUTES")
        .expect("an attribute view");
    let ext = &mut json["bufferViews"][index]["extensions"]["EXT_meshopt_compression"];
    let length = ext["byteLength"].as_u64().expect("length");
    ext["byteLength"] = (length / 2).into();
    let error = refuse("meshopt.glb", &json, &bin);
    let text = error.to_string();
    assert!(
        matches!(error, SceneError::BadCompressedView { view, .. } if view == index),
        "{text}"
    );
    // A fallback buffer claiming more than a scene may hold is refused before allocating.
    let (mut json, bin) = parts("cornell.meshopt.glb");
    let fallback = json["buffers"]
        .as_array()
        .expect("buffers")
        .iter()
        .position(|b| b["extensions"]["EXT_meshopt_compression"]["fallback"] == true)
        .expect("a fallback buffer");
    json["buffers"][fallback]["byteLength"] = (8u64 << 30).into();
    let text = refuse("huge.glb", &json, &bin).to_string();
    assert!(text.contains("fallback") && text.contains("MiB"), "{text}");
}

#[test]
fn unwrapping_a_compressed_file_writes_it_uncompressed() {
    let dir = tempfile::tempdir().expect("tempdir");
    for name in ["draco", "meshopt"] {
        let input = fixture(&format!("cornell.{name}.glb"));
        let output = dir.path().join(format!("{name}.unwrapped.glb"));
        let run = support::run_relight([
            "unwrap".as_ref(),
            input.as_os_str(),
            "-o".as_ref(),
            output.as_os_str(),
            "--uv".as_ref(),
            "texcoord1".as_ref(),
        ]);
        assert!(
            run.status.success(),
            "relight unwrap {name}:\n{}",
            String::from_utf8_lossy(&run.stderr)
        );
        let kept = required(&output);
        assert!(
            !kept
                .iter()
                .any(|e| e.contains("draco") || e.contains("meshopt")),
            "{name}: {kept:?}"
        );
        let before = load(&input);
        let after = load(&output);
        let decoded_again = after.report.notes.iter().find(|n| n.contains("decoded"));
        assert!(decoded_again.is_none(), "{name}: {decoded_again:?}");
        assert_eq!(before.triangles.len(), after.triangles.len(), "{name}");
        for (i, (a, b)) in before.triangles.iter().zip(&after.triangles).enumerate() {
            assert_eq!(a.positions, b.positions, "{name}: triangle {i}");
        }
    }
}

//! What an unwrap shows outside the bake: the served `/api/scene.glb` carries the generated
//! UVs, and `relight bake` names the meshes it unwrapped (or, with `--uv texcoord1`, refuses
//! them by name).

use relight_core::bake::BakeOptions;
use relight_core::scene::{load_scene, SceneOverrides, UvSource};

use crate::support;

use super::shapes_scene;

/// `/api/scene.glb` is built from the scene loaded with the bake's recorded overrides, so it
/// carries the generated UVs: TEXCOORD_1 of every served mesh is its triangles' atlas UVs.
#[test]
fn served_scene_glb_carries_the_generated_uvs() {
    let (dir, path) = shapes_scene(true);
    let overrides = SceneOverrides {
        atlas_size: Some(128),
        tile_size: Some(32),
        uv: Some(UvSource::Auto),
        ..Default::default()
    };
    let scene = load_scene(&path, &overrides).expect("loads");
    let out = dir.path().join("bake");
    let options = BakeOptions {
        subsamples: 1,
        bounces: 0,
        ..BakeOptions::default()
    };
    relight_core::store::reuse::bake_into(&path, &scene, &overrides, &options, &out, &|_| {})
        .expect("bakes");
    let relight_server::SceneGlb::Ready(bytes) = relight_server::SceneGlb::for_bake_dir(&out)
    else {
        panic!("no scene.glb");
    };
    let glb = gltf::Gltf::from_slice(&bytes).expect("a GLB");
    let blob = glb.blob.clone();
    let document = glb.document;
    let mut served = 0;
    for node in document.nodes() {
        let (Some(mesh), Some(name)) = (node.mesh(), node.name()) else {
            continue;
        };
        let ours = scene
            .meshes
            .iter()
            .find(|m| m.name == name)
            .expect("a mesh");
        let first = ours.first_triangle as usize;
        let want: Vec<[f32; 2]> = scene.triangles[first..first + ours.triangle_count as usize]
            .iter()
            .flat_map(|t| t.atlas_uv.map(|uv| uv.to_array()))
            .collect();
        for primitive in mesh.primitives() {
            let reader = primitive.reader(|_| blob.as_deref());
            let uv1: Vec<[f32; 2]> = reader
                .read_tex_coords(1)
                .expect("TEXCOORD_1")
                .into_f32()
                .collect();
            assert_eq!(uv1, want, "{name}");
        }
        served += 1;
    }
    assert_eq!(served, scene.meshes.len());
}

/// `relight bake` on a file without TEXCOORD_1: the summary names the unwrapped meshes;
/// `--uv texcoord1` refuses it naming every mesh, and writes nothing.
#[test]
fn bake_command_says_which_meshes_were_unwrapped() {
    let (dir, path) = shapes_scene(true);
    let run = |extra: &[&str], out: &str| {
        let out = dir.path().join(out);
        let mut args = vec![
            "bake".to_string(),
            path.to_string_lossy().into_owned(),
            "-o".to_string(),
            out.to_string_lossy().into_owned(),
        ];
        args.extend(
            ["--atlas-size", "128", "--subsamples", "1", "--bounces", "0"]
                .iter()
                .chain(extra)
                .map(|a| a.to_string()),
        );
        (support::run_relight(&args), out)
    };
    let (output, _) = run(&[], "default.bake");
    let stdout = String::from_utf8_lossy(&output.stdout);
    assert!(
        output.status.success(),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
    assert!(
        stdout.contains("light-map UVs generated")
            && stdout.contains("mesh 'ball' (node 'ball')")
            && !stdout.contains("mesh 'floor'"),
        "{stdout}"
    );
    let (output, out) = run(&["--uv", "texcoord1"], "refused.bake");
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(!output.status.success());
    for mesh in ["box", "ball", "slab"] {
        assert!(
            stderr.contains(&format!("mesh '{mesh}' (node '{mesh}')")),
            "{stderr}"
        );
    }
    assert!(!out.exists(), "a refused bake writes nothing");
    let (output, _) = run(&["--uv", "lscm"], "bad.bake");
    assert!(String::from_utf8_lossy(&output.stderr).contains("expected 'auto' or 'texcoord1'"));
}

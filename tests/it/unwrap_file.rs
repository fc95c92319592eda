//! `relight unwrap SCENE -o OUT`, run as the real binary: a generated scene without
//! TEXCOORD_1 (a floor, a textured box with vertex colours, one mesh shown by two nodes, one
//! of them mirrored) written back with TEXCOORD_1 loads with `--uv texcoord1` to the same
//! triangles, normals, materials and atlas UVs as the in-memory unwrap of the input, with no
//! texel claimed twice, bakes to the same light map bit for bit, and passes the Khronos glTF validator
//! as .glb and .gltf. Sparse accessors come out dense; GPU instancing, a missing output
//! folder, a file that is not glTF and an output that is the input are refused, leaving
//! nothing behind.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use crate::support::{self, handmade};

use relight_core::bake::BakeOptions;
use relight_core::cache::Model;
use relight_core::scene::{load_scene, Scene, SceneOverrides, UvLayout, UvSource};
use relight_core::state::LightingState;
use relight_scenegen::{box_mesh, quad, PointLight, SceneBuilder, Transform};
use serde_json::{json, Value};

/// The vertex colour the test gives a box vertex at `p` (RGBA8, normalized): a function of
/// the position, so it can be checked after the vertices are re-gathered.
fn colour_at(p: [f32; 3]) -> [u8; 4] {
    let c = |v: f32| ((v + 1.0) * 100.0).round().clamp(0.0, 255.0) as u8;
    [c(p[0]), c(p[1]), c(p[2]), 255]
}

/// A floor and a box mesh shown by two nodes ("box_a", and "box_b" mirrored in x), a bulb;
/// no TEXCOORD_1. The box's material has a 2 × 2 PNG base colour texture (TEXCOORD_0, a file
/// beside the scene) and the box has COLOR_0 (normalized u8 VEC4, added to the buffer here).
fn scene_without_uv1(dir: &Path) -> PathBuf {
    let path = generated_scene(dir);
    write_the_checker_png(dir);

    let mut gltf: Value =
        serde_json::from_slice(&std::fs::read(&path).expect("read")).expect("json");
    let box_mesh_index = texture_and_mirror_the_box(&mut gltf);
    add_box_colours(dir, &mut gltf, &box_mesh_index);
    gltf["extras"] = json!({ "kept": "as is" });
    std::fs::write(&path, serde_json::to_vec_pretty(&gltf).expect("json")).expect("write gltf");
    path
}

/// The generated part of `scene_without_uv1`: floor, box (node "box_a"), ball and bulb,
/// written as input.gltf (and input.bin) in `dir`.
fn generated_scene(dir: &Path) -> PathBuf {
    let mut builder = SceneBuilder::new();
    let grey = builder.material("grey", [0.6, 0.6, 0.6, 1.0]);
    let textured = builder.material("checker", [1.0, 1.0, 1.0, 1.0]);
    let mut floor = quad(4.0, 4.0);
    floor.uv1.clear();
    let floor = builder.mesh("floor", &floor, grey);
    builder.node("floor", floor, Transform::IDENTITY, None);
    let mut cube = box_mesh([0.6, 0.6, 0.6]);
    cube.uv1.clear();
    let cube = builder.mesh("box", &cube, textured);
    builder.node("box_a", cube, Transform::at([-0.8, 0.3, 0.0]), None);
    // A smooth sphere: vertices shared across every chart seam, so the unwrap splits them.
    let ball = builder.mesh("ball", &support::uv_sphere(0.3, 10, 16), grey);
    builder.node("ball", ball, Transform::at([0.9, 0.4, -0.9]), None);
    builder.point_light(
        "bulb",
        &PointLight {
            color: [1.0; 3],
            intensity_cd: 30.0,
            range: None,
            position: [0.3, 2.0, 0.5],
        },
        None,
    );
    let path = dir.join("input.gltf");
    builder.write_gltf(&path).expect("write scene");
    path
}

/// checker.png: the 2 × 2 base colour texture beside the scene.
fn write_the_checker_png(dir: &Path) {
    let mut png = Vec::new();
    image::ImageEncoder::write_image(
        image::codecs::png::PngEncoder::new(&mut png),
        &[255, 0, 0, 255, 255, 255, 255, 255, 255, 0, 0, 255],
        2,
        2,
        image::ExtendedColorType::Rgb8,
    )
    .expect("encode png");
    std::fs::write(dir.join("checker.png"), png).expect("write png");
}

/// The checker texture on the box's material, and the box shown a second time ("box_b"),
/// mirrored: one mesh, two nodes. Returns the box's mesh index.
fn texture_and_mirror_the_box(gltf: &mut Value) -> Value {
    gltf["images"] = json!([{ "uri": "checker.png" }]);
    gltf["textures"] = json!([{ "source": 0 }]);
    for material in gltf["materials"].as_array_mut().expect("materials") {
        if material["name"] == "checker" {
            material["pbrMetallicRoughness"]["baseColorTexture"] = json!({ "index": 0 });
        }
    }
    // The box shown a second time, mirrored: one mesh, two nodes.
    let box_mesh_index = gltf["nodes"]
        .as_array()
        .and_then(|nodes| nodes.iter().find(|n| n["name"] == "box_a"))
        .map(|n| n["mesh"].clone())
        .expect("box_a");
    let nodes = gltf["nodes"].as_array_mut().expect("nodes");
    nodes.push(json!({
        "name": "box_b", "mesh": box_mesh_index,
        "translation": [0.9, 0.3, 0.2], "scale": [-1.0, 1.0, 1.0],
    }));
    let box_b = nodes.len() - 1;
    gltf["scenes"][0]["nodes"]
        .as_array_mut()
        .expect("roots")
        .push(json!(box_b));
    box_mesh_index
}

/// COLOR_0 for the box (`colour_at` of each position), appended to input.bin.
fn add_box_colours(dir: &Path, gltf: &mut Value, box_mesh_index: &Value) {
    let bin_path = dir.join("input.bin");
    let mut bin = std::fs::read(&bin_path).expect("bin");
    let primitive =
        &gltf["meshes"][box_mesh_index.as_u64().expect("index") as usize]["primitives"][0];
    let position = primitive["attributes"]["POSITION"]
        .as_u64()
        .expect("POSITION") as usize;
    let count = gltf["accessors"][position]["count"]
        .as_u64()
        .expect("count") as usize;
    let view = gltf["accessors"][position]["bufferView"]
        .as_u64()
        .expect("view") as usize;
    let start = gltf["bufferViews"][view]["byteOffset"]
        .as_u64()
        .unwrap_or(0) as usize;
    let positions: Vec<[f32; 3]> = (0..count)
        .map(|i| {
            std::array::from_fn(|k| {
                let at = start + i * 12 + k * 4;
                f32::from_le_bytes(bin[at..at + 4].try_into().expect("4 bytes"))
            })
        })
        .collect();
    while !bin.len().is_multiple_of(4) {
        bin.push(0);
    }
    let offset = bin.len();
    for p in &positions {
        bin.extend_from_slice(&colour_at(*p));
    }
    std::fs::write(&bin_path, &bin).expect("write bin");
    gltf["buffers"][0]["byteLength"] = json!(bin.len());
    let views = gltf["bufferViews"].as_array_mut().expect("views");
    views.push(
        json!({ "buffer": 0, "byteOffset": offset, "byteLength": count * 4, "target": 34962 }),
    );
    let colour_view = views.len() - 1;
    let accessors = gltf["accessors"].as_array_mut().expect("accessors");
    accessors.push(json!({
        "bufferView": colour_view, "componentType": handmade::U8, "normalized": true,
        "count": count, "type": "VEC4",
    }));
    let colour = accessors.len() - 1;
    gltf["meshes"][box_mesh_index.as_u64().expect("index") as usize]["primitives"][0]
        ["attributes"]["COLOR_0"] = json!(colour);
}

/// `relight unwrap` with `args` after the command.
fn unwrap_command(args: &[&std::ffi::OsStr]) -> Output {
    support::run_relight(std::iter::once("unwrap".as_ref()).chain(args.iter().copied()))
}

fn unwrap_to(input: &Path, output: &Path, extra: &[&str]) -> Output {
    let mut args = vec![input.as_os_str(), "-o".as_ref(), output.as_os_str()];
    args.extend(extra.iter().map(|a| std::ffi::OsStr::new(*a)));
    unwrap_command(&args)
}

fn assert_success(output: &Output) {
    assert!(
        output.status.success(),
        "relight unwrap failed:\n{}{}",
        String::from_utf8_lossy(&output.stdout),
        String::from_utf8_lossy(&output.stderr)
    );
}

fn load_with(path: &Path, overrides: SceneOverrides) -> Scene {
    load_scene(path, &overrides).unwrap_or_else(|e| panic!("loading {}: {e}", path.display()))
}

fn sized(atlas: u32) -> SceneOverrides {
    SceneOverrides {
        atlas_size: Some(atlas),
        tile_size: Some(32),
        ..Default::default()
    }
}

/// The file's JSON (a .glb's JSON chunk, or a .gltf).
fn json_of(path: &Path) -> Value {
    let bytes = std::fs::read(path).expect("read output");
    let text = if bytes.starts_with(b"glTF") {
        gltf::binary::Glb::from_slice(&bytes)
            .expect("GLB")
            .json
            .into_owned()
    } else {
        bytes
    };
    serde_json::from_slice(&text).expect("JSON")
}

/// Same triangles (positions and normals bit for bit), meshes, materials and atlas UVs.
fn assert_same_scene(input: &Scene, output: &Scene) {
    assert_eq!(input.triangles.len(), output.triangles.len());
    for (i, (a, b)) in input.triangles.iter().zip(&output.triangles).enumerate() {
        assert_eq!(a.positions, b.positions, "triangle {i}");
        assert_eq!(a.normals, b.normals, "triangle {i}");
        assert_eq!(a.atlas_uv, b.atlas_uv, "triangle {i}");
        assert_eq!(
            (a.mesh, a.emission, a.double_sided),
            (b.mesh, b.emission, b.double_sided)
        );
        let surface = |scene: &Scene, t: &relight_core::scene::SceneTriangle| {
            t.surface.map(|s| scene.surfaces[s as usize].uv)
        };
        assert_eq!(
            surface(input, a),
            surface(output, b),
            "texture UVs of triangle {i}"
        );
    }
    let names = |s: &Scene| {
        s.meshes
            .iter()
            .map(|m| (m.name.clone(), m.albedo, m.area))
            .collect::<Vec<_>>()
    };
    assert_eq!(names(input), names(output));
    assert_eq!(input.materials.len(), output.materials.len());
    assert_eq!(input.atlas, output.atlas);
}

#[test]
fn unwrapped_file_loads_with_its_own_texcoord1_as_the_unwrap_and_bakes_the_same() {
    let dir = support::temp_dir();
    let input = scene_without_uv1(dir.path());
    let output = dir.path().join("out").join("scene.lightmap.glb");
    std::fs::create_dir(output.parent().expect("folder")).expect("mkdir");
    let run = unwrap_to(
        &input,
        &output,
        &["--atlas-size", "128", "--tile-size", "32"],
    );
    assert_success(&run);
    let stdout = String::from_utf8_lossy(&run.stdout);
    println!("{stdout}");
    assert!(stdout.contains("1 meshes copied"), "{stdout}");

    let unwrapped = load_with(&input, sized(128));
    assert!(unwrapped.report.uv_layout.starts_with("Unwrapped"));
    let texcoord1 = load_with(
        &output,
        SceneOverrides {
            uv: Some(UvSource::Texcoord1),
            uv_layout: Some(UvLayout::SharedAtlas),
            ..sized(128)
        },
    );
    assert_same_scene(&unwrapped, &texcoord1);
    // With no options at all, the file's marks give the same atlas and layout.
    let plain = load_with(&output, SceneOverrides::default());
    assert_same_scene(&unwrapped, &plain);
    assert!(
        plain.report.uv_layout.contains("relight_uv_layout"),
        "{}",
        plain.report.uv_layout
    );
    assert_eq!(
        support::texels_claimed_twice(&plain),
        0,
        "texels claimed twice"
    );
    let names: Vec<&str> = plain.meshes.iter().map(|m| m.name.as_str()).collect();
    assert_eq!(names, ["floor", "box_a", "ball", "box_b"]);
    check_everything_else_is_kept(&input, &output);
    check_colours_follow_their_vertices(&output);
    check_the_same_light_map(&unwrapped, &plain);
}

/// Everything else kept; the shared mesh now one per node, each with its TEXCOORD_1; the
/// sphere split at its seams; the image embedded; the atlas size marked.
fn check_everything_else_is_kept(input: &Path, output: &Path) {
    let (before, after) = (json_of(input), json_of(output));
    for key in [
        "materials",
        "textures",
        "samplers",
        "extras",
        "extensions",
        "asset",
    ] {
        assert_eq!(before.get(key), after.get(key), "{key}");
    }
    assert_eq!(
        before["nodes"].as_array().map(Vec::len),
        after["nodes"].as_array().map(Vec::len)
    );
    let mesh_of = |name: &str| {
        after["nodes"]
            .as_array()
            .and_then(|n| n.iter().find(|n| n["name"] == name))
            .map(|n| n["mesh"].as_u64().expect("mesh"))
            .expect("node")
    };
    assert_ne!(mesh_of("box_a"), mesh_of("box_b"));
    // The sphere's vertices were split at its seams: more vertices, the same triangles (the
    // triangles themselves are compared above).
    let vertices = |json: &Value, mesh: u64| {
        let position = json["meshes"][mesh as usize]["primitives"][0]["attributes"]["POSITION"]
            .as_u64()
            .expect("POSITION");
        json["accessors"][position as usize]["count"]
            .as_u64()
            .expect("count")
    };
    let ball_before = before["nodes"]
        .as_array()
        .and_then(|n| n.iter().find(|n| n["name"] == "ball"))
        .and_then(|n| n["mesh"].as_u64())
        .expect("ball");
    let (split, unsplit) = (
        vertices(&after, mesh_of("ball")),
        vertices(&before, ball_before),
    );
    println!("sphere: {unsplit} vertices in the input, {split} after the unwrap's seams");
    assert!(split > unsplit, "{split} vertices after, {unsplit} before");
    assert_eq!(after["images"][0]["mimeType"], "image/png");
    assert!(
        after["images"][0].get("uri").is_none(),
        "the image is embedded"
    );
    assert_eq!(after["scenes"][0]["extras"]["relight_atlas_size"], 128);
}

/// COLOR_0 re-gathered with its vertices: still the colour of each vertex's position.
fn check_colours_follow_their_vertices(output: &Path) {
    let glb = gltf::Gltf::from_slice(&std::fs::read(output).expect("read")).expect("GLB");
    let blob = glb.blob.clone();
    let mut coloured = 0;
    for node in glb
        .document
        .nodes()
        .filter(|n| n.name().is_some_and(|n| n.starts_with("box")))
    {
        for primitive in node.mesh().expect("mesh").primitives() {
            let reader = primitive.reader(|_| blob.as_deref());
            let positions: Vec<[f32; 3]> = reader.read_positions().expect("POSITION").collect();
            let colours: Vec<[u8; 4]> = reader
                .read_colors(0)
                .expect("COLOR_0")
                .into_rgba_u8()
                .collect();
            let uv1 = reader
                .read_tex_coords(1)
                .expect("TEXCOORD_1")
                .into_f32()
                .count();
            assert_eq!(
                (positions.len(), colours.len(), uv1),
                (positions.len(), positions.len(), positions.len())
            );
            for (p, c) in positions.iter().zip(&colours) {
                assert_eq!(*c, colour_at(*p));
                coloured += 1;
            }
        }
    }
    assert!(coloured >= 2 * 24, "{coloured} coloured vertices");
}

/// The same light map from the output's own UVs as from the in-memory unwrap.
fn check_the_same_light_map(unwrapped: &Scene, plain: &Scene) {
    let options = BakeOptions {
        bounces: 1,
        ..support::fast_options()
    };
    let map = |scene: &Scene| {
        let baked = support::bake_scene(scene, &options);
        let state = LightingState::initial(baked.lights.len(), baked.objects.len());
        support::compose_state(&baked, &state, Model::Exact)
    };
    let (a, b) = (map(unwrapped), map(plain));
    let (worst, at) = support::worst_relative_error(&a, &b, 1e-6);
    println!("bake of the unwrapped file against the in-memory unwrap: worst relative error {worst:.1e} at texel {at}");
    assert!(a.rgba.iter().any(|&v| v > 0.0));
    assert!(
        a.rgba == b.rgba,
        "worst relative error {worst} at texel {at}"
    );
}

/// `node tests/browser/validate-gltf.mjs FILE`'s error count and report, or why it cannot run
/// (node or the npm package missing), which fails only under RELIGHT_REQUIRE_BROWSER.
fn validator_errors(file: &Path) -> Option<(u64, Value)> {
    let package = support::repo_path("tests/browser/node_modules/gltf-validator/package.json");
    let node = Command::new("node").arg("--version").output();
    let missing = if !node.is_ok_and(|o| o.status.success()) {
        Some("node")
    } else if !package.is_file() {
        Some("tests/browser/node_modules/gltf-validator (.ci/install-browser-deps)")
    } else {
        None
    };
    if let Some(missing) = missing {
        assert!(
            std::env::var_os("RELIGHT_REQUIRE_BROWSER").is_none(),
            "RELIGHT_REQUIRE_BROWSER is set, but the glTF validator needs {missing}"
        );
        use std::io::Write as _;
        let _ = writeln!(
            std::io::stderr(),
            "SKIPPED glTF validation: {missing} is missing"
        );
        return None;
    }
    let run = Command::new("node")
        .arg(support::repo_path("tests/browser/validate-gltf.mjs"))
        .arg(file)
        .output()
        .expect("run node");
    assert!(
        run.status.success(),
        "the validator failed: {}",
        String::from_utf8_lossy(&run.stderr)
    );
    let report: Value = serde_json::from_slice(&run.stdout).expect("the validator's JSON line");
    Some((report["errors"].as_u64().expect("errors"), report))
}

#[test]
fn unwrapped_glb_and_gltf_pass_the_khronos_validator() {
    let dir = support::temp_dir();
    let input = scene_without_uv1(dir.path());
    for name in ["scene.lightmap.glb", "scene.lightmap.gltf"] {
        let output = dir.path().join(name);
        assert_success(&unwrap_to(&input, &output, &["--atlas-size", "64"]));
        let reloaded = load_with(
            &output,
            SceneOverrides {
                uv: Some(UvSource::Texcoord1),
                ..Default::default()
            },
        );
        assert_eq!(reloaded.atlas.width, 64);
        if let Some((errors, report)) = validator_errors(&output) {
            println!("{name}: {report}");
            assert_eq!(errors, 0, "{name}: {report}");
        }
    }
}

#[test]
fn sparse_accessors_come_out_dense() {
    let dir = support::temp_dir();
    let mut json = handmade::triangle();
    // Vertex 2 moved to (0, 0, 5) by a sparse substitution.
    json["accessors"][0]["sparse"] = json!({
        "count": 1,
        "indices": { "bufferView": 3, "componentType": handmade::U8 },
        "values": { "bufferView": 4 }
    });
    json["accessors"][0]["max"] = json!([1.0, 0.0, 5.0]);
    let input = handmade::write_json(dir.path(), "sparse.gltf", &json);
    let output = dir.path().join("dense.glb");
    assert_success(&unwrap_to(
        &input,
        &output,
        &["--uv", "auto", "--atlas-size", "32", "--tile-size", "8"],
    ));
    let after = json_of(&output);
    let position = after["meshes"][0]["primitives"][0]["attributes"]["POSITION"]
        .as_u64()
        .expect("POSITION") as usize;
    assert!(after["accessors"][position].get("sparse").is_none());
    // glTF wants TEXCOORD_0 beside TEXCOORD_1: zeros where the input had none.
    let texcoord0 = &after["meshes"][0]["primitives"][0]["attributes"]["TEXCOORD_0"];
    assert!(texcoord0.is_u64(), "{}", after["meshes"][0]);
    assert_eq!(after["accessors"][position]["max"], json!([1.0, 0.0, 5.0]));
    let scene = load_with(
        &output,
        SceneOverrides {
            uv: Some(UvSource::Texcoord1),
            ..Default::default()
        },
    );
    assert!(scene.triangles[0]
        .positions
        .contains(&glam::Vec3::new(0.0, 0.0, 5.0)));
    if let Some((errors, report)) = validator_errors(&output) {
        assert_eq!(errors, 0, "{report}");
    }
}

/// Every file in `dir`, by name.
fn listing(dir: &Path) -> Vec<String> {
    let mut names: Vec<String> = std::fs::read_dir(dir)
        .expect("list")
        .map(|e| e.expect("entry").file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    names
}

#[test]
fn bad_input_is_refused_naming_the_cause_and_writes_nothing() {
    let dir = support::temp_dir();
    let input = handmade::write_json(dir.path(), "tri.gltf", &handmade::triangle());
    let not_gltf = dir.path().join("notes.gltf");
    std::fs::write(&not_gltf, "these are not the droids").expect("write");
    let mut instanced = handmade::triangle();
    instanced["extensionsUsed"] = json!(["EXT_mesh_gpu_instancing"]);
    instanced["nodes"][0]["extensions"] =
        json!({ "EXT_mesh_gpu_instancing": { "attributes": { "TRANSLATION": 0 } } });
    let instanced = handmade::write_json(dir.path(), "instanced.gltf", &instanced);
    let before = listing(dir.path());
    let cases: [(&Path, PathBuf, &str); 5] = [
        (
            &input,
            dir.path().join("missing").join("out.glb"),
            "does not exist",
        ),
        (&not_gltf, dir.path().join("out.glb"), "notes.gltf"),
        (&input, input.clone(), "is the input scene"),
        (&input, dir.path().join("out.obj"), "must end in .glb"),
        (
            &instanced,
            dir.path().join("out.glb"),
            "EXT_mesh_gpu_instancing",
        ),
    ];
    for (from, to, expected) in cases {
        let run = unwrap_to(from, &to, &[]);
        let stderr = String::from_utf8_lossy(&run.stderr);
        assert!(
            !run.status.success(),
            "{} → {} should be refused",
            from.display(),
            to.display()
        );
        assert!(
            stderr.contains(expected),
            "{} → {}: {stderr}",
            from.display(),
            to.display()
        );
        assert!(!stderr.contains("panicked"), "{stderr}");
        assert_eq!(
            listing(dir.path()),
            before,
            "nothing written for {}",
            to.display()
        );
    }
    assert_eq!(
        std::fs::read(&input).expect("read"),
        serde_json::to_vec_pretty(&handmade::triangle()).expect("json"),
        "the input is untouched"
    );
}

//! Light-map UVs for scenes without TEXCOORD_1 (`--uv`): every mesh of such a file is
//! unwrapped (a box, a sphere, a thin slab, a floor) and bakes with area on every triangle and
//! no texel claimed twice; an unwrapped room lit by a point light matches I·cos θ / d² texel
//! by texel, as the TEXCOORD_1 version does; the same file bakes byte-identically twice; the
//! choice is in the bake's record, so a changed `--uv` is noticed. What the served scene and
//! the bake command show of an unwrap: `outputs`.

mod outputs;

use std::path::{Path, PathBuf};

use crate::support;

use relight_core::bake::BakeOptions;
use relight_core::cache::Model;
use relight_core::scene::{load_scene, Scene, SceneOverrides, UvSource};
use relight_core::state::LightingState;
use relight_scenegen::{box_mesh, quad, room, MeshData, PointLight, SceneBuilder, Transform};

fn without_uv1(mut mesh: MeshData) -> MeshData {
    mesh.uv1.clear();
    mesh
}

fn bulb(builder: &mut SceneBuilder, intensity_cd: f32, position: [f32; 3]) {
    builder.point_light(
        "bulb",
        &PointLight {
            color: [1.0; 3],
            intensity_cd,
            range: None,
            position,
        },
        None,
    );
}

/// A floor, a box, a sphere and a thin slab, none with TEXCOORD_1 (but the floor's when
/// `floor_uv1`), under a bulb.
fn shapes_scene(floor_uv1: bool) -> (tempfile::TempDir, PathBuf) {
    let mut builder = SceneBuilder::new();
    let grey = builder.material("grey", [0.5, 0.5, 0.5, 1.0]);
    let floor = if floor_uv1 {
        quad(4.0, 4.0)
    } else {
        without_uv1(quad(4.0, 4.0))
    };
    let meshes = [
        ("floor", floor, [0.0, 0.0, 0.0]),
        (
            "box",
            without_uv1(box_mesh([0.6, 0.6, 0.6])),
            [-1.0, 0.3, 0.0],
        ),
        ("ball", support::uv_sphere(0.4, 10, 16), [1.0, 0.4, 0.0]),
        (
            "slab",
            without_uv1(box_mesh([1.5, 0.01, 0.4])),
            [0.0, 1.2, 1.0],
        ),
    ];
    for (name, data, at) in meshes {
        let mesh = builder.mesh(name, &data, grey);
        builder.node(name, mesh, Transform::at(at), None);
    }
    bulb(&mut builder, 50.0, [0.0, 2.5, 0.0]);
    let dir = support::temp_dir();
    let path = dir.path().join("shapes.gltf");
    builder.write_gltf(&path).expect("write scene");
    (dir, path)
}

fn load_with(path: &Path, atlas: u32, uv: Option<UvSource>) -> Scene {
    let overrides = SceneOverrides {
        atlas_size: Some(atlas),
        tile_size: Some(32),
        uv,
        ..Default::default()
    };
    load_scene(path, &overrides).unwrap_or_else(|e| panic!("loading {}: {e}", path.display()))
}

/// Every triangle covers at least `min_texels` of the atlas, inside it.
fn assert_uv_area_everywhere(scene: &Scene, min_texels: f32) {
    let size = scene.atlas.width as f32 * scene.atlas.height as f32;
    for (i, t) in scene.triangles.iter().enumerate() {
        let uv = t.atlas_uv;
        let texels = (uv[1] - uv[0]).perp_dot(uv[2] - uv[0]).abs() * size;
        let mesh = &scene.meshes[t.mesh as usize].name;
        assert!(
            texels >= min_texels,
            "triangle {i} of '{mesh}' covers {texels} texels: {uv:?}"
        );
        assert!(
            uv.iter()
                .all(|p| (0.0..=1.0).contains(&p.x) && (0.0..=1.0).contains(&p.y)),
            "triangle {i} of '{mesh}' leaves the atlas: {uv:?}"
        );
    }
    assert_eq!(scene.report.zero_uv_area_triangles, 0);
}

#[test]
fn every_mesh_without_texcoord1_is_unwrapped_and_bakes_without_overlaps() {
    let (_dir, path) = shapes_scene(false);
    let started = std::time::Instant::now();
    let scene = load_with(&path, 256, None);
    println!(
        "loaded and unwrapped {} triangles in {:.0?}: {}",
        scene.triangles.len(),
        started.elapsed(),
        scene.report.uv_layout
    );
    let note = scene
        .report
        .notes
        .iter()
        .find(|n| n.contains("light-map UVs generated"))
        .expect("a note on the generated UVs");
    for mesh in ["floor", "box", "ball", "slab"] {
        assert!(note.contains(&format!("'{mesh}'")), "{note}");
    }
    assert!(
        scene.report.uv_layout.contains("no TEXCOORD_1"),
        "{}",
        scene.report.uv_layout
    );
    assert_uv_area_everywhere(&scene, 0.05);
    assert_eq!(
        support::texels_claimed_twice(&scene),
        0,
        "texels claimed twice"
    );
    let texels = support::texel_map(&scene, 2, 0, 7);
    assert!(texels.overlapping_slots.iter().all(|&n| n == 0));
    assert_eq!(texels.shared_slots, 0);
    // Charts of different meshes stand at least 2 × padding (4) texels apart.
    let (w, h) = (256i64, 256i64);
    let owner = |x: i64, y: i64| texels.owner_mesh[(y * w + x) as usize];
    for y in 0..h {
        for x in 0..w {
            let mine = owner(x, y);
            if mine == u32::MAX {
                continue;
            }
            for (dx, dy) in (-3..=3).flat_map(|dx| (-3..=3).map(move |dy| (dx, dy))) {
                let (nx, ny) = (x + dx, y + dy);
                if (0..w).contains(&nx) && (0..h).contains(&ny) {
                    let other = owner(nx, ny);
                    assert!(
                        other == u32::MAX || other == mine,
                        "texel ({x}, {y}) of mesh {mine} is {dx},{dy} from mesh {other}"
                    );
                }
            }
        }
    }
    let baked = support::bake_scene(&scene, &support::fast_options());
    assert!(baked.report.overlapping_charts.is_empty());
    assert_eq!(baked.report.shared_slots, 0);
    assert!(baked.report.covered_texels > 0);
    let state = LightingState::initial(baked.lights.len(), baked.objects.len());
    let map = support::compose_state(&baked, &state, Model::Exact);
    for (mesh, m) in scene.meshes.iter().enumerate() {
        let lit = (0..map.width * map.height)
            .filter(|&i| texels.owner_mesh[i as usize] == mesh as u32)
            .any(|i| map.texel(i % map.width, i / map.width)[0] > 0.0);
        assert!(lit, "mesh '{}' has no lit texel", m.name);
    }
}

#[test]
fn meshes_with_texcoord1_keep_it_unless_uv_auto() {
    // Every mesh with TEXCOORD_1: the file's, as before.
    let mut builder = SceneBuilder::new();
    let grey = builder.material("grey", [0.5, 0.5, 0.5, 1.0]);
    let floor = builder.mesh("floor", &quad(2.0, 2.0), grey);
    builder.node("floor", floor, Transform::IDENTITY, None);
    bulb(&mut builder, 10.0, [0.0, 1.0, 0.0]);
    let dir = support::temp_dir();
    let path = dir.path().join("floor.gltf");
    builder.write_gltf(&path).expect("write scene");
    let file = load_with(&path, 64, None);
    assert!(!file.report.uv_layout.starts_with("Unwrapped"));
    assert_eq!(
        load_with(&path, 64, Some(UvSource::Texcoord1)).triangles[0].atlas_uv,
        file.triangles[0].atlas_uv
    );
    let auto = load_with(&path, 64, Some(UvSource::Auto));
    assert!(
        auto.report.uv_layout.contains("--uv auto"),
        "{}",
        auto.report.uv_layout
    );
    assert_uv_area_everywhere(&auto, 1.0);

    // A mixed scene: only the meshes without TEXCOORD_1 are named as unwrapped.
    let (_dir, path) = shapes_scene(true);
    let mixed = load_with(&path, 256, None);
    let note = mixed
        .report
        .notes
        .iter()
        .find(|n| n.contains("light-map UVs generated"))
        .expect("a note");
    assert!(
        !note.contains("'floor'") && note.contains("'ball'"),
        "{note}"
    );
    assert_uv_area_everywhere(&mixed, 0.05);
    assert_eq!(support::texels_claimed_twice(&mixed), 0);
    let error = load_scene(
        &path,
        &SceneOverrides {
            uv: Some(UvSource::Texcoord1),
            ..Default::default()
        },
    )
    .expect_err("refused with --uv texcoord1");
    assert!(
        error.to_string().contains("mesh 'ball' (node 'ball')"),
        "{error}"
    );
}

/// A 4 × 3 × 4 m closed room, optionally without TEXCOORD_1, with a bulb off-centre.
fn room_scene(uv1: bool) -> (tempfile::TempDir, PathBuf) {
    let mut builder = SceneBuilder::new();
    let grey = builder.material("grey", [0.5, 0.5, 0.5, 1.0]);
    let r = room([4.0, 3.0, 4.0]);
    for (name, mut data) in [
        ("floor", r.floor),
        ("ceiling", r.ceiling),
        ("back", r.back),
        ("front", r.front),
        ("left", r.left),
        ("right", r.right),
    ] {
        if !uv1 {
            data.uv1.clear();
        }
        let mesh = builder.mesh(name, &data, grey);
        builder.node(name, mesh, Transform::IDENTITY, None);
    }
    bulb(&mut builder, 200.0, [0.4, 1.8, -0.7]);
    let dir = support::temp_dir();
    let path = dir.path().join("room.gltf");
    builder.write_gltf(&path).expect("write scene");
    (dir, path)
}

#[test]
fn an_unwrapped_room_matches_the_point_light_texel_by_texel() {
    let light = glam::Vec3::new(0.4, 1.8, -0.7);
    let options = BakeOptions {
        subsamples: 1,
        dilation: 0,
        bounces: 0,
        ..BakeOptions::default()
    };
    for uv1 in [true, false] {
        let (_dir, path) = room_scene(uv1);
        let scene = load_with(&path, 128, None);
        assert_eq!(scene.report.uv_layout.starts_with("Unwrapped"), !uv1);
        let baked = support::bake_scene(&scene, &options);
        let state = LightingState::initial(baked.lights.len(), baked.objects.len());
        let map = support::compose_state(&baked, &state, Model::Exact);
        let texels = support::texel_map(&scene, 1, 0, options.seed);
        let (mut checked, mut worst) = (0usize, 0.0f32);
        for y in 0..128u32 {
            for x in 0..128u32 {
                let triangle = texels.slot_triangle[(y * 128 + x) as usize];
                if triangle == u32::MAX {
                    continue;
                }
                let t = &scene.triangles[triangle as usize];
                let point = relight_core::bake::sampled_light::ShadingPoint::at_atlas_position(
                    t,
                    scene.atlas,
                    texels.slot_position(x, y, 0),
                )
                .expect("a shading point");
                let to_light = light - point.position;
                let d = to_light.length();
                let expected = 200.0 * point.normal.dot(to_light).max(0.0) / (d * d * d);
                let ours = map.texel(x, y)[0];
                let error = (ours - expected).abs() / expected.max(1.0);
                worst = worst.max(error);
                assert!(
                    error < 0.005,
                    "uv1 {uv1}: texel ({x}, {y}) at {}: {ours} lux against {expected}",
                    point.position
                );
                checked += 1;
            }
        }
        println!(
            "room {}: {checked} texels against I·cos θ/d², worst relative error {worst:.2e}",
            if uv1 { "with TEXCOORD_1" } else { "unwrapped" }
        );
        assert!(checked > 128 * 128 / 3, "only {checked} texels covered");
    }
}

/// Every file of a bake directory, by name.
fn files(dir: &Path) -> Vec<(String, Vec<u8>)> {
    let mut out: Vec<(String, Vec<u8>)> = std::fs::read_dir(dir)
        .expect("bake dir")
        .map(|e| {
            let e = e.expect("entry");
            (
                e.file_name().to_string_lossy().into_owned(),
                std::fs::read(e.path()).expect("read"),
            )
        })
        .collect();
    out.sort();
    out
}

#[test]
fn unwrapped_bakes_are_byte_identical_and_record_the_choice() {
    let (dir, path) = shapes_scene(false);
    let overrides = SceneOverrides {
        atlas_size: Some(128),
        tile_size: Some(32),
        ..Default::default()
    };
    let options = support::fast_options();
    let mut bakes = Vec::new();
    for run in 0..2 {
        let scene = load_scene(&path, &overrides).expect("loads");
        let out = dir.path().join(format!("bake{run}"));
        relight_core::store::reuse::bake_into(&path, &scene, &overrides, &options, &out, &|_| {})
            .expect("bakes");
        bakes.push(out);
    }
    let (first, second) = (files(&bakes[0]), files(&bakes[1]));
    assert!(!first.is_empty());
    assert_eq!(
        first.iter().map(|f| &f.0).collect::<Vec<_>>(),
        second.iter().map(|f| &f.0).collect::<Vec<_>>()
    );
    for ((name, a), (_, b)) in first.iter().zip(&second) {
        assert!(a == b, "{name} differs between two bakes of the same file");
    }
    // The default leaves no trace in the record (older bakes stay current); --uv does.
    let scene = load_scene(&path, &overrides).expect("loads");
    assert!(relight_core::store::reuse::bake_is_current(
        &bakes[0], &scene, &overrides, &options
    ));
    let auto = SceneOverrides {
        uv: Some(UvSource::Auto),
        ..overrides.clone()
    };
    let record = serde_json::to_value(&auto).expect("json");
    assert_eq!(record["uv"], "auto");
    assert!(serde_json::to_value(&overrides)
        .expect("json")
        .get("uv")
        .is_none());
    let scene = load_scene(&path, &auto).expect("loads");
    assert!(!relight_core::store::reuse::bake_is_current(
        &bakes[0], &scene, &auto, &options
    ));
}

/// The shipped cornell scene baked with its own TEXCOORD_1 and with `--uv auto`, bounced
/// light included: each large mesh's mean light is the same whichever UVs carry it (the
/// unwrap's gutters keep charts apart for dilation and the bounce cells alike).
#[test]
fn cornell_unwrapped_lights_each_mesh_as_its_own_uvs_do() {
    let path = support::repo_path("scenes/cornell.gltf");
    let options = BakeOptions {
        dilation: 0,
        ..support::fast_options()
    };
    let means = |uv: Option<UvSource>| {
        let scene = load_with(&path, 128, uv);
        let baked = support::bake_scene(&scene, &options);
        let state = LightingState::initial(baked.lights.len(), baked.objects.len());
        let map = support::compose_state(&baked, &state, Model::Exact);
        // Weighted by the world area a texel stands for (its triangle's area over its
        // texels), as the two layouts give a mesh's faces different texel densities.
        let texels = support::texel_map(&scene, options.subsamples, 0, options.seed);
        let size = 128.0 * 128.0;
        let mut sums = vec![(0.0f64, 0.0f64, 0usize); scene.meshes.len()];
        let slots = texels.slots_per_texel();
        for (slot, &triangle) in texels.slot_triangle.iter().enumerate() {
            let Some(t) = scene.triangles.get(triangle as usize) else {
                continue;
            };
            let uv = t.atlas_uv;
            let uv_texels = (uv[1] - uv[0]).perp_dot(uv[2] - uv[0]).abs() as f64 * size;
            let weight = t.area() as f64 / uv_texels.max(1e-9) / slots as f64;
            let i = (slot / slots) as u32;
            let (x, y) = (i % map.width, i / map.width);
            let sum = &mut sums[t.mesh as usize];
            sum.0 += weight * map.texel(x, y)[..3].iter().sum::<f32>() as f64;
            sum.1 += weight;
            sum.2 += 1;
        }
        let names: Vec<String> = scene.meshes.iter().map(|m| m.name.clone()).collect();
        (names, sums)
    };
    let (names, file) = means(None);
    let (_, auto) = means(Some(UvSource::Auto));
    let mut compared = 0;
    for ((name, (a, wa, na)), (b, wb, nb)) in names.iter().zip(&file).zip(&auto) {
        if *na < 600 || *nb < 600 {
            continue;
        }
        let (a, b) = (a / wa, b / wb);
        let error = (a - b).abs() / a.max(b).max(1e-9);
        println!(
            "{name}: {na} slots {a:.3} (TEXCOORD_1), {nb} slots {b:.3} (unwrapped), {error:.2e}"
        );
        assert!(error < 0.05, "{name}: {a} with TEXCOORD_1, {b} unwrapped");
        compared += 1;
    }
    assert!(compared >= 5, "only {compared} meshes compared");
}

/// No crack at a seam: a flat 2 m floor cut into two meshes (so two charts) at x = 0, without
/// TEXCOORD_1, under a lamp above the cut. With the default bake (2×2 sub-texel samples,
/// dilation), the texels on either side of the cut, where a renderer's bilinear filter meets,
/// hold what their neighbours across it hold: I·h/d³ at the seam, to within the shift of half
/// a texel either way (the field is flat there, ∂E/∂x = 0 under the lamp).
#[test]
fn a_seam_between_two_charts_of_one_flat_floor_shows_no_crack() {
    let mut builder = SceneBuilder::new();
    let grey = builder.material("grey", [0.5, 0.5, 0.5, 1.0]);
    for (name, x) in [("floor_left", -0.5), ("floor_right", 0.5)] {
        let mesh = builder.mesh(name, &without_uv1(quad(1.0, 2.0)), grey);
        builder.node(name, mesh, Transform::at([x, 0.0, 0.0]), None);
    }
    bulb(&mut builder, 100.0, [0.0, 1.0, 0.0]);
    let dir = support::temp_dir();
    let path = dir.path().join("cut.gltf");
    builder.write_gltf(&path).expect("write scene");
    let scene = load_with(&path, 128, None);
    assert!(
        scene.report.uv_layout.starts_with("Unwrapped"),
        "{}",
        scene.report.uv_layout
    );
    let baked = support::bake_scene(
        &scene,
        &BakeOptions {
            bounces: 0,
            ..BakeOptions::default()
        },
    );
    let state = LightingState::initial(baked.lights.len(), baked.objects.len());
    let map = support::compose_state(&baked, &state, Model::Exact);
    // Texels whose centre is within one texel of the cut, on each side, by z.
    let texel_size = 2.0 / (scene.atlas.width as f32 * 0.5);
    let side = |name: &str| -> Vec<(f32, f32)> {
        support::mesh_texels(&scene, &map, name)
            .into_iter()
            .filter(|(p, _)| p.x.abs() < texel_size && p.z.abs() < 0.8)
            .map(|(p, rgb)| (p.z, rgb[0]))
            .collect()
    };
    let (left, right) = (side("floor_left"), side("floor_right"));
    assert!(
        left.len() > 10 && right.len() > 10,
        "{} and {} seam texels",
        left.len(),
        right.len()
    );
    let mut worst = 0.0f32;
    for (this, across) in [(&left, &right), (&right, &left)] {
        for &(z, value) in this.iter() {
            // E = I·h/d³ on the cut.
            let expected = 100.0 / (1.0 + z * z).powf(1.5);
            let error = (value - expected).abs() / expected;
            assert!(
                error < 0.03,
                "seam texel at z = {z}: {value} lux, the lamp gives {expected}"
            );
            // The nearest texel across the cut is at most a texel away in z: E changes by
            // less than |∂E/∂z| · texel ≤ 0.86 · I/h² · texel there.
            let neighbour = across
                .iter()
                .min_by(|a, b| (a.0 - z).abs().total_cmp(&(b.0 - z).abs()))
                .expect("a texel across the seam");
            let jump = (value - neighbour.1).abs() / expected;
            worst = worst.max(jump);
            assert!(
                jump < 0.86 * 1.5 * texel_size + 0.01,
                "a crack at z = {z}: {value} against {} across the seam",
                neighbour.1
            );
        }
    }
    println!(
        "{} + {} texels along the seam; worst jump across it {worst:.4} of the lamp's value",
        left.len(),
        right.len()
    );
}

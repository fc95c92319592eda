//! Texel density and fill of unwrapped light maps (issue 12): `--texels-per-unit` gives the
//! unwrapped meshes that density everywhere, or is refused naming the density that fits; the
//! density and the unwrapper are in the bake's record, so a bake made with another is not
//! reused; the bake summary and `/api/scene` report the fill ratio (for file UVs too) and the
//! unwrap's charts and density; the scale scene (`atrium`, small) unwraps and bakes.

use std::path::{Path, PathBuf};

use relight_core::bake::BakeOptions;
use relight_core::cache::Model;
use relight_core::live::Session;
use relight_core::scene::{load_scene, Scene, SceneError, SceneOverrides, UvSource};
use relight_scenegen::{
    box_mesh, quad, AtriumSize, InteriorSize, PointLight, SceneBuilder, Transform,
};
use relight_server::api::SceneView;
use serde_json::Value;

use crate::support;
use crate::support::TestServer;

/// A floor and a box without TEXCOORD_1, under a bulb.
fn two_meshes() -> (tempfile::TempDir, PathBuf) {
    let mut builder = SceneBuilder::new();
    let grey = builder.material("grey", [0.5, 0.5, 0.5, 1.0]);
    for (name, mut data, at) in [
        ("floor", quad(4.0, 4.0), [0.0, 0.0, 0.0]),
        ("box", box_mesh([1.0, 1.0, 1.0]), [0.0, 0.5, 0.0]),
    ] {
        data.uv1.clear();
        data.charts.clear();
        let mesh = builder.mesh(name, &data, grey);
        builder.node(name, mesh, Transform::at(at), None);
    }
    builder.point_light(
        "bulb",
        &PointLight {
            color: [1.0; 3],
            intensity_cd: 50.0,
            range: None,
            position: [0.0, 3.0, 1.0],
        },
        None,
    );
    let dir = support::temp_dir();
    let path = dir.path().join("two.gltf");
    builder.write_gltf(&path).expect("write scene");
    (dir, path)
}

fn overrides(texels_per_unit: Option<f32>) -> SceneOverrides {
    SceneOverrides {
        atlas_size: Some(128),
        tile_size: Some(32),
        texels_per_unit,
        ..Default::default()
    }
}

/// Texels per world unit along the triangles' edges: atlas length over world length, per
/// edge longer than a tenth of a unit.
fn edge_densities(scene: &Scene) -> Vec<f32> {
    let size = scene.atlas.width as f32;
    let mut densities = Vec::new();
    for t in &scene.triangles {
        for k in 0..3 {
            let world = (t.positions[(k + 1) % 3] - t.positions[k]).length();
            let texels = (t.atlas_uv[(k + 1) % 3] - t.atlas_uv[k]).length() * size;
            if world > 0.1 {
                densities.push(texels / world);
            }
        }
    }
    densities
}

#[test]
fn texels_per_unit_sets_the_density_everywhere_and_too_much_names_what_fits() {
    let (_dir, path) = two_meshes();
    let highest = load_scene(&path, &overrides(None)).expect("loads");
    let report = highest.report.unwrap.clone().expect("unwrapped");
    assert!(!report.density_fixed);
    assert_eq!(report.meshes, 2);
    let asked = (report.texels_per_unit * 0.5).floor();
    let fixed = load_scene(&path, &overrides(Some(asked))).expect("half the density fits");
    let fixed_report = fixed.report.unwrap.clone().expect("unwrapped");
    assert_eq!(fixed_report.texels_per_unit, asked);
    assert!(fixed_report.density_fixed);
    let densities = edge_densities(&fixed);
    assert!(densities.len() >= 20);
    for density in &densities {
        // Flat charts are projected: every edge keeps its length at the asked density.
        assert!(
            (density - asked).abs() < 0.02 * asked,
            "an edge at {density} texels per unit, asked {asked}"
        );
    }

    let too_dense = report.texels_per_unit * 3.0;
    let Err(SceneError::Layout(message)) = load_scene(&path, &overrides(Some(too_dense))) else {
        panic!("three times the highest density should not fit");
    };
    let named = format!("at most {:.3} texels per unit", report.texels_per_unit);
    assert!(message.contains(&named), "{message}");
    for bad in [0.0, -2.0, f32::NAN] {
        let error = load_scene(&path, &overrides(Some(bad))).expect_err("refused");
        assert!(error.to_string().contains("--texels-per-unit"), "{error}");
    }
}

#[test]
fn the_density_and_the_unwrapper_are_in_the_record() {
    let (dir, path) = two_meshes();
    let options = BakeOptions {
        subsamples: 1,
        bounces: 0,
        ..BakeOptions::default()
    };
    let automatic = overrides(None);
    let scene = load_scene(&path, &automatic).expect("loads");
    let out = dir.path().join("auto.bake");
    let (baked, manifest, _) =
        relight_core::store::reuse::bake_into(&path, &scene, &automatic, &options, &out, &|_| {})
            .expect("bakes");
    assert_eq!(manifest.scene.unwrapper.as_deref(), Some("uvunwrap 0.3"));
    assert!(manifest.scene.overrides.get("texels_per_unit").is_none());
    assert!(relight_core::store::reuse::bake_is_current(
        &out, &scene, &automatic, &options
    ));
    // Another density: not current.
    let fixed = overrides(Some(10.0));
    let fixed_scene = load_scene(&path, &fixed).expect("loads");
    assert!(!relight_core::store::reuse::bake_is_current(
        &out,
        &fixed_scene,
        &fixed,
        &options
    ));
    let record = serde_json::to_value(&fixed).expect("json");
    assert_eq!(record["texels_per_unit"], 10.0);
    // Another unwrapper: the same bake recorded as made by it is not current.
    let mut record = relight_core::store::reuse::scene_record(&path, &scene, &automatic);
    record.unwrapper = Some("uvunwrap 0.2".to_string());
    let other = dir.path().join("other.bake");
    relight_core::store::save(&baked, record, &other).expect("saves");
    assert!(!relight_core::store::reuse::bake_is_current(
        &other, &scene, &automatic, &options
    ));
    // File UVs record no unwrapper.
    let cornell = support::repo_path("scenes/cornell.gltf");
    let file_uvs = SceneOverrides {
        atlas_size: Some(64),
        tile_size: Some(16),
        ..Default::default()
    };
    let scene = load_scene(&cornell, &file_uvs).expect("loads");
    let record = relight_core::store::reuse::scene_record(&cornell, &scene, &file_uvs);
    assert_eq!(record.unwrapper, None);
}

/// The first lines of `relight bake`'s summary for `scene` with `extra` flags.
fn bake_summary(scene: &Path, out: &Path, extra: &[&str]) -> String {
    let mut args: Vec<String> = [
        "bake",
        &scene.to_string_lossy(),
        "-o",
        &out.to_string_lossy(),
    ]
    .iter()
    .map(|a| a.to_string())
    .collect();
    args.extend(
        ["--subsamples", "1", "--bounces", "0"]
            .iter()
            .chain(extra)
            .map(|a| a.to_string()),
    );
    let output = support::run_relight(&args);
    assert!(
        output.status.success(),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
    String::from_utf8_lossy(&output.stdout).into_owned()
}

/// The number after `label` in `text`.
fn number_after(text: &str, label: &str) -> f64 {
    let rest = &text[text
        .find(label)
        .unwrap_or_else(|| panic!("{label} in {text}"))
        + label.len()..];
    let number: String = rest
        .trim_start()
        .chars()
        .take_while(|c| c.is_ascii_digit() || *c == '.')
        .collect();
    number
        .parse()
        .unwrap_or_else(|_| panic!("a number after {label} in {text}"))
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_summary_and_the_api_report_fill_ratio_charts_and_density() {
    let (dir, path) = two_meshes();
    let out = dir.path().join("summary.bake");
    let stdout = bake_summary(
        &path,
        &out,
        &["--atlas-size", "128", "--texels-per-unit", "8"],
    );
    let fill = number_after(&stdout, "fill ratio");
    let atlas_line = stdout
        .lines()
        .find(|l| l.contains("texels covered"))
        .expect("the atlas line");
    let covered = number_after(atlas_line, "tiles;");
    assert!((fill - covered / (128.0 * 128.0)).abs() < 1e-3, "{stdout}");
    assert!(fill > 0.05 && fill < 1.0, "{stdout}");
    assert!(
        stdout.contains("at 8.000 texels per unit (--texels-per-unit)"),
        "{stdout}"
    );
    assert!(
        number_after(&stdout, "unwrapped 2 meshes:") >= 2.0,
        "{stdout}"
    );
    assert!(
        stdout.contains("unwrap") && stdout.contains("BVH build"),
        "{stdout}"
    );

    let (baked, _) = relight_core::store::load(&out).expect("loads");
    let server =
        TestServer::start(Session::new(baked.clone(), Model::Exact, None).expect("session")).await;
    let raw: Value = server.get_json("/api/scene").await;
    let view: SceneView = serde_json::from_value(raw.clone()).expect("a scene view");
    assert_eq!(raw["unwrap"]["unwrapper"], "uvunwrap 0.3");
    assert_eq!(raw["unwrap"]["texels_per_unit"], 8.0);
    assert_eq!(raw["unwrap"]["density_fixed"], true);
    assert!(
        raw["unwrap"]["charts"].as_u64().is_some_and(|c| c >= 2),
        "{raw}"
    );
    let texel_mesh_covered = baked.report.covered_texels as f64 / (128.0 * 128.0);
    assert!((view.fill_ratio - texel_mesh_covered).abs() < 1e-9);
    assert!((view.fill_ratio - fill).abs() < 1e-3);

    // File UVs: a fill ratio, no unwrap.
    let cornell = support::repo_path("scenes/cornell.gltf");
    let out = dir.path().join("cornell.bake");
    let stdout = bake_summary(&cornell, &out, &["--atlas-size", "64", "--tile-size", "16"]);
    assert!(number_after(&stdout, "fill ratio") > 0.1, "{stdout}");
    assert!(!stdout.contains("texels per unit"), "{stdout}");
    let (baked, _) = relight_core::store::load(&out).expect("loads");
    let server = TestServer::start(Session::new(baked, Model::Exact, None).expect("session")).await;
    let raw: Value = server.get_json("/api/scene").await;
    assert!(raw.get("unwrap").is_none(), "{raw}");
    assert!(raw["fill_ratio"]
        .as_f64()
        .is_some_and(|f| f > 0.1 && f < 1.0));
}

/// `scene` written as `name` in a new temporary directory (kept while the guard lives).
fn written(scene: &SceneBuilder, name: &str) -> (tempfile::TempDir, std::path::PathBuf) {
    let dir = support::temp_dir();
    let path = dir.path().join(name);
    scene.write_glb(&path).expect("writes");
    (dir, path)
}

/// The scale scene, small: no TEXCOORD_1 but on the walls, curved, thin and many parts;
/// every mesh gets UVs with area, charts are not shared between meshes, and it bakes with
/// every light reaching texels.
#[test]
fn the_small_atrium_unwraps_and_bakes() {
    let (_dir, path) = written(
        &relight_scenegen::atrium(AtriumSize::SMALL).expect("builds"),
        "atrium.glb",
    );
    let overrides = SceneOverrides {
        atlas_size: Some(256),
        tile_size: Some(32),
        ..Default::default()
    };
    let loaded = load_scene(&path, &overrides).expect("loads");
    let report = loaded.report.unwrap.clone().expect("unwrapped");
    assert_eq!(
        report.meshes as usize,
        loaded.meshes.len() - 4,
        "all but the walls"
    );
    assert!(report.charts as usize > loaded.meshes.len(), "{report:?}");
    assert!(loaded
        .report
        .uv_layout
        .contains("TEXCOORD_1 charts repacked"));
    let size = 256.0 * 256.0;
    for t in &loaded.triangles {
        let uv = t.atlas_uv;
        let texels = (uv[1] - uv[0]).perp_dot(uv[2] - uv[0]).abs() * size;
        assert!(
            texels > 0.0
                && uv
                    .iter()
                    .all(|p| p.min_element() >= 0.0 && p.max_element() <= 1.0)
        );
    }
    let baked = bake_direct_with_every_chart_its_own(&loaded, 2, "meshes");
    assert!(
        baked.report.fill_ratio(baked.atlas) > 0.2,
        "{:?}",
        baked.report.covered_texels
    );
    // With --uv auto the walls are unwrapped too.
    let auto = SceneOverrides {
        uv: Some(UvSource::Auto),
        ..overrides
    };
    let all = load_scene(&path, &auto).expect("loads");
    assert_eq!(
        all.report.unwrap.expect("unwrapped").meshes as usize,
        all.meshes.len()
    );
}

/// The big scene's layout, small: furniture instanced (one glTF mesh shown by many nodes),
/// no TEXCOORD_1 anywhere, at a density that needs several pages. Every instance gets
/// texels of its own, no chart is shared, every pendant reaches texels, and the summary's
/// note names a few meshes and counts the rest.
#[test]
fn the_small_interior_gives_every_instance_its_own_texels_on_pages() {
    let (_dir, path) = written(
        &relight_scenegen::interior(InteriorSize::SMALL).expect("builds"),
        "interior.glb",
    );
    let overrides = SceneOverrides {
        atlas_size: Some(256),
        tile_size: Some(32),
        texels_per_unit: Some(14.0),
        ..Default::default()
    };
    let loaded = load_scene(&path, &overrides).expect("loads");
    assert!(loaded.atlas.pages >= 2, "{:?}", loaded.atlas);
    assert_eq!(loaded.meshes.len(), 4 * 14, "one mesh instance per node");
    let note = loaded
        .report
        .notes
        .iter()
        .find(|n| n.contains("light-map UVs generated"))
        .expect("a note on the generated UVs");
    assert!(note.ends_with("and 40 more"), "{note}");
    let baked = bake_direct_with_every_chart_its_own(&loaded, 1, "instances");
    let mut texels_of = vec![0usize; baked.meshes.len()];
    for &mesh in &baked.texel_mesh {
        if let Some(count) = texels_of.get_mut(mesh as usize) {
            *count += 1;
        }
    }
    for (mesh, count) in baked.meshes.iter().zip(&texels_of) {
        assert!(*count > 0, "instance '{}' has no texel", mesh.name);
    }
    let pages = baked.mesh_pages();
    assert!(pages.iter().any(|p| p.contains(&1)), "{pages:?}");
}

/// `loaded` baked with direct light only (one sub-texel sample, `area_samples`): no two
/// charts (of two `parts`: meshes, instances) share a texel, and every light reaches one.
fn bake_direct_with_every_chart_its_own(
    loaded: &relight_core::scene::Scene,
    area_samples: u32,
    parts: &str,
) -> relight_core::bake::Bake {
    let options = BakeOptions {
        subsamples: 1,
        area_samples,
        bounces: 0,
        ..BakeOptions::default()
    };
    let baked = support::bake_scene(loaded, &options);
    assert_eq!(
        baked.report.shared_slots, 0,
        "charts of two {parts} overlap"
    );
    assert!(
        !baked
            .report
            .notes
            .iter()
            .any(|n| n.contains("reaches no texel")),
        "{:?}",
        baked.report.notes
    );
    baked
}

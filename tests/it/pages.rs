//! Atlas pages (`AtlasSpec::pages`): a scene whose unwrapped charts do not fit one page at
//! the asked density is laid out on K pages, stacked; every contract holds on it (exact
//! compose = rebake, dirty tiles, a sharded bake merged byte for byte), and the API, the
//! light-map routes, the tile routes (`?page=P`), `/api/scene.glb` and `relight compose
//! --page` address pages; a one-page bake records nothing new.

use std::collections::BTreeSet;

use relight_core::bake::{self, BakeOptions};
use relight_core::cache::{dirty_tiles, term_weights, Model, TileIndex};
use relight_core::compose;
use relight_core::live::Session;
use relight_core::scene::unwrap::UvSource;
use relight_core::scene::{load_scene, Scene, SceneOverrides};
use relight_core::state::LightingState;
use relight_server::api::SceneView;
use reqwest::StatusCode;

use crate::support::{
    fast_options, repo_path, run_relight, temp_dir, worst_relative_error, TestApp,
};

/// Cornell unwrapped at 128², at 1.5 times the density that fits one page (8): two pages.
fn paged_overrides() -> SceneOverrides {
    SceneOverrides {
        atlas_size: Some(128),
        tile_size: Some(16),
        uv: Some(UvSource::Auto),
        texels_per_unit: Some(12.0),
        ..SceneOverrides::default()
    }
}

fn paged_scene() -> Scene {
    load_scene(&repo_path("scenes/cornell.gltf"), &paged_overrides()).expect("loads on pages")
}

fn options(bounces: u32) -> BakeOptions {
    BakeOptions {
        bounces,
        ..fast_options()
    }
}

#[test]
fn charts_that_do_not_fit_one_page_are_laid_out_on_stacked_pages() {
    let scene = paged_scene();
    let atlas = scene.atlas;
    assert_eq!(
        (atlas.width, atlas.page_height(), atlas.pages),
        (128, 128, 2)
    );
    assert_eq!(atlas.height, 256);
    assert!(scene
        .report
        .notes
        .iter()
        .any(|n| n.contains("need 2 pages of 128×128")));
    // No triangle straddles two pages, and both pages hold charts.
    let mut used = BTreeSet::new();
    for triangle in &scene.triangles {
        let pages: BTreeSet<u32> = triangle
            .atlas_uv
            .iter()
            .map(|uv| ((uv.y * 2.0).floor() as u32).min(1))
            .collect();
        assert_eq!(
            pages.len(),
            1,
            "a triangle on two pages: {:?}",
            triangle.atlas_uv
        );
        used.extend(pages);
    }
    assert_eq!(used, BTreeSet::from([0, 1]));
    // Half the density fits one page, as before.
    let one_page = load_scene(
        &repo_path("scenes/cornell.gltf"),
        &SceneOverrides {
            texels_per_unit: Some(6.0),
            ..paged_overrides()
        },
    )
    .expect("loads");
    assert_eq!((one_page.atlas.pages, one_page.atlas.height), (1, 128));
}

#[test]
fn a_bake_on_pages_composes_every_state_as_rebake_and_dirties_only_what_changes() {
    let scene = paged_scene();
    for bounces in [0, 2] {
        let options = options(bounces);
        let baked = bake::bake(&scene, &options, &|_| {});
        let index = TileIndex::new(&baked);
        let mut state = LightingState::initial(baked.lights.len(), baked.objects.len());
        state.visible[0] = false;
        state.lights[0].on = false;
        let composed = compose::compose_state(&baked, &index, &state, Model::Exact);
        let reference = bake::rebake(&scene, &options, &state);
        let (worst, at) = worst_relative_error(&reference, &composed, 1e-6);
        assert!(
            worst < 1e-4,
            "{bounces} bounces: compose is {worst:e} off rebake at texel {at}"
        );
        if bounces == 0 {
            // Hiding an object dirties the tiles its shadows and texels are on, not all.
            let initial = LightingState::initial(baked.lights.len(), baked.objects.len());
            let mut hidden = initial.clone();
            hidden.visible[1] = false;
            let dirty = dirty_tiles(
                &index,
                &term_weights(&baked, &initial, Model::Exact),
                &term_weights(&baked, &hidden, Model::Exact),
                &initial.visible,
                &hidden.visible,
            );
            assert!(!dirty.is_empty() && dirty.len() < baked.atlas.tile_count());
        }
    }
}

#[test]
fn a_sharded_bake_on_pages_merges_byte_for_byte() {
    use relight_core::bake::shard::{self, ShardSpec};
    use relight_core::bake::Plan;
    let scene = paged_scene();
    let options = options(2);
    let plan = Plan::new(&scene, &options);
    let whole = bake::bake(&scene, &options, &|_| {});
    let spec = |i| ShardSpec::new(i, 2).expect("a shard");
    let direct: Vec<_> = (0..2)
        .map(|i| shard::trace_direct(&plan, spec(i), &|_| {}))
        .collect();
    let unshadowed = shard::unshadowed_light(&plan, &direct).expect("complete");
    let bounce: Vec<_> = (0..2)
        .map(|i| shard::trace_bounce(&plan, spec(i), &unshadowed, &|_| {}).expect("traced"))
        .collect();
    let merged = shard::merge(&scene, &options, direct.clone(), bounce).expect("merged");
    assert!(merged == whole, "the merged bake on pages differs");
    // With the cells laid out once (stage layout) and shared by the bounce shards.
    let shared = shard::lay_out(&plan, &unshadowed).expect("laid out");
    let bounce: Vec<_> = (0..2)
        .map(|i| shard::trace_bounce_shared(&plan, spec(i), shared.clone(), &|_| {}))
        .collect::<Result<_, _>>()
        .expect("traced");
    let merged = shard::MergePlan::new(&scene, &options)
        .merge_with(direct, bounce, Some(shared))
        .expect("merged");
    assert!(
        merged == whole,
        "the merged bake on pages, with the layout stage, differs"
    );
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_api_and_the_routes_address_pages() {
    let scene = paged_scene();
    let baked = bake::bake(&scene, &options(1), &|_| {});
    let atlas = baked.atlas;
    let server = TestApp::new(Session::new(baked, Model::Exact, None).expect("a session"));
    let view: SceneView = server.get_json("/api/scene").await;
    assert_eq!(
        (
            view.atlas.pages,
            view.atlas.page_height,
            view.atlas.page_tiles_y
        ),
        (2, 128, 8)
    );
    assert_eq!(view.atlas.height, 256);
    assert!(view.meshes.iter().all(|m| !m.pages.is_empty()));
    let on_second: Vec<_> = view
        .meshes
        .iter()
        .filter(|m| m.pages.contains(&1))
        .collect();
    assert!(!on_second.is_empty(), "no mesh on page 1");

    // A page's light map is its rows of the whole one, PNG and EXR alike.
    let whole = server.get("/api/lightmap.png").await;
    assert_eq!(whole.status(), StatusCode::OK);
    let whole = image::load_from_memory(&whole.bytes().await.expect("bytes"))
        .expect("a PNG")
        .to_rgba8();
    assert_eq!(whole.dimensions(), (128, 256));
    for page in 0..2u32 {
        let reply = server.get(&format!("/api/lightmap.png?page={page}")).await;
        assert_eq!(reply.status(), StatusCode::OK);
        let image = image::load_from_memory(&reply.bytes().await.expect("bytes"))
            .expect("a PNG")
            .to_rgba8();
        assert_eq!(image.dimensions(), (128, 128));
        let rows = whole.as_raw().len() / 2;
        let start = page as usize * rows;
        assert!(
            image.as_raw()[..] == whole.as_raw()[start..start + rows],
            "page {page}"
        );
        let exr = server.get(&format!("/api/lightmap.exr?page={page}")).await;
        assert_eq!(exr.status(), StatusCode::OK);
    }
    // A tile named by its page is the tile of the stacked atlas below it.
    for (tx, ty) in [(0, 0), (3, 5), (7, 7)] {
        let paged = server
            .get(&format!("/api/tiles/{tx}/{ty}.png?page=1"))
            .await;
        assert_eq!(paged.status(), StatusCode::OK);
        let stacked = server.get(&format!("/api/tiles/{tx}/{}.png", ty + 8)).await;
        assert_eq!(
            paged.bytes().await.expect("bytes"),
            stacked.bytes().await.expect("bytes")
        );
    }
    for (path, status) in [
        ("/api/lightmap.png?page=2", StatusCode::NOT_FOUND),
        ("/api/lightmap.png?page=x", StatusCode::BAD_REQUEST),
        ("/api/tiles/0/8.png?page=1", StatusCode::NOT_FOUND),
        ("/api/tiles/0/0.png?page=-1", StatusCode::BAD_REQUEST),
    ] {
        let reply = server.get(path).await;
        assert_eq!(reply.status(), status, "{path}");
        let body = reply.text().await.expect("text");
        assert!(body.contains("page"), "{path}: {body}");
    }
    assert_eq!(atlas.pages, 2);
}

#[test]
fn compose_writes_one_page_and_a_one_page_bake_records_no_pages() {
    let dir = temp_dir();
    let bake_dir = dir.path().join("paged.bake");
    let scene = repo_path("scenes/cornell.gltf");
    let common = [
        "--atlas-size",
        "128",
        "--tile-size",
        "16",
        "--uv",
        "auto",
        "--subsamples",
        "1",
        "--area-samples",
        "2",
        "--bounces",
        "0",
    ];
    let mut args = vec!["bake", scene.to_str().expect("a path"), "-o"];
    let bake_arg = bake_dir.to_string_lossy().to_string();
    args.push(&bake_arg);
    args.extend_from_slice(&common);
    args.extend_from_slice(&["--texels-per-unit", "12"]);
    let baked = run_relight(&args);
    assert!(
        baked.status.success(),
        "{}",
        String::from_utf8_lossy(&baked.stderr)
    );
    let manifest: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(bake_dir.join("manifest.json")).expect("a manifest"),
    )
    .expect("JSON");
    assert_eq!(manifest["atlas"]["pages"], 2, "{}", manifest["atlas"]);
    let whole = dir.path().join("whole.exr");
    let page = dir.path().join("page1.exr");
    for (output, extra) in [(&whole, None), (&page, Some("1"))] {
        let output = output.to_string_lossy().to_string();
        let mut args = vec!["compose", &bake_arg, "-o", &output];
        if let Some(page) = extra {
            args.extend_from_slice(&["--page", page]);
        }
        let composed = run_relight(&args);
        assert!(
            composed.status.success(),
            "{}",
            String::from_utf8_lossy(&composed.stderr)
        );
    }
    let read = |path: &std::path::Path| {
        relight_core::encode::decode_exr(&std::fs::read(path).expect("written")).expect("an EXR")
    };
    let ((width, height, whole), (page_width, page_height, page)) = (read(&whole), read(&page));
    assert_eq!((width, height), (128, 256));
    assert_eq!((page_width, page_height), (128, 128));
    let half = whole.len() / 2;
    assert!(page[..] == whole[half..], "page 1 is not the lower half");
    let past = run_relight(["compose", &bake_arg, "-o", "/tmp/never.exr", "--page", "2"]);
    assert!(!past.status.success());
    assert!(String::from_utf8_lossy(&past.stderr).contains("--page 2: the bake has 2 pages"));

    // One page: nothing about pages in the manifest, as before pages existed.
    let one = dir.path().join("one.bake");
    let one_arg = one.to_string_lossy().to_string();
    let mut args = vec!["bake", scene.to_str().expect("a path"), "-o", &one_arg];
    args.extend_from_slice(&common);
    let baked = run_relight(&args);
    assert!(
        baked.status.success(),
        "{}",
        String::from_utf8_lossy(&baked.stderr)
    );
    let manifest = std::fs::read_to_string(one.join("manifest.json")).expect("a manifest");
    assert!(
        !manifest.contains("pages"),
        "a one-page manifest names pages"
    );
}

#[test]
fn pages_asked_for_take_the_densest_layout_that_fits_them() {
    let path = repo_path("scenes/cornell.gltf");
    let asked = |pages: Option<u32>| SceneOverrides {
        atlas_size: Some(128),
        tile_size: Some(16),
        uv: Some(UvSource::Auto),
        pages,
        ..SceneOverrides::default()
    };
    let one = load_scene(&path, &asked(None)).expect("one page");
    let three = load_scene(&path, &asked(Some(3))).expect("three pages");
    assert_eq!((one.atlas.pages, three.atlas.pages), (1, 3));
    assert_eq!(three.atlas.height, 3 * 128);
    let density = |scene: &Scene| {
        scene
            .report
            .unwrap
            .as_ref()
            .expect("unwrapped")
            .texels_per_unit
    };
    // Three pages hold up to three times the texels: the density rises, by at most √3.
    let ratio = density(&three) / density(&one);
    assert!(
        ratio > 1.2 && ratio <= 3f32.sqrt() + 1e-3,
        "density {} on 3 pages against {} on one",
        density(&three),
        density(&one)
    );
    // And the layout on three pages really is denser: more covered texels.
    let covered = |scene: &Scene| {
        let texels = bake::TexelMap::build(scene, &fast_options());
        texels.owner_mesh.iter().filter(|&&m| m != u32::MAX).count()
    };
    assert!(covered(&three) > covered(&one));
    for bad in [Some(0), Some(65)] {
        let error = load_scene(&path, &asked(bad)).expect_err("refused");
        assert!(error.to_string().contains("--pages"), "{error}");
    }
    let both = SceneOverrides {
        texels_per_unit: Some(10.0),
        ..asked(Some(2))
    };
    let error = load_scene(&path, &both).expect_err("refused");
    assert!(error.to_string().contains("give one"), "{error}");
    // File UVs are not unwrapped: --pages is noted as not used.
    let file_uvs = load_scene(
        &path,
        &SceneOverrides {
            pages: Some(2),
            ..SceneOverrides::default()
        },
    )
    .expect("loads");
    assert_eq!(file_uvs.atlas.pages, 1);
    assert!(file_uvs
        .report
        .notes
        .iter()
        .any(|n| n.contains("--pages applies to unwrapped meshes")));
}

//! The HTTP API: every route, EXR and PNG decoded and compared with a from-scratch compose,
//! the ETag/304 path, the change feed (`/api/changes` and the SSE stream), and every kind of
//! bad input answered with its status and an `{"error"}` body, leaving the state and version
//! as they were. Request and response shapes go through the router in process
//! (`support::TestApp`, `tower::ServiceExt::oneshot`); the SSE stream, where the socket is the
//! point, against a real server on an ephemeral port with reqwest as the client.
//!
//! Here: the scene, state, health and metrics routes, the listings, the three.js example, and
//! what the parts share. `formats`: every format of atlas and tile after changes; `etags`:
//! versions and 304; `change_feed`: `/api/changes` and the event stream; `refusals`: bad
//! input; `bundle`: `/api/bundle`.

mod bundle;
mod change_feed;
mod etags;
mod formats;
mod refusals;

use relight_core::cache::Model;
use relight_core::live::Session;
use relight_server::api::{AppliedView, SceneView, StateView};
use reqwest::{Method, StatusCode};
use serde_json::{json, Value};

use crate::support::{first_modifiable, gallery_bake, Reply, TestApp};

async fn start(model: Model) -> TestApp {
    TestApp::new(Session::new(gallery_bake(), model, None).expect("session"))
}

async fn get(server: &TestApp, path: &str) -> Reply {
    server.get(path).await
}

async fn get_json<T: serde::de::DeserializeOwned>(server: &TestApp, path: &str) -> T {
    server.get_json(path).await
}

async fn send(server: &TestApp, method: Method, path: &str, body: String) -> Reply {
    server.send(method, path, body).await
}

async fn change(server: &TestApp, method: Method, path: &str, body: Value) -> AppliedView {
    server.change(method, path, body).await
}

/// A response header as text ("" if absent), from either kind of response.
fn header(headers: &axum::http::HeaderMap, name: &str) -> String {
    headers
        .get(name)
        .and_then(|v| v.to_str().ok())
        .unwrap_or_default()
        .to_string()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn scene_state_health_and_metrics() {
    let server = start(Model::Exact).await;
    let bake = server.session().bake().clone();

    let health: Value = get_json(&server, "/api/health").await;
    assert_eq!(
        health,
        json!({"status": "ok", "version": 0, "epoch": server.session().epoch()})
    );

    // The contract's field names, checked on the raw JSON.
    let raw: Value = get_json(&server, "/api/scene").await;
    assert_eq!(raw["version"], 0);
    assert_eq!(raw["model"], "exact");
    assert_eq!(raw["atlas"]["width"], 256);
    assert_eq!(raw["atlas"]["height"], 256);
    assert_eq!(raw["atlas"]["tile_size"], 32);
    let light = &raw["lights"][0];
    for field in [
        "name",
        "kind",
        "on",
        "intensity",
        "static",
        "in_base",
        "emission",
    ] {
        assert!(light.get(field).is_some(), "light field {field}");
    }
    assert!(raw["objects"][0]["name"].is_string() && raw["objects"][0]["visible"] == true);
    assert!(
        raw["meshes"][0]["name"].is_string()
            && raw["meshes"][0]["uv_scale_offset"].as_array().map(Vec::len) == Some(4)
    );
    let scene: SceneView = serde_json::from_value(raw).expect("scene view");
    assert_eq!(scene.lights.len(), bake.lights.len());
    assert_eq!(scene.objects.len(), bake.objects.len());
    assert_eq!(scene.meshes.len(), bake.meshes.len());
    assert_eq!((scene.atlas.tiles_x, scene.atlas.tiles_y), (8, 8));
    assert!(
        scene.objects.iter().all(|o| !o.tiles.is_empty()),
        "every object owns texels on some tile"
    );

    let state: StateView = get_json(&server, "/api/state").await;
    assert_eq!(state.version, 0);
    assert_eq!(
        state.lights.len(),
        bake.lights.iter().filter(|l| !l.is_static).count(),
        "static lights are not settable"
    );
    assert!(state
        .lights
        .values()
        .all(|l| l.on && l.intensity == [1.0; 3]));
    assert!(state.objects.values().all(|o| o.visible));

    // A change, then the metrics count it.
    let light = first_modifiable(&scene);
    let applied = change(
        &server,
        Method::PATCH,
        &format!("/api/lights/{light}"),
        json!({"on": false}),
    )
    .await;
    assert_eq!(applied.version, 1);
    let response = get(&server, "/metrics").await;
    assert!(header(response.headers(), "content-type").starts_with("text/plain; version=0.0.4"));
    let text = response.text().await.expect("text");
    for needle in [
        "relight_http_requests_total{method=\"GET\",route=\"/api/scene\",status=\"200\"} 1",
        "relight_http_requests_total{method=\"PATCH\",route=\"/api/lights/{name}\",status=\"200\"} 1",
        "relight_http_response_bytes_total{route=\"/api/scene\"}",
        "relight_changes_total{changed=\"true\"} 1",
        "relight_recomposite_seconds_count 1",
        "relight_dirty_tiles_count 1",
        "relight_version 1",
        "relight_tiles 64",
    ] {
        assert!(text.contains(needle), "metrics lack {needle:?}:\n{text}");
    }
    // Every sample line is `name{labels} number` or `name number`.
    for line in text.lines().filter(|l| !l.starts_with('#')) {
        let value = line.rsplit(' ').next().unwrap_or_default();
        assert!(value.parse::<f64>().is_ok(), "bad sample line {line:?}");
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn one_number_sets_every_channel_of_an_intensity_and_the_listings_answer() {
    let server = start(Model::Exact).await;
    let scene: SceneView = get_json(&server, "/api/scene").await;
    let light = first_modifiable(&scene);
    // The listings say what /api/scene says.
    let lights: Value = get_json(&server, "/api/lights").await;
    assert_eq!(
        lights["lights"],
        serde_json::to_value(&scene.lights).expect("lights")
    );
    let objects: Value = get_json(&server, "/api/objects").await;
    assert_eq!(
        objects["objects"],
        serde_json::to_value(&scene.objects).expect("objects")
    );
    assert_eq!(objects["version"], json!(0));
    let path = format!("/api/lights/{light}");
    let applied = change(&server, Method::PATCH, &path, json!({"intensity": 2})).await;
    assert_eq!(applied.state.lights[&light].intensity, [2.0; 3]);
    let applied = change(&server, Method::PATCH, &path, json!({"intensity": 0.5})).await;
    assert_eq!(applied.state.lights[&light].intensity, [0.5; 3]);
    let applied = change(
        &server,
        Method::POST,
        "/api/state",
        json!({"lights": {light.clone(): {"intensity": 3}}}),
    )
    .await;
    assert_eq!(applied.state.lights[&light].intensity, [3.0; 3]);
}

/// The three.js example page is served from the binary, three.js from its npm package
/// directory; without the package, its files answer 404 naming the install command (the page
/// itself still loads and shows that error). The page in Chromium: tests/browser/three.test.mjs.
#[tokio::test]
async fn the_three_example_names_what_is_missing_without_three() {
    let missing = crate::support::temp_dir();
    let app = relight_server::AppState::with_three_dir(
        Session::new(gallery_bake(), Model::Exact, None).expect("session"),
        relight_server::SceneGlb::unavailable("not needed here"),
        missing.path().join("three"),
    );
    let server = TestApp::with_app(app);
    let page = get(&server, "/examples/three/").await;
    assert_eq!(page.status(), StatusCode::OK);
    assert!(page.text().await.expect("text").contains("importmap"));
    let script = get(&server, "/examples/three/main.js").await;
    assert_eq!(script.status(), StatusCode::OK);
    assert!(header(script.headers(), "content-type").contains("javascript"));
    let vendor = get(&server, "/examples/three/vendor/build/three.module.js").await;
    assert_eq!(vendor.status(), StatusCode::NOT_FOUND);
    let error: Value = vendor.json().await.expect("an error body");
    let text = error["error"].as_str().unwrap_or_default();
    assert!(
        text.contains("npm ci --prefix web/three") && text.contains("--three-dir"),
        "{text}"
    );
    // The package in the source tree, where the browser tests install it.
    let installed = relight_server::default_three_dir();
    if installed.join("package.json").is_file() {
        let server = start(Model::Exact).await;
        let module = get(&server, "/examples/three/vendor/build/three.module.js").await;
        assert_eq!(module.status(), StatusCode::OK);
        assert!(!module.bytes().await.expect("body").is_empty());
        for refused in ["package.json", "build/three.cjs", "..%2Fpackage.json"] {
            let answer = get(&server, &format!("/examples/three/vendor/{refused}")).await;
            assert_eq!(answer.status(), StatusCode::NOT_FOUND, "{refused}");
        }
    }
}

//! The HTTP API: every route, EXR and PNG decoded and compared with a from-scratch compose,
//! the ETag/304 path, the change feed (`/api/changes` and the SSE stream), and every kind of
//! bad input answered with its status and an `{"error"}` body, leaving the state and version
//! as they were. Request and response shapes go through the router in process
//! (`support::TestApp`, `tower::ServiceExt::oneshot`); the SSE stream, where the socket is the
//! point, against a real server on an ephemeral port with reqwest as the client.

use std::collections::BTreeSet;

use relight_core::cache::Model;
use relight_core::encode;
use relight_core::live::Session;
use relight_server::api::{AppliedView, ChangesView, SceneView, StateView};
use reqwest::{Method, StatusCode};
use serde_json::{json, Value};

use crate::support::{
    bits, expected_atlas, expected_tile, first_modifiable, gallery_bake, state_from_view, Reply,
    TestApp, TestServer,
};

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
async fn changes_are_visible_to_the_next_get_in_every_format() {
    for model in [Model::Exact, Model::Poster] {
        let server = start(model).await;
        let session = server.session();
        let (bake, index) = (session.bake(), session.index());
        let scene: SceneView = get_json(&server, "/api/scene").await;
        let light = first_modifiable(&scene);
        let object = scene.objects[2].name.clone();

        change(
            &server,
            Method::PATCH,
            &format!("/api/lights/{light}"),
            json!({"intensity": [2.0, 0.5, 1.25]}),
        )
        .await;
        change(
            &server,
            Method::PATCH,
            &format!("/api/objects/{object}"),
            json!({"visible": false}),
        )
        .await;
        let applied = change(
            &server,
            Method::POST,
            "/api/state",
            json!({"lights": {scene.lights[2].name.clone(): {"on": false}}, "objects": {scene.objects[0].name.clone(): {"visible": false}}}),
        )
        .await;
        assert_eq!(applied.version, 3);
        let state: StateView = get_json(&server, "/api/state").await;
        assert_eq!(state, applied.state);
        assert_eq!(state.lights[&light].intensity, [2.0, 0.5, 1.25]);
        assert!(!state.objects[&object].visible && !state.objects[&scene.objects[0].name].visible);
        let expected = expected_atlas(bake, index, &state_from_view(bake, &state), model);

        // EXR f32: bit for bit.
        let response = get(&server, "/api/lightmap.exr").await;
        assert_eq!(response.status(), StatusCode::OK);
        assert_eq!(header(response.headers(), "content-type"), "image/x-exr");
        assert_eq!(header(response.headers(), "x-relight-version"), "3");
        let (w, h, rgba) = encode::decode_exr(&response.bytes().await.expect("body")).expect("EXR");
        assert_eq!((w, h), (256, 256));
        assert_eq!(
            bits(&rgba),
            bits(&expected.rgba),
            "{model:?}: the served EXR is the state's compose"
        );
        // EXR f16: within f16 rounding.
        let (_, _, half) = encode::decode_exr(
            &get(&server, "/api/lightmap.exr?half=true")
                .await
                .bytes()
                .await
                .expect("body"),
        )
        .expect("EXR");
        for (got, want) in half.iter().zip(&expected.rgba) {
            let want = want.min(encode::exr_codec::F16_MAX);
            assert!(
                (got - want).abs() <= want.abs() * 1e-3 + 1e-7,
                "f16 {got} vs {want}"
            );
        }
        // PNG at the default exposure: within the PNG tolerance of encoding the compose (the
        // tiles' served pixels); at another exposure: the pixels of encoding the compose.
        let tolerance = session.options().png_tolerance;
        for (query, exposure, allowed) in [
            ("", session.default_exposure(), tolerance),
            ("?exposure=0.05", 0.05, 0),
        ] {
            let response = get(&server, &format!("/api/lightmap.png{query}")).await;
            assert_eq!(header(response.headers(), "content-type"), "image/png");
            let served = encode::decode_png(&response.bytes().await.expect("body")).expect("PNG");
            let wanted = encode::decode_png(
                &encode::encode_png(256, 256, &expected.rgba, exposure).expect("encode"),
            )
            .expect("PNG");
            assert_within(
                &served.2,
                &wanted.2,
                allowed,
                &format!("{model:?}: PNG{query}"),
            );
        }
        // Every tile, both formats.
        let state = state_from_view(bake, &state);
        for tile in 0..bake.atlas.tile_count() as u32 {
            let [tx, ty] = session.bake().atlas.tile_coords(tile);
            let want = expected_tile(bake, index, &state, model, tile);
            let exr = get(&server, &format!("/api/tiles/{tx}/{ty}.exr"))
                .await
                .bytes()
                .await
                .expect("body");
            let (w, h, rgba) = encode::decode_exr(&exr).expect("tile EXR");
            assert_eq!((w, h), (32, 32));
            assert_eq!(bits(&rgba), bits(&want), "tile ({tx}, {ty}) EXR");
            let png = get(&server, &format!("/api/tiles/{tx}/{ty}.png"))
                .await
                .bytes()
                .await
                .expect("body");
            let wanted = encode::png_pixels(&want, session.default_exposure());
            let (_, _, served) = encode::decode_png(&png).expect("PNG");
            assert_within(
                &served,
                &wanted,
                tolerance,
                &format!("tile ({tx}, {ty}) PNG"),
            );
        }
        // A tile at another exposure, and a tile as f16.
        let png = get(&server, "/api/tiles/1/1.png?exposure=0.2")
            .await
            .bytes()
            .await
            .expect("body");
        let want = expected_tile(bake, index, &state, model, 9);
        assert_eq!(
            png.as_ref(),
            encode::encode_png(32, 32, &want, 0.2)
                .expect("encode")
                .as_slice()
        );
        let (_, _, half) = encode::decode_exr(
            &get(&server, "/api/tiles/1/1.exr?half=true")
                .await
                .bytes()
                .await
                .expect("body"),
        )
        .expect("EXR");
        assert!(half
            .iter()
            .zip(&want)
            .all(|(g, w)| (g - w).abs() <= w.abs() * 1e-3 + 1e-7));
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn tiles_carry_their_version_and_answer_304() {
    let server = start(Model::Exact).await;
    let scene: SceneView = get_json(&server, "/api/scene").await;
    // ETags are "EPOCH-VERSION", the epoch drawn anew at every start.
    let health: serde_json::Value = get_json(&server, "/api/health").await;
    let epoch = health["epoch"].as_str().expect("an epoch").to_string();
    assert_eq!(epoch.len(), 12, "{epoch}");
    let tag = |version: u64| format!("\"{epoch}-{version}\"");
    // Hide an object: its own tiles change, and the tiles no term of it reaches do not.
    let object = &scene.objects[0];
    let applied = change(
        &server,
        Method::PATCH,
        &format!("/api/objects/{}", object.name),
        json!({"visible": false}),
    )
    .await;
    let dirty: BTreeSet<[u32; 2]> = applied.dirty_tiles.iter().copied().collect();
    assert!(object.tiles.iter().all(|t| dirty.contains(t)));
    let clean = (0..8u32)
        .flat_map(|ty| (0..8u32).map(move |tx| [tx, ty]))
        .find(|t| !dirty.contains(t))
        .expect("a clean tile");
    let [dx, dy] = object.tiles[0];
    let [cx, cy] = clean;

    for extension in ["png", "exr"] {
        let dirty_path = format!("/api/tiles/{dx}/{dy}.{extension}");
        let clean_path = format!("/api/tiles/{cx}/{cy}.{extension}");
        let response = get(&server, &dirty_path).await;
        assert_eq!(
            header(response.headers(), "etag"),
            tag(1),
            "a dirtied tile's ETag is the version that changed it"
        );
        assert_eq!(header(response.headers(), "x-relight-version"), "1");
        let response = get(&server, &clean_path).await;
        assert_eq!(
            header(response.headers(), "etag"),
            tag(0),
            "an untouched tile keeps version 0"
        );

        let matching = [
            tag(1),
            format!("W/{}", tag(1)),
            format!("{}, {}", tag(7), tag(1)),
            "*".to_string(),
        ];
        for condition in &matching {
            let response = server
                .get_with(&dirty_path, ("If-None-Match", condition))
                .await;
            assert_eq!(
                response.status(),
                StatusCode::NOT_MODIFIED,
                "If-None-Match: {condition}"
            );
            assert_eq!(header(response.headers(), "etag"), tag(1));
            assert!(response.bytes().await.expect("body").is_empty());
        }
        for stale in [tag(0), "\"1\"".to_string(), "\"other-1\"".to_string()] {
            let response = server
                .get_with(&dirty_path, ("If-None-Match", &stale))
                .await;
            assert_eq!(
                response.status(),
                StatusCode::OK,
                "a stale or foreign ETag {stale} gets the new tile"
            );
        }
    }
    // Another change that does not touch the clean tile: it still answers 304 to "0".
    let light = first_modifiable(&scene);
    change(
        &server,
        Method::PATCH,
        &format!("/api/lights/{light}"),
        json!({"intensity": [1.5, 1.5, 1.5]}),
    )
    .await;
    let stale = server
        .get_with(
            &format!("/api/tiles/{dx}/{dy}.png"),
            ("If-None-Match", &tag(1)),
        )
        .await;
    let etag = header(stale.headers(), "etag");
    assert_eq!(
        stale.status() == StatusCode::NOT_MODIFIED,
        etag == tag(1),
        "304 exactly when the tile did not change again"
    );
    // The atlas carries the newest tile version as its ETag.
    let response = get(&server, "/api/lightmap.exr").await;
    let atlas_tag = header(response.headers(), "etag");
    assert_eq!(atlas_tag, tag(2));
    let response = server
        .get_with("/api/lightmap.png", ("If-None-Match", &atlas_tag))
        .await;
    assert_eq!(response.status(), StatusCode::NOT_MODIFIED);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn change_feed_lists_what_changed_and_streams_it() {
    // A real server: the event stream is read from the socket as it arrives.
    let server =
        TestServer::start(Session::new(gallery_bake(), Model::Exact, None).expect("session")).await;
    let scene: SceneView = server.get_json("/api/scene").await;
    let modifiable: Vec<String> = scene
        .lights
        .iter()
        .filter(|l| !l.is_static)
        .map(|l| l.name.clone())
        .collect();

    // Subscribe first; the stream opens with the version it starts from.
    let mut events = server.get("/api/events").await;
    assert_eq!(events.status(), StatusCode::OK);
    assert!(header(events.headers(), "content-type").starts_with("text/event-stream"));
    let mut buffer = String::new();
    let hello = next_event(&mut events, &mut buffer).await;
    assert_eq!(hello, ("hello".to_string(), json!({"version": 0})));

    let mut applied = Vec::new();
    applied.push(
        server
            .change(
                Method::PATCH,
                &format!("/api/lights/{}", modifiable[0]),
                json!({"on": false}),
            )
            .await,
    );
    // A no-op: no version, no event.
    applied.push(
        server
            .change(
                Method::PATCH,
                &format!("/api/lights/{}", modifiable[0]),
                json!({"on": false}),
            )
            .await,
    );
    applied.push(
        server
            .change(
                Method::PATCH,
                &format!("/api/objects/{}", scene.objects[3].name),
                json!({"visible": false}),
            )
            .await,
    );
    applied.push(server.change(Method::POST, "/api/state", json!({"lights": {modifiable[1].clone(): {"intensity": [0.25, 0.25, 0.25]}, modifiable[0].clone(): {"on": true}}})).await);
    assert_eq!(
        applied.iter().map(|a| a.version).collect::<Vec<_>>(),
        vec![1, 1, 2, 3]
    );
    assert!(!applied[1].changed && applied[1].dirty_tiles.is_empty());

    // The stream: one event per version, carrying that version's dirty tiles.
    for (version, expected) in [(1, &applied[0]), (2, &applied[2]), (3, &applied[3])] {
        let (name, data) = next_event(&mut events, &mut buffer).await;
        assert_eq!(name, "change");
        let view: ChangesView = serde_json::from_value(data).expect("change event");
        assert_eq!(view.version, version);
        assert_eq!(view.tiles, expected.dirty_tiles);
        assert!(!view.complete_reload);
    }

    // /api/changes: the union of the dirty sets after each version.
    let union = |from: usize| -> Vec<[u32; 2]> {
        let mut tiles: Vec<[u32; 2]> = applied[from..]
            .iter()
            .flat_map(|a| a.dirty_tiles.iter().copied())
            .collect();
        tiles.sort_by_key(|[tx, ty]| (*ty, *tx));
        tiles.dedup();
        tiles
    };
    for (since, from) in [(0, 0), (1, 2), (2, 3)] {
        let changes: ChangesView = server
            .get_json(&format!("/api/changes?since={since}"))
            .await;
        assert_eq!(changes.version, 3);
        assert_eq!(changes.tiles, union(from), "since {since}");
        assert!(!changes.complete_reload);
    }
    let changes: ChangesView = server.get_json("/api/changes?since=3").await;
    assert!(changes.tiles.is_empty() && !changes.complete_reload);
    let changes: ChangesView = server.get_json("/api/changes?since=99").await;
    assert!(
        changes.complete_reload && changes.tiles.len() == 64,
        "a version from the future reloads everything"
    );
}

/// A request the server must refuse, with its status and a word its error must mention.
struct Refusal {
    method: Method,
    path: String,
    body: String,
    status: StatusCode,
    mention: String,
}

/// A request, to be completed by what the answer must be (`refused`).
struct Request {
    method: Method,
    path: String,
    body: String,
}

fn request(method: Method, path: impl Into<String>, body: impl Into<String>) -> Request {
    Request {
        method,
        path: path.into(),
        body: body.into(),
    }
}

impl Request {
    fn refused(self, status: StatusCode, mention: impl Into<String>) -> Refusal {
        Refusal {
            method: self.method,
            path: self.path,
            body: self.body,
            status,
            mention: mention.into(),
        }
    }
}

/// Reads the next server-sent event (skipping keep-alive comments): (event name, JSON data).
async fn next_event(response: &mut reqwest::Response, buffer: &mut String) -> (String, Value) {
    loop {
        if let Some(end) = buffer.find("\n\n") {
            let block: String = buffer.drain(..end + 2).collect();
            let mut name = String::from("message");
            let mut data = String::new();
            for line in block.lines() {
                if let Some(value) = line.strip_prefix("event:") {
                    name = value.trim().to_string();
                } else if let Some(value) = line.strip_prefix("data:") {
                    data.push_str(value.trim());
                }
            }
            if data.is_empty() {
                continue;
            }
            return (
                name,
                serde_json::from_str(&data).expect("event data is JSON"),
            );
        }
        let chunk = tokio::time::timeout(std::time::Duration::from_secs(10), response.chunk())
            .await
            .expect("an event within 10 s")
            .expect("stream")
            .expect("the stream stays open");
        buffer.push_str(&String::from_utf8_lossy(&chunk));
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn bad_input_is_refused_by_name_and_changes_nothing() {
    let server = start(Model::Exact).await;
    let scene: SceneView = get_json(&server, "/api/scene").await;
    let light = first_modifiable(&scene);
    let static_light = scene
        .lights
        .iter()
        .find(|l| l.is_static)
        .expect("the gallery has a static light")
        .name
        .clone();
    let object = scene.objects[0].name.clone();
    // Move off the initial state first, so "unchanged" is not "initial".
    change(
        &server,
        Method::PATCH,
        &format!("/api/lights/{light}"),
        json!({"intensity": [3.0, 2.0, 1.0]}),
    )
    .await;
    let before: StateView = get_json(&server, "/api/state").await;
    let before_tiles = server.session().tiles().snapshot();

    // The light's name with its last letter dropped: the answer suggests the light.
    let typo: String = light.chars().take(light.chars().count() - 1).collect();
    let light_path = format!("/api/lights/{light}");
    let object_path = format!("/api/objects/{object}");
    let huge = format!(
        "{{\"lights\": {{\"{light}\": {{\"on\": true}}}}, \"pad\": \"{}\"}}",
        "x".repeat(100_000)
    );
    let cases: Vec<Refusal> = vec![
        request(Method::PATCH, "/api/lights/no_such_light", r#"{"on": false}"#).refused(StatusCode::NOT_FOUND, "no_such_light"),
        request(Method::PATCH, "/api/objects/no_such_object", r#"{"visible": false}"#).refused(StatusCode::NOT_FOUND, "no_such_object"),
        request(Method::PATCH, format!("/api/lights/{object}"), r#"{"on": false}"#).refused(StatusCode::NOT_FOUND, "no light"),
        request(Method::PATCH, format!("/api/lights/{typo}"), r#"{"on": false}"#).refused(StatusCode::NOT_FOUND, format!("did you mean \"{light}\"")),
        request(Method::PATCH, format!("/api/lights/{static_light}"), r#"{"on": false}"#).refused(StatusCode::CONFLICT, "static"),
        request(Method::PATCH, &light_path, r#"{"on": fal"#).refused(StatusCode::BAD_REQUEST, "malformed JSON"),
        request(Method::PATCH, &light_path, "").refused(StatusCode::BAD_REQUEST, "empty"),
        request(Method::PATCH, &light_path, r#"{"intensity": [NaN, 1, 1]}"#).refused(StatusCode::BAD_REQUEST, "malformed JSON"),
        request(Method::PATCH, &light_path, r#"[true]"#).refused(StatusCode::UNPROCESSABLE_ENTITY, "JSON object"),
        request(Method::PATCH, &light_path, r#"{"on": "yes"}"#).refused(StatusCode::UNPROCESSABLE_ENTITY, "expected a boolean"),
        request(Method::PATCH, &light_path, r#"{"onn": false}"#).refused(StatusCode::UNPROCESSABLE_ENTITY, "unknown field `onn`"),
        request(Method::PATCH, &light_path, r#"{}"#).refused(StatusCode::UNPROCESSABLE_ENTITY, "nothing to change"),
        request(Method::PATCH, &light_path, r#"{"intensity": [1, 2]}"#).refused(StatusCode::UNPROCESSABLE_ENTITY, "invalid length 2"),
        request(Method::PATCH, &light_path, r#"{"intensity": "2"}"#).refused(StatusCode::UNPROCESSABLE_ENTITY, "invalid type"),
        request(Method::PATCH, &light_path, r#"{"intensity": -2}"#).refused(StatusCode::UNPROCESSABLE_ENTITY, "intensity"),
        request(Method::PATCH, &light_path, r#"{"intensity": [-1, 1, 1]}"#).refused(StatusCode::UNPROCESSABLE_ENTITY, "intensity"),
        request(Method::PATCH, &light_path, r#"{"intensity": [1, 1, 1e7]}"#).refused(StatusCode::UNPROCESSABLE_ENTITY, "1000000"),
        request(Method::PATCH, &light_path, r#"{"intensity": [1e39, 1, 1]}"#).refused(StatusCode::UNPROCESSABLE_ENTITY, "inf"),
        // Well-formed JSON out of any float's range, and a fourth channel: the shape, 422.
        request(Method::PATCH, &light_path, r#"{"intensity": [1e999, 1, 1]}"#).refused(StatusCode::UNPROCESSABLE_ENTITY, "out of range"),
        request(Method::PATCH, &light_path, r#"{"intensity": [1, 1, -1e999]}"#).refused(StatusCode::UNPROCESSABLE_ENTITY, "out of range"),
        request(Method::PATCH, &light_path, r#"{"intensity": [1, 1, 1, 1]}"#).refused(StatusCode::UNPROCESSABLE_ENTITY, "invalid length 4"),
        request(Method::PATCH, &light_path, r#"{"intensity": []}"#).refused(StatusCode::UNPROCESSABLE_ENTITY, "invalid length 0"),
        request(Method::PATCH, &light_path, r#"{"intensity": [1, "2", 3]}"#).refused(StatusCode::UNPROCESSABLE_ENTITY, "invalid type"),
        request(Method::PATCH, &light_path, r#"{"on": false, "on": true}"#).refused(StatusCode::UNPROCESSABLE_ENTITY, "duplicate field"),
        request(Method::POST, "/api/state", format!(r#"{{"lights": {{"{light}": {{"intensity": [2, 2, 2, 2]}}}}}}"#)).refused(StatusCode::UNPROCESSABLE_ENTITY, "invalid length 4"),
        // Malformed syntax stays 400, out-of-range numbers or not.
        request(Method::PATCH, &light_path, r#"{"on": false} trailing"#).refused(StatusCode::BAD_REQUEST, "malformed JSON"),
        request(Method::PATCH, &light_path, r#"{"intensity": [1e999, 1, 1]"#).refused(StatusCode::BAD_REQUEST, "malformed JSON"),
        request(Method::PATCH, &light_path, r#"{"intensity": [1e, 1, 1]}"#).refused(StatusCode::BAD_REQUEST, "malformed JSON"),
        request(Method::PATCH, &light_path, "   ").refused(StatusCode::BAD_REQUEST, "malformed JSON"),
        request(Method::PATCH, &light_path, r#"{"on": false, "intensity": [1, -0.5, 1]}"#).refused(StatusCode::UNPROCESSABLE_ENTITY, "intensity"),
        request(Method::PATCH, &object_path, r#"{"visible": 0}"#).refused(StatusCode::UNPROCESSABLE_ENTITY, "expected a boolean"),
        request(Method::PATCH, &object_path, r#"{}"#).refused(StatusCode::UNPROCESSABLE_ENTITY, "missing field `visible`"),
        // A batch with one bad change applies none of it.
        request(Method::POST, "/api/state", format!(
                r#"{{"lights": {{"{light}": {{"on": false}}, "no_such_light": {{"on": false}}}}}}"#
            )).refused(StatusCode::NOT_FOUND, "no_such_light"),
        request(Method::POST, "/api/state", format!(
                r#"{{"lights": {{"{light}": {{"on": false}}, "{static_light}": {{"on": true}}}}}}"#
            )).refused(StatusCode::CONFLICT, "static"),
        request(Method::POST, "/api/state", format!(
                r#"{{"lights": {{"{light}": {{"on": false}}}}, "objects": {{"{object}": {{"visible": "no"}}}}}}"#
            )).refused(StatusCode::UNPROCESSABLE_ENTITY, "expected a boolean"),
        request(Method::POST, "/api/state", format!(
                r#"{{"objects": {{"{object}": {{"visible": false}}}}, "lights": {{"{light}": {{"intensity": [1, 1, -1]}}}}}}"#
            )).refused(StatusCode::UNPROCESSABLE_ENTITY, "intensity"),
        request(Method::POST, "/api/state", r#"{"lights": []}"#).refused(StatusCode::UNPROCESSABLE_ENTITY, "invalid type"),
        request(Method::POST, "/api/state", huge).refused(StatusCode::PAYLOAD_TOO_LARGE, "larger than the limit"),
        // Reads.
        request(Method::GET, "/api/tiles/8/0.png", "").refused(StatusCode::NOT_FOUND, "outside the atlas"),
        request(Method::GET, "/api/tiles/0/8.exr", "").refused(StatusCode::NOT_FOUND, "outside the atlas"),
        request(Method::GET, "/api/tiles/4294967295/0.png", "").refused(StatusCode::NOT_FOUND, "outside the atlas"),
        request(Method::GET, "/api/tiles/x/0.png", "").refused(StatusCode::BAD_REQUEST, "tile x"),
        request(Method::GET, "/api/tiles/0/-1.png", "").refused(StatusCode::BAD_REQUEST, "tile y"),
        request(Method::GET, "/api/tiles/0/99999999999.png", "").refused(StatusCode::BAD_REQUEST, "tile y"),
        request(Method::GET, "/api/tiles/0/0.gif", "").refused(StatusCode::NOT_FOUND, "no tile file"),
        request(Method::GET, "/api/tiles/0/0", "").refused(StatusCode::NOT_FOUND, "no tile file"),
        request(Method::GET, "/api/tiles/0/0.png?exposure=-1", "").refused(StatusCode::BAD_REQUEST, "exposure"),
        request(Method::GET, "/api/tiles/0/0.exr?half=maybe", "").refused(StatusCode::BAD_REQUEST, "half"),
        request(Method::GET, "/api/tiles/0/0.exr?exposure=1", "").refused(StatusCode::BAD_REQUEST, "unknown query parameter"),
        request(Method::GET, "/api/lightmap.png?exposure=0", "").refused(StatusCode::BAD_REQUEST, "exposure"),
        request(Method::GET, "/api/lightmap.png?exposure=inf", "").refused(StatusCode::BAD_REQUEST, "exposure"),
        request(Method::GET, "/api/lightmap.png?exposure=bright", "").refused(StatusCode::BAD_REQUEST, "exposure"),
        request(Method::GET, "/api/lightmap.png?exposure=1&exposure=2", "").refused(StatusCode::BAD_REQUEST, "twice"),
        request(Method::GET, "/api/lightmap.exr?half=2", "").refused(StatusCode::BAD_REQUEST, "half"),
        request(Method::GET, "/api/lightmap.exr?format=tiff", "").refused(StatusCode::BAD_REQUEST, "unknown query parameter"),
        request(Method::GET, "/api/changes", "").refused(StatusCode::BAD_REQUEST, "since"),
        request(Method::GET, "/api/changes?since=abc", "").refused(StatusCode::BAD_REQUEST, "since"),
        request(Method::GET, "/api/changes?since=-1", "").refused(StatusCode::BAD_REQUEST, "since"),
        request(Method::GET, "/api/changes?since=1.5", "").refused(StatusCode::BAD_REQUEST, "since"),
        request(Method::GET, "/api/nothing", "").refused(StatusCode::NOT_FOUND, "no route"),
        request(Method::DELETE, "/api/state", "").refused(StatusCode::METHOD_NOT_ALLOWED, "not allowed"),
        request(Method::GET, "/api/lights/lamp", "").refused(StatusCode::METHOD_NOT_ALLOWED, "not allowed"),
    ];
    for Refusal {
        method,
        path,
        body,
        status,
        mention,
    } in cases
    {
        let response = send(&server, method.clone(), &path, body.clone()).await;
        let got = response.status();
        let text = response.text().await.expect("body");
        let shown = if body.len() > 80 {
            format!("{}…", &body[..80])
        } else {
            body
        };
        assert_eq!(got, status, "{method} {path} {shown} → {text}");
        let error: Value = serde_json::from_str(&text)
            .unwrap_or_else(|_| panic!("{method} {path}: not JSON: {text}"));
        let message = error["error"]
            .as_str()
            .unwrap_or_else(|| panic!("{method} {path}: no \"error\": {text}"));
        assert!(
            message.contains(&mention),
            "{method} {path} {shown}: {message:?} should mention {mention:?}"
        );
    }

    let after: StateView = get_json(&server, "/api/state").await;
    assert_eq!(after, before, "refused requests changed nothing");
    let after_tiles = server.session().tiles().snapshot();
    assert_eq!(after_tiles.version, before_tiles.version);
    assert!(
        after_tiles
            .tiles
            .iter()
            .zip(&before_tiles.tiles)
            .all(|(a, b)| std::sync::Arc::ptr_eq(a, b)),
        "no tile was replaced"
    );
    let health: Value = get_json(&server, "/api/health").await;
    assert_eq!(health["version"], before.version);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_change_must_be_sent_as_json() {
    // `curl -d '{"on":false}'` sends Content-Type: application/x-www-form-urlencoded, as a
    // cross-site form would: refused (415), and nothing changes. JSON with parameters passes.
    let server = start(Model::Exact).await;
    let scene: SceneView = get_json(&server, "/api/scene").await;
    let light = first_modifiable(&scene);
    let path = format!("/api/lights/{light}");
    for (content_type, mention) in [
        (
            Some("application/x-www-form-urlencoded"),
            "application/x-www-form-urlencoded",
        ),
        (Some("text/plain"), "text/plain"),
        (
            Some("multipart/form-data; boundary=x"),
            "multipart/form-data",
        ),
        (Some("application/jsonp"), "application/jsonp"),
        (None, "none was given"),
    ] {
        let headers: Vec<(&str, &str)> = content_type
            .map(|t| vec![("Content-Type", t)])
            .unwrap_or_default();
        let response = server
            .request(Method::PATCH, &path, &headers, r#"{"on":false}"#.into())
            .await;
        assert_eq!(
            response.status(),
            StatusCode::UNSUPPORTED_MEDIA_TYPE,
            "{content_type:?}"
        );
        let error: Value = response.json().await.expect("JSON");
        let message = error["error"].as_str().expect("an error");
        assert!(
            message.contains("application/json") && message.contains(mention),
            "{message}"
        );
    }
    for (method, path, body) in [
        (
            Method::PATCH,
            format!("/api/objects/{}", scene.objects[0].name),
            r#"{"visible":false}"#,
        ),
        (Method::POST, "/api/state".to_string(), r#"{"objects":{}}"#),
    ] {
        let response = server
            .request(
                method.clone(),
                &path,
                &[("Content-Type", "text/plain")],
                body.into(),
            )
            .await;
        assert_eq!(
            response.status(),
            StatusCode::UNSUPPORTED_MEDIA_TYPE,
            "{method} {path}"
        );
    }
    let state: StateView = get_json(&server, "/api/state").await;
    assert_eq!(state.version, 0, "refused changes changed nothing");

    for content_type in ["application/json", "Application/JSON; charset=utf-8"] {
        let response = server
            .request(
                Method::PATCH,
                &path,
                &[("Content-Type", content_type)],
                r#"{"on":false}"#.into(),
            )
            .await;
        assert_eq!(response.status(), StatusCode::OK, "{content_type}");
    }
    let state: StateView = get_json(&server, "/api/state").await;
    assert!(!state.lights[&light].on);
    assert_eq!(state.version, 1);
}

/// `served` and `wanted` (RGBA8) differ by at most `tolerance` in every colour byte and not
/// at all in alpha.
fn assert_within(served: &[u8], wanted: &[u8], tolerance: u8, what: &str) {
    assert_eq!(served.len(), wanted.len(), "{what}: sizes");
    for (i, (s, w)) in served.iter().zip(wanted).enumerate() {
        let allowed = if i % 4 == 3 { 0 } else { tolerance };
        assert!(
            s.abs_diff(*w) <= allowed,
            "{what}: byte {i} is {s}, the exact encoding's is {w} (tolerance {allowed})"
        );
    }
}

/// A bundle's JSON header and the bytes after it.
fn parse_bundle(body: &[u8]) -> (Value, &[u8]) {
    assert_eq!(
        &body[..4],
        relight_server::bundle::MAGIC,
        "a bundle starts RLB1"
    );
    let length = u32::from_le_bytes([body[4], body[5], body[6], body[7]]) as usize;
    let header: Value = serde_json::from_slice(&body[8..8 + length]).expect("the bundle's header");
    (header, &body[8 + length..])
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_bundle_brings_a_client_current_in_one_request() {
    let server = start(Model::Exact).await;
    let session = server.session();
    let scene: SceneView = get_json(&server, "/api/scene").await;
    let light = first_modifiable(&scene);
    assert_eq!(
        scene.png_tolerance,
        relight_core::live::DEFAULT_PNG_TOLERANCE
    );
    let epoch = session.epoch().to_string();

    // Nothing changed since 0: 304 for a client that names version 0 of this epoch, an empty
    // bundle for one that names nothing.
    let unchanged = server
        .get_with(
            "/api/bundle?since=0",
            ("If-None-Match", &format!("\"{epoch}-0\"")),
        )
        .await;
    assert_eq!(unchanged.status(), StatusCode::NOT_MODIFIED);
    let empty = get(&server, "/api/bundle?since=0").await;
    assert_eq!(empty.status(), StatusCode::OK);
    assert_eq!(
        header(empty.headers(), "content-type"),
        relight_server::bundle::CONTENT_TYPE
    );
    let body = empty.bytes().await.expect("body");
    let (head, _) = parse_bundle(&body);
    assert_eq!(head["tiles"], json!([]));
    assert_eq!(head["whole"], Value::Null);

    // Two changes: one bundle since 0 holds every tile either re-sent, each the bytes the
    // tile route serves now, and says the version it was read at.
    let path = format!("/api/lights/{light}");
    let off = change(&server, Method::PATCH, &path, json!({"on": false})).await;
    let dim = change(
        &server,
        Method::PATCH,
        &path,
        json!({"on": true, "intensity": [0.3, 0.3, 0.3]}),
    )
    .await;
    let reply = server
        .get_with(
            "/api/bundle?since=0",
            ("If-None-Match", &format!("\"{epoch}-0\"")),
        )
        .await;
    assert_eq!(reply.status(), StatusCode::OK);
    assert_eq!(
        header(reply.headers(), "x-relight-version"),
        dim.version.to_string()
    );
    let body = reply.bytes().await.expect("body");
    let (head, pngs) = parse_bundle(&body);
    assert_eq!(head["version"], json!(dim.version));
    assert_eq!(head["since"], json!(0));
    let mut wanted: Vec<[u32; 2]> = off
        .png_tiles
        .iter()
        .chain(&dim.png_tiles)
        .copied()
        .collect();
    wanted.sort_by_key(|[tx, ty]| (*ty, *tx));
    wanted.dedup();
    let tiles = head["tiles"].as_array().expect("tiles");
    if head["whole"].is_null() {
        let listed: Vec<[u32; 2]> = tiles
            .iter()
            .map(|t| {
                [
                    t["tx"].as_u64().unwrap_or(u64::MAX) as u32,
                    t["ty"].as_u64().unwrap_or(u64::MAX) as u32,
                ]
            })
            .collect();
        assert_eq!(listed, wanted, "the bundle holds exactly the re-sent tiles");
        for tile in tiles {
            let (offset, length) = (
                tile["offset"].as_u64().unwrap_or(0) as usize,
                tile["length"].as_u64().unwrap_or(0) as usize,
            );
            let png = &pngs[offset..offset + length];
            let (tx, ty) = (&tile["tx"], &tile["ty"]);
            let served = get(&server, &format!("/api/tiles/{tx}/{ty}.png")).await;
            let etag = header(served.headers(), "etag");
            assert_eq!(etag, format!("\"{epoch}-{}\"", tile["png_version"]));
            assert_eq!(
                png,
                served.bytes().await.expect("tile").as_ref(),
                "tile ({tx}, {ty})"
            );
        }
    } else {
        assert!(tiles.is_empty());
        let whole = &head["whole"];
        let png = &pngs[whole["offset"].as_u64().unwrap_or(0) as usize..]
            [..whole["length"].as_u64().unwrap_or(0) as usize];
        let served = get(&server, "/api/lightmap.png")
            .await
            .bytes()
            .await
            .expect("atlas");
        assert_eq!(
            png,
            served.as_ref(),
            "the bundle's whole atlas is the served one"
        );
    }

    // Caught up: 304 at the version the bundle said.
    let caught_up = server
        .get_with(
            &format!("/api/bundle?since={}", dim.version),
            ("If-None-Match", &format!("\"{epoch}-{}\"", dim.version)),
        )
        .await;
    assert_eq!(caught_up.status(), StatusCode::NOT_MODIFIED);
    // Another epoch's tag is no match.
    let other = server
        .get_with(
            &format!("/api/bundle?since={}", dim.version),
            (
                "If-None-Match",
                &format!("\"000000000000-{}\"", dim.version),
            ),
        )
        .await;
    assert_eq!(other.status(), StatusCode::OK);

    // A version the server never had: the whole atlas instead of tiles, never more bytes
    // than the whole-atlas PNG plus the header.
    let future = get(&server, &format!("/api/bundle?since={}", dim.version + 5)).await;
    let body = future.bytes().await.expect("body");
    let (head, pngs) = parse_bundle(&body);
    assert_eq!(head["tiles"], json!([]));
    let served = get(&server, "/api/lightmap.png")
        .await
        .bytes()
        .await
        .expect("atlas");
    assert_eq!(pngs, served.as_ref());

    // Bad input.
    for (query, status) in [
        ("", 400),
        ("?since=x", 400),
        ("?since=1&since=2", 400),
        ("?since=0&what=1", 400),
    ] {
        let reply = get(&server, &format!("/api/bundle{query}")).await;
        assert_eq!(reply.status().as_u16(), status, "/api/bundle{query}");
        let error: Value = reply.json().await.expect("an error body");
        assert!(error["error"].is_string(), "{error}");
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

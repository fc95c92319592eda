//! Tiles carry the version that last changed them as their ETag ("EPOCH-VERSION") and answer
//! 304 to a matching If-None-Match, a stale or foreign one getting the new tile; the atlas
//! carries the newest tile version.

use std::collections::BTreeSet;

use relight_core::cache::Model;
use relight_server::api::SceneView;
use reqwest::{Method, StatusCode};
use serde_json::json;

use crate::support::{first_modifiable, TestApp};

use super::{change, get, get_json, header, start};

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
        check_a_dirtied_and_a_clean_tile(&server, &dirty_path, &clean_path, &tag).await;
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

/// After version 1 dirtied the tile at `dirty_path` and not the one at `clean_path`: their
/// ETags (`tag` of a version), and 304 exactly for the conditions that match the dirtied one.
async fn check_a_dirtied_and_a_clean_tile(
    server: &TestApp,
    dirty_path: &str,
    clean_path: &str,
    tag: &impl Fn(u64) -> String,
) {
    let response = get(server, dirty_path).await;
    assert_eq!(
        header(response.headers(), "etag"),
        tag(1),
        "a dirtied tile's ETag is the version that changed it"
    );
    assert_eq!(header(response.headers(), "x-relight-version"), "1");
    let response = get(server, clean_path).await;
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
            .get_with(dirty_path, ("If-None-Match", condition))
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
        let response = server.get_with(dirty_path, ("If-None-Match", &stale)).await;
        assert_eq!(
            response.status(),
            StatusCode::OK,
            "a stale or foreign ETag {stale} gets the new tile"
        );
    }
}

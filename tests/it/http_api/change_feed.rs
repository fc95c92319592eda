//! The change feed: `/api/changes?since=` lists the union of the tiles dirtied after a
//! version, and the event stream (`/api/events`, read off a real socket) sends one event per
//! version with its dirty tiles, no event for a no-op.

use relight_core::cache::Model;
use relight_core::live::Session;
use relight_server::api::{ChangesView, SceneView};
use reqwest::{Method, StatusCode};
use serde_json::{json, Value};

use crate::support::{gallery_bake, TestServer};

use super::header;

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

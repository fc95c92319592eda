//! `/api/bundle?since=`: one request brings a client current, with the tiles re-sent since
//! its version (each the bytes the tile route serves) or the whole atlas, 304 for a client
//! already current in this epoch, and bad queries refused.

use relight_core::cache::Model;
use relight_core::live::Session;
use relight_server::api::SceneView;
use reqwest::{Method, StatusCode};
use serde_json::{json, Value};

use crate::support::{first_modifiable, gallery_bake_direct, TestApp};

use super::{change, get, get_json, header, start};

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
    check_the_resent_tiles(&server, &epoch, &head, pngs, &wanted).await;

    check_304_only_when_caught_up_in_this_epoch(&server, &epoch, dim.version).await;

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

    bad_bundle_queries_are_refused(&server).await;
}

/// The bundle since 0 after two changes: each tile either re-sent (`wanted`), as the bytes
/// and with the ETag the tile route serves now, or (when the bundle holds the whole atlas
/// instead) the served atlas.
async fn check_the_resent_tiles(
    server: &TestApp,
    epoch: &str,
    head: &Value,
    pngs: &[u8],
    wanted: &[[u32; 2]],
) {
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
            let served = get(server, &format!("/api/tiles/{tx}/{ty}.png")).await;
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
        let served = get(server, "/api/lightmap.png")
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
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_raw_pixel_bundle_holds_what_the_png_bundle_decodes_to() {
    // Direct light only: hiding a small object re-sends a few tiles, not the whole atlas.
    let session = Session::new(gallery_bake_direct(), Model::Exact, None).expect("session");
    let server = TestApp::new(session);
    let scene: SceneView = get_json(&server, "/api/scene").await;
    // An object whose hiding re-sends under a quarter of the tiles: a bundle of tiles, not
    // the whole atlas.
    let mut objects: Vec<_> = scene.objects.iter().collect();
    objects.sort_by_key(|o| o.tiles.len());
    let mut since = None;
    for object in objects {
        let path = format!("/api/objects/{}", object.name);
        let hidden = change(&server, Method::PATCH, &path, json!({"visible": false})).await;
        if (1..scene.atlas.tiles_x * scene.atlas.tiles_y / 4)
            .contains(&(hidden.png_tiles.len() as u32))
        {
            since = Some(hidden.version - 1);
            break;
        }
        change(&server, Method::PATCH, &path, json!({"visible": true})).await;
    }
    let since = since.expect("an object whose hiding re-sends a few tiles");
    let fetch = |format: &'static str| {
        let server = &server;
        async move {
            let reply = get(
                server,
                &format!("/api/bundle?since={since}&format={format}"),
            )
            .await;
            assert_eq!(reply.status(), StatusCode::OK, "format {format}");
            reply.bytes().await.expect("body")
        }
    };
    let (png_body, rgba_body) = (fetch("png").await, fetch("rgba").await);
    let (png_head, pngs) = parse_bundle(&png_body);
    let (rgba_head, pixels) = parse_bundle(&rgba_body);
    assert_eq!(
        (&png_head["format"], &rgba_head["format"]),
        (&json!("png"), &json!("rgba"))
    );
    let (png_tiles, rgba_tiles) = (png_head["tiles"].as_array(), rgba_head["tiles"].as_array());
    let (png_tiles, rgba_tiles) = (png_tiles.expect("tiles"), rgba_tiles.expect("tiles"));
    assert!(
        !png_tiles.is_empty() && png_head["whole"].is_null(),
        "{png_head}"
    );
    assert_eq!(png_tiles.len(), rgba_tiles.len());
    let size = scene.atlas.tile_size as usize;
    let part = |bytes: &[u8], tile: &Value| -> Vec<u8> {
        let offset = tile["offset"].as_u64().unwrap_or(0) as usize;
        bytes[offset..][..tile["length"].as_u64().unwrap_or(0) as usize].to_vec()
    };
    for (png_tile, rgba_tile) in png_tiles.iter().zip(rgba_tiles) {
        for key in ["tx", "ty", "png_version"] {
            assert_eq!(png_tile[key], rgba_tile[key], "{key}");
        }
        let (width, height, decoded) =
            relight_core::encode::decode_png(&part(pngs, png_tile)).expect("a tile PNG");
        assert_eq!((width as usize, height as usize), (size, size));
        assert_eq!(rgba_tile["length"], json!(size * size * 4));
        assert_eq!(part(pixels, rgba_tile), decoded, "tile {png_tile}");
    }
}

/// A missing, malformed, repeated or unknown query parameter: 400 with an `{"error"}` body.
async fn bad_bundle_queries_are_refused(server: &TestApp) {
    for (query, status) in [
        ("", 400),
        ("?since=x", 400),
        ("?since=1&since=2", 400),
        ("?since=0&what=1", 400),
        ("?since=0&format=jpeg", 400),
        ("?since=0&format=png&format=rgba", 400),
    ] {
        let reply = get(server, &format!("/api/bundle{query}")).await;
        assert_eq!(reply.status().as_u16(), status, "/api/bundle{query}");
        let error: Value = reply.json().await.expect("an error body");
        assert!(error["error"].is_string(), "{error}");
    }
}

/// A client at `version` of this epoch is answered 304; another epoch's tag is no match.
async fn check_304_only_when_caught_up_in_this_epoch(server: &TestApp, epoch: &str, version: u64) {
    // Caught up: 304 at the version the bundle said.
    let caught_up = server
        .get_with(
            &format!("/api/bundle?since={version}"),
            ("If-None-Match", &format!("\"{epoch}-{version}\"")),
        )
        .await;
    assert_eq!(caught_up.status(), StatusCode::NOT_MODIFIED);
    // Another epoch's tag is no match.
    let other = server
        .get_with(
            &format!("/api/bundle?since={version}"),
            ("If-None-Match", &format!("\"000000000000-{version}\"")),
        )
        .await;
    assert_eq!(other.status(), StatusCode::OK);
}

//! After changes, the next GET in every format serves the state's compose: the atlas as EXR
//! (f32 bit for bit, f16 within rounding) and PNG (at the default and another exposure), and
//! every tile as EXR and PNG, with both models.

use relight_core::cache::Model;
use relight_core::encode;
use relight_core::lightmap::LightMap;
use relight_core::state::LightingState;
use relight_server::api::{SceneView, StateView};
use reqwest::{Method, StatusCode};
use serde_json::json;

use crate::support::{
    bits, expected_atlas, expected_tile, first_modifiable, state_from_view, TestApp,
};

use super::{change, get, get_json, header, start};

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn changes_are_visible_to_the_next_get_in_every_format() {
    for model in [Model::Exact, Model::Poster] {
        let server = start(model).await;
        let session = server.session();
        let (bake, index) = (session.bake(), session.index());
        let state = apply_three_changes(&server).await;
        let expected = expected_atlas(bake, index, &state_from_view(bake, &state), model);
        check_atlas_exr(&server, &expected, model).await;
        check_atlas_png(&server, &expected, model).await;
        let state = state_from_view(bake, &state);
        check_every_tile(&server, &state, model).await;
        check_a_tile_at_another_exposure_and_as_f16(&server, &state, model).await;
    }
}

/// A light's intensity, an object hidden and a batch of both: version 3, and the state the
/// server reports is the one it answered the batch with.
async fn apply_three_changes(server: &TestApp) -> StateView {
    let scene: SceneView = get_json(server, "/api/scene").await;
    let light = first_modifiable(&scene);
    let object = scene.objects[2].name.clone();

    change(
        server,
        Method::PATCH,
        &format!("/api/lights/{light}"),
        json!({"intensity": [2.0, 0.5, 1.25]}),
    )
    .await;
    change(
        server,
        Method::PATCH,
        &format!("/api/objects/{object}"),
        json!({"visible": false}),
    )
    .await;
    let applied = change(
        server,
        Method::POST,
        "/api/state",
        json!({"lights": {scene.lights[2].name.clone(): {"on": false}}, "objects": {scene.objects[0].name.clone(): {"visible": false}}}),
    )
    .await;
    assert_eq!(applied.version, 3);
    let state: StateView = get_json(server, "/api/state").await;
    assert_eq!(state, applied.state);
    assert_eq!(state.lights[&light].intensity, [2.0, 0.5, 1.25]);
    assert!(!state.objects[&object].visible && !state.objects[&scene.objects[0].name].visible);
    state
}

/// EXR f32: bit for bit; EXR f16: within f16 rounding.
async fn check_atlas_exr(server: &TestApp, expected: &LightMap, model: Model) {
    let response = get(server, "/api/lightmap.exr").await;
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
    let (_, _, half) = encode::decode_exr(
        &get(server, "/api/lightmap.exr?half=true")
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
}

/// PNG at the default exposure: within the PNG tolerance of encoding the compose (the tiles'
/// served pixels); at another exposure: the pixels of encoding the compose.
async fn check_atlas_png(server: &TestApp, expected: &LightMap, model: Model) {
    let session = server.session();
    let tolerance = session.options().png_tolerance;
    for (query, exposure, allowed) in [
        ("", session.default_exposure(), tolerance),
        ("?exposure=0.05", 0.05, 0),
    ] {
        let response = get(server, &format!("/api/lightmap.png{query}")).await;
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
}

/// Every tile, both formats.
async fn check_every_tile(server: &TestApp, state: &LightingState, model: Model) {
    let session = server.session();
    let (bake, index) = (session.bake(), session.index());
    let tolerance = session.options().png_tolerance;
    for tile in 0..bake.atlas.tile_count() as u32 {
        let [tx, ty] = session.bake().atlas.tile_coords(tile);
        let want = expected_tile(bake, index, state, model, tile);
        let exr = get(server, &format!("/api/tiles/{tx}/{ty}.exr"))
            .await
            .bytes()
            .await
            .expect("body");
        let (w, h, rgba) = encode::decode_exr(&exr).expect("tile EXR");
        assert_eq!((w, h), (32, 32));
        assert_eq!(bits(&rgba), bits(&want), "tile ({tx}, {ty}) EXR");
        let png = get(server, &format!("/api/tiles/{tx}/{ty}.png"))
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
}

/// A tile at another exposure, and a tile as f16.
async fn check_a_tile_at_another_exposure_and_as_f16(
    server: &TestApp,
    state: &LightingState,
    model: Model,
) {
    let session = server.session();
    let (bake, index) = (session.bake(), session.index());
    let png = get(server, "/api/tiles/1/1.png?exposure=0.2")
        .await
        .bytes()
        .await
        .expect("body");
    let want = expected_tile(bake, index, state, model, 9);
    assert_eq!(
        png.as_ref(),
        encode::encode_png(32, 32, &want, 0.2)
            .expect("encode")
            .as_slice()
    );
    let (_, _, half) = encode::decode_exr(
        &get(server, "/api/tiles/1/1.exr?half=true")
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

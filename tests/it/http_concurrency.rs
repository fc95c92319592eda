//! Many clients changing and reading at once against a real server. Every change response
//! names a version and the state at it; afterwards every tile, atlas and state a client read
//! is checked against a from-scratch compose of the state at the version it was tagged with
//! (the tile's ETag, the atlas's ETag), and no client ever saw the store version go back.

use std::collections::BTreeMap;
use std::sync::{Arc, Mutex};

use crate::support::{
    bits, expected_atlas, expected_tile, gallery_bake, state_from_view, Lcg, TestServer,
};
use relight_core::cache::Model;
use relight_core::encode;
use relight_core::live::{Session, DEFAULT_PNG_TOLERANCE};
use relight_server::api::{SceneView, StateView};
use reqwest::{Method, StatusCode};
use serde_json::{json, Value};

const CLIENTS: u64 = 8;
const REQUESTS_PER_CLIENT: usize = 60;

enum Read {
    TilePng {
        tile: u32,
        etag: u64,
        bytes: Vec<u8>,
    },
    TileExr {
        tile: u32,
        etag: u64,
        bytes: Vec<u8>,
    },
    AtlasExr {
        etag: u64,
        bytes: Vec<u8>,
    },
    State(StateView),
}

fn parse_etag(response: &reqwest::Response) -> u64 {
    let tag = response
        .headers()
        .get("etag")
        .and_then(|v| v.to_str().ok())
        .expect("an ETag");
    // "EPOCH-VERSION": the version after this start's epoch.
    let (_, version) = tag
        .trim_matches('"')
        .rsplit_once('-')
        .expect("an EPOCH-VERSION ETag");
    version.parse().expect("a numeric version in the ETag")
}

fn store_version(response: &reqwest::Response) -> u64 {
    let value = response
        .headers()
        .get("x-relight-version")
        .and_then(|v| v.to_str().ok())
        .expect("x-relight-version");
    value.parse().expect("a numeric version")
}

#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn concurrent_clients_see_only_states_the_server_passed_through() {
    let server = Arc::new(
        TestServer::start(Session::new(gallery_bake(), Model::Exact, None).expect("session")).await,
    );
    let scene: SceneView = server.get_json("/api/scene").await;
    let lights: Arc<Vec<String>> = Arc::new(
        scene
            .lights
            .iter()
            .filter(|l| !l.is_static)
            .map(|l| l.name.clone())
            .collect(),
    );
    let objects: Arc<Vec<String>> =
        Arc::new(scene.objects.iter().map(|o| o.name.clone()).collect());
    let initial: StateView = server.get_json("/api/state").await;
    let states: Arc<Mutex<BTreeMap<u64, StateView>>> =
        Arc::new(Mutex::new(BTreeMap::from([(0, initial)])));

    let mut clients = Vec::new();
    for client in 0..CLIENTS {
        let (server, lights, objects, states) = (
            server.clone(),
            lights.clone(),
            objects.clone(),
            states.clone(),
        );
        clients.push(tokio::spawn(run_client(
            client, server, lights, objects, states,
        )));
    }
    let mut reads = Vec::new();
    for client in clients {
        reads.extend(client.await.expect("a client task"));
    }

    // Every version was answered to its writer, so every version has its state.
    let states = states.lock().expect("states").clone();
    let final_version = server.session().tiles().version();
    assert_eq!(
        states.keys().copied().collect::<Vec<_>>(),
        (0..=final_version).collect::<Vec<_>>(),
        "every version is known"
    );
    assert!(
        final_version > 20,
        "the clients changed the state many times ({final_version})"
    );

    check_every_read(server.session(), &states, &reads);
}

/// One client: `REQUESTS_PER_CLIENT` random changes and reads (its own seed), each change's
/// state recorded at its version in `states`; every version it sees is no older than the
/// last. Returns what it read.
async fn run_client(
    client: u64,
    server: Arc<TestServer>,
    lights: Arc<Vec<String>>,
    objects: Arc<Vec<String>>,
    states: Arc<Mutex<BTreeMap<u64, StateView>>>,
) -> Vec<Read> {
    let mut rng = Lcg(0xc0ffee + client);
    let mut reads = Vec::new();
    let mut newest_seen = 0u64;
    let mut saw = |version: u64, what: &str| {
        assert!(
            version >= newest_seen,
            "client {client}: {what} at version {version} after seeing {newest_seen}"
        );
        newest_seen = version;
    };
    for _ in 0..REQUESTS_PER_CLIENT {
        match rng.below(10) {
            0..=3 => {
                let (path, body) = random_change(&mut rng, &lights, &objects);
                let method = if path == "/api/state" {
                    Method::POST
                } else {
                    Method::PATCH
                };
                let applied = server.change(method, &path, body).await;
                saw(applied.version, "a change");
                assert_eq!(applied.state.version, applied.version);
                let mut states = states.lock().expect("states");
                if let Some(known) = states.get(&applied.version) {
                    assert_eq!(known, &applied.state, "one version, one state");
                }
                states.insert(applied.version, applied.state);
            }
            4..=6 => {
                let tile = rng.below(64) as u32;
                let (tx, ty) = (tile % 8, tile / 8);
                let png = rng.chance(50);
                let path = format!("/api/tiles/{tx}/{ty}.{}", if png { "png" } else { "exr" });
                let response = server.get(&path).await;
                assert_eq!(response.status(), StatusCode::OK);
                saw(store_version(&response), "a tile");
                let etag = parse_etag(&response);
                assert!(
                    etag <= store_version(&response),
                    "a tile is no newer than the store it came from"
                );
                let bytes = response.bytes().await.expect("body").to_vec();
                reads.push(if png {
                    Read::TilePng { tile, etag, bytes }
                } else {
                    Read::TileExr { tile, etag, bytes }
                });
            }
            7 => {
                let response = server.get("/api/lightmap.exr").await;
                assert_eq!(response.status(), StatusCode::OK);
                saw(store_version(&response), "the atlas");
                let etag = parse_etag(&response);
                reads.push(Read::AtlasExr {
                    etag,
                    bytes: response.bytes().await.expect("body").to_vec(),
                });
            }
            _ => {
                let state: StateView = server.get_json("/api/state").await;
                saw(state.version, "the state");
                reads.push(Read::State(state));
            }
        }
    }
    reads
}

/// A random change: a light on or off, a light's intensity, an object shown or hidden, or a
/// batch of a light and an object; its path and body.
fn random_change(rng: &mut Lcg, lights: &[String], objects: &[String]) -> (String, Value) {
    match rng.below(4) {
        0 => (
            format!("/api/lights/{}", lights[rng.below(lights.len())]),
            json!({"on": rng.chance(50)}),
        ),
        1 => (
            format!("/api/lights/{}", lights[rng.below(lights.len())]),
            json!({"intensity": [rng.unit() * 3.0, rng.unit() * 3.0, rng.unit() * 3.0]}),
        ),
        2 => (
            format!("/api/objects/{}", objects[rng.below(objects.len())]),
            json!({"visible": rng.chance(50)}),
        ),
        _ => (
            "/api/state".to_string(),
            json!({
                "lights": {lights[rng.below(lights.len())].clone(): {"on": rng.chance(50)}},
                "objects": {objects[rng.below(objects.len())].clone(): {"visible": rng.chance(50)}},
            }),
        ),
    }
}

/// Every tile, atlas and state read is the from-scratch compose (or the state) at the
/// version it was tagged with; enough tiles and atlases were read to make that count.
fn check_every_read(session: &Session, states: &BTreeMap<u64, StateView>, reads: &[Read]) {
    let (bake, index) = (session.bake(), session.index());
    let state_at = |version: u64| state_from_view(bake, &states[&version]);
    let (mut tiles_checked, mut atlases_checked) = (0, 0);
    for read in reads {
        match read {
            Read::TilePng { tile, etag, bytes } => {
                // The PNG contract at the session's tolerance t: every channel within t steps
                // of the exact state's encoding, alpha equal (byte-identical only at t = 0:
                // a tile re-sent in a state summed from light vectors holds the summed
                // texels' encoding, within their bound of the exact ones).
                let want = expected_tile(bake, index, &state_at(*etag), Model::Exact, *tile);
                let exact = encode::png_pixels(&want, session.default_exposure());
                let (_, _, served) = encode::decode_png(bytes).expect("PNG");
                assert_eq!(served.len(), exact.len(), "tile {tile} PNG size");
                for (i, (&s, &e)) in served.iter().zip(&exact).enumerate() {
                    let allowed = if i % 4 == 3 { 0 } else { DEFAULT_PNG_TOLERANCE };
                    assert!(
                        s.abs_diff(e) <= allowed,
                        "tile {tile} PNG at version {etag}: byte {i} is {s}, the exact \
                         encoding's {e} (tolerance {DEFAULT_PNG_TOLERANCE})"
                    );
                }
                tiles_checked += 1;
            }
            Read::TileExr { tile, etag, bytes } => {
                let want = expected_tile(bake, index, &state_at(*etag), Model::Exact, *tile);
                let (_, _, rgba) = encode::decode_exr(bytes).expect("EXR");
                assert_eq!(
                    bits(&rgba),
                    bits(&want),
                    "tile {tile} EXR at version {etag}"
                );
                tiles_checked += 1;
            }
            Read::AtlasExr { etag, bytes } => {
                let want = expected_atlas(bake, index, &state_at(*etag), Model::Exact);
                let (_, _, rgba) = encode::decode_exr(bytes).expect("EXR");
                assert_eq!(bits(&rgba), bits(&want.rgba), "atlas at version {etag}");
                atlases_checked += 1;
            }
            Read::State(state) => assert_eq!(
                state, &states[&state.version],
                "state at version {}",
                state.version
            ),
        }
    }
    assert!(
        tiles_checked > 50 && atlases_checked > 5,
        "{tiles_checked} tiles, {atlases_checked} atlases checked"
    );
}

/// Tiles and the state are published in one step: a reader that read a tile at version V
/// never reads an older state after it (the session, without HTTP in between, so the window
/// between the two would be as wide open as it can be).
#[test]
fn a_reader_never_sees_the_state_behind_a_tile_it_read() {
    let session = Arc::new(
        Session::new(crate::support::gallery_bake_direct(), Model::Exact, None).expect("session"),
    );
    let lights: Vec<String> = session
        .bake()
        .lights
        .iter()
        .filter(|l| !l.is_static)
        .map(|l| l.name.clone())
        .collect();
    let done = Arc::new(std::sync::atomic::AtomicBool::new(false));
    let reader = {
        let (session, done) = (session.clone(), done.clone());
        std::thread::spawn(move || {
            let mut checked = 0u64;
            while !done.load(std::sync::atomic::Ordering::Relaxed) {
                let (tile_version, _) = session.tiles().tile(0).expect("tile 0");
                let state_version = session.current().version;
                assert!(
                    state_version >= tile_version,
                    "read a tile at version {tile_version}, then the state at {state_version}"
                );
                checked += 1;
            }
            checked
        })
    };
    for step in 0..300 {
        let light = &lights[step % lights.len()];
        let change = relight_core::state::Change::LightOn(step % 2 == 0);
        session
            .apply(&[relight_core::live::NamedChange::new(light.as_str(), change)])
            .expect("change");
    }
    done.store(true, std::sync::atomic::Ordering::Relaxed);
    let checked = reader
        .join()
        .expect("the reader saw the state behind a tile");
    assert!(checked > 300, "the reader ran alongside ({checked} reads)");
}

/// `relight_atlas_encodes_total` from `/metrics`.
async fn atlas_encodes(server: &TestServer) -> u64 {
    let text = server.get("/metrics").await.text().await.expect("metrics");
    text.lines()
        .find_map(|line| line.strip_prefix("relight_atlas_encodes_total "))
        .and_then(|value| value.parse().ok())
        .unwrap_or_else(|| panic!("no relight_atlas_encodes_total in:\n{text}"))
}

/// Readers that ask for a whole atlas no one has encoded yet, all at once, share one
/// encoding: each would otherwise make (and hold, until its slow client had read it) a copy
/// of its own. After a change the next crowd again makes exactly one.
#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn readers_that_come_together_share_one_atlas_encoding() {
    let server = Arc::new(
        TestServer::start(Session::new(gallery_bake(), Model::Exact, None).expect("session")).await,
    );
    let scene: SceneView = server.get_json("/api/scene").await;
    let light = scene
        .lights
        .iter()
        .find(|l| !l.is_static)
        .expect("a switchable light")
        .name
        .clone();
    let crowd = |server: Arc<TestServer>| async move {
        let readers: Vec<_> = (0..48)
            .map(|_| {
                let server = server.clone();
                tokio::spawn(async move {
                    let response = server.get("/api/lightmap.exr").await;
                    assert_eq!(response.status(), StatusCode::OK);
                    response.bytes().await.expect("EXR body")
                })
            })
            .collect();
        let mut bodies = Vec::new();
        for reader in readers {
            bodies.push(reader.await.expect("reader"));
        }
        assert!(
            bodies.windows(2).all(|pair| pair[0] == pair[1]),
            "one state, one image"
        );
        bodies.swap_remove(0)
    };
    assert_eq!(atlas_encodes(&server).await, 0);
    let before = crowd(server.clone()).await;
    assert_eq!(atlas_encodes(&server).await, 1, "48 readers, one encoding");
    server
        .change(
            Method::PATCH,
            &format!("/api/lights/{light}"),
            json!({"on": false}),
        )
        .await;
    let after = crowd(server.clone()).await;
    assert_eq!(atlas_encodes(&server).await, 2, "one more after the change");
    assert_ne!(before, after, "the change shows in the atlas");
}

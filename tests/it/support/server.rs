//! Helpers for the server tests: a small gallery bake (baked once per test run), a real
//! server on an ephemeral port, a fixed-seed LCG, and the expected light maps of a state.

use std::sync::{Arc, OnceLock};

use relight_core::bake::{self, Bake, BakeOptions};
use relight_core::cache::{Model, TileIndex};
use relight_core::compose;
use relight_core::lightmap::LightMap;
use relight_core::live::Session;
use relight_core::scene::{load_scene, SceneOverrides};
use relight_core::state::{LightSetting, LightingState};
use relight_server::api::{AppliedView, StateView};
use relight_server::{AppState, ServeConfig};

use super::repo_path;

/// 256² atlas in 32² tiles: 64 tiles, fast in the test profile.
pub fn small_overrides() -> SceneOverrides {
    SceneOverrides {
        atlas_size: Some(256),
        tile_size: Some(32),
        ..Default::default()
    }
}

pub fn small_options() -> BakeOptions {
    BakeOptions {
        area_samples: 4,
        subsamples: 1,
        indirect_samples: 32,
        indirect_cell: 4,
        ..Default::default()
    }
}

/// The gallery scene, baked small (with bounced light), once per test run.
pub fn gallery_bake() -> Bake {
    static BAKE: OnceLock<Bake> = OnceLock::new();
    BAKE.get_or_init(|| bake_gallery(&small_options())).clone()
}

/// The gallery scene, baked small with direct light only, once per test binary.
pub fn gallery_bake_direct() -> Bake {
    static BAKE: OnceLock<Bake> = OnceLock::new();
    BAKE.get_or_init(|| {
        bake_gallery(&BakeOptions {
            bounces: 0,
            ..small_options()
        })
    })
    .clone()
}

fn bake_gallery(options: &BakeOptions) -> Bake {
    let path = repo_path("scenes/gallery.gltf");
    let scene = load_scene(&path, &small_overrides())
        .unwrap_or_else(|e| panic!("loading {}: {e}", path.display()));
    bake::bake(&scene, options, &|_| {})
}

/// Knuth's MMIX LCG; the high bits are the random ones.
pub struct Lcg(pub u64);

impl Lcg {
    pub fn next_u32(&mut self) -> u32 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (self.0 >> 33) as u32
    }
    pub fn below(&mut self, n: usize) -> usize {
        ((self.next_u32() as u64 * n as u64) >> 31) as usize
    }
    pub fn chance(&mut self, percent: u32) -> bool {
        self.next_u32() % 100 < percent
    }
    pub fn unit(&mut self) -> f32 {
        self.next_u32() as f32 / (1u64 << 31) as f32
    }
}

/// The light map a state should have, composed from scratch.
pub fn expected_atlas(
    bake: &Bake,
    index: &TileIndex,
    state: &LightingState,
    model: Model,
) -> LightMap {
    compose::compose_state(bake, index, state, model)
}

pub fn expected_tile(
    bake: &Bake,
    index: &TileIndex,
    state: &LightingState,
    model: Model,
    tile: u32,
) -> Vec<f32> {
    let (x0, y0) = bake.atlas.tile_origin(tile);
    compose::compose_state(bake, index, state, model).tile(x0, y0, bake.atlas.tile_size)
}

/// The `LightingState` a `StateView` (as the API answers) describes.
pub fn state_from_view(bake: &Bake, view: &StateView) -> LightingState {
    LightingState {
        lights: bake
            .lights
            .iter()
            .map(|light| match view.lights.get(&light.name) {
                Some(s) => LightSetting {
                    on: s.on,
                    intensity: s.intensity,
                },
                None => LightSetting::default(),
            })
            .collect(),
        visible: bake
            .objects
            .iter()
            .map(|o| view.objects.get(&o.name).map(|s| s.visible).unwrap_or(true))
            .collect(),
    }
}

pub fn bits(values: &[f32]) -> Vec<u32> {
    values.iter().map(|v| v.to_bits()).collect()
}

/// A server on 127.0.0.1:0 serving `session`, stopped when dropped.
pub struct TestServer {
    pub base: String,
    pub address: std::net::SocketAddr,
    pub app: Arc<AppState>,
    pub client: reqwest::Client,
    stop: Option<tokio::sync::oneshot::Sender<()>>,
}

impl TestServer {
    pub async fn start(session: Session) -> TestServer {
        TestServer::start_with(session, ServeConfig::default()).await
    }

    /// `start` with a `ServeConfig` (token, limits, timeouts).
    pub async fn start_with(session: Session, config: ServeConfig) -> TestServer {
        let listener = tokio::net::TcpListener::bind("127.0.0.1:0")
            .await
            .expect("binding an ephemeral port");
        let address = listener.local_addr().expect("local address");
        let app = AppState::new(session);
        let (stop, stopped) = tokio::sync::oneshot::channel::<()>();
        let served = app.clone();
        tokio::spawn(async move {
            let shutdown = async move {
                let _ = stopped.await;
            };
            relight_server::serve_with(listener, served, config, shutdown)
                .await
                .expect("serving");
        });
        TestServer {
            base: format!("http://{address}"),
            address,
            app,
            client: reqwest::Client::new(),
            stop: Some(stop),
        }
    }

    pub fn url(&self, path: &str) -> String {
        format!("{}{path}", self.base)
    }

    pub fn session(&self) -> &Session {
        &self.app.session
    }

    pub async fn get(&self, path: &str) -> reqwest::Response {
        self.client
            .get(self.url(path))
            .send()
            .await
            .unwrap_or_else(|e| panic!("GET {path}: {e}"))
    }

    pub async fn get_json<T: serde::de::DeserializeOwned>(&self, path: &str) -> T {
        let response = self.get(path).await;
        assert_eq!(response.status(), reqwest::StatusCode::OK, "GET {path}");
        response
            .json()
            .await
            .unwrap_or_else(|e| panic!("GET {path}: {e}"))
    }

    /// A request with a JSON body (`Content-Type: application/json`).
    pub async fn send(
        &self,
        method: reqwest::Method,
        path: &str,
        body: String,
    ) -> reqwest::Response {
        let request = self
            .client
            .request(method.clone(), self.url(path))
            .header("content-type", "application/json")
            .body(body);
        request
            .send()
            .await
            .unwrap_or_else(|e| panic!("{method} {path}: {e}"))
    }

    /// A change that must succeed, answered with its `AppliedView`.
    pub async fn change(
        &self,
        method: reqwest::Method,
        path: &str,
        body: serde_json::Value,
    ) -> AppliedView {
        let response = self.send(method.clone(), path, body.to_string()).await;
        assert_eq!(
            response.status(),
            reqwest::StatusCode::OK,
            "{method} {path} {body}"
        );
        response
            .json()
            .await
            .unwrap_or_else(|e| panic!("{method} {path}: {e}"))
    }
}

impl Drop for TestServer {
    fn drop(&mut self) {
        if let Some(stop) = self.stop.take() {
            let _ = stop.send(());
        }
    }
}

/// The service's router in process, driven with `tower::ServiceExt::oneshot`: for tests of
/// request and response shapes, where a socket would add nothing.
pub struct TestApp {
    pub app: Arc<AppState>,
    router: axum::Router,
}

/// A response read whole: status, headers and body.
pub struct Reply {
    status: reqwest::StatusCode,
    headers: axum::http::HeaderMap,
    body: axum::body::Bytes,
}

impl Reply {
    pub fn status(&self) -> reqwest::StatusCode {
        self.status
    }

    pub fn headers(&self) -> &axum::http::HeaderMap {
        &self.headers
    }

    pub async fn bytes(self) -> Result<axum::body::Bytes, std::convert::Infallible> {
        Ok(self.body)
    }

    pub async fn text(self) -> Result<String, std::string::FromUtf8Error> {
        String::from_utf8(self.body.to_vec())
    }

    pub async fn json<T: serde::de::DeserializeOwned>(self) -> Result<T, serde_json::Error> {
        serde_json::from_slice(&self.body)
    }
}

impl TestApp {
    pub fn new(session: Session) -> TestApp {
        TestApp::with_app(AppState::new(session))
    }

    /// The router over an `AppState` built by the caller.
    pub fn with_app(app: Arc<AppState>) -> TestApp {
        TestApp {
            router: relight_server::router(app.clone()),
            app,
        }
    }

    pub fn session(&self) -> &Session {
        &self.app.session
    }

    /// One request through the router, with `headers` (and `Host: localhost` unless they
    /// name one, as a client would send), answered whole.
    pub async fn request(
        &self,
        method: reqwest::Method,
        path: &str,
        headers: &[(&str, &str)],
        body: String,
    ) -> Reply {
        use tower::ServiceExt;
        let mut request = axum::http::Request::builder()
            .method(method.clone())
            .uri(path);
        if !headers
            .iter()
            .any(|(name, _)| name.eq_ignore_ascii_case("host"))
        {
            request = request.header("host", "localhost");
        }
        for (name, value) in headers {
            request = request.header(*name, *value);
        }
        let request = request
            .body(axum::body::Body::from(body))
            .unwrap_or_else(|e| panic!("{method} {path}: {e}"));
        let response = self
            .router
            .clone()
            .oneshot(request)
            .await
            .unwrap_or_else(|e| panic!("{method} {path}: {e}"));
        let status = response.status();
        let headers = response.headers().clone();
        let body = axum::body::to_bytes(response.into_body(), usize::MAX)
            .await
            .unwrap_or_else(|e| panic!("{method} {path}: reading the body: {e}"));
        Reply {
            status,
            headers,
            body,
        }
    }

    pub async fn get(&self, path: &str) -> Reply {
        self.request(reqwest::Method::GET, path, &[], String::new())
            .await
    }

    /// A GET with one request header (`If-None-Match`, say).
    pub async fn get_with(&self, path: &str, header: (&str, &str)) -> Reply {
        self.request(reqwest::Method::GET, path, &[header], String::new())
            .await
    }

    pub async fn get_json<T: serde::de::DeserializeOwned>(&self, path: &str) -> T {
        let response = self.get(path).await;
        assert_eq!(response.status(), reqwest::StatusCode::OK, "GET {path}");
        response
            .json()
            .await
            .unwrap_or_else(|e| panic!("GET {path}: {e}"))
    }

    /// A request with a JSON body (`Content-Type: application/json`).
    pub async fn send(&self, method: reqwest::Method, path: &str, body: String) -> Reply {
        self.request(method, path, &[("content-type", "application/json")], body)
            .await
    }

    /// A change that must succeed, answered with its `AppliedView`.
    pub async fn change(
        &self,
        method: reqwest::Method,
        path: &str,
        body: serde_json::Value,
    ) -> AppliedView {
        let response = self.send(method.clone(), path, body.to_string()).await;
        assert_eq!(
            response.status(),
            reqwest::StatusCode::OK,
            "{method} {path} {body}"
        );
        response
            .json()
            .await
            .unwrap_or_else(|e| panic!("{method} {path}: {e}"))
    }
}

/// The first light of the scene that a change may touch.
pub fn first_modifiable(scene: &relight_server::api::SceneView) -> String {
    scene
        .lights
        .iter()
        .find(|l| !l.is_static)
        .expect("a modifiable light")
        .name
        .clone()
}

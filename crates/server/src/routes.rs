//! Every route of the service, in one place. Handlers live in `handlers`, `events` and
//! `metrics`; this file only says which path and method go where, and which layers wrap
//! them (request log, body limit, metrics, CORS when configured, and `guard`'s checks). The
//! preview page and its files are answered by `preview`.
//!
//! | method | path                        | answers                                         |
//! |--------|-----------------------------|-------------------------------------------------|
//! | GET    | /api/health                 | `{"status": "ok", "version"}`                   |
//! | GET    | /api/scene                  | atlas, lights, objects, meshes, version, model  |
//! | GET    | /api/state                  | `{"version", "lights": {..}, "objects": {..}}`  |
//! | POST   | /api/state                  | a batch of changes, applied atomically          |
//! | GET    | /api/lights                 | `{"version", "lights"}` as in /api/scene        |
//! | GET    | /api/objects                | `{"version", "objects"}` as in /api/scene       |
//! | PATCH  | /api/lights/{name}          | `{"on"?, "intensity"?}`                         |
//! | PATCH  | /api/objects/{name}         | `{"visible"}`                                   |
//! | GET    | /api/lightmap.exr           | the atlas, f32 RGBA (`?half=true`: f16)         |
//! | GET    | /api/lightmap.png           | the atlas, tone-mapped (`?exposure=E`)          |
//! | GET    | /api/tiles/{tx}/{ty}.png    | one tile (`?exposure=E`), ETag, 304             |
//! | GET    | /api/tiles/{tx}/{ty}.exr    | one tile (`?half=true`), ETag, 304              |
//! | GET    | /api/changes?since=V        | `{"version", "tiles", "complete_reload"}`       |
//! | GET    | /api/bundle?since=V         | changed tiles in one body, 304; `&format=rgba`  |
//! | GET    | /api/events                 | server-sent events, one per change              |
//! | GET    | /metrics                    | Prometheus text                                 |
//! | GET    | /                           | the preview page (`web/index.html`, embedded)   |
//! | GET    | /web/{file}                 | the page's scripts and style sheet              |
//! | GET    | /api/scene.glb              | the scene geometry, atlas UVs, binary glTF      |
//! | GET    | /examples/three/            | the three.js example page (and its main.js)     |
//! | GET    | /examples/three/vendor/{*p} | three.js from its npm package (`--three-dir`)   |

use std::sync::Arc;

use axum::extract::DefaultBodyLimit;
use axum::http::{header, HeaderName, HeaderValue, Method};
use axum::middleware;
use axum::routing::{get, patch};
use axum::Router;
use tower_http::cors::{AllowOrigin, CorsLayer};
use tower_http::trace::TraceLayer;

use super::guard::{self, Guard};
use super::{events, handlers, metrics, preview, three_example, AppState, ServeConfig};

/// The router with the default configuration, as if served on loopback (any port): for
/// driving it in process. `serve` builds its own with `router_with`.
pub fn router(app: Arc<AppState>) -> Router {
    let guard = Guard::new(&ServeConfig::default(), None)
        .unwrap_or_else(|never| unreachable!("the default configuration is valid: {never}"));
    router_with(app, Arc::new(guard))
}

/// The router with `guard`'s checks (and CORS for its origins, if any).
pub fn router_with(app: Arc<AppState>, guard: Arc<Guard>) -> Router {
    let cors = cors(guard.cors_origins());
    let routes = Router::new()
        .route("/api/health", get(handlers::health))
        .route("/api/scene", get(handlers::scene))
        .route(
            "/api/state",
            get(handlers::state).post(handlers::post_state),
        )
        .route("/api/lights", get(handlers::lights))
        .route("/api/objects", get(handlers::objects))
        .route("/api/lights/{name}", patch(handlers::patch_light))
        .route("/api/objects/{name}", patch(handlers::patch_object))
        .route("/api/lightmap.exr", get(handlers::lightmap_exr))
        .route("/api/lightmap.png", get(handlers::lightmap_png))
        // axum 0.8 cannot capture "{ty}.png": the handler splits "{file}" itself.
        .route("/api/tiles/{tx}/{file}", get(handlers::tile))
        .route("/api/changes", get(handlers::changes))
        .route("/api/bundle", get(handlers::bundle))
        .route("/api/events", get(events::stream))
        .route("/metrics", get(metrics::render))
        .route("/", get(preview::index))
        .route("/web/{file}", get(preview::web_file))
        .route("/api/scene.glb", get(preview::scene_glb))
        .route("/examples/three/", get(three_example::index))
        .route("/examples/three/{file}", get(three_example::file))
        .route("/examples/three/vendor/{*path}", get(three_example::vendor))
        .fallback(handlers::no_route)
        .method_not_allowed_fallback(handlers::method_not_allowed)
        .layer(middleware::from_fn_with_state(guard, guard::check));
    // CORS outside the guard: a preflight is answered before any check, and a refusal still
    // says which origins may read it.
    let routes = match cors {
        Some(cors) => routes.layer(cors),
        None => routes,
    };
    routes
        .layer(middleware::from_fn_with_state(
            app.clone(),
            metrics::track_requests,
        ))
        .layer(DefaultBodyLimit::max(crate::MAX_BODY_BYTES))
        .layer(TraceLayer::new_for_http())
        .with_state(app)
}

/// CORS for exactly `origins` (none: no CORS headers at all, the browser's same-origin rule).
fn cors(origins: &[String]) -> Option<CorsLayer> {
    let origins: Vec<HeaderValue> = origins
        .iter()
        .filter_map(|o| HeaderValue::from_str(o).ok())
        .collect();
    if origins.is_empty() {
        return None;
    }
    Some(
        CorsLayer::new()
            .allow_origin(AllowOrigin::list(origins))
            .allow_methods([Method::GET, Method::HEAD, Method::POST, Method::PATCH])
            .allow_headers([
                header::CONTENT_TYPE,
                header::AUTHORIZATION,
                header::IF_NONE_MATCH,
            ])
            .expose_headers([
                header::ETAG,
                HeaderName::from_static(handlers::VERSION_HEADER),
            ])
            .max_age(std::time::Duration::from_secs(600)),
    )
}

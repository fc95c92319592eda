//! The route handlers: each parses its input, calls the session, and shapes the answer.
//! Changes, whole-atlas encodings and a tile's EXR or other-exposure PNG run on
//! `spawn_blocking` (they are CPU-bound: the texels of a tile may first need the state's
//! exact bounced light); a tile's served PNG is answered from the store directly. Tiles and the atlas carry an `ETag` (this
//! start's epoch and the version their content last changed at) and answer `If-None-Match` with 304; every image
//! response also says the store version it was read at in `X-Relight-Version`.

use std::sync::Arc;

use axum::extract::rejection::PathRejection;
use axum::extract::{Path, State};
use axum::http::{header, HeaderMap, HeaderValue, Method, StatusCode, Uri};
use axum::response::{IntoResponse, Response};
use axum::Json;

use super::api::{
    AppliedView, ChangesView, JsonBody, LightPatch, ObjectPatch, QueryParams, SceneView,
    StatePatch, StateView,
};
use super::error::ApiError;
use super::guard::Caller;
use super::AppState;
use relight_core::live::{AtlasFormat, Encoded, NamedChange};

/// Response header naming the store version an image was read at.
pub const VERSION_HEADER: &str = "x-relight-version";

const PNG: &str = "image/png";
const EXR: &str = "image/x-exr";

pub async fn health(State(app): State<Arc<AppState>>) -> Json<serde_json::Value> {
    Json(serde_json::json!({
        "status": "ok",
        "version": app.session.tiles().version(),
        "epoch": app.session.epoch(),
    }))
}

pub async fn scene(State(app): State<Arc<AppState>>) -> Json<SceneView> {
    Json(SceneView::new(&app.session))
}

/// `GET /api/lights`: `{"version", "lights"}`, each light as `/api/scene` lists it.
pub async fn lights(State(app): State<Arc<AppState>>) -> Json<serde_json::Value> {
    let scene = SceneView::new(&app.session);
    Json(serde_json::json!({"version": scene.version, "lights": scene.lights}))
}

/// `GET /api/objects`: `{"version", "objects"}`, each toggleable object as `/api/scene`
/// lists it.
pub async fn objects(State(app): State<Arc<AppState>>) -> Json<serde_json::Value> {
    let scene = SceneView::new(&app.session);
    Json(serde_json::json!({"version": scene.version, "objects": scene.objects}))
}

pub async fn state(State(app): State<Arc<AppState>>) -> Json<StateView> {
    Json(StateView::new(&app.session, &app.session.current()))
}

pub async fn patch_light(
    State(app): State<Arc<AppState>>,
    caller: Caller,
    name: Result<Path<String>, PathRejection>,
    JsonBody(patch): JsonBody<LightPatch>,
) -> Result<Json<AppliedView>, ApiError> {
    let Path(name) = name?;
    let changes = patch.changes(&name)?;
    apply(&app, caller, changes).await
}

pub async fn patch_object(
    State(app): State<Arc<AppState>>,
    caller: Caller,
    name: Result<Path<String>, PathRejection>,
    JsonBody(patch): JsonBody<ObjectPatch>,
) -> Result<Json<AppliedView>, ApiError> {
    let Path(name) = name?;
    apply(&app, caller, vec![patch.change(&name)]).await
}

pub async fn post_state(
    State(app): State<Arc<AppState>>,
    caller: Caller,
    JsonBody(patch): JsonBody<StatePatch>,
) -> Result<Json<AppliedView>, ApiError> {
    let changes = patch.changes()?;
    apply(&app, caller, changes).await
}

/// Runs a change off the async threads, records it in the metrics and logs who made it.
async fn apply(
    app: &Arc<AppState>,
    caller: Caller,
    changes: Vec<NamedChange>,
) -> Result<Json<AppliedView>, ApiError> {
    let worker = app.clone();
    let (applied, changes) = tokio::task::spawn_blocking(move || {
        let applied = worker.session.apply(&changes);
        (applied, changes)
    })
    .await
    .map_err(|e| ApiError::internal(format!("the recomposite task failed: {e}")))?;
    let applied = applied?;
    app.metrics.record_change(&applied);
    tracing::info!(
        target: "relight",
        peer = %caller,
        token = caller.authenticated,
        version = applied.version,
        changed = applied.changed,
        "change accepted: {}",
        describe(&changes)
    );
    Ok(Json(AppliedView::new(&app.session, &applied)))
}

/// `lamp.on=false, box.visible=true, ceiling.intensity=[2,1,1]`: the change list for the log.
fn describe(changes: &[NamedChange]) -> String {
    use relight_core::state::Change;
    let one = |c: &NamedChange| match c.change {
        Change::LightOn(on) => format!("{:?}.on={on}", c.name),
        Change::LightIntensity([r, g, b]) => format!("{:?}.intensity=[{r},{g},{b}]", c.name),
        Change::ObjectVisible(visible) => format!("{:?}.visible={visible}", c.name),
    };
    changes.iter().map(one).collect::<Vec<_>>().join(", ")
}

pub async fn lightmap_exr(
    State(app): State<Arc<AppState>>,
    mut params: QueryParams,
    headers: HeaderMap,
) -> Result<Response, ApiError> {
    let half = params.half()?;
    let page = params.page(app.session.bake().atlas.pages)?;
    params.finish()?;
    atlas(app, AtlasFormat::Exr { half }, page, &headers, EXR).await
}

pub async fn lightmap_png(
    State(app): State<Arc<AppState>>,
    mut params: QueryParams,
    headers: HeaderMap,
) -> Result<Response, ApiError> {
    let exposure = params.exposure()?.unwrap_or(app.session.default_exposure());
    let page = params.page(app.session.bake().atlas.pages)?;
    params.finish()?;
    atlas(app, AtlasFormat::png(exposure), page, &headers, PNG).await
}

async fn atlas(
    app: Arc<AppState>,
    format: AtlasFormat,
    page: Option<u32>,
    headers: &HeaderMap,
    content_type: &'static str,
) -> Result<Response, ApiError> {
    let (version, content_version) = app.session.page_versions(format, page);
    if etag_matches(&app, headers, content_version) {
        return Ok(not_modified(&app, version, content_version));
    }
    // Encoded already (the common case): answered here, without a blocking thread.
    if let Some(encoded) = app.session.cached_page_atlas(format, page) {
        return Ok(image_response(&app, encoded, content_type));
    }
    let worker = app.clone();
    let encoded = blocking(move || worker.session.page_atlas(format, page)).await??;
    Ok(image_response(&app, encoded, content_type))
}

/// `work` on the blocking pool.
async fn blocking<T: Send + 'static>(
    work: impl FnOnce() -> T + Send + 'static,
) -> Result<T, ApiError> {
    tokio::task::spawn_blocking(work)
        .await
        .map_err(|e| ApiError::internal(format!("the encode task failed: {e}")))
}

enum TileFormat {
    Png,
    Exr,
}

/// `GET /api/tiles/{tx}/{ty}.png|.exr` (the second segment is captured whole as `{file}`).
pub async fn tile(
    State(app): State<Arc<AppState>>,
    path: Result<Path<(String, String)>, PathRejection>,
    mut params: QueryParams,
    headers: HeaderMap,
) -> Result<Response, ApiError> {
    let Path((tx_text, file)) = path?;
    let (ty_text, format) = match file.rsplit_once('.') {
        Some((ty, "png")) => (ty, TileFormat::Png),
        Some((ty, "exr")) => (ty, TileFormat::Exr),
        _ => {
            return Err(ApiError::not_found(format!(
                "no tile file {file:?}: tiles are /api/tiles/TX/TY.png or .exr"
            )))
        }
    };
    let parse = |axis: &str, text: &str| {
        text.parse::<u32>().map_err(|_| {
            ApiError::bad_request(format!(
                "tile {axis} {text:?} must be a non-negative integer"
            ))
        })
    };
    let (tx, ty) = (parse("x", &tx_text)?, parse("y", ty_text)?);
    let session = &app.session;
    let atlas = session.bake().atlas;
    // `?page=P` names the page and TY counts within it; without, TY counts down the
    // stacked atlas (one page: the same thing).
    let tile = match params.page(atlas.pages)? {
        None => atlas.tile_at(tx, ty).ok_or_else(|| {
            ApiError::not_found(format!(
                "tile ({tx}, {ty}) is outside the atlas's {}×{} tiles",
                atlas.tiles_x(),
                atlas.tiles_y()
            ))
        })?,
        Some(page) => atlas.page_tile(page, tx, ty).ok_or_else(|| {
            ApiError::not_found(format!(
                "tile ({tx}, {ty}) is outside page {page}'s {}×{} tiles",
                atlas.tiles_x(),
                atlas.page_tiles_y()
            ))
        })?,
    };
    let (encoded, content_type) = match format {
        TileFormat::Png => {
            let exposure = params.exposure()?;
            params.finish()?;
            match exposure {
                // The served PNG: cached bytes, answered here.
                None => (session.tile_png(tile, None), PNG),
                // Encoded now from the tile's texels, which may first need the state's
                // exact bounced light (a set of gather passes): off the async threads.
                Some(exposure) => {
                    let worker = app.clone();
                    let task = move || worker.session.tile_png(tile, Some(exposure));
                    (blocking(task).await?, PNG)
                }
            }
        }
        TileFormat::Exr => {
            let half = params.half()?;
            params.finish()?;
            let worker = app.clone();
            (
                blocking(move || worker.session.tile_exr(tile, half)).await?,
                EXR,
            )
        }
    };
    let encoded = encoded?.ok_or_else(|| {
        ApiError::internal(format!("tile ({tx}, {ty}) is missing from the store"))
    })?;
    if etag_matches(&app, &headers, encoded.content_version) {
        return Ok(not_modified(&app, encoded.version, encoded.content_version));
    }
    Ok(image_response(&app, encoded, content_type))
}

pub async fn changes(
    State(app): State<Arc<AppState>>,
    mut params: QueryParams,
) -> Result<Json<ChangesView>, ApiError> {
    let since = params.since()?;
    params.finish()?;
    let changes = app.session.changes_since(since);
    Ok(Json(ChangesView::new(
        &app.session,
        changes.version,
        &changes.tiles,
        &changes.png_tiles,
        changes.complete_reload,
    )))
}

/// `GET /api/bundle?since=V[&format=png|rgba]`: the tiles whose served PNG changed after V,
/// in one body (`server::bundle`). With `If-None-Match` naming V (`"EPOCH-V"`) and nothing
/// changed since, 304.
pub async fn bundle(
    State(app): State<Arc<AppState>>,
    mut params: QueryParams,
    headers: HeaderMap,
) -> Result<Response, ApiError> {
    let since = params.since()?;
    let format = params.tile_format()?;
    params.finish()?;
    let worker = app.clone();
    // Raw pixels of a tile without kept ones are encoded again: off the async threads.
    let (version, unchanged, body) = tokio::task::spawn_blocking(move || {
        let session = &worker.session;
        session.png_bundle(since).map(|bundle| {
            let unchanged = bundle.tiles.is_empty() && bundle.whole.is_none();
            let exposure = session.default_exposure();
            let body = super::bundle::encode(session.bake().atlas, &bundle, format, exposure);
            (bundle.version, unchanged, body)
        })
    })
    .await
    .map_err(|e| ApiError::internal(format!("the bundle task failed: {e}")))??;
    if unchanged && etag_matches(&app, &headers, since) {
        return Ok(not_modified(&app, version, since));
    }
    let headers = version_headers(&app, version, version);
    Ok((
        headers,
        [(
            header::CONTENT_TYPE,
            HeaderValue::from_static(super::bundle::CONTENT_TYPE),
        )],
        body,
    )
        .into_response())
}

pub async fn no_route(method: Method, uri: Uri) -> ApiError {
    ApiError::not_found(format!("no route for {method} {}", uri.path()))
}

pub async fn method_not_allowed(method: Method, uri: Uri) -> ApiError {
    ApiError::new(
        StatusCode::METHOD_NOT_ALLOWED,
        format!("{method} is not allowed on {}", uri.path()),
    )
}

/// `"EPOCH-V"`: a strong entity tag for a content version, unique across restarts
/// (`Session::content_tag`).
pub fn etag(app: &AppState, content_version: u64) -> String {
    format!("\"{}\"", app.session.content_tag(content_version))
}

/// Whether `If-None-Match` names this content version (or is `*`). Weak tags compare equal
/// to strong ones, as RFC 9110 asks for `If-None-Match`.
pub fn etag_matches(app: &AppState, headers: &HeaderMap, content_version: u64) -> bool {
    let ours = etag(app, content_version);
    headers
        .get_all(header::IF_NONE_MATCH)
        .iter()
        .filter_map(|v| v.to_str().ok())
        .any(|value| {
            value
                .split(',')
                .map(str::trim)
                .any(|tag| tag == "*" || tag.strip_prefix("W/").unwrap_or(tag) == ours)
        })
}

fn version_headers(
    app: &AppState,
    version: u64,
    content_version: u64,
) -> [(header::HeaderName, HeaderValue); 3] {
    let number =
        |n: u64| HeaderValue::from_str(&n.to_string()).unwrap_or(HeaderValue::from_static("0"));
    let tag = HeaderValue::from_str(&etag(app, content_version))
        .unwrap_or(HeaderValue::from_static("\"0\""));
    [
        (header::ETAG, tag),
        (header::CACHE_CONTROL, HeaderValue::from_static("no-cache")),
        (
            header::HeaderName::from_static(VERSION_HEADER),
            number(version),
        ),
    ]
}

fn not_modified(app: &AppState, version: u64, content_version: u64) -> Response {
    (
        StatusCode::NOT_MODIFIED,
        version_headers(app, version, content_version),
    )
        .into_response()
}

fn image_response(app: &AppState, encoded: Encoded, content_type: &'static str) -> Response {
    let headers = version_headers(app, encoded.version, encoded.content_version);
    (
        headers,
        [(header::CONTENT_TYPE, HeaderValue::from_static(content_type))],
        encoded.bytes,
    )
        .into_response()
}

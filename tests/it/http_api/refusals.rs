//! Bad input of every kind is answered with its status and an `{"error"}` body that names
//! the cause, and changes neither the state, nor the version, nor any tile; a change must be
//! sent as JSON.

use relight_core::cache::Model;
use relight_server::api::{SceneView, StateView};
use reqwest::{Method, StatusCode};
use serde_json::{json, Value};

use crate::support::{first_modifiable, TestApp};

use super::{change, get_json, send, start};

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

    let mut cases = name_refusals(&light, &static_light, &object);
    cases.extend(body_refusals(&light, &object));
    cases.extend(batch_refusals(&light, &static_light, &object));
    cases.extend(read_refusals());
    for refusal in cases {
        assert_refused(&server, refusal).await;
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

/// Changes naming no light or object, the wrong kind, a misspelt light (the answer suggests
/// it) or a static light.
fn name_refusals(light: &str, static_light: &str, object: &str) -> Vec<Refusal> {
    // The light's name with its last letter dropped.
    let typo: String = light.chars().take(light.chars().count() - 1).collect();
    vec![
        request(
            Method::PATCH,
            "/api/lights/no_such_light",
            r#"{"on": false}"#,
        )
        .refused(StatusCode::NOT_FOUND, "no_such_light"),
        request(
            Method::PATCH,
            "/api/objects/no_such_object",
            r#"{"visible": false}"#,
        )
        .refused(StatusCode::NOT_FOUND, "no_such_object"),
        request(
            Method::PATCH,
            format!("/api/lights/{object}"),
            r#"{"on": false}"#,
        )
        .refused(StatusCode::NOT_FOUND, "no light"),
        request(
            Method::PATCH,
            format!("/api/lights/{typo}"),
            r#"{"on": false}"#,
        )
        .refused(StatusCode::NOT_FOUND, format!("did you mean \"{light}\"")),
        request(
            Method::PATCH,
            format!("/api/lights/{static_light}"),
            r#"{"on": false}"#,
        )
        .refused(StatusCode::CONFLICT, "static"),
    ]
}

/// Changes of one light or object whose body is malformed JSON (400) or well-formed JSON of
/// the wrong shape or out of range (422).
fn body_refusals(light: &str, object: &str) -> Vec<Refusal> {
    let light_path = format!("/api/lights/{light}");
    let object_path = format!("/api/objects/{object}");
    vec![
        request(Method::PATCH, &light_path, r#"{"on": fal"#)
            .refused(StatusCode::BAD_REQUEST, "malformed JSON"),
        request(Method::PATCH, &light_path, "").refused(StatusCode::BAD_REQUEST, "empty"),
        request(Method::PATCH, &light_path, r#"{"intensity": [NaN, 1, 1]}"#)
            .refused(StatusCode::BAD_REQUEST, "malformed JSON"),
        request(Method::PATCH, &light_path, r#"[true]"#)
            .refused(StatusCode::UNPROCESSABLE_ENTITY, "JSON object"),
        request(Method::PATCH, &light_path, r#"{"on": "yes"}"#)
            .refused(StatusCode::UNPROCESSABLE_ENTITY, "expected a boolean"),
        request(Method::PATCH, &light_path, r#"{"onn": false}"#)
            .refused(StatusCode::UNPROCESSABLE_ENTITY, "unknown field `onn`"),
        request(Method::PATCH, &light_path, r#"{}"#)
            .refused(StatusCode::UNPROCESSABLE_ENTITY, "nothing to change"),
        request(Method::PATCH, &light_path, r#"{"intensity": [1, 2]}"#)
            .refused(StatusCode::UNPROCESSABLE_ENTITY, "invalid length 2"),
        request(Method::PATCH, &light_path, r#"{"intensity": "2"}"#)
            .refused(StatusCode::UNPROCESSABLE_ENTITY, "invalid type"),
        request(Method::PATCH, &light_path, r#"{"intensity": -2}"#)
            .refused(StatusCode::UNPROCESSABLE_ENTITY, "intensity"),
        request(Method::PATCH, &light_path, r#"{"intensity": [-1, 1, 1]}"#)
            .refused(StatusCode::UNPROCESSABLE_ENTITY, "intensity"),
        request(Method::PATCH, &light_path, r#"{"intensity": [1, 1, 1e7]}"#)
            .refused(StatusCode::UNPROCESSABLE_ENTITY, "1000000"),
        request(Method::PATCH, &light_path, r#"{"intensity": [1e39, 1, 1]}"#)
            .refused(StatusCode::UNPROCESSABLE_ENTITY, "inf"),
        // Well-formed JSON out of any float's range, and a fourth channel: the shape, 422.
        request(
            Method::PATCH,
            &light_path,
            r#"{"intensity": [1e999, 1, 1]}"#,
        )
        .refused(StatusCode::UNPROCESSABLE_ENTITY, "out of range"),
        request(
            Method::PATCH,
            &light_path,
            r#"{"intensity": [1, 1, -1e999]}"#,
        )
        .refused(StatusCode::UNPROCESSABLE_ENTITY, "out of range"),
        request(Method::PATCH, &light_path, r#"{"intensity": [1, 1, 1, 1]}"#)
            .refused(StatusCode::UNPROCESSABLE_ENTITY, "invalid length 4"),
        request(Method::PATCH, &light_path, r#"{"intensity": []}"#)
            .refused(StatusCode::UNPROCESSABLE_ENTITY, "invalid length 0"),
        request(Method::PATCH, &light_path, r#"{"intensity": [1, "2", 3]}"#)
            .refused(StatusCode::UNPROCESSABLE_ENTITY, "invalid type"),
        request(Method::PATCH, &light_path, r#"{"on": false, "on": true}"#)
            .refused(StatusCode::UNPROCESSABLE_ENTITY, "duplicate field"),
        request(
            Method::POST,
            "/api/state",
            format!(r#"{{"lights": {{"{light}": {{"intensity": [2, 2, 2, 2]}}}}}}"#),
        )
        .refused(StatusCode::UNPROCESSABLE_ENTITY, "invalid length 4"),
        // Malformed syntax stays 400, out-of-range numbers or not.
        request(Method::PATCH, &light_path, r#"{"on": false} trailing"#)
            .refused(StatusCode::BAD_REQUEST, "malformed JSON"),
        request(Method::PATCH, &light_path, r#"{"intensity": [1e999, 1, 1]"#)
            .refused(StatusCode::BAD_REQUEST, "malformed JSON"),
        request(Method::PATCH, &light_path, r#"{"intensity": [1e, 1, 1]}"#)
            .refused(StatusCode::BAD_REQUEST, "malformed JSON"),
        request(Method::PATCH, &light_path, "   ")
            .refused(StatusCode::BAD_REQUEST, "malformed JSON"),
        request(
            Method::PATCH,
            &light_path,
            r#"{"on": false, "intensity": [1, -0.5, 1]}"#,
        )
        .refused(StatusCode::UNPROCESSABLE_ENTITY, "intensity"),
        request(Method::PATCH, &object_path, r#"{"visible": 0}"#)
            .refused(StatusCode::UNPROCESSABLE_ENTITY, "expected a boolean"),
        request(Method::PATCH, &object_path, r#"{}"#)
            .refused(StatusCode::UNPROCESSABLE_ENTITY, "missing field `visible`"),
    ]
}

/// Batches (`POST /api/state`) with one bad change, applying none of it, and a body over the
/// limit.
fn batch_refusals(light: &str, static_light: &str, object: &str) -> Vec<Refusal> {
    let huge = format!(
        "{{\"lights\": {{\"{light}\": {{\"on\": true}}}}, \"pad\": \"{}\"}}",
        "x".repeat(100_000)
    );
    vec![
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
    ]
}

/// Reads that are refused: tiles outside the atlas or misnamed, bad queries, no such route or
/// method.
fn read_refusals() -> Vec<Refusal> {
    vec![
        request(Method::GET, "/api/tiles/8/0.png", "")
            .refused(StatusCode::NOT_FOUND, "outside the atlas"),
        request(Method::GET, "/api/tiles/0/8.exr", "")
            .refused(StatusCode::NOT_FOUND, "outside the atlas"),
        request(Method::GET, "/api/tiles/4294967295/0.png", "")
            .refused(StatusCode::NOT_FOUND, "outside the atlas"),
        request(Method::GET, "/api/tiles/x/0.png", "").refused(StatusCode::BAD_REQUEST, "tile x"),
        request(Method::GET, "/api/tiles/0/-1.png", "").refused(StatusCode::BAD_REQUEST, "tile y"),
        request(Method::GET, "/api/tiles/0/99999999999.png", "")
            .refused(StatusCode::BAD_REQUEST, "tile y"),
        request(Method::GET, "/api/tiles/0/0.gif", "")
            .refused(StatusCode::NOT_FOUND, "no tile file"),
        request(Method::GET, "/api/tiles/0/0", "").refused(StatusCode::NOT_FOUND, "no tile file"),
        request(Method::GET, "/api/tiles/0/0.png?exposure=-1", "")
            .refused(StatusCode::BAD_REQUEST, "exposure"),
        request(Method::GET, "/api/tiles/0/0.exr?half=maybe", "")
            .refused(StatusCode::BAD_REQUEST, "half"),
        request(Method::GET, "/api/tiles/0/0.exr?exposure=1", "")
            .refused(StatusCode::BAD_REQUEST, "unknown query parameter"),
        request(Method::GET, "/api/lightmap.png?exposure=0", "")
            .refused(StatusCode::BAD_REQUEST, "exposure"),
        request(Method::GET, "/api/lightmap.png?exposure=inf", "")
            .refused(StatusCode::BAD_REQUEST, "exposure"),
        request(Method::GET, "/api/lightmap.png?exposure=bright", "")
            .refused(StatusCode::BAD_REQUEST, "exposure"),
        request(Method::GET, "/api/lightmap.png?exposure=1&exposure=2", "")
            .refused(StatusCode::BAD_REQUEST, "twice"),
        request(Method::GET, "/api/lightmap.exr?half=2", "")
            .refused(StatusCode::BAD_REQUEST, "half"),
        request(Method::GET, "/api/lightmap.exr?format=tiff", "")
            .refused(StatusCode::BAD_REQUEST, "unknown query parameter"),
        request(Method::GET, "/api/changes", "").refused(StatusCode::BAD_REQUEST, "since"),
        request(Method::GET, "/api/changes?since=abc", "")
            .refused(StatusCode::BAD_REQUEST, "since"),
        request(Method::GET, "/api/changes?since=-1", "").refused(StatusCode::BAD_REQUEST, "since"),
        request(Method::GET, "/api/changes?since=1.5", "")
            .refused(StatusCode::BAD_REQUEST, "since"),
        request(Method::GET, "/api/nothing", "").refused(StatusCode::NOT_FOUND, "no route"),
        request(Method::DELETE, "/api/state", "")
            .refused(StatusCode::METHOD_NOT_ALLOWED, "not allowed"),
        request(Method::GET, "/api/lights/lamp", "")
            .refused(StatusCode::METHOD_NOT_ALLOWED, "not allowed"),
    ]
}

/// Sends `refusal`'s request: its status, and an `{"error"}` body that mentions its word.
async fn assert_refused(server: &TestApp, refusal: Refusal) {
    let Refusal {
        method,
        path,
        body,
        status,
        mention,
    } = refusal;
    let response = send(server, method.clone(), &path, body.clone()).await;
    let got = response.status();
    let text = response.text().await.expect("body");
    let shown = if body.len() > 80 {
        format!("{}…", &body[..80])
    } else {
        body
    };
    assert_eq!(got, status, "{method} {path} {shown} → {text}");
    let error: Value =
        serde_json::from_str(&text).unwrap_or_else(|_| panic!("{method} {path}: not JSON: {text}"));
    let message = error["error"]
        .as_str()
        .unwrap_or_else(|| panic!("{method} {path}: no \"error\": {text}"));
    assert!(
        message.contains(&mention),
        "{method} {path} {shown}: {message:?} should mention {mention:?}"
    );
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

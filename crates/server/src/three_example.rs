//! The three.js example page: an engine-style client of the change protocol
//! (`docs/protocol.md`) written against three.js, served from the same origin as the API.
//!
//! `GET /examples/three/` answers the page (`web/three/index.html`) and
//! `GET /examples/three/{file}` its script, both compiled into the binary like the preview
//! page. three.js itself comes from npm (`npm ci --prefix web/three`) and is read from that
//! package's directory (by default `web/three/node_modules/three` of the source tree this
//! binary was built from; `serve --three-dir`) by `GET /examples/three/vendor/{path}`, which
//! answers only JavaScript files under the package's `build/` and `examples/jsm/`, no path
//! that leaves them, and names the install command when the package is not there.

use std::path::{Component, Path, PathBuf};
use std::sync::Arc;

use axum::extract::rejection::PathRejection;
use axum::extract::{Path as UrlPath, State};
use axum::http::{header, HeaderValue};
use axum::response::{IntoResponse, Response};

use super::error::ApiError;
use super::AppState;
use relight_core::files;

const HTML: &str = "text/html; charset=utf-8";
const JS: &str = "text/javascript; charset=utf-8";

/// The largest vendor file served (three.module.js and three.core.js are ≈ 1.5 MB).
const VENDOR_FILE_LIMIT: u64 = 8 << 20;

/// The npm package directory of three.js in the source tree this binary was built from
/// (`web/three/`, two levels above this crate's `crates/server`).
pub fn default_three_dir() -> PathBuf {
    let crate_dir = Path::new(env!("CARGO_MANIFEST_DIR"));
    let repository = crate_dir.ancestors().nth(2).unwrap_or(crate_dir);
    repository.join("web/three/node_modules/three")
}

/// The page's own files, embedded at build time.
const FILES: &[(&str, &str, &[u8])] = &[
    (
        "index.html",
        HTML,
        include_bytes!("../../../web/three/index.html"),
    ),
    ("main.js", JS, include_bytes!("../../../web/three/main.js")),
];

fn embedded(name: &str) -> Result<Response, ApiError> {
    let (_, content_type, bytes) =
        FILES
            .iter()
            .find(|(file, _, _)| *file == name)
            .ok_or_else(|| {
                ApiError::not_found(format!(
                    "no file {name:?} in the three.js example: it has index.html and main.js"
                ))
            })?;
    Ok((
        [
            (header::CONTENT_TYPE, HeaderValue::from_static(content_type)),
            (header::CACHE_CONTROL, HeaderValue::from_static("no-cache")),
        ],
        *bytes,
    )
        .into_response())
}

/// `GET /examples/three/`: the page.
pub async fn index() -> Result<Response, ApiError> {
    embedded("index.html")
}

/// `GET /examples/three/{file}`: the page's script.
pub async fn file(file: Result<UrlPath<String>, PathRejection>) -> Result<Response, ApiError> {
    let UrlPath(file) = file?;
    embedded(&file)
}

/// `GET /examples/three/vendor/{*path}`: a JavaScript file of the three.js package.
pub async fn vendor(
    State(app): State<Arc<AppState>>,
    path: Result<UrlPath<String>, PathRejection>,
) -> Result<Response, ApiError> {
    let UrlPath(path) = path?;
    let relative = vendor_path(&path)?;
    let dir = app.three_dir.clone();
    let file = dir.join(&relative);
    // The file, and (when it cannot be read) whether the package is there at all: both are
    // file-system calls, off the async threads.
    let package = dir.join("package.json");
    let (bytes, installed) = tokio::task::spawn_blocking(move || {
        let bytes = files::read_bounded(&file, VENDOR_FILE_LIMIT);
        let installed = bytes.is_ok() || package.is_file();
        (bytes, installed)
    })
    .await
    .map_err(|error| ApiError::internal(format!("reading {path}: {error}")))?;
    match bytes {
        Ok(bytes) => Ok((
            [
                (header::CONTENT_TYPE, HeaderValue::from_static(JS)),
                (header::CACHE_CONTROL, HeaderValue::from_static("no-cache")),
            ],
            bytes,
        )
            .into_response()),
        Err(error) if !installed => Err(ApiError::not_found(format!(
            "three.js is not installed in {} ({error}): run `npm ci --prefix web/three` in the \
             relight source tree, or start `relight serve --three-dir DIR` with DIR the `three` \
             package's directory",
            dir.display()
        ))),
        Err(error) => Err(ApiError::not_found(format!(
            "no three.js file {path}: {error}"
        ))),
    }
}

/// `path` as a path inside the package, if it names a JavaScript file under `build/` or
/// `examples/jsm/` with plain components (no `..`, no root, nothing hidden).
fn vendor_path(path: &str) -> Result<PathBuf, ApiError> {
    let refuse = |why: &str| {
        ApiError::not_found(format!(
            "{path:?} is not a three.js file this server serves ({why}): only .js files \
             under build/ and examples/jsm/"
        ))
    };
    let relative = Path::new(path);
    let plain = relative.components().all(|component| match component {
        Component::Normal(name) => name
            .to_str()
            .is_some_and(|name| !name.starts_with('.') && !name.contains('\\')),
        _ => false,
    });
    if !plain {
        return Err(refuse("not a plain relative path"));
    }
    if !(relative.starts_with("build") || relative.starts_with("examples/jsm")) {
        return Err(refuse("outside build/ and examples/jsm/"));
    }
    if relative.extension().and_then(|e| e.to_str()) != Some("js") {
        return Err(refuse("not a .js file"));
    }
    Ok(relative.to_path_buf())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn only_javascript_under_build_and_examples_is_served() {
        for good in [
            "build/three.module.js",
            "build/three.core.js",
            "examples/jsm/loaders/GLTFLoader.js",
            "examples/jsm/utils/BufferGeometryUtils.js",
        ] {
            assert!(vendor_path(good).is_ok(), "{good}");
        }
        for bad in [
            "../package.json",
            "build/../../../etc/passwd.js",
            "/etc/passwd.js",
            "package.json",
            "build/three.cjs",
            "src/Three.js",
            "build/.hidden.js",
            "examples/jsm",
            "examples/fonts/x.js",
            "build\\..\\x.js",
        ] {
            assert!(vendor_path(bad).is_err(), "{bad}");
        }
    }
}

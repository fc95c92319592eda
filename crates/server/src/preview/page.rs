//! The preview page's own files: they live in `web/` and are compiled into the binary
//! (`include_bytes!`), so `relight serve` needs nothing beside it and no network: `GET /`
//! answers `index.html` and `GET /web/{file}` the scripts and style it loads.

use axum::extract::rejection::PathRejection;
use axum::extract::Path as UrlPath;
use axum::http::{header, HeaderValue};
use axum::response::{IntoResponse, Response};
use bytes::Bytes;

use crate::error::ApiError;

/// One file of the page, embedded at build time.
struct Asset {
    name: &'static str,
    content_type: &'static str,
    bytes: &'static [u8],
}

const HTML: &str = "text/html; charset=utf-8";
const JS: &str = "text/javascript; charset=utf-8";
const CSS: &str = "text/css; charset=utf-8";

/// An `Asset` of the file `web/NAME`, embedded at build time.
macro_rules! web_asset {
    ($name:literal, $content_type:expr) => {
        Asset {
            name: $name,
            content_type: $content_type,
            bytes: include_bytes!(concat!("../../../../web/", $name)),
        }
    };
}

/// Every file under `web/` the page loads; `index.html` is also served at `/`.
const ASSETS: &[Asset] = &[
    web_asset!("index.html", HTML),
    web_asset!("style.css", CSS),
    web_asset!("main.js", JS),
    web_asset!("api.js", JS),
    web_asset!("viewer.js", JS),
    web_asset!("atlas.js", JS),
    web_asset!("panel.js", JS),
    web_asset!("canvas.js", JS),
    web_asset!("glb.js", JS),
];

/// `asset` as the answer: its content type, and no caching without revalidation.
fn asset_response(asset: &Asset) -> Response {
    (
        [
            (
                header::CONTENT_TYPE,
                HeaderValue::from_static(asset.content_type),
            ),
            (header::CACHE_CONTROL, HeaderValue::from_static("no-cache")),
        ],
        Bytes::from_static(asset.bytes),
    )
        .into_response()
}

/// `GET /`: the page.
pub async fn index() -> Result<Response, ApiError> {
    web_asset("index.html")
}

/// `GET /web/{file}`: one of the page's scripts or its style sheet.
pub async fn web_file(file: Result<UrlPath<String>, PathRejection>) -> Result<Response, ApiError> {
    let UrlPath(file) = file?;
    web_asset(&file)
}

/// The page file named `file`, or 404 naming the files there are.
fn web_asset(file: &str) -> Result<Response, ApiError> {
    ASSETS
        .iter()
        .find(|asset| asset.name == file)
        .map(asset_response)
        .ok_or_else(|| {
            ApiError::not_found(format!(
                "no page file {file:?}: the page has {}",
                ASSETS
                    .iter()
                    .map(|asset| asset.name)
                    .collect::<Vec<_>>()
                    .join(", ")
            ))
        })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_asset_is_embedded_and_named_once() {
        for asset in ASSETS {
            assert!(!asset.bytes.is_empty(), "{} is empty", asset.name);
            assert_eq!(
                ASSETS.iter().filter(|a| a.name == asset.name).count(),
                1,
                "{}",
                asset.name
            );
        }
        assert!(web_asset("index.html").is_ok());
        assert!(web_asset("../Cargo.toml").is_err());
    }
}

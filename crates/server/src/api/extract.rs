//! The two extractors that turn a request into the API's types with `{"error"}` refusals:
//! `JsonBody` (a body sent as application/json, within the guard's body deadline) and
//! `QueryParams` (a query string whose every parameter is known).

use axum::body::Bytes;
use axum::extract::{FromRequest, FromRequestParts, Query, Request};
use axum::http::request::Parts;
use axum::http::{header, HeaderMap, StatusCode};
use serde::de::{DeserializeOwned, IgnoredAny};

use crate::error::ApiError;
use crate::guard::BodyDeadline;
use relight_core::encode::Exposure;

/// A JSON request body of type `T`, sent as `application/json`.
pub struct JsonBody<T>(pub T);

/// Whether the Content-Type is `application/json` (any parameters).
fn is_json(headers: &HeaderMap) -> Result<(), ApiError> {
    let given = headers.get(header::CONTENT_TYPE).map(|v| v.to_str());
    let essence = match given {
        Some(Ok(value)) => value.split(';').next().unwrap_or_default().trim(),
        Some(Err(_)) => "(not text)",
        None => {
            return Err(ApiError::new(
                StatusCode::UNSUPPORTED_MEDIA_TYPE,
                "a change must be sent with Content-Type: application/json (none was given)",
            ))
        }
    };
    if essence.eq_ignore_ascii_case("application/json") {
        Ok(())
    } else {
        Err(ApiError::new(
            StatusCode::UNSUPPORTED_MEDIA_TYPE,
            format!("a change must be sent with Content-Type: application/json, not {essence:?}"),
        ))
    }
}

impl<S, T> FromRequest<S> for JsonBody<T>
where
    S: Send + Sync,
    T: DeserializeOwned,
{
    type Rejection = ApiError;

    async fn from_request(request: Request, state: &S) -> Result<Self, ApiError> {
        is_json(request.headers())?;
        let deadline = request.extensions().get::<BodyDeadline>().copied();
        let bytes = match deadline {
            Some(deadline) => {
                tokio::time::timeout_at(deadline.at, Bytes::from_request(request, state))
                    .await
                    .map_err(|_| {
                        ApiError::new(
                            StatusCode::REQUEST_TIMEOUT,
                            format!(
                                "the request body did not arrive within {} s",
                                deadline.timeout.as_secs_f64()
                            ),
                        )
                    })??
            }
            None => Bytes::from_request(request, state).await?,
        };
        // Syntax first, skipping over values without converting them (so 1e999 is well-formed
        // JSON here): malformed is 400, and whatever fails after that is the shape, 422.
        if let Err(error) = serde_json::from_slice::<IgnoredAny>(&bytes) {
            return Err(ApiError::from_json(&error));
        }
        // serde takes a JSON array for a struct too (`[true]` as `{"on": true}`): refuse it.
        if bytes.iter().find(|b| !b.is_ascii_whitespace()) == Some(&b'[') {
            return Err(ApiError::unprocessable(
                "the request body must be a JSON object, not an array",
            ));
        }
        serde_json::from_slice(&bytes)
            .map(JsonBody)
            .map_err(|e| ApiError::unprocessable(format!("invalid request body: {e}")))
    }
}

/// The query string as name=value pairs; each handler takes the parameters it knows and
/// `finish` refuses any left over, naming them.
pub struct QueryParams(Vec<(String, String)>);

impl<S: Send + Sync> FromRequestParts<S> for QueryParams {
    type Rejection = ApiError;

    async fn from_request_parts(parts: &mut Parts, state: &S) -> Result<Self, ApiError> {
        let Query(pairs) = Query::<Vec<(String, String)>>::from_request_parts(parts, state).await?;
        Ok(QueryParams(pairs))
    }
}

impl QueryParams {
    fn take(&mut self, name: &str) -> Result<Option<String>, ApiError> {
        let mut found = None;
        while let Some(position) = self.0.iter().position(|(n, _)| n == name) {
            if found.is_some() {
                return Err(ApiError::bad_request(format!(
                    "query parameter {name:?} is given twice"
                )));
            }
            found = Some(self.0.remove(position).1);
        }
        Ok(found)
    }

    /// `exposure=E`: a finite number > 0.
    pub fn exposure(&mut self) -> Result<Option<f32>, ApiError> {
        self.take("exposure")?
            .map(|text| match text.trim().parse::<f32>() {
                Ok(e) if Exposure::new(e).is_some() => Ok(e),
                _ => Err(ApiError::bad_request(format!(
                    "exposure {text:?} must be a finite number greater than 0"
                ))),
            })
            .transpose()
    }

    /// `half=true|false|1|0` (absent: false).
    pub fn half(&mut self) -> Result<bool, ApiError> {
        match self.take("half")?.as_deref() {
            None | Some("false") | Some("0") => Ok(false),
            Some("true") | Some("1") | Some("") => Ok(true),
            Some(other) => Err(ApiError::bad_request(format!(
                "half {other:?} must be true or false"
            ))),
        }
    }

    /// `since=V`, required: a non-negative integer version.
    pub fn since(&mut self) -> Result<u64, ApiError> {
        let text = self.take("since")?.ok_or_else(|| {
            ApiError::bad_request(
                "missing query parameter \"since\": the version you hold (0 for everything)",
            )
        })?;
        text.trim().parse::<u64>().map_err(|_| {
            ApiError::bad_request(format!(
                "since {text:?} must be a non-negative integer version"
            ))
        })
    }

    /// `format=png|rgba`: how a bundle's tiles come (absent: PNG files).
    pub fn tile_format(&mut self) -> Result<crate::bundle::TileFormat, ApiError> {
        let Some(text) = self.take("format")? else {
            return Ok(crate::bundle::TileFormat::Png);
        };
        crate::bundle::TileFormat::from_name(text.trim()).ok_or_else(|| {
            ApiError::bad_request(format!(
                "format {text:?} must be \"png\" (PNG files, the default) or \"rgba\" (raw 8-bit RGBA)"
            ))
        })
    }

    /// `page=P`: one page of an atlas of `pages` (absent: every page, stacked top to
    /// bottom, which is the whole atlas when it has one page).
    pub fn page(&mut self, pages: u32) -> Result<Option<u32>, ApiError> {
        let Some(text) = self.take("page")? else {
            return Ok(None);
        };
        match text.trim().parse::<u32>() {
            Ok(page) if page < pages => Ok(Some(page)),
            Ok(page) => Err(ApiError::not_found(format!(
                "page {page} is past the atlas's {pages} page{} (pages count from 0)",
                if pages == 1 { "" } else { "s" }
            ))),
            Err(_) => Err(ApiError::bad_request(format!(
                "page {text:?} must be a non-negative integer"
            ))),
        }
    }

    /// Refuses parameters no one took.
    pub fn finish(self) -> Result<(), ApiError> {
        match self.0.first() {
            None => Ok(()),
            Some((name, _)) => Err(ApiError::bad_request(format!(
                "unknown query parameter {name:?}"
            ))),
        }
    }
}

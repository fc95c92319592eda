//! `ApiError`: every refusal the HTTP API gives, as a status code and a JSON body
//! `{"error": "..."}` that names the problem. Session errors map to their statuses here
//! (unknown name 404, static light 409, bad intensity 422, encoding failure 500), and so do
//! axum's own extractor rejections, so no plain-text error ever reaches a client.

use axum::extract::rejection::{BytesRejection, PathRejection, QueryRejection};
use axum::http::StatusCode;
use axum::response::{IntoResponse, Response};
use axum::Json;

use relight_core::error_chain;
use relight_core::live::SessionError;
use relight_core::state::StateError;

/// A refusal: the status answered and the message sent as `{"error": message}`.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ApiError {
    /// The HTTP status of the answer.
    pub status: StatusCode,
    /// What was wrong, in words for a person: the body's `error`.
    pub message: String,
}

impl ApiError {
    /// A refusal with `status`, saying `message`.
    pub fn new(status: StatusCode, message: impl Into<String>) -> ApiError {
        ApiError {
            status,
            message: message.into(),
        }
    }

    /// 400: a request that cannot be read: malformed JSON or an empty body, a bad query
    /// value, a tile coordinate that is not a number.
    pub fn bad_request(message: impl Into<String>) -> ApiError {
        ApiError::new(StatusCode::BAD_REQUEST, message)
    }

    /// 404: what the request names does not exist.
    pub fn not_found(message: impl Into<String>) -> ApiError {
        ApiError::new(StatusCode::NOT_FOUND, message)
    }

    /// 503: the server cannot take this now (a limit of its own), and says why.
    pub fn unavailable(message: impl Into<String>) -> ApiError {
        ApiError::new(StatusCode::SERVICE_UNAVAILABLE, message)
    }

    /// 422: well-formed JSON the API cannot take (the wrong shape, a value out of range, a
    /// change that names nothing to change).
    pub fn unprocessable(message: impl Into<String>) -> ApiError {
        ApiError::new(StatusCode::UNPROCESSABLE_ENTITY, message)
    }

    /// 500: the server failed at something that should not fail.
    pub fn internal(message: impl Into<String>) -> ApiError {
        ApiError::new(StatusCode::INTERNAL_SERVER_ERROR, message)
    }

    /// A body that is not JSON (400) or JSON of the wrong shape (422).
    pub fn from_json(error: &serde_json::Error) -> ApiError {
        use serde_json::error::Category;
        match error.classify() {
            Category::Data => ApiError::unprocessable(format!("invalid request body: {error}")),
            Category::Eof if error.line() == 1 && error.column() == 0 => {
                ApiError::bad_request("the request body is empty: expected a JSON object")
            }
            Category::Syntax | Category::Eof | Category::Io => {
                ApiError::bad_request(format!("malformed JSON: {error}"))
            }
        }
    }
}

impl std::fmt::Display for ApiError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{} {}", self.status.as_u16(), self.message)
    }
}

impl std::error::Error for ApiError {}

impl IntoResponse for ApiError {
    fn into_response(self) -> Response {
        if self.status.is_server_error() {
            tracing::error!(status = self.status.as_u16(), "{}", self.message);
        } else {
            tracing::debug!(status = self.status.as_u16(), "{}", self.message);
        }
        (
            self.status,
            Json(serde_json::json!({ "error": self.message })),
        )
            .into_response()
    }
}

impl From<SessionError> for ApiError {
    fn from(error: SessionError) -> ApiError {
        let status = match &error {
            SessionError::State(StateError::UnknownLight(..) | StateError::UnknownObject(..)) => {
                StatusCode::NOT_FOUND
            }
            SessionError::State(StateError::StaticLight(_)) => StatusCode::CONFLICT,
            SessionError::State(_) => StatusCode::UNPROCESSABLE_ENTITY,
            SessionError::BadExposure(_) => StatusCode::BAD_REQUEST,
            SessionError::Encode { .. } => StatusCode::INTERNAL_SERVER_ERROR,
            // The change could not be made durable, so it was not made.
            SessionError::Persist(_) => StatusCode::SERVICE_UNAVAILABLE,
            SessionError::VersionsExhausted(_) => StatusCode::SERVICE_UNAVAILABLE,
        };
        ApiError::new(status, error_chain(&error))
    }
}

/// The body could not be read: over the size limit (413) or a broken connection.
impl From<BytesRejection> for ApiError {
    fn from(rejection: BytesRejection) -> ApiError {
        let status = rejection.status();
        if status == StatusCode::PAYLOAD_TOO_LARGE {
            ApiError::new(
                status,
                format!(
                    "the request body is larger than the limit of {} bytes",
                    crate::MAX_BODY_BYTES
                ),
            )
        } else {
            ApiError::new(
                status,
                format!("could not read the request body: {}", rejection.body_text()),
            )
        }
    }
}

impl From<PathRejection> for ApiError {
    fn from(rejection: PathRejection) -> ApiError {
        ApiError::new(
            rejection.status(),
            format!("bad path: {}", rejection.body_text()),
        )
    }
}

impl From<QueryRejection> for ApiError {
    fn from(rejection: QueryRejection) -> ApiError {
        ApiError::bad_request(format!("bad query string: {}", rejection.body_text()))
    }
}

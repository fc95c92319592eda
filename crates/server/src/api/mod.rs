//! The JSON the API speaks: request bodies (with unknown fields refused, so a misspelt field
//! is an error and not a silent no-op), response views, and the two extractors that turn a
//! body or a query string into them with `{"error"}` refusals (`JsonBody`, `QueryParams`).
//!
//! `JsonBody` takes a body sent as `Content-Type: application/json` (parameters such as
//! `; charset=utf-8` allowed; anything else is 415: a cross-site form cannot send JSON without
//! the browser asking first), within the guard's body deadline (408), and answers 400 for
//! malformed JSON (its syntax), 422 for well-formed JSON of the wrong shape or out of range
//! (a wrong type, `1e999`, four intensity channels), 413 over the body limit.

//!
//! The request bodies are in `patches`, the response views in `views`, the extractors in
//! `extract`; every name is re-exported here, where handlers and clients find them.

mod extract;
mod patches;
mod views;

pub use extract::*;
pub use patches::*;
pub use views::*;

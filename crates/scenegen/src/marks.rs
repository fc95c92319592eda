//! The marks relight reads from node `extras` (docs/architecture.md's conventions), as the
//! generated scenes set them: an object that can be shown or hidden, a light that never
//! changes.

use serde_json::{json, Value};

/// Node extras marking a mesh node as an object that can be shown or hidden.
pub fn toggleable_extras() -> Option<Value> {
    Some(json!({"relight_toggleable": true}))
}

/// Node extras marking a light as static (it never changes, so it may be baked into B).
pub fn static_extras() -> Option<Value> {
    Some(json!({"relight_static": true}))
}

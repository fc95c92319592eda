//! Scene marks carried in glTF node `extras` (flat keys, as Blender exports custom
//! properties): `relight_toggleable: true` on a mesh node, `relight_static: true` on a light
//! node, and atlas settings on the scene (`relight_atlas_size`, `relight_tile_size`,
//! `relight_uv_layout`).

use serde_json::Value;

/// Parses a glTF `extras` value into JSON; absent or unparsable extras are `Null`.
pub fn extras_value(extras: &gltf::json::Extras) -> Value {
    extras
        .as_ref()
        .and_then(|raw| serde_json::from_str(raw.get()).ok())
        .unwrap_or(Value::Null)
}

/// A boolean mark: `true`, `1`, or the strings "true"/"1"/"yes" (Blender writes 0/1 for
/// boolean-like int properties).
pub fn flag(extras: &Value, key: &str) -> bool {
    match extras.get(key) {
        Some(Value::Bool(value)) => *value,
        Some(Value::Number(number)) => number.as_f64().is_some_and(|v| v != 0.0),
        Some(Value::String(text)) => {
            matches!(text.to_ascii_lowercase().as_str(), "true" | "1" | "yes")
        }
        _ => false,
    }
}

/// A positive integer setting such as `relight_atlas_size`.
pub fn positive_integer(extras: &Value, key: &str) -> Option<u64> {
    extras.get(key).and_then(|value| match value {
        Value::Number(number) => number.as_u64().or_else(|| {
            number
                .as_f64()
                .filter(|v| v.fract() == 0.0 && *v > 0.0)
                .map(|v| v as u64)
        }),
        Value::String(text) => text.parse().ok(),
        _ => None,
    })
}

/// A text setting such as `relight_uv_layout`; `None` if absent or not a string.
pub(crate) fn text<'a>(extras: &'a Value, key: &str) -> Option<&'a str> {
    extras.get(key).and_then(Value::as_str)
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    #[test]
    fn flags_accept_blender_styles() {
        assert!(flag(
            &json!({"relight_toggleable": true}),
            "relight_toggleable"
        ));
        assert!(flag(
            &json!({"relight_toggleable": 1}),
            "relight_toggleable"
        ));
        assert!(flag(
            &json!({"relight_toggleable": "yes"}),
            "relight_toggleable"
        ));
        assert!(!flag(
            &json!({"relight_toggleable": 0}),
            "relight_toggleable"
        ));
        assert!(!flag(&json!({}), "relight_toggleable"));
        assert!(!flag(&Value::Null, "relight_toggleable"));
    }

    #[test]
    fn integers_from_numbers_and_strings() {
        assert_eq!(positive_integer(&json!({"n": 512}), "n"), Some(512));
        assert_eq!(positive_integer(&json!({"n": 512.0}), "n"), Some(512));
        assert_eq!(positive_integer(&json!({"n": "64"}), "n"), Some(64));
        assert_eq!(positive_integer(&json!({"n": -3}), "n"), None);
    }
}

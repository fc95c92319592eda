//! A TEXCOORD_1 that is no valid light-map UV under `--uv auto` (issue 12): auto unwraps
//! every mesh and does not use the file's TEXCOORD_1, so values outside [0,1], NaN, too few
//! entries, or a type a light-map UV cannot have do not refuse the file (a note says it was
//! not used); they still do without `--uv auto`. An accessor whose bytes run past its buffer
//! view makes the file unreadable and is refused either way.

use relight_core::scene::{load_scene, Scene, SceneError, SceneOverrides, UvSource};
use serde_json::{json, Value};

use crate::support::handmade::{data_uri, triangle, triangle_buffer, write_json};

fn load(json: &Value, uv: Option<UvSource>) -> Result<Scene, SceneError> {
    let dir = crate::support::temp_dir();
    let path = write_json(dir.path(), "scene.gltf", json);
    let overrides = SceneOverrides {
        atlas_size: Some(32),
        tile_size: Some(8),
        uv,
        ..Default::default()
    };
    load_scene(&path, &overrides)
}

/// The handmade triangle with its TEXCOORD_1 values replaced by `uvs` (three pairs).
fn with_uv_values(uvs: [f32; 6]) -> Value {
    let mut bytes = triangle_buffer([0, 1, 2]);
    for (i, v) in uvs.iter().enumerate() {
        bytes[36 + 4 * i..40 + 4 * i].copy_from_slice(&v.to_le_bytes());
    }
    let mut json = triangle();
    json["buffers"][0]["uri"] = json!(data_uri(&bytes));
    json
}

fn edited(edit: impl FnOnce(&mut Value)) -> Value {
    let mut json = triangle();
    edit(&mut json);
    json
}

#[test]
fn a_bad_texcoord1_refuses_the_file_unless_uv_auto_leaves_it_unused() {
    let cases: Vec<(&str, Value, &str)> = vec![
        (
            "out of range",
            with_uv_values([0.0, 0.0, 3.5, 0.0, 0.0, -2.0]),
            "TEXCOORD_1",
        ),
        (
            "NaN",
            with_uv_values([0.0, 0.0, f32::NAN, 0.0, 0.0, 1.0]),
            "TEXCOORD_1",
        ),
        (
            "too few entries",
            edited(|j| j["accessors"][1]["count"] = json!(2)),
            "2 entries for 3 positions",
        ),
        (
            "plain integers",
            edited(|j| j["accessors"][1]["componentType"] = json!(5121)),
            "normalized U8 / U16",
        ),
        (
            "scalar",
            edited(|j| j["accessors"][1]["type"] = json!("SCALAR")),
            "TEXCOORD_1",
        ),
    ];
    for (what, json, reason) in cases {
        let refused = load(&json, None).expect_err(what);
        assert!(refused.to_string().contains(reason), "{what}: {refused}");
        let refused = load(&json, Some(UvSource::Texcoord1)).expect_err(what);
        assert!(refused.to_string().contains(reason), "{what}: {refused}");
        let scene = load(&json, Some(UvSource::Auto)).unwrap_or_else(|e| panic!("{what}: {e}"));
        assert_eq!(scene.triangles.len(), 1, "{what}");
        let uv = scene.triangles[0].atlas_uv;
        let texels = (uv[1] - uv[0]).perp_dot(uv[2] - uv[0]).abs() * 32.0 * 32.0;
        assert!(texels > 1.0, "{what}: {uv:?}");
        assert!(
            uv.iter()
                .all(|p| p.is_finite() && p.min_element() >= 0.0 && p.max_element() <= 1.0),
            "{what}: {uv:?}"
        );
        assert!(
            scene
                .report
                .notes
                .iter()
                .any(|n| n.contains(reason) && n.contains("not used")),
            "{what}: {:?}",
            scene.report.notes
        );
    }
}

#[test]
fn an_unreadable_texcoord1_is_refused_even_under_uv_auto() {
    // 1000 VEC2 floats run past the 24-byte buffer view: the file itself is broken.
    let json = edited(|j| j["accessors"][1]["count"] = json!(1000));
    for uv in [None, Some(UvSource::Auto)] {
        let error = load(&json, uv).expect_err("refused");
        assert!(
            matches!(&error, SceneError::BadAccessor { attribute, accessor: 1, .. } if attribute == "TEXCOORD_1"),
            "{uv:?}: {error}"
        );
        assert!(error.to_string().contains("buffer view 1"), "{error}");
    }
    // A sound TEXCOORD_1 under auto: unused, no note.
    let scene = load(&triangle(), Some(UvSource::Auto)).expect("loads");
    assert!(!scene.report.notes.iter().any(|n| n.contains("not used")));
}

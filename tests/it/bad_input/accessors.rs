//! Accessors that lie about their data are refused before a byte is read, naming the mesh,
//! the attribute and the accessor: wrong types and component types, ranges past their
//! buffer view or buffer, broken sparse data, counts that disagree, indices out of range.
//! Each of these panicked inside the `gltf` crate's reader (or indexed out of bounds) before.

use relight_core::scene::SceneError;
use serde_json::json;

use crate::support::handmade::{
    data_uri, edited_triangle_error, load_json, triangle, triangle_buffer, F32, U16, U8,
};

/// Asserts `error` is about `attribute` accessor `accessor` of mesh "tri" and mentions
/// every one of `words`.
fn assert_accessor_error(error: &SceneError, attribute: &str, accessor: usize, words: &[&str]) {
    let text = error.to_string();
    assert!(
        matches!(error, SceneError::BadAccessor { mesh, attribute: a, accessor: i, .. }
            if mesh == "tri" && a == attribute && *i == accessor),
        "{text}"
    );
    for word in words {
        assert!(text.contains(word), "{text} should mention {word:?}");
    }
}

#[test]
fn the_handmade_triangle_loads() {
    let scene = load_json(&triangle()).unwrap();
    assert_eq!(scene.triangles.len(), 1);
    assert_eq!(scene.meshes[0].name, "tri");
}

#[test]
fn wrong_component_types_and_types_are_refused() {
    // Undeclared u16 POSITION: a debug assertion inside the gltf reader before.
    let error = edited_triangle_error(|j| j["accessors"][0]["componentType"] = json!(U16));
    assert_accessor_error(&error, "POSITION", 0, &["U16", "Vec3 of F32"]);
    let error = edited_triangle_error(|j| j["accessors"][0]["type"] = json!("VEC2"));
    assert_accessor_error(&error, "POSITION", 0, &["Vec2"]);
    // Float indices, and indices pointing at the positions.
    let error = edited_triangle_error(|j| j["accessors"][2]["componentType"] = json!(F32));
    assert_accessor_error(&error, "indices", 2, &["F32", "U8, U16 or U32"]);
    let error = edited_triangle_error(|j| j["meshes"][0]["primitives"][0]["indices"] = json!(0));
    assert_accessor_error(&error, "indices", 0, &["Vec3"]);
    // TEXCOORD_1 may be normalized u8 / u16, not plain integers.
    let error = edited_triangle_error(|j| {
        j["accessors"][1]["componentType"] = json!(U8);
    });
    assert_accessor_error(&error, "TEXCOORD_1", 1, &["U8", "normalized U8 / U16"]);
}

#[test]
fn normalized_texcoords_are_read_as_the_spec_says() {
    let mut json = triangle();
    // Three normalized u16 UV pairs (0,0) (1,0) (0,1) over the first 12 bytes of view 1.
    let mut bytes = triangle_buffer([0, 1, 2]);
    for (i, v) in [0u16, 0, 65535, 0, 0, 65535].iter().enumerate() {
        bytes[36 + 2 * i..38 + 2 * i].copy_from_slice(&v.to_le_bytes());
    }
    json["buffers"][0]["uri"] = json!(data_uri(&bytes));
    json["accessors"][1]["componentType"] = json!(U16);
    json["accessors"][1]["normalized"] = json!(true);
    let scene = load_json(&json).unwrap();
    let uv = scene.triangles[0].atlas_uv;
    assert!(uv[1].x > uv[0].x && uv[2].y > uv[0].y, "{uv:?}");
}

#[test]
fn ranges_past_the_view_or_the_buffer_are_refused() {
    let error = edited_triangle_error(|j| j["accessors"][0]["byteOffset"] = json!(32));
    assert_accessor_error(&error, "POSITION", 0, &["byteOffset 32", "buffer view 0"]);
    let error = edited_triangle_error(|j| j["accessors"][1]["count"] = json!(1000));
    assert_accessor_error(&error, "TEXCOORD_1", 1, &["count 1000", "buffer view 1"]);
    let error = edited_triangle_error(|j| j["accessors"][2]["count"] = json!(u64::MAX));
    assert_accessor_error(&error, "indices", 2, &["runs past"]);
    let error = edited_triangle_error(|j| j["bufferViews"][0]["byteStride"] = json!(24));
    assert_accessor_error(&error, "POSITION", 0, &["byteStride 24"]);
    let error = edited_triangle_error(|j| j["bufferViews"][0]["byteStride"] = json!(8));
    assert_accessor_error(&error, "POSITION", 0, &["byteStride 8", "less than"]);
    let error = edited_triangle_error(|j| j["bufferViews"][1]["byteLength"] = json!(1000));
    assert_accessor_error(
        &error,
        "TEXCOORD_1",
        1,
        &["buffer view 1", "buffer 0 (84 bytes)"],
    );
    let error = edited_triangle_error(|j| j["bufferViews"][2]["byteOffset"] = json!(u64::MAX - 2));
    assert_accessor_error(&error, "indices", 2, &["runs past buffer 0"]);
    let error = edited_triangle_error(|j| j["accessors"][0]["count"] = json!(0));
    assert_accessor_error(&error, "POSITION", 0, &["count 0"]);
}

#[test]
fn sparse_accessors_are_read_or_refused() {
    let sparse = |index_offset: u64, count: u64| {
        json!({
            "count": count,
            "indices": { "bufferView": 3, "byteOffset": index_offset, "componentType": U8 },
            "values": { "bufferView": 4 }
        })
    };
    // Vertex 2 moved from (0,0,1) to (0,0,5).
    let mut json = triangle();
    json["accessors"][0]["sparse"] = sparse(0, 1);
    json["accessors"][0]["max"] = json!([1.0, 0.0, 5.0]);
    let scene = load_json(&json).unwrap();
    assert!(
        scene.triangles[0].positions.iter().any(|p| p.z == 5.0),
        "{:?}",
        scene.triangles[0].positions
    );
    // Without a bufferView the base is zeros; still read.
    json["accessors"][0]
        .as_object_mut()
        .unwrap()
        .remove("bufferView");
    assert!(load_json(&json).is_ok());
    // More substitutions than the accessor has elements, indices past the view, an index
    // out of range.
    let error = edited_triangle_error(|j| j["accessors"][0]["sparse"] = sparse(0, 4));
    assert_accessor_error(&error, "POSITION", 0, &["sparse", "count 4"]);
    let error = edited_triangle_error(|j| j["accessors"][0]["sparse"] = sparse(1, 1));
    assert_accessor_error(
        &error,
        "POSITION",
        0,
        &["sparse", "indices", "buffer view 3"],
    );
    let mut bad_index = triangle_buffer([0, 1, 2]);
    bad_index[68] = 7;
    let error = edited_triangle_error(|j| {
        j["buffers"][0]["uri"] = json!(data_uri(&bad_index));
        j["accessors"][0]["sparse"] = sparse(0, 1);
    });
    assert_accessor_error(&error, "POSITION", 0, &["sparse", "index 7", "count 3"]);
}

#[test]
fn counts_that_disagree_and_indices_out_of_range_name_the_mesh() {
    let error = edited_triangle_error(|j| {
        j["buffers"][0]["uri"] = json!(data_uri(&triangle_buffer([0, 1, 3])));
    });
    assert!(
        matches!(&error, SceneError::BadMesh { mesh, reason } if mesh == "tri"
            && reason.contains("index 3") && reason.contains("3 vertices")),
        "{error}"
    );
    // A NORMAL shorter than POSITION indexed out of bounds in the loader before.
    let error = edited_triangle_error(|j| {
        j["accessors"]
            .as_array_mut()
            .unwrap()
            .push(json!({ "bufferView": 0, "componentType": F32, "count": 2, "type": "VEC3" }));
        j["meshes"][0]["primitives"][0]["attributes"]["NORMAL"] = json!(3);
    });
    assert!(
        matches!(&error, SceneError::BadMesh { mesh, reason } if mesh == "tri"
            && reason.contains("NORMAL has 2 entries for 3 positions")),
        "{error}"
    );
}

/// A mesh instanced by many nodes is read once per instance: the work a small file asks for
/// is bounded (here by a sparse POSITION of 2^20 zeros, which costs no bytes).
#[test]
fn instancing_a_large_accessor_is_bounded() {
    let mut json = triangle();
    for accessor in [0, 1] {
        let values = json!({ "bufferView": 4 });
        let entry = &mut json["accessors"][accessor];
        entry.as_object_mut().unwrap().remove("bufferView");
        entry["count"] = json!(1 << 20);
        entry["sparse"] = json!({
            "count": 1,
            "indices": { "bufferView": 3, "componentType": U8 },
            "values": values
        });
    }
    json["accessors"][0]["max"] = json!([0.0, 0.0, 5.0]);
    assert!(load_json(&json).is_ok(), "one instance is fine");
    json["nodes"] = json!(vec![json!({ "name": "tri", "mesh": 0 }); 12]);
    json["scenes"][0]["nodes"] = json!((0..12).collect::<Vec<_>>());
    let error = load_json(&json).expect_err("twelve instances read too much");
    // The twelve nodes share a name: the one that reads too much is one of `tri.001` ….
    assert!(
        matches!(&error, SceneError::BadMesh { mesh, reason } if mesh.starts_with("tri.0")
            && reason.contains("vertex elements")),
        "{error}"
    );
}

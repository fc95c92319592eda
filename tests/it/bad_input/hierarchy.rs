//! Node hierarchies that are not a forest are refused naming the node: a node that is its own
//! child, two nodes that are each other's children, a node with two parents, a scene root
//! that is also a child. The recursive walk overflowed its stack on the cycles before.
//! Transforms that overflow f32 (the world matrix, or the positions it places) are refused
//! too.

use relight_core::scene::SceneError;
use serde_json::json;

use crate::support::handmade::edited_triangle_error;

fn assert_node_error(error: &SceneError, node: usize, words: &[&str]) {
    let text = error.to_string();
    assert!(
        matches!(error, SceneError::BadNode { node: n, .. } if *n == node),
        "{text}"
    );
    for word in words {
        assert!(text.contains(word), "{text} should mention {word:?}");
    }
}

#[test]
fn a_node_that_is_its_own_child_is_refused() {
    let error = edited_triangle_error(|j| j["nodes"][0]["children"] = json!([0]));
    assert_node_error(&error, 0, &["'tri'", "its own child"]);
}

#[test]
fn two_nodes_that_are_each_others_children_are_refused() {
    let error = edited_triangle_error(|j| {
        j["nodes"][0]["children"] = json!([1]);
        j["nodes"]
            .as_array_mut()
            .unwrap()
            .push(json!({ "name": "b", "children": [0] }));
    });
    assert_node_error(&error, 0, &["cycle", "0 → 1"]);
    // A longer cycle not reachable from the scene is refused as well.
    let error = edited_triangle_error(|j| {
        let nodes = j["nodes"].as_array_mut().unwrap();
        nodes.push(json!({ "children": [2] }));
        nodes.push(json!({ "children": [3] }));
        nodes.push(json!({ "children": [1] }));
    });
    assert_node_error(&error, 1, &["cycle"]);
}

#[test]
fn a_node_reachable_twice_is_refused() {
    // Two groups share the triangle node: glTF allows one parent.
    let error = edited_triangle_error(|j| {
        j["nodes"].as_array_mut().unwrap().extend([
            json!({ "name": "a", "children": [0] }),
            json!({ "name": "b", "children": [0] }),
        ]);
        j["scenes"][0]["nodes"] = json!([1, 2]);
    });
    assert_node_error(
        &error,
        0,
        &["child of both node 1 and node 2", "one parent"],
    );
    let error = edited_triangle_error(|j| {
        j["nodes"]
            .as_array_mut()
            .unwrap()
            .push(json!({ "name": "a", "children": [0, 0] }));
        j["scenes"][0]["nodes"] = json!([1]);
    });
    assert_node_error(&error, 0, &["listed twice among node 1's children"]);
    // A root that is also a child, and a root listed twice.
    let error = edited_triangle_error(|j| {
        j["nodes"]
            .as_array_mut()
            .unwrap()
            .push(json!({ "name": "a", "children": [0] }));
        j["scenes"][0]["nodes"] = json!([1, 0]);
    });
    assert_node_error(&error, 0, &["root node of scene 0", "child of node 1"]);
    let error = edited_triangle_error(|j| j["scenes"][0]["nodes"] = json!([0, 0]));
    assert_node_error(&error, 0, &["listed twice among scene 0's root nodes"]);
}

#[test]
fn a_transform_that_overflows_is_refused() {
    let error = edited_triangle_error(|j| {
        j["nodes"][0]["scale"] = json!([1e38, 1e38, 1e38]);
        j["nodes"]
            .as_array_mut()
            .unwrap()
            .push(json!({ "name": "big", "scale": [1e38, 1e38, 1e38], "children": [0] }));
        j["scenes"][0]["nodes"] = json!([1]);
    });
    assert_node_error(&error, 0, &["not finite"]);
}

/// A finite transform can still carry finite positions past f32's range.
#[test]
fn positions_that_overflow_in_world_space_are_refused() {
    let error = edited_triangle_error(|j| {
        j["nodes"][0]["scale"] = json!([3e38, 3e38, 3e38]);
        j["nodes"][0]["translation"] = json!([3e38, 0.0, 0.0]);
    });
    let text = error.to_string();
    assert!(
        matches!(&error, SceneError::BadMesh { mesh, .. } if mesh == "tri")
            && text.contains("not finite"),
        "{text}"
    );
}

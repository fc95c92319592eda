//! The node hierarchy checked to be a forest before it is walked: no node is its own child,
//! none has two parents (glTF forbids it; a node reachable twice would be loaded twice), no
//! chain of parents comes back on itself, and a scene's roots are roots. All of it without
//! recursion, so a chain of a hundred thousand nodes is as safe as a flat list.

use super::node_name;
use crate::scene::SceneError;

fn bad_node(node: &gltf::Node, reason: String) -> SceneError {
    SceneError::BadNode {
        node: node.index(),
        name: node_name(node),
        reason,
    }
}

/// Refuses a hierarchy that is not a forest, naming the first node found at fault.
pub(super) fn check(gltf: &gltf::Gltf, scene: &gltf::Scene) -> Result<(), SceneError> {
    let nodes: Vec<gltf::Node> = gltf.nodes().collect();
    let mut parents: Vec<Option<usize>> = vec![None; nodes.len()];
    for node in &nodes {
        for child in node.children() {
            let c = child.index();
            if c == node.index() {
                return Err(bad_node(node, "is its own child".into()));
            }
            match parents.get(c).copied().flatten() {
                Some(p) if p == node.index() => {
                    return Err(bad_node(
                        &child,
                        format!("is listed twice among node {p}'s children"),
                    ))
                }
                Some(p) => {
                    return Err(bad_node(
                        &child,
                        format!(
                            "is a child of both node {p} and node {}; glTF allows a node one \
                             parent",
                            node.index()
                        ),
                    ))
                }
                None => {}
            }
            if let Some(slot) = parents.get_mut(c) {
                *slot = Some(node.index());
            }
        }
    }
    check_acyclic(&nodes, &parents)?;
    let mut is_root = vec![false; nodes.len()];
    for root in scene.nodes() {
        let r = root.index();
        if let Some(p) = parents.get(r).copied().flatten() {
            return Err(bad_node(
                &root,
                format!(
                    "is a root node of scene {} and also a child of node {p}",
                    scene.index()
                ),
            ));
        }
        if let Some(seen) = is_root.get_mut(r) {
            if *seen {
                return Err(bad_node(
                    &root,
                    format!("is listed twice among scene {}'s root nodes", scene.index()),
                ));
            }
            *seen = true;
        }
    }
    Ok(())
}

/// With at most one parent per node, a cycle is a chain of parents that returns to a node
/// already on it. Each node is climbed from once: O(nodes).
fn check_acyclic(nodes: &[gltf::Node], parents: &[Option<usize>]) -> Result<(), SceneError> {
    const UNSEEN: usize = usize::MAX;
    const CLEAR: usize = usize::MAX - 1;
    // For each node: UNSEEN, CLEAR (its chain of parents ends at a root), or the start of the
    // climb that is on it now.
    let mut mark = vec![UNSEEN; nodes.len()];
    let mut path = Vec::new();
    for start in 0..nodes.len() {
        path.clear();
        let mut at = Some(start);
        while let Some(node) = at {
            match mark.get(node).copied() {
                Some(m) if m == start => {
                    let cycle_start = path.iter().position(|&n| n == node).unwrap_or(0);
                    let cycle: Vec<String> =
                        path[cycle_start..].iter().map(usize::to_string).collect();
                    let culprit = nodes.get(node).ok_or_else(|| SceneError::BadNode {
                        node,
                        name: format!("node{node}"),
                        reason: "is out of range".into(),
                    })?;
                    return Err(bad_node(
                        culprit,
                        format!(
                            "is its own ancestor: nodes {} are each other's children in a cycle",
                            cycle.join(" → ")
                        ),
                    ));
                }
                Some(UNSEEN) => {
                    mark[node] = start;
                    path.push(node);
                    at = parents.get(node).copied().flatten();
                }
                _ => break,
            }
        }
        for &node in &path {
            mark[node] = CLEAR;
        }
    }
    Ok(())
}

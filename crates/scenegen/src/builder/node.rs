//! Nodes of a `SceneBuilder`: mesh nodes, groups and the nodes lights sit on; what is checked
//! of them on writing (unique names, sane transforms, one node per mesh with TEXCOORD_1, usable
//! light directions), and their glTF JSON.

use super::{MeshId, NodeId, SceneBuilder, KHR_LIGHTS_PUNCTUAL};
use crate::glb::json_f32s;
use crate::transform::{rotation_from_direction, Transform};
use anyhow::{bail, ensure, Context, Result};
use serde_json::{json, Value};
use std::collections::HashMap;

#[derive(Clone, Debug)]
pub(super) enum NodeContent {
    Group,
    Mesh(MeshId),
    /// A light, and the direction its node's -Z has to point to (`None` for point lights).
    Light(usize, Option<[f32; 3]>),
}

#[derive(Clone, Debug)]
pub(super) struct Node {
    pub(super) name: String,
    pub(super) transform: Transform,
    pub(super) content: NodeContent,
    extras: Option<Value>,
}

impl SceneBuilder {
    /// A node showing `mesh`. `extras` go on the node, e.g. `{"relight_toggleable": true}`.
    pub fn node(
        &mut self,
        name: impl Into<String>,
        mesh: MeshId,
        transform: Transform,
        extras: Option<Value>,
    ) -> NodeId {
        self.push_node(name.into(), transform, NodeContent::Mesh(mesh), extras)
    }

    /// A node without content, to parent others under a common transform.
    pub fn group(
        &mut self,
        name: impl Into<String>,
        transform: Transform,
        extras: Option<Value>,
    ) -> NodeId {
        self.push_node(name.into(), transform, NodeContent::Group, extras)
    }

    pub(super) fn push_node(
        &mut self,
        name: String,
        transform: Transform,
        content: NodeContent,
        extras: Option<Value>,
    ) -> NodeId {
        self.nodes.push(Node {
            name,
            transform,
            content,
            extras,
        });
        NodeId(self.nodes.len() - 1)
    }

    /// Every node has a name of its own and a sane transform; a mesh node shows a mesh that
    /// exists and that no other node shows; a light node's direction gives a rotation.
    pub(super) fn validate_nodes(&self) -> Result<()> {
        let mut names: HashMap<&str, usize> = HashMap::new();
        let mut mesh_users: HashMap<usize, &str> = HashMap::new();
        for node in &self.nodes {
            ensure!(!node.name.is_empty(), "a node has an empty name");
            let count = names.entry(&node.name).or_default();
            *count += 1;
            ensure!(
                *count == 1,
                "node name {:?} is used more than once",
                node.name
            );
            validate_transform(node)?;
            match node.content {
                NodeContent::Group => {}
                NodeContent::Mesh(mesh) => {
                    ensure!(
                        mesh.0 < self.meshes.len(),
                        "node {:?} shows a mesh that does not exist",
                        node.name
                    );
                    // A mesh without TEXCOORD_1 may be instanced: the loader unwraps each
                    // instance into charts of its own.
                    let light_mapped = !self.meshes[mesh.0].data.uv1.is_empty();
                    if let Some(other) = mesh_users
                        .insert(mesh.0, &node.name)
                        .filter(|_| light_mapped)
                    {
                        bail!(
                            "mesh {:?} is shown by nodes {other:?} and {:?}; a light-mapped mesh needs a node of its own",
                            self.meshes[mesh.0].name,
                            node.name
                        );
                    }
                }
                NodeContent::Light(_, direction) => {
                    if let Some(direction) = direction {
                        ensure!(
                            rotation_from_direction(direction).is_some(),
                            "light {:?} has no direction ({direction:?})",
                            node.name
                        );
                    }
                }
            }
        }
        Ok(())
    }
}

/// A finite transform whose rotation is a unit quaternion.
fn validate_transform(node: &Node) -> Result<()> {
    let t = &node.transform;
    ensure!(
        t.translation
            .iter()
            .chain(&t.rotation)
            .chain(&t.scale)
            .all(|v| v.is_finite()),
        "node {:?} has a non-finite transform",
        node.name
    );
    let q_len = t.rotation.iter().map(|v| v * v).sum::<f32>().sqrt();
    ensure!(
        (q_len - 1.0).abs() < 1e-4,
        "node {:?} has a rotation of length {q_len}",
        node.name
    );
    Ok(())
}

pub(super) fn node_json(node: &Node, children: &[usize]) -> Result<Value> {
    let mut n = json!({"name": node.name});
    let mut transform = node.transform;
    match node.content {
        NodeContent::Group => {}
        NodeContent::Mesh(mesh) => n["mesh"] = json!(mesh.0),
        NodeContent::Light(index, direction) => {
            if let Some(direction) = direction {
                transform.rotation = rotation_from_direction(direction)
                    .with_context(|| format!("light {:?} has no direction", node.name))?;
            }
            n["extensions"] = json!({ KHR_LIGHTS_PUNCTUAL: {"light": index} });
        }
    }
    if !children.is_empty() {
        n["children"] = json!(children);
    }
    let identity = Transform::IDENTITY;
    if transform.translation != identity.translation {
        n["translation"] = json_f32s(&transform.translation);
    }
    if transform.rotation != identity.rotation {
        n["rotation"] = json_f32s(&transform.rotation);
    }
    if transform.scale != identity.scale {
        n["scale"] = json_f32s(&transform.scale);
    }
    if let Some(extras) = &node.extras {
        n["extras"] = extras.clone();
    }
    Ok(n)
}

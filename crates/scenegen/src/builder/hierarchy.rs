//! The node hierarchy of a `SceneBuilder`: `child_of` links, each node's parent (checked:
//! no dangling ids, no second parent, no cycle) and the world matrices it gives.

use super::{NodeId, SceneBuilder};
use anyhow::{bail, ensure, Result};
use glam::Mat4;

impl SceneBuilder {
    /// Makes `child` a child of `parent`: its transform becomes relative to the parent's.
    pub fn child_of(&mut self, parent: NodeId, child: NodeId) -> &mut Self {
        self.links.push((parent, child));
        self
    }

    /// The world matrix of every node, in node order. Fails on a broken hierarchy.
    pub fn world_matrices(&self) -> Result<Vec<Mat4>> {
        let parents = self.parents()?;
        let mut worlds: Vec<Option<Mat4>> = vec![None; self.nodes.len()];
        for start in 0..self.nodes.len() {
            // Walk up to a root or to a node whose world matrix is known, then back down.
            let mut chain = Vec::new();
            let mut at = Some(start);
            while let Some(index) = at {
                if worlds[index].is_some() {
                    break;
                }
                chain.push(index);
                at = parents[index];
            }
            for &index in chain.iter().rev() {
                let parent_world = parents[index]
                    .and_then(|parent| worlds[parent])
                    .unwrap_or(Mat4::IDENTITY);
                worlds[index] = Some(parent_world * self.nodes[index].transform.matrix());
            }
        }
        Ok(worlds
            .into_iter()
            .map(|w| w.unwrap_or(Mat4::IDENTITY))
            .collect())
    }

    /// Each node's parent; fails on a child with two parents, a dangling id or a cycle.
    pub(super) fn parents(&self) -> Result<Vec<Option<usize>>> {
        let mut parents: Vec<Option<usize>> = vec![None; self.nodes.len()];
        for &(parent, child) in &self.links {
            let count = self.nodes.len();
            ensure!(
                parent.0 < count && child.0 < count,
                "child_of({}, {}) names a node that does not exist (of {count})",
                parent.0,
                child.0
            );
            if let Some(other) = parents[child.0] {
                bail!(
                    "node {:?} is a child of both {:?} and {:?}",
                    self.nodes[child.0].name,
                    self.nodes[other].name,
                    self.nodes[parent.0].name
                );
            }
            parents[child.0] = Some(parent.0);
        }
        // Every node must reach a root within `nodes.len()` steps.
        for (index, node) in self.nodes.iter().enumerate() {
            let mut at = index;
            for _ in 0..=self.nodes.len() {
                match parents[at] {
                    Some(parent) => at = parent,
                    None => break,
                }
            }
            ensure!(
                parents[at].is_none(),
                "node {:?} is part of a parent cycle",
                node.name
            );
        }
        Ok(parents)
    }
}

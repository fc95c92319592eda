//! Boxes standing on the floor, or on another box, the objects most generated scenes are
//! furnished with: the transform that stands a box on a surface, and adding a box mesh with
//! the node that shows it.

use super::builder::{MaterialId, NodeId, SceneBuilder};
use super::shapes::box_mesh;
use super::transform::Transform;
use serde_json::Value;

/// A box of `size` standing on the floor (or on whatever is at `base_y`) at `(x, z)`,
/// turned `degrees` about its vertical axis.
pub(crate) fn standing(size: [f32; 3], x: f32, base_y: f32, z: f32, degrees: f32) -> Transform {
    Transform::at([x, base_y + 0.5 * size[1], z]).rotated_y(degrees.to_radians())
}

/// Adds a box mesh and the node showing it; mesh and node share `name`.
pub(crate) fn add_box(
    scene: &mut SceneBuilder,
    name: &str,
    size: [f32; 3],
    material: MaterialId,
    transform: Transform,
    extras: Option<Value>,
) -> NodeId {
    let mesh = scene.mesh(name, &box_mesh(size), material);
    scene.node(name, mesh, transform, extras)
}

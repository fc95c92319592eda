//! Checks the tests of the shipped scenes (`cornell`, `gallery`) share, on a scene read back
//! with `ParsedScene`: node names and marks, the solid objects, shadow rays from a floor grid,
//! objects that fit in their room, and acceptance by the glTF crate relight reads with.

use super::builder::SceneBuilder;
use super::glb::glb_bytes;
use super::test_support::{ParsedNode, ParsedScene};
use glam::Vec3;
use std::collections::HashSet;

/// The names of all nodes.
pub fn names(parsed: &ParsedScene) -> HashSet<&str> {
    parsed.nodes.iter().map(|n| n.name.as_str()).collect()
}

/// The names of the nodes marked toggleable, in node order.
pub fn toggleable_names(parsed: &ParsedScene) -> Vec<&str> {
    parsed
        .nodes
        .iter()
        .filter(|n| parsed.is_toggleable(n))
        .map(|n| n.name.as_str())
        .collect()
}

/// The KHR_lights_punctual `type` of the light on node `name`.
pub fn light_type<'a>(parsed: &'a ParsedScene, name: &str) -> &'a str {
    parsed.light(name).0["type"].as_str().expect("type")
}

/// Mesh nodes that are solid objects (not room surfaces or panels).
pub fn objects(parsed: &ParsedScene) -> Vec<&ParsedNode> {
    parsed
        .nodes
        .iter()
        .filter(|n| {
            n.mesh.is_some()
                && !n.name.starts_with("room_")
                && !n.name.starts_with("panel")
                && n.name != "ceiling"
        })
        .collect()
}

/// Floor points on a grid over `[x0, x1] × [z0, z1]`.
pub fn floor_grid(x0: f32, x1: f32, z0: f32, z1: f32, steps: usize) -> Vec<Vec3> {
    let mut points = Vec::new();
    for i in 0..=steps {
        for j in 0..=steps {
            let x = x0 + (x1 - x0) * i as f32 / steps as f32;
            let z = z0 + (z1 - z0) * j as f32 / steps as f32;
            points.push(Vec3::new(x, 1e-3, z));
        }
    }
    points
}

/// The largest number of `candidates` that one shadow ray from the floor to `light`
/// crosses, over the points of a floor grid not covered by an object.
pub fn most_occluders_on_one_ray(
    parsed: &ParsedScene,
    light: Vec3,
    candidates: &[&str],
    grid: &[Vec3],
) -> usize {
    let objects = objects(parsed);
    grid.iter()
        .filter(|&&p| !objects.iter().any(|n| parsed.contains(n, p)))
        .map(|&p| {
            candidates
                .iter()
                .filter(|name| parsed.segment_crosses(parsed.node(name), p, light))
                .count()
        })
        .max()
        .unwrap_or(0)
}

/// Solid objects neither stick out of the room nor into each other (their world bounds
/// may touch, as a sculpture on a plinth does).
pub fn assert_objects_fit(parsed: &ParsedScene, room: [f32; 3]) {
    let objects = objects(parsed);
    let bounds: Vec<(Vec3, Vec3)> = objects.iter().map(|n| parsed.world_bounds(n)).collect();
    let room_min = Vec3::new(-0.5 * room[0], 0.0, -0.5 * room[2]);
    let room_max = Vec3::new(0.5 * room[0], room[1], 0.5 * room[2]);
    for (node, (lo, hi)) in objects.iter().zip(&bounds) {
        assert!(
            lo.cmpge(room_min - 1e-4).all() && hi.cmple(room_max + 1e-4).all(),
            "{} leaves the room",
            node.name
        );
    }
    for i in 0..objects.len() {
        for j in i + 1..objects.len() {
            let (alo, ahi) = bounds[i];
            let (blo, bhi) = bounds[j];
            let overlap = ahi.min(bhi) - alo.max(blo);
            assert!(
                overlap.min_element() <= 1e-4,
                "{} and {} intersect ({overlap:?})",
                objects[i].name,
                objects[j].name
            );
        }
    }
}

/// The scene, as GLB, is read by the gltf crate, and every primitive has TEXCOORD_1.
pub fn assert_accepted_by_gltf_crate(scene: &SceneBuilder) {
    let (text, bin) = scene.to_gltf_json(None).expect("valid");
    let glb = glb_bytes(&text, &bin);
    let document = gltf::Gltf::from_slice(&glb).expect("gltf crate accepts it");
    for mesh in document.meshes() {
        for primitive in mesh.primitives() {
            assert!(
                primitive.get(&gltf::Semantic::TexCoords(1)).is_some(),
                "{:?} lacks TEXCOORD_1",
                mesh.name()
            );
        }
    }
}

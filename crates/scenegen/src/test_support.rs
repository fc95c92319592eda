//! Test helpers: reads back what `SceneBuilder` wrote (JSON and binary buffer) into world
//! matrices, mesh bounds and lights, so tests check the files rather than the builder.

use super::builder::SceneBuilder;
use glam::{Mat4, Quat, Vec3};
use serde_json::Value;

pub struct ParsedNode {
    pub name: String,
    pub world: Mat4,
    pub mesh: Option<usize>,
    pub light: Option<usize>,
    pub extras: Value,
    pub parent: Option<usize>,
}

pub struct ParsedScene {
    pub json: Value,
    pub bin: Vec<u8>,
    pub nodes: Vec<ParsedNode>,
}

fn vec_of(value: &Value, default: &[f32]) -> Vec<f32> {
    match value.as_array() {
        Some(items) => items
            .iter()
            .map(|v| v.as_f64().expect("number") as f32)
            .collect(),
        None => default.to_vec(),
    }
}

impl ParsedScene {
    pub fn new(scene: &SceneBuilder) -> Self {
        let (text, bin) = scene.to_gltf_json(Some("scene.bin")).expect("valid scene");
        let json: Value = serde_json::from_str(&text).expect("JSON");
        let nodes_json = json["nodes"].as_array().expect("nodes");
        let mut parents = vec![None; nodes_json.len()];
        for (index, node) in nodes_json.iter().enumerate() {
            for child in node["children"].as_array().into_iter().flatten() {
                let child = child.as_u64().expect("index") as usize;
                assert!(parents[child].is_none(), "two parents");
                parents[child] = Some(index);
            }
        }
        let local: Vec<Mat4> = nodes_json
            .iter()
            .map(|node| {
                let t = vec_of(&node["translation"], &[0.0; 3]);
                let r = vec_of(&node["rotation"], &[0.0, 0.0, 0.0, 1.0]);
                let s = vec_of(&node["scale"], &[1.0; 3]);
                Mat4::from_scale_rotation_translation(
                    Vec3::from_slice(&s),
                    Quat::from_slice(&r),
                    Vec3::from_slice(&t),
                )
            })
            .collect();
        let world_of = |mut index: usize| {
            let mut world = local[index];
            while let Some(parent) = parents[index] {
                world = local[parent] * world;
                index = parent;
            }
            world
        };
        let nodes = nodes_json
            .iter()
            .enumerate()
            .map(|(index, node)| ParsedNode {
                name: node["name"].as_str().expect("name").to_string(),
                world: world_of(index),
                mesh: node["mesh"].as_u64().map(|m| m as usize),
                light: node["extensions"]["KHR_lights_punctual"]["light"]
                    .as_u64()
                    .map(|l| l as usize),
                extras: node["extras"].clone(),
                parent: parents[index],
            })
            .collect();
        ParsedScene { json, bin, nodes }
    }

    pub fn node(&self, name: &str) -> &ParsedNode {
        self.nodes
            .iter()
            .find(|n| n.name == name)
            .unwrap_or_else(|| panic!("no node {name}"))
    }

    pub fn node_index(&self, name: &str) -> usize {
        self.nodes
            .iter()
            .position(|n| n.name == name)
            .expect("node")
    }

    pub fn is_toggleable(&self, node: &ParsedNode) -> bool {
        node.extras["relight_toggleable"] == Value::Bool(true)
    }

    /// The POSITION accessor of a mesh's first primitive.
    pub fn position_accessor(&self, mesh: usize) -> &Value {
        let index = self.json["meshes"][mesh]["primitives"][0]["attributes"]["POSITION"]
            .as_u64()
            .expect("POSITION") as usize;
        &self.json["accessors"][index]
    }

    /// Local bounds of a mesh from its POSITION min/max.
    pub fn local_bounds(&self, mesh: usize) -> (Vec3, Vec3) {
        let accessor = self.position_accessor(mesh);
        let min = vec_of(&accessor["min"], &[]);
        let max = vec_of(&accessor["max"], &[]);
        (Vec3::from_slice(&min), Vec3::from_slice(&max))
    }

    /// The floats an accessor holds (tightly packed FLOAT data).
    pub fn accessor_f32(&self, index: usize) -> Vec<f32> {
        let accessor = &self.json["accessors"][index];
        let view =
            &self.json["bufferViews"][accessor["bufferView"].as_u64().expect("view") as usize];
        let offset = view["byteOffset"].as_u64().unwrap_or(0) as usize
            + accessor["byteOffset"].as_u64().unwrap_or(0) as usize;
        let components = match accessor["type"].as_str().expect("type") {
            "SCALAR" => 1,
            "VEC2" => 2,
            "VEC3" => 3,
            "VEC4" => 4,
            other => panic!("type {other}"),
        };
        let count = accessor["count"].as_u64().expect("count") as usize * components;
        (0..count)
            .map(|k| {
                let at = offset + 4 * k;
                f32::from_le_bytes(self.bin[at..at + 4].try_into().expect("4 bytes"))
            })
            .collect()
    }

    /// World-space bounds of a mesh node (of its local bounding box's corners).
    pub fn world_bounds(&self, node: &ParsedNode) -> (Vec3, Vec3) {
        let (lo, hi) = self.local_bounds(node.mesh.expect("mesh node"));
        let mut min = Vec3::splat(f32::INFINITY);
        let mut max = Vec3::splat(f32::NEG_INFINITY);
        for k in 0..8 {
            let corner = Vec3::new(
                if k & 1 == 0 { lo.x } else { hi.x },
                if k & 2 == 0 { lo.y } else { hi.y },
                if k & 4 == 0 { lo.z } else { hi.z },
            );
            let p = node.world.transform_point3(corner);
            min = min.min(p);
            max = max.max(p);
        }
        (min, max)
    }

    /// Whether the open segment `a`–`b` passes through the inside of a mesh node's local
    /// bounding box (for the boxes of the scenes: through the box itself).
    pub fn segment_crosses(&self, node: &ParsedNode, a: Vec3, b: Vec3) -> bool {
        let (lo, hi) = self.local_bounds(node.mesh.expect("mesh node"));
        let inverse = node.world.inverse();
        let (a, b) = (inverse.transform_point3(a), inverse.transform_point3(b));
        let d = b - a;
        let (mut enter, mut exit) = (0.0f32, 1.0f32);
        for axis in 0..3 {
            if d[axis].abs() < 1e-12 {
                if a[axis] <= lo[axis] || a[axis] >= hi[axis] {
                    return false;
                }
                continue;
            }
            let t0 = (lo[axis] - a[axis]) / d[axis];
            let t1 = (hi[axis] - a[axis]) / d[axis];
            enter = enter.max(t0.min(t1));
            exit = exit.min(t0.max(t1));
        }
        exit - enter > 1e-4
    }

    /// Whether `p` lies inside a mesh node's local bounding box.
    pub fn contains(&self, node: &ParsedNode, p: Vec3) -> bool {
        let (lo, hi) = self.local_bounds(node.mesh.expect("mesh node"));
        let q = node.world.inverse().transform_point3(p);
        q.cmpgt(lo).all() && q.cmplt(hi).all()
    }

    /// A light by name: its JSON, world position and world direction (-Z of its node).
    pub fn light(&self, name: &str) -> (&Value, Vec3, Vec3) {
        let node = self.node(name);
        let index = node.light.expect("light node");
        let light = &self.json["extensions"]["KHR_lights_punctual"]["lights"][index];
        let position = node.world.transform_point3(Vec3::ZERO);
        let direction = node.world.transform_vector3(Vec3::NEG_Z).normalize();
        (light, position, direction)
    }
}

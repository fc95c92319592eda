//! Where methods break: small generated scenes that each push one method to its limit, with
//! assertions that the result stays bounded and honest. Every case prints its worst error
//! against `rebake`.
//!
//! Overlapping penumbrae and stacked occluders (the poster's double subtraction; the exact
//! model must still match rebake), the 1/d² singularity and a light inside a toggleable shade,
//! thin walls, coplanar surfaces and grazing light, degenerate geometry and UV charts, extreme
//! intensities, and atlases from 8² to refused sizes.
//!
//! Here: the scenes and the check against rebake the parts share. `shadows`: penumbrae and
//! occluders; `near_lights`: lights at or inside what they light; `geometry`: thin walls,
//! acne, degenerate triangles and UV charts; `extremes`: intensities and atlas sizes.

mod extremes;
mod geometry;
mod near_lights;
mod shadows;

use crate::support;

use std::path::PathBuf;

use relight_core::bake::{self, BakeOptions};
use relight_core::cache::Model;
use relight_core::scene::Scene;
use relight_core::state::{LightSetting, LightingState};
use relight_scenegen::{box_mesh, quad, SceneBuilder, Transform};
use serde_json::json;

const TOLERANCE: f32 = 1e-5;
const FLOOR: f32 = 1e-6;

struct Case {
    _dir: tempfile::TempDir,
    path: PathBuf,
}

fn write(builder: &SceneBuilder) -> Case {
    let dir = support::temp_dir();
    let path = dir.path().join("case.gltf");
    builder.write_gltf(&path).expect("write case scene");
    Case { _dir: dir, path }
}

fn toggleable() -> Option<serde_json::Value> {
    Some(json!({"relight_toggleable": true}))
}

/// A floor of `size` × `size` m at y = 0.
fn with_floor(size: f32) -> SceneBuilder {
    let mut builder = SceneBuilder::new();
    let grey = builder.material("grey", [0.6, 0.6, 0.6, 1.0]);
    let floor = builder.mesh("floor", &quad(size, size), grey);
    builder.node("floor", floor, Transform::IDENTITY, None);
    builder
}

/// An emissive panel facing down at `height`, `width` m wide.
fn add_panel(builder: &mut SceneBuilder, height: f32, width: f32, nits: f32) {
    let glow = builder.emissive_material("glow", [1.0; 4], [1.0, 1.0, 1.0], nits, false);
    let panel = builder.mesh(
        "panel",
        &relight_scenegen::quad_facing(width, width, [0.0, -1.0, 0.0]),
        glow,
    );
    builder.node("panel", panel, Transform::at([0.0, height, 0.0]), None);
}

fn add_boxes(builder: &mut SceneBuilder, boxes: &[([f32; 3], [f32; 3])]) {
    let white = builder.material("white", [0.8, 0.8, 0.8, 1.0]);
    for (i, (size, at)) in boxes.iter().enumerate() {
        let mesh = builder.mesh(format!("occluder_{i}"), &box_mesh(*size), white);
        builder.node(
            format!("occluder_{i}"),
            mesh,
            Transform::at(*at),
            toggleable(),
        );
    }
}

/// Every visibility state (2^M) with authored lights.
fn all_visibility_states(scene: &Scene) -> Vec<LightingState> {
    let m = scene.objects.len();
    (0..1u32 << m)
        .map(|mask| LightingState {
            lights: vec![LightSetting::default(); scene.lights.len()],
            visible: (0..m).map(|i| mask & (1 << i) != 0).collect(),
        })
        .collect()
}

struct Errors {
    exact: f32,
    paper: f32,
}

/// Worst exact- and poster's-model errors against rebake over `states`; asserts the exact model
/// holds to float rounding and that no value is negative or NaN in either model.
fn check(label: &str, scene: &Scene, options: &BakeOptions, states: &[LightingState]) -> Errors {
    let baked = support::bake_scene(scene, options);
    let mut errors = Errors {
        exact: 0.0,
        paper: 0.0,
    };
    for state in states {
        let reference = bake::rebake(scene, options, state);
        let exact = support::compose_state(&baked, state, Model::Exact);
        let paper = support::compose_state(&baked, state, Model::Poster);
        for map in [&reference, &exact, &paper] {
            assert!(
                map.rgba.iter().all(|v| v.is_finite() && *v >= 0.0),
                "{label}: negative or non-finite texel"
            );
        }
        errors.exact = errors
            .exact
            .max(support::worst_relative_error(&reference, &exact, FLOOR).0);
        errors.paper = errors
            .paper
            .max(support::worst_relative_error(&reference, &paper, FLOOR).0);
    }
    println!(
        "{label}: worst relative error against rebake — exact {:.2e}, paper {:.2e}",
        errors.exact, errors.paper
    );
    assert!(
        errors.exact <= TOLERANCE,
        "{label}: exact model off by {}",
        errors.exact
    );
    errors
}

fn load(case: &Case, atlas: u32, tile: u32) -> Scene {
    support::load(&case.path, atlas, tile)
}

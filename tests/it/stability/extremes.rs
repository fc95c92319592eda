//! Extremes of range: intensities from a millionth to a million, and atlases from 8² that
//! bake correctly to sizes refused before anything is baked.

use crate::support;

use relight_core::cache::Model;
use relight_core::scene::{load_scene, SceneError, SceneOverrides};
use relight_core::state::{LightSetting, LightingState};
use relight_scenegen::PointLight;

use super::{add_boxes, add_panel, all_visibility_states, check, load, with_floor, write};

#[test]
fn intensities_from_a_millionth_to_a_million() {
    let mut builder = with_floor(4.0);
    add_panel(&mut builder, 3.0, 1.0, 500.0);
    add_boxes(
        &mut builder,
        &[
            ([0.5, 0.5, 0.5], [0.0, 0.8, 0.0]),
            ([0.4, 0.2, 0.4], [0.2, 1.6, 0.1]),
        ],
    );
    builder.point_light(
        "lamp",
        &PointLight {
            color: [1.0; 3],
            intensity_cd: 100.0,
            range: None,
            position: [1.0, 2.0, 0.5],
        },
        None,
    );
    let case = write(&builder);
    let scene = load(&case, 64, 16);
    let mut states = Vec::new();
    for scale in [1e-6f32, 1e-3, 1.0, 1e3, 1e6] {
        for visibility in all_visibility_states(&scene) {
            states.push(LightingState {
                lights: vec![
                    LightSetting {
                        on: true,
                        intensity: [scale; 3],
                    },
                    LightSetting {
                        on: true,
                        intensity: [1e6 / scale, scale, 1.0],
                    },
                ],
                visible: visibility.visible,
            });
        }
    }
    check(
        "intensities 1e-6 … 1e6",
        &scene,
        &support::fast_options(),
        &states,
    );
    // f16 EXR saturates instead of overflowing.
    let baked = support::bake_scene(&scene, &support::fast_options());
    let map = support::compose_state(&baked, &states.last().unwrap().clone(), Model::Exact);
    assert!(
        map.rgba.iter().any(|v| *v > 65504.0),
        "the bright state exceeds the f16 range"
    );
    let bytes = relight_core::encode::encode_exr(map.width, map.height, &map.rgba, true).unwrap();
    let (_, _, half) = relight_core::encode::decode_exr(&bytes).unwrap();
    assert!(half
        .iter()
        .all(|v| v.is_finite() && *v >= 0.0 && *v <= 65504.0));
    assert!(half.contains(&65504.0));
}

#[test]
fn tiny_atlases_bake_correctly_and_huge_ones_are_refused_up_front() {
    let mut builder = with_floor(2.0);
    add_boxes(&mut builder, &[([0.5, 0.5, 0.5], [0.0, 0.25, 0.0])]);
    builder.point_light(
        "lamp",
        &PointLight {
            color: [1.0; 3],
            intensity_cd: 10.0,
            range: None,
            position: [0.5, 2.0, 0.0],
        },
        None,
    );
    let case = write(&builder);
    for (atlas, tile) in [(8, 4), (8, 8), (16, 4), (24, 16)] {
        let overrides = SceneOverrides {
            atlas_size: Some(atlas),
            tile_size: Some(tile),
            ..Default::default()
        };
        let scene = load_scene(&case.path, &overrides)
            .unwrap_or_else(|e| panic!("{atlas}² should load: {e}"));
        check(
            &format!("atlas {atlas}², tiles {tile}²"),
            &scene,
            &support::fast_options(),
            &all_visibility_states(&scene),
        );
    }
    for (atlas, tile) in [(8192, 32), (4, 4), (64, 3), (64, 128)] {
        let started = std::time::Instant::now();
        let overrides = SceneOverrides {
            atlas_size: Some(atlas),
            tile_size: Some(tile),
            ..Default::default()
        };
        let error = load_scene(&case.path, &overrides).expect_err("refused");
        assert!(matches!(error, SceneError::InvalidAtlas(_)), "{error}");
        println!(
            "atlas {atlas}², tiles {tile}²: refused in {:?}: {error}",
            started.elapsed()
        );
    }
}

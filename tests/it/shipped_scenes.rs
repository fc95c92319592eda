//! The accuracy contract beyond cornell (`bake_cornell`): on the gallery (the shipped scene
//! the service's tests serve: spots, a sun, lamps, toggleable sculptures and plinths) and on
//! the studio (lit by emissive panels alone), with bounced light, the exact model of a state
//! equals a from-scratch `rebake` of it, to float rounding: lights off, tinted and dimmed,
//! objects hidden, together.

use crate::support;

use relight_core::bake::{self, Bake};
use relight_core::cache::Model;
use relight_core::scene::Scene;
use relight_core::state::LightingState;

/// As `bake_cornell`: 1e-5 relative, over a floor of 1e-6 of the brightest texel.
const TOLERANCE: f32 = 1e-5;
const FLOOR: f32 = 1e-6;

/// The initial state, and two others that change something of every kind at once: every
/// other light off, the rest tinted or dimmed; every other object hidden (then the others).
fn states(baked: &Bake) -> Vec<LightingState> {
    let initial = LightingState::initial(baked.lights.len(), baked.objects.len());
    let changed = |parity: usize| {
        let mut state = initial.clone();
        for (index, light) in state.lights.iter_mut().enumerate() {
            if baked.lights[index].is_static {
                continue;
            }
            if index % 2 == parity {
                light.on = false;
            } else {
                light.intensity = [0.25, 1.5, 0.75];
            }
        }
        for (index, visible) in state.visible.iter_mut().enumerate() {
            *visible = index % 2 != parity;
        }
        state
    };
    vec![initial.clone(), changed(0), changed(1)]
}

fn assert_exact(name: &str, scene: &Scene, baked: &Bake) {
    assert!(
        baked.options.bounces > 0,
        "{name} is checked with bounced light"
    );
    for state in states(baked) {
        let reference = bake::rebake(scene, &baked.options, &state);
        let composed = support::compose_state(baked, &state, Model::Exact);
        let (worst, texel) = support::worst_relative_error(&reference, &composed, FLOOR);
        assert!(
            worst <= TOLERANCE,
            "{name}, state {state:?}: the exact model differs from rebake by {worst:e} at \
             texel {texel}"
        );
    }
}

#[test]
fn the_gallery_composes_exactly_in_states_that_change_everything() {
    let path = support::repo_path("scenes/gallery.gltf");
    let scene = relight_core::scene::load_scene(&path, &support::small_overrides())
        .unwrap_or_else(|e| panic!("loading {}: {e}", path.display()));
    let baked = support::gallery_bake();
    assert!(
        baked.lights.len() >= 4 && baked.objects.len() >= 2,
        "the gallery has lights and objects to change"
    );
    assert_exact("gallery", &scene, &baked);
}

#[test]
fn the_studio_composes_exactly_with_its_panels_switched_and_dimmed() {
    let dir = support::temp_dir();
    let path = dir.path().join("studio.gltf");
    relight_scenegen::studio()
        .write_gltf(&path)
        .expect("writing the studio");
    let scene = support::load(&path, 128, 16);
    let baked = support::bake_scene(
        &scene,
        &relight_core::bake::BakeOptions {
            bounces: 2,
            ..support::small_options()
        },
    );
    assert!(
        baked.lights.len() >= 2,
        "the studio's panels are its lights ({} lights)",
        baked.lights.len()
    );
    assert_exact("studio", &scene, &baked);
}

//! The accuracy contract on the shipped `cornell` scene: in every one of the 2^M visibility
//! states, with lights at several intensities, the exact model equals a from-scratch `rebake`
//! of that state to float rounding; the poster's model equals it where no two enabled objects
//! shadow the same light sample, and falls short where they do.

use crate::support;

use relight_core::bake::{self, Bake};
use relight_core::cache::Model;
use relight_core::scene::Scene;
use relight_core::state::{LightSetting, LightingState};

/// 1e-5 relative, plus an absolute floor of 1e-6 of the brightest texel.
const TOLERANCE: f32 = 1e-5;
const FLOOR: f32 = 1e-6;

fn cornell() -> (Scene, Bake) {
    let scene = support::load(&support::repo_path("scenes/cornell.gltf"), 128, 16);
    let baked = support::bake_scene(&scene, &support::fast_options());
    (scene, baked)
}

/// Light settings to try in every visibility state: as authored; one off and one tinted;
/// dim and very bright.
fn intensity_sets(light_count: usize) -> Vec<Vec<LightSetting>> {
    let authored = vec![LightSetting::default(); light_count];
    let mut mixed = authored.clone();
    mixed[0] = LightSetting {
        on: true,
        intensity: [2.0, 1.5, 1.0],
    };
    mixed[1 % light_count].on = false;
    let mut extreme = authored.clone();
    for (i, setting) in extreme.iter_mut().enumerate() {
        setting.intensity = if i % 2 == 0 {
            [0.01, 0.02, 0.03]
        } else {
            [50.0, 0.0, 7.0]
        };
    }
    vec![authored, mixed, extreme]
}

fn states(object_count: usize, light_count: usize) -> Vec<LightingState> {
    let mut states = Vec::new();
    for mask in 0..(1u32 << object_count) {
        for lights in intensity_sets(light_count) {
            let visible = (0..object_count).map(|m| mask & (1 << m) != 0).collect();
            states.push(LightingState { lights, visible });
        }
    }
    states
}

#[test]
fn exact_model_equals_rebake_in_every_state() {
    let (scene, baked) = cornell();
    assert_eq!(baked.objects.len(), 4, "cornell has four toggleable boxes");
    let mut worst_overall = 0.0f32;
    for state in states(baked.objects.len(), baked.lights.len()) {
        let reference = bake::rebake(&scene, &baked.options, &state);
        let composed = support::compose_state(&baked, &state, Model::Exact);
        let (worst, texel) = support::worst_relative_error(&reference, &composed, FLOOR);
        assert!(
            worst <= TOLERANCE,
            "state {:?}: exact model differs from rebake by {worst:e} at texel {texel}",
            state.visible
        );
        // Masks agree too: alpha is exactly 0 or 1 in both.
        for (a, b) in reference
            .rgba
            .iter()
            .skip(3)
            .step_by(4)
            .zip(composed.rgba.iter().skip(3).step_by(4))
        {
            assert_eq!(a, b, "alpha differs in state {:?}", state.visible);
        }
        worst_overall = worst_overall.max(worst);
    }
    println!("exact model vs rebake, worst relative error over 48 states: {worst_overall:e}");
}

#[test]
fn paper_model_is_exact_without_overlap_and_wrong_with_it() {
    let (scene, baked) = cornell();
    let overlapping = baked
        .terms
        .iter()
        .find(|t| t.condition.absent.len() >= 2 && t.condition.present.is_empty())
        .expect("cornell is built so that two boxes shadow the same light sample");
    let lights = vec![LightSetting::default(); baked.lights.len()];

    // Only one object present: no sample can be shadowed twice, the poster's model is exact.
    for object in 0..baked.objects.len() {
        let visible = (0..baked.objects.len()).map(|m| m == object).collect();
        let state = LightingState {
            lights: lights.clone(),
            visible,
        };
        let reference = bake::rebake(&scene, &baked.options, &state);
        let paper = support::compose_state(&baked, &state, Model::Poster);
        let (worst, _) = support::worst_relative_error(&reference, &paper, FLOOR);
        assert!(
            worst <= TOLERANCE,
            "only {object} visible: paper model off by {worst:e}"
        );
    }

    // Both objects of the overlapping term present: the poster subtracts twice and the clamp
    // hides it, so the poster's model is darker than the truth where that term lives.
    let visible: Vec<bool> = (0..baked.objects.len() as u32)
        .map(|m| overlapping.condition.absent.contains(&m))
        .collect();
    let state = LightingState { lights, visible };
    let reference = bake::rebake(&scene, &baked.options, &state);
    let paper = support::compose_state(&baked, &state, Model::Poster);
    let exact = support::compose_state(&baked, &state, Model::Exact);
    let (exact_error, _) = support::worst_relative_error(&reference, &exact, FLOOR);
    let (paper_error, texel) = support::worst_relative_error(&reference, &paper, FLOOR);
    println!("overlap state {:?}: paper model worst relative error {paper_error:.3}, exact {exact_error:e}", state.visible);
    assert!(exact_error <= TOLERANCE);
    assert!(
        paper_error > 100.0 * TOLERANCE,
        "the paper model should double-count, got {paper_error}"
    );
    let (r, p) = (reference.rgba[texel * 4], paper.rgba[texel * 4]);
    assert!(
        p < r,
        "double subtraction darkens: paper {p} vs reference {r}"
    );
}

#[test]
fn two_bakes_are_byte_identical() {
    let (scene, first) = cornell();
    let second = support::bake_scene(&scene, &support::fast_options());
    assert_eq!(first, second);
    let dir = support::temp_dir();
    let record = relight_core::store::reuse::scene_record(
        std::path::Path::new("scenes/cornell.gltf"),
        &scene,
        &Default::default(),
    );
    let (a, b) = (dir.path().join("a.bake"), dir.path().join("b.bake"));
    relight_core::store::save(&first, record.clone(), &a).unwrap();
    relight_core::store::save(&second, record, &b).unwrap();
    for file in ["manifest.json", "terms.bin", "texels.bin"] {
        let (x, y) = (
            std::fs::read(a.join(file)).unwrap(),
            std::fs::read(b.join(file)).unwrap(),
        );
        assert!(x == y, "{file} differs between two bakes");
    }
    // And a reload is the same bake.
    let (loaded, _) = relight_core::store::load(&a).unwrap();
    assert_eq!(loaded, first);
}

#[test]
fn pruning_drops_blocks_within_its_reported_bound() {
    let (scene, full) = cornell();
    let options = relight_core::bake::BakeOptions {
        prune_threshold: 0.05,
        ..support::fast_options()
    };
    let pruned = support::bake_scene(&scene, &options);
    let blocks = |b: &Bake| b.terms.iter().map(|t| t.blocks.len()).sum::<usize>();
    assert!(
        blocks(&pruned) < blocks(&full),
        "a 5% threshold drops some blocks"
    );
    assert_eq!(
        pruned.report.pruned_blocks as usize,
        blocks(&full) - blocks(&pruned)
    );
    let bound = pruned.report.pruned_error_bound;
    assert!(bound > 0.0);
    let mut worst = 0.0f32;
    for state in states(pruned.objects.len(), pruned.lights.len())
        .into_iter()
        .step_by(5)
    {
        let largest = state
            .lights
            .iter()
            .flat_map(|l| l.intensity)
            .fold(1.0f32, f32::max);
        let reference = bake::rebake(&scene, &options, &state);
        let composed = support::compose_state(&pruned, &state, Model::Exact);
        let error = reference
            .rgba
            .iter()
            .zip(&composed.rgba)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0f32, f32::max);
        assert!(
            error <= bound * largest * 1.0001 + 1e-3,
            "error {error} above the bound {bound} × {largest}"
        );
        worst = worst.max(error / largest);
    }
    println!(
        "pruning 5%: {} of {} blocks dropped, bound {bound} lux, worst seen {worst} lux",
        pruned.report.pruned_blocks,
        blocks(&full)
    );
}

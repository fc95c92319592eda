//! Shadows the poster's model subtracts twice: overlapping penumbrae of one area light, and
//! occluders stacked on one shadow ray; the exact model still matches rebake.

use crate::support;

use super::{
    add_boxes, add_panel, all_visibility_states, check, load, with_floor, write, TOLERANCE,
};

#[test]
fn overlapping_penumbrae_of_one_area_light() {
    // Two boxes hanging under a wide panel, one above the other and offset: their soft
    // shadows overlap, and some light samples pass through both (the poster subtracts twice).
    let mut two = with_floor(6.0);
    add_panel(&mut two, 3.0, 2.0, 2000.0);
    add_boxes(
        &mut two,
        &[
            ([0.5, 0.2, 0.5], [-0.2, 1.0, 0.0]),
            ([0.5, 0.2, 0.5], [0.2, 1.8, 0.0]),
        ],
    );
    let case = write(&two);
    let scene = load(&case, 96, 16);
    let errors = check(
        "penumbrae of two objects",
        &scene,
        &support::fast_options(),
        &all_visibility_states(&scene),
    );
    assert!(
        errors.paper > 100.0 * TOLERANCE,
        "with overlap the poster's model double-counts"
    );

    // Five objects in a ring, 32 states.
    let mut five = with_floor(6.0);
    add_panel(&mut five, 3.0, 2.0, 2000.0);
    let ring: Vec<([f32; 3], [f32; 3])> = (0..5)
        .map(|i| {
            let angle = i as f32 * std::f32::consts::TAU / 5.0;
            (
                [0.35, 0.15, 0.35],
                [0.35 * angle.cos(), 1.0 + 0.1 * i as f32, 0.35 * angle.sin()],
            )
        })
        .collect();
    add_boxes(&mut five, &ring);
    let case = write(&five);
    let scene = load(&case, 96, 16);
    let errors = check(
        "penumbrae of five objects",
        &scene,
        &support::fast_options(),
        &all_visibility_states(&scene),
    );
    assert!(errors.paper > 100.0 * TOLERANCE);
}

#[test]
fn stacked_occluders_on_one_shadow_ray() {
    // Four thin plates stacked under a panel: many samples pass through several of them.
    let mut builder = with_floor(4.0);
    add_panel(&mut builder, 4.0, 1.5, 3000.0);
    let plates: Vec<([f32; 3], [f32; 3])> = (0..4)
        .map(|i| {
            (
                [0.6, 0.05, 0.6],
                [0.15 * i as f32 - 0.2, 0.8 + 0.5 * i as f32, 0.0],
            )
        })
        .collect();
    add_boxes(&mut builder, &plates);
    let case = write(&builder);
    let scene = load(&case, 96, 16);
    let baked = support::bake_scene(&scene, &support::fast_options());
    let deepest = baked
        .terms
        .iter()
        .map(|t| t.condition.absent.len())
        .max()
        .unwrap_or(0);
    assert!(
        deepest >= 3,
        "some shadow ray crosses at least three plates (deepest {deepest})"
    );
    let errors = check(
        "four stacked occluders",
        &scene,
        &support::fast_options(),
        &all_visibility_states(&scene),
    );
    assert!(
        errors.paper > 100.0 * TOLERANCE,
        "the poster subtracts stacked shadows several times"
    );
}

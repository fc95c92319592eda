//! Chosen sequences of changes, beside the random ones: bounced light is summed for a light
//! or a visibility state met again and stays exact, and setting a value a light or object
//! already has dirties nothing.

use crate::support::{bits, expected_atlas, gallery_bake};
use relight_core::cache::Model;
use relight_core::compose;
use relight_core::live::{LiveOptions, NamedChange, Persistence, Session};
use relight_core::state::{self, Change, LightingState};

use super::check_served_pngs;

/// Bounced light is summed, not propagated, for a light met again in a visibility state and
/// for a visibility state met again; what is served stays exact (EXR) and within the band
/// (PNG) all along, and a tolerance of 0 never sums.
#[test]
fn light_and_visibility_states_met_again_are_summed_and_stay_exact() {
    let bake = gallery_bake();
    let light = bake
        .lights
        .iter()
        .find(|l| !l.is_static && l.emitter_object.is_none())
        .expect("a modifiable light")
        .name
        .clone();
    let object = bake.objects[0].name.clone();
    let steps = [
        (
            NamedChange::new(light.as_str(), Change::LightOn(false)),
            "new_vector",
        ),
        (
            NamedChange::new(light.as_str(), Change::LightOn(true)),
            "summed",
        ),
        (
            NamedChange::new(light.as_str(), Change::LightIntensity([2.0, 0.5, 1.5])),
            "summed",
        ),
        (
            NamedChange::new(object.as_str(), Change::ObjectVisible(false)),
            "propagated",
        ),
        (
            NamedChange::new(object.as_str(), Change::ObjectVisible(true)),
            "summed",
        ),
        (
            NamedChange::new(light.as_str(), Change::LightOn(false)),
            "summed",
        ),
        // Hidden again, but the light, now off, has no vector there: the passes.
        (
            NamedChange::new(object.as_str(), Change::ObjectVisible(false)),
            "propagated",
        ),
        (
            NamedChange::new(light.as_str(), Change::LightOn(true)),
            "new_vector",
        ),
        (
            NamedChange::new(object.as_str(), Change::ObjectVisible(true)),
            "summed",
        ),
    ];
    for tolerance in [1u8, 0] {
        let options = LiveOptions {
            png_tolerance: tolerance,
        };
        let (session, _) =
            Session::open_with(bake.clone(), Model::Exact, None, Persistence::None, options)
                .expect("session");
        let mut state = LightingState::initial(bake.lights.len(), bake.objects.len());
        for (step, (change, method)) in steps.iter().enumerate() {
            let before = session.tiles().snapshot();
            let applied = session.apply(std::slice::from_ref(change)).expect("change");
            let target = state::resolve(&bake, &change.name, change.change).expect("names");
            state::apply(&mut state, target, change.change);
            let expected = if tolerance == 0 { "propagated" } else { method };
            assert_eq!(
                applied.bounce_method.map(|m| m.name()),
                Some(expected),
                "tolerance {tolerance}, step {step}: {change:?}"
            );
            let after = session.tiles().snapshot();
            let held = compose::assemble(
                bake.atlas,
                &after.tiles.iter().map(|t| t.rgba()).collect::<Vec<_>>(),
            );
            assert_eq!(
                bits(&held.rgba),
                bits(&expected_atlas(&bake, session.index(), &state, Model::Exact).rgba),
                "tolerance {tolerance}, step {step}: the EXR is exact"
            );
            check_served_pngs(
                &session,
                &before,
                &after,
                &applied.png_tiles,
                tolerance,
                step,
            );
        }
    }
}

#[test]
fn setting_a_value_it_already_has_dirties_nothing() {
    let bake = gallery_bake();
    let session = Session::new(bake.clone(), Model::Exact, None).expect("session");
    let light = bake
        .lights
        .iter()
        .find(|l| !l.is_static)
        .expect("a modifiable light")
        .name
        .clone();
    let object = bake.objects[0].name.clone();
    for change in [
        NamedChange::new(light.clone(), Change::LightOn(true)),
        NamedChange::new(light.clone(), Change::LightIntensity([1.0; 3])),
        NamedChange::new(light.clone(), Change::LightIntensity([-0.0 + 1.0; 3])),
        NamedChange::new(object.clone(), Change::ObjectVisible(true)),
    ] {
        let applied = session.apply(std::slice::from_ref(&change)).expect("apply");
        assert!(
            !applied.changed && applied.dirty_tiles.is_empty() && applied.version == 0,
            "{change:?}"
        );
    }
    // Off, then off again: the second dirties nothing. Dimming a light that is off changes
    // the state (a new version) but no tile.
    let off = session
        .apply(&[NamedChange::new(light.clone(), Change::LightOn(false))])
        .expect("off");
    assert!(off.changed && !off.dirty_tiles.is_empty());
    let again = session
        .apply(&[NamedChange::new(light.clone(), Change::LightOn(false))])
        .expect("off again");
    assert!(!again.changed && again.dirty_tiles.is_empty() && again.version == off.version);
    let dim = session
        .apply(&[NamedChange::new(
            light.clone(),
            Change::LightIntensity([0.5; 3]),
        )])
        .expect("dim");
    assert!(dim.changed && dim.dirty_tiles.is_empty() && dim.version == off.version + 1);
    // Hiding an object dirties at least its own texels' tiles.
    let hide = session
        .apply(&[NamedChange::new(
            object.clone(),
            Change::ObjectVisible(false),
        )])
        .expect("hide");
    for tile in &session.index().object_tiles[0] {
        assert!(
            hide.dirty_tiles.contains(tile),
            "the hidden object's own tile {tile} is dirty"
        );
    }
}

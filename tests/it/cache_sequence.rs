//! The tile cache under a long random sequence of changes on the gallery, through `Session`:
//! after every change, every tile whose content changed is in the reported dirty set, and
//! every reported tile has a term whose weight changed or holds texels of an object whose
//! visibility changed; versions grow by one per state change and not at all for a no-op;
//! every tile's version is the last change that dirtied it; refused changes change nothing;
//! and the atlas held by the cache equals a from-scratch compose of the state, bit for bit
//! (every 50 changes and at the end; every change with bounced light). Both models, on a
//! bake of direct light; and with bounced light at PNG tolerances 0 and 1, where after every
//! change every served PNG texel is within the tolerance of the exact state's encoding, a
//! tile's PNG is re-sent only when one of its texels would have left that band, and
//! `png_tiles` names exactly the tiles whose PNG changed. Chosen (not random) sequences:
//! `chosen_changes`.

mod chosen_changes;

use std::collections::BTreeMap;

use crate::support::{bits, expected_atlas, gallery_bake, gallery_bake_direct, Lcg};
use relight_core::bake::Bake;
use relight_core::cache::{term_weights, Model, Snapshot};
use relight_core::compose;
use relight_core::encode;
use relight_core::live::{Applied, LiveOptions, NamedChange, Persistence, Session, SessionError};
use relight_core::state::{self, Change, LightingState, StateError, StateNames};

/// State-changing changes per run (no-ops and refused batches come on top).
const STATE_CHANGES: usize = 500;

/// With bounced light every change is checked against a fresh compose: fewer of them.
const BOUNCED_STATE_CHANGES: usize = 200;

/// A random change: a toggle, an intensity (often one already set), a visibility, or a batch.
fn random_changes(
    rng: &mut Lcg,
    lights: &[String],
    objects: &[String],
    state: &LightingState,
    light_index: &[usize],
) -> Vec<NamedChange> {
    let one = |rng: &mut Lcg| -> NamedChange {
        match rng.below(3) {
            0 => NamedChange::new(
                lights[rng.below(lights.len())].clone(),
                Change::LightOn(rng.chance(50)),
            ),
            1 => {
                let pick = rng.below(lights.len());
                let intensity = match rng.below(4) {
                    0 => state.lights[light_index[pick]].intensity,
                    1 => [1.0; 3],
                    2 => [0.0; 3],
                    _ => [rng.unit() * 4.0, rng.unit() * 4.0, rng.unit() * 4.0],
                };
                NamedChange::new(lights[pick].clone(), Change::LightIntensity(intensity))
            }
            _ => NamedChange::new(
                objects[rng.below(objects.len())].clone(),
                Change::ObjectVisible(rng.chance(50)),
            ),
        }
    };
    if rng.chance(20) {
        (0..2 + rng.below(4)).map(|_| one(rng)).collect()
    } else {
        vec![one(rng)]
    }
}

/// What a sequence runs on: the session over the gallery's bake, and the names it changes.
struct Setup {
    bake: Bake,
    session: Session,
    model: Model,
    bounced: bool,
    png_tolerance: u8,
    light_names: Vec<String>,
    /// Each of `light_names`' index among the bake's lights.
    light_index: Vec<usize>,
    object_names: Vec<String>,
    static_light: Option<String>,
}

/// What the sequence expects next, and what it has counted so far.
struct Progress {
    expected_state: LightingState,
    expected_version: u64,
    /// Per tile, the version that last dirtied it.
    last_dirtied: Vec<u64>,
    state_changes: usize,
    noops: usize,
    refused: usize,
    dirtied_total: usize,
    png_total: usize,
    /// How often each way of finding the bounced light was taken.
    methods: BTreeMap<&'static str, usize>,
}

/// The gallery's session (with bounced light or without) and the names to change.
fn setup(model: Model, bounced: bool, png_tolerance: u8) -> Setup {
    let bake = if bounced {
        gallery_bake()
    } else {
        gallery_bake_direct()
    };
    assert_eq!(bake.indirect.is_some(), bounced);
    let options = LiveOptions { png_tolerance };
    let (session, _) =
        Session::open_with(bake.clone(), model, None, Persistence::None, options).expect("session");
    let modifiable: Vec<(usize, String)> = bake
        .lights
        .iter()
        .enumerate()
        .filter(|(_, l)| !l.is_static)
        .map(|(i, l)| (i, l.name.clone()))
        .collect();
    let light_names: Vec<String> = modifiable.iter().map(|(_, n)| n.clone()).collect();
    let light_index: Vec<usize> = modifiable.iter().map(|(i, _)| *i).collect();
    let object_names: Vec<String> = bake.object_names().iter().map(|s| s.to_string()).collect();
    let static_light = bake
        .lights
        .iter()
        .find(|l| l.is_static)
        .map(|l| l.name.clone());
    assert!(
        light_names.len() >= 4 && object_names.len() >= 4,
        "the gallery has lights and objects to change"
    );
    Setup {
        bake,
        session,
        model,
        bounced,
        png_tolerance,
        light_names,
        light_index,
        object_names,
        static_light,
    }
}

/// `bounced`: bake with bounced light. Without it every dirty tile must have a direct reason
/// (a term on it changed weight, or an object's texels on it changed visibility); with it,
/// bounced light moves nearly everywhere, and the checks are that every changed tile is
/// reported, that `png_tiles` names exactly the tiles whose PNG bytes changed, and that a
/// tile whose PNG did not change keeps its PNG version (its ETag).
fn run_sequence(model: Model, seed: u64, bounced: bool, png_tolerance: u8) {
    let s = setup(model, bounced, png_tolerance);
    let (bake, session) = (&s.bake, &s.session);
    let state_changes_wanted = if bounced {
        BOUNCED_STATE_CHANGES
    } else {
        STATE_CHANGES
    };
    let mut rng = Lcg(seed);
    let mut p = Progress {
        expected_state: LightingState::initial(bake.lights.len(), bake.objects.len()),
        expected_version: 0,
        last_dirtied: vec![0u64; bake.atlas.tile_count()],
        state_changes: 0,
        noops: 0,
        refused: 0,
        dirtied_total: 0,
        png_total: 0,
        methods: BTreeMap::new(),
    };

    let mut step = 0;
    while p.state_changes < state_changes_wanted {
        step += 1;
        assert!(
            step < 10 * state_changes_wanted,
            "the sequence keeps changing the state"
        );
        let before = session.tiles().snapshot();
        let before_state = p.expected_state.clone();

        // Now and then a refused batch: a good change followed by a bad one changes nothing.
        if rng.chance(5) {
            refuse_a_bad_batch(&s, &p, &mut rng, step);
            p.refused += 1;
            continue;
        }

        let (applied, after) = apply_random_changes(&s, &mut p, &mut rng, &before_state, step);
        check_the_dirty_and_png_tiles(&mut p, &applied, &before, &after, step);
        if let Some(method) = applied.bounce_method {
            *p.methods.entry(method.name()).or_insert(0usize) += 1;
        }
        check_served_pngs(
            session,
            &before,
            &after,
            &applied.png_tiles,
            png_tolerance,
            step,
        );
        check_every_dirty_tile_has_a_reason(&s, &before_state, &p, &applied.dirty_tiles, step);

        if bounced || step % 50 == 0 {
            let held = compose::assemble(
                bake.atlas,
                &after.tiles.iter().map(|t| t.rgba()).collect::<Vec<_>>(),
            );
            assert_eq!(
                bits(&held.rgba),
                bits(&expected_atlas(bake, session.index(), &p.expected_state, model).rgba),
                "step {step}"
            );
        }
    }
    check_the_end(&s, &p);
}

/// A good change followed by a bad one (an unknown light, a static light or a NaN
/// intensity): refused, and neither the version nor the state moves.
fn refuse_a_bad_batch(s: &Setup, p: &Progress, rng: &mut Lcg, step: usize) {
    let good = NamedChange::new(
        s.light_names[0].clone(),
        Change::LightOn(!p.expected_state.lights[s.light_index[0]].on),
    );
    let bad = match (rng.below(3), &s.static_light) {
        (0, _) => NamedChange::new("no_such_light", Change::LightOn(false)),
        (1, Some(name)) => NamedChange::new(name.clone(), Change::LightOn(false)),
        _ => NamedChange::new(
            s.light_names[1].clone(),
            Change::LightIntensity([1.0, f32::NAN, 1.0]),
        ),
    };
    let error = s
        .session
        .apply(&[good, bad])
        .expect_err("a batch with a bad change is refused");
    assert!(matches!(
        error,
        SessionError::State(
            StateError::UnknownLight(..)
                | StateError::StaticLight(_)
                | StateError::IntensityRange { .. }
        )
    ));
    assert_eq!(
        s.session.tiles().version(),
        p.expected_version,
        "step {step}: a refused change keeps the version"
    );
    assert_eq!(
        s.session.current().state,
        p.expected_state,
        "step {step}: a refused change keeps the state"
    );
}

/// Random changes applied to the session and to the expected state: the session is in that
/// state, at one version more for a change of state and at the same for a no-op (counted).
/// Returns the answer and the tiles after it.
fn apply_random_changes(
    s: &Setup,
    p: &mut Progress,
    rng: &mut Lcg,
    before_state: &LightingState,
    step: usize,
) -> (Applied, Snapshot) {
    let changes = random_changes(
        rng,
        &s.light_names,
        &s.object_names,
        &p.expected_state,
        &s.light_index,
    );
    for named in &changes {
        let target = state::resolve(&s.bake, &named.name, named.change)
            .expect("the sequence names real lights and objects");
        state::apply(&mut p.expected_state, target, named.change);
    }
    let applied = s
        .session
        .apply(&changes)
        .unwrap_or_else(|e| panic!("step {step}: {e}"));
    let after = s.session.tiles().snapshot();
    assert_eq!(
        applied.state.state, p.expected_state,
        "step {step}: the session is in the state the changes describe"
    );
    assert_eq!(after.version, applied.version);

    if p.expected_state == *before_state {
        assert!(
            !applied.changed && applied.dirty_tiles.is_empty(),
            "step {step}: a no-op dirties nothing"
        );
        assert_eq!(
            applied.version, p.expected_version,
            "step {step}: a no-op keeps the version"
        );
        p.noops += 1;
    } else {
        p.expected_version += 1;
        assert!(applied.changed);
        assert_eq!(
            applied.version, p.expected_version,
            "step {step}: one version per change"
        );
        p.state_changes += 1;
    }
    (applied, after)
}

/// The dirty set is sorted and holds every tile whose content changed; every tile carries
/// the version that last dirtied it; `png_tiles` are dirty tiles, exactly those whose PNG
/// changed, and a tile whose PNG stayed keeps its PNG version.
fn check_the_dirty_and_png_tiles(
    p: &mut Progress,
    applied: &Applied,
    before: &Snapshot,
    after: &Snapshot,
    step: usize,
) {
    let dirty = &applied.dirty_tiles;
    assert!(
        dirty.windows(2).all(|w| w[0] < w[1]),
        "the dirty set is sorted and unique"
    );
    for &tile in dirty {
        p.last_dirtied[tile as usize] = applied.version;
    }
    p.dirtied_total += dirty.len();

    // Every tile whose content changed was reported dirty.
    for (tile, (old, new)) in before.tiles.iter().zip(&after.tiles).enumerate() {
        if bits(old.rgba()) != bits(new.rgba()) {
            assert!(
                dirty.binary_search(&(tile as u32)).is_ok(),
                "step {step}: tile {tile} changed but was not reported dirty"
            );
        }
        assert_eq!(
            new.version, p.last_dirtied[tile],
            "step {step}: tile {tile} carries the version that last dirtied it"
        );
    }
    assert!(
        applied
            .png_tiles
            .iter()
            .all(|t| dirty.binary_search(t).is_ok()),
        "step {step}: png_tiles are dirty tiles"
    );
    for (tile, (old, new)) in before.tiles.iter().zip(&after.tiles).enumerate() {
        let png_changed = old.png != new.png;
        assert_eq!(
            applied.png_tiles.binary_search(&(tile as u32)).is_ok(),
            png_changed,
            "step {step}: tile {tile} is in png_tiles exactly when its PNG changed"
        );
        if !png_changed {
            assert_eq!(
                old.png_version, new.png_version,
                "step {step}: tile {tile}'s PNG ETag stays while its PNG does"
            );
        }
    }
    p.png_total += applied.png_tiles.len();
}

/// Without bounced light, every reported tile has a reason: a term on it changed weight, or
/// an object's texels on it changed visibility.
fn check_every_dirty_tile_has_a_reason(
    s: &Setup,
    before_state: &LightingState,
    p: &Progress,
    dirty: &[u32],
    step: usize,
) {
    let (bake, index) = (&s.bake, s.session.index());
    let weights_before = term_weights(bake, before_state, s.model);
    let weights_after = term_weights(bake, &p.expected_state, s.model);
    for &tile in dirty.iter().filter(|_| !s.bounced) {
        let term_changed = index.tile_terms[tile as usize].iter().any(|t| {
            let term = t.term as usize;
            bits(&weights_before.per_term[term]) != bits(&weights_after.per_term[term])
        });
        let mask_changed = (0..bake.objects.len()).any(|object| {
            before_state.visible[object] != p.expected_state.visible[object]
                && index.object_tiles[object].binary_search(&tile).is_ok()
        });
        assert!(
            term_changed || mask_changed,
            "step {step}: tile {tile} was dirtied for no reason"
        );
    }
}

/// At the end: the cache's atlas is a from-scratch compose, the cached tile PNGs hold their
/// pixels, the sequence took every path, and bounced light was summed exactly where the
/// tolerance allows it.
fn check_the_end(s: &Setup, p: &Progress) {
    let (bake, index, model) = (&s.bake, s.session.index(), s.model);
    let (bounced, png_tolerance) = (s.bounced, s.png_tolerance);
    let Progress {
        state_changes,
        noops,
        refused,
        dirtied_total,
        png_total,
        ref methods,
        ..
    } = *p;
    let tile_count = bake.atlas.tile_count();
    let snapshot = s.session.tiles().snapshot();
    let held = compose::assemble(
        bake.atlas,
        &snapshot.tiles.iter().map(|t| t.rgba()).collect::<Vec<_>>(),
    );
    let expected = expected_atlas(bake, index, &p.expected_state, model);
    assert_eq!(
        bits(&held.rgba),
        bits(&expected.rgba),
        "the cache's atlas equals a from-scratch compose, bit for bit"
    );
    // The cached tile PNGs hold the pixels they are said to.
    let size = bake.atlas.tile_size;
    for (tile, entry) in snapshot.tiles.iter().enumerate() {
        let (width, height, pixels) = encode::decode_png(&entry.png).expect("decode");
        assert_eq!((width, height), (size, size));
        assert_eq!(
            &pixels,
            entry.png_pixels.as_ref(),
            "tile {tile}'s PNG is its own"
        );
    }
    assert!(noops > 20 && refused > 10, "the sequence exercised every path: {state_changes} changes, {noops} no-ops, {refused} refused");
    assert!(
        dirtied_total > 0 && (bounced || dirtied_total < state_changes * tile_count),
        "changes dirty some tiles, not all ({dirtied_total})"
    );
    assert!(
        png_total > 0 && png_total <= dirtied_total,
        "some PNGs change ({png_total} of {dirtied_total} recomposited tiles)"
    );
    // Light changes are summed from light vectors where the tolerance allows it, never at 0.
    let summed = methods.get("summed").copied().unwrap_or(0);
    if bounced && png_tolerance > 0 {
        assert!(
            summed > state_changes / 10 && methods.contains_key("new_vector"),
            "light changes were summed: {methods:?}"
        );
    } else {
        assert_eq!(
            summed + methods.get("new_vector").copied().unwrap_or(0),
            0,
            "{methods:?}"
        );
    }
    eprintln!("{model:?}, bounced light {bounced}, tolerance {png_tolerance}: {state_changes} changes, {noops} no-ops, {refused} refused, {dirtied_total} tiles recomposited, {png_total} PNGs changed; bounced light {methods:?}");
}

/// After a change: every served tile PNG is within `tolerance` 8-bit steps of the exact
/// state's encoding (alpha equal), and every tile re-sent had a texel that would otherwise
/// have left that band, or (a change summed from light vectors, whose texels are known only
/// within a float bound) lay within that bound of the band's edge: 10⁻³ of its value here,
/// well above the bound's ≈ 2·10⁻⁴ on this scene.
fn check_served_pngs(
    session: &Session,
    before: &relight_core::cache::Snapshot,
    after: &relight_core::cache::Snapshot,
    png_tiles: &[u32],
    tolerance: u8,
    step: usize,
) {
    let exposure = session.default_exposure();
    let table = encode::ByteTable::new(exposure);
    let out_of_band = |served: &[u8], exact: &[u8]| {
        served.iter().zip(exact).enumerate().any(|(i, (s, e))| {
            if i % 4 == 3 {
                s != e
            } else {
                s.abs_diff(*e) > tolerance
            }
        })
    };
    let near_an_edge = |served: &[u8], rgba: &[f32]| {
        tolerance > 0
            && served
                .iter()
                .zip(rgba)
                .enumerate()
                .any(|(i, (&s, &value))| {
                    let (low, high) = table.band(s, tolerance);
                    i % 4 != 3 && (value - low).min(high - value) <= 1e-3 * value.abs()
                })
    };
    for (tile, (old, new)) in before.tiles.iter().zip(&after.tiles).enumerate() {
        let exact = encode::png_pixels(new.rgba(), exposure);
        assert!(
            !out_of_band(&new.png_pixels, &exact),
            "step {step}: tile {tile} serves a texel more than {tolerance} steps from the exact encoding"
        );
        if png_tiles.binary_search(&(tile as u32)).is_ok() {
            assert!(
                out_of_band(&old.png_pixels, &exact) || near_an_edge(&old.png_pixels, new.rgba()),
                "step {step}: tile {tile} was re-sent though every texel stayed within {tolerance}"
            );
        }
    }
}

#[test]
fn random_sequence_exact_model() {
    run_sequence(Model::Exact, 0x5eed_0001, false, 1);
}

#[test]
fn random_sequence_paper_model() {
    run_sequence(Model::Poster, 0x5eed_0002, false, 0);
}

#[test]
fn random_sequence_with_bounced_light_at_tolerance_0() {
    run_sequence(Model::Exact, 0x5eed_0003, true, 0);
}

#[test]
fn random_sequence_with_bounced_light_at_tolerance_1() {
    run_sequence(Model::Exact, 0x5eed_0004, true, 1);
}

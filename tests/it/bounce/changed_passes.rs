//! The passes recomputed only where a change reaches (`compose::changed_passes`) give the
//! bits of whole passes: for every object toggled and for direct light changed in a few
//! cells, in closed rooms (the small interior, where a change stays local) and in an open
//! hall (gallery, where it reaches every cell after one bounce).

use relight_core::bake::Bake;
use relight_core::compose::bounce::{self, Passes};
use relight_core::compose::changed_passes::{propagate_changed, Readers};
use relight_scenegen::{interior, InteriorSize};

use crate::support;

use super::options;

fn bits(passes: &Passes) -> Vec<u32> {
    passes
        .bounces
        .iter()
        .chain(std::iter::once(passes.total.as_ref()))
        .flat_map(|x| x.iter().flat_map(|c| c.map(f32::to_bits)))
        .collect()
}

/// Every object toggled alone, with X_0 halved in every 97th cell; then X_0 alone changed.
fn assert_changed_passes_exact(baked: &Bake, what: &str) {
    let indirect = baked.indirect.as_ref().expect("bounced light");
    let objects = baked.objects.len();
    let visible = vec![true; objects];
    let direct: Vec<[f32; 3]> = (0..indirect.field.cell_count())
        .map(|cell| {
            let x = (cell % 13) as f32 + 0.25;
            [x, 0.5 * x, 2.0 * x]
        })
        .collect();
    let gather = bounce::resolve(indirect, &visible);
    let before = bounce::propagate_passes(indirect, &gather, &direct);
    let readers = Readers::new(indirect);
    let object_cells = bounce::object_cells(indirect, objects);
    let nudged: Vec<[f32; 3]> = direct
        .iter()
        .enumerate()
        .map(|(cell, x)| {
            if cell % 97 == 0 {
                x.map(|v| 0.5 * v)
            } else {
                *x
            }
        })
        .collect();
    let mut cases: Vec<(Vec<bool>, Vec<u32>)> = (0..objects)
        .map(|object| {
            let mut toggled = visible.clone();
            toggled[object] = false;
            (toggled, object_cells[object].clone())
        })
        .collect();
    cases.push((visible.clone(), Vec::new()));
    for (toggled, rows) in cases {
        let after = gather.with_rows(indirect, &toggled, &rows);
        let whole = bounce::propagate_passes(indirect, &after, &nudged);
        let changed =
            propagate_changed(indirect, &after, &nudged, &before, &direct, &rows, &readers);
        assert!(
            bits(&changed) == bits(&whole),
            "{what}: the changed passes differ from whole passes (visible {toggled:?})"
        );
        assert!(
            bits(&whole) != bits(&before),
            "{what}: the change changed nothing"
        );
    }
}

#[test]
fn changed_passes_are_whole_passes_bit_for_bit_in_closed_rooms() {
    let dir = support::temp_dir();
    let path = dir.path().join("interior.glb");
    interior(InteriorSize::SMALL)
        .expect("builds")
        .write_glb(&path)
        .expect("writes");
    let scene = support::load(&path, 128, 16);
    let baked = support::bake_scene(&scene, &options(3));
    assert_changed_passes_exact(&baked, "interior");
}

#[test]
fn changed_passes_are_whole_passes_bit_for_bit_in_an_open_hall() {
    assert_changed_passes_exact(&support::gallery_bake(), "gallery");
}

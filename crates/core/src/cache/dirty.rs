//! Dirty tiles: a change of state dirties exactly the tiles of the terms whose weight changed,
//! plus the tiles holding texels of objects whose visibility changed (their mask). Switching
//! off a light that is off, or setting an intensity to its value, dirties nothing.

use super::tile_index::TileIndex;
use super::weights::TermWeights;

/// Sorted, unique tile indices that differ between two weightings and visibilities.
pub fn dirty_tiles(
    index: &TileIndex,
    before: &TermWeights,
    after: &TermWeights,
    visible_before: &[bool],
    visible_after: &[bool],
) -> Vec<u32> {
    let mut dirty = vec![false; index.tile_terms.len()];
    for (term, (old, new)) in before.per_term.iter().zip(&after.per_term).enumerate() {
        if old.map(f32::to_bits) != new.map(f32::to_bits) {
            for &tile in &index.term_tiles[term] {
                dirty[tile as usize] = true;
            }
        }
    }
    for (object, (old, new)) in visible_before.iter().zip(visible_after).enumerate() {
        if old != new {
            for &tile in &index.object_tiles[object] {
                dirty[tile as usize] = true;
            }
        }
    }
    dirty
        .iter()
        .enumerate()
        .filter(|(_, &d)| d)
        .map(|(tile, _)| tile as u32)
        .collect()
}

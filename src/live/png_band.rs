//! The tolerance band of served tile PNGs: which tiles a change must re-send.
//!
//! A served tile PNG holds bytes q (one per texel and channel). The exact state's encoding of
//! a texel of linear value v is b(v) (`encode::ByteTable`). The contract, for a tolerance t
//! (`--png-tolerance`): |q − b(v)| ≤ t for every texel of every served tile, with alpha equal;
//! a tile is re-sent (new bytes, a new PNG version) only when some texel would leave that
//! band. At t = 0 every served tile is byte-identical to a fresh encode of the state.
//!
//! The band of byte q is an interval of linear values, [low, high) = `ByteTable::band(q, t)`,
//! so the test is exact in linear space. Checking every texel on every change would cost a
//! stencil read and a byte look-up per texel of the atlas, because bounced light moves every
//! lit tile a little. Instead each tile keeps its **slack** s: the least distance, over its
//! lit texels and channels, from v to the nearer edge of its band, measured when the tile was
//! last checked, less a float margin. Between checks a tile's direct light is unchanged (a
//! change of it is a check), and its texels read the bounced cells through convex stencils,
//! so |v' − v| ≤ Σ w · max |c' − c| ≤ 1.001 · drift with drift the largest change of any cell
//! the tile reads since the check (its **anchor**). While 1.001 · drift < s no texel can have
//! left the band and the tile is not looked at; otherwise its exact texels are computed and
//! checked, and it is re-sent only if one is out.

use std::sync::Arc;

use rayon::prelude::*;

use crate::encode::{alpha_byte, png_pixels, ByteTable};

/// What the band knows of one served tile.
#[derive(Clone, Debug)]
struct ServedTile {
    /// The served PNG's 8-bit RGBA.
    pixels: Arc<Vec<u8>>,
    /// How far (linear) any lit texel may still move before it could leave the band.
    slack: f32,
    /// The bounced light of each cell the tile reads, when `slack` was measured.
    anchor: Vec<[f32; 3]>,
}

/// The served tiles' bands at one exposure and tolerance.
#[derive(Clone, Debug)]
pub struct PngBands {
    tolerance: u8,
    table: ByteTable,
    tiles: Vec<ServedTile>,
}

/// The outcome of checking a tile's exact texels against what it serves.
#[derive(Clone, Debug)]
pub struct Checked {
    /// New pixels to serve, or None when every texel is still in its band.
    pub resend: Option<Arc<Vec<u8>>>,
    slack: f32,
    anchor: Vec<[f32; 3]>,
}

/// The largest bound drift is multiplied by: a stencil's weights, u16 fractions of one, may
/// sum to a hair over 1.
const STENCIL_SUM: f32 = 1.001;

/// Float margin kept off the slack, relative to the values it is measured at: the stencil
/// read that gives v rounds too (a few ulps, 2⁻²³ each).
const RELATIVE_MARGIN: f32 = 1.0 / 65536.0;

impl PngBands {
    /// Bands of tiles served as the exact encodings of `tiles` (RGBA, tile order), whose
    /// texels read the bounced light of `read_cells[tile]`, now `cells`.
    pub fn new(
        tolerance: u8,
        exposure: f32,
        tiles: &[&[f32]],
        read_cells: &[Vec<u32>],
        cells: &[[f32; 3]],
    ) -> PngBands {
        let table = ByteTable::new(exposure);
        let served = tiles
            .par_iter()
            .enumerate()
            .map(|(tile, rgba)| {
                let pixels = png_pixels(rgba, exposure);
                let slack = slack(&table, tolerance, rgba, &pixels).unwrap_or(0.0);
                ServedTile {
                    pixels: Arc::new(pixels),
                    slack,
                    anchor: anchor(read_cells.get(tile).map_or(&[], Vec::as_slice), cells),
                }
            })
            .collect();
        PngBands {
            tolerance,
            table,
            tiles: served,
        }
    }

    pub fn tolerance(&self) -> u8 {
        self.tolerance
    }

    /// Whether tile `tile`'s texels may have left their band now that the bounced light of
    /// the cells it reads (`read_cells`) is `cells`: drift since its check ≥ its slack.
    pub fn may_have_left(&self, tile: u32, read_cells: &[u32], cells: &[[f32; 3]]) -> bool {
        let served = &self.tiles[tile as usize];
        let mut drift = 0.0f32;
        for (&cell, old) in read_cells.iter().zip(&served.anchor) {
            let new = cells[cell as usize];
            for channel in 0..3 {
                drift = drift.max((new[channel] - old[channel]).abs());
            }
        }
        !(drift * STENCIL_SUM < served.slack)
    }

    /// Checks tile `tile`'s exact texels `rgba` against what it serves; re-sends the exact
    /// encoding when any texel is out of its band (or its alpha changed).
    pub fn check(
        &self,
        tile: u32,
        rgba: &[f32],
        read_cells: &[u32],
        cells: &[[f32; 3]],
    ) -> Checked {
        let served = &self.tiles[tile as usize];
        let anchor = anchor(read_cells, cells);
        if let Some(slack) = slack(&self.table, self.tolerance, rgba, &served.pixels) {
            return Checked {
                resend: None,
                slack,
                anchor,
            };
        }
        let pixels = png_pixels(rgba, self.table.exposure());
        let slack = slack(&self.table, self.tolerance, rgba, &pixels).unwrap_or(0.0);
        Checked {
            resend: Some(Arc::new(pixels)),
            slack,
            anchor,
        }
    }

    /// Makes a check's outcome what tile `tile` serves.
    pub fn commit(&mut self, tile: u32, checked: Checked) {
        let served = &mut self.tiles[tile as usize];
        if let Some(pixels) = checked.resend {
            served.pixels = pixels;
        }
        served.slack = checked.slack;
        served.anchor = checked.anchor;
    }

    /// The pixels tile `tile` serves.
    pub fn served_pixels(&self, tile: u32) -> &Arc<Vec<u8>> {
        &self.tiles[tile as usize].pixels
    }
}

/// The bounced light of each cell in `read_cells`, now.
fn anchor(read_cells: &[u32], cells: &[[f32; 3]]) -> Vec<[f32; 3]> {
    read_cells.iter().map(|&c| cells[c as usize]).collect()
}

/// The slack of texels `rgba` served as `pixels`, or None when a texel is out of its band.
fn slack(table: &ByteTable, tolerance: u8, rgba: &[f32], pixels: &[u8]) -> Option<f32> {
    let mut least = f32::INFINITY;
    for (texel, served) in rgba.chunks_exact(4).zip(pixels.chunks_exact(4)) {
        if alpha_byte(texel[3]) != served[3] {
            return None;
        }
        for channel in 0..3 {
            let value = texel[channel];
            let (low, high) = table.band(served[channel], tolerance);
            // In the band exactly when b(value) is within the tolerance of the served byte
            // (NaN is byte 0: in the band of a byte ≤ the tolerance, whose low is −∞).
            let inside = if value.is_nan() {
                low == f32::NEG_INFINITY
            } else {
                low <= value && (value < high || high == f32::INFINITY)
            };
            if !inside {
                return None;
            }
            // Hidden texels take no bounced light: only a check can move them.
            if texel[3] == 0.0 {
                continue;
            }
            let distance = (value - low).min(high - value);
            if distance.is_finite() {
                let margin = RELATIVE_MARGIN * (value.abs() + distance);
                least = least.min(distance - margin);
            }
        }
    }
    Some(least.max(0.0))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tile(values: &[f32]) -> Vec<f32> {
        values.iter().flat_map(|&v| [v, v, v, 1.0]).collect()
    }

    #[test]
    fn a_tile_is_resent_only_when_a_texel_leaves_its_band() {
        let exposure = 0.01;
        let table = ByteTable::new(exposure);
        let start = tile(&[10.0, 50.0, 200.0, 0.0]);
        let bands = PngBands::new(1, exposure, &[&start], &[vec![0]], &[[0.0; 3]]);
        let byte = table.byte(50.0);
        // Just inside byte + 1's upper edge, and just past it.
        let (_, high) = table.band(byte, 1);
        let inside = tile(&[10.0, high.next_down(), 200.0, 0.0]);
        let outside = tile(&[10.0, high, 200.0, 0.0]);
        assert!(bands.check(0, &inside, &[0], &[[0.0; 3]]).resend.is_none());
        let resent = bands.check(0, &outside, &[0], &[[0.0; 3]]).resend;
        assert_eq!(resent.as_deref(), Some(&png_pixels(&outside, exposure)));
        let at_zero = PngBands::new(0, exposure, &[&start], &[vec![0]], &[[0.0; 3]]);
        let (_, high) = table.band(byte, 0);
        let next_byte = tile(&[10.0, high, 200.0, 0.0]);
        assert!(at_zero.check(0, &next_byte, &[0], &[[0.0; 3]]).resend.is_some());
    }

    #[test]
    fn drift_under_the_slack_needs_no_look_and_over_it_does() {
        let exposure = 0.01;
        let start = tile(&[50.0; 4]);
        let bands = PngBands::new(1, exposure, &[&start], &[vec![3]], &[[0.0; 3]; 4]);
        let slack = bands.tiles[0].slack;
        assert!(slack > 0.0 && slack.is_finite(), "slack {slack}");
        let mut cells = [[0.0f32; 3]; 4];
        cells[0] = [1e6; 3];
        assert!(
            !bands.may_have_left(0, &[3], &cells),
            "a cell the tile does not read moved"
        );
        cells[3] = [slack * 0.5; 3];
        assert!(!bands.may_have_left(0, &[3], &cells));
        cells[3] = [slack; 3];
        assert!(bands.may_have_left(0, &[3], &cells));
    }

    #[test]
    fn an_alpha_change_is_always_resent() {
        let start = tile(&[50.0]);
        let bands = PngBands::new(3, 0.01, &[&start], &[vec![]], &[]);
        let hidden = vec![50.0, 50.0, 50.0, 0.0];
        assert!(bands.check(0, &hidden, &[], &[]).resend.is_some());
    }
}

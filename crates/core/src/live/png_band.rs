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
//! lit tile a little. Instead a tile keeps, for each cell c its texels read, a **slack** s_c:
//! the least distance, over the lit texels that read c and their channels, from v to the
//! nearer edge of its band, measured when the tile was last checked, less a float margin.
//! Between checks a tile's direct light is unchanged (a change of it is a check), and a
//! texel reads the bounced cells through a convex stencil, so
//! |v' − v| ≤ Σ_c w_c · |c' − c| ≤ 1.001 · max_c drift_c over the cells it reads, with drift_c
//! the change of cell c since the check (its **anchor**). While 1.001 · drift_c < s_c for
//! every cell, no texel can have left its band and the tile is not looked at; otherwise its
//! exact texels are computed and checked, and it is re-sent only if one is out. Slack per
//! cell rather than per tile keeps a dark corner from making the whole tile look fragile.
//!
//! When the served cells are within a bound m_c of the exact state's, not equal to them
//! (`light_vectors`), the texels computed from them are within 1.001 · max_c m_c of the exact
//! texels: a check then also asks every texel to be that far inside its band, and the no-look
//! test becomes 1.001 · (drift_c + max m) < s_c, with max m over the cells the tile reads.

use std::sync::Arc;

use rayon::prelude::*;

use crate::encode::{alpha_byte, png_pixels, ByteTable};

/// What the band knows of one served tile.
#[derive(Clone, Debug)]
struct ServedTile {
    /// The served PNG's 8-bit RGBA.
    pixels: Arc<Vec<u8>>,
    /// Per cell the tile reads, how far (linear) it may still move before a texel reading
    /// it could leave its band.
    slack: Vec<f32>,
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
    slack: Vec<f32>,
    anchor: Vec<[f32; 3]>,
}

/// What a tile's texels read of the bounced light: the cells (ascending) and, per texel (tile
/// order), the indices into them of the cells its stencil reads with weight > 0
/// (`NO_READ` for none). Empty `texels`: the bake has no bounced light.
#[derive(Clone, Copy)]
pub struct TileReads<'a> {
    /// The tile's number.
    pub tile: u32,
    /// The cells its texels read, ascending.
    pub cells: &'a [u32],
    /// Per texel, up to 4 indices into `cells` (`NO_READ` where unused).
    pub texels: &'a [[u16; 4]],
}

/// An unused slot of a texel's reads.
pub const NO_READ: u16 = u16::MAX;

impl TileReads<'_> {
    /// Indices into `cells` of the cells texel `local` reads.
    fn texel_cells(&self, local: usize) -> impl Iterator<Item = usize> + '_ {
        self.texels
            .get(local)
            .into_iter()
            .flatten()
            .filter(|&&index| index != NO_READ)
            .map(|&index| index as usize)
    }
}

/// The largest bound drift is multiplied by: a stencil's weights, u16 fractions of one, may
/// sum to a hair over 1.
const STENCIL_SUM: f32 = 1.001;

/// Float margin kept off the slack, relative to the values it is measured at: the stencil
/// read that gives v rounds too (a few ulps, 2⁻²³ each).
const RELATIVE_MARGIN: f32 = 1.0 / 65536.0;

impl PngBands {
    /// Bands of tiles served as the exact encodings of `tiles` (RGBA, tile order), whose
    /// texels read the bounced light as `reads(tile)` says, now `cells`.
    pub fn new<'a>(
        tolerance: u8,
        exposure: f32,
        tiles: &[&[f32]],
        reads: impl Fn(u32) -> TileReads<'a> + Sync,
        cells: &[[f32; 3]],
    ) -> PngBands {
        let table = ByteTable::new(exposure);
        let served = tiles
            .par_iter()
            .enumerate()
            .map(|(tile, rgba)| {
                let reads = reads(tile as u32);
                let pixels = png_pixels(rgba, exposure);
                let bands = Bands {
                    table: &table,
                    tolerance,
                    margins: None,
                };
                let slack = bands
                    .slack(rgba, &pixels, &reads)
                    .unwrap_or_else(|| vec![0.0; reads.cells.len()]);
                ServedTile {
                    pixels: Arc::new(pixels),
                    slack,
                    anchor: anchor(reads.cells, cells),
                }
            })
            .collect();
        PngBands {
            tolerance,
            table,
            tiles: served,
        }
    }

    /// Whether tile `tile`'s texels may have left their band now that the bounced light of
    /// the cells it reads (`read_cells`) is `cells`, each within `margins` of the exact cells
    /// (None: exact): some cell drifted by its slack or more.
    pub fn may_have_left(
        &self,
        tile: u32,
        read_cells: &[u32],
        cells: &[[f32; 3]],
        margins: Option<&[f32]>,
    ) -> bool {
        let served = &self.tiles[tile as usize];
        let margin = margins.map_or(0.0, |m| largest_margin(read_cells, m));
        read_cells
            .iter()
            .zip(&served.anchor)
            .zip(&served.slack)
            .any(|((&cell, old), &slack)| {
                let new = cells[cell as usize];
                let drift = (0..3)
                    .map(|channel| (new[channel] - old[channel]).abs())
                    .fold(0.0f32, f32::max);
                // NaN drift counts as having left: a look settles it.
                (drift + margin) * STENCIL_SUM >= slack || drift.is_nan()
            })
    }

    /// Checks a tile's texels `rgba`, computed from `cells` (within `margins` of the exact
    /// cells; None: exact), against what it serves; re-sends their encoding when any texel is
    /// out of its band, or too near its edge for the margin (or its alpha changed).
    pub fn check(
        &self,
        reads: &TileReads,
        rgba: &[f32],
        cells: &[[f32; 3]],
        margins: Option<&[f32]>,
    ) -> Checked {
        let served = &self.tiles[reads.tile as usize];
        let anchor = anchor(reads.cells, cells);
        let bands = Bands {
            table: &self.table,
            tolerance: self.tolerance,
            margins,
        };
        if let Some(slack) = bands.slack(rgba, &served.pixels, reads) {
            return Checked {
                resend: None,
                slack,
                anchor,
            };
        }
        let pixels = png_pixels(rgba, self.table.exposure());
        let slack = bands
            .slack(rgba, &pixels, reads)
            .unwrap_or_else(|| vec![0.0; reads.cells.len()]);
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

/// The largest of `margins` over `read_cells`.
fn largest_margin(read_cells: &[u32], margins: &[f32]) -> f32 {
    read_cells
        .iter()
        .map(|&cell| margins[cell as usize])
        .fold(0.0f32, f32::max)
}

/// What a slack is measured against: the byte table, the tolerance, and the cells' margins.
struct Bands<'a> {
    table: &'a ByteTable,
    tolerance: u8,
    margins: Option<&'a [f32]>,
}

impl Bands<'_> {
    /// Per cell of `reads`, the slack of the texels `rgba` (served as `pixels`) that read it;
    /// None when a texel is out of its band, or nearer its edge than its margin.
    fn slack(&self, rgba: &[f32], pixels: &[u8], reads: &TileReads) -> Option<Vec<f32>> {
        let mut cell_slack = vec![f32::INFINITY; reads.cells.len()];
        for (local, (texel, served)) in rgba.chunks_exact(4).zip(pixels.chunks_exact(4)).enumerate()
        {
            if alpha_byte(texel[3]) != served[3] {
                return None;
            }
            // How far the texel may be from the exact state's: 1.001 · max m over its cells.
            let texel_margin = match self.margins {
                Some(margins) if texel[3] != 0.0 => {
                    STENCIL_SUM
                        * reads
                            .texel_cells(local)
                            .map(|index| margins[reads.cells[index] as usize])
                            .fold(0.0f32, f32::max)
                }
                _ => 0.0,
            };
            let mut least = f32::INFINITY;
            for channel in 0..3 {
                let value = texel[channel];
                let (low, high) = self.table.band(served[channel], self.tolerance);
                // In the band exactly when b(value) is within the tolerance of the served
                // byte (NaN is byte 0: in the band of a byte ≤ the tolerance, whose low is −∞).
                let inside = if value.is_nan() {
                    low == f32::NEG_INFINITY
                } else {
                    low <= value && (value < high || high == f32::INFINITY)
                };
                if !inside {
                    return None;
                }
                let distance = (value - low).min(high - value);
                if distance.is_finite() {
                    if texel_margin > 0.0 && distance <= texel_margin {
                        return None;
                    }
                    let margin = RELATIVE_MARGIN * (value.abs() + distance);
                    least = least.min(distance - margin);
                }
            }
            // Hidden texels take no bounced light: only a check can move them.
            if texel[3] == 0.0 {
                continue;
            }
            for index in reads.texel_cells(local) {
                cell_slack[index] = cell_slack[index].min(least.max(0.0));
            }
        }
        Some(cell_slack)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A tile of 4 texels each reading cell index `read[i]` of its cells (or nothing).
    fn texels(read: [Option<u16>; 4]) -> Vec<[u16; 4]> {
        read.iter()
            .map(|index| [index.unwrap_or(NO_READ), NO_READ, NO_READ, NO_READ])
            .collect()
    }

    fn tile(values: &[f32]) -> Vec<f32> {
        values.iter().flat_map(|&v| [v, v, v, 1.0]).collect()
    }

    #[test]
    fn a_tile_is_resent_only_when_a_texel_leaves_its_band() {
        let exposure = 0.01;
        let table = ByteTable::new(exposure);
        let texels = texels([Some(0); 4]);
        let cells = [[0.0; 3]; 4];
        let reads = TileReads {
            tile: 0,
            cells: &[0],
            texels: &texels,
        };
        let start = tile(&[10.0, 50.0, 200.0, 0.0]);
        let bands = PngBands::new(1, exposure, &[&start], |_| reads, &cells);
        let byte = table.byte(50.0);
        // Just inside byte + 1's upper edge, and just past it.
        let (_, high) = table.band(byte, 1);
        let inside = tile(&[10.0, high.next_down(), 200.0, 0.0]);
        let outside = tile(&[10.0, high, 200.0, 0.0]);
        assert!(bands.check(&reads, &inside, &cells, None).resend.is_none());
        let resent = bands.check(&reads, &outside, &cells, None).resend;
        assert_eq!(resent.as_deref(), Some(&png_pixels(&outside, exposure)));
        let at_zero = PngBands::new(0, exposure, &[&start], |_| reads, &cells);
        let (_, high) = table.band(byte, 0);
        let next_byte = tile(&[10.0, high, 200.0, 0.0]);
        assert!(at_zero
            .check(&reads, &next_byte, &cells, None)
            .resend
            .is_some());
    }

    #[test]
    fn drift_under_a_cells_slack_needs_no_look_and_over_it_does() {
        let exposure = 0.01;
        // Texels 0 and 1 read cell 3 and are bright; texel 2 reads cell 1 and is dark (a
        // tight band); texel 3 reads nothing.
        let texels = texels([Some(1), Some(1), Some(0), None]);
        let reads = TileReads {
            tile: 0,
            cells: &[1, 3],
            texels: &texels,
        };
        let start = tile(&[200.0, 200.0, 0.5, 0.5]);
        let mut cells = [[0.0f32; 3]; 4];
        let bands = PngBands::new(1, exposure, &[&start], |_| reads, &cells);
        let [dark, bright] = [bands.tiles[0].slack[0], bands.tiles[0].slack[1]];
        assert!(
            0.0 < dark && dark < bright && bright.is_finite(),
            "slack {dark} {bright}"
        );
        cells[0] = [1e6; 3];
        assert!(
            !bands.may_have_left(0, reads.cells, &cells, None),
            "a cell the tile does not read moved"
        );
        cells[3] = [(dark + bright) / 2.0; 3];
        assert!(
            !bands.may_have_left(0, reads.cells, &cells, None),
            "the bright texels' cell moved by more than the dark texel's slack, less than theirs"
        );
        cells[3] = [bright; 3];
        assert!(bands.may_have_left(0, reads.cells, &cells, None));
        cells[3] = [0.0; 3];
        cells[1] = [dark; 3];
        assert!(bands.may_have_left(0, reads.cells, &cells, None));
    }

    #[test]
    fn texels_known_within_a_margin_must_be_that_far_inside_their_band() {
        let exposure = 0.01;
        let table = ByteTable::new(exposure);
        let texels = texels([Some(0); 4]);
        let reads = TileReads {
            tile: 0,
            cells: &[0],
            texels: &texels,
        };
        let start = tile(&[50.0; 4]);
        let cells = [[0.0f32; 3]];
        let bands = PngBands::new(1, exposure, &[&start], |_| reads, &cells);
        // A texel 0.01 inside its band's upper edge: inside when exact, ambiguous when known
        // only within 0.02 of the exact value.
        let (_, high) = table.band(table.byte(50.0), 1);
        let near = tile(&[50.0, 50.0, high - 0.01, 50.0]);
        assert!(bands.check(&reads, &near, &cells, None).resend.is_none());
        let narrow = [0.001 / STENCIL_SUM];
        assert!(bands
            .check(&reads, &near, &cells, Some(&narrow))
            .resend
            .is_none());
        let wide = [0.02];
        assert!(bands
            .check(&reads, &near, &cells, Some(&wide))
            .resend
            .is_some());
        // The no-look test counts the margin as drift.
        let slack = bands.tiles[0].slack[0];
        let drifted = [[slack * 0.6; 3]];
        assert!(!bands.may_have_left(0, reads.cells, &drifted, None));
        let margin = [slack * 0.6];
        assert!(bands.may_have_left(0, reads.cells, &drifted, Some(&margin)));
    }

    #[test]
    fn an_alpha_change_is_always_resent() {
        let texels = texels([None; 4]);
        let reads = TileReads {
            tile: 0,
            cells: &[],
            texels: &texels,
        };
        let start = tile(&[50.0; 4]);
        let bands = PngBands::new(3, 0.01, &[&start], |_| reads, &[]);
        let mut hidden = start.clone();
        hidden[3] = 0.0;
        assert!(bands.check(&reads, &hidden, &[], None).resend.is_some());
    }
}

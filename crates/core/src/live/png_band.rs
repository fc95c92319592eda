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

use crate::encode::{alpha_byte, ByteTable};

/// What the band knows of one served tile.
#[derive(Clone, Debug)]
struct ServedTile {
    /// The served PNG's 8-bit RGBA.
    pixels: Arc<Vec<u8>>,
    /// The states in which these pixels were last checked (at most `WATCHES`, all at the
    /// tile's current direct light): their watches one after another in one array, newest
    /// first, so the no-look test reads one run of memory per tile.
    watches: Vec<[f32; 4]>,
    /// How many watches `watches` holds.
    kept: usize,
}

/// One check of a served tile: per cell the tile reads, [r, g, b, s]: the cell's bounced
/// light when checked (its anchor) and its slack, how far (linear) it may move from there
/// before a texel reading it could leave its band.
type Watch = Vec<[f32; 4]>;

/// Checks kept per tile. Every kept check bounds the texels on its own, so a tile need not
/// be looked at when the cells are near any one of them: a state met again (a light switched
/// back, an object shown again) finds its own check.
const WATCHES: usize = 4;

/// The served tiles' bands at one exposure and tolerance.
#[derive(Clone, Debug)]
pub struct PngBands {
    table: ByteTable,
    tolerance: u8,
    bands: ByteBands,
    tiles: Vec<ServedTile>,
}

/// Per served byte q, its band [low, high) at one tolerance (`ByteTable::band`), looked up
/// once per byte rather than once per texel and channel.
#[derive(Clone, Debug)]
struct ByteBands(Vec<(f32, f32)>);

impl ByteBands {
    fn new(table: &ByteTable, tolerance: u8) -> ByteBands {
        ByteBands((0..=u8::MAX).map(|q| table.band(q, tolerance)).collect())
    }

    #[inline]
    fn of(&self, byte: u8) -> (f32, f32) {
        self.0[byte as usize]
    }
}

/// The outcome of checking a tile's exact texels against what it serves.
#[derive(Clone, Debug)]
pub struct Checked {
    /// New pixels to serve, or None when every texel is still in its band.
    pub resend: Option<Arc<Vec<u8>>>,
    watch: Watch,
    /// The tile's direct light changed: the older checks no longer bound it.
    direct_changed: bool,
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
        let bands = ByteBands::new(&table, tolerance);
        let served = tiles
            .par_iter()
            .enumerate()
            .map(|(tile, rgba)| {
                let reads = reads(tile as u32);
                let pixels = table.pixels(rgba);
                let slack = Bands {
                    bands: &bands,
                    cell_margins: None,
                }
                .slack(rgba, &pixels, &reads)
                .unwrap_or_else(|| vec![0.0; reads.cells.len()]);
                ServedTile {
                    pixels: Arc::new(pixels),
                    watches: watch(reads.cells, cells, &slack),
                    kept: 1,
                }
            })
            .collect();
        PngBands {
            table,
            tolerance,
            bands,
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
        // A tile that reads no cell is out of reach only with no check kept.
        if read_cells.is_empty() {
            return served.kept == 0;
        }
        let margin = margins.map_or(0.0, |m| largest_margin(read_cells, m));
        // Out of every kept check's reach (none kept: a look settles it).
        let watches = served.watches.chunks_exact(read_cells.len());
        watches.take(served.kept).all(|watch| {
            read_cells.iter().zip(watch).any(|(&cell, watched)| {
                let new = cells[cell as usize];
                let drift = (0..3)
                    .map(|channel| (new[channel] - watched[channel]).abs())
                    .fold(0.0f32, f32::max);
                // NaN drift counts as having left: a look settles it.
                (drift + margin) * STENCIL_SUM >= watched[3] || drift.is_nan()
            })
        })
    }

    /// Checks a tile's texels `rgba`, computed from `cells` (within `margins` of the exact
    /// cells; None: exact), against what it serves; re-sends their encoding when any texel is
    /// out of its band, or too near its edge for the margin (or its alpha changed).
    /// `direct_changed`: the tile's direct light changed since its last check.
    pub fn check(
        &self,
        reads: &TileReads,
        rgba: &[f32],
        cells: &[[f32; 3]],
        margins: Option<&[f32]>,
        direct_changed: bool,
    ) -> Checked {
        let served = &self.tiles[reads.tile as usize];
        let cell_margins = margins.map(|margins| cell_margins(reads, margins));
        let bands = Bands {
            bands: &self.bands,
            cell_margins: cell_margins.as_deref(),
        };
        // The exact state's bytes first: a texel is in its served byte's band exactly when
        // |b(v) − q| ≤ t, so whether the tile stays is settled bytewise, without the slack
        // pass that would otherwise run until the first texel out.
        let fresh = self.table.pixels(rgba);
        let tolerance = self.tolerance;
        let within = fresh
            .chunks_exact(4)
            .zip(served.pixels.chunks_exact(4))
            .all(|(new, old)| {
                new[3] == old[3] && (0..3).all(|c| new[c].abs_diff(old[c]) <= tolerance)
            });
        if within && fresh.len() == served.pixels.len() {
            if let Some(slack) = bands.slack(rgba, &served.pixels, reads) {
                return Checked {
                    resend: None,
                    watch: watch(reads.cells, cells, &slack),
                    direct_changed,
                };
            }
        }
        let slack = bands
            .slack(rgba, &fresh, reads)
            .unwrap_or_else(|| vec![0.0; reads.cells.len()]);
        Checked {
            resend: Some(Arc::new(fresh)),
            watch: watch(reads.cells, cells, &slack),
            direct_changed,
        }
    }

    /// Makes a check's outcome what tile `tile` serves. New pixels, or a new direct light,
    /// leave only this check; else it joins the kept ones, newest first.
    pub fn commit(&mut self, tile: u32, checked: Checked) {
        let served = &mut self.tiles[tile as usize];
        if checked.resend.is_some() || checked.direct_changed {
            served.kept = 0;
        }
        if let Some(pixels) = checked.resend {
            served.pixels = pixels;
        }
        let older = served.kept.min(WATCHES - 1);
        let mut watches = checked.watch;
        let length = watches.len();
        watches.extend_from_slice(&served.watches[..older * length]);
        served.watches = watches;
        served.kept = older + 1;
    }

    /// The pixels tile `tile` serves.
    pub fn served_pixels(&self, tile: u32) -> &Arc<Vec<u8>> {
        &self.tiles[tile as usize].pixels
    }
}

/// A check's watch: each cell in `read_cells` at its bounced light now (in `cells`), with its
/// slack.
fn watch(read_cells: &[u32], cells: &[[f32; 3]], slack: &[f32]) -> Watch {
    read_cells
        .iter()
        .zip(slack)
        .map(|(&cell, &slack)| {
            let [r, g, b] = cells[cell as usize];
            [r, g, b, slack]
        })
        .collect()
}

/// The largest of `margins` over `read_cells`.
fn largest_margin(read_cells: &[u32], margins: &[f32]) -> f32 {
    read_cells
        .iter()
        .map(|&cell| margins[cell as usize])
        .fold(0.0f32, f32::max)
}

/// Per cell of `reads`, 1.001 · its margin in `margins` (how far a texel reading it may be
/// from the exact state's, when that cell is within its margin of the exact cell), and a 0
/// past them for the unused reads (`NO_READ`).
fn cell_margins(reads: &TileReads, margins: &[f32]) -> Vec<f32> {
    reads
        .cells
        .iter()
        .map(|&cell| STENCIL_SUM * margins[cell as usize])
        .chain([0.0])
        .collect()
}

/// What a slack is measured against: the bands of the served bytes, and how far a texel
/// reading each cell may be from the exact state's (`cell_margins`; None: exact).
struct Bands<'a> {
    bands: &'a ByteBands,
    cell_margins: Option<&'a [f32]>,
}

impl Bands<'_> {
    /// Per cell of `reads`, the slack of the texels `rgba` (served as `pixels`) that read it;
    /// None when a texel is out of its band, or nearer its edge than its margin.
    fn slack(&self, rgba: &[f32], pixels: &[u8], reads: &TileReads) -> Option<Vec<f32>> {
        let mut slack = CellSlack::new(reads);
        for (local, (texel, served)) in rgba.chunks_exact(4).zip(pixels.chunks_exact(4)).enumerate()
        {
            if alpha_byte(texel[3]) != served[3] {
                return None;
            }
            let slots = reads.texels.get(local);
            let least = self.texel_slack(texel, served, self.texel_margin(texel, slots))?;
            slack.take(texel, slots, least);
        }
        Some(slack.finish())
    }

    /// How far texel `texel`, reading the cells at `slots` (indices into the tile's cells),
    /// may be from the exact state's: 1.001 · max m over its cells (0 where hidden or exact).
    #[inline(always)]
    fn texel_margin(&self, texel: &[f32], slots: Option<&[u16; 4]>) -> f32 {
        match (self.cell_margins, slots) {
            (Some(margins), Some(slots)) if texel[3] != 0.0 => {
                let unused = margins.len() - 1;
                slots
                    .iter()
                    .map(|&index| margins[(index as usize).min(unused)])
                    .fold(0.0f32, f32::max)
            }
            _ => 0.0,
        }
    }

    /// How far texel `texel`, served as bytes `served`, is from the nearer edge of its band
    /// over its channels, less a float margin (≥ 0); None when it is out of its band, or
    /// nearer its edge than `texel_margin`.
    #[inline(always)]
    fn texel_slack(&self, texel: &[f32], served: &[u8], texel_margin: f32) -> Option<f32> {
        let mut least = f32::INFINITY;
        for channel in 0..3 {
            let value = texel[channel];
            let (low, high) = self.bands.of(served[channel]);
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
            let distance = (value - low).min(high - value);
            if distance.is_finite() {
                // A texel known only within its margin must be that far inside.
                if distance <= texel_margin && texel_margin > 0.0 {
                    return None;
                }
                let margin = RELATIVE_MARGIN * (value.abs() + distance);
                least = least.min(distance - margin);
            }
        }
        Some(least.max(0.0))
    }
}

/// Per cell a tile reads, the least slack of the texels reading it, gathered texel by texel.
struct CellSlack<'a> {
    reads: &'a TileReads<'a>,
    /// One slot per cell and one past them that takes the unused reads (`NO_READ`), so a
    /// texel's update needs no test per slot.
    slack: Vec<f32>,
}

impl<'a> CellSlack<'a> {
    fn new(reads: &'a TileReads<'a>) -> CellSlack<'a> {
        CellSlack {
            reads,
            slack: vec![f32::INFINITY; reads.cells.len() + 1],
        }
    }

    /// Texel `texel`, reading the cells at `slots`, has slack `least` on every one.
    #[inline(always)]
    fn take(&mut self, texel: &[f32], slots: Option<&[u16; 4]>, least: f32) {
        // Hidden texels take no bounced light: only a check can move them.
        if texel[3] == 0.0 {
            return;
        }
        let unused = self.reads.cells.len();
        if let Some(slots) = slots {
            // `NO_READ` (and any index past the cells) lands in the unused slot.
            for &index in slots {
                let slot = (index as usize).min(unused);
                self.slack[slot] = self.slack[slot].min(least);
            }
        }
    }

    fn finish(mut self) -> Vec<f32> {
        self.slack.truncate(self.reads.cells.len());
        self.slack
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::encode::png_pixels;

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
        assert!(bands
            .check(&reads, &inside, &cells, None, true)
            .resend
            .is_none());
        let resent = bands.check(&reads, &outside, &cells, None, true).resend;
        assert_eq!(resent.as_deref(), Some(&png_pixels(&outside, exposure)));
        let at_zero = PngBands::new(0, exposure, &[&start], |_| reads, &cells);
        let (_, high) = table.band(byte, 0);
        let next_byte = tile(&[10.0, high, 200.0, 0.0]);
        assert!(at_zero
            .check(&reads, &next_byte, &cells, None, true)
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
        let [dark, bright] = [bands.tiles[0].watches[0][3], bands.tiles[0].watches[1][3]];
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

    /// Calls `test` with a tile of 4 texels that all read its one cell (cell 0), all at 50.
    fn one_cell_tile(test: impl FnOnce(TileReads<'_>, Vec<f32>)) {
        let texels = texels([Some(0); 4]);
        let reads = TileReads {
            tile: 0,
            cells: &[0],
            texels: &texels,
        };
        test(reads, tile(&[50.0; 4]));
    }

    #[test]
    fn texels_known_within_a_margin_must_be_that_far_inside_their_band() {
        one_cell_tile(margins_keep_texels_inside);
    }

    fn margins_keep_texels_inside(reads: TileReads<'_>, start: Vec<f32>) {
        let exposure = 0.01;
        let table = ByteTable::new(exposure);
        let cells = [[0.0f32; 3]];
        let bands = PngBands::new(1, exposure, &[&start], |_| reads, &cells);
        // A texel 0.01 inside its band's upper edge: inside when exact, ambiguous when known
        // only within 0.02 of the exact value.
        let (_, high) = table.band(table.byte(50.0), 1);
        let near = tile(&[50.0, 50.0, high - 0.01, 50.0]);
        assert!(bands
            .check(&reads, &near, &cells, None, true)
            .resend
            .is_none());
        let narrow = [0.001 / STENCIL_SUM];
        assert!(bands
            .check(&reads, &near, &cells, Some(&narrow), true)
            .resend
            .is_none());
        let wide = [0.02];
        assert!(bands
            .check(&reads, &near, &cells, Some(&wide), true)
            .resend
            .is_some());
        // The no-look test counts the margin as drift.
        let slack = bands.tiles[0].watches[0][3];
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
        assert!(bands
            .check(&reads, &hidden, &[], None, true)
            .resend
            .is_some());
    }

    #[test]
    fn a_state_checked_before_needs_no_look_until_the_pixels_or_the_direct_light_change() {
        one_cell_tile(kept_checks_bound_states_met_again);
    }

    fn kept_checks_bound_states_met_again(reads: TileReads<'_>, start: Vec<f32>) {
        let exposure = 0.01;
        let state_a = [[0.0f32; 3]];
        let mut bands = PngBands::new(1, exposure, &[&start], |_| reads, &state_a);
        let slack = bands.tiles[0].watches[0][3];
        // State B moves the cell by more than the slack; its check finds every texel still
        // in its band (the same values: this tile's bounced light is the test's to choose).
        let state_b = [[slack * 2.0; 3]];
        assert!(bands.may_have_left(0, reads.cells, &state_b, None));
        let at_b = bands.check(&reads, &start, &state_b, None, false);
        assert!(at_b.resend.is_none());
        bands.commit(0, at_b);
        assert!(!bands.may_have_left(0, reads.cells, &state_b, None));
        assert!(
            !bands.may_have_left(0, reads.cells, &state_a, None),
            "back in state A, A's own check still bounds the texels"
        );
        // A check after the tile's direct light changed keeps only itself.
        let moved = bands.check(&reads, &start, &state_b, None, true);
        bands.commit(0, moved);
        assert!(bands.may_have_left(0, reads.cells, &state_a, None));
        // New pixels, likewise.
        let far = tile(&[5000.0; 4]);
        let resent = bands.check(&reads, &far, &state_a, None, false);
        assert!(resent.resend.is_some());
        bands.commit(0, resent);
        assert_eq!((bands.tiles[0].kept, bands.tiles[0].watches.len()), (1, 1));
        assert_eq!(bands.tiles[0].watches[0][..3], state_a[0]);
    }
}

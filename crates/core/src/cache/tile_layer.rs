//! One change's deferred tiles held as a single shared layer of the tile store.
//!
//! With bounced light a change gives nearly every lit tile new linear values, though few of
//! them need looking at: the rest keep serving their PNG and get their texels when first
//! read. Made one entry each, those tiles would cost a change an allocation, a closure and
//! a handful of reference counts apiece, at scattered addresses. Instead the change makes
//! one `DeferredLayer` (its version, the state's texels, its tiles), and each of those
//! tiles' store slots points into it (`Slot::Layered`), keeping the served PNG it had: a
//! slot moved onto a newer layer takes its PNG along, so a change re-deferring a tile touches
//! no per-tile object at all. A reader of a layered slot gets a `TileEntry` made once per
//! layer and tile (on first read) and shared by every reader after, so its EXR encodings
//! are made once, as an entry's are.
//!
//! What a layer holds alive: the state's texels (with bounced light, its exact cells and the
//! direct tiles they add to) for as long as one of its tiles was not changed since; at most
//! one layer per tile of the atlas is alive.

use std::sync::{Arc, OnceLock};

use super::tile_entry::{ServedPng, StateTexels, TileEntry};

/// The tiles one change deferred: new linear values at `version`, the state's texels.
pub struct DeferredLayer {
    version: u64,
    texels: StateTexels,
    /// The layer's tiles, ascending.
    tiles: Vec<u32>,
    /// Per tile of `tiles`, its entry, made when first read.
    entries: Vec<OnceLock<Arc<TileEntry>>>,
}

impl std::fmt::Debug for DeferredLayer {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("DeferredLayer")
            .field("version", &self.version)
            .field("tiles", &self.tiles.len())
            .finish()
    }
}

impl DeferredLayer {
    /// Tiles `tiles` (ascending), whose linear values are new at `version` and computed by
    /// `texels` when first read.
    pub fn new(version: u64, texels: StateTexels, tiles: Vec<u32>) -> DeferredLayer {
        debug_assert!(tiles.windows(2).all(|pair| pair[0] < pair[1]));
        let entries = (0..tiles.len()).map(|_| OnceLock::new()).collect();
        DeferredLayer {
            version,
            texels,
            tiles,
            entries,
        }
    }

    /// The version the layer's tiles are new at.
    pub fn version(&self) -> u64 {
        self.version
    }

    /// The layer's tiles, ascending.
    pub fn tiles(&self) -> &[u32] {
        &self.tiles
    }

    /// The entry of the layer's `at`-th tile, serving `png`: made on first call, the same
    /// one after.
    fn entry(&self, at: usize, png: &ServedPng) -> Arc<TileEntry> {
        self.entries[at]
            .get_or_init(|| {
                Arc::new(TileEntry::deferred(
                    self.version,
                    self.texels.clone(),
                    self.tiles[at],
                    png.clone(),
                ))
            })
            .clone()
    }
}

/// One tile's place in the store: an entry of its own, or a tile of a shared layer.
#[derive(Clone, Debug)]
pub(crate) enum Slot {
    /// An entry made for this tile.
    Own(Arc<TileEntry>),
    /// The `at`-th tile of `layer`, serving `png` (what it served before it was deferred).
    Layered {
        layer: Arc<DeferredLayer>,
        at: u32,
        png: ServedPng,
    },
}

impl Slot {
    /// The tile's entry (a layered tile's is made on its first read).
    pub(crate) fn entry(&self) -> Arc<TileEntry> {
        match self {
            Slot::Own(entry) => entry.clone(),
            Slot::Layered { layer, at, png } => layer.entry(*at as usize, png),
        }
    }

    /// What the tile serves as PNG.
    pub(crate) fn served_png(&self) -> ServedPng {
        match self {
            Slot::Own(entry) => entry.served_png(),
            Slot::Layered { png, .. } => png.clone(),
        }
    }

    /// Whether this slot and `other` are tiles of one layer.
    pub(crate) fn same_layer(&self, other: Option<&Slot>) -> bool {
        match (self, other) {
            (Slot::Layered { layer, .. }, Some(Slot::Layered { layer: other, .. })) => {
                Arc::ptr_eq(layer, other)
            }
            _ => false,
        }
    }

    /// The tile as the `at`-th of `layer`, serving on what it served here: taken along
    /// without a copy when it is layered already. Leaves this slot serving nothing (it is
    /// about to be replaced).
    pub(crate) fn onto_layer(&mut self, layer: &Arc<DeferredLayer>, at: u32) -> Slot {
        let png = match self {
            Slot::Own(entry) => entry.served_png(),
            Slot::Layered { png, .. } => std::mem::take(png),
        };
        Slot::Layered {
            layer: layer.clone(),
            at,
            png,
        }
    }
}

//! The versioned store of finished tiles. Every tile is an immutable `TileEntry` behind an
//! `Arc`; a commit swaps all of a change's tiles and bumps the version under one write lock,
//! so a reader's snapshot holds tiles of exactly one state, never a mix, and versions only
//! grow. A bounded log of which tiles each version changed answers "what changed since V".
//!
//! A tile has two versions: `version`, when its linear values last changed (the EXR's ETag),
//! and `png_version`, when its PNG at the default exposure last changed. Bounced light moves
//! almost every texel a little on every change, mostly below one 8-bit step: the live
//! session re-sends a tile's PNG only when a texel would leave the tolerance band around it
//! (`live::png_band`), so a thin client that follows `png_tiles` fetches only tiles that look
//! different. Such a tile's exact texels are computed when first read (`TileEntry::deferred`).

use std::collections::VecDeque;
use std::sync::{Arc, OnceLock, RwLock};

use bytes::Bytes;

/// Computes a tile's RGBA when it is first needed (a tile whose PNG did not have to be
/// looked at when its light changed).
pub type DeferredRgba = Box<dyn Fn() -> Vec<f32> + Send + Sync>;

/// A tile's served PNG: its bytes, the 8-bit RGBA they hold, and the version they are new at.
#[derive(Clone, Debug, Default)]
pub struct ServedPng {
    /// The PNG file's bytes.
    pub png: Bytes,
    /// The 8-bit RGBA those bytes hold (empty for a tile made by `TileEntry::new`).
    pub pixels: Arc<Vec<u8>>,
    /// The store version at which these bytes are new (the PNG ETag).
    pub version: u64,
}

/// One tile of the current light map: RGBA f32 texels and its encodings.
pub struct TileEntry {
    /// The version at which this tile's linear values last changed (the EXR ETag).
    pub version: u64,
    /// The version at which its default-exposure PNG bytes last changed (the PNG ETag).
    pub png_version: u64,
    /// The texels, exact for the state at `version`: given, or computed on first read.
    rgba: OnceLock<Vec<f32>>,
    deferred: Option<DeferredRgba>,
    /// PNG at the store's default exposure: the tile's served PNG (see `live::png_band`).
    pub png: Bytes,
    /// The 8-bit RGBA that PNG holds (empty for a tile made by `new`).
    pub png_pixels: Arc<Vec<u8>>,
    /// EXR f32 and f16, encoded on first request.
    pub exr: OnceLock<Vec<u8>>,
    /// The tile as a half-float (f16) EXR, encoded on first request.
    pub exr_half: OnceLock<Vec<u8>>,
}

impl std::fmt::Debug for TileEntry {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("TileEntry")
            .field("version", &self.version)
            .field("png_version", &self.png_version)
            .field("rgba_ready", &self.rgba.get().is_some())
            .field("png_bytes", &self.png.len())
            .finish()
    }
}

impl TileEntry {
    /// A tile whose linear values are new at `version`; its PNG is new too unless it equals
    /// `previous`'s bytes, in which case it keeps `previous`'s PNG version.
    pub fn new(
        version: u64,
        rgba: Vec<f32>,
        png: Vec<u8>,
        previous: Option<&TileEntry>,
    ) -> TileEntry {
        let png_version = match previous {
            Some(old) if old.png == png => old.png_version,
            _ => version,
        };
        let served = ServedPng {
            png: Bytes::from(png),
            pixels: Arc::default(),
            version: png_version,
        };
        TileEntry::with_png(version, rgba, served)
    }

    /// A tile whose linear values are new at `version`, serving `png`.
    pub fn with_png(version: u64, rgba: Vec<f32>, png: ServedPng) -> TileEntry {
        TileEntry {
            version,
            png_version: png.version,
            rgba: OnceLock::from(rgba),
            deferred: None,
            png: png.png,
            png_pixels: png.pixels,
            exr: OnceLock::new(),
            exr_half: OnceLock::new(),
        }
    }

    /// A tile whose linear values are new at `version` and computed by `rgba` when first
    /// read; it still serves `png`.
    pub fn deferred(version: u64, rgba: DeferredRgba, png: ServedPng) -> TileEntry {
        TileEntry {
            version,
            png_version: png.version,
            rgba: OnceLock::new(),
            deferred: Some(rgba),
            png: png.png,
            png_pixels: png.pixels,
            exr: OnceLock::new(),
            exr_half: OnceLock::new(),
        }
    }

    /// The tile's RGBA at `version` (computed now if it was deferred).
    pub fn rgba(&self) -> &[f32] {
        self.rgba.get_or_init(|| match &self.deferred {
            Some(compute) => compute(),
            None => Vec::new(),
        })
    }

    /// What this tile serves as PNG, to be served on by a newer entry.
    pub fn served_png(&self) -> ServedPng {
        ServedPng {
            png: self.png.clone(),
            pixels: self.png_pixels.clone(),
            version: self.png_version,
        }
    }

    /// Whether the texels are computed (false: deferred and not read yet).
    pub fn rgba_ready(&self) -> bool {
        self.rgba.get().is_some()
    }
}

/// All tiles at one version.
#[derive(Clone, Debug)]
pub struct Snapshot {
    /// The store version every tile is at.
    pub version: u64,
    /// Every tile of the atlas, in tile order.
    pub tiles: Vec<Arc<TileEntry>>,
}

/// Versions kept in the change log; older `since` values get every tile.
pub const CHANGE_LOG_CAPACITY: usize = 4096;

#[derive(Debug)]
struct Inner {
    version: u64,
    tiles: Vec<Arc<TileEntry>>,
    /// What each version changed, oldest first.
    log: VecDeque<LogEntry>,
}

/// One version's entry in the change log.
#[derive(Debug)]
struct LogEntry {
    version: u64,
    /// Tiles whose linear values it changed.
    tiles: Vec<u32>,
    /// Tiles whose default-exposure PNG it changed.
    png_tiles: Vec<u32>,
}

/// The versioned store of a live session's tiles: a commit swaps a change's tiles and bumps
/// the version at once, so a snapshot never mixes two versions (module doc).
#[derive(Debug)]
pub struct TileStore {
    inner: RwLock<Inner>,
}

/// What changed after some version.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Changes {
    /// The store's version now, the one these changes lead up to.
    pub version: u64,
    /// The tiles whose linear values changed, sorted and unique (all on a complete reload).
    pub tiles: Vec<u32>,
    /// The tiles whose default-exposure PNG changed (a subset of `tiles`).
    pub png_tiles: Vec<u32>,
    /// True when the asked version was too old for the log and every tile is listed.
    pub complete_reload: bool,
}

impl TileStore {
    /// A store of `tiles` (in tile order) at version 0.
    pub fn new(tiles: Vec<TileEntry>) -> TileStore {
        TileStore::starting_at(0, tiles)
    }

    /// A store whose first version is `version` (a session resumed from a saved state).
    pub fn starting_at(version: u64, tiles: Vec<TileEntry>) -> TileStore {
        TileStore {
            inner: RwLock::new(Inner {
                version,
                tiles: tiles.into_iter().map(Arc::new).collect(),
                log: VecDeque::new(),
            }),
        }
    }

    fn read(&self) -> std::sync::RwLockReadGuard<'_, Inner> {
        // A panic while holding the lock cannot leave a half-made commit (commit only swaps
        // prepared Arcs), so a poisoned lock still holds a consistent state.
        self.inner
            .read()
            .unwrap_or_else(|poisoned| poisoned.into_inner())
    }

    /// The current version: the last commit's, or the first version before any commit.
    pub fn version(&self) -> u64 {
        self.read().version
    }

    /// How many tiles the store holds: the atlas's tile count.
    pub fn tile_count(&self) -> usize {
        self.read().tiles.len()
    }

    /// Every tile at the current version, read under one lock: never a mix of versions.
    pub fn snapshot(&self) -> Snapshot {
        let inner = self.read();
        Snapshot {
            version: inner.version,
            tiles: inner.tiles.clone(),
        }
    }

    /// One tile and the store version it was read at.
    pub fn tile(&self, tile: usize) -> Option<(u64, Arc<TileEntry>)> {
        let inner = self.read();
        inner
            .tiles
            .get(tile)
            .map(|entry| (inner.version, entry.clone()))
    }

    /// Makes a new version from `updates` (tile index, entry made for `next_version()`);
    /// returns the tiles whose PNG it changed, in the order given.
    pub fn commit(&self, version: u64, updates: Vec<(u32, TileEntry)>) -> Vec<u32> {
        let prepared: Vec<(u32, Arc<TileEntry>)> =
            updates.into_iter().map(|(t, e)| (t, Arc::new(e))).collect();
        let mut inner = self
            .inner
            .write()
            .unwrap_or_else(|poisoned| poisoned.into_inner());
        debug_assert!(version > inner.version);
        let changed: Vec<u32> = prepared.iter().map(|(t, _)| *t).collect();
        let png_changed: Vec<u32> = prepared
            .iter()
            .filter(|(_, e)| e.png_version == version)
            .map(|(t, _)| *t)
            .collect();
        // The entries replaced are dropped after the lock is released: readers need not
        // wait for their texels and encodings to be freed.
        let mut replaced = Vec::with_capacity(prepared.len());
        for (tile, entry) in prepared {
            replaced.push(std::mem::replace(&mut inner.tiles[tile as usize], entry));
        }
        inner.version = version;
        inner.log.push_back(LogEntry {
            version,
            tiles: changed,
            png_tiles: png_changed.clone(),
        });
        while inner.log.len() > CHANGE_LOG_CAPACITY {
            inner.log.pop_front();
        }
        drop(inner);
        drop(replaced);
        png_changed
    }

    /// Tiles changed after `since` (sorted, unique); every tile if the log no longer reaches back.
    pub fn changes_since(&self, since: u64) -> Changes {
        self.read().changes_since(since)
    }
}

impl Inner {
    fn changes_since(&self, since: u64) -> Changes {
        let oldest_known = self
            .log
            .front()
            .map(|entry| entry.version - 1)
            .unwrap_or(self.version);
        if since < oldest_known || since > self.version {
            let every: Vec<u32> = (0..self.tiles.len() as u32).collect();
            return Changes {
                version: self.version,
                tiles: every.clone(),
                png_tiles: every,
                complete_reload: true,
            };
        }
        let gather = |pick: fn(&LogEntry) -> &Vec<u32>| {
            let mut tiles: Vec<u32> = self
                .log
                .iter()
                .filter(|entry| entry.version > since)
                .flat_map(|entry| pick(entry).iter().copied())
                .collect();
            tiles.sort_unstable();
            tiles.dedup();
            tiles
        };
        Changes {
            version: self.version,
            tiles: gather(|entry| &entry.tiles),
            png_tiles: gather(|entry| &entry.png_tiles),
            complete_reload: false,
        }
    }
}

/// The tiles whose PNG changed after some version, with their entries, read under one lock.
#[derive(Clone, Debug)]
pub struct PngChanges {
    /// The store version the tiles were read at.
    pub version: u64,
    /// (tile, entry), ascending by tile.
    pub tiles: Vec<(u32, Arc<TileEntry>)>,
    /// True when the asked version was too old for the log and every tile is given.
    pub complete_reload: bool,
}

impl TileStore {
    /// Every tile whose PNG changed after `since`, with its entry, all at one version.
    pub fn png_changes_since(&self, since: u64) -> PngChanges {
        let inner = self.read();
        let changes = inner.changes_since(since);
        PngChanges {
            version: inner.version,
            tiles: changes
                .png_tiles
                .iter()
                .map(|&tile| (tile, inner.tiles[tile as usize].clone()))
                .collect(),
            complete_reload: changes.complete_reload,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn entry(version: u64, value: f32) -> TileEntry {
        TileEntry::new(version, vec![value; 4], Vec::new(), None)
    }

    #[test]
    fn a_tile_whose_png_is_unchanged_keeps_its_png_version() {
        let first = TileEntry::new(1, vec![1.0; 4], vec![1, 2, 3], None);
        let same_look = TileEntry::new(2, vec![1.001; 4], vec![1, 2, 3], Some(&first));
        let new_look = TileEntry::new(3, vec![2.0; 4], vec![9], Some(&same_look));
        assert_eq!((same_look.version, same_look.png_version), (2, 1));
        assert_eq!((new_look.version, new_look.png_version), (3, 3));
        let store = TileStore::new(vec![entry(0, 0.0), entry(0, 0.0)]);
        let first_png = TileEntry::new(
            1,
            vec![1.0; 4],
            vec![5],
            store.tile(0).map(|t| t.1).as_deref(),
        );
        store.commit(1, vec![(0, first_png)]);
        let previous = store.tile(0).map(|t| t.1);
        store.commit(
            2,
            vec![(
                0,
                TileEntry::new(2, vec![1.5; 4], vec![5], previous.as_deref()),
            )],
        );
        let changes = store.changes_since(0);
        assert_eq!(
            (changes.tiles.clone(), changes.png_tiles.clone()),
            (vec![0], vec![0])
        );
        let changes = store.changes_since(1);
        assert_eq!(changes.tiles, vec![0]);
        assert!(
            changes.png_tiles.is_empty(),
            "the PNG did not change at version 2"
        );
    }

    #[test]
    fn commits_are_atomic_and_logged() {
        let store = TileStore::new(vec![entry(0, 0.0), entry(0, 0.0), entry(0, 0.0)]);
        store.commit(1, vec![(0, entry(1, 1.0)), (2, entry(1, 1.0))]);
        store.commit(2, vec![(1, entry(2, 2.0))]);
        let snapshot = store.snapshot();
        assert_eq!(snapshot.version, 2);
        assert_eq!(
            snapshot.tiles.iter().map(|t| t.version).collect::<Vec<_>>(),
            vec![1, 2, 1]
        );
        assert_eq!(store.changes_since(0).tiles, vec![0, 1, 2]);
        assert_eq!(store.changes_since(1).tiles, vec![1]);
        assert!(store.changes_since(2).tiles.is_empty());
        assert!(
            store.changes_since(7).complete_reload,
            "a version from the future is answered with everything"
        );
    }

    #[test]
    fn too_old_a_version_gets_every_tile() {
        let store = TileStore::new(vec![entry(0, 0.0), entry(0, 0.0)]);
        for version in 1..=(CHANGE_LOG_CAPACITY as u64 + 5) {
            store.commit(version, vec![(0, entry(version, 1.0))]);
        }
        let changes = store.changes_since(1);
        assert!(changes.complete_reload);
        assert_eq!(changes.tiles, vec![0, 1]);
        assert!(
            !store
                .changes_since(CHANGE_LOG_CAPACITY as u64)
                .complete_reload
        );
    }
}

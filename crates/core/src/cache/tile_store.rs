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
//! different. Such a tile's exact texels are computed when first read: a change's deferred
//! tiles are one shared layer (`tile_layer`), committed with its entries in the same step.

use std::collections::VecDeque;
use std::sync::{Arc, RwLock};

pub use super::tile_entry::{ServedPng, StateTexels, TileEntry};
use super::tile_layer::{DeferredLayer, Slot};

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
    tiles: Vec<Slot>,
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
                tiles: tiles
                    .into_iter()
                    .map(|entry| Slot::Own(Arc::new(entry)))
                    .collect(),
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
        let (version, slots) = {
            let inner = self.read();
            (inner.version, inner.tiles.clone())
        };
        // A layered tile's entry is made on its first read: outside the lock.
        Snapshot {
            version,
            tiles: slots.iter().map(Slot::entry).collect(),
        }
    }

    /// One tile and the store version it was read at.
    pub fn tile(&self, tile: usize) -> Option<(u64, Arc<TileEntry>)> {
        let (version, slot) = {
            let inner = self.read();
            (inner.version, inner.tiles.get(tile)?.clone())
        };
        Some((version, slot.entry()))
    }

    /// What tile `tile` serves as PNG now (the default when there is no such tile).
    pub fn served_png(&self, tile: usize) -> ServedPng {
        self.read()
            .tiles
            .get(tile)
            .map(Slot::served_png)
            .unwrap_or_default()
    }

    /// Makes a new version from `updates` (tile index, entry made for `next_version()`);
    /// returns the tiles whose PNG it changed, in the order given.
    pub fn commit(&self, version: u64, updates: Vec<(u32, TileEntry)>) -> Vec<u32> {
        self.commit_layered(version, updates, None)
    }

    /// `commit`, with `layer`'s tiles (none of them in `updates`) new at `version` too, each
    /// serving on the PNG it served.
    pub fn commit_layered(
        &self,
        version: u64,
        updates: Vec<(u32, TileEntry)>,
        layer: Option<DeferredLayer>,
    ) -> Vec<u32> {
        let prepared: Vec<(u32, Arc<TileEntry>)> =
            updates.into_iter().map(|(t, e)| (t, Arc::new(e))).collect();
        let layer = layer.map(Arc::new);
        let layered = layer.as_ref().map_or(&[][..], |l| l.tiles());
        debug_assert!(layer.as_ref().is_none_or(|l| l.version() == version));
        let mut changed: Vec<u32> = prepared.iter().map(|(t, _)| *t).collect();
        changed.extend_from_slice(layered);
        let png_changed: Vec<u32> = prepared
            .iter()
            .filter(|(_, e)| e.png_version == version)
            .map(|(t, _)| *t)
            .collect();
        let mut inner = self
            .inner
            .write()
            .unwrap_or_else(|poisoned| poisoned.into_inner());
        debug_assert!(version > inner.version);
        // The slots replaced are dropped after the lock is released: readers need not wait
        // for their texels and encodings to be freed.
        let mut replaced = Vec::with_capacity(prepared.len() + 4);
        for (tile, entry) in prepared {
            let slot = Slot::Own(entry);
            replaced.push(std::mem::replace(&mut inner.tiles[tile as usize], slot));
        }
        if let Some(layer) = &layer {
            for (at, &tile) in layered.iter().enumerate() {
                let place = &mut inner.tiles[tile as usize];
                let slot = place.onto_layer(layer, at as u32);
                let old = std::mem::replace(place, slot);
                // Of an older layer's slots one is kept (with it the layer, should this
                // commit take its last tile); the others only let go of it here.
                if !old.same_layer(replaced.last()) {
                    replaced.push(old);
                }
            }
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
        // With a layer, what they free (texels, an older layer's state) is freed on rayon's
        // pool, off the writer's path.
        if layer.is_some() {
            rayon::spawn(move || drop(replaced));
        }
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
        let (version, changes, slots) = {
            let inner = self.read();
            let changes = inner.changes_since(since);
            let slots: Vec<(u32, Slot)> = changes
                .png_tiles
                .iter()
                .map(|&tile| (tile, inner.tiles[tile as usize].clone()))
                .collect();
            (inner.version, changes, slots)
        };
        // Layered tiles' entries are made outside the lock, as in `snapshot`.
        PngChanges {
            version,
            tiles: slots
                .iter()
                .map(|(tile, slot)| (*tile, slot.entry()))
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

    /// Texels of a state whose tile t holds t + version / 10 in every channel.
    fn texels_at(version: u64) -> StateTexels {
        Arc::new(move |tile| vec![tile as f32 + version as f32 / 10.0; 4])
    }

    #[test]
    fn a_layers_tiles_read_as_separate_deferred_entries_would() {
        let png = |byte: u8| TileEntry::new(0, vec![0.0; 4], vec![byte], None);
        let store = TileStore::new(vec![png(7), png(8), png(9)]);
        let layer = DeferredLayer::new(1, texels_at(1), vec![1, 2]);
        let new_look = TileEntry::new(1, vec![5.0; 4], vec![6], None);
        assert_eq!(
            store.commit_layered(1, vec![(0, new_look)], Some(layer)),
            vec![0]
        );
        let snapshot = store.snapshot();
        for tile in [1u32, 2] {
            let layered = &snapshot.tiles[tile as usize];
            let own = TileEntry::deferred(1, texels_at(1), tile, png(7 + tile as u8).served_png());
            assert!(!layered.rgba_ready(), "computed only when read");
            assert_eq!(layered.rgba(), own.rgba());
            assert_eq!(
                (layered.version, layered.png_version, &layered.png),
                (own.version, own.png_version, &own.png)
            );
            // Every reader gets the one entry made for the tile (its EXR is made once).
            let again = store.tile(tile as usize).map(|(_, entry)| entry);
            assert!(again.is_some_and(|entry| Arc::ptr_eq(&entry, layered)));
        }
        assert_eq!(store.changes_since(0).tiles, vec![0, 1, 2]);
        assert_eq!(store.changes_since(0).png_tiles, vec![0]);
        // Deferred again, a layered tile takes its PNG along; the one re-sent serves its own.
        let layer = DeferredLayer::new(2, texels_at(2), vec![0, 1]);
        assert!(store.commit_layered(2, Vec::new(), Some(layer)).is_empty());
        let snapshot = store.snapshot();
        let served: Vec<(u64, u64, Vec<u8>)> = snapshot
            .tiles
            .iter()
            .map(|t| (t.version, t.png_version, t.png.to_vec()))
            .collect();
        assert_eq!(
            served,
            vec![(2, 1, vec![6]), (2, 0, vec![8]), (1, 0, vec![9])]
        );
        assert_eq!(snapshot.tiles[1].rgba(), texels_at(2)(1));
        assert_eq!(store.served_png(2).png.to_vec(), vec![9]);
        assert_eq!(store.changes_since(1).tiles, vec![0, 1]);
        assert_eq!(store.png_changes_since(0).tiles.len(), 1);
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

//! The live relighting session: one bake, its tile index and model, the current lighting
//! state with its term weights, and the versioned store of finished tiles.
//!
//! Writers are serialised by one mutex around (state, weights). `apply` validates every
//! change before anything moves (a refused batch changes nothing), computes the new weights,
//! the dirty tiles (`cache::dirty_tiles`), recomposites and PNG-encodes them in parallel with
//! rayon, and commits them to the `TileStore` as one new version, so a reader sees either the
//! old tiles or the new ones and never a version older than one it has seen. A change that
//! leaves the state as it was dirties nothing and keeps the version; every other change gets
//! a new version (even one that dirties no tile, such as dimming a light that is off), so a
//! version always names exactly one state.
//!
//! With a `StateFile` (`Session::open`), every new state is written to disk before it is
//! committed, and a restart resumes at the saved state and version (`persist`). Every start
//! draws a new `epoch`, which prefixes the content tags (ETags) of what it serves: a tag never
//! names other bytes than it named before a restart, even where recompositing from scratch
//! rounds differently from the incremental path.
//!
//! The published state and the tile store move together: tiles are committed while the
//! published state's write lock is held, so a reader that saw a tile at version V never reads
//! a state older than V afterwards.
//!
//! Readers never composite: tiles come from the store, whole-atlas EXR/PNG are assembled from
//! one store snapshot and cached per content version (the newest tile version in it).
//! `apply` is CPU-bound and blocking: async callers run it on `spawn_blocking`.

use std::collections::HashMap;
use std::sync::{Arc, Mutex, RwLock};
use std::time::Instant;

use bytes::Bytes;
use rayon::prelude::*;
use thiserror::Error;
use tokio::sync::broadcast;

use super::bounced::LiveBounce;
use super::persist::{PersistError, Restored, StateFile};
use crate::bake::Bake;
use crate::cache::tile_store::Changes;
use crate::cache::{
    dirty_tiles, term_weights, Model, TermWeights, TileEntry, TileIndex, TileStore,
};
use crate::compose;
use crate::encode::{self, EncodeError, Exposure};
use crate::state::{self, Change, LightingState, StateError};

/// One change addressed by the light's or object's glTF node name.
#[derive(Clone, Debug, PartialEq)]
pub struct NamedChange {
    pub name: String,
    pub change: Change,
}

impl NamedChange {
    pub fn new(name: impl Into<String>, change: Change) -> NamedChange {
        NamedChange {
            name: name.into(),
            change,
        }
    }
}

/// A lighting state and the version that names it.
#[derive(Clone, Debug, PartialEq)]
pub struct VersionedState {
    pub version: u64,
    pub state: LightingState,
}

/// What one committed change did: broadcast to the change feed, one per version.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ChangeEvent {
    pub version: u64,
    /// Tile numbers (`AtlasSpec::tile_at`) whose linear values changed, ascending.
    pub tiles: Vec<u32>,
    /// Those of them whose default-exposure PNG changed, ascending.
    pub png_tiles: Vec<u32>,
}

/// The answer to `apply`.
#[derive(Clone, Debug)]
pub struct Applied {
    /// The version the session is at after the change (unchanged if nothing changed).
    pub version: u64,
    /// Whether the state changed (false: nothing to do, the version is the old one).
    pub changed: bool,
    /// Tile numbers recomposited (their linear values changed), ascending.
    pub dirty_tiles: Vec<u32>,
    /// Those of them whose default-exposure PNG changed, ascending.
    pub png_tiles: Vec<u32>,
    /// Weights, dirty set, recomposite, encode and commit, in milliseconds.
    pub recomposite_ms: f64,
    /// The state at `version`.
    pub state: Arc<VersionedState>,
}

#[derive(Debug, Error)]
pub enum SessionError {
    #[error(transparent)]
    State(#[from] StateError),
    #[error("exposure {0} must be a finite number greater than 0")]
    BadExposure(f32),
    #[error("encoding {what}")]
    Encode { what: String, source: EncodeError },
    #[error(transparent)]
    Persist(#[from] PersistError),
}

/// Where a session's state comes from and is saved to.
#[derive(Clone, Debug)]
pub enum Persistence {
    /// Start from the scene's authored state; nothing is saved.
    None,
    /// Resume from this file (or start from the authored state where there is none) and save
    /// every change to it; with `reset`, start from the authored state whatever it holds.
    File { file: StateFile, reset: bool },
}

/// A whole-atlas encoding a client can ask for.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum AtlasFormat {
    Exr {
        half: bool,
    },
    /// PNG at an exposure, kept as its bit pattern so the format can be a map key.
    Png {
        exposure_bits: u32,
    },
}

impl AtlasFormat {
    pub fn png(exposure: f32) -> AtlasFormat {
        AtlasFormat::Png {
            exposure_bits: exposure.to_bits(),
        }
    }
}

/// Encoded bytes read at one store version.
#[derive(Clone, Debug)]
pub struct Encoded {
    /// The store version when the bytes were taken.
    pub version: u64,
    /// The version at which this content last changed (a tile's own version; for the whole
    /// atlas, the newest tile version in the snapshot). Used as the ETag.
    pub content_version: u64,
    pub bytes: Bytes,
}

/// Whole-atlas encodings kept at most this many formats at a time (PNG exposures vary).
const ATLAS_CACHE_FORMATS: usize = 8;

struct Writer {
    state: LightingState,
    weights: TermWeights,
    /// The current bounced light, when the bake has any.
    bounce: Option<LiveBounce>,
}

pub struct Session {
    bake: Bake,
    index: TileIndex,
    model: Model,
    /// The current state and weights; held for the whole of an `apply`, so writers queue.
    writer: Mutex<Writer>,
    /// The newest committed state, for readers (never held while compositing).
    published: RwLock<Arc<VersionedState>>,
    tiles: TileStore,
    default_exposure: f32,
    atlas_cache: Mutex<HashMap<AtlasFormat, Encoded>>,
    events: broadcast::Sender<ChangeEvent>,
    /// Drawn anew at every start: the prefix of every content tag served.
    epoch: String,
    state_file: Option<StateFile>,
}

/// Change events a slow subscriber may fall behind by before it is told to reload.
const EVENT_BUFFER: usize = 256;

impl Session {
    /// Composes and encodes every tile of the initial state (all lights on as authored, all
    /// objects visible). The PNG exposure defaults to `encode::auto_exposure` of that atlas.
    pub fn new(bake: Bake, model: Model, exposure: Option<f32>) -> Result<Session, SessionError> {
        Session::open(bake, model, exposure, Persistence::None).map(|(session, _)| session)
    }

    /// `new`, resuming from and saving to `persistence`; also says what was restored.
    pub fn open(
        bake: Bake,
        model: Model,
        exposure: Option<f32>,
        persistence: Persistence,
    ) -> Result<(Session, Option<Restored>), SessionError> {
        let authored = LightingState::initial(bake.lights.len(), bake.objects.len());
        let (state_file, restored, reset) = match persistence {
            Persistence::None => (None, None, false),
            Persistence::File { file, reset } => {
                let restored = match file.read(&bake) {
                    Ok(restored) => restored,
                    // Discarding a state that cannot be read is what --reset-state asks for.
                    Err(error) if reset => {
                        tracing::warn!("{error}: starting from the scene's state");
                        None
                    }
                    Err(error) => return Err(error.into()),
                };
                (Some(file), restored, reset)
            }
        };
        let (version, state) = match &restored {
            // Versions keep counting after a reset or a new bake, so that none is ever reused
            // for another state or another light map.
            Some(r) if reset => (r.version + 1, authored),
            Some(r) if r.other_bake => (r.version + 1, r.state.clone()),
            // The same bake and state: the version still names it.
            Some(r) => (r.version, r.state.clone()),
            None => (0, authored),
        };
        let session = Session::build(bake, model, exposure, version, state, state_file)?;
        if let Some(file) = &session.state_file {
            // Written at once: a state file that cannot be written fails the start, not the
            // first change.
            file.write(&session.bake, version, &session.current().state)?;
        }
        Ok((session, restored))
    }

    fn build(
        bake: Bake,
        model: Model,
        exposure: Option<f32>,
        version: u64,
        state: LightingState,
        state_file: Option<StateFile>,
    ) -> Result<Session, SessionError> {
        let index = TileIndex::new(&bake);
        let weights = term_weights(&bake, &state, model);
        let tile_count = bake.atlas.tile_count() as u32;
        let tiles_rgba: Vec<Vec<f32>> = (0..tile_count)
            .into_par_iter()
            .map(|tile| compose::compose_tile_vec(&bake, &index, &weights, &state.visible, tile))
            .collect();
        let bounce = LiveBounce::new(&bake, &tiles_rgba, &state.visible);
        let tiles_rgba: Vec<Vec<f32>> = match &bounce {
            Some(live) => (0..tile_count)
                .into_par_iter()
                .map(|tile| live.tile(&bake, tile, Some(&tiles_rgba[tile as usize]), None))
                .collect(),
            None => tiles_rgba,
        };
        let default_exposure = match exposure {
            Some(e) => validate_exposure(e)?,
            None => encode::auto_exposure(&compose::assemble(bake.atlas, &tiles_rgba).rgba),
        };
        let size = bake.atlas.tile_size;
        let entries: Vec<TileEntry> = tiles_rgba
            .into_par_iter()
            .enumerate()
            .map(|(tile, rgba)| {
                let png = tile_png(size, &rgba, default_exposure, || format!("tile {tile}"))?;
                Ok(TileEntry::new(version, rgba, png, None))
            })
            .collect::<Result<_, SessionError>>()?;
        let (events, _) = broadcast::channel(EVENT_BUFFER);
        let epoch = new_epoch(&bake);
        Ok(Session {
            published: RwLock::new(Arc::new(VersionedState {
                version,
                state: state.clone(),
            })),
            writer: Mutex::new(Writer {
                state,
                weights,
                bounce,
            }),
            tiles: TileStore::starting_at(version, entries),
            bake,
            index,
            model,
            default_exposure,
            atlas_cache: Mutex::new(HashMap::new()),
            events,
            epoch,
            state_file,
        })
    }

    /// This start's epoch: a content tag is `EPOCH-VERSION`.
    pub fn epoch(&self) -> &str {
        &self.epoch
    }

    /// The tag naming content that last changed at `content_version`, unique across restarts.
    pub fn content_tag(&self, content_version: u64) -> String {
        format!("{}-{content_version}", self.epoch)
    }

    /// The file the state is saved to, if any.
    pub fn state_file(&self) -> Option<&StateFile> {
        self.state_file.as_ref()
    }

    pub fn bake(&self) -> &Bake {
        &self.bake
    }

    pub fn index(&self) -> &TileIndex {
        &self.index
    }

    pub fn model(&self) -> Model {
        self.model
    }

    pub fn tiles(&self) -> &TileStore {
        &self.tiles
    }

    /// The exposure tile PNGs are encoded at, and whole-atlas PNGs default to.
    pub fn default_exposure(&self) -> f32 {
        self.default_exposure
    }

    /// The newest committed state and its version.
    pub fn current(&self) -> Arc<VersionedState> {
        self.published
            .read()
            .unwrap_or_else(|poisoned| poisoned.into_inner())
            .clone()
    }

    /// Change events from now on, one per new version.
    pub fn subscribe(&self) -> broadcast::Receiver<ChangeEvent> {
        self.events.subscribe()
    }

    /// Tiles changed after `since` (every tile if the log does not reach back that far).
    pub fn changes_since(&self, since: u64) -> Changes {
        self.tiles.changes_since(since)
    }

    /// Applies a batch of changes as one step: all or nothing.
    pub fn apply(&self, changes: &[NamedChange]) -> Result<Applied, SessionError> {
        let mut writer = self
            .writer
            .lock()
            .unwrap_or_else(|poisoned| poisoned.into_inner());
        let mut next = writer.state.clone();
        for named in changes {
            let change = match named.change {
                // + 0.0 turns −0 into +0, so equal intensities compare equal bit for bit.
                Change::LightIntensity(rgb) => {
                    Change::LightIntensity(state::validate_intensity(rgb)?.map(|c| c + 0.0))
                }
                other => other,
            };
            let target = state::resolve(&self.bake, &named.name, change)?;
            state::apply(&mut next, target, change);
        }
        let started = Instant::now();
        if next == writer.state {
            return Ok(Applied {
                version: self.tiles.version(),
                changed: false,
                dirty_tiles: Vec::new(),
                png_tiles: Vec::new(),
                recomposite_ms: started.elapsed().as_secs_f64() * 1e3,
                state: self.current(),
            });
        }
        let weights = term_weights(&self.bake, &next, self.model);
        let direct_dirty = dirty_tiles(
            &self.index,
            &writer.weights,
            &weights,
            &writer.state.visible,
            &next.visible,
        );
        let new_direct: Vec<(u32, Vec<f32>)> = direct_dirty
            .par_iter()
            .map(|&tile| {
                let rgba = compose::compose_tile_vec(
                    &self.bake,
                    &self.index,
                    &weights,
                    &next.visible,
                    tile,
                );
                (tile, rgba)
            })
            .collect();
        // Bounced light moves wherever the direct light or the visibility moved it.
        let plan = writer
            .bounce
            .as_ref()
            .map(|live| live.plan(&self.bake, &new_direct, &next.visible));
        let mut dirty = direct_dirty;
        if let Some(plan) = &plan {
            dirty.extend_from_slice(&plan.dirty_tiles);
            dirty.sort_unstable();
            dirty.dedup();
        }
        let version = self.tiles.version() + 1;
        let size = self.bake.atlas.tile_size;
        let updates: Vec<(u32, TileEntry)> = dirty
            .par_iter()
            .map(|&tile| {
                let direct = new_direct
                    .binary_search_by_key(&tile, |(t, _)| *t)
                    .ok()
                    .map(|i| new_direct[i].1.as_slice());
                let rgba = match &writer.bounce {
                    Some(live) => live.tile(&self.bake, tile, direct, plan.as_ref()),
                    // Without bounced light every dirty tile was recomposited above.
                    None => direct.map(<[f32]>::to_vec).unwrap_or_else(|| {
                        compose::compose_tile_vec(
                            &self.bake,
                            &self.index,
                            &weights,
                            &next.visible,
                            tile,
                        )
                    }),
                };
                let png = tile_png(size, &rgba, self.default_exposure, || {
                    format!("tile {:?}", self.bake.atlas.tile_coords(tile))
                })?;
                let previous = self.tiles.tile(tile as usize).map(|(_, entry)| entry);
                Ok((
                    tile,
                    TileEntry::new(version, rgba, png, previous.as_deref()),
                ))
            })
            .collect::<Result<_, SessionError>>()?;
        // On disk before anyone can see it: a change that was answered survives a kill.
        if let Some(file) = &self.state_file {
            file.write(&self.bake, version, &next)?;
        }
        let published = Arc::new(VersionedState {
            version,
            state: next.clone(),
        });
        let png_tiles = {
            // Tiles and state in one step: a reader of the state waits for the tiles.
            let mut current = self
                .published
                .write()
                .unwrap_or_else(|poisoned| poisoned.into_inner());
            let png_tiles = self.tiles.commit(version, updates);
            *current = published.clone();
            png_tiles
        };
        let mut bounce = writer.bounce.take();
        if let (Some(live), Some(plan)) = (bounce.as_mut(), plan) {
            live.commit(&self.bake, plan, &new_direct);
        }
        *writer = Writer {
            state: next,
            weights,
            bounce,
        };
        let recomposite_ms = started.elapsed().as_secs_f64() * 1e3;
        // Sent under the writer lock, so events leave in version order. No subscriber: fine.
        let _ = self.events.send(ChangeEvent {
            version,
            tiles: dirty.clone(),
            png_tiles: png_tiles.clone(),
        });
        Ok(Applied {
            version,
            changed: true,
            dirty_tiles: dirty,
            png_tiles,
            recomposite_ms,
            state: published,
        })
    }

    /// A tile's PNG: the cached encoding at the default exposure, or encoded now at another.
    pub fn tile_png(
        &self,
        tile: u32,
        exposure: Option<f32>,
    ) -> Result<Option<Encoded>, SessionError> {
        let exposure = exposure.map(validate_exposure).transpose()?;
        let Some((version, entry)) = self.tiles.tile(tile as usize) else {
            return Ok(None);
        };
        // At the default exposure the ETag is the PNG's own version (it changes only when
        // the bytes do); at another exposure, the tile's linear version.
        let (bytes, content_version) = match exposure {
            Some(e) if e.to_bits() != self.default_exposure.to_bits() => {
                let size = self.bake.atlas.tile_size;
                (
                    Bytes::from(tile_png(size, &entry.rgba, e, || format!("tile {tile}"))?),
                    entry.version,
                )
            }
            _ => (Bytes::copy_from_slice(&entry.png), entry.png_version),
        };
        Ok(Some(Encoded {
            version,
            content_version,
            bytes,
        }))
    }

    /// A tile's EXR (f32, or f16 if `half`), encoded on its first request and kept.
    pub fn tile_exr(&self, tile: u32, half: bool) -> Result<Option<Encoded>, SessionError> {
        let Some((version, entry)) = self.tiles.tile(tile as usize) else {
            return Ok(None);
        };
        let cell = if half { &entry.exr_half } else { &entry.exr };
        let bytes = match cell.get() {
            Some(bytes) => bytes,
            None => {
                let size = self.bake.atlas.tile_size;
                let exr = encode::encode_exr(size, size, &entry.rgba, half).map_err(|source| {
                    SessionError::Encode {
                        what: format!("tile {tile} as EXR"),
                        source,
                    }
                })?;
                // Another reader may have set it first: both encoded the same tile alike.
                let _ = cell.set(exr);
                cell.get().map(Vec::as_slice).unwrap_or_default()
            }
        };
        Ok(Some(Encoded {
            version,
            content_version: entry.version,
            bytes: Bytes::copy_from_slice(bytes),
        }))
    }

    /// The store version and content version a whole-atlas request would be answered at,
    /// without encoding anything (for `If-None-Match`).
    pub fn atlas_versions(&self) -> (u64, u64) {
        let snapshot = self.tiles.snapshot();
        (snapshot.version, content_version(&snapshot.tiles))
    }

    /// The whole atlas, assembled from one snapshot of the tile store (never recomposited),
    /// encoded once per content version and format.
    pub fn atlas(&self, format: AtlasFormat) -> Result<Encoded, SessionError> {
        let snapshot = self.tiles.snapshot();
        let content = content_version(&snapshot.tiles);
        if let Some(cached) = self
            .lock_atlas_cache()
            .get(&format)
            .filter(|c| c.content_version == content)
        {
            return Ok(Encoded {
                version: snapshot.version,
                ..cached.clone()
            });
        }
        let map = compose::assemble(
            self.bake.atlas,
            &snapshot
                .tiles
                .iter()
                .map(|t| t.rgba.as_slice())
                .collect::<Vec<_>>(),
        );
        let bytes = match format {
            AtlasFormat::Exr { half } => encode::encode_exr(map.width, map.height, &map.rgba, half),
            AtlasFormat::Png { exposure_bits } => encode::encode_png(
                map.width,
                map.height,
                &map.rgba,
                validate_exposure(f32::from_bits(exposure_bits))?,
            ),
        }
        .map_err(|source| SessionError::Encode {
            what: "the light map".into(),
            source,
        })?;
        let encoded = Encoded {
            version: snapshot.version,
            content_version: content,
            bytes: Bytes::from(bytes),
        };
        let mut cache = self.lock_atlas_cache();
        cache.retain(|_, cached| cached.content_version >= content);
        if cache.len() >= ATLAS_CACHE_FORMATS {
            cache.clear();
        }
        let newer_is_cached = cache
            .get(&format)
            .is_some_and(|c| c.content_version > content);
        if !newer_is_cached {
            cache.insert(format, encoded.clone());
        }
        Ok(encoded)
    }

    fn lock_atlas_cache(&self) -> std::sync::MutexGuard<'_, HashMap<AtlasFormat, Encoded>> {
        // The cache holds only finished encodings: a poisoned lock still holds valid ones.
        self.atlas_cache
            .lock()
            .unwrap_or_else(|poisoned| poisoned.into_inner())
    }
}

/// 12 hex digits no earlier start of this bake drew (time, process and bake hashed).
fn new_epoch(bake: &Bake) -> String {
    let nanos = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_nanos())
        .unwrap_or(0);
    let seed = format!(
        "{nanos}-{}-{}",
        std::process::id(),
        super::persist::bake_identity(bake)
    );
    format!("{:012x}", xxhash_rust::xxh3::xxh3_64(seed.as_bytes()) >> 16)
}

/// The newest tile version in a snapshot: two snapshots with the same one hold the same tiles.
fn content_version(tiles: &[Arc<TileEntry>]) -> u64 {
    tiles.iter().map(|t| t.version).max().unwrap_or(0)
}

/// A PNG exposure must be finite and positive (`encode::Exposure`).
pub fn validate_exposure(exposure: f32) -> Result<f32, SessionError> {
    Exposure::new(exposure)
        .map(Exposure::get)
        .ok_or(SessionError::BadExposure(exposure))
}

/// One tile's RGBA as PNG at `exposure`; an error says which tile (`tile` names it).
fn tile_png(
    size: u32,
    rgba: &[f32],
    exposure: f32,
    tile: impl FnOnce() -> String,
) -> Result<Vec<u8>, SessionError> {
    encode::encode_png(size, size, rgba, exposure).map_err(|source| SessionError::Encode {
        what: format!("{} as PNG", tile()),
        source,
    })
}

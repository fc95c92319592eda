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
use std::sync::atomic::{AtomicU64, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex, RwLock};

use bytes::Bytes;
use rayon::prelude::*;
use thiserror::Error;
use tokio::sync::broadcast;

mod apply;
mod changes;
mod reads;

pub use changes::{Applied, ChangeEvent, NamedChange, VersionedState};
use reads::AtlasKey;
pub use reads::{AtlasFormat, Encoded, PngBundle};

use super::bounced::{ExactCells, LiveBounce};
use super::persist::{PersistError, Restored, StateFile};
use super::png_band::{PngBands, TileReads};
use super::tile_reads::ReadMap;
use crate::bake::Bake;
use crate::cache::tile_store::Changes;
use crate::cache::{
    light_factors, term_weights, Model, ServedPng, TermWeights, TileEntry, TileIndex, TileStore,
};
use crate::compose;
use crate::encode::{self, EncodeError, Exposure};
use crate::state::{LightingState, StateError};

/// Why a session could not start, apply a change or answer a read. A refused change changes
/// nothing.
#[derive(Debug, Error)]
pub enum SessionError {
    /// A change names no light or object of the bake, a static light, or an invalid value.
    #[error(transparent)]
    State(#[from] StateError),
    /// A PNG exposure that is not finite and greater than 0: the value given.
    #[error("exposure {0} must be a finite number greater than 0")]
    BadExposure(f32),
    /// Encoding a tile or the atlas failed.
    #[error("encoding {what}")]
    Encode {
        /// What was being encoded (`tile 12 as PNG`).
        what: String,
        /// The encoder's error.
        source: EncodeError,
    },
    /// The state file could not be read at the start, or the new state not saved.
    #[error(transparent)]
    Persist(#[from] PersistError),
    /// The version is `u64::MAX`: no further state can be numbered.
    #[error("the state is at version {0}, the last a version can be: versions never go back, so no further state can be numbered (start a new state file: --state-file)")]
    VersionsExhausted(u64),
}

/// Where a session's state comes from and is saved to.
#[derive(Clone, Debug)]
pub enum Persistence {
    /// Start from the scene's authored state; nothing is saved.
    None,
    /// Resume from this file (or start from the authored state where there is none) and save
    /// every change to it; with `reset`, start from the authored state whatever it holds.
    File {
        /// The state file to resume from and save to.
        file: StateFile,
        /// Discard what the file holds and start from the authored state (numbered after
        /// the saved version).
        reset: bool,
    },
}

/// Whole-atlas encodings kept at most this many formats at a time (PNG exposures vary).
const ATLAS_CACHE_FORMATS: usize = 8;

struct Writer {
    state: LightingState,
    weights: TermWeights,
    /// The direct light of the current state, per tile (RGBA, tile order); shared with the
    /// tiles deferred in it.
    direct: apply::DirectTiles,
    /// The current bounced light, when the bake has any.
    bounce: Option<LiveBounce>,
    /// What every tile serves as PNG, and how far it may drift before it is looked at again.
    bands: PngBands,
}

/// How a session serves what it composes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct LiveOptions {
    /// A served tile PNG's texels stay within this many 8-bit steps of the exact state's
    /// encoding; a tile is re-sent only when one would leave that band (0: every served PNG
    /// is byte-identical to a fresh encode of the state). EXR is always exact.
    pub png_tolerance: u8,
}

/// The default `png_tolerance`: one 8-bit step, below what an eye sees.
pub const DEFAULT_PNG_TOLERANCE: u8 = 1;

impl Default for LiveOptions {
    fn default() -> LiveOptions {
        LiveOptions {
            png_tolerance: DEFAULT_PNG_TOLERANCE,
        }
    }
}

/// One bake relit live: the current lighting state and its term weights, the bounced light
/// and the PNG bands, and the versioned store of finished tiles. Changes go through `apply`
/// (one writer at a time); reads take committed tiles and never composite.
pub struct Session {
    bake: Arc<Bake>,
    options: LiveOptions,
    index: TileIndex,
    model: Model,
    /// The current state and weights; held for the whole of an `apply`, so writers queue.
    writer: Mutex<Writer>,
    /// The newest committed state, for readers (never held while compositing).
    published: RwLock<Arc<VersionedState>>,
    tiles: TileStore,
    default_exposure: f32,
    atlas_cache: Mutex<HashMap<AtlasKey, Encoded>>,
    /// Held while a whole atlas is encoded (`page_atlas`), so one is made at a time.
    atlas_encode: Mutex<()>,
    /// Whole-atlas encodings made (`atlas_encodes`).
    atlas_encodes: AtomicU64,
    /// Per mesh, the pages its texels are on (`Bake::mesh_pages`), found on first need.
    mesh_pages: std::sync::OnceLock<Vec<Vec<u32>>>,
    /// Bytes of the last whole-atlas served PNG encoded (0 before the first).
    served_atlas_bytes: AtomicUsize,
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
        Session::open_with(bake, model, exposure, persistence, LiveOptions::default())
    }

    /// `open` with `options` (the PNG tolerance).
    pub fn open_with(
        bake: Bake,
        model: Model,
        exposure: Option<f32>,
        persistence: Persistence,
        options: LiveOptions,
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
            Some(r) if reset => (next_version(r.version)?, authored),
            Some(r) if r.other_bake => (next_version(r.version)?, r.state.clone()),
            // The same bake and state: the version still names it.
            Some(r) => (r.version, r.state.clone()),
            None => (0, authored),
        };
        let session = Session::build(bake, model, exposure, version, state, state_file, options)?;
        if let Some(file) = &session.state_file {
            // Written at once: a state file that cannot be written fails the start, not the
            // first change.
            file.write(&session.bake, version, &session.current().state)?;
        }
        Ok((session, restored))
    }

    /// The session at `version` in `state`: every tile's direct and bounced light composed,
    /// the PNG bands and every tile's PNG made, the PNG exposure `exposure` (else the
    /// atlas's `encode::auto_exposure`).
    fn build(
        bake: Bake,
        model: Model,
        exposure: Option<f32>,
        version: u64,
        state: LightingState,
        state_file: Option<StateFile>,
        options: LiveOptions,
    ) -> Result<Session, SessionError> {
        let bake = Arc::new(bake);
        let index = TileIndex::new(&bake);
        let weights = term_weights(&bake, &state, model);
        let tile_count = bake.atlas.tile_count() as u32;
        let direct = compose_direct(&bake, &index, &weights, &state.visible, tile_count);
        let bounce = start_bounce(&bake, &index, &direct, &state);
        let tiles_rgba = final_tiles(bounce.as_ref(), &direct, tile_count);
        let default_exposure = match exposure {
            Some(e) => validate_exposure(e)?,
            None => encode::auto_exposure(&compose::assemble(bake.atlas, &tiles_rgba).rgba),
        };
        let bands = start_bands(
            options.png_tolerance,
            default_exposure,
            &tiles_rgba,
            bounce.as_ref(),
        );
        let entries = tile_entries(bake.atlas.tile_size, &bands, tiles_rgba, version)?;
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
                direct: Arc::new(direct),
                bounce,
                bands,
            }),
            tiles: TileStore::starting_at(version, entries),
            bake,
            options,
            index,
            model,
            default_exposure,
            atlas_cache: Mutex::new(HashMap::new()),
            mesh_pages: std::sync::OnceLock::new(),
            served_atlas_bytes: AtomicUsize::new(0),
            atlas_encode: Mutex::new(()),
            atlas_encodes: AtomicU64::new(0),
            events,
            epoch,
            state_file,
        })
    }

    /// How this session serves what it composes.
    pub fn options(&self) -> LiveOptions {
        self.options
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

    /// The bake being relit.
    pub fn bake(&self) -> &Bake {
        &self.bake
    }

    /// Per mesh, the atlas pages its texels are on (computed once: a scan of every texel).
    pub fn mesh_pages(&self) -> &[Vec<u32>] {
        self.mesh_pages.get_or_init(|| self.bake.mesh_pages())
    }

    /// The bake's term↔tile index: per tile its terms, per object its tiles.
    pub fn index(&self) -> &TileIndex {
        &self.index
    }

    /// The model terms are weighted by: exact, or the poster's.
    pub fn model(&self) -> Model {
        self.model
    }

    /// The versioned store of committed tiles (linear RGBA and served PNG per tile).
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

/// Every tile's direct light (RGBA, tile order) with term weights `weights` and objects
/// `visible`, composed in parallel.
fn compose_direct(
    bake: &Bake,
    index: &TileIndex,
    weights: &TermWeights,
    visible: &[bool],
    tile_count: u32,
) -> Vec<Arc<Vec<f32>>> {
    (0..tile_count)
        .into_par_iter()
        .map(|tile| {
            Arc::new(compose::compose_tile_vec(
                bake, index, weights, visible, tile,
            ))
        })
        .collect()
}

/// The bounced light of `state` from its direct tiles `direct`, when the bake has any.
fn start_bounce(
    bake: &Bake,
    index: &TileIndex,
    direct: &[Arc<Vec<f32>>],
    state: &LightingState,
) -> Option<LiveBounce> {
    let direct_slices: Vec<&[f32]> = direct.iter().map(|t| t.as_slice()).collect();
    // A texel sums at most its tile's terms and the base.
    let direct_terms = index.tile_terms.iter().map(Vec::len).max().unwrap_or(0) + 1;
    LiveBounce::new(
        bake,
        &direct_slices,
        direct_terms,
        &state.visible,
        light_factors(bake, state),
    )
}

/// Every tile's final RGBA (`final_tile`), in parallel.
fn final_tiles(
    bounce: Option<&LiveBounce>,
    direct: &[Arc<Vec<f32>>],
    tile_count: u32,
) -> Vec<Vec<f32>> {
    (0..tile_count)
        .into_par_iter()
        .map(|tile| {
            final_tile(
                bounce.map(|b| b.reads().as_ref()),
                bounce.map(|b| b.cells()),
                tile,
                &direct[tile as usize],
            )
        })
        .collect()
}

/// The PNG bands of the final tiles `tiles_rgba` at `exposure`, within `tolerance`.
fn start_bands(
    tolerance: u8,
    exposure: f32,
    tiles_rgba: &[Vec<f32>],
    bounce: Option<&LiveBounce>,
) -> PngBands {
    let tile_slices: Vec<&[f32]> = tiles_rgba.iter().map(Vec::as_slice).collect();
    let no_cells = Vec::new();
    let cells = bounce.map_or(&no_cells, |live| live.cells().as_ref());
    PngBands::new(
        tolerance,
        exposure,
        &tile_slices,
        |tile| tile_reads(bounce, tile),
        cells,
    )
}

/// Every tile's store entry at `version`: its RGBA and the PNG of what `bands` serves of it,
/// encoded in parallel.
fn tile_entries(
    size: u32,
    bands: &PngBands,
    tiles_rgba: Vec<Vec<f32>>,
    version: u64,
) -> Result<Vec<TileEntry>, SessionError> {
    tiles_rgba
        .into_par_iter()
        .enumerate()
        .map(|(tile, rgba)| {
            let pixels = bands.served_pixels(tile as u32).clone();
            let png = served_png(size, pixels, version, || format!("tile {tile}"))?;
            Ok(TileEntry::with_png(version, rgba, png))
        })
        .collect::<Result<_, SessionError>>()
}

/// A PNG exposure must be finite and positive (`encode::Exposure`).
pub fn validate_exposure(exposure: f32) -> Result<f32, SessionError> {
    Exposure::new(exposure)
        .map(Exposure::get)
        .ok_or(SessionError::BadExposure(exposure))
}

/// Tile `tile`'s final RGBA: its direct light plus, with bounced light, what its texels read
/// (`reads`) of the per-cell bounced light `cells`.
fn final_tile(
    reads: Option<&ReadMap>,
    cells: Option<&Arc<Vec<[f32; 3]>>>,
    tile: u32,
    direct: &[f32],
) -> Vec<f32> {
    match (reads, cells) {
        (Some(reads), Some(cells)) => reads.add_bounced(tile, cells, direct),
        _ => direct.to_vec(),
    }
}

/// The version after `version`; versions never wrap.
fn next_version(version: u64) -> Result<u64, SessionError> {
    version
        .checked_add(1)
        .ok_or(SessionError::VersionsExhausted(version))
}

/// A tile's exact texels: `final_tile` with the state's exact bounced cells.
fn exact_tile(
    bake: &Bake,
    reads: Option<&ReadMap>,
    exact: Option<&ExactCells>,
    tile: u32,
    direct: &[f32],
) -> Vec<f32> {
    let cells = bake.indirect.as_ref().zip(exact).map(|(i, e)| e.get(i));
    final_tile(reads, cells, tile, direct)
}

/// What tile `tile`'s texels read of the bounced light (nothing without it).
fn tile_reads(bounce: Option<&LiveBounce>, tile: u32) -> TileReads<'_> {
    match bounce {
        Some(live) => live.tile_reads(tile),
        None => TileReads {
            tile,
            cells: &[],
            texels: &[],
        },
    }
}

/// A tile's 8-bit RGBA `pixels` served as PNG from `version` on; an error says which tile
/// (`tile` names it).
fn served_png(
    size: u32,
    pixels: Arc<Vec<u8>>,
    version: u64,
    tile: impl FnOnce() -> String,
) -> Result<ServedPng, SessionError> {
    let png =
        encode::encode_png_pixels(size, size, &pixels).map_err(|source| SessionError::Encode {
            what: format!("{} as PNG", tile()),
            source,
        })?;
    Ok(ServedPng {
        png: Bytes::from(png),
        pixels,
        version,
    })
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

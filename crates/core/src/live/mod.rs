//! The live engine: one bake being relit, independent of any transport.
//!
//! `session` holds the bake, its term↔tile index and model, the current lighting state with
//! its term weights, and the versioned store of finished tiles; it validates changes,
//! computes dirty tiles, recomposites and encodes them in parallel and commits them as one
//! version. It sits between `compose`/`encode` and any front end (`server` over HTTP, `eval`
//! measuring it, the benches); nothing in it knows about HTTP. `bounced` keeps the state's
//! bounced light and says which tiles a change moves it in (`light_vectors` sums a light
//! change's from per-light vectors); `persist` keeps the state on disk
//! across restarts.

pub mod bounced;
pub mod light_vectors;
pub mod persist;
pub(crate) mod png_band;
pub mod session;
pub(crate) mod tile_reads;

pub use persist::{PersistError, Restored, StateFile};
pub use session::{
    validate_exposure, Applied, AtlasFormat, ChangeEvent, Encoded, LiveOptions, NamedChange,
    Persistence, PngBundle, Session, SessionError, VersionedState, DEFAULT_PNG_TOLERANCE,
};

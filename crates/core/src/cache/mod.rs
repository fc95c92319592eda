//! The tile cache's bookkeeping: which terms live on which tiles (`TileIndex`), the weight
//! every term has in a state (`weights`), which tiles a change of state dirties (`dirty`), and
//! the versioned store of finished tiles that readers take consistent snapshots of
//! (`TileStore`). It never composes a tile itself: `compose` does, from this index.

pub mod dirty;
pub mod tile_entry;
pub mod tile_index;
pub mod tile_layer;
pub mod tile_store;
pub mod weights;

pub use dirty::dirty_tiles;
pub use tile_entry::{ServedPng, StateTexels, TileEntry};
pub use tile_index::TileIndex;
pub use tile_layer::DeferredLayer;
pub use tile_store::{PngChanges, Snapshot, TileStore};
pub use weights::{light_factors, term_weights, Model, TermWeights};

//! What a change is and what it answers: a change addressed by name, a state with the
//! version that names it, the feed's event and `apply`'s answer.

use std::sync::Arc;

use crate::live::bounced::BounceMethod;
use crate::state::{Change, LightingState};

/// One change addressed by the light's or object's glTF node name.
#[derive(Clone, Debug, PartialEq)]
pub struct NamedChange {
    /// The light's or object's glTF node name.
    pub name: String,
    /// What to change about it.
    pub change: Change,
}

impl NamedChange {
    /// `change` addressed to the light or object named `name`.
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
    /// The version: it names this state and no other, across restarts.
    pub version: u64,
    /// The lighting state at that version.
    pub state: LightingState,
}

/// What one committed change did: broadcast to the change feed, one per version.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ChangeEvent {
    /// The new version the change was committed as.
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
    /// How the bounced light was found (None: the bake has none, or nothing changed).
    pub bounce_method: Option<BounceMethod>,
    /// The state at `version`.
    pub state: Arc<VersionedState>,
}

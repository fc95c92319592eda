//! The live state on disk, so that a restart (or a `kill -9`) loses no acknowledged change.
//!
//! `Session::apply` writes the new state here, atomically (temporary file, fsync, rename,
//! fsync of the directory: `files::write_atomic`), after every fallible step of the change
//! and before the change is committed or answered: a change a client was told of is on disk.
//! The file names lights and objects by their glTF names, so it outlives a new bake of the
//! same scene; it records which bake it was written for, and the version, which keeps
//! counting across restarts (a version names one state, and is never reused for another).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};
use thiserror::Error;

use crate::bake::Bake;
use crate::state::{LightSetting, LightingState};

const FORMAT_NAME: &str = "relight-state";
const FORMAT_VERSION: u32 = 1;
/// Largest state file read (a scene of 10⁵ named lights stays far below it).
const MAX_STATE_BYTES: u64 = 64 << 20;

/// Why the state file could not be read or written.
#[derive(Debug, Error)]
pub enum PersistError {
    /// The file exists but cannot be used: unreadable, not a state file of this format and
    /// version, or holding an invalid intensity.
    #[error("reading the saved state {path}: {reason}; start with --reset-state to discard it")]
    Unreadable {
        /// The state file.
        path: PathBuf,
        /// What is wrong with it.
        reason: String,
    },
    /// Serialising or writing the file atomically failed.
    #[error("saving the state to {path}")]
    Write {
        /// The file (or its temporary file or directory) the write failed on.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
}

/// The file as written.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
struct StateRecord {
    format: String,
    format_version: u32,
    /// `bake_identity` of the bake the state was written for.
    bake: String,
    version: u64,
    /// Every changeable light, by name.
    lights: BTreeMap<String, LightSetting>,
    /// Every toggleable object, by name: visible or not.
    objects: BTreeMap<String, bool>,
}

/// A state read back, and what of it could not be kept.
#[derive(Clone, Debug, PartialEq)]
pub struct Restored {
    /// The version saved with the state.
    pub version: u64,
    /// The saved state mapped onto this bake's lights and objects; what the file does not
    /// name is as authored.
    pub state: LightingState,
    /// The file was written for another bake (the scene or the options changed since).
    pub other_bake: bool,
    /// Names in the file that this bake has no changeable light or object of (dropped).
    pub dropped: Vec<String>,
}

/// Names a bake's content: the scene content it was made from, its options and atlas. Bakes
/// are deterministic, so equal identities mean equal light maps for every state.
pub fn bake_identity(bake: &Bake) -> String {
    let described = serde_json::json!({
        "scene": bake.scene_hash,
        "options": bake.options,
        "atlas": bake.atlas,
    });
    format!(
        "{:016x}",
        xxhash_rust::xxh3::xxh3_64(described.to_string().as_bytes())
    )
}

/// Where a session keeps its state.
#[derive(Clone, Debug)]
pub struct StateFile {
    path: PathBuf,
    bake: String,
}

impl StateFile {
    /// The state file of the bake directory `bake_dir`: `NAME.state.json` beside it (not in
    /// it, so a new bake of the same scene keeps the state).
    pub fn beside(bake_dir: &Path) -> PathBuf {
        let mut name = bake_dir
            .file_name()
            .map(|n| n.to_os_string())
            .unwrap_or_else(|| "bake".into());
        name.push(".state.json");
        bake_dir.with_file_name(name)
    }

    /// The state file at `path`, for `bake` (its `bake_identity` is written into the file).
    pub fn new(path: impl Into<PathBuf>, bake: &Bake) -> StateFile {
        StateFile {
            path: path.into(),
            bake: bake_identity(bake),
        }
    }

    /// The state in the file, mapped onto `bake` by name; `None` if there is no file.
    pub fn read(&self, bake: &Bake) -> Result<Option<Restored>, PersistError> {
        let unreadable = |reason: String| PersistError::Unreadable {
            path: self.path.clone(),
            reason,
        };
        let bytes = match crate::files::read_bounded(&self.path, MAX_STATE_BYTES) {
            Ok(bytes) => bytes,
            Err(crate::files::ReadError::Io { source, .. })
                if source.kind() == std::io::ErrorKind::NotFound =>
            {
                return Ok(None)
            }
            Err(error) => return Err(unreadable(error.to_string())),
        };
        let record: StateRecord =
            serde_json::from_slice(&bytes).map_err(|e| unreadable(e.to_string()))?;
        if record.format != FORMAT_NAME || record.format_version != FORMAT_VERSION {
            return Err(unreadable(format!(
                "not a {FORMAT_NAME} file of version {FORMAT_VERSION}"
            )));
        }
        let mut state = LightingState::initial(bake.lights.len(), bake.objects.len());
        let mut dropped = Vec::new();
        for (name, setting) in &record.lights {
            if let Err(error) = crate::state::validate_intensity(setting.intensity) {
                return Err(unreadable(format!("light {name:?}: {error}")));
            }
            match bake
                .lights
                .iter()
                .position(|l| &l.name == name && !l.is_static)
            {
                Some(index) => state.lights[index] = *setting,
                None => dropped.push(name.clone()),
            }
        }
        for (name, &visible) in &record.objects {
            match bake.objects.iter().position(|o| &o.name == name) {
                Some(index) => state.visible[index] = visible,
                None => dropped.push(name.clone()),
            }
        }
        Ok(Some(Restored {
            version: record.version,
            state,
            other_bake: record.bake != self.bake,
            dropped,
        }))
    }

    /// Writes `state` at `version`, atomically and durably.
    pub fn write(
        &self,
        bake: &Bake,
        version: u64,
        state: &LightingState,
    ) -> Result<(), PersistError> {
        let record = StateRecord {
            format: FORMAT_NAME.into(),
            format_version: FORMAT_VERSION,
            bake: self.bake.clone(),
            version,
            lights: bake
                .lights
                .iter()
                .zip(&state.lights)
                .filter(|(light, _)| !light.is_static)
                .map(|(light, setting)| (light.name.clone(), *setting))
                .collect(),
            objects: bake
                .objects
                .iter()
                .zip(&state.visible)
                .map(|(object, visible)| (object.name.clone(), *visible))
                .collect(),
        };
        let text = serde_json::to_vec_pretty(&record).map_err(|e| PersistError::Write {
            path: self.path.clone(),
            source: std::io::Error::other(e),
        })?;
        crate::files::write_atomic(&self.path, &text).map_err(|error| PersistError::Write {
            path: error.path,
            source: error.source,
        })
    }
}

//! Putting a finished bake directory in place so that, whatever moment the process dies at,
//! the target path holds a complete bake: the old one or the new one, never none and never a
//! mix. The new bake is written into a staging directory beside the target
//! (`.NAME.tmp-PID-NANOS`), every file and the directory synced. Then:
//!
//! - no bake at the target yet: one `rename` puts it there;
//! - a bake there (Linux): `renameat2(RENAME_EXCHANGE)` swaps the two directories in one
//!   atomic step, and the old bake, now under the staging name, is removed;
//! - elsewhere, or where the file system cannot exchange: the old bake is renamed aside
//!   (`.NAME.old-PID-NANOS`) and the new one renamed in. A death between the two renames
//!   leaves no bake at the target; the next `save` or `load` of that path renames the aside
//!   back (`recover`).
//!
//! Directories left by a process that died (its PID no longer runs) are removed by the next
//! `save` to the same target. `RELIGHT_TEST_KILL_AT=<step>` aborts the process at a named
//! step, as `kill -9` would, so tests can check every step (`tests/it/crash_safety.rs`).

use std::path::{Path, PathBuf};

use super::{io_error, StoreError};

/// The environment variable that makes `save` abort at a step (builds with the `test-hooks`
/// feature only: `cargo test`).
pub const KILL_AT_VARIABLE: &str = "RELIGHT_TEST_KILL_AT";
/// Set to `1`, `save` does not use RENAME_EXCHANGE (tests of the fallback path).
pub const NO_EXCHANGE_VARIABLE: &str = "RELIGHT_TEST_NO_EXCHANGE";

/// The steps `RELIGHT_TEST_KILL_AT` can name, in the order `save` reaches them.
pub const KILL_STEPS: [&str; 4] = ["staged", "written", "aside", "swapped"];

/// Aborts the process if `RELIGHT_TEST_KILL_AT` names `step` (test builds only: the
/// `test-hooks` feature).
pub(super) fn kill_point(step: &str) {
    if cfg!(feature = "test-hooks") && std::env::var(KILL_AT_VARIABLE).is_ok_and(|at| at == step) {
        eprintln!("{KILL_AT_VARIABLE}={step}: aborting");
        std::process::abort();
    }
}

/// The names a save of one target uses beside it.
pub(super) struct Staging {
    parent: PathBuf,
    file_name: String,
    unique: String,
}

impl Staging {
    pub(super) fn new(target: &Path) -> Result<Staging, StoreError> {
        let parent = parent_of(target);
        let file_name = target
            .file_name()
            .ok_or_else(|| StoreError::NotABake {
                path: target.into(),
                reason: "the output path has no file name".into(),
            })?
            .to_string_lossy()
            .into_owned();
        let nanos = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map(|d| d.as_nanos())
            .unwrap_or(0);
        Ok(Staging {
            parent,
            file_name,
            unique: format!("{}-{nanos}", std::process::id()),
        })
    }

    /// Where the new bake is written.
    pub(super) fn temporary(&self) -> PathBuf {
        self.parent
            .join(format!(".{}.tmp-{}", self.file_name, self.unique))
    }

    /// Where the old bake is moved while the new one is renamed in (the fallback path).
    fn aside(&self) -> PathBuf {
        self.parent
            .join(format!(".{}.old-{}", self.file_name, self.unique))
    }
}

fn parent_of(path: &Path) -> PathBuf {
    path.parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."))
        .to_path_buf()
}

fn sync_parent(path: &Path) -> Result<(), StoreError> {
    crate::files::sync_parent(path).map_err(|error| StoreError::Io {
        path: error.path,
        source: error.source,
    })
}

/// Moves the complete bake at `staging.temporary()` to `target`, replacing what is there.
pub(super) fn replace_dir(staging: &Staging, target: &Path) -> Result<(), StoreError> {
    let temporary = staging.temporary();
    sync_parent(&temporary.join("manifest.json"))?;
    kill_point("written");
    if !target.exists() {
        std::fs::rename(&temporary, target).map_err(io_error(target))?;
        return sync_parent(target);
    }
    if exchange(&temporary, target)? {
        sync_parent(target)?;
        kill_point("swapped");
        // The old bake now sits under the staging name.
        let _ = std::fs::remove_dir_all(&temporary);
        return Ok(());
    }
    let aside = staging.aside();
    std::fs::rename(target, &aside).map_err(io_error(target))?;
    kill_point("aside");
    if let Err(source) = std::fs::rename(&temporary, target) {
        let _ = std::fs::rename(&aside, target);
        return Err(StoreError::Io {
            path: target.into(),
            source,
        });
    }
    sync_parent(target)?;
    kill_point("swapped");
    let _ = std::fs::remove_dir_all(&aside);
    Ok(())
}

/// Swaps the directories `a` and `b` atomically; false where the platform or the file
/// system cannot (the caller falls back to two renames).
#[cfg(target_os = "linux")]
fn exchange(a: &Path, b: &Path) -> Result<bool, StoreError> {
    use rustix::fs::{renameat_with, RenameFlags, CWD};
    if cfg!(feature = "test-hooks") && std::env::var(NO_EXCHANGE_VARIABLE).is_ok_and(|v| v == "1") {
        return Ok(false);
    }
    match renameat_with(CWD, a, CWD, b, RenameFlags::EXCHANGE) {
        Ok(()) => Ok(true),
        Err(errno) if errno == rustix::io::Errno::INVAL || errno == rustix::io::Errno::NOSYS => {
            Ok(false)
        }
        Err(errno) => Err(StoreError::Io {
            path: b.into(),
            source: errno.into(),
        }),
    }
}

#[cfg(not(target_os = "linux"))]
fn exchange(_a: &Path, _b: &Path) -> Result<bool, StoreError> {
    Ok(false)
}

/// A directory beside `target` that a save of it left: its kind and the PID that made it.
struct Leftover {
    path: PathBuf,
    aside: bool,
    pid: u32,
    nanos: u128,
}

fn leftovers(target: &Path) -> Vec<Leftover> {
    let Some(file_name) = target.file_name().map(|n| n.to_string_lossy().into_owned()) else {
        return Vec::new();
    };
    let Ok(entries) = std::fs::read_dir(parent_of(target)) else {
        return Vec::new();
    };
    let (tmp_prefix, old_prefix) = (format!(".{file_name}.tmp-"), format!(".{file_name}.old-"));
    entries
        .filter_map(Result::ok)
        .filter_map(|entry| {
            let name = entry.file_name().to_string_lossy().into_owned();
            let (aside, rest) = if let Some(rest) = name.strip_prefix(&tmp_prefix) {
                (false, rest.to_string())
            } else {
                (true, name.strip_prefix(&old_prefix)?.to_string())
            };
            let (pid, nanos) = rest.split_once('-')?;
            Some(Leftover {
                path: entry.path(),
                aside,
                pid: pid.parse().ok()?,
                nanos: nanos.parse().ok()?,
            })
        })
        .collect()
}

/// Whether the process `pid` may still be running (and writing its staging directory).
fn may_be_running(pid: u32) -> bool {
    if pid == std::process::id() {
        return true;
    }
    let proc_dir = Path::new("/proc");
    // Without /proc we cannot tell: leave the directory alone.
    !proc_dir.is_dir() || proc_dir.join(pid.to_string()).exists()
}

/// What `recover` did at a target.
#[derive(Debug, Default, PartialEq, Eq)]
pub struct Recovered {
    /// The bake that was moved aside by a save that died was renamed back to the target.
    pub restored: bool,
    /// Leftover directories of dead saves that were removed.
    pub removed: usize,
}

/// Puts back a bake that a dead save left aside (when the target is missing), and, if
/// `clean` is set, removes every other directory dead saves of `target` left.
pub fn recover(target: &Path, clean: bool) -> Result<Recovered, StoreError> {
    let mut recovered = Recovered::default();
    let mut found: Vec<Leftover> = leftovers(target)
        .into_iter()
        .filter(|leftover| !may_be_running(leftover.pid))
        .collect();
    if !target.exists() {
        // The newest aside is the bake that was at the target last.
        if let Some(newest) = found
            .iter()
            .filter(|leftover| leftover.aside)
            .max_by_key(|leftover| leftover.nanos)
        {
            std::fs::rename(&newest.path, target).map_err(io_error(target))?;
            sync_parent(target)?;
            tracing::warn!(
                "{} was missing: restored the bake an interrupted save had moved to {}",
                target.display(),
                newest.path.display()
            );
            let restored = newest.path.clone();
            found.retain(|leftover| leftover.path != restored);
            recovered.restored = true;
        }
    }
    if clean {
        for leftover in found {
            if std::fs::remove_dir_all(&leftover.path).is_ok() {
                recovered.removed += 1;
            }
        }
    }
    Ok(recovered)
}

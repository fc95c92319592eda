//! Writing files so that a reader never sees half of one: `write_atomic` writes a temporary
//! file beside the target, syncs it, renames it over the target and syncs the directory. A
//! bake directory is swapped the same way, one level up (`store::save`).

use std::io::Write;
use std::path::{Path, PathBuf};

/// An I/O error and the path it happened on (the temporary file, the target or the directory).
#[derive(Debug)]
pub struct WriteError {
    pub path: PathBuf,
    pub source: std::io::Error,
}

/// The temporary name `write_atomic` uses for `path`: `<path>.tmp` (`state.png.tmp`).
pub fn temporary_path(path: &Path) -> PathBuf {
    let mut name = path.as_os_str().to_owned();
    name.push(".tmp");
    PathBuf::from(name)
}

/// Writes `bytes` to `path` atomically: a temporary file, fsync, rename, fsync the directory.
/// A failed write leaves the old file (if any) and removes the temporary one.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), WriteError> {
    let temporary = temporary_path(path);
    let written = std::fs::File::create(&temporary)
        .and_then(|mut file| {
            file.write_all(bytes)?;
            file.sync_all()
        })
        .map_err(|source| WriteError {
            path: temporary.clone(),
            source,
        });
    if let Err(error) = written {
        let _ = std::fs::remove_file(&temporary);
        return Err(error);
    }
    if let Err(source) = std::fs::rename(&temporary, path) {
        let _ = std::fs::remove_file(&temporary);
        return Err(WriteError {
            path: path.into(),
            source,
        });
    }
    sync_parent(path)
}

/// Syncs the directory holding `path`, so a rename into it survives a crash. Where the
/// platform cannot open a directory for syncing, there is nothing to do.
pub fn sync_parent(path: &Path) -> Result<(), WriteError> {
    let parent = path
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    match std::fs::File::open(parent) {
        Ok(dir) => dir
            .sync_all()
            .or_else(ignore_unsupported)
            .map_err(|source| WriteError {
                path: parent.into(),
                source,
            }),
        Err(_) => Ok(()),
    }
}

fn ignore_unsupported(error: std::io::Error) -> std::io::Result<()> {
    match error.kind() {
        std::io::ErrorKind::Unsupported | std::io::ErrorKind::InvalidInput => Ok(()),
        _ => Err(error),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn replaces_the_file_and_leaves_no_temporary() {
        let dir = tempfile::tempdir().expect("temp dir");
        let path = dir.path().join("state.png");
        write_atomic(&path, b"one").expect("first write");
        write_atomic(&path, b"two").expect("second write");
        assert_eq!(std::fs::read(&path).expect("read"), b"two");
        assert!(!temporary_path(&path).exists());
        assert_eq!(temporary_path(&path), dir.path().join("state.png.tmp"));
    }

    #[test]
    fn a_failed_write_names_the_path() {
        let dir = tempfile::tempdir().expect("temp dir");
        let path = dir.path().join("missing-dir/state.png");
        let error = write_atomic(&path, b"x").expect_err("no such directory");
        assert_eq!(error.path, temporary_path(&path));
    }
}

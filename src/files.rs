//! Files written so that a reader never sees half of one, and read so that no file can make
//! us hang or read without end. `write_atomic` writes a temporary file beside the target,
//! syncs it, renames it over the target and syncs the directory (a bake directory is swapped
//! in `store::replace`). `read_bounded` reads only a regular file (never a FIFO, a device or
//! a directory, even through a symlink) and at most a given number of bytes.

use std::io::{Read, Write};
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

/// Why `read_bounded` read nothing.
#[derive(Debug, thiserror::Error)]
pub enum ReadError {
    #[error("{path} is not a regular file ({kind})")]
    NotRegular { path: PathBuf, kind: &'static str },
    #[error("{path} is larger than the {limit} bytes expected of it")]
    TooLarge { path: PathBuf, limit: u64 },
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
}

/// What kind of file `metadata` describes, for messages.
fn file_kind(metadata: &std::fs::Metadata) -> &'static str {
    let file_type = metadata.file_type();
    #[cfg(unix)]
    {
        use std::os::unix::fs::FileTypeExt;
        if file_type.is_fifo() {
            return "a named pipe";
        }
        if file_type.is_char_device() || file_type.is_block_device() {
            return "a device";
        }
        if file_type.is_socket() {
            return "a socket";
        }
    }
    if file_type.is_dir() {
        "a directory"
    } else if file_type.is_file() {
        "a regular file"
    } else {
        "not a file"
    }
}

/// Reads the regular file at `path` (symlinks followed), refusing anything else before it is
/// opened, so a named pipe cannot block and a device cannot be read without end; and refusing
/// a file longer than `limit` bytes, read or not.
pub fn read_bounded(path: &Path, limit: u64) -> Result<Vec<u8>, ReadError> {
    let io = |source| ReadError::Io {
        path: path.into(),
        source,
    };
    let not_regular = |metadata: &std::fs::Metadata| ReadError::NotRegular {
        path: path.into(),
        kind: file_kind(metadata),
    };
    let metadata = std::fs::metadata(path).map_err(io)?;
    if !metadata.is_file() {
        return Err(not_regular(&metadata));
    }
    let file = std::fs::File::open(path).map_err(io)?;
    // The name may have been swapped for something else between the two looks.
    let opened = file.metadata().map_err(io)?;
    if !opened.is_file() {
        return Err(not_regular(&opened));
    }
    if opened.len() > limit {
        return Err(ReadError::TooLarge {
            path: path.into(),
            limit,
        });
    }
    let mut bytes = Vec::with_capacity(opened.len() as usize);
    // One byte past the limit tells a file that grew while it was read.
    file.take(limit.saturating_add(1))
        .read_to_end(&mut bytes)
        .map_err(io)?;
    if bytes.len() as u64 > limit {
        return Err(ReadError::TooLarge {
            path: path.into(),
            limit,
        });
    }
    Ok(bytes)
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
    fn reads_a_regular_file_within_its_limit_only() {
        let dir = tempfile::tempdir().expect("temp dir");
        let path = dir.path().join("data.bin");
        std::fs::write(&path, b"12345").expect("write");
        assert_eq!(read_bounded(&path, 5).expect("at the limit"), b"12345");
        let error = read_bounded(&path, 4).expect_err("past the limit");
        assert!(
            matches!(error, ReadError::TooLarge { limit: 4, .. }),
            "{error}"
        );
        let error = read_bounded(dir.path(), 100).expect_err("a directory");
        assert!(error.to_string().contains("a directory"), "{error}");
    }

    #[cfg(unix)]
    #[test]
    fn refuses_a_device_behind_a_symlink_without_reading_it() {
        let dir = tempfile::tempdir().expect("temp dir");
        let link = dir.path().join("terms.bin");
        std::os::unix::fs::symlink("/dev/zero", &link).expect("symlink");
        let error = read_bounded(&link, 1 << 40).expect_err("a device");
        assert!(error.to_string().contains("a device"), "{error}");
    }

    #[cfg(unix)]
    #[test]
    fn refuses_a_named_pipe_without_blocking_on_it() {
        let dir = tempfile::tempdir().expect("temp dir");
        let pipe = dir.path().join("manifest.json");
        let made = std::process::Command::new("mkfifo").arg(&pipe).status();
        if !made.is_ok_and(|status| status.success()) {
            eprintln!("skipped: mkfifo is not available");
            return;
        }
        // Opening a FIFO for reading blocks until a writer comes: none ever does here.
        let error = read_bounded(&pipe, 1024).expect_err("a named pipe");
        assert!(error.to_string().contains("a named pipe"), "{error}");
    }

    #[test]
    fn a_failed_write_names_the_path() {
        let dir = tempfile::tempdir().expect("temp dir");
        let path = dir.path().join("missing-dir/state.png");
        let error = write_atomic(&path, b"x").expect_err("no such directory");
        assert_eq!(error.path, temporary_path(&path));
    }
}

//! Files written so that a reader never sees half of one, and read so that no file can make
//! us hang or read without end. `write_atomic` writes a temporary file beside the target,
//! syncs it, renames it over the target and syncs the directory (a bake directory is swapped
//! in `store::replace`). `open_regular` opens only a regular file (never a FIFO, a device or a
//! directory, even through a symlink; non-blocking, so one swapped in cannot hang the open),
//! `read_capped` reads no more than a limit, and `read_bounded` does both for a whole file.

use std::fs::File;
use std::io::{Read, Write};
use std::path::{Path, PathBuf};

/// An I/O error and the path it happened on (the temporary file, the target or the directory).
#[derive(Debug)]
pub struct WriteError {
    /// The file or directory the failing operation was on.
    pub path: PathBuf,
    /// The I/O error.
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
    write_atomic_parts(path, &[bytes])
}

/// `write_atomic` of the file whose bytes are `parts`, one after another (never joined in
/// memory).
pub fn write_atomic_parts(path: &Path, parts: &[&[u8]]) -> Result<(), WriteError> {
    let temporary = temporary_path(path);
    let written = std::fs::File::create(&temporary)
        .and_then(|mut file| {
            for part in parts {
                file.write_all(part)?;
            }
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
    /// The path is not a regular file (a directory, a device, a FIFO …).
    #[error("{path} is not a regular file ({kind})")]
    NotRegular {
        /// The path asked for.
        path: PathBuf,
        /// What it is instead, for the message (`not_regular`).
        kind: &'static str,
    },
    /// The file is longer than the limit; none of it was read.
    #[error("{path} is larger than the {limit} bytes expected of it")]
    TooLarge {
        /// The file asked for.
        path: PathBuf,
        /// The most bytes the caller accepts.
        limit: u64,
    },
    /// Reading `path` failed (`NotFound` when there is no file).
    #[error("{path}: {source}")]
    Io {
        /// The file being read.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
}

/// Reads the regular file at `path` (a symlink to one is followed), refusing anything else
/// before it can block or run forever, and refusing a file longer than `limit` bytes, unread.
pub fn read_bounded(path: &Path, limit: u64) -> Result<Vec<u8>, ReadError> {
    let io = |source| ReadError::Io {
        path: path.into(),
        source,
    };
    let file = open_regular(path, true).map_err(|error| match error {
        OpenError::Io(source) => io(source),
        OpenError::NotRegular(kind) => ReadError::NotRegular {
            path: path.into(),
            kind,
        },
    })?;
    match read_capped(file, Limit::Whole(limit)).map_err(io)? {
        (_, true) => Err(ReadError::TooLarge {
            path: path.into(),
            limit,
        }),
        (bytes, false) => Ok(bytes),
    }
}

/// How much of a file to read.
#[derive(Clone, Copy, Debug)]
pub enum Limit {
    /// Its first n bytes (a buffer's file may be longer than its byteLength).
    Prefix(u64),
    /// All of it, or nothing (left unread) if it is larger than n bytes.
    Whole(u64),
}

/// Why `open_regular` opened nothing.
#[derive(Debug)]
pub enum OpenError {
    /// Reading the metadata or opening the file failed (with `follow_link` false, a final
    /// symbolic link fails here on Unix).
    Io(std::io::Error),
    /// The path is not a regular file: what it is instead (`not_regular`).
    NotRegular(&'static str),
}

/// What a file that is not a regular file is, for an error message.
pub fn not_regular(metadata: &std::fs::Metadata) -> &'static str {
    let kind = metadata.file_type();
    if kind.is_dir() {
        return "a directory";
    }
    #[cfg(unix)]
    {
        use std::os::unix::fs::FileTypeExt as _;
        if kind.is_fifo() {
            return "a named pipe (FIFO)";
        }
        if kind.is_char_device() {
            return "a character device";
        }
        if kind.is_block_device() {
            return "a block device";
        }
        if kind.is_socket() {
            return "a socket";
        }
    }
    "not a regular file"
}

/// Opens `path` for reading if it is a regular file. On Unix it is opened non-blocking, so a
/// path swapped for a named pipe after it was checked cannot block the open, and (unless
/// `follow_link`) without following a final symbolic link, so a resolved path swapped for a
/// link cannot lead out of the folder; what was opened is checked again.
pub fn open_regular(path: &Path, follow_link: bool) -> Result<File, OpenError> {
    let metadata = std::fs::metadata(path).map_err(OpenError::Io)?;
    if !metadata.is_file() {
        return Err(OpenError::NotRegular(not_regular(&metadata)));
    }
    let mut options = std::fs::OpenOptions::new();
    options.read(true);
    #[cfg(not(unix))]
    let _ = follow_link;
    #[cfg(unix)]
    {
        use std::os::unix::fs::OpenOptionsExt as _;
        let no_follow = if follow_link {
            0
        } else {
            rustix::fs::OFlags::NOFOLLOW.bits() as i32
        };
        options.custom_flags(rustix::fs::OFlags::NONBLOCK.bits() as i32 | no_follow);
    }
    let file = options.open(path).map_err(OpenError::Io)?;
    let opened = file.metadata().map_err(OpenError::Io)?;
    if !opened.is_file() {
        return Err(OpenError::NotRegular(not_regular(&opened)));
    }
    Ok(file)
}

/// As much of `file` as `limit` says, and whether it holds more.
pub fn read_capped(file: File, limit: Limit) -> std::io::Result<(Vec<u8>, bool)> {
    let length = file.metadata()?.len();
    let limit = match limit {
        Limit::Whole(limit) if length > limit => return Ok((Vec::new(), true)),
        Limit::Whole(limit) | Limit::Prefix(limit) => limit,
    };
    // The length is checked again while reading: the file may grow.
    let expected = length.min(limit);
    let mut data = Vec::with_capacity(expected as usize);
    file.take(limit.saturating_add(1)).read_to_end(&mut data)?;
    let longer = data.len() as u64 > limit;
    data.truncate(limit as usize);
    Ok((data, longer))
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
        assert!(error.to_string().contains("character device"), "{error}");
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

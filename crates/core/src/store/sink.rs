//! Writing a file as its bytes are made, hashing them on the way (`Sink`): a bake's data
//! files are never built whole in memory first (`store::save`), and a layout's digest is
//! taken without its encoding (`indirect_file::field_digest`).

use std::fs::File;
use std::io::Write;
use std::path::{Path, PathBuf};

use super::le_bytes::Put;
use super::{io_error, StoreError};

/// Bytes gathered before they are written out and hashed.
const BUFFER_BYTES: usize = 1 << 20;

/// A `Put` that hashes what it is given (xxh3-64, as `store::checksum`) and, with a file,
/// writes it there; the first write error is kept for `finish`.
pub(crate) struct Sink {
    file: Option<(File, PathBuf)>,
    buffer: Vec<u8>,
    hasher: xxhash_rust::xxh3::Xxh3,
    bytes: u64,
    error: Option<std::io::Error>,
}

impl Sink {
    /// A sink into a new file at `path` (created or truncated).
    pub(crate) fn create(path: &Path) -> Result<Sink, StoreError> {
        let file = File::create(path).map_err(io_error(path))?;
        Ok(Sink::new(Some((file, path.to_path_buf()))))
    }

    /// A sink that only hashes.
    pub(crate) fn hasher() -> Sink {
        Sink::new(None)
    }

    fn new(file: Option<(File, PathBuf)>) -> Sink {
        Sink {
            file,
            buffer: Vec::with_capacity(BUFFER_BYTES),
            hasher: xxhash_rust::xxh3::Xxh3::new(),
            bytes: 0,
            error: None,
        }
    }

    fn spill(&mut self, bytes: &[u8]) {
        self.hasher.update(bytes);
        self.bytes += bytes.len() as u64;
        if let (Some((file, _)), None) = (&mut self.file, &self.error) {
            if let Err(error) = file.write_all(bytes) {
                self.error = Some(error);
            }
        }
    }

    fn drain(&mut self) {
        let buffer = std::mem::take(&mut self.buffer);
        self.spill(&buffer);
        self.buffer = buffer;
        self.buffer.clear();
    }

    /// The bytes put and their xxh3-64 (`store::checksum`'s hex), the file (if any) written
    /// whole and synced.
    pub(crate) fn finish(mut self) -> Result<(u64, String), StoreError> {
        self.drain();
        if let Some((file, path)) = &self.file {
            if let Some(error) = self.error.take() {
                return Err(io_error(path)(error));
            }
            file.sync_all().map_err(io_error(path))?;
        }
        Ok((self.bytes, format!("{:016x}", self.hasher.digest())))
    }

    /// The xxh3-64 of the bytes put (a sink without a file).
    pub(crate) fn digest(&self) -> u64 {
        let mut hasher = self.hasher.clone();
        hasher.update(&self.buffer);
        hasher.digest()
    }
}

impl Put for Sink {
    fn put(&mut self, bytes: &[u8]) {
        if self.buffer.len() + bytes.len() > BUFFER_BYTES {
            self.drain();
        }
        if bytes.len() >= BUFFER_BYTES {
            self.spill(bytes);
        } else {
            self.buffer.extend_from_slice(bytes);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn writes_and_hashes_what_a_vec_would_hold() {
        let dir = tempfile::tempdir().expect("temp dir");
        let path = dir.path().join("data.bin");
        let mut sink = Sink::create(&path).expect("create");
        let mut image = Vec::new();
        for round in 0..3000u32 {
            let part: Vec<u8> = (0..round % 1500).map(|i| (i ^ round) as u8).collect();
            sink.put(&part);
            image.put(&part);
        }
        let big = vec![7u8; BUFFER_BYTES + 3];
        sink.put(&big);
        image.put(&big);
        let (bytes, sum) = sink.finish().expect("finish");
        assert_eq!(bytes, image.len() as u64);
        assert_eq!(sum, super::super::checksum(&image));
        assert_eq!(std::fs::read(&path).expect("read"), image);
        let mut hasher = Sink::hasher();
        hasher.put(&image);
        assert_eq!(hasher.digest(), xxhash_rust::xxh3::xxh3_64(&image));
    }
}

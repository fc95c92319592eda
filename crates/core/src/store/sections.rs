//! Reading a file's sections as their records list them (`shard_file`): each kept, checked
//! against its checksum without being kept, or skipped over.

use std::io::Read;
use std::path::Path;

use super::manifest::FileRecord;
use super::{io_error, StoreError};

/// Appends up to `count` more bytes of `file` to `bytes` (fewer at its end).
pub(crate) fn read_more(
    file: &mut std::fs::File,
    bytes: &mut Vec<u8>,
    count: usize,
    path: &Path,
) -> Result<(), StoreError> {
    file.take(count as u64)
        .read_to_end(bytes)
        .map(|_| ())
        .map_err(io_error(path))
}

/// What `ShardFile::read` does with a section.
#[derive(Clone, Copy, PartialEq, Eq)]
pub(crate) enum Want {
    /// Read it and keep it.
    Keep,
    /// Read it through and check it against its checksum, keeping nothing.
    Check,
    /// Seek past it.
    Skip,
}

pub(crate) type SectionsRead = (Vec<u8>, Vec<Option<std::ops::Range<usize>>>);

/// The sections of `file` (positioned at the first), one after another, as `wanted` says:
/// the bytes kept, and per section where it is in them if kept.
pub(crate) fn read_sections(
    file: &mut std::fs::File,
    records: &[FileRecord],
    wanted: &dyn Fn(&str) -> Want,
    path: &Path,
) -> Result<SectionsRead, StoreError> {
    read_sections_into(file, records, wanted, path, Vec::new())
}

/// `read_sections` into `sections` (its bytes dropped, its room kept: a buffer one file
/// after another is read into touches no fresh memory), reserved once for every section
/// kept.
pub(crate) fn read_sections_into(
    file: &mut std::fs::File,
    records: &[FileRecord],
    wanted: &dyn Fn(&str) -> Want,
    path: &Path,
    mut sections: Vec<u8>,
) -> Result<SectionsRead, StoreError> {
    let cut_short = || StoreError::NotABake {
        path: path.to_path_buf(),
        reason: "not a whole relight shard file: it was cut short while it was read".into(),
    };
    sections.clear();
    let kept = records
        .iter()
        .filter(|r| wanted(&r.name) == Want::Keep)
        .fold(0usize, |sum, r| sum.saturating_add(r.bytes as usize));
    // The lengths were checked against the file's: no more than it holds is reserved.
    sections.reserve_exact(kept);
    let mut ranges = Vec::with_capacity(records.len());
    let mut buffer = Vec::new();
    for record in records {
        let length = record.bytes as usize;
        match wanted(&record.name) {
            Want::Keep => {
                let start = sections.len();
                read_more(file, &mut sections, length, path)?;
                if sections.len() != start + length {
                    return Err(cut_short());
                }
                ranges.push(Some(start..start + length));
            }
            Want::Check => {
                let mut hasher = xxhash_rust::xxh3::Xxh3::new();
                let mut left = length;
                while left > 0 {
                    buffer.clear();
                    read_more(file, &mut buffer, left.min(1 << 20), path)?;
                    if buffer.is_empty() {
                        return Err(cut_short());
                    }
                    hasher.update(&buffer);
                    left -= buffer.len();
                }
                if format!("{:016x}", hasher.digest()) != record.xxh3 {
                    return Err(StoreError::Corrupt {
                        path: path.to_path_buf(),
                        file: "shard".into(),
                        reason: format!("section '{}' fails its checksum", record.name),
                    });
                }
                ranges.push(None);
            }
            Want::Skip => {
                use std::io::Seek;
                file.seek(std::io::SeekFrom::Current(record.bytes as i64))
                    .map_err(io_error(path))?;
                ranges.push(None);
            }
        }
    }
    Ok((sections, ranges))
}

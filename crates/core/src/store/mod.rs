//! The bake on disk: a directory holding `manifest.json` (checksummed in `manifest.xxh3`) and
//! binary data files, each checksummed in the manifest. Written into a staging directory
//! beside the target and swapped into place (`replace`), so neither an interrupted write nor
//! a kill at any moment leaves a half-written bake, or none, where a reader would look.
//! Loading reads only regular files no longer than the manifest says, checks the format
//! version, the manifest's checksum and content (`validate`), every file's length and
//! checksum and the block layout, and names the cause of any mismatch. `reuse` bakes a scene
//! into a directory and tells whether a bake there is still current for it.

pub mod export;
pub mod indirect_file;
pub mod layout_file;
mod le_bytes;
pub mod manifest;
pub mod replace;
pub mod reuse;
mod sections;
mod shard_cells;
pub mod shard_file;
mod shard_limits;
mod sink;
mod validate;

use std::path::{Path, PathBuf};

use thiserror::Error;

use crate::bake::{Bake, Block, Term};
use manifest::{
    FileRecord, TermRecord, FORMAT_NAME, FORMAT_VERSION, MANIFEST_FILE, MANIFEST_SUM_FILE,
    TERMS_FILE, TEXELS_FILE,
};
pub use manifest::{Manifest, SceneRecord};

/// Why a bake (or a shard file) could not be saved or loaded. A load that fails never gives
/// part of a bake: the error names the directory, the file and what is wrong with it.
#[derive(Debug, Error)]
pub enum StoreError {
    /// A file or directory could not be created, read, written, synced or renamed.
    #[error("{path}")]
    Io {
        /// The file or directory at fault.
        path: PathBuf,
        /// The operating system's error.
        source: std::io::Error,
    },
    /// The path does not hold a relight bake (not a directory, no `"format"` in its
    /// manifest, not a shard file), or a record could not be written as JSON.
    #[error("{path} is not a relight bake: {reason}")]
    NotABake {
        /// The bake directory or shard file.
        path: PathBuf,
        /// What is missing or wrong.
        reason: String,
    },
    /// A bake of another format version than `FORMAT_VERSION`: it must be baked again.
    #[error("{path}: bake format version {found} is not supported (this build reads version {FORMAT_VERSION}); bake the scene again")]
    Version {
        /// The bake directory.
        path: PathBuf,
        /// The manifest's `format_version` (0 if absent).
        found: u32,
    },
    /// A shard file of another shard format version than `shard_file::SHARD_FORMAT_VERSION`
    /// (written by another build): its shards must be traced again.
    #[error("{path}: shard file format version {found} is not supported (this build reads versions {} to {}); trace the shards again with this build", shard_file::OLDEST_SHARD_FORMAT_VERSION, shard_file::SHARD_FORMAT_VERSION)]
    ShardVersion {
        /// The shard file.
        path: PathBuf,
        /// Its header's `shard_version` (1 if absent).
        found: u32,
    },
    /// A layout file (`layout_file`) that is not whole (truncated, no header), of another
    /// format, or laid out for another bake.
    #[error("{path} is not a usable cell layout file: {reason}")]
    Layout {
        /// The layout file.
        path: PathBuf,
        /// What is wrong with it.
        reason: String,
    },
    /// A file of the bake fails its checks: checksum, length, JSON, or consistency with the
    /// manifest.
    #[error("{path}: {file} is corrupt: {reason}")]
    Corrupt {
        /// The bake directory (or shard file).
        path: PathBuf,
        /// The file's name in the bake (`manifest.json`, `terms.bin`, …).
        file: String,
        /// What check it fails.
        reason: String,
    },
}

fn io_error(path: &Path) -> impl FnOnce(std::io::Error) -> StoreError + '_ {
    move |source| StoreError::Io {
        path: path.to_path_buf(),
        source,
    }
}

fn checksum(bytes: &[u8]) -> String {
    format!("{:016x}", xxhash_rust::xxh3::xxh3_64(bytes))
}

/// Writes `bake` to the directory `path`, replacing a previous bake there so that a reader
/// (or a crash at any moment) sees the old bake or the new one, whole (`replace`). Leftovers
/// of earlier saves to `path` that died are cleaned up first.
pub fn save(bake: &Bake, scene: SceneRecord, path: &Path) -> Result<Manifest, StoreError> {
    let staging = replace::Staging::new(path)?;
    let parent = path
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    std::fs::create_dir_all(parent).map_err(io_error(parent))?;
    let recovered = replace::recover(path, true)?;
    if recovered.removed > 0 {
        tracing::info!(
            "removed {} directories that interrupted saves of {} left",
            recovered.removed,
            path.display()
        );
    }
    let temporary = staging.temporary();
    let result = write_into(bake, scene, &temporary).and_then(|manifest| {
        replace::replace_dir(&staging, path)?;
        Ok(manifest)
    });
    if result.is_err() {
        let _ = std::fs::remove_dir_all(&temporary);
    }
    result
}

fn write_into(bake: &Bake, scene: SceneRecord, dir: &Path) -> Result<Manifest, StoreError> {
    std::fs::create_dir_all(dir).map_err(io_error(dir))?;
    // Each data file is written as it is encoded, hashed on the way, and synced: no file is
    // built whole in memory first. `terms.bin` is written beside the other two.
    let (terms, others) = rayon::join(
        || write_data(dir, TERMS_FILE, |out| put_terms(bake, out)),
        || -> Result<Vec<FileRecord>, StoreError> {
            let mut files = vec![write_data(dir, TEXELS_FILE, |out| {
                for &mesh in &bake.texel_mesh {
                    le_bytes::put_u32(out, mesh);
                }
            })?];
            if let Some(indirect) = &bake.indirect {
                files.push(write_data(dir, indirect_file::INDIRECT_FILE, |out| {
                    indirect_file::encode_into(indirect, out)
                })?);
            }
            Ok(files)
        },
    );
    let mut files = vec![terms?];
    files.extend(others?);
    let manifest = Manifest {
        format: FORMAT_NAME.into(),
        format_version: FORMAT_VERSION,
        scene,
        options: bake.options.clone(),
        atlas: bake.atlas,
        lights: bake.lights.clone(),
        objects: bake.objects.clone(),
        meshes: bake.meshes.clone(),
        terms: bake
            .terms
            .iter()
            .map(|t| TermRecord {
                light: t.light,
                condition: t.condition.clone(),
                tiles: t.blocks.iter().map(|b| b.tile).collect(),
            })
            .collect(),
        base_tiles: bake.base.iter().map(|b| b.tile).collect(),
        files,
        report: bake.report.clone(),
    };
    let text = serde_json::to_vec_pretty(&manifest).map_err(|e| StoreError::NotABake {
        path: dir.into(),
        reason: e.to_string(),
    })?;
    write_synced(&dir.join(MANIFEST_FILE), &text)?;
    write_synced(
        &dir.join(MANIFEST_SUM_FILE),
        format!("{}\n", checksum(&text)).as_bytes(),
    )?;
    Ok(manifest)
}

/// Writes the data file `name` into `dir` with what `encode` puts, synced: its record.
fn write_data(
    dir: &Path,
    name: &str,
    encode: impl FnOnce(&mut sink::Sink),
) -> Result<FileRecord, StoreError> {
    let mut out = sink::Sink::create(&dir.join(name))?;
    encode(&mut out);
    let (bytes, xxh3) = out.finish()?;
    replace::kill_point("staged");
    Ok(FileRecord {
        name: name.into(),
        bytes,
        xxh3,
    })
}

/// `terms.bin`: every term's blocks in order, then the base map's, as the manifest lists them.
fn put_terms(bake: &Bake, out: &mut impl le_bytes::Put) {
    let blocks = bake
        .terms
        .iter()
        .flat_map(|t| t.blocks.iter())
        .chain(bake.base.iter());
    for block in blocks {
        le_bytes::put_f32s(out, bake.block(block));
    }
}

fn write_synced(path: &Path, bytes: &[u8]) -> Result<(), StoreError> {
    use std::io::Write;
    let mut file = std::fs::File::create(path).map_err(io_error(path))?;
    file.write_all(bytes).map_err(io_error(path))?;
    file.sync_all().map_err(io_error(path))
}

/// Largest `manifest.json` read: a bake of 4096 lights and 10⁵ terms stays far below it.
pub const MAX_MANIFEST_BYTES: u64 = 256 << 20;

/// Reads one file of the bake at `path`: a regular file of at most `limit` bytes.
fn read_file(path: &Path, name: &str, limit: u64) -> Result<Vec<u8>, StoreError> {
    crate::files::read_bounded(&path.join(name), limit).map_err(|error| match error {
        crate::files::ReadError::Io { path, source } => StoreError::Io { path, source },
        other => corrupt(path, name, other.to_string()),
    })
}

/// Reads only the manifest (cheap: to check whether a bake is current), after checking it
/// against its checksum and its content for consistency (`validate`).
pub fn read_manifest(path: &Path) -> Result<Manifest, StoreError> {
    if !path.exists() {
        // A save that died between its two renames leaves the bake aside: put it back.
        replace::recover(path, false)?;
    }
    if !path.is_dir() {
        return Err(StoreError::NotABake {
            path: path.into(),
            reason: "not a directory".into(),
        });
    }
    let text = read_file(path, MANIFEST_FILE, MAX_MANIFEST_BYTES)?;
    let value: serde_json::Value =
        serde_json::from_slice(&text).map_err(|e| StoreError::Corrupt {
            path: path.into(),
            file: MANIFEST_FILE.into(),
            reason: e.to_string(),
        })?;
    if value.get("format").and_then(|f| f.as_str()) != Some(FORMAT_NAME) {
        return Err(StoreError::NotABake {
            path: path.into(),
            reason: format!("{MANIFEST_FILE} has no \"format\": \"{FORMAT_NAME}\""),
        });
    }
    let version = value
        .get("format_version")
        .and_then(|v| v.as_u64())
        .unwrap_or(0)
        .min(u32::MAX as u64) as u32;
    if version != FORMAT_VERSION {
        return Err(StoreError::Version {
            path: path.into(),
            found: version,
        });
    }
    let recorded = read_file(path, MANIFEST_SUM_FILE, 64)?;
    let recorded = String::from_utf8_lossy(&recorded);
    let sum = checksum(&text);
    if recorded.trim() != sum {
        return Err(corrupt(
            path,
            MANIFEST_FILE,
            format!(
                "checksum {sum} does not match the {:?} recorded in {MANIFEST_SUM_FILE} (edited after the bake?)",
                recorded.trim()
            ),
        ));
    }
    let manifest: Manifest = serde_json::from_value(value).map_err(|e| StoreError::Corrupt {
        path: path.into(),
        file: MANIFEST_FILE.into(),
        reason: e.to_string(),
    })?;
    validate::check_manifest(path, &manifest)?;
    Ok(manifest)
}

/// Loads a bake, verifying every data file against the manifest.
pub fn load(path: &Path) -> Result<(Bake, Manifest), StoreError> {
    let manifest = read_manifest(path)?;
    let corrupt = |file: &str, reason: String| corrupt(path, file, reason);
    let atlas = manifest.atlas;
    let block_len = (atlas.tile_size * atlas.tile_size * 3) as usize;
    let data = read_term_data(path, &manifest, block_len)?;
    let texel_mesh = read_texel_meshes(path, &manifest)?;
    validate::check_texel_meshes(path, &manifest, &texel_mesh)?;
    let mut blocks = BlockLayout {
        path,
        tile_count: atlas.tile_count() as u32,
        block_len: block_len as u64,
        offset: 0,
    };
    let mut terms = Vec::with_capacity(manifest.terms.len());
    for record in &manifest.terms {
        terms.push(Term {
            light: record.light,
            condition: record.condition.clone(),
            blocks: blocks.next(&record.tiles)?,
        });
    }
    let base = blocks.next(&manifest.base_tiles)?;
    let indirect = if manifest.options.bounces > 0 {
        let bytes = read_checked(path, &manifest, indirect_file::INDIRECT_FILE)?;
        let limits = indirect_file::Limits {
            texels: atlas.texel_count(),
            meshes: manifest.meshes.len() as u32,
            objects: manifest.objects.len() as u32,
        };
        Some(
            indirect_file::decode(&bytes, &limits)
                .map_err(|reason| corrupt(indirect_file::INDIRECT_FILE, reason))?,
        )
    } else {
        None
    };
    let bake = Bake {
        atlas,
        options: manifest.options.clone(),
        scene_hash: manifest.scene.hash.clone(),
        lights: manifest.lights.clone(),
        objects: manifest.objects.clone(),
        meshes: manifest.meshes.clone(),
        texel_mesh,
        terms,
        base,
        data,
        indirect,
        report: manifest.report.clone(),
    };
    Ok((bake, manifest))
}

fn corrupt(path: &Path, file: &str, reason: String) -> StoreError {
    StoreError::Corrupt {
        path: path.into(),
        file: file.into(),
        reason,
    }
}

/// Reads the data file `name` of the bake at `path`, checking its length and checksum
/// against the manifest.
fn read_checked(path: &Path, manifest: &Manifest, name: &str) -> Result<Vec<u8>, StoreError> {
    let record = manifest
        .files
        .iter()
        .find(|f| f.name == name)
        .ok_or_else(|| corrupt(path, MANIFEST_FILE, format!("lists no file {name}")))?;
    // Never more than the manifest says: a longer file is refused unread.
    let bytes = read_file(path, name, record.bytes)?;
    if bytes.len() as u64 != record.bytes {
        return Err(corrupt(
            path,
            name,
            format!(
                "{} bytes, the manifest says {} (truncated?)",
                bytes.len(),
                record.bytes
            ),
        ));
    }
    let sum = checksum(&bytes);
    if sum != record.xxh3 {
        return Err(corrupt(
            path,
            name,
            format!(
                "checksum {sum} does not match the manifest's {}",
                record.xxh3
            ),
        ));
    }
    Ok(bytes)
}

/// `terms.bin` as f32s: exactly the blocks the manifest lists, `block_len` values each.
fn read_term_data(
    path: &Path,
    manifest: &Manifest,
    block_len: usize,
) -> Result<Vec<f32>, StoreError> {
    let block_count: usize =
        manifest.terms.iter().map(|t| t.tiles.len()).sum::<usize>() + manifest.base_tiles.len();
    let term_bytes = read_checked(path, manifest, TERMS_FILE)?;
    if term_bytes.len() != block_count * block_len * 4 {
        return Err(corrupt(
            path,
            TERMS_FILE,
            format!(
                "{} bytes do not hold the {block_count} blocks the manifest lists",
                term_bytes.len()
            ),
        ));
    }
    let data: Vec<f32> = term_bytes
        .chunks_exact(4)
        .map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]]))
        .collect();
    match data.iter().position(|v| !(v.is_finite() && *v >= 0.0)) {
        Some(at) => Err(corrupt(
            path,
            TERMS_FILE,
            format!("value {at} is {}, not a finite light ≥ 0", data[at]),
        )),
        None => Ok(data),
    }
}

/// `texels.bin` as the mesh owning each texel (`u32::MAX`: none), one per atlas texel.
fn read_texel_meshes(path: &Path, manifest: &Manifest) -> Result<Vec<u32>, StoreError> {
    let atlas = manifest.atlas;
    let texel_bytes = read_checked(path, manifest, TEXELS_FILE)?;
    if texel_bytes.len() != atlas.texel_count() * 4 {
        return Err(corrupt(
            path,
            TEXELS_FILE,
            format!(
                "{} bytes for a {}×{} atlas",
                texel_bytes.len(),
                atlas.width,
                atlas.height
            ),
        ));
    }
    Ok(texel_bytes
        .chunks_exact(4)
        .map(|b| u32::from_le_bytes([b[0], b[1], b[2], b[3]]))
        .collect())
}

/// Hands out consecutive blocks of `terms.bin`, in manifest order.
struct BlockLayout<'a> {
    path: &'a Path,
    tile_count: u32,
    block_len: u64,
    offset: u64,
}

impl BlockLayout<'_> {
    /// The next blocks, one per tile of `tiles`, refusing tiles outside the atlas.
    fn next(&mut self, tiles: &[u32]) -> Result<Vec<Block>, StoreError> {
        tiles
            .iter()
            .map(|&tile| {
                if tile >= self.tile_count {
                    return Err(corrupt(
                        self.path,
                        MANIFEST_FILE,
                        format!("tile {tile} is outside the {} tiles", self.tile_count),
                    ));
                }
                let block = Block {
                    tile,
                    offset: self.offset,
                };
                self.offset += self.block_len;
                Ok(block)
            })
            .collect()
    }
}

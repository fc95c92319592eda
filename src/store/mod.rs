//! The bake on disk: a directory holding `manifest.json` and binary data files, each
//! checksummed in the manifest. Written into a temporary directory beside the target and
//! renamed into place, so an interrupted write never leaves a half-written bake where a
//! reader would take it for whole. Loading checks the format version, every file's length
//! and checksum, and the block layout, and names the cause of any mismatch. `reuse` bakes a
//! scene into a directory and tells whether a bake there is still current for it.

pub mod export;
pub mod indirect_file;
pub mod manifest;
pub mod reuse;

use std::path::{Path, PathBuf};

use thiserror::Error;

use crate::bake::{Bake, Block, Term};
use manifest::{
    FileRecord, TermRecord, FORMAT_NAME, FORMAT_VERSION, MANIFEST_FILE, TERMS_FILE, TEXELS_FILE,
};
pub use manifest::{Manifest, SceneRecord};

#[derive(Debug, Error)]
pub enum StoreError {
    #[error("{path}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{path} is not a relight bake: {reason}")]
    NotABake { path: PathBuf, reason: String },
    #[error("{path}: bake format version {found} is not supported (this build reads version {FORMAT_VERSION}); bake the scene again")]
    Version { path: PathBuf, found: u32 },
    #[error("{path}: {file} is corrupt: {reason}")]
    Corrupt {
        path: PathBuf,
        file: String,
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

/// Writes `bake` to the directory `path` (replacing a previous bake there).
pub fn save(bake: &Bake, scene: SceneRecord, path: &Path) -> Result<Manifest, StoreError> {
    let parent = path
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    std::fs::create_dir_all(parent).map_err(io_error(parent))?;
    let file_name = path
        .file_name()
        .ok_or_else(|| StoreError::NotABake {
            path: path.into(),
            reason: "the output path has no file name".into(),
        })?
        .to_string_lossy()
        .into_owned();
    let unique = format!(
        "{}-{}",
        std::process::id(),
        std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map(|d| d.as_nanos())
            .unwrap_or(0)
    );
    let temporary = parent.join(format!(".{file_name}.tmp-{unique}"));
    let result = write_into(bake, scene, &temporary).and_then(|manifest| {
        replace_dir(
            &temporary,
            path,
            &parent.join(format!(".{file_name}.old-{unique}")),
        )?;
        Ok(manifest)
    });
    if result.is_err() {
        let _ = std::fs::remove_dir_all(&temporary);
    }
    result
}

fn write_into(bake: &Bake, scene: SceneRecord, dir: &Path) -> Result<Manifest, StoreError> {
    std::fs::create_dir_all(dir).map_err(io_error(dir))?;
    let mut files = Vec::new();
    // terms.bin: every term's blocks in order, then the base map's, as the manifest lists them.
    let mut terms_bytes = Vec::with_capacity(bake.data.len() * 4);
    let blocks = bake
        .terms
        .iter()
        .flat_map(|t| t.blocks.iter())
        .chain(bake.base.iter());
    for block in blocks {
        for value in bake.block(block) {
            terms_bytes.extend_from_slice(&value.to_le_bytes());
        }
    }
    let texel_bytes: Vec<u8> = bake
        .texel_mesh
        .iter()
        .flat_map(|m| m.to_le_bytes())
        .collect();
    let indirect_bytes = bake.indirect.as_ref().map(indirect_file::encode);
    let mut data_files = vec![(TERMS_FILE, &terms_bytes), (TEXELS_FILE, &texel_bytes)];
    if let Some(bytes) = &indirect_bytes {
        data_files.push((indirect_file::INDIRECT_FILE, bytes));
    }
    for (name, bytes) in data_files {
        write_synced(&dir.join(name), bytes)?;
        files.push(FileRecord {
            name: name.into(),
            bytes: bytes.len() as u64,
            xxh3: checksum(bytes),
        });
    }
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
    Ok(manifest)
}

fn write_synced(path: &Path, bytes: &[u8]) -> Result<(), StoreError> {
    use std::io::Write;
    let mut file = std::fs::File::create(path).map_err(io_error(path))?;
    file.write_all(bytes).map_err(io_error(path))?;
    file.sync_all().map_err(io_error(path))
}

/// Moves `temporary` to `target`; an existing target is moved aside first and removed after.
fn replace_dir(temporary: &Path, target: &Path, aside: &Path) -> Result<(), StoreError> {
    let had_old = target.exists();
    if had_old {
        std::fs::rename(target, aside).map_err(io_error(target))?;
    }
    if let Err(source) = std::fs::rename(temporary, target) {
        if had_old {
            let _ = std::fs::rename(aside, target);
        }
        return Err(StoreError::Io {
            path: target.into(),
            source,
        });
    }
    if had_old {
        let _ = std::fs::remove_dir_all(aside);
    }
    crate::files::sync_parent(target).map_err(|error| StoreError::Io {
        path: error.path,
        source: error.source,
    })
}

/// Reads only the manifest (cheap: to check whether a bake is current).
pub fn read_manifest(path: &Path) -> Result<Manifest, StoreError> {
    let manifest_path = path.join(MANIFEST_FILE);
    if !path.is_dir() {
        return Err(StoreError::NotABake {
            path: path.into(),
            reason: "not a directory".into(),
        });
    }
    let text = std::fs::read(&manifest_path).map_err(io_error(&manifest_path))?;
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
        .unwrap_or(0) as u32;
    if version != FORMAT_VERSION {
        return Err(StoreError::Version {
            path: path.into(),
            found: version,
        });
    }
    serde_json::from_value(value).map_err(|e| StoreError::Corrupt {
        path: path.into(),
        file: MANIFEST_FILE.into(),
        reason: e.to_string(),
    })
}

/// Loads a bake, verifying every data file against the manifest.
pub fn load(path: &Path) -> Result<(Bake, Manifest), StoreError> {
    let manifest = read_manifest(path)?;
    let corrupt = |file: &str, reason: String| corrupt(path, file, reason);
    let atlas = manifest.atlas;
    for side in [atlas.width, atlas.height] {
        crate::scene::gltf::validate_atlas(side as u64, atlas.tile_size as u64)
            .map_err(|e| corrupt(MANIFEST_FILE, e.to_string()))?;
    }
    let block_len = (atlas.tile_size * atlas.tile_size * 3) as usize;
    let data = read_term_data(path, &manifest, block_len)?;
    let texel_mesh = read_texel_meshes(path, &manifest)?;
    check_references(path, &manifest, &texel_mesh)?;
    let mut blocks = BlockLayout {
        path,
        tile_count: atlas.tile_count() as u32,
        block_len: block_len as u64,
        offset: 0,
    };
    let mut terms = Vec::with_capacity(manifest.terms.len());
    for record in &manifest.terms {
        check_term(path, &manifest, record)?;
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
    let file_path = path.join(name);
    let bytes = std::fs::read(&file_path).map_err(io_error(&file_path))?;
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
    Ok(term_bytes
        .chunks_exact(4)
        .map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]]))
        .collect())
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

/// Every mesh index in the texel map, and every object index of a mesh or light, is in range.
fn check_references(
    path: &Path,
    manifest: &Manifest,
    texel_mesh: &[u32],
) -> Result<(), StoreError> {
    let (object_count, mesh_count) = (manifest.objects.len() as u32, manifest.meshes.len() as u32);
    if let Some(bad) = texel_mesh
        .iter()
        .find(|&&m| m != u32::MAX && m >= mesh_count)
    {
        return Err(corrupt(
            path,
            TEXELS_FILE,
            format!("names mesh {bad} of {mesh_count}"),
        ));
    }
    if manifest
        .meshes
        .iter()
        .any(|m| m.object.is_some_and(|o| o >= object_count))
        || manifest
            .lights
            .iter()
            .any(|l| l.emitter_object.is_some_and(|o| o >= object_count))
    {
        return Err(corrupt(
            path,
            MANIFEST_FILE,
            "a mesh or light names an object out of range".into(),
        ));
    }
    Ok(())
}

/// A term's light and objects are in range.
fn check_term(path: &Path, manifest: &Manifest, record: &TermRecord) -> Result<(), StoreError> {
    let object_count = manifest.objects.len() as u32;
    let condition = &record.condition;
    if record.light >= manifest.lights.len() as u32
        || condition
            .present
            .iter()
            .chain(&condition.absent)
            .any(|&m| m >= object_count)
    {
        return Err(corrupt(
            path,
            MANIFEST_FILE,
            format!(
                "a term names light {} or objects out of range",
                record.light
            ),
        ));
    }
    Ok(())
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

//! Layout files: the cells of a sharded bake, laid out once by stage `layout`
//! (`bake::shard::lay_out`) for every bounce shard, on disk until `merge`.
//!
//! `cells.layout` in the shard directory, written atomically (temporary file, rename), as
//! shard files are. Layout: the magic line `relight-layout\n`, a u32 header length, the JSON
//! header (`LayoutHeader`: the scene's record, the bake options, the atlas, the cell counts,
//! the gather probe's ray count, and per section its length and xxh3), then the one section
//! `layout`: the cells as a bounce shard's `layout` section holds them
//! (`indirect_file::encode_field`), so its checksum is the layout's digest
//! (`indirect_file::field_digest`), the one every bounce shard traced from the file records.
//!
//! Reading checks the magic, the header, the layout and bake format versions, the section's
//! length and checksum, that the file is of the bake it is read for (`LayoutFile::check_of`),
//! and every count and index of the cells against the scene, and names the file and the
//! cause.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use super::indirect_file::{decode_field, encode_field, Limits};
use super::le_bytes::Reader;
use super::manifest::{FileRecord, FORMAT_VERSION};
use super::sections::{read_more, read_sections, Want};
use super::shard_limits::ShardLimits;
use super::{checksum, io_error, SceneRecord, StoreError};
use crate::bake::shard::SharedLayout;
use crate::bake::BakeOptions;
use crate::scene::AtlasSpec;

/// The layout file's name in a shard directory.
pub const LAYOUT_FILE_NAME: &str = "cells.layout";
const MAGIC: &[u8] = b"relight-layout\n";
const FORMAT_NAME: &str = "relight-layout";
/// The layout file format this build writes and reads.
pub const LAYOUT_FORMAT_VERSION: u32 = 1;
/// The largest header a layout file may have.
const MAX_HEADER_BYTES: usize = 1 << 20;
/// The section holding the cells.
const LAYOUT: &str = "layout";

/// What a layout file says it is.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct LayoutHeader {
    /// Always `relight-layout`: another value is not a layout file.
    pub format: String,
    /// The bake format the layout is of (`manifest::FORMAT_VERSION`).
    pub format_version: u32,
    /// The layout file's own format (`LAYOUT_FORMAT_VERSION`).
    pub layout_version: u32,
    /// The scene the cells were laid out for, as a bake's manifest records it.
    pub scene: SceneRecord,
    /// The bake options they were laid out with.
    pub options: BakeOptions,
    /// The scene's atlas.
    pub atlas: AtlasSpec,
    /// Cells in all, front and back (for people reading the header).
    pub cells: u64,
    /// Of them, back cells.
    pub back_cells: u64,
    /// Rays the gather probe traced to lay the cells out.
    pub probe_rays: u64,
    /// Per section, in file order, its name, length and checksum.
    pub sections: Vec<FileRecord>,
}

/// Writes `layout` as `cells.layout` into the directory `dir` (made if missing), replacing
/// any there atomically; returns its path.
pub fn write(
    dir: &Path,
    layout: &SharedLayout,
    scene: &SceneRecord,
    options: &BakeOptions,
    atlas: AtlasSpec,
) -> Result<PathBuf, StoreError> {
    let cells = encode_field(&layout.field);
    let header = LayoutHeader {
        format: FORMAT_NAME.into(),
        format_version: FORMAT_VERSION,
        layout_version: LAYOUT_FORMAT_VERSION,
        scene: scene.clone(),
        options: options.clone(),
        atlas,
        cells: layout.field.cell_count() as u64,
        back_cells: layout.field.back_of.len() as u64,
        probe_rays: layout.probe_rays,
        sections: vec![FileRecord {
            name: LAYOUT.into(),
            bytes: cells.len() as u64,
            xxh3: checksum(&cells),
        }],
    };
    let json = serde_json::to_vec(&header).map_err(|e| StoreError::Layout {
        path: dir.join(LAYOUT_FILE_NAME),
        reason: format!("the layout file's header cannot be written: {e}"),
    })?;
    let length = (json.len() as u32).to_le_bytes();
    std::fs::create_dir_all(dir).map_err(io_error(dir))?;
    let path = dir.join(LAYOUT_FILE_NAME);
    let parts: [&[u8]; 4] = [MAGIC, &length, &json, &cells];
    crate::files::write_atomic_parts(&path, &parts).map_err(|e| StoreError::Io {
        path: e.path,
        source: e.source,
    })?;
    Ok(path)
}

/// The layout files (`cells.layout`) in the directories `dirs`, in the order given.
pub fn layout_paths(dirs: &[PathBuf]) -> Vec<PathBuf> {
    dirs.iter()
        .map(|dir| dir.join(LAYOUT_FILE_NAME))
        .filter(|path| path.exists())
        .collect()
}

/// A layout file read whole, its header and its section's checksum checked; the cells not
/// yet decoded.
pub struct LayoutFile {
    /// Where it was read from.
    pub path: PathBuf,
    /// Its header, checked.
    pub header: LayoutHeader,
    /// Its `layout` section.
    cells: Vec<u8>,
    /// The section's checksum: the layout's digest.
    digest: u64,
}

impl LayoutFile {
    /// Reads the file at `path` whole and checks its magic, header, versions, length and
    /// checksum.
    pub fn open(path: &Path) -> Result<LayoutFile, StoreError> {
        let unusable = |reason: String| StoreError::Layout {
            path: path.to_path_buf(),
            reason,
        };
        let mut file = std::fs::File::open(path).map_err(io_error(path))?;
        let file_bytes = file.metadata().map_err(io_error(path))?.len();
        let mut bytes = Vec::new();
        read_more(&mut file, &mut bytes, MAGIC.len() + 4, path)?;
        if !bytes.starts_with(MAGIC) {
            return Err(unusable(
                "it is no whole layout file: it does not start with 'relight-layout'".into(),
            ));
        }
        let length = Reader::new(&bytes[MAGIC.len()..]).u32().map_err(unusable)? as usize;
        if length > MAX_HEADER_BYTES {
            return Err(unusable(format!("a header of {length} bytes")));
        }
        read_more(&mut file, &mut bytes, length, path)?;
        let json = Reader::new(&bytes[MAGIC.len() + 4..])
            .take(length)
            .map_err(unusable)?;
        let header: LayoutHeader = serde_json::from_slice(json)
            .map_err(|e| unusable(format!("its header does not read: {e}")))?;
        check_versions(&header).map_err(unusable)?;
        let [record] = header.sections.as_slice() else {
            return Err(unusable("it does not hold exactly one section".into()));
        };
        if record.name != LAYOUT {
            return Err(unusable(format!("its section is '{}'", record.name)));
        }
        let found = file_bytes.saturating_sub((MAGIC.len() + 4 + length) as u64);
        if record.bytes != found {
            return Err(unusable(format!(
                "its section should take {} bytes, the file holds {found} (truncated or appended to)",
                record.bytes
            )));
        }
        let digest = u64::from_str_radix(&record.xxh3, 16)
            .map_err(|_| unusable(format!("its checksum '{}'", record.xxh3)))?;
        let (cells, _) = read_sections(&mut file, &header.sections, &|_| Want::Keep, path)?;
        if checksum(&cells) != record.xxh3 {
            return Err(StoreError::Corrupt {
                path: path.to_path_buf(),
                file: "layout".into(),
                reason: format!("section '{LAYOUT}' fails its checksum"),
            });
        }
        Ok(LayoutFile {
            path: path.to_path_buf(),
            header,
            cells,
            digest,
        })
    }

    /// That the cells were laid out for the bake of `scene` (record: path, content,
    /// overrides) with `options` on `atlas`: else an error naming the file.
    pub fn check_of(
        &self,
        scene: &SceneRecord,
        options: &BakeOptions,
        atlas: AtlasSpec,
    ) -> Result<(), StoreError> {
        let header = &self.header;
        if header.scene == *scene && header.options == *options && header.atlas == atlas {
            return Ok(());
        }
        let what = if header.scene != *scene {
            "another scene (its path, content or overrides differ)"
        } else if header.options != *options {
            "other bake options"
        } else {
            "another atlas"
        };
        Err(StoreError::Layout {
            path: self.path.clone(),
            reason: format!(
                "it is the cell layout of another bake, laid out for {what} than this bake's: run stage layout again, or remove it"
            ),
        })
    }

    /// The cells, decoded and checked against the scene's `limits`, with their digest and
    /// the gather probe's ray count.
    pub fn read(&self, limits: &ShardLimits) -> Result<SharedLayout, StoreError> {
        let limits = Limits {
            texels: limits.atlas_texels as usize,
            meshes: limits.meshes,
            objects: limits.objects,
        };
        let field = decode_field(&self.cells, &limits).map_err(|e| StoreError::Corrupt {
            path: self.path.clone(),
            file: "layout".into(),
            reason: format!("its cell layout {e}"),
        })?;
        Ok(SharedLayout {
            field,
            digest: self.digest,
            probe_rays: self.header.probe_rays,
        })
    }
}

/// That `header` is a layout file's, of the layout and bake formats this build reads.
fn check_versions(header: &LayoutHeader) -> Result<(), String> {
    if header.format != FORMAT_NAME {
        return Err(format!("its format is '{}'", header.format));
    }
    if header.layout_version != LAYOUT_FORMAT_VERSION {
        return Err(format!(
            "layout file format version {} is not supported (this build reads version {LAYOUT_FORMAT_VERSION}); run stage layout again with this build",
            header.layout_version
        ));
    }
    if header.format_version != FORMAT_VERSION {
        return Err(format!(
            "it is of bake format version {}, this build bakes version {FORMAT_VERSION}; run stage layout again with this build",
            header.format_version
        ));
    }
    Ok(())
}

//! Shard files: what one shard of a bake traced (`bake::shard`), on disk until `merge`.
//!
//! `direct-I-of-N.shard` and `bounce-I-of-N.shard`, written atomically (a reader sees a
//! whole file or none). Layout: the magic line `relight-shard\n`, a u32 header length, the
//! JSON header (`ShardHeader`: stage, shard, the scene's record and the bake options, the
//! atlas, and per section its length and xxh3), then the sections, little-endian:
//!
//! - direct, section `light`: per tile (in tile order) its id and `tile_size²` f32 of
//!   unshadowed light; section `terms`: per tile its id, shadow rays (u64) and terms (count,
//!   then per term its light, its condition as |P|, |A| and ids, and `tile_size² × 3` f32).
//! - bounce, section `cells`: the layout's cell count, then per cell its id, its rays' stats
//!   (4 × u64), lost hits (count, then cell, texel, 3 × f32 albedo) and candidates (count,
//!   then source, condition, count); then section `layout`, last: the cell layout it traced
//!   (`indirect_file::encode_field`), the same in every bounce shard of one bake, so its
//!   checksum is the layout's digest (`indirect_file::field_digest`) and `merge` decodes one
//!   shard's layout and of the others only checks the bytes against their digests, which
//!   must be the same (`ShardFile::open_without_layout`). A bounce shard traced with the
//!   layout of stage `layout` (`layout_file`) has instead a section `layout_digest`: that
//!   layout's digest (u64), the layout itself in the layout file.
//!
//! Reading checks the magic, the header, the shard format version (`SHARD_FORMAT_VERSION`:
//! files of another version are refused, to be traced again), every section's length and
//! checksum, and every count and index against the scene it is read for, and names the file
//! and the cause.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use super::indirect_file::{decode_field, encode_field, Limits};
use super::le_bytes::{put_condition, put_f32s, put_u32, put_u64, Reader};
use super::manifest::{FileRecord, FORMAT_VERSION};
use super::sections::{read_more, read_sections_into, Want};
use super::shard_cells;
pub use super::shard_limits::ShardLimits;
use super::{checksum, io_error, SceneRecord, StoreError};
use crate::bake::shard::{BounceShard, DirectShard, ShardLayout, ShardSpec};
use crate::bake::{BakeOptions, Condition, TileOutput};
use crate::scene::AtlasSpec;

const MAGIC: &[u8] = b"relight-shard\n";
const FORMAT_NAME: &str = "relight-shard";
/// The largest header a shard file may have.
const MAX_HEADER_BYTES: usize = 1 << 20;
/// The shard file layout this build writes: 3 since a bounce shard traced from a layout file
/// may record the layout's digest alone (section `layout_digest`); 2 carried the layout
/// always, 1 not at all.
pub const SHARD_FORMAT_VERSION: u32 = 3;
/// The oldest shard file layout this build reads (a version 2 file is a version 3 file that
/// carries its layout).
pub const OLDEST_SHARD_FORMAT_VERSION: u32 = 2;
/// The bounce shard's section holding its cell layout, last in the file.
const LAYOUT: &str = "layout";
/// Instead of `layout`, a bounce shard's section holding the layout's digest alone (u64): the
/// layout file's (`layout_file`) that it traced.
const LAYOUT_DIGEST: &str = "layout_digest";

fn first_shard_version() -> u32 {
    1
}

/// A shard's stage.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Stage {
    /// The tiles' direct light (and unshadowed light).
    Direct,
    /// The cells' bounce rays.
    Bounce,
}

impl std::str::FromStr for Stage {
    type Err = String;

    fn from_str(text: &str) -> Result<Stage, String> {
        match text {
            "direct" => Ok(Stage::Direct),
            "bounce" => Ok(Stage::Bounce),
            other => Err(format!("'{other}' is not a stage (direct or bounce)")),
        }
    }
}

impl Stage {
    /// The stage as the command line and shard file names spell it: `direct` or `bounce`.
    pub fn name(self) -> &'static str {
        match self {
            Stage::Direct => "direct",
            Stage::Bounce => "bounce",
        }
    }
}

/// What a shard file says it is.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ShardHeader {
    /// Always `relight-shard`: another value is not a shard file.
    pub format: String,
    /// The bake format the shard is of (`manifest::FORMAT_VERSION`).
    pub format_version: u32,
    /// The shard file's own layout (`SHARD_FORMAT_VERSION`; 1 if absent).
    #[serde(default = "first_shard_version")]
    pub shard_version: u32,
    /// Which stage traced it.
    pub stage: Stage,
    /// The shard's index I, below `count`.
    pub index: u32,
    /// The number of shards N the bake is split into.
    pub count: u32,
    /// The scene the shard was traced for, as a bake's manifest records it.
    pub scene: SceneRecord,
    /// The bake options it was traced with.
    pub options: BakeOptions,
    /// The scene's atlas.
    pub atlas: AtlasSpec,
    /// Per section, in file order, its name, length and checksum.
    pub sections: Vec<FileRecord>,
}

impl ShardHeader {
    /// `index` of `count` as a shard spec; an error if they are out of range.
    fn spec(&self) -> Result<ShardSpec, String> {
        ShardSpec::new(self.index, self.count).map_err(|e| e.to_string())
    }

    /// Whether this shard is of the bake of `scene` (record: path, content, overrides) with
    /// `options` on `atlas`.
    pub fn is_of(&self, scene: &SceneRecord, options: &BakeOptions, atlas: AtlasSpec) -> bool {
        self.scene == *scene && self.options == *options && self.atlas == atlas
    }

    /// Whether this shard is of the same bake as `other` (scene, overrides, options, atlas).
    pub fn same_bake(&self, other: &ShardHeader) -> bool {
        self.is_of(&other.scene, &other.options, other.atlas)
    }
}

/// The file name of a shard: `direct-I-of-N.shard`.
pub fn file_name(stage: Stage, spec: ShardSpec) -> String {
    format!(
        "{}-{}-of-{}.shard",
        stage.name(),
        spec.index(),
        spec.count()
    )
}

/// Writes a direct shard into the directory `dir` (made if missing); returns its path.
pub fn write_direct(
    dir: &Path,
    shard: &DirectShard,
    scene: &SceneRecord,
    options: &BakeOptions,
    atlas: AtlasSpec,
) -> Result<PathBuf, StoreError> {
    // Each section's room reserved exactly: it is never moved while it grows.
    let light_bytes: usize = shard.tiles.iter().map(|t| 4 + 4 * t.unshadowed.len()).sum();
    let term_bytes: usize = (shard.tiles.iter())
        .map(|t| {
            let term = |((_, c), v): &((u32, Condition), Vec<f32>)| {
                12 + 4 * (c.present.len() + c.absent.len() + v.len())
            };
            16 + t.terms.iter().map(term).sum::<usize>()
        })
        .sum();
    let mut light = Vec::with_capacity(light_bytes);
    let mut terms = Vec::with_capacity(term_bytes);
    for tile in &shard.tiles {
        put_u32(&mut light, tile.tile);
        put_f32s(&mut light, &tile.unshadowed);
        put_u32(&mut terms, tile.tile);
        put_u64(&mut terms, tile.shadow_rays);
        put_u32(&mut terms, tile.terms.len() as u32);
        for ((light_index, condition), values) in &tile.terms {
            put_u32(&mut terms, *light_index);
            put_condition(&mut terms, condition);
            put_f32s(&mut terms, values);
        }
    }
    let header = header(Stage::Direct, shard.spec, scene, options, atlas);
    write(dir, header, vec![("light", light), ("terms", terms)])
}

/// Writes a bounce shard into the directory `dir` (made if missing); returns its path.
pub fn write_bounce(
    dir: &Path,
    shard: &BounceShard,
    scene: &SceneRecord,
    options: &BakeOptions,
    atlas: AtlasSpec,
) -> Result<PathBuf, StoreError> {
    let layout = match &shard.layout {
        ShardLayout::Whole { field, .. } => (LAYOUT, encode_field(field)),
        ShardLayout::Digest(digest) => (LAYOUT_DIGEST, digest.to_le_bytes().to_vec()),
    };
    let header = header(Stage::Bounce, shard.spec, scene, options, atlas);
    write(
        dir,
        header,
        vec![("cells", shard_cells::encode(shard)), layout],
    )
}

fn header(
    stage: Stage,
    spec: ShardSpec,
    scene: &SceneRecord,
    options: &BakeOptions,
    atlas: AtlasSpec,
) -> ShardHeader {
    ShardHeader {
        format: FORMAT_NAME.into(),
        format_version: FORMAT_VERSION,
        shard_version: SHARD_FORMAT_VERSION,
        stage,
        index: spec.index(),
        count: spec.count(),
        scene: scene.clone(),
        options: options.clone(),
        atlas,
        sections: Vec::new(),
    }
}

fn write(
    dir: &Path,
    mut header: ShardHeader,
    sections: Vec<(&str, Vec<u8>)>,
) -> Result<PathBuf, StoreError> {
    header.sections = sections
        .iter()
        .map(|(name, bytes)| FileRecord {
            name: name.to_string(),
            bytes: bytes.len() as u64,
            xxh3: checksum(bytes),
        })
        .collect();
    let json = serde_json::to_vec(&header).map_err(|e| StoreError::NotABake {
        path: dir.to_path_buf(),
        reason: format!("the shard header cannot be written: {e}"),
    })?;
    let length = (json.len() as u32).to_le_bytes();
    let mut parts: Vec<&[u8]> = vec![MAGIC, &length, &json];
    parts.extend(sections.iter().map(|(_, bytes)| bytes.as_slice()));
    std::fs::create_dir_all(dir).map_err(io_error(dir))?;
    let spec = header.spec().map_err(|reason| StoreError::NotABake {
        path: dir.to_path_buf(),
        reason,
    })?;
    let path = dir.join(file_name(header.stage, spec));
    crate::files::write_atomic_parts(&path, &parts).map_err(|e| StoreError::Io {
        path: e.path,
        source: e.source,
    })?;
    Ok(path)
}

/// A shard file read whole, its header checked; its sections not yet decoded.
pub struct ShardFile {
    /// Where it was read from.
    pub path: PathBuf,
    /// Its header, checked.
    pub header: ShardHeader,
    spec: ShardSpec,
    /// The sections read, one after another.
    bytes: Vec<u8>,
    /// Per section of the header, where it is in `bytes`, if it was read.
    ranges: Vec<Option<std::ops::Range<usize>>>,
}

/// Every shard file (`*.shard`) in the directories `dirs`, sorted by path.
pub fn shard_paths(dirs: &[PathBuf]) -> Result<Vec<PathBuf>, StoreError> {
    let mut paths = Vec::new();
    for dir in dirs {
        for entry in std::fs::read_dir(dir).map_err(io_error(dir))? {
            let path = entry.map_err(io_error(dir))?.path();
            if path.extension().is_some_and(|e| e == "shard") {
                paths.push(path);
            }
        }
    }
    paths.sort();
    Ok(paths)
}

impl ShardFile {
    /// Reads the file at `path` whole and checks its magic, header and section lengths.
    pub fn open(path: &Path) -> Result<ShardFile, StoreError> {
        ShardFile::read(path, &|_| Want::Keep, Vec::new())
    }

    /// `open` (`open_without_layout` unless `whole`) into `buffer`, whose room is kept
    /// (`into_buffer` gives it back): a merge reads every shard into a few buffers.
    pub fn open_into(path: &Path, whole: bool, buffer: Vec<u8>) -> Result<ShardFile, StoreError> {
        if whole {
            ShardFile::read(path, &|_| Want::Keep, buffer)
        } else {
            ShardFile::read(path, &without_layout, buffer)
        }
    }

    /// The buffer its sections were read into, for the next file (`open_into`).
    pub fn into_buffer(self) -> Vec<u8> {
        self.bytes
    }

    /// `open`, but a bounce shard's cell layout is only checked against its checksum, not
    /// kept: that checksum, the layout's digest, stands for it (`read_bounce` gives
    /// `ShardLayout::Digest`). What a merge reads of every bounce shard but one.
    pub fn open_without_layout(path: &Path) -> Result<ShardFile, StoreError> {
        ShardFile::read(path, &without_layout, Vec::new())
    }

    /// `open`, but of a direct shard only its unshadowed light (`read_light`, all the
    /// bounce stage needs of it) is read.
    pub fn open_light(path: &Path) -> Result<ShardFile, StoreError> {
        let light = |name: &str| {
            if name == "light" {
                Want::Keep
            } else {
                Want::Skip
            }
        };
        ShardFile::read(path, &light, Vec::new())
    }

    /// `open`, reading no section: the header alone, checked.
    pub fn open_header(path: &Path) -> Result<ShardFile, StoreError> {
        ShardFile::read(path, &|_| Want::Skip, Vec::new())
    }

    /// `open`, keeping, checking or skipping over each section as `wanted` says.
    fn read(
        path: &Path,
        wanted: &dyn Fn(&str) -> Want,
        buffer: Vec<u8>,
    ) -> Result<ShardFile, StoreError> {
        let mut file = std::fs::File::open(path).map_err(io_error(path))?;
        let file_bytes = file.metadata().map_err(io_error(path))?.len();
        let not_a_shard = |reason: String| StoreError::NotABake {
            path: path.to_path_buf(),
            reason: format!("not a whole relight shard file: {reason}"),
        };
        let mut bytes = Vec::new();
        read_more(&mut file, &mut bytes, MAGIC.len() + 4, path)?;
        if !bytes.starts_with(MAGIC) {
            return Err(not_a_shard("it does not start with 'relight-shard'".into()));
        }
        let length = Reader::new(&bytes[MAGIC.len()..])
            .u32()
            .map_err(not_a_shard)? as usize;
        if length > MAX_HEADER_BYTES {
            return Err(not_a_shard(format!("a header of {length} bytes")));
        }
        let payload = MAGIC.len() + 4 + length;
        read_more(&mut file, &mut bytes, length, path)?;
        let json = Reader::new(&bytes[MAGIC.len() + 4..])
            .take(length)
            .map_err(not_a_shard)?;
        let header: ShardHeader = serde_json::from_slice(json)
            .map_err(|e| not_a_shard(format!("its header does not read: {e}")))?;
        check_versions(path, &header).map_err(|e| {
            e.unwrap_or_else(|| not_a_shard(format!("its format is '{}'", header.format)))
        })?;
        let spec = header.spec().map_err(not_a_shard)?;
        let expected: u64 = header.sections.iter().map(|s| s.bytes).sum();
        let found = file_bytes.saturating_sub(payload as u64);
        if expected != found {
            return Err(not_a_shard(format!(
                "its sections should take {expected} bytes, the file holds {found} (truncated or appended to)"
            )));
        }
        let (sections, ranges) =
            read_sections_into(&mut file, &header.sections, wanted, path, buffer)?;
        Ok(ShardFile {
            path: path.to_path_buf(),
            header,
            spec,
            bytes: sections,
            ranges,
        })
    }

    /// The bytes of section `name`, checksum checked.
    fn section(&self, name: &str) -> Result<&[u8], StoreError> {
        let Some(at) = self.header.sections.iter().position(|s| s.name == name) else {
            return Err(self.corrupt(format!("it has no section '{name}'")));
        };
        let Some(bytes) = self.ranges[at].clone().and_then(|r| self.bytes.get(r)) else {
            return Err(self.corrupt(format!("its section '{name}' was not read")));
        };
        if checksum(bytes) != self.header.sections[at].xxh3 {
            return Err(self.corrupt(format!("section '{name}' fails its checksum")));
        }
        Ok(bytes)
    }

    /// Whether section `name` is there and was read.
    fn has_read(&self, name: &str) -> bool {
        self.header
            .sections
            .iter()
            .position(|s| s.name == name)
            .is_some_and(|at| self.ranges[at].is_some())
    }

    fn corrupt(&self, reason: String) -> StoreError {
        StoreError::Corrupt {
            path: self.path.clone(),
            file: "shard".into(),
            reason,
        }
    }

    /// Which shard of how many this is (from the header, checked).
    fn spec(&self) -> ShardSpec {
        self.spec
    }

    fn expect_stage(&self, stage: Stage) -> Result<(), StoreError> {
        if self.header.stage == stage {
            Ok(())
        } else {
            Err(self.corrupt(format!(
                "it is a {} shard, not a {} shard",
                self.header.stage.name(),
                stage.name()
            )))
        }
    }

    /// A direct shard's tiles with their unshadowed light alone (no terms): what the bounce
    /// stage lays its cells out by.
    pub fn read_light(&self, limits: &ShardLimits) -> Result<DirectShard, StoreError> {
        self.expect_stage(Stage::Direct)?;
        let mut reader = Reader::new(self.section("light")?);
        let mut tiles = Vec::new();
        while reader.left() > 0 {
            let tile = self.tile_id(&mut reader, limits)?;
            let unshadowed = reader
                .f32s(limits.tile_texels)
                .map_err(|e| self.corrupt(e))?;
            tiles.push(TileOutput {
                tile,
                terms: Vec::new(),
                shadow_rays: 0,
                unshadowed,
            });
        }
        Ok(DirectShard {
            spec: self.spec(),
            tiles,
        })
    }

    /// A direct shard whole.
    pub fn read_direct(&self, limits: &ShardLimits) -> Result<DirectShard, StoreError> {
        let mut shard = self.read_light(limits)?;
        let mut reader = Reader::new(self.section("terms")?);
        let bad = |e: String| self.corrupt(e);
        for output in &mut shard.tiles {
            let tile = self.tile_id(&mut reader, limits)?;
            if tile != output.tile {
                return Err(bad(format!(
                    "its sections list tiles {} and {tile} in the same place",
                    output.tile
                )));
            }
            output.shadow_rays = reader.u64().map_err(bad)?;
            let count = reader
                .count(12 + 12 * limits.tile_texels, "terms")
                .map_err(bad)?;
            for _ in 0..count {
                let light = reader.u32().map_err(bad)?;
                if light >= limits.lights {
                    return Err(bad(format!(
                        "a term of light {light}, of {}",
                        limits.lights
                    )));
                }
                let condition = reader.condition(limits.objects).map_err(bad)?;
                let values = reader.f32s(3 * limits.tile_texels).map_err(bad)?;
                output.terms.push(((light, condition), values));
            }
        }
        if reader.left() > 0 {
            return Err(bad(
                "its terms section holds more tiles than its light".into()
            ));
        }
        Ok(shard)
    }

    /// A bounce shard whole.
    pub fn read_bounce(&self, limits: &ShardLimits) -> Result<BounceShard, StoreError> {
        self.expect_stage(Stage::Bounce)?;
        let (cell_count, cells) =
            shard_cells::decode(self.section("cells")?, limits.objects, limits.atlas_texels)
                .map_err(|e| self.corrupt(e))?;
        Ok(BounceShard {
            spec: self.spec(),
            cell_count,
            layout: self.layout(limits)?,
            cells,
        })
    }

    /// A bounce shard's cell layout: whole, or its digest alone if it was left unread
    /// (`open_without_layout`) or the shard recorded only that (`layout_digest`).
    fn layout(&self, limits: &ShardLimits) -> Result<ShardLayout, StoreError> {
        let Some(record) = self.header.sections.iter().find(|s| s.name == LAYOUT) else {
            if !self.header.sections.iter().any(|s| s.name == LAYOUT_DIGEST) {
                return Err(self.corrupt(format!("it has no section '{LAYOUT}'")));
            }
            let digest = Reader::new(self.section(LAYOUT_DIGEST)?)
                .u64()
                .map_err(|e| self.corrupt(format!("its layout digest: {e}")))?;
            return Ok(ShardLayout::Digest(digest));
        };
        let digest = u64::from_str_radix(&record.xxh3, 16)
            .map_err(|_| self.corrupt(format!("its layout's checksum '{}'", record.xxh3)))?;
        if !self.has_read(LAYOUT) {
            return Ok(ShardLayout::Digest(digest));
        }
        let limits = Limits {
            texels: limits.atlas_texels as usize,
            meshes: limits.meshes,
            objects: limits.objects,
        };
        let field = decode_field(self.section(LAYOUT)?, &limits)
            .map_err(|e| self.corrupt(format!("its cell layout {e}")))?;
        Ok(ShardLayout::Whole {
            field,
            digest: Some(digest),
        })
    }

    fn tile_id(&self, reader: &mut Reader, limits: &ShardLimits) -> Result<u32, StoreError> {
        let tile = reader.u32().map_err(|e| self.corrupt(e))?;
        if tile >= limits.tiles {
            return Err(self.corrupt(format!("tile {tile} of {}", limits.tiles)));
        }
        Ok(tile)
    }
}

/// What `ShardFile::open_without_layout` does with each section: keeps all but the layout,
/// which it checks only.
fn without_layout(name: &str) -> Want {
    if name == LAYOUT {
        Want::Check
    } else {
        Want::Keep
    }
}

/// That `header` is a shard file's of the bake and shard formats this build reads: `Err(None)`
/// for another format name (the caller says it is no shard file), else the version refused.
fn check_versions(path: &Path, header: &ShardHeader) -> Result<(), Option<StoreError>> {
    if header.format != FORMAT_NAME {
        return Err(None);
    }
    if !(OLDEST_SHARD_FORMAT_VERSION..=SHARD_FORMAT_VERSION).contains(&header.shard_version) {
        return Err(Some(StoreError::ShardVersion {
            path: path.to_path_buf(),
            found: header.shard_version,
        }));
    }
    if header.format_version != FORMAT_VERSION {
        return Err(Some(StoreError::Version {
            path: path.to_path_buf(),
            found: header.format_version,
        }));
    }
    Ok(())
}

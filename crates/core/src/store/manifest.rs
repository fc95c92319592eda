//! `manifest.json`: everything about a bake except the bulk data, which lives in checksummed
//! binary files beside it. Term blocks are laid out in `terms.bin` in manifest order (every
//! term's tiles in turn, then the base map's), `tile_size² × 3` little-endian f32 each.
//! `manifest.xxh3` beside it holds the manifest's own checksum.

use serde::{Deserialize, Serialize};

use crate::bake::{BakeOptions, BakeReport, BakedLight, BakedMesh, Condition};
use crate::scene::{AtlasSpec, ToggleableObject};

/// The manifest's `"format"`: a directory whose manifest lacks it is not a bake.
pub(crate) const FORMAT_NAME: &str = "relight-bake";
/// The bake format this build writes and reads; a bake of any other version is refused.
/// 2: `manifest.xxh3` holds the manifest's checksum (bakes of version 1 are baked again).
/// 3: a cell of a multi-material mesh reflects with its own material's albedo, not the
/// mesh's mean (bakes of version 2 are baked again).
/// 4: double-sided surfaces have back cells (`indirect.bin` counts them; bakes of version 3
/// are baked again).
/// 5: cells are also cut where the first bounce a texel gathers jumps (`cells::gather_probe`),
/// so a version-4 bake's cells are not the ones `rebake` lays out (baked again).
pub const FORMAT_VERSION: u32 = 5;
/// The manifest's file name in the bake directory.
pub(crate) const MANIFEST_FILE: &str = "manifest.json";
/// The xxh3-64 of `manifest.json`'s bytes, hex, written after it.
pub const MANIFEST_SUM_FILE: &str = "manifest.xxh3";
/// Every term's and the base map's blocks: `tile_size² × 3` little-endian f32 (lux,
/// linear RGB) per block, in manifest order.
pub(crate) const TERMS_FILE: &str = "terms.bin";
/// The mesh owning each atlas texel, row-major: one little-endian u32 per texel, `u32::MAX`
/// for none.
pub(crate) const TEXELS_FILE: &str = "texels.bin";

/// A bake's `manifest.json`: what was baked, how, and where its data lies in the binary
/// files. Loading checks it against its checksum and for consistency before any data file
/// is read.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Manifest {
    /// Always `FORMAT_NAME`.
    pub format: String,
    /// The format version the bake was written in (`FORMAT_VERSION`).
    pub format_version: u32,
    /// The scene the bake came from and how it was loaded.
    pub scene: SceneRecord,
    /// The options it was baked with.
    pub options: BakeOptions,
    /// The atlas and its tiles.
    pub atlas: AtlasSpec,
    /// The lights, in the scene's order (terms index them).
    pub lights: Vec<BakedLight>,
    /// The toggleable objects, by `ObjectId`.
    pub objects: Vec<ToggleableObject>,
    /// The meshes, in the scene's order (`texels.bin` indexes them).
    pub meshes: Vec<BakedMesh>,
    /// Every term: its light, condition and the tiles it has blocks on, in `terms.bin` order.
    pub terms: Vec<TermRecord>,
    /// The tiles the base map B has blocks on, stored after every term's.
    pub base_tiles: Vec<u32>,
    /// Every data file of the bake with its length and checksum.
    pub files: Vec<FileRecord>,
    /// What the baker noticed and how long it took.
    pub report: BakeReport,
}

/// Where the bake came from: enough to tell whether it is still current.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SceneRecord {
    /// The scene path as given to `bake`.
    pub path: String,
    /// xxh3-64 of the scene file and every file it references.
    pub hash: String,
    /// Command-line overrides the scene was loaded with (marks, atlas), as text.
    pub overrides: serde_json::Value,
    /// The unwrapper and version (`scene::unwrap::UNWRAPPER`) that made light-map UVs, when
    /// any mesh was unwrapped; absent otherwise, so bakes of file UVs made before it stay
    /// current.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub unwrapper: Option<String>,
}

/// One term of the bake as the manifest lists it: its data is one block per tile in
/// `terms.bin`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TermRecord {
    /// Index into `Manifest::lights`.
    pub light: u32,
    /// The objects that must be present (P) and absent (A) for the term to count.
    #[serde(flatten)]
    pub condition: Condition,
    /// The tiles the term has a block on, in storage order.
    pub tiles: Vec<u32>,
}

/// One data file of a bake (or one section of a shard file): name, length and checksum.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct FileRecord {
    /// The file's name in the bake directory (a section's name in a shard file).
    pub name: String,
    /// Its length in bytes.
    pub bytes: u64,
    /// xxh3-64, hex.
    pub xxh3: String,
}

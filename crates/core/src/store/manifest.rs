//! `manifest.json`: everything about a bake except the bulk data, which lives in checksummed
//! binary files beside it. Term blocks are laid out in `terms.bin` in manifest order (every
//! term's tiles in turn, then the base map's), `tile_size² × 3` little-endian f32 each.
//! `manifest.xxh3` beside it holds the manifest's own checksum.

use serde::{Deserialize, Serialize};

use crate::bake::{BakeOptions, BakeReport, BakedLight, BakedMesh, Condition};
use crate::scene::{AtlasSpec, ToggleableObject};

pub const FORMAT_NAME: &str = "relight-bake";
/// 2: `manifest.xxh3` holds the manifest's checksum (bakes of version 1 are baked again).
/// 3: a cell of a multi-material mesh reflects with its own material's albedo, not the
/// mesh's mean (bakes of version 2 are baked again).
/// 4: double-sided surfaces have back cells (`indirect.bin` counts them; bakes of version 3
/// are baked again).
pub const FORMAT_VERSION: u32 = 4;
pub const MANIFEST_FILE: &str = "manifest.json";
/// The xxh3-64 of `manifest.json`'s bytes, hex, written after it.
pub const MANIFEST_SUM_FILE: &str = "manifest.xxh3";
pub const TERMS_FILE: &str = "terms.bin";
pub const TEXELS_FILE: &str = "texels.bin";

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Manifest {
    pub format: String,
    pub format_version: u32,
    pub scene: SceneRecord,
    pub options: BakeOptions,
    pub atlas: AtlasSpec,
    pub lights: Vec<BakedLight>,
    pub objects: Vec<ToggleableObject>,
    pub meshes: Vec<BakedMesh>,
    pub terms: Vec<TermRecord>,
    pub base_tiles: Vec<u32>,
    pub files: Vec<FileRecord>,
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

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TermRecord {
    pub light: u32,
    #[serde(flatten)]
    pub condition: Condition,
    pub tiles: Vec<u32>,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct FileRecord {
    pub name: String,
    pub bytes: u64,
    /// xxh3-64, hex.
    pub xxh3: String,
}

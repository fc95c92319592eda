//! Which texels Cycles bakes (`--cycles-layout`): relight's own atlas, or one image per mesh
//! over the file's TEXCOORD_1.

use anyhow::{bail, Result};
use serde::{Deserialize, Serialize};

/// Which texels Cycles bakes.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum CyclesLayout {
    /// relight's own atlas, written into the scene as TEXCOORD_1: the same texels as relight.
    #[default]
    Atlas,
    /// One `resolution`² image per mesh over the file's TEXCOORD_1.
    PerMesh,
}

impl CyclesLayout {
    /// The layout's name in `--cycles-layout` and a reference's `bake.json`: `atlas` or
    /// `per-mesh`.
    pub fn name(self) -> &'static str {
        match self {
            CyclesLayout::Atlas => "atlas",
            CyclesLayout::PerMesh => "per-mesh",
        }
    }
}

impl std::str::FromStr for CyclesLayout {
    type Err = anyhow::Error;
    fn from_str(s: &str) -> Result<CyclesLayout> {
        match s {
            "atlas" => Ok(CyclesLayout::Atlas),
            "per-mesh" => Ok(CyclesLayout::PerMesh),
            _ => bail!("unknown Cycles layout {s:?} (atlas or per-mesh)"),
        }
    }
}

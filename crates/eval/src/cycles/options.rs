//! The Cycles comparison's options: where the oracle is, what it bakes, and the checks made
//! on them before anything runs.

use std::path::PathBuf;

use anyhow::{ensure, Result};
use serde::{Deserialize, Serialize};

use super::layout::CyclesLayout;
use super::reference::check_reused;

/// Where the oracle is and what it bakes.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CyclesOptions {
    /// A python with `bpy` 4.5, numpy and OpenEXR (the oracle's venv).
    pub python: PathBuf,
    /// The folder holding `cycles_bake.py` and `atlas_vs_meshes.py`.
    pub oracle: PathBuf,
    /// Cycles' curve: samples per texel.
    pub samples: Vec<u32>,
    /// The converged reference's samples per texel.
    pub reference_samples: u32,
    /// Which texels Cycles bakes.
    pub layout: CyclesLayout,
    /// The per-mesh layout's texels per side, per mesh (the atlas layout bakes at the atlas
    /// size).
    pub resolution: u32,
    /// A reference baked before, to use instead of baking one: a `cycles_bake.py --per-mesh`
    /// folder, or an atlas reference folder of an earlier run (`reference.exr` and its
    /// `bake.json`); its `bake.json` gives its layout, samples, resolution and bounces.
    pub reuse_reference: Option<PathBuf>,
    /// Leave out of every comparison the texels a spot lights between its inner and outer
    /// cone (`spot_penumbra_texels`), as the oracle's README advises: Blender's cone falloff
    /// is not glTF's there. Atlas layout only.
    pub inner_cones_only: bool,
}

impl CyclesOptions {
    /// The oracle's `python` and folder, with the defaults: Cycles' curve at 16, 64 and 256
    /// samples per texel, a 1024-sample reference, the atlas layout, 128² texels per mesh
    /// for the per-mesh layout, no reused reference, and every texel compared.
    pub fn new(python: PathBuf, oracle: PathBuf) -> CyclesOptions {
        CyclesOptions {
            python,
            oracle,
            samples: vec![16, 64, 256],
            reference_samples: 1024,
            layout: CyclesLayout::Atlas,
            resolution: 128,
            reuse_reference: None,
            inner_cones_only: false,
        }
    }

    /// Checks, before anything runs, that the python and both scripts exist and that a reused
    /// reference was baked for this run: its layout, `bounces` and, on the atlas layout,
    /// `atlas_size`.
    pub fn check(&self, bounces: u32, atlas_size: u32) -> Result<()> {
        ensure!(
            self.python.is_file(),
            "--cycles-python {} is not a file",
            self.python.display()
        );
        for script in ["cycles_bake.py", "atlas_vs_meshes.py"] {
            let path = self.oracle.join(script);
            ensure!(
                path.is_file(),
                "the oracle script {} does not exist (give the oracle's folder with --oracle)",
                path.display()
            );
        }
        ensure!(
            !self.samples.is_empty() && self.samples.iter().all(|&s| s > 0),
            "Cycles sample counts (--cycles-samples) must be positive"
        );
        ensure!(
            self.reference_samples > 0 && self.resolution > 0,
            "--cycles-reference-samples and --cycles-resolution must be positive"
        );
        ensure!(
            !self.inner_cones_only || self.layout == CyclesLayout::Atlas,
            "--cycles-inner-cones compares texel by texel: it needs --cycles-layout atlas"
        );
        if let Some(dir) = &self.reuse_reference {
            check_reused(dir, self.layout, bounces, atlas_size)?;
        }
        Ok(())
    }
}

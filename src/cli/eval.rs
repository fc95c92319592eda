//! `relight eval SCENE -o DIR`: speed against accuracy (`relight_eval`), with a progress bar,
//! then the headline figures on stdout.

use std::path::{Path, PathBuf};

use anyhow::{bail, Context, Result};
use clap::Args;

use relight_eval::cycles::CyclesOptions;

use super::args::SceneArgs;
use super::progress;

/// Blender Cycles as a second curve in the bake-quality chart (opt-in).
#[derive(Args, Clone)]
pub struct CyclesArgs {
    /// A python with bpy 4.5, numpy and OpenEXR (the oracle's venv): adds Cycles' own
    /// time-against-error curve, both against a converged Cycles reference.
    #[arg(long, value_name = "PATH")]
    cycles_python: Option<PathBuf>,
    /// The folder of the oracle's scripts (cycles_bake.py, atlas_vs_meshes.py); needed with
    /// --cycles-python. They are not part of relight, so there is no default.
    #[arg(long, value_name = "DIR")]
    oracle: Option<PathBuf>,
    /// Cycles' samples per texel along its curve.
    #[arg(long, value_delimiter = ',', default_value = "16,64,256")]
    cycles_samples: Vec<u32>,
    /// Samples per texel of the converged Cycles reference.
    #[arg(long, default_value_t = 1024)]
    cycles_reference_samples: u32,
    /// Which texels Cycles bakes: `atlas`, relight's own atlas written into the scene as
    /// TEXCOORD_1 (equal footprint, compared texel by texel), or `per-mesh`, RES² per mesh
    /// over the file's TEXCOORD_1 (relight's atlas resampled onto it).
    #[arg(long, default_value = "atlas", value_parser = ["atlas", "per-mesh"])]
    cycles_layout: String,
    /// Texels per side of the per-mesh layout's images (the atlas layout bakes at the atlas
    /// size).
    #[arg(long, default_value_t = 128)]
    cycles_resolution: u32,
    /// Use this Cycles reference from an earlier run (DIR/cycles/reference: a
    /// `cycles_bake.py --per-mesh` folder, or the atlas layout's reference.exr with its
    /// bake.json) instead of baking one.
    #[arg(long, value_name = "DIR")]
    cycles_reference: Option<PathBuf>,
    /// Leave out of the comparison the texels a spot lights from between its inner and outer
    /// cone, where Blender's falloff is not glTF's (the oracle's advice; atlas layout only).
    #[arg(long)]
    cycles_inner_cones: bool,
}

impl CyclesArgs {
    fn options(&self) -> Result<Option<CyclesOptions>> {
        let Some(python) = &self.cycles_python else {
            return Ok(None);
        };
        let Some(oracle) = &self.oracle else {
            bail!(
                "--cycles-python needs --oracle DIR: the folder of the oracle's scripts \
                 (cycles_bake.py, atlas_vs_meshes.py)"
            );
        };
        Ok(Some(CyclesOptions {
            samples: self.cycles_samples.clone(),
            reference_samples: self.cycles_reference_samples,
            layout: self.cycles_layout.parse()?,
            resolution: self.cycles_resolution,
            reuse_reference: self.cycles_reference.clone(),
            inner_cones_only: self.cycles_inner_cones,
            ..CyclesOptions::new(python.clone(), oracle.clone())
        }))
    }
}

pub fn run(
    scene: &Path,
    output: &Path,
    states: Option<usize>,
    quick: bool,
    bounces: Option<u32>,
    cycles: &CyclesArgs,
    scene_args: &SceneArgs,
) -> Result<()> {
    if states == Some(0) {
        bail!("--states must be at least 1");
    }
    let cycles = cycles.options()?;
    if cycles.is_none() {
        eprintln!("Cycles curve skipped (opt-in: --cycles-python PATH --oracle DIR)");
    }
    let options = relight_eval::EvalOptions {
        overrides: scene_args.overrides(),
        states,
        quick,
        bounces,
        cycles,
    };
    let bar = progress::eval_bar();
    let started = std::time::Instant::now();
    let progress = |done: u64, total: u64, what: &str| {
        bar.set_length(total);
        bar.set_position(done);
        bar.set_message(what.to_string());
    };
    let results = relight_eval::run(scene, output, &options, &progress)
        .with_context(|| format!("evaluating {}", scene.display()))?;
    bar.finish_and_clear();
    let h = &results.headline;
    eprintln!(
        "evaluated {} in {:.0} s; wrote {} files to {}",
        scene.display(),
        started.elapsed().as_secs_f64(),
        results.files.len(),
        output.display()
    );
    println!(
        "exact model vs rebake (same samples), worst relative error: {:.3e}",
        h.exact_worst_relative_same_samples
    );
    println!(
        "poster's model vs rebake (same samples): worst relative {:.3}, mean relative {:.4}",
        h.paper_worst_relative_same_samples, h.paper_mean_relative_same_samples
    );
    println!(
        "dirty-tile / whole-atlas recomposite time: {:.3} (median per state)",
        h.dirty_over_whole.median
    );
    for (samples, ratio) in &h.dirty_over_rebake {
        println!(
            "dirty-tile recomposite / rebake at {samples} area samples: {:.2e}",
            ratio.median
        );
    }
    println!("pruning bounds hold: {}", h.prune_bounds_hold);
    if let Some(cycles) = &results.cycles {
        for row in &cycles.equal_error {
            match (row.relight_seconds, row.speed_up, &row.relight_settings) {
                (Some(relight), Some(speed_up), Some((faster, slower))) => println!(
                    "Cycles {} spp: rel. RMSE {:.4} in {:.2} s; relight reaches it in {:.2} s \
                     ({speed_up:.2}× faster; between {faster} and {slower})",
                    row.cycles_samples, row.rel_rmse, row.cycles_seconds, relight
                ),
                _ => match &row.fastest_is_better {
                    Some((fastest, bound)) => println!(
                        "Cycles {} spp: rel. RMSE {:.4} in {:.2} s; relight's fastest setting \
                         ({fastest}) has less error: at least {bound:.2}× faster",
                        row.cycles_samples, row.rel_rmse, row.cycles_seconds
                    ),
                    None => println!(
                        "Cycles {} spp: rel. RMSE {:.4} in {:.2} s; relight's sweep does not \
                         reach it",
                        row.cycles_samples, row.rel_rmse, row.cycles_seconds
                    ),
                },
            }
        }
        for note in &cycles.notes {
            println!("{note}");
        }
    }
    println!("report: {}", output.join("report.md").display());
    Ok(())
}

//! `relight eval SCENE -o DIR`: speed against accuracy (`relight::eval`), with a progress bar,
//! then the headline figures on stdout.

use std::path::Path;

use anyhow::{bail, Context, Result};

use super::args::SceneArgs;
use super::progress;

pub fn run(
    scene: &Path,
    output: &Path,
    states: Option<usize>,
    quick: bool,
    bounces: Option<u32>,
    scene_args: &SceneArgs,
) -> Result<()> {
    if states == Some(0) {
        bail!("--states must be at least 1");
    }
    let options = relight::eval::EvalOptions {
        overrides: scene_args.overrides(),
        states,
        quick,
        bounces,
    };
    let bar = progress::eval_bar();
    let started = std::time::Instant::now();
    let progress = |done: u64, total: u64, what: &str| {
        bar.set_length(total);
        bar.set_position(done);
        bar.set_message(what.to_string());
    };
    let results = relight::eval::run(scene, output, &options, &progress)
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
    println!("report: {}", output.join("report.md").display());
    Ok(())
}

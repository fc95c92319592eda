//! `relight compare CANDIDATE.exr REFERENCE.exr`: one light map's error against another, by
//! the measure `relight eval` compares with Cycles (`eval::cycles::compare_atlases`), so a
//! bake made by hand can be placed on eval's chart.

use std::path::Path;

use anyhow::{Context, Result};

use relight::eval::cycles::{compare_atlases, LUX_PER_CYCLES_TEXEL};

pub fn run(candidate: &Path, reference: &Path, cycles_reference: bool) -> Result<()> {
    let reference_lux = if cycles_reference {
        LUX_PER_CYCLES_TEXEL
    } else {
        1.0
    };
    let (rel_rmse, ratio_of_means) = compare_atlases(candidate, 1.0, reference, reference_lux)
        .with_context(|| {
            format!(
                "comparing {} with {}",
                candidate.display(),
                reference.display()
            )
        })?;
    println!(
        "relative RMSE {rel_rmse:.4}, ratio of means {ratio_of_means:.6} (luminance over the \
         reference's chart interiors)"
    );
    Ok(())
}

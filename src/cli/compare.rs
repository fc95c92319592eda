//! `relight compare CANDIDATE.exr REFERENCE.exr`: one light map's error against another, by
//! the measure `relight eval` compares with Cycles (`eval::measure::compare_atlases`), so a
//! bake made by hand can be placed on eval's chart.

use std::path::Path;

use anyhow::{Context, Result};

use relight_eval::cycles::LUX_PER_CYCLES_TEXEL;
use relight_eval::measure::compare_atlases;

pub fn run(
    candidate: &Path,
    reference: &Path,
    cycles_reference: bool,
    mask: Option<&Path>,
) -> Result<()> {
    let reference_lux = if cycles_reference {
        LUX_PER_CYCLES_TEXEL
    } else {
        1.0
    };
    let (rel_rmse, ratio_of_means) =
        compare_atlases(candidate, 1.0, reference, reference_lux, mask, None).with_context(
            || {
                format!(
                    "comparing {} with {}",
                    candidate.display(),
                    reference.display()
                )
            },
        )?;
    if mask.is_none() && !cycles_reference {
        eprintln!(
            "note: without --mask the charts are where the reference's A is 1; a relight light \
             map's A is 1 on its gutters and empty texels too (give --mask a Cycles bake of the \
             same atlas, whose A is its coverage)"
        );
    }
    println!(
        "relative RMSE {rel_rmse:.4}, ratio of means {ratio_of_means:.6} (luminance over the \
         reference's chart interiors)"
    );
    Ok(())
}

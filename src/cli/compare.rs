//! `relight compare CANDIDATE.exr REFERENCE.exr`: one light map's error against another, by
//! the measure `relight eval` compares with Cycles (`eval::measure::compare_atlases`), so a
//! bake made by hand can be placed on eval's chart; with `--second-reference`, also its bias
//! with the references' noise taken out (`eval::two_references`).

use std::path::Path;

use anyhow::{Context, Result};

use relight_eval::cycles::LUX_PER_CYCLES_TEXEL;
use relight_eval::measure::compare_atlases;
use relight_eval::two_references::compare_with_two_references;

/// Lux per unit of a reference: a Cycles bake's texels are E/π in Blender watts.
fn reference_lux(cycles_reference: bool) -> f64 {
    if cycles_reference {
        LUX_PER_CYCLES_TEXEL
    } else {
        1.0
    }
}

pub fn run(
    candidate: &Path,
    reference: &Path,
    cycles_reference: bool,
    mask: Option<&Path>,
) -> Result<()> {
    let reference_lux = reference_lux(cycles_reference);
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

/// `relight compare CANDIDATE R1 --second-reference R2`: both references' figures, and the
/// candidate's bias and the references' noise from the pair.
pub fn run_two_references(
    candidate: &Path,
    [first, second]: [&Path; 2],
    cycles_reference: bool,
) -> Result<()> {
    let lux = reference_lux(cycles_reference);
    let errors = compare_with_two_references((candidate, 1.0), (first, lux), (second, lux))
        .with_context(|| {
            format!(
                "comparing {} with {} and {}",
                candidate.display(),
                first.display(),
                second.display()
            )
        })?;
    println!(
        "relative RMSE {:.4} against {}, {:.4} against {}; ratio of means {:.6} (luminance over \
         the first reference's chart interiors, {} texels)",
        errors.rel_rmse[0],
        first.display(),
        errors.rel_rmse[1],
        second.display(),
        errors.ratio_of_means,
        errors.texels
    );
    println!(
        "against the truth {:.4} (relative RMSE, the references' noise taken out: the candidate's \
         bias and its own noise); each reference's noise {:.4}",
        errors.bias, errors.reference_noise
    );
    Ok(())
}

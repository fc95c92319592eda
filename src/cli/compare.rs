//! `relight compare CANDIDATE.exr REFERENCE.exr`: one light map's error against another, by
//! the measure `relight eval` compares with Cycles (`eval::measure::compare_atlases`), so a
//! bake made by hand can be placed on eval's chart; with `--second-reference`, also its error
//! against the truth, the references' noise taken out (`eval::two_references`).

use std::path::Path;

use anyhow::{Context, Result};

use relight_eval::cycles::LUX_PER_CYCLES_TEXEL;
use relight_eval::measure::compare_atlases;
use relight_eval::two_references::compare_with_two_references;

/// Which of the images are Cycles bakes (texels E/π in Blender watts) rather than relight's
/// (lux).
#[derive(Clone, Copy)]
pub struct Units {
    pub candidate_is_cycles: bool,
    pub references_are_cycles: bool,
}

/// Lux per unit of an image: a Cycles bake's, or relight's.
fn lux(cycles: bool) -> f64 {
    if cycles {
        LUX_PER_CYCLES_TEXEL
    } else {
        1.0
    }
}

/// `relight compare`: against one reference, or with `second` against two.
pub fn run(
    candidate: &Path,
    reference: &Path,
    units: Units,
    mask: Option<&Path>,
    second: Option<&Path>,
) -> Result<()> {
    match second {
        Some(second) => run_two_references(candidate, [reference, second], units),
        None => run_one_reference(candidate, reference, units, mask),
    }
}

fn run_one_reference(
    candidate: &Path,
    reference: &Path,
    units: Units,
    mask: Option<&Path>,
) -> Result<()> {
    let (candidate_lux, reference_lux) = (
        lux(units.candidate_is_cycles),
        lux(units.references_are_cycles),
    );
    let (rel_rmse, ratio_of_means) = compare_atlases(
        candidate,
        candidate_lux,
        reference,
        reference_lux,
        mask,
        None,
    )
    .with_context(|| {
        format!(
            "comparing {} with {}",
            candidate.display(),
            reference.display()
        )
    })?;
    if mask.is_none() && !units.references_are_cycles {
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
/// candidate's error against the truth and the references' noise from the pair.
fn run_two_references(candidate: &Path, [first, second]: [&Path; 2], units: Units) -> Result<()> {
    let reference_lux = lux(units.references_are_cycles);
    let errors = compare_with_two_references(
        (candidate, lux(units.candidate_is_cycles)),
        (first, reference_lux),
        (second, reference_lux),
    )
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
        errors.against_truth, errors.reference_noise
    );
    Ok(())
}

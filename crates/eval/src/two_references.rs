//! A light map's error against the truth (its bias, at enough samples), measured through two
//! noisy references.
//!
//! A Monte Carlo reference r = t + n carries its own noise n, so the relative RMSE of a
//! candidate o against it is √(bias² + σ_r²) / mean: at a floor of a few per cent a 2 048-sample
//! Cycles bake's noise is a large part of what is measured. Two references baked with
//! different seeds, r₁ = t + n₁ and r₂ = t + n₂ with n₁, n₂ independent and of mean zero, give
//! the bias without it:
//!
//!   E[(o − r₁)(o − r₂)] = (o − t)² − (o − t)·E[n₁ + n₂] + E[n₁ n₂] = (o − t)²,
//!
//! so  bias = √(mean (o − r₁)(o − r₂)) / mean r̄  with r̄ = (r₁ + r₂)/2, over the same chart
//! interiors and in the same luminance as `measure` (the sample counts of r₁ and r₂ need not
//! be equal). That is o's whole error against the truth t: its bias, and its own noise if it
//! has any. The references' own noise comes out too: mean (r₁ − r₂)² = σ₁² + σ₂².

use std::path::Path;

use anyhow::{ensure, Result};

use crate::chart_channels::interior_texels;
use crate::measure::{alpha_coverage, luminance, read_exr, read_same_size, EROSION};

/// What two independent references say of one candidate (luminance, chart interiors).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TwoReferenceErrors {
    /// Relative RMSE against the first reference, and against the second (`measure`'s figure).
    pub rel_rmse: [f64; 2],
    /// Ratio of means against the mean of the two references.
    pub ratio_of_means: f64,
    /// The candidate's relative RMSE against the truth, √(max(0, mean (o − r₁)(o − r₂))) /
    /// mean r̄: its bias, and its own noise if it has any (a 64-sample Cycles bake's is all
    /// noise). Zero where the cross term is negative (nearer the truth than the references
    /// can tell).
    pub against_truth: f64,
    /// The references' noise, each: √(mean (r₁ − r₂)² / 2) / mean r̄ (exact for equal sample
    /// counts; for unequal ones the root mean of the two variances).
    pub reference_noise: f64,
    /// Texels compared.
    pub texels: usize,
}

/// Sums over chart interiors for `TwoReferenceErrors`.
#[derive(Default)]
struct CrossSums {
    squared: [f64; 2],
    cross: f64,
    between_references: f64,
    sum_candidate: f64,
    sum_reference: f64,
    count: usize,
}

impl CrossSums {
    fn add(&mut self, o: f64, r1: f64, r2: f64) {
        self.squared[0] += (o - r1) * (o - r1);
        self.squared[1] += (o - r2) * (o - r2);
        self.cross += (o - r1) * (o - r2);
        self.between_references += (r1 - r2) * (r1 - r2);
        self.sum_candidate += o;
        self.sum_reference += 0.5 * (r1 + r2);
        self.count += 1;
    }

    fn finish(self) -> Result<TwoReferenceErrors> {
        ensure!(
            self.count > 0 && self.sum_reference > 0.0,
            "no lit chart interior to compare"
        );
        let n = self.count as f64;
        let mean = self.sum_reference / n;
        let relative = |sum_of_squares: f64| (sum_of_squares.max(0.0) / n).sqrt() / mean;
        Ok(TwoReferenceErrors {
            rel_rmse: [relative(self.squared[0]), relative(self.squared[1])],
            ratio_of_means: self.sum_candidate / self.sum_reference,
            against_truth: relative(self.cross),
            reference_noise: relative(0.5 * self.between_references),
            texels: self.count,
        })
    }
}

/// `TwoReferenceErrors` of `candidate` (RGBA) against `references` (RGBA, the same size),
/// each multiplied by its lux per unit, over the interiors of `covered`.
pub fn two_reference_errors(
    (width, height): (u32, u32),
    (candidate, candidate_lux): (&[f32], f64),
    references: [(&[f32], f64); 2],
    covered: &[bool],
) -> Result<TwoReferenceErrors> {
    let texels = width as usize * height as usize;
    ensure!(
        candidate.len() == texels * 4
            && references.iter().all(|(r, _)| r.len() == texels * 4)
            && covered.len() == texels,
        "the images and the coverage differ in size (expected {width}×{height})"
    );
    let interior = interior_texels(covered, width, height, EROSION);
    let mut sums = CrossSums::default();
    for at in (0..texels).filter(|&at| interior[at]) {
        let [(r1, lux1), (r2, lux2)] = references;
        sums.add(
            luminance(candidate, at, candidate_lux),
            luminance(r1, at, lux1),
            luminance(r2, at, lux2),
        );
    }
    sums.finish()
}

/// `two_reference_errors` of the EXR `candidate` against the EXRs `first` and `second`, over
/// the charts where the first reference's A is 1 (a Cycles bake's coverage).
pub fn compare_with_two_references(
    candidate: (&Path, f64),
    first: (&Path, f64),
    second: (&Path, f64),
) -> Result<TwoReferenceErrors> {
    let (width, height, r1) = read_exr(first.0)?;
    let r2 = read_same_size(second.0, (width, height))?;
    let o = read_same_size(candidate.0, (width, height))?;
    let covered = alpha_coverage(&r1);
    two_reference_errors(
        (width, height),
        (&o, candidate.1),
        [(&r1, first.1), (&r2, second.1)],
        &covered,
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::states::SplitMix64;

    /// A truth t, a candidate 3 % above it on one half and 3 % below on the other (bias 0.03),
    /// and references of 10 % noise: against one reference the candidate looks 10 % off, the
    /// two-reference estimate finds its 3 %, and each reference's noise.
    #[test]
    fn the_bias_is_found_under_references_much_noisier_than_it() {
        let (width, height) = (400u32, 400u32);
        let texels = (width * height) as usize;
        let truth: Vec<f32> = (0..texels).map(|t| 50.0 + (t % 97) as f32).collect();
        let rgba = |value: &dyn Fn(usize) -> f32| -> Vec<f32> {
            (0..texels)
                .flat_map(|t| {
                    let v = value(t);
                    [v, v, v, 1.0]
                })
                .collect()
        };
        let candidate = rgba(&|t| truth[t] * if t % 2 == 0 { 1.03 } else { 0.97 });
        let mut rng = SplitMix64::new(7);
        let mut noisy = |sigma: f32| -> Vec<f32> {
            let noise: Vec<f32> = (0..texels)
                // A uniform on [−√3, √3] has variance 1.
                .map(|_| (rng.unit() * 2.0 - 1.0) * 3f32.sqrt() * sigma)
                .collect();
            rgba(&|t| truth[t] * (1.0 + noise[t]))
        };
        let (first, second) = (noisy(0.1), noisy(0.1));
        let covered = vec![true; texels];
        let errors_of = |candidate: &[f32], [r1, r2]: [&[f32]; 2]| {
            two_reference_errors(
                (width, height),
                (candidate, 1.0),
                [(r1, 1.0), (r2, 1.0)],
                &covered,
            )
            .expect("compares")
        };
        let errors = errors_of(&candidate, [&first, &second]);
        // Relative to the mean, the 3 % and 10 % are weighted by √(mean t²)/mean t = 1.039.
        assert!(errors.rel_rmse[0] > 0.1, "{errors:?}");
        assert!((errors.against_truth - 0.0312).abs() < 0.002, "{errors:?}");
        assert!((errors.reference_noise - 0.104).abs() < 0.004, "{errors:?}");
        assert!((errors.ratio_of_means - 1.0).abs() < 0.01, "{errors:?}");
        // The same references against the truth itself: no bias (the estimate's own spread
        // is σ/N^¼ ≈ 0.005 here).
        let unbiased = errors_of(&rgba(&|t| truth[t]), [&first, &second]);
        assert!(unbiased.against_truth < 0.01, "{unbiased:?}");
        // One reference twice is not two references: the estimate is then the plain RMSE.
        let same = errors_of(&candidate, [&first, &first]);
        assert!(
            (same.against_truth - same.rel_rmse[0]).abs() < 1e-12 && same.reference_noise == 0.0
        );
        assert!(two_reference_errors(
            (width, height),
            (&candidate[4..], 1.0),
            [(&first, 1.0), (&second, 1.0)],
            &covered
        )
        .is_err());
    }
}

//! Error metrics between a candidate light map and a reference of the same state.
//!
//! A texel counts when both maps give it alpha 1 (hidden objects' texels are masked in both).
//! It is *lit* when the reference's largest channel there is above a floor, `LIT_FLOOR` × the
//! mean of that largest channel over all counted texels: relative errors are only meaningful
//! where there is light. Per texel, the error is taken on the largest channel:
//! e = max_c |candidate_c − reference_c| (lux), relative e / max_c reference_c.
//!
//! - `rmse`: √(mean of e²) over lit texels, lux.
//! - `mean_relative`, `worst_relative`: mean and largest relative error over lit texels;
//!   `p99_relative`, the 99th percentile (the worst error but for the worst 1 % of texels:
//!   the largest alone is often one texel on a chart border).
//! - `max_abs`: largest e over every counted texel, lit or not (what pruning bounds).

use serde::{Deserialize, Serialize};

use relight_core::lightmap::LightMap;

/// A texel is lit when its reference value exceeds this fraction of the mean reference value.
pub const LIT_FLOOR: f64 = 0.01;

#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct ErrorStats {
    pub rmse: f64,
    pub mean_relative: f64,
    pub worst_relative: f64,
    pub p99_relative: f64,
    pub max_abs: f64,
    pub lit_texels: u64,
    /// Texels where one map is masked (alpha 0) and the other is not: must be 0.
    pub mask_mismatches: u64,
}

#[inline]
fn max3(t: &[f32]) -> f64 {
    t[0].max(t[1]).max(t[2]) as f64
}

/// The largest-channel error per texel, |candidate − reference| in lux (0 where masked).
pub fn error_map(reference: &LightMap, candidate: &LightMap) -> Vec<f32> {
    reference
        .rgba
        .chunks_exact(4)
        .zip(candidate.rgba.chunks_exact(4))
        .map(|(r, c)| {
            if r[3] > 0.5 && c[3] > 0.5 {
                (0..3).map(|i| (c[i] - r[i]).abs()).fold(0.0f32, f32::max)
            } else {
                0.0
            }
        })
        .collect()
}

/// Compares `candidate` with `reference` (same size; panics otherwise: a programming error).
pub fn compare(reference: &LightMap, candidate: &LightMap) -> ErrorStats {
    assert_eq!(
        (reference.width, reference.height),
        (candidate.width, candidate.height),
        "compared light maps must have the same size"
    );
    let pairs = || {
        reference
            .rgba
            .chunks_exact(4)
            .zip(candidate.rgba.chunks_exact(4))
    };
    let mut mask_mismatches = 0u64;
    let (mut sum, mut counted) = (0.0f64, 0u64);
    for (r, c) in pairs() {
        if (r[3] > 0.5) != (c[3] > 0.5) {
            mask_mismatches += 1;
        } else if r[3] > 0.5 {
            sum += max3(r).max(0.0);
            counted += 1;
        }
    }
    let floor = LIT_FLOOR * sum / counted.max(1) as f64;
    let mut stats = ErrorStats {
        mask_mismatches,
        ..ErrorStats::default()
    };
    let mut squares = 0.0f64;
    let mut relative: Vec<f64> = Vec::new();
    for (r, c) in pairs() {
        if !(r[3] > 0.5 && c[3] > 0.5) {
            continue;
        }
        // NaN anywhere must show, not vanish in a max: count it as an infinite error.
        let error = (0..3)
            .map(|i| (c[i] as f64 - r[i] as f64).abs())
            .fold(
                0.0f64,
                |m, e| if e.is_nan() { f64::INFINITY } else { m.max(e) },
            );
        stats.max_abs = stats.max_abs.max(error);
        let value = max3(r);
        if value > floor && value > 0.0 {
            stats.lit_texels += 1;
            squares += error * error;
            let rel = error / value;
            relative.push(rel);
            stats.worst_relative = stats.worst_relative.max(rel);
        }
    }
    if stats.lit_texels > 0 {
        stats.rmse = (squares / stats.lit_texels as f64).sqrt();
        stats.mean_relative = relative.iter().sum::<f64>() / stats.lit_texels as f64;
        let rank = ((relative.len() - 1) as f64 * 0.99).round() as usize;
        let (_, p99, _) = relative.select_nth_unstable_by(rank, f64::total_cmp);
        stats.p99_relative = *p99;
    }
    stats
}

#[cfg(test)]
mod tests {
    use super::*;

    fn map(values: &[[f32; 4]]) -> LightMap {
        LightMap {
            width: values.len() as u32,
            height: 1,
            rgba: values.iter().flatten().copied().collect(),
        }
    }

    #[test]
    fn identical_maps_have_no_error() {
        let a = map(&[[1.0, 2.0, 3.0, 1.0], [0.0, 0.0, 0.0, 0.0]]);
        let stats = compare(&a, &a);
        assert_eq!(
            (
                stats.rmse,
                stats.worst_relative,
                stats.max_abs,
                stats.mask_mismatches
            ),
            (0.0, 0.0, 0.0, 0)
        );
        assert_eq!(stats.lit_texels, 1);
    }

    #[test]
    fn measures_on_the_largest_channel_over_lit_texels() {
        let reference = map(&[
            [10.0, 10.0, 10.0, 1.0],
            [20.0, 0.0, 0.0, 1.0],
            [1e-6, 0.0, 0.0, 1.0],
        ]);
        let candidate = map(&[
            [11.0, 10.0, 10.0, 1.0],
            [20.0, 4.0, 0.0, 1.0],
            [1.0, 0.0, 0.0, 1.0],
        ]);
        let stats = compare(&reference, &candidate);
        assert_eq!(stats.lit_texels, 2, "the third texel is below the floor");
        assert!((stats.worst_relative - 0.2).abs() < 1e-12);
        assert!((stats.mean_relative - 0.15).abs() < 1e-12);
        assert!((stats.rmse - ((1.0 + 16.0) / 2.0f64).sqrt()).abs() < 1e-12);
        assert!((stats.max_abs - 4.0).abs() < 1e-6);
        assert!((stats.p99_relative - 0.2).abs() < 1e-12);
        let map = error_map(&reference, &candidate);
        assert!(
            map.iter()
                .zip([1.0, 4.0, 1.0])
                .all(|(a, b)| (a - b).abs() < 1e-5),
            "{map:?}"
        );
    }

    #[test]
    fn counts_mask_mismatches_and_nan() {
        let reference = map(&[[1.0, 1.0, 1.0, 1.0], [1.0, 1.0, 1.0, 1.0]]);
        let candidate = map(&[[f32::NAN, 1.0, 1.0, 1.0], [0.0, 0.0, 0.0, 0.0]]);
        let stats = compare(&reference, &candidate);
        assert_eq!(stats.mask_mismatches, 1);
        assert!(stats.worst_relative.is_infinite());
    }
}

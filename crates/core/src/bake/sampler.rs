//! Deterministic sample patterns: a counter-based hash (so every sample is a pure function of
//! its indices and the seed: same scene, options and seed → same bake, in any thread order),
//! jittered strata for sub-texel positions, and the R2 low-discrepancy sequence with a
//! Cranley–Patterson rotation for light samples.

use glam::Vec2;

/// A 32-bit integer hash (lowbias32, by Chris Wellons' hash prospector) of one word.
#[inline]
fn mix(mut x: u32) -> u32 {
    x ^= x >> 16;
    x = x.wrapping_mul(0x7feb_352d);
    x ^= x >> 15;
    x = x.wrapping_mul(0x846c_a68b);
    x ^= x >> 16;
    x
}

/// Hash of several words, chained.
#[inline]
pub fn hash(words: &[u32]) -> u32 {
    words.iter().fold(0x9e37_79b9u32, |h, &w| mix(h ^ w))
}

/// A float in [0, 1) from a hash (top 24 bits).
#[inline]
pub fn unit_float(h: u32) -> f32 {
    (h >> 8) as f32 * (1.0 / 16_777_216.0)
}

/// Two independent floats in [0, 1)² from the given words.
#[inline]
pub fn unit_pair(words: &[u32]) -> Vec2 {
    let h = hash(words);
    Vec2::new(unit_float(h), unit_float(mix(h ^ 0x68e3_1da4)))
}

/// Position of sub-sample `k` of an `n × n` jittered grid inside a unit texel.
#[inline]
pub fn stratified_offset(k: u32, n: u32, jitter: Vec2) -> Vec2 {
    let (i, j) = (k % n, k / n);
    Vec2::new(
        (i as f32 + jitter.x) / n as f32,
        (j as f32 + jitter.y) / n as f32,
    )
}

/// x − ⌊x⌋ for 0 ≤ x < 2⁵³, equal to `x.fract()` bit for bit: truncating through an integer
/// is one instruction where `f64::trunc` on baseline x86-64 (no SSE4.1) is a libm call, once
/// per light sample. Through a signed integer: baseline x86-64 converts f64 to and from i64
/// in one instruction each, and to u64 only with a compare and a branch around two.
#[inline]
fn fract_of_non_negative(x: f64) -> f64 {
    x - (x as i64) as f64
}

/// R2 sequence point `i` rotated by `rotation` (Roberts 2018): x_i = frac(r + i·(1/φ₂, 1/φ₂²)),
/// φ₂ the plastic number. Well spread for any sample count, unlike a square grid.
#[inline]
pub fn r2(i: u32, rotation: Vec2) -> Vec2 {
    const A1: f64 = 0.754_877_666_246_692_8; // 1/φ₂
    const A2: f64 = 0.569_840_290_998_053_3; // 1/φ₂²
    let x = fract_of_non_negative(rotation.x as f64 + A1 * i as f64);
    let y = fract_of_non_negative(rotation.y as f64 + A2 * i as f64);
    // Keep strictly below 1 after the f32 cast.
    Vec2::new((x as f32).min(0.999_999_94), (y as f32).min(0.999_999_94))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hash_is_deterministic_and_spreads() {
        assert_eq!(hash(&[1, 2, 3]), hash(&[1, 2, 3]));
        assert_ne!(hash(&[1, 2, 3]), hash(&[1, 2, 4]));
        let mean: f32 = (0..10_000).map(|i| unit_float(hash(&[i]))).sum::<f32>() / 10_000.0;
        assert!((mean - 0.5).abs() < 0.02, "mean {mean}");
    }

    #[test]
    fn r2_covers_the_square_evenly() {
        let mut cells = [0u32; 16];
        for i in 0..160 {
            let p = r2(i, Vec2::new(0.3, 0.7));
            assert!(p.x < 1.0 && p.y < 1.0 && p.x >= 0.0 && p.y >= 0.0);
            cells[(p.x * 4.0) as usize + 4 * (p.y * 4.0) as usize] += 1;
        }
        assert!(cells.iter().all(|&c| (7..=13).contains(&c)), "{cells:?}");
    }

    #[test]
    fn the_integer_fract_is_fract() {
        for x in [
            0.0,
            0.25,
            0.999_999_9,
            1.0,
            1.5,
            7.75,
            4_294_967_295.5,
            1e15 + 0.5,
        ] {
            assert_eq!(
                fract_of_non_negative(x).to_bits(),
                x.fract().to_bits(),
                "{x}"
            );
        }
    }

    #[test]
    fn strata_stay_in_their_cell() {
        for k in 0..9 {
            let p = stratified_offset(k, 3, Vec2::splat(0.99));
            assert_eq!(((p.x * 3.0) as u32, (p.y * 3.0) as u32), (k % 3, k / 3));
        }
    }
}

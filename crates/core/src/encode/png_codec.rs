//! PNG through the `image` crate: the linear irradiance is scaled by an exposure, tone-mapped
//! with the ACES filmic fit (Narkowicz 2015), sRGB-encoded, and written as 8-bit RGBA with
//! fast compression (≈40× faster than the default level at 1024²).
//!
//! The byte a value maps to depends only on the value (for one exposure) and never decreases
//! with it, so instead of two `powf` per channel the encoder looks the byte up: a table of the
//! 255 thresholds where the byte steps up (found once per exposure by bisection on the f32
//! bit patterns), entered by the value's bit pattern (the byte at its bucket's start) and
//! finished with one comparison. It gives the very bytes the formula gives.

use std::cell::RefCell;

use image::codecs::png::{CompressionType, FilterType, PngEncoder};
use image::{ExtendedColorType, ImageEncoder};

use super::EncodeError;

/// ACES filmic fit: f(x) = x(2.51x + 0.03) / (x(2.43x + 0.59) + 0.14), clamped to [0, 1].
#[inline]
pub fn tone_map(x: f32) -> f32 {
    // Past 1e4 the curve is flat at 1; clamping first keeps x² from overflowing to ∞/∞.
    let x = x.clamp(0.0, 1.0e4);
    ((x * (2.51 * x + 0.03)) / (x * (2.43 * x + 0.59) + 0.14)).clamp(0.0, 1.0)
}

/// sRGB transfer, encoding: 12.92·c below 0.0031308, else 1.055·c^(1/2.4) − 0.055.
#[inline]
fn linear_to_srgb(c: f32) -> f32 {
    if c <= 0.003_130_8 {
        12.92 * c
    } else {
        1.055 * c.powf(1.0 / 2.4) - 0.055
    }
}

/// The formula: byte = ⌊255 · srgb(tone_map(v · exposure)) + 0.5⌋, NaN as 0.
#[inline]
fn to_byte(linear: f32, exposure: f32) -> u8 {
    let v = linear * exposure;
    let v = if v.is_nan() { 0.0 } else { v };
    (linear_to_srgb(tone_map(v)) * 255.0 + 0.5) as u8
}

/// The byte every linear value maps to at one exposure, and the linear interval each byte
/// (or band of bytes) covers: thresholds[k − 1] = the smallest non-negative f32 v with
/// to_byte(v, exposure) ≥ k.
#[derive(Clone)]
pub struct ByteTable {
    exposure_bits: u32,
    thresholds: [f32; 255],
    /// Per bucket of positive f32 bit patterns (`bits >> BUCKET_SHIFT`), the byte of the
    /// bucket's smallest value: the number of thresholds ≤ it.
    bucket_start: Box<[u8]>,
    /// Every bucket holds at most one threshold past its smallest value (true for every
    /// exposure the formula meets, checked when the table is made): a byte is then its
    /// bucket's start plus one comparison, with no loop whose exit the CPU must guess.
    one_step: bool,
}

impl std::fmt::Debug for ByteTable {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ByteTable")
            .field("exposure", &self.exposure())
            .field("thresholds", &self.thresholds)
            .finish_non_exhaustive()
    }
}

/// The bit patterns of non-negative f32s order like the values; dropping the low 16 bits
/// leaves the exponent and 7 mantissa bits: 128 buckets per octave, each ≈ 0.54 % wide.
/// A byte step is wider than that everywhere (sRGB's narrowest, at byte 255, is
/// 2.4/(255 + 14) ≈ 0.9 % of the value, and ACES only widens it in linear terms, or at its
/// toe by less than the step's growth there), so a bucket holds at most one threshold.
const BUCKET_SHIFT: u32 = 16;

/// Buckets over every non-negative f32 bit pattern (sign bit clear).
const BUCKETS: usize = 1 << (31 - BUCKET_SHIFT);

impl ByteTable {
    /// The table for `exposure`: each of the 255 thresholds found by bisection on the f32 bit
    /// patterns (+∞ for a byte no finite value reaches).
    pub fn new(exposure: f32) -> ByteTable {
        let mut thresholds = [f32::INFINITY; 255];
        for (k, threshold) in thresholds.iter_mut().enumerate() {
            let wanted = k as u8 + 1;
            // Non-negative floats order like their bit patterns: bisect on the bits.
            let (mut low, mut high) = (0u32, f32::MAX.to_bits());
            if to_byte(f32::from_bits(high), exposure) < wanted {
                continue;
            }
            while low < high {
                let middle = low + (high - low) / 2;
                if to_byte(f32::from_bits(middle), exposure) >= wanted {
                    high = middle;
                } else {
                    low = middle + 1;
                }
            }
            *threshold = f32::from_bits(low);
        }
        // One walk up the buckets and the thresholds together: per bucket, the thresholds
        // ≤ its smallest value (NaN buckets, never looked up, count none).
        let mut counted = 0usize;
        let bucket_start: Box<[u8]> = (0..BUCKETS as u32)
            .map(|bucket| {
                let smallest = f32::from_bits(bucket << BUCKET_SHIFT);
                if smallest.is_nan() {
                    return 0;
                }
                while counted < thresholds.len() && thresholds[counted] <= smallest {
                    counted += 1;
                }
                counted as u8
            })
            .collect();
        // A bucket steps twice exactly when two thresholds fall in it above its smallest
        // value; thresholds ascend, so neighbours are enough to look at.
        let one_step = !thresholds.windows(2).any(|pair| {
            let bucket = |t: f32| t.to_bits() >> BUCKET_SHIFT;
            let above_smallest = pair[0].to_bits() & ((1 << BUCKET_SHIFT) - 1) != 0;
            bucket(pair[0]) == bucket(pair[1]) && above_smallest
        });
        ByteTable {
            exposure_bits: exposure.to_bits(),
            thresholds,
            bucket_start,
            one_step,
        }
    }

    /// The exposure this table is for.
    pub fn exposure(&self) -> f32 {
        f32::from_bits(self.exposure_bits)
    }

    /// The byte `linear` encodes to: the formula's, the number of thresholds ≤ `linear`.
    #[inline]
    pub fn byte(&self, linear: f32) -> u8 {
        // NaN, zero and negatives are below every threshold (each is > 0): 0, as the
        // formula gives.
        if linear.is_nan() || linear <= 0.0 {
            return 0;
        }
        // Every value of the bucket is ≥ its smallest: start at that one's byte and step up
        // past the thresholds ≤ `linear`.
        let bucket = (linear.to_bits() >> BUCKET_SHIFT) as usize;
        let mut byte = self.bucket_start.get(bucket).copied().unwrap_or(u8::MAX) as usize;
        if self.one_step {
            let steps_up = self.thresholds.get(byte).is_some_and(|&t| t <= linear);
            return (byte + usize::from(steps_up)) as u8;
        }
        while byte < self.thresholds.len() && self.thresholds[byte] <= linear {
            byte += 1;
        }
        byte as u8
    }

    /// The 8-bit RGBA a PNG of `rgba` holds at this table's exposure (`png_pixels`).
    pub fn pixels(&self, rgba: &[f32]) -> Vec<u8> {
        rgba.chunks_exact(4)
            .flat_map(|t| {
                [
                    self.byte(t[0]),
                    self.byte(t[1]),
                    self.byte(t[2]),
                    alpha_byte(t[3]),
                ]
            })
            .collect()
    }

    /// The linear values [low, high) whose byte is within `tolerance` steps of `byte`:
    /// low = thresholds[byte − tolerance − 1] (−∞ when that is below byte 1), high =
    /// thresholds[byte + tolerance] (+∞ past byte 254).
    #[inline]
    pub fn band(&self, byte: u8, tolerance: u8) -> (f32, f32) {
        let (byte, tolerance) = (byte as usize, tolerance as usize);
        let low = match byte.checked_sub(tolerance + 1) {
            Some(k) => self.thresholds[k],
            None => f32::NEG_INFINITY,
        };
        let high = self
            .thresholds
            .get(byte + tolerance)
            .copied()
            .unwrap_or(f32::INFINITY);
        (low, high)
    }
}

/// The 8-bit RGBA a PNG of `rgba` holds at `exposure` (alpha 255 where the mask is > ½).
pub fn png_pixels(rgba: &[f32], exposure: f32) -> Vec<u8> {
    with_table(exposure, |table| table.pixels(rgba))
}

/// The byte a mask value becomes: 255 where it is > ½, else 0.
#[inline]
pub fn alpha_byte(mask: f32) -> u8 {
    if mask > 0.5 {
        255
    } else {
        0
    }
}

/// `f` with this thread's byte table for `exposure` (made once per exposure and thread).
fn with_table<T>(exposure: f32, f: impl FnOnce(&ByteTable) -> T) -> T {
    BYTE_TABLE.with(|cell| {
        let mut cached = cell.borrow_mut();
        let table = match cached.as_ref() {
            Some(table) if table.exposure_bits == exposure.to_bits() => table,
            _ => cached.insert(ByteTable::new(exposure)),
        };
        f(table)
    })
}

thread_local! {
    static BYTE_TABLE: RefCell<Option<ByteTable>> = const { RefCell::new(None) };
}

/// PNG bytes of a `width × height` RGBA image (`rgba`: linear f32, row-major): RGB scaled by
/// `exposure`, tone-mapped and sRGB-encoded to 8 bits, alpha 255 where the mask is > ½, else
/// 0. A buffer of the wrong length is an error.
pub fn encode_png(
    width: u32,
    height: u32,
    rgba: &[f32],
    exposure: f32,
) -> Result<Vec<u8>, EncodeError> {
    if rgba.len() != width as usize * height as usize * 4 {
        return Err(EncodeError::Png(format!(
            "{} values for a {width}×{height} RGBA image",
            rgba.len()
        )));
    }
    encode_png_pixels(width, height, &png_pixels(rgba, exposure))
}

/// PNG bytes of 8-bit RGBA `pixels` (fast compression, the Up filter).
pub fn encode_png_pixels(width: u32, height: u32, pixels: &[u8]) -> Result<Vec<u8>, EncodeError> {
    if pixels.len() != width as usize * height as usize * 4 {
        return Err(EncodeError::Png(format!(
            "{} bytes for a {width}×{height} RGBA8 image",
            pixels.len()
        )));
    }
    let mut out = Vec::new();
    PngEncoder::new_with_quality(&mut out, CompressionType::Fast, FilterType::Up)
        .write_image(pixels, width, height, ExtendedColorType::Rgba8)
        .map_err(|e| EncodeError::Png(e.to_string()))?;
    Ok(out)
}

/// Decodes a PNG to (width, height, RGBA8).
pub fn decode_png(bytes: &[u8]) -> Result<(u32, u32, Vec<u8>), EncodeError> {
    let image = image::load_from_memory_with_format(bytes, image::ImageFormat::Png)
        .map_err(|e| EncodeError::Png(e.to_string()))?
        .to_rgba8();
    Ok((image.width(), image.height(), image.into_raw()))
}

/// A PNG exposure multiplier: finite and greater than 0. The one place that rule lives; the
/// CLI, the HTTP query parser and the session each word their refusal for their own users.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Exposure(f32);

impl Exposure {
    /// `value` as an exposure, if it is finite and greater than 0.
    pub fn new(value: f32) -> Option<Exposure> {
        (value.is_finite() && value > 0.0).then_some(Exposure(value))
    }

    /// The multiplier, finite and greater than 0.
    pub(crate) fn get(self) -> f32 {
        self.0
    }
}

/// An exposure that puts the median lit texel's luminance at 0.5 before tone mapping
/// (1.0 for a black map).
pub fn auto_exposure(rgba: &[f32]) -> f32 {
    let mut luminance: Vec<f32> = rgba
        .chunks_exact(4)
        .filter(|t| t[3] > 0.5)
        .map(|t| crate::lightmap::luminance([t[0], t[1], t[2]]))
        .filter(|l| *l > 0.0 && l.is_finite())
        .collect();
    if luminance.is_empty() {
        return 1.0;
    }
    let middle = luminance.len() / 2;
    let (_, median, _) = luminance.select_nth_unstable_by(middle, f32::total_cmp);
    0.5 / *median
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tone_map_is_monotonic_and_bounded() {
        let mut last = -1.0;
        for i in 0..1000 {
            let v = tone_map(i as f32 * 0.05);
            assert!(v >= last && (0.0..=1.0).contains(&v));
            last = v;
        }
        assert_eq!(tone_map(-5.0), 0.0);
        assert_eq!(tone_map(1e30), 1.0);
        assert_eq!(tone_map(f32::INFINITY), 1.0);
    }

    #[test]
    fn byte_table_gives_the_formulas_bytes() {
        for exposure in [1.0f32, 0.0137, 250.0] {
            let table = ByteTable::new(exposure);
            let mut value = 1e-9f32;
            while value < 1e7 {
                for v in [value, value.next_up(), value * 1.0001] {
                    assert_eq!(
                        table.byte(v),
                        to_byte(v, exposure),
                        "value {v} at exposure {exposure}"
                    );
                }
                value *= 1.013;
            }
            for v in [0.0, -1.0, f32::NAN, f32::INFINITY, f32::MAX] {
                assert_eq!(table.byte(v), to_byte(v, exposure), "value {v}");
            }
        }
    }

    #[test]
    fn a_bucket_holds_at_most_one_step_at_every_exposure_from_1e_minus_6_to_1e6() {
        let mut exposure = 1e-6f32;
        while exposure < 1e6 {
            assert!(ByteTable::new(exposure).one_step, "exposure {exposure}");
            exposure *= 1.7;
        }
    }

    #[test]
    fn the_one_step_lookup_gives_the_bytes_the_stepping_loop_gives() {
        for exposure in [1.0f32, 0.0137, 250.0] {
            let table = ByteTable::new(exposure);
            let looping = ByteTable {
                one_step: false,
                ..table.clone()
            };
            let mut value = 1e-9f32;
            while value < 1e9 {
                for probe in [value.next_down(), value, value.next_up()] {
                    assert_eq!(table.byte(probe), looping.byte(probe), "{probe}");
                }
                value *= 1.0021;
            }
            for v in [f32::INFINITY, f32::MAX, f32::MIN_POSITIVE, f32::NAN] {
                assert_eq!(table.byte(v), looping.byte(v), "{v}");
            }
        }
    }

    #[test]
    fn the_bucket_index_counts_the_thresholds_exactly_at_their_edges() {
        for exposure in [1.0f32, 0.0137, 250.0, 1e-6] {
            let table = ByteTable::new(exposure);
            for &threshold in table.thresholds.iter().filter(|t| t.is_finite()) {
                let mut probe = threshold.next_down().next_down();
                for _ in 0..5 {
                    let counted = table.thresholds.partition_point(|&t| t <= probe) as u8;
                    assert_eq!(table.byte(probe), counted, "{probe} at exposure {exposure}");
                    probe = probe.next_up();
                }
            }
            for bucket in [0u32, 1, 1000, (BUCKETS - 1) as u32] {
                let smallest = f32::from_bits(bucket << BUCKET_SHIFT);
                let counted = table.thresholds.partition_point(|&t| t <= smallest) as u8;
                assert_eq!(table.byte(smallest), counted, "bucket {bucket}");
            }
            // Every bucket's start is the count of thresholds ≤ its smallest value.
            for bucket in 0..BUCKETS as u32 {
                let smallest = f32::from_bits(bucket << BUCKET_SHIFT);
                if !smallest.is_nan() {
                    let counted = table.thresholds.partition_point(|&t| t <= smallest) as u8;
                    assert_eq!(table.bucket_start[bucket as usize], counted, "{bucket}");
                }
            }
        }
    }

    #[test]
    fn a_band_holds_exactly_the_values_whose_byte_is_within_the_tolerance() {
        let table = ByteTable::new(0.0137);
        let mut value = 1e-6f32;
        while value < 1e6 {
            let byte = table.byte(value);
            for tolerance in [0u8, 1, 3] {
                let (low, high) = table.band(byte, tolerance);
                assert!(low <= value && value < high, "{value} in its own band");
                for probe in [low, low.next_down(), high, high.next_down()] {
                    if !probe.is_finite() || probe < 0.0 {
                        continue;
                    }
                    let inside = (low..high).contains(&probe);
                    let near = table.byte(probe).abs_diff(byte) <= tolerance;
                    assert_eq!(inside, near, "probe {probe} of byte {byte} ± {tolerance}");
                }
            }
            value *= 1.07;
        }
    }

    #[test]
    fn round_trips_with_alpha_mask() {
        let rgba = vec![0.0, 0.0, 0.0, 1.0, 1e6, 1e6, 1e6, 1.0, 0.5, 0.5, 0.5, 0.0];
        let (w, h, bytes) = decode_png(&encode_png(3, 1, &rgba, 1.0).unwrap()).unwrap();
        assert_eq!((w, h), (3, 1));
        assert_eq!(&bytes[0..4], &[0, 0, 0, 255]);
        assert_eq!(&bytes[4..8], &[255, 255, 255, 255]);
        assert_eq!(bytes[11], 0, "masked texel is transparent");
    }
}

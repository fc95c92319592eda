//! EXR through the `exr` crate: one RGBA layer, f32 or f16, run-length compressed (fast for
//! tiles and whole atlases alike), its blocks in increasing order: the same pixels always
//! give the same bytes (the crate compresses blocks in parallel, and in its default order
//! writes each as it is done, so two encodes of one image could differ in bytes).

use std::io::Cursor;

use exr::prelude::*;
use std::result::Result;

use super::EncodeError;

/// Largest finite f16: values above it are clamped to it instead of turning into infinity.
pub const F16_MAX: f32 = 65504.0;

/// EXR bytes of a `width × height` RGBA image (`rgba`: linear f32, row-major, 4 values a
/// texel): f32 samples, or f16 if `half` (NaN becomes 0, values beyond ±`F16_MAX` are
/// clamped to it). A buffer of the wrong length is an error.
pub fn encode_exr(
    width: u32,
    height: u32,
    rgba: &[f32],
    half: bool,
) -> Result<Vec<u8>, EncodeError> {
    let (w, h) = (width as usize, height as usize);
    if rgba.len() != w * h * 4 {
        return Err(EncodeError::Exr(format!(
            "{} values for a {w}×{h} RGBA image",
            rgba.len()
        )));
    }
    let mut bytes = Vec::new();
    let size = Vec2(w, h);
    // One layer of RGBA samples converted by `$convert` (f32 → f32, or f32 → clamped f16): a
    // macro, since the exr writer's bounds over the sample type do not fit a generic function.
    macro_rules! write_rgba {
        ($convert:expr) => {{
            let convert = $convert;
            let channels = SpecificChannels::rgba(|p: Vec2<usize>| {
                let i = (p.y() * w + p.x()) * 4;
                (
                    convert(rgba[i]),
                    convert(rgba[i + 1]),
                    convert(rgba[i + 2]),
                    convert(rgba[i + 3]),
                )
            });
            let layer = Layer::new(
                size,
                LayerAttributes::default(),
                Encoding {
                    line_order: LineOrder::Increasing,
                    ..Encoding::FAST_LOSSLESS
                },
                channels,
            );
            Image::from_layer(layer)
                .write()
                .to_buffered(Cursor::new(&mut bytes))
        }};
    }
    let result = if half {
        write_rgba!(|v: f32| f16::from_f32(if v.is_nan() {
            0.0
        } else {
            v.clamp(-F16_MAX, F16_MAX)
        }))
    } else {
        write_rgba!(|v: f32| v)
    };
    result.map_err(|e| EncodeError::Exr(e.to_string()))?;
    Ok(bytes)
}

/// Decodes the first RGBA layer of an EXR (f16 or f32) to (width, height, RGBA f32).
pub fn decode_exr(bytes: &[u8]) -> Result<(u32, u32, Vec<f32>), EncodeError> {
    let image = read()
        .no_deep_data()
        .largest_resolution_level()
        .rgba_channels(
            |resolution, _| {
                (
                    resolution.width(),
                    vec![0.0f32; resolution.width() * resolution.height() * 4],
                )
            },
            |(width, pixels): &mut (usize, Vec<f32>),
             p: Vec2<usize>,
             (r, g, b, a): (f32, f32, f32, f32)| {
                let i = (p.y() * *width + p.x()) * 4;
                pixels[i..i + 4].copy_from_slice(&[r, g, b, a]);
            },
        )
        .first_valid_layer()
        .all_attributes()
        .from_buffered(Cursor::new(bytes))
        .map_err(|e| EncodeError::Exr(e.to_string()))?;
    let size = image.layer_data.size;
    Ok((
        size.width() as u32,
        size.height() as u32,
        image.layer_data.channel_data.pixels.1,
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_same_pixels_give_the_same_bytes() {
        // Large enough for many blocks, so a parallel writer could finish them out of order.
        let (w, h) = (256u32, 256u32);
        let rgba: Vec<f32> = (0..w * h * 4)
            .map(|i| (i.wrapping_mul(2_654_435_761) % 1000) as f32 * 0.37)
            .collect();
        let first = encode_exr(w, h, &rgba, false).unwrap();
        let meta = exr::meta::MetaData::read_from_buffered(Cursor::new(&first), false).unwrap();
        assert_eq!(meta.headers[0].line_order, LineOrder::Increasing);
        for _ in 0..4 {
            assert_eq!(encode_exr(w, h, &rgba, false).unwrap(), first);
        }
    }

    #[test]
    fn round_trips_f32_and_clamps_f16() {
        let rgba = vec![1.5, 2.0e5, 0.25, 1.0, 0.0, 0.0, 1e-3, 0.0];
        let (w, h, back) = decode_exr(&encode_exr(2, 1, &rgba, false).unwrap()).unwrap();
        assert_eq!((w, h), (2, 1));
        assert_eq!(back, rgba);
        let (_, _, half) = decode_exr(&encode_exr(2, 1, &rgba, true).unwrap()).unwrap();
        assert_eq!(half[1], F16_MAX, "2e5 saturates at the f16 maximum");
        assert!(half.iter().all(|v| v.is_finite()));
        assert!((half[6] - 1e-3).abs() < 1e-6);
    }

    #[test]
    fn refuses_a_wrong_buffer_size_and_garbage() {
        assert!(encode_exr(2, 2, &[0.0; 4], false).is_err());
        assert!(decode_exr(b"not an exr").is_err());
    }
}

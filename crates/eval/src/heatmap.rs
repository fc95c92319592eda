//! Error maps as heat maps: per texel |model − reference| in lux, on a logarithmic colour
//! scale shared by every map of one figure, with the scale drawn as a labelled colour bar.
//!
//! The ramp is an approximation of matplotlib's "inferno" (perceptually ordered, readable in
//! grey): black is an error at or below the scale's low end, pale yellow at or above its high
//! end. Texels on no surface are light grey, texels of hidden objects mid grey.

use std::path::Path;

use anyhow::{anyhow, Result};
use plotters::coord::Shift;
use plotters::prelude::*;
use serde::{Deserialize, Serialize};

use super::charts::{format_tick, log_axis, register_fonts, write_rgb_png, FONT};

/// (position, sRGB) control points of the ramp.
const INFERNO: [(f32, [u8; 3]); 9] = [
    (0.0, [0, 0, 4]),
    (0.125, [31, 12, 72]),
    (0.25, [85, 15, 109]),
    (0.375, [136, 34, 106]),
    (0.5, [186, 54, 85]),
    (0.625, [227, 89, 51]),
    (0.75, [249, 140, 10]),
    (0.875, [249, 201, 50]),
    (1.0, [252, 255, 164]),
];

pub const EMPTY_COLOUR: [u8; 3] = [222, 222, 226];
pub const HIDDEN_COLOUR: [u8; 3] = [140, 140, 146];

/// The colour at t ∈ [0, 1] (clamped).
pub fn ramp(t: f32) -> [u8; 3] {
    let t = if t.is_nan() { 1.0 } else { t.clamp(0.0, 1.0) };
    let i = INFERNO
        .iter()
        .position(|(p, _)| *p >= t)
        .unwrap_or(INFERNO.len() - 1)
        .max(1);
    let ((p0, c0), (p1, c1)) = (INFERNO[i - 1], INFERNO[i]);
    let f = (t - p0) / (p1 - p0);
    [0, 1, 2].map(|k| (c0[k] as f32 + f * (c1[k] as f32 - c0[k] as f32)).round() as u8)
}

/// A logarithmic scale from `low` to `high` lux (0 < low < high).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct HeatScale {
    pub low: f32,
    pub high: f32,
}

impl HeatScale {
    /// Four decades, up to the power of ten at or above the largest error (a unit scale if
    /// there is none).
    pub fn for_peak(peak: f32) -> HeatScale {
        let high = if peak.is_finite() && peak > 0.0 {
            10f32.powf(peak.log10().ceil())
        } else {
            1.0
        };
        HeatScale {
            low: high * 1e-4,
            high,
        }
    }

    pub fn position(&self, value: f32) -> f32 {
        if value.is_nan() {
            return 1.0;
        }
        if value <= self.low {
            return 0.0;
        }
        ((value / self.low).ln() / (self.high / self.low).ln()).clamp(0.0, 1.0)
    }
}

/// What a texel is, for colouring: a surface (with an error), no surface, or a hidden object.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum TexelKind {
    Surface,
    Empty,
    Hidden,
}

/// RGB8 pixels of a heat map.
pub fn heat_pixels(errors: &[f32], kinds: &[TexelKind], scale: HeatScale) -> Vec<u8> {
    errors
        .iter()
        .zip(kinds)
        .flat_map(|(&error, kind)| match kind {
            TexelKind::Surface => ramp(scale.position(error)),
            TexelKind::Empty => EMPTY_COLOUR,
            TexelKind::Hidden => HIDDEN_COLOUR,
        })
        .collect()
}

/// Writes a heat map PNG, one pixel per texel.
pub fn write_heatmap(
    path: &Path,
    width: u32,
    height: u32,
    errors: &[f32],
    kinds: &[TexelKind],
    scale: HeatScale,
) -> Result<()> {
    write_rgb_png(path, width, height, &heat_pixels(errors, kinds, scale))
}

/// One image of a panel: a title and RGB8 pixels.
pub struct PanelImage {
    pub title: String,
    pub width: u32,
    pub height: u32,
    pub rgb: Vec<u8>,
}

/// Writes the colour bar of `scale` alone, as PNG and SVG; returns their file names.
pub fn write_scale_bar(
    dir: &Path,
    stem: &str,
    scale: HeatScale,
    caption: &str,
) -> Result<[String; 2]> {
    register_fonts()?;
    let (w, h) = (720u32, 130u32);
    let png_name = format!("{stem}.png");
    let svg_name = format!("{stem}.svg");
    let mut buffer = vec![0u8; (w * h * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut buffer, (w, h)).into_drawing_area();
        root.fill(&WHITE)
            .map_err(|e| anyhow!("drawing {png_name}: {e}"))?;
        draw_bar(&root, scale, caption).map_err(|e| anyhow!("drawing {png_name}: {e}"))?;
        root.present()
            .map_err(|e| anyhow!("drawing {png_name}: {e}"))?;
    }
    write_rgb_png(&dir.join(&png_name), w, h, &buffer)?;
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (w, h)).into_drawing_area();
        root.fill(&WHITE)
            .map_err(|e| anyhow!("drawing {svg_name}: {e}"))?;
        draw_bar(&root, scale, caption).map_err(|e| anyhow!("drawing {svg_name}: {e}"))?;
        root.present()
            .map_err(|e| anyhow!("drawing {svg_name}: {e}"))?;
    }
    std::fs::write(dir.join(&svg_name), svg).map_err(|e| anyhow!("writing {svg_name}: {e}"))?;
    Ok([png_name, svg_name])
}

/// Writes images side by side with their titles above and the colour bar below (PNG).
pub fn write_panel(
    path: &Path,
    title: &str,
    images: &[PanelImage],
    scale: HeatScale,
    caption: &str,
) -> Result<()> {
    register_fonts()?;
    let gap = 16u32;
    let image_w = images.iter().map(|i| i.width).max().unwrap_or(1);
    let image_h = images.iter().map(|i| i.height).max().unwrap_or(1);
    let w = (gap + (image_w + gap) * images.len() as u32).max(720);
    let (title_h, label_h, bar_h) = (40u32, 28u32, 130u32);
    let h = title_h + label_h + image_h + gap + bar_h;
    let mut buffer = vec![0u8; w as usize * h as usize * 3];
    let fail = |e: String| anyhow!("drawing {}: {e}", path.display());
    {
        let root = BitMapBackend::with_buffer(&mut buffer, (w, h)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| fail(e.to_string()))?;
        let bold = (FONT, 22).into_font().style(FontStyle::Bold);
        root.draw(&Text::new(title.to_string(), (gap as i32, 10), bold))
            .map_err(|e| fail(e.to_string()))?;
        let left = ((w - (image_w + gap) * images.len() as u32 + gap) / 2) as i32;
        for (i, image) in images.iter().enumerate() {
            let x = left + (i as u32 * (image_w + gap)) as i32;
            let y = (title_h + label_h) as i32;
            root.draw(&Text::new(
                image.title.clone(),
                (x, (title_h + 4) as i32),
                (FONT, 15),
            ))
            .map_err(|e| fail(e.to_string()))?;
            let element = BitMapElement::with_owned_buffer(
                (x, y),
                (image.width, image.height),
                image.rgb.clone(),
            )
            .ok_or_else(|| {
                fail(format!(
                    "image '{}' has the wrong number of pixels",
                    image.title
                ))
            })?;
            root.draw(&element).map_err(|e| fail(e.to_string()))?;
            let frame = [
                (x - 1, y - 1),
                (x + image.width as i32, y + image.height as i32),
            ];
            root.draw(&Rectangle::new(frame, BLACK.stroke_width(1)))
                .map_err(|e| fail(e.to_string()))?;
        }
        let (_, bar) = root.split_vertically(h - bar_h);
        draw_bar(&bar, scale, caption).map_err(|e| fail(e.to_string()))?;
        root.present().map_err(|e| fail(e.to_string()))?;
    }
    write_rgb_png(path, w, h, &buffer)
}

/// Scales RGB8 pixels up by an integer factor (nearest neighbour), so small atlases stay visible.
pub fn upscale(rgb: &[u8], width: u32, height: u32, factor: u32) -> Vec<u8> {
    if factor <= 1 {
        return rgb.to_vec();
    }
    let mut out = Vec::with_capacity(rgb.len() * (factor * factor) as usize);
    for y in 0..height * factor {
        for x in 0..width * factor {
            let i = (((y / factor) * width + x / factor) * 3) as usize;
            out.extend_from_slice(&rgb[i..i + 3]);
        }
    }
    out
}

fn draw_bar<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    scale: HeatScale,
    caption: &str,
) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>>
where
    DB::ErrorType: 'static,
{
    let (low, high) = (scale.low as f64, scale.high as f64);
    let mut chart = ChartBuilder::on(area)
        .margin_left(30)
        .margin_right(40)
        .margin_top(8)
        .x_label_area_size(56)
        .build_cartesian_2d(log_axis(low, high), 0.0..1.0f64)?;
    chart
        .configure_mesh()
        .disable_y_mesh()
        .disable_y_axis()
        .disable_x_mesh()
        .x_desc(caption)
        .x_label_formatter(&|v| format_tick(*v))
        .label_style((FONT, 13))
        .axis_desc_style((FONT, 15))
        .draw()?;
    let steps = 256;
    let ratio = high / low;
    chart.draw_series((0..steps).map(|i| {
        let (a, b) = (i as f64 / steps as f64, (i + 1) as f64 / steps as f64);
        let colour = ramp(((a + b) / 2.0) as f32);
        Rectangle::new(
            [(low * ratio.powf(a), 0.0), (low * ratio.powf(b), 1.0)],
            RGBColor(colour[0], colour[1], colour[2]).filled(),
        )
    }))?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ramp_runs_dark_to_light() {
        assert_eq!(ramp(0.0), [0, 0, 4]);
        assert_eq!(ramp(1.0), [252, 255, 164]);
        assert_eq!(ramp(-3.0), ramp(0.0));
        let luminance =
            |c: [u8; 3]| 0.2126 * c[0] as f32 + 0.7152 * c[1] as f32 + 0.0722 * c[2] as f32;
        let mut last = -1.0;
        for i in 0..=100 {
            let l = luminance(ramp(i as f32 / 100.0));
            assert!(l >= last - 0.5, "ramp luminance falls at {i}");
            last = l;
        }
    }

    #[test]
    fn scale_is_logarithmic() {
        let scale = HeatScale {
            low: 0.01,
            high: 100.0,
        };
        assert_eq!(scale.position(0.0), 0.0);
        assert!((scale.position(1.0) - 0.5).abs() < 1e-6);
        assert_eq!(scale.position(1e9), 1.0);
        assert_eq!(
            HeatScale::for_peak(0.0),
            HeatScale {
                low: 1e-4,
                high: 1.0
            }
        );
        assert_eq!(HeatScale::for_peak(16.9).high, 100.0);
    }

    #[test]
    fn upscales_by_repeating_pixels() {
        let rgb = [1, 2, 3, 4, 5, 6];
        assert_eq!(
            upscale(&rgb, 2, 1, 2),
            vec![1, 2, 3, 1, 2, 3, 4, 5, 6, 4, 5, 6, 1, 2, 3, 1, 2, 3, 4, 5, 6, 4, 5, 6]
        );
    }
}

//! Charts with `plotters`: one figure of log–log panels side by side, each with named series
//! of points (optionally joined, optionally with min–max spreads in x and y, optionally
//! labelled), drawn twice from the same description: PNG (an RGB buffer through
//! `BitMapBackend`, encoded by the `image` crate) and SVG.
//!
//! Text is DejaVu Sans, embedded by the `dejavu` crate and registered with plotters once (its
//! `ab_glyph` text has no system fonts to fall back on).

use std::path::Path;
use std::sync::OnceLock;

use anyhow::{anyhow, Context, Result};
use plotters::coord::combinators::{LogCoord, WithKeyPoints};
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use plotters::style::FontStyle;

/// Tableau 10: distinct on white and for the common colour-vision deficiencies.
pub const PALETTE: [RGBColor; 8] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(127, 127, 127),
];

pub const FONT: &str = "sans-serif";

/// Registers DejaVu Sans as plotters' "sans-serif" (regular and bold); idempotent.
pub fn register_fonts() -> Result<()> {
    static DONE: OnceLock<Result<(), String>> = OnceLock::new();
    DONE.get_or_init(|| {
        plotters::style::register_font(FONT, FontStyle::Normal, dejavu::sans::regular())
            .and_then(|_| {
                plotters::style::register_font(FONT, FontStyle::Bold, dejavu::sans::bold())
            })
            .map_err(|_| "the embedded DejaVu Sans font did not parse".to_string())
    })
    .clone()
    .map_err(|e| anyhow!(e))
}

#[derive(Clone, Debug, Default)]
pub struct Point {
    pub x: f64,
    pub y: f64,
    /// (min, max) drawn as a horizontal bar through the point.
    pub x_span: Option<(f64, f64)>,
    /// (min, max) drawn as a vertical bar through the point.
    pub y_span: Option<(f64, f64)>,
    /// A short label beside the point.
    pub label: Option<String>,
}

impl Point {
    pub fn new(x: f64, y: f64) -> Point {
        Point {
            x,
            y,
            ..Point::default()
        }
    }

    pub fn labelled(x: f64, y: f64, label: impl Into<String>) -> Point {
        Point {
            x,
            y,
            label: Some(label.into()),
            ..Point::default()
        }
    }
}

#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Marker {
    #[default]
    Circle,
    Cross,
    Triangle,
    Square,
}

#[derive(Clone, Debug, Default)]
pub struct Series {
    pub name: String,
    pub points: Vec<Point>,
    /// Join the points with a line (solid, or dashed).
    pub joined: bool,
    pub dashed: bool,
    pub marker: Marker,
    /// Index into `PALETTE` (default: the series' position in its panel).
    pub colour: Option<usize>,
}

#[derive(Clone, Debug, Default)]
pub struct Panel {
    pub title: String,
    pub x_label: String,
    pub y_label: String,
    pub series: Vec<Series>,
}

#[derive(Clone, Debug, Default)]
pub struct Figure {
    pub title: String,
    pub panels: Vec<Panel>,
    /// Size of one panel in pixels.
    pub panel_size: (u32, u32),
}

/// Pixels of the figure's title strip, and of one row of its legend.
const TITLE_H: u32 = 40;
const LEGEND_ROW_H: u32 = 28;
const LEGEND_FONT: u32 = 14;

/// One legend entry: name, colour index, marker.
type Entry = (String, usize, Marker);

/// Every named series once (by name, first appearance), with its colour and marker.
fn legend_entries(figure: &Figure) -> Vec<Entry> {
    let mut entries: Vec<Entry> = Vec::new();
    for panel in &figure.panels {
        for (i, series) in panel.series.iter().enumerate() {
            if !series.name.is_empty() && !entries.iter().any(|e| e.0 == series.name) {
                entries.push((
                    series.name.clone(),
                    series.colour.unwrap_or(i),
                    series.marker,
                ));
            }
        }
    }
    entries
}

/// Where each entry goes in a legend `width` pixels wide: (row, x) per entry, and rows.
fn legend_layout(entries: &[Entry], width: u32) -> (Vec<(u32, i32)>, u32) {
    let mut places = Vec::new();
    let (mut row, mut x) = (0u32, 24i32);
    for (name, _, _) in entries {
        // DejaVu Sans averages about half an em per character.
        let item = 34 + (name.chars().count() as f64 * LEGEND_FONT as f64 * 0.5) as i32;
        if x + item > width as i32 - 16 && x > 24 {
            row += 1;
            x = 24;
        }
        places.push((row, x));
        x += item + 18;
    }
    (places, if entries.is_empty() { 0 } else { row + 1 })
}

/// Writes `<dir>/<stem>.png` and `<dir>/<stem>.svg`; returns their file names.
pub fn write_figure(figure: &Figure, dir: &Path, stem: &str) -> Result<[String; 2]> {
    register_fonts()?;
    let w = figure.panel_size.0 * figure.panels.len().max(1) as u32;
    let (_, rows) = legend_layout(&legend_entries(figure), w);
    let h = TITLE_H + figure.panel_size.1 + rows * LEGEND_ROW_H + if rows > 0 { 12 } else { 0 };
    let png_name = format!("{stem}.png");
    let svg_name = format!("{stem}.svg");

    let mut buffer = vec![0u8; w as usize * h as usize * 3];
    {
        let root = BitMapBackend::with_buffer(&mut buffer, (w, h)).into_drawing_area();
        draw(root, figure).map_err(|e| anyhow!("drawing {png_name}: {e}"))?;
    }
    write_rgb_png(&dir.join(&png_name), w, h, &buffer)?;

    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (w, h)).into_drawing_area();
        draw(root, figure).map_err(|e| anyhow!("drawing {svg_name}: {e}"))?;
    }
    let svg_path = dir.join(&svg_name);
    std::fs::write(&svg_path, svg).with_context(|| format!("writing {}", svg_path.display()))?;
    Ok([png_name, svg_name])
}

/// Encodes an RGB8 buffer as PNG (best compression: charts are small and go into the README).
pub fn write_rgb_png(path: &Path, width: u32, height: u32, rgb: &[u8]) -> Result<()> {
    use image::codecs::png::{CompressionType, FilterType, PngEncoder};
    use image::ImageEncoder;
    let mut bytes = Vec::new();
    PngEncoder::new_with_quality(&mut bytes, CompressionType::Best, FilterType::Adaptive)
        .write_image(rgb, width, height, image::ExtendedColorType::Rgb8)
        .with_context(|| format!("encoding {}", path.display()))?;
    std::fs::write(path, bytes).with_context(|| format!("writing {}", path.display()))
}

/// The smallest and largest positive values, widened so points sit inside the frame (at
/// least a factor 4 wide).
fn log_range(values: impl Iterator<Item = f64>) -> (f64, f64) {
    let (lo, hi) = values
        .filter(|v| v.is_finite() && *v > 0.0)
        .fold((f64::INFINITY, 0.0f64), |(lo, hi), v| {
            (lo.min(v), hi.max(v))
        });
    if !(lo.is_finite() && hi > 0.0) {
        return (0.1, 10.0);
    }
    let (lo, hi) = (lo / 1.5, hi * 1.5);
    if hi / lo < 4.0 {
        let middle = (lo * hi).sqrt();
        (middle / 2.0, middle * 2.0)
    } else {
        (lo, hi)
    }
}

/// Ticks of a log axis over [lo, hi]: labelled ones at 1, 2 and 5 times a power of ten (only
/// the powers of ten past four decades), grid lines at every integer multiple (only the
/// powers past eight decades).
fn log_ticks(lo: f64, hi: f64) -> (Vec<f64>, Vec<f64>) {
    let decades = (hi / lo).log10();
    let labelled: &[f64] = if decades > 4.0 {
        &[1.0]
    } else {
        &[1.0, 2.0, 5.0]
    };
    let lines: Vec<f64> = if decades > 8.0 {
        vec![1.0]
    } else {
        (1..10).map(f64::from).collect()
    };
    let (mut bold, mut light) = (Vec::new(), Vec::new());
    let mut decade = 10f64.powf(lo.log10().floor());
    while decade <= hi {
        for (set, multiples) in [(&mut bold, labelled), (&mut light, lines.as_slice())] {
            set.extend(
                multiples
                    .iter()
                    .map(|m| m * decade)
                    .filter(|v| (lo..=hi).contains(v)),
            );
        }
        decade *= 10.0;
    }
    (bold, light)
}

/// "1e-3", "0.02", "5", "300", "2e4": short labels for a log axis.
pub fn format_tick(value: f64) -> String {
    if value == 0.0 {
        return "0".into();
    }
    let exponent = value.abs().log10().floor() as i32;
    if (-2..=3).contains(&exponent) {
        let decimals = (-exponent).max(0) as usize;
        let text = format!("{value:.decimals$}");
        // 0.30 → 0.3, but keep integers as they are.
        if text.contains('.') {
            text.trim_end_matches('0').trim_end_matches('.').to_string()
        } else {
            text
        }
    } else {
        let mantissa = value / 10f64.powi(exponent);
        if (mantissa - mantissa.round()).abs() < 1e-6 {
            format!("{}e{exponent}", mantissa.round())
        } else {
            format!("{mantissa:.1}e{exponent}")
        }
    }
}

fn draw<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    figure: &Figure,
) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>>
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE)?;
    let root = root.titled(&figure.title, (FONT, 24).into_font().style(FontStyle::Bold))?;
    let (plots, legend) = root.split_vertically(figure.panel_size.1);
    let areas = plots.split_evenly((1, figure.panels.len().max(1)));
    for (area, panel) in areas.iter().zip(&figure.panels) {
        draw_panel(area, panel)?;
    }
    let entries = legend_entries(figure);
    let (places, _) = legend_layout(&entries, legend.dim_in_pixel().0);
    for ((name, colour, marker), (row, x)) in entries.iter().zip(places) {
        let style = PALETTE[colour % PALETTE.len()].filled();
        let y = (row * LEGEND_ROW_H + LEGEND_ROW_H / 2 + 4) as i32;
        let at = (x + 8, y);
        match marker {
            Marker::Circle => legend.draw(&Circle::new(at, 5, style))?,
            Marker::Cross => legend.draw(&Cross::new(at, 6, style.stroke_width(3)))?,
            Marker::Triangle => legend.draw(&TriangleMarker::new(at, 7, style))?,
            Marker::Square => legend.draw(&Rectangle::new(
                [(at.0 - 5, at.1 - 5), (at.0 + 5, at.1 + 5)],
                style,
            ))?,
        }
        let font = TextStyle::from((FONT, LEGEND_FONT).into_font())
            .pos(Pos::new(HPos::Left, VPos::Center));
        legend.draw(&Text::new(name.clone(), (x + 22, y), font))?;
    }
    root.present()
}

/// A log axis over [lo, hi] with `log_ticks`' labels and grid lines.
pub fn log_axis(lo: f64, hi: f64) -> WithKeyPoints<LogCoord<f64>> {
    let (bold, light) = log_ticks(lo, hi);
    (lo..hi)
        .log_scale()
        .with_key_points(bold)
        .with_light_points(light)
}

fn draw_panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    panel: &Panel,
) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>>
where
    DB::ErrorType: 'static,
{
    let points = || panel.series.iter().flat_map(|s| s.points.iter());
    let xs = points().flat_map(|p| {
        [Some(p.x), p.x_span.map(|s| s.0), p.x_span.map(|s| s.1)]
            .into_iter()
            .flatten()
    });
    let ys = points().flat_map(|p| {
        [Some(p.y), p.y_span.map(|s| s.0), p.y_span.map(|s| s.1)]
            .into_iter()
            .flatten()
    });
    let (x0, x1) = log_range(xs);
    let (y0, y1) = log_range(ys);
    let mut chart = ChartBuilder::on(area)
        .caption(&panel.title, (FONT, 18))
        .margin(14)
        .x_label_area_size(48)
        .y_label_area_size(72)
        .build_cartesian_2d(log_axis(x0, x1), log_axis(y0, y1))?;
    chart
        .configure_mesh()
        .x_desc(panel.x_label.as_str())
        .y_desc(panel.y_label.as_str())
        .x_label_formatter(&|v| format_tick(*v))
        .y_label_formatter(&|v| format_tick(*v))
        .label_style((FONT, 13))
        .axis_desc_style((FONT, 15))
        .light_line_style(RGBColor(238, 238, 238))
        .bold_line_style(RGBColor(205, 205, 205))
        .draw()?;
    let inside = |p: &&Point| p.x > 0.0 && p.y > 0.0 && p.x.is_finite() && p.y.is_finite();
    for (i, series) in panel.series.iter().enumerate() {
        let colour = PALETTE[series.colour.unwrap_or(i) % PALETTE.len()];
        let visible: Vec<&Point> = series.points.iter().filter(inside).collect();
        if series.joined && visible.len() > 1 {
            let line: Vec<(f64, f64)> = visible.iter().map(|p| (p.x, p.y)).collect();
            if series.dashed {
                chart.draw_series(DashedLineSeries::new(line, 8, 5, colour.stroke_width(2)))?;
            } else {
                chart.draw_series(LineSeries::new(line, colour.stroke_width(2)))?;
            }
        }
        let bar_style = colour.mix(0.8).stroke_width(2);
        chart.draw_series(visible.iter().filter_map(|p| {
            p.y_span
                .filter(|(lo, _)| *lo > 0.0)
                .map(|(lo, hi)| ErrorBar::new_vertical(p.x, lo, p.y, hi, bar_style, 10))
        }))?;
        chart.draw_series(visible.iter().filter_map(|p| {
            p.x_span
                .filter(|(lo, _)| *lo > 0.0)
                .map(|(lo, hi)| ErrorBar::new_horizontal(p.y, lo, p.x, hi, bar_style, 10))
        }))?;
        let marker = series.marker;
        let style = colour.filled();
        let at = |p: &&Point| (p.x, p.y);
        // One arm per shape: a plotters series wants one concrete element type.
        match marker {
            Marker::Circle => {
                chart.draw_series(visible.iter().map(|p| Circle::new(at(p), 5, style)))?;
            }
            Marker::Cross => {
                chart.draw_series(
                    visible
                        .iter()
                        .map(|p| Cross::new(at(p), 6, style.stroke_width(3))),
                )?;
            }
            Marker::Triangle => {
                chart.draw_series(visible.iter().map(|p| TriangleMarker::new(at(p), 7, style)))?;
            }
            Marker::Square => {
                let square = [(-5, -5), (5, 5)];
                chart.draw_series(
                    visible
                        .iter()
                        .map(|p| EmptyElement::at(at(p)) + Rectangle::new(square, style)),
                )?;
            }
        }
        chart.draw_series(visible.iter().filter_map(|p| {
            p.label.as_ref().map(|text| {
                EmptyElement::at((p.x, p.y))
                    + Text::new(
                        text.clone(),
                        (7, -16),
                        (FONT, 12).into_font().color(&colour.mix(0.95)),
                    )
            })
        }))?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tick_labels_are_short() {
        assert_eq!(format_tick(1e-3), "1e-3");
        assert_eq!(format_tick(0.02), "0.02");
        assert_eq!(format_tick(0.3), "0.3");
        assert_eq!(format_tick(5.0), "5");
        assert_eq!(format_tick(300.0), "300");
        assert_eq!(format_tick(20000.0), "2e4");
        assert_eq!(format_tick(2.5e-5), "2.5e-5");
    }

    #[test]
    fn log_ranges_contain_their_values() {
        let (lo, hi) = log_range([1e-3, 5.0, -1.0, 0.0].into_iter());
        assert!(lo < 1e-3 && hi > 5.0);
        let (lo, hi) = log_range([2.0, 2.0].into_iter());
        assert!(lo < 2.0 && hi > 2.0);
        let (bold, light) = log_ticks(0.015, 0.3);
        assert_eq!(bold, vec![0.02, 0.05, 0.1, 0.2]);
        assert_eq!(light.len(), 8 + 2);
        assert_eq!(log_ticks(1e-7, 1.0).0.len(), 8);
        assert_eq!(log_range(std::iter::empty()), (0.1, 10.0));
    }
}

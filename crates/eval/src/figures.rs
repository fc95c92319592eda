//! The report's pictures, from the experiments' rows: the three charts (bake quality, ways to
//! a state, memory against accuracy) as `charts::Figure`s, and figure 4's heat maps, reference
//! image, colour bar and side-by-side panel.

use std::path::Path;

use anyhow::{Context, Result};

use super::charts::{Figure, Marker, Panel, Point, Series};
use super::cycles::{CurvePoint, CyclesComparison, CyclesLayout};
use super::heatmap::{self, HeatScale, PanelImage, TexelKind};
use super::metrics::error_map;
use super::runs::{BakeQualityRow, Method, ModelErrors, PruneRow, StateMaps};
use super::states::{set_arguments, EvalState};
use super::{Failure, MethodSummary};
use relight_core::bake::Bake;
use relight_core::encode;

const PANEL: (u32, u32) = (600, 460);

/// Figure 1: error against bake time, one series per sub-texel count, points labelled with
/// their area-light sample counts.
pub fn bake_quality(rows: &[BakeQualityRow], cycles: Option<&CyclesComparison>) -> Figure {
    let mut subsamples: Vec<u32> = rows.iter().map(|r| r.subsamples).collect();
    subsamples.dedup();
    let series = |value: fn(&BakeQualityRow) -> f64| -> Vec<Series> {
        subsamples
            .iter()
            .enumerate()
            .map(|(i, &n)| {
                sweep_series(
                    i,
                    format!("{n}×{n} sub-texel samples"),
                    rows.iter()
                        .filter(|r| r.subsamples == n)
                        .map(|r| {
                            Point::labelled(r.bake_seconds, value(r), r.area_samples.to_string())
                        })
                        .collect(),
                )
            })
            .collect()
    };
    let mut panels = vec![
        Panel {
            title: "RMSE against the converged reference".into(),
            x_label: "bake time (s)".into(),
            y_label: "RMSE (lux)".into(),
            series: series(|r| r.error.rmse),
        },
        Panel {
            title: "Mean relative error against the reference".into(),
            x_label: "bake time (s)".into(),
            y_label: "mean relative error".into(),
            series: series(|r| r.error.mean_relative),
        },
    ];
    if let Some(cycles) = cycles {
        panels.push(against_cycles(cycles));
    }
    Figure {
        title: "Bake quality against bake time (labels: area-light samples; Cycles: samples)"
            .into(),
        panels,
        panel_size: PANEL,
    }
}

/// One sub-texel count's curve of figure 1, joined, circles for the first and squares after.
fn sweep_series(index: usize, name: String, points: Vec<Point>) -> Series {
    Series {
        name,
        points,
        joined: true,
        marker: if index == 0 {
            Marker::Circle
        } else {
            Marker::Square
        },
        ..Series::default()
    }
}

/// Figure 1's third panel: relight's curves and Cycles' against one converged Cycles
/// reference (`cycles`).
fn against_cycles(cycles: &CyclesComparison) -> Panel {
    let curve = |points: &[CurvePoint]| -> Vec<Point> {
        points
            .iter()
            .map(|p| Point::labelled(p.seconds, p.rel_rmse, p.label.clone()))
            .collect()
    };
    let mut series: Vec<Series> = cycles
        .relight
        .iter()
        .enumerate()
        .map(|(i, (n, points))| {
            sweep_series(i, format!("relight, {n}×{n} sub-texel"), curve(points))
        })
        .collect();
    series.push(Series {
        name: format!("Blender Cycles, {}", cycles.layout.name()),
        points: curve(&cycles.cycles),
        joined: true,
        marker: Marker::Triangle,
        ..Series::default()
    });
    Panel {
        title: format!(
            "Against Cycles at {} samples ({}² {})",
            cycles.reference_samples,
            cycles.reference_resolution,
            match cycles.layout {
                CyclesLayout::Atlas => "atlas, same texels",
                CyclesLayout::PerMesh => "per mesh",
            }
        ),
        x_label: "bake time (s)".into(),
        y_label: "relative RMSE".into(),
        series,
    }
}

fn marker_of(method: Method) -> Marker {
    match method {
        Method::DirtyExact => Marker::Circle,
        Method::DirtyPoster => Marker::Triangle,
        Method::WholeExact => Marker::Square,
        Method::Rebake { .. } => Marker::Cross,
    }
}

/// Figure 2: one point per method at its median time and median error, bars min–max over
/// the states; left against the converged references, right (recomposites only) against the
/// rebake with the bake's own samples.
pub fn ways_to_a_state(summaries: &[MethodSummary]) -> Figure {
    let point = |s: &MethodSummary, y: f64, span: (f64, f64)| Point {
        x: s.seconds.median,
        y,
        x_span: Some((s.seconds.min, s.seconds.max)),
        y_span: Some(span),
        label: None,
    };
    let converged = summaries
        .iter()
        .enumerate()
        .map(|(i, s)| Series {
            name: s.label.clone(),
            points: vec![point(
                s,
                s.mean_relative.median,
                (s.mean_relative.min, s.mean_relative.max),
            )],
            marker: marker_of(s.method),
            colour: Some(i),
            ..Series::default()
        })
        .collect();
    let same = summaries
        .iter()
        .enumerate()
        .filter_map(|(i, s)| {
            let worst = s.same_samples_worst_relative?;
            let mean = s.same_samples_mean_relative?;
            Some(Series {
                name: s.label.clone(),
                points: vec![Point {
                    x: s.seconds.median,
                    y: worst,
                    x_span: Some((s.seconds.min, s.seconds.max)),
                    y_span: Some((mean, worst)),
                    label: None,
                }],
                marker: marker_of(s.method),
                colour: Some(i),
                ..Series::default()
            })
        })
        .collect();
    Figure {
        title: "Ways to reach a new state: time against error (bars: spread over the states)"
            .into(),
        panels: vec![
            Panel {
                title: "Against a converged rebake of each state".into(),
                x_label: "time to the new light map (s)".into(),
                y_label: "mean relative error (median, min–max)".into(),
                series: converged,
            },
            Panel {
                title: "Against a rebake with the bake's own samples".into(),
                x_label: "time to the new light map (s)".into(),
                y_label: "worst relative error (bar: mean to worst)".into(),
                series: same,
            },
        ],
        panel_size: (PANEL.0 + 60, PANEL.1),
    }
}

/// Figure 3: bake size against error, labelled with the thresholds (threshold 0 has no error
/// and cannot sit on a log axis).
pub fn memory_accuracy(rows: &[PruneRow]) -> Figure {
    let mib = |r: &PruneRow| r.term_bytes as f64 / 1048576.0;
    let label = |r: &PruneRow| format!("{}", r.threshold);
    let series =
        |name: &str, value: fn(&PruneRow) -> f64, marker, dashed, colour, labelled: bool| Series {
            name: name.into(),
            points: rows
                .iter()
                .map(|r| Point {
                    label: labelled.then(|| label(r)),
                    ..Point::new(mib(r), value(r))
                })
                .collect(),
            joined: true,
            dashed,
            marker,
            colour: Some(colour),
        };
    Figure {
        title: "Memory against accuracy: pruned bakes (labels: prune threshold; 0 has no error)"
            .into(),
        panels: vec![
            Panel {
                title: "Relative error against the unpruned bake".into(),
                x_label: "term data (MiB)".into(),
                y_label: "relative error over the states".into(),
                series: vec![
                    series(
                        "worst relative error",
                        |r| r.worst_relative,
                        Marker::Triangle,
                        false,
                        3,
                        false,
                    ),
                    series(
                        "mean relative error",
                        |r| r.mean_relative,
                        Marker::Circle,
                        false,
                        0,
                        true,
                    ),
                ],
            },
            Panel {
                title: "Largest texel error and the bake's bound".into(),
                x_label: "term data (MiB)".into(),
                y_label: "error (lux)".into(),
                series: vec![
                    series(
                        "error bound (manifest × intensity)",
                        |r| r.allowed_abs,
                        Marker::Cross,
                        true,
                        7,
                        false,
                    ),
                    series(
                        "measured worst texel error",
                        |r| r.worst_abs,
                        Marker::Triangle,
                        false,
                        1,
                        true,
                    ),
                ],
            },
        ],
        panel_size: PANEL,
    }
}

/// Figure 5: bounced light, one point per bounce count (labels: bounces), against bake time
/// and against memory, the error measured against the many-bounce reference.
pub fn bounces(rows: &[crate::bounces::BounceRow]) -> Figure {
    use crate::bounces::BounceRow;
    let points = |x: fn(&BounceRow) -> f64, y: fn(&BounceRow) -> f64| -> Vec<Point> {
        rows.iter()
            .map(|r| Point {
                label: Some(format!("{}", r.bounces)),
                ..Point::new(x(r), y(r).max(1e-9))
            })
            .collect()
    };
    let series = |name: &str, points: Vec<Point>, marker, colour| Series {
        name: name.into(),
        points,
        joined: true,
        dashed: false,
        marker,
        colour: Some(colour),
    };
    let mib = |r: &BounceRow| (r.direct_bytes + r.indirect_bytes) as f64 / 1048576.0;
    Figure {
        title: "Bounced light: error against bake time and memory (labels: bounces)".into(),
        panels: vec![
            Panel {
                title: "Error against bake time".into(),
                x_label: "bake time (s)".into(),
                y_label: "relative error against the reference".into(),
                series: vec![
                    series(
                        "mean relative error",
                        points(|r| r.bake_seconds, |r| r.error.mean_relative),
                        Marker::Circle,
                        0,
                    ),
                    series(
                        "99th percentile",
                        points(|r| r.bake_seconds, |r| r.error.p99_relative),
                        Marker::Triangle,
                        3,
                    ),
                ],
            },
            Panel {
                title: "Error against bake size".into(),
                x_label: "direct terms + bounced light (MiB)".into(),
                y_label: "relative error against the reference".into(),
                series: vec![
                    series(
                        "mean relative error",
                        points(mib, |r| r.error.mean_relative),
                        Marker::Circle,
                        0,
                    ),
                    series(
                        "99th percentile",
                        points(mib, |r| r.error.p99_relative),
                        Marker::Triangle,
                        3,
                    ),
                ],
            },
        ],
        panel_size: PANEL,
    }
}

/// Figure 4: heat maps of |poster − rebake| and |exact − rebake| on one log scale, the
/// rebake itself, a colour bar, and a panel of the three side by side.
pub fn failure_figures(
    out: &Path,
    bake: &Bake,
    state: &EvalState,
    errors: &ModelErrors,
    maps: &StateMaps,
) -> Result<Failure> {
    let (w, h) = (maps.rebake.width, maps.rebake.height);
    let paper = error_map(&maps.rebake, &maps.paper);
    let exact = error_map(&maps.rebake, &maps.exact);
    let peak = paper.iter().chain(&exact).fold(0.0f32, |m, v| m.max(*v));
    let scale = HeatScale::for_peak(peak);
    let kinds: Vec<TexelKind> = maps
        .rebake
        .rgba
        .chunks_exact(4)
        .zip(&bake.texel_mesh)
        .map(|(t, &mesh)| {
            if mesh == u32::MAX {
                TexelKind::Empty
            } else if t[3] < 0.5 {
                TexelKind::Hidden
            } else {
                TexelKind::Surface
            }
        })
        .collect();
    heatmap::write_heatmap(&out.join("paper_error.png"), w, h, &paper, &kinds, scale)?;
    heatmap::write_heatmap(&out.join("exact_error.png"), w, h, &exact, &kinds, scale)?;

    let exposure = encode::auto_exposure(&maps.rebake.rgba);
    let png =
        encode::encode_png(w, h, &maps.rebake.rgba, exposure).context("encoding the reference")?;
    let reference_path = out.join("reference.png");
    std::fs::write(&reference_path, &png)
        .with_context(|| format!("writing {}", reference_path.display()))?;
    let (_, _, rgba8) = encode::decode_png(&png).context("decoding the reference")?;
    let reference_rgb: Vec<u8> = rgba8
        .chunks_exact(4)
        .zip(&kinds)
        .flat_map(|(p, kind)| match kind {
            TexelKind::Hidden => heatmap::HIDDEN_COLOUR,
            TexelKind::Empty => heatmap::EMPTY_COLOUR,
            TexelKind::Surface => [p[0], p[1], p[2]],
        })
        .collect();

    let caption = "|model − rebake| per texel, largest channel (lux, log scale)";
    let [bar_png, bar_svg] = heatmap::write_scale_bar(out, "error_scale", scale, caption)?;
    let factor = ((400 + w / 2) / w.max(1)).max(1);
    let image = |title: &str, rgb: Vec<u8>| PanelImage {
        title: title.into(),
        width: w * factor,
        height: h * factor,
        rgb: heatmap::upscale(&rgb, w, h, factor),
    };
    heatmap::write_panel(
        &out.join("failure_panel.png"),
        &format!(
            "Where the poster's model fails: state {} ({})",
            state.name, state.description
        ),
        &[
            image("rebake (reference)", reference_rgb),
            image(
                "poster's model: error",
                heatmap::heat_pixels(&paper, &kinds, scale),
            ),
            image(
                "exact model: error",
                heatmap::heat_pixels(&exact, &kinds, scale),
            ),
        ],
        scale,
        caption,
    )?;
    Ok(Failure {
        state: state.name.clone(),
        description: state.description.clone(),
        sets: set_arguments(bake, &state.state),
        paper: errors.paper,
        exact: errors.exact,
        scale,
        files: vec![
            "failure_panel.png".into(),
            "paper_error.png".into(),
            "exact_error.png".into(),
            "reference.png".into(),
            bar_png,
            bar_svg,
        ],
    })
}

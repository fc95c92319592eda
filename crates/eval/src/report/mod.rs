//! The written report: summaries and headline figures computed from the experiments' rows
//! (here), the raw numbers as CSV (`csv`: one file per chart, plus the per-run rows) and
//! `results.json`, the charts, and `report.md` (`markdown`: the tables, the commands that
//! reproduce them, links to the charts and a few sentences on what each one means).

mod csv;
mod markdown;

use std::path::Path;

use anyhow::{Context, Result};

use super::charts::write_figure;
use super::figures;
use super::plan::Plan;
use super::runs::{BakeQualityRow, Method, MethodRun, ModelErrors, PruneRow, Spread};
use super::{Headline, MethodSummary, Results};

/// The largest same-samples error the exact model may show and still be float rounding.
pub const ROUNDING: f64 = 1e-5;

fn method_order(plan: &Plan) -> Vec<Method> {
    let mut order = vec![Method::DirtyExact, Method::DirtyPoster, Method::WholeExact];
    order.extend(
        plan.rebake_area_samples
            .iter()
            .map(|&area_samples| Method::Rebake { area_samples }),
    );
    order
}

/// One summary per method, in the report's order.
pub fn summarise(runs: &[MethodRun], plan: &Plan) -> Vec<MethodSummary> {
    method_order(plan)
        .into_iter()
        .filter_map(|method| {
            let of: Vec<&MethodRun> = runs.iter().filter(|r| r.method == method).collect();
            if of.is_empty() {
                return None;
            }
            let spread = |f: fn(&MethodRun) -> f64| Spread::of(of.iter().map(|r| f(r)));
            let same: Vec<_> = of.iter().filter_map(|r| r.vs_same_samples).collect();
            Some(MethodSummary {
                label: method.label(),
                seconds: spread(|r| r.seconds),
                tiles: of
                    .iter()
                    .all(|r| r.tiles.is_some())
                    .then(|| Spread::of(of.iter().filter_map(|r| r.tiles.map(|t| t as f64)))),
                rmse: spread(|r| r.vs_reference.rmse),
                mean_relative: spread(|r| r.vs_reference.mean_relative),
                worst_relative: spread(|r| r.vs_reference.worst_relative),
                p99_relative: spread(|r| r.vs_reference.p99_relative),
                same_samples_worst_relative: (!same.is_empty())
                    .then(|| same.iter().map(|s| s.worst_relative).fold(0.0, f64::max)),
                same_samples_mean_relative: (!same.is_empty())
                    .then(|| same.iter().map(|s| s.mean_relative).sum::<f64>() / same.len() as f64),
                method,
            })
        })
        .collect()
}

/// Least-squares slope of ln y against ln x over the positive pairs (0 if fewer than two).
pub fn log_log_slope(points: &[(f64, f64)]) -> f64 {
    let logs: Vec<(f64, f64)> = points
        .iter()
        .filter(|(x, y)| *x > 0.0 && *y > 0.0)
        .map(|(x, y)| (x.ln(), y.ln()))
        .collect();
    if logs.len() < 2 {
        return 0.0;
    }
    let n = logs.len() as f64;
    let (mx, my) = (
        logs.iter().map(|p| p.0).sum::<f64>() / n,
        logs.iter().map(|p| p.1).sum::<f64>() / n,
    );
    let sxx: f64 = logs.iter().map(|p| (p.0 - mx).powi(2)).sum();
    let sxy: f64 = logs.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum();
    if sxx > 0.0 {
        sxy / sxx
    } else {
        0.0
    }
}

pub fn headline(
    plan: &Plan,
    bake_quality: &[BakeQualityRow],
    runs: &[MethodRun],
    pruning: &[PruneRow],
    model_errors: &[ModelErrors],
) -> Headline {
    let mut h = Headline::default();
    for run in runs
        .iter()
        .filter(|r| matches!(r.method, Method::DirtyExact | Method::WholeExact))
    {
        if let Some(same) = run.vs_same_samples {
            h.exact_worst_relative_same_samples =
                h.exact_worst_relative_same_samples.max(same.worst_relative);
            h.exact_max_abs_same_samples = h.exact_max_abs_same_samples.max(same.max_abs);
        }
    }
    for errors in model_errors {
        h.exact_worst_relative_same_samples = h
            .exact_worst_relative_same_samples
            .max(errors.exact.worst_relative);
        h.exact_max_abs_same_samples = h.exact_max_abs_same_samples.max(errors.exact.max_abs);
        h.paper_worst_relative_same_samples = h
            .paper_worst_relative_same_samples
            .max(errors.paper.worst_relative);
    }
    h.paper_mean_relative_same_samples =
        Spread::of(model_errors.iter().map(|e| e.paper.mean_relative)).mean;
    let of = |method: Method| runs_of(runs, method);
    h.exact_mean_relative_converged =
        Spread::of(of(Method::DirtyExact).map(|r| r.vs_reference.mean_relative)).mean;
    h.paper_mean_relative_converged =
        Spread::of(of(Method::DirtyPoster).map(|r| r.vs_reference.mean_relative)).mean;
    h.paper_worst_relative_converged = of(Method::DirtyPoster)
        .map(|r| r.vs_reference.worst_relative)
        .fold(0.0, f64::max);
    let seconds =
        |method: Method, state: &str| of(method).find(|r| r.state == state).map(|r| r.seconds);
    let ratios = |other: Method| {
        Spread::of(
            of(Method::DirtyExact)
                .filter_map(|r| Some(r.seconds / seconds(other, &r.state)?))
                .filter(|v| v.is_finite()),
        )
    };
    h.dirty_over_whole = ratios(Method::WholeExact);
    h.dirty_over_rebake = plan
        .rebake_area_samples
        .iter()
        .map(|&n| (n, ratios(Method::Rebake { area_samples: n })))
        .collect();
    let series: Vec<&BakeQualityRow> = bake_quality
        .iter()
        .filter(|r| r.subsamples == plan.bake.subsamples)
        .collect();
    h.rebake_rmse_time_slope = log_log_slope(
        &series
            .iter()
            .map(|r| (r.bake_seconds, r.error.rmse))
            .collect::<Vec<_>>(),
    );
    h.rebake_mean_relative_time_slope = log_log_slope(
        &series
            .iter()
            .map(|r| (r.bake_seconds, r.error.mean_relative))
            .collect::<Vec<_>>(),
    );
    h.rebake_error_by_samples = plan
        .rebake_area_samples
        .iter()
        .map(|&n| {
            let method = Method::Rebake { area_samples: n };
            let seconds = Spread::of(of(method).map(|r| r.seconds)).median;
            let error = Spread::of(of(method).map(|r| r.vs_reference.mean_relative)).median;
            (n, seconds, error)
        })
        .collect();
    h.prune_bounds_hold = pruning.iter().all(|r| r.bound_holds);
    h
}

fn runs_of(runs: &[MethodRun], method: Method) -> impl Iterator<Item = &MethodRun> + '_ {
    runs.iter().filter(move |r| r.method == method)
}

fn write_file(dir: &Path, name: &str, contents: &str, files: &mut Vec<String>) -> Result<()> {
    let path = dir.join(name);
    std::fs::write(&path, contents).with_context(|| format!("writing {}", path.display()))?;
    files.push(name.to_string());
    Ok(())
}

/// Writes every chart, CSV, `results.json` and `report.md` into `out`; returns the results
/// with `files` filled in.
pub fn write(out: &Path, mut results: Results) -> Result<Results> {
    let mut files = Vec::new();
    for (stem, figure) in [
        (
            "bake_quality",
            figures::bake_quality(&results.bake_quality, results.cycles.as_ref()),
        ),
        (
            "ways_to_a_state",
            figures::ways_to_a_state(&results.method_summary),
        ),
        (
            "memory_accuracy",
            figures::memory_accuracy(&results.pruning),
        ),
        ("bounces", figures::bounces(&results.bounces)),
    ] {
        files.extend(write_figure(&figure, out, stem).with_context(|| format!("drawing {stem}"))?);
    }
    files.extend(results.failure.files.iter().cloned());
    files.push(results.bounced_share_map.clone());
    for (name, contents) in csv::csv_files(&results) {
        write_file(out, name, &contents, &mut files)?;
    }
    files.push("results.json".into());
    files.push("report.md".into());
    results.files = files;
    let json = serde_json::to_string_pretty(&results).context("serialising the results")?;
    let mut ignored = Vec::new();
    write_file(out, "results.json", &json, &mut ignored)?;
    write_file(
        out,
        "report.md",
        &markdown::markdown(&results),
        &mut ignored,
    )?;
    Ok(results)
}

/// A number in a table: 3 significant digits, scientific below 1e-3 and from 1e5.
pub fn sig(value: f64) -> String {
    if value == 0.0 {
        return "0".into();
    }
    if !value.is_finite() {
        return value.to_string();
    }
    let magnitude = value.abs().log10().floor() as i32;
    if !(-3..5).contains(&magnitude) {
        format!("{value:.2e}")
    } else {
        let decimals = (2 - magnitude).max(0) as usize;
        format!("{value:.decimals$}")
    }
}

pub(super) fn ms(seconds: f64) -> String {
    if seconds < 1.0 {
        format!("{} ms", sig(seconds * 1e3))
    } else {
        format!("{} s", sig(seconds))
    }
}

pub(super) fn ratio(value: f64) -> String {
    if value > 0.0 && value < 1.0 {
        format!("1/{}", sig(1.0 / value))
    } else {
        sig(value)
    }
}

#[cfg(test)]
mod tests {
    use super::csv::text;
    use super::*;

    #[test]
    fn slopes_and_numbers() {
        assert!((log_log_slope(&[(1.0, 1.0), (4.0, 0.5), (16.0, 0.25)]) + 0.5).abs() < 1e-12);
        assert_eq!(log_log_slope(&[(1.0, 1.0)]), 0.0);
        assert_eq!(sig(0.012345), "0.0123");
        assert_eq!(sig(1234.5), "1234");
        assert_eq!(sig(2.5e-7), "2.50e-7");
        assert_eq!(ratio(0.01), "1/100");
        assert_eq!(text("a \"b\", c"), "\"a \"\"b\"\", c\"");
    }
}

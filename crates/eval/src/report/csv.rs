//! The raw numbers as CSV: one file per chart, the per-run rows, the per-state model errors.

use std::fmt::Write as _;

use super::Results;

/// A CSV field: numbers as they are, text quoted.
pub(super) fn text(value: &str) -> String {
    format!("\"{}\"", value.replace('"', "\"\""))
}

/// Every CSV file: its name and contents, in the order they are written.
pub(super) fn csv_files(results: &Results) -> Vec<(&'static str, String)> {
    vec![
        ("bounces.csv", bounces(results)),
        ("bake_quality.csv", bake_quality(results)),
        ("ways_to_a_state.csv", ways_to_a_state(results)),
        ("ways_to_a_state_runs.csv", ways_to_a_state_runs(results)),
        ("memory_accuracy.csv", memory_accuracy(results)),
        ("model_errors.csv", model_errors(results)),
    ]
}

/// Figure 1: one row per sweep bake.
fn bake_quality(results: &Results) -> String {
    let mut quality = String::from("subsamples,area_samples,bake_seconds,shadow_rays,rmse_lux,mean_relative,p99_relative,worst_relative,max_abs_lux,lit_texels\n");
    for r in &results.bake_quality {
        let e = &r.error;
        let _ = writeln!(
            quality,
            "{},{},{},{},{},{},{},{},{},{}",
            r.subsamples,
            r.area_samples,
            r.bake_seconds,
            r.shadow_rays,
            e.rmse,
            e.mean_relative,
            e.p99_relative,
            e.worst_relative,
            e.max_abs,
            e.lit_texels
        );
    }
    quality
}

/// Figure 2 per run: one row per method and state.
fn ways_to_a_state_runs(results: &Results) -> String {
    let mut runs = String::from(
        "state,method,seconds,tiles,rmse_lux,mean_relative,p99_relative,worst_relative,max_abs_lux,same_samples_mean_relative,same_samples_worst_relative,same_samples_max_abs_lux\n",
    );
    for r in &results.methods {
        let e = &r.vs_reference;
        let same = |f: fn(&crate::metrics::ErrorStats) -> f64| {
            r.vs_same_samples
                .as_ref()
                .map(|s| f(s).to_string())
                .unwrap_or_default()
        };
        let _ = writeln!(
            runs,
            "{},{},{},{},{},{},{},{},{},{},{},{}",
            text(&r.state),
            r.method,
            r.seconds,
            r.tiles.map(|t| t.to_string()).unwrap_or_default(),
            e.rmse,
            e.mean_relative,
            e.p99_relative,
            e.worst_relative,
            e.max_abs,
            same(|s| s.mean_relative),
            same(|s| s.worst_relative),
            same(|s| s.max_abs)
        );
    }
    runs
}

/// Figure 2 summarised: one row per method.
fn ways_to_a_state(results: &Results) -> String {
    let mut summary = String::from(
        "method,label,seconds_median,seconds_min,seconds_max,tiles_median,mean_relative_median,mean_relative_min,mean_relative_max,rmse_median_lux,p99_relative_median,worst_relative_max,same_samples_worst_relative,same_samples_mean_relative\n",
    );
    for s in &results.method_summary {
        let opt = |v: Option<f64>| v.map(|v| v.to_string()).unwrap_or_default();
        let _ = writeln!(
            summary,
            "{},{},{},{},{},{},{},{},{},{},{},{},{},{}",
            s.method,
            text(&s.label),
            s.seconds.median,
            s.seconds.min,
            s.seconds.max,
            opt(s.tiles.map(|t| t.median)),
            s.mean_relative.median,
            s.mean_relative.min,
            s.mean_relative.max,
            s.rmse.median,
            s.p99_relative.median,
            s.worst_relative.max,
            opt(s.same_samples_worst_relative),
            opt(s.same_samples_mean_relative)
        );
    }
    summary
}

/// Figure 3: one row per prune threshold.
fn memory_accuracy(results: &Results) -> String {
    let mut prune = String::from(
        "threshold,term_bytes,blocks,pruned_blocks,bake_seconds,error_bound_lux,allowed_abs_lux,worst_abs_lux,worst_relative,mean_relative,bound_holds\n",
    );
    for r in &results.pruning {
        let _ = writeln!(
            prune,
            "{},{},{},{},{},{},{},{},{},{},{}",
            r.threshold,
            r.term_bytes,
            r.blocks,
            r.pruned_blocks,
            r.bake_seconds,
            r.error_bound,
            r.allowed_abs,
            r.worst_abs,
            r.worst_relative,
            r.mean_relative,
            r.bound_holds
        );
    }
    prune
}

/// Both models against the same-samples rebake, one row per state tried.
fn model_errors(results: &Results) -> String {
    let mut models = String::from("state,paper_rmse_lux,paper_mean_relative,paper_worst_relative,exact_rmse_lux,exact_mean_relative,exact_worst_relative\n");
    for m in &results.model_errors {
        let _ = writeln!(
            models,
            "{},{},{},{},{},{},{}",
            text(&m.state),
            m.paper.rmse,
            m.paper.mean_relative,
            m.paper.worst_relative,
            m.exact.rmse,
            m.exact.mean_relative,
            m.exact.worst_relative
        );
    }
    models
}

/// The indirect axis: one row per bounce count.
fn bounces(results: &Results) -> String {
    let mut bounces = String::from("bounces,bake_seconds,direct_bytes,indirect_bytes,rmse_lux,mean_relative,p99_relative,worst_relative,mean_bounced_share\n");
    for r in &results.bounces {
        let e = &r.error;
        let _ = writeln!(
            bounces,
            "{},{},{},{},{},{},{},{},{}",
            r.bounces,
            r.bake_seconds,
            r.direct_bytes,
            r.indirect_bytes,
            e.rmse,
            e.mean_relative,
            e.p99_relative,
            e.worst_relative,
            r.mean_bounced_share
        );
    }
    bounces
}

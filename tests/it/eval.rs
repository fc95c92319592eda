//! `relight eval` in quick mode on cornell at a tiny atlas: every file of the report is there
//! and readable, and the figures say what the design promises (the exact model is float
//! rounding against rebake, the poster's model is not, rebake converges, pruning's bound holds).

use crate::support;

use std::path::Path;

use relight_core::scene::SceneOverrides;
use relight_eval::{self as eval, EvalOptions, Results};
use serde_json::Value;

fn number(value: &Value, path: &[&str]) -> f64 {
    let mut at = value;
    for key in path {
        at = &at[*key];
    }
    at.as_f64()
        .unwrap_or_else(|| panic!("results.json has no number at {}", path.join(".")))
}

#[test]
fn quick_eval_writes_a_complete_and_honest_report() {
    let dir = support::temp_dir();
    let out = dir.path().join("eval");
    let options = EvalOptions {
        overrides: SceneOverrides {
            atlas_size: Some(48),
            ..Default::default()
        },
        states: Some(3),
        quick: true,
        bounces: None,
        cycles: None,
    };
    let results = eval::run(
        &support::repo_path("scenes/cornell.gltf"),
        &out,
        &options,
        &|_, _, _| {},
    )
    .expect("quick eval on cornell");
    check_every_file_is_there_and_readable(&out, &results);
    check_bounced_light_comes_closer_with_bounces(&results);
    check_the_report_names_its_parts(&out);
    check_the_figures_in_results_json(&out);
}

/// The charts (PNG and SVG), heat maps, failure panel and CSV files decode and hold
/// something; every listed file is there, and the bounce files are listed.
fn check_every_file_is_there_and_readable(out: &Path, results: &Results) {
    for chart in [
        "bake_quality",
        "ways_to_a_state",
        "memory_accuracy",
        "error_scale",
    ] {
        let png = out.join(format!("{chart}.png"));
        let image =
            image::open(&png).unwrap_or_else(|e| panic!("{} does not decode: {e}", png.display()));
        assert!(
            image.width() >= 400 && image.height() >= 100,
            "{chart}.png is {}×{}",
            image.width(),
            image.height()
        );
        let svg =
            std::fs::read_to_string(out.join(format!("{chart}.svg"))).expect("the chart's SVG");
        assert!(
            svg.contains("<svg") && svg.len() > 1000,
            "{chart}.svg is not a drawing"
        );
    }
    for map in ["paper_error", "exact_error", "reference"] {
        let image = image::open(out.join(format!("{map}.png"))).expect("heat map decodes");
        assert_eq!(
            (image.width(), image.height()),
            (48, 48),
            "{map}.png is one pixel per texel"
        );
    }
    let panel = image::open(out.join("failure_panel.png")).expect("the failure panel decodes");
    assert!(panel.width() > 3 * 48);
    for csv in [
        "bake_quality.csv",
        "ways_to_a_state.csv",
        "ways_to_a_state_runs.csv",
        "memory_accuracy.csv",
        "model_errors.csv",
    ] {
        let text = std::fs::read_to_string(out.join(csv)).expect("the CSV");
        assert!(text.lines().count() >= 2, "{csv} has no rows");
    }
    for file in &results.files {
        assert!(out.join(file).is_file(), "{file} is listed but missing");
    }
    for file in ["bounced_share.png", "bounces.csv"] {
        assert!(
            results.files.iter().any(|f| f == file),
            "{file} is not listed"
        );
    }
}

/// Bounced light in cornell is a large share: leaving it out is far from the reference, and
/// three bounces come much closer than none.
fn check_bounced_light_comes_closer_with_bounces(results: &Results) {
    let error_at = |bounces: u32| {
        results
            .bounces
            .iter()
            .find(|r| r.bounces == bounces)
            .map(|r| r.error.mean_relative)
            .expect("swept bounce count")
    };
    println!(
        "bounce sweep: mean relative error {:.3} at 0 bounces, {:.3} at 3",
        error_at(0),
        error_at(3)
    );
    assert!(
        error_at(3) < 0.5 * error_at(0),
        "three bounces should halve the error at least"
    );
}

/// report.md names its charts and sections, and how to ask for the skipped Cycles curve.
fn check_the_report_names_its_parts(out: &Path) {
    let report = std::fs::read_to_string(out.join("report.md")).expect("report.md");
    for needle in [
        "relight eval",
        "bake_quality.png",
        "ways_to_a_state.png",
        "memory_accuracy.png",
        "failure_panel.png",
        "bounced_share.png",
        "bounces.png",
        "## Bounced light",
        "--quick",
        // Without `--cycles-python` the Cycles curve is skipped, and the report says how to
        // ask for it.
        "Cycles' curve was skipped",
    ] {
        assert!(
            report.contains(needle),
            "report.md does not mention {needle}"
        );
    }
}

/// results.json: the exact model is float rounding against rebake and the poster's model is
/// not, rebake converges with samples, and pruning's bound holds.
fn check_the_figures_in_results_json(out: &Path) {
    let json: Value = serde_json::from_str(
        &std::fs::read_to_string(out.join("results.json")).expect("results.json"),
    )
    .expect("results.json parses");
    let exact = number(&json, &["headline", "exact_worst_relative_same_samples"]);
    let paper = number(&json, &["headline", "paper_worst_relative_same_samples"]);
    println!("exact model vs rebake, same samples: worst relative {exact:.3e}; poster's model {paper:.3e}");
    assert!(
        exact <= 1e-5,
        "the exact model is {exact} from rebake with the same samples"
    );
    assert!(
        paper > exact,
        "the poster's model ({paper}) should be worse than the exact model ({exact})"
    );

    let by_samples = json["headline"]["rebake_error_by_samples"]
        .as_array()
        .expect("rebake errors");
    let error_at = |i: usize| by_samples[i][2].as_f64().expect("an error");
    let (first, last) = (error_at(0), error_at(by_samples.len() - 1));
    println!("rebake mean relative error: {first:.4} at the fewest samples, {last:.4} at the most");
    assert!(
        last < first,
        "rebake's error does not fall with samples: {first} → {last}"
    );

    let rows = json["pruning"].as_array().expect("pruning rows");
    assert!(rows.len() >= 2);
    for row in rows {
        let (measured, bound) = (number(row, &["worst_abs"]), number(row, &["allowed_abs"]));
        println!(
            "prune {}: measured {measured:.4} lux, bound {bound:.4} lux",
            row["threshold"]
        );
        assert!(
            measured <= bound * (1.0 + 1e-5) + 1e-4,
            "pruned error {measured} exceeds its bound {bound}"
        );
        assert_eq!(row["bound_holds"], Value::Bool(true));
    }
}

//! `report.md`'s section 2: ways to reach a new state (figure 2, its table, what it means, and
//! the states with the `--set` arguments that reproduce them).

use std::fmt::Write as _;

use crate::report::{ms, ratio, sig, ROUNDING};
use crate::runs::Method;
use crate::Results;

/// Section 2: ways to reach a new state (figure 2, its table and the states).
pub(super) fn ways_to_a_state_section(w: &mut String, r: &Results) {
    let p = &r.plan;
    let sr = &p.state_reference;
    let _ = writeln!(w, "## 2. Ways to reach a new state\n");
    let _ = writeln!(w, "![ways to a state](ways_to_a_state.png)\n\n[SVG](ways_to_a_state.svg) · [CSV summary](ways_to_a_state.csv) · [CSV per run](ways_to_a_state_runs.csv)\n");
    let _ = writeln!(
        w,
        "{} random states (seed {}; 1 to {} changes each from the initial state: a light switched off, a light dimmed to 20–90 % and sometimes tinted, an object hidden; listed below), each reached from the initial state. Converged reference per state: `rebake` at {} area samples, {}×{} sub-texel samples, seed {}. The recomposites use the service's bake ({} area samples, {}×{} sub-texel samples); the rebakes use its sub-texel samples and seed with the area samples shown. These references are not exact either: in the initial state, one is {} mean relative ({} lux RMSE) from figure 1's reference, so differences below that in the left panel are not resolved.\n",
        p.states,
        p.state_seed,
        crate::states::MAX_CHANGES,
        sr.area_samples,
        sr.subsamples,
        sr.subsamples,
        sr.seed,
        p.bake.area_samples,
        p.bake.subsamples,
        p.bake.subsamples,
        sig(r.state_reference_check.mean_relative),
        sig(r.state_reference_check.rmse)
    );
    let _ = writeln!(w, "| method | time (median) | time (min–max) | tiles (median) | mean relative vs converged (median, min–max) | RMSE (lux, median) | 99th-percentile relative (median) | worst relative vs same samples |");
    let _ = writeln!(w, "|---|---:|---:|---:|---:|---:|---:|---:|");
    for s in &r.method_summary {
        let _ = writeln!(
            w,
            "| {} | {} | {}–{} | {} | {} ({}–{}) | {} | {} | {} |",
            s.label,
            ms(s.seconds.median),
            ms(s.seconds.min),
            ms(s.seconds.max),
            s.tiles.map(|t| sig(t.median)).unwrap_or_else(|| "–".into()),
            sig(s.mean_relative.median),
            sig(s.mean_relative.min),
            sig(s.mean_relative.max),
            sig(s.rmse.median),
            sig(s.p99_relative.median),
            s.same_samples_worst_relative
                .map(sig)
                .unwrap_or_else(|| "–".into())
        );
    }
    let _ = writeln!(w, "\n{}\n", figure2_meaning(r));
    let _ = writeln!(w, "<details><summary>The states</summary>\n");
    let _ = writeln!(
        w,
        "| state | changes | reproduce with `relight rebake SCENE --set …` |"
    );
    let _ = writeln!(w, "|---|---|---|");
    for s in &r.states {
        let sets: Vec<String> = s.sets.iter().map(|a| format!("`--set {a}`")).collect();
        let _ = writeln!(
            w,
            "| {} | {} | {} |",
            s.state.name,
            s.state.description,
            sets.join(" ")
        );
    }
    let _ = writeln!(w, "\n</details>\n");
}

/// What figure 2 means, in words, from its numbers.
fn figure2_meaning(r: &Results) -> String {
    let find = |m: Method| r.method_summary.iter().find(|s| s.method == m);
    let own = Method::Rebake {
        area_samples: r.plan.bake.area_samples,
    };
    let mut text = String::from(
        "What it means: in the left panel further left is faster and further down is closer to the truth. ",
    );
    if let (Some(dirty), Some(paper), Some(rebake)) = (
        find(Method::DirtyExact),
        find(Method::DirtyPoster),
        find(own),
    ) {
        let _ = write!(
            text,
            "The exact dirty-tile recomposite has the error of a rebake with the bake's own {} samples (mean relative {} against {}) in {} of its time; the poster's model, as fast, adds its model error on top ({}): small on average, because double subtraction hits few texels, but whole texels go wrong (right panel). ",
            r.plan.bake.area_samples,
            sig(dirty.mean_relative.median),
            sig(rebake.mean_relative.median),
            ratio(
                r.headline
                    .dirty_over_rebake
                    .iter()
                    .find(|(n, _)| *n == r.plan.bake.area_samples)
                    .map_or(dirty.seconds.median / rebake.seconds.median, |(_, s)| s.median)
            ),
            sig(paper.mean_relative.median)
        );
    }
    if let Some((n, last)) = r
        .plan
        .rebake_area_samples
        .last()
        .and_then(|&n| Some((n, find(Method::Rebake { area_samples: n })?)))
    {
        let _ = write!(
            text,
            "Rebake gets below the bake's error only by spending more time: at {n} area samples it reaches {} in {}. ",
            sig(last.mean_relative.median),
            ms(last.seconds.median)
        );
    }
    let h = &r.headline;
    let _ = write!(
        text,
        "The right panel takes sampling noise out: against a rebake with the same samples the exact model's worst error is {} ({}), the poster's model's {}.",
        sig(h.exact_worst_relative_same_samples),
        if h.exact_worst_relative_same_samples <= ROUNDING { "float rounding" } else { "more than float rounding" },
        sig(h.paper_worst_relative_same_samples)
    );
    text
}

//! `report.md`'s section 1: bake quality against bake time (figure 1, its table, what it
//! means, and the comparison against Blender Cycles beside it).

use std::fmt::Write as _;

use super::against_cycles::against_cycles_section;
use crate::report::{ms, sig};
use crate::Results;

/// Section 1: bake quality against bake time (figure 1 and its table).
pub(super) fn bake_quality_section(w: &mut String, r: &Results) {
    let p = &r.plan;
    let rf = &p.reference;
    let _ = writeln!(w, "## 1. Bake quality against bake time\n");
    let _ = writeln!(
        w,
        "![bake quality](bake_quality.png)\n\n[SVG](bake_quality.svg) · [CSV](bake_quality.csv)\n"
    );
    let _ = writeln!(
        w,
        "Each point is a full term bake (`bake::bake`) at the given area-light samples per sub-texel sample and sub-texel samples per side, composed in the initial state (exact model) and compared with a converged reference: `rebake` of the initial state at {} area samples and {}×{} sub-texel samples, with another seed (seed {}; {} s). Where the curves still fall at their right end, the reference is better than the best bake; where they flatten, the rest is what the bakes lack, not the reference.\n",
        rf.area_samples, rf.subsamples, rf.subsamples, rf.seed, sig(r.reference_seconds)
    );
    let _ = writeln!(w, "| sub-texel | area samples | bake time | shadow rays | RMSE (lux) | mean relative | 99th-percentile relative |");
    let _ = writeln!(w, "|---:|---:|---:|---:|---:|---:|---:|");
    for row in &r.bake_quality {
        let _ = writeln!(
            w,
            "| {0}×{0} | {1} | {2} | {3} | {4} | {5} | {6} |",
            row.subsamples,
            row.area_samples,
            ms(row.bake_seconds),
            row.shadow_rays,
            sig(row.error.rmse),
            sig(row.error.mean_relative),
            sig(row.error.p99_relative)
        );
    }
    let _ = writeln!(w, "\n{}\n", figure1_meaning(r));
    against_cycles_section(w, r);
}

/// What figure 1 means, in words, from its numbers.
fn figure1_meaning(r: &Results) -> String {
    let n = r.plan.bake.subsamples;
    let of = |sub: u32| r.bake_quality.iter().filter(move |q| q.subsamples == sub);
    let mut text = String::from("What it means: ");
    if let (Some(first), Some(last)) = (of(n).next(), of(n).next_back()) {
        let _ = write!(
            text,
            "with {n}×{n} sub-texel samples, going from {} to {} area-light samples ({} → {}) cuts the RMSE from {} to {} lux and the mean relative error from {} to {}. ",
            first.area_samples,
            last.area_samples,
            ms(first.bake_seconds),
            ms(last.bake_seconds),
            sig(first.error.rmse),
            sig(last.error.rmse),
            sig(first.error.mean_relative),
            sig(last.error.mean_relative)
        );
    }
    let fewer = r
        .plan
        .sweep_subsamples
        .iter()
        .copied()
        .filter(|&s| s < n)
        .max();
    if let (Some(low), Some(first)) = (fewer.and_then(|s| of(s).next_back()), of(n).next()) {
        let _ = write!(
            text,
            "With {0}×{0}, even {1} area samples ({2}) stay at {3} lux, above {4}×{4} with 1 sample ({5} lux): more light samples cannot fix what too few positions per texel miss (shadow edges, chart borders and the steep fall-off under the lamps inside one texel). ",
            low.subsamples,
            low.area_samples,
            ms(low.bake_seconds),
            sig(low.error.rmse),
            n,
            sig(first.error.rmse)
        );
    }
    text.push_str("Where a curve flattens, what is left is that sub-texel error, which only more sub-texel samples remove, at 4× the time per step.");
    text
}

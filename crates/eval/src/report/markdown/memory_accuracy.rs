//! `report.md`'s section 3: memory against accuracy (figure 3, the pruning table, and what
//! they mean).

use std::fmt::Write as _;

use crate::report::sig;
use crate::Results;

/// Section 3: memory against accuracy (figure 3 and the pruning table).
pub(super) fn memory_section(w: &mut String, r: &Results) {
    let _ = writeln!(w, "## 3. Memory against accuracy\n");
    let _ = writeln!(w, "![memory against accuracy](memory_accuracy.png)\n\n[SVG](memory_accuracy.svg) · [CSV](memory_accuracy.csv)\n");
    let _ = writeln!(
        w,
        "Each threshold is a full bake with `--prune T` (`BakeOptions::prune_threshold`: a term's tile block is dropped when its largest value is at most T × its light's brightest texel); composed in the exact model in all {} states and compared with the unpruned bake's exact compose. The bound is the bake's `pruned_error_bound` (kept in its manifest and shown by `relight inspect`) times the state's largest intensity multiplier.\n",
        r.model_errors.len()
    );
    let _ = writeln!(w, "| threshold | term data | blocks | pruned blocks | bound (lux) | measured worst (lux) | bound holds | worst relative | mean relative |");
    let _ = writeln!(w, "|---:|---:|---:|---:|---:|---:|---|---:|---:|");
    for row in &r.pruning {
        let _ = writeln!(
            w,
            "| {} | {} MiB | {} | {} | {} | {} | {} | {} | {} |",
            row.threshold,
            sig(row.term_bytes as f64 / 1048576.0),
            row.blocks,
            row.pruned_blocks,
            sig(row.allowed_abs),
            sig(row.worst_abs),
            if row.bound_holds { "yes" } else { "**no**" },
            sig(row.worst_relative),
            sig(row.mean_relative)
        );
    }
    let _ = writeln!(w, "\n{}\n", figure3_meaning(r));
}

/// What figure 3 means, in words, from its numbers.
fn figure3_meaning(r: &Results) -> String {
    let h = &r.headline;
    let mut text = format!(
        "What it means: pruning trades memory for a bounded error, and the measured worst texel error stays {} the bound the bake records. ",
        if h.prune_bounds_hold { "within" } else { "**outside** (a bug)" }
    );
    let full = r
        .pruning
        .iter()
        .find(|p| p.threshold == 0.0)
        .map(|p| p.term_bytes as f64);
    let good = r
        .pruning
        .iter()
        .filter(|p| p.threshold > 0.0 && p.mean_relative < 0.01)
        .max_by(|a, b| a.threshold.total_cmp(&b.threshold));
    match (good, full) {
        (Some(p), Some(full)) => {
            let _ = write!(
                text,
                "Up to threshold {} the mean relative error stays below 1 % ({}), for {} % less term data. ",
                p.threshold,
                sig(p.mean_relative),
                sig(100.0 * (1.0 - p.term_bytes as f64 / full))
            );
        }
        _ => text.push_str("No threshold tried keeps the mean relative error below 1 %. "),
    }
    if let Some(p) = r.pruning.iter().find(|p| p.worst_relative >= 0.99) {
        let _ = write!(
            text,
            "From threshold {} on, some texel loses all its light (worst relative error 1): a block that is dim next to its light's brightest texel (a hot spot on the wall beside a lamp) can be all the light a texel far from that light gets.",
            p.threshold
        );
    }
    text
}

//! `report.md`'s section on bounced light: one row per bounce count, against the many-bounce
//! reference.

use std::fmt::Write as _;

use crate::Results;

/// The indirect axis: one row per bounce count, against the many-bounce reference.
pub(super) fn bounces_section(w: &mut String, r: &Results) {
    let reference = crate::bounces::reference_options(&r.plan);
    let _ = writeln!(
        w,
        "## Bounced light
"
    );
    let _ = writeln!(
        w,
        "Each row is a full bake with that many diffuse bounces, its initial state compared with a rebake \
         with {} bounces, {} bounce rays per {}² cell (half the bake's cell width) and another seed (`bounces.csv`). Light changes and \
         object toggles are exact for every bounce count (the exact-model error against the same-samples \
         rebake above includes bounced light); what is left is the error bounced light itself carries: \
         too few bounces (energy missing, as ρⁿ), and noise and the cell approximation. `{}` shows each \
         texel's bounced share of its light (linear, black 0 to pale yellow 1).\n",
        reference.bounces, reference.indirect_samples, reference.indirect_cell, r.bounced_share_map
    );
    let _ = writeln!(
        w,
        "![Bounced light: error against bake time and memory](bounces.png)\n"
    );
    let _ = writeln!(
        w,
        "| bounces | bake s | direct MiB | indirect MiB | mean relative error | p99 relative | mean bounced share |"
    );
    let _ = writeln!(w, "|---|---|---|---|---|---|---|");
    for row in &r.bounces {
        let _ = writeln!(
            w,
            "| {} | {:.2} | {:.2} | {:.2} | {} | {} | {:.3} |",
            row.bounces,
            row.bake_seconds,
            row.direct_bytes as f64 / 1048576.0,
            row.indirect_bytes as f64 / 1048576.0,
            crate::report::sig(row.error.mean_relative),
            crate::report::sig(row.error.p99_relative),
            row.mean_bounced_share
        );
    }
    let _ = writeln!(w);
}

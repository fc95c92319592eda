//! `report.md`: the tables, the commands that reproduce them, links to the charts, and a few
//! sentences on what each one means.//!
//! One file per section: the introduction and the headline figures here, then
//! `bake_quality` (with `against_cycles`, its Blender Cycles panel), `ways_to_a_state`,
//! `memory_accuracy`, `failure` and `bounces`, each with the sentences that say what its
//! figure means.

mod against_cycles;
mod bake_quality;
mod bounces;
mod failure;
mod memory_accuracy;
mod ways_to_a_state;

use std::fmt::Write as _;

use crate::metrics::LIT_FLOOR;
use crate::report::{ms, ratio, sig, ROUNDING};
use crate::runs::Method;
use crate::Results;

use bake_quality::bake_quality_section;
use bounces::bounces_section;
use failure::failure_section;
use memory_accuracy::memory_section;
use ways_to_a_state::ways_to_a_state_section;

/// `report.md`: the introduction, the headline figures, then one section per chart.
pub(super) fn markdown(r: &Results) -> String {
    let mut md = String::new();
    intro(&mut md, r);
    headline_figures(&mut md, r);
    bake_quality_section(&mut md, r);
    ways_to_a_state_section(&mut md, r);
    memory_section(&mut md, r);
    failure_section(&mut md, r);
    bounces_section(&mut md, r);
    md
}

/// The title, the command that reproduces the report, and the scene and bake.
fn intro(w: &mut String, r: &Results) {
    let p = &r.plan;
    let _ = writeln!(w, "# Speed against accuracy: `{}`\n", r.scene);
    let _ = writeln!(
        w,
        "Reproduce everything here (release build; figures vary ±20 % run to run, ratios less):\n"
    );
    let _ = writeln!(w, "    {}\n", r.command);
    let _ = writeln!(
        w,
        "(from a checkout: `cargo run --release -- {}`).\n",
        r.command.trim_start_matches("relight ")
    );
    let _ = writeln!(
        w,
        "Atlas {}×{} in {}² tiles ({} tiles), {} lights ({} modifiable), {} toggleable objects, {} terms; \
         {} threads. The service's bake (`BakeOptions::default()`: {}² sub-texel samples, {} area-light samples) took {} s.\n",
        r.atlas.width,
        r.atlas.height,
        r.atlas.tile_size,
        r.atlas.tile_count(),
        r.lights,
        r.modifiable_lights,
        r.objects,
        r.terms,
        r.threads,
        p.bake.subsamples,
        p.bake.area_samples,
        sig(r.bake_seconds)
    );
}

/// "The figures": the headline numbers, and how errors are measured.
fn headline_figures(w: &mut String, r: &Results) {
    let h = &r.headline;
    let p = &r.plan;
    let _ = writeln!(w, "## The figures\n");
    let states_tried = r.model_errors.len();
    let rounding = if h.exact_worst_relative_same_samples <= ROUNDING {
        "float rounding"
    } else {
        "**more than float rounding: a bug**"
    };
    let _ = writeln!(
        w,
        "- **Exact model against `rebake` with the same samples**, over all {states_tried} states tried \
         ({} random and the designed one), dirty-tile and whole-atlas recomposite: worst relative error \
         **{}**, largest texel difference {} lux ({rounding}).",
        p.states,
        sig(h.exact_worst_relative_same_samples),
        sig(h.exact_max_abs_same_samples)
    );
    let _ = writeln!(
        w,
        "- **Poster's model** against the same rebakes: worst relative error **{}**, mean relative error **{}** \
         (mean over the states of each state's mean over lit texels). Against the converged references: mean {} \
         (exact model: mean {}, which is the bake's own sampling error).",
        sig(h.paper_worst_relative_same_samples),
        sig(h.paper_mean_relative_same_samples),
        sig(h.paper_mean_relative_converged),
        sig(h.exact_mean_relative_converged)
    );
    let summary = |method: Method| r.method_summary.iter().find(|s| s.method == method);
    if let (Some(dirty), Some(whole)) = (summary(Method::DirtyExact), summary(Method::WholeExact)) {
        let tiles = dirty
            .tiles
            .map(|t| {
                format!(
                    "{} of {} tiles on median",
                    sig(t.median),
                    r.atlas.tile_count()
                )
            })
            .unwrap_or_default();
        let _ = writeln!(
            w,
            "- **Time**: dirty-tile recomposite (the service's `Session::apply`: weights, dirty set, compose and PNG-encode the dirty tiles, commit) \
             takes {} median ({tiles}); whole-atlas recomposite {}. Dirty over whole: **{}** median per state (range {}–{}).",
            ms(dirty.seconds.median),
            ms(whole.seconds.median),
            ratio(h.dirty_over_whole.median),
            ratio(h.dirty_over_whole.min),
            ratio(h.dirty_over_whole.max)
        );
    }
    let rebakes: Vec<String> = h
        .dirty_over_rebake
        .iter()
        .map(|(n, s)| {
            let seconds = summary(Method::Rebake { area_samples: *n })
                .map(|m| ms(m.seconds.median))
                .unwrap_or_default();
            let samples = if *n == 1 { "sample" } else { "samples" };
            format!("{n} {samples} ({seconds}): **{}**", ratio(s.median))
        })
        .collect();
    let _ = writeln!(w, "- **Dirty-tile recomposite over `rebake`** (median per state), by rebake's area-light samples: {}.", rebakes.join("; "));
    let falls: Vec<String> = h
        .rebake_error_by_samples
        .iter()
        .map(|(n, s, e)| format!("{n} → {} in {}", sig(*e), ms(*s)))
        .collect();
    let _ = writeln!(
        w,
        "- **Rebake's error against bake time**: mean relative error against the converged reference, by area samples: {}. \
         In figure 1 ({}² sub-texel samples), RMSE ∝ time^{} and mean relative error ∝ time^{} (least squares, log–log): \
         {}.\n",
        falls.join(", "),
        p.bake.subsamples,
        sig(h.rebake_rmse_time_slope),
        sig(h.rebake_mean_relative_time_slope),
        if h.rebake_rmse_time_slope < 0.0 {
            format!("doubling the bake time divides the RMSE by {}", sig(2f64.powf(-h.rebake_rmse_time_slope)))
        } else {
            "the error does not fall with more samples here: it is dominated by what more samples cannot fix".to_string()
        }
    );

    let _ = writeln!(w, "How errors are measured: per texel, the largest channel of |candidate − reference| in lux; texels masked (hidden objects) in both maps are skipped. RMSE and relative errors are over *lit* texels, whose reference is above {} × the mean reference texel; the largest absolute difference is over every texel. Times are wall clock on this machine; recomposite times are the median of {} runs each.\n", LIT_FLOOR, p.timing_repeats);
}

//! `report.md`'s comparison against Blender Cycles (figure 1's third panel in words): how the
//! bakes were compared, both curves, relight's time at each Cycles point's error, and the
//! per-chart channel ratios.

use std::fmt::Write as _;

use crate::cycles::{CyclesComparison, CyclesLayout};
use crate::report::{ms, sig};
use crate::Results;

/// Figure 1's third panel in words: relight and Cycles against one Cycles reference.
pub(super) fn against_cycles_section(w: &mut String, r: &Results) {
    let Some(c) = &r.cycles else {
        let _ = writeln!(w, "Blender Cycles' curve was skipped: it is opt-in (`--cycles-python PATH`, the oracle's python; `--oracle DIR`, its scripts).\n");
        return;
    };
    let _ = writeln!(w, "### Against Blender Cycles\n");
    how_it_was_compared(w, r, c);
    curves_table(w, c);
    equal_error_list(w, r, c);
    if !c.channels.is_empty() {
        channels_table(w, c);
    }
}

/// The set-up: the layout, the reference, what is timed, and the commands.
fn how_it_was_compared(w: &mut String, r: &Results, c: &CyclesComparison) {
    let how = match c.layout {
        CyclesLayout::Atlas => format!(
            "Cycles baked relight's own atlas ({0}², the scene written back with relight's atlas as TEXCOORD_1), so every texel is the same patch of surface for both bakers, and relight spread its sub-texel samples over the texel's central {1} as Blender's bake does (its barycentric differentials carry a factor ½; `BakeOptions::texel_footprint`); relight's atlases and Cycles' bakes are compared with the reference texel by texel (`relight_eval::measure::compare_atlases`)",
            c.reference_resolution,
            r.plan.bake.texel_footprint
        ),
        CyclesLayout::PerMesh => format!(
            "Cycles baked {0}² per mesh; relight's atlases are compared by the oracle's `atlas_vs_meshes.py` (bilinear onto the reference's texels, which smears relight's texels across shadow edges), Cycles' bakes texel by texel on the reference's own grid (`eval::cycles::compare_per_mesh`)",
            c.reference_resolution
        ),
    };
    let _ = writeln!(
        w,
        "Third panel: relight's sweep and Cycles' own bakes, both compared with one converged Cycles bake ({} samples per texel, {} bounces; {} s of Cycles' bake). {how}; both over chart interiors (2 texels eroded), relative RMSE of luminance pooled over every mesh. Cycles' time is its bake alone (import and set-up excluded); relight's is the whole term bake, every toggle condition included. Commands:\n",
        c.reference_samples,
        c.bounces,
        sig(c.reference_seconds)
    );
    for command in &c.commands {
        let _ = writeln!(w, "    {command}");
    }
    let _ = writeln!(w);
}

/// relight's sweep and Cycles' bakes, one row each.
fn curves_table(w: &mut String, c: &CyclesComparison) {
    let _ = writeln!(
        w,
        "| baker | setting | time | relative RMSE | ratio of means |"
    );
    let _ = writeln!(w, "|---|---|---:|---:|---:|");
    for (n, points) in &c.relight {
        for p in points {
            let _ = writeln!(
                w,
                "| relight | {n}×{n} sub-texel, {} area samples | {} | {} | {} |",
                p.label,
                ms(p.seconds),
                sig(p.rel_rmse),
                sig(p.ratio_of_means)
            );
        }
    }
    for p in &c.cycles {
        let _ = writeln!(
            w,
            "| Cycles | {} samples | {} | {} | {} |",
            p.label,
            ms(p.seconds),
            sig(p.rel_rmse),
            sig(p.ratio_of_means)
        );
    }
    let _ = writeln!(w);
}

/// Equal error: a bullet per Cycles point (relight's time at its error, or why there is
/// none), then the comparison's notes.
fn equal_error_list(w: &mut String, r: &Results, c: &CyclesComparison) {
    let _ = writeln!(w, "Equal error: the time relight needs for each Cycles point's error, interpolated in log–log on the front of its whole sweep (the fastest setting for each error), and on the service's own {0}×{0} sub-texel curve alone.\n", r.plan.bake.subsamples);
    let service_curve = c.relight_curve(r.plan.bake.subsamples);
    let service_range = match (service_curve.first(), service_curve.last()) {
        (Some(first), Some(last)) => format!("{} to {}", sig(first.rel_rmse), sig(last.rel_rmse)),
        _ => "none".into(),
    };
    for e in &c.equal_error {
        let service = match (e.service_seconds, e.service_speed_up) {
            (Some(t), Some(speed_up)) => {
                format!("{} on the service's curve ({speed_up:.2}×)", ms(t))
            }
            _ => format!("the service's curve (errors {service_range}) does not span it"),
        };
        let _ = match (e.relight_seconds, e.speed_up, &e.relight_settings) {
            (Some(t), Some(speed_up), Some((faster, slower))) => writeln!(
                w,
                "- At Cycles' {} samples (relative RMSE {}, {}): relight needs {} (between {faster} and {slower}), **{:.2}× faster**; {service}.",
                e.cycles_samples,
                sig(e.rel_rmse),
                ms(e.cycles_seconds),
                ms(t),
                speed_up
            ),
            _ => match &e.fastest_is_better {
                Some((fastest, bound)) => writeln!(
                    w,
                    "- At Cycles' {} samples (relative RMSE {}, {}): relight's fastest setting ({fastest}) already has less error: **at least {bound:.2}× faster**; {service}.",
                    e.cycles_samples,
                    sig(e.rel_rmse),
                    ms(e.cycles_seconds)
                ),
                None => writeln!(
                    w,
                    "- At Cycles' {} samples (relative RMSE {}, {}): relight's sweep does not reach that error; {service}.",
                    e.cycles_samples,
                    sig(e.rel_rmse),
                    ms(e.cycles_seconds)
                ),
            },
        };
    }
    for note in &c.notes {
        let _ = writeln!(w, "- {note}");
    }
    let _ = writeln!(w);
}

/// The atlas layout's ratios of means per chart, mesh and colour channel.
fn channels_table(w: &mut String, c: &CyclesComparison) {
    let _ = writeln!(
        w,
        "Per chart and colour channel ({}, against the reference; ratio of means over chart interiors; a chart is a connected part of a mesh, named by the axis it faces; `all` rows pool a mesh, `scene` everything):\n",
        c.channels_of
    );
    let _ = writeln!(
        w,
        "| mesh | faces | texels | reference mean R, G, B (lux) | ratio R | ratio G | ratio B | ratio Y |"
    );
    let _ = writeln!(w, "|---|---|---:|---:|---:|---:|---:|---:|");
    for row in &c.channels {
        let [r, g, b] = row.reference_mean;
        let _ = writeln!(
            w,
            "| {} | {} | {} | {}, {}, {} | {:.3} | {:.3} | {:.3} | {:.3} |",
            row.mesh,
            row.facing,
            row.texels,
            sig(r),
            sig(g),
            sig(b),
            row.ratio[0],
            row.ratio[1],
            row.ratio[2],
            row.luminance_ratio
        );
    }
    let _ = writeln!(w);
}

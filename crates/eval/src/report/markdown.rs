//! `report.md`: the tables, the commands that reproduce them, links to the charts, and a few
//! sentences on what each one means.

use std::fmt::Write as _;

use super::super::charts::format_tick;
use super::super::cycles::CyclesLayout;
use super::super::metrics::LIT_FLOOR;
use super::super::runs::Method;
use super::super::Results;
use super::{ms, ratio, sig, ROUNDING};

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

/// The indirect axis: one row per bounce count, against the many-bounce reference.
fn bounces_section(w: &mut String, r: &Results) {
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

/// Section 1: bake quality against bake time (figure 1 and its table).
fn bake_quality_section(w: &mut String, r: &Results) {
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

/// Figure 1's third panel in words: relight and Cycles against one Cycles reference.
fn against_cycles_section(w: &mut String, r: &Results) {
    let Some(c) = &r.cycles else {
        let _ = writeln!(w, "Blender Cycles' curve was skipped: it is opt-in (`--cycles-python PATH`, the oracle's python; `--oracle DIR`, its scripts).\n");
        return;
    };
    let _ = writeln!(w, "### Against Blender Cycles\n");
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
    if !c.channels.is_empty() {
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
}

/// Section 2: ways to reach a new state (figure 2, its table and the states).
fn ways_to_a_state_section(w: &mut String, r: &Results) {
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

/// Section 3: memory against accuracy (figure 3 and the pruning table).
fn memory_section(w: &mut String, r: &Results) {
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

/// Section 4: where the poster's model fails (figure 4, the heat maps).
fn failure_section(w: &mut String, r: &Results) {
    let f = &r.failure;
    let _ = writeln!(w, "## 4. Where the poster's model fails\n");
    let _ = writeln!(w, "![where the poster's model fails](failure_panel.png)\n");
    let _ = writeln!(
        w,
        "Of the {} states tried (the random ones and the designed one: all objects visible, all lights on), the poster's model is furthest from `rebake` (RMSE against the rebake with the bake's own samples) in **{}** ({}). Heat maps of |model − rebake| per texel, largest channel, on one logarithmic scale from {} to {} lux (black: at or below {} lux, pale yellow: {} lux or more; light grey: no surface; mid grey: hidden objects): [paper_error.png](paper_error.png), [exact_error.png](exact_error.png), the rebake [reference.png](reference.png), the scale [error_scale.png](error_scale.png) ([SVG](error_scale.svg)). Per-state errors of both models: [model_errors.csv](model_errors.csv).\n",
        r.model_errors.len(),
        f.state,
        f.description,
        format_tick(f.scale.low as f64),
        format_tick(f.scale.high as f64),
        format_tick(f.scale.low as f64),
        format_tick(f.scale.high as f64)
    );
    let _ = writeln!(w, "![error scale](error_scale.png)\n");
    let _ = writeln!(
        w,
        "| model | RMSE (lux) | mean relative | worst relative | largest difference (lux) |"
    );
    let _ = writeln!(w, "|---|---:|---:|---:|---:|");
    for (name, e) in [("poster's", &f.paper), ("exact", &f.exact)] {
        let _ = writeln!(
            w,
            "| {name} | {} | {} | {} | {} |",
            sig(e.rmse),
            sig(e.mean_relative),
            sig(e.worst_relative),
            sig(e.max_abs)
        );
    }
    let sets: Vec<String> = f.sets.iter().map(|a| format!("--set {a}")).collect();
    let _ = writeln!(
        w,
        "\nReproduce the maps: `relight bake SCENE --atlas-size {} -o out/s.bake`, then `relight compose out/s.bake --model paper {} -o paper.exr` and `relight rebake SCENE --atlas-size {} {} -o rebake.exr`.\n",
        r.atlas.width,
        sets.join(" "),
        r.atlas.width,
        sets.join(" ")
    );
    let _ = writeln!(w, "{}", figure4_meaning(r));
}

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

fn figure4_meaning(r: &Results) -> String {
    let f = &r.failure;
    let mut text = String::from(
        "What it means: the poster's formula subtracts each enabled object's shadow separately, so where two objects shadow the same light samples (overlapping penumbrae under an area light, occluders stacked on one ray to a point light) it subtracts twice, and the clamp at 0 turns the excess into texels that are too dark; the heat map lights up exactly there. ",
    );
    if f.exact.max_abs <= f.scale.low as f64 {
        let _ = write!(
            text,
            "The exact model keys every sample by the set of objects it passes through; its largest difference, {} lux, is below the scale's low end, so its map is black: float rounding.",
            sig(f.exact.max_abs)
        );
    } else {
        let _ = write!(
            text,
            "The exact model's largest difference is {} lux (worst relative {}).",
            sig(f.exact.max_abs),
            sig(f.exact.worst_relative)
        );
    }
    text
}

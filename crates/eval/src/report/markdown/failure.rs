//! `report.md`'s section 4: where the poster's model fails (figure 4, the heat maps, both
//! models' errors in that state, the commands that reproduce the maps, and what they mean).

use std::fmt::Write as _;

use crate::charts::format_tick;
use crate::report::sig;
use crate::Results;

/// Section 4: where the poster's model fails (figure 4, the heat maps).
pub(super) fn failure_section(w: &mut String, r: &Results) {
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

/// What figure 4 means, in words, from its numbers.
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

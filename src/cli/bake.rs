//! `relight bake SCENE -o DIR`: bake a scene into a bake directory, with a progress bar, then
//! print a summary of what was baked.

use std::path::Path;

use anyhow::Result;

use relight_core::bake::{Bake, BakeReport, BakeTimings};
use relight_core::cache::{term_weights, Model, TileIndex};
use relight_core::compose;
use relight_core::scene::load_scene;
use relight_core::state::LightingState;
use relight_core::store::{self, Manifest};

use super::args::{BakeArgs, SceneArgs};
use super::{cpu_time, progress};

/// The share of the surface a bake may leave without texels before it says so loudly.
const SURFACE_SLIVER: f64 = 1e-3;

pub fn run(
    scene: &Path,
    output: &Path,
    scene_args: &SceneArgs,
    bake_args: &BakeArgs,
) -> Result<()> {
    let overrides = scene_args.overrides();
    let options = bake_args.options();
    let load_started = std::time::Instant::now();
    let cpu_at_start = cpu_time::process_cpu_seconds();
    let loaded = load_scene(scene, &overrides)?;
    let cpu_after_load = cpu_time::process_cpu_seconds();
    let load = LoadTimings {
        seconds: load_started.elapsed().as_secs_f64(),
        unwrap_seconds: loaded.report.unwrap_seconds,
        triangles: loaded.triangles.len(),
        meshes: loaded.meshes.len(),
    };
    let bar = progress::BakeProgress::new(
        relight_core::bake::progress_stages(&loaded, &options),
        false,
    );
    let (baked, manifest, timings) =
        store::reuse::bake_into(scene, &loaded, &overrides, &options, output, &|n| {
            bar.inc(n)
        })?;
    let cpu_after_bake = cpu_time::process_cpu_seconds();
    drop(loaded);
    bar.finish();
    println!("baked {} → {}", scene.display(), output.display());
    print_summary(&baked, &manifest, &load, &timings);
    if let (Some(start), Some(loaded), Some(baked)) = (cpu_at_start, cpu_after_load, cpu_after_bake)
    {
        println!(
            "  CPU time (all threads): load {:.2} s, bake and write {:.2} s",
            loaded - start,
            baked - loaded
        );
    }
    Ok(())
}

/// How long loading the scene took, and how large it was.
struct LoadTimings {
    seconds: f64,
    unwrap_seconds: Option<f64>,
    triangles: usize,
    meshes: usize,
}

/// The summary after the first line: atlas, fill, rays, terms, layout, times, warnings and
/// notes.
fn print_summary(baked: &Bake, manifest: &Manifest, load: &LoadTimings, timings: &BakeTimings) {
    let report = &baked.report;
    print_atlas(baked);
    print_times(baked, load, timings);
    println!(
        "  {} lights, {} toggleable objects, {} terms in {} tile blocks, base map on {} tiles, {:.1} MiB",
        baked.lights.len(),
        baked.objects.len(),
        baked.terms.len(),
        baked.terms.iter().map(|t| t.blocks.len()).sum::<usize>(),
        baked.base.len(),
        manifest.files.iter().map(|f| f.bytes).sum::<u64>() as f64 / (1024.0 * 1024.0)
    );
    println!("  light-map layout: {}", report.uv_layout);
    for light in baked.lights.iter().filter(|l| l.in_base) {
        println!(
            "  static light '{}' is folded into the base map",
            light.name
        );
    }
    print_surface_warnings(report);
    if let Some(indirect) = &baked.indirect {
        print_bounce_rays(baked, indirect);
    }
    for note in &report.notes {
        println!("  note: {note}");
    }
}

/// The atlas, its fill, and the unwrap's charts and density.
fn print_atlas(baked: &Bake) {
    let report = &baked.report;
    println!(
        "  atlas {}×{} in {}×{} tiles; {} texels covered, {} dilated; fill ratio {:.3} \
         (covered / atlas texels)",
        baked.atlas.width,
        baked.atlas.height,
        baked.atlas.tiles_x(),
        baked.atlas.tiles_y(),
        report.covered_texels,
        report.dilated_texels,
        report.fill_ratio(baked.atlas)
    );
    if let Some(unwrap) = &report.unwrap {
        println!(
            "  unwrapped {} meshes: {} charts at {:.3} texels per unit{}",
            unwrap.meshes,
            unwrap.charts,
            unwrap.texels_per_unit,
            if unwrap.density_fixed {
                " (--texels-per-unit)"
            } else {
                " (the highest that fits)"
            }
        );
    }
}

/// How long loading and each bake stage took, and the shadow rays' rate.
fn print_times(baked: &Bake, load: &LoadTimings, timings: &BakeTimings) {
    let report = &baked.report;
    let seconds = timings.total;
    println!(
        "  times: load {:.2} s ({} triangles, {} meshes{}), bake {seconds:.2} s (texel map \
         {:.2} s, BVH build {:.2} s, direct light {:.2} s, cell layout {:.2} s, bounced light {:.2} s, \
         terms {:.2} s)",
        load.seconds,
        load.triangles,
        load.meshes,
        load.unwrap_seconds
            .map(|s| format!("; unwrap {s:.2} s"))
            .unwrap_or_default(),
        timings.texel_map,
        timings.bvh,
        timings.direct,
        timings.layout,
        timings.bounced,
        timings.assemble
    );
    println!(
        "  {} shadow rays in {seconds:.2} s ({:.2} M rays/s, {:.0} texels/s)",
        report.shadow_rays,
        report.shadow_rays as f64 / seconds / 1e6,
        (report.covered_texels + report.dilated_texels) as f64 / seconds
    );
}

/// Meshes named one by one in the overlapping-charts warning; the rest are counted.
const OVERLAPS_LISTED: usize = 8;

/// Warnings and notes about the surface the light map covers: overlapping and shared charts,
/// degenerate triangles and triangles without UV area.
fn print_surface_warnings(report: &BakeReport) {
    for (mesh, slots) in report.overlapping_charts.iter().take(OVERLAPS_LISTED) {
        println!("  warning: mesh '{mesh}' has overlapping light-map charts ({slots} sub-texel samples covered twice)");
    }
    if let Some(rest) = report
        .overlapping_charts
        .get(OVERLAPS_LISTED..)
        .filter(|rest| !rest.is_empty())
    {
        let slots: u64 = rest.iter().map(|(_, slots)| slots).sum();
        println!(
            "  warning: {} more meshes have overlapping light-map charts ({slots} sub-texel samples covered twice in all)",
            rest.len()
        );
    }
    if report.shared_slots > 0 {
        println!(
            "  warning: {} sub-texel samples are claimed by charts of two meshes",
            report.shared_slots
        );
    }
    if report.degenerate_triangles > 0 {
        println!(
            "  note: {} degenerate triangles (no area next to their own edges) were skipped",
            report.degenerate_triangles
        );
    }
    if report.zero_uv_area_triangles > 0 {
        // More than a sliver of the surface with no texels is light the map cannot hold.
        let loud = report.zero_uv_area_fraction > SURFACE_SLIVER;
        println!(
            "  {}: {} triangles with zero light-map UV area get no texels: {:.2} % of the surface{}",
            if loud { "warning" } else { "note" },
            report.zero_uv_area_triangles,
            100.0 * report.zero_uv_area_fraction,
            if loud {
                " holds no baked light (give them TEXCOORD_1 area, or bake with --uv auto)"
            } else {
                ""
            }
        );
    }
}

/// Where bounce rays went, and the share of the initial state's first-bounce energy that the
/// rays which met a surface but no cell lose (`compose::bounce::lost_energy_share`).
fn print_bounce_rays(baked: &Bake, indirect: &relight_core::bake::Indirect) {
    let report = &baked.report;
    let state = LightingState::initial(baked.lights.len(), baked.objects.len());
    let direct = compose::compose_atlas(
        baked,
        &TileIndex::new(baked),
        &term_weights(baked, &state, Model::Exact),
        &state.visible,
    );
    let share = compose::bounce::lost_energy_share(
        indirect,
        &direct,
        &state.visible,
        &report.bounce_lost_hits,
    );
    let rays = report.bounce_rays.max(1) as f64;
    println!(
        "  bounced light: {} cells ({} behind double-sided surfaces), {} rays: {:.2} % left the \
         scene, {:.2} % met a one-sided back, {:.3} % met no cell ({:.3} % of the first bounce's \
         energy)",
        report.indirect_cells,
        report.back_cells,
        report.bounce_rays,
        100.0 * report.bounce_escaped as f64 / rays,
        100.0 * report.bounce_one_sided_backs as f64 / rays,
        100.0 * report.bounce_lost as f64 / rays,
        100.0 * share
    );
}

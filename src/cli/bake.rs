//! `relight bake SCENE -o DIR`: bake a scene into a bake directory, with a progress bar, then
//! print a summary of what was baked.

use std::path::Path;

use anyhow::Result;

use relight::bake::Bake;
use relight::scene::load_scene;
use relight::store::{self, Manifest};

use super::args::{BakeArgs, SceneArgs};
use super::progress;

pub fn run(
    scene: &Path,
    output: &Path,
    scene_args: &SceneArgs,
    bake_args: &BakeArgs,
) -> Result<()> {
    let overrides = scene_args.overrides();
    let options = bake_args.options();
    let loaded = load_scene(scene, &overrides)?;
    let bar = progress::bake_bar(relight::bake::progress_units(&loaded, &options));
    let (baked, manifest, seconds) =
        store::reuse::bake_into(scene, &loaded, &overrides, &options, output, &|n| {
            bar.inc(n)
        })?;
    drop(loaded);
    bar.finish_and_clear();
    println!("baked {} → {}", scene.display(), output.display());
    print_summary(&baked, &manifest, seconds);
    Ok(())
}

/// The summary after the first line: atlas, rays, terms, layout, warnings and notes.
fn print_summary(baked: &Bake, manifest: &Manifest, seconds: f64) {
    let report = &baked.report;
    println!(
        "  atlas {}×{} in {}×{} tiles; {} texels covered, {} dilated",
        baked.atlas.width,
        baked.atlas.height,
        baked.atlas.tiles_x(),
        baked.atlas.tiles_y(),
        report.covered_texels,
        report.dilated_texels
    );
    println!(
        "  {} shadow rays in {seconds:.2} s ({:.2} M rays/s, {:.0} texels/s)",
        report.shadow_rays,
        report.shadow_rays as f64 / seconds / 1e6,
        (report.covered_texels + report.dilated_texels) as f64 / seconds
    );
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
    for (mesh, slots) in &report.overlapping_charts {
        println!("  warning: mesh '{mesh}' has overlapping light-map charts ({slots} sub-texel samples covered twice)");
    }
    if report.shared_slots > 0 {
        println!(
            "  warning: {} sub-texel samples are claimed by charts of two meshes",
            report.shared_slots
        );
    }
    if report.degenerate_triangles > 0 || report.zero_uv_area_triangles > 0 {
        println!(
            "  note: {} degenerate triangles and {} triangles with zero light-map UV area were skipped",
            report.degenerate_triangles, report.zero_uv_area_triangles
        );
    }
    for note in &report.notes {
        println!("  note: {note}");
    }
}

//! `relight bake SCENE --shard I/N [--stage direct|bounce] -o DIR` and `relight merge DIR… -o
//! X.bake`: one shard of one stage of a bake into a shard file, and a complete set of shard
//! files into the bake (`relight_core::bake::shard`, `relight_core::store::shard_file`).

use std::path::{Path, PathBuf};

use anyhow::{bail, Context, Result};
use rayon::prelude::*;

use relight_core::bake::shard::{self, BounceShard, DirectShard, ShardLayout, ShardSpec};
use relight_core::bake::Plan;
use relight_core::scene::{load_scene, Scene, SceneOverrides};
use relight_core::store::reuse::scene_record;
use relight_core::store::shard_file::{self, ShardFile, ShardLimits, Stage};
use relight_core::store::{self, SceneRecord};

use super::args::{BakeArgs, SceneArgs};
use super::{cpu_time, progress};

pub fn run_stage(
    scene_path: &Path,
    output: &Path,
    scene_args: &SceneArgs,
    bake_args: &BakeArgs,
    spec: ShardSpec,
    stage: Stage,
) -> Result<()> {
    let overrides = scene_args.overrides();
    let options = bake_args.options();
    options.validate().context("bad bake options")?;
    if stage == Stage::Bounce && options.bounces == 0 {
        bail!("--stage bounce: the bake has no bounced light (--bounces 0); its direct shards are all merge needs");
    }
    let started = std::time::Instant::now();
    let cpu_at_start = cpu_time::process_cpu_seconds();
    let scene = load_scene(scene_path, &overrides)
        .with_context(|| format!("loading {}", scene_path.display()))?;
    let record = scene_record(scene_path, &scene, &overrides);
    let plan = Plan::new(&scene, &options);
    let tiles = scene.atlas.tile_count() as u64;
    let (path, what) = match stage {
        Stage::Direct => {
            let bar = progress::BakeProgress::new(
                vec![("direct light", spec.items(tiles as usize).len() as u64)],
                false,
            );
            let traced = shard::trace_direct(&plan, spec, &|n| bar.inc(n));
            bar.finish();
            let rays: u64 = traced.tiles.iter().map(|t| t.shadow_rays).sum();
            let what = format!("{} tiles, {rays} shadow rays", traced.tiles.len());
            let path = shard_file::write_direct(output, &traced, &record, &options, scene.atlas)
                .with_context(|| format!("writing shard {spec} to {}", output.display()))?;
            (path, what)
        }
        Stage::Bounce => {
            let light = read_light(output, &scene, &record, &plan)?;
            let unshadowed = shard::unshadowed_light(&plan, &light)
                .with_context(|| format!("the direct shards in {}", output.display()))?;
            drop(light);
            let units = shard::bounce_units(&plan, spec);
            let bar = progress::BakeProgress::new(vec![("bounced light", units)], false);
            let traced = shard::trace_bounce(&plan, spec, &unshadowed, &|n| bar.inc(n))?;
            bar.finish();
            let rays: u64 = traced.cells.iter().map(|c| c.stats.bounce_rays).sum();
            let what = format!(
                "{} of {} cells, {rays} bounce rays",
                traced.cells.len(),
                traced.cell_count
            );
            let path = shard_file::write_bounce(output, &traced, &record, &options, scene.atlas)
                .with_context(|| format!("writing shard {spec} to {}", output.display()))?;
            (path, what)
        }
    };
    let bytes = std::fs::metadata(&path).map(|m| m.len()).unwrap_or(0);
    println!(
        "traced {} shard {spec} of {}: {what} in {:.2} s → {} ({:.1} MiB)",
        stage.name(),
        scene_path.display(),
        started.elapsed().as_secs_f64(),
        path.display(),
        bytes as f64 / (1024.0 * 1024.0)
    );
    if let (Some(start), Some(end)) = (cpu_at_start, cpu_time::process_cpu_seconds()) {
        println!("  CPU time (all threads): {:.2} s", end - start);
    }
    Ok(())
}

pub fn run_merge(dirs: &[PathBuf], output: &Path) -> Result<()> {
    let started = std::time::Instant::now();
    let cpu_at_start = cpu_time::process_cpu_seconds();
    let paths = shard_file::shard_paths(dirs).context("listing the shard directories")?;
    let Some(first) = paths.first() else {
        bail!(
            "no shard files (*.shard) in {}",
            dirs.iter()
                .map(|d| d.display().to_string())
                .collect::<Vec<_>>()
                .join(", ")
        );
    };
    let first = ShardFile::open_header(first)?;
    let record = first.header.scene.clone();
    let overrides: SceneOverrides = serde_json::from_value(record.overrides.clone())
        .with_context(|| format!("{}: the recorded scene overrides", first.path.display()))?;
    let scene_path = PathBuf::from(&record.path);
    let scene = load_scene(&scene_path, &overrides).with_context(|| {
        format!(
            "loading {}, the scene the shards were traced from",
            scene_path.display()
        )
    })?;
    if scene_record(&scene_path, &scene, &overrides) != record {
        bail!(
            "{} has changed since the shards were traced (its content or unwrapper differ from {}'s record): trace them again",
            scene_path.display(),
            first.path.display()
        );
    }
    let options = first.header.options.clone();
    options
        .validate()
        .with_context(|| format!("{}: the recorded bake options", first.path.display()))?;
    let limits = ShardLimits::of(&scene);
    // The texel map is built while the shards are read.
    let (plan, shards) = rayon::join(
        || shard::MergePlan::new(&scene, &options),
        || read_shards(&paths, &first, &limits),
    );
    let (direct, bounce) = shards?;
    let (direct_count, bounce_count) = (direct.len(), bounce.len());
    let baked = plan.merge(direct, bounce).context("merging the shards")?;
    let manifest = store::save(&baked, record, output)
        .with_context(|| format!("writing the bake to {}", output.display()))?;
    println!(
        "merged {direct_count} direct and {bounce_count} bounce shards of {} → {} in {:.2} s ({:.1} MiB)",
        scene_path.display(),
        output.display(),
        started.elapsed().as_secs_f64(),
        manifest.files.iter().map(|f| f.bytes).sum::<u64>() as f64 / (1024.0 * 1024.0)
    );
    if let (Some(start), Some(end)) = (cpu_at_start, cpu_time::process_cpu_seconds()) {
        println!("  CPU time (all threads): {:.2} s", end - start);
    }
    Ok(())
}

/// The shard files at `paths`, read in parallel, each checked to be of `first`'s bake: the
/// direct shards whole, the bounce shards without their cell layout but one's (the others'
/// digests stand for theirs: `shard::merge` checks they are the same).
fn read_shards(
    paths: &[PathBuf],
    first: &ShardFile,
    limits: &ShardLimits,
) -> Result<(Vec<DirectShard>, Vec<BounceShard>)> {
    // The one bounce shard read whole: the first named so, or (below) the first read.
    let named_bounce = paths.iter().position(|p| {
        p.file_name()
            .is_some_and(|n| n.to_string_lossy().starts_with(Stage::Bounce.name()))
    });
    let read = |path: &Path, whole: bool| -> Result<Shard> {
        let file = if whole {
            ShardFile::open(path)?
        } else {
            ShardFile::open_without_layout(path)?
        };
        check_same_bake(&file, first)?;
        Ok(match file.header.stage {
            Stage::Direct => Shard::Direct(file.read_direct(limits)?),
            Stage::Bounce => Shard::Bounce(file.read_bounce(limits)?),
        })
    };
    let shards: Vec<Result<Shard>> = paths
        .par_iter()
        .enumerate()
        .map(|(at, path)| read(path, named_bounce == Some(at)))
        .collect();
    let (mut direct, mut bounce) = (Vec::new(), Vec::new());
    for (path, shard) in paths.iter().zip(shards) {
        match shard? {
            Shard::Direct(shard) => direct.push(shard),
            Shard::Bounce(shard) => bounce.push((path, shard)),
        }
    }
    let whole = |s: &BounceShard| matches!(s.layout, ShardLayout::Whole { .. });
    if !bounce.iter().any(|(_, s)| whole(s)) {
        if let Some((path, shard)) = bounce.first_mut() {
            if let Shard::Bounce(again) = read(path, true)? {
                *shard = again;
            }
        }
    }
    Ok((direct, bounce.into_iter().map(|(_, s)| s).collect()))
}

enum Shard {
    Direct(DirectShard),
    Bounce(BounceShard),
}

/// Every direct shard's unshadowed light in `dir`, each checked to be of this bake.
fn read_light(
    dir: &Path,
    scene: &Scene,
    record: &SceneRecord,
    plan: &Plan,
) -> Result<Vec<DirectShard>> {
    if !dir.is_dir() {
        bail!(
            "no direct shards in {} (there is no such directory): run stage direct (every I of N) first",
            dir.display()
        );
    }
    let limits = ShardLimits::of(scene);
    let mut shards = Vec::new();
    for path in shard_file::shard_paths(&[dir.to_path_buf()])? {
        let file = ShardFile::open_light(&path)?;
        if file.header.stage != Stage::Direct {
            continue;
        }
        if !file.header.is_of(record, plan.options, scene.atlas) {
            bail!(
                "{} is a shard of another scene or other options than this bake's",
                path.display()
            );
        }
        shards.push(file.read_light(&limits)?);
    }
    if shards.is_empty() {
        bail!(
            "no direct shards in {}: run stage direct (every I of N) first",
            dir.display()
        );
    }
    Ok(shards)
}

fn check_same_bake(file: &ShardFile, first: &ShardFile) -> Result<()> {
    if !file.header.same_bake(&first.header) {
        bail!(
            "{} and {} are shards of different bakes (scene, overrides, options or atlas differ)",
            first.path.display(),
            file.path.display()
        );
    }
    Ok(())
}

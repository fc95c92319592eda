//! `relight bake SCENE --shard I/N [--stage direct|layout|bounce] -o DIR` and `relight merge
//! DIR… -o X.bake`: one shard of one stage of a bake into a shard file (stage `layout`: the
//! cells, laid out once for every bounce shard, into `DIR/cells.layout`), and a complete set
//! of shard files into the bake (`relight_core::bake::shard`, `relight_core::store::shard_file`,
//! `relight_core::store::layout_file`).

use std::path::{Path, PathBuf};

use anyhow::{bail, Context, Result};
use rayon::prelude::*;

use relight_core::bake::shard::{self, BounceShard, DirectShard, ShardLayout, ShardSpec};
use relight_core::bake::Plan;
use relight_core::scene::{load_scene, Scene, SceneOverrides};
use relight_core::store::layout_file::{self, LayoutFile, LAYOUT_FILE_NAME};
use relight_core::store::reuse::scene_record;
use relight_core::store::shard_file::{self, ShardFile, ShardLimits, Stage};
use relight_core::store::{self, SceneRecord};

use super::args::{BakeArgs, SceneArgs};
use super::{cpu_time, progress};

/// The stage `--stage` names: a shard file's (`direct`, `bounce`), or `layout`, which lays
/// the cells out once for every bounce shard.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ShardStage {
    /// The tiles' direct light (every I of N).
    Direct,
    /// The cells, laid out once after every direct shard (any one I/N: the layout is the
    /// same whatever the shard).
    Layout,
    /// The cells' bounce rays (every I of N, after the direct shards and the layout).
    Bounce,
}

impl std::str::FromStr for ShardStage {
    type Err = String;

    fn from_str(text: &str) -> Result<ShardStage, String> {
        match text {
            "direct" => Ok(ShardStage::Direct),
            "layout" => Ok(ShardStage::Layout),
            "bounce" => Ok(ShardStage::Bounce),
            other => Err(format!(
                "'{other}' is not a stage (direct, layout or bounce)"
            )),
        }
    }
}

impl ShardStage {
    fn name(self) -> &'static str {
        match self {
            ShardStage::Direct => "direct",
            ShardStage::Layout => "layout",
            ShardStage::Bounce => "bounce",
        }
    }
}

pub fn run_stage(
    scene_path: &Path,
    output: &Path,
    scene_args: &SceneArgs,
    bake_args: &BakeArgs,
    spec: ShardSpec,
    stage: ShardStage,
) -> Result<()> {
    let overrides = scene_args.overrides();
    let options = bake_args.options();
    options.validate().context("bad bake options")?;
    if stage != ShardStage::Direct && options.bounces == 0 {
        bail!(
            "--stage {}: the bake has no bounced light (--bounces 0); its direct shards are all merge needs",
            stage.name()
        );
    }
    let started = std::time::Instant::now();
    let cpu_at_start = cpu_time::process_cpu_seconds();
    let scene = load_scene(scene_path, &overrides)
        .with_context(|| format!("loading {}", scene_path.display()))?;
    let record = scene_record(scene_path, &scene, &overrides);
    let plan = Plan::new(&scene, &options);
    let (path, what) = match stage {
        ShardStage::Direct => direct_stage(&plan, spec, &record, output)?,
        ShardStage::Layout => layout_stage(&plan, &record, output)?,
        ShardStage::Bounce => bounce_stage(&plan, spec, &record, output)?,
    };
    let bytes = std::fs::metadata(&path).map(|m| m.len()).unwrap_or(0);
    let done = match stage {
        ShardStage::Layout => "laid out the cells (stage layout)".to_string(),
        _ => format!("traced {} shard {spec}", stage.name()),
    };
    println!(
        "{done} of {}: {what} in {:.2} s → {} ({:.1} MiB)",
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

/// Stage `direct` of shard `spec` into a shard file in `output`: its path and what it holds.
fn direct_stage(
    plan: &Plan,
    spec: ShardSpec,
    record: &SceneRecord,
    output: &Path,
) -> Result<(PathBuf, String)> {
    let tiles = plan.scene.atlas.tile_count();
    let bar = progress::BakeProgress::new(
        vec![("direct light", spec.items(tiles).len() as u64)],
        false,
    );
    let traced = shard::trace_direct(plan, spec, &|n| bar.inc(n));
    bar.finish();
    let rays: u64 = traced.tiles.iter().map(|t| t.shadow_rays).sum();
    let what = format!("{} tiles, {rays} shadow rays", traced.tiles.len());
    let path = shard_file::write_direct(output, &traced, record, plan.options, plan.scene.atlas)
        .with_context(|| format!("writing shard {spec} to {}", output.display()))?;
    Ok((path, what))
}

/// Stage `layout` into `output/cells.layout`, from the direct shards there.
fn layout_stage(plan: &Plan, record: &SceneRecord, output: &Path) -> Result<(PathBuf, String)> {
    let unshadowed = unshadowed_light(output, plan, record)?;
    let laid_out = shard::lay_out(plan, &unshadowed)?;
    let field = &laid_out.field;
    let what = format!(
        "{} cells ({} back cells), {} gather probe rays",
        field.cell_count(),
        field.back_of.len(),
        laid_out.probe_rays
    );
    let path = layout_file::write(output, &laid_out, record, plan.options, plan.scene.atlas)
        .with_context(|| format!("writing the cell layout to {}", output.display()))?;
    Ok((path, what))
}

/// Stage `bounce` of shard `spec` into a shard file in `output`: with the cells of
/// `output/cells.layout` if stage `layout` wrote it (the shard then records the layout's
/// digest alone), else laid out here from the direct shards' light (the shard carries them).
fn bounce_stage(
    plan: &Plan,
    spec: ShardSpec,
    record: &SceneRecord,
    output: &Path,
) -> Result<(PathBuf, String)> {
    let layout_path = output.join(LAYOUT_FILE_NAME);
    let shared = if layout_path.exists() {
        let file = LayoutFile::open(&layout_path)?;
        file.check_of(record, plan.options, plan.scene.atlas)?;
        Some(file.read(&ShardLimits::of(plan.scene))?)
    } else {
        None
    };
    let from_file = shared.is_some();
    let units = shard::bounce_units(plan, spec);
    let traced = match shared {
        Some(shared) => {
            let bar = progress::BakeProgress::new(vec![("bounced light", units)], false);
            let traced = shard::trace_bounce_shared(plan, spec, shared, &|n| bar.inc(n))
                .with_context(|| format!("the cell layout {}", layout_path.display()))?;
            bar.finish();
            traced
        }
        None => {
            let unshadowed = unshadowed_light(output, plan, record)?;
            let bar = progress::BakeProgress::new(vec![("bounced light", units)], false);
            let traced = shard::trace_bounce(plan, spec, &unshadowed, &|n| bar.inc(n))?;
            bar.finish();
            traced
        }
    };
    let rays = traced.cells.bounce_rays();
    let what = format!(
        "{} of {} cells ({}), {rays} bounce rays",
        traced.cells.len(),
        traced.cell_count,
        if from_file {
            format!("laid out in {LAYOUT_FILE_NAME}")
        } else {
            "laid out here".to_string()
        }
    );
    let path = shard_file::write_bounce(output, &traced, record, plan.options, plan.scene.atlas)
        .with_context(|| format!("writing shard {spec} to {}", output.display()))?;
    Ok((path, what))
}

/// The atlas's unshadowed light from every direct shard in `dir` (checked to be of this
/// bake and one complete set): what the cells are laid out by.
fn unshadowed_light(dir: &Path, plan: &Plan, record: &SceneRecord) -> Result<Vec<f32>> {
    let light = read_light(dir, plan.scene, record, plan)?;
    shard::unshadowed_light(plan, &light)
        .with_context(|| format!("the direct shards in {}", dir.display()))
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
    let layouts = layout_file::layout_paths(dirs);
    // The texel map is built while the shards and the layout file are read.
    let (plan, (shards, shared)) = rayon::join(
        || shard::MergePlan::new(&scene, &options),
        || {
            rayon::join(
                || read_shards(&paths, &first, &limits, layouts.is_empty()),
                || read_layout(&layouts, &first, &limits),
            )
        },
    );
    let (direct, bounce) = shards?;
    let shared = shared?;
    let (direct_count, bounce_count) = (direct.len(), bounce.len());
    let with_layout = match (&shared, layouts.first()) {
        (Some(_), Some(path)) => format!(" with the cell layout {}", path.display()),
        _ => String::new(),
    };
    let baked = plan
        .merge_with(direct, bounce, shared)
        .with_context(|| format!("merging the shards{with_layout}"))?;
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

/// The cell layout of the layout files at `paths` (stage `layout`; none: None), each
/// checked to be of `first`'s bake and, if there are several, to be the same.
fn read_layout(
    paths: &[PathBuf],
    first: &ShardFile,
    limits: &ShardLimits,
) -> Result<Option<shard::SharedLayout>> {
    let header = &first.header;
    let mut shared: Option<(PathBuf, shard::SharedLayout)> = None;
    for path in paths {
        let file = LayoutFile::open(path)?;
        file.check_of(&header.scene, &header.options, header.atlas)?;
        let layout = file.read(limits)?;
        match &shared {
            Some((one, theirs)) if theirs.digest != layout.digest => bail!(
                "{} and {} hold different cell layouts: keep one (run stage layout again)",
                one.display(),
                path.display()
            ),
            Some(_) => {}
            None => shared = Some((path.clone(), layout)),
        }
    }
    Ok(shared.map(|(_, layout)| layout))
}

/// The shard files at `paths`, read in parallel, each checked to be of `first`'s bake: the
/// direct shards whole, the bounce shards without their cell layout, but (if `one_whole`,
/// there being no layout file) one's (the others' digests stand for theirs: `shard::merge`
/// checks they are the same).
fn read_shards(
    paths: &[PathBuf],
    first: &ShardFile,
    limits: &ShardLimits,
    one_whole: bool,
) -> Result<(Vec<DirectShard>, Vec<BounceShard>)> {
    // The one bounce shard read whole: the first named so, or (below) the first read.
    let named_bounce = paths
        .iter()
        .position(|p| {
            p.file_name()
                .is_some_and(|n| n.to_string_lossy().starts_with(Stage::Bounce.name()))
        })
        .filter(|_| one_whole);
    // The files are read into a few buffers, each given back once its shard is decoded:
    // reading touches little fresh memory.
    let buffers = std::sync::Mutex::new(Vec::<Vec<u8>>::new());
    let read = |path: &Path, whole: bool| -> Result<Shard> {
        let buffer = buffers.lock().ok().and_then(|mut b| b.pop());
        let file = ShardFile::open_into(path, whole, buffer.unwrap_or_default())?;
        check_same_bake(&file, first)?;
        let shard = match file.header.stage {
            Stage::Direct => Shard::Direct(file.read_direct(limits)?),
            Stage::Bounce => Shard::Bounce(Box::new(file.read_bounce(limits)?)),
        };
        if let Ok(mut free) = buffers.lock() {
            free.push(file.into_buffer());
        }
        Ok(shard)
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
            Shard::Bounce(shard) => bounce.push((path, *shard)),
        }
    }
    let whole = |s: &BounceShard| matches!(s.layout, ShardLayout::Whole { .. });
    if one_whole && !bounce.iter().any(|(_, s)| whole(s)) {
        if let Some((path, shard)) = bounce.first_mut() {
            if let Shard::Bounce(again) = read(path, true)? {
                *shard = *again;
            }
        }
    }
    Ok((direct, bounce.into_iter().map(|(_, s)| s).collect()))
}

enum Shard {
    Direct(DirectShard),
    Bounce(Box<BounceShard>),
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

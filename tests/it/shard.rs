//! A bake split into shards (`bake::shard`, `store::shard_file`, `relight bake --shard`,
//! `relight merge`): merged, it is the one-machine bake byte for byte, direct and bounced
//! light, for N = 1, 2, 3 on cornell and gallery; a shard set that is incomplete, doubled,
//! truncated, of another scene or of other options is refused by name, and nothing is left
//! at the output path.

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;

use relight_core::bake::shard::{self, BounceShard, DirectShard, ShardLayout, ShardSpec};
use relight_core::bake::{self, Bake, BakeOptions, Plan};
use relight_core::scene::{load_scene, SceneOverrides};
use relight_core::store::reuse::scene_record;
use relight_core::store::shard_file::{self, ShardFile, ShardLimits, Stage};
use relight_core::store::{self, SceneRecord};

use crate::support::{assert_same_bake, fast_options, repo_path, run_relight, temp_dir};

pub(crate) fn overrides(atlas_size: u32, tile_size: u32) -> SceneOverrides {
    SceneOverrides {
        atlas_size: Some(atlas_size),
        tile_size: Some(tile_size),
        ..SceneOverrides::default()
    }
}

/// Saves the one-machine bake of `scene` with `options` at `dir/whole.bake`, and writes its
/// `shards` direct shards into `dir/shards`; answers the two paths.
pub(crate) fn bake_whole_and_trace_direct(
    plan: &Plan,
    record: &SceneRecord,
    shards: u32,
    dir: &Path,
) -> (PathBuf, PathBuf) {
    let whole = dir.join("whole.bake");
    store::save(
        &bake::bake(plan.scene, plan.options, &|_| {}),
        record.clone(),
        &whole,
    )
    .expect("saved");
    let shard_dir = dir.join("shards");
    for index in 0..shards {
        let spec = ShardSpec::new(index, shards).expect("a shard");
        let traced = shard::trace_direct(plan, spec, &|_| {});
        shard_file::write_direct(&shard_dir, &traced, record, plan.options, plan.scene.atlas)
            .expect("direct shard written");
    }
    (whole, shard_dir)
}

/// Every shard file in `shard_dir`, read whole: the direct shards and the bounce shards.
pub(crate) fn read_all_shards(
    shard_dir: &Path,
    limits: &ShardLimits,
) -> (Vec<DirectShard>, Vec<BounceShard>) {
    let (mut direct, mut bounce) = (Vec::new(), Vec::new());
    for path in shard_file::shard_paths(&[shard_dir.to_path_buf()]).expect("listed") {
        let file = ShardFile::open(&path).expect("opens");
        match file.header.stage {
            Stage::Direct => direct.push(file.read_direct(limits).expect("reads")),
            Stage::Bounce => bounce.push(file.read_bounce(limits).expect("reads")),
        }
    }
    (direct, bounce)
}

/// Bakes `scene_file` on one machine and as `shards` direct and bounce shards (written to
/// shard files and read back), merges them, and asserts the two bake directories are equal.
fn assert_merge_is_the_bake(scene_file: &str, options: &BakeOptions, atlas: u32, shards: u32) {
    let path = repo_path(scene_file);
    let overrides = overrides(atlas, 16);
    let scene = load_scene(&path, &overrides).expect("the scene loads");
    let record = scene_record(&path, &scene, &overrides);
    let dir = temp_dir();
    let plan = Plan::new(&scene, options);
    let (whole, shard_dir) = bake_whole_and_trace_direct(&plan, &record, shards, dir.path());
    let limits = ShardLimits::of(&scene);
    let files = shard_file::shard_paths(std::slice::from_ref(&shard_dir)).expect("listed");
    let light: Vec<_> = files
        .iter()
        .map(|p| ShardFile::open(p).and_then(|f| f.read_light(&limits)))
        .collect::<Result<_, _>>()
        .expect("the light reads back");
    let unshadowed = shard::unshadowed_light(&plan, &light).expect("a complete set");
    if options.bounces > 0 {
        for index in 0..shards {
            let spec = ShardSpec::new(index, shards).expect("a shard");
            let traced = shard::trace_bounce(&plan, spec, &unshadowed, &|_| {}).expect("traced");
            shard_file::write_bounce(&shard_dir, &traced, &record, options, scene.atlas)
                .expect("bounce shard written");
        }
    }
    let (direct, bounce) = read_all_shards(&shard_dir, &limits);
    assert_eq!(direct.len() as u32, shards);
    let merged = shard::merge(&scene, options, direct, bounce).expect("merged");
    assert_saved_is_the_bake(
        &merged,
        record,
        dir.path(),
        &whole,
        &format!("{scene_file} merged from {shards} shards against the one-machine bake"),
    );
}

/// `merged`, saved into `dir/merged.bake`, is the same bake directory as `whole`.
pub(crate) fn assert_saved_is_the_bake(
    merged: &Bake,
    record: SceneRecord,
    dir: &Path,
    whole: &Path,
    what: &str,
) {
    let merged_dir = dir.join("merged.bake");
    store::save(merged, record, &merged_dir).expect("saved");
    assert_same_bake(whole, &merged_dir, what);
}

#[test]
fn cornell_merged_from_one_two_or_three_shards_is_the_one_machine_bake() {
    let options = BakeOptions {
        bounces: 3,
        ..fast_options()
    };
    for shards in 1..=3 {
        assert_merge_is_the_bake("scenes/cornell.gltf", &options, 128, shards);
    }
}

#[test]
fn gallery_merged_from_one_two_or_three_shards_is_the_one_machine_bake() {
    let options = BakeOptions {
        bounces: 2,
        ..fast_options()
    };
    for shards in 1..=3 {
        assert_merge_is_the_bake("scenes/gallery.gltf", &options, 128, shards);
    }
    let direct_only = BakeOptions {
        bounces: 0,
        ..fast_options()
    };
    assert_merge_is_the_bake("scenes/gallery.gltf", &direct_only, 128, 2);
}

/// `relight` with the scene options every command below shares.
fn relight(args: &[&str]) -> std::process::Output {
    run_relight(args)
}

pub(crate) fn stderr(output: &std::process::Output) -> String {
    String::from_utf8_lossy(&output.stderr).to_string()
}

/// Runs stage `stage` of shard `spec` of cornell at 64² into `dir` with `extra` options.
pub(crate) fn stage(
    scene: &str,
    dir: &Path,
    spec: &str,
    stage: &str,
    extra: &[&str],
) -> std::process::Output {
    let scene = repo_path(scene);
    let scene = scene.to_string_lossy();
    let dir = dir.to_string_lossy();
    let mut args = vec![
        "bake",
        &scene,
        "-o",
        &dir,
        "--shard",
        spec,
        "--stage",
        stage,
        "--atlas-size",
        "64",
        "--subsamples",
        "2",
        "--area-samples",
        "4",
        "--indirect-samples",
        "16",
    ];
    args.extend_from_slice(extra);
    relight(&args)
}

pub(crate) fn merge(dirs: &[&Path], output: &Path) -> std::process::Output {
    let mut args: Vec<String> = vec!["merge".into()];
    args.extend(dirs.iter().map(|d| d.to_string_lossy().to_string()));
    args.extend(["-o".into(), output.to_string_lossy().to_string()]);
    run_relight(&args)
}

#[test]
fn the_command_line_merges_a_sharded_bake_and_refuses_a_bad_set_by_name() {
    let dir = temp_dir();
    let shards: PathBuf = dir.path().join("shards");
    let output = dir.path().join("merged.bake");
    stage_cornell_in_shards_and_merge(&shards, &output);
    assert_the_one_machine_bake_is_the_merge(dir.path(), &output);
    refuse_a_doubled_missing_or_damaged_shard(dir.path(), &shards);
    refuse_other_bakes_junk_and_a_bad_spec(dir.path(), &shards);
    refuse_another_layout_and_an_old_shard_format(dir.path(), &shards);
}

/// Cornell staged as two direct and three bounce shards on the command line (the bounce
/// stage refused before the direct one, a merge refused before the bounce one), and merged
/// into `output`.
fn stage_cornell_in_shards_and_merge(shards: &Path, output: &Path) {
    let cornell = "scenes/cornell.gltf";
    // The bounce stage needs the direct shards first.
    assert_stage_refused(cornell, shards, "0/2", "bounce", "no direct shards");
    for spec in ["0/2", "1/2"] {
        let out = stage(cornell, shards, spec, "direct", &[]);
        assert!(out.status.success(), "{}", stderr(&out));
        // Not a terminal: the progress comes as lines with the stage and the time left.
        assert!(
            stderr(&out).contains("bake: direct light") && stderr(&out).contains("done"),
            "{}",
            stderr(&out)
        );
    }
    // Direct shards alone, with bounces on: the bounce stage is missing.
    let without_bounce = merge(&[shards], output);
    assert!(!without_bounce.status.success());
    assert!(
        stderr(&without_bounce).contains("no bounce shard"),
        "{}",
        stderr(&without_bounce)
    );
    assert!(!output.exists(), "a failed merge left {}", output.display());
    for spec in ["0/3", "1/3", "2/3"] {
        let out = stage(cornell, shards, spec, "bounce", &[]);
        assert!(out.status.success(), "{}", stderr(&out));
    }
    let merged = merge(&[shards], output);
    assert!(merged.status.success(), "{}", stderr(&merged));
}

/// The one-machine bake of the same scene and options is the same bytes as the merge.
fn assert_the_one_machine_bake_is_the_merge(dir: &Path, output: &Path) {
    let whole = dir.join("whole.bake");
    bake_cornell_as_staged(&whole);
    assert_same_bake(&whole, output, "merged on the command line");
}

/// The one-machine bake of cornell with the options the stages of these tests run with
/// (`stage`), into `whole`.
pub(crate) fn bake_cornell_as_staged(whole: &Path) {
    let scene = repo_path("scenes/cornell.gltf");
    let baked = relight(&[
        "bake",
        &scene.to_string_lossy(),
        "-o",
        &whole.to_string_lossy(),
        "--atlas-size",
        "64",
        "--subsamples",
        "2",
        "--area-samples",
        "4",
        "--indirect-samples",
        "16",
    ]);
    assert!(baked.status.success(), "{}", stderr(&baked));
}

/// Stage `name` of shard `spec` of `scene_file` into `dir` fails, saying `cause`.
pub(crate) fn assert_stage_refused(
    scene_file: &str,
    dir: &Path,
    spec: &str,
    name: &str,
    cause: &str,
) {
    let out = stage(scene_file, dir, spec, name, &[]);
    assert!(
        !out.status.success(),
        "stage {name} {spec} with {cause} succeeded"
    );
    assert!(
        stderr(&out).contains(cause),
        "the error does not say '{cause}': {}",
        stderr(&out)
    );
}

/// A merge of `dirs` fails, saying `cause`, and leaves nothing at its output.
pub(crate) fn assert_merge_refused(dir: &Path, dirs: &[&Path], cause: &str) {
    let target = dir.join("refused.bake");
    let out = merge(dirs, &target);
    assert!(!out.status.success(), "a merge with {cause} succeeded");
    assert!(
        stderr(&out).contains(cause),
        "the error does not say '{cause}': {}",
        stderr(&out)
    );
    assert!(
        !target.exists(),
        "a refused merge left {}",
        target.display()
    );
}

/// A shard given twice, a shard missing, a truncated shard and a flipped byte: refused.
fn refuse_a_doubled_missing_or_damaged_shard(dir: &Path, shards: &Path) {
    // A shard given twice (the same file in two directories).
    let twice = dir.join("twice");
    std::fs::create_dir_all(&twice).expect("a directory");
    std::fs::copy(
        shards.join("direct-0-of-2.shard"),
        twice.join("direct-0-of-2.shard"),
    )
    .expect("copied");
    assert_merge_refused(dir, &[shards, &twice], "direct shard 0/2 was given twice");

    // A shard missing.
    let partial = dir.join("partial");
    std::fs::create_dir_all(&partial).expect("a directory");
    for name in [
        "direct-0-of-2.shard",
        "bounce-0-of-3.shard",
        "bounce-1-of-3.shard",
        "bounce-2-of-3.shard",
    ] {
        std::fs::copy(shards.join(name), partial.join(name)).expect("copied");
    }
    assert_merge_refused(dir, &[&partial], "direct shard 1/2 missing");

    // A truncated shard.
    let truncated = dir.join("truncated");
    std::fs::create_dir_all(&truncated).expect("a directory");
    for entry in std::fs::read_dir(shards).expect("listed") {
        let path = entry.expect("an entry").path();
        std::fs::copy(&path, truncated.join(path.file_name().expect("a name"))).expect("copied");
    }
    let cut = truncated.join("bounce-1-of-3.shard");
    let bytes = std::fs::read(&cut).expect("read");
    std::fs::write(&cut, &bytes[..bytes.len() - 100]).expect("written");
    assert_merge_refused(dir, &[&truncated], "truncated");
    // A flipped byte in a section.
    let mut flipped = bytes.clone();
    let at = flipped.len() - 10;
    flipped[at] ^= 0x55;
    std::fs::write(&cut, &flipped).expect("written");
    assert_merge_refused(dir, &[&truncated], "checksum");
}

/// Shards of other options or of another scene, a file that is no shard, and a bad spec:
/// refused.
fn refuse_other_bakes_junk_and_a_bad_spec(dir: &Path, shards: &Path) {
    let cornell = "scenes/cornell.gltf";
    // Other options, and another scene.
    let other_options = dir.join("other_options");
    let out = stage(cornell, &other_options, "1/2", "direct", &["--seed", "7"]);
    assert!(out.status.success(), "{}", stderr(&out));
    std::fs::copy(
        shards.join("direct-0-of-2.shard"),
        other_options.join("direct-0-of-2.shard"),
    )
    .expect("copied");
    assert_merge_refused(dir, &[&other_options], "different bakes");
    let other_scene = dir.join("other_scene");
    let out = stage("scenes/gallery.gltf", &other_scene, "1/2", "direct", &[]);
    assert!(out.status.success(), "{}", stderr(&out));
    std::fs::copy(
        shards.join("direct-0-of-2.shard"),
        other_scene.join("direct-0-of-2.shard"),
    )
    .expect("copied");
    assert_merge_refused(dir, &[&other_scene], "different bakes");

    // Not a shard at all, and a bad spec.
    let junk = dir.join("junk");
    std::fs::create_dir_all(&junk).expect("a directory");
    std::fs::write(junk.join("direct-0-of-1.shard"), b"not a shard").expect("written");
    assert_merge_refused(dir, &[&junk], "not a whole relight shard file");
    let bad_spec = stage(cornell, shards, "2/2", "direct", &[]);
    assert!(!bad_spec.status.success());
    assert!(
        stderr(&bad_spec).contains("index must be below the count"),
        "{}",
        stderr(&bad_spec)
    );
}

/// A copy of the shard files in `shards` in a new directory `dir/name`.
pub(crate) fn copy_shards(dir: &Path, shards: &Path, name: &str) -> PathBuf {
    let copy = dir.join(name);
    std::fs::create_dir_all(&copy).expect("a directory");
    for entry in std::fs::read_dir(shards).expect("listed") {
        let path = entry.expect("an entry").path();
        std::fs::copy(&path, copy.join(path.file_name().expect("a name"))).expect("copied");
    }
    copy
}

/// A bounce shard whose cell layout differs from the others' (one texel moved to another
/// cell, the file otherwise whole and checksummed), and a shard file of the old format
/// (version 1, before bounce shards carried their layout): refused, by name.
fn refuse_another_layout_and_an_old_shard_format(dir: &Path, shards: &Path) {
    let other_layout = copy_shards(dir, shards, "other_layout");
    let path = other_layout.join("bounce-1-of-3.shard");
    let file = ShardFile::open(&path).expect("opens");
    let header = file.header.clone();
    let overrides: SceneOverrides =
        serde_json::from_value(header.scene.overrides.clone()).expect("overrides");
    let scene = load_scene(Path::new(&header.scene.path), &overrides).expect("loads");
    let mut traced = file.read_bounce(&ShardLimits::of(&scene)).expect("reads");
    let ShardLayout::Whole { field, digest } = &mut traced.layout else {
        panic!("opened whole, the layout is not");
    };
    let front = (field.cell_count() - field.back_of.len()) as u32;
    let texel = field
        .texel_cell
        .iter()
        .position(|&c| c < front)
        .expect("a covered texel");
    field.texel_cell[texel] = (field.texel_cell[texel] + 1) % front;
    *digest = None;
    std::fs::remove_file(&path).expect("removed");
    shard_file::write_bounce(
        &other_layout,
        &traced,
        &header.scene,
        &header.options,
        header.atlas,
    )
    .expect("written");
    assert_merge_refused(
        dir,
        &[&other_layout],
        "bounce shard 1/3 traced another cell layout than bounce shard 0/3",
    );

    // The old format: the header without `shard_version`.
    let old_format = copy_shards(dir, shards, "old_format");
    let path = old_format.join("direct-1-of-2.shard");
    let bytes = std::fs::read(&path).expect("read");
    let magic = b"relight-shard\n".len();
    let length = u32::from_le_bytes(bytes[magic..magic + 4].try_into().expect("4 bytes")) as usize;
    let mut json: serde_json::Value =
        serde_json::from_slice(&bytes[magic + 4..magic + 4 + length]).expect("a header");
    json.as_object_mut()
        .expect("an object")
        .remove("shard_version")
        .expect("a shard version");
    let json = serde_json::to_vec(&json).expect("written");
    let mut old = bytes[..magic].to_vec();
    old.extend_from_slice(&(json.len() as u32).to_le_bytes());
    old.extend_from_slice(&json);
    old.extend_from_slice(&bytes[magic + 4 + length..]);
    std::fs::write(&path, old).expect("written");
    assert_merge_refused(
        dir,
        &[&old_format],
        "shard file format version 1 is not supported",
    );
}

#[test]
fn the_unshadowed_light_summed_in_the_direct_pass_is_the_cut_criterions_own() {
    // The bake sums the cut criterion on its way through the tiles; `rebake` (and anything
    // that needs the cells without the terms) computes it apart: the same bits, or rebake's
    // cells would not be the bake's.
    for scene_file in ["scenes/cornell.gltf", "scenes/gallery.gltf"] {
        let scene = load_scene(&repo_path(scene_file), &overrides(64, 16)).expect("loads");
        let options = fast_options();
        let plan = Plan::new(&scene, &options);
        let lighting = plan.lighting();
        let tiles: Vec<u32> = (0..scene.atlas.tile_count() as u32).collect();
        let traced = plan.trace_tiles(&lighting, &tiles, &|_| {});
        let summed = relight_core::bake::direct_tiles::unshadowed_map(scene.atlas, &traced);
        let apart =
            relight_core::bake::cell_split::unshadowed_luminance(&scene, &plan.texels, &lighting);
        assert!(summed.iter().any(|&v| v > 0.0), "{scene_file}: no light");
        assert_eq!(
            summed.iter().map(|v| v.to_bits()).collect::<Vec<_>>(),
            apart.iter().map(|v| v.to_bits()).collect::<Vec<_>>(),
            "{scene_file}"
        );
    }
}

/// A tracer of our own behind the bake's interface: the BVHs, counting the batches.
struct CountingTracer {
    inner: relight_core::bake::tracer::SceneTracer,
    shadow_batches: Arc<AtomicU64>,
    bounce_rays: Arc<AtomicU64>,
}

impl relight_core::bake::ray_tracer::Tracer for CountingTracer {
    fn shadow_batch(
        &self,
        batch: &[relight_core::bake::ray_tracer::ShadowRay],
        visit: &mut dyn FnMut(usize, &[u32]),
    ) {
        self.shadow_batches.fetch_add(1, Ordering::Relaxed);
        self.inner.shadow_batch(batch, visit)
    }

    fn bounce_batch(
        &self,
        rays: &[obvhs::ray::Ray],
        visit: &mut relight_core::bake::ray_tracer::BounceVisit,
    ) {
        self.bounce_rays
            .fetch_add(rays.len() as u64, Ordering::Relaxed);
        self.inner.bounce_batch(rays, visit)
    }

    fn any_blocked(&self, ray: obvhs::ray::Ray) -> bool {
        relight_core::bake::ray_tracer::Tracer::any_blocked(&self.inner, ray)
    }
}

#[test]
fn every_ray_of_a_bake_goes_through_the_tracer_interface() {
    let scene = load_scene(&repo_path("scenes/cornell.gltf"), &overrides(64, 16)).expect("loads");
    let options = BakeOptions {
        bounces: 2,
        ..fast_options()
    };
    let (shadow_batches, bounce_rays) = (Arc::new(AtomicU64::new(0)), Arc::new(AtomicU64::new(0)));
    let tracer = CountingTracer {
        inner: relight_core::bake::tracer::SceneTracer::new(&scene),
        shadow_batches: shadow_batches.clone(),
        bounce_rays: bounce_rays.clone(),
    };
    let plan = Plan::with_tracer(&scene, &options, Box::new(tracer));
    let lighting = plan.lighting();
    let tiles: Vec<u32> = (0..scene.atlas.tile_count() as u32).collect();
    let traced = plan.trace_tiles(&lighting, &tiles, &|_| {});
    let layout = plan.layout(
        &lighting,
        &relight_core::bake::direct_tiles::unshadowed_map(scene.atlas, &traced),
    );
    let cells: Vec<u32> = (0..layout.field.cell_count() as u32).collect();
    let probe_rays = layout.probe_rays;
    assert!(
        probe_rays > 0,
        "the gather probe traces through the interface too"
    );
    let cell_outputs = plan.trace_cells(&layout, &cells, 1, &|_| {});
    let through_ours = plan.assemble(traced, Some((layout.field, cell_outputs)));
    let whole = bake::bake(&scene, &options, &|_| {});
    assert!(
        through_ours == whole,
        "the bake through another tracer differs"
    );
    assert!(shadow_batches.load(Ordering::Relaxed) > 0);
    assert_eq!(
        bounce_rays.load(Ordering::Relaxed),
        whole.report.bounce_rays + probe_rays,
        "every bounce ray and every probe ray went through bounce_batch"
    );
}

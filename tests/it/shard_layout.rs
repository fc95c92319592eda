//! A sharded bake with the cells laid out once (`relight bake --stage layout`,
//! `bake::shard::lay_out`, `store::layout_file`) and shared by every bounce shard: the layout
//! rebuilt from its cells traces exactly what the built one does; merged, the bake is the
//! one-machine bake byte for byte for N = 1, 2, 3 on cornell and gallery; bounce shards
//! record the layout's digest only; a layout file of another scene or other options, truncated
//! or damaged, or one the bounce shards did not trace, is refused by name, with nothing left
//! at the output path; a bounce stage without a layout file still lays the cells out itself.

use std::path::Path;

use relight_core::bake::shard::{self, ShardSpec, SharedLayout};
use relight_core::bake::{self, BakeOptions, Plan};
use relight_core::scene::load_scene;
use relight_core::store::layout_file::{self, LayoutFile, LAYOUT_FILE_NAME};
use relight_core::store::reuse::scene_record;
use relight_core::store::shard_file::{self, ShardFile, ShardLimits};

use crate::shard::{
    assert_merge_refused, assert_saved_is_the_bake, assert_stage_refused, bake_cornell_as_staged,
    bake_whole_and_trace_direct, copy_shards, merge, overrides, read_all_shards, stage, stderr,
};
use crate::support::{assert_same_bake, fast_options, repo_path, temp_dir};

#[test]
fn a_layout_rebuilt_from_its_cells_traces_what_the_built_one_does() {
    for (scene_file, atlas) in [("scenes/cornell.gltf", 64), ("scenes/gallery.gltf", 128)] {
        let scene = load_scene(&repo_path(scene_file), &overrides(atlas, 16)).expect("loads");
        let options = BakeOptions {
            bounces: 2,
            ..fast_options()
        };
        let plan = Plan::new(&scene, &options);
        let lighting = plan.lighting();
        let tiles: Vec<u32> = (0..scene.atlas.tile_count() as u32).collect();
        let traced = plan.trace_tiles(&lighting, &tiles, &|_| {});
        let unshadowed = bake::direct_tiles::unshadowed_map(scene.atlas, &traced);
        let built = plan.layout(&lighting, &unshadowed);
        let cells: Vec<u32> = (0..built.field.cell_count() as u32).collect();
        let from_built = plan.trace_cells(&built, &cells, 1, &|_| {});
        let rebuilt = plan.layout_from_field(&lighting, built.field.clone(), built.probe_rays);
        let from_rebuilt = plan.trace_cells(&rebuilt, &cells, 1, &|_| {});
        assert!(
            !built.field.back_of.is_empty() || scene_file.contains("cornell"),
            "{scene_file}: gallery has back cells to rebuild"
        );
        assert_eq!(rebuilt.probe_rays, built.probe_rays, "{scene_file}");
        assert!(
            from_rebuilt == from_built,
            "{scene_file}: the rebuilt layout traces other cell outputs"
        );
        // And the bake assembled from either is the one-machine bake.
        let whole = bake::bake(&scene, &options, &|_| {});
        let assembled = plan.assemble(traced, Some((rebuilt.field.clone(), from_rebuilt)));
        assert!(assembled == whole, "{scene_file}: the bake differs");
    }
}

/// Bakes `scene_file` on one machine and as `shards` direct shards, the layout stage and
/// `shards` bounce shards with its cells, all through their files, merges them with the
/// layout file, and asserts the two bake directories are equal and the bounce shards carry
/// the layout's digest only.
fn assert_merge_with_the_layout_stage_is_the_bake(
    scene_file: &str,
    options: &BakeOptions,
    atlas: u32,
    shards: u32,
) {
    let path = repo_path(scene_file);
    let overrides = overrides(atlas, 16);
    let scene = load_scene(&path, &overrides).expect("the scene loads");
    let record = scene_record(&path, &scene, &overrides);
    let dir = temp_dir();
    let plan = Plan::new(&scene, options);
    let spec = |index| ShardSpec::new(index, shards).expect("a shard");
    let (whole, shard_dir) = bake_whole_and_trace_direct(&plan, &record, shards, dir.path());
    let limits = ShardLimits::of(&scene);
    // Stage layout: the direct shards' light, the cells laid out once, written.
    let light: Vec<_> = shard_file::shard_paths(std::slice::from_ref(&shard_dir))
        .expect("listed")
        .iter()
        .map(|p| ShardFile::open_light(p).and_then(|f| f.read_light(&limits)))
        .collect::<Result<_, _>>()
        .expect("the light reads back");
    let unshadowed = shard::unshadowed_light(&plan, &light).expect("a complete set");
    let laid_out = shard::lay_out(&plan, &unshadowed).expect("laid out");
    layout_file::write(&shard_dir, &laid_out, &record, options, scene.atlas).expect("written");
    // Stage bounce, every shard from the layout file.
    let layout_path = shard_dir.join(LAYOUT_FILE_NAME);
    for index in 0..shards {
        let file = LayoutFile::open(&layout_path).expect("opens");
        file.check_of(&record, options, scene.atlas)
            .expect("of this bake");
        let shared = file.read(&limits).expect("reads");
        assert!(shared == laid_out, "the layout file reads back other cells");
        let traced =
            shard::trace_bounce_shared(&plan, spec(index), shared, &|_| {}).expect("traced");
        let written = shard_file::write_bounce(&shard_dir, &traced, &record, options, scene.atlas)
            .expect("bounce shard written");
        let header = ShardFile::open_header(&written).expect("opens").header;
        let sections: Vec<&str> = header.sections.iter().map(|s| s.name.as_str()).collect();
        assert_eq!(sections, ["cells", "layout_digest"], "{scene_file}");
    }
    let (direct, bounce) = read_all_shards(&shard_dir, &limits);
    assert_eq!(bounce.len() as u32, shards);
    let shared = LayoutFile::open(&layout_path)
        .and_then(|f| f.read(&limits))
        .expect("reads");
    let merged = shard::MergePlan::new(&scene, options)
        .merge_with(direct.clone(), bounce.clone(), Some(shared))
        .expect("merged");
    assert_saved_is_the_bake(
        &merged,
        record,
        dir.path(),
        &whole,
        &format!("{scene_file} merged from {shards} shards and a layout file against the one-machine bake"),
    );
    // Without the layout file, shards that carry only its digest cannot be merged.
    let refused = shard::merge(&scene, options, direct, bounce);
    assert!(
        refused.is_err_and(|e| e.to_string().contains("no layout file")),
        "{scene_file}: merged without the layout"
    );
}

#[test]
fn cornell_and_gallery_merged_with_the_layout_stage_are_the_one_machine_bake() {
    for shards in 1..=3 {
        let cornell = BakeOptions {
            bounces: 3,
            ..fast_options()
        };
        assert_merge_with_the_layout_stage_is_the_bake(
            "scenes/cornell.gltf",
            &cornell,
            128,
            shards,
        );
        let gallery = BakeOptions {
            bounces: 2,
            ..fast_options()
        };
        assert_merge_with_the_layout_stage_is_the_bake(
            "scenes/gallery.gltf",
            &gallery,
            128,
            shards,
        );
    }
}

#[test]
fn the_layout_stage_refuses_a_bake_without_bounced_light() {
    let scene = load_scene(&repo_path("scenes/cornell.gltf"), &overrides(64, 16)).expect("loads");
    let options = BakeOptions {
        bounces: 0,
        ..fast_options()
    };
    let plan = Plan::new(&scene, &options);
    let unshadowed = vec![0.0; scene.atlas.texel_count()];
    assert!(shard::lay_out(&plan, &unshadowed).is_err_and(|e| e.to_string().contains("bounces 0")));
    let dir = temp_dir();
    let out = stage(
        "scenes/cornell.gltf",
        dir.path(),
        "0/1",
        "layout",
        &["--bounces", "0"],
    );
    assert!(!out.status.success());
    assert!(
        stderr(&out).contains("no bounced light"),
        "{}",
        stderr(&out)
    );
}

const CORNELL: &str = "scenes/cornell.gltf";

/// Runs `relight` stage `name` of `spec` of `scene` into `dir` and asserts it succeeded;
/// answers its standard output.
fn staged(scene: &str, dir: &Path, spec: &str, name: &str, extra: &[&str]) -> String {
    let out = stage(scene, dir, spec, name, extra);
    assert!(out.status.success(), "{}", stderr(&out));
    String::from_utf8_lossy(&out.stdout).to_string()
}

#[test]
fn the_command_line_lays_the_cells_out_once_and_refuses_a_bad_layout_file() {
    let dir = temp_dir();
    let shards = dir.path().join("shards");
    // The layout stage needs the direct shards first.
    assert_stage_refused(CORNELL, &shards, "0/1", "layout", "no direct shards");
    for spec in ["0/2", "1/2"] {
        staged(CORNELL, &shards, spec, "direct", &[]);
    }
    // Bounce shards traced before the layout stage lay the cells out themselves (and carry
    // them whole), as without a layout stage: kept apart for later.
    let before = copy_shards(dir.path(), &shards, "before_layout");
    for spec in ["0/2", "1/2"] {
        let said = staged(CORNELL, &before, spec, "bounce", &[]);
        assert!(said.contains("laid out here"), "{said}");
    }
    let said = staged(CORNELL, &shards, "0/3", "layout", &[]);
    assert!(said.contains("laid out the cells (stage layout)"), "{said}");
    for spec in ["0/3", "1/3", "2/3"] {
        let said = staged(CORNELL, &shards, spec, "bounce", &[]);
        assert!(said.contains("laid out in cells.layout"), "{said}");
    }
    let output = dir.path().join("merged.bake");
    let merged = merge(&[&shards], &output);
    assert!(merged.status.success(), "{}", stderr(&merged));
    let whole = dir.path().join("whole.bake");
    bake_cornell_as_staged(&whole);
    assert_same_bake(
        &whole,
        &output,
        "merged with the layout stage on the command line",
    );
    // Bounce shards that carry their layout whole merge with a layout file beside them too.
    std::fs::copy(shards.join(LAYOUT_FILE_NAME), before.join(LAYOUT_FILE_NAME)).expect("copied");
    let mixed = dir.path().join("mixed.bake");
    let merged = merge(&[&before], &mixed);
    assert!(merged.status.success(), "{}", stderr(&merged));
    assert_same_bake(
        &whole,
        &mixed,
        "whole-layout bounce shards merged with a layout file",
    );

    // A shard file of the previous format (version 2: bounce shards carried their layout
    // always) still reads.
    let version_2 = copy_shards(dir.path(), &shards, "version_2");
    set_shard_version(&version_2.join("direct-1-of-2.shard"), 2);
    let from_2 = dir.path().join("from_2.bake");
    let merged = merge(&[&version_2], &from_2);
    assert!(merged.status.success(), "{}", stderr(&merged));
    assert_same_bake(&whole, &from_2, "merged with a version 2 shard file");

    refuse_a_layout_file_of_another_bake(dir.path(), &shards);
    refuse_a_damaged_layout_file(dir.path(), &shards);
    refuse_a_layout_the_shards_did_not_trace(dir.path(), &shards);
}

/// Rewrites the header of the shard file at `path` to say shard format `version`.
fn set_shard_version(path: &Path, version: u32) {
    let bytes = std::fs::read(path).expect("read");
    let magic = b"relight-shard\n".len();
    let length = u32::from_le_bytes(bytes[magic..magic + 4].try_into().expect("4 bytes")) as usize;
    let mut json: serde_json::Value =
        serde_json::from_slice(&bytes[magic + 4..magic + 4 + length]).expect("a header");
    json["shard_version"] = version.into();
    let json = serde_json::to_vec(&json).expect("written");
    let mut edited = bytes[..magic].to_vec();
    edited.extend_from_slice(&(json.len() as u32).to_le_bytes());
    edited.extend_from_slice(&json);
    edited.extend_from_slice(&bytes[magic + 4 + length..]);
    std::fs::write(path, edited).expect("written");
}

/// A bounce stage into `dir` fails, saying `cause`.
fn assert_bounce_refused(dir: &Path, cause: &str) {
    assert_stage_refused(CORNELL, dir, "0/3", "bounce", cause);
}

/// `shards` (cornell) with the layout file of gallery, and with cornell's of other options:
/// refused by the merge and by the bounce stage, naming the file and what differs.
fn refuse_a_layout_file_of_another_bake(dir: &Path, shards: &Path) {
    for (name, scene, extra, differs) in [
        (
            "other_scene",
            "scenes/gallery.gltf",
            &[][..],
            "another scene",
        ),
        (
            "other_options",
            CORNELL,
            &["--seed", "7"][..],
            "other bake options",
        ),
    ] {
        let other = dir.join(format!("{name}_layout"));
        staged(scene, &other, "0/1", "direct", extra);
        staged(scene, &other, "0/1", "layout", extra);
        let copy = copy_shards(dir, shards, name);
        std::fs::copy(other.join(LAYOUT_FILE_NAME), copy.join(LAYOUT_FILE_NAME)).expect("copied");
        let cause = format!("it is the cell layout of another bake, laid out for {differs}");
        assert_merge_refused(dir, &[&copy], &cause);
        assert_merge_refused(dir, &[&copy], LAYOUT_FILE_NAME);
        for file in [
            "bounce-0-of-3.shard",
            "bounce-1-of-3.shard",
            "bounce-2-of-3.shard",
        ] {
            std::fs::remove_file(copy.join(file)).expect("removed");
        }
        assert_bounce_refused(&copy, &cause);
        assert!(!copy.join("bounce-0-of-3.shard").exists());
    }
}

/// A truncated layout file, one with a flipped byte, and one that is no layout file:
/// refused by the merge and by the bounce stage.
fn refuse_a_damaged_layout_file(dir: &Path, shards: &Path) {
    let bytes = std::fs::read(shards.join(LAYOUT_FILE_NAME)).expect("read");
    let mut flipped = bytes.clone();
    let at = flipped.len() - 10;
    flipped[at] ^= 0x55;
    for (name, damaged, cause) in [
        (
            "truncated_layout",
            bytes[..bytes.len() - 100].to_vec(),
            "truncated",
        ),
        ("flipped_layout", flipped, "fails its checksum"),
        (
            "junk_layout",
            b"not a layout".to_vec(),
            "not a usable cell layout file",
        ),
    ] {
        let copy = copy_shards(dir, shards, name);
        std::fs::write(copy.join(LAYOUT_FILE_NAME), damaged).expect("written");
        assert_merge_refused(dir, &[&copy], cause);
        assert_bounce_refused(&copy, cause);
    }
}

/// A layout file of this bake whose cells are not the ones the bounce shards traced (one
/// texel moved to another cell, the file otherwise whole): the merge names the first shard.
fn refuse_a_layout_the_shards_did_not_trace(dir: &Path, shards: &Path) {
    let copy = copy_shards(dir, shards, "other_cells");
    let path = copy.join(LAYOUT_FILE_NAME);
    let file = LayoutFile::open(&path).expect("opens");
    let header = file.header.clone();
    let overrides = serde_json::from_value(header.scene.overrides.clone()).expect("overrides");
    let scene = load_scene(Path::new(&header.scene.path), &overrides).expect("loads");
    let layout = file.read(&ShardLimits::of(&scene)).expect("reads");
    let mut field = layout.field;
    let front = field.front_count() as u32;
    let texel = field
        .texel_cell
        .iter()
        .position(|&c| c < front)
        .expect("a covered texel");
    field.texel_cell[texel] = (field.texel_cell[texel] + 1) % front;
    let moved = SharedLayout::new(field, layout.probe_rays);
    layout_file::write(&copy, &moved, &header.scene, &header.options, header.atlas)
        .expect("written");
    assert_merge_refused(
        dir,
        &[&copy],
        "bounce shard 0/3 traced another cell layout than the layout file",
    );
}

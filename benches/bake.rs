//! Bake and compose throughput on `gallery` (criterion).
//!
//! - `bake/gallery_512`: shadow rays per second (criterion's throughput) at a 512² atlas;
//!   texels per second are printed beside it.
//! - `toggleables/*`: the same bake with all 26 objects toggleable against none toggleable
//!   (the poster's approach would need 27 bakes; ours one, at a small premium).
//! - `area_light/cornell_256_area{4,16,64}`: cornell's direct light at 256² (its emissive
//!   ceiling panel sampled by solid angle, plus its lamp and spot) per area-sample count.
//! - `compose/atlas_1024`: whole-atlas compose of the default 1024² bake in GB/s of term data
//!   read, beside `compose/memcpy_same_bytes`, a plain copy of as many bytes.
//!
//! Run: `cargo bench --bench bake`.

use std::hint::black_box;
use std::path::Path;
use std::time::Duration;

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use relight_core::bake::{self, BakeOptions};
use relight_core::cache::{term_weights, Model, TileIndex};
use relight_core::compose;
use relight_core::scene::{load_scene, SceneOverrides};
use relight_core::state::LightingState;

fn gallery_path() -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/gallery.gltf")
}

/// Settings for groups whose one iteration is a whole bake (seconds).
fn slow(group: &mut criterion::BenchmarkGroup<'_, criterion::measurement::WallTime>) {
    group
        .sample_size(10)
        .measurement_time(Duration::from_secs(20))
        .warm_up_time(Duration::from_secs(2));
}

fn bake_throughput(c: &mut Criterion) {
    let options = BakeOptions::default();
    let mut group = c.benchmark_group("bake");
    slow(&mut group);
    let overrides = SceneOverrides {
        atlas_size: Some(512),
        ..Default::default()
    };
    let scene = load_scene(&gallery_path(), &overrides).expect("gallery loads");
    let probe = bake::bake(&scene, &options, &|_| {});
    let texels = probe.report.covered_texels + probe.report.dilated_texels;
    println!(
        "gallery 512²: {} shadow rays, {texels} lit texels per bake",
        probe.report.shadow_rays
    );
    group.throughput(Throughput::Elements(probe.report.shadow_rays));
    group.bench_function("gallery_512_rays", |b| {
        b.iter(|| black_box(bake::bake(&scene, &options, &|_| {})))
    });
    group.throughput(Throughput::Elements(texels));
    group.bench_function("gallery_512_texels", |b| {
        b.iter(|| black_box(bake::bake(&scene, &options, &|_| {})))
    });
    group.finish();

    let mut group = c.benchmark_group("toggleables");
    slow(&mut group);
    let none = SceneOverrides {
        atlas_size: Some(512),
        toggleable: Some(Vec::new()),
        ..Default::default()
    };
    let static_scene = load_scene(&gallery_path(), &none).expect("gallery loads");
    println!(
        "toggleable objects: {} (all) vs {} (none)",
        scene.objects.len(),
        static_scene.objects.len()
    );
    group.bench_function("all_toggleable", |b| {
        b.iter(|| black_box(bake::bake(&scene, &options, &|_| {})))
    });
    group.bench_function("none_toggleable", |b| {
        b.iter(|| black_box(bake::bake(&static_scene, &options, &|_| {})))
    });
    group.finish();
}

fn area_light_cost(c: &mut Criterion) {
    let cornell = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/cornell.gltf");
    let overrides = SceneOverrides {
        atlas_size: Some(256),
        tile_size: Some(32),
        ..Default::default()
    };
    let scene = load_scene(&cornell, &overrides).expect("cornell loads");
    let mut group = c.benchmark_group("area_light");
    group.sample_size(10);
    for samples in [4u32, 16, 64] {
        let options = BakeOptions {
            area_samples: samples,
            bounces: 0,
            ..BakeOptions::default()
        };
        group.bench_function(format!("cornell_256_area{samples}"), |b| {
            b.iter(|| black_box(bake::bake(&scene, &options, &|_| {})))
        });
    }
    group.finish();
}

fn compose_throughput(c: &mut Criterion) {
    let scene = load_scene(&gallery_path(), &SceneOverrides::default()).expect("gallery loads");
    let baked = bake::bake(&scene, &BakeOptions::default(), &|_| {});
    let index = TileIndex::new(&baked);
    let state = LightingState::initial(baked.lights.len(), baked.objects.len());
    let weights = term_weights(&baked, &state, Model::Exact);
    let bytes = index.term_bytes(&baked);
    println!(
        "gallery 1024²: {} terms, {:.1} MB of term data read per whole-atlas compose",
        baked.terms.len(),
        bytes as f64 / 1e6
    );
    let mut group = c.benchmark_group("compose");
    group.sample_size(20);
    group.throughput(Throughput::Bytes(bytes));
    group.bench_function("atlas_1024", |b| {
        b.iter(|| {
            black_box(compose::compose_atlas(
                &baked,
                &index,
                &weights,
                &state.visible,
            ))
        })
    });
    let source = vec![1u8; bytes as usize];
    let mut target = vec![0u8; bytes as usize];
    group.bench_function("memcpy_same_bytes", |b| {
        b.iter(|| {
            target.copy_from_slice(black_box(&source));
            black_box(&target);
        })
    });
    group.throughput(Throughput::Elements(baked.atlas.texel_count() as u64));
    group.bench_function("atlas_1024_texels", |b| {
        b.iter(|| {
            black_box(compose::compose_atlas(
                &baked,
                &index,
                &weights,
                &state.visible,
            ))
        })
    });
    group.finish();
}

criterion_group!(
    benches,
    bake_throughput,
    area_light_cost,
    compose_throughput
);
criterion_main!(benches);

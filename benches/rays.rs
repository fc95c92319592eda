//! Where the bake's rays go, and how fast (criterion).
//!
//! - `shadow_rays/SCENE/*`: the tracer's shadow-ray query on a fixed ray set, in rays per
//!   second (criterion's throughput), one thread. The rays are the bake's own: every light
//!   sample of every texel of every 8th tile (`DirectLighting::for_each_sample`, tiles and
//!   texels in the bake's order), so their order is as coherent as the bake's.
//!   - `two_walks`: the query as the bake made it before issue 13 — the static any-hit walk,
//!     then, for an unblocked ray, the all-hits walk over the toggleable BVH;
//!   - `texel_batches`: the same answers as the bake now gets them (`TexelShadows`): per texel
//!     and light, the toggleable objects whose padded boxes meet the box around the texel's
//!     segments; each ray tests only those boxes and walks the toggleable BVH only if one
//!     meets its segment;
//!   - `per_ray_boxes`: the same per ray alone (`SceneTracer::shadow_condition`, every
//!     object's box tested; with more than 6 objects, as in gallery, every ray walks), to
//!     show what the per-texel pick adds;
//!   - `static_only`: the static any-hit walk alone, the least any shadow query can cost here.
//! - `bake_texels/SCENE`: whole `bake::bake` (direct light only, both cores), lit texels per
//!   second.
//!
//! Scenes: `gallery` (512² atlas, all its lights), `cornell` (its shipped 512² atlas, panel,
//! lamp and spot) and `cornell_area` (cornell with its emissive panel only, the scene the
//! Cycles comparison bakes). 16 area samples, 2×2 sub-texel slots (the defaults).
//!
//! Run: `cargo bench --bench rays` (about seven minutes here with the machine shared).

use std::hint::black_box;
use std::path::Path;
use std::time::Duration;

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use relight_core::bake::ray_tracer::ShadowRay;
use relight_core::bake::texel_shadows::TexelShadows;
use relight_core::bake::tracer::SceneTracer;
use relight_core::bake::{self, BakeOptions, DirectLighting, TexelMap};
use relight_core::scene::{load_scene, LightKind, Scene, SceneOverrides};

/// Every `TILE_STRIDE`th tile's rays go into the set (an eighth of the bake's rays).
const TILE_STRIDE: u32 = 8;

fn scene_path(name: &str) -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("scenes")
        .join(name)
}

/// The benched scenes, by name.
fn scenes() -> Vec<(&'static str, Scene)> {
    let at_512 = SceneOverrides {
        atlas_size: Some(512),
        ..Default::default()
    };
    let gallery = load_scene(&scene_path("gallery.gltf"), &at_512).expect("gallery loads");
    let cornell = load_scene(&scene_path("cornell.gltf"), &at_512).expect("cornell loads");
    let mut cornell_area = cornell.clone();
    cornell_area
        .lights
        .retain(|light| matches!(light.kind, LightKind::Area { .. }));
    vec![
        ("gallery", gallery),
        ("cornell", cornell),
        ("cornell_area", cornell_area),
    ]
}

fn direct_only() -> BakeOptions {
    BakeOptions {
        bounces: 0,
        ..BakeOptions::default()
    }
}

/// The light samples of every `TILE_STRIDE`th tile, in the bake's order, and where each
/// texel's samples start.
struct RaySet {
    samples: Vec<ShadowRay>,
    texel_starts: Vec<usize>,
}

impl RaySet {
    fn texels(&self) -> impl Iterator<Item = &[ShadowRay]> {
        self.texel_starts
            .windows(2)
            .map(|w| &self.samples[w[0]..w[1]])
    }
}

fn bake_rays(scene: &Scene, options: &BakeOptions) -> RaySet {
    let texels = TexelMap::build(scene, options);
    let lighting = DirectLighting::new(scene, &texels, options);
    let atlas = scene.atlas;
    let mut set = RaySet {
        samples: Vec::new(),
        texel_starts: vec![0],
    };
    for tile in (0..atlas.tile_count() as u32).step_by(TILE_STRIDE as usize) {
        let (x0, y0) = atlas.tile_origin(tile);
        for y in y0..(y0 + atlas.tile_size).min(atlas.height) {
            for x in x0..(x0 + atlas.tile_size).min(atlas.width) {
                lighting.for_each_sample((y * atlas.width + x) as usize, |sample| {
                    set.samples.push(ShadowRay {
                        ray: sample.ray,
                        group: sample.light,
                    })
                });
                set.texel_starts.push(set.samples.len());
            }
        }
    }
    set
}

/// Unblocked rays and the toggleable objects they cross, summed: what each variant must agree
/// on (checked once before timing) and what keeps the optimiser from dropping the work.
type Tally = (u64, u64);

fn two_walks(tracer: &SceneTracer, set: &RaySet, objects: &mut Vec<u32>) -> Tally {
    let mut tally = (0, 0);
    for sample in &set.samples {
        if tracer.static_blocked(sample.ray) {
            continue;
        }
        tracer.toggleable_hits(sample.ray, objects);
        tally.0 += 1;
        tally.1 += objects.len() as u64;
    }
    tally
}

fn texel_batches(tracer: &SceneTracer, set: &RaySet, shadows: &mut TexelShadows) -> Tally {
    let mut tally = (0, 0);
    for texel in set.texels() {
        shadows.trace(tracer, texel, &mut |_, objects| {
            tally.0 += 1;
            tally.1 += objects.len() as u64;
        });
    }
    tally
}

fn per_ray_boxes(tracer: &SceneTracer, set: &RaySet, objects: &mut Vec<u32>) -> Tally {
    let mut tally = (0, 0);
    for sample in &set.samples {
        if tracer.shadow_condition(sample.ray, objects) {
            tally.0 += 1;
            tally.1 += objects.len() as u64;
        }
    }
    tally
}

fn static_only(tracer: &SceneTracer, set: &RaySet) -> u64 {
    set.samples
        .iter()
        .filter(|sample| !tracer.static_blocked(sample.ray))
        .count() as u64
}

fn shadow_ray_throughput(c: &mut Criterion) {
    let options = direct_only();
    let mut group = c.benchmark_group("shadow_rays");
    group
        .sample_size(10)
        .measurement_time(Duration::from_secs(8))
        .warm_up_time(Duration::from_secs(1));
    for (name, scene) in scenes() {
        let set = bake_rays(&scene, &options);
        let tracer = SceneTracer::new(&scene);
        let mut objects = Vec::new();
        let mut shadows = TexelShadows::default();
        let before = two_walks(&tracer, &set, &mut objects);
        let batched = texel_batches(&tracer, &set, &mut shadows);
        let per_ray = per_ray_boxes(&tracer, &set, &mut objects);
        assert_eq!(
            before, batched,
            "{name}: the batched query gives the same answers"
        );
        assert_eq!(
            before, per_ray,
            "{name}: the per-ray query gives the same answers"
        );
        println!(
            "{name}: {} shadow rays, {} unblocked by static geometry, {} toggleable crossings",
            set.samples.len(),
            before.0,
            before.1
        );
        group.throughput(Throughput::Elements(set.samples.len() as u64));
        group.bench_function(BenchmarkId::new(name, "two_walks"), |b| {
            b.iter(|| black_box(two_walks(&tracer, &set, &mut objects)))
        });
        group.bench_function(BenchmarkId::new(name, "texel_batches"), |b| {
            b.iter(|| black_box(texel_batches(&tracer, &set, &mut shadows)))
        });
        group.bench_function(BenchmarkId::new(name, "per_ray_boxes"), |b| {
            b.iter(|| black_box(per_ray_boxes(&tracer, &set, &mut objects)))
        });
        group.bench_function(BenchmarkId::new(name, "static_only"), |b| {
            b.iter(|| black_box(static_only(&tracer, &set)))
        });
    }
    group.finish();
}

fn bake_texel_throughput(c: &mut Criterion) {
    let options = direct_only();
    let mut group = c.benchmark_group("bake_texels");
    group
        .sample_size(10)
        .measurement_time(Duration::from_secs(15))
        .warm_up_time(Duration::from_secs(2));
    for (name, scene) in scenes() {
        if name == "cornell" {
            continue;
        }
        let probe = bake::bake(&scene, &options, &|_| {});
        let texels = probe.report.covered_texels + probe.report.dilated_texels;
        println!(
            "{name}: {texels} lit texels, {} shadow rays per bake",
            probe.report.shadow_rays
        );
        group.throughput(Throughput::Elements(texels));
        group.bench_function(name, |b| {
            b.iter(|| black_box(bake::bake(&scene, &options, &|_| {})))
        });
    }
    group.finish();
}

criterion_group!(benches, shadow_ray_throughput, bake_texel_throughput);
criterion_main!(benches);

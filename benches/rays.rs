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
//!
//! **The same rays for another tracer.** With `RELIGHT_DUMP_RAYS=DIR` set, every scene's ray
//! set and geometry are written to `DIR/SCENE/` before timing (`RELIGHT_DUMP_RAYS=DIR cargo
//! bench --bench rays -- --test shadow_rays` writes them and times nothing), as `.npy` arrays
//! (format 1.0, little-endian, C order; `numpy.load` reads them):
//! - `rays.npy`, f32 (N, 8): origin xyz, direction xyz (unit), tmin, tmax; the segment is
//!   t ∈ [tmin, tmax] (tmin is 0 for every bake ray), in the set's order;
//! - `static_triangles.npy`, f32 (T, 9): the corners (xyz × 3) of every triangle the static
//!   walk tests (`SceneTracer::static_triangles`: finite, non-degenerate, not toggleable);
//! - `toggleable_triangles.npy`, f32 (K, 9), and `toggleable_objects.npy`, u32 (K): the
//!   toggleable objects' triangles and each one's object;
//! - `static_blocked.npy`, u8 (N): 1 where static geometry blocks the ray (`static_only`'s
//!   answer); `any_blocked.npy`, u8 (N): 1 where any geometry, toggleable included, does
//!   (`SceneTracer::any_blocked`).
//!
//! `benches/rays/embree.py` (Python, embreex) and `benches/rays/embree_occluded.c` (Embree's
//! C API) trace them with Embree, for issue 23's comparison. No scene here has alpha-tested
//! triangles; a dump of one that had would be refused (another tracer would not see its
//! cut-outs).

use std::fs::File;
use std::hint::black_box;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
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

/// Writes a `.npy` file (format 1.0): `descr` the numpy type (`<f4`, `<u4`, `|u1`), `shape`
/// the array's, `data` its elements' little-endian bytes in C order.
fn write_npy(path: &Path, descr: &str, shape: &[usize], data: &[u8]) -> std::io::Result<()> {
    let dims: Vec<String> = shape.iter().map(|d| d.to_string()).collect();
    let shape = match dims.as_slice() {
        [one] => format!("({one},)"),
        _ => format!("({})", dims.join(", ")),
    };
    let mut header = format!("{{'descr': '{descr}', 'fortran_order': False, 'shape': {shape}, }}");
    // Magic (6 bytes), version (2), header length (2), header and its '\n': a multiple of 64.
    let unpadded = 10 + header.len() + 1;
    header.extend(std::iter::repeat_n(' ', (64 - unpadded % 64) % 64));
    header.push('\n');
    let length = u16::try_from(header.len()).map_err(std::io::Error::other)?;
    let mut file = BufWriter::new(File::create(path)?);
    file.write_all(b"\x93NUMPY\x01\x00")?;
    file.write_all(&length.to_le_bytes())?;
    file.write_all(header.as_bytes())?;
    file.write_all(data)?;
    file.flush()
}

/// `values` as a little-endian f32 `.npy` array with `columns` columns.
fn write_f32s(path: &Path, columns: usize, values: &[f32]) -> std::io::Result<()> {
    let bytes: Vec<u8> = values.iter().flat_map(|v| v.to_le_bytes()).collect();
    write_npy(path, "<f4", &[values.len() / columns, columns], &bytes)
}

/// Writes `set`, the geometry `tracer` traces and its answers into `dir` (module doc).
fn dump_rays(dir: &Path, scene: &Scene, set: &RaySet, tracer: &SceneTracer) {
    assert!(
        !scene.materials.iter().any(|m| m.alpha_tested()),
        "{}: alpha-tested triangles, which another tracer would not cut out",
        dir.display()
    );
    std::fs::create_dir_all(dir).expect("dump directory");
    let corners = |t: [glam::Vec3A; 3]| t.into_iter().flat_map(|p| p.to_array());
    let rays: Vec<f32> = set
        .samples
        .iter()
        .flat_map(|s| {
            let ray = s.ray;
            [ray.origin.to_array(), ray.direction.to_array()]
                .into_iter()
                .flatten()
                .chain([ray.tmin, ray.tmax])
        })
        .collect();
    let fixed: Vec<f32> = tracer.static_triangles().flat_map(corners).collect();
    let (objects, toggleable): (Vec<u32>, Vec<[glam::Vec3A; 3]>) =
        tracer.toggleable_triangles().unzip();
    let toggleable: Vec<f32> = toggleable.into_iter().flat_map(corners).collect();
    let static_blocked: Vec<u8> = set
        .samples
        .iter()
        .map(|s| u8::from(tracer.static_blocked(s.ray)))
        .collect();
    let any_blocked: Vec<u8> = set
        .samples
        .iter()
        .map(|s| u8::from(tracer.any_blocked(s.ray)))
        .collect();
    let n = set.samples.len();
    let object_bytes: Vec<u8> = objects.iter().flat_map(|o| o.to_le_bytes()).collect();
    write_f32s(&dir.join("rays.npy"), 8, &rays).expect("rays.npy");
    write_f32s(&dir.join("static_triangles.npy"), 9, &fixed).expect("static_triangles.npy");
    write_f32s(&dir.join("toggleable_triangles.npy"), 9, &toggleable)
        .expect("toggleable_triangles.npy");
    write_npy(
        &dir.join("toggleable_objects.npy"),
        "<u4",
        &[objects.len()],
        &object_bytes,
    )
    .expect("toggleable_objects.npy");
    write_npy(
        &dir.join("static_blocked.npy"),
        "|u1",
        &[n],
        &static_blocked,
    )
    .expect("static_blocked.npy");
    write_npy(&dir.join("any_blocked.npy"), "|u1", &[n], &any_blocked).expect("any_blocked.npy");
    println!(
        "{}: {n} rays, {} static and {} toggleable triangles written",
        dir.display(),
        fixed.len() / 9,
        objects.len()
    );
}

fn shadow_ray_throughput(c: &mut Criterion) {
    let options = direct_only();
    let dump_dir = std::env::var_os("RELIGHT_DUMP_RAYS").map(PathBuf::from);
    let mut group = c.benchmark_group("shadow_rays");
    group
        .sample_size(10)
        .measurement_time(Duration::from_secs(8))
        .warm_up_time(Duration::from_secs(1));
    for (name, scene) in scenes() {
        let set = bake_rays(&scene, &options);
        let tracer = SceneTracer::new(&scene);
        if let Some(dir) = &dump_dir {
            dump_rays(&dir.join(name), &scene, &set, &tracer);
        }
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

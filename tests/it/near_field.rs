//! Near-field emitters: a 1 × 1 m double-sided emissive quad a small gap below a 10 × 10 m
//! ceiling, against the closed-form irradiance of a parallel Lambertian rectangle; and the
//! measurements behind the area-light sampling (accuracy against sample count, cornell's
//! per-mesh means), as ignored tests that print their tables:
//!
//! `cargo test --release --test it near_field -- --ignored --nocapture --test-threads 1`

use crate::support;

use std::f64::consts::PI;
use std::time::Instant;

use relight_core::bake::sampled_light::ShadingPoint;
use relight_core::bake::{self, BakeOptions};
use relight_core::cache::Model;
use relight_core::lightmap::LightMap;
use relight_core::scene::Scene;
use relight_core::state::{LightSetting, LightingState};
use relight_scenegen::{quad_facing, MeshData, SceneBuilder, Transform};

/// The ceiling's height (m): away from the origin, so that coordinates carry float error.
pub const CEILING_Y: f32 = 3.0;
/// The quad's luminance, cd/m².
pub const NITS: f32 = 100.0;
/// Side of the emitting quad, m.
pub const SIDE: f32 = 1.0;

/// A 10 × 10 m ceiling facing down at `CEILING_Y`, and under it, `gap` m lower, a
/// `SIDE` × `SIDE` double-sided emitter of `NITS` facing down (its back lights the ceiling).
pub fn scene_file(gap: f32) -> (tempfile::TempDir, std::path::PathBuf) {
    emitter_scene(gap, [0.0, -1.0, 0.0], true)
}

/// The same square emitter facing down, cut into `cells` × `cells` squares of two triangles.
pub fn grid_quad(cells: u32) -> MeshData {
    let mut mesh = MeshData::default();
    let n = cells as f32;
    for i in 0..cells {
        for j in 0..cells {
            let base = mesh.positions.len() as u32;
            let (s0, s1) = (i as f32 / n, (i + 1) as f32 / n);
            let (t0, t1) = (j as f32 / n, (j + 1) as f32 / n);
            for (s, t) in [(s0, t0), (s1, t0), (s1, t1), (s0, t1)] {
                // x along s, z along t: x × z = −y, the winding's normal.
                mesh.positions
                    .push([(s - 0.5) * SIDE, 0.0, (t - 0.5) * SIDE]);
                mesh.normals.push([0.0, -1.0, 0.0]);
                mesh.uv0.push([s, 1.0 - t]);
                mesh.uv1.push([s, 1.0 - t]);
            }
            mesh.indices
                .extend([base, base + 1, base + 2, base, base + 2, base + 3]);
        }
    }
    mesh
}

/// The ceiling and a double-sided emitter `gap` m below it facing down, made of `mesh`.
pub fn mesh_emitter_scene(gap: f32, mesh: &MeshData) -> (tempfile::TempDir, std::path::PathBuf) {
    let mut builder = SceneBuilder::new();
    add_ceiling(&mut builder);
    let glow = builder.emissive_material("glow", [0.8; 4], [1.0; 3], NITS, true);
    let panel = builder.mesh("panel", mesh, glow);
    builder.node(
        "panel",
        panel,
        Transform::at([0.0, CEILING_Y - gap, 0.0]),
        None,
    );
    write(&builder)
}

fn add_ceiling(builder: &mut SceneBuilder) {
    let white = builder.material("white", [0.5, 0.5, 0.5, 1.0]);
    let ceiling = builder.mesh("ceiling", &quad_facing(10.0, 10.0, [0.0, -1.0, 0.0]), white);
    builder.node(
        "ceiling",
        ceiling,
        Transform::at([0.0, CEILING_Y, 0.0]),
        None,
    );
}

fn write(builder: &SceneBuilder) -> (tempfile::TempDir, std::path::PathBuf) {
    let dir = support::temp_dir();
    let path = dir.path().join("near_field.gltf");
    builder.write_gltf(&path).expect("write scene");
    (dir, path)
}

/// The ceiling and an emitter `gap` m below it facing `normal`, one- or double-sided.
pub fn emitter_scene(
    gap: f32,
    normal: [f32; 3],
    double_sided: bool,
) -> (tempfile::TempDir, std::path::PathBuf) {
    let mut builder = SceneBuilder::new();
    add_ceiling(&mut builder);
    let glow = builder.emissive_material("glow", [0.8; 4], [1.0; 3], NITS, double_sided);
    let panel = builder.mesh("panel", &quad_facing(SIDE, SIDE, normal), glow);
    builder.node(
        "panel",
        panel,
        Transform::at([0.0, CEILING_Y - gap, 0.0]),
        None,
    );
    write(&builder)
}

/// Form factor from a point at height h above the corner of a parallel x × y rectangle
/// (signed: odd in x and in y), with A = x/h, B = y/h:
/// F = 1/(2π) · [A/√(1+A²) · atan(B/√(1+A²)) + B/√(1+B²) · atan(A/√(1+B²))].
fn corner_form_factor(x: f64, y: f64, h: f64) -> f64 {
    let (a, b) = (x / h, y / h);
    let (ra, rb) = ((1.0 + a * a).sqrt(), (1.0 + b * b).sqrt());
    (a / ra * (b / ra).atan() + b / rb * (a / rb).atan()) / (2.0 * PI)
}

/// Irradiance (lux) at a point of a parallel plane h above a Lambertian square of side `side`
/// and luminance L, offset (dx, dz) from the square's centre: E = π·L·F, F the sum of the four
/// corner rectangles' signed form factors (inclusion–exclusion over the square's extent).
pub fn analytic_irradiance(dx: f64, dz: f64, h: f64, side: f64, luminance: f64) -> f64 {
    let half = side / 2.0;
    let (x0, x1) = (-half - dx, half - dx);
    let (z0, z1) = (-half - dz, half - dz);
    let f = corner_form_factor(x1, z1, h)
        - corner_form_factor(x0, z1, h)
        - corner_form_factor(x1, z0, h)
        + corner_form_factor(x0, z0, h);
    PI * luminance * f
}

/// A ceiling texel: its atlas coordinates, the mean of its slots' positions, and the mean of
/// the analytic irradiance at its slots (a texel is the mean of its slots' estimates).
pub struct Probe {
    pub x: u32,
    pub y: u32,
    pub position: glam::Vec3,
    pub expected: f64,
}

/// Every covered ceiling texel whose slots' mean lies within `reach` m (in x and z) of the
/// quad's centre, for a bake with `subsamples`² slots per texel and no dilation.
pub fn ceiling_probes(
    scene: &Scene,
    subsamples: u32,
    seed: u32,
    gap: f32,
    reach: f32,
) -> Vec<Probe> {
    let texels = support::texel_map(scene, subsamples, 0, seed);
    let slots = texels.slots_per_texel();
    let ceiling = scene
        .meshes
        .iter()
        .position(|m| m.name == "ceiling")
        .expect("a ceiling") as u32;
    let width = scene.atlas.width;
    let mut probes = Vec::new();
    for (texel, &mesh) in texels.owner_mesh.iter().enumerate() {
        if mesh != ceiling || texels.source[texel] as usize != texel {
            continue;
        }
        let (x, y) = (texel as u32 % width, texel as u32 / width);
        let (mut position, mut expected, mut count) = (glam::Vec3::ZERO, 0.0, 0);
        for k in 0..slots {
            let triangle = texels.slot_triangle[texel * slots + k];
            if triangle == bake::raster::NO_TRIANGLE {
                continue;
            }
            let Some(point) = ShadingPoint::at_atlas_position(
                &scene.triangles[triangle as usize],
                scene.atlas,
                texels.slot_position(x, y, k as u32),
            ) else {
                continue;
            };
            let p = point.position;
            // The gap as the scene holds it (both heights are f32).
            let h = p.y as f64 - (CEILING_Y - gap) as f64;
            position += p;
            expected += analytic_irradiance(p.x as f64, p.z as f64, h, SIDE as f64, NITS as f64);
            count += 1;
        }
        if count == 0 {
            continue;
        }
        let position = position / count as f32;
        if position.x.abs() > reach || position.z.abs() > reach {
            continue;
        }
        probes.push(Probe {
            x,
            y,
            position,
            expected: expected / count as f64,
        });
    }
    probes
}

/// The probe nearest the point straight above the quad's centre.
pub fn centre_probe(probes: &[Probe]) -> &Probe {
    probes
        .iter()
        .min_by(|a, b| {
            let distance = |p: &Probe| p.position.x.hypot(p.position.z);
            distance(a).total_cmp(&distance(b))
        })
        .expect("a probe")
}

/// Options for `subsamples`² slots per texel, no dilation, direct light only.
pub fn probe_options(subsamples: u32, area_samples: u32) -> BakeOptions {
    BakeOptions {
        subsamples,
        dilation: 0,
        area_samples,
        bounces: 0,
        ..BakeOptions::default()
    }
}

/// The initial state's light map of a bake.
pub fn bake_map(scene: &Scene, options: &BakeOptions) -> LightMap {
    let baked = support::bake_scene(scene, options);
    let state = LightingState::initial(baked.lights.len(), baked.objects.len());
    support::compose_state(&baked, &state, Model::Exact)
}

/// √(Σ (v − r)² / Σ r²) over pairs (value, reference).
pub fn relative_rmse(pairs: impl Iterator<Item = (f64, f64)>) -> f64 {
    let (mut error, mut norm) = (0.0, 0.0);
    for (v, r) in pairs {
        error += (v - r) * (v - r);
        norm += r * r;
    }
    (error / norm.max(f64::MIN_POSITIVE)).sqrt()
}

#[test]
#[ignore = "measurement: prints a table (run in release)"]
fn near_field_accuracy_table() {
    println!("| gap (m) | area samples | rel. RMSE vs analytic (|x|,|z| ≤ 1 m) | centre / analytic | max texel / πL | bake time |");
    println!("| --- | --- | --- | --- | --- | --- |");
    for gap in [1.0f32, 0.1, 0.01, 0.001] {
        let (_dir, path) = scene_file(gap);
        let scene = support::load(&path, 128, 16);
        for samples in [4u32, 16, 64] {
            let options = probe_options(1, samples);
            let probes = ceiling_probes(&scene, 1, options.seed, gap, 1.0);
            let started = Instant::now();
            let map = bake_map(&scene, &options);
            let time = started.elapsed();
            let value = |p: &Probe| map.texel(p.x, p.y)[0] as f64;
            let rmse = relative_rmse(probes.iter().map(|p| (value(p), p.expected)));
            let centre = centre_probe(&probes);
            let peak = probes.iter().map(value).fold(0.0f64, f64::max);
            println!(
                "| {gap} | {samples} | {:.4} | {:.4} | {:.3} | {:.2?} |",
                rmse,
                value(centre) / centre.expected,
                peak / (PI * NITS as f64),
                time
            );
        }
    }
}

/// Cornell with only its area light on.
fn area_only(scene: &Scene) -> LightingState {
    LightingState {
        lights: scene
            .lights
            .iter()
            .map(|l| LightSetting {
                on: matches!(l.kind, relight_core::scene::LightKind::Area { .. }),
                intensity: [1.0; 3],
            })
            .collect(),
        visible: vec![true; scene.objects.len()],
    }
}

#[test]
#[ignore = "measurement: prints a table (run in release)"]
fn cornell_area_light_convergence_table() {
    let scene = support::load(&support::repo_path("scenes/cornell.gltf"), 128, 16);
    let state = area_only(&scene);
    let options = |samples| BakeOptions {
        subsamples: 1,
        area_samples: samples,
        bounces: 0,
        ..BakeOptions::default()
    };
    let reference = bake::rebake(&scene, &options(1024), &state);
    let mean: f64 = reference
        .rgba
        .chunks_exact(4)
        .map(|t| t[1] as f64)
        .sum::<f64>()
        / reference
            .rgba
            .chunks_exact(4)
            .filter(|t| t[1] > 0.0)
            .count()
            .max(1) as f64;
    println!("cornell 128², area light only, 1 slot per texel; reference: 1024 area samples (mean lit texel {mean:.2} lux, green)");
    println!("| area samples | rel. RMSE vs 1024 | rebake time |");
    println!("| --- | --- | --- |");
    for samples in [4u32, 16, 64] {
        let started = Instant::now();
        let map = bake::rebake(&scene, &options(samples), &state);
        let time = started.elapsed();
        let rmse = relative_rmse(
            map.rgba
                .chunks_exact(4)
                .zip(reference.rgba.chunks_exact(4))
                .flat_map(|(a, b)| (0..3).map(move |c| (a[c] as f64, b[c] as f64))),
        );
        println!("| {samples} | {rmse:.4} | {time:.2?} |");
    }
}

#[test]
#[ignore = "measurement: prints a table (run in release)"]
fn cornell_mesh_means() {
    let scene = support::load(&support::repo_path("scenes/cornell.gltf"), 128, 16);
    let texels = support::texel_map(&scene, 2, 0, 1);
    for bounces in [0u32, 3] {
        let options = BakeOptions {
            area_samples: 64,
            bounces,
            ..BakeOptions::default()
        };
        let map = bake_map(&scene, &options);
        println!("cornell 128², 2² slots, 64 area samples, {bounces} bounces: mean lux (R, G, B) per mesh");
        for (m, mesh) in scene.meshes.iter().enumerate() {
            let mut sum = [0.0f64; 3];
            let mut count = 0usize;
            for (t, &owner) in texels.owner_mesh.iter().enumerate() {
                if owner as usize == m && texels.source[t] as usize == t {
                    for (c, s) in sum.iter_mut().enumerate() {
                        *s += map.rgba[t * 4 + c] as f64;
                    }
                    count += 1;
                }
            }
            let n = count.max(1) as f64;
            println!(
                "  {:<14} {:>9.3} {:>9.3} {:>9.3}  ({count} texels)",
                mesh.name,
                sum[0] / n,
                sum[1] / n,
                sum[2] / n
            );
        }
    }
}

#[test]
#[ignore = "measurement: prints a table (run in release)"]
fn cornell_bake_time() {
    // The shipped atlas (512²), default slots, direct light only: best of three.
    let scene = support::load(&support::repo_path("scenes/cornell.gltf"), 512, 32);
    for samples in [4u32, 16, 64] {
        let options = BakeOptions {
            area_samples: samples,
            bounces: 0,
            ..BakeOptions::default()
        };
        let best = (0..3)
            .map(|_| {
                let started = Instant::now();
                std::hint::black_box(support::bake_scene(&scene, &options));
                started.elapsed()
            })
            .min()
            .expect("three runs");
        println!("cornell 512², 2² slots, {samples} area samples, no bounces: bake {best:.2?} (best of 3)");
    }
}

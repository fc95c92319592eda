//! Helpers shared by the integration tests: small bakes, scene files in temporary
//! directories, and light-map comparison with a relative tolerance; `server` adds what the
//! service tests need (re-exported here, so every test says `support::…`); `handmade` is a
//! one-triangle glTF written by hand, for tests that break it one field at a time.

pub mod fuzz;
pub mod handmade;
mod process;
mod server;

pub use process::ServeProcess;
pub use server::*;

use std::path::{Path, PathBuf};

use relight_core::bake::{self, Bake, BakeOptions};
use relight_core::cache::{Model, TileIndex};
use relight_core::compose;
use relight_core::lightmap::LightMap;
use relight_core::scene::{load_scene, Scene, SceneOverrides};
use relight_core::state::LightingState;

pub fn repo_path(relative: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(relative)
}

/// Options small enough for debug-build tests.
pub fn fast_options() -> BakeOptions {
    BakeOptions {
        subsamples: 2,
        area_samples: 4,
        directional_samples: 4,
        indirect_samples: 32,
        indirect_cell: 4,
        ..BakeOptions::default()
    }
}

pub fn load(path: &Path, atlas_size: u32, tile_size: u32) -> Scene {
    let overrides = SceneOverrides {
        atlas_size: Some(atlas_size),
        tile_size: Some(tile_size),
        ..Default::default()
    };
    load_scene(path, &overrides).unwrap_or_else(|e| panic!("loading {}: {e}", path.display()))
}

pub fn bake_scene(scene: &Scene, options: &BakeOptions) -> Bake {
    bake::bake(scene, options, &|_| {})
}

pub fn compose_state(baked: &Bake, state: &LightingState, model: Model) -> LightMap {
    compose::compose_state(baked, &TileIndex::new(baked), state, model)
}

/// Largest |a − b| / (max(|a|, |b|) + floor) over every channel of every texel, with
/// `floor` = `absolute_floor` × the largest reference value; and where it happened.
pub fn worst_relative_error(
    reference: &LightMap,
    candidate: &LightMap,
    absolute_floor: f32,
) -> (f32, usize) {
    assert_eq!(
        (reference.width, reference.height),
        (candidate.width, candidate.height)
    );
    let peak = reference.rgba.iter().fold(0.0f32, |m, v| m.max(v.abs()));
    let floor = absolute_floor * peak.max(f32::MIN_POSITIVE);
    let mut worst = (0.0f32, 0usize);
    for (i, (a, b)) in reference.rgba.iter().zip(&candidate.rgba).enumerate() {
        let error = (a - b).abs() / (a.abs().max(b.abs()) + floor);
        assert!(
            a.is_finite() && b.is_finite(),
            "non-finite value at {i}: {a} vs {b}"
        );
        if error > worst.0 {
            worst = (error, i / 4);
        }
    }
    worst
}

pub fn temp_dir() -> tempfile::TempDir {
    tempfile::tempdir().expect("temporary directory")
}

/// World position of texel (x, y)'s centre on triangle `triangle`.
pub fn world_position(scene: &Scene, triangle: usize, x: u32, y: u32, size: u32) -> glam::Vec3 {
    let t = &scene.triangles[triangle];
    let at = glam::Vec2::new(x as f32 + 0.5, y as f32 + 0.5);
    let [a, b, c] = t.atlas_uv.map(|uv| uv * size as f32);
    let area = (b - a).perp_dot(c - a);
    let w1 = (at - a).perp_dot(c - a) / area;
    let w2 = (b - a).perp_dot(at - a) / area;
    t.positions[0] * (1.0 - w1 - w2) + t.positions[1] * w1 + t.positions[2] * w2
}

/// Every covered texel of mesh `name` with its centre's world position and its RGB value.
/// The bake's texel map of `scene` with `subsamples`² slots, `dilation` and `seed` (the other
/// options the bake's defaults).
pub fn texel_map(scene: &Scene, subsamples: u32, dilation: u32, seed: u32) -> bake::TexelMap {
    bake::TexelMap::build(
        scene,
        &BakeOptions {
            subsamples,
            dilation,
            seed,
            ..BakeOptions::default()
        },
    )
}

pub fn mesh_texels(scene: &Scene, map: &LightMap, name: &str) -> Vec<(glam::Vec3, [f32; 3])> {
    let texels = texel_map(scene, 1, 0, 1);
    let mesh = scene
        .meshes
        .iter()
        .position(|m| m.name == name)
        .expect("the mesh") as u32;
    let mut out = Vec::new();
    for (texel, &owner) in texels.owner_mesh.iter().enumerate() {
        let triangle = texels.slot_triangle[texel];
        if owner != mesh || triangle == bake::raster::NO_TRIANGLE {
            continue;
        }
        let (x, y) = (texel as u32 % map.width, texel as u32 / map.width);
        let position = world_position(scene, triangle as usize, x, y, map.width);
        let [r, g, b, _] = map.texel(x, y);
        out.push((position, [r, g, b]));
    }
    out
}

/// Texels whose centre lies inside two triangles' atlas UVs (edges shared by a chart's
/// neighbouring triangles counted once: a centre exactly on an edge goes to one side only).
pub fn texels_claimed_twice(scene: &Scene) -> usize {
    let (w, h) = (scene.atlas.width as usize, scene.atlas.height as usize);
    let mut claims = vec![0u32; w * h];
    for t in &scene.triangles {
        let p = t
            .atlas_uv
            .map(|uv| uv * glam::Vec2::new(w as f32, h as f32));
        let area = (p[1] - p[0]).perp_dot(p[2] - p[0]);
        if area == 0.0 {
            continue;
        }
        let lo = p[0].min(p[1]).min(p[2]).floor().max(glam::Vec2::ZERO);
        let hi = p[0].max(p[1]).max(p[2]).ceil();
        for y in lo.y as usize..(hi.y as usize).min(h) {
            for x in lo.x as usize..(hi.x as usize).min(w) {
                let c = glam::Vec2::new(x as f32 + 0.5, y as f32 + 0.5);
                // Top-left style tie-break: strictly inside, or on an edge with a positive
                // edge function when the triangle is turned to positive area.
                let inside = (0..3).all(|k| {
                    let (a, b) = (p[k], p[(k + 1) % 3]);
                    let e = (b - a).perp_dot(c - a) * area.signum();
                    e > 0.0 || (e == 0.0 && (b - a).y * area.signum() > 0.0)
                });
                if inside {
                    claims[y * w + x] += 1;
                }
            }
        }
    }
    claims.iter().filter(|&&n| n > 1).count()
}

/// A UV sphere of `radius` with `rings` × `segments` quads, smooth normals, no TEXCOORD_1.
pub fn uv_sphere(radius: f32, rings: u32, segments: u32) -> relight_scenegen::MeshData {
    let mut mesh = relight_scenegen::MeshData::default();
    for ring in 0..=rings {
        let theta = std::f32::consts::PI * ring as f32 / rings as f32;
        for segment in 0..=segments {
            let phi = std::f32::consts::TAU * segment as f32 / segments as f32;
            let n = [
                theta.sin() * phi.cos(),
                theta.cos(),
                theta.sin() * phi.sin(),
            ];
            mesh.positions.push(n.map(|c| c * radius));
            mesh.normals.push(n);
            mesh.uv0
                .push([segment as f32 / segments as f32, ring as f32 / rings as f32]);
        }
    }
    let row = segments + 1;
    for ring in 0..rings {
        for segment in 0..segments {
            let a = ring * row + segment;
            let (b, c, d) = (a + 1, a + row, a + row + 1);
            if ring > 0 {
                mesh.indices.extend([a, b, c]);
            }
            if ring + 1 < rings {
                mesh.indices.extend([b, d, c]);
            }
        }
    }
    mesh
}

/// Runs the relight binary with `args` and waits for it.
pub fn run_relight<S: AsRef<std::ffi::OsStr>>(
    args: impl IntoIterator<Item = S>,
) -> std::process::Output {
    std::process::Command::new(env!("CARGO_BIN_EXE_relight"))
        .args(args)
        .output()
        .expect("run relight")
}

/// Every file of a directory (a bake), name → bytes: two bakes are the same bake when these
/// are equal.
pub fn directory_bytes(dir: &Path) -> std::collections::BTreeMap<String, Vec<u8>> {
    std::fs::read_dir(dir)
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
        .map(|entry| {
            let path = entry.expect("an entry").path();
            let name = path
                .file_name()
                .expect("a name")
                .to_string_lossy()
                .to_string();
            (name, std::fs::read(&path).expect("a file"))
        })
        .collect()
}

/// Asserts that the bake directories `expected` and `found` hold the same files, byte for
/// byte (`what` names the comparison in the failure).
pub fn assert_same_bake(expected: &Path, found: &Path, what: &str) {
    let (expected, found) = (directory_bytes(expected), directory_bytes(found));
    assert_eq!(
        expected.keys().collect::<Vec<_>>(),
        found.keys().collect::<Vec<_>>(),
        "{what}: other files"
    );
    for (name, bytes) in &expected {
        assert!(found[name] == *bytes, "{what}: {name} differs");
    }
}

//! Where methods break: small generated scenes that each push one method to its limit, with
//! assertions that the result stays bounded and honest. Every case prints its worst error
//! against `rebake`.
//!
//! Overlapping penumbrae and stacked occluders (the poster's double subtraction; the exact
//! model must still match rebake), the 1/d² singularity and a light inside a toggleable shade,
//! thin walls, coplanar surfaces and grazing light, degenerate geometry and UV charts, extreme
//! intensities, and atlases from 8² to refused sizes.

use crate::support;

use std::path::PathBuf;

use relight_core::bake::{self, BakeOptions};
use relight_core::cache::Model;
use relight_core::lightmap::LightMap;
use relight_core::scene::{load_scene, Scene, SceneError, SceneOverrides};
use relight_core::state::{LightSetting, LightingState};
use relight_scenegen::{box_mesh, quad, MeshData, PointLight, SceneBuilder, Transform};
use serde_json::json;

const TOLERANCE: f32 = 1e-5;
const FLOOR: f32 = 1e-6;

struct Case {
    _dir: tempfile::TempDir,
    path: PathBuf,
}

fn write(builder: &SceneBuilder) -> Case {
    let dir = support::temp_dir();
    let path = dir.path().join("case.gltf");
    builder.write_gltf(&path).expect("write case scene");
    Case { _dir: dir, path }
}

fn toggleable() -> Option<serde_json::Value> {
    Some(json!({"relight_toggleable": true}))
}

/// A floor of `size` × `size` m at y = 0.
fn with_floor(size: f32) -> SceneBuilder {
    let mut builder = SceneBuilder::new();
    let grey = builder.material("grey", [0.6, 0.6, 0.6, 1.0]);
    let floor = builder.mesh("floor", &quad(size, size), grey);
    builder.node("floor", floor, Transform::IDENTITY, None);
    builder
}

/// An emissive panel facing down at `height`, `width` m wide.
fn add_panel(builder: &mut SceneBuilder, height: f32, width: f32, nits: f32) {
    let glow = builder.emissive_material("glow", [1.0; 4], [1.0, 1.0, 1.0], nits, false);
    let panel = builder.mesh(
        "panel",
        &relight_scenegen::quad_facing(width, width, [0.0, -1.0, 0.0]),
        glow,
    );
    builder.node("panel", panel, Transform::at([0.0, height, 0.0]), None);
}

fn add_boxes(builder: &mut SceneBuilder, boxes: &[([f32; 3], [f32; 3])]) {
    let white = builder.material("white", [0.8, 0.8, 0.8, 1.0]);
    for (i, (size, at)) in boxes.iter().enumerate() {
        let mesh = builder.mesh(format!("occluder_{i}"), &box_mesh(*size), white);
        builder.node(
            format!("occluder_{i}"),
            mesh,
            Transform::at(*at),
            toggleable(),
        );
    }
}

/// Every visibility state (2^M) with authored lights.
fn all_visibility_states(scene: &Scene) -> Vec<LightingState> {
    let m = scene.objects.len();
    (0..1u32 << m)
        .map(|mask| LightingState {
            lights: vec![LightSetting::default(); scene.lights.len()],
            visible: (0..m).map(|i| mask & (1 << i) != 0).collect(),
        })
        .collect()
}

struct Errors {
    exact: f32,
    paper: f32,
}

/// Worst exact- and poster's-model errors against rebake over `states`; asserts the exact model
/// holds to float rounding and that no value is negative or NaN in either model.
fn check(label: &str, scene: &Scene, options: &BakeOptions, states: &[LightingState]) -> Errors {
    let baked = support::bake_scene(scene, options);
    let mut errors = Errors {
        exact: 0.0,
        paper: 0.0,
    };
    for state in states {
        let reference = bake::rebake(scene, options, state);
        let exact = support::compose_state(&baked, state, Model::Exact);
        let paper = support::compose_state(&baked, state, Model::Poster);
        for map in [&reference, &exact, &paper] {
            assert!(
                map.rgba.iter().all(|v| v.is_finite() && *v >= 0.0),
                "{label}: negative or non-finite texel"
            );
        }
        errors.exact = errors
            .exact
            .max(support::worst_relative_error(&reference, &exact, FLOOR).0);
        errors.paper = errors
            .paper
            .max(support::worst_relative_error(&reference, &paper, FLOOR).0);
    }
    println!(
        "{label}: worst relative error against rebake — exact {:.2e}, paper {:.2e}",
        errors.exact, errors.paper
    );
    assert!(
        errors.exact <= TOLERANCE,
        "{label}: exact model off by {}",
        errors.exact
    );
    errors
}

fn load(case: &Case, atlas: u32, tile: u32) -> Scene {
    support::load(&case.path, atlas, tile)
}

#[test]
fn overlapping_penumbrae_of_one_area_light() {
    // Two boxes hanging under a wide panel, one above the other and offset: their soft
    // shadows overlap, and some light samples pass through both (the poster subtracts twice).
    let mut two = with_floor(6.0);
    add_panel(&mut two, 3.0, 2.0, 2000.0);
    add_boxes(
        &mut two,
        &[
            ([0.5, 0.2, 0.5], [-0.2, 1.0, 0.0]),
            ([0.5, 0.2, 0.5], [0.2, 1.8, 0.0]),
        ],
    );
    let case = write(&two);
    let scene = load(&case, 96, 16);
    let errors = check(
        "penumbrae of two objects",
        &scene,
        &support::fast_options(),
        &all_visibility_states(&scene),
    );
    assert!(
        errors.paper > 100.0 * TOLERANCE,
        "with overlap the poster's model double-counts"
    );

    // Five objects in a ring, 32 states.
    let mut five = with_floor(6.0);
    add_panel(&mut five, 3.0, 2.0, 2000.0);
    let ring: Vec<([f32; 3], [f32; 3])> = (0..5)
        .map(|i| {
            let angle = i as f32 * std::f32::consts::TAU / 5.0;
            (
                [0.35, 0.15, 0.35],
                [0.35 * angle.cos(), 1.0 + 0.1 * i as f32, 0.35 * angle.sin()],
            )
        })
        .collect();
    add_boxes(&mut five, &ring);
    let case = write(&five);
    let scene = load(&case, 96, 16);
    let errors = check(
        "penumbrae of five objects",
        &scene,
        &support::fast_options(),
        &all_visibility_states(&scene),
    );
    assert!(errors.paper > 100.0 * TOLERANCE);
}

#[test]
fn stacked_occluders_on_one_shadow_ray() {
    // Four thin plates stacked under a panel: many samples pass through several of them.
    let mut builder = with_floor(4.0);
    add_panel(&mut builder, 4.0, 1.5, 3000.0);
    let plates: Vec<([f32; 3], [f32; 3])> = (0..4)
        .map(|i| {
            (
                [0.6, 0.05, 0.6],
                [0.15 * i as f32 - 0.2, 0.8 + 0.5 * i as f32, 0.0],
            )
        })
        .collect();
    add_boxes(&mut builder, &plates);
    let case = write(&builder);
    let scene = load(&case, 96, 16);
    let baked = support::bake_scene(&scene, &support::fast_options());
    let deepest = baked
        .terms
        .iter()
        .map(|t| t.condition.absent.len())
        .max()
        .unwrap_or(0);
    assert!(
        deepest >= 3,
        "some shadow ray crosses at least three plates (deepest {deepest})"
    );
    let errors = check(
        "four stacked occluders",
        &scene,
        &support::fast_options(),
        &all_visibility_states(&scene),
    );
    assert!(
        errors.paper > 100.0 * TOLERANCE,
        "the poster subtracts stacked shadows several times"
    );
}

#[test]
fn point_light_almost_touching_the_surface_is_bounded() {
    let mut builder = with_floor(2.0);
    builder.point_light(
        "close",
        &PointLight {
            color: [1.0; 3],
            intensity_cd: 100.0,
            range: None,
            position: [0.0, 1e-3, 0.0],
        },
        None,
    );
    let case = write(&builder);
    let scene = load(&case, 64, 16);
    let options = support::fast_options();
    let state = all_visibility_states(&scene);
    check("point light 1 mm above the floor", &scene, &options, &state);
    // Documented bound: distances below min_light_distance × diagonal count as that distance,
    // so no texel exceeds I / d_min². And the clamp (1e-6 of the diagonal) is far below the
    // light's 1 mm: no texel exceeds the true peak I/h² right under the light.
    let d_min = options.min_light_distance * scene.extent();
    let bound = 100.0 / (d_min * d_min);
    let map = bake::rebake(&scene, &options, &state[0]);
    let peak = map.rgba.iter().fold(0.0f32, |m, v| m.max(*v));
    println!("near-singular point light: peak {peak:.3e} lux, bound I/d_min² = {bound:.3e}");
    assert!(
        peak.is_finite() && peak <= bound * 1.0001,
        "peak {peak} above the bound {bound}"
    );
    assert!(d_min < 1e-5, "the clamp is far below the light's height");
    assert!(peak <= 100.0 / (1e-3 * 1e-3), "peak {peak} above I/h²");
}

#[test]
fn a_light_inside_a_toggleable_shade() {
    let mut builder = with_floor(4.0);
    let white = builder.material("white", [0.8; 4]);
    let shade = builder.mesh("shade", &box_mesh([0.6, 0.6, 0.6]), white);
    builder.node("shade", shade, Transform::at([0.0, 1.5, 0.0]), toggleable());
    builder.point_light(
        "bulb",
        &PointLight {
            color: [1.0; 3],
            intensity_cd: 80.0,
            range: None,
            position: [0.0, 1.5, 0.0],
        },
        None,
    );
    let case = write(&builder);
    let scene = load(&case, 64, 16);
    let states = all_visibility_states(&scene);
    check(
        "light inside a shade",
        &scene,
        &support::fast_options(),
        &states,
    );
    let baked = support::bake_scene(&scene, &support::fast_options());
    let floor_peak = |visible: bool| {
        let state = LightingState {
            lights: vec![LightSetting::default()],
            visible: vec![visible],
        };
        let map = support::compose_state(&baked, &state, Model::Exact);
        let floor_mesh = baked.meshes.iter().position(|m| m.name == "floor").unwrap() as u32;
        map.rgba
            .chunks_exact(4)
            .zip(&baked.texel_mesh)
            .filter(|(_, &m)| m == floor_mesh)
            .fold(0.0f32, |p, (t, _)| p.max(t[0]))
    };
    assert_eq!(floor_peak(true), 0.0, "the closed shade keeps every ray in");
    let open = floor_peak(false);
    assert!(
        (open - 80.0 / 2.25).abs() / (80.0 / 2.25) < 0.01,
        "hiding the shade lets I/d² out: {open}"
    );
}

#[test]
fn no_leak_through_a_wall_one_texel_thick() {
    // A 4 m floor at 128² is 3.1 cm per texel; the wall is that thick, 1 m high, across the
    // floor at x = 0, and the lamp stands low on the left.
    let mut builder = with_floor(4.0);
    let white = builder.material("white", [0.8; 4]);
    let texel = 4.0 / 128.0;
    let wall = builder.mesh("wall", &box_mesh([texel, 1.0, 4.0]), white);
    builder.node("wall", wall, Transform::at([0.0, 0.5, 0.0]), None);
    builder.point_light(
        "lamp",
        &PointLight {
            color: [1.0; 3],
            intensity_cd: 50.0,
            range: None,
            position: [-0.5, 0.3, 0.0],
        },
        None,
    );
    let case = write(&builder);
    let scene = support::load(&case.path, 256, 32);
    let map = bake::rebake(
        &scene,
        &support::fast_options(),
        &all_visibility_states(&scene)[0],
    );
    let (dark, lit) = floor_sides(&scene, &map);
    println!(
        "thin wall: brightest floor texel behind the wall {dark:e} lux, in front {lit:.1} lux"
    );
    assert!(lit > 1.0, "the lamp side is lit");
    assert_eq!(dark, 0.0, "light leaked through the wall");
}

/// Brightest floor texel with x > 1 texel behind the wall, and in front of it (x < 0).
fn floor_sides(scene: &Scene, map: &LightMap) -> (f32, f32) {
    let texels = support::texel_map(scene, 1, 0, 1);
    let floor = scene.meshes.iter().position(|m| m.name == "floor").unwrap() as u32;
    let (mut dark, mut lit) = (0.0f32, 0.0f32);
    for (texel, &mesh) in texels.owner_mesh.iter().enumerate() {
        let triangle = texels.slot_triangle[texel];
        if mesh != floor || triangle == bake::raster::NO_TRIANGLE {
            continue;
        }
        let (x, y) = (texel as u32 % map.width, texel as u32 / map.width);
        let position = support::world_position(scene, triangle as usize, x, y, map.width);
        if position.x > 0.05 {
            dark = dark.max(map.texel(x, y)[0]);
        } else if position.x < -0.02 {
            lit = lit.max(map.texel(x, y)[0]);
        }
    }
    (dark, lit)
}

#[test]
fn no_acne_on_flat_floors_at_grazing_light_and_on_coplanar_surfaces() {
    for degrees in [80.0f32, 88.0] {
        let mut builder = with_floor(10.0);
        // A rug exactly coplanar with the floor, and the sun at a grazing angle.
        let red = builder.material("rug", [0.7, 0.1, 0.1, 1.0]);
        let rug = builder.mesh("rug", &quad(3.0, 3.0), red);
        builder.node("rug", rug, Transform::IDENTITY, None);
        let angle = degrees.to_radians();
        builder.directional_light(
            "sun",
            &relight_scenegen::DirectionalLight {
                color: [1.0; 3],
                illuminance_lux: 1000.0,
                direction: [angle.sin(), -angle.cos(), 0.0],
            },
            None,
        );
        let case = write(&builder);
        let scene = load(&case, 128, 32);
        let options = BakeOptions {
            dilation: 0,
            ..support::fast_options()
        };
        let map = bake::rebake(&scene, &options, &all_visibility_states(&scene)[0]);
        let texels = support::texel_map(&scene, options.subsamples, 0, options.seed);
        let expected = 1000.0 * angle.cos();
        let mut worst = 0.0f32;
        for (texel, &source) in texels.source.iter().enumerate() {
            if source == bake::raster::NO_TEXEL {
                continue;
            }
            let value = map.rgba[texel * 4];
            worst = worst.max((value - expected).abs() / expected);
        }
        println!("grazing sun at {degrees}° on a floor with a coplanar rug: worst deviation from E·cos θ {worst:.2e}");
        assert!(worst < 1e-4, "shadow acne: a texel deviates by {worst}");
    }
}

/// One triangle: world positions and light-map UVs.
type UvTriangle = ([[f32; 3]; 3], [[f32; 2]; 3]);

/// A mesh of explicit triangles, flat normals.
fn triangles_mesh(triangles: &[UvTriangle]) -> MeshData {
    let mut mesh = MeshData::default();
    for (positions, uvs) in triangles {
        let [a, b, c] = positions.map(glam::Vec3::from);
        let normal = (b - a).cross(c - a).normalize_or_zero();
        let normal = if normal == glam::Vec3::ZERO {
            glam::Vec3::Y
        } else {
            normal
        };
        for k in 0..3 {
            mesh.indices.push(mesh.positions.len() as u32);
            mesh.positions.push(positions[k]);
            mesh.normals.push(normal.to_array());
            mesh.uv0.push(uvs[k]);
            mesh.uv1.push(uvs[k]);
        }
    }
    mesh
}

#[test]
fn degenerate_geometry_and_awkward_uv_charts() {
    let mut builder = SceneBuilder::new();
    let grey = builder.material("grey", [0.5; 4]);
    let up = |x0: f32, z0: f32, x1: f32, z1: f32| [[x0, 0.0, z0], [x1, 0.0, z1], [x1, 0.0, z0]];
    // Left half of the atlas: a floor of two triangles, plus a zero-area triangle, a triangle
    // with zero UV area, and a triangle overlapping the first one's chart (same mesh).
    let floor = triangles_mesh(&[
        (
            [[-1.0, 0.0, -1.0], [-1.0, 0.0, 1.0], [0.0, 0.0, 1.0]],
            [[0.0, 0.0], [0.0, 1.0], [0.5, 1.0]],
        ),
        (
            [[-1.0, 0.0, -1.0], [0.0, 0.0, 1.0], [0.0, 0.0, -1.0]],
            [[0.0, 0.0], [0.5, 1.0], [0.5, 0.0]],
        ),
        (
            [[0.5, 0.0, 0.5], [0.5, 0.0, 0.5], [0.6, 0.0, 0.6]],
            [[0.1, 0.1], [0.2, 0.1], [0.1, 0.2]],
        ),
        (
            [[-0.5, 0.0, -0.5], [-0.4, 0.0, 0.5], [-0.4, 0.0, -0.5]],
            [[0.3, 0.3], [0.3, 0.3], [0.3, 0.3]],
        ),
        (
            [[-0.9, 0.0, -0.9], [-0.9, 0.0, -0.5], [-0.5, 0.0, -0.5]],
            [[0.05, 0.05], [0.05, 0.25], [0.25, 0.25]],
        ),
    ]);
    let floor = builder.mesh("floor", &floor, grey);
    builder.node("floor", floor, Transform::IDENTITY, None);
    // Right half: a second mesh whose chart touches the first at u = 0.5, toggleable.
    let right = triangles_mesh(&[
        (
            up(0.0, 1.0, 1.0, -1.0),
            [[0.5, 1.0], [1.0, 0.0], [1.0, 1.0]],
        ),
        (
            [[0.0, 0.0, 1.0], [0.0, 0.0, -1.0], [1.0, 0.0, -1.0]],
            [[0.5, 1.0], [0.5, 0.0], [1.0, 0.0]],
        ),
    ]);
    let right = builder.mesh("right", &right, grey);
    builder.node(
        "right",
        right,
        Transform::at([0.0, 0.001, 0.0]),
        toggleable(),
    );
    let white = builder.material("white", [0.8; 4]);
    let cube = builder.mesh("cube", &box_mesh([0.4, 0.4, 0.4]), white);
    builder.node("cube", cube, Transform::at([0.0, 1.0, 0.0]), toggleable());
    builder.point_light(
        "lamp",
        &PointLight {
            color: [1.0; 3],
            intensity_cd: 60.0,
            range: None,
            position: [0.2, 2.5, 0.1],
        },
        None,
    );
    let case = write(&builder);
    let overrides = SceneOverrides {
        atlas_size: Some(64),
        tile_size: Some(16),
        uv_layout: Some(relight_core::scene::UvLayout::SharedAtlas),
        ..Default::default()
    };
    let scene = load_scene(&case.path, &overrides).unwrap();
    assert_eq!(
        scene.report.degenerate_triangles, 1,
        "the zero-area triangle is counted"
    );
    assert!(
        scene.report.zero_uv_area_triangles >= 1,
        "the zero-UV-area triangle is counted"
    );
    let baked = support::bake_scene(&scene, &support::fast_options());
    assert!(
        baked
            .report
            .overlapping_charts
            .iter()
            .any(|(mesh, slots)| mesh == "floor" && *slots > 0),
        "overlapping charts within the floor are reported: {:?}",
        baked.report.overlapping_charts
    );
    check(
        "degenerate triangles, zero-area and touching charts",
        &scene,
        &support::fast_options(),
        &all_visibility_states(&scene),
    );
}

#[test]
fn intensities_from_a_millionth_to_a_million() {
    let mut builder = with_floor(4.0);
    add_panel(&mut builder, 3.0, 1.0, 500.0);
    add_boxes(
        &mut builder,
        &[
            ([0.5, 0.5, 0.5], [0.0, 0.8, 0.0]),
            ([0.4, 0.2, 0.4], [0.2, 1.6, 0.1]),
        ],
    );
    builder.point_light(
        "lamp",
        &PointLight {
            color: [1.0; 3],
            intensity_cd: 100.0,
            range: None,
            position: [1.0, 2.0, 0.5],
        },
        None,
    );
    let case = write(&builder);
    let scene = load(&case, 64, 16);
    let mut states = Vec::new();
    for scale in [1e-6f32, 1e-3, 1.0, 1e3, 1e6] {
        for visibility in all_visibility_states(&scene) {
            states.push(LightingState {
                lights: vec![
                    LightSetting {
                        on: true,
                        intensity: [scale; 3],
                    },
                    LightSetting {
                        on: true,
                        intensity: [1e6 / scale, scale, 1.0],
                    },
                ],
                visible: visibility.visible,
            });
        }
    }
    check(
        "intensities 1e-6 … 1e6",
        &scene,
        &support::fast_options(),
        &states,
    );
    // f16 EXR saturates instead of overflowing.
    let baked = support::bake_scene(&scene, &support::fast_options());
    let map = support::compose_state(&baked, &states.last().unwrap().clone(), Model::Exact);
    assert!(
        map.rgba.iter().any(|v| *v > 65504.0),
        "the bright state exceeds the f16 range"
    );
    let bytes = relight_core::encode::encode_exr(map.width, map.height, &map.rgba, true).unwrap();
    let (_, _, half) = relight_core::encode::decode_exr(&bytes).unwrap();
    assert!(half
        .iter()
        .all(|v| v.is_finite() && *v >= 0.0 && *v <= 65504.0));
    assert!(half.contains(&65504.0));
}

#[test]
fn tiny_atlases_bake_correctly_and_huge_ones_are_refused_up_front() {
    let mut builder = with_floor(2.0);
    add_boxes(&mut builder, &[([0.5, 0.5, 0.5], [0.0, 0.25, 0.0])]);
    builder.point_light(
        "lamp",
        &PointLight {
            color: [1.0; 3],
            intensity_cd: 10.0,
            range: None,
            position: [0.5, 2.0, 0.0],
        },
        None,
    );
    let case = write(&builder);
    for (atlas, tile) in [(8, 4), (8, 8), (16, 4), (24, 16)] {
        let overrides = SceneOverrides {
            atlas_size: Some(atlas),
            tile_size: Some(tile),
            ..Default::default()
        };
        let scene = load_scene(&case.path, &overrides)
            .unwrap_or_else(|e| panic!("{atlas}² should load: {e}"));
        check(
            &format!("atlas {atlas}², tiles {tile}²"),
            &scene,
            &support::fast_options(),
            &all_visibility_states(&scene),
        );
    }
    for (atlas, tile) in [(8192, 32), (4, 4), (64, 3), (64, 128)] {
        let started = std::time::Instant::now();
        let overrides = SceneOverrides {
            atlas_size: Some(atlas),
            tile_size: Some(tile),
            ..Default::default()
        };
        let error = load_scene(&case.path, &overrides).expect_err("refused");
        assert!(matches!(error, SceneError::InvalidAtlas(_)), "{error}");
        println!(
            "atlas {atlas}², tiles {tile}²: refused in {:?}: {error}",
            started.elapsed()
        );
    }
}

#[test]
fn an_emitter_a_hair_below_the_ceiling_lights_it_as_the_integral_says() {
    // Issue 11: a 1 × 1 m double-sided quad of 100 cd/m² a gap below a 10 m ceiling. The
    // ceiling above it gets E = π·L·F (F the parallel square's form factor, → 1 as the gap
    // closes: E → π·L ≈ 314 lux). Sampling by area and offsets that were shares of the scene
    // gave 0 on most of the patch and isolated texels of thousands of lux.
    use crate::near_field::{self, NITS};
    let limit = std::f64::consts::PI * NITS as f64;
    // 2² slots × 32 samples per texel, each texel against the mean of the analytic values at
    // its slots, over the ceiling within 1.5 m of the centre (the patch and its falloff).
    let (subsamples, samples) = (2, 32);
    // The quad as two triangles, and cut into 4 × 4 squares (32 triangles, still chosen by
    // solid angle), and 8 × 8 (128: chosen by a stand-in, then sampled by solid angle within).
    for (cells, gap) in [1u32, 4, 8]
        .into_iter()
        .flat_map(|c| [1.0f32, 0.1, 0.01, 0.001].map(|g| (c, g)))
    {
        let (_dir, path) = near_field::mesh_emitter_scene(gap, &near_field::grid_quad(cells));
        let scene = load_near(&path);
        let options = near_field::probe_options(subsamples, samples);
        let map = near_field::bake_map(&scene, &options);
        let probes = near_field::ceiling_probes(&scene, subsamples, options.seed, gap, 1.5);
        let value = |p: &near_field::Probe| map.texel(p.x, p.y)[0] as f64;
        let centre = near_field::centre_probe(&probes);
        let rmse = near_field::relative_rmse(probes.iter().map(|p| (value(p), p.expected)));
        let (mut worst, mut worst_at) = (0.0f64, glam::Vec3::ZERO);
        for p in &probes {
            // Relative to the texel's own value, with a floor of 2 % of π·L where it is dark.
            let error = (value(p) - p.expected).abs() / p.expected.max(0.02 * limit);
            if error > worst {
                (worst, worst_at) = (error, p.position);
            }
        }
        let peak = probes.iter().map(value).fold(0.0f64, f64::max);
        println!(
            "{cells}² cells, gap {gap} m: centre {:.1} lux (analytic {:.1}), rel. RMSE over {} texels {rmse:.4}, worst texel {worst:.3} at ({:.2}, {:.2}), peak {:.3} π·L",
            value(centre),
            centre.expected,
            probes.len(),
            worst_at.x,
            worst_at.z,
            peak / limit
        );
        // The patch's mean: where sampling is unbiased but noisy, this still converges.
        let mean_ratio =
            probes.iter().map(value).sum::<f64>() / probes.iter().map(|p| p.expected).sum::<f64>();
        println!("  patch mean / analytic {mean_ratio:.4}");
        assert!(
            (mean_ratio - 1.0).abs() < 0.02,
            "{cells}² cells, gap {gap}: the patch's mean is off by {mean_ratio}"
        );
        if cells == 8 {
            // 128 triangles are chosen by a stand-in for their solid angle, which undervalues
            // the one right under a texel at a small gap: unbiased, but noisier (by area, the
            // patch's RMSE was 0.74 at 1 cm).
            assert!(rmse < 0.2, "8² cells, gap {gap}: relative RMSE {rmse}");
            continue;
        }
        let centre_error = (value(centre) - centre.expected).abs() / centre.expected;
        // One texel's 128 samples: up to ≈ 4 % of noise here (4² cells at 0.1 m: −4.2 %, and
        // −0.03 % with 512 samples), against the 0.12 any texel may be off below.
        assert!(
            centre_error < 0.06,
            "{cells}² cells, gap {gap}: centre {} lux against {}",
            value(centre),
            centre.expected
        );
        assert!(
            rmse < 0.03,
            "{cells}² cells, gap {gap}: relative RMSE {rmse} over the patch"
        );
        assert!(
            worst < 0.12,
            "{cells}² cells, gap {gap}: a texel at ({}, {}) is off by {worst}",
            worst_at.x,
            worst_at.z
        );
        // Nothing can exceed π·L (a whole hemisphere of radiance L); 128 samples' noise is a
        // few percent.
        assert!(
            peak < 1.06 * limit,
            "{cells}² cells, gap {gap}: a texel of {peak} lux"
        );
    }
}

/// A 128² atlas: the ceiling's chart is about 10 cm a texel.
fn load_near(path: &std::path::Path) -> Scene {
    support::load(path, 128, 16)
}

//! Units and light kinds against closed-form irradiance: a point light of I cd at distance d
//! straight above a floor texel gives I/d² lux; a directional light of E lux at normal
//! incidence gives E; spot cones and glTF ranges cut off where the spec says.

use crate::support;

use relight_core::bake::BakeOptions;
use relight_core::cache::Model;
use relight_core::state::LightingState;
use relight_scenegen::{quad, DirectionalLight, PointLight, SceneBuilder, SpotLight, Transform};

/// A 2 m × 2 m floor at y = 0 with the given lights, written to a temporary .gltf.
fn floor_scene(
    add_lights: impl FnOnce(&mut SceneBuilder),
) -> (tempfile::TempDir, std::path::PathBuf) {
    let mut builder = SceneBuilder::new();
    let material = builder.material("grey", [0.5, 0.5, 0.5, 1.0]);
    let mesh = builder.mesh("floor", &quad(2.0, 2.0), material);
    builder.node("floor", mesh, Transform::IDENTITY, None);
    add_lights(&mut builder);
    let dir = support::temp_dir();
    let path = dir.path().join("floor.gltf");
    builder.write_gltf(&path).expect("write scene");
    (dir, path)
}

fn options() -> BakeOptions {
    BakeOptions {
        subsamples: 1,
        dilation: 0,
        ..BakeOptions::default()
    }
}

/// The light map of the initial state, and the centre texel's red channel.
fn centre_value(path: &std::path::Path) -> (relight_core::lightmap::LightMap, f32) {
    let scene = support::load(path, 64, 16);
    let baked = support::bake_scene(&scene, &options());
    let state = LightingState::initial(baked.lights.len(), baked.objects.len());
    let map = support::compose_state(&baked, &state, Model::Exact);
    let centre = map.texel(32, 32)[0];
    (map, centre)
}

#[test]
fn point_light_gives_intensity_over_distance_squared() {
    for (intensity, height) in [(100.0f32, 2.0f32), (7.5, 0.5), (2500.0, 10.0)] {
        let (_dir, path) = floor_scene(|b| {
            b.point_light(
                "bulb",
                &PointLight {
                    color: [1.0; 3],
                    intensity_cd: intensity,
                    range: None,
                    position: [0.0, height, 0.0],
                },
                None,
            );
        });
        let (_, centre) = centre_value(&path);
        let expected = intensity / (height * height);
        let error = (centre - expected).abs() / expected;
        println!("point {intensity} cd at {height} m: {centre} lux, expected {expected}, error {error:.2e}");
        assert!(error < 0.005, "{centre} lux vs {expected} lux");
    }
}

#[test]
fn directional_light_gives_its_illuminance_at_normal_incidence() {
    let (_dir, path) = floor_scene(|b| {
        b.directional_light(
            "sun",
            &DirectionalLight {
                color: [1.0, 0.5, 0.25],
                illuminance_lux: 1000.0,
                direction: [0.0, -1.0, 0.0],
            },
            None,
        );
    });
    let (map, centre) = centre_value(&path);
    assert!((centre - 1000.0).abs() / 1000.0 < 0.005, "{centre}");
    // Every covered texel sees the same sun; colour scales the channels.
    let t = map.texel(10, 50);
    assert!(
        (t[1] - 500.0).abs() < 2.5 && (t[2] - 250.0).abs() < 1.25,
        "{t:?}"
    );
    // At 60° incidence: E·cos 60° = E/2.
    let (_dir, path) = floor_scene(|b| {
        let angle = 60f32.to_radians();
        b.directional_light(
            "sun",
            &DirectionalLight {
                color: [1.0; 3],
                illuminance_lux: 1000.0,
                direction: [angle.sin(), -angle.cos(), 0.0],
            },
            None,
        );
    });
    let (_, centre) = centre_value(&path);
    assert!((centre - 500.0).abs() / 500.0 < 0.005, "{centre}");
}

#[test]
fn spot_cone_and_range_cut_off_as_gltf_specifies() {
    let (_dir, path) = floor_scene(|b| {
        b.spot_light(
            "spot",
            &SpotLight {
                color: [1.0; 3],
                intensity_cd: 400.0,
                range: None,
                position: [0.0, 1.0, 0.0],
                direction: [0.0, -1.0, 0.0],
                inner_cone: 0.2,
                outer_cone: 0.4,
            },
            None,
        );
    });
    let (map, centre) = centre_value(&path);
    assert!(
        (centre - 400.0).abs() / 400.0 < 0.005,
        "inside the inner cone the spot is a point light: {centre}"
    );
    // A texel 0.9 m off-axis at 1 m height is at atan(0.9) ≈ 0.73 rad > outer cone: dark.
    assert_eq!(map.texel(61, 32)[0], 0.0);

    let (_dir, path) = floor_scene(|b| {
        b.point_light(
            "short",
            &PointLight {
                color: [1.0; 3],
                intensity_cd: 100.0,
                range: Some(1.5),
                position: [0.0, 1.0, 0.0],
            },
            None,
        );
    });
    let (map, centre) = centre_value(&path);
    // window(d) = clamp(1 − (d/range)⁴, 0, 1): at d = 1, 1 − (1/1.5)⁴ ≈ 0.8025.
    let expected = 100.0 * (1.0 - (1.0f32 / 1.5).powi(4));
    assert!(
        (centre - expected).abs() / expected < 0.005,
        "{centre} vs {expected}"
    );
    // The corner texel is at d ≈ √(1 + 2·0.97²) ≈ 1.7 m > range: nothing.
    assert_eq!(map.texel(0, 0)[0], 0.0);
}

/// ∫ L cos θ cos θₑ / r² dA over a 2 m × 1 m emitter, by a fine midpoint rule, seen from a point
/// of a surface facing −Y (the emitter's back is towards it).
fn panel_back_irradiance(point: [f32; 3], panel_y: f32, luminance: f32) -> f32 {
    let n = 400;
    let mut sum = 0.0f64;
    for i in 0..n {
        for j in 0..n {
            let x = -1.0 + 2.0 * (i as f64 + 0.5) / n as f64;
            let z = -0.5 + (j as f64 + 0.5) / n as f64;
            let d = [
                x - point[0] as f64,
                panel_y as f64 - point[1] as f64,
                z - point[2] as f64,
            ];
            let r2 = d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
            let r = r2.sqrt();
            let cos = (-d[1] / r).max(0.0);
            sum += cos * cos / r2 * (2.0 / (n * n) as f64);
        }
    }
    (sum * luminance as f64) as f32
}

/// A double-sided emissive panel facing down lights a ceiling above it with its back face, as
/// the integral says, right above it and off to the side at grazing angles.
#[test]
fn a_double_sided_panel_lights_the_ceiling_above_it() {
    let mut builder = SceneBuilder::new();
    let white = builder.material("white", [0.5, 0.5, 0.5, 1.0]);
    let ceiling = builder.mesh(
        "ceiling",
        &relight_scenegen::quad_facing(12.0, 12.0, [0.0, -1.0, 0.0]),
        white,
    );
    builder.node("ceiling", ceiling, Transform::at([0.0, 6.0, 0.0]), None);
    let glow = builder.emissive_material("glow", [0.8; 4], [1.0; 3], 2000.0, true);
    let panel = builder.mesh(
        "panel",
        &relight_scenegen::quad_facing(2.0, 1.0, [0.0, -1.0, 0.0]),
        glow,
    );
    builder.node("panel", panel, Transform::at([0.0, 4.2, 0.0]), None);
    let dir = support::temp_dir();
    let path = dir.path().join("panel.gltf");
    builder.write_gltf(&path).expect("write scene");
    let scene = support::load(&path, 128, 16);
    let options = BakeOptions {
        subsamples: 1,
        dilation: 0,
        area_samples: 256,
        bounces: 0,
        ..BakeOptions::default()
    };
    let baked = support::bake_scene(&scene, &options);
    let state = LightingState::initial(baked.lights.len(), baked.objects.len());
    let map = support::compose_state(&baked, &state, Model::Exact);
    let ceiling_mesh = baked
        .meshes
        .iter()
        .position(|m| m.name == "ceiling")
        .unwrap() as u32;
    let [su, sv, ou, ov] = baked.meshes[ceiling_mesh as usize].uv_scale_offset;
    // With one sub-texel slot, a texel holds the irradiance at its slot's point: find that
    // point in the world and integrate there.
    let texels = support::texel_map(&scene, 1, 0, options.seed);
    for u in [0.5f32, 0.6, 0.7, 0.8, 0.9] {
        let (tx, ty) = (
            ((u * su + ou) * 128.0) as u32,
            ((0.5 * sv + ov) * 128.0) as u32,
        );
        let texel = (ty * 128 + tx) as usize;
        let triangle = texels.slot_triangle[texel];
        assert_ne!(triangle, u32::MAX, "the probe is on the ceiling");
        let point = relight_core::bake::sampled_light::ShadingPoint::at_atlas_position(
            &scene.triangles[triangle as usize],
            scene.atlas,
            texels.slot_position(tx, ty, 0),
        )
        .expect("a shading point");
        let ours = map.texel(tx, ty)[0];
        let expected = panel_back_irradiance(point.position.to_array(), 4.2, 2000.0);
        let [x, _, z] = point.position.to_array();
        println!("ceiling at x = {x:.2}, z = {z:.2}: {ours:.1} lux, integral {expected:.1}");
        assert!(
            (ours - expected).abs() <= 0.02 * expected + 0.1,
            "at ({x}, {z}): {ours} against {expected}"
        );
    }
}

/// A one-sided emitter lights only what its front faces, sampled by solid angle as by area:
/// a quad 1 cm under the ceiling facing up lights the patch above it with π·L·F; turned to face
/// down, it sends the ceiling nothing at all.
#[test]
fn a_one_sided_emitter_lights_its_front_only() {
    use crate::near_field::{self, NITS};
    let gap = 0.01;
    let options = near_field::probe_options(1, 64);
    for (normal, lit) in [([0.0, 1.0, 0.0], true), ([0.0, -1.0, 0.0], false)] {
        let (_dir, path) = near_field::emitter_scene(gap, normal, false);
        let scene = support::load(&path, 64, 16);
        let map = near_field::bake_map(&scene, &options);
        let probes = near_field::ceiling_probes(&scene, 1, options.seed, gap, 0.3);
        let centre = near_field::centre_probe(&probes);
        let value = map.texel(centre.x, centre.y)[0] as f64;
        println!(
            "one-sided quad facing {normal:?}: ceiling centre {value:.1} lux (analytic {:.1} if lit)",
            centre.expected
        );
        if lit {
            assert!(
                (value - centre.expected).abs() < 0.05 * centre.expected,
                "{value} against {}",
                centre.expected
            );
            assert!(centre.expected > 0.95 * std::f64::consts::PI * NITS as f64);
        } else {
            let brightest = probes
                .iter()
                .map(|p| map.texel(p.x, p.y)[0])
                .fold(0.0f32, f32::max);
            assert_eq!(
                brightest, 0.0,
                "the back of a one-sided emitter emits nothing"
            );
        }
    }
}

/// A light that lights nothing is named in the bake's notes (and one that lights something
/// is not): here a lamp whose range ends a metre short of the floor.
#[test]
fn a_light_that_reaches_no_texel_is_noted() {
    let (_dir, path) = floor_scene(|b| {
        for (name, range) in [("bulb", None), ("far_lamp", Some(1.0))] {
            b.point_light(
                name,
                &PointLight {
                    color: [1.0; 3],
                    intensity_cd: 100.0,
                    range,
                    position: [0.0, 2.0, 0.0],
                },
                None,
            );
        }
    });
    let scene = support::load(&path, 64, 16);
    let baked = support::bake_scene(&scene, &options());
    let notes: Vec<&String> = baked
        .report
        .notes
        .iter()
        .filter(|n| n.contains("reaches no texel"))
        .collect();
    assert_eq!(notes.len(), 1, "{:?}", baked.report.notes);
    assert!(notes[0].contains("'far_lamp'"), "{}", notes[0]);
}

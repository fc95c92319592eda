//! Lights at or inside what they light: a point light almost touching the floor (the 1/d²
//! singularity) stays bounded, a light inside a toggleable shade, and an emitter a hair below
//! a ceiling lights it as the form-factor integral says.

use crate::support;

use relight_core::bake;
use relight_core::cache::Model;
use relight_core::scene::Scene;
use relight_core::state::{LightSetting, LightingState};
use relight_scenegen::{box_mesh, PointLight, Transform};

use super::{all_visibility_states, check, load, toggleable, with_floor, write};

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

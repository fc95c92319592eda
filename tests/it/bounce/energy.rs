//! Energy over many bounces: the furnace (a closed emitting room, and one lit by a lamp)
//! follows the geometric series of its albedo, and two plates 1 cm apart exchange nearly all
//! their light (a double-sided panel's back lights the ceiling above it).

use crate::support;

use relight_core::lightmap::LightMap;
use relight_core::scene::Scene;
use relight_scenegen::{PointLight, SceneBuilder, Transform};

use super::{add_room, mesh_texels, options, rgb, total_and_direct, write};

/// A closed 2 m room whose six inner faces all emit `nits` and reflect with albedo `rho`.
fn furnace(rho: f32, nits: f32) -> SceneBuilder {
    let mut builder = SceneBuilder::new();
    let glow = builder.emissive_material("glow", [rho, rho, rho, 1.0], [1.0; 3], nits, false);
    add_room(&mut builder, "", [2.0, 2.0, 2.0], [0.0; 3], glow);
    builder
}

/// Furnace: E₀ = πL everywhere, and with N bounces of albedo ρ the total is E₀·Σ_{n≤N} ρⁿ
/// (→ E₀/(1 − ρ)), measured as the mean over every covered texel.
#[test]
fn furnace_converges_to_the_geometric_series() {
    let nits = 100.0;
    for rho in [0.5f32, 0.9] {
        let case = write(&furnace(rho, nits));
        let scene: Scene = support::load(&case.path, 64, 16);
        for bounces in [1u32, 3, 16] {
            let baked = support::bake_scene(&scene, &options(bounces));
            let (total, direct) = total_and_direct(&baked);
            let covered: Vec<usize> = (0..baked.texel_mesh.len())
                .filter(|&t| baked.texel_mesh[t] != u32::MAX)
                .collect();
            let mean = |map: &LightMap| {
                covered.iter().map(|&t| rgb(map, t)[1] as f64).sum::<f64>() / covered.len() as f64
            };
            let (e_total, e_direct) = (mean(&total), mean(&direct));
            let analytic = std::f64::consts::PI * nits as f64;
            let series: f64 = (0..=bounces).map(|n| (rho as f64).powi(n as i32)).sum();
            println!(
                "furnace ρ={rho} N={bounces}: direct {e_direct:.2} (πL {analytic:.2}), total/direct {:.4} (Σρⁿ {series:.4}), limit 1/(1−ρ) = {:.2}",
                e_total / e_direct,
                1.0 / (1.0 - rho as f64)
            );
            assert!(
                (e_direct / analytic - 1.0).abs() < 0.03,
                "direct {e_direct} against πL = {analytic}"
            );
            assert!(
                (e_total / e_direct / series - 1.0).abs() < 0.02,
                "ρ={rho}, N={bounces}: total/direct {} against Σρⁿ = {series}",
                e_total / e_direct
            );
        }
    }
}

/// The furnace lit unevenly: a closed room of uniform albedo ρ, not a cube (so its walls have
/// different texel densities), lit by one lamp off its centre. Every bounce ray lands on the
/// room, so by reciprocity each bounce keeps the fraction ρ of the flux: the area-weighted
/// mean bounced irradiance is the mean direct irradiance times ρ + ρ² + … + ρᴺ. No ray may
/// leave the room, meet a wall's back or find no cell (a leak at the corners would).
#[test]
fn furnace_lit_by_one_lamp_keeps_the_flux_of_every_bounce() {
    for rho in [0.5f32, 0.8] {
        let mut builder = SceneBuilder::new();
        let grey = builder.material("grey", [rho, rho, rho, 1.0]);
        add_room(&mut builder, "", [4.0, 2.5, 3.0], [0.0; 3], grey);
        builder.point_light(
            "lamp",
            &PointLight {
                color: [1.0; 3],
                intensity_cd: 200.0,
                range: None,
                position: [-1.1, 1.7, 0.6],
            },
            None,
        );
        let case = write(&builder);
        let scene: Scene = support::load(&case.path, 128, 16);
        let bounces = 16;
        let baked = support::bake_scene(&scene, &options(bounces));
        let report = &baked.report;
        assert_eq!(
            (
                report.bounce_escaped,
                report.bounce_one_sided_backs,
                report.bounce_lost
            ),
            (0, 0, 0),
            "of {} bounce rays some left the room, met a back or found no cell",
            report.bounce_rays
        );
        let (total, direct) = total_and_direct(&baked);
        // Each covered texel stands for its mesh's area over its mesh's covered texels
        // (gutter texels repeat a neighbour and stand for no surface).
        let texel_map = relight_core::bake::TexelMap::build(&scene, &options(bounces));
        let covered: Vec<usize> = (0..texel_map.source.len())
            .filter(|&t| texel_map.source[t] as usize == t)
            .collect();
        let mut texels_of = vec![0usize; baked.meshes.len()];
        for &texel in &covered {
            texels_of[baked.texel_mesh[texel] as usize] += 1;
        }
        let (mut bounced_flux, mut direct_flux) = (0.0f64, 0.0f64);
        for &texel in &covered {
            let mesh = baked.texel_mesh[texel];
            let m = &baked.meshes[mesh as usize];
            let area = m.area as f64 / texels_of[mesh as usize] as f64;
            let (t, d) = (rgb(&total, texel)[1] as f64, rgb(&direct, texel)[1] as f64);
            bounced_flux += area * (t - d);
            direct_flux += area * d;
        }
        let series: f64 = (1..=bounces).map(|k| (rho as f64).powi(k as i32)).sum();
        let ratio = bounced_flux / direct_flux;
        println!(
            "lamp-lit furnace ρ={rho}, {bounces} bounces: bounced/direct flux {ratio:.4}, ρ+…+ρ¹⁶ = {series:.4}"
        );
        assert!(
            (ratio / series - 1.0).abs() < 0.01,
            "ρ={rho}: bounced/direct {ratio} against {series}"
        );
    }
}

/// A double-sided emissive panel hung 1 cm under a white ceiling: its back lights the ceiling,
/// and that light bounces between the ceiling and the panel's back. Two plates this close
/// exchange nearly all their light (form factor ≈ 1), so after N bounces the ceiling above the
/// panel's middle holds E_d · Σ_{k ≤ N/2} (ρ_c ρ_p)^k of bounced light over its direct E_d
/// (odd bounces add nothing there: the panel's back holds no direct light). While backs were
/// black to bounce rays a Cornell box's ceiling got 0.18 lux of bounced light there where
/// Cycles has 134.
#[test]
fn a_double_sided_panel_under_a_ceiling_bounces_light_off_its_back() {
    let (rho_ceiling, rho_panel) = (0.8f32, 0.7f32);
    let mut builder = SceneBuilder::new();
    let white = builder.material("white", [rho_ceiling, rho_ceiling, rho_ceiling, 1.0]);
    let glow = builder.emissive_material(
        "glow",
        [rho_panel, rho_panel, rho_panel, 1.0],
        [1.0; 3],
        100.0,
        true,
    );
    let mut ceiling = relight_scenegen::quad_facing(3.0, 3.0, [0.0, -1.0, 0.0]);
    for p in &mut ceiling.positions {
        p[1] += 2.0;
    }
    let ceiling = builder.mesh("ceiling", &ceiling, white);
    builder.node("ceiling", ceiling, Transform::IDENTITY, None);
    let panel = builder.mesh(
        "panel",
        &relight_scenegen::quad_facing(1.0, 1.0, [0.0, -1.0, 0.0]),
        glow,
    );
    builder.node("panel", panel, Transform::at([0.0, 1.99, 0.0]), None);
    let case = write(&builder);
    let scene = support::load(&case.path, 128, 16);
    let bounces = 4;
    let baked = support::bake_scene(&scene, &options(bounces));
    let indirect = baked.indirect.as_ref().expect("bounced light");
    assert!(
        !indirect.field.back_of.is_empty(),
        "the panel has back cells"
    );
    let panel_mesh = baked
        .meshes
        .iter()
        .position(|m| m.name == "panel")
        .expect("panel") as u32;
    assert!(
        indirect
            .field
            .back_of
            .iter()
            .all(|&front| indirect.field.cell_mesh[front as usize] == panel_mesh),
        "only the double-sided panel has back cells"
    );
    let (total, direct) = total_and_direct(&baked);
    // The ceiling above the panel's middle: the central 0.5 m of the 3 m ceiling.
    let above: Vec<usize> = mesh_texels(&baked, "ceiling")
        .into_iter()
        .filter(|(_, uv)| uv.iter().all(|c| (0.42..0.58).contains(c)))
        .map(|(t, _)| t)
        .collect();
    assert!(!above.is_empty());
    let mean = |map: &LightMap| {
        above.iter().map(|&t| rgb(map, t)[1] as f64).sum::<f64>() / above.len() as f64
    };
    let (e_total, e_direct) = (mean(&total), mean(&direct));
    let exchange = (rho_ceiling * rho_panel) as f64;
    let expected: f64 = (1..=bounces / 2).map(|k| exchange.powi(k as i32)).sum();
    let ratio = (e_total - e_direct) / e_direct;
    println!(
        "ceiling over the panel: direct {e_direct:.1} lux, bounced/direct {ratio:.3} (two plates: {expected:.3})"
    );
    assert!(
        e_direct > 100.0,
        "the panel's back lights the ceiling: {e_direct}"
    );
    assert!(
        (ratio / expected - 1.0).abs() < 0.1,
        "bounced/direct {ratio} against {expected}"
    );
}

//! Bounced light where it can go wrong: the furnace (energy over many bounces), colour
//! bleeding, leaks through a wall one texel thick and across charts packed side by side, and
//! bounds: no negative, non-finite or runaway texel.

use std::path::PathBuf;

use crate::support;

use relight_core::bake::{Bake, BakeOptions};
use relight_core::cache::{term_weights, Model, TileIndex};
use relight_core::compose;
use relight_core::lightmap::LightMap;
use relight_core::scene::Scene;
use relight_core::state::LightingState;
use relight_scenegen::{
    box_mesh, quad, room, DirectionalLight, MeshData, PointLight, SceneBuilder, Transform,
};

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

fn options(bounces: u32) -> BakeOptions {
    BakeOptions {
        subsamples: 1,
        area_samples: 16,
        bounces,
        indirect_samples: 128,
        indirect_cell: 4,
        ..BakeOptions::default()
    }
}

/// The initial state's light map, and its direct part alone.
fn total_and_direct(baked: &Bake) -> (LightMap, LightMap) {
    let index = TileIndex::new(baked);
    let state = LightingState::initial(baked.lights.len(), baked.objects.len());
    let total = compose::compose_state(baked, &index, &state, Model::Exact);
    let weights = term_weights(baked, &state, Model::Exact);
    let direct = compose::compose_atlas(baked, &index, &weights, &state.visible);
    for map in [&total, &direct] {
        assert!(
            map.rgba.iter().all(|v| v.is_finite() && *v >= 0.0),
            "negative or non-finite texel"
        );
    }
    (total, direct)
}

/// Texels owned by the mesh named `name`, with their UV in that mesh's own TEXCOORD_1.
fn mesh_texels(baked: &Bake, name: &str) -> Vec<(usize, [f32; 2])> {
    let mesh = baked
        .meshes
        .iter()
        .position(|m| m.name == name)
        .unwrap_or_else(|| panic!("no mesh {name}")) as u32;
    let [su, sv, ou, ov] = baked.meshes[mesh as usize].uv_scale_offset;
    let width = baked.atlas.width as usize;
    baked
        .texel_mesh
        .iter()
        .enumerate()
        .filter(|(_, &m)| m == mesh)
        .map(|(texel, _)| {
            let x = ((texel % width) as f32 + 0.5) / baked.atlas.width as f32;
            let y = ((texel / width) as f32 + 0.5) / baked.atlas.height as f32;
            (texel, [(x - ou) / su, (y - ov) / sv])
        })
        .collect()
}

fn rgb(map: &LightMap, texel: usize) -> [f32; 3] {
    [
        map.rgba[texel * 4],
        map.rgba[texel * 4 + 1],
        map.rgba[texel * 4 + 2],
    ]
}

/// A 4 × 4 m white floor (node and mesh `floor`), a 4 × 2 m red wall standing at x = −1
/// facing +x (`wall`), and a 400 cd lamp 1.5 m above the floor's centre.
fn red_wall_beside_a_white_floor() -> SceneBuilder {
    let mut builder = SceneBuilder::new();
    let white = builder.material("white", [0.8, 0.8, 0.8, 1.0]);
    let red = builder.material("red", [0.8, 0.1, 0.1, 1.0]);
    let floor = builder.mesh("floor", &quad(4.0, 4.0), white);
    builder.node("floor", floor, Transform::IDENTITY, None);
    let mut wall = relight_scenegen::quad_facing(4.0, 2.0, [1.0, 0.0, 0.0]);
    for p in &mut wall.positions {
        p[0] -= 1.0;
        p[1] += 1.0;
    }
    let wall = builder.mesh("wall", &wall, red);
    builder.node("wall", wall, Transform::IDENTITY, None);
    builder.point_light(
        "lamp",
        &PointLight {
            color: [1.0; 3],
            intensity_cd: 400.0,
            range: None,
            position: [0.0, 1.5, 0.0],
        },
        None,
    );
    builder
}

/// The six inner faces of a `size` room (floor at y = 0) moved by `offset`, as meshes and
/// nodes named `{prefix}floor`, `{prefix}ceiling`, … of `material`.
fn add_room(
    builder: &mut SceneBuilder,
    prefix: &str,
    size: [f32; 3],
    offset: [f32; 3],
    material: relight_scenegen::MaterialId,
) {
    let faces = room(size);
    for (name, mut mesh) in [
        ("floor", faces.floor),
        ("ceiling", faces.ceiling),
        ("back", faces.back),
        ("front", faces.front),
        ("left", faces.left),
        ("right", faces.right),
    ] {
        for p in &mut mesh.positions {
            for (coordinate, shift) in p.iter_mut().zip(offset) {
                *coordinate += shift;
            }
        }
        let name = format!("{prefix}{name}");
        let mesh = builder.mesh(name.clone(), &mesh, material);
        builder.node(name, mesh, Transform::IDENTITY, None);
    }
}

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

/// A white floor beside a red wall, lit from above: the floor's bounced light is red, by
/// about the wall's red-to-green albedo ratio (8) or more (light that bounced twice off the
/// wall is redder still); no texel's bounced light exceeds the brightest direct light times
/// Σ_{k≤N} ρ_max^k.
#[test]
fn a_red_wall_bleeds_red_onto_a_white_floor_within_bounds() {
    let builder = red_wall_beside_a_white_floor();
    let case = write(&builder);
    let scene = support::load(&case.path, 64, 16);
    let bounces = 3;
    let baked = support::bake_scene(&scene, &options(bounces));
    let (total, direct) = total_and_direct(&baked);
    let (mut red_sum, mut green_sum) = (0.0f64, 0.0f64);
    for (texel, _) in mesh_texels(&baked, "floor") {
        let (t, d) = (rgb(&total, texel), rgb(&direct, texel));
        red_sum += (t[0] - d[0]) as f64;
        green_sum += (t[1] - d[1]) as f64;
    }
    let ratio = red_sum / green_sum;
    println!("floor's bounced light R/G = {ratio:.2} (wall albedo ratio 8)");
    assert!(red_sum > 0.0 && ratio > 7.0, "R/G {ratio}");

    let peak_direct = direct.rgba.iter().fold(0.0f32, |m, v| m.max(*v));
    let bound = peak_direct * (1..=bounces).map(|k| 0.8f32.powi(k as i32)).sum::<f32>();
    for texel in 0..baked.texel_mesh.len() {
        let (t, d) = (rgb(&total, texel), rgb(&direct, texel));
        for channel in 0..3 {
            let bounced = t[channel] - d[channel];
            assert!(
                (-1e-3..=bound).contains(&bounced),
                "texel {texel}: bounced {bounced} outside [0, {bound}]"
            );
        }
    }
}

/// The same, with the wall and the floor one mesh of two materials (as a Cornell box's walls
/// often are): each cell reflects with its own material's albedo, not the mesh's mean, so the
/// red part's cells are red, the white part's white, and the floor's bounced light is as red
/// as it is with two meshes.
#[test]
fn a_red_wall_bleeds_red_onto_a_white_floor_of_the_same_mesh() {
    let mut builder = red_wall_beside_a_white_floor();
    // One atlas for both, so that their TEXCOORD_1 do not overlap once they are one mesh.
    builder.pack_shared_atlas(64, 3).expect("the two quads fit");
    let case = write(&builder);
    // The wall's primitive moves into the floor's mesh; the wall's node leaves the scene.
    let mut gltf: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&case.path).expect("read")).expect("json");
    let wall_primitive = gltf["meshes"][1]["primitives"][0].clone();
    gltf["meshes"][0]["primitives"]
        .as_array_mut()
        .expect("primitives")
        .push(wall_primitive);
    let nodes = gltf["scenes"][0]["nodes"].as_array_mut().expect("nodes");
    nodes.retain(|node| gltf_node_name(&case.path, node) != Some("wall".into()));
    std::fs::write(&case.path, serde_json::to_vec(&gltf).expect("json")).expect("write");
    let scene = support::load(&case.path, 64, 16);
    assert_eq!(scene.meshes.len(), 1, "one mesh of two materials");
    let bounces = 3;
    let baked = support::bake_scene(&scene, &options(bounces));
    let indirect = baked.indirect.as_ref().expect("bounced light");
    let ratio = |rgb: &[f32; 3]| rgb[0] / rgb[1].max(1e-6);
    let red_cells = indirect
        .cell_albedo
        .iter()
        .filter(|a| ratio(a) > 7.9)
        .count();
    let white_cells = indirect
        .cell_albedo
        .iter()
        .filter(|a| (ratio(a) - 1.0).abs() < 1e-3)
        .count();
    assert!(
        red_cells > 0 && white_cells > 0 && red_cells + white_cells == indirect.cell_albedo.len(),
        "cells red {red_cells}, white {white_cells} of {} (none may take the mean)",
        indirect.cell_albedo.len()
    );
    let (total, direct) = total_and_direct(&baked);
    let (mut red_sum, mut green_sum) = (0.0f64, 0.0f64);
    for (texel, &cell) in indirect.field.texel_cell.iter().enumerate() {
        let white = indirect
            .cell_albedo
            .get(cell as usize)
            .is_some_and(|a| (ratio(a) - 1.0).abs() < 1e-3);
        if white {
            let (t, d) = (rgb(&total, texel), rgb(&direct, texel));
            red_sum += (t[0] - d[0]) as f64;
            green_sum += (t[1] - d[1]) as f64;
        }
    }
    let bleed = red_sum / green_sum;
    println!("one mesh: the floor's bounced light R/G = {bleed:.2} (wall albedo ratio 8)");
    assert!(red_sum > 0.0 && bleed > 7.0, "R/G {bleed}");
}

/// The `name` of glTF node `node` (an index into the file's `nodes`).
fn gltf_node_name(path: &std::path::Path, node: &serde_json::Value) -> Option<String> {
    let gltf: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(path).ok()?).ok()?;
    gltf["nodes"][node.as_u64()? as usize]["name"]
        .as_str()
        .map(String::from)
}

/// A 4 × 2 × 2 m room split at x = 0 by a wall 1 cm thick (less than a texel), a lamp in
/// the left half: the right half of the floor (one mesh with the left half) gets nothing,
/// neither direct nor bounced light.
#[test]
fn no_light_leaks_through_a_wall_thinner_than_a_texel() {
    let mut builder = SceneBuilder::new();
    let white = builder.material("white", [0.8, 0.8, 0.8, 1.0]);
    add_room(&mut builder, "", [4.0, 2.0, 2.0], [0.0; 3], white);
    let divider = builder.mesh("divider", &box_mesh([0.01, 2.0, 2.0]), white);
    builder.node("divider", divider, Transform::at([0.0, 1.0, 0.0]), None);
    builder.point_light(
        "lamp",
        &PointLight {
            color: [1.0; 3],
            intensity_cd: 200.0,
            range: None,
            position: [-1.0, 1.0, 0.0],
        },
        None,
    );
    let case = write(&builder);
    let scene = support::load(&case.path, 128, 16);
    let baked = support::bake_scene(&scene, &options(3));
    let (total, _) = total_and_direct(&baked);
    let floor = mesh_texels(&baked, "floor");
    let lit_left = floor
        .iter()
        .filter(|(_, uv)| uv[0] < 0.45)
        .map(|&(t, _)| rgb(&total, t)[1])
        .fold(0.0f32, f32::max);
    let leaked_right = floor
        .iter()
        .filter(|(_, uv)| uv[0] > 0.55)
        .map(|&(t, _)| rgb(&total, t)[1])
        .fold(0.0f32, f32::max);
    println!("thin wall: left floor up to {lit_left:.1} lux, right floor up to {leaked_right:e}");
    assert!(lit_left > 10.0, "the lit side is lit: {lit_left}");
    assert_eq!(leaked_right, 0.0, "light leaked through the wall");
}

/// One mesh with two charts side by side in its light-map square: chart A faces a bright
/// emissive wall, chart B lies in a closed box no light reaches. No texel of B gets light,
/// so bounced light does not cross the chart edge.
#[test]
fn bounced_light_does_not_bleed_across_a_chart_edge() {
    let mut builder = SceneBuilder::new();
    let white = builder.material("white", [0.8, 0.8, 0.8, 1.0]);
    let glow = builder.emissive_material("glow", [0.8; 4], [1.0; 3], 500.0, false);
    // Chart A: x ∈ [-3, -1], y = 0, facing +Y, under an emitter; chart B: x ∈ [1, 3] inside
    // a closed box. UV: A in u ∈ [0, 0.5), B in u ∈ [0.5, 1], touching at u = 0.5.
    let mut pair = MeshData::default();
    for (x0, u0) in [(-3.0f32, 0.0f32), (1.0, 0.5)] {
        let first = pair.positions.len() as u32;
        for (dx, dz, du, dv) in [
            (0.0, -1.0, 0.0, 0.0),
            (2.0, -1.0, 0.5, 0.0),
            (2.0, 1.0, 0.5, 1.0),
            (0.0, 1.0, 0.0, 1.0),
        ] {
            pair.positions.push([x0 + dx, 0.0, dz]);
            pair.normals.push([0.0, 1.0, 0.0]);
            pair.uv0.push([u0 + du, dv]);
            pair.uv1.push([u0 + du, dv]);
        }
        pair.indices
            .extend([first, first + 2, first + 1, first, first + 3, first + 2]);
    }
    let pair = builder.mesh("pair", &pair, white);
    builder.node("pair", pair, Transform::IDENTITY, None);
    let mut emitter = relight_scenegen::quad_facing(2.0, 2.0, [0.0, -1.0, 0.0]);
    for p in &mut emitter.positions {
        p[0] -= 2.0;
        p[1] += 0.5;
    }
    let emitter = builder.mesh("emitter", &emitter, glow);
    builder.node("emitter", emitter, Transform::IDENTITY, None);
    add_room(
        &mut builder,
        "box_",
        [2.4, 0.6, 2.4],
        [2.0, -0.01, 0.0],
        white,
    );
    let case = write(&builder);
    let scene = support::load(&case.path, 128, 16);
    let baked = support::bake_scene(&scene, &options(3));
    let (total, _) = total_and_direct(&baked);
    let texels = mesh_texels(&baked, "pair");
    let chart_a = texels
        .iter()
        .filter(|(_, uv)| uv[0] < 0.5)
        .map(|&(t, _)| rgb(&total, t)[1])
        .fold(0.0f32, f32::max);
    let chart_b = texels
        .iter()
        .filter(|(_, uv)| uv[0] > 0.5)
        .map(|&(t, _)| rgb(&total, t)[1])
        .fold(0.0f32, f32::max);
    println!("chart edge: chart A up to {chart_a:.1} lux, chart B up to {chart_b:e}");
    assert!(chart_a > 100.0, "chart A is lit: {chart_a}");
    assert_eq!(chart_b, 0.0, "bounced light crossed the chart edge");
}

/// A sun over a floor with a box: the box's shadowed faces get bounced light only, and the
/// bake with `--bounces 0` has none of it (direct light is unchanged by bounces).
#[test]
fn bounces_zero_is_direct_light_only_and_bounces_add_to_it() {
    let mut builder = SceneBuilder::new();
    let white = builder.material("white", [0.8, 0.8, 0.8, 1.0]);
    let floor = builder.mesh("floor", &quad(6.0, 6.0), white);
    builder.node("floor", floor, Transform::IDENTITY, None);
    let cube = builder.mesh("cube", &box_mesh([1.0, 1.0, 1.0]), white);
    builder.node("cube", cube, Transform::at([0.0, 0.5, 0.0]), None);
    builder.directional_light(
        "sun",
        &DirectionalLight {
            color: [1.0; 3],
            illuminance_lux: 1000.0,
            direction: [-1.0, -0.5, 0.0],
        },
        None,
    );
    let case = write(&builder);
    let scene = support::load(&case.path, 64, 16);
    let direct_only = support::bake_scene(&scene, &options(0));
    let bounced = support::bake_scene(&scene, &options(2));
    assert!(direct_only.indirect.is_none());
    let (total0, direct0) = total_and_direct(&direct_only);
    let (total2, direct2) = total_and_direct(&bounced);
    assert_eq!(total0.rgba, direct0.rgba, "bounces 0 adds nothing");
    assert_eq!(
        direct0.rgba, direct2.rgba,
        "bounces leave direct light as it was"
    );
    let gained: f32 = mesh_texels(&bounced, "cube")
        .iter()
        .map(|&(t, _)| rgb(&total2, t)[1] - rgb(&direct2, t)[1])
        .sum();
    assert!(gained > 0.0, "the cube gets bounced light from the floor");
}

/// A closed 2 m white room lit by a point light at its centre: in the floor's corners the
/// bounced light is no brighter than in the middle of the floor (a corner sees two walls
/// close up, but no more light than the middle does; a leak or a gain at chart edges would
/// show there first).
#[test]
fn a_corner_is_not_brighter_than_its_walls() {
    let mut builder = SceneBuilder::new();
    let white = builder.material("white", [0.7, 0.7, 0.7, 1.0]);
    add_room(&mut builder, "", [2.0, 2.0, 2.0], [0.0; 3], white);
    builder.point_light(
        "lamp",
        &PointLight {
            color: [1.0; 3],
            intensity_cd: 100.0,
            range: None,
            position: [0.0, 1.0, 0.0],
        },
        None,
    );
    let case = write(&builder);
    let scene = support::load(&case.path, 128, 16);
    let baked = support::bake_scene(&scene, &options(3));
    let (total, direct) = total_and_direct(&baked);
    let bounced = |texel: usize| rgb(&total, texel)[1] - rgb(&direct, texel)[1];
    let floor = mesh_texels(&baked, "floor");
    let mean_where = |keep: &dyn Fn([f32; 2]) -> bool| {
        let picked: Vec<f32> = floor
            .iter()
            .filter(|(_, uv)| keep(*uv))
            .map(|&(t, _)| bounced(t))
            .collect();
        assert!(!picked.is_empty());
        picked.iter().sum::<f32>() / picked.len() as f32
    };
    let near = |v: f32| !(0.08..=0.92).contains(&v);
    let corner = mean_where(&|uv| {
        near(uv[0]) && near(uv[1]) && (0.0..=1.0).contains(&uv[0]) && (0.0..=1.0).contains(&uv[1])
    });
    let middle = mean_where(&|uv| (0.4..0.6).contains(&uv[0]) && (0.4..0.6).contains(&uv[1]));
    println!(
        "room: bounced light in the floor's corners {corner:.2} lux, in its middle {middle:.2} lux"
    );
    assert!(corner > 0.0 && middle > 0.0);
    assert!(
        corner <= 1.05 * middle,
        "a corner is brighter than the middle: {corner} > {middle}"
    );
}

/// The bake reports exactly `progress_units` of progress, with bounces and without.
#[test]
fn progress_adds_up_to_its_units() {
    let scene = support::load(&support::repo_path("scenes/cornell.gltf"), 32, 8);
    for bounces in [0, 2] {
        let options = BakeOptions {
            subsamples: 1,
            area_samples: 1,
            indirect_samples: 4,
            bounces,
            ..BakeOptions::default()
        };
        let done = std::sync::atomic::AtomicU64::new(0);
        relight_core::bake::bake(&scene, &options, &|n| {
            done.fetch_add(n, std::sync::atomic::Ordering::Relaxed);
        });
        assert_eq!(
            done.into_inner(),
            relight_core::bake::progress_units(&scene, &options),
            "bounces {bounces}"
        );
    }
}

/// The Cornell box built as third-party files build it (`relight_scenegen::cornell_box`: the
/// walls one mesh of three materials, a double-sided panel 1 cm under the ceiling, two
/// toggleable boxes) composes exactly what a rebake of each state gives: back cells, cells
/// cut around the panel's bright patch and per-material albedo change no contract. The box
/// faces towards the red wall get redder bounced light than green, those towards the green
/// wall greener.
#[test]
fn the_cornell_box_composes_exactly_in_every_state_with_its_colours_apart() {
    let case = write(&relight_scenegen::cornell_box());
    let scene = support::load(&case.path, 128, 32);
    let options = BakeOptions {
        subsamples: 1,
        area_samples: 4,
        bounces: 3,
        indirect_samples: 64,
        ..BakeOptions::default()
    };
    let baked = support::bake_scene(&scene, &options);
    let indirect = baked.indirect.as_ref().expect("bounced light");
    assert!(
        !indirect.field.back_of.is_empty(),
        "the panel has back cells"
    );
    for mask in 0..4u32 {
        let mut state = LightingState::initial(baked.lights.len(), baked.objects.len());
        state.visible = vec![mask & 1 != 0, mask & 2 != 0];
        let reference = relight_core::bake::rebake(&scene, &options, &state);
        let composed = support::compose_state(&baked, &state, Model::Exact);
        let (worst, texel) = support::worst_relative_error(&reference, &composed, 1e-6);
        assert!(
            worst <= 1e-5,
            "boxes {:?}: compose differs from rebake by {worst:e} at texel {texel}",
            state.visible
        );
    }
    let (total, direct) = total_and_direct(&baked);
    // The short box's faces that look at the walls (x = −1 red, x = +1 green), by where
    // their texels' bounced light comes from: a face's red-to-green ratio.
    let texel_map = relight_core::bake::TexelMap::build(&scene, &options);
    let slots = texel_map.slots_per_texel();
    let short_box = baked
        .meshes
        .iter()
        .position(|m| m.name == "short_box")
        .expect("short box") as u32;
    let mut sums = [[0.0f64; 2]; 2]; // [facing −X, facing +X] × [R, G]
    for (texel, &mesh) in baked.texel_mesh.iter().enumerate() {
        if mesh != short_box || texel_map.source[texel] as usize != texel {
            continue;
        }
        let Some(&triangle) = texel_map.slot_triangle[texel * slots..(texel + 1) * slots]
            .iter()
            .find(|&&t| t != u32::MAX)
        else {
            continue;
        };
        let normal = scene.triangles[triangle as usize].cross().normalize();
        let side = if normal.x < -0.9 {
            0
        } else if normal.x > 0.9 {
            1
        } else {
            continue;
        };
        let (t, d) = (rgb(&total, texel), rgb(&direct, texel));
        sums[side][0] += (t[0] - d[0]) as f64;
        sums[side][1] += (t[1] - d[1]) as f64;
    }
    let towards_red = sums[0][0] / sums[0][1];
    let towards_green = sums[1][0] / sums[1][1];
    println!("short box: bounced R/G towards the red wall {towards_red:.2}, towards the green {towards_green:.2}");
    assert!(
        towards_red > 1.2 && towards_green < 0.8,
        "R/G towards red {towards_red}, towards green {towards_green}"
    );
}

//! Leaks: no light through a wall thinner than a texel, none across the edge between two
//! charts packed side by side, and no corner brighter than the middle of its floor.

use crate::support;

use relight_scenegen::{box_mesh, MeshData, PointLight, SceneBuilder, Transform};

use super::{add_room, mesh_texels, options, rgb, total_and_direct, write};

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

//! Colour bleeding: a red wall's bounced light on a white floor is red (two meshes, or one
//! mesh of two materials) and bounded, and the Cornell box as third-party files build it
//! composes exactly with each box face coloured by the wall it looks at.

use crate::support;

use relight_core::bake::BakeOptions;
use relight_core::cache::Model;
use relight_core::state::LightingState;
use relight_scenegen::{quad, PointLight, SceneBuilder, Transform};

use super::{mesh_texels, options, rgb, total_and_direct, write};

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

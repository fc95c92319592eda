//! The base colour texture where light bounces: a cell reflects with the texture sampled at
//! its own texels, not with one mean per material. A floor red on one half and white on the
//! other tints the bounced light on a white wall beside it red only above the red half.

use crate::support;

use std::path::Path;

use relight::bake::BakeOptions;
use relight::cache::Model;
use relight::state::LightingState;
use relight_scenegen::{quad, quad_facing, PointLight, SceneBuilder, Transform};
use serde_json::json;

fn options(bounces: u32) -> BakeOptions {
    BakeOptions {
        subsamples: 1,
        dilation: 0,
        bounces,
        indirect_samples: 128,
        ..support::fast_options()
    }
}

/// A 2 m floor whose 2 × 1 texture is red for x < 0 and white for x > 0, a white wall at
/// z = −1 facing it, a lamp above the floor.
fn red_white_scene(dir: &Path) -> std::path::PathBuf {
    let mut builder = SceneBuilder::new();
    let white = builder.material("white", [0.8, 0.8, 0.8, 1.0]);
    let textured = builder.material("floor", [1.0, 1.0, 1.0, 1.0]);
    let floor = builder.mesh("floor", &quad(2.0, 2.0), textured);
    builder.node("floor", floor, Transform::IDENTITY, None);
    let wall = builder.mesh("wall", &quad_facing(2.0, 2.0, [0.0, 0.0, 1.0]), white);
    builder.node("wall", wall, Transform::at([0.0, 1.0, -1.0]), None);
    builder.point_light(
        "lamp",
        &PointLight {
            color: [1.0; 3],
            intensity_cd: 20.0,
            range: None,
            position: [0.0, 1.5, 0.5],
        },
        None,
    );
    let path = dir.join("room.gltf");
    builder.write_gltf(&path).expect("write scene");
    let mut png = Vec::new();
    image::ImageEncoder::write_image(
        image::codecs::png::PngEncoder::new(&mut png),
        &[255, 0, 0, 255, 255, 255],
        2,
        1,
        image::ExtendedColorType::Rgb8,
    )
    .expect("encode png");
    std::fs::write(dir.join("halves.png"), png).expect("write png");
    let mut gltf: serde_json::Value =
        serde_json::from_slice(&std::fs::read(&path).expect("read")).expect("json");
    gltf["images"] = json!([{ "uri": "halves.png" }]);
    gltf["samplers"] = json!([{ "magFilter": 9728, "minFilter": 9728 }]);
    gltf["textures"] = json!([{ "source": 0, "sampler": 0 }]);
    let materials = gltf["materials"].as_array_mut().expect("materials");
    let floor = materials
        .iter_mut()
        .find(|m| m["name"] == "floor")
        .expect("floor material");
    floor["pbrMetallicRoughness"]["baseColorTexture"] = json!({ "index": 0 });
    std::fs::write(&path, serde_json::to_vec(&gltf).expect("json")).expect("write gltf");
    path
}

#[test]
fn bounced_light_takes_the_colour_of_the_texture_half_it_comes_from() {
    let dir = support::temp_dir();
    let path = red_white_scene(dir.path());
    let scene = support::load(&path, 128, 32);
    let wall = |bounces| {
        let baked = support::bake_scene(&scene, &options(bounces));
        let state = LightingState::initial(baked.lights.len(), baked.objects.len());
        support::mesh_texels(
            &scene,
            &support::compose_state(&baked, &state, Model::Exact),
            "wall",
        )
    };
    let (direct, bounced) = (wall(0), wall(1));
    // Bounced (R, G) on the wall's lower part, left (above red) and right (above white).
    let (mut left, mut right) = ([0.0f32; 2], [0.0f32; 2]);
    for ((p, with), (_, without)) in bounced.iter().zip(&direct) {
        if p.y > 0.6 || p.x.abs() < 0.4 {
            continue;
        }
        let side = if p.x < 0.0 { &mut left } else { &mut right };
        side[0] += with[0] - without[0];
        side[1] += with[1] - without[1];
    }
    let (left_ratio, right_ratio) = (left[1] / left[0], right[1] / right[0]);
    println!(
        "wall bounce G/R: above the red half {left_ratio:.3}, above the white half {right_ratio:.3}"
    );
    assert!(left[0] > 0.0 && right[0] > 0.0, "{left:?} {right:?}");
    assert!(
        left_ratio < 0.75 * right_ratio,
        "above red G/R {left_ratio}, above white {right_ratio}"
    );
}

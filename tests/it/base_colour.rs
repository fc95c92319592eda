//! The base colour texture where light bounces: a cell reflects with the texture sampled at
//! its own texels, not with one mean per material. A floor red on one half and white on the
//! other tints the bounced light on a white wall beside it red only above the red half.

use crate::support;

use std::path::Path;

use relight_core::bake::BakeOptions;
use relight_core::cache::Model;
use relight_core::state::LightingState;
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

/// The room of `red_white_scene` with an untextured floor whose COLOR_0 (normalized RGBA8) is
/// red at its x < 0 corners and white at its x > 0 ones, interpolated between.
fn vertex_coloured_scene(dir: &Path) -> std::path::PathBuf {
    let path = red_white_scene(dir);
    let mut gltf: serde_json::Value =
        serde_json::from_slice(&std::fs::read(&path).expect("read")).expect("json");
    let materials = gltf["materials"].as_array_mut().expect("materials");
    let floor = materials
        .iter_mut()
        .find(|m| m["name"] == "floor")
        .expect("floor material");
    floor["pbrMetallicRoughness"]
        .as_object_mut()
        .expect("pbr")
        .remove("baseColorTexture");
    let colours: Vec<u8> = quad(2.0, 2.0)
        .positions
        .iter()
        .flat_map(|p| {
            if p[0] < 0.0 {
                [255, 0, 0, 255]
            } else {
                [255, 255, 255, 255]
            }
        })
        .collect();
    support::handmade::add_colour_accessor(&mut gltf, "floor", &colours, "VEC4");
    std::fs::write(&path, serde_json::to_vec(&gltf).expect("json")).expect("write gltf");
    path
}

/// Bounced G/R on the wall's lower part, above the floor's left (x < 0) and right halves.
fn wall_bounce_green_over_red(path: &Path) -> (f32, f32) {
    let scene = support::load(path, 128, 32);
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
    assert!(left[0] > 0.0 && right[0] > 0.0, "{left:?} {right:?}");
    (left[1] / left[0], right[1] / right[0])
}

#[test]
fn bounced_light_takes_the_colour_of_the_texture_half_it_comes_from() {
    let dir = support::temp_dir();
    let (left_ratio, right_ratio) = wall_bounce_green_over_red(&red_white_scene(dir.path()));
    println!(
        "wall bounce G/R: above the red half {left_ratio:.3}, above the white half {right_ratio:.3}"
    );
    assert!(
        left_ratio < 0.75 * right_ratio,
        "above red G/R {left_ratio}, above white {right_ratio}"
    );
}

/// COLOR_0 multiplies the base colour where light bounces (glTF: factor × texture × COLOR_0),
/// and the mesh's mean albedo with it.
#[test]
fn bounced_light_takes_the_colour_of_the_vertex_colours_it_comes_from() {
    let dir = support::temp_dir();
    let path = vertex_coloured_scene(dir.path());
    let scene = support::load(&path, 128, 32);
    let floor = scene
        .meshes
        .iter()
        .find(|m| m.name == "floor")
        .expect("floor");
    // Mean of COLOR_0 over the floor: R 1, G and B ½ (red and white corners in equal area).
    let [r, g, b] = floor.albedo;
    assert!(
        (r - 1.0).abs() < 1e-4 && (g - 0.5).abs() < 1e-4 && (b - 0.5).abs() < 1e-4,
        "{:?}",
        floor.albedo
    );
    let (left_ratio, right_ratio) = wall_bounce_green_over_red(&path);
    println!(
        "wall bounce G/R: above the reddened half {left_ratio:.3}, above the whiter half \
         {right_ratio:.3}"
    );
    assert!(
        left_ratio < 0.75 * right_ratio,
        "above red G/R {left_ratio}, above white {right_ratio}"
    );
}

/// A COLOR_0 the baker cannot read (VEC2) is refused, naming the accessor and the mesh.
#[test]
fn a_colour_attribute_of_the_wrong_type_is_refused_by_name() {
    let dir = support::temp_dir();
    let path = red_white_scene(dir.path());
    let mut gltf: serde_json::Value =
        serde_json::from_slice(&std::fs::read(&path).expect("read")).expect("json");
    support::handmade::add_colour_accessor(&mut gltf, "floor", &[255; 8], "VEC2");
    std::fs::write(&path, serde_json::to_vec(&gltf).expect("json")).expect("write gltf");
    let error = relight_core::scene::load_scene(&path, &Default::default())
        .expect_err("refused")
        .to_string();
    assert!(
        error.contains("COLOR_0") && error.contains("floor"),
        "{error}"
    );
}

/// A `KHR_materials_pbrSpecularGlossiness` material (required) bakes with its diffuse factor ×
/// diffuse texture as the albedo, as the metallic-roughness base colour would: the same floor
/// texture and the same bounced light.
#[test]
fn a_specular_glossiness_material_reflects_its_diffuse_colour() {
    let dir = support::temp_dir();
    let metal_rough = red_white_scene(dir.path());
    let spec_gloss = dir.path().join("spec_gloss.gltf");
    let mut gltf: serde_json::Value =
        serde_json::from_slice(&std::fs::read(&metal_rough).expect("read")).expect("json");
    for material in gltf["materials"].as_array_mut().expect("materials") {
        let pbr = material["pbrMetallicRoughness"].take();
        let mut extension = json!({ "diffuseFactor": pbr["baseColorFactor"].clone() });
        if !pbr["baseColorTexture"].is_null() {
            extension["diffuseTexture"] = pbr["baseColorTexture"].clone();
        }
        material
            .as_object_mut()
            .expect("an object")
            .remove("pbrMetallicRoughness");
        material["extensions"] = json!({ "KHR_materials_pbrSpecularGlossiness": extension });
    }
    let mut used = gltf["extensionsUsed"]
        .as_array()
        .cloned()
        .unwrap_or_default();
    used.push(json!("KHR_materials_pbrSpecularGlossiness"));
    gltf["extensionsUsed"] = json!(used);
    gltf["extensionsRequired"] = json!(["KHR_materials_pbrSpecularGlossiness"]);
    std::fs::write(&spec_gloss, serde_json::to_vec(&gltf).expect("json")).expect("write");

    let load = |path: &Path| support::load(path, 64, 16);
    let (expected, found) = (load(&metal_rough), load(&spec_gloss));
    let albedo = |scene: &relight_core::scene::Scene, name: &str| {
        scene
            .meshes
            .iter()
            .find(|m| m.name == name)
            .unwrap_or_else(|| panic!("mesh {name}"))
            .albedo
    };
    for mesh in ["floor", "wall"] {
        assert_eq!(albedo(&found, mesh), albedo(&expected, mesh), "{mesh}");
    }
    // Not the default white: the texture's red half is in the floor's mean.
    let floor = albedo(&found, "floor");
    assert!(floor[0] > 1.5 * floor[1], "{floor:?}");
    assert_eq!(
        wall_bounce_green_over_red(&spec_gloss),
        wall_bounce_green_over_red(&metal_rough)
    );
}

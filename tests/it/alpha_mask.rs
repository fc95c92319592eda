//! Alpha-tested materials (alphaMode MASK, and BLEND taken as MASK at 0.5): light passes where
//! alpha = baseColorFactor.a × baseColorTexture.a × COLOR_0.a < alphaCutoff, for shadow rays and bounce
//! rays alike. A striped fence between a lamp and a floor casts a striped shadow.

use crate::support;

use std::path::{Path, PathBuf};

use relight_core::bake::{self, BakeOptions};
use relight_core::cache::Model;
use relight_core::lightmap::LightMap;
use relight_core::scene::Scene;
use relight_core::state::LightingState;
use relight_scenegen::{quad, quad_facing, PointLight, SceneBuilder, Transform};
use serde_json::json;

const LAMP_CD: f32 = 10.0;
const LAMP_HEIGHT: f32 = 2.0;

fn options(bounces: u32) -> BakeOptions {
    BakeOptions {
        subsamples: 1,
        dilation: 0,
        bounces,
        ..support::fast_options()
    }
}

/// Writes an 8 × 1 RGBA PNG whose alpha runs `alphas` (colour white) beside `path`.
fn write_png(path: &Path, alphas: &[u8; 8]) {
    let pixels: Vec<u8> = alphas.iter().flat_map(|&a| [255, 255, 255, a]).collect();
    let mut png = Vec::new();
    image::ImageEncoder::write_image(
        image::codecs::png::PngEncoder::new(&mut png),
        &pixels,
        8,
        1,
        image::ExtendedColorType::Rgba8,
    )
    .expect("encode png");
    std::fs::write(path, png).expect("write png");
}

/// Gives material `material` of the glTF at `path` the texture `uri` (nearest filtering)
/// and `alpha_mode`.
fn texture_material(path: &Path, material: &str, uri: &str, alpha_mode: &str) {
    let mut json: serde_json::Value =
        serde_json::from_slice(&std::fs::read(path).expect("read gltf")).expect("gltf json");
    json["images"] = json!([{ "uri": uri }]);
    json["samplers"] = json!([{ "magFilter": 9728, "minFilter": 9728 }]);
    json["textures"] = json!([{ "source": 0, "sampler": 0 }]);
    let materials = json["materials"].as_array_mut().expect("materials");
    let entry = materials
        .iter_mut()
        .find(|m| m["name"] == material)
        .expect("the material");
    entry["pbrMetallicRoughness"]["baseColorTexture"] = json!({ "index": 0 });
    entry["alphaMode"] = json!(alpha_mode);
    std::fs::write(path, serde_json::to_vec(&json).expect("json")).expect("write gltf");
}

/// A 2 m floor, a 1 m fence at y = 1 facing down whose texture's alpha runs `alphas` along +X, a lamp of
/// `LAMP_CD` cd at (0, 2, 0); optionally a ceiling at y = 2.5 facing down.
fn fence_scene(
    dir: &Path,
    alphas: &[u8; 8],
    alpha_mode: &str,
    toggleable: bool,
    ceiling: bool,
) -> PathBuf {
    let mut builder = SceneBuilder::new();
    let grey = builder.material("grey", [0.8, 0.8, 0.8, 1.0]);
    let floor = builder.mesh("floor", &quad(2.0, 2.0), grey);
    builder.node("floor", floor, Transform::IDENTITY, None);
    let fence_material = builder.material("fence", [1.0, 1.0, 1.0, 1.0]);
    // Facing the floor: from above (the ceiling) only its black back is seen.
    let fence = builder.mesh(
        "fence",
        &quad_facing(1.0, 1.0, [0.0, -1.0, 0.0]),
        fence_material,
    );
    let extras = toggleable.then(|| json!({ "relight_toggleable": true }));
    builder.node("fence", fence, Transform::at([0.0, 1.0, 0.0]), extras);
    if ceiling {
        let top = builder.mesh("ceiling", &quad_facing(2.0, 2.0, [0.0, -1.0, 0.0]), grey);
        builder.node("ceiling", top, Transform::at([0.0, 2.5, 0.0]), None);
    }
    builder.point_light(
        "lamp",
        &PointLight {
            color: [1.0; 3],
            intensity_cd: LAMP_CD,
            range: None,
            position: [0.0, LAMP_HEIGHT, 0.0],
        },
        None,
    );
    let path = dir.join("fence.gltf");
    builder.write_gltf(&path).expect("write scene");
    write_png(&dir.join("stripes.png"), alphas);
    texture_material(&path, "fence", "stripes.png", alpha_mode);
    path
}

/// Every texel of mesh `name` with its world position and red value.
fn texels_of(scene: &Scene, map: &LightMap, name: &str) -> Vec<(glam::Vec3, f32)> {
    support::mesh_texels(scene, map, name)
        .into_iter()
        .map(|(p, rgb)| (p, rgb[0]))
        .collect()
}

/// Checks the floor under the fence: the stripe the lamp's ray to a floor point crosses
/// (x_fence = x / 2, u = x_fence + 1/2, stripe ⌊8u⌋) decides dark or lit as I·h/d³ (within
/// 3 %: a texel's sample point is not exactly its centre at a chart's edge).
fn assert_striped_shadow(scene: &Scene, map: &LightMap, alphas: &[u8; 8], cutoff: f32) {
    let (mut dark, mut lit) = (0usize, 0usize);
    for (p, value) in texels_of(scene, map, "floor") {
        let u = p.x / 2.0 + 0.5;
        let stripe = (u * 8.0).floor();
        // Keep a texel away from the stripe edges (1/8 in u is 0.25 m on the floor).
        if (u * 8.0 - stripe - 0.5).abs() > 0.3 || !(0.0..8.0).contains(&stripe) {
            continue;
        }
        let opaque = alphas[stripe as usize] as f32 / 255.0 >= cutoff;
        let d = (glam::Vec3::new(0.0, LAMP_HEIGHT, 0.0) - p).length();
        let expected = LAMP_CD * LAMP_HEIGHT / d.powi(3);
        if opaque {
            assert!(
                value == 0.0,
                "floor at {p} behind an opaque stripe: {value} lux"
            );
            dark += 1;
        } else {
            let error = (value - expected).abs() / expected;
            assert!(
                error < 0.03,
                "floor at {p} behind a cut-out: {value} lux, expected {expected}"
            );
            lit += 1;
        }
    }
    println!("fence shadow: {dark} dark texels, {lit} lit texels checked");
    assert!(dark > 50 && lit > 50, "{dark} dark, {lit} lit");
}

const STRIPES: [u8; 8] = [255, 255, 0, 0, 255, 255, 0, 0];

#[test]
fn a_masked_fence_casts_a_fence_shaped_shadow() {
    let dir = support::temp_dir();
    let path = fence_scene(dir.path(), &STRIPES, "MASK", false, false);
    let scene = support::load(&path, 128, 32);
    let baked = support::bake_scene(&scene, &options(0));
    let state = LightingState::initial(baked.lights.len(), baked.objects.len());
    let map = support::compose_state(&baked, &state, Model::Exact);
    assert_striped_shadow(&scene, &map, &STRIPES, 0.5);
}

/// COLOR_0's alpha multiplies the texture's: an opaque fence whose vertex alpha runs from 0 at
/// x = −½ to 1 at x = +½ lets the lamp through where it is below the cutoff, its x < 0 half.
#[test]
fn vertex_alpha_cuts_the_fence_where_it_falls_below_the_cutoff() {
    let dir = support::temp_dir();
    let path = fence_scene(dir.path(), &[255; 8], "MASK", false, false);
    let mut gltf: serde_json::Value =
        serde_json::from_slice(&std::fs::read(&path).expect("read")).expect("json");
    let colours: Vec<u8> = quad_facing(1.0, 1.0, [0.0, -1.0, 0.0])
        .positions
        .iter()
        .flat_map(|p| [255, 255, 255, if p[0] < 0.0 { 0 } else { 255 }])
        .collect();
    support::handmade::add_colour_accessor(&mut gltf, "fence", &colours, "VEC4");
    std::fs::write(&path, serde_json::to_vec(&gltf).expect("json")).expect("write gltf");
    let scene = support::load(&path, 128, 32);
    let baked = support::bake_scene(&scene, &options(0));
    let state = LightingState::initial(baked.lights.len(), baked.objects.len());
    let map = support::compose_state(&baked, &state, Model::Exact);
    // Stripe by stripe, the alpha the fence has there: below ½ on its x < 0 half only.
    let effective = [0, 0, 0, 0, 255, 255, 255, 255];
    assert_striped_shadow(&scene, &map, &effective, 0.5);
}

#[test]
fn a_blended_toggleable_fence_is_masked_at_one_half_and_compose_equals_rebake() {
    // Alphas 0.6 and 0.4: BLEND is MASK at 0.5, so 0.6 blocks and 0.4 passes.
    let alphas = [153, 153, 102, 102, 153, 153, 102, 102];
    let dir = support::temp_dir();
    let path = fence_scene(dir.path(), &alphas, "BLEND", true, false);
    let scene = support::load(&path, 128, 32);
    assert!(
        scene.report.notes.iter().any(|n| n.contains("BLEND")),
        "{:?}",
        scene.report.notes
    );
    let baked = support::bake_scene(&scene, &options(1));
    let mut state = LightingState::initial(baked.lights.len(), baked.objects.len());
    for shown in [true, false] {
        state.visible[0] = shown;
        let composed = support::compose_state(&baked, &state, Model::Exact);
        let reference = bake::rebake(&scene, &options(1), &state);
        let (error, at) = support::worst_relative_error(&reference, &composed, 1e-6);
        assert!(error < 1e-5, "fence shown {shown}: {error:e} at texel {at}");
        if shown {
            let direct = support::compose_state(
                &support::bake_scene(&scene, &options(0)),
                &state,
                Model::Exact,
            );
            assert_striped_shadow(&scene, &direct, &alphas, 0.5);
        }
    }
}

/// Mean bounced light on the ceiling: the light map with one bounce less the direct one.
fn ceiling_bounce(path: &Path) -> f32 {
    let scene = support::load(path, 128, 32);
    let map = |bounces| {
        let baked = support::bake_scene(&scene, &options(bounces));
        let state = LightingState::initial(baked.lights.len(), baked.objects.len());
        texels_of(
            &scene,
            &support::compose_state(&baked, &state, Model::Exact),
            "ceiling",
        )
    };
    let (direct, bounced) = (map(0), map(1));
    let sum: f32 = bounced.iter().zip(&direct).map(|(b, d)| b.1 - d.1).sum();
    sum / direct.len().max(1) as f32
}

#[test]
fn bounce_rays_pass_where_the_fence_is_cut_out() {
    // A fully cut-out fence lets the floor's bounced light reach the ceiling as if it were
    // not there; a fully opaque one (of the same file, alpha 1) stops it.
    let clear = support::temp_dir();
    let open = ceiling_bounce(&fence_scene(clear.path(), &[0; 8], "MASK", false, true));
    let solid = support::temp_dir();
    let closed = ceiling_bounce(&fence_scene(solid.path(), &[255; 8], "MASK", false, true));
    println!("ceiling bounced light: cut-out fence {open:.4} lux, opaque fence {closed:.4} lux");
    assert!(open > 0.05, "no bounced light reached the ceiling: {open}");
    assert!(open > 2.0 * closed, "{open} vs {closed}");
}

//! An emissive texture modulates emission point by point: a panel whose texture is white on
//! one half and black on the other lights a floor as a panel of only the white half does.

use crate::support;

use std::path::{Path, PathBuf};

use relight_core::bake::BakeOptions;
use relight_core::cache::Model;
use relight_core::state::LightingState;
use relight_scenegen::{quad, quad_facing, SceneBuilder, Transform};
use serde_json::json;

fn options() -> BakeOptions {
    BakeOptions {
        subsamples: 1,
        dilation: 0,
        bounces: 0,
        area_samples: 64,
        ..support::fast_options()
    }
}

/// An emissive texture: width, height, RGB8 texels row by row.
type EmissiveImage = (u32, u32, Vec<u8>);

/// A 3 m floor under a downward panel at y = 0.3: `width` × `depth` m centred at x = `x`, with
/// the emissive texture `texels` if given.
fn panel_scene(
    dir: &Path,
    (width, depth): (f32, f32),
    x: f32,
    texels: Option<EmissiveImage>,
) -> PathBuf {
    let mut builder = SceneBuilder::new();
    let grey = builder.material("grey", [0.5, 0.5, 0.5, 1.0]);
    let floor = builder.mesh("floor", &quad(3.0, 3.0), grey);
    builder.node("floor", floor, Transform::IDENTITY, None);
    let glow = builder.emissive_material("glow", [0.5, 0.5, 0.5, 1.0], [1.0; 3], 10.0, false);
    let panel = builder.mesh("panel", &quad_facing(width, depth, [0.0, -1.0, 0.0]), glow);
    builder.node("panel", panel, Transform::at([x, 0.3, 0.0]), None);
    let path = dir.join("panel.gltf");
    builder.write_gltf(&path).expect("write scene");
    if let Some((w, h, texels)) = texels {
        give_glow_emissive_texture(&path, "half.png", (w, h, texels));
    }
    path
}

/// Writes `image` as the PNG `file` beside the glTF at `path` and makes it the emissive
/// texture (nearest filtering) of the material named "glow".
fn give_glow_emissive_texture(path: &Path, file: &str, (width, height, texels): EmissiveImage) {
    let mut png = Vec::new();
    image::ImageEncoder::write_image(
        image::codecs::png::PngEncoder::new(&mut png),
        &texels,
        width,
        height,
        image::ExtendedColorType::Rgb8,
    )
    .expect("encode png");
    let dir = path.parent().expect("the scene's folder");
    std::fs::write(dir.join(file), png).expect("write png");
    let mut gltf: serde_json::Value =
        serde_json::from_slice(&std::fs::read(path).expect("read")).expect("json");
    gltf["images"] = json!([{ "uri": file }]);
    gltf["samplers"] = json!([{ "magFilter": 9728, "minFilter": 9728 }]);
    gltf["textures"] = json!([{ "source": 0, "sampler": 0 }]);
    let materials = gltf["materials"].as_array_mut().expect("materials");
    let glow = materials
        .iter_mut()
        .find(|m| m["name"] == "glow")
        .expect("glow material");
    glow["emissiveTexture"] = json!({ "index": 0 });
    std::fs::write(path, serde_json::to_vec(&gltf).expect("json")).expect("write gltf");
}

/// The floor's texels: world position and composed RGB.
fn floor_texels(path: &Path) -> Vec<(glam::Vec3, [f32; 3])> {
    let scene = support::load(path, 128, 32);
    let baked = support::bake_scene(&scene, &options());
    let state = LightingState::initial(baked.lights.len(), baked.objects.len());
    let map = support::compose_state(&baked, &state, Model::Exact);
    support::mesh_texels(&scene, &map, "floor")
}

/// Mean floor irradiance (red) over x ∈ [x0, x1], |z| < 0.4.
fn floor_means(path: &Path, ranges: &[(f32, f32)]) -> Vec<f32> {
    let texels = floor_texels(path);
    ranges
        .iter()
        .map(|&(x0, x1)| {
            let inside: Vec<f32> = texels
                .iter()
                .filter(|(p, _)| p.x > x0 && p.x < x1 && p.z.abs() < 0.4)
                .map(|(_, rgb)| rgb[0])
                .collect();
            assert!(inside.len() > 20, "{} texels in {x0}..{x1}", inside.len());
            inside.iter().sum::<f32>() / inside.len() as f32
        })
        .collect()
}

#[test]
fn the_emissive_texture_lights_only_where_it_is_bright() {
    // Under the white half, under the black half, and beyond it.
    let ranges = [(-0.45, -0.05), (0.05, 0.45), (0.7, 1.2)];
    let textured = support::temp_dir();
    let half = support::temp_dir();
    // The texture's left texel (u < 1/2, x < 0) white, its right one black.
    let with_texture = floor_means(
        &panel_scene(
            textured.path(),
            (1.0, 1.0),
            0.0,
            Some((2, 1, vec![255, 255, 255, 0, 0, 0])),
        ),
        &ranges,
    );
    let half_panel = floor_means(&panel_scene(half.path(), (0.5, 1.0), -0.25, None), &ranges);
    println!("floor lux (white half, black half, beyond): textured panel {with_texture:?}, half panel {half_panel:?}");
    for (textured, half) in with_texture.iter().zip(&half_panel) {
        let error = (textured - half).abs() / half;
        assert!(error < 0.05, "textured {textured} vs half panel {half}");
    }
    assert!(
        with_texture[1] < 0.6 * with_texture[0],
        "under the black half {} vs the white half {}",
        with_texture[1],
        with_texture[0]
    );
}

/// Two downward panels over the 3 m floor, a 1 m one and a 12.5 cm one, both centred at
/// y = 0.3 (the one that does not emit a tenth of a millimetre above the one that does, so it
/// blocks nothing): the same meshes either way, so the same atlas. With `texels`, the large
/// panel emits through that 16 × 16 texture; without, the small panel emits, untextured.
fn two_panel_scene(dir: &Path, texels: Option<Vec<u8>>) -> PathBuf {
    let mut builder = SceneBuilder::new();
    let grey = builder.material("grey", [0.5, 0.5, 0.5, 1.0]);
    let floor = builder.mesh("floor", &quad(3.0, 3.0), grey);
    builder.node("floor", floor, Transform::IDENTITY, None);
    let glow = builder.emissive_material("glow", [0.5, 0.5, 0.5, 1.0], [1.0; 3], 10.0, false);
    let (large_material, small_material) = if texels.is_some() {
        (glow, grey)
    } else {
        (grey, glow)
    };
    let down = [0.0, -1.0, 0.0];
    let large = builder.mesh("large", &quad_facing(1.0, 1.0, down), large_material);
    let small = builder.mesh("small", &quad_facing(0.125, 0.125, down), small_material);
    let (large_y, small_y) = if texels.is_some() {
        (0.3, 0.3001)
    } else {
        (0.3001, 0.3)
    };
    builder.node("large", large, Transform::at([0.0, large_y, 0.0]), None);
    builder.node("small", small, Transform::at([0.0, small_y, 0.0]), None);
    let path = dir.join("panels.gltf");
    builder.write_gltf(&path).expect("write scene");
    if let Some(texels) = texels {
        give_glow_emissive_texture(&path, "spot.png", (16, 16, texels));
    }
    path
}

/// Emission is sampled texel by texel: a 1 m panel whose 16 × 16 emissive texture is black but
/// for its central 2 × 2 texels lights the floor as a 12.5 cm panel there does, texel for texel
/// and at the same sample count. Sampling the panel's two triangles uniformly would spend 63 of
/// every 64 samples on black and leave most floor texels at 0 and a few far too bright.
#[test]
fn a_mostly_black_emissive_texture_is_sampled_where_it_is_bright() {
    let side = 16usize;
    let mut texels = vec![0u8; side * side * 3];
    for row in 7..9 {
        for column in 7..9 {
            let at = (row * side + column) * 3;
            texels[at..at + 3].copy_from_slice(&[255, 255, 255]);
        }
    }
    let textured = support::temp_dir();
    let small = support::temp_dir();
    let from_texture = floor_texels(&two_panel_scene(textured.path(), Some(texels)));
    let from_small_panel = floor_texels(&two_panel_scene(small.path(), None));
    assert_eq!(from_texture.len(), from_small_panel.len());
    let (mut squared_error, mut sum, mut count, mut black) = (0.0f64, 0.0f64, 0usize, 0usize);
    let mut textured_sum = 0.0f64;
    for ((p, textured), (q, reference)) in from_texture.iter().zip(&from_small_panel) {
        assert!(
            (*p - *q).length() < 1e-5,
            "texels in the same place: {p} {q}"
        );
        // Where the panel lights the floor strongly (within 0.5 m of the centre).
        if p.x.abs() > 0.5 || p.z.abs() > 0.5 {
            continue;
        }
        textured_sum += textured[0] as f64;
        squared_error += ((textured[0] - reference[0]) as f64).powi(2);
        sum += reference[0] as f64;
        count += 1;
        black += usize::from(textured[0] == 0.0);
    }
    let mean = sum / count as f64;
    let textured_mean = textured_sum / count as f64;
    let relative_rmse = (squared_error / count as f64).sqrt() / mean;
    println!(
        "{count} floor texels, mean {mean:.3} lux (textured {textured_mean:.3}): textured panel \
         vs 12.5 cm panel relative RMSE {relative_rmse:.4}, {black} black texels"
    );
    assert!(count > 200, "{count} texels");
    assert_eq!(black, 0, "texels the bright texels should light");
    assert!(relative_rmse < 0.05, "relative RMSE {relative_rmse}");
}

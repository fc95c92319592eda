//! An emissive texture modulates emission point by point: a panel whose texture is white on
//! one half and black on the other lights a floor as a panel of only the white half does.

use crate::support;

use std::path::{Path, PathBuf};

use relight::bake::BakeOptions;
use relight::cache::Model;
use relight::state::LightingState;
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

/// A 3 m floor under a downward panel at y = 0.3: `width` × 1 m centred at x = `x`, with the
/// 2 × 1 emissive texture `texels` (RGB) if given.
fn panel_scene(dir: &Path, width: f32, x: f32, texels: Option<[u8; 6]>) -> PathBuf {
    let mut builder = SceneBuilder::new();
    let grey = builder.material("grey", [0.5, 0.5, 0.5, 1.0]);
    let floor = builder.mesh("floor", &quad(3.0, 3.0), grey);
    builder.node("floor", floor, Transform::IDENTITY, None);
    let glow = builder.emissive_material("glow", [0.5, 0.5, 0.5, 1.0], [1.0; 3], 10.0, false);
    let panel = builder.mesh("panel", &quad_facing(width, 1.0, [0.0, -1.0, 0.0]), glow);
    builder.node("panel", panel, Transform::at([x, 0.3, 0.0]), None);
    let path = dir.join("panel.gltf");
    builder.write_gltf(&path).expect("write scene");
    if let Some(texels) = texels {
        let mut png = Vec::new();
        image::ImageEncoder::write_image(
            image::codecs::png::PngEncoder::new(&mut png),
            &texels,
            2,
            1,
            image::ExtendedColorType::Rgb8,
        )
        .expect("encode png");
        std::fs::write(dir.join("half.png"), png).expect("write png");
        let mut gltf: serde_json::Value =
            serde_json::from_slice(&std::fs::read(&path).expect("read")).expect("json");
        gltf["images"] = json!([{ "uri": "half.png" }]);
        gltf["samplers"] = json!([{ "magFilter": 9728, "minFilter": 9728 }]);
        gltf["textures"] = json!([{ "source": 0, "sampler": 0 }]);
        let materials = gltf["materials"].as_array_mut().expect("materials");
        let glow = materials
            .iter_mut()
            .find(|m| m["name"] == "glow")
            .expect("glow material");
        glow["emissiveTexture"] = json!({ "index": 0 });
        std::fs::write(&path, serde_json::to_vec(&gltf).expect("json")).expect("write gltf");
    }
    path
}

/// Mean floor irradiance (red) over x ∈ [x0, x1], |z| < 0.4.
fn floor_means(path: &Path, ranges: &[(f32, f32)]) -> Vec<f32> {
    let scene = support::load(path, 128, 32);
    let baked = support::bake_scene(&scene, &options());
    let state = LightingState::initial(baked.lights.len(), baked.objects.len());
    let map = support::compose_state(&baked, &state, Model::Exact);
    let texels = support::mesh_texels(&scene, &map, "floor");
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
        &panel_scene(textured.path(), 1.0, 0.0, Some([255, 255, 255, 0, 0, 0])),
        &ranges,
    );
    let half_panel = floor_means(&panel_scene(half.path(), 0.5, -0.25, None), &ranges);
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

//! `export` writes the poster's representation, and it is the poster's model: recomputing
//! L = B + Σ_l I_l · max(0, C_l − Σ_{m visible} S_{m→l}) from the EXR layers alone gives the
//! poster's-model compose of the same bake.

use crate::support;

use std::collections::HashMap;

use exr::prelude::*;
use relight_core::cache::Model;
use relight_core::state::{LightSetting, LightingState};

/// Layer name → full-atlas RGB, placed by each layer's data window.
fn read_layers(path: &std::path::Path, width: usize, height: usize) -> HashMap<String, Vec<f32>> {
    let image = read()
        .no_deep_data()
        .largest_resolution_level()
        .all_channels()
        .all_layers()
        .all_attributes()
        .from_file(path)
        .expect("export reads back");
    let mut layers = HashMap::new();
    for layer in &image.layer_data {
        let name = layer
            .attributes
            .layer_name
            .as_ref()
            .map(|n| n.to_string())
            .unwrap_or_default();
        let (x0, y0) = (
            layer.attributes.layer_position.x() as usize,
            layer.attributes.layer_position.y() as usize,
        );
        let size = layer.size;
        let mut rgb = vec![0.0f32; width * height * 3];
        for channel in &layer.channel_data.list {
            let offset = match channel.name.to_string().as_str() {
                "R" => 0,
                "G" => 1,
                "B" => 2,
                _ => continue,
            };
            for (i, value) in channel.sample_data.values_as_f32().enumerate() {
                let (x, y) = (x0 + i % size.width(), y0 + i / size.width());
                rgb[(y * width + x) * 3 + offset] = value;
            }
        }
        layers.insert(name, rgb);
    }
    layers
}

#[test]
fn poster_layers_recompose_the_paper_model() {
    let scene = support::load(&support::repo_path("scenes/cornell.gltf"), 128, 16);
    // The poster's layers are direct light (it has no bounced light).
    let options = relight_core::bake::BakeOptions {
        bounces: 0,
        ..support::fast_options()
    };
    let baked = support::bake_scene(&scene, &options);
    let dir = support::temp_dir();
    let path = dir.path().join("layers.exr");
    let count = relight_core::store::export::export_poster_exr(&baked, &path).unwrap();
    let (w, h) = (baked.atlas.width as usize, baked.atlas.height as usize);
    let layers = read_layers(&path, w, h);
    assert_eq!(layers.len(), count);
    assert!(layers.contains_key("B"));

    let mut lights = vec![LightSetting::default(); baked.lights.len()];
    lights[0].intensity = [2.0, 1.0, 0.5];
    let state = LightingState {
        lights,
        visible: vec![true, true, false, true],
    };
    let composed = support::compose_state(&baked, &state, Model::Poster);
    let mut worst = 0.0f32;
    for texel in 0..w * h {
        if composed.rgba[texel * 4 + 3] == 0.0 {
            continue; // a hidden object's texel
        }
        for channel in 0..3 {
            let mut value = layers["B"][texel * 3 + channel];
            for (l, light) in baked.lights.iter().enumerate() {
                let Some(c) = layers.get(&format!("C({})", light.name)) else {
                    continue;
                };
                let mut net = c[texel * 3 + channel];
                for (m, object) in baked.objects.iter().enumerate() {
                    if let (true, Some(s)) = (
                        state.visible[m],
                        layers.get(&format!("S({}->{})", object.name, light.name)),
                    ) {
                        net -= s[texel * 3 + channel];
                    }
                }
                value += state.lights[l].intensity[channel] * net.max(0.0);
            }
            let expected = composed.rgba[texel * 4 + channel];
            worst = worst.max((value - expected).abs() / (expected.abs() + 1e-3));
        }
    }
    println!("poster layers vs paper compose: worst relative difference {worst:e}");
    assert!(worst < 1e-4, "{worst}");
}

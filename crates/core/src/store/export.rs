//! `export`: the poster's representation of a bake, as named layers of one EXR file that any
//! EXR tool reads: `B` (the global base map), `C(light)` for every modifiable light (its light
//! with every toggleable object removed) and `S(object->light)` for every object that takes
//! light away from a light. Each layer covers only the tiles where it is non-zero (its data
//! window), in linear lux, f32 RGB.
//!
//! From our terms: C_l = Σ_{terms of l with P = ∅} v, and S_{m→l} = Σ_{terms of l, P = ∅, m ∈ A} v
//! (what m's presence alone removes). Terms whose light needs an object present (P ≠ ∅, an
//! emissive toggleable mesh) have no place in the poster's model and are left out.

use std::collections::BTreeMap;
use std::path::Path;

use exr::prelude::*;

use super::StoreError;
use crate::bake::Bake;

/// A layer under construction: RGB blocks keyed by tile.
type LayerTiles = BTreeMap<u32, Vec<f32>>;

fn add_block(layer: &mut LayerTiles, tile: u32, values: &[f32]) {
    let sum = layer.entry(tile).or_insert_with(|| vec![0.0; values.len()]);
    sum.iter_mut().zip(values).for_each(|(s, v)| *s += v);
}

/// The poster's layers as (name, tiles), in a fixed order: B, every C, every S.
pub fn poster_layers(bake: &Bake) -> Vec<(String, LayerTiles)> {
    let mut base = LayerTiles::new();
    for block in &bake.base {
        add_block(&mut base, block.tile, bake.block(block));
    }
    let mut per_light: Vec<LayerTiles> = vec![LayerTiles::new(); bake.lights.len()];
    let mut shadows: BTreeMap<(u32, u32), LayerTiles> = BTreeMap::new();
    for term in bake.terms.iter().filter(|t| t.condition.present.is_empty()) {
        for block in &term.blocks {
            add_block(
                &mut per_light[term.light as usize],
                block.tile,
                bake.block(block),
            );
            for &object in &term.condition.absent {
                add_block(
                    shadows.entry((object, term.light)).or_default(),
                    block.tile,
                    bake.block(block),
                );
            }
        }
    }
    let mut layers = vec![("B".to_string(), base)];
    for (light, tiles) in per_light.into_iter().enumerate() {
        if !bake.lights[light].in_base {
            layers.push((format!("C({})", bake.lights[light].name), tiles));
        }
    }
    for ((object, light), tiles) in shadows {
        layers.push((
            format!(
                "S({}->{})",
                bake.objects[object as usize].name, bake.lights[light as usize].name
            ),
            tiles,
        ));
    }
    layers
}

/// Writes the poster's layers to one multi-layer EXR.
pub fn export_poster_exr(bake: &Bake, path: &Path) -> std::result::Result<usize, StoreError> {
    let atlas = bake.atlas;
    let size = atlas.tile_size as usize;
    let mut layers = Vec::new();
    for (name, tiles) in poster_layers(bake) {
        // Data window: the bounding rectangle of the layer's tiles (one texel for an empty layer).
        let (mut x0, mut y0, mut x1, mut y1) = (usize::MAX, usize::MAX, 0, 0);
        for &tile in tiles.keys() {
            let (x, y) = atlas.tile_origin(tile);
            let (x, y) = (x as usize, y as usize);
            x0 = x0.min(x);
            y0 = y0.min(y);
            x1 = x1.max((x + size).min(atlas.width as usize));
            y1 = y1.max((y + size).min(atlas.height as usize));
        }
        if tiles.is_empty() {
            (x0, y0, x1, y1) = (0, 0, 1, 1);
        }
        let (width, height) = (x1 - x0, y1 - y0);
        let mut pixels = vec![0.0f32; width * height * 3];
        for (&tile, values) in &tiles {
            let (tx, ty) = atlas.tile_origin(tile);
            let (tx, ty) = (tx as usize, ty as usize);
            for ly in 0..size {
                for lx in 0..size {
                    let (x, y) = (tx + lx, ty + ly);
                    if x >= x1 || y >= y1 {
                        continue;
                    }
                    let dst = ((y - y0) * width + (x - x0)) * 3;
                    let src = (ly * size + lx) * 3;
                    pixels[dst..dst + 3].copy_from_slice(&values[src..src + 3]);
                }
            }
        }
        let mut attributes = LayerAttributes::named(name.as_str());
        attributes.layer_position = Vec2(x0 as i32, y0 as i32);
        let channels = SpecificChannels::rgb(move |position: Vec2<usize>| {
            let i = (position.y() * width + position.x()) * 3;
            (pixels[i], pixels[i + 1], pixels[i + 2])
        });
        layers.push(Layer::new(
            Vec2(width, height),
            attributes,
            Encoding::FAST_LOSSLESS,
            channels,
        ));
    }
    let count = layers.len();
    let display = IntegerBounds::from_dimensions(Vec2(atlas.width as usize, atlas.height as usize));
    let image = Image::from_layers(ImageAttributes::new(display), layers);
    let mut bytes = std::io::Cursor::new(Vec::new());
    image
        .write()
        .to_buffered(&mut bytes)
        .map_err(|e| StoreError::Io {
            path: path.into(),
            source: std::io::Error::other(e.to_string()),
        })?;
    crate::files::write_atomic(path, bytes.get_ref()).map_err(|error| StoreError::Io {
        path: path.into(),
        source: error.source,
    })?;
    Ok(count)
}

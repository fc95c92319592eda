//! Compositing: the light map of a state, one tile at a time, from the bake's terms.
//!
//! Exact model: L(x) = B(x) + Σ_terms w_term · v_term(x). Poster's model: L(x) = B(x) +
//! Σ_l max(0, Σ_{terms of l} w_term · v_term(x)) (weights from `cache::weights`). Texels of a
//! hidden object are masked: RGBA (0, 0, 0, 0); every other texel has alpha 1.

pub mod bounce;
pub mod changed_passes;

use rayon::prelude::*;

use crate::bake::Bake;
use crate::cache::tile_index::NO_OBJECT;
use crate::cache::{term_weights, Model, TermWeights, TileIndex};
use crate::lightmap::LightMap;
use crate::state::LightingState;

/// Composes tile `tile` into `out` (tile_size² RGBA texels, row-major). Alpha is coverage:
/// 1 on charts and their gutters, 0 on texels no chart covers and on hidden objects' texels
/// (whose light is 0 too); texels past the atlas edge are left 0 with alpha 1.
pub fn compose_tile(
    bake: &Bake,
    index: &TileIndex,
    weights: &TermWeights,
    visible: &[bool],
    tile: u32,
    out: &mut [f32],
) {
    let size = bake.atlas.tile_size as usize;
    let texels = size * size;
    debug_assert_eq!(out.len(), texels * 4);
    let mut rgb = vec![0.0f32; texels * 3];
    if let Some(offset) = index.tile_base[tile as usize] {
        rgb.copy_from_slice(&bake.data[offset as usize..offset as usize + texels * 3]);
    }
    let terms = &index.tile_terms[tile as usize];
    match weights.model {
        Model::Exact => {
            for tile_term in terms {
                let w = weights.per_term[tile_term.term as usize];
                if w == [0.0; 3] {
                    continue;
                }
                let values =
                    &bake.data[tile_term.offset as usize..tile_term.offset as usize + texels * 3];
                accumulate(&mut rgb, values, w);
            }
        }
        Model::Poster => {
            // Terms are sorted by light: sum each light's group, clamp it at 0, add it.
            let mut group = vec![0.0f32; texels * 3];
            let mut start = 0;
            while start < terms.len() {
                let light = terms[start].light;
                let end = start
                    + terms[start..]
                        .iter()
                        .take_while(|t| t.light == light)
                        .count();
                group.fill(0.0);
                for tile_term in &terms[start..end] {
                    let w = weights.per_term[tile_term.term as usize];
                    let values = &bake.data
                        [tile_term.offset as usize..tile_term.offset as usize + texels * 3];
                    accumulate(&mut group, values, w);
                }
                rgb.iter_mut()
                    .zip(&group)
                    .for_each(|(out, g)| *out += g.max(0.0));
                start = end;
            }
        }
    }
    let atlas = bake.atlas;
    let (x0, y0) = atlas.tile_origin(tile);
    for local in 0..texels {
        let (x, y) = (x0 as usize + local % size, y0 as usize + local / size);
        let inside = x < atlas.width as usize && y < atlas.height as usize;
        // Alpha is coverage: 0 on texels no chart or gutter covers, and on hidden objects'.
        let hidden = inside && {
            let texel = y * atlas.width as usize + x;
            let object = index.texel_object[texel];
            bake.texel_mesh[texel] == u32::MAX || (object != NO_OBJECT && !visible[object as usize])
        };
        let texel = &mut out[local * 4..local * 4 + 4];
        if hidden {
            texel.copy_from_slice(&[0.0; 4]);
        } else {
            texel.copy_from_slice(&[rgb[local * 3], rgb[local * 3 + 1], rgb[local * 3 + 2], 1.0]);
        }
    }
}

/// rgb += w ⊙ values, per texel.
#[inline]
fn accumulate(rgb: &mut [f32], values: &[f32], w: [f32; 3]) {
    for (out, value) in rgb.chunks_exact_mut(3).zip(values.chunks_exact(3)) {
        out[0] += w[0] * value[0];
        out[1] += w[1] * value[1];
        out[2] += w[2] * value[2];
    }
}

/// A tile as a freshly allocated RGBA buffer.
pub fn compose_tile_vec(
    bake: &Bake,
    index: &TileIndex,
    weights: &TermWeights,
    visible: &[bool],
    tile: u32,
) -> Vec<f32> {
    let size = bake.atlas.tile_size as usize;
    let mut out = vec![0.0f32; size * size * 4];
    compose_tile(bake, index, weights, visible, tile, &mut out);
    out
}

/// The whole atlas for a state, every tile composed in parallel.
pub fn compose_atlas(
    bake: &Bake,
    index: &TileIndex,
    weights: &TermWeights,
    visible: &[bool],
) -> LightMap {
    let atlas = bake.atlas;
    let tiles: Vec<Vec<f32>> = (0..atlas.tile_count() as u32)
        .into_par_iter()
        .map(|tile| compose_tile_vec(bake, index, weights, visible, tile))
        .collect();
    assemble(atlas, &tiles)
}

/// The whole atlas of a state under a model: `compose_atlas` with the state's term weights,
/// plus its bounced light when the bake has any.
pub fn compose_state(
    bake: &Bake,
    index: &TileIndex,
    state: &LightingState,
    model: Model,
) -> LightMap {
    let mut map = compose_atlas(
        bake,
        index,
        &term_weights(bake, state, model),
        &state.visible,
    );
    if let Some(indirect) = &bake.indirect {
        let cells = bounce::bounced_cells(indirect, &map, &state.visible);
        bounce::add_bounced(&indirect.field, &cells, &mut map);
    }
    map
}

/// Lays tiles (RGBA, tile_size²) out as one light map.
pub fn assemble<T: AsRef<[f32]>>(atlas: crate::scene::AtlasSpec, tiles: &[T]) -> LightMap {
    let mut map = LightMap::new(atlas.width, atlas.height);
    for (tile, rgba) in tiles.iter().enumerate() {
        let (x, y) = atlas.tile_origin(tile as u32);
        map.put_tile(x, y, atlas.tile_size, rgba.as_ref());
    }
    map
}

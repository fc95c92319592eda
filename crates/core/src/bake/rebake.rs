//! The reference: bakes one state from scratch. Hidden objects are removed from the traced
//! scene, lights are scaled by their set intensity, and every sample is tested with a plain
//! any-hit query on a BVH of exactly the present geometry. It shares the texel layout and the
//! light samples with the term bake (so agreement means the terms are right), and nothing
//! else: no conditions, no terms, no compositing.
//!
//! Bounced light likewise: the same cells and bounce rays (`CellLayout`), traced against the
//! state's own geometry for the surface each ray reaches, and the bounces summed from this
//! state's own direct light. No gather table, no conditions. It is deliberately independent
//! of `compose` and `cache`: sharing them would make the comparison prove nothing.

use rayon::prelude::*;

use super::cells::CellLayout;
use super::direct_lighting::DirectLighting;
use super::raster::TexelMap;
use super::tracer::{SceneTracer, StateTracer};
use super::{emitter_of, BakeOptions};
use crate::lightmap::LightMap;
use crate::scene::Scene;
use crate::state::LightingState;

/// The light map of `state` baked from scratch (the module's reference): linear RGB
/// irradiance in lux, direct light plus `options.bounces` bounces, with alpha as `compose`
/// gives it (0, and no light, on texels no chart or gutter covers and on hidden objects').
pub fn rebake(scene: &Scene, options: &BakeOptions, state: &LightingState) -> LightMap {
    let texels = TexelMap::build(scene, options);
    let visible = &state.visible;
    let tracer = StateTracer::new(scene, visible);
    let lighting = DirectLighting::new(scene, &texels, options);
    // Per light, the factor it is scaled by in this state (static lights stay as authored,
    // an area light whose emitting object is hidden is gone).
    let factors: Vec<glam::Vec3> = scene
        .lights
        .iter()
        .zip(&state.lights)
        .map(|(light, setting)| {
            let emitter_hidden =
                emitter_of(scene, &light.kind).is_some_and(|m| !visible[m as usize]);
            if emitter_hidden {
                glam::Vec3::ZERO
            } else if light.is_static {
                glam::Vec3::ONE
            } else {
                glam::Vec3::from(setting.effective())
            }
        })
        .collect();
    let atlas = scene.atlas;
    // Alpha 0 (and no light) on texels no chart covers and on hidden objects', as compose.
    let hidden_texel = |texel: usize| match texels
        .owner_mesh
        .get(texel)
        .and_then(|&m| scene.meshes.get(m as usize))
    {
        None => true,
        Some(mesh) => mesh.object.is_some_and(|object| !visible[object as usize]),
    };
    let rows: Vec<Vec<f32>> = (0..atlas.height)
        .into_par_iter()
        .map(|y| {
            let mut row = vec![0.0f32; atlas.width as usize * 4];
            for x in 0..atlas.width {
                let texel = (y * atlas.width + x) as usize;
                let hidden = hidden_texel(texel);
                let out = &mut row[x as usize * 4..x as usize * 4 + 4];
                if hidden {
                    out.copy_from_slice(&[0.0; 4]);
                    continue;
                }
                let mut sum = glam::Vec3::ZERO;
                lighting.for_each_sample(texel, |sample| {
                    let factor = factors[sample.light as usize];
                    if factor != glam::Vec3::ZERO && !tracer.blocked(sample.ray) {
                        sum += sample.weighted_irradiance * factor;
                    }
                });
                out.copy_from_slice(&[sum.x, sum.y, sum.z, 1.0]);
            }
            row
        })
        .collect();
    let mut map = LightMap {
        width: atlas.width,
        height: atlas.height,
        rgba: rows.concat(),
    };
    if options.bounces > 0 {
        // The layout is the bake's: cut with the whole scene's geometry, whatever the state.
        let whole_scene = SceneTracer::new(scene);
        let light = super::cell_split::unshadowed_luminance(scene, &texels, &lighting);
        let layout = CellLayout::build(
            scene,
            &texels,
            &whole_scene,
            options.indirect_cell,
            options.seed,
            lighting.ray_offset,
            lighting.far,
            &light,
        );
        let bounced = bounced_light(scene, &texels, &tracer, &layout, options, &map);
        for (texel, stencil) in layout.field.stencils.iter().enumerate() {
            if hidden_texel(texel) {
                continue;
            }
            let value = stencil.read(&bounced);
            for (out, add) in map.rgba[texel * 4..texel * 4 + 3].iter_mut().zip(value) {
                *out += add;
            }
        }
    }
    map
}

/// Per cell, the state's bounced light: X_0 the cell means of its direct light, then per
/// bounce X_{k+1}(c) = 1/M Σ_j ρ(y_j) X_k(y_j) over the surfaces y_j its rays reach in this
/// state, summed over `options.bounces` bounces.
fn bounced_light(
    scene: &Scene,
    texels: &TexelMap,
    tracer: &StateTracer,
    layout: &CellLayout,
    options: &BakeOptions,
    direct: &LightMap,
) -> Vec<[f32; 3]> {
    let cells = layout.field.cell_count();
    // Where each cell's rays land in this state, once for all bounces.
    let landings: Vec<Vec<u32>> = (0..cells as u32)
        .into_par_iter()
        .map(|cell| {
            (0..options.indirect_samples)
                .filter_map(|j| {
                    let ray = layout.bounce_ray(scene, texels, cell, j)?;
                    let hit = tracer.closest(ray)?;
                    layout.hit_cell(scene, texels, &ray, hit.triangle, hit.t)
                })
                .collect()
        })
        .collect();
    let albedo: Vec<glam::Vec3> = super::cell_albedo::cell_albedo(scene, texels, &layout.field)
        .into_iter()
        .map(glam::Vec3::from)
        .collect();
    let mut level: Vec<[f32; 3]> = layout.field.cell_means(|texel| {
        let i = texel * 4;
        [direct.rgba[i], direct.rgba[i + 1], direct.rgba[i + 2]]
    });
    let mut total = vec![[0.0f32; 3]; cells];
    let inverse = 1.0 / options.indirect_samples as f32;
    for _ in 0..options.bounces {
        level = landings
            .par_iter()
            .map(|sources| {
                let sum = sources.iter().fold(glam::Vec3::ZERO, |sum, &s| {
                    sum + albedo[s as usize] * glam::Vec3::from(level[s as usize])
                });
                (sum * inverse).to_array()
            })
            .collect();
        for (t, l) in total.iter_mut().zip(&level) {
            for channel in 0..3 {
                t[channel] += l[channel];
            }
        }
    }
    total
}

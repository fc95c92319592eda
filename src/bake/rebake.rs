//! The reference: bakes one state from scratch. Hidden objects are removed from the traced
//! scene, lights are scaled by their set intensity, and every sample is tested with a plain
//! any-hit query on a BVH of exactly the present geometry. It shares the texel layout and the
//! light samples with the term bake (so agreement means the terms are right), and nothing
//! else: no conditions, no terms, no compositing.

use rayon::prelude::*;

use super::integrator::Integrator;
use super::raster::TexelMap;
use super::tracer::StateTracer;
use super::{emitter_of, BakeOptions};
use crate::lightmap::LightMap;
use crate::scene::Scene;
use crate::state::LightingState;

pub fn rebake(scene: &Scene, options: &BakeOptions, state: &LightingState) -> LightMap {
    let texels = TexelMap::build(scene, options.subsamples, options.dilation, options.seed);
    let visible = &state.visible;
    let tracer = StateTracer::new(scene, visible);
    let integrator = Integrator::new(scene, &texels, options);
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
    let rows: Vec<Vec<f32>> = (0..atlas.height)
        .into_par_iter()
        .map(|y| {
            let mut row = vec![0.0f32; atlas.width as usize * 4];
            for x in 0..atlas.width {
                let texel = (y * atlas.width + x) as usize;
                let hidden = texels
                    .owner_mesh
                    .get(texel)
                    .and_then(|&m| scene.meshes.get(m as usize))
                    .and_then(|m| m.object)
                    .is_some_and(|object| !visible[object as usize]);
                let out = &mut row[x as usize * 4..x as usize * 4 + 4];
                if hidden {
                    out.copy_from_slice(&[0.0; 4]);
                    continue;
                }
                let mut sum = glam::Vec3::ZERO;
                integrator.for_each_sample(texel, |sample| {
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
    LightMap {
        width: atlas.width,
        height: atlas.height,
        rgba: rows.concat(),
    }
}

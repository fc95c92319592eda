//! A cheap look, per texel, at what its first bounce would gather: where that jumps, cells
//! are cut (`cell_split`), as they are where direct light jumps.
//!
//! Bounced light changes sharply where what a surface *sees* changes sharply: the ceiling
//! over a panel hung 1 cm under it sees the panel's black back, a hand's width beside the
//! panel it sees the lit room; the floor at a box's foot sees the box's side. One cell
//! across such an edge gives both sides one value (on cornell_area at 8² cells, most of the
//! bounced light's error against Cycles is the ring round the panel's outline). Direct light
//! does not show these edges, so the cut looks at the gather itself, cheaply:
//!
//!   P(t) = 1/K Σ_k L(y_k),
//!
//! K cosine-distributed probe rays from the texel's mean point (every object shown), y_k
//! the first surface met, L the unshadowed direct luminance of the texel under it
//! (`cell_split::unshadowed_luminance`; 0 when the ray leaves the scene, meets a back face
//! or no texel). P is the first bounce with no shadow and no albedo: a function of the scene
//! alone, so the cut is the same in every state and in the bake, `rebake` and every shard.
//! Then it is smoothed over each texel's 3 × 3 neighbours of the same mesh, which keeps an
//! edge and takes out most of the probes' noise.

use glam::{Vec3, Vec3A};
use obvhs::ray::Ray;
use rayon::prelude::*;

use super::texel_surface::TexelPoints;
use super::{cosine_direction, texel_under};
use crate::bake::raster::{TexelMap, NO_TEXEL};
use crate::bake::ray_tracer::{SurfaceHit, Tracer};
use crate::bake::sampled_light::ShadingPoint;
use crate::bake::sampler;
use crate::scene::Scene;

/// Probe rays per texel.
pub const PROBE_RAYS: u32 = 4;

/// What a probe pass needs besides the scene: where texels are, the light they hold, and
/// how rays are drawn.
pub(super) struct ProbeInputs<'a> {
    pub texels: &'a TexelMap,
    pub points: &'a [Option<TexelPoints>],
    /// Whether a texel joins a cell (only those are probed and smoothed over).
    pub member: &'a (dyn Fn(usize) -> Option<u32> + Sync),
    /// `cell_split::unshadowed_luminance`.
    pub light: &'a [f32],
    pub tracer: &'a dyn Tracer,
    pub seed: u32,
    pub ray_offset: f32,
    pub far: f32,
}

/// P(t) per texel, smoothed (0 on texels that join no cell), and the probe rays traced.
pub(super) fn gather_probe(scene: &Scene, inputs: &ProbeInputs) -> (Vec<f32>, u64) {
    let atlas = inputs.texels.atlas;
    let raw: Vec<Option<f32>> = (0..atlas.texel_count())
        .into_par_iter()
        .with_min_len(256)
        .map(|texel| probe_texel(scene, inputs, texel))
        .collect();
    let rays = raw.iter().flatten().count() as u64 * PROBE_RAYS as u64;
    let raw: Vec<f32> = raw.into_iter().map(|p| p.unwrap_or(0.0)).collect();
    (smooth(inputs, &raw), rays)
}

/// P(t) for one texel: its K probe rays traced as one batch (None: not probed).
fn probe_texel(scene: &Scene, inputs: &ProbeInputs, texel: usize) -> Option<f32> {
    let points = inputs.points[texel].filter(|_| (inputs.member)(texel).is_some())?;
    let normal = points.mean.normal;
    let origin = points.mean.position + normal * inputs.ray_offset;
    let rotation = sampler::unit_pair(&[inputs.seed, 0x9b0b_e000, texel as u32]);
    let rays: Vec<Ray> = (0..PROBE_RAYS)
        .map(|k| {
            let direction = cosine_direction(normal, sampler::r2(k, rotation));
            Ray::new(Vec3A::from(origin), Vec3A::from(direction), 0.0, inputs.far)
        })
        .collect();
    let mut sum = 0.0f32;
    inputs
        .tracer
        .bounce_batch(&rays, &mut |i, closest, objects| {
            // Every object shown: the nearest of the first object hit and the static hit.
            let hit = objects.first().map(|o| o.hit).or(closest);
            if let Some(hit) = hit {
                sum += light_under(scene, inputs, &rays[i], hit);
            }
        });
    Some(sum / rays.len() as f32)
}

/// L of the texel under a probe's hit: 0 on a back face or where no texel lies.
fn light_under(scene: &Scene, inputs: &ProbeInputs, ray: &Ray, hit: SurfaceHit) -> f32 {
    let surface = &scene.triangles[hit.triangle as usize];
    let point = Vec3::from(ray.origin + ray.direction * hit.t);
    let weights = surface.barycentric(point);
    let Some(shading) = ShadingPoint::on_triangle(surface, weights) else {
        return 0.0;
    };
    if Vec3::from(ray.direction).dot(shading.offset_normal) >= 0.0 {
        return 0.0;
    }
    let atlas = inputs.texels.atlas;
    let (x, y) = texel_under(atlas, surface.atlas_uv_at(weights));
    match inputs.texels.source[(y * atlas.width as i64 + x) as usize] {
        NO_TEXEL => 0.0,
        source => inputs.light[source as usize],
    }
}

/// Each member texel's mean of `raw` over its 3 × 3 neighbours of the same mesh.
fn smooth(inputs: &ProbeInputs, raw: &[f32]) -> Vec<f32> {
    let atlas = inputs.texels.atlas;
    let (width, height) = (atlas.width as i64, atlas.height as i64);
    (0..atlas.texel_count())
        .into_par_iter()
        .with_min_len(256)
        .map(|texel| {
            let Some(mesh) = (inputs.member)(texel) else {
                return 0.0;
            };
            let (x, y) = (texel as i64 % width, texel as i64 / width);
            let (mut sum, mut count) = (0.0f32, 0u32);
            for ny in (y - 1).max(0)..=(y + 1).min(height - 1) {
                for nx in (x - 1).max(0)..=(x + 1).min(width - 1) {
                    let neighbour = (ny * width + nx) as usize;
                    if (inputs.member)(neighbour) == Some(mesh) {
                        sum += raw[neighbour];
                        count += 1;
                    }
                }
            }
            sum / count.max(1) as f32
        })
        .collect()
}

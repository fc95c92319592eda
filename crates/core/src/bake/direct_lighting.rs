//! Direct lighting of texels: for one texel, every light sample it takes, as a shadow ray
//! and the irradiance that ray carries if nothing blocks it.
//!
//! A texel's value is the mean over its covered sub-texel slots of the mean over each light's
//! samples: E_texel = 1/|S| Σ_{s∈S} Σ_l 1/N_l Σ_j E_l(s, u_j) · V(s, l, j). It
//! yields each term of that sum with its weight 1/(|S|·N_l) already applied; what V is — a
//! condition on toggleable objects (bake) or a plain hit test (rebake) — is the caller's.

use glam::{Vec2, Vec3, Vec3A};
use obvhs::ray::Ray;

use super::raster::{TexelMap, NO_TEXEL, NO_TRIANGLE};
use super::sampled_light::{PreparedPoint, SampledLight, ShadingPoint};
use super::sampler;
use super::BakeOptions;
use crate::scene::Scene;

/// Every light of a scene readied for sampling over a texel map, with the lengths that shape
/// the shadow rays: what yields each texel's light samples (`for_each_sample`).
pub struct DirectLighting<'a> {
    /// The scene lit.
    pub scene: &'a Scene,
    /// The texel map whose sub-texel slots are lit.
    pub texels: &'a TexelMap,
    /// Each of the scene's lights readied for sampling, in `Scene::lights` order.
    pub lights: Vec<SampledLight>,
    /// Distance bounce rays and the cells' visibility tests start off a surface
    /// (`BakeOptions::ray_offset` × the scene's diagonal). Shadow rays do not use it: they
    /// start off by the float error of their own point (`ray_spawn`).
    pub ray_offset: f32,
    /// Closest distance at which a point or spot light's 1/d² is evaluated (and an area
    /// light's, where it is sampled by area).
    pub min_distance: f32,
    /// Length of shadow rays towards directional lights (beyond the whole scene).
    pub far: f32,
    /// Seed of the per-texel rotation of the light samples (`BakeOptions::seed`).
    pub seed: u32,
}

/// One light sample of a texel.
#[derive(Clone, Copy, Debug)]
pub struct TexelSample {
    /// The light sampled, an index into `Scene::lights`.
    pub light: u32,
    /// The shadow segment: from the slot's point, lifted off its surface by its float error,
    /// to the sample's end (or `far` towards a light at infinity).
    pub ray: Ray,
    /// E_l(s, u_j) / (|S| · N_l), lux per channel.
    pub weighted_irradiance: Vec3,
    /// E_l(s, u_j) / N_l: weighted as if its slot were the texel's only one.
    pub slot_irradiance: Vec3,
    /// Whether the sample is of the texel's first covered slot.
    pub first_slot: bool,
}

impl<'a> DirectLighting<'a> {
    /// The lights of `scene` readied with the options' sample counts, over `texels`; the
    /// ray offset and the closest light distance become lengths (× the scene's diagonal).
    pub fn new(
        scene: &'a Scene,
        texels: &'a TexelMap,
        options: &BakeOptions,
    ) -> DirectLighting<'a> {
        let lights = scene
            .lights
            .iter()
            .map(|light| {
                SampledLight::new(
                    light,
                    scene,
                    options.area_samples,
                    options.directional_samples,
                )
            })
            .collect();
        let extent = scene.extent();
        DirectLighting {
            scene,
            texels,
            lights,
            ray_offset: options.ray_offset * extent,
            min_distance: options.min_light_distance * extent,
            far: 4.0 * extent
                + scene
                    .bounds_min
                    .abs()
                    .max(scene.bounds_max.abs())
                    .max_element()
                    * 2.0,
            seed: options.seed,
        }
    }

    /// Calls `visit` for every light sample of `texel`, in a fixed order; returns the number.
    pub fn for_each_sample(&self, texel: usize, visit: impl FnMut(&TexelSample)) -> u64 {
        self.samples_of(texel, false, visit)
    }

    /// `for_each_sample` over the texel's first covered slot alone, weighted as if it were
    /// the only one (the same light samples that slot gets in the bake): a quarter of the
    /// work at 2 × 2 slots, for estimates that need not be the texel's mean.
    pub fn for_each_first_slot_sample(&self, texel: usize, visit: impl FnMut(&TexelSample)) -> u64 {
        self.samples_of(texel, true, visit)
    }

    fn samples_of(
        &self,
        texel: usize,
        first_slot_only: bool,
        mut visit: impl FnMut(&TexelSample),
    ) -> u64 {
        let source = self.texels.source[texel];
        if source == NO_TEXEL {
            return 0;
        }
        // A dilated texel takes its source texel's slots and random numbers: it is a copy.
        let source = source as usize;
        let slots = self.texels.slots_per_texel();
        let slot_triangles = &self.texels.slot_triangle[source * slots..(source + 1) * slots];
        let covered = slot_triangles.iter().filter(|&&t| t != NO_TRIANGLE).count();
        if covered == 0 {
            return 0;
        }
        let (covered, slots_visited) = if first_slot_only {
            (1, 1)
        } else {
            (covered, covered)
        };
        let width = self.texels.atlas.width as usize;
        let (x, y) = ((source % width) as u32, (source / width) as u32);
        let mut count = 0;
        let mut prepared = PreparedPoint::default();
        for (visited, (k, &triangle)) in slot_triangles
            .iter()
            .enumerate()
            .filter(|(_, &t)| t != NO_TRIANGLE)
            .take(slots_visited)
            .enumerate()
        {
            let Some(point) =
                self.shading_point(triangle as usize, self.texels.slot_position(x, y, k as u32))
            else {
                continue;
            };
            // Lifted off the surface by the point's own float error, not a share of the scene.
            let origin = Vec3A::from(point.position + point.offset_normal * point.ray_offset);
            for (index, light) in self.lights.iter().enumerate() {
                let n = light.samples_per_point();
                let weight = 1.0 / (covered as f32 * n as f32);
                let slot_weight = 1.0 / n as f32;
                // One R2 sequence per texel and light, rotated per texel (Cranley–Patterson),
                // over its slots and their light samples together: slot k takes points
                // k·n … k·n + n − 1, so the texel's |S|·n light samples are one
                // low-discrepancy set, not |S| independently rotated ones.
                let rotation = sampler::unit_pair(&[self.seed, source as u32, index as u32]);
                light.prepare(&point, &mut prepared);
                for j in 0..n {
                    let sequence_index = (k as u32).wrapping_mul(n).wrapping_add(j);
                    let Some(sample) = light.sample_li(
                        &prepared,
                        sampler::r2(sequence_index, rotation),
                        self.min_distance,
                    ) else {
                        continue;
                    };
                    if sample.irradiance.max_element() <= 0.0 {
                        continue;
                    }
                    let ray = match sample.end {
                        Some(end) => {
                            // Aim from the lifted origin at the sample's end (on an emitter,
                            // lifted off it towards the point) and stop there: aiming along the
                            // direction seen from the surface would end the segment past an
                            // emitter's plane when the light comes in at a grazing angle (a
                            // ceiling lit by a panel below it), and the emitter would shadow
                            // itself.
                            let span = Vec3A::from(end) - origin;
                            let length = span.length();
                            if !(length > 0.0 && length.is_finite()) {
                                continue;
                            }
                            Ray::new(origin, span / length, 0.0, length)
                        }
                        None => Ray::new(origin, Vec3A::from(sample.direction), 0.0, self.far),
                    };
                    count += 1;
                    visit(&TexelSample {
                        light: index as u32,
                        ray,
                        weighted_irradiance: sample.irradiance * weight,
                        slot_irradiance: sample.irradiance * slot_weight,
                        first_slot: visited == 0,
                    });
                }
            }
        }
        count
    }

    /// Position and normals at a point of a triangle given in atlas pixel coordinates.
    fn shading_point(&self, triangle: usize, at: Vec2) -> Option<ShadingPoint> {
        ShadingPoint::at_atlas_position(&self.scene.triangles[triangle], self.texels.atlas, at)
    }
}

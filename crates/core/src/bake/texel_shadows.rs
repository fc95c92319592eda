//! One texel's shadow rays traced as a batch: per light, the box around every segment the
//! texel sends to it picks the toggleable objects that could lie on any of them
//! (`SceneTracer::toggleables_near`); each ray then tests only those boxes before it walks the
//! toggleable BVH, and most rays of most texels walk it not at all.
//!
//! A segment lies in the box of its two ends, so a texel's segments to light l lie in
//! R_l = ∪_j box(o_j, e_j); an object whose padded box misses R_l is on none of them. The
//! samples are traced and handed on in their own order, so what the bake sums is summed as
//! before, bit for bit.

use super::object_bounds::{Bounds, NearBoxes};
use super::ray_tracer::ShadowRay;
use super::tracer::{NearTriangles, SceneTracer};

/// Buffers reused from texel to texel (no allocation per ray).
#[derive(Default)]
pub struct TexelShadows {
    /// Per light: the box around the texel's segments to it.
    regions: Vec<Bounds>,
    /// Per light: the toggleable boxes near its region.
    near: Vec<NearBoxes>,
    /// Per light: the static triangles near its region.
    near_static: Vec<NearTriangles>,
    objects: Vec<u32>,
}

impl TexelShadows {
    /// Traces `samples` (one texel's, in order; a group per light); calls `visit` with the
    /// index of each segment that static geometry does not block and the toggleable objects
    /// on it (sorted, no repeats).
    pub fn trace(
        &mut self,
        tracer: &SceneTracer,
        samples: &[ShadowRay],
        visit: &mut dyn FnMut(usize, &[u32]),
    ) {
        for region in &mut self.regions {
            *region = Bounds::EMPTY;
        }
        for sample in samples {
            let light = sample.group as usize;
            if light >= self.regions.len() {
                self.regions.resize(light + 1, Bounds::EMPTY);
            }
            self.regions[light].add_segment(&sample.ray);
        }
        self.near
            .resize_with(self.regions.len(), NearBoxes::default);
        self.near_static
            .resize_with(self.regions.len(), NearTriangles::default);
        for ((region, near), near_static) in self
            .regions
            .iter()
            .zip(&mut self.near)
            .zip(&mut self.near_static)
        {
            tracer.toggleables_near(region, near);
            tracer.static_near(region, near_static);
        }
        for (index, sample) in samples.iter().enumerate() {
            let light = sample.group as usize;
            let (near, near_static) = (&self.near[light], &self.near_static[light]);
            if tracer.shadow_condition_near(sample.ray, near, near_static, &mut self.objects) {
                visit(index, &self.objects);
            }
        }
    }
}

//! `SceneTracer` as the bake's `Tracer`: a texel's shadow segments through `TexelShadows`
//! (its per-thread buffers reused, the toggleable walk skipped where no object's box is
//! near), a bounce ray through the static BVH's closest hit and, before it, each toggleable
//! object's first hit.

use obvhs::ray::Ray;

use super::ray_tracer::{BounceVisit, ObjectHit, ShadowRay, Tracer};
use super::texel_shadows::TexelShadows;
use super::tracer::SceneTracer;

thread_local! {
    /// Per thread, the buffers a texel's shadow batch reuses (no allocation per texel).
    static TEXEL_SHADOWS: std::cell::RefCell<TexelShadows> =
        std::cell::RefCell::default();
    /// Per thread, the toggleable first hits of one bounce ray.
    static FIRST_HITS: std::cell::RefCell<Vec<ObjectHit>> = const { std::cell::RefCell::new(Vec::new()) };
}

impl Tracer for SceneTracer {
    fn shadow_batch(&self, batch: &[ShadowRay], visit: &mut dyn FnMut(usize, &[u32])) {
        TEXEL_SHADOWS.with(|shadows| match shadows.try_borrow_mut() {
            Ok(mut shadows) => shadows.trace(self, batch, visit),
            // Re-entered from `visit` (it never is): fresh buffers.
            Err(_) => TexelShadows::default().trace(self, batch, visit),
        });
    }

    fn bounce_batch(&self, rays: &[Ray], visit: &mut BounceVisit) {
        FIRST_HITS.with(|hits| {
            let mut own = Vec::new();
            let mut borrowed = hits.try_borrow_mut();
            let hits = match borrowed.as_deref_mut() {
                Ok(hits) => hits,
                Err(_) => &mut own,
            };
            for (index, &ray) in rays.iter().enumerate() {
                let fixed = self.static_closest(ray);
                let before = fixed.map_or(f32::INFINITY, |hit| hit.t);
                self.toggleable_first_hits(ray, before, hits);
                visit(index, fixed, hits);
            }
        });
    }

    fn any_blocked(&self, ray: Ray) -> bool {
        SceneTracer::any_blocked(self, ray)
    }
}

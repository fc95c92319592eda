//! What the bake asks of geometry, as a small interface: batches of shadow segments, batches
//! of bounce rays, and single visibility tests. `tracer::SceneTracer` (obvhs wide BVHs) is
//! its first implementation; another BVH, or a GPU tracer taking whole batches at once, plugs
//! in behind it (`Plan::with_tracer`).
//!
//! The answers are what the bake's model needs, not bare hits: a shadow segment is blocked
//! by static geometry or passes a set of toggleable objects (its condition); a bounce ray
//! has a closest static hit and, before it, every toggleable object's first hit (its
//! candidate vertices). Results come back in batch order through a callback, so the caller
//! sums in the same order whatever the implementation does inside.

use obvhs::ray::Ray;

/// A ray's hit on the scene: distance along the ray and the `Scene::triangles` index.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SurfaceHit {
    /// Distance along the ray: the hit is at origin + t · direction.
    pub t: f32,
    /// The triangle hit, an index into `Scene::triangles`.
    pub triangle: u32,
}

/// The first hit of a bounce ray on one toggleable object.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ObjectHit {
    /// The toggleable object, an index into `Scene::objects`.
    pub object: u32,
    /// The ray's first hit on it.
    pub hit: SurfaceHit,
}

/// A shadow segment and its group: the segments of one group (one texel's samples of one
/// light) lie near each other, which an implementation may use to cull work per group.
#[derive(Clone, Copy, Debug)]
pub struct ShadowRay {
    /// The segment: from its origin, t from `tmin` to `tmax` along its direction.
    pub ray: Ray,
    /// Its group, a small index: the bake gives the light's (`SceneTracer` keeps a box per
    /// group up to the largest).
    pub group: u32,
}

/// What `Tracer::bounce_batch` hands back per ray: its index in the batch, its closest
/// static hit, and the toggleable objects' first hits before that, nearest first.
pub type BounceVisit<'a> = dyn FnMut(usize, Option<SurfaceHit>, &[ObjectHit]) + 'a;

/// The bake's geometry queries.
pub trait Tracer: Sync {
    /// Traces `batch`; calls `visit(i, objects)` in batch order for every segment i that
    /// static geometry does not block, with the toggleable objects it passes through
    /// (sorted, no repeats).
    fn shadow_batch(&self, batch: &[ShadowRay], visit: &mut dyn FnMut(usize, &[u32]));

    /// Traces `rays`; calls `visit(i, closest, first_hits)` in order for every ray: its
    /// closest static hit, and every toggleable object it meets before that with its first
    /// hit on it, nearest first.
    fn bounce_batch(&self, rays: &[Ray], visit: &mut BounceVisit);

    /// Whether any geometry, static or toggleable, blocks the segment.
    fn any_blocked(&self, ray: Ray) -> bool;
}

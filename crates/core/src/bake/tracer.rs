//! Shadow-ray queries on obvhs compressed wide BVHs.
//!
//! `SceneTracer` serves the term bake: a BVH over static geometry answers "is this segment
//! blocked" with an early exit, and a second, small BVH over the toggleable objects returns
//! *every* toggleable object the segment passes through (the sample's condition). The
//! expensive all-hits query never touches static geometry.
//!
//! Alpha-tested triangles (`scene::surface`) are hits only where their alpha reaches the
//! cutoff: both tracers ask the same question of the same triangle at the same t, so the bake
//! and `rebake` see the same cut-outs.
//!
//! The bake's shadow query (`shadow_condition`, `shadow_condition_near`) skips the
//! toggleable walk where the segment meets no toggleable object's padded box
//! (`bake::object_bounds`): a skip that changes no answer. For a batch of segments that lie
//! in one small region (a texel's rays to one light), `static_near` lists the static
//! triangles whose boxes meet the region; when they are few, each segment is tested against
//! them alone instead of walking the static BVH. Both ask the same triangle test of every
//! triangle the segment could hit, so the answer is the same; only the walk is saved.
//!
//! `StateTracer` serves `rebake`: one BVH over exactly the geometry present in one state,
//! asked the plain any-hit question. It knows nothing of objects or conditions.

use std::time::Duration;

use glam::{UVec2, Vec3A};
use obvhs::cwbvh::builder::build_cwbvh_from_tris;
use obvhs::cwbvh::CwBvh;
use obvhs::ray::Ray;
use obvhs::triangle::Triangle;
use obvhs::BvhBuildParams;

use super::object_bounds::{Bounds, NearBoxes, ObjectBounds, PAD_OF_MAGNITUDE};
use super::ray_tracer::{ObjectHit, SurfaceHit};
use crate::scene::surface::{self, SurfaceMaterial, TriangleSurface};
use crate::scene::Scene;

/// An alpha-tested triangle as the tracer tests it.
struct MaskedTriangle {
    positions: [glam::Vec3; 3],
    surface: TriangleSurface,
    material: SurfaceMaterial,
}

/// A region's static triangles are tested one by one, without the BVH, when there are at
/// most this many (a triangle test costs about a tenth of a walk of a small scene's BVH).
const MOST_NEAR_TRIANGLES: usize = 8;

/// How far (in ulps of the coordinates' magnitude) a region must lie from a triangle's plane
/// for `region_beside_plane` to drop the triangle: above the triangle test's ≲ 10 ulps of
/// error in the signed distance, below the 32-ulp lift of the rays' ends (`ray_spawn`).
const PLANE_MARGIN_ULPS: f64 = 16.0;

/// The static triangles that segments inside one region could hit (`SceneTracer::static_near`).
#[derive(Default)]
pub struct NearTriangles {
    /// BVH-order ids of the triangles whose boxes meet the region.
    ids: Vec<u32>,
    /// More than `MOST_NEAR_TRIANGLES` meet it (or the region is unbounded): walk the BVH.
    walk: bool,
}

impl NearTriangles {
    /// Whether segments in the region walk the static BVH (too many triangles near it).
    pub fn walks(&self) -> bool {
        self.walk
    }

    /// Whether no static triangle is near (and the BVH is not walked either).
    pub fn is_empty(&self) -> bool {
        self.ids.is_empty() && !self.walk
    }

    /// No triangle near, no walk: the state before a region is looked at.
    fn clear(&mut self) {
        self.ids.clear();
        self.walk = false;
    }
}

/// The box of a triangle's three vertices.
fn triangle_bounds(triangle: &Triangle) -> Bounds {
    let mut bounds = Bounds::EMPTY;
    [triangle.v0, triangle.v1, triangle.v2]
        .into_iter()
        .for_each(|p| bounds.add(p));
    bounds
}

/// A BVH with its triangles stored in BVH order, so a callback id indexes them directly.
struct TriangleBvh {
    bvh: CwBvh,
    triangles: Vec<Triangle>,
    /// The largest coordinate's magnitude over all triangles.
    magnitude: f32,
    /// For each triangle in BVH order, a caller-chosen tag (the object id for toggleables).
    tags: Vec<u32>,
    /// For each triangle in BVH order, its index in `Scene::triangles`.
    scene_triangles: Vec<u32>,
    /// For each triangle in BVH order, its alpha test if it has one (empty: none has).
    masked: Vec<Option<Box<MaskedTriangle>>>,
}

/// Geometry split for tracing: (triangles, object tags, scene indices) of the static part
/// and of the toggleable part, skipping triangles the tracer cannot use.
struct SplitGeometry {
    fixed: (Vec<Triangle>, Vec<u32>, Vec<u32>),
    toggle: (Vec<Triangle>, Vec<u32>, Vec<u32>),
}

impl SplitGeometry {
    /// `keep_object` says which toggleable objects take part.
    fn new(scene: &Scene, keep_object: impl Fn(u32) -> bool) -> SplitGeometry {
        let mut split = SplitGeometry {
            fixed: Default::default(),
            toggle: Default::default(),
        };
        for (index, triangle) in scene.triangles.iter().enumerate() {
            if !traceable(&triangle.positions) {
                continue;
            }
            let (part, tag) = match scene.triangle_object(index) {
                Some(object) if keep_object(object) => (&mut split.toggle, object),
                Some(_) => continue,
                None => (&mut split.fixed, 0),
            };
            part.0.push(to_obvhs(&triangle.positions));
            part.1.push(tag);
            part.2.push(index as u32);
        }
        split
    }

    /// The static and the kept toggleable triangles together, in scene order.
    fn combined(
        scene: &Scene,
        keep_object: impl Fn(u32) -> bool,
    ) -> (Vec<Triangle>, Vec<u32>, Vec<u32>) {
        let mut part: (Vec<Triangle>, Vec<u32>, Vec<u32>) = Default::default();
        for (index, triangle) in scene.triangles.iter().enumerate() {
            let kept = scene.triangle_object(index).is_none_or(&keep_object);
            if kept && traceable(&triangle.positions) {
                part.0.push(to_obvhs(&triangle.positions));
                part.1.push(0);
                part.2.push(index as u32);
            }
        }
        part
    }
}

impl TriangleBvh {
    fn build_from(
        scene: &Scene,
        (triangles, tags, scene_triangles): (Vec<Triangle>, Vec<u32>, Vec<u32>),
    ) -> Option<TriangleBvh> {
        if triangles.is_empty() {
            return None;
        }
        let bvh = build_cwbvh_from_tris(
            &triangles,
            BvhBuildParams::medium_build(),
            &mut Duration::default(),
        );
        let order = &bvh.primitive_indices;
        let triangles_in_order: Vec<Triangle> =
            order.iter().map(|&i| triangles[i as usize]).collect();
        let magnitude = triangles_in_order
            .iter()
            .fold(0.0f32, |m, t| m.max(triangle_bounds(t).magnitude()));
        let tags_in_order = order.iter().map(|&i| tags[i as usize]).collect();
        let scene_in_order: Vec<u32> = order.iter().map(|&i| scene_triangles[i as usize]).collect();
        let masked = if scene.surfaces.is_empty() {
            Vec::new()
        } else {
            scene_in_order
                .iter()
                .map(|&index| masked_triangle(scene, index as usize))
                .collect()
        };
        Some(TriangleBvh {
            bvh,
            triangles: triangles_in_order,
            magnitude,
            tags: tags_in_order,
            scene_triangles: scene_in_order,
            masked,
        })
    }

    /// The distance to triangle `id` (BVH order) along the ray, ∞ for a miss or where the
    /// triangle is cut out (hit point p = o + t·d).
    fn intersect(&self, ray: &Ray, id: usize) -> f32 {
        let t = self.triangles[id].intersect(ray);
        match self.masked.get(id) {
            Some(Some(masked)) if t < f32::INFINITY => {
                let point = glam::Vec3::from(ray.origin + ray.direction * t);
                if surface::cut_out(&masked.material, &masked.surface, &masked.positions, point) {
                    f32::INFINITY
                } else {
                    t
                }
            }
            _ => t,
        }
    }

    fn blocked(&self, ray: Ray) -> bool {
        !self
            .bvh
            .ray_traverse_miss(padded(ray), |ray, id| self.intersect(ray, id))
    }

    /// `blocked` for a segment inside the region `near` was made for: the triangles near it
    /// tested one by one (the hit rule of `ray_traverse_miss`: t < t_max), else the walk.
    fn blocked_near(&self, ray: Ray, near: &NearTriangles) -> bool {
        if near.walk {
            return self.blocked(ray);
        }
        if near.ids.is_empty() {
            return false;
        }
        let ray = padded(ray);
        near.ids
            .iter()
            .any(|&id| self.intersect(&ray, id as usize) < ray.tmax)
    }

    /// Whether `region` lies wholly on one side of triangle `id`'s plane, by more than the
    /// triangle test's rounding of the signed distance (≲ 10 ulps of the coordinates'
    /// magnitude, `ray_spawn`; `PLANE_MARGIN_ULPS` are allowed): then no segment inside it
    /// crosses the plane, and the test, asked, would answer no. This is what drops the
    /// surface a texel's rays start from and the emitter they end at (both lifted off by
    /// 32 ulps) from the texel's list. Signed distance s(x) = n̂·(x − v₀), over the box
    /// centre c and half extent e: s(c) ± e·|n̂|.
    fn region_beside_plane(&self, id: usize, triangle_box: &Bounds, region: &Bounds) -> bool {
        let triangle = &self.triangles[id];
        let [v0, v1, v2] = [triangle.v0, triangle.v1, triangle.v2].map(|v| v.as_dvec3());
        let Some(normal) = (v1 - v0).cross(v2 - v0).try_normalize() else {
            return false;
        };
        let (min, max) = (region.min.as_dvec3(), region.max.as_dvec3());
        let centre = (min + max) * 0.5;
        let half_extent = (max - min) * 0.5;
        let distance = normal.dot(centre - v0);
        let radius = half_extent.dot(normal.abs());
        let magnitude = triangle_box.magnitude().max(region.magnitude()) as f64;
        let margin = PLANE_MARGIN_ULPS * f32::EPSILON as f64 * magnitude;
        distance - radius > margin || distance + radius < -margin
    }

    /// The triangles whose boxes meet `region` grown by its rounding room, into `near`; or
    /// `near.walk` when more than `MOST_NEAR_TRIANGLES` do. A triangle a segment inside the
    /// region hits has its hit point in both boxes, up to rounding far below the room
    /// (`PAD_OF_MAGNITUDE` of the largest coordinate in the scene or the region).
    fn triangles_near(&self, region: &Bounds, near: &mut NearTriangles) {
        near.clear();
        if region.is_empty() {
            return;
        }
        let room = PAD_OF_MAGNITUDE * self.magnitude.max(region.magnitude());
        let exact_region = region;
        let region = region.padded(room);
        if !(region.min.is_finite() && region.max.is_finite()) {
            near.walk = true;
            return;
        }
        let query = obvhs::aabb::Aabb::new(region.min, region.max);
        // The direction only orders the children; any order finds the same set.
        let mut state = self.bvh.new_traversal(Vec3A::X);
        let mut node;
        'walk: {
            obvhs::traverse!(
                self.bvh,
                node,
                state,
                node.intersect_aabb(&query, state.oct_inv4),
                {
                    let id = state.primitive_id;
                    let triangle_box = triangle_bounds(&self.triangles[id as usize]);
                    if triangle_box.overlaps(&region)
                        && !self.region_beside_plane(id as usize, &triangle_box, exact_region)
                    {
                        if near.ids.len() == MOST_NEAR_TRIANGLES {
                            near.walk = true;
                            break 'walk;
                        }
                        near.ids.push(id);
                    }
                }
            );
        }
    }

    /// The closest hit (obvhs keeps the first one found among equal distances; the BVH is
    /// built the same way for the bake and the reference, so both see the same one).
    fn closest(&self, ray: Ray) -> Option<SurfaceHit> {
        let mut hit = obvhs::ray::RayHit::none();
        self.bvh
            .ray_traverse(padded(ray), &mut hit, |ray, id| self.intersect(ray, id))
            .then(|| SurfaceHit {
                t: hit.t - NODE_T_PAD,
                triangle: self.scene_triangles[hit.primitive_id as usize],
            })
    }

    /// For every tagged object on the ray before `before` (exclusive), its first hit: the
    /// smallest (t, triangle). Sorted by (t, object): an order that does not depend on the
    /// BVH, so a BVH over fewer objects finds the same first hits.
    fn first_hits_per_tag(&self, ray: Ray, before: f32, hits: &mut Vec<ObjectHit>) {
        hits.clear();
        let before = before + NODE_T_PAD;
        self.bvh.ray_traverse_anyhit(padded(ray), |ray, id| {
            let t = self.intersect(ray, id);
            // A miss is ∞; NaN never counts as a hit.
            if t >= before || t.is_nan() {
                return;
            }
            let t = t - NODE_T_PAD;
            let candidate = SurfaceHit {
                t,
                triangle: self.scene_triangles[id],
            };
            let object = self.tags[id];
            match hits.iter_mut().find(|h| h.object == object) {
                Some(existing) => {
                    if (t, candidate.triangle) < (existing.hit.t, existing.hit.triangle) {
                        existing.hit = candidate;
                    }
                }
                None => hits.push(ObjectHit {
                    object,
                    hit: candidate,
                }),
            }
        });
        hits.sort_unstable_by(|a, b| a.hit.t.total_cmp(&b.hit.t).then(a.object.cmp(&b.object)));
    }
}

/// obvhs's wide-BVH node test starts every ray at t ≥ 1e-4 whatever its `tmin`
/// (`cwbvh::node::EPSILON`), so a box the ray enters and leaves before that (a wall's flat
/// box met by a ray that starts 0.1 mm from it: a bounce ray from a room's corner) is never
/// opened and its triangles are missed; in a closed room that let 2.4 % of the bounce rays
/// out. Every query therefore runs on the same line started `NODE_T_PAD` earlier, with
/// `tmin` and `tmax` moved by as much, and its distances are moved back.
const NODE_T_PAD: f32 = 2e-4;

/// The ray with origin o − pad·d, tmin + pad, tmax + pad: the same segment, parametrised so
/// that its first pad of t lies before its start. The direction is unchanged, so is its reciprocal (`Ray::new` would divide again).
fn padded(ray: Ray) -> Ray {
    Ray {
        origin: ray.origin - ray.direction * NODE_T_PAD,
        tmin: ray.tmin + NODE_T_PAD,
        tmax: ray.tmax + NODE_T_PAD,
        ..ray
    }
}

/// Scene triangle `index`'s alpha test, if it has one.
fn masked_triangle(scene: &Scene, index: usize) -> Option<Box<MaskedTriangle>> {
    let triangle = &scene.triangles[index];
    let surface = *scene.surfaces.get(triangle.surface? as usize)?;
    let material = scene.materials.get(surface.material as usize)?.clone();
    if !material.alpha_tested() {
        return None;
    }
    Some(Box::new(MaskedTriangle {
        positions: triangle.positions,
        surface,
        material,
    }))
}

fn to_obvhs(positions: &[glam::Vec3; 3]) -> Triangle {
    Triangle {
        v0: Vec3A::from(positions[0]),
        v1: Vec3A::from(positions[1]),
        v2: Vec3A::from(positions[2]),
    }
}

/// Triangles the tracer can use: non-degenerate, finite.
fn traceable(positions: &[glam::Vec3; 3]) -> bool {
    let cross = (positions[1] - positions[0]).cross(positions[2] - positions[0]);
    cross.is_finite() && cross.length_squared() > 0.0
}

/// The term bake's tracer: a BVH over the static geometry, a second over the toggleable
/// objects (every object a segment passes, each object's first hit), and a padded box per
/// object so that most segments skip the second walk.
pub struct SceneTracer {
    static_geometry: Option<TriangleBvh>,
    toggleable_geometry: Option<TriangleBvh>,
    /// A padded box per toggleable object, over the same triangles as `toggleable_geometry`.
    object_bounds: ObjectBounds,
}

impl SceneTracer {
    /// Both BVHs and the objects' boxes over every traceable (finite, non-degenerate)
    /// triangle of `scene`.
    pub fn new(scene: &Scene) -> SceneTracer {
        let split = SplitGeometry::new(scene, |_| true);
        let (triangles, tags, _) = &split.toggle;
        let object_bounds = ObjectBounds::new(
            tags.iter()
                .zip(triangles)
                .map(|(&object, t)| (object, [t.v0, t.v1, t.v2])),
        );
        SceneTracer {
            static_geometry: TriangleBvh::build_from(scene, split.fixed),
            toggleable_geometry: TriangleBvh::build_from(scene, split.toggle),
            object_bounds,
        }
    }

    /// The toggleable objects' boxes (for `shadow_condition_near`) that a segment inside
    /// `region` could meet.
    pub fn toggleables_near(&self, region: &Bounds, near: &mut NearBoxes) {
        self.object_bounds.near(region, near);
    }

    /// The bake's shadow query: false if static geometry blocks the segment; else true, with
    /// `objects` the toggleable objects it passes through (as `toggleable_hits` gives them).
    pub fn shadow_condition(&self, ray: Ray, objects: &mut Vec<u32>) -> bool {
        if self.static_blocked(ray) {
            return false;
        }
        objects.clear();
        if self.object_bounds.segment_may_meet_any(&ray) {
            self.toggleable_hits(ray, objects);
        }
        true
    }

    /// The static triangles a segment inside `region` could hit, for `shadow_condition_near`.
    pub fn static_near(&self, region: &Bounds, near: &mut NearTriangles) {
        match &self.static_geometry {
            Some(geometry) => geometry.triangles_near(region, near),
            None => near.clear(),
        }
    }

    /// `shadow_condition` for a segment inside a region whose nearby toggleable boxes are
    /// `near` (from `toggleables_near`) and whose nearby static triangles are `near_static`
    /// (from `static_near`): only those boxes are tested before the toggleable walk, and only
    /// those triangles when they are few.
    pub fn shadow_condition_near(
        &self,
        ray: Ray,
        near: &NearBoxes,
        near_static: &NearTriangles,
        objects: &mut Vec<u32>,
    ) -> bool {
        if self
            .static_geometry
            .as_ref()
            .is_some_and(|g| g.blocked_near(ray, near_static))
        {
            return false;
        }
        objects.clear();
        if near.segment_may_meet(&ray) {
            self.toggleable_hits(ray, objects);
        }
        true
    }

    /// True if any geometry, static or toggleable, blocks the segment.
    pub fn any_blocked(&self, ray: Ray) -> bool {
        self.static_blocked(ray)
            || self
                .toggleable_geometry
                .as_ref()
                .is_some_and(|g| g.blocked(ray))
    }

    /// The closest static surface on the ray.
    pub fn static_closest(&self, ray: Ray) -> Option<SurfaceHit> {
        self.static_geometry.as_ref().and_then(|g| g.closest(ray))
    }

    /// Every toggleable object the ray meets before distance `before`, with its first hit,
    /// nearest first: the candidate vertices of a bounce (docs/architecture.md, bounced light).
    pub fn toggleable_first_hits(&self, ray: Ray, before: f32, hits: &mut Vec<ObjectHit>) {
        hits.clear();
        if let Some(geometry) = &self.toggleable_geometry {
            geometry.first_hits_per_tag(ray, before, hits);
        }
    }

    /// The triangles the static walk (`static_blocked`) tests, three corners each, in BVH
    /// order: for tracing the same geometry with another tracer (`benches/rays.rs`).
    pub fn static_triangles(&self) -> impl Iterator<Item = [Vec3A; 3]> + '_ {
        self.static_geometry
            .iter()
            .flat_map(|g| g.triangles.iter().map(|t| [t.v0, t.v1, t.v2]))
    }

    /// The toggleable objects' triangles, each with its object (an index into
    /// `Scene::objects`), in BVH order: the rest of the geometry `any_blocked` tests.
    pub fn toggleable_triangles(&self) -> impl Iterator<Item = (u32, [Vec3A; 3])> + '_ {
        self.toggleable_geometry.iter().flat_map(|g| {
            g.tags
                .iter()
                .zip(&g.triangles)
                .map(|(&object, t)| (object, [t.v0, t.v1, t.v2]))
        })
    }

    /// True if static geometry blocks the segment.
    pub fn static_blocked(&self, ray: Ray) -> bool {
        self.static_geometry
            .as_ref()
            .is_some_and(|g| g.blocked(ray))
    }

    /// Every toggleable object the segment passes through, sorted and without repeats
    /// (a ray usually crosses a closed object twice).
    pub fn toggleable_hits(&self, ray: Ray, objects: &mut Vec<u32>) {
        objects.clear();
        let Some(geometry) = &self.toggleable_geometry else {
            return;
        };
        geometry.bvh.ray_traverse_anyhit(padded(ray), |ray, id| {
            if geometry.intersect(ray, id) < f32::INFINITY {
                objects.push(geometry.tags[id]);
            }
        });
        objects.sort_unstable();
        objects.dedup();
    }
}

pub(crate) struct StateTracer {
    geometry: Option<TriangleBvh>,
    /// For closest hits: the static surfaces, and the visible toggleable ones apart, so that
    /// a tie between the two resolves as the bake resolves it (the static surface wins).
    static_surfaces: Option<TriangleBvh>,
    visible_surfaces: Option<TriangleBvh>,
}

impl StateTracer {
    /// A BVH over the static geometry and the toggleable objects visible in `visible`.
    pub fn new(scene: &Scene, visible: &[bool]) -> StateTracer {
        let keep = |object: u32| visible[object as usize];
        let present = SplitGeometry::new(scene, keep);
        StateTracer {
            geometry: TriangleBvh::build_from(scene, SplitGeometry::combined(scene, keep)),
            static_surfaces: TriangleBvh::build_from(scene, present.fixed),
            visible_surfaces: TriangleBvh::build_from(scene, present.toggle),
        }
    }

    pub fn blocked(&self, ray: Ray) -> bool {
        self.geometry.as_ref().is_some_and(|g| g.blocked(ray))
    }

    /// The surface a ray hits first in this state.
    pub fn closest(&self, ray: Ray) -> Option<SurfaceHit> {
        let fixed = self.static_surfaces.as_ref().and_then(|g| g.closest(ray));
        let before = fixed.map_or(f32::INFINITY, |hit| hit.t);
        let mut hits = Vec::new();
        if let Some(geometry) = &self.visible_surfaces {
            geometry.first_hits_per_tag(ray, before, &mut hits);
        }
        hits.first().map(|h| h.hit).or(fixed)
    }
}

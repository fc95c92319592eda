//! Shadow-ray queries on obvhs compressed wide BVHs.
//!
//! `SceneTracer` serves the term bake: a BVH over static geometry answers "is this segment
//! blocked" with an early exit, and a second, small BVH over the toggleable objects returns
//! *every* toggleable object the segment passes through (the sample's condition). The
//! expensive all-hits query never touches static geometry.
//!
//! `StateTracer` serves `rebake`: one BVH over exactly the geometry present in one state,
//! asked the plain any-hit question. It knows nothing of objects or conditions.

use std::time::Duration;

use glam::Vec3A;
use obvhs::cwbvh::builder::build_cwbvh_from_tris;
use obvhs::cwbvh::CwBvh;
use obvhs::ray::Ray;
use obvhs::triangle::Triangle;
use obvhs::BvhBuildParams;

use crate::scene::Scene;

/// A BVH with its triangles stored in BVH order, so a callback id indexes them directly.
struct TriangleBvh {
    bvh: CwBvh,
    triangles: Vec<Triangle>,
    /// For each triangle in BVH order, a caller-chosen tag (the object id for toggleables).
    tags: Vec<u32>,
}

impl TriangleBvh {
    fn build(triangles: Vec<Triangle>, tags: Vec<u32>) -> Option<TriangleBvh> {
        if triangles.is_empty() {
            return None;
        }
        let bvh = build_cwbvh_from_tris(
            &triangles,
            BvhBuildParams::medium_build(),
            &mut Duration::default(),
        );
        let order = &bvh.primitive_indices;
        let triangles_in_order = order.iter().map(|&i| triangles[i as usize]).collect();
        let tags_in_order = order.iter().map(|&i| tags[i as usize]).collect();
        Some(TriangleBvh {
            bvh,
            triangles: triangles_in_order,
            tags: tags_in_order,
        })
    }

    fn blocked(&self, ray: Ray) -> bool {
        !self
            .bvh
            .ray_traverse_miss(ray, |ray, id| self.triangles[id].intersect(ray))
    }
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

pub struct SceneTracer {
    static_geometry: Option<TriangleBvh>,
    toggleable_geometry: Option<TriangleBvh>,
}

impl SceneTracer {
    pub fn new(scene: &Scene) -> SceneTracer {
        let (mut fixed, mut toggle, mut toggle_tags) = (Vec::new(), Vec::new(), Vec::new());
        for (index, triangle) in scene.triangles.iter().enumerate() {
            if !traceable(&triangle.positions) {
                continue;
            }
            match scene.triangle_object(index) {
                Some(object) => {
                    toggle.push(to_obvhs(&triangle.positions));
                    toggle_tags.push(object);
                }
                None => fixed.push(to_obvhs(&triangle.positions)),
            }
        }
        let fixed_tags = vec![0; fixed.len()];
        SceneTracer {
            static_geometry: TriangleBvh::build(fixed, fixed_tags),
            toggleable_geometry: TriangleBvh::build(toggle, toggle_tags),
        }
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
        geometry.bvh.ray_traverse_anyhit(ray, |ray, id| {
            if geometry.triangles[id].intersect(ray) < f32::INFINITY {
                objects.push(geometry.tags[id]);
            }
        });
        objects.sort_unstable();
        objects.dedup();
    }
}

pub struct StateTracer {
    geometry: Option<TriangleBvh>,
}

impl StateTracer {
    /// A BVH over the static geometry and the toggleable objects visible in `visible`.
    pub fn new(scene: &Scene, visible: &[bool]) -> StateTracer {
        let triangles: Vec<Triangle> = scene
            .triangles
            .iter()
            .enumerate()
            .filter(|(index, triangle)| {
                traceable(&triangle.positions)
                    && scene
                        .triangle_object(*index)
                        .is_none_or(|object| visible[object as usize])
            })
            .map(|(_, triangle)| to_obvhs(&triangle.positions))
            .collect();
        let tags = vec![0; triangles.len()];
        StateTracer {
            geometry: TriangleBvh::build(triangles, tags),
        }
    }

    pub fn blocked(&self, ray: Ray) -> bool {
        self.geometry.as_ref().is_some_and(|g| g.blocked(ray))
    }
}

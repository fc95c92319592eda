//! A point being lit (`ShadingPoint`): on a triangle at barycentric weights or at an atlas
//! position, with its shading normal, the geometric normal turned to the shading side, and
//! how far shadow rays start off it.

use glam::{Vec2, Vec3};

use super::ray_spawn::surface_offset;
use crate::scene::{AtlasSpec, SceneTriangle};

/// A point being lit: where it is, its shading normal, the geometric normal turned to
/// the shading normal's side (shadow rays leave along it), and how far they start off it.
#[derive(Clone, Copy, Debug, Default)]
pub struct ShadingPoint {
    /// Its world-space position.
    pub position: Vec3,
    /// The unit shading normal: the vertex normals interpolated (the geometric normal where
    /// they cancel out).
    pub normal: Vec3,
    /// The unit geometric normal, turned to the shading normal's side: rays leave along it.
    pub offset_normal: Vec3,
    /// The distance a ray leaving this point starts off its surface: the float error of the
    /// point's coordinates (`ray_spawn::surface_offset`).
    pub ray_offset: f32,
}

impl ShadingPoint {
    /// The point of `triangle` at barycentric weights (w0, w1, w2): position, the
    /// interpolated shading normal (the geometric one where it vanishes), and the geometric
    /// normal turned to the shading normal's side. None where the position is not finite.
    pub fn on_triangle(triangle: &SceneTriangle, weights: Vec3) -> Option<ShadingPoint> {
        let [w0, w1, w2] = weights.to_array();
        let t = triangle;
        let position = t.positions[0] * w0 + t.positions[1] * w1 + t.positions[2] * w2;
        let geometric = t.cross().normalize_or_zero();
        let normal =
            (t.normals[0] * w0 + t.normals[1] * w1 + t.normals[2] * w2).normalize_or_zero();
        let normal = if normal == Vec3::ZERO {
            geometric
        } else {
            normal
        };
        let offset_normal = if geometric.dot(normal) < 0.0 {
            -geometric
        } else {
            geometric
        };
        position.is_finite().then_some(ShadingPoint {
            position,
            normal,
            offset_normal,
            ray_offset: surface_offset(position, &t.positions),
        })
    }

    /// The point of `triangle` at atlas pixel coordinates `at` (outside the triangle's UV
    /// footprint it extrapolates). None where the triangle has no UV area.
    pub fn at_atlas_position(
        triangle: &SceneTriangle,
        atlas: AtlasSpec,
        at: Vec2,
    ) -> Option<ShadingPoint> {
        let size = Vec2::new(atlas.width as f32, atlas.height as f32);
        let [a, b, c] = triangle.atlas_uv.map(|uv| uv * size);
        // Barycentrics from signed areas: b_i = area(opposite sub-triangle) / area.
        let area = (b - a).perp_dot(c - a);
        if area == 0.0 {
            return None;
        }
        let w1 = (at - a).perp_dot(c - a) / area;
        let w2 = (b - a).perp_dot(at - a) / area;
        ShadingPoint::on_triangle(triangle, Vec3::new(1.0 - w1 - w2, w1, w2))
    }
}

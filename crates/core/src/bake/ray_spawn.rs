//! Where a shadow ray starts and stops: lifted off the surfaces at its two ends by the float
//! error of those points, so that neither surface can be hit again by rounding — and by no
//! more, so that a surface a millimetre from another still sees it (pbrt-v4's
//! `OffsetRayOrigin`/`SpawnRayTo` do the same with error bounds carried through every
//! operation; here the bound is a multiple of the coordinates' magnitude).
//!
//! A point interpolated from a triangle's vertices carries a rounding error of a few ulps of
//! the largest coordinate involved, and the intersection test (obvhs' Möller–Trumbore:
//! t = n·(v₀ − o) / n·d) adds a few ulps of max(|v₀|, |o|) to the signed distance it computes.
//! So a lift of δ = K · ε · max(‖p‖∞, ‖vᵢ‖∞) keeps the sign of that distance right, whatever the
//! angle of the ray: it scales with the point's own coordinates, not with the scene.

use glam::Vec3;

/// K · ε with K = 32: the error of the interpolation (≤ 3 ulps) and of the test's distance
/// (≲ 10 ulps), with margin. 3.8e-6 of the coordinates' magnitude: 3.8 µm at 1 m, 38 µm at 10 m.
pub const RELATIVE_OFFSET: f32 = 32.0 * f32::EPSILON;

/// The distance to lift `point`, a point of the triangle `vertices`, off that triangle's plane:
/// δ = K · ε · max(‖p‖∞, ‖v₀‖∞, ‖v₁‖∞, ‖v₂‖∞) (never 0).
pub fn surface_offset(point: Vec3, vertices: &[Vec3; 3]) -> f32 {
    let magnitude = vertices.iter().fold(point.abs().max_element(), |m, v| {
        m.max(v.abs().max_element())
    });
    offset_at_magnitude(magnitude)
}

/// δ = K · ε · m (never 0), for m the largest |coordinate| of the point and its triangle's
/// vertices (`surface_offset`, when the vertices' part is known beforehand).
pub fn offset_at_magnitude(magnitude: f32) -> f32 {
    (RELATIVE_OFFSET * magnitude).max(f32::MIN_POSITIVE)
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::Vec3A;
    use obvhs::ray::Ray;
    use obvhs::triangle::Triangle;

    /// A tilted triangle far from the origin; rays leave points on it at every angle.
    #[test]
    fn lifted_rays_never_hit_their_own_triangle_nor_miss_one_a_gap_away() {
        for scale in [1e-2f32, 1.0, 1e2, 1e4] {
            let base = Vec3::new(3.1, -2.7, 5.3) * scale;
            let vertices = [
                base,
                base + Vec3::new(1.0, 0.3, -0.2) * scale,
                base + Vec3::new(-0.1, 0.9, 0.7) * scale,
            ];
            let normal = (vertices[1] - vertices[0])
                .cross(vertices[2] - vertices[0])
                .normalize();
            let own = Triangle {
                v0: Vec3A::from(vertices[0]),
                v1: Vec3A::from(vertices[1]),
                v2: Vec3A::from(vertices[2]),
            };
            let (tangent, bitangent) = normal.any_orthonormal_pair();
            let mut hits = 0;
            for i in 0..64 {
                let (b1, b2) = (
                    (i % 8) as f32 / 9.0 + 0.05,
                    (i / 8) as f32 / 9.0 * 0.5 + 0.02,
                );
                let p = vertices[0] * (1.0 - b1 - b2) + vertices[1] * b1 + vertices[2] * b2;
                let origin = p + normal * surface_offset(p, &vertices);
                for k in 0..64 {
                    // Down to 0.01° above the surface.
                    let elevation = (0.0001f32 + k as f32 / 64.0).to_radians() * 89.0;
                    let azimuth = k as f32 * 2.4;
                    let d = (tangent * azimuth.cos() + bitangent * azimuth.sin()) * elevation.cos()
                        + normal * elevation.sin();
                    let ray = Ray::new(
                        Vec3A::from(origin),
                        Vec3A::from(d.normalize()),
                        0.0,
                        f32::INFINITY,
                    );
                    hits += (own.intersect(&ray) < f32::INFINITY) as u32;
                }
            }
            assert_eq!(hits, 0, "scale {scale}: {hits} self-hits");
            // And the lift is far below the gaps the near-field tests use (1e-3 of the scale).
            assert!(surface_offset(vertices[0], &vertices) < 1e-4 * 10.0 * scale);
        }
    }
}

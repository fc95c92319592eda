//! The solid angle a triangle subtends from a point, and uniform sampling of it (Arvo 1995,
//! "Stratified sampling of spherical triangles"; pbrt-v4 §6.5.4 does the same).
//!
//! Sampling an emitter uniformly by solid angle gives each sample the pdf 1/Ω, so the
//! estimator of irradiance is L · cos θ · Ω: bounded by L · Ω however close the point is, where
//! sampling by area gives L · cos θ · cos θₑ · A / d², which a nearby emitter makes spike.
//! Everything is f64: a triangle seen from a point just above it spans nearly a hemisphere,
//! its interior angles are all close to π, and the formulas lose digits as they get there.

use glam::{DVec2, DVec3};

/// Below this solid angle (sr) a triangle is small and far: sampling it by area is as good
/// and cheaper (pbrt uses the same bound).
pub const MIN_SOLID_ANGLE: f64 = 3e-4;

/// The least weight of a corner in `SphericalTriangle::corner_weights` (pbrt-v4's).
pub const MIN_CORNER_COSINE: f64 = 0.01;

/// A triangle projected onto the unit sphere around a point.
#[derive(Clone, Copy, Debug)]
pub struct SphericalTriangle {
    /// Unit vectors from the point to the three vertices.
    a: DVec3,
    b: DVec3,
    c: DVec3,
    /// Sine and cosine of the interior angle α at `a` (every sample needs them).
    sin_alpha: f64,
    cos_alpha: f64,
    /// ⊥(C, A): the direction in which the arc from A to C leaves A (None where C ∥ A).
    c_away_from_a: Option<DVec3>,
    /// cos of the arc from `a` to `b`.
    cos_c: f64,
    /// Ω = α + β + γ − π.
    solid_angle: f64,
}

/// The unit vector along `v` without its component along the unit vector `w` (one step of
/// Gram–Schmidt): the direction in which the great circle from `w` through `v` leaves `w`.
fn away_from(v: DVec3, w: DVec3) -> Option<DVec3> {
    (v - w * v.dot(w)).try_normalize()
}

impl SphericalTriangle {
    /// The triangle `vertices` seen from `point`. None where it has no solid angle to sample:
    /// a vertex at the point, the point in the triangle's plane (the vertices on one great
    /// circle), or anything not finite.
    pub fn new(point: DVec3, vertices: [DVec3; 3]) -> Option<SphericalTriangle> {
        let [a, b, c] = vertices.map(|v| (v - point).try_normalize());
        let (a, b, c) = (a?, b?, c?);
        // In the triangle's plane the "triangle" is an arc or the whole great circle, and
        // which hemisphere it bounds is undefined; a triple product this small is that.
        let triple = a.dot(b.cross(c));
        if triple.abs() < 1e-12 {
            return None;
        }
        // The interior angle α at A is the angle between the planes through A and each
        // neighbour, whose normals are a×b and a×c: cos α = (a×b)·(a×c) / (|a×b| |a×c|),
        // sin α = |a·(b×c)| / (|a×b| |a×c|): both accurate at every angle (no acos near 0
        // or π), and the samples need only them, not α.
        let (ab, ac) = (a.cross(b), a.cross(c));
        let lengths = ab.length() * ac.length();
        if lengths.is_nan() || lengths <= 0.0 {
            return None;
        }
        let (sin_alpha, cos_alpha) = (triple.abs() / lengths, ab.dot(ac) / lengths);
        // Van Oosterom and Strackee: tan(Ω/2) = |a·(b×c)| / (1 + a·b + b·c + c·a), one atan2
        // where Girard's Ω = α + β + γ − π takes three angles.
        let solid_angle = 2.0 * triple.abs().atan2(1.0 + a.dot(b) + b.dot(c) + c.dot(a));
        (solid_angle > 0.0 && solid_angle.is_finite()).then_some(SphericalTriangle {
            a,
            b,
            c,
            sin_alpha,
            cos_alpha,
            c_away_from_a: away_from(c, a),
            cos_c: a.dot(b),
            solid_angle,
        })
    }

    /// Ω, in steradians.
    pub fn solid_angle(&self) -> f64 {
        self.solid_angle
    }

    /// Weights for the corners of `sample`'s square (`bilinear`'s order (0,0), (1,0), (0,1),
    /// (1,1)) that follow cos θ = n · ω towards the vertex each corner maps to: u.y = 0 is B
    /// whatever u.x, (0,1) is A and (1,1) is C. Floored at `MIN_CORNER_COSINE` so that no part
    /// of the triangle gets no samples (a vertex below the horizon still has an edge above it).
    pub fn corner_weights(&self, normal: DVec3) -> [f64; 4] {
        let weight = |v: DVec3| normal.dot(v).max(MIN_CORNER_COSINE);
        let b = weight(self.b);
        [b, b, weight(self.a), weight(self.c)]
    }

    /// A unit direction inside the triangle, uniform in solid angle (pdf 1/Ω), from u ∈ [0,1)².
    ///
    /// Arvo's construction. u.x picks the area Â = u.x · Ω of a sub-triangle A B Ĉ with Ĉ on
    /// the arc AC; keeping α, it is found from φ = Â − α, s = sin φ, t = cos φ,
    /// u' = t − cos α, v' = s + sin α · cos c (c the arc AB):
    ///     q = cos b̂ = ((v' t − u' s) cos α − v') / ((v' s + u' t) sin α),
    ///     Ĉ = q A + √(1 − q²) · ⊥(C, A).
    /// u.y then picks the point on the arc from B to Ĉ with z = cos θ uniform:
    ///     z = 1 − u.y (1 − Ĉ·B),  P = z B + √(1 − z²) · ⊥(Ĉ, B),
    /// ⊥(v, w) the unit part of v orthogonal to w. None in the measure-zero cases where a
    /// ⊥ vanishes or the arithmetic does not stay finite.
    pub fn sample(&self, u: DVec2) -> Option<DVec3> {
        let (sin_alpha, cos_alpha) = (self.sin_alpha, self.cos_alpha);
        // s, t = sin, cos of φ = Â − α, from those of Â and α (no α itself is needed).
        let (sin_area, cos_area) = (u.x * self.solid_angle).sin_cos();
        let s = sin_area * cos_alpha - cos_area * sin_alpha;
        let t = cos_area * cos_alpha + sin_area * sin_alpha;
        let u_ = t - cos_alpha;
        let v_ = s + sin_alpha * self.cos_c;
        let q = ((v_ * t - u_ * s) * cos_alpha - v_) / ((v_ * s + u_ * t) * sin_alpha);
        if !q.is_finite() {
            return None;
        }
        let q = q.clamp(-1.0, 1.0);
        let c_hat = self.a * q + self.c_away_from_a? * (1.0 - q * q).max(0.0).sqrt();
        let z = (1.0 - u.y * (1.0 - c_hat.dot(self.b))).clamp(-1.0, 1.0);
        let direction = match away_from(c_hat, self.b) {
            Some(tangent) => self.b * z + tangent * (1.0 - z * z).max(0.0).sqrt(),
            // Ĉ = B: the arc is a point.
            None => self.b,
        };
        // B and the tangent are orthonormal, so the direction is unit to rounding already.
        direction.is_finite().then_some(direction)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The angle between two unit vectors, accurate near 0 and near π (where acos of the dot
    /// product is not): θ = 2·asin(|u − v|/2), or π − 2·asin(|u + v|/2) past a right angle.
    fn angle_between(u: DVec3, v: DVec3) -> f64 {
        if u.dot(v) < 0.0 {
            std::f64::consts::PI - 2.0 * ((u + v).length() / 2.0).min(1.0).asin()
        } else {
            2.0 * ((u - v).length() / 2.0).min(1.0).asin()
        }
    }
    use std::f64::consts::PI;

    /// Barycentric weights of the direction d in the cone of (a, b, c): d = wa·a + wb·b + wc·c.
    fn cone_weights(d: DVec3, [a, b, c]: [DVec3; 3]) -> [f64; 3] {
        let det = a.dot(b.cross(c));
        [
            d.dot(b.cross(c)) / det,
            a.dot(d.cross(c)) / det,
            a.dot(b.cross(d)) / det,
        ]
    }

    /// ∫ n·ω dω over the triangle seen from `point` (Lambert's polygon formula:
    /// ½ Σ_edges θ_i · n·(v_i × v_{i+1})/|v_i × v_{i+1}|), for a triangle above n's horizon.
    fn projected_solid_angle(point: DVec3, vertices: [DVec3; 3], n: DVec3) -> f64 {
        let v = vertices.map(|p| (p - point).normalize());
        let mut sum = 0.0;
        for i in 0..3 {
            let (p, q) = (v[i], v[(i + 1) % 3]);
            sum += angle_between(p, q) * n.dot(p.cross(q).normalize());
        }
        (0.5 * sum).abs()
    }

    /// Mean of f over an n × n grid of jittered-centre samples, times Ω.
    fn integrate(tri: &SphericalTriangle, n: u32, f: impl Fn(DVec3) -> f64) -> f64 {
        let mut sum = 0.0;
        for i in 0..n {
            for j in 0..n {
                let u = DVec2::new((i as f64 + 0.5) / n as f64, (j as f64 + 0.5) / n as f64);
                sum += f(tri.sample(u).expect("a sample"));
            }
        }
        sum / (n * n) as f64 * tri.solid_angle()
    }

    #[test]
    fn an_octant_subtends_an_eighth_of_the_sphere() {
        let tri = SphericalTriangle::new(DVec3::ZERO, [DVec3::X, DVec3::Y, DVec3::Z]).unwrap();
        assert!((tri.solid_angle() - PI / 2.0).abs() < 1e-12);
        // Van Oosterom–Strackee, independently: tan(Ω/2) = |a·(b×c)| / (1 + a·b + b·c + c·a).
        let p = DVec3::new(0.3, -0.2, 0.9);
        let vertices = [
            DVec3::new(1.0, 0.0, 0.0),
            DVec3::new(0.0, 2.0, 0.5),
            DVec3::new(-1.0, -0.5, 0.2),
        ];
        let [a, b, c] = vertices.map(|v| (v - p).normalize());
        let expected = 2.0 * (a.dot(b.cross(c)).abs()).atan2(1.0 + a.dot(b) + b.dot(c) + c.dot(a));
        let tri = SphericalTriangle::new(p, vertices).unwrap();
        assert!((tri.solid_angle() - expected).abs() < 1e-12);
    }

    #[test]
    fn the_corners_of_u_map_to_the_vertices_and_samples_stay_inside() {
        let vertices = [
            DVec3::new(-0.4, -1.0, -0.2),
            DVec3::new(0.7, -1.0, 0.1),
            DVec3::new(0.1, -1.0, 0.8),
        ];
        let point = DVec3::new(0.05, 0.3, 0.1);
        let tri = SphericalTriangle::new(point, vertices).unwrap();
        let dirs = vertices.map(|v| (v - point).normalize());
        // u.x = 1 is the whole triangle: Ĉ = C, and u.y = 1 then reaches C.
        let c = tri.sample(DVec2::new(1.0, 1.0)).unwrap();
        assert!(c.distance(dirs[2]) < 1e-9, "{c} vs {}", dirs[2]);
        let b = tri.sample(DVec2::new(0.5, 0.0)).unwrap();
        assert!(b.distance(dirs[1]) < 1e-9);
        for i in 0..50 {
            for j in 0..50 {
                let u = DVec2::new(i as f64 / 49.0, j as f64 / 49.0);
                let d = tri.sample(u).unwrap();
                let w = cone_weights(d, dirs);
                assert!(w.iter().all(|&w| w >= -1e-9), "{u} → {w:?}");
            }
        }
    }

    #[test]
    fn samples_are_uniform_in_solid_angle() {
        // Split the triangle at its centroid into three: each must get a third of the
        // samples only if they subtend equal solid angles; compare counts with Ω ratios.
        let vertices = [
            DVec3::new(-1.0, -0.5, -1.0),
            DVec3::new(2.0, -0.5, -0.5),
            DVec3::new(0.0, -0.5, 1.5),
        ];
        let point = DVec3::new(0.2, 0.0, 0.1);
        let tri = SphericalTriangle::new(point, vertices).unwrap();
        let centroid = (vertices[0] + vertices[1] + vertices[2]) / 3.0;
        let parts: Vec<SphericalTriangle> = (0..3)
            .map(|k| {
                SphericalTriangle::new(point, [vertices[k], vertices[(k + 1) % 3], centroid])
                    .unwrap()
            })
            .collect();
        let part_dirs: Vec<[DVec3; 3]> = (0..3)
            .map(|k| {
                [vertices[k], vertices[(k + 1) % 3], centroid].map(|v| (v - point).normalize())
            })
            .collect();
        let n = 300;
        let mut counts = [0u32; 3];
        for i in 0..n {
            for j in 0..n {
                let u = DVec2::new((i as f64 + 0.5) / n as f64, (j as f64 + 0.5) / n as f64);
                let d = tri.sample(u).unwrap();
                let k = (0..3)
                    .find(|&k| cone_weights(d, part_dirs[k]).iter().all(|&w| w >= 0.0))
                    .unwrap_or(0);
                counts[k] += 1;
            }
        }
        for k in 0..3 {
            let share = counts[k] as f64 / (n * n) as f64;
            let expected = parts[k].solid_angle() / tri.solid_angle();
            assert!(
                (share - expected).abs() < 0.005,
                "part {k}: {share} vs {expected}"
            );
        }
    }

    #[test]
    fn cosine_weighted_integral_matches_lambert_even_nearly_a_hemisphere_away() {
        // A right triangle of 1 m legs in the plane y = 0, seen from points above its interior
        // at heights down to 1e-6 m, where it fills nearly the lower hemisphere.
        let vertices = [
            DVec3::new(0.0, 0.0, 0.0),
            DVec3::new(1.0, 0.0, 0.0),
            DVec3::new(0.0, 0.0, 1.0),
        ];
        let n = DVec3::NEG_Y;
        for h in [1.0, 0.1, 1e-2, 1e-3, 1e-4, 1e-6] {
            let point = DVec3::new(0.25, h, 0.3);
            let tri = SphericalTriangle::new(point, vertices).unwrap();
            let expected = projected_solid_angle(point, vertices, n);
            let ours = integrate(&tri, 128, |d| n.dot(d).max(0.0));
            println!(
                "h = {h:e}: Ω = {:.6}, ∫cos = {ours:.6}, Lambert {expected:.6}",
                tri.solid_angle()
            );
            assert!(
                (ours - expected).abs() < 2e-3 * expected,
                "h = {h}: {ours} vs {expected}"
            );
            assert!(tri.solid_angle() < 2.0 * PI);
        }
    }

    #[test]
    fn a_point_in_the_plane_has_nothing_to_sample() {
        let vertices = [DVec3::ZERO, DVec3::X, DVec3::Z];
        assert!(SphericalTriangle::new(DVec3::new(0.2, 0.0, 0.2), vertices).is_none());
        assert!(SphericalTriangle::new(DVec3::new(3.0, 0.0, 0.2), vertices).is_none());
        assert!(SphericalTriangle::new(DVec3::ZERO, vertices).is_none());
    }

    /// The irradiance estimate of 16 jittered samples of a triangle from `point` (normal
    /// `n`), uniform or warped by `corner_weights`; the mean and spread over many such.
    fn spread_of_estimates(point: DVec3, vertices: [DVec3; 3], n: DVec3, warp: bool) -> (f64, f64) {
        use super::super::bilinear::sample_bilinear;
        let tri = SphericalTriangle::new(point, vertices).unwrap();
        let mut rng = 0x2545_f491_4f6c_dd1du64;
        let mut random = move || {
            rng ^= rng << 13;
            rng ^= rng >> 7;
            rng ^= rng << 17;
            (rng >> 11) as f64 / (1u64 << 53) as f64
        };
        let estimates: Vec<f64> = (0..2000)
            .map(|_| {
                let mut sum = 0.0;
                for i in 0..4 {
                    for j in 0..4 {
                        let u =
                            DVec2::new((i as f64 + random()) / 4.0, (j as f64 + random()) / 4.0);
                        let (u, pdf) = if warp {
                            sample_bilinear(u, tri.corner_weights(n))
                        } else {
                            (u, 1.0)
                        };
                        let d = tri.sample(u).expect("a sample");
                        sum += n.dot(d).max(0.0) * tri.solid_angle() / pdf;
                    }
                }
                sum / 16.0
            })
            .collect();
        let mean = estimates.iter().sum::<f64>() / estimates.len() as f64;
        let variance = estimates.iter().map(|e| (e - mean).powi(2)).sum::<f64>()
            / (estimates.len() - 1) as f64;
        (mean, variance.sqrt())
    }

    #[test]
    fn the_cosine_warp_is_unbiased_and_quiets_a_panel_seen_at_a_slant() {
        // A floor point 0.3 m from the foot of a wall panel 2 m wide, 0.1–1.3 m high: cos θ
        // runs from ≈ 0 (the panel's top far off) to ≈ 0.9 (its foot) across it.
        let point = DVec3::new(0.3, 0.0, 0.2);
        let n = DVec3::Y;
        let vertices = [
            DVec3::new(0.0, 0.1, -1.0),
            DVec3::new(0.0, 0.1, 1.0),
            DVec3::new(0.0, 1.3, -1.0),
        ];
        let exact = projected_solid_angle(point, vertices, n);
        let (uniform_mean, uniform_spread) = spread_of_estimates(point, vertices, n, false);
        let (warped_mean, warped_spread) = spread_of_estimates(point, vertices, n, true);
        println!("spread of 16-sample estimates: uniform {uniform_spread}, warped {warped_spread}");
        for mean in [uniform_mean, warped_mean] {
            assert!((mean / exact - 1.0).abs() < 2e-3, "{mean} vs {exact}");
        }
        // Measured: 0.0205 against 0.0251 (−19 %); the same seed every run.
        assert!(
            warped_spread < 0.85 * uniform_spread,
            "warped {warped_spread} vs uniform {uniform_spread}"
        );
    }
}

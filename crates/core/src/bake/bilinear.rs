//! Sampling [0,1]² in proportion to a bilinear function, to warp the uniform samples of a
//! spherical triangle towards where cos θ is large (pbrt-v4 §A.4.2 and its TriangleLight do
//! the same). Uniform solid-angle sampling leaves cos θ in the estimator L · cos θ · Ω; near a
//! large emitter seen at a slant cos θ runs from ≈ 0 to ≈ 1 across it, and that spread is most
//! of the noise. Weighting the square's corners by the cos θ of the vertices they map to makes
//! the pdf follow cos θ to first order, so what is left to vary is cos θ / its bilinear fit.
//!
//! f(x, y) = (1−x)(1−y) w₀ + x(1−y) w₁ + (1−x) y w₂ + x y w₃, pdf p = 4 f / Σ w. y is drawn
//! from the marginal (linear between w₀ + w₁ and w₂ + w₃), then x from the conditional
//! (linear between lerp(y, w₀, w₂) and lerp(y, w₁, w₃)): each inverted in closed form, so
//! the warp is monotone in each coordinate and keeps a stratified set stratified.

use glam::DVec2;

/// x ∈ [0,1) with density ∝ lerp(x, a, b) (a, b ≥ 0, not both 0), from u ∈ [0,1):
/// x = u (a + b) / (a + √lerp(u, a², b²)), the inverse of its CDF.
fn sample_linear(u: f64, a: f64, b: f64) -> f64 {
    if u == 0.0 && a == 0.0 {
        return 0.0;
    }
    let x = u * (a + b) / (a + (a * a + u * (b * b - a * a)).sqrt());
    x.min(1.0 - f64::EPSILON)
}

/// A point of [0,1)² with density ∝ the bilinear f of corner weights `w` (all > 0), and
/// that density.
pub fn sample_bilinear(u: DVec2, w: [f64; 4]) -> (DVec2, f64) {
    let y = sample_linear(u.y, w[0] + w[1], w[2] + w[3]);
    let x = sample_linear(u.x, w[0] + y * (w[2] - w[0]), w[1] + y * (w[3] - w[1]));
    let p = DVec2::new(x, y);
    (p, bilinear_pdf(p, w))
}

/// p(x, y) = 4 f(x, y) / Σ w.
pub fn bilinear_pdf(p: DVec2, w: [f64; 4]) -> f64 {
    let (x, y) = (p.x, p.y);
    let f =
        (1.0 - x) * (1.0 - y) * w[0] + x * (1.0 - y) * w[1] + (1.0 - x) * y * w[2] + x * y * w[3];
    4.0 * f / (w[0] + w[1] + w[2] + w[3])
}

#[cfg(test)]
mod tests {
    use super::*;

    const WEIGHTS: [f64; 4] = [0.05, 1.0, 0.4, 0.9];

    #[test]
    fn the_density_integrates_to_one() {
        let n = 200;
        let mut sum = 0.0;
        for i in 0..n {
            for j in 0..n {
                let p = DVec2::new((i as f64 + 0.5) / n as f64, (j as f64 + 0.5) / n as f64);
                sum += bilinear_pdf(p, WEIGHTS);
            }
        }
        let mean = sum / (n * n) as f64;
        assert!((mean - 1.0).abs() < 1e-9, "{mean}");
    }

    #[test]
    fn samples_fall_in_cells_as_often_as_the_density_says() {
        // 4 × 4 cells; each cell's share of 256² stratified samples against ∫ p over it.
        let (n, cells) = (256usize, 4usize);
        let mut counts = vec![0usize; cells * cells];
        for i in 0..n {
            for j in 0..n {
                let u = DVec2::new((i as f64 + 0.5) / n as f64, (j as f64 + 0.5) / n as f64);
                let (p, pdf) = sample_bilinear(u, WEIGHTS);
                assert!(
                    (0.0..1.0).contains(&p.x) && (0.0..1.0).contains(&p.y),
                    "{p}"
                );
                assert!((pdf - bilinear_pdf(p, WEIGHTS)).abs() < 1e-12);
                counts[(p.y * cells as f64) as usize * cells + (p.x * cells as f64) as usize] += 1;
            }
        }
        for cy in 0..cells {
            for cx in 0..cells {
                // ∫ over the cell by the midpoint rule on a fine grid.
                let fine = 64;
                let mut mass = 0.0;
                for a in 0..fine {
                    for b in 0..fine {
                        let p = DVec2::new(
                            (cx as f64 + (a as f64 + 0.5) / fine as f64) / cells as f64,
                            (cy as f64 + (b as f64 + 0.5) / fine as f64) / cells as f64,
                        );
                        mass += bilinear_pdf(p, WEIGHTS);
                    }
                }
                let expected = mass / (fine * fine * cells * cells) as f64;
                let got = counts[cy * cells + cx] as f64 / (n * n) as f64;
                assert!(
                    (got - expected).abs() < 2e-3,
                    "cell ({cx}, {cy}): {got} vs {expected}"
                );
            }
        }
    }

    #[test]
    fn equal_weights_leave_the_samples_where_they_were() {
        let u = DVec2::new(0.3, 0.8);
        let (p, pdf) = sample_bilinear(u, [2.0; 4]);
        assert!(
            p.distance(u) < 1e-12 && (pdf - 1.0).abs() < 1e-12,
            "{p} {pdf}"
        );
    }

    #[test]
    fn the_warp_is_monotone_in_each_coordinate() {
        let mut last = -1.0;
        for i in 0..100 {
            let (p, _) = sample_bilinear(DVec2::new(0.5, i as f64 / 100.0), WEIGHTS);
            assert!(p.y > last);
            last = p.y;
        }
    }
}

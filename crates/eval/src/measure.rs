//! The one measure every comparison of light maps uses: relative RMSE and ratio of means of
//! luminance Y, pooled over chart interiors (coverage eroded by `EROSION` texels), each image
//! multiplied by its lux per unit first. `relight compare` (two EXRs), the eval's curves
//! against Cycles (`cycles`) and the time-to-error bench (`benches/error.rs`) all read their
//! errors through it, so their figures are one measure.

use std::path::Path;

use anyhow::{ensure, Context, Result};

use relight_core::lightmap::{LightMap, LUMINANCE_WEIGHTS as LUMA};

/// Erosion of the compared texels, as `atlas_vs_meshes.py`'s default: a texel counts only if
/// every texel within this Chebyshev distance is covered (chart interiors).
pub const EROSION: i64 = 2;

/// Sums over chart interiors of image pairs, for rel RMSE = √(mean (o − r)²) / mean r and the
/// ratio of means Σo / Σr, on luminance Y.
#[derive(Default)]
pub(crate) struct Pooled {
    squared: f64,
    sum_reference: f64,
    sum_candidate: f64,
    count: usize,
}

impl Pooled {
    /// Adds every texel of a `width`×`height` RGBA pair that is `covered` and has every texel
    /// within `EROSION` covered; each image is multiplied by its scale first (to lux).
    pub(crate) fn add(
        &mut self,
        (width, height): (u32, u32),
        (candidate, candidate_scale): (&[f32], f64),
        (reference, reference_scale): (&[f32], f64),
        covered: &[bool],
    ) {
        let interior = crate::chart_channels::interior_texels(covered, width, height, EROSION);
        let w = width as i64;
        for y in 0..height as i64 {
            for x in 0..w {
                if !interior[(y * w + x) as usize] {
                    continue;
                }
                let at = (y * w + x) as usize;
                let (o, e) = (
                    luminance(candidate, at, candidate_scale),
                    luminance(reference, at, reference_scale),
                );
                self.squared += (o - e) * (o - e);
                self.sum_reference += e;
                self.sum_candidate += o;
                self.count += 1;
            }
        }
    }

    /// (relative RMSE, ratio of means); an error naming `reference` if nothing lit was
    /// compared.
    pub(crate) fn finish(self, reference: &dyn std::fmt::Display) -> Result<(f64, f64)> {
        ensure!(
            self.count > 0 && self.sum_reference > 0.0,
            "no lit chart interior to compare in {reference}"
        );
        let mean = self.sum_reference / self.count as f64;
        Ok((
            (self.squared / self.count as f64).sqrt() / mean,
            self.sum_candidate / self.sum_reference,
        ))
    }
}

/// Luminance Y of texel `at` of an RGBA image, times `scale` (its lux per unit).
pub(crate) fn luminance(rgba: &[f32], at: usize, scale: f64) -> f64 {
    scale
        * (0..3)
            .map(|k| LUMA[k] * rgba[at * 4 + k] as f64)
            .sum::<f64>()
}

/// Relative RMSE and ratio of means of the atlas EXR `candidate` against the atlas EXR
/// `reference` of the same size, texel by texel over chart interiors (`Pooled`), each
/// multiplied by its lux per unit first. The charts are where the A of `mask` (another EXR of
/// that size) is 1, or without it the reference's: a Cycles bake's A is its coverage; less
/// the texels `excluded` flags (one per texel).
pub fn compare_atlases(
    candidate: &Path,
    candidate_lux: f64,
    reference: &Path,
    reference_lux: f64,
    mask: Option<&Path>,
    excluded: Option<&[bool]>,
) -> Result<(f64, f64)> {
    let (width, height, r) = read_exr(reference)?;
    let c = read_same_size(candidate, (width, height))?;
    let mut covered = match mask {
        Some(mask) => alpha_coverage(&read_same_size(mask, (width, height))?),
        None => alpha_coverage(&r),
    };
    if let Some(excluded) = excluded {
        ensure!(
            excluded.len() == covered.len(),
            "{} texels excluded from {}, which has {}",
            excluded.len(),
            reference.display(),
            covered.len()
        );
        for (covered, &excluded) in covered.iter_mut().zip(excluded) {
            *covered &= !excluded;
        }
    }
    let mut pooled = Pooled::default();
    pooled.add(
        (width, height),
        (&c, candidate_lux),
        (&r, reference_lux),
        &covered,
    );
    pooled.finish(&reference.display())
}

/// Where an RGBA image's A is 1: a Cycles bake's coverage (texel centre in a triangle). A
/// relight light map's A is 1 on every texel of a shown object, gutters and empty texels too.
pub fn alpha_coverage(rgba: &[f32]) -> Vec<bool> {
    rgba.chunks_exact(4).map(|texel| texel[3] == 1.0).collect()
}

/// Relative RMSE and ratio of means of the light map `candidate` against `reference` (both
/// relight's, in lux, the same size) over the chart interiors of `covered` (one flag per
/// texel, as `TexelMap` rasterises them: relight's own A cannot tell gutters from charts), by
/// the same measure as `compare_atlases`: what the time-to-error bench reads its errors with.
pub fn compare_light_maps(
    candidate: &LightMap,
    reference: &LightMap,
    covered: &[bool],
) -> Result<(f64, f64)> {
    let size = (reference.width, reference.height);
    ensure!(
        (candidate.width, candidate.height) == size
            && covered.len() == size.0 as usize * size.1 as usize,
        "the light maps and the coverage differ in size: {}×{} and {} flags against the \
         reference's {}×{}",
        candidate.width,
        candidate.height,
        covered.len(),
        size.0,
        size.1
    );
    let mut pooled = Pooled::default();
    pooled.add(
        size,
        (&candidate.rgba, 1.0),
        (&reference.rgba, 1.0),
        covered,
    );
    pooled.finish(&"the reference light map")
}

/// An EXR's RGBA, refused unless it is `size`.
pub(crate) fn read_same_size(path: &Path, size: (u32, u32)) -> Result<Vec<f32>> {
    let (width, height, rgba) = read_exr(path)?;
    ensure!(
        (width, height) == size,
        "{}: {width}×{height}, the reference is {}×{}",
        path.display(),
        size.0,
        size.1
    );
    Ok(rgba)
}

/// An EXR's size and RGBA.
pub(crate) fn read_exr(path: &Path) -> Result<(u32, u32, Vec<f32>)> {
    let bytes = std::fs::read(path).with_context(|| format!("reading {}", path.display()))?;
    relight_core::encode::exr_codec::decode_exr(&bytes)
        .with_context(|| format!("decoding {}", path.display()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn light_maps_are_compared_over_the_interiors_of_the_covered_texels() {
        let (width, height) = (12u32, 12u32);
        let map = |value: &dyn Fn(u32) -> f32| LightMap {
            width,
            height,
            rgba: (0..width * height)
                .flat_map(|texel| {
                    let v = value(texel % width);
                    [v, v, v, 1.0]
                })
                .collect(),
        };
        let reference = map(&|_| 10.0);
        let candidate = map(&|x| if x < 8 { 10.5 } else { 1000.0 });
        let covered: Vec<bool> = (0..width * height).map(|t| t % width < 8).collect();
        let (rel_rmse, ratio) =
            compare_light_maps(&candidate, &reference, &covered).expect("compares");
        assert!((rel_rmse - 0.05).abs() < 1e-6 && (ratio - 1.05).abs() < 1e-6);
        // Every texel covered (what relight's own A says): the gutter's error counts.
        let everything = vec![true; covered.len()];
        let (with_gutter, _) =
            compare_light_maps(&candidate, &reference, &everything).expect("compares");
        assert!(with_gutter > 10.0, "{with_gutter}");
        assert!(compare_light_maps(&candidate, &reference, &covered[1..]).is_err());
    }
}

//! Texel rasterization: which triangle covers each sub-texel sample position of the atlas.
//!
//! Every texel holds `n × n` jittered sample slots (production bakers sample the texel's area,
//! not its centre, so shadow edges are antialiased). A slot belongs to the first triangle, in
//! scene order, that covers it. A texel belongs to one mesh (the one owning most of its slots;
//! other meshes' slots are dropped), and texels a few steps outside every chart copy their
//! nearest covered neighbour (dilation into the gutter, so bilinear sampling shows no seams).

use glam::Vec2;

use super::{sampler, BakeOptions};
use crate::scene::{AtlasSpec, Scene};

/// Marks a slot that no triangle covers (`TexelMap::slot_triangle`).
pub const NO_TRIANGLE: u32 = u32::MAX;
/// Marks the absence of a texel: a texel neither covered nor dilated has no source
/// (`TexelMap::source`).
pub const NO_TEXEL: u32 = u32::MAX;

/// The atlas rasterized: per sub-texel slot the triangle covering it, per texel its mesh and
/// the covered texel whose slots it uses.
#[derive(Clone, Debug)]
pub struct TexelMap {
    /// The atlas it covers.
    pub atlas: AtlasSpec,
    /// Sub-samples per texel side (n); slots per texel = n².
    pub subsamples: u32,
    /// Side of the centred square the slots are spread over, in texels (`BakeOptions`).
    pub footprint: f32,
    /// Seed of the slots' jitter (`BakeOptions::seed`).
    pub seed: u32,
    /// Triangle covering slot k of texel t at `t · n² + k`, or `NO_TRIANGLE`.
    pub slot_triangle: Vec<u32>,
    /// Mesh owning each texel, or u32::MAX if the texel is neither covered nor dilated.
    pub owner_mesh: Vec<u32>,
    /// The covered texel whose slots a texel uses: itself when covered, its nearest covered
    /// neighbour when dilated, `NO_TEXEL` otherwise.
    pub source: Vec<u32>,
    /// Slots covered by two triangles of the same mesh, per mesh (overlapping charts).
    pub overlapping_slots: Vec<u64>,
    /// Slots claimed by triangles of two different meshes (charts of meshes touching).
    pub shared_slots: u64,
}

impl TexelMap {
    /// Slots per texel: n², n the sub-samples per side.
    pub fn slots_per_texel(&self) -> usize {
        (self.subsamples * self.subsamples) as usize
    }

    /// Where slot `k` of texel (x, y) lies, in atlas pixel coordinates.
    pub fn slot_position(&self, x: u32, y: u32, k: u32) -> Vec2 {
        slot_position(self.seed, self.subsamples, self.footprint, x, y, k)
    }

    /// Texels that are covered or dilated (the ones that carry light).
    pub fn lit_texels(&self) -> usize {
        self.source.iter().filter(|&&s| s != NO_TEXEL).count()
    }

    /// Builds the map for a scene with the options' sub-texel samples, footprint, seed and
    /// dilation (the gutter reach in texels).
    pub fn build(scene: &Scene, options: &BakeOptions) -> TexelMap {
        let (subsamples, footprint) = (options.subsamples, options.texel_footprint);
        let (dilation, seed) = (options.dilation, options.seed);
        let atlas = scene.atlas;
        let (width, height) = (atlas.width as usize, atlas.height as usize);
        let slots = (subsamples * subsamples) as usize;
        let mut slot_triangle = vec![NO_TRIANGLE; width * height * slots];
        let mut overlapping_slots = vec![0u64; scene.meshes.len()];
        let mut shared_slots = 0u64;
        let size = Vec2::new(width as f32, height as f32);
        for (index, triangle) in scene.triangles.iter().enumerate() {
            if triangle.is_degenerate() {
                continue;
            }
            let p = triangle.atlas_uv.map(|uv| uv * size);
            let area = edge(p[0], p[1], p[2]);
            if area.abs() <= 1e-12 {
                continue;
            }
            let sign = area.signum();
            let lo = p[0].min(p[1]).min(p[2]).floor().max(Vec2::ZERO);
            let hi = p[0].max(p[1]).max(p[2]).ceil().min(size);
            for y in lo.y as u32..hi.y as u32 {
                for x in lo.x as u32..hi.x as u32 {
                    let texel = y as usize * width + x as usize;
                    for k in 0..slots as u32 {
                        let q = slot_position(seed, subsamples, footprint, x, y, k);
                        let inside = edge(p[1], p[2], q) * sign >= 0.0
                            && edge(p[2], p[0], q) * sign >= 0.0
                            && edge(p[0], p[1], q) * sign >= 0.0;
                        if !inside {
                            continue;
                        }
                        let slot = &mut slot_triangle[texel * slots + k as usize];
                        if *slot == NO_TRIANGLE {
                            *slot = index as u32;
                        } else if scene.triangles[*slot as usize].mesh == triangle.mesh {
                            overlapping_slots[triangle.mesh as usize] += 1;
                        } else {
                            shared_slots += 1;
                        }
                    }
                }
            }
        }
        let mut owner_mesh = vec![u32::MAX; width * height];
        let mut source = vec![NO_TEXEL; width * height];
        let mut counts: Vec<(u32, u32)> = Vec::with_capacity(slots);
        for texel in 0..width * height {
            let texel_slots = &mut slot_triangle[texel * slots..(texel + 1) * slots];
            counts.clear();
            for &t in texel_slots.iter().filter(|&&t| t != NO_TRIANGLE) {
                let mesh = scene.triangles[t as usize].mesh;
                match counts.iter_mut().find(|(m, _)| *m == mesh) {
                    Some((_, c)) => *c += 1,
                    None => counts.push((mesh, 1)),
                }
            }
            // Majority mesh, ties to the lower mesh index.
            let Some(&(owner, _)) = counts
                .iter()
                .max_by_key(|(m, c)| (*c, std::cmp::Reverse(*m)))
            else {
                continue;
            };
            for slot in texel_slots.iter_mut() {
                if *slot != NO_TRIANGLE && scene.triangles[*slot as usize].mesh != owner {
                    *slot = NO_TRIANGLE;
                }
            }
            owner_mesh[texel] = owner;
            source[texel] = texel as u32;
        }
        dilate(&mut owner_mesh, &mut source, width, height, dilation);
        TexelMap {
            atlas,
            subsamples,
            footprint,
            seed,
            slot_triangle,
            owner_mesh,
            source,
            overlapping_slots,
            shared_slots,
        }
    }
}

/// 2 × signed area of (a, b, c): positive when counter-clockwise.
#[inline]
fn edge(a: Vec2, b: Vec2, c: Vec2) -> f32 {
    (b - a).perp_dot(c - a)
}

/// Slot k of texel (x, y): stratum k of an n × n jittered grid over the texel, shrunk about
/// the texel's centre to `footprint` of its side: c + (o − ½) · f, c = (x + ½, y + ½), o the
/// offset in [0, 1)². A footprint of 1 takes o as it is (the same bits as before there was one).
fn slot_position(seed: u32, n: u32, footprint: f32, x: u32, y: u32, k: u32) -> Vec2 {
    let jitter = sampler::unit_pair(&[seed, 0x5eed_7e11, x, y, k]);
    let offset = sampler::stratified_offset(k, n, jitter);
    let offset = if footprint == 1.0 {
        offset
    } else {
        Vec2::splat(0.5) + (offset - Vec2::splat(0.5)) * footprint
    };
    Vec2::new(x as f32, y as f32) + offset
}

/// Gives every uncovered texel within `reach` texels (Chebyshev) of a covered one the
/// nearest covered texel's slots: smallest squared distance, then smallest (dy, dx) scan order.
fn dilate(owner_mesh: &mut [u32], source: &mut [u32], width: usize, height: usize, reach: u32) {
    if reach == 0 {
        return;
    }
    let covered: Vec<bool> = source.iter().map(|&s| s != NO_TEXEL).collect();
    let reach = reach as i64;
    for y in 0..height as i64 {
        for x in 0..width as i64 {
            let texel = (y as usize) * width + x as usize;
            if covered[texel] {
                continue;
            }
            let mut best: Option<(i64, usize)> = None;
            for dy in -reach..=reach {
                for dx in -reach..=reach {
                    let (nx, ny) = (x + dx, y + dy);
                    if nx < 0 || ny < 0 || nx >= width as i64 || ny >= height as i64 {
                        continue;
                    }
                    let neighbour = ny as usize * width + nx as usize;
                    let distance = dx * dx + dy * dy;
                    if covered[neighbour] && best.is_none_or(|(d, _)| distance < d) {
                        best = Some((distance, neighbour));
                    }
                }
            }
            if let Some((_, neighbour)) = best {
                source[texel] = neighbour as u32;
                owner_mesh[texel] = owner_mesh[neighbour];
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_whole_texel_footprint_keeps_the_jittered_strata_bit_for_bit() {
        for k in 0..16 {
            let jitter = sampler::unit_pair(&[7, 0x5eed_7e11, 3, 5, k]);
            let expected = Vec2::new(3.0, 5.0) + sampler::stratified_offset(k, 4, jitter);
            assert_eq!(slot_position(7, 4, 1.0, 3, 5, k), expected);
        }
    }

    #[test]
    fn a_half_footprint_spreads_the_slots_over_the_texels_central_half() {
        // 8 × 8 slots of texel (3, 5): all inside [3.25, 3.75) × [5.25, 5.75), and one in each
        // of the 8 × 8 strata of that square (so the footprint is covered evenly).
        let mut strata = [false; 64];
        for k in 0..64 {
            let p = slot_position(7, 8, 0.5, 3, 5, k);
            let local = (p - Vec2::new(3.25, 5.25)) / 0.5;
            assert!(
                (0.0..1.0).contains(&local.x) && (0.0..1.0).contains(&local.y),
                "slot {k} at {p}"
            );
            let stratum = (local.y * 8.0) as usize * 8 + (local.x * 8.0) as usize;
            assert!(!strata[stratum], "two slots in stratum {stratum}");
            strata[stratum] = true;
        }
    }
}

//! Where bounce cells are made smaller: blocks of the atlas across which the light changes
//! sharply.
//!
//! A cell carries one value of bounced light for all its texels, both as a source (its
//! direct light is their mean) and as a receiver (its texels read it, interpolated). Where
//! direct light jumps inside a block (the bright patch a panel hung under a ceiling throws
//! on it, a spot's cone, a lamp close to a wall) one value per 8 × 8 texels smears the jump
//! over the block and its neighbours, both in what the cell sends on and in what its texels
//! receive: the bias that sets the floor of bounced light against Cycles (issue 20).
//!
//! So the atlas is cut into cells on a quadtree: a `cell_size` block whose texels of one
//! mesh differ in unshadowed direct light by more than `SPLIT_RATIO` (and by more than
//! `SPLIT_FLOOR` of the scene's mean, so that no dark corner splits over a few lux) is cut
//! into four, and so on down to `MIN_LEAF` texels. The measure is the light every texel
//! would get with nothing in the way (`unshadowed_luminance`: the bake's own light samples,
//! no ray traced), so the cut is the same in every state and the same for the bake and for
//! `rebake`; shadows do not cut cells.
//!
//! Bounced light also jumps where direct light does not: where what a surface sees changes
//! (the ceiling over a panel hung under it sees the panel's black back). So a block is cut,
//! by the same rule with its own thresholds, where the first bounce its texels gather with
//! nothing shadowed (`cells::gather_probe`, a few probe rays per texel) jumps.

use super::direct_lighting::{DirectLighting, TexelSample};
use super::raster::TexelMap;
use crate::scene::{AtlasSpec, LightKind, Scene};

/// A block is cut when its brightest texel of one mesh holds more than this times its
/// darkest one's unshadowed light.
pub const SPLIT_RATIO: f32 = 3.0;
/// … and the two differ by more than this share of the scene's mean unshadowed light.
pub const SPLIT_FLOOR: f32 = 0.25;
/// A block is also cut when the first bounce its texels gather (`gather_probe`, smoothed)
/// differs by more than this ratio between two of its texels of one mesh…
pub const GATHER_SPLIT_RATIO: f32 = 2.0;
/// … and by more than this share of the scene's mean gathered light. Measured on
/// cornell_area at 512², 3 bounces, against a 1024-sample Cycles bake (relative RMSE 0.0157
/// with no such cut): 0.5 made 15 % more cells for 0.0117, 1.0 5 % for 0.0119, 1.5 1 % for
/// 0.0132 (docs/architecture.md, "Cells").
pub const GATHER_SPLIT_FLOOR: f32 = 1.0;
/// Leaves are never cut below this side, in texels.
pub const MIN_LEAF: u32 = 1;

/// One square of the quadtree that holds cells: texels `[x, x + size) × [y, y + size)`
/// (clipped to the atlas).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Leaf {
    /// Column of its top-left texel.
    pub x: u32,
    /// Row of its top-left texel.
    pub y: u32,
    /// Its side in texels: `cell_size`, halved at each cut (never below `MIN_LEAF`).
    pub size: u32,
}

/// Per texel, the luminance (Rec. 709) of the direct light it would get from every light at
/// its authored intensity with nothing in the way, at its first covered slot (a quarter of
/// the work of all its slots; a cut needs no more): the sum of that slot's light samples'
/// weighted irradiance, less an emitter's samples on its own texels (a flat panel does not light
/// itself, but its samples seen from a point lifted off it do not know that). Texels with no
/// sample (uncovered) get 0.
pub fn unshadowed_luminance(
    scene: &Scene,
    texels: &TexelMap,
    lighting: &DirectLighting,
) -> Vec<f32> {
    use rayon::prelude::*;
    let unshadowed = UnshadowedLight::new(scene);
    (0..texels.atlas.texel_count())
        .into_par_iter()
        .map(|texel| {
            let own = texels.owner_mesh[texel];
            let mut sum = glam::Vec3::ZERO;
            lighting
                .for_each_first_slot_sample(texel, |sample| unshadowed.add(&mut sum, own, sample));
            UnshadowedLight::luminance(sum)
        })
        .collect()
}

/// The sum `unshadowed_luminance` takes, one sample at a time: the bake's direct pass visits
/// every sample of every slot anyway, so it sums the first slot's on the way, in the same
/// order and to the same bits, and no separate pass is needed.
pub(crate) struct UnshadowedLight {
    /// Per light, the mesh that emits it (area lights).
    emitter_mesh: Vec<Option<u32>>,
}

impl UnshadowedLight {
    pub fn new(scene: &Scene) -> UnshadowedLight {
        let emitter_mesh = scene
            .lights
            .iter()
            .map(|light| match light.kind {
                LightKind::Area { mesh, .. } => Some(mesh),
                _ => None,
            })
            .collect();
        UnshadowedLight { emitter_mesh }
    }

    /// Adds `sample` of a texel of mesh `own_mesh` to `sum` if it is of the first covered
    /// slot and not of the texel's own emitter.
    #[inline]
    pub fn add(&self, sum: &mut glam::Vec3, own_mesh: u32, sample: &TexelSample) {
        if sample.first_slot && self.emitter_mesh[sample.light as usize] != Some(own_mesh) {
            *sum += sample.slot_irradiance;
        }
    }

    /// The luminance Y of a sum (`lightmap::luminance`).
    #[inline]
    pub fn luminance(sum: glam::Vec3) -> f32 {
        crate::lightmap::luminance(sum.to_array())
    }
}

/// The leaves of the atlas's quadtree, block by block in raster order and inside a block
/// depth first (top-left, top-right, bottom-left, bottom-right). `member(texel)` is the mesh
/// of a texel that joins a cell, or None; `light` is `unshadowed_luminance`, `gathered` the
/// smoothed probe of the first bounce (`cells::gather_probe`): a block is cut where either
/// jumps.
pub fn leaves(
    atlas: AtlasSpec,
    cell_size: u32,
    member: &dyn Fn(usize) -> Option<u32>,
    light: &[f32],
    gathered: &[f32],
) -> Vec<Leaf> {
    let (width, height) = (atlas.width, atlas.height);
    let members: Vec<usize> = (0..(width * height) as usize)
        .filter(|&t| member(t).is_some())
        .collect();
    let mean_of = |values: &[f32]| {
        members.iter().map(|&t| values[t] as f64).sum::<f64>() / members.len().max(1) as f64
    };
    let measures = [
        Measure {
            values: light,
            ratio: SPLIT_RATIO,
            floor: SPLIT_FLOOR * mean_of(light) as f32,
        },
        Measure {
            values: gathered,
            ratio: GATHER_SPLIT_RATIO,
            floor: GATHER_SPLIT_FLOOR * mean_of(gathered) as f32,
        },
    ];
    let mut out = Vec::new();
    let cs = cell_size.max(1);
    for by in 0..height.div_ceil(cs) {
        for bx in 0..width.div_ceil(cs) {
            split_into(
                Leaf {
                    x: bx * cs,
                    y: by * cs,
                    size: cs,
                },
                atlas,
                member,
                &measures,
                &mut out,
            );
        }
    }
    out
}

/// One per-texel measure a block is judged by, with its thresholds.
struct Measure<'a> {
    values: &'a [f32],
    ratio: f32,
    floor: f32,
}

/// Appends `leaf`, or its four quarters' leaves when its light changes too sharply.
fn split_into(
    leaf: Leaf,
    atlas: AtlasSpec,
    member: &dyn Fn(usize) -> Option<u32>,
    measures: &[Measure],
    out: &mut Vec<Leaf>,
) {
    let half = leaf.size / 2;
    if !leaf.size.is_multiple_of(2)
        || half < MIN_LEAF
        || !measures
            .iter()
            .any(|measure| too_sharp(leaf, atlas, member, measure))
    {
        out.push(leaf);
        return;
    }
    for (dx, dy) in [(0, 0), (half, 0), (0, half), (half, half)] {
        let quarter = Leaf {
            x: leaf.x + dx,
            y: leaf.y + dy,
            size: half,
        };
        if quarter.x < atlas.width && quarter.y < atlas.height {
            split_into(quarter, atlas, member, measures, out);
        }
    }
}

/// Whether some mesh's texels in `leaf` hold values v of the measure with
/// v_max > ratio · v_min and v_max − v_min > floor.
fn too_sharp(
    leaf: Leaf,
    atlas: AtlasSpec,
    member: &dyn Fn(usize) -> Option<u32>,
    measure: &Measure,
) -> bool {
    // (mesh, min, max) per mesh met; a block holds one or two meshes.
    let mut ranges: Vec<(u32, f32, f32)> = Vec::new();
    for y in leaf.y..(leaf.y + leaf.size).min(atlas.height) {
        for x in leaf.x..(leaf.x + leaf.size).min(atlas.width) {
            let texel = (y * atlas.width + x) as usize;
            let Some(mesh) = member(texel) else {
                continue;
            };
            let value = measure.values[texel];
            match ranges.iter_mut().find(|r| r.0 == mesh) {
                Some(range) => {
                    range.1 = range.1.min(value);
                    range.2 = range.2.max(value);
                }
                None => ranges.push((mesh, value, value)),
            }
        }
    }
    ranges
        .iter()
        .any(|&(_, min, max)| max > measure.ratio * min && max - min > measure.floor)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn atlas(size: u32) -> AtlasSpec {
        AtlasSpec::new(size, size, size)
    }

    #[test]
    fn a_jump_inside_a_block_cuts_it_down_to_the_smallest_leaves_along_the_jump() {
        // 16 × 16, blocks of 8, one mesh; light 100 left of x = 5, 1 right of it.
        let light: Vec<f32> = (0..256)
            .map(|t| if t % 16 < 5 { 100.0 } else { 1.0 })
            .collect();
        let member = |_: usize| Some(0u32);
        let leaves = leaves(atlas(16), 8, &member, &light, &[0.0; 256]);
        // The leaves tile the atlas exactly once.
        let mut covered = vec![0u32; 256];
        for leaf in &leaves {
            for y in leaf.y..leaf.y + leaf.size {
                for x in leaf.x..leaf.x + leaf.size {
                    covered[(y * 16 + x) as usize] += 1;
                }
            }
        }
        assert!(covered.iter().all(|&c| c == 1));
        // Right-hand blocks are uniform: whole. The jump between x = 4 and x = 5 is cut down
        // to single texels on either side of it; the rest of its block stays coarser.
        let leaf = |x, y, size| Leaf { x, y, size };
        for expected in [
            leaf(8, 0, 8),
            leaf(8, 8, 8),
            leaf(0, 0, 4),
            leaf(4, 0, 1),
            leaf(5, 0, 1),
            leaf(6, 0, 2),
        ] {
            assert!(leaves.contains(&expected), "{expected:?} in {leaves:?}");
        }
        assert!(leaves.iter().all(|l| l.size >= MIN_LEAF));
    }

    #[test]
    fn a_gentle_gradient_or_a_dim_one_does_not_cut() {
        let member = |_: usize| Some(0u32);
        // 2× across a block: under the ratio.
        let gentle: Vec<f32> = (0..256)
            .map(|t| 100.0 + 100.0 * (t % 16) as f32 / 15.0)
            .collect();
        assert_eq!(leaves(atlas(16), 8, &member, &gentle, &[0.0; 256]).len(), 4);
        // 10× but a few lux against a mean of hundreds: under the floor.
        let mut dim = vec![500.0f32; 256];
        for (t, value) in dim.iter_mut().enumerate() {
            if t % 16 >= 8 && t / 16 >= 8 {
                *value = if t % 2 == 0 { 0.5 } else { 5.0 };
            }
        }
        assert_eq!(leaves(atlas(16), 8, &member, &dim, &[0.0; 256]).len(), 4);
    }

    #[test]
    fn a_jump_in_the_gathered_light_cuts_where_direct_light_is_even() {
        // Direct light even; the gather sees 0 left of x = 5 (a panel's black back) and 50
        // right of it, against a mean of 34: cut down to single texels along the edge.
        let member = |_: usize| Some(0u32);
        let light = vec![100.0f32; 256];
        let gathered: Vec<f32> = (0..256)
            .map(|t| if t % 16 < 5 { 0.0 } else { 50.0 })
            .collect();
        let cut = leaves(atlas(16), 8, &member, &light, &gathered);
        assert!(
            cut.contains(&Leaf {
                x: 4,
                y: 0,
                size: 1
            }),
            "{cut:?}"
        );
        assert!(
            cut.contains(&Leaf {
                x: 5,
                y: 0,
                size: 1
            }),
            "{cut:?}"
        );
        assert!(
            cut.contains(&Leaf {
                x: 8,
                y: 0,
                size: 8
            }),
            "{cut:?}"
        );
        // A gentle change of what the texels gather does not cut.
        let gentle: Vec<f32> = (0..256).map(|t| 40.0 + (t % 16) as f32).collect();
        assert_eq!(leaves(atlas(16), 8, &member, &light, &gentle).len(), 4);
    }

    #[test]
    fn two_meshes_in_one_block_are_judged_apart() {
        // Left half mesh 0 at 100, right half mesh 1 at 1: each uniform, no cut.
        let light: Vec<f32> = (0..64)
            .map(|t| if t % 8 < 4 { 100.0 } else { 1.0 })
            .collect();
        let member = |t: usize| Some(if t % 8 < 4 { 0u32 } else { 1 });
        assert_eq!(leaves(atlas(8), 8, &member, &light, &[0.0; 64]).len(), 1);
    }
}

//! Bounced light against a reference per chart and per colour channel: where a pooled
//! luminance figure hides colour bleed (a red wall's light on a white box is mostly R), the
//! ratio of means of R, G and B over each chart of each mesh shows it.
//!
//! A chart here is a 4-connected set of compared texels of one mesh (a box's face, one wall
//! of a room mesh); it is named by its mesh and the axis its surface faces most
//! (`+X` … `−Z`, from the mean normal of the triangles under its texels). The texels compared
//! are the chart interiors `eval::cycles` compares (`interior_texels`).

use glam::Vec3;
use serde::{Deserialize, Serialize};

use relight_core::bake::raster::{TexelMap, NO_TRIANGLE};
use relight_core::lightmap::LUMINANCE_WEIGHTS as LUMA;
use relight_core::scene::Scene;

/// Ratios of means Σ candidate / Σ reference per channel over some texels.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ChannelRatios {
    /// The mesh's name.
    pub mesh: String,
    /// The axis the chart faces (`+X` … `−Z`), or `all` for a whole mesh or the scene.
    pub facing: String,
    /// Texels the ratios are over.
    pub texels: usize,
    /// The reference's mean per channel, lux.
    pub reference_mean: [f64; 3],
    /// Σ candidate / Σ reference, per channel (R, G, B).
    pub ratio: [f64; 3],
    /// The same on Rec. 709 luminance.
    pub luminance_ratio: f64,
}

/// Charts with fewer compared texels than this are left out of the per-chart list (their
/// means are a handful of noisy texels); they still count in their mesh's row.
const MIN_CHART_TEXELS: usize = 64;

/// Per chart, per mesh and over everything (in that order within the result: charts, then
/// meshes, then one `all` row named `scene`): channel ratios of `candidate` against
/// `reference` (RGBA, lux, one atlas of `texels`' size) over the texels `compared` flags.
pub fn channel_ratios(
    scene: &Scene,
    texels: &TexelMap,
    candidate: &[f32],
    reference: &[f32],
    compared: &[bool],
) -> Vec<ChannelRatios> {
    let width = texels.atlas.width as usize;
    let count = compared.len();
    let mesh_of = |texel: usize| texels.owner_mesh.get(texel).copied().unwrap_or(u32::MAX);
    // Charts: flood fill over compared texels of one mesh.
    let mut chart = vec![u32::MAX; count];
    let mut charts: Vec<Vec<usize>> = Vec::new();
    for start in 0..count {
        if !compared[start] || chart[start] != u32::MAX || mesh_of(start) == u32::MAX {
            continue;
        }
        let id = charts.len() as u32;
        let mesh = mesh_of(start);
        let mut members = vec![start];
        chart[start] = id;
        let mut next = 0;
        while next < members.len() {
            let texel = members[next];
            next += 1;
            let (x, y) = (texel % width, texel / width);
            let neighbours = [
                (x > 0).then(|| texel - 1),
                (x + 1 < width).then(|| texel + 1),
                (y > 0).then(|| texel - width),
                (texel + width < count).then(|| texel + width),
            ];
            for n in neighbours.into_iter().flatten() {
                if compared[n] && chart[n] == u32::MAX && mesh_of(n) == mesh {
                    chart[n] = id;
                    members.push(n);
                }
            }
        }
        charts.push(members);
    }
    let slots = texels.slots_per_texel();
    let facing = |members: &[usize]| -> String {
        let normal: Vec3 = members
            .iter()
            .flat_map(|&texel| texels.slot_triangle[texel * slots..(texel + 1) * slots].iter())
            .filter(|&&t| t != NO_TRIANGLE)
            .map(|&t| scene.triangles[t as usize].cross().normalize_or_zero())
            .sum();
        axis_name(normal)
    };
    let mesh_name = |mesh: u32| {
        scene
            .meshes
            .get(mesh as usize)
            .map_or_else(|| format!("mesh {mesh}"), |m| m.name.clone())
    };
    let mut rows: Vec<ChannelRatios> = charts
        .iter()
        .filter(|members| members.len() >= MIN_CHART_TEXELS)
        .map(|members| {
            ratios_over(
                mesh_name(mesh_of(members[0])),
                facing(members),
                members.iter().copied(),
                candidate,
                reference,
            )
        })
        .collect();
    rows.sort_by(|a, b| a.mesh.cmp(&b.mesh).then(a.facing.cmp(&b.facing)));
    let mut meshes: Vec<u32> = (0..count)
        .filter(|&t| compared[t])
        .map(mesh_of)
        .filter(|&m| m != u32::MAX)
        .collect();
    meshes.sort_unstable();
    meshes.dedup();
    for mesh in meshes {
        rows.push(ratios_over(
            mesh_name(mesh),
            "all".into(),
            (0..count).filter(|&t| compared[t] && mesh_of(t) == mesh),
            candidate,
            reference,
        ));
    }
    rows.push(ratios_over(
        "scene".into(),
        "all".into(),
        (0..count).filter(|&t| compared[t]),
        candidate,
        reference,
    ));
    rows
}

/// The channel ratios over `members`.
fn ratios_over(
    mesh: String,
    facing: String,
    members: impl Iterator<Item = usize>,
    candidate: &[f32],
    reference: &[f32],
) -> ChannelRatios {
    let (mut sum_candidate, mut sum_reference, mut texels) = ([0.0f64; 3], [0.0f64; 3], 0);
    for texel in members {
        for k in 0..3 {
            sum_candidate[k] += candidate[texel * 4 + k] as f64;
            sum_reference[k] += reference[texel * 4 + k] as f64;
        }
        texels += 1;
    }
    let ratio = |c: f64, r: f64| if r > 0.0 { c / r } else { f64::NAN };
    let luma = |sums: &[f64; 3]| (0..3).map(|k| LUMA[k] * sums[k]).sum::<f64>();
    ChannelRatios {
        mesh,
        facing,
        texels,
        reference_mean: sum_reference.map(|s| s / texels.max(1) as f64),
        ratio: [0, 1, 2].map(|k| ratio(sum_candidate[k], sum_reference[k])),
        luminance_ratio: ratio(luma(&sum_candidate), luma(&sum_reference)),
    }
}

/// The axis a normal points along most: `+X`, `−X`, `+Y`, `−Y`, `+Z` or `−Z`.
fn axis_name(normal: Vec3) -> String {
    let abs = normal.abs();
    let (axis, value) = if abs.x >= abs.y && abs.x >= abs.z {
        ("X", normal.x)
    } else if abs.y >= abs.z {
        ("Y", normal.y)
    } else {
        ("Z", normal.z)
    };
    format!("{}{axis}", if value < 0.0 { "−" } else { "+" })
}

/// The texels of a `width`×`height` atlas whose every texel within `erosion` (Chebyshev
/// distance) is `covered`: chart interiors.
pub fn interior_texels(covered: &[bool], width: u32, height: u32, erosion: i64) -> Vec<bool> {
    let (w, h) = (width as i64, height as i64);
    let at = |x: i64, y: i64| {
        (0..w).contains(&x) && (0..h).contains(&y) && covered[(y * w + x) as usize]
    };
    (0..h)
        .flat_map(|y| (0..w).map(move |x| (x, y)))
        .map(|(x, y)| {
            (-erosion..=erosion).all(|dy| (-erosion..=erosion).all(|dx| at(x + dx, y + dy)))
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn axis_names_follow_the_largest_component() {
        assert_eq!(axis_name(Vec3::new(0.1, -0.9, 0.2)), "−Y");
        assert_eq!(axis_name(Vec3::new(0.7, 0.1, -0.6)), "+X");
        assert_eq!(axis_name(Vec3::new(0.0, 0.2, -0.6)), "−Z");
    }

    #[test]
    fn interiors_leave_out_the_border_and_texels_near_an_uncovered_one() {
        // 7 × 7, covered but for the centre (3, 3); erosion 1.
        let mut covered = vec![true; 49];
        covered[3 * 7 + 3] = false;
        let interior = interior_texels(&covered, 7, 7, 1);
        let expected: Vec<bool> = (0..49)
            .map(|t: usize| {
                let (x, y) = ((t % 7) as i64, (t / 7) as i64);
                (1..=5).contains(&x)
                    && (1..=5).contains(&y)
                    && ((x - 3).abs() > 1 || (y - 3).abs() > 1)
            })
            .collect();
        assert_eq!(interior, expected);
        assert_eq!(interior.iter().filter(|&&i| i).count(), 25 - 9);
    }
}

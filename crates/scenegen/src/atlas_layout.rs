//! The "shared atlas" light-map layout: every chart of every mesh of a scene gets its own
//! rectangle of one [0,1]² atlas, sized by the chart's world-space extent so that texel
//! density is about the same everywhere, and at least `gap_texels` texels away from any other
//! chart and from the atlas border at the given atlas resolution.
//!
//! Charts are placed by a shelf packer; the density is the largest one (found by bisection)
//! at which everything fits. Each chart's TEXCOORD_1 is then rewritten as a scale and offset
//! of its per-mesh square layout.

use super::shapes::{MeshData, UvRect};
use anyhow::{bail, ensure, Result};
use glam::{Mat4, Vec2, Vec3};

/// Where one chart went.
#[derive(Clone, Debug, PartialEq)]
pub struct ChartPlacement {
    /// Index of the mesh in the slice given to `AtlasLayout::pack`.
    pub mesh: usize,
    /// Index into the mesh's `uv1_charts()`.
    pub chart: usize,
    /// `[x, y, width, height]` in texels; the chart's UV rectangle maps exactly onto it.
    pub texels: [u32; 4],
}

impl ChartPlacement {
    /// The placement as a rectangle of the [0,1]² atlas.
    pub fn uv_rect(&self, atlas_size: u32) -> UvRect {
        let size = atlas_size as f32;
        let [x, y, w, h] = self.texels.map(|t| t as f32);
        UvRect {
            min: [x / size, y / size],
            max: [(x + w) / size, (y + h) / size],
        }
    }
}

/// A packing of all charts of a set of meshes into one square atlas.
#[derive(Clone, Debug)]
pub struct AtlasLayout {
    /// The atlas's side, in texels.
    pub atlas_size: u32,
    /// The least gap, in texels, between two charts and between a chart and the border.
    pub gap_texels: u32,
    /// Texels per world unit along the charts.
    pub texels_per_unit: f64,
    /// Every placed chart, by mesh and then chart (meshes without TEXCOORD_1 have none).
    pub placements: Vec<ChartPlacement>,
}

/// A chart to place: which one, and its world-space width and height.
struct ChartExtent {
    mesh: usize,
    chart: usize,
    world: [f64; 2],
}

impl AtlasLayout {
    /// Packs the charts of `meshes`, each measured after its world transform.
    /// Meshes without TEXCOORD_1 take no space. Fails when even one texel per chart does not
    /// fit, or when a mesh's chart list does not match its vertices.
    pub fn pack(meshes: &[(&MeshData, Mat4)], atlas_size: u32, gap_texels: u32) -> Result<Self> {
        ensure!(atlas_size > 0, "atlas size must be positive");
        let mut charts = Vec::new();
        for (mesh_index, (mesh, world)) in meshes.iter().enumerate() {
            for (chart_index, world_size) in chart_world_sizes(mesh, world)?.into_iter().enumerate()
            {
                charts.push(ChartExtent {
                    mesh: mesh_index,
                    chart: chart_index,
                    world: world_size,
                });
            }
        }
        let total_area: f64 = charts.iter().map(|c| c.world[0] * c.world[1]).sum();
        // No packing can beat covering the atlas completely.
        let mut high = if total_area > 0.0 {
            f64::from(atlas_size) / total_area.sqrt()
        } else {
            1.0
        };
        let mut low = high / 65536.0;
        let Some(mut best) = shelf_pack(&texel_sizes(&charts, low), atlas_size, gap_texels) else {
            bail!(
                "{} charts with {gap_texels}-texel gaps do not fit a {atlas_size}² atlas",
                charts.len()
            );
        };
        for _ in 0..48 {
            let mid = 0.5 * (low + high);
            match shelf_pack(&texel_sizes(&charts, mid), atlas_size, gap_texels) {
                Some(fit) => {
                    low = mid;
                    best = fit;
                }
                None => high = mid,
            }
        }
        let placements = charts
            .iter()
            .zip(best)
            .map(|(chart, texels)| ChartPlacement {
                mesh: chart.mesh,
                chart: chart.chart,
                texels,
            })
            .collect();
        Ok(AtlasLayout {
            atlas_size,
            gap_texels,
            texels_per_unit: low,
            placements,
        })
    }

    /// Rewrites TEXCOORD_1 of `mesh` (the mesh with index `mesh_index` when packing) so each
    /// chart fills its placement, and records the new chart rectangles in `mesh.charts`.
    pub fn apply(&self, mesh_index: usize, mesh: &mut MeshData) {
        let mut charts = mesh.uv1_charts();
        for placement in self.placements.iter().filter(|p| p.mesh == mesh_index) {
            let Some(chart) = charts.get_mut(placement.chart) else {
                continue;
            };
            let from = chart.rect;
            let to = placement.uv_rect(self.atlas_size);
            let map = |value: f32, axis: usize| {
                let extent = from.max[axis] - from.min[axis];
                let s = if extent > 0.0 {
                    (value - from.min[axis]) / extent
                } else {
                    0.0
                };
                to.min[axis] + s * (to.max[axis] - to.min[axis])
            };
            for k in chart.vertices.clone() {
                if let Some(uv) = mesh.uv1.get_mut(k as usize) {
                    *uv = [map(uv[0], 0), map(uv[1], 1)];
                }
            }
            chart.rect = to;
        }
        mesh.charts = charts;
    }
}

/// World-space width and height of each chart's UV rectangle: the area-weighted mean length
/// of ∂P/∂u and ∂P/∂v over the chart's triangles, times the rectangle's UV size.
fn chart_world_sizes(mesh: &MeshData, world: &Mat4) -> Result<Vec<[f64; 2]>> {
    let charts = mesh.uv1_charts();
    if charts.is_empty() {
        return Ok(Vec::new());
    }
    ensure!(
        mesh.uv1.len() == mesh.positions.len(),
        "TEXCOORD_1 has {} entries for {} vertices",
        mesh.uv1.len(),
        mesh.positions.len()
    );
    let vertex_count = mesh.positions.len() as u32;
    let mut chart_of_vertex = vec![usize::MAX; mesh.positions.len()];
    for (index, chart) in charts.iter().enumerate() {
        ensure!(
            chart.vertices.start <= chart.vertices.end && chart.vertices.end <= vertex_count,
            "chart {index} covers vertices {:?} of {vertex_count}",
            chart.vertices
        );
        for k in chart.vertices.clone() {
            ensure!(
                chart_of_vertex[k as usize] == usize::MAX,
                "vertex {k} belongs to two charts"
            );
            chart_of_vertex[k as usize] = index;
        }
    }
    // Per chart: Σ area, Σ area·|∂P/∂u|, Σ area·|∂P/∂v|.
    let mut sums = vec![[0.0f64; 3]; charts.len()];
    for tri in mesh.indices.chunks_exact(3) {
        ensure!(
            tri.iter().all(|&k| k < vertex_count),
            "index out of range in triangle {tri:?}"
        );
        let chart = chart_of_vertex[tri[0] as usize];
        ensure!(
            tri.iter().all(|&k| chart_of_vertex[k as usize] == chart),
            "triangle {tri:?} spans two charts"
        );
        if chart == usize::MAX {
            continue;
        }
        let p =
            [0, 1, 2].map(|k| world.transform_point3(Vec3::from(mesh.positions[tri[k] as usize])));
        let t = [0, 1, 2].map(|k| Vec2::from(mesh.uv1[tri[k] as usize]));
        let (e1, e2) = (p[1] - p[0], p[2] - p[0]);
        let (d1, d2) = (t[1] - t[0], t[2] - t[0]);
        let det = d1.x * d2.y - d2.x * d1.y;
        let area = 0.5 * e1.cross(e2).length();
        if det.abs() <= f32::EPSILON * (d1.length() * d2.length()) || area.is_nan() || area <= 0.0 {
            continue;
        }
        let dp_du = (e1 * d2.y - e2 * d1.y) / det;
        let dp_dv = (e2 * d1.x - e1 * d2.x) / det;
        let sum = &mut sums[chart];
        sum[0] += f64::from(area);
        sum[1] += f64::from(area * dp_du.length());
        sum[2] += f64::from(area * dp_dv.length());
    }
    Ok(charts
        .iter()
        .zip(sums)
        .map(|(chart, [area, along_u, along_v])| {
            if area > 0.0 {
                [
                    along_u / area * f64::from(chart.rect.width()),
                    along_v / area * f64::from(chart.rect.height()),
                ]
            } else {
                [0.0, 0.0]
            }
        })
        .collect())
}

/// Texel sizes of the charts at `texels_per_unit`, at least one texel each way. A size within
/// float noise above a whole number of texels is rounded down to it.
fn texel_sizes(charts: &[ChartExtent], texels_per_unit: f64) -> Vec<[u32; 2]> {
    charts
        .iter()
        .map(|c| {
            c.world.map(|extent| {
                let texels = extent * texels_per_unit;
                (texels - 1e-4 * texels.max(1.0)).ceil().clamp(1.0, 1e9) as u32
            })
        })
        .collect()
}

/// Shelf packing, tallest first: `[x, y, w, h]` for each size (in input order), with `gap`
/// free texels between any two rectangles and between a rectangle and the border; `None` if
/// they do not fit.
fn shelf_pack(sizes: &[[u32; 2]], atlas_size: u32, gap: u32) -> Option<Vec<[u32; 4]>> {
    let (atlas, gap) = (u64::from(atlas_size), u64::from(gap));
    let mut order: Vec<usize> = (0..sizes.len()).collect();
    order.sort_by_key(|&i| {
        (
            std::cmp::Reverse(sizes[i][1]),
            std::cmp::Reverse(sizes[i][0]),
            i,
        )
    });
    let mut placed = vec![[0u32; 4]; sizes.len()];
    let (mut x, mut y, mut shelf_height) = (gap, gap, 0u64);
    for i in order {
        let (w, h) = (u64::from(sizes[i][0]), u64::from(sizes[i][1]));
        if w + 2 * gap > atlas {
            return None;
        }
        if x + w + gap > atlas {
            y += shelf_height + gap;
            x = gap;
            shelf_height = 0;
        }
        if y + h + gap > atlas {
            return None;
        }
        placed[i] = [x as u32, y as u32, w as u32, h as u32];
        x += w + gap;
        shelf_height = shelf_height.max(h);
    }
    Some(placed)
}

#[cfg(test)]
mod tests {
    use super::super::shapes::{box_mesh, quad, room};
    use super::*;

    /// Texel distance between two placements: the larger of the x and y clearances.
    fn clearance(a: &[u32; 4], b: &[u32; 4]) -> i64 {
        let [ax, ay, aw, ah] = a.map(i64::from);
        let [bx, by, bw, bh] = b.map(i64::from);
        let x = (bx - (ax + aw)).max(ax - (bx + bw));
        let y = (by - (ay + ah)).max(ay - (by + bh));
        x.max(y)
    }

    fn sample_meshes() -> Vec<(MeshData, Mat4)> {
        let room = room([24.0, 6.0, 14.0]);
        let mut meshes = vec![
            (room.floor, Mat4::IDENTITY),
            (room.ceiling, Mat4::IDENTITY),
            (room.back, Mat4::IDENTITY),
            (room.front, Mat4::IDENTITY),
            (room.left, Mat4::IDENTITY),
            (room.right, Mat4::IDENTITY),
            (quad(2.0, 1.0), Mat4::from_scale(Vec3::splat(2.0))),
        ];
        for k in 0..30 {
            let size = [0.3 + 0.05 * k as f32, 0.5 + 0.1 * (k % 7) as f32, 0.4];
            meshes.push((box_mesh(size), Mat4::IDENTITY));
        }
        meshes
    }

    #[test]
    fn shared_atlas_charts_stay_apart_and_inside() {
        let mut meshes = sample_meshes();
        let refs: Vec<(&MeshData, Mat4)> = meshes.iter().map(|(m, w)| (m, *w)).collect();
        let (size, gap) = (1024, 3);
        let layout = AtlasLayout::pack(&refs, size, gap).expect("fits");
        assert_eq!(layout.placements.len(), 7 + 30 * 6);
        for (i, a) in layout.placements.iter().enumerate() {
            let [x, y, w, h] = a.texels;
            assert!(x >= gap && y >= gap && x + w + gap <= size && y + h + gap <= size);
            for b in &layout.placements[i + 1..] {
                assert!(
                    clearance(&a.texels, &b.texels) >= i64::from(gap),
                    "{a:?} {b:?}"
                );
            }
        }
        // Density is roughly uniform: the 24 m floor gets about 24 × texels_per_unit texels.
        let floor = &layout.placements[0];
        let want = 24.0 * layout.texels_per_unit;
        assert!(
            (f64::from(floor.texels[2]) - want).abs() <= 1.0,
            "{floor:?} vs {want}"
        );
        // The scaled quad counts its world size (4 m × 2 m).
        let scaled = layout
            .placements
            .iter()
            .find(|p| p.mesh == 6)
            .expect("quad placed");
        let want = 4.0 * layout.texels_per_unit;
        assert!(
            (f64::from(scaled.texels[2]) - want).abs() <= 1.0,
            "{scaled:?} vs {want}"
        );
        // Packing uses a fair share of the atlas.
        let used: u64 = layout
            .placements
            .iter()
            .map(|p| u64::from(p.texels[2] * p.texels[3]))
            .sum();
        assert!(
            used as f64 > 0.5 * f64::from(size * size),
            "only {used} texels used"
        );

        for (index, (mesh, _)) in meshes.iter_mut().enumerate() {
            layout.apply(index, mesh);
        }
        // Every triangle's TEXCOORD_1 lies inside its chart's placement, within [0,1], and
        // triangles of different charts are at least `gap` texels apart.
        let mut boxes = Vec::new();
        for (index, (mesh, _)) in meshes.iter().enumerate() {
            for (chart_index, chart) in mesh.charts.iter().enumerate() {
                let placement = layout
                    .placements
                    .iter()
                    .find(|p| p.mesh == index && p.chart == chart_index)
                    .expect("placed");
                let rect = placement.uv_rect(size);
                let mut lo = [f32::INFINITY; 2];
                let mut hi = [f32::NEG_INFINITY; 2];
                for k in chart.vertices.clone() {
                    let uv = mesh.uv1[k as usize];
                    for axis in 0..2 {
                        assert!((0.0..=1.0).contains(&uv[axis]));
                        assert!(
                            uv[axis] >= rect.min[axis] - 1e-6 && uv[axis] <= rect.max[axis] + 1e-6
                        );
                        lo[axis] = lo[axis].min(uv[axis]);
                        hi[axis] = hi[axis].max(uv[axis]);
                    }
                }
                boxes.push((lo, hi));
            }
        }
        let gap_uv = gap as f32 / size as f32 - 1e-6;
        for (i, (alo, ahi)) in boxes.iter().enumerate() {
            for (blo, bhi) in &boxes[i + 1..] {
                let x = (blo[0] - ahi[0]).max(alo[0] - bhi[0]);
                let y = (blo[1] - ahi[1]).max(alo[1] - bhi[1]);
                assert!(x.max(y) >= gap_uv);
            }
        }
    }

    #[test]
    fn packing_is_deterministic() {
        let meshes = sample_meshes();
        let refs: Vec<(&MeshData, Mat4)> = meshes.iter().map(|(m, w)| (m, *w)).collect();
        let a = AtlasLayout::pack(&refs, 512, 3).expect("fits");
        let b = AtlasLayout::pack(&refs, 512, 3).expect("fits");
        assert!(a.placements == b.placements, "two packings differ");
    }

    #[test]
    fn meshes_without_light_map_uv_take_no_space() {
        let mut mesh = box_mesh([1.0; 3]);
        mesh.uv1.clear();
        let layout = AtlasLayout::pack(&[(&mesh, Mat4::IDENTITY)], 64, 3).expect("fits");
        assert!(layout.placements.is_empty());
    }

    #[test]
    fn implicit_single_chart_is_packed_whole() {
        let mut mesh = quad(1.0, 1.0);
        mesh.charts.clear();
        let layout = AtlasLayout::pack(&[(&mesh, Mat4::IDENTITY)], 64, 3).expect("fits");
        assert_eq!(layout.placements.len(), 1);
        layout.apply(0, &mut mesh);
        assert_eq!(mesh.charts.len(), 1);
    }

    #[test]
    fn too_many_charts_are_an_error() {
        let boxes: Vec<MeshData> = (0..40).map(|_| box_mesh([1.0; 3])).collect();
        let refs: Vec<(&MeshData, Mat4)> = boxes.iter().map(|m| (m, Mat4::IDENTITY)).collect();
        assert!(AtlasLayout::pack(&refs, 32, 3).is_err());
    }
}

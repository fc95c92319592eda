//! Light-map UV layouts. TEXCOORD_1 comes either as one shared atlas (every mesh's charts
//! placed apart in one [0,1]² square) or as one UV square per mesh (each mesh fills its own
//! [0,1]², so meshes overlap in UV space). In the second case each square is packed into its
//! own rectangle of the atlas, sized by the mesh's world surface area (uniform texel density),
//! with a gutter, by the `guillotiere` rectangle packer.

use glam::Vec2;
use guillotiere::{size2, AtlasAllocator};
use serde::{Deserialize, Serialize};

use super::AtlasSpec;

/// How TEXCOORD_1 maps to the atlas.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum UvLayout {
    /// TEXCOORD_1 already is the atlas: scale 1, offset 0 for every mesh.
    SharedAtlas,
    /// Each mesh's TEXCOORD_1 fills its own square; the baker packs the squares.
    PerMesh,
}

impl std::str::FromStr for UvLayout {
    type Err = String;
    fn from_str(text: &str) -> Result<Self, Self::Err> {
        match text {
            "atlas" | "shared" | "shared_atlas" => Ok(UvLayout::SharedAtlas),
            "per_mesh" | "per-mesh" | "mesh" => Ok(UvLayout::PerMesh),
            other => Err(format!(
                "unknown light-map UV layout '{other}' (expected 'atlas' or 'per_mesh')"
            )),
        }
    }
}

/// Resolution of the coarse grid used to decide whether meshes overlap in UV space.
const DETECT_GRID: usize = 128;

/// Decides the layout from the UVs: if a noticeable share of the UV area is covered by more
/// than one mesh, the meshes each have their own square. Returns the layout and the reason.
pub fn detect(mesh_uv_triangles: &[Vec<[Vec2; 3]>]) -> (UvLayout, String) {
    if mesh_uv_triangles.len() < 2 {
        return (
            UvLayout::SharedAtlas,
            "one mesh: its TEXCOORD_1 is the atlas".into(),
        );
    }
    // owner[cell] = first mesh covering the cell centre; shared counts cells claimed twice.
    let mut owner = vec![u32::MAX; DETECT_GRID * DETECT_GRID];
    let mut shared_cell = vec![false; DETECT_GRID * DETECT_GRID];
    // seen_by[cell] = the last mesh that saw the cell: one grid for all meshes, not one
    // cleared grid per mesh (200 000 instances would clear 3 GB).
    let mut seen_by = vec![u32::MAX; DETECT_GRID * DETECT_GRID];
    let (mut covered, mut shared) = (0usize, 0usize);
    for (mesh, triangles) in mesh_uv_triangles.iter().enumerate() {
        for uv in triangles {
            for_each_cell_centre(uv, DETECT_GRID, |cell| {
                if seen_by[cell] == mesh as u32 {
                    return;
                }
                seen_by[cell] = mesh as u32;
                if owner[cell] == u32::MAX {
                    owner[cell] = mesh as u32;
                    covered += 1;
                } else if owner[cell] != mesh as u32 && !shared_cell[cell] {
                    shared_cell[cell] = true;
                    shared += 1;
                }
            });
        }
    }
    if covered > 0 && shared * 100 > covered {
        (
            UvLayout::PerMesh,
            format!(
                "meshes overlap in TEXCOORD_1 ({shared} of {covered} coarse cells shared): packing one square per mesh"
            ),
        )
    } else {
        (
            UvLayout::SharedAtlas,
            "meshes' TEXCOORD_1 charts are disjoint: using them as one shared atlas".into(),
        )
    }
}

fn for_each_cell_centre(uv: &[Vec2; 3], grid: usize, mut visit: impl FnMut(usize)) {
    let scale = grid as f32;
    let p = uv.map(|v| v * scale);
    let min = p[0].min(p[1]).min(p[2]).floor().max(Vec2::ZERO);
    let max = p[0].max(p[1]).max(p[2]).ceil().min(Vec2::splat(scale));
    let edge = |a: Vec2, b: Vec2, c: Vec2| (b - a).perp_dot(c - a);
    let area = edge(p[0], p[1], p[2]);
    if area.abs() <= f32::EPSILON {
        return;
    }
    for y in min.y as usize..max.y as usize {
        for x in min.x as usize..max.x as usize {
            let c = Vec2::new(x as f32 + 0.5, y as f32 + 0.5);
            let w0 = edge(p[1], p[2], c) * area.signum();
            let w1 = edge(p[2], p[0], c) * area.signum();
            let w2 = edge(p[0], p[1], c) * area.signum();
            if w0 >= 0.0 && w1 >= 0.0 && w2 >= 0.0 {
                visit(y * grid + x);
            }
        }
    }
}

/// Smallest side, in texels, that a mesh's square gets however small its area (2 in atlases
/// under 64², 4 above).
fn min_side(atlas: AtlasSpec) -> i32 {
    if atlas.width.min(atlas.height) < 64 {
        2
    } else {
        4
    }
}

/// Packs one square per mesh into the atlas, sides ∝ √(area) (equal texel density), each
/// square surrounded by `gutter` texels that no other chart uses. Returns per mesh the map
/// `atlas_uv = uv · (su, sv) + (ou, ov)` as `[su, sv, ou, ov]`.
pub fn pack_per_mesh(
    mesh_areas: &[f32],
    atlas: AtlasSpec,
    gutter: u32,
) -> Result<Vec<[f32; 4]>, String> {
    let gutter = gutter as i32;
    let total_area: f64 = mesh_areas.iter().map(|a| a.max(0.0) as f64).sum();
    if mesh_areas.is_empty() {
        return Ok(Vec::new());
    }
    let smallest_side = min_side(atlas);
    // Side of mesh i at density d (texels per scene unit): s_i = max(min side, ⌊d·√A_i⌋).
    let sides_at = |density: f64| -> Vec<i32> {
        mesh_areas
            .iter()
            .map(|area| ((density * (area.max(0.0) as f64).sqrt()) as i32).max(smallest_side))
            .collect()
    };
    let upper = ((atlas.width as f64 * atlas.height as f64) / total_area.max(1e-30)).sqrt();
    let smallest = sides_at(0.0);
    // The squares and their gutters cannot take more texels than the atlas has: refused
    // before any packing (a file of 200 000 instances is refused at once).
    let least_texels = mesh_areas.len() as u64 * ((smallest_side + gutter) as u64).pow(2);
    let fits_by_area = least_texels <= atlas.width as u64 * atlas.height as u64;
    let packed = if fits_by_area {
        try_pack(&smallest, atlas, gutter)
    } else {
        None
    };
    let mut best = packed.ok_or_else(|| {
        format!(
            "the {}×{} atlas cannot hold {} meshes of at least {smallest_side}×{smallest_side} texels with a {gutter}-texel gutter; use a larger --atlas-size",
            atlas.width,
            atlas.height,
            mesh_areas.len()
        )
    })?;
    let (mut low, mut high) = (0.0f64, upper);
    for _ in 0..28 {
        let middle = 0.5 * (low + high);
        match try_pack(&sides_at(middle), atlas, gutter) {
            Some(layout) => {
                best = layout;
                low = middle;
            }
            None => high = middle,
        }
    }
    Ok(best)
}

/// Places squares of the given sides (plus gutter) largest first; None if they do not fit.
fn try_pack(sides: &[i32], atlas: AtlasSpec, gutter: i32) -> Option<Vec<[f32; 4]>> {
    let mut order: Vec<usize> = (0..sides.len()).collect();
    order.sort_by_key(|&i| (std::cmp::Reverse(sides[i]), i));
    let mut allocator = AtlasAllocator::new(size2(atlas.width as i32, atlas.height as i32));
    let mut result = vec![[0.0f32; 4]; sides.len()];
    let (width, height) = (atlas.width as f32, atlas.height as f32);
    for i in order {
        let cell = sides[i] + gutter;
        let allocation = allocator.allocate(size2(cell, cell))?;
        let inner_x = allocation.rectangle.min.x + gutter / 2;
        let inner_y = allocation.rectangle.min.y + gutter / 2;
        result[i] = [
            sides[i] as f32 / width,
            sides[i] as f32 / height,
            inner_x as f32 / width,
            inner_y as f32 / height,
        ];
    }
    Some(result)
}

/// Texels of gutter around every packed per-mesh square: 4 from 256² up, fewer below, so that
/// tiny atlases still hold a few meshes.
pub fn pack_gutter(atlas_size: u32) -> u32 {
    match atlas_size {
        256.. => 4,
        64.. => 2,
        _ => 1,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn square() -> Vec<[Vec2; 3]> {
        vec![
            [
                Vec2::new(0.0, 0.0),
                Vec2::new(1.0, 0.0),
                Vec2::new(1.0, 1.0),
            ],
            [
                Vec2::new(0.0, 0.0),
                Vec2::new(1.0, 1.0),
                Vec2::new(0.0, 1.0),
            ],
        ]
    }

    #[test]
    fn overlapping_squares_are_per_mesh_and_disjoint_charts_are_shared() {
        assert_eq!(detect(&[square(), square()]).0, UvLayout::PerMesh);
        let left: Vec<[Vec2; 3]> = square()
            .into_iter()
            .map(|t| t.map(|v| v * Vec2::new(0.45, 1.0)))
            .collect();
        let right: Vec<[Vec2; 3]> = left
            .iter()
            .map(|t| t.map(|v| v + Vec2::new(0.5, 0.0)))
            .collect();
        assert_eq!(detect(&[left, right]).0, UvLayout::SharedAtlas);
    }

    #[test]
    fn packed_squares_are_disjoint_with_gutter_and_sized_by_area() {
        let atlas = AtlasSpec::new(256, 256, 32);
        let areas = [4.0, 1.0, 1.0, 0.25, 9.0, 0.0];
        let layout = pack_per_mesh(&areas, atlas, 4).expect("fits");
        let rects: Vec<[f32; 4]> = layout
            .iter()
            .map(|[su, sv, ou, ov]| [ou * 256.0, ov * 256.0, (ou + su) * 256.0, (ov + sv) * 256.0])
            .collect();
        for (i, a) in rects.iter().enumerate() {
            assert!(
                a[0] >= 2.0 && a[1] >= 2.0 && a[2] <= 254.0 && a[3] <= 254.0,
                "{a:?}"
            );
            for b in &rects[i + 1..] {
                let gap_x = (b[0] - a[2]).max(a[0] - b[2]);
                let gap_y = (b[1] - a[3]).max(a[1] - b[3]);
                assert!(
                    gap_x >= 4.0 || gap_y >= 4.0,
                    "{a:?} and {b:?} closer than the gutter"
                );
            }
        }
        // Side ∝ √area: mesh 4 (area 9) is three times mesh 1 (area 1), within rounding.
        let ratio = layout[4][0] / layout[1][0];
        assert!((ratio - 3.0).abs() < 0.2, "ratio {ratio}");
    }

    #[test]
    fn too_many_meshes_for_the_atlas_is_an_error() {
        let atlas = AtlasSpec::new(16, 16, 8);
        let error = pack_per_mesh(&[1.0; 40], atlas, 4).unwrap_err();
        assert!(error.contains("cannot hold 40 meshes"), "{error}");
    }
}

//! Triangle meshes for generated scenes: the vertex data one glTF primitive holds, and the
//! flat-faced shapes the shipped scenes are made of (quads, boxes, rooms, a wall with a window).
//!
//! Every shape comes with a light-map UV (TEXCOORD_1) in the "per-mesh square" layout: its
//! charts fill the mesh's own [0,1]² square, one grid cell per flat face, inset so that charts
//! never touch. `AtlasLayout` can later move the charts into one shared atlas.

use anyhow::{ensure, Result};
use glam::Vec3;
use std::ops::Range;

/// Inset of a chart inside its grid cell, per side, as a fraction of the cell. Two charts in
/// neighbouring cells are therefore 1/16 of a cell apart.
pub const CHART_MARGIN: f32 = 1.0 / 32.0;

/// An axis-aligned rectangle in UV space.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct UvRect {
    /// The corner with the smallest (u, v).
    pub min: [f32; 2],
    /// The corner with the largest (u, v).
    pub max: [f32; 2],
}

impl UvRect {
    /// The whole [0,1]² square.
    pub const UNIT: UvRect = UvRect {
        min: [0.0, 0.0],
        max: [1.0, 1.0],
    };

    /// Extent along u.
    pub(crate) fn width(&self) -> f32 {
        self.max[0] - self.min[0]
    }

    /// Extent along v.
    pub(crate) fn height(&self) -> f32 {
        self.max[1] - self.min[1]
    }

    /// The point at `(s, t)` ∈ [0,1]² of this rectangle.
    pub fn lerp(&self, s: f32, t: f32) -> [f32; 2] {
        [
            self.min[0] + s * self.width(),
            self.min[1] + t * self.height(),
        ]
    }

    /// Cell `(column, row)` of a `columns × rows` grid over this rectangle, inset by
    /// `CHART_MARGIN` of the cell on every side.
    pub fn grid_cell(&self, columns: u32, rows: u32, column: u32, row: u32) -> UvRect {
        let cell_w = self.width() / columns as f32;
        let cell_h = self.height() / rows as f32;
        let x0 = self.min[0] + column as f32 * cell_w;
        let y0 = self.min[1] + row as f32 * cell_h;
        UvRect {
            min: [x0 + CHART_MARGIN * cell_w, y0 + CHART_MARGIN * cell_h],
            max: [
                x0 + (1.0 - CHART_MARGIN) * cell_w,
                y0 + (1.0 - CHART_MARGIN) * cell_h,
            ],
        }
    }
}

/// One light-map chart of a mesh: a contiguous run of vertices (used only by the triangles of
/// this chart) whose TEXCOORD_1 lies in `rect`.
#[derive(Clone, Debug, PartialEq)]
pub struct UvChart {
    /// The chart's vertices, as indices into the mesh's vertex arrays.
    pub vertices: Range<u32>,
    /// A rectangle holding the chart's TEXCOORD_1.
    pub rect: UvRect,
}

/// The vertex data of one triangle-list primitive.
///
/// `uv1` (TEXCOORD_1, the light-map UV) may be left empty, which writes a primitive without
/// TEXCOORD_1. `charts` may be left empty too, which means "the whole mesh is one chart".
#[derive(Clone, Debug, Default, PartialEq)]
pub struct MeshData {
    /// Vertex positions in the mesh's own frame (metres).
    pub positions: Vec<[f32; 3]>,
    /// Unit normals, one per vertex.
    pub normals: Vec<[f32; 3]>,
    /// TEXCOORD_0 (the material UV), one per vertex.
    pub uv0: Vec<[f32; 2]>,
    /// TEXCOORD_1 (the light-map UV), one per vertex, or empty.
    pub uv1: Vec<[f32; 2]>,
    /// Triangle list: three indices into the vertex arrays per triangle.
    pub indices: Vec<u32>,
    /// The light-map charts, each a run of vertices (empty: the whole mesh is one chart).
    pub charts: Vec<UvChart>,
}

impl MeshData {
    /// Number of vertices (`positions.len()`).
    pub fn vertex_count(&self) -> usize {
        self.positions.len()
    }

    /// Number of triangles (`indices.len() / 3`).
    pub fn triangle_count(&self) -> usize {
        self.indices.len() / 3
    }

    /// The light-map charts: `charts`, or when that is empty one chart over all vertices
    /// bounded by their TEXCOORD_1. Empty when the mesh has no TEXCOORD_1.
    pub fn uv1_charts(&self) -> Vec<UvChart> {
        if self.uv1.is_empty() {
            return Vec::new();
        }
        if !self.charts.is_empty() {
            return self.charts.clone();
        }
        let mut rect = UvRect {
            min: [f32::INFINITY; 2],
            max: [f32::NEG_INFINITY; 2],
        };
        for uv in &self.uv1 {
            for ((min, max), value) in rect.min.iter_mut().zip(&mut rect.max).zip(uv) {
                *min = min.min(*value);
                *max = max.max(*value);
            }
        }
        vec![UvChart {
            vertices: 0..self.uv1.len() as u32,
            rect,
        }]
    }

    /// The summed area of the triangles, in the units of `positions` squared.
    pub fn surface_area(&self) -> f64 {
        self.indices
            .chunks_exact(3)
            .map(|tri| {
                let [a, b, c] = [0, 1, 2].map(|k| Vec3::from(self.positions[tri[k] as usize]));
                0.5 * f64::from((b - a).cross(c - a).length())
            })
            .sum()
    }

    /// Appends a rectangle of the plane with centre `center`, unit axes `u`, `v` and normal
    /// `u × v`, `width` along `u` and `height` along `v`: the part `(s, t)` ∈ `part` of it
    /// (`s` along `u`, `t` along `v`, both in [0,1]). TEXCOORD_0 is `(s, 1 - t)`; TEXCOORD_1
    /// is the same point of `chart_rect`. Counter-clockwise seen from the normal's side.
    #[allow(clippy::too_many_arguments)]
    fn push_plane_rect(
        &mut self,
        center: Vec3,
        u: Vec3,
        v: Vec3,
        width: f32,
        height: f32,
        part: [f32; 4],
        chart_rect: UvRect,
    ) {
        let normal = u.cross(v).normalize().to_array();
        let base = self.positions.len() as u32;
        let [s0, t0, s1, t1] = part;
        for (s, t) in [(s0, t0), (s1, t0), (s1, t1), (s0, t1)] {
            let p = center + (s - 0.5) * width * u + (t - 0.5) * height * v;
            self.positions.push(p.to_array());
            self.normals.push(normal);
            self.uv0.push([s, 1.0 - t]);
            self.uv1.push(chart_rect.lerp(s, 1.0 - t));
        }
        self.indices
            .extend([base, base + 1, base + 2, base, base + 2, base + 3]);
    }
}

/// Unit axes `(u, v)` of a plane with normal `normal`, with `u × v = normal`. Walls get `v`
/// up; floors and ceilings get `u` = +X.
fn plane_axes(normal: Vec3) -> (Vec3, Vec3) {
    let n = normal.normalize();
    let u = if n.y.abs() > 0.999 {
        Vec3::X
    } else {
        Vec3::Y.cross(n).normalize()
    };
    (u, n.cross(u))
}

/// A `width × height` rectangle centred on the origin facing `normal`, as one chart filling
/// the light-map square. `width` runs along `Y × normal` (or +X when `normal` is ±Y).
/// A zero `normal` gives a quad facing +Y.
pub fn quad_facing(width: f32, height: f32, normal: [f32; 3]) -> MeshData {
    let normal = Vec3::from(normal).try_normalize().unwrap_or(Vec3::Y);
    let (u, v) = plane_axes(normal);
    let rect = UvRect::UNIT.grid_cell(1, 1, 0, 0);
    let mut mesh = MeshData::default();
    mesh.push_plane_rect(Vec3::ZERO, u, v, width, height, [0.0, 0.0, 1.0, 1.0], rect);
    mesh.charts.push(UvChart {
        vertices: 0..4,
        rect,
    });
    mesh
}

/// A `width` (along X) × `depth` (along Z) rectangle centred on the origin facing +Y.
pub fn quad(width: f32, depth: f32) -> MeshData {
    quad_facing(width, depth, [0.0, 1.0, 0.0])
}

/// A box of `size` centred on the origin: 24 vertices, flat faces, outward normals. The light
/// map holds its faces in a 3×2 grid (+X, -X, +Y over -Y, +Z, -Z), one chart per face.
pub fn box_mesh(size: [f32; 3]) -> MeshData {
    let half = Vec3::from(size) * 0.5;
    let faces = [
        Vec3::X,
        Vec3::NEG_X,
        Vec3::Y,
        Vec3::NEG_Y,
        Vec3::Z,
        Vec3::NEG_Z,
    ];
    let mut mesh = MeshData::default();
    for (face, normal) in faces.into_iter().enumerate() {
        let (u, v) = plane_axes(normal);
        let extent = |axis: Vec3| (axis.abs() * Vec3::from(size)).element_sum();
        let rect = UvRect::UNIT.grid_cell(3, 2, face as u32 % 3, face as u32 / 3);
        let first = mesh.positions.len() as u32;
        mesh.push_plane_rect(
            normal * half,
            u,
            v,
            extent(u),
            extent(v),
            [0.0, 0.0, 1.0, 1.0],
            rect,
        );
        mesh.charts.push(UvChart {
            vertices: first..first + 4,
            rect,
        });
    }
    mesh
}

/// The six inward-facing surfaces of a closed room, in world coordinates.
#[derive(Clone, Debug)]
pub struct RoomMeshes {
    /// y = 0, facing +Y.
    pub floor: MeshData,
    /// y = height, facing -Y.
    pub ceiling: MeshData,
    /// z = -depth/2, facing +Z.
    pub back: MeshData,
    /// z = +depth/2, facing -Z.
    pub front: MeshData,
    /// x = -width/2, facing +X.
    pub left: MeshData,
    /// x = +width/2, facing -X.
    pub right: MeshData,
}

/// A closed room of `size = [width (X), height (Y), depth (Z)]`, floor at y = 0, centred on
/// the Y axis; one quad per surface, each facing inwards and filling its light-map square.
pub fn room(size: [f32; 3]) -> RoomMeshes {
    let [w, h, d] = size;
    let surface = |center: [f32; 3], normal: Vec3, along: f32, across: f32| {
        let mut mesh = quad_facing(along, across, normal.to_array());
        for p in &mut mesh.positions {
            *p = (Vec3::from(*p) + Vec3::from(center)).to_array();
        }
        mesh
    };
    RoomMeshes {
        floor: surface([0.0, 0.0, 0.0], Vec3::Y, w, d),
        ceiling: surface([0.0, h, 0.0], Vec3::NEG_Y, w, d),
        back: surface([0.0, 0.5 * h, -0.5 * d], Vec3::Z, w, h),
        front: surface([0.0, 0.5 * h, 0.5 * d], Vec3::NEG_Z, w, h),
        left: surface([-0.5 * w, 0.5 * h, 0.0], Vec3::X, d, h),
        right: surface([0.5 * w, 0.5 * h, 0.0], Vec3::NEG_X, d, h),
    }
}

/// The five inner faces of a room of `size = [width (X), height (Y), depth (Z)]` open at
/// +Z (a Cornell box: floor at y = 0, centred on the Y axis) as one mesh: floor, ceiling,
/// back (z = −depth/2), left (x = −width/2) and right, facing inwards, in that order, face k
/// being indices `6k..6k + 6`. The light map holds them in a 3×2 grid of one square.
pub fn open_room(size: [f32; 3]) -> MeshData {
    let [w, h, d] = size;
    let faces = [
        (Vec3::new(0.0, 0.0, 0.0), Vec3::Y, w, d),
        (Vec3::new(0.0, h, 0.0), Vec3::NEG_Y, w, d),
        (Vec3::new(0.0, 0.5 * h, -0.5 * d), Vec3::Z, w, h),
        (Vec3::new(-0.5 * w, 0.5 * h, 0.0), Vec3::X, d, h),
        (Vec3::new(0.5 * w, 0.5 * h, 0.0), Vec3::NEG_X, d, h),
    ];
    let mut mesh = MeshData::default();
    for (face, (center, normal, along, across)) in faces.into_iter().enumerate() {
        let (u, v) = plane_axes(normal);
        let rect = UvRect::UNIT.grid_cell(3, 2, face as u32 % 3, face as u32 / 3);
        let first = mesh.positions.len() as u32;
        mesh.push_plane_rect(center, u, v, along, across, [0.0, 0.0, 1.0, 1.0], rect);
        mesh.charts.push(UvChart {
            vertices: first..first + 4,
            rect,
        });
    }
    mesh
}

/// A wall in the z = 0 plane facing +Z, `x` ∈ [-width/2, width/2], `y` ∈ [0, height], with a
/// rectangular hole `opening = [x0, y0, x1, y1]` (wall coordinates, x measured from the left
/// edge). Built of up to four quads around the hole; one light-map chart for the whole wall.
pub fn wall_with_opening(width: f32, height: f32, opening: [f32; 4]) -> Result<MeshData> {
    let [x0, y0, x1, y1] = opening;
    ensure!(
        width > 0.0 && height > 0.0,
        "wall size {width} × {height} must be positive"
    );
    ensure!(
        0.0 <= x0 && x0 < x1 && x1 <= width && 0.0 <= y0 && y0 < y1 && y1 <= height,
        "opening {opening:?} does not lie inside a {width} × {height} wall"
    );
    let (s0, s1, t0, t1) = (x0 / width, x1 / width, y0 / height, y1 / height);
    let parts = [
        [0.0, 0.0, 1.0, t0], // below
        [0.0, t1, 1.0, 1.0], // above
        [0.0, t0, s0, t1],   // left
        [s1, t0, 1.0, t1],   // right
    ];
    let rect = UvRect::UNIT.grid_cell(1, 1, 0, 0);
    let center = Vec3::new(0.0, 0.5 * height, 0.0);
    let mut mesh = MeshData::default();
    for part in parts {
        if part[2] > part[0] && part[3] > part[1] {
            mesh.push_plane_rect(center, Vec3::X, Vec3::Y, width, height, part, rect);
        }
    }
    mesh.charts.push(UvChart {
        vertices: 0..mesh.positions.len() as u32,
        rect,
    });
    Ok(mesh)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every triangle winds counter-clockwise around its vertices' normal.
    fn assert_winding_matches_normals(mesh: &MeshData) {
        for tri in mesh.indices.chunks_exact(3) {
            let [a, b, c] = [0, 1, 2].map(|k| Vec3::from(mesh.positions[tri[k] as usize]));
            let face = (b - a).cross(c - a);
            for &k in tri {
                let n = Vec3::from(mesh.normals[k as usize]);
                assert!((n.length() - 1.0).abs() < 1e-6);
                assert!(face.normalize().dot(n) > 0.999, "winding against normal");
            }
        }
    }

    fn assert_charts_apart(mesh: &MeshData, min_gap: f32) {
        let charts = mesh.uv1_charts();
        for chart in &charts {
            for k in chart.vertices.clone() {
                let uv = mesh.uv1[k as usize];
                assert!((0.0..=1.0).contains(&uv[0]) && (0.0..=1.0).contains(&uv[1]));
                assert!(uv[0] >= chart.rect.min[0] - 1e-6 && uv[0] <= chart.rect.max[0] + 1e-6);
                assert!(uv[1] >= chart.rect.min[1] - 1e-6 && uv[1] <= chart.rect.max[1] + 1e-6);
            }
        }
        for (i, a) in charts.iter().enumerate() {
            for b in &charts[i + 1..] {
                let apart_x = (b.rect.min[0] - a.rect.max[0]).max(a.rect.min[0] - b.rect.max[0]);
                let apart_y = (b.rect.min[1] - a.rect.max[1]).max(a.rect.min[1] - b.rect.max[1]);
                assert!(apart_x.max(apart_y) >= min_gap, "{a:?} and {b:?} too close");
            }
        }
    }

    #[test]
    fn box_has_24_vertices_outward_normals_and_separate_charts() {
        let size = [0.6, 2.0, 0.4];
        let mesh = box_mesh(size);
        assert_eq!(mesh.vertex_count(), 24);
        assert_eq!(mesh.triangle_count(), 12);
        assert_eq!(mesh.charts.len(), 6);
        assert_winding_matches_normals(&mesh);
        for tri in mesh.indices.chunks_exact(3) {
            let centroid = tri
                .iter()
                .map(|&k| Vec3::from(mesh.positions[k as usize]))
                .sum::<Vec3>()
                / 3.0;
            assert!(centroid.dot(Vec3::from(mesh.normals[tri[0] as usize])) > 0.0);
        }
        for p in &mesh.positions {
            for axis in 0..3 {
                assert!(
                    (p[axis].abs() - 0.5 * size[axis]).abs() < 1e-6
                        || p[axis].abs() < 0.5 * size[axis]
                );
            }
        }
        let area = mesh.surface_area();
        let want = 2.0 * (0.6 * 2.0 + 0.6 * 0.4 + 2.0 * 0.4);
        assert!((area - want).abs() < 1e-5, "area {area}, want {want}");
        // Neighbouring cells are 2 × CHART_MARGIN of a cell apart (a cell is 1/3 wide).
        assert_charts_apart(&mesh, 2.0 * CHART_MARGIN / 3.0 - 1e-6);
    }

    #[test]
    fn quads_face_their_normal() {
        for normal in [
            [0.0, 1.0, 0.0],
            [0.0, -1.0, 0.0],
            [1.0, 0.0, 0.0],
            [0.0, 0.0, -1.0],
            [1.0, 1.0, 0.0],
        ] {
            let mesh = quad_facing(2.0, 1.0, normal);
            assert_winding_matches_normals(&mesh);
            let n = Vec3::from(mesh.normals[0]);
            assert!(n.distance(Vec3::from(normal).normalize()) < 1e-6);
            assert!((mesh.surface_area() - 2.0).abs() < 1e-6);
        }
        let floor = quad(3.0, 1.0);
        let xs: Vec<f32> = floor.positions.iter().map(|p| p[0]).collect();
        assert!(
            xs.iter().any(|&x| (x - 1.5).abs() < 1e-6),
            "width runs along X"
        );
        assert_eq!(floor.normals[0], [0.0, 1.0, 0.0]);
    }

    #[test]
    fn room_surfaces_face_the_inside() {
        let size = [24.0, 6.0, 14.0];
        let room = room(size);
        let center = Vec3::new(0.0, 3.0, 0.0);
        let surfaces = [
            &room.floor,
            &room.ceiling,
            &room.back,
            &room.front,
            &room.left,
            &room.right,
        ];
        let mut total = 0.0;
        for mesh in surfaces {
            assert_winding_matches_normals(mesh);
            let p = Vec3::from(mesh.positions[0]);
            let n = Vec3::from(mesh.normals[0]);
            assert!(
                (center - p).dot(n) > 0.0,
                "surface faces away from the centre"
            );
            for p in &mesh.positions {
                assert!(p[0].abs() <= 12.0 + 1e-5 && p[2].abs() <= 7.0 + 1e-5);
                assert!((0.0..=6.0).contains(&p[1]));
            }
            total += mesh.surface_area();
        }
        let want = 2.0 * (24.0 * 6.0 + 24.0 * 14.0 + 14.0 * 6.0);
        assert!((total - want).abs() < 1e-3);
    }

    #[test]
    fn wall_with_opening_leaves_the_hole_open() {
        let mesh = wall_with_opening(24.0, 6.0, [9.0, 2.0, 15.0, 4.5]).expect("valid opening");
        assert_winding_matches_normals(&mesh);
        assert_eq!(mesh.charts.len(), 1);
        let want = 24.0 * 6.0 - 6.0 * 2.5;
        assert!((mesh.surface_area() - want).abs() < 1e-4);
        // No triangle contains the centre of the hole.
        let hole = Vec3::new(0.0, 3.25, 0.0);
        for tri in mesh.indices.chunks_exact(3) {
            let [a, b, c] = [0, 1, 2].map(|k| Vec3::from(mesh.positions[tri[k] as usize]));
            let inside = [(a, b), (b, c), (c, a)]
                .iter()
                .all(|(p, q)| (*q - *p).cross(hole - *p).z >= 0.0);
            assert!(!inside, "a triangle covers the opening");
        }
        assert!(wall_with_opening(4.0, 3.0, [3.0, 1.0, 5.0, 2.0]).is_err());
        assert!(wall_with_opening(4.0, 3.0, [2.0, 1.0, 1.0, 2.0]).is_err());
        // An opening down to the floor (a door) leaves three quads.
        let door = wall_with_opening(4.0, 3.0, [1.0, 0.0, 2.0, 2.0]).expect("door");
        assert_eq!(door.vertex_count(), 12);
    }
}

//! Procedural meshes for the scale scene (`atrium`): subdivided ground grids, cylinders,
//! arches (a rectangular profile swept along a half circle) and clusters of thin foliage
//! cards. None carries TEXCOORD_1 (the loader unwraps them); TEXCOORD_0 is a plain
//! parameterisation so the files are complete. Normals are smooth along curved directions
//! and flat across hard edges (split vertices), as an exporter writes them.

use super::shapes::MeshData;
use glam::Vec3;

/// A small deterministic generator (SplitMix64), so a scene is the same on every run.
pub struct Scatter(u64);

impl Scatter {
    /// The generator started from `seed`: one seed, one sequence.
    pub(crate) fn new(seed: u64) -> Self {
        Scatter(seed)
    }

    /// The next number in [0, 1).
    pub fn unit(&mut self) -> f32 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^= z >> 31;
        (z >> 40) as f32 / (1u64 << 24) as f32
    }

    /// A number in [lo, hi).
    pub fn between(&mut self, lo: f32, hi: f32) -> f32 {
        lo + (hi - lo) * self.unit()
    }
}

/// Appends a quad grid: `corner + s·u + t·v` for s, t in [0,1], `cells_u × cells_v` cells,
/// all with `normal`. Counter-clockwise seen from `normal` when `u × v` points along it.
fn push_grid(mesh: &mut MeshData, corner: Vec3, u: Vec3, v: Vec3, cells: [u32; 2]) {
    let normal = u.cross(v).normalize_or_zero().to_array();
    let base = mesh.positions.len() as u32;
    let [cu, cv] = cells.map(|c| c.max(1));
    for j in 0..=cv {
        for i in 0..=cu {
            let (s, t) = (i as f32 / cu as f32, j as f32 / cv as f32);
            mesh.positions.push((corner + s * u + t * v).to_array());
            mesh.normals.push(normal);
            mesh.uv0.push([s, 1.0 - t]);
        }
    }
    let row = cu + 1;
    for j in 0..cv {
        for i in 0..cu {
            let a = base + j * row + i;
            let (b, c, d) = (a + 1, a + row, a + row + 1);
            mesh.indices.extend([a, b, d, a, d, c]);
        }
    }
}

/// A `width` (X) × `depth` (Z) floor centred on the origin facing +Y, in `cells` × `cells`
/// quads.
pub fn ground_grid(width: f32, depth: f32, cells: [u32; 2]) -> MeshData {
    let mut mesh = MeshData::default();
    let corner = Vec3::new(-0.5 * width, 0.0, 0.5 * depth);
    push_grid(
        &mut mesh,
        corner,
        Vec3::X * width,
        Vec3::NEG_Z * depth,
        cells,
    );
    mesh
}

/// An upright cylinder of `radius` from y = 0 to `height`: `sides` around, `rings` up,
/// smooth normals around, and a flat top cap (a fan of `sides` triangles).
pub fn cylinder(radius: f32, height: f32, sides: u32, rings: u32) -> MeshData {
    lathe(height, sides, rings, &|_| radius, &|_| 0.0)
}

/// An upright surface of revolution from y = 0 to `height`, of radius r(y) = `radius(y)`:
/// `sides` quads around, `rings` up, smooth normals n ∝ (cos φ, −r′(y), −sin φ) with
/// r′ = `slope(y)`, and a flat top cap (a fan of `sides` triangles).
pub fn lathe(
    height: f32,
    sides: u32,
    rings: u32,
    radius: &dyn Fn(f32) -> f32,
    slope: &dyn Fn(f32) -> f32,
) -> MeshData {
    let (sides, rings) = (sides.max(3), rings.max(1));
    let tau = std::f32::consts::TAU;
    let mut mesh = MeshData::default();
    for ring in 0..=rings {
        let y = height * ring as f32 / rings as f32;
        for side in 0..=sides {
            let (sin, cos) = (tau * side as f32 / sides as f32).sin_cos();
            mesh.positions.push([radius(y) * cos, y, -radius(y) * sin]);
            let normal = Vec3::new(cos, -slope(y), -sin).normalize();
            mesh.normals.push(normal.to_array());
            mesh.uv0
                .push([side as f32 / sides as f32, ring as f32 / rings as f32]);
        }
    }
    let row = sides + 1;
    for ring in 0..rings {
        for side in 0..sides {
            let a = ring * row + side;
            let (b, c, d) = (a + 1, a + row, a + row + 1);
            mesh.indices.extend([a, b, d, a, d, c]);
        }
    }
    let centre = mesh.positions.len() as u32;
    mesh.positions.push([0.0, height, 0.0]);
    mesh.normals.push([0.0, 1.0, 0.0]);
    mesh.uv0.push([0.5, 0.5]);
    let top = radius(height);
    for side in 0..=sides {
        let (sin, cos) = (tau * side as f32 / sides as f32).sin_cos();
        mesh.positions.push([top * cos, height, -top * sin]);
        mesh.normals.push([0.0, 1.0, 0.0]);
        mesh.uv0.push([0.5 + 0.5 * cos, 0.5 + 0.5 * sin]);
    }
    for side in 0..sides {
        mesh.indices
            .extend([centre, centre + 1 + side, centre + 2 + side]);
    }
    mesh
}

/// An arch in the XY plane springing at x = ±`span`/2, y = 0: a `thickness` (radial) ×
/// `depth` (along Z) rectangle swept along the half circle of radius `span`/2 in `segments`
/// steps. Its four faces (intrados, extrados, front, back) are hard edges apart; each is
/// smooth along the sweep.
pub fn arch(span: f32, thickness: f32, depth: f32, segments: u32) -> MeshData {
    let segments = segments.max(2);
    let radius = 0.5 * span;
    let mut mesh = MeshData::default();
    // One face: at sweep angle θ, the profile edge from (r0, z0) to (r1, z1), in `across`
    // steps, the normal given per θ.
    let mut face = |r: [f32; 2], z: [f32; 2], across: u32, normal: &dyn Fn(f32) -> Vec3| {
        let base = mesh.positions.len() as u32;
        for k in 0..=segments {
            let theta = std::f32::consts::PI * k as f32 / segments as f32;
            let radial = Vec3::new(theta.cos(), theta.sin(), 0.0);
            for a in 0..=across {
                let s = a as f32 / across as f32;
                let (rr, zz) = (r[0] + s * (r[1] - r[0]), z[0] + s * (z[1] - z[0]));
                mesh.positions.push((radial * rr + Vec3::Z * zz).to_array());
                mesh.normals.push(normal(theta).to_array());
                mesh.uv0.push([k as f32 / segments as f32, s]);
            }
        }
        let row = across + 1;
        for k in 0..segments {
            for a in 0..across {
                let p = base + k * row + a;
                let (q, r, t) = (p + 1, p + row, p + row + 1);
                // Wound so the face's normal is its front, whichever way it points.
                let [x0, x1, x2] = [p, r, t].map(|i| Vec3::from(mesh.positions[i as usize]));
                let facing = (x1 - x0)
                    .cross(x2 - x0)
                    .dot(Vec3::from(mesh.normals[p as usize]));
                if facing >= 0.0 {
                    mesh.indices.extend([p, r, t, p, t, q]);
                } else {
                    mesh.indices.extend([p, t, r, p, q, t]);
                }
            }
        }
    };
    let (inner, outer) = (radius - 0.5 * thickness, radius + 0.5 * thickness);
    let (back, front) = (-0.5 * depth, 0.5 * depth);
    let inward = |theta: f32| -Vec3::new(theta.cos(), theta.sin(), 0.0);
    let outward = |theta: f32| Vec3::new(theta.cos(), theta.sin(), 0.0);
    face([inner, inner], [back, front], 3, &inward);
    face([outer, outer], [back, front], 3, &outward);
    face([inner, outer], [front, front], 2, &|_| Vec3::Z);
    face([inner, outer], [back, back], 2, &|_| Vec3::NEG_Z);
    mesh
}

/// A plant: `cards` thin cards (`card_size` wide and tall, 1 × 2 quads each, single-sided)
/// leaning out from a stem at the origin up to `height`, placed by `scatter`.
pub fn foliage_cards(cards: u32, card_size: f32, height: f32, scatter: &mut Scatter) -> MeshData {
    let mut mesh = MeshData::default();
    for _ in 0..cards {
        let yaw = scatter.between(0.0, std::f32::consts::TAU);
        let lean = scatter.between(0.2, 1.1);
        let up = scatter.between(0.1, 0.9) * height;
        let out = scatter.between(0.05, 0.5) * height * 0.4;
        let along = Vec3::new(yaw.cos() * lean.sin(), lean.cos(), yaw.sin() * lean.sin());
        let side = Vec3::new(-yaw.sin(), 0.0, yaw.cos());
        let root = Vec3::new(yaw.cos() * out, up, yaw.sin() * out);
        let size = card_size * scatter.between(0.6, 1.2);
        push_grid(
            &mut mesh,
            root - 0.5 * size * side,
            side * size,
            along * size,
            [1, 2],
        );
    }
    mesh
}

#[cfg(test)]
mod tests {
    use super::*;

    fn faces_outward(mesh: &MeshData) -> usize {
        mesh.indices
            .chunks_exact(3)
            .filter(|t| {
                let [a, b, c] = [0, 1, 2].map(|k| Vec3::from(mesh.positions[t[k] as usize]));
                let n = Vec3::from(mesh.normals[t[0] as usize]);
                (b - a).cross(c - a).dot(n) > 0.0
            })
            .count()
    }

    #[test]
    fn shapes_wind_towards_their_normals_and_have_the_triangles_asked_for() {
        let grid = ground_grid(4.0, 2.0, [4, 2]);
        assert_eq!(grid.triangle_count(), 16);
        let column = cylinder(0.5, 3.0, 16, 4);
        assert_eq!(column.triangle_count(), 16 * 4 * 2 + 16);
        let arch = arch(4.0, 0.4, 0.6, 10);
        assert_eq!(arch.triangle_count(), 10 * (3 + 3 + 2 + 2) * 2);
        let mut scatter = Scatter::new(7);
        let plant = foliage_cards(5, 0.3, 1.0, &mut scatter);
        assert_eq!(plant.triangle_count(), 5 * 4);
        for mesh in [&grid, &column, &arch, &plant] {
            assert_eq!(faces_outward(mesh), mesh.triangle_count());
            assert!(mesh.uv1.is_empty());
            assert_eq!(mesh.uv0.len(), mesh.positions.len());
        }
        // The cylinder's area: its side 2π r h, plus the cap π r², to the polygon's accuracy.
        let want = std::f64::consts::TAU * 0.5 * 3.0 + std::f64::consts::PI * 0.25;
        assert!((column.surface_area() - want).abs() < 0.03 * want);
    }

    #[test]
    fn scatter_is_deterministic_and_in_range() {
        let (mut a, mut b) = (Scatter::new(3), Scatter::new(3));
        for _ in 0..1000 {
            let x = a.unit();
            assert_eq!(x, b.unit());
            assert!((0.0..1.0).contains(&x));
        }
    }
}

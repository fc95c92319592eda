//! Cells: the coarse grid bounced light is gathered on.
//!
//! Bounced light is mostly smooth, so it is estimated per cell rather than per texel: a cell
//! is the set of covered texels of one square of the atlas that belong to one mesh, face one
//! way (normals within ≈45°) and lie together in the world (within two block widths). The
//! squares are `cell_size × cell_size` blocks, cut into quarters down to single texels where
//! the light changes sharply (`cell_split`). Two sides of a thin wall, or two charts of a mesh packed side by side, therefore
//! never share a cell, so bounced light does not bleed across them; nor do texels that
//! cannot see each other (the floor on either side of a wall one texel thick). A cell's
//! bounce rays start from its texels' sub-texel slots.
//!
//! Each texel reads a cell field back through its `Stencil`: bilinear weights over the
//! centres of the four squares of its own square's side around it, each taken from the cell
//! with texels in that square that continues the texel's own surface (same mesh, same facing, near in the world, in sight), renormalised
//! over the corners that have one. A dilated gutter texel reads as its source texel reads.
//!
//! A double-sided surface has two sides that light reaches and leaves by, and one light map
//! (its front's). Each cell on a double-sided triangle therefore gets a **back cell**: the
//! same texels seen from behind, with bounce rays of its own into the back half-space. Rays
//! that reach the back of a double-sided surface read its back cell; the back of a
//! one-sided surface stays black. No texel reads a back cell and none holds direct light
//! (the light map has only the front's), so a back cell carries only bounced light: the
//! light a ceiling throws onto the back of a panel hung under it, and back. Direct light
//! that falls on the back side itself is not bounced (docs/architecture.md, "Bounced light").
//!
//! The layout is shared by the term bake and by `rebake`, as the texel map is: both gather
//! on the same cells with the same rays, so they can be compared to float rounding.

mod gather_probe;
mod grouping;
mod rebuilt;
mod stencil;
mod texel_surface;

use glam::{Vec2, Vec3, Vec3A};
use obvhs::ray::Ray;

use super::cell_split;
use super::raster::{TexelMap, NO_TEXEL};
use super::ray_tracer::Tracer;
use super::sampled_light::ShadingPoint;
use super::sampler;
use crate::scene::{AtlasSpec, Scene};
use grouping::Grouping;
use stencil::StencilInputs;
pub(crate) use stencil::STENCIL_ONE;
pub use stencil::{weighted_sum, Stencil};
use texel_surface::{mesh_texel_lengths, texel_points, TexelSurface};

pub(crate) const NO_CELL: u32 = u32::MAX;

/// Where a bounce ray's hit lands.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Landing {
    /// This cell: the one there, or its back cell on the back of a double-sided surface.
    Cell(u32),
    /// The back of a one-sided surface: black.
    OneSidedBack,
    /// A surface with no cell near the hit (a texel no clean cell reaches, or no texel).
    NoCell,
}

/// Normals of texels in one cell, and of a texel and the cells it reads, agree at least this
/// much (cos 45°).
const SAME_FACING: f32 = 0.7;
/// Texels of one cell lie within this many cell widths (world length) of its first texel.
const CELL_REACH: f32 = 2.0;

/// What the compositor needs of the cells, and what a bake stores.
#[derive(Clone, Debug, PartialEq)]
pub struct CellField {
    /// Side of the blocks cells are cut from, in texels (`BakeOptions::indirect_cell`).
    pub cell_size: u32,
    /// Mesh of each cell.
    pub cell_mesh: Vec<u32>,
    /// Cell of each covered texel (`NO_CELL` for uncovered and dilated texels).
    pub texel_cell: Vec<u32>,
    /// Per texel, how it reads the cells (`Stencil::EMPTY` for texels of no mesh).
    pub stencils: Vec<Stencil>,
    /// The front cell of each back cell; back cell i is cell `front_count() + i`.
    pub back_of: Vec<u32>,
}

impl CellField {
    /// Cells in all: the front cells, then the back cells.
    pub fn cell_count(&self) -> usize {
        self.cell_mesh.len()
    }

    /// Cells on the front side (the ones texels read); back cells follow them.
    pub fn front_count(&self) -> usize {
        self.cell_mesh.len() - self.back_of.len()
    }

    /// The front cell `cell` is the back of, or None for a front cell.
    pub fn front_of(&self, cell: u32) -> Option<u32> {
        let front = self.front_count() as u32;
        (cell >= front).then(|| self.back_of[(cell - front) as usize])
    }

    /// Per cell, the mean of `value(texel)` over its covered texels: X(c) = 1/|c| Σ_{t∈c} v(t).
    pub fn cell_means(&self, value: impl Fn(usize) -> [f32; 3]) -> Vec<[f32; 3]> {
        let mut sums = vec![[0.0f64; 3]; self.cell_count()];
        let mut counts = vec![0u32; self.cell_count()];
        for (texel, &cell) in self.texel_cell.iter().enumerate() {
            if cell == NO_CELL {
                continue;
            }
            let v = value(texel);
            let sum = &mut sums[cell as usize];
            sum[0] += v[0] as f64;
            sum[1] += v[1] as f64;
            sum[2] += v[2] as f64;
            counts[cell as usize] += 1;
        }
        sums.iter()
            .zip(&counts)
            .map(|(sum, &count)| mean(*sum, count))
            .collect()
    }

    /// The mean of `value` over the given texels of one cell, in the order given (ascending,
    /// as `cell_means` visits them): the same bits as `cell_means` gives for that cell.
    pub fn cell_mean(
        &self,
        texels: impl Iterator<Item = usize>,
        value: impl Fn(usize) -> [f32; 3],
    ) -> [f32; 3] {
        let mut sum = [0.0f64; 3];
        let mut count = 0u32;
        for texel in texels {
            let v = value(texel);
            sum[0] += v[0] as f64;
            sum[1] += v[1] as f64;
            sum[2] += v[2] as f64;
            count += 1;
        }
        mean(sum, count)
    }
}

/// Σ / n in f64, rounded to f32 (0 for an empty cell).
#[inline]
fn mean(sum: [f64; 3], count: u32) -> [f32; 3] {
    let inverse = 1.0 / count.max(1) as f64;
    sum.map(|s| (s * inverse) as f32)
}

/// The cells of a scene's atlas with what baking them needs: where each cell's bounce rays
/// start and how they are drawn.
pub struct CellLayout<'a> {
    /// The cells as the compositor reads them and a bake stores them.
    pub field: CellField,
    /// Rays the gather probe traced to lay the cells out (`gather_probe`).
    pub probe_rays: u64,
    /// Per front cell, its (texel, slot) ray origins, in texel then slot order (a back
    /// cell's rays start from its front cell's).
    origins: Vec<Vec<(u32, u32)>>,
    /// Per front cell, its back cell (`NO_CELL` when none of its texels is double-sided).
    back_cell: Vec<u32>,
    /// Per covered texel, its mean surface point (for mapping hits onto cells).
    points: Vec<Option<TexelSurface>>,
    /// The whole scene's geometry, for visibility between surface points.
    tracer: &'a dyn Tracer,
    atlas: AtlasSpec,
    seed: u32,
    ray_offset: f32,
    far: f32,
}

impl<'a> CellLayout<'a> {
    /// The cells of the atlas. `light` is each texel's unshadowed direct light
    /// (`cell_split::unshadowed_luminance`): where it changes sharply, blocks are cut into
    /// smaller cells (`cell_split::leaves`).
    #[allow(clippy::too_many_arguments)]
    pub fn build(
        scene: &Scene,
        texels: &TexelMap,
        tracer: &'a dyn Tracer,
        cell_size: u32,
        seed: u32,
        ray_offset: f32,
        far: f32,
        light: &[f32],
    ) -> CellLayout<'a> {
        let atlas = texels.atlas;
        let points = texel_points(scene, texels, tracer, ray_offset);
        let surfaces: Vec<Option<TexelSurface>> = points
            .iter()
            .map(|p| p.filter(|p| p.clean).map(|p| p.mean))
            .collect();
        let cs = cell_size.max(1);
        // A cell's texels lie within CELL_REACH block widths of its first texel (world length).
        let mesh_reach: Vec<f32> = mesh_texel_lengths(scene, &points, &texels.owner_mesh)
            .iter()
            .map(|&texel_length| CELL_REACH * cs as f32 * texel_length)
            .collect();
        let member = |texel: usize| surfaces[texel].map(|_| texels.owner_mesh[texel]);
        let (gathered, probe_rays) = gather_probe::gather_probe(
            scene,
            &gather_probe::ProbeInputs {
                texels,
                points: &points,
                member: &member,
                light,
                tracer,
                seed,
                ray_offset,
                far,
            },
        );
        let leaves = cell_split::leaves(atlas, cs, &member, light, &gathered);
        let cells = Grouping::of_leaves(
            texels,
            &leaves,
            &surfaces,
            &mesh_reach,
            cs,
            tracer,
            ray_offset,
        );
        let stencils = stencil::stencils(&StencilInputs {
            texels,
            points: &points,
            cells: &cells,
            leaves: &leaves,
            mesh_reach: &mesh_reach,
            tracer,
            ray_offset,
        });
        let (back_cell, back_of) = cells.back_cells(scene, texels);
        let Grouping {
            mut cell_mesh,
            texel_cell,
            origins,
            ..
        } = cells;
        for &front in &back_of {
            cell_mesh.push(cell_mesh[front as usize]);
        }
        CellLayout {
            field: CellField {
                cell_size: cs,
                cell_mesh,
                texel_cell,
                stencils,
                back_of,
            },
            probe_rays,
            origins,
            back_cell,
            points: points.iter().map(|p| p.map(|p| p.mean)).collect(),
            tracer,
            atlas,
            seed,
            ray_offset,
            far,
        }
    }

    /// Bounce ray `j` of `cell`: from one of the cell's slots (cycled through from a per-cell
    /// start), cosine-distributed about the shading normal (pdf cos θ / π), the direction an
    /// R2 point with a per-cell rotation. A back cell's rays start from its front cell's
    /// slots, about the reversed normals, off the back. None when the direction dips under
    /// the surface or the slot has no shading point: such a sample carries nothing but
    /// still counts.
    pub fn bounce_ray(&self, scene: &Scene, texels: &TexelMap, cell: u32, j: u32) -> Option<Ray> {
        let (front, side) = match self.field.front_of(cell) {
            Some(front) => (front, -1.0),
            None => (cell, 1.0),
        };
        let origins = &self.origins[front as usize];
        if origins.is_empty() {
            return None;
        }
        let start = sampler::hash(&[self.seed, 0xce11_0000, cell]) as usize;
        let (texel, slot) = origins[(start + j as usize) % origins.len()];
        let triangle =
            texels.slot_triangle[texel as usize * texels.slots_per_texel() + slot as usize];
        let width = self.atlas.width;
        let at = texels.slot_position(texel % width, texel / width, slot);
        let point =
            ShadingPoint::at_atlas_position(&scene.triangles[triangle as usize], self.atlas, at)?;
        let rotation = sampler::unit_pair(&[self.seed, 0xb0b0_0001, cell]);
        let (normal, offset_normal) = (point.normal * side, point.offset_normal * side);
        let direction = cosine_direction(normal, sampler::r2(j, rotation));
        if direction.dot(offset_normal) <= 0.0 {
            return None;
        }
        let origin = point.position + offset_normal * self.ray_offset;
        Some(Ray::new(
            Vec3A::from(origin),
            Vec3A::from(direction),
            0.0,
            self.far,
        ))
    }

    /// The cell a ray's hit on `triangle` at distance `t` reads from: on a front, the cell
    /// there; on the back of a double-sided surface, that cell's back cell. None on the back
    /// of a one-sided surface (black) or on no cell of its mesh.
    pub fn hit_cell(
        &self,
        scene: &Scene,
        texels: &TexelMap,
        ray: &Ray,
        triangle: u32,
        t: f32,
    ) -> Option<u32> {
        match self.landing(scene, texels, ray, triangle, t) {
            Landing::Cell(cell) => Some(cell),
            Landing::OneSidedBack | Landing::NoCell => None,
        }
    }

    /// Where a ray's hit on `triangle` at distance `t` lands, and if on no cell, why.
    pub fn landing(
        &self,
        scene: &Scene,
        texels: &TexelMap,
        ray: &Ray,
        triangle: u32,
        t: f32,
    ) -> Landing {
        let surface = &scene.triangles[triangle as usize];
        let point = Vec3::from(ray.origin + ray.direction * t);
        let weights = surface.barycentric(point);
        let Some(shading) = ShadingPoint::on_triangle(surface, weights) else {
            return Landing::NoCell;
        };
        let back = Vec3::from(ray.direction).dot(shading.offset_normal) >= 0.0;
        if back && !surface.double_sided {
            return Landing::OneSidedBack;
        }
        let side = if back { -1.0 } else { 1.0 };
        let uv = surface.atlas_uv_at(weights);
        let hit = TexelSurface {
            position: shading.position,
            normal: shading.offset_normal * side,
        };
        let cell = self
            .cell_near(texels, surface.mesh, uv, &hit, side)
            .map(|cell| {
                if back {
                    self.back_cell[cell as usize]
                } else {
                    cell
                }
            });
        match cell {
            Some(cell) if cell != NO_CELL => Landing::Cell(cell),
            _ => Landing::NoCell,
        }
    }

    /// The (front) cell of mesh `mesh` for a hit at atlas UV `uv`: the texel's own if the hit
    /// point sees its surface; else (a texel a wall crosses, or a gutter) the cell of the
    /// nearest texel within two texels, in the world, that the hit point sees. `side` is −1
    /// for a hit on the back: texels' surfaces are then lifted off their back.
    fn cell_near(
        &self,
        texels: &TexelMap,
        mesh: u32,
        uv: Vec2,
        hit: &TexelSurface,
        side: f32,
    ) -> Option<u32> {
        let (width, height) = (self.atlas.width as i64, self.atlas.height as i64);
        let (x, y) = texel_under(self.atlas, uv);
        let field = &self.field;
        let of = |texel: usize| {
            let cell = field.texel_cell[texel];
            (cell != NO_CELL && field.cell_mesh[cell as usize] == mesh).then_some(cell)
        };
        // The texel under the hit, if its surface is in sight of the hit point: a texel a
        // wall crosses may have all its slots on the far side of it.
        let in_sight = |texel: usize| {
            self.points[texel].is_some_and(|p| {
                let surface = TexelSurface {
                    position: p.position,
                    normal: p.normal * side,
                };
                hit.sees(&surface, self.tracer, self.ray_offset)
            })
        };
        let under = (y * width + x) as usize;
        if let Some(cell) = of(under).filter(|_| in_sight(under)) {
            return Some(cell);
        }
        let mut candidates: Vec<(f32, usize, u32)> = Vec::new();
        for dy in -2..=2i64 {
            for dx in -2..=2i64 {
                let (nx, ny) = (x + dx, y + dy);
                if nx < 0 || ny < 0 || nx >= width || ny >= height {
                    continue;
                }
                let texel = (ny * width + nx) as usize;
                let texel = match texels.source[texel] {
                    NO_TEXEL => continue,
                    source => source as usize,
                };
                if let (Some(cell), Some(point)) = (of(texel), self.points[texel]) {
                    let distance = point.position.distance(hit.position);
                    candidates.push((distance, texel, cell));
                }
            }
        }
        candidates.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        candidates.dedup_by_key(|c| c.1);
        candidates
            .into_iter()
            .find(|&(_, texel, _)| texel != under && in_sight(texel))
            .map(|(_, _, cell)| cell)
    }
}

/// The atlas texel (column, row) under atlas UV `uv`, clamped to the atlas.
fn texel_under(atlas: AtlasSpec, uv: Vec2) -> (i64, i64) {
    let (width, height) = (atlas.width as i64, atlas.height as i64);
    let x = ((uv.x * width as f32).floor() as i64).clamp(0, width - 1);
    let y = ((uv.y * height as f32).floor() as i64).clamp(0, height - 1);
    (x, y)
}

/// Cosine-weighted direction about `normal`: (√u·cos 2πv, √u·sin 2πv, √(1−u)) in its frame.
fn cosine_direction(normal: Vec3, u: Vec2) -> Vec3 {
    let radius = u.x.sqrt();
    let phi = std::f32::consts::TAU * u.y;
    let (tangent, bitangent) = normal.any_orthonormal_pair();
    (tangent * (radius * phi.cos())
        + bitangent * (radius * phi.sin())
        + normal * (1.0 - u.x).max(0.0).sqrt())
    .normalize()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cosine_directions_stay_in_the_hemisphere_with_mean_cosine_two_thirds() {
        let normal = Vec3::new(0.3, -0.5, 0.8).normalize();
        let n = 4096;
        let mut mean = 0.0;
        for j in 0..n {
            let d = cosine_direction(normal, sampler::r2(j, Vec2::new(0.1, 0.2)));
            let c = d.dot(normal);
            assert!(c >= -1e-6, "{c}");
            mean += c / n as f32;
        }
        // E[cos θ] under pdf cos θ/π is 2/3.
        assert!((mean - 2.0 / 3.0).abs() < 0.01, "{mean}");
    }
}

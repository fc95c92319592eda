//! Covered texels grouped into cells, leaf by leaf: each joins the first cell of its leaf
//! that continues its surface (same mesh, normals within ≈45°, within reach of the cell's
//! first texel, in sight of it), or starts one. A cell's bounce rays start from its texels'
//! slots; a cell on a double-sided triangle gets a back cell.

use glam::Vec3;

use super::texel_surface::TexelSurface;
use super::{NO_CELL, SAME_FACING};
use crate::bake::cell_split::Leaf;
use crate::bake::raster::{TexelMap, NO_TRIANGLE};
use crate::bake::ray_tracer::Tracer;
use crate::scene::Scene;

/// The front cells of an atlas.
pub(super) struct Grouping {
    /// The side of an uncut block.
    pub cell_size: u32,
    /// Mesh of each cell.
    pub cell_mesh: Vec<u32>,
    /// The first texel's surface of each cell (what others join it by).
    pub cell_first: Vec<TexelSurface>,
    /// Each cell's mean position and normal.
    pub centroids: Vec<TexelSurface>,
    /// Cell of each texel (`NO_CELL` where it joined none).
    pub texel_cell: Vec<u32>,
    /// Per cell, its (texel, slot) ray origins, in texel then slot order.
    pub origins: Vec<Vec<(u32, u32)>>,
}

impl Grouping {
    /// The cells of `leaves`, made of the clean texels' `surfaces`; `mesh_reach` is how far
    /// (world length) a cell's texels may lie from its first, per mesh.
    pub fn of_leaves(
        texels: &TexelMap,
        leaves: &[Leaf],
        surfaces: &[Option<TexelSurface>],
        mesh_reach: &[f32],
        cell_size: u32,
        tracer: &dyn Tracer,
        ray_offset: f32,
    ) -> Grouping {
        let atlas = texels.atlas;
        let (width, height) = (atlas.width as usize, atlas.height as usize);
        let mut cell_mesh = Vec::new();
        let mut cell_first: Vec<TexelSurface> = Vec::new();
        let mut cell_sum: Vec<(Vec3, Vec3, u32)> = Vec::new();
        let mut texel_cell = vec![NO_CELL; width * height];
        let mut origins: Vec<Vec<(u32, u32)>> = Vec::new();
        let slots = texels.slots_per_texel();
        for leaf in leaves {
            let first = cell_mesh.len() as u32;
            let side = leaf.size as usize;
            // The reach of a cell is that of a whole block, as before cells were cut: a
            // smaller cell's texels are nearer each other anyway.
            for y in leaf.y as usize..(leaf.y as usize + side).min(height) {
                for x in leaf.x as usize..(leaf.x as usize + side).min(width) {
                    let texel = y * width + x;
                    let Some(surface) = surfaces[texel] else {
                        continue;
                    };
                    let mesh = texels.owner_mesh[texel];
                    let reach = mesh_reach[mesh as usize];
                    let joined = (first..cell_mesh.len() as u32).find(|&c| {
                        let start = cell_first[c as usize];
                        cell_mesh[c as usize] == mesh
                            && start.normal.dot(surface.normal) > SAME_FACING
                            && start.position.distance(surface.position) <= reach
                            && start.sees(&surface, tracer, ray_offset)
                    });
                    let cell = joined.unwrap_or_else(|| {
                        cell_mesh.push(mesh);
                        cell_first.push(surface);
                        cell_sum.push((Vec3::ZERO, Vec3::ZERO, 0));
                        origins.push(Vec::new());
                        cell_mesh.len() as u32 - 1
                    });
                    texel_cell[texel] = cell;
                    let sum = &mut cell_sum[cell as usize];
                    sum.0 += surface.position;
                    sum.1 += surface.normal;
                    sum.2 += 1;
                    let cell_origins = &mut origins[cell as usize];
                    for k in 0..slots {
                        if texels.slot_triangle[texel * slots + k] != NO_TRIANGLE {
                            cell_origins.push((texel as u32, k as u32));
                        }
                    }
                }
            }
        }
        let centroids = cell_sum
            .iter()
            .map(|&(position, normal, count)| TexelSurface {
                position: position / count.max(1) as f32,
                normal: normal.normalize_or_zero(),
            })
            .collect();
        Grouping {
            cell_size,
            cell_mesh,
            cell_first,
            centroids,
            texel_cell,
            origins,
        }
    }

    /// Back cells: one behind each cell a ray origin of which is on a double-sided triangle,
    /// numbered after the front cells in front-cell order. Answers, per front cell, its back
    /// cell (`NO_CELL` for none), and per back cell its front cell.
    pub fn back_cells(&self, scene: &Scene, texels: &TexelMap) -> (Vec<u32>, Vec<u32>) {
        let slots = texels.slots_per_texel();
        let front_count = self.cell_mesh.len();
        let mut back_cell = vec![NO_CELL; front_count];
        let mut back_of = Vec::new();
        for (cell, cell_origins) in self.origins.iter().enumerate() {
            let double_sided = cell_origins.iter().any(|&(texel, slot)| {
                let triangle = texels.slot_triangle[texel as usize * slots + slot as usize];
                scene.triangles[triangle as usize].double_sided
            });
            if double_sided {
                back_cell[cell] = (front_count + back_of.len()) as u32;
                back_of.push(cell as u32);
            }
        }
        (back_cell, back_of)
    }
}

//! A cell layout rebuilt from its `CellField` (a layout file's: `store::layout_file`), for a
//! bounce shard that does not lay the cells out itself (stage `layout` did, once for every
//! shard). What tracing cells needs beyond the field is light-independent and cheap to make
//! again: the texels' mean points, each front cell's ray origins and its back cell. Traced, the
//! rebuilt layout gives the very cell outputs the built one gives
//! (`tests/it/shard_layout.rs`).

use super::texel_surface::texel_means;
use super::{CellField, CellLayout, NO_CELL};
use crate::bake::raster::{TexelMap, NO_TRIANGLE};
use crate::bake::ray_tracer::Tracer;
use crate::scene::Scene;

impl<'a> CellLayout<'a> {
    /// The layout whose cells are `field` (as `build` laid them out for the same scene,
    /// texel map and options), `probe_rays` the rays the gather probe traced to lay it out.
    /// `field` must fit `texels` (one entry per atlas texel, texels reading front cells
    /// only, back cells naming front cells: what `indirect_file::decode_field` checks).
    #[allow(clippy::too_many_arguments)]
    pub fn from_field(
        scene: &Scene,
        texels: &TexelMap,
        tracer: &'a dyn Tracer,
        field: CellField,
        probe_rays: u64,
        seed: u32,
        ray_offset: f32,
        far: f32,
    ) -> CellLayout<'a> {
        // The mean points `build` keeps (no light, and no visibility test between a texel's
        // slots: only laying out needs to know whether a texel is clean).
        let points = texel_means(scene, texels);
        let (origins, back_cell) = origins_and_back_cells(texels, &field);
        CellLayout {
            field,
            probe_rays,
            origins,
            back_cell,
            points,
            tracer,
            atlas: texels.atlas,
            seed,
            ray_offset,
            far,
        }
    }
}

/// Per front cell its (texel, slot) ray origins and its back cell (`NO_CELL` for none), as
/// `Grouping::of_leaves` and `Grouping::back_cells` make them. The origins' order matters
/// (bounce ray j of a cell starts from origin (start + j) mod n): `of_leaves` visits a leaf's
/// texels row by row, left to right, a cell never spans two leaves, and it pushes a texel's
/// covered slots in slot order, so a cell's origins are its texels in ascending index, each
/// with its covered slots ascending, which is the order this pass over the atlas gives.
fn origins_and_back_cells(
    texels: &TexelMap,
    field: &CellField,
) -> (Vec<Vec<(u32, u32)>>, Vec<u32>) {
    let front = field.front_count();
    let slots = texels.slots_per_texel();
    let mut origins: Vec<Vec<(u32, u32)>> = vec![Vec::new(); front];
    for (texel, &cell) in field.texel_cell.iter().enumerate() {
        if cell == NO_CELL {
            continue;
        }
        let Some(cell_origins) = origins.get_mut(cell as usize) else {
            continue;
        };
        for slot in 0..slots {
            if texels.slot_triangle[texel * slots + slot] != NO_TRIANGLE {
                cell_origins.push((texel as u32, slot as u32));
            }
        }
    }
    // Back cell i is cell front + i (`CellField::back_of`).
    let mut back_cell = vec![NO_CELL; front];
    for (back, &of) in field.back_of.iter().enumerate() {
        if let Some(slot) = back_cell.get_mut(of as usize) {
            *slot = (front + back) as u32;
        }
    }
    (origins, back_cell)
}

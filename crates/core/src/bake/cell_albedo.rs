//! The albedo a bounce cell reflects with: the base colour (factor × texture at the texture
//! coordinates, through KHR_texture_transform, × COLOR_0) sampled at every slot of every
//! texel of the cell and averaged, ρ(c) = 1/|c| Σ_{t∈c} 1/|S_t| Σ_{s∈S_t} ρ(x_s); a plain
//! triangle (no texture, no vertex colour, no alpha test) reflects with its own material's
//! albedo, so a mesh of several materials (a Cornell box's walls as one mesh) keeps its red
//! and its green wall apart instead of reflecting their mean.
//!
//! Bounced light is cached per cell (docs/architecture.md, bounced light), so a cell's
//! albedo is the finest the cache can use: a texture's detail inside one cell is averaged,
//! its variation between cells is kept (one mean per material kept none of it). The bake and
//! `rebake` both take the cells' albedo from here.

use glam::{Vec2, Vec3};

use super::cells::CellField;
use super::raster::{TexelMap, NO_TRIANGLE};
use crate::scene::Scene;

/// Per cell, its albedo (linear RGB); a back cell reflects with its front cell's (glTF's
/// double-sided material is the same on both sides).
pub fn cell_albedo(scene: &Scene, texels: &TexelMap, field: &CellField) -> Vec<[f32; 3]> {
    let mut albedo = field.cell_means(|texel| texel_albedo(scene, texels, field, texel));
    let front_count = field.front_count();
    for (back, &front) in field.back_of.iter().enumerate() {
        albedo[front_count + back] = albedo[front as usize];
    }
    albedo
}

/// The mean albedo over a covered texel's slots.
fn texel_albedo(scene: &Scene, texels: &TexelMap, field: &CellField, texel: usize) -> [f32; 3] {
    let slots = texels.slots_per_texel();
    let width = texels.atlas.width;
    let (x, y) = (texel as u32 % width, texel as u32 / width);
    let atlas = Vec2::new(texels.atlas.width as f32, texels.atlas.height as f32);
    let (mut sum, mut count) = (Vec3::ZERO, 0u32);
    for k in 0..slots {
        let triangle = texels.slot_triangle[texel * slots + k];
        if triangle == NO_TRIANGLE {
            continue;
        }
        let t = &scene.triangles[triangle as usize];
        let sampled = t
            .surface
            .and_then(|s| scene.surfaces.get(s as usize))
            .and_then(|surface| {
                let material = scene.materials.get(surface.material as usize)?;
                let at = texels.slot_position(x, y, k as u32);
                let weights = atlas_weights(t.atlas_uv.map(|uv| uv * atlas), at);
                Some(surface.base_colour(material, weights).truncate())
            });
        sum += sampled.unwrap_or(t.albedo);
        count += 1;
    }
    if count == 0 {
        // A cell texel always has a covered slot; the cell's mesh albedo, to be safe.
        let cell = field.texel_cell[texel];
        let mesh = field.cell_mesh.get(cell as usize).copied().unwrap_or(0);
        return scene
            .meshes
            .get(mesh as usize)
            .map_or([0.0; 3], |m| m.albedo);
    }
    (sum / count as f32).to_array()
}

/// Barycentric weights of `at` in the 2-D triangle `[a, b, c]`:
/// w1 = (at − a) ⊥· (c − a) / A, w2 = (b − a) ⊥· (at − a) / A, A = (b − a) ⊥· (c − a).
fn atlas_weights([a, b, c]: [Vec2; 3], at: Vec2) -> Vec3 {
    let area = (b - a).perp_dot(c - a);
    if area == 0.0 || !area.is_finite() {
        return Vec3::new(1.0, 0.0, 0.0);
    }
    let w1 = (at - a).perp_dot(c - a) / area;
    let w2 = (b - a).perp_dot(at - a) / area;
    Vec3::new(1.0 - w1 - w2, w1, w2)
}

//! The surface points of covered texels: each texel's mean point and normal over its
//! sub-texel slots, its first slot's, and whether all its slots see each other (a texel a
//! wall crosses is not clean). Cells are grown from these points and hits mapped onto them.

use glam::{Vec3, Vec3A};
use obvhs::ray::Ray;
use rayon::prelude::*;

use crate::bake::raster::{TexelMap, NO_TRIANGLE};
use crate::bake::ray_tracer::Tracer;
use crate::bake::sampled_light::ShadingPoint;
use crate::scene::Scene;

/// A point on a surface and the geometric normal (turned to the shading side) it is lifted
/// along for visibility tests: a texel's mean or one of its slots, or a ray's hit.
#[derive(Clone, Copy)]
pub(super) struct TexelSurface {
    pub position: Vec3,
    pub normal: Vec3,
}

/// A covered texel's surface: its mean point, its first slot's point, and whether all its
/// slots see each other. A texel that a wall crosses (slots on both sides) is not clean: it
/// joins no cell, casts no bounce ray and is no source, so it cannot carry light across.
#[derive(Clone, Copy)]
pub(super) struct TexelPoints {
    pub mean: TexelSurface,
    pub first: TexelSurface,
    pub clean: bool,
}

impl TexelPoints {
    /// The point the texel is represented by: its mean if clean, else its first slot.
    pub(super) fn surface(&self) -> TexelSurface {
        if self.clean {
            self.mean
        } else {
            self.first
        }
    }
}

impl TexelSurface {
    /// Whether the segment between two surface points, each lifted off its surface by
    /// `offset`, is clear of all geometry (toggleable included, so the layout is the same in
    /// every state).
    pub(super) fn sees(&self, other: &TexelSurface, tracer: &dyn Tracer, offset: f32) -> bool {
        let from = self.position + self.normal * offset;
        let to = other.position + other.normal * offset;
        let span = to - from;
        let length = span.length();
        if length <= offset {
            return true;
        }
        let ray = Ray::new(Vec3A::from(from), Vec3A::from(span / length), 0.0, length);
        !tracer.any_blocked(ray)
    }
}

/// Every covered texel's surface points over its slots (None where uncovered or where no
/// slot has a shading point), with whether every slot sees the first one.
pub(super) fn texel_points(
    scene: &Scene,
    texels: &TexelMap,
    tracer: &dyn Tracer,
    offset: f32,
) -> Vec<Option<TexelPoints>> {
    (0..texels.atlas.texel_count())
        .into_par_iter()
        .map(|texel| {
            let surfaces = slot_surfaces(scene, texels, texel);
            let first = *surfaces.first()?;
            let clean = surfaces[1..].iter().all(|s| first.sees(s, tracer, offset));
            Some(TexelPoints {
                mean: mean_surface(&surfaces),
                first,
                clean,
            })
        })
        .collect()
}

/// Every covered texel's mean surface point, as `texel_points` gives it (None where it gives
/// None), without the visibility tests between its slots: all a laid-out layout keeps of the
/// points (`CellLayout::points`, for mapping hits onto cells).
pub(super) fn texel_means(scene: &Scene, texels: &TexelMap) -> Vec<Option<TexelSurface>> {
    (0..texels.atlas.texel_count())
        .into_par_iter()
        .map(|texel| {
            let surfaces = slot_surfaces(scene, texels, texel);
            (!surfaces.is_empty()).then(|| mean_surface(&surfaces))
        })
        .collect()
}

/// The shading points of a texel's covered slots, in slot order (none for a dilated or
/// uncovered texel).
fn slot_surfaces(scene: &Scene, texels: &TexelMap, texel: usize) -> Vec<TexelSurface> {
    let atlas = texels.atlas;
    let slots = texels.slots_per_texel();
    if texels.source[texel] as usize != texel {
        return Vec::new();
    }
    let width = atlas.width as usize;
    let (x, y) = ((texel % width) as u32, (texel / width) as u32);
    let mut surfaces: Vec<TexelSurface> = Vec::with_capacity(slots);
    for k in 0..slots {
        let triangle = texels.slot_triangle[texel * slots + k];
        if triangle == NO_TRIANGLE {
            continue;
        }
        let at = texels.slot_position(x, y, k as u32);
        if let Some(point) =
            ShadingPoint::at_atlas_position(&scene.triangles[triangle as usize], atlas, at)
        {
            surfaces.push(TexelSurface {
                position: point.position,
                normal: point.offset_normal,
            });
        }
    }
    surfaces
}

/// The mean position and the normalised mean normal of `surfaces` (not empty).
fn mean_surface(surfaces: &[TexelSurface]) -> TexelSurface {
    let count = surfaces.len() as f32;
    TexelSurface {
        position: surfaces.iter().map(|s| s.position).sum::<Vec3>() / count,
        normal: surfaces
            .iter()
            .map(|s| s.normal)
            .sum::<Vec3>()
            .normalize_or_zero(),
    }
}

/// Per mesh, the world length of one texel side: √(area / covered texels).
pub(super) fn mesh_texel_lengths(
    scene: &Scene,
    points: &[Option<TexelPoints>],
    owner_mesh: &[u32],
) -> Vec<f32> {
    let mut counts = vec![0u64; scene.meshes.len()];
    for (surface, &mesh) in points.iter().zip(owner_mesh) {
        if surface.is_some() {
            counts[mesh as usize] += 1;
        }
    }
    scene
        .meshes
        .iter()
        .zip(&counts)
        .map(|(mesh, &count)| {
            (mesh.area / count.max(1) as f32)
                .sqrt()
                .max(f32::MIN_POSITIVE)
        })
        .collect()
}

//! One emitting triangle of an area light, prepared for sampling: its geometry in f32 and f64,
//! its luminance, and, when an emissive texture modulates it, where that texture is bright.
//!
//! A textured emitter is cut into pieces of about an eighth of a texture texel each (k²
//! sub-triangles on a barycentric grid, k ≈ 2√(2 · texels it covers), at most
//! `MAX_PIECES_SIDE` per side), and a sample first
//! picks a piece with probability ∝ its power, A_j · L̄_j (L̄_j the texture's mean over it),
//! then samples that piece by solid angle. So emission is sampled texel by texel: a mostly
//! black texture spends no samples on its black part, and a bright spot gets them in
//! proportion to its power. Pieces whose texture is black everywhere are dropped; the
//! triangle's own `power` (its choice weight among the light's triangles) is Σ A_j L̄_j / A.

use glam::{DVec3, Vec3};

use crate::scene::surface::{BaseColourTexture, TriangleSurface};
use crate::scene::{LightKind, Scene, SceneTriangle};

/// Stratified points per side of the grid a textured emitter's power is averaged over.
const POWER_GRID: u32 = 8;
/// Most pieces per side a textured triangle is cut into (so at most 32² = 1024 pieces).
const MAX_PIECES_SIDE: u32 = 32;
/// Most pieces one light keeps over all its textured triangles; with many triangles each is
/// cut more coarsely (about 40 MB of pieces at most).
const MAX_PIECES_PER_LIGHT: usize = 1 << 18;

/// One emitting triangle (or piece of one), prepared for sampling.
pub struct EmitterTriangle {
    /// Its first corner, in world space.
    pub p0: Vec3,
    /// Second corner minus the first: p1 − p0.
    pub edge1: Vec3,
    /// Third corner minus the first: p2 − p0.
    pub edge2: Vec3,
    /// Unit front-face normal (counter-clockwise winding).
    pub normal: Vec3,
    /// World area A, in scene units².
    pub area: f32,
    /// Emitted luminance L in cd/m² per channel (the source triangle's emission); an
    /// emissive texture scales it point by point (`luminance_at`).
    pub luminance: Vec3,
    /// Whether it emits from both faces (a `doubleSided` material).
    pub double_sided: bool,
    /// The vertices in f64, for solid angles.
    pub vertices: [DVec3; 3],
    /// The unit front-face normal in f64, for solid angles and heights over its plane.
    pub normal64: DVec3,
    /// The emissive texture and the corners' texture coordinates, if the emission is textured.
    texture: Option<Box<(BaseColourTexture, TriangleSurface)>>,
    /// Factor on the choice weight: the texture's mean RGB over the triangle (1 untextured).
    pub power: f64,
    /// A textured triangle cut into pieces; a sample then picks one (`pick_piece`).
    pieces: Option<Box<Pieces>>,
    /// The largest |coordinate| of its corners as samples rebuild them (p0, p0 + edge1,
    /// p0 + edge2): what `ray_spawn::surface_offset` takes of them, made once.
    pub corner_magnitude: f32,
}

/// A textured triangle's pieces and the running sums of their powers A_j · L̄_j.
struct Pieces {
    pieces: Vec<EmitterTriangle>,
    cumulative: Vec<f64>,
}

impl EmitterTriangle {
    /// The emitter for `corners` (a triangle of `source` or a piece of it), None where it has
    /// no area or is black everywhere.
    fn new(
        source: &SceneTriangle,
        corners: [Vec3; 3],
        texture: Option<(BaseColourTexture, TriangleSurface)>,
    ) -> Option<EmitterTriangle> {
        let power = texture.as_ref().map_or(1.0, |(t, s)| texture_power(t, s));
        EmitterTriangle::with_power(source, corners, texture, power)
    }

    /// `new` with the power given (a triangle cut into pieces: its pieces' sum).
    fn with_power(
        source: &SceneTriangle,
        corners: [Vec3; 3],
        texture: Option<(BaseColourTexture, TriangleSurface)>,
        power: f64,
    ) -> Option<EmitterTriangle> {
        let [p0, p1, p2] = corners;
        let cross = (p1 - p0).cross(p2 - p0);
        let area = 0.5 * cross.length();
        let cross64 = (p1.as_dvec3() - p0.as_dvec3()).cross(p2.as_dvec3() - p0.as_dvec3());
        let normal64 = cross64.try_normalize()?;
        if area <= 0.0 || !area.is_finite() || power <= 0.0 || power.is_nan() {
            return None;
        }
        let (edge1, edge2) = (p1 - p0, p2 - p0);
        let corner_magnitude = [p0, p0 + edge1, p0 + edge2]
            .iter()
            .fold(0.0f32, |m, v| m.max(v.abs().max_element()));
        Some(EmitterTriangle {
            p0,
            edge1,
            edge2,
            normal: cross / (2.0 * area),
            area,
            luminance: source.emission,
            double_sided: source.double_sided,
            vertices: corners.map(|p| p.as_dvec3()),
            normal64,
            texture: texture.map(Box::new),
            power,
            pieces: None,
            corner_magnitude,
        })
    }

    /// The luminance at `target`, a point of the triangle: L · texture(uv(target)).
    pub fn luminance_at(&self, target: Vec3) -> Vec3 {
        match &self.texture {
            None => self.luminance,
            Some(textured) => {
                let (texture, surface) = textured.as_ref();
                let corners = [self.p0, self.p0 + self.edge1, self.p0 + self.edge2];
                let weights = crate::scene::barycentric(&corners, target);
                self.luminance * texture.sample(surface.uv_at(weights)).truncate()
            }
        }
    }

    /// Whether the triangle is cut into pieces (a sample then picks one, `pick_piece`).
    pub fn is_cut(&self) -> bool {
        self.pieces.is_some()
    }

    /// For a triangle cut into pieces, one picked with probability ∝ its power using `x`
    /// ∈ [0,1): the piece, `x` rescaled within its slice, and its probability. None for a
    /// triangle that is not cut.
    pub fn pick_piece(&self, x: f64) -> Option<(&EmitterTriangle, f64, f64)> {
        let pieces = self.pieces.as_ref()?;
        let (index, x, probability) = super::discrete_distribution::pick(&pieces.cumulative, x)?;
        Some((&pieces.pieces[index], x, probability))
    }
}

/// The emitters of an area light's triangles: untextured triangles as they are, textured ones
/// cut into pieces (module docs). Triangles without area or black everywhere are left out.
pub fn emitters(scene: &Scene, triangles: &[u32]) -> Vec<EmitterTriangle> {
    let sources: Vec<(&SceneTriangle, Option<(BaseColourTexture, TriangleSurface)>)> = triangles
        .iter()
        .map(|&t| {
            let triangle = &scene.triangles[t as usize];
            (triangle, emissive_texture(scene, triangle))
        })
        .collect();
    let textured = sources.iter().filter(|(_, t)| t.is_some()).count();
    // k_max = √(budget / textured triangles), so k² pieces each stay within the budget.
    let side_limit = ((MAX_PIECES_PER_LIGHT / textured.max(1)) as f64)
        .sqrt()
        .floor()
        .clamp(1.0, MAX_PIECES_SIDE as f64) as u32;
    sources
        .into_iter()
        .filter_map(|(triangle, texture)| match texture {
            None => EmitterTriangle::new(triangle, triangle.positions, None),
            Some(texture) => textured_emitter(triangle, texture, side_limit),
        })
        .collect()
}

/// A textured emitting triangle, cut into k² pieces when its texture covers more than a
/// few hundredths of a texel (k from `pieces_per_side`, at most `side_limit`).
fn textured_emitter(
    triangle: &SceneTriangle,
    (texture, surface): (BaseColourTexture, TriangleSurface),
    side_limit: u32,
) -> Option<EmitterTriangle> {
    let side = pieces_per_side(&texture, &surface).min(side_limit);
    if side <= 1 {
        // A sliver of one texel: the power grid sees every texel it covers.
        return EmitterTriangle::new(triangle, triangle.positions, Some((texture, surface)));
    }
    let mut pieces = Vec::new();
    let mut cumulative = Vec::new();
    let mut total = 0.0;
    for [a, b, c] in grid_pieces(side) {
        let corners = [a, b, c].map(|w| weighted(&triangle.positions, w));
        let piece_surface = TriangleSurface {
            uv: [a, b, c].map(|w| surface.uv_at(w)),
            ..surface
        };
        let Some(piece) =
            EmitterTriangle::new(triangle, corners, Some((texture.clone(), piece_surface)))
        else {
            continue;
        };
        // Power of a piece: A_j · L̄_j.
        total += piece.area as f64 * piece.power;
        cumulative.push(total);
        pieces.push(piece);
    }
    let whole_area = 0.5
        * (triangle.positions[1] - triangle.positions[0])
            .cross(triangle.positions[2] - triangle.positions[0])
            .length() as f64;
    if pieces.is_empty() || total <= 0.0 || total.is_nan() || whole_area <= 0.0 {
        return None;
    }
    // The triangle's power: Σ A_j L̄_j / A, its texture's mean as the pieces measured it (the
    // triangle's own coarse grid could miss a bright spot the pieces see).
    let mut whole = EmitterTriangle::with_power(
        triangle,
        triangle.positions,
        Some((texture, surface)),
        total / whole_area,
    )?;
    whole.pieces = Some(Box::new(Pieces { pieces, cumulative }));
    Some(whole)
}

/// k = ⌈2√(2·texels)⌉ from the area the triangle's (transformed) texture coordinates cover in
/// the image, texels = A_uv · W · H: a triangle spanning n texels along its legs (half an n × n
/// square) gets k = 2n, so where its corners sit on texel corners every piece lies in one
/// texel, an eighth of it, and elsewhere pieces follow the edges of bright texels closely.
fn pieces_per_side(texture: &BaseColourTexture, surface: &TriangleSurface) -> u32 {
    let [a, b, c] = surface.uv.map(|uv| texture.transform.apply(uv));
    let texels = 0.5
        * (b - a).perp_dot(c - a).abs() as f64
        * texture.image.width as f64
        * texture.image.height as f64;
    if !texels.is_finite() {
        return MAX_PIECES_SIDE;
    }
    ((2.0 * (2.0 * texels).sqrt()).ceil() as u32).clamp(1, MAX_PIECES_SIDE)
}

/// The k² sub-triangles of a barycentric grid of side k, as barycentric weights of their
/// corners: for grid point (i, j) (weights (1 − (i+j)/k, i/k, j/k)) the upward triangle
/// (i, j), (i+1, j), (i, j+1) and, where i + j < k − 1, the downward one (i+1, j),
/// (i+1, j+1), (i, j+1). Each keeps the triangle's winding.
fn grid_pieces(side: u32) -> Vec<[Vec3; 3]> {
    let k = side as f32;
    let at = |i: u32, j: u32| {
        let (b1, b2) = (i as f32 / k, j as f32 / k);
        Vec3::new(1.0 - b1 - b2, b1, b2)
    };
    let mut pieces = Vec::with_capacity((side * side) as usize);
    for j in 0..side {
        for i in 0..side - j {
            pieces.push([at(i, j), at(i + 1, j), at(i, j + 1)]);
            if i + j + 1 < side {
                pieces.push([at(i + 1, j), at(i + 1, j + 1), at(i, j + 1)]);
            }
        }
    }
    pieces
}

/// The point at barycentric weights `w` of `corners`.
fn weighted(corners: &[Vec3; 3], w: Vec3) -> Vec3 {
    corners[0] * w.x + corners[1] * w.y + corners[2] * w.z
}

/// The mean of a texture's RGB over a triangle, at `POWER_GRID`² stratified points mapped
/// uniformly onto it (b1 = 1 − √x, b2 = y√x), at least 1 % of the texture's brightest sample
/// there, so a thin bright line the grid misses still gets chosen now and then. Zero only when
/// every sample is black.
fn texture_power(texture: &BaseColourTexture, surface: &TriangleSurface) -> f64 {
    let (mut sum, mut brightest) = (0.0f64, 0.0f64);
    for i in 0..POWER_GRID {
        for j in 0..POWER_GRID {
            let x = (i as f32 + 0.5) / POWER_GRID as f32;
            let y = (j as f32 + 0.5) / POWER_GRID as f32;
            let root = x.sqrt();
            let (b1, b2) = (1.0 - root, y * root);
            let weights = Vec3::new(1.0 - b1 - b2, b1, b2);
            let rgb = texture.sample(surface.uv_at(weights)).truncate();
            let value = (rgb.x + rgb.y + rgb.z) as f64 / 3.0;
            sum += value;
            brightest = brightest.max(value);
        }
    }
    (sum / (POWER_GRID * POWER_GRID) as f64).max(0.01 * brightest)
}

/// A triangle's emissive texture with its texture coordinates, if its material has one.
fn emissive_texture(
    scene: &Scene,
    triangle: &SceneTriangle,
) -> Option<(BaseColourTexture, TriangleSurface)> {
    let surface = *scene.surfaces.get(triangle.surface? as usize)?;
    let texture = scene
        .materials
        .get(surface.material as usize)?
        .emissive
        .clone()?;
    Some((texture, surface))
}

/// The toggleable object whose mesh emits an area light, if any (the light's P set).
pub fn emitter_of(scene: &Scene, kind: &LightKind) -> Option<u32> {
    match kind {
        LightKind::Area { mesh, .. } => scene.meshes[*mesh as usize].object,
        _ => None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::Vec2;

    #[test]
    fn a_grid_of_side_k_tiles_the_triangle_with_k_squared_pieces() {
        for side in [1u32, 2, 3, 7] {
            let pieces = grid_pieces(side);
            assert_eq!(pieces.len(), (side * side) as usize);
            // In barycentric (b1, b2) space every piece has area 1 / (2k²) and the same
            // orientation as the whole triangle.
            for piece in &pieces {
                let [a, b, c] = piece.map(|w| Vec2::new(w.y, w.z));
                let area = 0.5 * (b - a).perp_dot(c - a);
                let expected = 0.5 / (side * side) as f32;
                assert!((area - expected).abs() < 1e-6, "side {side}: {area}");
            }
        }
    }
}

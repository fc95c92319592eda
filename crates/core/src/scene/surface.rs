//! What a surface looks like at a point, for the rays that meet it: a material's base colour
//! factor and texture (with its KHR_texture_transform and sampler wrap modes) and its alpha
//! cutoff, and per triangle the texture coordinates it is sampled at.
//!
//! Alpha-tested triangles (alphaMode MASK, and BLEND, which the baker treats as MASK at 0.5),
//! textured ones and vertex-coloured ones (COLOR_0) carry a `TriangleSurface`: a ray meets an
//! alpha-tested triangle only where alpha = factor.a × texture.a(uv) × COLOR_0.a ≥ cutoff, and
//! a cell's albedo is the base colour factor × texture(uv) × COLOR_0 sampled at its texels
//! (`bake::cell_albedo`). Textures are sampled at the nearest texel.

use std::sync::Arc;

use glam::{Vec2, Vec3, Vec4};

/// A decoded texture: RGBA8 as stored (colour sRGB-encoded, alpha linear), row-major from the
/// top, as glTF's UV (0,0) is the image's top-left corner.
#[derive(Clone, Debug)]
pub struct Texture {
    /// Width in texels.
    pub width: u32,
    /// Height in texels.
    pub height: u32,
    /// The `width × height` texels, row by row from the top.
    pub rgba: Vec<[u8; 4]>,
}

/// How a texture coordinate outside [0,1] maps back into the image (glTF sampler wrapS/T).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Wrap {
    /// The image tiles the plane: the coordinate's fractional part.
    Repeat,
    /// The image tiles the plane, every other copy mirrored.
    MirroredRepeat,
    /// Coordinates outside [0,1] read the nearest edge texel.
    ClampToEdge,
}

impl Wrap {
    /// Texel index of coordinate `c` in an image `size` texels wide (nearest texel).
    fn texel(self, c: f32, size: u32) -> u32 {
        let n = size.max(1) as f32;
        let x = (c * n).floor();
        let i = match self {
            Wrap::Repeat => x.rem_euclid(n),
            // Period 2n: [0, n) forward, [n, 2n) backward.
            Wrap::MirroredRepeat => {
                let m = x.rem_euclid(2.0 * n);
                if m < n {
                    m
                } else {
                    2.0 * n - 1.0 - m
                }
            }
            Wrap::ClampToEdge => x.clamp(0.0, n - 1.0),
        };
        // NaN (a NaN coordinate) becomes 0.
        (i as u32).min(size.saturating_sub(1))
    }
}

/// KHR_texture_transform: uv' = offset + R(rotation) · (scale ∘ uv), with
/// R = [[cos r, sin r], [−sin r, cos r]] as the extension defines it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TextureTransform {
    /// Added last, in texture coordinates.
    pub offset: Vec2,
    /// Rotation r in radians, applied after the scale (R above).
    pub rotation: f32,
    /// Per-axis scale, applied first.
    pub scale: Vec2,
}

impl Default for TextureTransform {
    fn default() -> Self {
        TextureTransform {
            offset: Vec2::ZERO,
            rotation: 0.0,
            scale: Vec2::ONE,
        }
    }
}

impl TextureTransform {
    /// The transformed coordinate uv' = offset + R(rotation) · (scale ∘ uv).
    pub(crate) fn apply(&self, uv: Vec2) -> Vec2 {
        let s = uv * self.scale;
        let (sin, cos) = self.rotation.sin_cos();
        self.offset + Vec2::new(cos * s.x + sin * s.y, -sin * s.x + cos * s.y)
    }
}

/// A base colour texture as a material uses it.
#[derive(Clone, Debug)]
pub struct BaseColourTexture {
    /// The decoded image, shared by every material that uses it.
    pub image: Arc<Texture>,
    /// The texture info's KHR_texture_transform (identity without one).
    pub transform: TextureTransform,
    /// The sampler's wrap modes along S (u) and T (v).
    pub wrap: [Wrap; 2],
}

impl BaseColourTexture {
    /// The stored texel at `uv` (texture coordinates before the transform), RGBA8.
    fn texel(&self, uv: Vec2) -> [u8; 4] {
        let uv = self.transform.apply(uv);
        let x = self.wrap[0].texel(uv.x, self.image.width);
        let y = self.wrap[1].texel(uv.y, self.image.height);
        let index = y as usize * self.image.width as usize + x as usize;
        self.image.rgba.get(index).copied().unwrap_or([255; 4])
    }

    /// The texel at `uv`: linear RGB, alpha.
    pub fn sample(&self, uv: Vec2) -> Vec4 {
        let [r, g, b, a] = self.texel(uv);
        let linear = |c: u8| srgb_to_linear(c as f32 / 255.0);
        Vec4::new(linear(r), linear(g), linear(b), a as f32 / 255.0)
    }

    /// The texel's alpha at `uv` alone (no sRGB decoding: what an alpha test needs).
    fn alpha(&self, uv: Vec2) -> f32 {
        self.texel(uv)[3] as f32 / 255.0
    }
}

/// A material as rays see it.
#[derive(Clone, Debug)]
pub struct SurfaceMaterial {
    /// baseColorFactor, linear RGBA.
    pub factor: Vec4,
    /// The base colour texture (sRGB RGB, linear alpha), multiplied into `factor`.
    pub texture: Option<BaseColourTexture>,
    /// Light passes where alpha < cutoff (alphaMode MASK; BLEND as MASK at 0.5); −∞ for an
    /// opaque material (kept for its texture).
    pub alpha_cutoff: f32,
    /// The emissive texture (sRGB RGB, read at the same texture coordinates), which scales the
    /// triangle's emission (factor × strength) point by point.
    pub emissive: Option<BaseColourTexture>,
}

impl SurfaceMaterial {
    /// Whether rays test alpha on this material.
    pub fn alpha_tested(&self) -> bool {
        self.alpha_cutoff > f32::NEG_INFINITY
    }

    /// factor × texture(uv): linear RGB and alpha.
    pub fn colour_at(&self, uv: Vec2) -> Vec4 {
        match &self.texture {
            Some(texture) => self.factor * texture.sample(uv),
            None => self.factor,
        }
    }

    /// factor.a × texture.a(uv): `colour_at(uv).w`, without decoding the colour.
    pub fn alpha_at(&self, uv: Vec2) -> f32 {
        match &self.texture {
            Some(texture) => self.factor.w * texture.alpha(uv),
            None => self.factor.w,
        }
    }
}

/// An alpha-tested, textured or vertex-coloured triangle's material (index into
/// `Scene::materials`), its texture coordinates (the set the base colour texture names) and its
/// COLOR_0 (linear RGBA, white without one) at the three corners.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TriangleSurface {
    /// Index into `Scene::materials`.
    pub material: u32,
    /// Texture coordinates at the corners, in the set the base colour texture names (zero
    /// for a plain vertex-coloured material).
    pub uv: [Vec2; 3],
    /// COLOR_0 at the corners, linear RGBA (white without one).
    pub colour: [Vec4; 3],
}

impl TriangleSurface {
    /// Texture coordinates at barycentric weights.
    pub fn uv_at(&self, weights: Vec3) -> Vec2 {
        self.uv[0] * weights.x + self.uv[1] * weights.y + self.uv[2] * weights.z
    }

    /// COLOR_0 at barycentric weights.
    pub fn colour_at(&self, weights: Vec3) -> Vec4 {
        self.colour[0] * weights.x + self.colour[1] * weights.y + self.colour[2] * weights.z
    }

    /// The base colour at barycentric weights, as glTF defines it:
    /// factor × texture(uv) × COLOR_0, linear RGB and alpha.
    pub fn base_colour(&self, material: &SurfaceMaterial, weights: Vec3) -> Vec4 {
        material.colour_at(self.uv_at(weights)) * self.colour_at(weights)
    }
}

/// Whether a ray reaching `point` on the triangle `positions` passes through it: alpha there
/// (factor.a × texture.a at the interpolated texture coordinates × COLOR_0.a) is below the
/// cutoff.
pub fn cut_out(
    material: &SurfaceMaterial,
    surface: &TriangleSurface,
    positions: &[Vec3; 3],
    point: Vec3,
) -> bool {
    let weights = super::barycentric(positions, point);
    material.alpha_at(surface.uv_at(weights)) * surface.colour_at(weights).w < material.alpha_cutoff
}

/// sRGB transfer function, decoded: c ≤ 0.04045 → c/12.92, else ((c + 0.055)/1.055)^2.4.
pub fn srgb_to_linear(c: f32) -> f32 {
    if c <= 0.04045 {
        c / 12.92
    } else {
        ((c + 0.055) / 1.055).powf(2.4)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wrap_modes_fold_coordinates_back_into_the_image() {
        // A 4-texel row: texel i covers [i/4, (i+1)/4).
        assert_eq!(Wrap::Repeat.texel(0.1, 4), 0);
        assert_eq!(Wrap::Repeat.texel(1.1, 4), 0);
        assert_eq!(Wrap::Repeat.texel(-0.1, 4), 3);
        assert_eq!(Wrap::MirroredRepeat.texel(1.1, 4), 3);
        assert_eq!(Wrap::MirroredRepeat.texel(-0.1, 4), 0);
        assert_eq!(Wrap::ClampToEdge.texel(7.0, 4), 3);
        assert_eq!(Wrap::ClampToEdge.texel(f32::NAN, 4), 0);
    }

    #[test]
    fn the_texture_transform_scales_rotates_then_offsets() {
        let t = TextureTransform {
            offset: Vec2::new(0.5, 0.0),
            rotation: std::f32::consts::FRAC_PI_2,
            scale: Vec2::new(2.0, 1.0),
        };
        // (1, 0) → scale (2, 0) → rotate by π/2 as the extension writes it → (0, −2) → + offset.
        let uv = t.apply(Vec2::new(1.0, 0.0));
        assert!((uv - Vec2::new(0.5, -2.0)).length() < 1e-5, "{uv}");
    }
}

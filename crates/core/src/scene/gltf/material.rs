//! Materials as the baker needs them: the albedo (base colour factor × the mean of the base
//! colour texture, decoded from sRGB to linear, cached per image). A texture that cannot be
//! read or decoded is a note (the factor alone is used); one the loader refuses to read (a
//! file outside the scene's folder, not a regular file, over `MAX_IMAGE_BYTES`) is an error.
//! EXT_texture_webp images are decoded (the `image` crate's pure-Rust WebP decoder) in
//! preference to a texture's fallback source. A texture whose only image is
//! KHR_texture_basisu (KTX2) has no decoder here: it is noted once and the factor alone is
//! used.
//!
//! Alpha-tested materials (alphaMode MASK, and BLEND, taken as MASK at 0.5 and noted) and
//! materials with a decodable base colour texture become a `SurfaceMaterial` that keeps the
//! decoded texture, its KHR_texture_transform (read from the texture info's extension JSON)
//! and its sampler's wrap modes: rays test alpha with it, cells sample their albedo with it.

use crate::scene::surface::srgb_to_linear;
use std::sync::Arc;

use glam::{Vec2, Vec3, Vec4};
use gltf::material::AlphaMode;
use gltf::texture::WrappingMode;

use super::buffers::{read_uri, MAX_IMAGE_BYTES};
use super::Loader;
use crate::files::Limit;
use crate::scene::surface::{BaseColourTexture, SurfaceMaterial, Texture, TextureTransform, Wrap};
use crate::scene::SceneError;

/// Most the image decoder may allocate: 512 MiB, an 8192² texture of 16-bit RGBA. A small file
/// claiming a huge image is refused by the decoder instead of exhausting memory.
const MAX_DECODED_BYTES: u64 = 512 << 20;
/// Rows of a texture converted to f32 at a time.
const STRIP_ROWS: u32 = 64;

/// Why a texture was not used.
enum TextureError {
    /// The loader will not read it: an error.
    Refused(String),
    /// It could not be read or decoded: a note.
    Unusable(String),
}

impl From<&str> for TextureError {
    fn from(reason: &str) -> Self {
        TextureError::Unusable(reason.into())
    }
}

/// The diffuse colour a material gives the bake: the metallic-roughness base colour, or for
/// a `KHR_materials_pbrSpecularGlossiness` material its diffuse factor and texture (both
/// sRGB-encoded colour, linear factor, as the base colour is); and where the texture
/// reference sits in the material's JSON (its `KHR_texture_transform`).
struct Diffuse<'a> {
    factor: Vec4,
    texture: Option<gltf::texture::Info<'a>>,
    json_path: [&'static str; 3],
}

fn diffuse<'a>(material: &gltf::Material<'a>) -> Diffuse<'a> {
    match material.pbr_specular_glossiness() {
        Some(spec_gloss) => Diffuse {
            factor: Vec4::from(spec_gloss.diffuse_factor()),
            texture: spec_gloss.diffuse_texture(),
            json_path: [
                "extensions",
                "KHR_materials_pbrSpecularGlossiness",
                "diffuseTexture",
            ],
        },
        None => {
            let pbr = material.pbr_metallic_roughness();
            Diffuse {
                factor: Vec4::from(pbr.base_color_factor()),
                texture: pbr.base_color_texture(),
                json_path: ["pbrMetallicRoughness", "baseColorTexture", ""],
            }
        }
    }
}

impl Loader<'_> {
    /// Base colour factor × the mean of the base colour texture (decoded, sRGB → linear); the
    /// diffuse factor and texture of a specular-glossiness material.
    pub(super) fn albedo(&mut self, material: &gltf::Material) -> Result<Vec3, SceneError> {
        let diffuse = diffuse(material);
        let factor = diffuse.factor.truncate();
        let Some(info) = diffuse.texture else {
            return Ok(factor);
        };
        let texture = info.texture();
        let Some(image) = self.texture_source(&texture) else {
            // Only a KTX2 or WebP image (or none at all): the factor, noted once per texture.
            if self.noted_textures.insert(texture.index()) {
                let why = match self.undecodable_textures.get(&texture.index()) {
                    Some(extension) => format!(
                        "its image is only given as {extension}, which relight cannot decode"
                    ),
                    None => "it has no image".to_string(),
                };
                self.report.notes.push(format!(
                    "base colour texture {} of material '{}' not used ({why}); using the factor \
                     alone",
                    texture.index(),
                    material.name().unwrap_or("?")
                ));
            }
            return Ok(factor);
        };
        let image_index = image;
        if let Some(mean) = self.albedo_cache.get(&image_index) {
            return Ok(factor * *mean);
        }
        let mean = match self.texture_mean(image_index) {
            Ok(mean) => mean,
            Err(TextureError::Refused(reason)) => {
                return Err(SceneError::BadImage {
                    path: self.path.into(),
                    image: image_index,
                    reason,
                })
            }
            Err(TextureError::Unusable(reason)) => {
                self.report.notes.push(format!(
                    "base colour texture of material '{}' not used ({reason}); using the factor alone",
                    material.name().unwrap_or("?")
                ));
                Vec3::ONE
            }
        };
        self.albedo_cache.insert(image_index, mean);
        Ok(factor * mean)
    }

    /// A primitive's material as rays see it, cached per material: `None` for an opaque
    /// material without a decodable base colour texture (its mean albedo is all there is),
    /// else the index in `Scene::materials` and the TEXCOORD set its texture reads.
    pub(super) fn surface_material(
        &mut self,
        material: &gltf::Material,
    ) -> Result<Option<(u32, u32)>, SceneError> {
        let cutoff = match material.alpha_mode() {
            AlphaMode::Opaque => f32::NEG_INFINITY,
            AlphaMode::Mask => material.alpha_cutoff().unwrap_or(0.5),
            AlphaMode::Blend => 0.5,
        };
        let Some(index) = material.index() else {
            return Ok(None);
        };
        if let Some(known) = self.alpha_materials.get(&index) {
            return Ok(*known);
        }
        let name = material.name().unwrap_or("?").to_string();
        if material.alpha_mode() == AlphaMode::Blend {
            self.report.notes.push(format!(
                "material '{name}' is alphaMode BLEND: light maps treat it as MASK at 0.5 \
                 (light passes where alpha < 0.5)"
            ));
        }
        let diffuse = diffuse(material);
        let mut texture = None;
        let mut set = 0;
        if let Some(info) = &diffuse.texture {
            let raw = self.raw_material(index);
            let reference = diffuse
                .json_path
                .iter()
                .filter(|key| !key.is_empty())
                .fold(&raw, |value, key| &value[*key]);
            let (transform, tex_coord) = texture_transform(reference);
            set = tex_coord.unwrap_or(info.tex_coord());
            let wrap = wrap_of(&info.texture().sampler());
            if let Some(image) = self.texture_source(&info.texture()) {
                match self.decoded_texture(image) {
                    Ok(image) => {
                        texture = Some(BaseColourTexture {
                            image,
                            transform,
                            wrap,
                        })
                    }
                    Err(TextureError::Refused(reason)) => {
                        return Err(SceneError::BadImage {
                            path: self.path.into(),
                            image,
                            reason,
                        })
                    }
                    // `albedo` has noted it already.
                    Err(TextureError::Unusable(_)) => {}
                }
            }
        }
        let emissive = self.emissive_texture(material, index, &mut set, texture.is_some())?;
        if texture.is_none() && emissive.is_none() && cutoff == f32::NEG_INFINITY {
            self.alpha_materials.insert(index, None);
            return Ok(None);
        }
        let id = self.materials.len() as u32;
        self.materials.push(SurfaceMaterial {
            factor: diffuse.factor,
            texture,
            alpha_cutoff: cutoff,
            emissive,
        });
        let known = Some((id, set));
        self.alpha_materials.insert(index, known);
        Ok(known)
    }

    /// An opaque, untextured material as rays see it (its factor alone), for primitives whose
    /// COLOR_0 varies the base colour; cached per material (`None`: glTF's default material).
    pub(super) fn plain_material(&mut self, material: &gltf::Material) -> u32 {
        if let Some(&id) = self.plain_materials.get(&material.index()) {
            return id;
        }
        let id = self.materials.len() as u32;
        self.materials.push(SurfaceMaterial {
            factor: diffuse(material).factor,
            texture: None,
            alpha_cutoff: f32::NEG_INFINITY,
            emissive: None,
        });
        self.plain_materials.insert(material.index(), id);
        id
    }

    /// The emissive texture of material `index`, decoded, if it has one that reads TEXCOORD
    /// set `set` (or sets it, when the base colour has no texture); another set is noted and
    /// the emission stays the factor's.
    fn emissive_texture(
        &mut self,
        material: &gltf::Material,
        index: usize,
        set: &mut u32,
        has_base_texture: bool,
    ) -> Result<Option<BaseColourTexture>, SceneError> {
        let Some(info) = material.emissive_texture() else {
            return Ok(None);
        };
        let raw = self.raw_material(index);
        let (transform, tex_coord) = texture_transform(&raw["emissiveTexture"]);
        let emissive_set = tex_coord.unwrap_or(info.tex_coord());
        if has_base_texture && emissive_set != *set {
            self.report.notes.push(format!(
                "material '{}': its emissive texture reads TEXCOORD_{emissive_set} and its base \
                 colour texture TEXCOORD_{set}; the emissive texture is not used",
                material.name().unwrap_or("?")
            ));
            return Ok(None);
        }
        *set = emissive_set;
        let Some(image) = self.texture_source(&info.texture()) else {
            return Ok(None);
        };
        match self.decoded_texture(image) {
            Ok(decoded) => Ok(Some(BaseColourTexture {
                image: decoded,
                transform,
                wrap: wrap_of(&info.texture().sampler()),
            })),
            Err(TextureError::Refused(reason)) => Err(SceneError::BadImage {
                path: self.path.into(),
                image,
                reason,
            }),
            Err(TextureError::Unusable(reason)) => {
                self.report.notes.push(format!(
                    "emissive texture of material '{}' not used ({reason}); using the factor alone",
                    material.name().unwrap_or("?")
                ));
                Ok(None)
            }
        }
    }

    /// Material `index` as the file's JSON has it (Null if unreadable).
    fn raw_material(&self, index: usize) -> serde_json::Value {
        self.raw_json
            .as_ref()
            .and_then(|root| root.get("materials"))
            .and_then(|m| m.get(index))
            .cloned()
            .unwrap_or_default()
    }

    /// The image a texture reads: its EXT_texture_webp source where it names one (the
    /// decoder reads WebP), else its core `source` (PNG or JPEG; a KTX2-only texture has none).
    fn texture_source(&self, texture: &gltf::Texture) -> Option<usize> {
        let images = self.gltf.document.as_json().images.len();
        let webp = self
            .raw_json
            .as_ref()
            .and_then(|root| root.get("textures")?.get(texture.index()))
            .and_then(|entry| entry["extensions"]["EXT_texture_webp"]["source"].as_u64())
            .and_then(|index| usize::try_from(index).ok())
            .filter(|&index| index < images);
        webp.or_else(|| texture.source().map(|image| image.index()))
    }

    /// An image decoded to RGBA8 (kept for alpha tests and sampled albedo), cached per image.
    fn decoded_texture(&mut self, image_index: usize) -> Result<Arc<Texture>, TextureError> {
        if let Some(texture) = self.textures.get(&image_index) {
            return Ok(texture.clone());
        }
        let bytes = self.image_bytes(image_index)?;
        let texture = Arc::new(decode_rgba8(&bytes).map_err(TextureError::Unusable)?);
        self.textures.insert(image_index, texture.clone());
        Ok(texture)
    }

    fn texture_mean(&mut self, image_index: usize) -> Result<Vec3, TextureError> {
        let bytes = self.image_bytes(image_index)?;
        let mean = image_mean(&bytes).map_err(TextureError::Unusable)?;
        Ok(mean)
    }

    /// The encoded bytes of an image, read (and hashed into the scene's content hash) once.
    fn image_bytes(&mut self, image_index: usize) -> Result<Arc<[u8]>, TextureError> {
        if let Some(bytes) = self.image_bytes.get(&image_index) {
            return Ok(bytes.clone());
        }
        // From the JSON, not `gltf::Image::source`, which unwraps a missing uri or mimeType.
        let image = self
            .gltf
            .document
            .as_json()
            .images
            .get(image_index)
            .ok_or("image index out of range")?;
        let bytes: Vec<u8> = match (&image.buffer_view, &image.uri) {
            (Some(view), _) => {
                let view = self
                    .gltf
                    .views()
                    .nth(view.value())
                    .ok_or("bufferView out of range")?;
                let buffer = self
                    .buffers
                    .get(view.buffer().index())
                    .ok_or("missing buffer")?;
                view.offset()
                    .checked_add(view.length())
                    .and_then(|end| buffer.get(view.offset()..end))
                    .ok_or("image view outside its buffer")?
                    .to_vec()
            }
            (None, Some(uri)) => {
                let (bytes, longer) = read_uri(uri, self.base_dir, Limit::Whole(MAX_IMAGE_BYTES))
                    .map_err(|e| {
                    if e.refused {
                        TextureError::Refused(e.reason)
                    } else {
                        TextureError::Unusable(e.reason)
                    }
                })?;
                if longer {
                    return Err(TextureError::Refused(format!(
                        "'{uri}' is larger than {} MiB, the most an image may be",
                        MAX_IMAGE_BYTES >> 20
                    )));
                }
                bytes
            }
            (None, None) => return Err("the image has neither a uri nor a bufferView".into()),
        };
        self.hasher.update(&bytes);
        let bytes: Arc<[u8]> = bytes.into();
        self.image_bytes.insert(image_index, bytes.clone());
        Ok(bytes)
    }
}

/// A sampler's wrap modes (S, T).
fn wrap_of(sampler: &gltf::texture::Sampler) -> [Wrap; 2] {
    [sampler.wrap_s(), sampler.wrap_t()].map(|mode| match mode {
        WrappingMode::ClampToEdge => Wrap::ClampToEdge,
        WrappingMode::MirroredRepeat => Wrap::MirroredRepeat,
        WrappingMode::Repeat => Wrap::Repeat,
    })
}

/// KHR_texture_transform of a texture info, from its JSON, and the TEXCOORD set it overrides
/// (if it does). Missing or malformed fields keep their defaults.
fn texture_transform(info: &serde_json::Value) -> (TextureTransform, Option<u32>) {
    let extension = &info["extensions"]["KHR_texture_transform"];
    let pair = |key: &str, default: Vec2| match extension[key].as_array().map(|a| a.as_slice()) {
        Some([x, y]) => match (x.as_f64(), y.as_f64()) {
            (Some(x), Some(y)) if x.is_finite() && y.is_finite() => Vec2::new(x as f32, y as f32),
            _ => default,
        },
        _ => default,
    };
    let transform = TextureTransform {
        offset: pair("offset", Vec2::ZERO),
        rotation: extension["rotation"]
            .as_f64()
            .filter(|r| r.is_finite())
            .unwrap_or(0.0) as f32,
        scale: pair("scale", Vec2::ONE),
    };
    let tex_coord = extension["texCoord"]
        .as_u64()
        .and_then(|set| u32::try_from(set).ok());
    (transform, tex_coord)
}

/// An encoded image decoded, the decoder's allocations bounded by `MAX_DECODED_BYTES`.
fn decode_bounded(bytes: &[u8]) -> Result<image::DynamicImage, String> {
    let mut reader = image::ImageReader::new(std::io::Cursor::new(bytes))
        .with_guessed_format()
        .map_err(|e| e.to_string())?;
    let mut limits = image::Limits::default();
    limits.max_alloc = Some(MAX_DECODED_BYTES);
    reader.limits(limits);
    reader.decode().map_err(|e| e.to_string())
}

/// An encoded image decoded to RGBA8, what the decoder may allocate bounded as for the mean.
fn decode_rgba8(bytes: &[u8]) -> Result<Texture, String> {
    let decoded = decode_bounded(bytes)?.to_rgba8();
    let (width, height) = decoded.dimensions();
    Ok(Texture {
        width,
        height,
        rgba: decoded.pixels().map(|p| p.0).collect(),
    })
}

/// The mean linear colour of an encoded image. Texels are sRGB-encoded: each is decoded to
/// linear before averaging. What the decoder may allocate is bounded (`MAX_DECODED_BYTES`),
/// and the image is converted to f32 a strip of rows at a time, not all at once.
fn image_mean(bytes: &[u8]) -> Result<Vec3, String> {
    let decoded = decode_bounded(bytes)?;
    let (width, height) = (decoded.width(), decoded.height());
    let pixel_count = (width as usize * height as usize).max(1);
    let mut sum = Vec3::ZERO;
    for top in (0..height).step_by(STRIP_ROWS as usize) {
        let rows = STRIP_ROWS.min(height - top);
        let strip = decoded.crop_imm(0, top, width, rows).to_rgb32f();
        sum = strip.pixels().fold(sum, |sum, pixel| {
            sum + Vec3::new(
                srgb_to_linear(pixel[0]),
                srgb_to_linear(pixel[1]),
                srgb_to_linear(pixel[2]),
            )
        });
    }
    Ok(sum / pixel_count as f32)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn crc32(bytes: &[u8]) -> u32 {
        let mut crc = !0u32;
        for &byte in bytes {
            crc ^= byte as u32;
            for _ in 0..8 {
                crc = if crc & 1 != 0 {
                    (crc >> 1) ^ 0xEDB8_8320
                } else {
                    crc >> 1
                };
            }
        }
        !crc
    }

    /// A 1×1 PNG whose header is rewritten to claim `width` × `height` (CRC fixed).
    fn png_claiming(width: u32, height: u32) -> Vec<u8> {
        let mut png = Vec::new();
        image::ImageEncoder::write_image(
            image::codecs::png::PngEncoder::new(&mut png),
            &[200, 100, 50],
            1,
            1,
            image::ExtendedColorType::Rgb8,
        )
        .unwrap();
        // Signature (8), IHDR length (4), "IHDR" (4), width, height, …, CRC over type + data.
        png[16..20].copy_from_slice(&width.to_be_bytes());
        png[20..24].copy_from_slice(&height.to_be_bytes());
        let crc = crc32(&png[12..29]);
        png[29..33].copy_from_slice(&crc.to_be_bytes());
        png
    }

    #[test]
    fn a_texture_claiming_a_huge_size_is_refused_before_it_is_allocated() {
        assert!(image_mean(&png_claiming(1, 1)).is_ok());
        let error = image_mean(&png_claiming(100_000, 100_000)).unwrap_err();
        assert!(error.to_lowercase().contains("limit"), "{error}");
    }

    #[test]
    fn the_mean_is_taken_in_strips_over_every_row() {
        // 3 × 130 rows (more than two strips): top half white, bottom half black.
        let (width, height) = (3u32, 130u32);
        let pixels: Vec<u8> = (0..height)
            .flat_map(|y| {
                let v = if y < height / 2 { 255 } else { 0 };
                std::iter::repeat_n(v, 3 * width as usize)
            })
            .collect();
        let mut png = Vec::new();
        image::ImageEncoder::write_image(
            image::codecs::png::PngEncoder::new(&mut png),
            &pixels,
            width,
            height,
            image::ExtendedColorType::Rgb8,
        )
        .unwrap();
        let mean = image_mean(&png).unwrap();
        assert!(
            (mean - Vec3::splat(0.5)).abs().max_element() < 1e-6,
            "{mean}"
        );
    }
}

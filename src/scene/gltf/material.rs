//! Materials as the baker needs them: the albedo (base colour factor × the mean of the base
//! colour texture, decoded from sRGB to linear, cached per image).

use glam::{Vec3, Vec4};

use super::buffers::read_uri;
use super::Loader;

impl Loader<'_> {
    /// Base colour factor × the mean of the base colour texture (decoded, sRGB → linear).
    pub(super) fn albedo(&mut self, material: &gltf::Material) -> Vec3 {
        let pbr = material.pbr_metallic_roughness();
        let factor = Vec4::from(pbr.base_color_factor()).truncate();
        let Some(info) = pbr.base_color_texture() else {
            return factor;
        };
        let image_index = info.texture().source().index();
        if let Some(mean) = self.albedo_cache.get(&image_index) {
            return factor * *mean;
        }
        let mean = match self.texture_mean(image_index) {
            Ok(mean) => mean,
            Err(reason) => {
                self.report.notes.push(format!(
                    "base colour texture of material '{}' not used ({reason}); using the factor alone",
                    material.name().unwrap_or("?")
                ));
                Vec3::ONE
            }
        };
        self.albedo_cache.insert(image_index, mean);
        factor * mean
    }

    fn texture_mean(&mut self, image_index: usize) -> Result<Vec3, String> {
        let image = self
            .gltf
            .images()
            .nth(image_index)
            .ok_or("image index out of range")?;
        let bytes: Vec<u8> = match image.source() {
            gltf::image::Source::View { view, .. } => {
                let buffer = self
                    .buffers
                    .get(view.buffer().index())
                    .ok_or("missing buffer")?;
                buffer
                    .get(view.offset()..view.offset() + view.length())
                    .ok_or("image view outside its buffer")?
                    .to_vec()
            }
            gltf::image::Source::Uri { uri, .. } => read_uri(uri, self.base_dir)?,
        };
        self.hasher.update(&bytes);
        let decoded = image::load_from_memory(&bytes)
            .map_err(|e| e.to_string())?
            .to_rgb32f();
        let pixel_count = (decoded.width() as usize * decoded.height() as usize).max(1);
        // Texels are sRGB-encoded: decode to linear before averaging.
        let sum = decoded.pixels().fold(Vec3::ZERO, |sum, pixel| {
            sum + Vec3::new(
                srgb_to_linear(pixel[0]),
                srgb_to_linear(pixel[1]),
                srgb_to_linear(pixel[2]),
            )
        });
        Ok(sum / pixel_count as f32)
    }
}

/// sRGB transfer function, decoded: c ≤ 0.04045 → c/12.92, else ((c + 0.055)/1.055)^2.4.
pub fn srgb_to_linear(c: f32) -> f32 {
    if c <= 0.04045 {
        c / 12.92
    } else {
        ((c + 0.055) / 1.055).powf(2.4)
    }
}

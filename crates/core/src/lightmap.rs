//! A light map in memory: linear RGBA f32, row-major from the top-left texel. RGB is
//! irradiance in lux; alpha is 0 where a texel belongs to a hidden object, else 1.
//! Also the one luminance rule every stage weighs colour by (`luminance`).

/// Rec. 709 luminance weights: Y = 0.2126 R + 0.7152 G + 0.0722 B, the one rule behind every
/// luminance relight computes (cell cutting, auto exposure, the eval's measures).
pub const LUMINANCE_WEIGHTS: [f64; 3] = [0.2126, 0.7152, 0.0722];

/// Y = w_R·R + w_G·G + w_B·B (`LUMINANCE_WEIGHTS`), in f32, summed in that order.
#[inline]
pub fn luminance([red, green, blue]: [f32; 3]) -> f32 {
    let [w_red, w_green, w_blue] = LUMINANCE_WEIGHTS.map(|weight| weight as f32);
    w_red * red + w_green * green + w_blue * blue
}

/// A `width × height` light map: RGB irradiance in lux and the visibility mask in alpha, 4 f32
/// per texel, row-major from the top-left texel.
#[derive(Clone, Debug, PartialEq)]
pub struct LightMap {
    /// Width in texels.
    pub width: u32,
    /// Height in texels.
    pub height: u32,
    /// The texels' RGBA: `width × height × 4` values, texel (x, y) at `(y · width + x) · 4`.
    pub rgba: Vec<f32>,
}

impl LightMap {
    /// A black map of `width × height` texels: RGB 0, alpha 1 (nothing hidden).
    pub(crate) fn new(width: u32, height: u32) -> LightMap {
        let mut rgba = vec![0.0; width as usize * height as usize * 4];
        for texel in rgba.chunks_exact_mut(4) {
            texel[3] = 1.0;
        }
        LightMap {
            width,
            height,
            rgba,
        }
    }

    /// The RGBA of texel (x, y), counted from the top-left (x < `width`, y < `height`).
    pub fn texel(&self, x: u32, y: u32) -> [f32; 4] {
        let i = (y as usize * self.width as usize + x as usize) * 4;
        [
            self.rgba[i],
            self.rgba[i + 1],
            self.rgba[i + 2],
            self.rgba[i + 3],
        ]
    }

    /// The `size × size` tile (RGBA) whose top-left texel is (x0, y0); texels past the edge
    /// are 0 with alpha 1, as a composed tile has them.
    pub fn tile(&self, x0: u32, y0: u32, size: u32) -> Vec<f32> {
        let mut tile = vec![0.0f32; size as usize * size as usize * 4];
        for texel in tile.chunks_exact_mut(4) {
            texel[3] = 1.0;
        }
        let width = self.width.saturating_sub(x0).min(size) as usize;
        for row in 0..size.min(self.height.saturating_sub(y0)) as usize {
            let src = ((y0 as usize + row) * self.width as usize + x0 as usize) * 4;
            let dst = row * size as usize * 4;
            tile[dst..dst + width * 4].copy_from_slice(&self.rgba[src..src + width * 4]);
        }
        tile
    }

    /// Copies a `size × size` tile (RGBA) whose top-left texel is (x0, y0); clipped at the edge.
    pub fn put_tile(&mut self, x0: u32, y0: u32, size: u32, tile: &[f32]) {
        let width = self.width.saturating_sub(x0).min(size) as usize;
        for row in 0..size.min(self.height.saturating_sub(y0)) as usize {
            let dst = ((y0 as usize + row) * self.width as usize + x0 as usize) * 4;
            let src = row * size as usize * 4;
            self.rgba[dst..dst + width * 4].copy_from_slice(&tile[src..src + width * 4]);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn luminance_weighs_green_most_and_sums_to_one_for_white() {
        // The f32 weights are the decimal literals' own f32 roundings: bakes made when each
        // module wrote the literals in f32 keep their bits.
        assert_eq!(
            LUMINANCE_WEIGHTS.map(|w| w as f32),
            [0.2126f32, 0.7152, 0.0722]
        );
        assert!((luminance([1.0, 1.0, 1.0]) - 1.0).abs() < 1e-6);
        assert_eq!(luminance([0.0, 1.0, 0.0]), 0.7152);
        assert!(luminance([0.0, 1.0, 0.0]) > luminance([1.0, 0.0, 0.0]));
    }
}

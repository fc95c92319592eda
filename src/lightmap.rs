//! A light map in memory: linear RGBA f32, row-major from the top-left texel. RGB is
//! irradiance in lux; alpha is 0 where a texel belongs to a hidden object, else 1.

#[derive(Clone, Debug, PartialEq)]
pub struct LightMap {
    pub width: u32,
    pub height: u32,
    pub rgba: Vec<f32>,
}

impl LightMap {
    pub fn new(width: u32, height: u32) -> LightMap {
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

//! One finished tile: its linear RGBA (given, or computed when first read) and what it serves
//! as PNG, with the versions at which each last changed. The tile store (`tile_store`) holds
//! one per tile of the atlas, immutable once made.
//!
//! A tile whose texels wait for a reader is deferred to a `StateTexels`: one function per
//! state that computes any of its tiles, shared by every tile of a change deferred to it
//! (`tile_layer`), so deferring a tile costs no allocation of its own.

use std::sync::{Arc, OnceLock};

use bytes::Bytes;

/// Computes the exact RGBA of any tile (by number) of one state, when it is first needed:
/// shared by all of a change's tiles whose texels are deferred.
pub type StateTexels = Arc<dyn Fn(u32) -> Vec<f32> + Send + Sync>;

/// A tile's served PNG: its bytes, the 8-bit RGBA they hold, and the version they are new at.
#[derive(Clone, Debug, Default)]
pub struct ServedPng {
    /// The PNG file's bytes.
    pub png: Bytes,
    /// The 8-bit RGBA those bytes hold (empty for a tile made by `TileEntry::new`).
    pub pixels: Arc<Vec<u8>>,
    /// The store version at which these bytes are new (the PNG ETag).
    pub version: u64,
}

/// One tile of the current light map: RGBA f32 texels and its encodings.
pub struct TileEntry {
    /// The version at which this tile's linear values last changed (the EXR ETag).
    pub version: u64,
    /// The version at which its default-exposure PNG bytes last changed (the PNG ETag).
    pub png_version: u64,
    /// The texels, exact for the state at `version`: given, or computed on first read.
    rgba: OnceLock<Vec<f32>>,
    /// The state's texels and this tile's number in them, when `rgba` is deferred.
    deferred: Option<(StateTexels, u32)>,
    /// PNG at the store's default exposure: the tile's served PNG (see `live::png_band`).
    pub png: Bytes,
    /// The 8-bit RGBA that PNG holds (empty for a tile made by `new`).
    pub png_pixels: Arc<Vec<u8>>,
    /// EXR f32 and f16, encoded on first request.
    pub exr: OnceLock<Vec<u8>>,
    /// The tile as a half-float (f16) EXR, encoded on first request.
    pub exr_half: OnceLock<Vec<u8>>,
}

impl std::fmt::Debug for TileEntry {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("TileEntry")
            .field("version", &self.version)
            .field("png_version", &self.png_version)
            .field("rgba_ready", &self.rgba.get().is_some())
            .field("png_bytes", &self.png.len())
            .finish()
    }
}

impl TileEntry {
    /// A tile whose linear values are new at `version`; its PNG is new too unless it equals
    /// `previous`'s bytes, in which case it keeps `previous`'s PNG version.
    pub fn new(
        version: u64,
        rgba: Vec<f32>,
        png: Vec<u8>,
        previous: Option<&TileEntry>,
    ) -> TileEntry {
        let png_version = match previous {
            Some(old) if old.png == png => old.png_version,
            _ => version,
        };
        let served = ServedPng {
            png: Bytes::from(png),
            pixels: Arc::default(),
            version: png_version,
        };
        TileEntry::with_png(version, rgba, served)
    }

    /// A tile whose linear values are new at `version`, serving `png`.
    pub fn with_png(version: u64, rgba: Vec<f32>, png: ServedPng) -> TileEntry {
        TileEntry {
            version,
            png_version: png.version,
            rgba: OnceLock::from(rgba),
            deferred: None,
            png: png.png,
            png_pixels: png.pixels,
            exr: OnceLock::new(),
            exr_half: OnceLock::new(),
        }
    }

    /// Tile `tile`, whose linear values are new at `version` and are `texels`' tile `tile`,
    /// computed when first read; it still serves `png`.
    pub fn deferred(version: u64, texels: StateTexels, tile: u32, png: ServedPng) -> TileEntry {
        TileEntry {
            version,
            png_version: png.version,
            rgba: OnceLock::new(),
            deferred: Some((texels, tile)),
            png: png.png,
            png_pixels: png.pixels,
            exr: OnceLock::new(),
            exr_half: OnceLock::new(),
        }
    }

    /// The tile's RGBA at `version` (computed now if it was deferred).
    pub fn rgba(&self) -> &[f32] {
        self.rgba.get_or_init(|| match &self.deferred {
            Some((texels, tile)) => texels(*tile),
            None => Vec::new(),
        })
    }

    /// What this tile serves as PNG, to be served on by a newer entry.
    pub fn served_png(&self) -> ServedPng {
        ServedPng {
            png: self.png.clone(),
            pixels: self.png_pixels.clone(),
            version: self.png_version,
        }
    }

    /// Whether the texels are computed (false: deferred and not read yet).
    pub fn rgba_ready(&self) -> bool {
        self.rgba.get().is_some()
    }
}

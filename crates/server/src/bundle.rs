//! `GET /api/bundle?since=V`: every tile whose served PNG changed after version V, in one
//! response, so a client catches up with one request per change however many tiles moved.
//!
//! The body (`application/vnd.relight.bundle`, little-endian; `docs/protocol.md`):
//!
//! | bytes     | what                                                              |
//! |-----------|-------------------------------------------------------------------|
//! | 0..4      | `RLB1`                                                            |
//! | 4..8      | N, the JSON header's length (u32)                                 |
//! | 8..8+N    | the header: `{"version", "since", "tile_size", "whole", "tiles":   |
//! |           | [{"tx", "ty", "png_version", "offset", "length"}]}`               |
//! | 8+N..     | the PNGs back to back; each is `length` bytes at `offset`, counted |
//! |           | from the end of the header                                        |
//!
//! `whole` is null, or `{"offset", "length"}` of the whole atlas's served PNG, given instead
//! of tiles when `since` is too old for the change log, the tiles would be more bytes, or they
//! are a quarter of the atlas's tiles or more.
//!
//! With `format=rgba` (header `"format": "rgba"`) each tile's part is the served PNG's
//! pixels instead of the file: tile_size² × 4 bytes of 8-bit RGBA, rows top to bottom, the
//! very bytes the PNG decodes to; a client on a fast link skips the decode. `whole` stays a
//! PNG, and which of the two a bundle holds is chosen as for PNG tiles.

use bytes::{BufMut, Bytes, BytesMut};
use serde::Serialize;

use relight_core::cache::TileEntry;
use relight_core::encode::png_pixels;
use relight_core::live::PngBundle;
use relight_core::scene::AtlasSpec;

/// The first four bytes of a bundle.
pub const MAGIC: &[u8; 4] = b"RLB1";

/// The `Content-Type` of a bundle's body.
pub const CONTENT_TYPE: &str = "application/vnd.relight.bundle";

/// How a bundle's tiles come (`format=`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum TileFormat {
    /// Each tile's served PNG file.
    Png,
    /// Each tile's served pixels, raw 8-bit RGBA.
    Rgba,
}

impl TileFormat {
    /// The format named `name` on the wire (`png`, `rgba`).
    pub fn from_name(name: &str) -> Option<TileFormat> {
        match name {
            "png" => Some(TileFormat::Png),
            "rgba" => Some(TileFormat::Rgba),
            _ => None,
        }
    }
}

#[derive(Serialize)]
struct Header {
    version: u64,
    since: u64,
    tile_size: u32,
    format: TileFormat,
    whole: Option<Part>,
    tiles: Vec<TilePart>,
}

#[derive(Serialize)]
struct Part {
    offset: usize,
    length: usize,
}

#[derive(Serialize)]
struct TilePart {
    tx: u32,
    ty: u32,
    png_version: u64,
    offset: usize,
    length: usize,
}

/// The bundle's bytes, its tiles in `format` (raw pixels at the session's default exposure
/// `exposure`, that of the served PNGs).
pub fn encode(atlas: AtlasSpec, bundle: &PngBundle, format: TileFormat, exposure: f32) -> Bytes {
    let parts: Vec<Bytes> = bundle
        .tiles
        .iter()
        .map(|(_, entry)| match format {
            TileFormat::Png => entry.png.clone(),
            TileFormat::Rgba => Bytes::from(served_pixels(entry, exposure)),
        })
        .collect();
    let mut offset = 0;
    let tiles = bundle
        .tiles
        .iter()
        .zip(&parts)
        .map(|((tile, entry), part)| {
            let [tx, ty] = atlas.tile_coords(*tile);
            let part = TilePart {
                tx,
                ty,
                png_version: entry.png_version,
                offset,
                length: part.len(),
            };
            offset += part.length;
            part
        })
        .collect();
    let whole = bundle.whole.as_ref().map(|png| {
        let part = Part {
            offset,
            length: png.len(),
        };
        offset += png.len();
        part
    });
    let header = Header {
        version: bundle.version,
        since: bundle.since,
        tile_size: atlas.tile_size,
        format,
        whole,
        tiles,
    };
    // A struct of numbers and bools always serialises.
    let json = serde_json::to_vec(&header).unwrap_or_default();
    let mut body = BytesMut::with_capacity(8 + json.len() + offset);
    body.put_slice(MAGIC);
    body.put_u32_le(json.len() as u32);
    body.put_slice(&json);
    for part in &parts {
        body.put_slice(part);
    }
    if let Some(png) = &bundle.whole {
        body.put_slice(png);
    }
    body.freeze()
}

/// The pixels tile `entry`'s served PNG holds: kept beside it by the live session, else (a
/// tile served as the exact encoding of its texels) that encoding again.
fn served_pixels(entry: &TileEntry, exposure: f32) -> Vec<u8> {
    if entry.png_pixels.is_empty() {
        png_pixels(entry.rgba(), exposure)
    } else {
        entry.png_pixels.as_ref().clone()
    }
}

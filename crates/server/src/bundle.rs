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

use bytes::{BufMut, Bytes, BytesMut};
use serde::Serialize;

use relight_core::live::PngBundle;
use relight_core::scene::AtlasSpec;

/// The first four bytes of a bundle.
pub const MAGIC: &[u8; 4] = b"RLB1";

/// The `Content-Type` of a bundle's body.
pub const CONTENT_TYPE: &str = "application/vnd.relight.bundle";

#[derive(Serialize)]
struct Header {
    version: u64,
    since: u64,
    tile_size: u32,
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

/// The bundle's bytes.
pub fn encode(atlas: AtlasSpec, bundle: &PngBundle) -> Bytes {
    let mut offset = 0;
    let tiles = bundle
        .tiles
        .iter()
        .map(|(tile, entry)| {
            let [tx, ty] = atlas.tile_coords(*tile);
            let part = TilePart {
                tx,
                ty,
                png_version: entry.png_version,
                offset,
                length: entry.png.len(),
            };
            offset += entry.png.len();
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
        whole,
        tiles,
    };
    // A struct of numbers and bools always serialises.
    let json = serde_json::to_vec(&header).unwrap_or_default();
    let mut body = BytesMut::with_capacity(8 + json.len() + offset);
    body.put_slice(MAGIC);
    body.put_u32_le(json.len() as u32);
    body.put_slice(&json);
    for (_, entry) in &bundle.tiles {
        body.put_slice(&entry.png);
    }
    if let Some(png) = &bundle.whole {
        body.put_slice(png);
    }
    body.freeze()
}

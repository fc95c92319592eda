//! Encoding light maps and tiles for clients: EXR (linear f32, or f16 with values past the f16
//! range clamped to its largest finite value) and PNG (exposure-scaled, tone-mapped,
//! sRGB-encoded 8-bit RGBA, alpha from the mask). Decoders for both, used by tests and tools.

pub mod exr_codec;
pub mod png_codec;

pub use exr_codec::{decode_exr, encode_exr};
pub use png_codec::{
    alpha_byte, auto_exposure, decode_png, encode_png, encode_png_pixels, png_pixels, tone_map,
    ByteTable, Exposure,
};

use thiserror::Error;

/// Why an image could not be encoded, decoded or written.
#[derive(Debug, Error)]
pub enum EncodeError {
    /// The EXR could not be encoded or decoded (a wrong buffer size, or the `exr` crate's
    /// message).
    #[error("EXR: {0}")]
    Exr(String),
    /// The PNG could not be encoded or decoded (a wrong buffer size, or the `image` crate's
    /// message).
    #[error("PNG: {0}")]
    Png(String),
    /// Writing the file failed, or its extension is neither `.exr` nor `.png`.
    #[error("{path}")]
    Io {
        /// The file that failed (the temporary file, the target or its directory).
        path: std::path::PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
}

/// Writes a light map to `path` as EXR or PNG, chosen by the extension; atomically
/// (`files::write_atomic`).
pub fn write_lightmap(
    map: &crate::lightmap::LightMap,
    path: &std::path::Path,
    half: bool,
    exposure: f32,
) -> Result<(), EncodeError> {
    let extension = path
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase);
    let bytes = match extension.as_deref() {
        Some("exr") => encode_exr(map.width, map.height, &map.rgba, half)?,
        Some("png") => encode_png(map.width, map.height, &map.rgba, exposure)?,
        _ => {
            return Err(EncodeError::Io {
                path: path.into(),
                source: std::io::Error::other("the output must end in .exr or .png"),
            })
        }
    };
    crate::files::write_atomic(path, &bytes).map_err(|error| EncodeError::Io {
        path: error.path,
        source: error.source,
    })
}

//! The bytes of a glTF file: the .glb length check, and every buffer, whether in the GLB
//! binary chunk, a data URI or a file beside the scene (percent-decoded), each added to the
//! scene's content hash.

use std::path::Path;

use base64::Engine as _;

use crate::scene::SceneError;

/// A .glb header states the file's length: a shorter file was cut off.
pub(super) fn check_glb_length(path: &Path, bytes: &[u8]) -> Result<(), SceneError> {
    if !bytes.starts_with(b"glTF") {
        return Ok(());
    }
    let declared = bytes
        .get(8..12)
        .map(|b| u32::from_le_bytes([b[0], b[1], b[2], b[3]]) as usize);
    match declared {
        Some(declared) if declared <= bytes.len() => Ok(()),
        _ => Err(SceneError::TruncatedGlb {
            path: path.into(),
            actual: bytes.len(),
            declared: declared
                .map(|d| format!("its header declares {d}"))
                .unwrap_or_else(|| "shorter than the 12-byte header".into()),
        }),
    }
}

pub(super) fn load_buffers(
    gltf: &gltf::Gltf,
    path: &Path,
    base_dir: &Path,
    hasher: &mut xxhash_rust::xxh3::Xxh3,
) -> Result<Vec<Vec<u8>>, SceneError> {
    let mut buffers = Vec::new();
    for buffer in gltf.buffers() {
        let data = match buffer.source() {
            gltf::buffer::Source::Bin => {
                gltf.blob.clone().ok_or_else(|| SceneError::BadBuffer {
                    path: path.into(),
                    buffer: buffer.index(),
                    reason: "refers to the GLB binary chunk, which is missing".into(),
                })?
            }
            gltf::buffer::Source::Uri(uri) => {
                read_uri(uri, base_dir).map_err(|reason| SceneError::BadBuffer {
                    path: path.into(),
                    buffer: buffer.index(),
                    reason,
                })?
            }
        };
        if data.len() < buffer.length() {
            return Err(SceneError::TruncatedBuffer {
                path: path.into(),
                buffer: buffer.index(),
                actual: data.len(),
                declared: buffer.length(),
            });
        }
        hasher.update(&data);
        buffers.push(data);
    }
    Ok(buffers)
}

/// Reads a `data:` URI (base64) or a file relative to the glTF file.
pub(super) fn read_uri(uri: &str, base_dir: &Path) -> Result<Vec<u8>, String> {
    if let Some(rest) = uri.strip_prefix("data:") {
        let (_, payload) = rest
            .split_once(";base64,")
            .ok_or_else(|| "data URI is not base64".to_string())?;
        return base64::engine::general_purpose::STANDARD
            .decode(payload)
            .map_err(|e| format!("bad base64 in data URI: {e}"));
    }
    if uri.contains("://") {
        return Err(format!(
            "'{uri}' is not a local file; only relative paths and data URIs are read"
        ));
    }
    let decoded = percent_decode(uri);
    let file = base_dir.join(&decoded);
    std::fs::read(&file).map_err(|e| format!("cannot read {}: {e}", file.display()))
}

/// glTF URIs are percent-encoded (spaces as %20).
fn percent_decode(uri: &str) -> String {
    let bytes = uri.as_bytes();
    let mut out = Vec::with_capacity(bytes.len());
    let mut i = 0;
    while i < bytes.len() {
        if bytes[i] == b'%' && i + 2 < bytes.len() {
            let hex = std::str::from_utf8(&bytes[i + 1..i + 3]).ok();
            if let Some(value) = hex.and_then(|h| u8::from_str_radix(h, 16).ok()) {
                out.push(value);
                i += 3;
                continue;
            }
        }
        out.push(bytes[i]);
        i += 1;
    }
    String::from_utf8_lossy(&out).into_owned()
}

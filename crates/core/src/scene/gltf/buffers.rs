//! The bytes of a glTF file: the scene file itself, the .glb length check, and every buffer,
//! whether in the GLB binary chunk, a data URI or a file beside the scene (percent-decoded),
//! each added to the scene's content hash. Files are read only if they are regular files
//! inside the scene's folder (after `..` and symbolic links are resolved), opened so that a
//! named pipe cannot block, and only as far as their limit: a buffer's declared byteLength,
//! `MAX_IMAGE_BYTES` for an image, `MAX_SCENE_FILE_BYTES` for the scene file.

use std::path::{Component, Path, PathBuf};

use base64::Engine as _;

use crate::files::{open_regular, read_capped, Limit, OpenError};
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

/// Largest scene file read. A .glb states its length in 32 bits (4 GiB at most) and a .gltf
/// is parsed whole into memory, several times its size; 2 GiB is far beyond any scene whose
/// light map fits the largest atlas, and keeps a runaway file from exhausting memory.
pub(super) const MAX_SCENE_FILE_BYTES: u64 = 2 << 30;

/// Largest image file read for a base colour texture: a 16k² RGBA PNG is well under it.
pub(crate) const MAX_IMAGE_BYTES: u64 = 256 << 20;

/// Why a URI was not read: `refused` if it names something the loader will not read at all
/// (outside the scene's folder, not a regular file, too large, another scheme), otherwise it
/// could not be read (missing, unreadable, bad base64).
#[derive(Debug)]
pub(crate) struct UriError {
    pub refused: bool,
    pub reason: String,
}

impl UriError {
    fn refused(reason: String) -> Self {
        UriError {
            refused: true,
            reason,
        }
    }
    fn unreadable(reason: String) -> Self {
        UriError {
            refused: false,
            reason,
        }
    }
}

/// Reads the scene file itself: a regular file (a named pipe or a device is refused before
/// it can block or run forever) of at most `MAX_SCENE_FILE_BYTES`.
pub(super) fn read_scene_file(path: &Path) -> Result<Vec<u8>, SceneError> {
    let bad = |reason: String| SceneError::BadSceneFile {
        path: path.into(),
        reason,
    };
    // The scene file may be a symbolic link: it is the user's own path.
    let file = open_regular(path, true).map_err(|e| match e {
        OpenError::Io(source) => SceneError::Io {
            path: path.into(),
            source,
        },
        OpenError::NotRegular(what) => bad(format!("is {what}")),
    })?;
    let (bytes, longer) =
        read_capped(file, Limit::Whole(MAX_SCENE_FILE_BYTES)).map_err(|source| SceneError::Io {
            path: path.into(),
            source,
        })?;
    if longer {
        return Err(bad(format!(
            "is larger than {} MiB, the most a scene file may be",
            MAX_SCENE_FILE_BYTES >> 20
        )));
    }
    Ok(bytes)
}

/// Every buffer's bytes. A meshopt fallback buffer (in `fallbacks`) has no data of its own:
/// it is `byteLength` zeros, which `meshopt::decode_views` fills (their total is capped).
pub(super) fn load_buffers(
    gltf: &gltf::Gltf,
    path: &Path,
    base_dir: &Path,
    fallbacks: &std::collections::HashSet<usize>,
    hasher: &mut xxhash_rust::xxh3::Xxh3,
) -> Result<Vec<Vec<u8>>, SceneError> {
    let mut buffers = Vec::new();
    let mut fallback_bytes = 0u64;
    for buffer in gltf.buffers() {
        if fallbacks.contains(&buffer.index()) {
            fallback_bytes = fallback_bytes.saturating_add(buffer.length() as u64);
            if fallback_bytes > super::meshopt::MAX_FALLBACK_BYTES {
                return Err(SceneError::BadBuffer {
                    path: path.into(),
                    buffer: buffer.index(),
                    reason: format!(
                        "the meshopt fallback buffers declare more than {} MiB of decoded \
                         geometry, the most a scene may hold",
                        super::meshopt::MAX_FALLBACK_BYTES >> 20
                    ),
                });
            }
            buffers.push(vec![0; buffer.length()]);
            continue;
        }
        let data = match buffer.source() {
            gltf::buffer::Source::Bin => {
                gltf.blob.clone().ok_or_else(|| SceneError::BadBuffer {
                    path: path.into(),
                    buffer: buffer.index(),
                    reason: "refers to the GLB binary chunk, which is missing".into(),
                })?
            }
            gltf::buffer::Source::Uri(uri) => {
                // A file longer than its declared byteLength is allowed: read no more.
                read_uri(uri, base_dir, Limit::Prefix(buffer.length() as u64))
                    .map_err(|e| SceneError::BadBuffer {
                        path: path.into(),
                        buffer: buffer.index(),
                        reason: e.reason,
                    })?
                    .0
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

/// Reads a `data:` URI (base64) or a file inside the glTF file's folder (`base_dir`) as far
/// as `limit` allows; the flag says whether it held more.
pub(crate) fn read_uri(
    uri: &str,
    base_dir: &Path,
    limit: Limit,
) -> Result<(Vec<u8>, bool), UriError> {
    if let Some(rest) = uri.strip_prefix("data:") {
        let (_, payload) = rest
            .split_once(";base64,")
            .ok_or_else(|| UriError::unreadable("data URI is not base64".into()))?;
        let data = base64::engine::general_purpose::STANDARD
            .decode(payload)
            .map_err(|e| UriError::unreadable(format!("bad base64 in data URI: {e}")))?;
        let (Limit::Prefix(limit) | Limit::Whole(limit)) = limit;
        let longer = data.len() as u64 > limit;
        return Ok((data, longer));
    }
    let file = confined_path(uri, base_dir)?;
    // `file` is resolved: a link there now was put there since.
    let opened = open_regular(&file, false).map_err(|e| match e {
        OpenError::Io(e) => {
            UriError::unreadable(format!("'{uri}': cannot read {}: {e}", file.display()))
        }
        OpenError::NotRegular(what) => {
            UriError::refused(format!("'{uri}' is {what}; only regular files are read"))
        }
    })?;
    read_capped(opened, limit)
        .map_err(|e| UriError::unreadable(format!("'{uri}': cannot read {}: {e}", file.display())))
}

/// The file a relative URI names inside `base_dir`: refused if the URI has a scheme, is an
/// absolute path, or resolves (through `..` or a symbolic link) to somewhere outside
/// `base_dir`.
///
/// A path that does not resolve (a missing file) is `unreadable`, not refused: nothing was
/// read, and a missing texture falls back to its factor, noted.
fn confined_path(uri: &str, base_dir: &Path) -> Result<PathBuf, UriError> {
    confined_path_inner(uri, base_dir).map_err(|(refused, reason)| UriError { refused, reason })
}

/// `confined_path`'s checks; the error says whether the path was refused.
fn confined_path_inner(uri: &str, base_dir: &Path) -> Result<PathBuf, (bool, String)> {
    if let Some((scheme, _)) = uri.split_once(':') {
        let mut chars = scheme.chars();
        let is_scheme = chars.next().is_some_and(|c| c.is_ascii_alphabetic())
            && chars.all(|c| c.is_ascii_alphanumeric() || "+-.".contains(c));
        if is_scheme {
            return Err((
                true,
                format!(
                    "'{uri}' is not a local file ({scheme}: URI); only relative paths inside \
                     the scene's folder and data URIs are read"
                ),
            ));
        }
    }
    let decoded = percent_decode(uri)
        .ok_or_else(|| (true, format!("'{uri}' is not UTF-8 once percent-decoded")))?;
    if decoded.contains('\0') || decoded.is_empty() {
        return Err((true, format!("'{uri}' is not a file name")));
    }
    let relative = Path::new(&decoded);
    let rooted = relative.has_root()
        || relative
            .components()
            .any(|c| matches!(c, Component::Prefix(_) | Component::RootDir));
    if rooted {
        return Err((
            true,
            format!("'{uri}' is an absolute path; only files inside the scene's folder are read"),
        ));
    }
    let base = base_dir.canonicalize().map_err(|e| {
        (
            false,
            format!(
                "cannot resolve the scene's folder {}: {e}",
                base_dir.display()
            ),
        )
    })?;
    let joined = base.join(relative);
    let resolved = joined.canonicalize().map_err(|e| {
        (
            false,
            format!("'{uri}': cannot read {}: {e}", joined.display()),
        )
    })?;
    if !resolved.starts_with(&base) {
        return Err((
            true,
            format!(
                "'{uri}' resolves to {}, outside the scene's folder {}; only files inside it \
                 are read",
                resolved.display(),
                base.display()
            ),
        ));
    }
    Ok(resolved)
}

/// glTF URIs are percent-encoded (spaces as %20); `None` if the bytes they decode to are not
/// UTF-8.
fn percent_decode(uri: &str) -> Option<String> {
    let bytes = uri.as_bytes();
    let mut out = Vec::with_capacity(bytes.len());
    let mut i = 0;
    while i < bytes.len() {
        if bytes[i] == b'%' {
            let hex = bytes
                .get(i + 1..i + 3)
                .and_then(|h| std::str::from_utf8(h).ok());
            if let Some(value) = hex.and_then(|h| u8::from_str_radix(h, 16).ok()) {
                out.push(value);
                i += 3;
                continue;
            }
        }
        out.push(bytes[i]);
        i += 1;
    }
    String::from_utf8(out).ok()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn percent_decode_reads_escapes_up_to_the_last_byte() {
        assert_eq!(percent_decode("a%20b.bin").as_deref(), Some("a b.bin"));
        assert_eq!(percent_decode("scene%2").as_deref(), Some("scene%2"));
        assert_eq!(percent_decode("scene%41").as_deref(), Some("sceneA"));
        assert_eq!(percent_decode("%zz%").as_deref(), Some("%zz%"));
        assert_eq!(percent_decode("%ff"), None);
    }

    #[test]
    fn schemes_and_absolute_paths_are_refused_before_the_disk_is_touched() {
        let nowhere = Path::new("/nonexistent-relight-folder");
        for uri in [
            "/etc/passwd",
            "file:///etc/passwd",
            "http://x/y.bin",
            "%2Fetc%2Fpasswd",
        ] {
            let error = confined_path(uri, nowhere).unwrap_err();
            assert!(error.refused, "{}", error.reason);
            let error = error.reason;
            assert!(error.contains(uri), "{error}");
            assert!(
                error.contains("absolute") || error.contains("not a local file"),
                "{error}"
            );
        }
    }

    #[test]
    fn a_missing_file_is_unreadable_not_refused() {
        let dir = tempfile::tempdir().unwrap();
        let error = confined_path("missing.png", dir.path()).unwrap_err();
        assert!(!error.refused, "{}", error.reason);
        assert!(error.reason.contains("missing.png"), "{}", error.reason);
        let outside = confined_path("../../../../../../etc/passwd", dir.path()).unwrap_err();
        assert!(outside.refused, "{}", outside.reason);
    }

    #[cfg(unix)]
    #[test]
    fn a_resolved_path_that_became_a_link_is_not_followed() {
        let dir = tempfile::tempdir().unwrap();
        std::fs::write(dir.path().join("real.bin"), b"data").unwrap();
        let link = dir.path().join("link.bin");
        std::os::unix::fs::symlink("real.bin", &link).unwrap();
        assert!(open_regular(&link, true).is_ok());
        assert!(matches!(open_regular(&link, false), Err(OpenError::Io(_))));
    }
}

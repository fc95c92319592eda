//! The written file's one binary buffer: every input buffer copied in (each 4-byte aligned,
//! so every accessor keeps its alignment) with its buffer views moved onto it, then the new
//! views appended, and images stored as files beside the input embedded as views.

use std::path::Path;

use serde_json::{json, Value};

use super::error::RewriteError;
use crate::files::Limit;
use crate::scene::glb::BufferViews;
use crate::scene::gltf::{read_uri, MAX_IMAGE_BYTES};

/// The output buffer and every view of it, the input's first.
pub struct Binary {
    buffer: BufferViews,
}

impl Binary {
    /// Copies every buffer of `json` (from `buffers`, as loaded) into one, and points the
    /// file's buffer views at it.
    pub fn merge(json: &mut Value, buffers: &[Vec<u8>]) -> Result<Self, RewriteError> {
        let mut buffer = BufferViews::default();
        let mut starts = Vec::new();
        let declared = json
            .get("buffers")
            .and_then(Value::as_array)
            .cloned()
            .unwrap_or_default();
        for (index, entry) in declared.iter().enumerate() {
            let length = entry
                .get("byteLength")
                .and_then(Value::as_u64)
                .ok_or(RewriteError::BufferLength { index })?;
            let data = buffers
                .get(index)
                .and_then(|data| data.get(..length as usize))
                .ok_or(RewriteError::BufferNotRead { index })?;
            crate::scene::glb::pad_to_4(&mut buffer.bytes, 0);
            starts.push(buffer.bytes.len() as u64);
            buffer.bytes.extend_from_slice(data);
        }
        let mut views = match json.get_mut("bufferViews").map(Value::take) {
            Some(Value::Array(views)) => views,
            _ => Vec::new(),
        };
        for (index, view) in views.iter_mut().enumerate() {
            let old = view.get("buffer").and_then(Value::as_u64);
            let start = old
                .and_then(|b| starts.get(b as usize))
                .ok_or(RewriteError::ViewWithoutBuffer { index })?;
            let offset = view.get("byteOffset").and_then(Value::as_u64).unwrap_or(0);
            view["buffer"] = json!(0);
            view["byteOffset"] = json!(start + offset);
        }
        buffer.views = views;
        Ok(Binary { buffer })
    }

    /// Appends `data` as a new view; returns its index in the file's `bufferViews`.
    pub fn push(&mut self, data: &[u8], target: Option<u32>, stride: Option<usize>) -> usize {
        self.buffer.push(data, target, stride)
    }

    /// Embeds every image given as a file (a relative URI, read inside `base_dir` as the
    /// loader reads it) as a view of the buffer with its MIME type; data URIs and views stay.
    /// An image file that is missing or unreadable is left as the input had it (the loader
    /// fell back to its factor) and named in the notes returned.
    pub fn embed_images(
        &mut self,
        json: &mut Value,
        base_dir: &Path,
    ) -> Result<(usize, Vec<String>), RewriteError> {
        let Some(images) = json.get_mut("images").and_then(Value::as_array_mut) else {
            return Ok((0, Vec::new()));
        };
        let mut embedded = 0;
        let mut notes = Vec::new();
        for (index, image) in images.iter_mut().enumerate() {
            let Some(uri) = image.get("uri").and_then(Value::as_str) else {
                continue;
            };
            if uri.starts_with("data:") {
                continue;
            }
            let (bytes, longer) = match read_uri(uri, base_dir, Limit::Whole(MAX_IMAGE_BYTES)) {
                Ok(read) => read,
                // Missing or unreadable: the loader fell back to the factor (noted), and the
                // file written keeps the image's URI as the input had it.
                Err(e) if !e.refused => {
                    notes.push(format!(
                        "image {index} ({}) is kept as a reference, not embedded",
                        e.reason
                    ));
                    continue;
                }
                Err(e) => {
                    return Err(RewriteError::ImageRefused {
                        index,
                        reason: e.reason,
                    })
                }
            };
            if longer {
                return Err(RewriteError::ImageTooLarge {
                    index,
                    uri: uri.to_string(),
                    max_mib: MAX_IMAGE_BYTES >> 20,
                });
            }
            let mime = match image.get("mimeType").and_then(Value::as_str) {
                Some(mime) => mime.to_string(),
                None => mime_type(&bytes, uri).ok_or_else(|| RewriteError::ImageType {
                    index,
                    uri: uri.to_string(),
                })?,
            };
            let view = self.push(&bytes, None, None);
            let object = image
                .as_object_mut()
                .ok_or(RewriteError::ImageNotObject { index })?;
            object.remove("uri");
            object.insert("bufferView".into(), json!(view));
            object.insert("mimeType".into(), json!(mime));
            embedded += 1;
        }
        Ok((embedded, notes))
    }

    /// The buffer's bytes, with `bufferViews` and `buffers` (one buffer, given `uri` or none,
    /// as GLB wants) written into `json`.
    pub fn finish(self, json: &mut Value, uri: impl FnOnce(&[u8]) -> Option<String>) -> Vec<u8> {
        let BufferViews { mut bytes, views } = self.buffer;
        crate::scene::glb::pad_to_4(&mut bytes, 0);
        let mut buffer = json!({"byteLength": bytes.len()});
        if let Some(uri) = uri(&bytes) {
            buffer["uri"] = json!(uri);
        }
        if let Some(root) = json.as_object_mut() {
            if bytes.is_empty() {
                root.remove("buffers");
            } else {
                root.insert("buffers".into(), json!([buffer]));
            }
            if views.is_empty() {
                root.remove("bufferViews");
            } else {
                root.insert("bufferViews".into(), Value::Array(views));
            }
        }
        bytes
    }
}

/// An image's MIME type by its first bytes (the four glTF allows and the two common
/// extensions add), else by its file name.
fn mime_type(bytes: &[u8], uri: &str) -> Option<String> {
    let by_magic = if bytes.starts_with(b"\x89PNG\r\n\x1a\n") {
        Some("image/png")
    } else if bytes.starts_with(&[0xFF, 0xD8, 0xFF]) {
        Some("image/jpeg")
    } else if bytes.len() >= 12 && &bytes[..4] == b"RIFF" && &bytes[8..12] == b"WEBP" {
        Some("image/webp")
    } else if bytes.starts_with(b"\xABKTX 20\xBB") {
        Some("image/ktx2")
    } else {
        None
    };
    let lower = uri.to_ascii_lowercase();
    let by_name = [
        (".png", "image/png"),
        (".jpg", "image/jpeg"),
        (".jpeg", "image/jpeg"),
        (".webp", "image/webp"),
        (".ktx2", "image/ktx2"),
    ]
    .into_iter()
    .find(|(extension, _)| lower.ends_with(extension))
    .map(|(_, mime)| mime);
    by_magic.or(by_name).map(str::to_string)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn buffers_are_merged_and_views_moved_onto_the_one_buffer() {
        let mut json = json!({
            "buffers": [{"byteLength": 6, "uri": "a.bin"}, {"byteLength": 4}],
            "bufferViews": [
                {"buffer": 0, "byteLength": 6},
                {"buffer": 1, "byteOffset": 2, "byteLength": 2},
            ],
        });
        let buffers = vec![vec![1, 2, 3, 4, 5, 6, 99], vec![7, 8, 9, 10]];
        let mut binary = Binary::merge(&mut json, &buffers).expect("merges");
        assert_eq!(binary.push(&[42], None, None), 2);
        let bytes = binary.finish(&mut json, |_| None);
        assert_eq!(&bytes[..6], &[1, 2, 3, 4, 5, 6]);
        assert_eq!(&bytes[8..12], &[7, 8, 9, 10]);
        assert_eq!(json["bufferViews"][1]["byteOffset"], 10);
        assert_eq!(json["bufferViews"][1]["buffer"], 0);
        assert_eq!(json["bufferViews"][2]["byteOffset"], 12);
        assert_eq!(json["buffers"], json!([{"byteLength": 16}]));
    }

    #[test]
    fn a_view_of_a_missing_buffer_is_refused() {
        let mut json = json!({"bufferViews": [{"buffer": 3, "byteLength": 1}]});
        let error = Binary::merge(&mut json, &[]).err().expect("refused");
        assert!(error.to_string().contains("buffer view 0"), "{error}");
    }

    #[test]
    fn mime_types_by_magic_then_name() {
        assert_eq!(
            mime_type(b"\x89PNG\r\n\x1a\nrest", "x.bin").as_deref(),
            Some("image/png")
        );
        assert_eq!(mime_type(b"????", "a.JPG").as_deref(), Some("image/jpeg"));
        assert_eq!(mime_type(b"????", "a.gif"), None);
    }
}

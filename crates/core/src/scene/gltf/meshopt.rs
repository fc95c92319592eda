//! Meshopt-compressed buffer views (`EXT_meshopt_compression`, `KHR_meshopt_compression`),
//! decoded in place with meshoptimizer's own decoder (the `meshopt` crate builds its C++).
//!
//! A compressed view names the compressed bytes (`buffer`, `byteOffset`, `byteLength` in its
//! extension) and where its decoded bytes live: its own `buffer`, `byteOffset` and
//! `byteLength`. That buffer is usually a *fallback* buffer with no data of its own
//! (`extensions.<name>.fallback: true`); `fallback_buffers` finds those, the buffer loader
//! gives each `byteLength` zero bytes, and `decode_views` writes every view's decoded
//! `count × byteStride` bytes at its place there, then applies its filter. From then on the
//! view reads like any uncompressed one. A view whose buffer holds real data (an optional
//! extension with an uncompressed copy) is read as stored, not decoded.
//!
//! meshoptimizer asserts on sizes it was not written for (a vertex size not a multiple of 4,
//! an index size other than 2 or 4, a filter on a stride it does not take): every one is
//! checked here first and refused with the view named, so no input reaches an assertion.

use std::collections::HashSet;
use std::path::Path;

use serde_json::Value;

use crate::scene::SceneError;

/// The two names of the extension (EXT is the original, KHR the ratified one; KHR adds the
/// COLOR filter).
pub(crate) const MESHOPT_EXTENSIONS: [&str; 2] =
    ["EXT_meshopt_compression", "KHR_meshopt_compression"];

/// Largest total of fallback bytes a file may declare: decoded geometry is bounded the way a
/// scene file is (`MAX_SCENE_FILE_BYTES`), so a few bytes of JSON cannot claim terabytes.
pub(super) const MAX_FALLBACK_BYTES: u64 = 2 << 30;

/// The meshopt extension object of a JSON object (a buffer or a view), and its name.
fn extension_of(object: &Value) -> Option<(&'static str, &Value)> {
    let extensions = object.get("extensions")?;
    MESHOPT_EXTENSIONS
        .iter()
        .find_map(|name| extensions.get(*name).map(|value| (*name, value)))
}

/// Buffers (by index) marked as meshopt fallbacks: they hold no data until views are decoded.
pub(super) fn fallback_buffers(root: Option<&Value>) -> HashSet<usize> {
    let buffers = root
        .and_then(|r| r.get("buffers"))
        .and_then(Value::as_array);
    buffers
        .into_iter()
        .flatten()
        .enumerate()
        .filter(|(_, buffer)| {
            extension_of(buffer)
                .and_then(|(_, ext)| ext.get("fallback"))
                .and_then(Value::as_bool)
                == Some(true)
        })
        .map(|(index, _)| index)
        .collect()
}

/// How a view's stream was encoded (`mode`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Mode {
    Attributes,
    Triangles,
    Indices,
}

/// The transform undone after decoding (`filter`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Filter {
    None,
    Octahedral,
    Quaternion,
    Exponential,
    Color,
}

/// One compressed view, read from its JSON and checked.
#[derive(Debug)]
struct CompressedView {
    source_buffer: usize,
    source_offset: usize,
    source_length: usize,
    stride: usize,
    count: usize,
    mode: Mode,
    filter: Filter,
    target_buffer: usize,
    target_offset: usize,
    target_length: usize,
}

impl CompressedView {
    fn parse(name: &str, view: &Value, ext: &Value) -> Result<Self, String> {
        let number = |object: &Value, key: &str, default: Option<u64>| -> Result<usize, String> {
            match object.get(key) {
                Some(value) => value
                    .as_u64()
                    .and_then(|n| usize::try_from(n).ok())
                    .ok_or_else(|| format!("{key} {value} is not a non-negative integer")),
                None => default
                    .map(|d| d as usize)
                    .ok_or_else(|| format!("has no {key}")),
            }
        };
        let mode = match ext.get("mode").and_then(Value::as_str) {
            Some("ATTRIBUTES") => Mode::Attributes,
            Some("TRIANGLES") => Mode::Triangles,
            Some("INDICES") => Mode::Indices,
            other => {
                return Err(format!(
                    "mode {other:?} is not ATTRIBUTES, TRIANGLES or INDICES"
                ))
            }
        };
        let filter = match ext.get("filter").and_then(Value::as_str) {
            None | Some("NONE") => Filter::None,
            Some("OCTAHEDRAL") => Filter::Octahedral,
            Some("QUATERNION") => Filter::Quaternion,
            Some("EXPONENTIAL") => Filter::Exponential,
            Some("COLOR") if name == "KHR_meshopt_compression" => Filter::Color,
            Some(other) => return Err(format!("filter {other:?} is not one {name} defines")),
        };
        Ok(CompressedView {
            source_buffer: number(ext, "buffer", None)?,
            source_offset: number(ext, "byteOffset", Some(0))?,
            source_length: number(ext, "byteLength", None)?,
            stride: number(ext, "byteStride", None)?,
            count: number(ext, "count", None)?,
            mode,
            filter,
            target_buffer: number(view, "buffer", None)?,
            target_offset: number(view, "byteOffset", Some(0))?,
            target_length: number(view, "byteLength", None)?,
        })
    }

    /// Refuses the sizes meshoptimizer would assert on, and a filter not made for this stride
    /// or mode.
    fn check(&self) -> Result<(), String> {
        let stride = self.stride;
        match self.mode {
            Mode::Attributes if stride == 0 || stride > 256 || !stride.is_multiple_of(4) => {
                return Err(format!(
                    "ATTRIBUTES byteStride {stride} is not a multiple of 4 from 4 to 256"
                ))
            }
            Mode::Triangles | Mode::Indices if stride != 2 && stride != 4 => {
                return Err(format!("index byteStride {stride} is not 2 or 4"))
            }
            Mode::Triangles if !self.count.is_multiple_of(3) => {
                return Err(format!(
                    "TRIANGLES count {} is not a multiple of 3",
                    self.count
                ))
            }
            _ => {}
        }
        let filter_fits = match self.filter {
            Filter::None => true,
            _ if self.mode != Mode::Attributes => false,
            Filter::Octahedral | Filter::Color => stride == 4 || stride == 8,
            Filter::Quaternion => stride == 8,
            Filter::Exponential => stride.is_multiple_of(4),
        };
        if !filter_fits {
            return Err(format!(
                "filter {:?} does not apply to {:?} data of byteStride {stride}",
                self.filter, self.mode
            ));
        }
        Ok(())
    }

    /// `count × byteStride`, which must fit the view.
    fn decoded_length(&self) -> Result<usize, String> {
        let length = self
            .count
            .checked_mul(self.stride)
            .ok_or_else(|| "count × byteStride overflows".to_string())?;
        if length > self.target_length {
            return Err(format!(
                "decodes to {} × {} = {length} bytes, more than the view's byteLength {}",
                self.count, self.stride, self.target_length
            ));
        }
        Ok(length)
    }

    /// Decodes `source` into `target` (`count × stride` bytes) and undoes the filter.
    fn decode(&self, source: &[u8], target: &mut [u8]) -> Result<(), String> {
        debug_assert_eq!(target.len(), self.count * self.stride);
        let destination = target.as_mut_ptr().cast();
        // SAFETY: `target` holds exactly count × stride bytes, the most each decoder writes;
        // `source` is read within its length, which meshoptimizer's decoders bound-check
        // (they are made for untrusted input); the sizes they assert on were checked by
        // `check`. Each call borrows `source` and `target` only for its duration.
        let status = unsafe {
            match self.mode {
                Mode::Attributes => meshopt::ffi::meshopt_decodeVertexBuffer(
                    destination,
                    self.count,
                    self.stride,
                    source.as_ptr(),
                    source.len(),
                ),
                Mode::Triangles => meshopt::ffi::meshopt_decodeIndexBuffer(
                    destination,
                    self.count,
                    self.stride,
                    source.as_ptr(),
                    source.len(),
                ),
                Mode::Indices => meshopt::ffi::meshopt_decodeIndexSequence(
                    destination,
                    self.count,
                    self.stride,
                    source.as_ptr(),
                    source.len(),
                ),
            }
        };
        if status != 0 {
            return Err(format!(
                "the {:?} stream of {} bytes does not decode to {} elements of {} bytes \
                 (meshoptimizer error {status})",
                self.mode,
                source.len(),
                self.count,
                self.stride
            ));
        }
        // SAFETY: as above, `target` holds count elements of `stride` bytes, and `check`
        // allowed this filter only on the strides it is defined for.
        unsafe {
            let filter = match self.filter {
                Filter::None => return Ok(()),
                Filter::Octahedral => meshopt::ffi::meshopt_decodeFilterOct,
                Filter::Quaternion => meshopt::ffi::meshopt_decodeFilterQuat,
                Filter::Exponential => meshopt::ffi::meshopt_decodeFilterExp,
                Filter::Color => meshopt::ffi::meshopt_decodeFilterColor,
            };
            filter(destination, self.count, self.stride);
        }
        Ok(())
    }
}

/// Decodes every compressed view of `root` whose buffer is in `fallbacks` into that buffer
/// (loaded as zeros of its declared length); returns how many views were decoded.
pub(super) fn decode_views(
    path: &Path,
    root: Option<&Value>,
    fallbacks: &HashSet<usize>,
    buffers: &mut [Vec<u8>],
) -> Result<usize, SceneError> {
    let views = root
        .and_then(|r| r.get("bufferViews"))
        .and_then(Value::as_array);
    let mut decoded = 0;
    for (index, view) in views.into_iter().flatten().enumerate() {
        let Some((name, ext)) = extension_of(view) else {
            continue;
        };
        let bad = |reason: String| SceneError::BadCompressedView {
            path: path.into(),
            view: index,
            extension: name.to_string(),
            reason,
        };
        let compressed = CompressedView::parse(name, view, ext).map_err(bad)?;
        if !fallbacks.contains(&compressed.target_buffer) {
            // Its buffer holds the uncompressed bytes too: read them as stored.
            continue;
        }
        compressed.check().map_err(bad)?;
        let length = compressed.decoded_length().map_err(bad)?;
        if compressed.source_buffer == compressed.target_buffer {
            return Err(bad(
                "its compressed bytes lie in its own fallback buffer".into()
            ));
        }
        let source = buffers
            .get(compressed.source_buffer)
            .and_then(|b| {
                b.get(
                    compressed.source_offset
                        ..compressed
                            .source_offset
                            .checked_add(compressed.source_length)?,
                )
            })
            .ok_or_else(|| {
                bad(format!(
                    "its compressed bytes ({} at byteOffset {}) are not inside buffer {}",
                    compressed.source_length, compressed.source_offset, compressed.source_buffer
                ))
            })?;
        let mut target = vec![0u8; length];
        compressed.decode(source, &mut target).map_err(bad)?;
        let place = buffers
            .get_mut(compressed.target_buffer)
            .and_then(|b| {
                b.get_mut(compressed.target_offset..compressed.target_offset.checked_add(length)?)
            })
            .ok_or_else(|| {
                bad(format!(
                    "its decoded bytes ({length} at byteOffset {}) do not fit buffer {}",
                    compressed.target_offset, compressed.target_buffer
                ))
            })?;
        place.copy_from_slice(&target);
        decoded += 1;
    }
    Ok(decoded)
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    fn view(ext: Value) -> (Value, Value) {
        let view = json!({"buffer": 1, "byteLength": 48, "byteStride": 12,
            "extensions": {"EXT_meshopt_compression": ext.clone()}});
        (view, ext)
    }

    #[test]
    fn sizes_meshoptimizer_asserts_on_are_refused_before_it_sees_them() {
        let cases = [
            (
                json!({"buffer": 0, "byteLength": 8, "byteStride": 6, "count": 4, "mode": "ATTRIBUTES"}),
                "multiple of 4",
            ),
            (
                json!({"buffer": 0, "byteLength": 8, "byteStride": 3, "count": 3, "mode": "TRIANGLES"}),
                "not 2 or 4",
            ),
            (
                json!({"buffer": 0, "byteLength": 8, "byteStride": 2, "count": 4, "mode": "TRIANGLES"}),
                "multiple of 3",
            ),
            (
                json!({"buffer": 0, "byteLength": 8, "byteStride": 12, "count": 4, "mode": "ATTRIBUTES", "filter": "OCTAHEDRAL"}),
                "does not apply",
            ),
            (
                json!({"buffer": 0, "byteLength": 8, "byteStride": 2, "count": 3, "mode": "TRIANGLES", "filter": "EXPONENTIAL"}),
                "does not apply",
            ),
        ];
        for (ext, expected) in cases {
            let (view, ext) = view(ext);
            let parsed =
                CompressedView::parse("EXT_meshopt_compression", &view, &ext).expect("parses");
            let error = parsed.check().expect_err("refused");
            assert!(error.contains(expected), "{error}");
        }
    }

    #[test]
    fn colour_filter_is_only_khr_and_unknown_modes_are_named() {
        let (view, ext) = view(
            json!({"buffer": 0, "byteLength": 8, "byteStride": 4, "count": 4,
            "mode": "ATTRIBUTES", "filter": "COLOR"}),
        );
        let error = CompressedView::parse("EXT_meshopt_compression", &view, &ext).expect_err("EXT");
        assert!(error.contains("COLOR"), "{error}");
        assert!(CompressedView::parse("KHR_meshopt_compression", &view, &ext).is_ok());
        let (view, ext) = view_with_mode("LINES");
        let error =
            CompressedView::parse("EXT_meshopt_compression", &view, &ext).expect_err("mode");
        assert!(error.contains("LINES"), "{error}");
    }

    fn view_with_mode(mode: &str) -> (Value, Value) {
        view(json!({"buffer": 0, "byteLength": 8, "byteStride": 4, "count": 4, "mode": mode}))
    }

    #[test]
    fn a_stream_that_does_not_decode_is_an_error_naming_the_view() {
        let root = json!({
            "buffers": [{"byteLength": 4}, {"byteLength": 48,
                "extensions": {"EXT_meshopt_compression": {"fallback": true}}}],
            "bufferViews": [{"buffer": 1, "byteLength": 48, "byteStride": 12,
                "extensions": {"EXT_meshopt_compression": {"buffer": 0, "byteLength": 4,
                    "byteStride": 12, "count": 4, "mode": "ATTRIBUTES"}}}]
        });
        let fallbacks = fallback_buffers(Some(&root));
        assert_eq!(fallbacks, HashSet::from([1]));
        let mut buffers = vec![vec![0xa0, 1, 2, 3], vec![0; 48]];
        let error = decode_views(Path::new("x.glb"), Some(&root), &fallbacks, &mut buffers)
            .expect_err("garbage");
        let text = error.to_string();
        assert!(
            text.contains("buffer view 0") && text.contains("does not decode"),
            "{text}"
        );
    }

    #[test]
    fn a_vertex_stream_round_trips_through_meshoptimizer() {
        // Encoded by meshoptimizer itself (the crate's encoder), decoded by this module.
        let vertices: Vec<[f32; 3]> = (0..40)
            .map(|i| [i as f32, (i * i) as f32 * 0.5, -1.0])
            .collect();
        let encoded = meshopt::encoding::encode_vertex_buffer(&vertices).expect("encodes");
        let length = vertices.len() * 12;
        let root = json!({
            "buffers": [{"byteLength": encoded.len()}, {"byteLength": length,
                "extensions": {"EXT_meshopt_compression": {"fallback": true}}}],
            "bufferViews": [{"buffer": 1, "byteLength": length, "byteStride": 12,
                "extensions": {"EXT_meshopt_compression": {"buffer": 0,
                    "byteLength": encoded.len(), "byteStride": 12, "count": vertices.len(),
                    "mode": "ATTRIBUTES"}}}]
        });
        let mut buffers = vec![encoded, vec![0; length]];
        let fallbacks = fallback_buffers(Some(&root));
        let decoded = decode_views(Path::new("x.glb"), Some(&root), &fallbacks, &mut buffers)
            .expect("decodes");
        assert_eq!(decoded, 1);
        let expected: Vec<u8> = vertices
            .iter()
            .flatten()
            .flat_map(|v| v.to_le_bytes())
            .collect();
        assert_eq!(buffers[1], expected);
    }
}

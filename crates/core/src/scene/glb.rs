//! The binary glTF (GLB) container: a 12-byte header, the JSON chunk padded with spaces and,
//! unless empty, the BIN chunk padded with zeros, every length a multiple of 4 (glTF 2.0
//! §4.4); and the binary buffer with the 4-byte aligned `bufferViews` that slice it. Used by
//! `scene::rewrite` (`relight unwrap`) and `server::glb` (`/api/scene.glb`).

use serde_json::{json, Value};

/// glTF `bufferView.target` for vertex attributes.
pub const ARRAY_BUFFER: u32 = 34962;
/// glTF `bufferView.target` for indices.
pub const ELEMENT_ARRAY_BUFFER: u32 = 34963;

const GLB_MAGIC: u32 = 0x4654_6C67; // "glTF"
const GLB_VERSION: u32 = 2;
const CHUNK_JSON: u32 = 0x4E4F_534A; // "JSON"
const CHUNK_BIN: u32 = 0x004E_4942; // "BIN\0"

/// Pads `bytes` with `fill` to a multiple of 4.
pub fn pad_to_4(bytes: &mut Vec<u8>, fill: u8) {
    while !bytes.len().is_multiple_of(4) {
        bytes.push(fill);
    }
}

/// A binary buffer being assembled and the `bufferViews` that slice it.
#[derive(Default)]
pub struct BufferViews {
    /// The buffer's bytes so far, each view starting on a 4-byte boundary.
    pub bytes: Vec<u8>,
    /// The `bufferViews` JSON objects, in push order (a view's index is its position).
    pub views: Vec<Value>,
}

impl BufferViews {
    /// Appends `data` 4-byte aligned as a new view of buffer 0 (with `target` and
    /// `byteStride` where given); returns the view's index.
    pub fn push(&mut self, data: &[u8], target: Option<u32>, stride: Option<usize>) -> usize {
        pad_to_4(&mut self.bytes, 0);
        let offset = self.bytes.len();
        self.bytes.extend_from_slice(data);
        let mut view = json!({"buffer": 0, "byteOffset": offset, "byteLength": data.len()});
        if let Some(target) = target {
            view["target"] = json!(target);
        }
        if let Some(stride) = stride {
            view["byteStride"] = json!(stride);
        }
        self.views.push(view);
        self.views.len() - 1
    }
}

/// The GLB file holding `json` and the binary buffer `bin`; `None` if it would pass the
/// format's 4 GiB.
pub fn container(json: &str, bin: &[u8]) -> Option<Vec<u8>> {
    let mut json_chunk = json.as_bytes().to_vec();
    pad_to_4(&mut json_chunk, b' ');
    let mut bin_chunk = bin.to_vec();
    pad_to_4(&mut bin_chunk, 0);
    let mut total = 12 + 8 + json_chunk.len();
    if !bin_chunk.is_empty() {
        total += 8 + bin_chunk.len();
    }
    let total_word = u32::try_from(total).ok()?;
    let mut out = Vec::with_capacity(total);
    for word in [GLB_MAGIC, GLB_VERSION, total_word] {
        out.extend_from_slice(&word.to_le_bytes());
    }
    out.extend_from_slice(&(json_chunk.len() as u32).to_le_bytes());
    out.extend_from_slice(&CHUNK_JSON.to_le_bytes());
    out.extend_from_slice(&json_chunk);
    if !bin_chunk.is_empty() {
        out.extend_from_slice(&(bin_chunk.len() as u32).to_le_bytes());
        out.extend_from_slice(&CHUNK_BIN.to_le_bytes());
        out.extend_from_slice(&bin_chunk);
    }
    Some(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn word(bytes: &[u8], at: usize) -> u32 {
        u32::from_le_bytes([bytes[at], bytes[at + 1], bytes[at + 2], bytes[at + 3]])
    }

    #[test]
    fn views_are_aligned() {
        let mut buffer = BufferViews::default();
        assert_eq!(buffer.push(&[1, 2, 3], Some(ARRAY_BUFFER), Some(4)), 0);
        assert_eq!(buffer.push(&[9; 8], None, None), 1);
        assert_eq!(buffer.bytes.len(), 12);
        assert_eq!(buffer.views[1]["byteOffset"], 4);
        assert_eq!(buffer.views[0]["byteStride"], 4);
        assert!(buffer.views[1].get("target").is_none());
    }

    #[test]
    fn chunks_are_padded_and_the_length_is_the_whole_file() {
        let glb = container("{\"a\":1}", &[1, 2, 3, 4, 5]).expect("small");
        assert_eq!(word(&glb, 0), GLB_MAGIC);
        assert_eq!(word(&glb, 8) as usize, glb.len());
        assert_eq!(word(&glb, 12), 8);
        assert_eq!(&glb[20..28], b"{\"a\":1} ");
        assert_eq!(word(&glb, 32), CHUNK_BIN);
        assert_eq!(&glb[36..], &[1, 2, 3, 4, 5, 0, 0, 0]);
        assert_eq!(container("{}", &[]).expect("small").len(), 12 + 8 + 4);
    }
}

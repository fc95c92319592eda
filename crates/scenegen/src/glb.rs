//! The byte-level parts of glTF output: float formatting for the JSON, the little-endian
//! binary buffer with its 4-byte aligned buffer views, the GLB container, and the URI
//! escaping of the `.bin` file name.

use serde_json::{json, Value};

/// glTF `bufferView.target` for vertex attributes.
pub const ARRAY_BUFFER: u32 = 34962;
/// glTF `bufferView.target` for indices.
pub const ELEMENT_ARRAY_BUFFER: u32 = 34963;

const GLB_MAGIC: u32 = 0x4654_6C67; // "glTF"
const GLB_VERSION: u32 = 2;
const CHUNK_JSON: u32 = 0x4E4F_534A; // "JSON"
const CHUNK_BIN: u32 = 0x004E_4942; // "BIN\0"

/// A JSON number with the shortest decimal that reads back as the same `f32`
/// (serde_json would print the `f64` widening, e.g. 0.699999988079071 for 0.7).
pub fn json_f32(value: f32) -> Value {
    value
        .to_string()
        .parse::<f64>()
        .ok()
        .and_then(serde_json::Number::from_f64)
        .map_or(Value::Null, Value::Number)
}

/// A JSON array of `json_f32` numbers.
pub fn json_f32s(values: &[f32]) -> Value {
    Value::Array(values.iter().map(|&v| json_f32(v)).collect())
}

/// The binary buffer being assembled and the `bufferViews` that slice it.
#[derive(Default)]
pub struct BufferBuilder {
    pub bytes: Vec<u8>,
    pub views: Vec<Value>,
}

impl BufferBuilder {
    /// Appends `values` as little-endian `f32`s in a new 4-byte aligned buffer view;
    /// returns the view's index.
    pub fn push_f32s(&mut self, values: impl IntoIterator<Item = f32>, target: u32) -> usize {
        self.push_words(values.into_iter().map(f32::to_bits), target)
    }

    /// Appends `values` as little-endian `u32`s in a new 4-byte aligned buffer view;
    /// returns the view's index.
    pub fn push_u32s(&mut self, values: impl IntoIterator<Item = u32>, target: u32) -> usize {
        self.push_words(values, target)
    }

    fn push_words(&mut self, words: impl IntoIterator<Item = u32>, target: u32) -> usize {
        pad_to_4(&mut self.bytes, 0);
        let offset = self.bytes.len();
        for word in words {
            self.bytes.extend_from_slice(&word.to_le_bytes());
        }
        self.views.push(json!({
            "buffer": 0,
            "byteOffset": offset,
            "byteLength": self.bytes.len() - offset,
            "target": target,
        }));
        self.views.len() - 1
    }
}

fn pad_to_4(bytes: &mut Vec<u8>, fill: u8) {
    while !bytes.len().is_multiple_of(4) {
        bytes.push(fill);
    }
}

/// A GLB file: 12-byte header, the JSON chunk padded with spaces, and (unless `bin` is empty)
/// the BIN chunk padded with zeros; all chunk lengths are multiples of 4.
pub fn glb_bytes(json: &str, bin: &[u8]) -> Vec<u8> {
    let mut json_chunk = json.as_bytes().to_vec();
    pad_to_4(&mut json_chunk, b' ');
    let mut bin_chunk = bin.to_vec();
    pad_to_4(&mut bin_chunk, 0);
    let mut total = 12 + 8 + json_chunk.len();
    if !bin_chunk.is_empty() {
        total += 8 + bin_chunk.len();
    }
    let mut out = Vec::with_capacity(total);
    for word in [GLB_MAGIC, GLB_VERSION, total as u32] {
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
    out
}

/// `name` escaped for use as a relative URI: everything but unreserved characters
/// (RFC 3986: letters, digits, `-._~`) is percent-encoded.
pub fn uri_escape(name: &str) -> String {
    let mut out = String::with_capacity(name.len());
    for byte in name.bytes() {
        if byte.is_ascii_alphanumeric() || b"-._~".contains(&byte) {
            out.push(char::from(byte));
        } else {
            out.push_str(&format!("%{byte:02X}"));
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn word(bytes: &[u8], at: usize) -> u32 {
        u32::from_le_bytes([bytes[at], bytes[at + 1], bytes[at + 2], bytes[at + 3]])
    }

    #[test]
    fn floats_print_shortest() {
        assert_eq!(json_f32(0.7).to_string(), "0.7");
        assert_eq!(json_f32(-12.0).to_string(), "-12.0");
        assert_eq!(json_f32(1e-7).as_f64().map(|v| v as f32), Some(1e-7));
        assert_eq!(json_f32(f32::NAN), Value::Null);
    }

    #[test]
    fn views_are_aligned_and_little_endian() {
        let mut buffer = BufferBuilder::default();
        let a = buffer.push_f32s([1.0, 2.0], ARRAY_BUFFER);
        let b = buffer.push_u32s([7, 8, 9], ELEMENT_ARRAY_BUFFER);
        assert_eq!((a, b), (0, 1));
        assert_eq!(buffer.bytes.len(), 20);
        assert_eq!(buffer.views[1]["byteOffset"], 8);
        assert_eq!(buffer.views[1]["byteLength"], 12);
        assert_eq!(word(&buffer.bytes, 0), 1.0f32.to_bits());
        assert_eq!(word(&buffer.bytes, 8), 7);
    }

    #[test]
    fn glb_chunks_are_padded() {
        let glb = glb_bytes("{\"a\":1}", &[1, 2, 3, 4, 5]);
        assert_eq!(word(&glb, 0), GLB_MAGIC);
        assert_eq!(word(&glb, 4), 2);
        assert_eq!(word(&glb, 8) as usize, glb.len());
        let json_len = word(&glb, 12) as usize;
        assert_eq!(json_len, 8);
        assert_eq!(word(&glb, 16), CHUNK_JSON);
        assert_eq!(&glb[20..28], b"{\"a\":1} ");
        assert_eq!(word(&glb, 28), 8);
        assert_eq!(word(&glb, 32), CHUNK_BIN);
        assert_eq!(&glb[36..], &[1, 2, 3, 4, 5, 0, 0, 0]);
        assert_eq!(glb.len() % 4, 0);
    }

    #[test]
    fn uri_escaping() {
        assert_eq!(uri_escape("cornell.bin"), "cornell.bin");
        assert_eq!(uri_escape("my scene#1.bin"), "my%20scene%231.bin");
        assert_eq!(uri_escape("é.bin"), "%C3%A9.bin");
    }
}

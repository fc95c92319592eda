//! New accessors for a primitive whose vertices were split at chart seams: every attribute
//! (and morph target) re-gathered through the new-vertex → old-vertex map, element bytes
//! copied as stored whatever the component type (a sparse accessor comes out dense), each
//! element 4-byte aligned as glTF wants of vertex attributes, `min` / `max` recomputed over
//! the elements kept; and the new TEXCOORD_1 and indices.

use gltf::accessor::{DataType, Dimensions};
use serde_json::{json, Value};

use super::binary::Binary;
use super::error::{AccessorError, MeshError};
use crate::scene::glb::{ARRAY_BUFFER, ELEMENT_ARRAY_BUFFER};
use crate::scene::gltf::{element_size, read_element_bytes, stored_value, SceneSource};

const FLOAT: u32 = 5126;
const UNSIGNED_SHORT: u32 = 5123;
const UNSIGNED_INT: u32 = 5125;

/// The new accessors being added to the file.
pub struct Accessors<'a> {
    pub source: &'a SceneSource,
    pub binary: &'a mut Binary,
    /// The file's `accessors`, new ones appended.
    pub list: &'a mut Vec<Value>,
}

impl Accessors<'_> {
    /// A new accessor whose element i is element `new_to_old[i]` of accessor `index`, with
    /// bounds (`min`, `max`) where the old one had them or `bounds` asks (POSITION must).
    pub fn gathered(
        &mut self,
        index: usize,
        new_to_old: &[u32],
        bounds: bool,
    ) -> Result<usize, AccessorError> {
        let accessor = self
            .source
            .document
            .accessors()
            .nth(index)
            .ok_or(AccessorError::Missing { index })?;
        let elements = read_element_bytes(&accessor, &self.source.buffers)
            .map_err(|reason| AccessorError::Unreadable { index, reason })?;
        let size = elements.element_size;
        let count = elements.bytes.len() / size.max(1);
        let stride = size.next_multiple_of(4);
        let mut bytes = Vec::with_capacity(new_to_old.len() * stride);
        for &old in new_to_old {
            let start = old as usize * size;
            let Some(element) = elements.bytes.get(start..start + size) else {
                return Err(AccessorError::PastEnd {
                    vertex: old,
                    index,
                    count,
                });
            };
            bytes.extend_from_slice(element);
            bytes.resize(bytes.len() + stride - size, 0);
        }
        let view = self.binary.push(
            &bytes,
            Some(ARRAY_BUFFER),
            (stride != size).then_some(stride),
        );
        let mut json = self
            .list
            .get(index)
            .cloned()
            .ok_or(AccessorError::Missing { index })?;
        let object = json
            .as_object_mut()
            .ok_or(AccessorError::NotObject { index })?;
        object.remove("sparse");
        object.remove("byteOffset");
        object.insert("bufferView".into(), json!(view));
        object.insert("count".into(), json!(new_to_old.len()));
        if bounds || object.contains_key("min") || object.contains_key("max") {
            let (min, max) = bounds_of(&bytes, stride, accessor.dimensions(), accessor.data_type());
            object.insert("min".into(), min);
            object.insert("max".into(), max);
        }
        Ok(self.push(json))
    }

    /// A new TEXCOORD_1 accessor: FLOAT VEC2.
    pub fn texcoords(&mut self, uvs: &[[f32; 2]]) -> usize {
        let bytes: Vec<u8> = uvs.iter().flatten().flat_map(|v| v.to_le_bytes()).collect();
        let view = self.binary.push(&bytes, Some(ARRAY_BUFFER), None);
        self.push(json!({
            "bufferView": view,
            "componentType": FLOAT,
            "count": uvs.len(),
            "type": "VEC2",
        }))
    }

    /// A new index accessor: UNSIGNED_SHORT when every index fits below 65535 (the restart
    /// value), else UNSIGNED_INT.
    pub fn indices(&mut self, indices: &[u32]) -> Result<usize, MeshError> {
        if indices.is_empty() {
            return Err(MeshError::NoTriangles);
        }
        let short = indices.iter().all(|&i| i < u16::MAX as u32);
        let bytes: Vec<u8> = if short {
            indices
                .iter()
                .flat_map(|&i| (i as u16).to_le_bytes())
                .collect()
        } else {
            indices.iter().flat_map(|i| i.to_le_bytes()).collect()
        };
        let view = self.binary.push(&bytes, Some(ELEMENT_ARRAY_BUFFER), None);
        Ok(self.push(json!({
            "bufferView": view,
            "componentType": if short { UNSIGNED_SHORT } else { UNSIGNED_INT },
            "count": indices.len(),
            "type": "SCALAR",
        })))
    }

    fn push(&mut self, accessor: Value) -> usize {
        self.list.push(accessor);
        self.list.len() - 1
    }
}

/// Per component, the least and greatest stored value over `count` elements `stride` bytes
/// apart, as glTF's `min` / `max` give them (the stored value, not normalized).
fn bounds_of(
    bytes: &[u8],
    stride: usize,
    dimensions: Dimensions,
    data_type: DataType,
) -> (Value, Value) {
    let component = data_type.size();
    // Matrix columns are padded to 4 bytes; vectors are one column.
    let (columns, rows) = match dimensions {
        Dimensions::Mat2 => (2, 2),
        Dimensions::Mat3 => (3, 3),
        Dimensions::Mat4 => (4, 4),
        other => (1, other.multiplicity()),
    };
    let column_size = if columns == 1 {
        rows * component
    } else {
        element_size(dimensions, data_type) / columns
    };
    let n = columns * rows;
    let mut min = vec![f64::INFINITY; n];
    let mut max = vec![f64::NEG_INFINITY; n];
    for element in bytes.chunks_exact(stride.max(1)) {
        for c in 0..columns {
            for r in 0..rows {
                let at = c * column_size + r * component;
                let value = element
                    .get(at..at + component)
                    .map_or(0.0, |b| stored_value(b, data_type) as f64);
                let k = c * rows + r;
                min[k] = min[k].min(value);
                max[k] = max[k].max(value);
            }
        }
    }
    let number = |v: f64| match data_type {
        DataType::F32 => json!(v),
        _ => json!(v as i64),
    };
    (
        Value::Array(min.into_iter().map(number).collect()),
        Value::Array(max.into_iter().map(number).collect()),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bounds_skip_padding_and_keep_integers_whole() {
        // Two VEC3 of signed bytes, each padded to 4: (1, −2, 3) and (−4, 5, 0).
        let bytes = [1u8, 0xFE, 3, 77, 0xFC, 5, 0, 77];
        let (min, max) = bounds_of(&bytes, 4, Dimensions::Vec3, DataType::I8);
        assert_eq!(min, json!([-4, -2, 0]));
        assert_eq!(max, json!([1, 5, 3]));
        let floats: Vec<u8> = [0.5f32, -1.5]
            .iter()
            .flat_map(|v| v.to_le_bytes())
            .collect();
        let (min, max) = bounds_of(&floats, 4, Dimensions::Scalar, DataType::F32);
        assert_eq!((min, max), (json!([-1.5]), json!([0.5])));
    }
}

//! Draco-compressed primitives (`KHR_draco_mesh_compression`), decoded with `draco-core`, a
//! pure-Rust decoder of the Draco bitstream (no C++ linked; its decode limits bound what a
//! stream may claim to hold).
//!
//! A compressed primitive names a buffer view holding the Draco stream and, for each of its
//! attributes, the stream's unique attribute id; its accessors keep their `count`, `type`
//! and `componentType` but have no buffer view. `decode_primitives` decodes each stream once
//! and turns every attribute it carries into the bytes its accessor declares (Draco hands
//! values back widened to f32: integer components are exact in f32, so they are written
//! back as their own type), and the faces into the indices accessor's type. `DecodedBuffer` then
//! puts those bytes in one new buffer and gives each accessor a view of it, so the rest of
//! the loader reads them like any accessor. An accessor that already has a view is the
//! file's uncompressed fallback and is read as stored.

use std::collections::HashMap;
use std::path::Path;

use serde_json::Value;

use crate::scene::SceneError;

pub(crate) const DRACO_EXTENSION: &str = "KHR_draco_mesh_compression";

/// Decoded accessors: index → tightly packed bytes in the accessor's own component type.
pub(super) type DecodedAccessors = HashMap<usize, Vec<u8>>;

/// glTF component types (`componentType`) and their sizes.
fn component_size(component_type: u64) -> Option<usize> {
    match component_type {
        5120 | 5121 => Some(1),
        5122 | 5123 => Some(2),
        5125 | 5126 => Some(4),
        _ => None,
    }
}

fn components(type_name: &str) -> Option<usize> {
    match type_name {
        "SCALAR" => Some(1),
        "VEC2" => Some(2),
        "VEC3" => Some(3),
        "VEC4" => Some(4),
        _ => None,
    }
}

/// `value` as `component_type`'s little-endian bytes (integers are exact: Draco widened them).
fn push_component(bytes: &mut Vec<u8>, component_type: u64, value: f32) {
    match component_type {
        5120 => bytes.push(value as i8 as u8),
        5121 => bytes.push(value as u8),
        5122 => bytes.extend_from_slice(&(value as i16).to_le_bytes()),
        5123 => bytes.extend_from_slice(&(value as u16).to_le_bytes()),
        5125 => bytes.extend_from_slice(&(value as u32).to_le_bytes()),
        _ => bytes.extend_from_slice(&value.to_le_bytes()),
    }
}

/// An accessor's JSON fields the decoder needs: count, componentType, type, and whether it
/// already has data (a buffer view).
struct AccessorShape {
    count: usize,
    component_type: u64,
    components: usize,
    has_view: bool,
}

fn accessor_shape(root: &Value, index: usize) -> Result<AccessorShape, String> {
    let accessor = root
        .get("accessors")
        .and_then(|a| a.get(index))
        .ok_or_else(|| format!("accessor {index} does not exist"))?;
    let count = accessor
        .get("count")
        .and_then(Value::as_u64)
        .ok_or_else(|| format!("accessor {index} has no count"))? as usize;
    let component_type = accessor
        .get("componentType")
        .and_then(Value::as_u64)
        .filter(|t| component_size(*t).is_some())
        .ok_or_else(|| format!("accessor {index} has no valid componentType"))?;
    let components = accessor
        .get("type")
        .and_then(Value::as_str)
        .and_then(components)
        .ok_or_else(|| format!("accessor {index}'s type is not SCALAR or VEC2..4"))?;
    Ok(AccessorShape {
        count,
        component_type,
        components,
        has_view: accessor.get("bufferView").is_some(),
    })
}

/// The bytes of buffer view `view` (a Draco stream).
fn view_bytes<'b>(root: &Value, buffers: &'b [Vec<u8>], view: usize) -> Result<&'b [u8], String> {
    let json = root
        .get("bufferViews")
        .and_then(|v| v.get(view))
        .ok_or_else(|| format!("its bufferView {view} does not exist"))?;
    let field = |key: &str| json.get(key).and_then(Value::as_u64).map(|n| n as usize);
    let (buffer, offset, length) = (
        field("buffer").ok_or_else(|| format!("buffer view {view} names no buffer"))?,
        field("byteOffset").unwrap_or(0),
        field("byteLength").ok_or_else(|| format!("buffer view {view} has no byteLength"))?,
    );
    buffers
        .get(buffer)
        .and_then(|b| b.get(offset..offset.checked_add(length)?))
        .ok_or_else(|| format!("buffer view {view} is not inside buffer {buffer}"))
}

/// Whether any primitive of the file's JSON `root` is Draco-compressed.
pub(super) fn uses_draco(root: &serde_json::Value) -> bool {
    let meshes = root.get("meshes").and_then(|m| m.as_array());
    meshes.into_iter().flatten().any(|mesh| {
        let primitives = mesh.get("primitives").and_then(|p| p.as_array());
        primitives.into_iter().flatten().any(|primitive| {
            primitive
                .get("extensions")
                .and_then(|e| e.get(DRACO_EXTENSION))
                .is_some()
        })
    })
}

/// Decodes every Draco primitive of `root` whose accessors have no data of their own.
pub(super) fn decode_primitives(
    path: &Path,
    root: Option<&Value>,
    buffers: &[Vec<u8>],
) -> Result<DecodedAccessors, SceneError> {
    let mut decoded = DecodedAccessors::new();
    let Some(root) = root else {
        return Ok(decoded);
    };
    let meshes = root.get("meshes").and_then(Value::as_array);
    for (m, mesh) in meshes.into_iter().flatten().enumerate() {
        let primitives = mesh.get("primitives").and_then(Value::as_array);
        for (p, primitive) in primitives.into_iter().flatten().enumerate() {
            let Some(ext) = primitive
                .get("extensions")
                .and_then(|e| e.get(DRACO_EXTENSION))
            else {
                continue;
            };
            decode_primitive(root, buffers, primitive, ext, &mut decoded).map_err(|reason| {
                SceneError::BadDracoPrimitive {
                    path: path.into(),
                    mesh: mesh
                        .get("name")
                        .and_then(Value::as_str)
                        .map_or_else(|| format!("mesh{m}"), str::to_string),
                    primitive: p,
                    reason,
                }
            })?;
        }
    }
    Ok(decoded)
}

/// Decodes one Draco primitive's stream into the accessors it fills that have no data yet
/// (its attributes the stream carries, and its indices), adding them to `decoded`.
fn decode_primitive(
    root: &Value,
    buffers: &[Vec<u8>],
    primitive: &Value,
    ext: &Value,
    decoded: &mut DecodedAccessors,
) -> Result<(), String> {
    // The accessors still to fill: the primitive's attributes the stream carries, and its
    // indices.
    let wanted = wanted_attributes(root, primitive, ext, decoded)?;
    let indices = primitive
        .get("indices")
        .and_then(Value::as_u64)
        .map(|i| i as usize)
        .map(|i| accessor_shape(root, i).map(|shape| (i, shape)))
        .transpose()?
        .filter(|(i, shape)| !shape.has_view && !decoded.contains_key(i));
    if wanted.is_empty() && indices.is_none() {
        return Ok(());
    }
    let view = ext
        .get("bufferView")
        .and_then(Value::as_u64)
        .ok_or_else(|| "the extension names no bufferView".to_string())? as usize;
    let stream = view_bytes(root, buffers, view)?;
    let mesh = decode_stream(stream)?;
    let points = mesh.num_points();
    for (semantic, id, accessor, shape) in wanted {
        let bytes = attribute_bytes(&mesh, points, semantic, id, accessor, &shape)?;
        decoded.insert(accessor, bytes);
    }
    if let Some((accessor, shape)) = indices {
        let bytes = index_bytes(&mesh, points, accessor, &shape)?;
        decoded.insert(accessor, bytes);
    }
    Ok(())
}

/// An attribute to decode: its semantic, its id in the stream, its accessor and that
/// accessor's shape.
type WantedAttribute<'j> = (&'j str, u32, usize, AccessorShape);

/// The primitive's attributes the stream carries (by the extension's `attributes`) whose
/// accessors have no data yet, in the extension's order.
fn wanted_attributes<'j>(
    root: &Value,
    primitive: &Value,
    ext: &'j Value,
    decoded: &DecodedAccessors,
) -> Result<Vec<WantedAttribute<'j>>, String> {
    let attributes = primitive.get("attributes").and_then(Value::as_object);
    let stream_ids = ext.get("attributes").and_then(Value::as_object);
    let mut wanted = Vec::new();
    for (semantic, id) in stream_ids.into_iter().flatten() {
        let id = id
            .as_u64()
            .and_then(|id| u32::try_from(id).ok())
            .ok_or_else(|| format!("attribute {semantic}'s Draco id {id} is not an integer"))?;
        let accessor = attributes
            .and_then(|a| a.get(semantic))
            .and_then(Value::as_u64)
            .ok_or_else(|| format!("the stream carries {semantic}, which the primitive lacks"))?
            as usize;
        let shape = accessor_shape(root, accessor)?;
        if !shape.has_view && !decoded.contains_key(&accessor) {
            wanted.push((semantic.as_str(), id, accessor, shape));
        }
    }
    Ok(wanted)
}

/// Stream attribute `id` (`semantic`) as the bytes of its accessor, which must hold one
/// element per point.
fn attribute_bytes(
    mesh: &draco_core::Mesh,
    points: usize,
    semantic: &str,
    id: u32,
    accessor: usize,
    shape: &AccessorShape,
) -> Result<Vec<u8>, String> {
    let attribute = mesh
        .attribute_by_unique_id(id)
        .ok_or_else(|| format!("the stream has no attribute {id} ({semantic})"))?;
    if shape.count != points {
        return Err(format!(
            "{semantic} accessor {accessor} declares {} elements; the stream decodes {points} points",
            shape.count
        ));
    }
    let values = attribute.read_f32s(points, shape.components);
    let size = component_size(shape.component_type).unwrap_or(4);
    let mut bytes = Vec::with_capacity(values.len() * size);
    for value in values {
        push_component(&mut bytes, shape.component_type, value);
    }
    Ok(bytes)
}

/// The stream's faces as the bytes of the indices accessor, which must hold three scalars
/// per face of an index type every point's index fits.
fn index_bytes(
    mesh: &draco_core::Mesh,
    points: usize,
    accessor: usize,
    shape: &AccessorShape,
) -> Result<Vec<u8>, String> {
    let faces = mesh.faces();
    if shape.count != faces.len() * 3 || shape.components != 1 {
        return Err(format!(
            "indices accessor {accessor} declares {} elements; the stream decodes {} faces",
            shape.count,
            faces.len()
        ));
    }
    let largest = match shape.component_type {
        5121 => u8::MAX as u32,
        5123 => u16::MAX as u32,
        5125 => u32::MAX,
        other => {
            return Err(format!(
                "indices accessor {accessor} has componentType {other}"
            ))
        }
    };
    let mut bytes =
        Vec::with_capacity(shape.count * component_size(shape.component_type).unwrap_or(4));
    for index in faces.iter().flatten().map(|point| point.0) {
        if index > largest || index as usize >= points {
            return Err(format!(
                "the stream's face index {index} does not fit indices accessor {accessor} \
                 ({points} points)"
            ));
        }
        push_component(&mut bytes, shape.component_type, index as f32);
        if shape.component_type == 5125 {
            // f32 is exact only below 2²⁴: write a 32-bit index as itself.
            let end = bytes.len();
            bytes[end - 4..].copy_from_slice(&index.to_le_bytes());
        }
    }
    Ok(bytes)
}

/// One Draco triangle-mesh stream decoded, within the decoder's default limits (far above any
/// mesh an atlas can hold; they stop a header that claims absurd counts).
fn decode_stream(stream: &[u8]) -> Result<draco_core::Mesh, String> {
    let mut buffer =
        draco_core::DecoderBuffer::new(stream).with_limits(draco_core::DecodeLimits::default());
    let mut mesh = draco_core::Mesh::new();
    draco_core::MeshDecoder::new()
        .decode(&mut buffer, &mut mesh)
        .map_err(|e| {
            format!(
                "its Draco stream ({} bytes) does not decode: {e}",
                stream.len()
            )
        })?;
    Ok(mesh)
}

/// The decoded accessors packed into one new buffer: its bytes, and each accessor's view of
/// it as (accessor, byte offset, byte length), 4-byte aligned.
pub(super) struct DecodedBuffer {
    data: Vec<u8>,
    views: Vec<(usize, usize, usize)>,
}

impl DecodedBuffer {
    /// Packs `decoded` in accessor order; `None` if nothing was decoded.
    pub(super) fn pack(decoded: DecodedAccessors) -> Option<Self> {
        if decoded.is_empty() {
            return None;
        }
        let mut ordered: Vec<_> = decoded.into_iter().collect();
        ordered.sort_by_key(|(accessor, _)| *accessor);
        let (mut data, mut views) = (Vec::new(), Vec::new());
        for (accessor, bytes) in ordered {
            data.resize(data.len().next_multiple_of(4), 0);
            views.push((accessor, data.len(), bytes.len()));
            data.extend_from_slice(&bytes);
        }
        data.resize(data.len().max(1), 0);
        Some(Self { data, views })
    }

    /// Appends the buffer and its views to the glTF JSON `root` and points each accessor at
    /// its view. Applied to the parser's JSON and to the file's own (kept for `relight
    /// unwrap`), which list the same buffers and views, so both get the same indices.
    pub(super) fn attach_to(&self, root: &mut Value) -> Result<(), String> {
        let Some(object) = root.as_object_mut() else {
            return Err("the glTF JSON is not an object".into());
        };
        let mut list = |name: &str| match object
            .entry(name)
            .or_insert_with(|| Value::Array(Vec::new()))
        {
            Value::Array(items) => Ok(items.len()),
            _ => Err(format!("'{name}' is not a list")),
        };
        let buffer_index = list("buffers")?;
        let first_view = list("bufferViews")?;
        let push = |root: &mut Value, name: &str, item: Value| {
            if let Some(items) = root.get_mut(name).and_then(Value::as_array_mut) {
                items.push(item);
            }
        };
        push(
            root,
            "buffers",
            serde_json::json!({"byteLength": self.data.len()}),
        );
        for (k, &(accessor, offset, length)) in self.views.iter().enumerate() {
            push(
                root,
                "bufferViews",
                serde_json::json!({"buffer": buffer_index, "byteOffset": offset, "byteLength": length}),
            );
            let entry = root
                .get_mut("accessors")
                .and_then(|a| a.get_mut(accessor))
                .and_then(Value::as_object_mut)
                .ok_or_else(|| format!("accessor {accessor} does not exist"))?;
            entry.insert("bufferView".into(), (first_view + k).into());
            entry.remove("byteOffset");
        }
        Ok(())
    }

    /// The buffer's bytes, for the loader's list of buffers (after the file's own).
    pub(super) fn into_data(self) -> Vec<u8> {
        self.data
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    fn root_with_stream(stream_length: usize) -> Value {
        json!({
            "buffers": [{"byteLength": stream_length}],
            "bufferViews": [{"buffer": 0, "byteLength": stream_length}],
            "accessors": [
                {"count": 3, "componentType": 5125, "type": "SCALAR"},
                {"count": 3, "componentType": 5126, "type": "VEC3"}
            ],
            "meshes": [{"name": "squashed", "primitives": [{
                "attributes": {"POSITION": 1}, "indices": 0,
                "extensions": {"KHR_draco_mesh_compression": {
                    "bufferView": 0, "attributes": {"POSITION": 0}}}}]}]
        })
    }

    #[test]
    fn a_stream_that_is_not_draco_is_an_error_naming_the_mesh() {
        let root = root_with_stream(16);
        let error = decode_primitives(Path::new("x.glb"), Some(&root), &[vec![7; 16]])
            .expect_err("garbage");
        let text = error.to_string();
        assert!(
            text.contains("squashed") && text.contains("does not decode"),
            "{text}"
        );
    }

    #[test]
    fn a_view_past_its_buffer_is_refused_before_decoding() {
        let root = root_with_stream(64);
        let error =
            decode_primitives(Path::new("x.glb"), Some(&root), &[vec![0; 16]]).expect_err("short");
        assert!(error.to_string().contains("not inside buffer 0"), "{error}");
    }

    #[test]
    fn a_draco_round_trip_gives_the_accessors_the_encoded_triangle() {
        use draco_core::{
            DataType, EncoderBuffer, EncoderOptions, GeometryAttributeType, MeshEncoder,
            PointAttribute,
        };
        let positions = [[0.0f32, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 2.0, 0.0]];
        let mut mesh = draco_core::Mesh::new();
        let mut attribute = PointAttribute::new();
        attribute.init(
            GeometryAttributeType::Position,
            3,
            DataType::Float32,
            false,
            3,
        );
        for (i, value) in positions.iter().flatten().enumerate() {
            attribute.buffer_mut().write(i * 4, &value.to_le_bytes());
        }
        let attribute_id = mesh.add_attribute(attribute);
        let id = mesh.attribute(attribute_id).unique_id();
        mesh.set_num_faces(1);
        mesh.set_face(
            draco_core::FaceIndex(0),
            [0u32.into(), 1u32.into(), 2u32.into()],
        );
        let mut encoder = MeshEncoder::new();
        encoder.set_mesh(mesh);
        let mut out = EncoderBuffer::new();
        encoder
            .encode(&EncoderOptions::new(), &mut out)
            .expect("encodes");
        let stream = out.data().to_vec();
        let mut root = root_with_stream(stream.len());
        root["meshes"][0]["primitives"][0]["extensions"]["KHR_draco_mesh_compression"]
            ["attributes"]["POSITION"] = json!(id);
        let decoded =
            decode_primitives(Path::new("x.glb"), Some(&root), &[stream]).expect("decodes");
        let indices: Vec<u32> = decoded[&0]
            .chunks(4)
            .map(|b| u32::from_le_bytes([b[0], b[1], b[2], b[3]]))
            .collect();
        let floats: Vec<f32> = decoded[&1]
            .chunks(4)
            .map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]]))
            .collect();
        // Corners in face order give back the triangle, whatever order the points came in.
        let corners: Vec<[f32; 3]> = indices
            .iter()
            .map(|&i| {
                let i = i as usize * 3;
                [floats[i], floats[i + 1], floats[i + 2]]
            })
            .collect();
        let mut sorted = corners.clone();
        sorted.sort_by(|a, b| a.partial_cmp(b).expect("finite"));
        let mut expected = positions.to_vec();
        expected.sort_by(|a, b| a.partial_cmp(b).expect("finite"));
        assert_eq!(sorted, expected);
    }
}

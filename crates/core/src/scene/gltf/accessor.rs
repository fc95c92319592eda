//! Accessor data read by hand, every range checked before a byte is touched: the accessor's
//! type and component type against what its attribute may use (`encoding_for`), its
//! byteOffset, byteStride and count against its buffer view, the view against its buffer,
//! and sparse substitutions (indices strictly increasing and in range). The `gltf` crate's
//! own reader trusts all of these and panics (or overflows) on a file that lies, so it is
//! not used.

use gltf::accessor::{DataType, Dimensions};

/// Largest element count of an accessor without a buffer view (a sparse accessor over zeros):
/// no byte range bounds what it allocates. 2^20 elements is far beyond what such an accessor
/// is used for.
const MAX_UNBACKED_COUNT: usize = 1 << 20;

/// A vertex attribute the loader reads, and what glTF calls it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) enum Attribute {
    Position,
    Normal,
    TexCoord(u32),
    /// COLOR_0: RGB (`alpha` false, VEC3) or RGBA (VEC4).
    Colour {
        alpha: bool,
    },
    /// EXT_mesh_gpu_instancing's per-instance attributes.
    Translation,
    Rotation,
    Scale,
}

impl Attribute {
    pub(super) fn name(self) -> String {
        match self {
            Attribute::Position => "POSITION".into(),
            Attribute::Normal => "NORMAL".into(),
            Attribute::TexCoord(set) => format!("TEXCOORD_{set}"),
            Attribute::Colour { .. } => "COLOR_0".into(),
            Attribute::Translation => "TRANSLATION".into(),
            Attribute::Rotation => "ROTATION".into(),
            Attribute::Scale => "SCALE".into(),
        }
    }

    /// The element type the attribute must have.
    fn dimensions(self) -> Dimensions {
        match self {
            Attribute::Position | Attribute::Normal => Dimensions::Vec3,
            Attribute::Translation | Attribute::Scale => Dimensions::Vec3,
            Attribute::TexCoord(_) => Dimensions::Vec2,
            Attribute::Rotation => Dimensions::Vec4,
            Attribute::Colour { alpha: false } => Dimensions::Vec3,
            Attribute::Colour { alpha: true } => Dimensions::Vec4,
        }
    }
}

/// How one stored component becomes an f32.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) struct Encoding {
    data_type: DataType,
    normalized: bool,
}

/// The component encodings `attribute` may use. glTF 2.0 core: POSITION and NORMAL are float,
/// TEXCOORD_n float or normalized unsigned byte / short. With KHR_mesh_quantization
/// (`quantized`): POSITION and TEXCOORD_n also any byte or short, normalized or not, and
/// NORMAL normalized signed byte or short. COLOR_0 is float or normalized unsigned byte /
/// short (quantization adds nothing). EXT_mesh_gpu_instancing: TRANSLATION and SCALE
/// float, ROTATION float (or, quantized, normalized signed byte / short).
/// `Encoding::decode` reads every integer type.
fn encoding_for(
    attribute: Attribute,
    data_type: DataType,
    normalized: bool,
    quantized: bool,
) -> Option<Encoding> {
    let small_integer = matches!(
        data_type,
        DataType::I8 | DataType::U8 | DataType::I16 | DataType::U16
    );
    let allowed = match (attribute, data_type) {
        (_, DataType::F32) => true,
        (Attribute::TexCoord(_) | Attribute::Colour { .. }, DataType::U8 | DataType::U16)
            if normalized =>
        {
            true
        }
        (Attribute::Position | Attribute::TexCoord(_), _) => quantized && small_integer,
        (Attribute::Normal | Attribute::Rotation, DataType::I8 | DataType::I16) => {
            quantized && normalized
        }
        _ => false,
    };
    allowed.then_some(Encoding {
        data_type,
        normalized: normalized && data_type != DataType::F32,
    })
}

impl Encoding {
    /// One component from its little-endian bytes (`bytes` is exactly its size). Normalized
    /// integers map to [0,1] (unsigned) or [-1,1] (signed), as the glTF spec says.
    fn decode(self, bytes: &[u8]) -> f32 {
        let mut word = [0u8; 4];
        for (slot, byte) in word.iter_mut().zip(bytes) {
            *slot = *byte;
        }
        let [b0, b1, ..] = word;
        match (self.data_type, self.normalized) {
            (DataType::F32, _) => f32::from_le_bytes(word),
            (DataType::U8, true) => b0 as f32 / 255.0,
            (DataType::U8, false) => b0 as f32,
            (DataType::I8, true) => (b0 as i8 as f32 / 127.0).max(-1.0),
            (DataType::I8, false) => b0 as i8 as f32,
            (DataType::U16, true) => u16::from_le_bytes([b0, b1]) as f32 / 65535.0,
            (DataType::U16, false) => u16::from_le_bytes([b0, b1]) as f32,
            (DataType::I16, true) => (i16::from_le_bytes([b0, b1]) as f32 / 32767.0).max(-1.0),
            (DataType::I16, false) => i16::from_le_bytes([b0, b1]) as f32,
            (DataType::U32, _) => u32::from_le_bytes(word) as f32,
        }
    }
}

/// One component's stored value, integers not normalized (as glTF's `min` / `max` give it).
pub(crate) fn stored_value(bytes: &[u8], data_type: DataType) -> f32 {
    Encoding {
        data_type,
        normalized: false,
    }
    .decode(bytes)
}

/// Reads `accessor` as `attribute`: N floats per element, N = 3 for VEC3 and 2 for VEC2.
/// `quantized`: the file uses KHR_mesh_quantization.
pub(super) fn read_floats<const N: usize>(
    accessor: &gltf::Accessor,
    attribute: Attribute,
    buffers: &[Vec<u8>],
    quantized: bool,
) -> Result<Vec<[f32; N]>, String> {
    let dimensions = accessor.dimensions();
    let data_type = accessor.data_type();
    let encoding = encoding_for(attribute, data_type, accessor.normalized(), quantized)
        .filter(|_| dimensions == attribute.dimensions() && dimensions.multiplicity() == N)
        .ok_or_else(|| {
            format!(
                "is {dimensions:?} of {}{data_type:?}, which {} cannot be read as (supported: {:?} \
                 of F32{})",
                if accessor.normalized() {
                    "normalized "
                } else {
                    ""
                },
                attribute.name(),
                attribute.dimensions(),
                match (attribute, quantized) {
                    (Attribute::TexCoord(_), false) => {
                        ", or of normalized U8 / U16; other integers need KHR_mesh_quantization"
                    }
                    (Attribute::Position, false) => {
                        "; integers need KHR_mesh_quantization"
                    }
                    (Attribute::Normal, false) => {
                        "; normalized I8 / I16 need KHR_mesh_quantization"
                    }
                    (Attribute::Normal | Attribute::Rotation, true) => {
                        ", or of normalized I8 / I16"
                    }
                    (Attribute::Rotation, false) => {
                        "; normalized I8 / I16 need KHR_mesh_quantization"
                    }
                    (Attribute::Translation | Attribute::Scale, _) => "",
                    (Attribute::Colour { .. }, _) => ", or of normalized U8 / U16",
                    (_, true) => ", or of I8 / U8 / I16 / U16, normalized or not",
                }
            )
        })?;
    let size = data_type.size();
    read_elements(accessor, buffers, size * N, [0.0; N], |bytes| {
        std::array::from_fn(|i| encoding.decode(bytes.get(i * size..(i + 1) * size).unwrap_or(&[])))
    })
}

/// Checks that every element of `accessor` lies inside its buffer view and buffer (and its
/// sparse parts in theirs), whatever its type: the file is readable even where the values
/// are not used.
pub(super) fn check_in_buffer(
    accessor: &gltf::Accessor,
    buffers: &[Vec<u8>],
) -> Result<(), String> {
    let element_size = accessor.data_type().size() * accessor.dimensions().multiplicity();
    read_elements(accessor, buffers, element_size, (), |_| ()).map(|_| ())
}

/// Reads an index accessor: SCALAR unsigned byte, short or int.
pub(super) fn read_indices(
    accessor: &gltf::Accessor,
    buffers: &[Vec<u8>],
) -> Result<Vec<u32>, String> {
    let dimensions = accessor.dimensions();
    let data_type = accessor.data_type();
    if dimensions != Dimensions::Scalar
        || !matches!(data_type, DataType::U8 | DataType::U16 | DataType::U32)
    {
        return Err(format!(
            "is {dimensions:?} of {data_type:?}; indices must be Scalar of U8, U16 or U32"
        ));
    }
    let encoding = Encoding {
        data_type,
        normalized: false,
    };
    read_elements(accessor, buffers, data_type.size(), 0, |bytes| {
        encoding.decode(bytes) as u32
    })
}

/// An accessor's elements as stored: `bytes` holds `count` elements of `element_size` bytes,
/// tightly packed, whatever their type.
pub(crate) struct ElementBytes {
    pub bytes: Vec<u8>,
    pub element_size: usize,
}

/// The size of one element as a buffer stores it: components × component size, except that
/// matrix columns of 1- and 2-byte components are padded to 4 bytes (glTF 2.0 §3.6.2.4).
pub(crate) fn element_size(dimensions: Dimensions, data_type: DataType) -> usize {
    let component = data_type.size();
    let column = |rows: usize| (rows * component).next_multiple_of(4);
    match dimensions {
        Dimensions::Mat2 => 2 * column(2),
        Dimensions::Mat3 => 3 * column(3),
        Dimensions::Mat4 => 4 * column(4),
        other => other.multiplicity() * component,
    }
}

/// Every element of `accessor` as its bytes, with every range checked as for any attribute
/// and sparse substitutions applied (a sparse accessor comes out dense).
pub(crate) fn read_element_bytes(
    accessor: &gltf::Accessor,
    buffers: &[Vec<u8>],
) -> Result<ElementBytes, String> {
    /// Elements read into fixed arrays of `N` ≥ `size` bytes, then packed.
    fn packed<const N: usize>(
        accessor: &gltf::Accessor,
        buffers: &[Vec<u8>],
        size: usize,
    ) -> Result<Vec<u8>, String> {
        let elements = read_elements(accessor, buffers, size, [0u8; N], |bytes| {
            let mut element = [0u8; N];
            element[..bytes.len()].copy_from_slice(bytes);
            element
        })?;
        Ok(elements.iter().flat_map(|e| &e[..size]).copied().collect())
    }
    let size = element_size(accessor.dimensions(), accessor.data_type());
    let bytes = match size {
        0..=4 => packed::<4>(accessor, buffers, size),
        5..=8 => packed::<8>(accessor, buffers, size),
        9..=16 => packed::<16>(accessor, buffers, size),
        _ => packed::<64>(accessor, buffers, size),
    }?;
    Ok(ElementBytes {
        bytes,
        element_size: size,
    })
}

/// The bytes of a buffer view, checked to lie inside its buffer's declared length.
fn view_bytes<'b>(view: &gltf::buffer::View, buffers: &'b [Vec<u8>]) -> Result<&'b [u8], String> {
    let buffer = view.buffer();
    let (offset, length) = (view.offset(), view.length());
    let declared = buffer.length();
    let data = buffers
        .get(buffer.index())
        .ok_or_else(|| format!("buffer {} was not loaded", buffer.index()))?;
    offset
        .checked_add(length)
        .filter(|&end| end <= declared)
        .and_then(|end| data.get(offset..end))
        .ok_or_else(|| {
            format!(
                "buffer view {} (byteOffset {offset}, byteLength {length}) runs past buffer {} \
                 ({declared} bytes)",
                view.index(),
                buffer.index()
            )
        })
}

/// `count` elements of `element_size` bytes, `stride` apart from `offset`, inside `bytes`:
/// the end of the last one, if it is in range.
fn span_end(offset: usize, stride: usize, count: usize, element_size: usize) -> Option<usize> {
    stride
        .checked_mul(count.checked_sub(1)?)?
        .checked_add(offset)?
        .checked_add(element_size)
}

/// Every element of `accessor` (`element_size` bytes each) through `decode`, its sparse
/// substitutions applied.
fn read_elements<T: Copy>(
    accessor: &gltf::Accessor,
    buffers: &[Vec<u8>],
    element_size: usize,
    zero: T,
    decode: impl Fn(&[u8]) -> T,
) -> Result<Vec<T>, String> {
    let count = accessor.count();
    if count == 0 {
        return Err("has count 0; glTF requires at least 1".into());
    }
    let mut values = match accessor.view() {
        Some(view) => {
            let bytes = view_bytes(&view, buffers)?;
            let stride = view.stride().unwrap_or(element_size);
            if stride < element_size {
                return Err(format!(
                    "buffer view {} has byteStride {stride}, less than the {element_size}-byte \
                     element",
                    view.index()
                ));
            }
            let offset = accessor.offset();
            let end = span_end(offset, stride, count, element_size);
            if end.is_none_or(|end| end > bytes.len()) {
                return Err(format!(
                    "byteOffset {offset} + byteStride {stride} × (count {count} − 1) + \
                     {element_size} bytes runs past buffer view {} ({} bytes)",
                    view.index(),
                    bytes.len()
                ));
            }
            let mut values = Vec::with_capacity(count);
            for i in 0..count {
                let start = offset + i * stride;
                let element = bytes
                    .get(start..start + element_size)
                    .ok_or("element out of range")?;
                values.push(decode(element));
            }
            values
        }
        None if accessor.sparse().is_none() => {
            return Err("has neither a bufferView nor sparse values".into())
        }
        None if count > MAX_UNBACKED_COUNT => {
            return Err(format!(
                "has count {count} without a bufferView; at most {MAX_UNBACKED_COUNT} are read"
            ))
        }
        None => vec![zero; count],
    };
    if let Some(sparse) = accessor.sparse() {
        substitute_sparse(&sparse, buffers, element_size, &decode, &mut values)
            .map_err(|reason| format!("sparse: {reason}"))?;
    }
    Ok(values)
}

/// Applies a sparse accessor's (index, value) pairs to `values`.
fn substitute_sparse<T>(
    sparse: &gltf::accessor::sparse::Sparse,
    buffers: &[Vec<u8>],
    element_size: usize,
    decode: &impl Fn(&[u8]) -> T,
    values: &mut [T],
) -> Result<(), String> {
    let n = sparse.count();
    if n == 0 || n > values.len() {
        return Err(format!(
            "count {n} must be between 1 and the accessor's count {}",
            values.len()
        ));
    }
    let (indices, substitutes) = (sparse.indices(), sparse.values());
    let index_size = indices.index_type().size();
    let index_bytes = packed_range(&indices.view(), indices.offset(), n, index_size, buffers)
        .map_err(|reason| format!("indices: {reason}"))?;
    let value_bytes = packed_range(
        &substitutes.view(),
        substitutes.offset(),
        n,
        element_size,
        buffers,
    )
    .map_err(|reason| format!("values: {reason}"))?;
    let count = values.len();
    let mut previous: Option<usize> = None;
    for (index, value) in index_bytes
        .chunks_exact(index_size)
        .zip(value_bytes.chunks_exact(element_size))
    {
        let mut word = [0u8; 4];
        for (slot, byte) in word.iter_mut().zip(index) {
            *slot = *byte;
        }
        let target = u32::from_le_bytes(word) as usize;
        if previous.is_some_and(|p| target <= p) {
            return Err(format!("index {target} does not increase strictly"));
        }
        let slot = values
            .get_mut(target)
            .ok_or_else(|| format!("index {target} is out of range for count {count}"))?;
        *slot = decode(value);
        previous = Some(target);
    }
    Ok(())
}

/// `n` tightly packed elements of `size` bytes at `offset` in a sparse indices or values view.
fn packed_range<'b>(
    view: &gltf::buffer::View,
    offset: usize,
    n: usize,
    size: usize,
    buffers: &'b [Vec<u8>],
) -> Result<&'b [u8], String> {
    if view.stride().is_some() {
        return Err(format!(
            "buffer view {} has a byteStride, which sparse data must not",
            view.index()
        ));
    }
    let bytes = view_bytes(view, buffers)?;
    n.checked_mul(size)
        .and_then(|length| offset.checked_add(length))
        .and_then(|end| bytes.get(offset..end))
        .ok_or_else(|| {
            format!(
                "byteOffset {offset} + {n} × {size} bytes runs past buffer view {} ({} bytes)",
                view.index(),
                bytes.len()
            )
        })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn core_encodings_are_accepted_and_others_are_not() {
        let core = |a, t, n| encoding_for(a, t, n, false).is_some();
        assert!(core(Attribute::Position, DataType::F32, false));
        assert!(!core(Attribute::Position, DataType::U16, false));
        assert!(!core(Attribute::Position, DataType::I16, true));
        assert!(!core(Attribute::Normal, DataType::I8, true));
        assert!(core(Attribute::TexCoord(1), DataType::U16, true));
        assert!(!core(Attribute::TexCoord(1), DataType::U16, false));
        assert!(!core(Attribute::TexCoord(1), DataType::U32, true));
    }

    #[test]
    fn quantized_encodings_are_those_khr_mesh_quantization_lists() {
        let q = |a, t, n| encoding_for(a, t, n, true).is_some();
        for t in [DataType::I8, DataType::U8, DataType::I16, DataType::U16] {
            for n in [false, true] {
                assert!(q(Attribute::Position, t, n), "{t:?} {n}");
                assert!(q(Attribute::TexCoord(1), t, n), "{t:?} {n}");
            }
        }
        assert!(q(Attribute::Normal, DataType::I8, true));
        assert!(q(Attribute::Normal, DataType::I16, true));
        assert!(!q(Attribute::Normal, DataType::I16, false));
        assert!(!q(Attribute::Normal, DataType::U8, true));
        assert!(!q(Attribute::Position, DataType::U32, false));
    }

    #[test]
    fn normalized_integers_decode_as_the_spec_says() {
        let e = |data_type, normalized| Encoding {
            data_type,
            normalized,
        };
        assert_eq!(e(DataType::U8, true).decode(&[255]), 1.0);
        assert_eq!(e(DataType::I8, true).decode(&[0x80]), -1.0);
        assert_eq!(e(DataType::U16, true).decode(&[0xff, 0xff]), 1.0);
        assert_eq!(e(DataType::I16, false).decode(&[0xfe, 0xff]), -2.0);
        assert_eq!(e(DataType::F32, false).decode(&1.5f32.to_le_bytes()), 1.5);
        // Signed normalized: max(c / 127, −1), so −128 and −127 both give −1.
        assert_eq!(e(DataType::I8, true).decode(&[0x81]), -1.0);
        assert_eq!(e(DataType::I8, true).decode(&[127]), 1.0);
        assert_eq!(e(DataType::I16, true).decode(&[0x00, 0x80]), -1.0);
        assert_eq!(e(DataType::U8, false).decode(&[200]), 200.0);
    }

    #[test]
    fn matrix_columns_of_small_components_are_padded_to_four_bytes() {
        assert_eq!(element_size(Dimensions::Vec3, DataType::F32), 12);
        assert_eq!(element_size(Dimensions::Vec3, DataType::U8), 3);
        assert_eq!(element_size(Dimensions::Mat2, DataType::U8), 8);
        assert_eq!(element_size(Dimensions::Mat3, DataType::I16), 24);
        assert_eq!(element_size(Dimensions::Mat4, DataType::F32), 64);
    }

    #[test]
    fn spans_that_overflow_are_none() {
        assert_eq!(span_end(4, 12, 2, 12), Some(28));
        assert_eq!(span_end(0, 12, 0, 12), None);
        assert_eq!(span_end(usize::MAX, 12, 1, 12), None);
        assert_eq!(span_end(0, usize::MAX, 3, 12), None);
    }
}

//! A mesh primitive's vertex data read and checked: POSITION, NORMAL, TEXCOORD_1 (the
//! light-map UV, in [0,1]) and the indices, through `accessor` with every range checked;
//! triangle strips and fans turned into triangle lists (strips alternate their winding as
//! the spec says).

use glam::{Vec2, Vec3, Vec4};
use gltf::mesh::Mode;

use super::accessor::{self, Attribute};
use crate::scene::SceneError;

/// How far outside [0,1] a TEXCOORD_1 value may stray (float noise from exporters).
const UV_TOLERANCE: f32 = 1e-4;

/// One triangle primitive's vertex data in object space, checked.
pub(super) struct Primitive {
    pub(super) positions: Vec<Vec3>,
    pub(super) normals: Option<Vec<Vec3>>,
    pub(super) uvs: Vec<Vec2>,
    /// Whether the primitive has TEXCOORD_1 (else `uvs` are zero).
    pub(super) has_uv: bool,
    /// Under `--uv auto`: why the file's TEXCOORD_1 would not do as a light-map UV, if it
    /// would not (it is not used; `uvs` are zero).
    pub(super) ignored_uv: Option<String>,
    pub(super) indices: Vec<u32>,
    /// For an alpha-tested, textured or vertex-coloured primitive: its material's index in
    /// `Scene::materials` and, per vertex, the texture coordinates its texture reads.
    pub(super) alpha: Option<(u32, Vec<Vec2>)>,
    /// COLOR_0 (linear RGBA; alpha 1 for VEC3), unless absent or white everywhere.
    pub(super) colours: Option<Vec<Vec4>>,
    /// Its index in the glTF mesh's `primitives`.
    pub(super) index: u32,
}

/// A primitive's vertex order as a triangle list: unchanged for TRIANGLES; for
/// TRIANGLE_STRIP triangle i is (i, i+1+i%2, i+2−i%2), so every triangle keeps the strip's
/// front face; for TRIANGLE_FAN (i+1, i+2, 0). Strip and fan triangles that repeat a vertex
/// (the degenerate joins strips are stitched with) are dropped.
pub(super) fn triangle_list(mode: Mode, indices: &[u32]) -> Vec<u32> {
    let n = indices.len();
    let corners: Vec<[u32; 3]> = match mode {
        Mode::TriangleStrip => (0..n.saturating_sub(2))
            .map(|i| {
                let odd = i % 2;
                [indices[i], indices[i + 1 + odd], indices[i + 2 - odd]]
            })
            .collect(),
        Mode::TriangleFan => (1..n.saturating_sub(1))
            .map(|i| [indices[i], indices[i + 1], indices[0]])
            .collect(),
        _ => return indices.to_vec(),
    };
    corners
        .into_iter()
        .filter(|[a, b, c]| a != b && b != c && a != c)
        .flatten()
        .collect()
}

/// A primitive's POSITION must name an accessor that exists: the glTF parser's own validation
/// indexes the accessors with it unchecked (gltf-json 1.4 `primitive_validate_hook`), so it is
/// checked here first, on the parsed but not yet validated JSON.
pub(super) fn check_position_references(root: &gltf::json::Root) -> Result<(), SceneError> {
    use gltf::json::validation::Checked;
    let positions = Checked::Valid(gltf::json::mesh::Semantic::Positions);
    for (m, mesh) in root.meshes.iter().enumerate() {
        for primitive in &mesh.primitives {
            let Some(index) = primitive.attributes.get(&positions) else {
                continue;
            };
            if index.value() >= root.accessors.len() {
                return Err(SceneError::BadAccessor {
                    mesh: mesh.name.clone().unwrap_or_else(|| format!("mesh{m}")),
                    attribute: "POSITION".into(),
                    accessor: index.value(),
                    reason: format!(
                        "does not exist; the file has {} accessors",
                        root.accessors.len()
                    ),
                });
            }
        }
    }
    Ok(())
}

/// Reads a triangle primitive's vertex data (through `accessor`, every range checked) and
/// refuses what the baker cannot use: no POSITION, accessors of the wrong type,
/// mismatched lengths, indices out of range, UVs outside [0,1], positions that are not finite.
/// Without `file_uv` (`--uv auto`) TEXCOORD_1 is not a light-map UV: only its bytes must lie
/// in its buffer; what would refuse it as one becomes `ignored_uv`.
pub(super) fn read_primitive(
    name: &str,
    primitive: &gltf::Primitive,
    buffers: &[Vec<u8>],
    quantized: bool,
    file_uv: bool,
) -> Result<Primitive, SceneError> {
    let source = Source {
        name,
        primitive,
        buffers,
        quantized,
    };
    let positions = source.read3(
        Attribute::Position,
        source
            .attribute(Attribute::Position)
            .ok_or_else(|| source.bad_mesh("a primitive has no POSITION".into()))?,
    )?;
    // Without TEXCOORD_1 the UVs are zero until `scene::unwrap` makes some (`has_uv` false).
    let uv_accessor = source.attribute(Attribute::TexCoord(1));
    let has_uv = uv_accessor.is_some();
    let (uvs, ignored_uv) = source.light_map_uvs(uv_accessor, positions.len(), file_uv)?;
    let normals = match source.attribute(Attribute::Normal) {
        Some(accessor) => Some(source.read3(Attribute::Normal, accessor)?),
        None => None,
    };
    let colours = source.colours(positions.len())?;
    let indices: Vec<u32> = match primitive.indices() {
        Some(accessor) => accessor::read_indices(&accessor, buffers)
            .map_err(source.bad_accessor("indices".into(), &accessor))?,
        None => (0..positions.len() as u32).collect(),
    };
    source.check_vertices(&positions, normals.as_deref(), &indices)?;
    Ok(Primitive {
        positions,
        normals,
        uvs,
        has_uv,
        ignored_uv,
        indices,
        alpha: None,
        colours,
        index: primitive.index() as u32,
    })
}

/// What `read_primitive` reads: the primitive of mesh `name`, from `buffers`, with
/// KHR_mesh_quantization or not.
struct Source<'s, 'g> {
    name: &'s str,
    primitive: &'s gltf::Primitive<'g>,
    buffers: &'s [Vec<u8>],
    quantized: bool,
}

impl<'s, 'g> Source<'s, 'g> {
    /// The mesh refused for `reason`.
    fn bad_mesh(&self, reason: String) -> SceneError {
        SceneError::BadMesh {
            mesh: self.name.into(),
            reason,
        }
    }

    /// How an error reading `accessor` as `attribute` becomes the mesh's refusal.
    fn bad_accessor(
        &self,
        attribute: String,
        accessor: &gltf::Accessor,
    ) -> impl FnOnce(String) -> SceneError + 's {
        let name = self.name;
        let index = accessor.index();
        move |reason: String| SceneError::BadAccessor {
            mesh: name.into(),
            attribute,
            accessor: index,
            reason,
        }
    }

    /// The primitive's accessor for `attribute`, if it has one.
    fn attribute(&self, attribute: Attribute) -> Option<gltf::Accessor<'g>> {
        let semantic = match attribute {
            Attribute::Position => gltf::Semantic::Positions,
            Attribute::Normal => gltf::Semantic::Normals,
            Attribute::TexCoord(set) => gltf::Semantic::TexCoords(set),
            Attribute::Colour { .. } => gltf::Semantic::Colors(0),
            // Node attributes (EXT_mesh_gpu_instancing), never a primitive's.
            Attribute::Translation | Attribute::Rotation | Attribute::Scale => return None,
        };
        self.primitive.get(&semantic)
    }

    /// `accessor` read as `which`, three components per element.
    fn read3(&self, which: Attribute, accessor: gltf::Accessor) -> Result<Vec<Vec3>, SceneError> {
        accessor::read_floats::<3>(&accessor, which, self.buffers, self.quantized)
            .map(|v| v.into_iter().map(Vec3::from).collect::<Vec<_>>())
            .map_err(self.bad_accessor(which.name(), &accessor))
    }

    /// The light-map UVs from TEXCOORD_1 (`uv_accessor`) where `file_uv`, else zero; without
    /// `file_uv` TEXCOORD_1's bytes must still lie in its buffer, and why it would be refused
    /// as a light-map UV is returned.
    fn light_map_uvs(
        &self,
        uv_accessor: Option<gltf::Accessor>,
        positions: usize,
        file_uv: bool,
    ) -> Result<(Vec<Vec2>, Option<String>), SceneError> {
        let (name, buffers, quantized) = (self.name, self.buffers, self.quantized);
        let mut ignored_uv = None;
        let uvs: Vec<Vec2> = match uv_accessor {
            Some(uv_accessor) if file_uv => {
                read_light_map_uvs(name, &uv_accessor, positions, buffers, quantized)?
            }
            Some(uv_accessor) => {
                accessor::check_in_buffer(&uv_accessor, buffers)
                    .map_err(self.bad_accessor(Attribute::TexCoord(1).name(), &uv_accessor))?;
                let read = read_light_map_uvs(name, &uv_accessor, positions, buffers, quantized);
                ignored_uv = read.err().map(|refusal| refusal.to_string());
                vec![Vec2::ZERO; positions]
            }
            None => vec![Vec2::ZERO; positions],
        };
        Ok((uvs, ignored_uv))
    }

    /// COLOR_0 as linear RGBA (alpha 1 for VEC3), one per position, finite and not negative;
    /// `None` if absent or white everywhere.
    fn colours(&self, positions: usize) -> Result<Option<Vec<Vec4>>, SceneError> {
        let (buffers, quantized) = (self.buffers, self.quantized);
        let Some(accessor) = self.attribute(Attribute::Colour { alpha: false }) else {
            return Ok(None);
        };
        let which = Attribute::Colour {
            alpha: accessor.dimensions() == gltf::accessor::Dimensions::Vec4,
        };
        let colours: Vec<Vec4> = match which {
            Attribute::Colour { alpha: true } => {
                accessor::read_floats::<4>(&accessor, which, buffers, quantized)
                    .map(|v| v.into_iter().map(Vec4::from).collect())
            }
            _ => accessor::read_floats::<3>(&accessor, which, buffers, quantized)
                .map(|v| v.into_iter().map(|c| Vec3::from(c).extend(1.0)).collect()),
        }
        .map_err(self.bad_accessor(which.name(), &accessor))?;
        if colours.len() != positions {
            return Err(self.bad_mesh(format!(
                "COLOR_0 has {} entries for {} positions",
                colours.len(),
                positions
            )));
        }
        if colours
            .iter()
            .any(|c| !c.is_finite() || c.min_element() < 0.0)
        {
            return Err(self.bad_mesh("COLOR_0 holds a negative, NaN or infinite component".into()));
        }
        // Colours above 1 are kept: COLOR_0 multiplies the base colour as it stands.
        Ok(colours.iter().any(|c| *c != Vec4::ONE).then_some(colours))
    }

    /// Refuses NORMAL of another length than POSITION, indices out of range and positions
    /// that are not finite.
    fn check_vertices(
        &self,
        positions: &[Vec3],
        normals: Option<&[Vec3]>,
        indices: &[u32],
    ) -> Result<(), SceneError> {
        if let Some(normals) = normals {
            if normals.len() != positions.len() {
                return Err(self.bad_mesh(format!(
                    "NORMAL has {} entries for {} positions",
                    normals.len(),
                    positions.len()
                )));
            }
        }
        if let Some(bad) = indices.iter().find(|&&i| i as usize >= positions.len()) {
            return Err(self.bad_mesh(format!(
                "index {bad} is out of range for {} vertices",
                positions.len()
            )));
        }
        if positions.iter().any(|p| !p.is_finite()) {
            return Err(self.bad_mesh("POSITION holds NaN or infinity".into()));
        }
        Ok(())
    }
}

/// TEXCOORD_1 read as the light-map UV: VEC2 of a readable encoding, one per position, in
/// [0,1].
fn read_light_map_uvs(
    name: &str,
    uv_accessor: &gltf::Accessor,
    positions: usize,
    buffers: &[Vec<u8>],
    quantized: bool,
) -> Result<Vec<Vec2>, SceneError> {
    let which = Attribute::TexCoord(1);
    let uvs: Vec<Vec2> = accessor::read_floats::<2>(uv_accessor, which, buffers, quantized)
        .map_err(|reason| SceneError::BadAccessor {
            mesh: name.into(),
            attribute: which.name(),
            accessor: uv_accessor.index(),
            reason,
        })?
        .into_iter()
        .map(Vec2::from)
        .collect();
    if uvs.len() != positions {
        return Err(SceneError::BadMesh {
            mesh: name.into(),
            reason: format!(
                "TEXCOORD_1 has {} entries for {positions} positions",
                uvs.len()
            ),
        });
    }
    check_uv_range(name, &uvs)?;
    Ok(uvs)
}

/// TEXCOORD_1 must lie in [0,1] (within `UV_TOLERANCE`) and be finite.
fn check_uv_range(name: &str, uvs: &[Vec2]) -> Result<(), SceneError> {
    let (mut uv_min, uv_max) = uvs.iter().fold(
        (Vec2::splat(f32::INFINITY), Vec2::splat(f32::NEG_INFINITY)),
        |(lo, hi), uv| (lo.min(*uv), hi.max(*uv)),
    );
    // f32::min and max pass over NaN, so the fold alone never sees one: report it as the
    // range's low end.
    if uvs.iter().any(|uv| uv.is_nan()) {
        uv_min = Vec2::NAN;
    }
    if !uvs.is_empty()
        && (uv_min.min_element() < -UV_TOLERANCE
            || uv_max.max_element() > 1.0 + UV_TOLERANCE
            || !uv_min.is_finite()
            || !uv_max.is_finite())
    {
        return Err(SceneError::UvOutOfRange {
            mesh: name.into(),
            min: uv_min.to_array(),
            max: uv_max.to_array(),
        });
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn strips_alternate_and_fans_turn_around_the_first_vertex() {
        assert_eq!(
            triangle_list(Mode::TriangleStrip, &[0, 1, 2, 3, 4]),
            [0, 1, 2, 1, 3, 2, 2, 3, 4]
        );
        // A degenerate join (2, 2) between two strips is dropped.
        assert_eq!(
            triangle_list(Mode::TriangleStrip, &[0, 1, 2, 2, 5]),
            [0, 1, 2]
        );
        assert_eq!(
            triangle_list(Mode::TriangleFan, &[0, 1, 2, 3]),
            [1, 2, 0, 2, 3, 0]
        );
        assert!(triangle_list(Mode::TriangleFan, &[0, 1]).is_empty());
        assert_eq!(triangle_list(Mode::Triangles, &[4, 5, 6]), [4, 5, 6]);
    }
}

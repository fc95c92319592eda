//! Mesh primitives → raw world-space triangles: POSITION, NORMAL and TEXCOORD_1 (the
//! light-map UV) read and checked, transformed by the node's world matrix (mirrored
//! transforms keep their winding), each mesh's albedo and area summed, and emissive meshes
//! registered as area lights. Triangle strips and fans become triangle lists (strips
//! alternate their winding as the spec says); points and lines are skipped, with one note per
//! mesh.

use glam::{Mat3, Mat4, Vec2, Vec3, Vec4};
use gltf::mesh::Mode;

use super::accessor::{self, Attribute};
use super::Loader;
use crate::scene::light::{Light, LightKind};
use crate::scene::{MeshInstance, SceneError, TriangleSurface};

/// Most triangles a scene may have: 2^22 (4.2 M, about 0.5 GiB as raw triangles), one for every
/// four texels of the largest atlas. Meshes may be instanced by many nodes, so a small file could
/// otherwise ask for any number.
pub(super) const MAX_TRIANGLES: usize = 1 << 22;
/// Most vertex elements (POSITION, NORMAL and TEXCOORD_1 entries, and indices) read over every
/// primitive of every mesh instance: 2^25. Bounds the work a small file with a large
/// accessor instanced many times can ask for.
pub(super) const MAX_ELEMENTS_READ: usize = 1 << 25;

/// How far outside [0,1] a TEXCOORD_1 value may stray (float noise from exporters).
const UV_TOLERANCE: f32 = 1e-4;

/// A triangle before the light-map layout is known: UVs are still TEXCOORD_1.
#[derive(Clone)]
pub(super) struct RawTriangle {
    pub positions: [Vec3; 3],
    pub normals: [Vec3; 3],
    pub uv: [Vec2; 3],
    pub mesh: u32,
    pub emission: Vec3,
    pub double_sided: bool,
    pub surface: Option<u32>,
    /// The material's albedo: base colour factor × its texture's mean, linear RGB.
    pub albedo: Vec3,
}

/// One triangle primitive's vertex data in object space, checked.
struct Primitive {
    positions: Vec<Vec3>,
    normals: Option<Vec<Vec3>>,
    uvs: Vec<Vec2>,
    /// Whether the primitive has TEXCOORD_1 (else `uvs` are zero).
    has_uv: bool,
    /// Under `--uv auto`: why the file's TEXCOORD_1 would not do as a light-map UV, if it
    /// would not (it is not used; `uvs` are zero).
    ignored_uv: Option<String>,
    indices: Vec<u32>,
    /// For an alpha-tested, textured or vertex-coloured primitive: its material's index in
    /// `Scene::materials` and, per vertex, the texture coordinates its texture reads.
    alpha: Option<(u32, Vec<Vec2>)>,
    /// COLOR_0 (linear RGBA; alpha 1 for VEC3), unless absent or white everywhere.
    colours: Option<Vec<Vec4>>,
    /// Its index in the glTF mesh's `primitives`.
    index: u32,
}

/// Whether a world transform mirrors (its 3×3 part has determinant < 0): its triangles'
/// corners 1 and 2 are then swapped to keep the front face.
pub(super) fn mirrors(world: &Mat4) -> bool {
    Mat3::from_mat4(*world).determinant() < 0.0
}

/// A mesh's world transform: the matrix, its normal matrix, and whether it mirrors.
struct Placement {
    world: Mat4,
    normal_matrix: Mat3,
    mirrored: bool,
}

/// What one mesh's triangles add up to.
#[derive(Default)]
struct MeshSums {
    albedo: Vec3,
    area: f32,
    emission_triangles: Vec<u32>,
}

impl Loader<'_> {
    pub(super) fn add_mesh(
        &mut self,
        name: &str,
        mesh: &gltf::Mesh,
        world: Mat4,
        object: Option<u32>,
    ) -> Result<(), SceneError> {
        let mesh_index = self.meshes.len() as u32;
        let first_triangle = self.raw_triangles.len() as u32;
        let placement = Placement {
            world,
            normal_matrix: Mat3::from_mat4(world).inverse().transpose(),
            mirrored: mirrors(&world),
        };
        let mut sums = MeshSums::default();
        let buffers = self.buffers;
        let mut skipped: Vec<String> = Vec::new();
        for primitive in mesh.primitives() {
            let mode = primitive.mode();
            if !matches!(
                mode,
                Mode::Triangles | Mode::TriangleStrip | Mode::TriangleFan
            ) {
                let mode = format!("{mode:?}");
                if !skipped.contains(&mode) {
                    skipped.push(mode);
                }
                continue;
            }
            let file_uv = self.file_uv_used();
            let mut data = read_primitive(name, &primitive, buffers, self.quantized, file_uv)?;
            if let Some(reason) = data.ignored_uv.take() {
                self.report.notes.push(format!(
                    "{reason}; not used, its UVs are unwrapped (--uv auto)"
                ));
            }
            if !data.has_uv {
                // Gathered over the whole scene: one error lists every mesh, or
                // `scene::unwrap` makes their UVs (`--uv`).
                let mesh_name = mesh
                    .name()
                    .map(str::to_string)
                    .unwrap_or_else(|| format!("mesh{}", mesh.index()));
                let entry = (mesh_name, name.to_string());
                if !self.missing_uv.contains(&entry) {
                    self.missing_uv.push(entry);
                }
                if !self.unwrap_allowed() {
                    continue;
                }
                if self.unwrap_meshes.last() != Some(&mesh_index) {
                    self.unwrap_meshes.push(mesh_index);
                }
            }
            data.indices = triangle_list(mode, &data.indices);
            self.charge_reading(name, &data)?;
            if self.raw_triangles.len() + data.indices.len() / 3 > MAX_TRIANGLES {
                return Err(SceneError::BadMesh {
                    mesh: name.into(),
                    reason: format!("the scene has more than {MAX_TRIANGLES} triangles"),
                });
            }
            let material = primitive.material();
            let albedo = self.albedo(&material)?;
            data.alpha = match self.surface_material(&material)? {
                Some((id, set)) => Some((id, self.texture_uvs(name, &primitive, set, &data)?)),
                // COLOR_0 varies the base colour of an otherwise plain material: rays need it
                // per triangle too, with no texture to read.
                None if data.colours.is_some() => Some((
                    self.plain_material(&material),
                    vec![Vec2::ZERO; data.positions.len()],
                )),
                None => None,
            };
            let emission = Vec3::from(material.emissive_factor())
                * material.emissive_strength().unwrap_or(1.0);
            if !emission.is_finite() || emission.min_element() < 0.0 {
                return Err(SceneError::BadLight {
                    light: name.into(),
                    reason: format!("emission {emission} is negative or not finite"),
                });
            }
            let template = RawTriangle {
                positions: [Vec3::ZERO; 3],
                normals: [Vec3::ZERO; 3],
                uv: [Vec2::ZERO; 3],
                mesh: mesh_index,
                emission,
                double_sided: material.double_sided(),
                surface: None,
                albedo,
            };
            let world_positions: Vec<Vec3> = data
                .positions
                .iter()
                .map(|p| placement.world.transform_point3(*p))
                .collect();
            if world_positions.iter().any(|p| !p.is_finite()) {
                return Err(SceneError::BadMesh {
                    mesh: name.into(),
                    reason: "its positions in world space (POSITION × the node's world \
                             transform) are not finite"
                        .into(),
                });
            }
            self.push_triangles(
                &data,
                &world_positions,
                &placement,
                template,
                albedo,
                &mut sums,
            );
        }
        if !skipped.is_empty() {
            self.report.notes.push(format!(
                "mesh '{name}': primitives of mode {} are not surfaces and are ignored",
                skipped.join(", ")
            ));
        }
        let triangle_count = self.raw_triangles.len() as u32 - first_triangle;
        let albedo = if sums.area > 0.0 {
            sums.albedo / sums.area
        } else {
            Vec3::splat(0.8)
        };
        self.meshes.push(MeshInstance {
            name: name.to_string(),
            object,
            albedo: albedo.to_array(),
            uv_scale_offset: [1.0, 1.0, 0.0, 0.0],
            area: sums.area,
            first_triangle,
            triangle_count,
        });
        if let Some(object) = object {
            self.objects[object as usize].meshes.push(mesh_index);
        }
        self.add_area_light(name, mesh_index, sums.emission_triangles);
        Ok(())
    }

    /// Counts what reading a primitive read against `MAX_ELEMENTS_READ`. One primitive reads
    /// no more than its buffers hold; this bounds the total over many instances.
    fn charge_reading(&mut self, name: &str, data: &Primitive) -> Result<(), SceneError> {
        let elements = data.positions.len().saturating_mul(3) + data.indices.len();
        self.elements_read = self.elements_read.saturating_add(elements);
        if self.elements_read > MAX_ELEMENTS_READ {
            return Err(SceneError::BadMesh {
                mesh: name.into(),
                reason: format!(
                    "reading it brings the scene past {MAX_ELEMENTS_READ} vertex elements read \
                     (counting every instance of every mesh)"
                ),
            });
        }
        Ok(())
    }

    /// Appends a primitive's triangles in world space (`world_positions`, its normals
    /// transformed here), like `template`.
    fn push_triangles(
        &mut self,
        data: &Primitive,
        world_positions: &[Vec3],
        placement: &Placement,
        template: RawTriangle,
        albedo: Vec3,
        sums: &mut MeshSums,
    ) {
        let world_normals: Option<Vec<Vec3>> = data.normals.as_ref().map(|ns| {
            ns.iter()
                .map(|n| (placement.normal_matrix * *n).normalize_or_zero())
                .collect()
        });
        for corner in data.indices.chunks_exact(3) {
            if let Some(origins) = &mut self.origins {
                origins.triangles.push(super::TriangleOrigin {
                    primitive: data.index,
                    vertices: [corner[0], corner[1], corner[2]],
                });
            }
            let mut order = [corner[0] as usize, corner[1] as usize, corner[2] as usize];
            if placement.mirrored {
                order.swap(1, 2);
            }
            let p = order.map(|i| world_positions[i]);
            let geometric = (p[1] - p[0]).cross(p[2] - p[0]).normalize_or_zero();
            let n = match &world_normals {
                Some(ns) => order.map(|i| {
                    if ns[i] == Vec3::ZERO {
                        geometric
                    } else {
                        ns[i]
                    }
                }),
                None => [geometric; 3],
            };
            let colour = order.map(|i| {
                data.colours
                    .as_ref()
                    .and_then(|colours| colours.get(i).copied())
                    .unwrap_or(Vec4::ONE)
            });
            let surface = data.alpha.as_ref().map(|&(material, ref uvs)| {
                self.surfaces.push(TriangleSurface {
                    material,
                    uv: order.map(|i| uvs.get(i).copied().unwrap_or(Vec2::ZERO)),
                    colour,
                });
                self.surfaces.len() as u32 - 1
            });
            let triangle = RawTriangle {
                positions: p,
                normals: n,
                uv: order.map(|i| data.uvs[i]),
                surface,
                ..template
            };
            let area = 0.5 * (p[1] - p[0]).cross(p[2] - p[0]).length();
            sums.area += area;
            // The mesh's mean albedo: ρ̄ = Σ A_t ρ_material c̄_t / Σ A_t, c̄_t the mean COLOR_0
            // of the triangle's corners.
            let mean_colour = (colour[0] + colour[1] + colour[2]).truncate() / 3.0;
            sums.albedo += albedo * mean_colour * area;
            if triangle.emission.max_element() > 0.0 && area > 0.0 {
                sums.emission_triangles
                    .push(self.raw_triangles.len() as u32);
            }
            self.raw_triangles.push(triangle);
        }
    }

    /// The texture coordinates a primitive's base colour texture reads
    /// (TEXCOORD_`set`), one per vertex. A primitive without them reads the texture at (0, 0)
    /// everywhere, noted.
    fn texture_uvs(
        &mut self,
        name: &str,
        primitive: &gltf::Primitive,
        set: u32,
        data: &Primitive,
    ) -> Result<Vec<Vec2>, SceneError> {
        let Some(accessor) = primitive.get(&gltf::Semantic::TexCoords(set)) else {
            self.report.notes.push(format!(
                "mesh '{name}': its material's base colour texture reads TEXCOORD_{set}, which a \
                 primitive lacks; the texture there is read at texture coordinate (0, 0)"
            ));
            return Ok(vec![Vec2::ZERO; data.positions.len()]);
        };
        let which = Attribute::TexCoord(set);
        let uvs: Vec<Vec2> =
            accessor::read_floats::<2>(&accessor, which, self.buffers, self.quantized)
                .map_err(|reason| SceneError::BadAccessor {
                    mesh: name.into(),
                    attribute: which.name(),
                    accessor: accessor.index(),
                    reason,
                })?
                .into_iter()
                .map(Vec2::from)
                .collect();
        if uvs.len() != data.positions.len() {
            return Err(SceneError::BadMesh {
                mesh: name.into(),
                reason: format!(
                    "TEXCOORD_{set} has {} entries for {} positions",
                    uvs.len(),
                    data.positions.len()
                ),
            });
        }
        Ok(uvs)
    }

    /// An emissive mesh (any triangle with emission and area) is an area light of its name.
    fn add_area_light(&mut self, name: &str, mesh: u32, triangles: Vec<u32>) {
        if triangles.is_empty() {
            return;
        }
        let area = triangles
            .iter()
            .map(|&t| {
                let p = self.raw_triangles[t as usize].positions;
                0.5 * (p[1] - p[0]).cross(p[2] - p[0]).length()
            })
            .sum();
        self.lights.push(Light {
            name: name.to_string(),
            kind: LightKind::Area {
                mesh,
                triangles,
                area,
            },
            emission: [1.0, 1.0, 1.0],
            is_static: false,
        });
    }
}

/// A primitive's vertex order as a triangle list: unchanged for TRIANGLES; for
/// TRIANGLE_STRIP triangle i is (i, i+1+i%2, i+2−i%2), so every triangle keeps the strip's
/// front face; for TRIANGLE_FAN (i+1, i+2, 0). Strip and fan triangles that repeat a vertex
/// (the degenerate joins strips are stitched with) are dropped.
fn triangle_list(mode: Mode, indices: &[u32]) -> Vec<u32> {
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
fn read_primitive(
    name: &str,
    primitive: &gltf::Primitive,
    buffers: &[Vec<u8>],
    quantized: bool,
    file_uv: bool,
) -> Result<Primitive, SceneError> {
    let bad_mesh = |reason: String| SceneError::BadMesh {
        mesh: name.into(),
        reason,
    };
    let bad_accessor = |attribute: String, accessor: &gltf::Accessor| {
        let index = accessor.index();
        move |reason: String| SceneError::BadAccessor {
            mesh: name.into(),
            attribute,
            accessor: index,
            reason,
        }
    };
    let attribute = |attribute: Attribute| -> Option<gltf::Accessor> {
        let semantic = match attribute {
            Attribute::Position => gltf::Semantic::Positions,
            Attribute::Normal => gltf::Semantic::Normals,
            Attribute::TexCoord(set) => gltf::Semantic::TexCoords(set),
            Attribute::Colour { .. } => gltf::Semantic::Colors(0),
            // Node attributes (EXT_mesh_gpu_instancing), never a primitive's.
            Attribute::Translation | Attribute::Rotation | Attribute::Scale => return None,
        };
        primitive.get(&semantic)
    };
    let read3 = |which: Attribute, accessor: gltf::Accessor| {
        accessor::read_floats::<3>(&accessor, which, buffers, quantized)
            .map(|v| v.into_iter().map(Vec3::from).collect::<Vec<_>>())
            .map_err(bad_accessor(which.name(), &accessor))
    };
    let positions = read3(
        Attribute::Position,
        attribute(Attribute::Position)
            .ok_or_else(|| bad_mesh("a primitive has no POSITION".into()))?,
    )?;
    // Without TEXCOORD_1 the UVs are zero until `scene::unwrap` makes some (`has_uv` false).
    let uv_accessor = attribute(Attribute::TexCoord(1));
    let has_uv = uv_accessor.is_some();
    let mut ignored_uv = None;
    let uvs: Vec<Vec2> = match uv_accessor {
        Some(uv_accessor) if file_uv => {
            read_light_map_uvs(name, &uv_accessor, positions.len(), buffers, quantized)?
        }
        Some(uv_accessor) => {
            accessor::check_in_buffer(&uv_accessor, buffers)
                .map_err(bad_accessor(Attribute::TexCoord(1).name(), &uv_accessor))?;
            let read = read_light_map_uvs(name, &uv_accessor, positions.len(), buffers, quantized);
            ignored_uv = read.err().map(|refusal| refusal.to_string());
            vec![Vec2::ZERO; positions.len()]
        }
        None => vec![Vec2::ZERO; positions.len()],
    };
    let normals = match attribute(Attribute::Normal) {
        Some(accessor) => Some(read3(Attribute::Normal, accessor)?),
        None => None,
    };
    let colours = match attribute(Attribute::Colour { alpha: false }) {
        Some(accessor) => {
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
            .map_err(bad_accessor(which.name(), &accessor))?;
            if colours.len() != positions.len() {
                return Err(bad_mesh(format!(
                    "COLOR_0 has {} entries for {} positions",
                    colours.len(),
                    positions.len()
                )));
            }
            if colours
                .iter()
                .any(|c| !c.is_finite() || c.min_element() < 0.0)
            {
                return Err(bad_mesh(
                    "COLOR_0 holds a negative, NaN or infinite component".into(),
                ));
            }
            // Colours above 1 are kept: COLOR_0 multiplies the base colour as it stands.
            colours.iter().any(|c| *c != Vec4::ONE).then_some(colours)
        }
        None => None,
    };
    let indices: Vec<u32> = match primitive.indices() {
        Some(accessor) => accessor::read_indices(&accessor, buffers)
            .map_err(bad_accessor("indices".into(), &accessor))?,
        None => (0..positions.len() as u32).collect(),
    };
    if let Some(normals) = &normals {
        if normals.len() != positions.len() {
            return Err(bad_mesh(format!(
                "NORMAL has {} entries for {} positions",
                normals.len(),
                positions.len()
            )));
        }
    }
    if let Some(bad) = indices.iter().find(|&&i| i as usize >= positions.len()) {
        return Err(bad_mesh(format!(
            "index {bad} is out of range for {} vertices",
            positions.len()
        )));
    }
    if positions.iter().any(|p| !p.is_finite()) {
        return Err(bad_mesh("POSITION holds NaN or infinity".into()));
    }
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

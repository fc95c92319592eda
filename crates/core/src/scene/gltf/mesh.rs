//! Mesh primitives → raw world-space triangles: POSITION, NORMAL and TEXCOORD_1 (the
//! light-map UV) read and checked, transformed by the node's world matrix (mirrored
//! transforms keep their winding), each mesh's albedo and area summed, and emissive meshes
//! registered as area lights. Triangle strips and fans become triangle lists (strips
//! alternate their winding as the spec says); points and lines are skipped, with one note per
//! mesh.

use glam::{Mat3, Mat4, Vec2, Vec3, Vec4};
use gltf::mesh::Mode;

use super::accessor::{self, Attribute};
use super::primitive::{read_primitive, triangle_list, Primitive};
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

/// The mesh instance a primitive belongs to: its node's name, its glTF mesh, its index in
/// `Loader::meshes` and its world transform.
struct Instance<'m> {
    name: &'m str,
    mesh: &'m gltf::Mesh<'m>,
    mesh_index: u32,
    placement: &'m Placement,
}

/// Whether primitives of draw mode `mode` are surfaces (triangles, strips or fans); the
/// other modes are gathered in `skipped`, each once.
fn is_surface(mode: Mode, skipped: &mut Vec<String>) -> bool {
    if !matches!(
        mode,
        Mode::Triangles | Mode::TriangleStrip | Mode::TriangleFan
    ) {
        let mode = format!("{mode:?}");
        if !skipped.contains(&mode) {
            skipped.push(mode);
        }
        return false;
    }
    true
}

/// A material's emission (emissive factor × KHR_materials_emissive_strength), refused if
/// negative or not finite.
fn emission(name: &str, material: &gltf::Material) -> Result<Vec3, SceneError> {
    let emission =
        Vec3::from(material.emissive_factor()) * material.emissive_strength().unwrap_or(1.0);
    if !emission.is_finite() || emission.min_element() < 0.0 {
        return Err(SceneError::BadLight {
            light: name.into(),
            reason: format!("emission {emission} is negative or not finite"),
        });
    }
    Ok(emission)
}

/// A primitive's positions in world space, refused if any is not finite.
fn world_positions(
    name: &str,
    data: &Primitive,
    placement: &Placement,
) -> Result<Vec<Vec3>, SceneError> {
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
    Ok(world_positions)
}

impl Loader<'_> {
    /// Adds one mesh instance (node `name`, glTF `mesh`, placed by `world`, in toggleable
    /// `object`): its triangle primitives' triangles, its mean albedo and area, and its area
    /// light if it emits.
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
        let mut skipped: Vec<String> = Vec::new();
        for primitive in mesh.primitives() {
            let mode = primitive.mode();
            if !is_surface(mode, &mut skipped) {
                continue;
            }
            let instance = Instance {
                name,
                mesh,
                mesh_index,
                placement: &placement,
            };
            self.add_primitive(&instance, &primitive, mode, &mut sums)?;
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

    /// Reads one triangle primitive (of draw mode `mode`) of the mesh instance and appends its
    /// triangles, adding them to `sums`; a primitive without TEXCOORD_1 is only noted where
    /// its mesh may not be unwrapped.
    fn add_primitive(
        &mut self,
        instance: &Instance,
        primitive: &gltf::Primitive,
        mode: Mode,
        sums: &mut MeshSums,
    ) -> Result<(), SceneError> {
        let name = instance.name;
        let file_uv = self.file_uv_used();
        let mut data = read_primitive(name, primitive, self.buffers, self.quantized, file_uv)?;
        if let Some(reason) = data.ignored_uv.take() {
            self.report.notes.push(format!(
                "{reason}; not used, its UVs are unwrapped (--uv auto)"
            ));
        }
        if !data.has_uv && !self.note_missing_uv(instance) {
            return Ok(());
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
        data.alpha = self.primitive_surface(name, primitive, &material, &data)?;
        let emission = emission(name, &material)?;
        let template = RawTriangle {
            positions: [Vec3::ZERO; 3],
            normals: [Vec3::ZERO; 3],
            uv: [Vec2::ZERO; 3],
            mesh: instance.mesh_index,
            emission,
            double_sided: material.double_sided(),
            surface: None,
            albedo,
        };
        let world_positions = world_positions(name, &data, instance.placement)?;
        self.push_triangles(
            &data,
            &world_positions,
            instance.placement,
            template,
            albedo,
            sums,
        );
        Ok(())
    }

    /// Notes that a primitive of the mesh instance has no TEXCOORD_1, and, where its mesh may
    /// be unwrapped, that it is to be. Returns whether its triangles are to be read.
    fn note_missing_uv(&mut self, instance: &Instance) -> bool {
        // Gathered over the whole scene: one error lists every mesh, or
        // `scene::unwrap` makes their UVs (`--uv`).
        let mesh = instance.mesh;
        let mesh_name = mesh
            .name()
            .map(str::to_string)
            .unwrap_or_else(|| format!("mesh{}", mesh.index()));
        let entry = (mesh_name, instance.name.to_string());
        if !self.missing_uv.contains(&entry) {
            self.missing_uv.push(entry);
        }
        if !self.unwrap_allowed() {
            return false;
        }
        if self.unwrap_meshes.last() != Some(&instance.mesh_index) {
            self.unwrap_meshes.push(instance.mesh_index);
        }
        true
    }

    /// What rays need of a primitive's surface beyond its albedo: its alpha-tested or
    /// textured material with the texture coordinates it reads, or a plain material for
    /// COLOR_0; `None` for neither.
    fn primitive_surface(
        &mut self,
        name: &str,
        primitive: &gltf::Primitive,
        material: &gltf::Material,
        data: &Primitive,
    ) -> Result<Option<(u32, Vec<Vec2>)>, SceneError> {
        Ok(match self.surface_material(material)? {
            Some((id, set)) => Some((id, self.texture_uvs(name, primitive, set, data)?)),
            // COLOR_0 varies the base colour of an otherwise plain material: rays need it
            // per triangle too, with no texture to read.
            None if data.colours.is_some() => Some((
                self.plain_material(material),
                vec![Vec2::ZERO; data.positions.len()],
            )),
            None => None,
        })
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

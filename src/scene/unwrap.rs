//! Light-map UVs made for meshes that have none (or for every mesh, `--uv auto`), by the
//! `uvunwrap` crate: charts grown within a normal cone, flattened by LSCM (planar projection
//! where flat), packed by shape into the scene's one atlas.
//!
//! The meshes are unwrapped together from their world-space triangles, so texel density is
//! the same everywhere in the world (the highest at which every chart fits the atlas). Each
//! mesh's corners are welded back into vertices by position and normal, so hard edges
//! (split normals) become chart seams. Meshes that keep the file's TEXCOORD_1 in a mixed
//! scene pass it as `existing_uvs`: their UV islands are kept in shape and repacked with
//! the rest. Charts are `2 · padding` texels apart and `padding` from the atlas border.
//! `uvunwrap` is built without its `direct-solver` feature, so the same file and options
//! give bit-identical UVs on any machine and thread count.

use std::collections::HashMap;

use glam::{Vec2, Vec3};
use serde::{Deserialize, Serialize};

use super::{AtlasSpec, SceneError};

/// Where light-map UVs come from (`--uv`; `None` in `SceneOverrides`: the file's TEXCOORD_1
/// where every mesh has one, else unwrap the meshes that lack it).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum UvSource {
    /// The file's TEXCOORD_1 only: meshes without it are refused, all in one error.
    Texcoord1,
    /// Unwrap every mesh, even those with TEXCOORD_1.
    Auto,
}

impl std::str::FromStr for UvSource {
    type Err = String;
    fn from_str(text: &str) -> Result<Self, Self::Err> {
        match text {
            "texcoord1" | "TEXCOORD_1" | "file" => Ok(UvSource::Texcoord1),
            "auto" | "unwrap" => Ok(UvSource::Auto),
            other => Err(format!(
                "unknown light-map UV source '{other}' (expected 'auto' or 'texcoord1')"
            )),
        }
    }
}

/// The crate and version that makes the UVs, for the bake summary.
pub const UNWRAPPER: &str = "uvunwrap 0.3";

/// Empty texels around every chart: half the per-mesh pack gutter (charts then stand as far
/// apart as packed per-mesh squares do), at least 1, so the bake's dilation (2 texels by
/// default) and bilinear filtering never reach another chart.
pub fn chart_padding(atlas_size: u32) -> u32 {
    (super::gltf::pack_gutter(atlas_size) / 2).max(1)
}

/// One mesh to unwrap: its world-space triangles, and optionally UVs to keep in shape.
pub struct UnwrapInput<'a> {
    pub name: &'a str,
    pub positions: Vec<[Vec3; 3]>,
    pub normals: Vec<[Vec3; 3]>,
    /// The file's TEXCOORD_1 per corner, repacked rather than unwrapped.
    pub existing_uvs: Option<Vec<[Vec2; 3]>>,
}

/// What the unwrap made: per mesh, per triangle, the atlas UVs of its corners.
pub struct Unwrapped {
    pub uvs: Vec<Vec<[Vec2; 3]>>,
    pub charts: u32,
    pub texels_per_unit: f32,
    pub utilization: f32,
}

/// A mesh welded into vertices: corners with bit-identical position, normal (and kept UV)
/// share one.
struct Welded {
    positions: Vec<[f32; 3]>,
    uvs: Vec<[f32; 2]>,
    indices: Vec<u32>,
}

fn weld(mesh: &UnwrapInput) -> Welded {
    let mut index_of: HashMap<[u32; 8], u32> = HashMap::new();
    let mut welded = Welded {
        positions: Vec::new(),
        uvs: Vec::new(),
        indices: Vec::with_capacity(mesh.positions.len() * 3),
    };
    for (t, (corners, normals)) in mesh.positions.iter().zip(&mesh.normals).enumerate() {
        for (k, (&p, &n)) in corners.iter().zip(normals).enumerate() {
            let uv = mesh
                .existing_uvs
                .as_ref()
                .and_then(|uvs| uvs.get(t))
                .map_or(Vec2::ZERO, |uv| uv[k]);
            let key = [p.x, p.y, p.z, n.x, n.y, n.z, uv.x, uv.y].map(f32::to_bits);
            let next = welded.positions.len() as u32;
            let index = *index_of.entry(key).or_insert(next);
            if index == next {
                welded.positions.push(p.to_array());
                welded.uvs.push(uv.to_array());
            }
            welded.indices.push(index);
        }
    }
    welded
}

/// Unwraps `meshes` together into the atlas, charts `padding` texels clear.
pub fn unwrap(
    meshes: &[UnwrapInput],
    atlas: AtlasSpec,
    padding: u32,
) -> Result<Unwrapped, SceneError> {
    let welded: Vec<Welded> = meshes.iter().map(weld).collect();
    let inputs: Vec<uvunwrap::MeshInput> = meshes
        .iter()
        .zip(&welded)
        .map(|(mesh, w)| uvunwrap::MeshInput {
            existing_uvs: mesh.existing_uvs.as_ref().map(|_| w.uvs.as_slice()),
            ..uvunwrap::MeshInput::new(&w.positions, &w.indices)
        })
        .collect();
    let options = uvunwrap::Options {
        density: uvunwrap::Density::Auto {
            page_size: atlas.width.min(atlas.height),
        },
        padding,
        ..uvunwrap::Options::default()
    };
    let names = || {
        meshes
            .iter()
            .map(|m| format!("'{}'", m.name))
            .collect::<Vec<_>>()
            .join(", ")
    };
    let generated = uvunwrap::generate(&inputs, &options)
        .map_err(|error| SceneError::Layout(format!("unwrapping meshes {}: {error}", names())))?;
    if generated.page_count > 1 {
        return Err(SceneError::Layout(format!(
            "the charts unwrapped for meshes {} need {} pages of {}×{} texels at any density \
             with {padding} texels of padding; use a larger --atlas-size",
            names(),
            generated.page_count,
            generated.width,
            generated.width
        )));
    }
    // uvunwrap's UVs are page coordinates; the page may be cropped below the atlas.
    let scale = Vec2::new(
        generated.width as f32 / atlas.width as f32,
        generated.height as f32 / atlas.height as f32,
    );
    let uvs = generated
        .meshes
        .iter()
        .map(|out| {
            out.indices
                .chunks_exact(3)
                .map(|corner| {
                    [0, 1, 2].map(|k| {
                        let uv = out
                            .vertices
                            .get(corner[k] as usize)
                            .map_or(Vec2::ZERO, |v| Vec2::from(v.uv));
                        uv * scale
                    })
                })
                .collect()
        })
        .collect();
    Ok(Unwrapped {
        uvs,
        charts: generated.chart_count,
        texels_per_unit: generated.texels_per_unit,
        utilization: generated.utilization,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A unit cube as 12 world-space triangles with face normals.
    fn cube() -> UnwrapInput<'static> {
        let mut positions = Vec::new();
        let mut normals = Vec::new();
        for axis in 0..3 {
            for side in [-0.5f32, 0.5] {
                let n = Vec3::from_array(std::array::from_fn(|i| {
                    if i == axis {
                        side * 2.0
                    } else {
                        0.0
                    }
                }));
                let (u, v) = (
                    Vec3::from_array(std::array::from_fn(|i| f32::from(i == (axis + 1) % 3))),
                    Vec3::from_array(std::array::from_fn(|i| f32::from(i == (axis + 2) % 3))),
                );
                let c = n * 0.5;
                let q = [
                    c - 0.5 * u - 0.5 * v,
                    c + 0.5 * u - 0.5 * v,
                    c + 0.5 * u + 0.5 * v,
                    c - 0.5 * u + 0.5 * v,
                ];
                positions.push([q[0], q[1], q[2]]);
                positions.push([q[0], q[2], q[3]]);
                normals.push([n; 3]);
                normals.push([n; 3]);
            }
        }
        UnwrapInput {
            name: "cube",
            positions,
            normals,
            existing_uvs: None,
        }
    }

    #[test]
    fn a_cube_unwraps_into_the_atlas_with_area_everywhere_and_the_same_twice() {
        let atlas = AtlasSpec {
            width: 128,
            height: 128,
            tile_size: 32,
        };
        let first = unwrap(&[cube()], atlas, 2).expect("unwraps");
        let second = unwrap(&[cube()], atlas, 2).expect("unwraps");
        assert_eq!(first.uvs, second.uvs);
        assert_eq!(first.uvs[0].len(), 12);
        for uv in &first.uvs[0] {
            let area = (uv[1] - uv[0]).perp_dot(uv[2] - uv[0]).abs() * 128.0 * 128.0;
            assert!(area > 1.0, "triangle of {area} texels: {uv:?}");
            assert!(uv
                .iter()
                .all(|p| (0.0..=1.0).contains(&p.x) && (0.0..=1.0).contains(&p.y)));
        }
        assert!(first.charts >= 1, "{} charts", first.charts);
    }

    #[test]
    fn empty_and_degenerate_meshes_unwrap_beside_a_cube() {
        let atlas = AtlasSpec {
            width: 64,
            height: 64,
            tile_size: 16,
        };
        let empty = UnwrapInput {
            name: "lines only",
            positions: Vec::new(),
            normals: Vec::new(),
            existing_uvs: None,
        };
        let flat = [Vec3::ZERO, Vec3::X, Vec3::X * 2.0];
        let degenerate = UnwrapInput {
            name: "sliver",
            positions: vec![flat],
            normals: vec![[Vec3::Y; 3]],
            existing_uvs: None,
        };
        let unwrapped = unwrap(&[cube(), empty, degenerate], atlas, 1).expect("unwraps");
        assert_eq!(unwrapped.uvs[1].len(), 0);
        assert_eq!(unwrapped.uvs[2].len(), 1);
        assert!(unwrapped.uvs[2][0]
            .iter()
            .all(|p| p.is_finite() && (0.0..=1.0).contains(&p.x)));
    }

    #[test]
    fn uv_source_parses_both_names() {
        assert_eq!("auto".parse::<UvSource>(), Ok(UvSource::Auto));
        assert_eq!("texcoord1".parse::<UvSource>(), Ok(UvSource::Texcoord1));
        assert!("lscm".parse::<UvSource>().is_err());
    }
}

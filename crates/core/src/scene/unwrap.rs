//! Light-map UVs made for meshes that have none (or for every mesh, `--uv auto`), by the
//! `uvunwrap` crate: charts grown within a normal cone, flattened by LSCM (planar projection
//! where flat), packed by shape into the scene's one atlas.
//!
//! The meshes are unwrapped together from their world-space triangles, so texel density is
//! the same everywhere in the world: the highest at which every chart fits the atlas, or the
//! one `--texels-per-unit` asks for (refused, naming the highest that fits, if it does not). Each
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

/// The crate and version that makes the UVs, for the bake summary and the bake's record (a
/// bake unwrapped by another version is not reused).
pub const UNWRAPPER: &str = "uvunwrap 0.3";

/// What the unwrap of a scene made, for the bake summary, its record and `/api/scene`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct UnwrapReport {
    /// The unwrapper and version that made the UVs (`UNWRAPPER`).
    pub unwrapper: String,
    /// Meshes whose UVs were unwrapped (the others' TEXCOORD_1 islands were repacked).
    pub meshes: u32,
    /// Charts packed into the atlas, unwrapped and repacked.
    pub charts: u32,
    /// Texels per world unit along a surface, the same everywhere (`--texels-per-unit`, or
    /// the highest that fits).
    pub texels_per_unit: f32,
    /// Whether `texels_per_unit` was asked for (`--texels-per-unit`) rather than the highest
    /// that fits.
    pub density_fixed: bool,
    /// Fraction of the atlas the charts' surface covers, by `uvunwrap`'s count.
    pub chart_utilization: f32,
}

/// Refuses a `--texels-per-unit` that is not a finite positive number.
pub fn validate_texels_per_unit(texels_per_unit: f32) -> Result<(), SceneError> {
    if texels_per_unit.is_finite() && texels_per_unit > 0.0 {
        Ok(())
    } else {
        Err(SceneError::Layout(format!(
            "--texels-per-unit {texels_per_unit} must be a finite number above 0"
        )))
    }
}

/// Empty texels around every chart: half the per-mesh pack gutter (charts then stand as far
/// apart as packed per-mesh squares do), at least 1, so the bake's dilation (2 texels by
/// default) and bilinear filtering never reach another chart.
pub fn chart_padding(atlas_size: u32) -> u32 {
    (super::uv_layout::pack_gutter(atlas_size) / 2).max(1)
}

/// One mesh to unwrap: its world-space triangles, and optionally UVs to keep in shape.
pub struct UnwrapInput<'a> {
    /// The mesh instance's name, for errors.
    pub name: &'a str,
    /// Per triangle, its corners in world space (scene units).
    pub positions: Vec<[Vec3; 3]>,
    /// Per triangle, its corners' shading normals: corners weld into one vertex only where
    /// position and normal agree, so hard edges become chart seams.
    pub normals: Vec<[Vec3; 3]>,
    /// The file's TEXCOORD_1 per corner, repacked rather than unwrapped.
    pub existing_uvs: Option<Vec<[Vec2; 3]>>,
}

/// What the unwrap made: per mesh, per triangle, the atlas UVs of its corners.
pub struct Unwrapped {
    /// Per mesh, per triangle, its corners' UVs in the stacked atlas of `pages` pages.
    pub uvs: Vec<Vec<[Vec2; 3]>>,
    /// Pages the charts were laid out on (at least 1, at least `--pages`).
    pub pages: u32,
    /// Charts packed, unwrapped and repacked.
    pub charts: u32,
    /// Texel density in texels per scene unit, the same for every chart.
    pub texels_per_unit: f32,
    /// Fraction of the atlas the charts' surface covers, by `uvunwrap`'s count.
    pub utilization: f32,
    /// Seconds of each `uvunwrap` stage (segmenting, parameterizing, packing, output), from
    /// its first progress report to the next stage's.
    pub stage_seconds: Vec<(String, f64)>,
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

/// Unwraps `meshes` together into the atlas, charts `padding` texels clear, at
/// `texels_per_unit` (`None`: the highest density that fits).
pub fn unwrap(
    meshes: &[UnwrapInput],
    atlas: AtlasSpec,
    padding: u32,
    texels_per_unit: Option<f32>,
    asked_pages: Option<u32>,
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
    let run = Generation {
        meshes,
        inputs: &inputs,
        atlas,
        padding,
        page_size: atlas.width.min(atlas.height),
        stages: StageClock::default(),
    };
    let generated = match texels_per_unit {
        None => run.densest(asked_pages)?,
        Some(asked) => run.at_density(asked)?,
    };
    // `--pages K` asks for K pages even when the densest layout that fits leaves one empty.
    let pages = generated.page_count.max(asked_pages.unwrap_or(1)).max(1);
    pages_fit(atlas, pages, padding, &run.names())?;
    Ok(Unwrapped {
        uvs: stacked_uvs(&generated, atlas, pages),
        pages,
        charts: generated.chart_count,
        texels_per_unit: generated.texels_per_unit,
        utilization: generated.utilization,
        stage_seconds: run.stages.seconds(),
    })
}

/// One unwrap's meshes, as given and welded for `uvunwrap`, with the atlas they go into,
/// the charts' padding, and the clock of `uvunwrap`'s stages.
struct Generation<'m, 'i> {
    meshes: &'m [UnwrapInput<'m>],
    inputs: &'i [uvunwrap::MeshInput<'i>],
    atlas: AtlasSpec,
    padding: u32,
    page_size: u32,
    stages: StageClock,
}

impl Generation<'_, '_> {
    /// `uvunwrap`'s options at `density`, with the padding.
    fn options(&self, density: uvunwrap::Density) -> uvunwrap::Options {
        uvunwrap::Options {
            density,
            padding: self.padding,
            ..uvunwrap::Options::default()
        }
    }

    /// The highest density at which every chart fits one page.
    fn highest(&self) -> uvunwrap::Density {
        uvunwrap::Density::Auto {
            page_size: self.page_size,
        }
    }

    /// `texels_per_unit`, on pages of the atlas's page size.
    fn fixed(&self, texels_per_unit: f32) -> uvunwrap::Density {
        uvunwrap::Density::Fixed {
            texels_per_unit,
            page_size: Some(self.page_size),
        }
    }

    /// The meshes' names, quoted, for errors.
    fn names(&self) -> String {
        self.meshes
            .iter()
            .map(|m| format!("'{}'", m.name))
            .collect::<Vec<_>>()
            .join(", ")
    }

    /// `uvunwrap`'s refusal, naming the meshes.
    fn unwrap_error(&self, error: uvunwrap::Error) -> SceneError {
        SceneError::Layout(format!("unwrapping meshes {}: {error}", self.names()))
    }

    /// The layout at the highest density that fits one page, or, with `asked_pages` K > 1,
    /// the densest that fits K pages.
    fn densest(&self, asked_pages: Option<u32>) -> Result<uvunwrap::Atlas, SceneError> {
        let one_page =
            uvunwrap::generate_with_progress(self.inputs, &self.options(self.highest()), |p| {
                self.stages.saw(p.stage)
            })
            .map_err(|error| self.unwrap_error(error))?;
        Ok(match asked_pages {
            Some(pages) if pages > 1 => {
                pages_fit(self.atlas, pages, self.padding, &self.names())?;
                densest_on_pages(pages, one_page, |density| {
                    uvunwrap::generate(self.inputs, &self.options(self.fixed(density))).ok()
                })
            }
            _ => one_page,
        })
    }

    /// The layout at `asked` texels per unit (`--texels-per-unit`), on as many pages as it
    /// needs; refused, naming the density that fits, if one chart is larger than a page.
    fn at_density(&self, asked: f32) -> Result<uvunwrap::Atlas, SceneError> {
        validate_texels_per_unit(asked)?;
        let (atlas, padding) = (self.atlas, self.padding);
        match uvunwrap::generate_with_progress(self.inputs, &self.options(self.fixed(asked)), |p| {
            self.stages.saw(p.stage)
        }) {
            // More than one page at the asked density: that many pages (`pages_fit`).
            Ok(generated) => Ok(generated),
            // One chart larger than a page: say which density does fit, the one the
            // automatic choice would take.
            Err(uvunwrap::Error::ChartTooLarge { .. }) => {
                let fits = uvunwrap::generate(self.inputs, &self.options(self.highest()))
                    .map_err(|error| self.unwrap_error(error))?;
                Err(SceneError::Layout(format!(
                    "--texels-per-unit {asked} makes a chart larger than the {}×{} page \
                     with {padding} texels of padding: at most {:.3} texels per unit fit \
                     (the default density); ask for fewer or use a larger --atlas-size",
                    atlas.width, atlas.height, fits.texels_per_unit
                )))
            }
            Err(error) => Err(self.unwrap_error(error)),
        }
    }
}

/// Every mesh's triangles' corners in the stacked atlas of `pages` pages.
fn stacked_uvs(generated: &uvunwrap::Atlas, atlas: AtlasSpec, pages: u32) -> Vec<Vec<[Vec2; 3]>> {
    // uvunwrap's UVs are page coordinates; the page may be cropped below the atlas's page.
    // Page p of K is rows [p·N, (p + 1)·N) of the stacked atlas: v = (p + v_page·h/N) / K.
    let scale = Vec2::new(
        generated.width as f32 / atlas.width as f32,
        generated.height as f32 / atlas.height as f32,
    );
    let stack = |uv: Vec2, page: u32| {
        let uv = uv * scale;
        Vec2::new(uv.x, (page as f32 + uv.y) / pages as f32)
    };
    generated
        .meshes
        .iter()
        .map(|out| {
            out.indices
                .chunks_exact(3)
                .map(|corner| {
                    [0, 1, 2].map(|k| {
                        out.vertices
                            .get(corner[k] as usize)
                            .map_or(Vec2::ZERO, |v| stack(Vec2::from(v.uv), v.page.unwrap_or(0)))
                    })
                })
                .collect()
        })
        .collect()
}

/// Steps of the search for the densest layout on K pages: the density is known within
/// 2⁻⁸ of the bracket after them.
const PAGE_DENSITY_STEPS: u32 = 8;

/// The densest layout that `layout(density)` fits on at most `pages` pages, bisecting
/// between `one_page`'s density (which fits one page) and √K times it (K pages hold K times
/// the texels, so a density that much higher cannot fit them with padding to spare).
fn densest_on_pages(
    pages: u32,
    one_page: uvunwrap::Atlas,
    layout: impl Fn(f32) -> Option<uvunwrap::Atlas>,
) -> uvunwrap::Atlas {
    let mut low = one_page.texels_per_unit;
    let mut high = low * (pages as f32).sqrt();
    let mut best = one_page;
    for _ in 0..PAGE_DENSITY_STEPS {
        let middle = 0.5 * (low + high);
        match layout(middle) {
            Some(output) if output.page_count <= pages => {
                low = middle;
                best = output;
            }
            _ => high = middle,
        }
    }
    best
}

/// The most pages an atlas may have.
pub const MAX_PAGES: u32 = 64;

/// Refuses `pages` pages of `atlas` when they are more than `MAX_PAGES`, hold more texels
/// than the largest one-page atlas, or cut tiles in two (a page must be whole tiles).
pub fn pages_fit(
    atlas: AtlasSpec,
    pages: u32,
    padding: u32,
    meshes: &str,
) -> Result<(), SceneError> {
    if pages <= 1 {
        return Ok(());
    }
    let largest = crate::scene::MAX_ATLAS_SIZE as u64;
    let texels = atlas.width as u64 * atlas.height as u64 * pages as u64;
    if pages > MAX_PAGES || texels > largest * largest {
        return Err(SceneError::Layout(format!(
            "the charts unwrapped for meshes {meshes} need {pages} pages of {}×{} texels with \
             {padding} texels of padding, more than {MAX_PAGES} pages or {largest}² texels in \
             all; use a lower --texels-per-unit",
            atlas.width, atlas.height
        )));
    }
    if !atlas.height.is_multiple_of(atlas.tile_size) {
        return Err(SceneError::Layout(format!(
            "the charts need {pages} pages of {}×{} texels, and pages must be whole tiles: \
             the atlas size must be a multiple of the tile size {}",
            atlas.width, atlas.height, atlas.tile_size
        )));
    }
    Ok(())
}

/// When each of `uvunwrap`'s stages was first reported, to say where an unwrap's time goes.
#[derive(Default)]
struct StageClock {
    started: std::sync::Mutex<Vec<(uvunwrap::Stage, std::time::Instant)>>,
}

impl StageClock {
    /// Notes `stage` if it is new; never cancels the unwrap.
    fn saw(&self, stage: uvunwrap::Stage) -> bool {
        let mut started = self.started.lock().unwrap_or_else(|e| e.into_inner());
        if started.last().is_none_or(|(last, _)| *last != stage) {
            started.push((stage, std::time::Instant::now()));
        }
        true
    }

    /// Each stage's name and seconds, up to the next stage's start (the last: until now).
    fn seconds(&self) -> Vec<(String, f64)> {
        let started = self.started.lock().unwrap_or_else(|e| e.into_inner());
        let now = std::time::Instant::now();
        started
            .iter()
            .enumerate()
            .map(|(i, (stage, at))| {
                let end = started.get(i + 1).map_or(now, |next| next.1);
                (format!("{stage:?}"), (end - *at).as_secs_f64())
            })
            .collect()
    }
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
        let atlas = AtlasSpec::new(128, 128, 32);
        let first = unwrap(&[cube()], atlas, 2, None, None).expect("unwraps");
        let second = unwrap(&[cube()], atlas, 2, None, None).expect("unwraps");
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
        let atlas = AtlasSpec::new(64, 64, 16);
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
        let unwrapped =
            unwrap(&[cube(), empty, degenerate], atlas, 1, None, None).expect("unwraps");
        assert_eq!(unwrapped.uvs[1].len(), 0);
        assert_eq!(unwrapped.uvs[2].len(), 1);
        assert!(unwrapped.uvs[2][0]
            .iter()
            .all(|p| p.is_finite() && (0.0..=1.0).contains(&p.x)));
    }

    #[test]
    fn a_fixed_density_is_kept_and_one_too_high_names_the_density_that_fits() {
        let atlas = AtlasSpec::new(128, 128, 32);
        let highest = unwrap(&[cube()], atlas, 2, None, None).expect("unwraps");
        let half = highest.texels_per_unit / 2.0;
        let fixed = unwrap(&[cube()], atlas, 2, Some(half), None).expect("half the density fits");
        assert_eq!(fixed.texels_per_unit, half);
        // A unit cube's face is 1 × 1 units: at `half` texels per unit it spans `half` texels.
        let side = (fixed.uvs[0][0][1] - fixed.uvs[0][0][0]).length() * 128.0;
        assert!(
            (side - half).abs() < 0.01 * half,
            "{side} texels for {half}"
        );
        let Err(SceneError::Layout(message)) = unwrap(
            &[cube()],
            atlas,
            2,
            Some(highest.texels_per_unit * 4.0),
            None,
        ) else {
            panic!("four times the highest density fits");
        };
        assert!(
            message.contains(&format!("at most {:.3}", highest.texels_per_unit)),
            "{message}"
        );
        for bad in [0.0, -1.0, f32::NAN, f32::INFINITY] {
            assert!(
                unwrap(&[cube()], atlas, 2, Some(bad), None).is_err(),
                "{bad}"
            );
        }
    }

    #[test]
    fn uv_source_parses_both_names() {
        assert_eq!("auto".parse::<UvSource>(), Ok(UvSource::Auto));
        assert_eq!("texcoord1".parse::<UvSource>(), Ok(UvSource::Texcoord1));
        assert!("lscm".parse::<UvSource>().is_err());
    }
}

//! From a parsed scene to a bakeable one: the atlas size and tile size (overrides, then the
//! scene's marks, then 512 / 32, validated), the light-map UV layout (chosen, marked or
//! detected; per-mesh squares packed by area) or, for meshes without TEXCOORD_1 (every mesh
//! with `--uv auto`), UVs unwrapped into the atlas (`scene::unwrap`), every triangle's UVs
//! mapped into the atlas, and the scene's bounds.

use glam::{Vec2, Vec3};

use super::ParsedScene;
use crate::scene::unwrap::{self, UnwrapInput, UvSource};
use crate::scene::uv_layout::{self, UvLayout};
use crate::scene::{marks, AtlasSpec, Scene, SceneError, SceneOverrides, SceneTriangle};
use crate::scene::{MAX_ATLAS_SIZE, MIN_ATLAS_SIZE, MIN_TILE_SIZE};

/// Refuses atlas and tile sizes the baker cannot honour, before anything is allocated.
pub fn validate_atlas(size: u64, tile: u64) -> Result<(), SceneError> {
    if !(MIN_ATLAS_SIZE as u64..=MAX_ATLAS_SIZE as u64).contains(&size) {
        return Err(SceneError::InvalidAtlas(format!(
            "atlas size {size} is outside {MIN_ATLAS_SIZE}..={MAX_ATLAS_SIZE} texels"
        )));
    }
    if tile < MIN_TILE_SIZE as u64 || tile > size {
        return Err(SceneError::InvalidAtlas(format!(
            "tile size {tile} must be between {MIN_TILE_SIZE} and the atlas size {size}"
        )));
    }
    Ok(())
}

impl ParsedScene {
    /// The atlas these sizes give (`None`: the scene's `relight_atlas_size` /
    /// `relight_tile_size` marks, else 512 / 32), validated.
    fn atlas_spec(
        &self,
        atlas_size: Option<u32>,
        tile_size: Option<u32>,
    ) -> Result<AtlasSpec, SceneError> {
        let size = match atlas_size {
            Some(size) => size as u64,
            None => {
                marks::positive_integer(&self.scene_extras, "relight_atlas_size").unwrap_or(512)
            }
        };
        let tile = match tile_size {
            Some(tile) => tile as u64,
            None => marks::positive_integer(&self.scene_extras, "relight_tile_size").unwrap_or(32),
        };
        validate_atlas(size, tile)?;
        Ok(AtlasSpec::new(size as u32, size as u32, tile as u32))
    }

    /// Places the scene in its atlas with the atlas settings and UV layout of `overrides`
    /// (its other fields were used by `parse`).
    pub fn lay_out(mut self, overrides: &SceneOverrides) -> Result<Scene, SceneError> {
        let atlas = self.atlas_spec(overrides.atlas_size, overrides.tile_size)?;
        if let Some(density) = overrides.texels_per_unit {
            unwrap::validate_texels_per_unit(density)?;
        }
        match overrides.pages {
            Some(pages) if pages == 0 || pages > unwrap::MAX_PAGES => {
                return Err(SceneError::InvalidAtlas(format!(
                    "--pages {pages} is outside 1..={}",
                    unwrap::MAX_PAGES
                )))
            }
            Some(_) if overrides.texels_per_unit.is_some() => {
                return Err(SceneError::InvalidAtlas(
                    "--pages and --texels-per-unit each choose the density: give one".into(),
                ))
            }
            _ => {}
        }
        let to_unwrap: Vec<bool> = match overrides.uv {
            Some(UvSource::Auto) => vec![true; self.meshes.len()],
            _ => {
                let mut flags = vec![false; self.meshes.len()];
                for &mesh in &self.missing_uv {
                    flags[mesh as usize] = true;
                }
                flags
            }
        };
        let atlas = if to_unwrap.contains(&true) {
            self.unwrap_uvs(&to_unwrap, atlas, overrides)?
        } else {
            // A file `relight unwrap` wrote onto several pages says so: its TEXCOORD_1 is the
            // stacked atlas's.
            let atlas = match marks::positive_integer(&self.scene_extras, "relight_atlas_pages") {
                Some(pages) if pages > 1 => {
                    let pages = pages.min(u32::MAX as u64) as u32;
                    unwrap::pages_fit(atlas, pages, 0, "of this file")?;
                    AtlasSpec {
                        height: atlas.height * pages,
                        pages,
                        ..atlas
                    }
                }
                _ => atlas,
            };
            self.place_file_uvs(atlas, overrides.uv_layout)?;
            for (flag, given) in [
                ("--texels-per-unit", overrides.texels_per_unit.is_some()),
                ("--pages", overrides.pages.is_some()),
            ] {
                if given {
                    self.report.notes.push(format!(
                        "{flag} applies to unwrapped meshes and no mesh was unwrapped; it is \
                         not used"
                    ));
                }
            }
            atlas
        };
        let triangles = self.atlas_triangles(atlas);
        let (bounds_min, bounds_max) = self.bounds(&triangles);
        Ok(Scene {
            triangles,
            meshes: self.meshes,
            objects: self.objects,
            lights: self.lights,
            atlas,
            bounds_min,
            bounds_max,
            content_hash: self.content_hash,
            report: self.report,
            materials: self.materials,
            surfaces: self.surfaces,
        })
    }

    /// Replaces the UVs of the meshes flagged in `to_unwrap` by unwrapped ones, all meshes
    /// packed into the atlas together (the others' TEXCOORD_1 islands kept in shape), every
    /// mesh then mapped 1:1; notes which meshes were unwrapped. Returns the atlas: of as many
    /// pages as the charts need (`AtlasSpec::pages`).
    fn unwrap_uvs(
        &mut self,
        to_unwrap: &[bool],
        atlas: AtlasSpec,
        overrides: &SceneOverrides,
    ) -> Result<AtlasSpec, SceneError> {
        let started = std::time::Instant::now();
        let inputs = self.unwrap_inputs(to_unwrap);
        let unwrapped = unwrap::unwrap(
            &inputs,
            atlas,
            unwrap::chart_padding(atlas.width),
            overrides.texels_per_unit,
            overrides.pages,
        )?;
        let unwrap_seconds = started.elapsed().as_secs_f64();
        let triangle_count: usize = inputs.iter().map(|input| input.positions.len()).sum();
        drop(inputs);
        self.set_unwrapped_uvs(&unwrapped.uvs);
        let meshes_listed = self.report_unwrap(to_unwrap, &unwrapped, overrides);
        self.report.unwrap_seconds = Some(unwrap_seconds);
        let pages = unwrapped.pages;
        if pages > 1 {
            self.report.notes.push(format!(
                "the charts need {pages} pages of {}×{} texels at {:.3} texels per unit: the \
                 atlas is {pages} pages, stacked ({}×{} texels)",
                atlas.width,
                atlas.height,
                unwrapped.texels_per_unit,
                atlas.width,
                atlas.height * pages
            ));
        }
        tracing::info!(
            "unwrapped {} meshes ({} triangles) into {} charts in {unwrap_seconds:.2} s \
             (uvunwrap stages: {})",
            meshes_listed,
            triangle_count,
            unwrapped.charts,
            unwrapped
                .stage_seconds
                .iter()
                .map(|(stage, seconds)| format!("{stage} {seconds:.2} s"))
                .collect::<Vec<_>>()
                .join(", ")
        );
        Ok(AtlasSpec {
            height: atlas.height * pages,
            pages,
            ..atlas
        })
    }

    /// Every mesh's world-space triangles for the unwrapper, with its TEXCOORD_1 where
    /// `to_unwrap` keeps it.
    fn unwrap_inputs(&self, to_unwrap: &[bool]) -> Vec<UnwrapInput<'_>> {
        self.meshes
            .iter()
            .zip(to_unwrap)
            .map(|(mesh, &generate)| {
                let range = mesh.first_triangle as usize
                    ..(mesh.first_triangle + mesh.triangle_count) as usize;
                let triangles = &self.raw_triangles[range];
                UnwrapInput {
                    name: &mesh.name,
                    positions: triangles.iter().map(|t| t.positions).collect(),
                    normals: triangles.iter().map(|t| t.normals).collect(),
                    existing_uvs: (!generate).then(|| triangles.iter().map(|t| t.uv).collect()),
                }
            })
            .collect()
    }

    /// Gives every mesh its unwrapped `uvs` (per mesh, per triangle), mapped 1:1.
    fn set_unwrapped_uvs(&mut self, uvs: &[Vec<[Vec2; 3]>]) {
        for (mesh, uvs) in self.meshes.iter_mut().zip(uvs) {
            mesh.uv_scale_offset = [1.0, 1.0, 0.0, 0.0];
            let first = mesh.first_triangle as usize;
            for (raw, uv) in self.raw_triangles[first..].iter_mut().zip(uvs) {
                raw.uv = *uv;
            }
        }
    }

    /// Why meshes were unwrapped (`--uv auto`, or TEXCOORD_1 missing), and the meshes that
    /// were, named.
    fn why_unwrapped(&self, uv: Option<UvSource>) -> (String, Vec<String>) {
        match uv {
            Some(UvSource::Auto) => (
                "every mesh unwrapped (--uv auto)".to_string(),
                self.meshes
                    .iter()
                    .map(|mesh| format!("'{}'", mesh.name))
                    .collect::<Vec<_>>(),
            ),
            _ => (
                format!(
                    "no TEXCOORD_1 in {} of {} meshes",
                    self.missing_uv.len(),
                    self.meshes.len()
                ),
                self.missing_uv_names
                    .iter()
                    .map(|(mesh, node)| format!("mesh '{mesh}' (node '{node}')"))
                    .collect(),
            ),
        }
    }

    /// Reports the unwrap: the light-map layout line, a note naming the unwrapped meshes, and
    /// the unwrap's record. Returns how many meshes the note names.
    fn report_unwrap(
        &mut self,
        to_unwrap: &[bool],
        unwrapped: &unwrap::Unwrapped,
        overrides: &SceneOverrides,
    ) -> usize {
        let all = to_unwrap.iter().all(|&generated| generated);
        let (why, listed) = self.why_unwrapped(overrides.uv);
        self.report.uv_layout = format!(
            "Unwrapped: {why}; {} charts packed by {} at {:.1} texels per unit{} ({:.0}% of the \
             atlas){}",
            unwrapped.charts,
            unwrap::UNWRAPPER,
            unwrapped.texels_per_unit,
            if overrides.texels_per_unit.is_some() {
                " (--texels-per-unit)"
            } else {
                ""
            },
            unwrapped.utilization * 100.0,
            if all {
                String::new()
            } else {
                "; the other meshes' TEXCOORD_1 charts repacked with them".to_string()
            }
        );
        self.report.notes.push(format!(
            "light-map UVs generated ({}) for {}{}",
            unwrap::UNWRAPPER,
            briefly(&listed),
            if overrides.uv_layout.is_some() {
                "; --uv-layout applies to the file's own UVs and is not used"
            } else {
                ""
            }
        ));
        self.report.unwrap = Some(unwrap::UnwrapReport {
            unwrapper: unwrap::UNWRAPPER.to_string(),
            meshes: to_unwrap.iter().filter(|&&generated| generated).count() as u32,
            charts: unwrapped.charts,
            texels_per_unit: unwrapped.texels_per_unit,
            density_fixed: overrides.texels_per_unit.is_some(),
            chart_utilization: unwrapped.utilization,
        });
        listed.len()
    }

    /// Maps the file's TEXCOORD_1 into the atlas by the chosen or detected layout.
    fn place_file_uvs(
        &mut self,
        atlas: AtlasSpec,
        uv_layout: Option<UvLayout>,
    ) -> Result<(), SceneError> {
        let (layout, why) = self.choose_layout(uv_layout)?;
        if layout == UvLayout::PerMesh {
            let areas: Vec<f32> = self.meshes.iter().map(|m| m.area).collect();
            let packed =
                uv_layout::pack_per_mesh(&areas, atlas, uv_layout::pack_gutter(atlas.width))
                    .map_err(SceneError::Layout)?;
            for (mesh, scale_offset) in self.meshes.iter_mut().zip(packed) {
                mesh.uv_scale_offset = scale_offset;
            }
        }
        self.report.uv_layout = format!("{layout:?}: {why}");
        Ok(())
    }

    /// The layout `--uv-layout` chose, else the scene's `relight_uv_layout`, else detected
    /// (meshes overlapping in UV space means per mesh), with why.
    fn choose_layout(&self, chosen: Option<UvLayout>) -> Result<(UvLayout, String), SceneError> {
        if let Some(layout) = chosen {
            return Ok((layout, "chosen by --uv-layout".to_string()));
        }
        if let Some(text) = marks::text(&self.scene_extras, "relight_uv_layout") {
            return Ok((
                text.parse().map_err(SceneError::Layout)?,
                "chosen by the scene's relight_uv_layout".to_string(),
            ));
        }
        let per_mesh: Vec<Vec<[Vec2; 3]>> = self
            .meshes
            .iter()
            .map(|m| {
                let range =
                    m.first_triangle as usize..(m.first_triangle + m.triangle_count) as usize;
                self.raw_triangles[range].iter().map(|t| t.uv).collect()
            })
            .collect();
        Ok(uv_layout::detect(&per_mesh))
    }

    /// Every triangle with TEXCOORD_1 mapped by its mesh's scale and offset, counting the
    /// degenerate ones and those with no area in the atlas.
    fn atlas_triangles(&mut self, atlas: AtlasSpec) -> Vec<SceneTriangle> {
        let mut triangles = Vec::with_capacity(self.raw_triangles.len());
        // World area of the whole surface, and of the part no texel maps.
        let (mut surface, mut unmapped) = (0.0f64, 0.0f64);
        for raw in &self.raw_triangles {
            let [su, sv, ou, ov] = self.meshes[raw.mesh as usize].uv_scale_offset;
            let atlas_uv = raw.uv.map(|uv| Vec2::new(uv.x * su + ou, uv.y * sv + ov));
            let triangle = SceneTriangle {
                positions: raw.positions,
                normals: raw.normals,
                atlas_uv,
                mesh: raw.mesh,
                emission: raw.emission,
                double_sided: raw.double_sided,
                surface: raw.surface,
                albedo: raw.albedo,
            };
            if triangle.is_degenerate() {
                self.report.degenerate_triangles += 1;
            } else {
                let area = triangle.area() as f64;
                surface += area;
                let uv_area = (atlas_uv[1] - atlas_uv[0]).perp_dot(atlas_uv[2] - atlas_uv[0]);
                if uv_area.abs() * (atlas.width as f32 * atlas.height as f32) < 1e-9 {
                    self.report.zero_uv_area_triangles += 1;
                    unmapped += area;
                }
            }
            triangles.push(triangle);
        }
        if surface > 0.0 {
            self.report.zero_uv_area_fraction = unmapped / surface;
        }
        triangles
    }

    /// The box around every triangle and every point and spot light.
    fn bounds(&self, triangles: &[SceneTriangle]) -> (Vec3, Vec3) {
        let mut bounds_min = Vec3::splat(f32::INFINITY);
        let mut bounds_max = Vec3::splat(f32::NEG_INFINITY);
        for p in triangles.iter().flat_map(|t| t.positions) {
            bounds_min = bounds_min.min(p);
            bounds_max = bounds_max.max(p);
        }
        for light in &self.lights {
            if let crate::scene::LightKind::Point { position, .. }
            | crate::scene::LightKind::Spot { position, .. } = &light.kind
            {
                bounds_min = bounds_min.min(Vec3::from(*position));
                bounds_max = bounds_max.max(Vec3::from(*position));
            }
        }
        (bounds_min, bounds_max)
    }
}

/// How many names a note lists before it counts the rest.
const NAMES_LISTED: usize = 16;

/// `names` joined by commas, the first `NAMES_LISTED` of them and then how many more: a
/// scene of a thousand instances gets a note of one line.
fn briefly(names: &[String]) -> String {
    let shown = names[..names.len().min(NAMES_LISTED)].join(", ");
    match names.len().saturating_sub(NAMES_LISTED) {
        0 => shown,
        more => format!("{shown} and {more} more"),
    }
}

//! Baking: the scene's direct light into condition-keyed terms.
//!
//! Every light sample a texel takes is a shadow ray; static geometry on it kills it, the set
//! of toggleable objects on it becomes its condition (docs/architecture.md). Samples of one light with
//! one condition are summed into a term: a sparse RGB map, stored only on the tiles where it is
//! non-zero. Static lights' unconditional terms fold into one base map B. The result, `Bake`,
//! holds every term, so that any state's light map is a weighted sum of them.
//!
//! `rebake` is the independent reference: it traces one state's own scene directly.

pub mod bilinear;
pub mod cell_albedo;
pub mod cell_split;
pub mod cells;
pub mod condition;
pub mod direct_lighting;
pub mod emitter;
pub mod indirect;
pub mod object_bounds;
pub mod raster;
pub mod ray_spawn;
pub mod rebake;
pub mod sampled_light;
pub mod sampler;
pub mod spherical_triangle;
pub mod texel_shadows;
pub mod tracer;

use std::collections::BTreeMap;

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

pub use condition::Condition;
pub use direct_lighting::DirectLighting;
pub use indirect::Indirect;
pub use raster::TexelMap;
pub use rebake::rebake;

use crate::scene::{AtlasSpec, LightKind, Scene, ToggleableObject};
use tracer::SceneTracer;

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct BakeOptions {
    /// Sub-texel samples per side: n² jittered slots per texel.
    pub subsamples: u32,
    /// Samples per slot of each area light.
    pub area_samples: u32,
    /// Samples per slot of a directional light with a non-zero angular radius.
    pub directional_samples: u32,
    /// How many texels charts are dilated into their gutters.
    pub dilation: u32,
    pub seed: u32,
    /// Start offset of bounce rays and of the cells' visibility tests, as a fraction of the
    /// scene's bounding-box diagonal. Shadow rays do not use it (since near-field emitters):
    /// they start and stop off the surfaces at their ends by those points' float error
    /// (`ray_spawn`), which scales with the coordinates, not the scene.
    pub ray_offset: f32,
    /// Closest distance at which a point or spot light's 1/d² is evaluated, as a fraction of
    /// the diagonal (default 1e-6: only a light practically on the surface is clamped). Area
    /// lights are sampled by solid angle and have no 1/d² to clamp, except triangles small and
    /// far enough to be sampled by area, which are never that close.
    pub min_light_distance: f32,
    /// Term blocks whose largest value is at most this fraction of their light's peak texel
    /// are dropped (0: keep everything). The error this implies is bounded and reported.
    #[serde(default)]
    pub prune_threshold: f32,
    /// Diffuse bounces of indirect light (0: direct light only). Bakes made before bounced
    /// light existed read as 0.
    #[serde(default)]
    pub bounces: u32,
    /// Bounce rays per cell (M).
    #[serde(default = "default_indirect_samples")]
    pub indirect_samples: u32,
    /// Side of the blocks cells are cut from, in texels.
    #[serde(default = "default_indirect_cell")]
    pub indirect_cell: u32,
    /// Side of the square, centred on the texel, over which its sub-texel slots are spread,
    /// as a fraction of the texel (1: the whole texel, a box filter over its area). Blender's
    /// bake spreads its samples over the central half (its barycentric differentials carry a
    /// factor ½), so matching Cycles texel for texel takes 0.5 (`CYCLES_TEXEL_FOOTPRINT`).
    #[serde(default = "default_texel_footprint")]
    pub texel_footprint: f32,
}

/// The footprint of a Blender Cycles bake's texel (see `BakeOptions::texel_footprint`).
pub const CYCLES_TEXEL_FOOTPRINT: f32 = 0.5;

fn default_texel_footprint() -> f32 {
    1.0
}

/// Three bounces: in a room of albedo 0.5 they hold 1 − 0.5³ = 87.5 % of all bounced light
/// (the limit is ρ/(1 − ρ) of the direct light), and each further one costs a full gather
/// pass on every change for an eighth of what is left.
pub const DEFAULT_BOUNCES: u32 = 3;

fn default_indirect_samples() -> u32 {
    256
}

fn default_indirect_cell() -> u32 {
    8
}

impl Default for BakeOptions {
    fn default() -> Self {
        BakeOptions {
            subsamples: 2,
            area_samples: 16,
            directional_samples: 8,
            dilation: 2,
            seed: 1,
            ray_offset: 1e-4,
            min_light_distance: 1e-6,
            prune_threshold: 0.0,
            bounces: DEFAULT_BOUNCES,
            indirect_samples: default_indirect_samples(),
            indirect_cell: default_indirect_cell(),
            texel_footprint: default_texel_footprint(),
        }
    }
}

impl BakeOptions {
    pub fn validate(&self) -> Result<(), String> {
        if !(1..=8).contains(&self.subsamples) {
            return Err(format!(
                "subsamples {} must be 1..=8 per texel side",
                self.subsamples
            ));
        }
        if !(1..=4096).contains(&self.area_samples) {
            return Err(format!(
                "area samples {} must be 1..=4096",
                self.area_samples
            ));
        }
        if !(1..=4096).contains(&self.directional_samples) {
            return Err(format!(
                "directional samples {} must be 1..=4096",
                self.directional_samples
            ));
        }
        if self.dilation > 16 {
            return Err(format!(
                "dilation {} must be at most 16 texels",
                self.dilation
            ));
        }
        if !(self.ray_offset.is_finite() && self.ray_offset > 0.0 && self.ray_offset < 0.01) {
            return Err(format!(
                "ray offset {} must be in (0, 0.01) of the scene size",
                self.ray_offset
            ));
        }
        if !(self.min_light_distance.is_finite()
            && self.min_light_distance > 0.0
            && self.min_light_distance < 0.1)
        {
            return Err(format!(
                "min light distance {} must be in (0, 0.1) of the scene size",
                self.min_light_distance
            ));
        }
        if !(self.texel_footprint > 0.0 && self.texel_footprint <= 1.0) {
            return Err(format!(
                "texel footprint {} must be in (0, 1] of a texel",
                self.texel_footprint
            ));
        }
        if self.bounces > 16 {
            return Err(format!("bounces {} must be at most 16", self.bounces));
        }
        if !(1..=16384).contains(&self.indirect_samples) {
            return Err(format!(
                "indirect samples {} must be 1..=16384 per cell",
                self.indirect_samples
            ));
        }
        if !(1..=32).contains(&self.indirect_cell) {
            return Err(format!(
                "indirect cell {} must be 1..=32 texels",
                self.indirect_cell
            ));
        }
        if !(self.prune_threshold.is_finite() && (0.0..1.0).contains(&self.prune_threshold)) {
            return Err(format!(
                "prune threshold {} must be in [0, 1)",
                self.prune_threshold
            ));
        }
        Ok(())
    }
}

/// A tile's data for one term: `tile_size² × 3` floats (RGB) at `offset` in `Bake::data`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Block {
    pub tile: u32,
    pub offset: u64,
}

/// Σ of one light's samples under one condition, sparse over tiles.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Term {
    pub light: u32,
    pub condition: Condition,
    pub blocks: Vec<Block>,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct BakedLight {
    pub name: String,
    pub kind: String,
    pub is_static: bool,
    /// Static and shadowed by no toggleable object: wholly folded into the base map.
    pub in_base: bool,
    /// colour × intensity as authored (cd, lux; 1 for area lights).
    pub emission: [f32; 3],
    pub position: Option<[f32; 3]>,
    pub direction: Option<[f32; 3]>,
    /// The toggleable object that emits it (an emissive toggleable mesh).
    pub emitter_object: Option<u32>,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct BakedMesh {
    pub name: String,
    pub object: Option<u32>,
    pub albedo: [f32; 3],
    pub uv_scale_offset: [f32; 4],
    pub area: f32,
}

#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct BakeReport {
    pub covered_texels: u64,
    pub dilated_texels: u64,
    pub shadow_rays: u64,
    pub uv_layout: String,
    /// (mesh, slots) where a mesh's own charts overlap.
    pub overlapping_charts: Vec<(String, u64)>,
    pub shared_slots: u64,
    /// Term blocks dropped by pruning, and the largest sum over one texel of what they held
    /// (lux at authored intensities, largest channel): no state's texel is off by more than
    /// this times the largest intensity multiplier in it.
    #[serde(default)]
    pub pruned_blocks: u64,
    #[serde(default)]
    pub pruned_error_bound: f32,
    pub degenerate_triangles: usize,
    pub zero_uv_area_triangles: usize,
    /// The share of the surface on those triangles (world area).
    #[serde(default)]
    pub zero_uv_area_fraction: f64,
    pub notes: Vec<String>,
    /// Bounced light: cells (back cells among them), bounce rays, candidate vertices; rays
    /// that left the scene, met a one-sided surface's back, or met a surface but no cell
    /// (with every object shown).
    #[serde(default)]
    pub indirect_cells: u64,
    #[serde(default)]
    pub back_cells: u64,
    #[serde(default)]
    pub bounce_rays: u64,
    #[serde(default)]
    pub bounce_candidates: u64,
    #[serde(default)]
    pub bounce_escaped: u64,
    #[serde(default)]
    pub bounce_one_sided_backs: u64,
    #[serde(default)]
    pub bounce_lost: u64,
    /// Those lost rays, for a caller that can weigh them with a state's direct light
    /// (`relight bake` reports the share of bounced energy they lose); not stored.
    #[serde(skip)]
    pub bounce_lost_hits: Vec<indirect::LostHit>,
    /// What the unwrap made, when meshes were unwrapped (charts, texels per unit).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub unwrap: Option<crate::scene::UnwrapReport>,
}

impl BakeReport {
    /// Covered texels over atlas texels: how much of the atlas the charts fill, whatever
    /// made the UVs (gutters and dilated texels count as empty).
    pub fn fill_ratio(&self, atlas: AtlasSpec) -> f64 {
        self.covered_texels as f64 / atlas.texel_count().max(1) as f64
    }
}

/// Seconds each phase of one bake took: a measurement for the bake summary, never recorded.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct BakeTimings {
    /// Rasterizing every triangle into the atlas (`TexelMap`).
    pub texel_map: f64,
    /// Building the BVHs of the static and the toggleable geometry.
    pub bvh: f64,
    /// Bounced light's cells and gather table.
    pub bounced: f64,
    /// Direct light, tile by tile.
    pub direct: f64,
    /// Terms folded, pruned and laid out.
    pub assemble: f64,
    /// The whole bake.
    pub total: f64,
}

#[derive(Clone, Debug, PartialEq)]
pub struct Bake {
    pub atlas: AtlasSpec,
    pub options: BakeOptions,
    pub scene_hash: String,
    pub lights: Vec<BakedLight>,
    pub objects: Vec<ToggleableObject>,
    pub meshes: Vec<BakedMesh>,
    /// Owning mesh of each texel (u32::MAX: no mesh).
    pub texel_mesh: Vec<u32>,
    pub terms: Vec<Term>,
    pub base: Vec<Block>,
    pub data: Vec<f32>,
    /// Bounced light's gather table (None: direct light only).
    pub indirect: Option<Indirect>,
    pub report: BakeReport,
}

impl Bake {
    pub fn block_len(&self) -> usize {
        (self.atlas.tile_size * self.atlas.tile_size * 3) as usize
    }

    pub fn block(&self, block: &Block) -> &[f32] {
        let start = block.offset as usize;
        &self.data[start..start + self.block_len()]
    }

    /// The toggleable object owning a texel, if any.
    pub fn texel_object(&self, texel: usize) -> Option<u32> {
        self.meshes
            .get(self.texel_mesh[texel] as usize)
            .and_then(|m| m.object)
    }
}

impl crate::state::StateNames for Bake {
    fn light_names(&self) -> Vec<(&str, bool)> {
        self.lights
            .iter()
            .map(|l| (l.name.as_str(), l.is_static))
            .collect()
    }
    fn object_names(&self) -> Vec<&str> {
        self.objects.iter().map(|o| o.name.as_str()).collect()
    }
}

type TermKey = (u32, Condition);
/// One tile's bake: its (term, RGB block) pairs in key order, and the shadow rays it traced.
type TileOutput = (Vec<(TermKey, Vec<f32>)>, u64);

/// The units `bake` reports progress in: one per tile of direct light, and as many again
/// for bounced light's cells when there are bounces.
pub fn progress_units(scene: &Scene, options: &BakeOptions) -> u64 {
    let tiles = scene.atlas.tile_count() as u64;
    if options.bounces > 0 {
        2 * tiles
    } else {
        tiles
    }
}

/// Bakes every term of the scene. `progress` is called with the units just done (see
/// `progress_units`: a tile of direct light each, and bounced light's share).
pub fn bake(scene: &Scene, options: &BakeOptions, progress: &(dyn Fn(u64) + Sync)) -> Bake {
    bake_timed(scene, options, progress).0
}

/// `bake`, and how long each of its phases took.
pub fn bake_timed(
    scene: &Scene,
    options: &BakeOptions,
    progress: &(dyn Fn(u64) + Sync),
) -> (Bake, BakeTimings) {
    let started = std::time::Instant::now();
    let mut lap = started;
    let mut split = || {
        let now = std::time::Instant::now();
        let seconds = (now - lap).as_secs_f64();
        lap = now;
        seconds
    };
    let mut timings = BakeTimings::default();
    let texels = TexelMap::build(scene, options);
    timings.texel_map = split();
    let tracer = SceneTracer::new(scene);
    timings.bvh = split();
    let lighting = DirectLighting::new(scene, &texels, options);
    let emitter_object: Vec<Option<u32>> = scene
        .lights
        .iter()
        .map(|l| emitter_of(scene, &l.kind))
        .collect();
    let (indirect, indirect_stats) =
        bake_bounced(scene, options, &texels, &tracer, &lighting, progress);
    timings.bounced = split();
    let (gathered, shadow_rays) = bake_tiles(scene, &lighting, &tracer, &emitter_object, progress);
    timings.direct = split();
    let peaks = light_peaks(&gathered, scene.lights.len());
    let assembled = assemble_terms(scene, options, gathered);
    timings.assemble = split();
    let mut report = bake_report(scene, options, &texels, shadow_rays, &assembled.pruned);
    for (light, peak) in scene.lights.iter().zip(&peaks) {
        if *peak <= 0.0 {
            report.notes.push(format!(
                "light '{}' reaches no texel: it is outside its range of everything, points away, or is shadowed everywhere",
                light.name
            ));
        }
    }
    report.indirect_cells = indirect_stats.cells;
    report.bounce_rays = indirect_stats.bounce_rays;
    report.bounce_candidates = indirect_stats.candidates;
    report.bounce_escaped = indirect_stats.escaped;
    report.back_cells = indirect_stats.back_cells;
    report.bounce_one_sided_backs = indirect_stats.one_sided_backs;
    report.bounce_lost = indirect_stats.lost.len() as u64;
    report.bounce_lost_hits = indirect_stats.lost;
    let lights = baked_lights(
        scene,
        &emitter_object,
        &assembled.shadowed_static,
        &mut report.notes,
    );
    timings.total = started.elapsed().as_secs_f64();
    tracing::debug!("bake phases: {timings:?}");
    let bake = Bake {
        atlas: scene.atlas,
        options: options.clone(),
        scene_hash: scene.content_hash.clone(),
        lights,
        objects: scene.objects.clone(),
        meshes: scene
            .meshes
            .iter()
            .map(|m| BakedMesh {
                name: m.name.clone(),
                object: m.object,
                albedo: m.albedo,
                uv_scale_offset: m.uv_scale_offset,
                area: m.area,
            })
            .collect(),
        texel_mesh: texels.owner_mesh.clone(),
        terms: assembled.terms,
        base: assembled.base,
        data: assembled.data,
        indirect,
        report,
    };
    (bake, timings)
}

/// Bounced light's cells and gather table, when the options ask for bounces.
fn bake_bounced(
    scene: &Scene,
    options: &BakeOptions,
    texels: &TexelMap,
    tracer: &SceneTracer,
    lighting: &DirectLighting,
    progress: &(dyn Fn(u64) + Sync),
) -> (Option<Indirect>, indirect::IndirectStats) {
    if options.bounces == 0 {
        return (None, indirect::IndirectStats::default());
    }
    let light = cell_split::unshadowed_luminance(scene, texels, lighting);
    let layout = cells::CellLayout::build(
        scene,
        texels,
        tracer,
        options.indirect_cell,
        options.seed,
        lighting.ray_offset,
        lighting.far,
        &light,
    );
    let (indirect, stats) = indirect::bake_indirect(
        scene,
        texels,
        tracer,
        layout,
        options,
        scene.atlas.tile_count() as u64,
        progress,
    );
    (Some(indirect), stats)
}

/// Every (light, condition)'s RGB blocks, per tile in tile order.
type Gathered = BTreeMap<TermKey, Vec<(u32, Vec<f32>)>>;

/// Direct light, tile by tile in parallel, gathered per term in tile order (deterministic
/// whatever the thread order); and the shadow rays traced.
fn bake_tiles(
    scene: &Scene,
    lighting: &DirectLighting,
    tracer: &SceneTracer,
    emitter_object: &[Option<u32>],
    progress: &(dyn Fn(u64) + Sync),
) -> (Gathered, u64) {
    let atlas = scene.atlas;
    let tile_outputs: Vec<TileOutput> = (0..atlas.tile_count() as u32)
        .into_par_iter()
        .map(|tile| {
            let output = bake_tile(lighting, tracer, emitter_object, atlas, tile);
            progress(1);
            output
        })
        .collect();
    let mut shadow_rays = 0;
    let mut gathered: Gathered = BTreeMap::new();
    for (tile, (entries, rays)) in tile_outputs.into_iter().enumerate() {
        shadow_rays += rays;
        for (key, values) in entries {
            gathered.entry(key).or_default().push((tile as u32, values));
        }
    }
    (gathered, shadow_rays)
}

/// The bake's terms, base map and data, laid out.
struct Assembled {
    terms: Vec<Term>,
    base: Vec<Block>,
    data: Vec<f32>,
    /// Per light: static, and shadowed by a toggleable object (it keeps conditioned terms).
    shadowed_static: Vec<bool>,
    pruned: Pruned,
}

/// Folds static lights' unconditional light into the base map B, prunes, and lays every
/// term's blocks out in one data array (terms first, then the base map).
fn assemble_terms(scene: &Scene, options: &BakeOptions, gathered: Gathered) -> Assembled {
    let atlas = scene.atlas;
    let block_len = (atlas.tile_size * atlas.tile_size * 3) as usize;
    let mut data: Vec<f32> = Vec::new();
    let mut base_tiles: BTreeMap<u32, Vec<f32>> = BTreeMap::new();
    let mut terms = Vec::new();
    let mut shadowed_static = vec![false; scene.lights.len()];
    let light_peaks = light_peaks(&gathered, scene.lights.len());
    let mut pruned = Pruned::default();
    for ((light, condition), blocks) in gathered {
        let is_static = scene.lights[light as usize].is_static;
        if is_static && condition.is_unconditional() {
            // B(x) = Σ over static lights' unconditional terms: nobody can change them.
            for (tile, values) in blocks {
                let sum = base_tiles
                    .entry(tile)
                    .or_insert_with(|| vec![0.0; block_len]);
                sum.iter_mut().zip(&values).for_each(|(s, v)| *s += v);
            }
            continue;
        }
        let mut term = Term {
            light,
            condition,
            blocks: Vec::with_capacity(blocks.len()),
        };
        let limit = options.prune_threshold * light_peaks[light as usize];
        for (tile, values) in blocks {
            if options.prune_threshold > 0.0
                && values.iter().fold(0.0f32, |m, v| m.max(*v)) <= limit
            {
                pruned.add(tile, &values);
                continue;
            }
            term.blocks.push(Block {
                tile,
                offset: data.len() as u64,
            });
            data.extend_from_slice(&values);
        }
        if !term.blocks.is_empty() {
            shadowed_static[light as usize] |= is_static;
            terms.push(term);
        }
    }
    let mut base = Vec::with_capacity(base_tiles.len());
    for (tile, values) in base_tiles {
        base.push(Block {
            tile,
            offset: data.len() as u64,
        });
        data.extend_from_slice(&values);
    }
    Assembled {
        terms,
        base,
        data,
        shadowed_static,
        pruned,
    }
}

/// What the bake did, for its summary and the manifest (bounced light's figures aside).
fn bake_report(
    scene: &Scene,
    options: &BakeOptions,
    texels: &TexelMap,
    shadow_rays: u64,
    pruned: &Pruned,
) -> BakeReport {
    BakeReport {
        covered_texels: texels
            .source
            .iter()
            .enumerate()
            .filter(|(i, &s)| s as usize == *i)
            .count() as u64,
        dilated_texels: texels
            .source
            .iter()
            .enumerate()
            .filter(|(i, &s)| s != raster::NO_TEXEL && s as usize != *i)
            .count() as u64,
        shadow_rays,
        uv_layout: scene.report.uv_layout.clone(),
        overlapping_charts: scene
            .meshes
            .iter()
            .zip(&texels.overlapping_slots)
            .filter(|(_, &count)| count > 0)
            .map(|(mesh, &count)| (mesh.name.clone(), count))
            .collect(),
        shared_slots: texels.shared_slots,
        pruned_blocks: pruned.blocks,
        // Bounced light carries a direct-light error e on: each bounce is a mean of ρ × the
        // level below, so the total error is at most e · (1 + Σ_{k=1..N} ρ_max^k).
        pruned_error_bound: pruned.bound() * bounce_gain(scene, options),
        degenerate_triangles: scene.report.degenerate_triangles,
        zero_uv_area_triangles: scene.report.zero_uv_area_triangles,
        zero_uv_area_fraction: scene.report.zero_uv_area_fraction,
        notes: scene.report.notes.clone(),
        unwrap: scene.report.unwrap.clone(),
        ..BakeReport::default()
    }
}

/// The bake's record of every light; a note for each static light that keeps terms.
fn baked_lights(
    scene: &Scene,
    emitter_object: &[Option<u32>],
    shadowed_static: &[bool],
    notes: &mut Vec<String>,
) -> Vec<BakedLight> {
    scene
        .lights
        .iter()
        .enumerate()
        .map(|(i, light)| {
            if light.is_static && shadowed_static[i] {
                notes.push(format!(
                    "static light '{}' is shadowed by toggleable objects: it keeps its own conditioned terms (its unshadowed light is in the base map)",
                    light.name
                ));
            }
            let (position, direction) = match &light.kind {
                LightKind::Point { position, .. } => (Some(*position), None),
                LightKind::Spot { position, direction, .. } => (Some(*position), Some(*direction)),
                LightKind::Directional { direction, .. } => (None, Some(*direction)),
                LightKind::Area { .. } => (None, None),
            };
            BakedLight {
                name: light.name.clone(),
                kind: light.kind.name().to_string(),
                is_static: light.is_static,
                in_base: light.is_static && !shadowed_static[i],
                emission: light.emission,
                position,
                direction,
                emitter_object: emitter_object[i],
            }
        })
        .collect()
}

/// 1 + Σ_{k=1..N} ρ_max^k: how much N bounces can amplify an error in the direct light
/// (ρ_max the largest albedo channel of any mesh, or of any textured material's factor: a
/// texture ≤ 1 sampled per cell can exceed its mesh's mean, never its factor).
fn bounce_gain(scene: &Scene, options: &BakeOptions) -> f32 {
    let rho = scene
        .meshes
        .iter()
        .flat_map(|m| m.albedo)
        .chain(
            scene
                .materials
                .iter()
                .flat_map(|m| m.factor.truncate().to_array()),
        )
        .fold(0.0f32, f32::max);
    1.0 + (1..=options.bounces)
        .map(|k| rho.powi(k as i32))
        .sum::<f32>()
}

/// Each light's brightest texel value over all its terms (the scale pruning is relative to).
fn light_peaks(gathered: &Gathered, light_count: usize) -> Vec<f32> {
    let mut peaks = vec![0.0f32; light_count];
    for ((light, _), blocks) in gathered {
        for (_, values) in blocks {
            let peak = &mut peaks[*light as usize];
            *peak = values.iter().fold(*peak, |m, v| m.max(*v));
        }
    }
    peaks
}

/// What pruning dropped: per tile, per texel, the sum of the largest channel of dropped values.
#[derive(Default)]
struct Pruned {
    blocks: u64,
    per_tile: BTreeMap<u32, Vec<f32>>,
}

impl Pruned {
    fn add(&mut self, tile: u32, values: &[f32]) {
        self.blocks += 1;
        let sums = self
            .per_tile
            .entry(tile)
            .or_insert_with(|| vec![0.0; values.len() / 3]);
        for (sum, rgb) in sums.iter_mut().zip(values.chunks_exact(3)) {
            *sum += rgb[0].max(rgb[1]).max(rgb[2]);
        }
    }

    fn bound(&self) -> f32 {
        self.per_tile
            .values()
            .flatten()
            .fold(0.0f32, |m, v| m.max(*v))
    }
}

/// The toggleable object whose mesh emits an area light, if any (the light's P set).
pub fn emitter_of(scene: &Scene, kind: &LightKind) -> Option<u32> {
    match kind {
        LightKind::Area { mesh, .. } => scene.meshes[*mesh as usize].object,
        _ => None,
    }
}

/// One texel's accumulated light under one (light, condition).
struct TexelEntry {
    light: u32,
    condition: Condition,
    value: glam::Vec3,
}

fn bake_tile(
    lighting: &DirectLighting,
    tracer: &SceneTracer,
    emitter_object: &[Option<u32>],
    atlas: AtlasSpec,
    tile: u32,
) -> TileOutput {
    let size = atlas.tile_size;
    let (x0, y0) = atlas.tile_origin(tile);
    let mut tile_terms: BTreeMap<TermKey, Vec<f32>> = BTreeMap::new();
    let mut entries: Vec<TexelEntry> = Vec::new();
    let mut samples: Vec<direct_lighting::TexelSample> = Vec::new();
    let mut shadows = texel_shadows::TexelShadows::default();
    let mut rays = 0u64;
    for local_y in 0..size {
        for local_x in 0..size {
            let (x, y) = (x0 + local_x, y0 + local_y);
            if x >= atlas.width || y >= atlas.height {
                continue;
            }
            entries.clear();
            samples.clear();
            rays += lighting.for_each_sample((y * atlas.width + x) as usize, |sample| {
                samples.push(*sample)
            });
            shadows.trace(tracer, &samples, |sample, hits| {
                let present: &[u32] = match &emitter_object[sample.light as usize] {
                    Some(object) => std::slice::from_ref(object),
                    None => &[],
                };
                match entries.iter_mut().find(|e| {
                    e.light == sample.light
                        && e.condition.absent == hits
                        && e.condition.present == present
                }) {
                    Some(entry) => entry.value += sample.weighted_irradiance,
                    None => entries.push(TexelEntry {
                        light: sample.light,
                        condition: Condition {
                            present: present.to_vec(),
                            absent: hits.to_vec(),
                        },
                        value: sample.weighted_irradiance,
                    }),
                }
            });
            let local = ((local_y * size + local_x) * 3) as usize;
            for entry in entries.drain(..) {
                let values = tile_terms
                    .entry((entry.light, entry.condition))
                    .or_insert_with(|| vec![0.0; (size * size * 3) as usize]);
                values[local..local + 3].copy_from_slice(&entry.value.to_array());
            }
        }
    }
    (tile_terms.into_iter().collect(), rays)
}

//! Baking: the scene's direct light into condition-keyed terms.
//!
//! Every light sample a texel takes is a shadow ray; static geometry on it kills it, the set of
//! toggleable objects on it becomes its condition (docs/architecture.md). Samples of one light
//! with one condition are summed into a term: a sparse RGB map, stored only on the tiles where
//! it is non-zero. Static lights' unconditional terms fold into one base map B. The result,
//! `Bake`, holds every term, so any state's light map is a weighted sum of them.
//!
//! `rebake` is the independent reference: it traces one state's own scene directly.

pub mod assemble;
pub mod bilinear;
mod bvh_tracer;
pub mod cell_albedo;
pub mod cell_split;
pub mod cells;
pub mod condition;
pub mod direct_lighting;
pub mod direct_tiles;
mod discrete_distribution;
pub mod emitter;
pub use emitter::emitter_of;
pub mod indirect;
pub mod object_bounds;
mod options;
pub mod raster;
pub mod ray_spawn;
pub mod ray_tracer;
pub mod rebake;
pub mod sampled_light;
pub mod sampler;
pub mod shading_point;
pub mod shard;
pub mod spherical_triangle;
pub mod texel_shadows;
pub mod tracer;

use serde::{Deserialize, Serialize};

pub use condition::Condition;
pub use direct_lighting::DirectLighting;
pub use direct_tiles::{TermKey, TileOutput};
pub use indirect::Indirect;
pub use options::{BakeOptions, InvalidOptions, DEFAULT_BOUNCES};
pub use raster::TexelMap;
pub use rebake::rebake;

use crate::scene::{AtlasSpec, Scene, ToggleableObject};
use cells::{CellField, CellLayout};
use tracer::SceneTracer;

/// A tile's data for one term: `tile_size² × 3` floats (RGB) at `offset` in `Bake::data`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Block {
    /// The tile, an index in the atlas's tile order (`AtlasSpec::tile_origin`).
    pub tile: u32,
    /// Where the block's floats start in `Bake::data`: an index of floats, not of bytes.
    pub offset: u64,
}

/// Σ of one light's samples under one condition, sparse over tiles.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Term {
    /// The light whose samples it sums, an index into `Bake::lights`.
    pub light: u32,
    /// When it shows: the objects that must be present (P) and those that must be absent (A).
    pub condition: Condition,
    /// Its blocks, one per tile it is non-zero on (less those pruned), ascending by tile.
    pub blocks: Vec<Block>,
}

/// A light as the bake records it: its name and kind, whether it can change, what it emits
/// and where it is.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct BakedLight {
    /// The light's glTF node name: how states and the API address it.
    pub name: String,
    /// Its kind's name: `point`, `spot`, `directional` or `area` (`LightKind::name`).
    pub kind: String,
    /// Marked `relight_static`: nobody can change it at run time.
    pub is_static: bool,
    /// Static and shadowed by no toggleable object: wholly folded into the base map.
    pub in_base: bool,
    /// colour × intensity as authored (cd, lux; 1 for area lights).
    pub emission: [f32; 3],
    /// World-space position of a point or spot light (None for the other kinds).
    pub position: Option<[f32; 3]>,
    /// Unit vector a spot points along or a directional light travels along (None for point
    /// and area lights).
    pub direction: Option<[f32; 3]>,
    /// The toggleable object that emits it (an emissive toggleable mesh).
    pub emitter_object: Option<u32>,
}

/// A mesh as the bake records it: its name, its object, what it reflects and where its
/// charts are in the atlas.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct BakedMesh {
    /// The mesh's name, as the scene gives it.
    pub name: String,
    /// The toggleable object it belongs to, an index into `Bake::objects` (None: static).
    pub object: Option<u32>,
    /// Mean albedo, linear RGB (base colour factor × mean texture × mean vertex colour,
    /// weighted by area).
    pub albedo: [f32; 3],
    /// TEXCOORD_1 → atlas UV, `[su, sv, ou, ov]`: `atlas = uv · (su, sv) + (ou, ov)`.
    pub uv_scale_offset: [f32; 4],
    /// World surface area in scene units².
    pub area: f32,
}

/// What a bake did, for its summary and the manifest: texels covered, rays traced, what
/// pruning dropped, the scene's problems and bounced light's figures.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct BakeReport {
    /// Texels some triangle covers (dilated ones not counted).
    pub covered_texels: u64,
    /// Gutter texels that copy their nearest covered neighbour (dilation).
    pub dilated_texels: u64,
    /// Shadow rays traced for direct light: one per light sample that carries any light.
    pub shadow_rays: u64,
    /// Which light-map UV layout was used, and why (from the scene's report).
    pub uv_layout: String,
    /// (mesh, slots) where a mesh's own charts overlap.
    pub overlapping_charts: Vec<(String, u64)>,
    /// Slots claimed by triangles of two different meshes (charts of meshes touching).
    pub shared_slots: u64,
    /// Term blocks dropped by pruning, and the largest sum over one texel of what they held
    /// (lux at authored intensities, largest channel): no state's texel is off by more than
    /// this times the largest intensity multiplier in it.
    #[serde(default)]
    pub pruned_blocks: u64,
    /// The bound above: the largest per-texel sum of pruned values, times 1 + Σ_{k=1..N}
    /// ρ_max^k for the N bounces that carry it on (ρ_max: the largest albedo channel).
    #[serde(default)]
    pub pruned_error_bound: f32,
    /// Triangles with (near) zero world area, skipped by the baker.
    pub degenerate_triangles: usize,
    /// Triangles with zero area in light-map UV space: they get no texels.
    pub zero_uv_area_triangles: usize,
    /// The share of the surface on those triangles (world area).
    #[serde(default)]
    pub zero_uv_area_fraction: f64,
    /// Notes for the summary: the scene's, then the bake's (a light that reaches no texel, a
    /// static light shadowed by toggleable objects).
    pub notes: Vec<String>,
    /// Bounced light: cells (back cells among them), bounce rays, candidate vertices; rays
    /// that left the scene, met a one-sided surface's back, or met a surface but no cell
    /// (with every object shown).
    #[serde(default)]
    pub indirect_cells: u64,
    /// Of the cells, back cells (behind double-sided surfaces).
    #[serde(default)]
    pub back_cells: u64,
    /// Bounce rays traced, over all cells.
    #[serde(default)]
    pub bounce_rays: u64,
    /// Candidate vertices recorded (a ray past toggleable objects has several).
    #[serde(default)]
    pub bounce_candidates: u64,
    /// Bounce rays that left the scene.
    #[serde(default)]
    pub bounce_escaped: u64,
    /// Bounce rays whose first hit is the back of a one-sided surface (black).
    #[serde(default)]
    pub bounce_one_sided_backs: u64,
    /// Bounce rays that met a surface but no cell there (`bounce_lost_hits`).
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
    /// Laying bounced light's cells out (`CellLayout::build`: texel points, gather probe,
    /// grouping, stencils).
    pub layout: f64,
    /// Bounced light's gather table: the cells' bounce rays.
    pub bounced: f64,
    /// Direct light, tile by tile.
    pub direct: f64,
    /// Terms folded, pruned and laid out.
    pub assemble: f64,
    /// The whole bake.
    pub total: f64,
}

/// A baked scene: every light's condition-keyed terms and the base map, as sparse RGB blocks
/// over the atlas's tiles, with what composing any state needs (lights, objects, meshes,
/// the texels' owners, bounced light's gather table).
#[derive(Clone, Debug, PartialEq)]
pub struct Bake {
    /// The light-map atlas: its size, tile size and pages.
    pub atlas: AtlasSpec,
    /// The options it was baked with.
    pub options: BakeOptions,
    /// The baked scene's `Scene::content_hash` (xxh3-64 of its files, as hex).
    pub scene_hash: String,
    /// Every light, in the scene's order (terms and states index it).
    pub lights: Vec<BakedLight>,
    /// The toggleable objects, in the scene's order (conditions and visibility flags index
    /// it).
    pub objects: Vec<ToggleableObject>,
    /// Every mesh, in the scene's order (`texel_mesh` indexes it).
    pub meshes: Vec<BakedMesh>,
    /// Owning mesh of each texel (u32::MAX: no mesh).
    pub texel_mesh: Vec<u32>,
    /// Every term that kept a block, sorted by (light, condition).
    pub terms: Vec<Term>,
    /// The base map B's blocks (static lights' unconditional light), ascending by tile.
    pub base: Vec<Block>,
    /// Every block's texels, `tile_size² × 3` floats each: linear RGB irradiance in lux at
    /// authored intensities, the terms' blocks first, then the base map's.
    pub data: Vec<f32>,
    /// Bounced light's gather table (None: direct light only).
    pub indirect: Option<Indirect>,
    /// What the bake did: texels, rays, pruning, bounced light's figures and notes.
    pub report: BakeReport,
}

impl Bake {
    /// Floats in one block: `tile_size² × 3`, RGB per texel.
    pub fn block_len(&self) -> usize {
        (self.atlas.tile_size * self.atlas.tile_size * 3) as usize
    }

    pub(crate) fn block(&self, block: &Block) -> &[f32] {
        let start = block.offset as usize;
        &self.data[start..start + self.block_len()]
    }

    /// Per mesh, the atlas pages its texels are on (ascending; `[0]` for one page).
    pub fn mesh_pages(&self) -> Vec<Vec<u32>> {
        let atlas = self.atlas;
        if atlas.pages <= 1 {
            return vec![vec![0]; self.meshes.len()];
        }
        let page_texels = (atlas.width as usize * atlas.page_height() as usize).max(1);
        let mut on_page = vec![vec![false; atlas.pages as usize]; self.meshes.len()];
        for (texel, &mesh) in self.texel_mesh.iter().enumerate() {
            if let Some(flag) = on_page
                .get_mut(mesh as usize)
                .and_then(|pages| pages.get_mut(texel / page_texels))
            {
                *flag = true;
            }
        }
        on_page
            .into_iter()
            .map(|pages| {
                (0..pages.len() as u32)
                    .filter(|&p| pages[p as usize])
                    .collect()
            })
            .collect()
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

/// The units `bake` reports progress in, stage by stage: one per tile of direct light, and
/// as many again for bounced light's cells when there are bounces.
pub fn progress_stages(scene: &Scene, options: &BakeOptions) -> Vec<(&'static str, u64)> {
    let tiles = scene.atlas.tile_count() as u64;
    let mut stages = vec![("direct light", tiles)];
    if options.bounces > 0 {
        stages.push(("bounced light", tiles));
    }
    stages
}

/// All the units `bake` reports (`progress_stages`, summed).
pub fn progress_units(scene: &Scene, options: &BakeOptions) -> u64 {
    progress_stages(scene, options)
        .iter()
        .map(|(_, units)| units)
        .sum()
}

/// Bakes every term of the scene. `progress` is called with the units just done (see
/// `progress_units`: a tile of direct light each, and bounced light's share).
pub fn bake(scene: &Scene, options: &BakeOptions, progress: &(dyn Fn(u64) + Sync)) -> Bake {
    bake_timed(scene, options, progress).0
}

/// `bake`, and how long each of its phases took. The stages, which `shard` runs apart:
/// plan (texel map, BVHs, lights), trace the tiles' direct light, lay out the bounce cells
/// (cut by the tiles' unshadowed light), trace the cells' bounce rays, assemble.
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
    let tracer = Box::new(SceneTracer::new(scene));
    timings.bvh = split();
    let plan = Plan::from_parts(scene, options, texels, tracer);
    let lighting = plan.lighting();
    let all_tiles: Vec<u32> = (0..scene.atlas.tile_count() as u32).collect();
    let tiles = plan.trace_tiles(&lighting, &all_tiles, progress);
    timings.direct = split();
    let bounced = plan.bounces().then(|| {
        let layout = plan.layout(
            &lighting,
            &direct_tiles::unshadowed_map(scene.atlas, &tiles),
        );
        timings.layout = split();
        let all_cells: Vec<u32> = (0..layout.field.cell_count() as u32).collect();
        let units = scene.atlas.tile_count() as u64;
        let cells = plan.trace_cells(&layout, &all_cells, units, progress);
        (layout.field, cells)
    });
    timings.bounced = split();
    let bake = plan.assemble(tiles, bounced);
    timings.assemble = split();
    timings.total = started.elapsed().as_secs_f64();
    tracing::debug!("bake phases: {timings:?}");
    (bake, timings)
}

/// What every stage of a bake starts from, and any machine builds the same from the scene
/// and the options: the texel map, the BVHs, and which object emits each light.
pub struct Plan<'a> {
    /// The scene baked.
    pub scene: &'a Scene,
    /// The options it is baked with.
    pub options: &'a BakeOptions,
    /// The scene's texel map, built from the options (`TexelMap::build`).
    pub texels: TexelMap,
    /// The geometry's tracer (the BVHs, `SceneTracer`, unless `with_tracer` chose another).
    pub tracer: Box<dyn ray_tracer::Tracer>,
    /// Per light, the toggleable object that emits it (an emissive toggleable mesh).
    pub emitter_object: Vec<Option<u32>>,
}

impl<'a> Plan<'a> {
    /// The plan of a bake of `scene` with `options`, tracing through the BVHs
    /// (`SceneTracer`).
    pub fn new(scene: &'a Scene, options: &'a BakeOptions) -> Plan<'a> {
        let texels = TexelMap::build(scene, options);
        let tracer = Box::new(SceneTracer::new(scene));
        Plan::from_parts(scene, options, texels, tracer)
    }

    /// A plan tracing through `tracer` (any implementation of `ray_tracer::Tracer` over the
    /// scene's geometry) instead of the BVHs.
    pub fn with_tracer(
        scene: &'a Scene,
        options: &'a BakeOptions,
        tracer: Box<dyn ray_tracer::Tracer>,
    ) -> Plan<'a> {
        Plan::from_parts(scene, options, TexelMap::build(scene, options), tracer)
    }

    fn from_parts(
        scene: &'a Scene,
        options: &'a BakeOptions,
        texels: TexelMap,
        tracer: Box<dyn ray_tracer::Tracer>,
    ) -> Plan<'a> {
        Plan {
            scene,
            options,
            texels,
            tracer,
            emitter_object: emitter_objects(scene),
        }
    }

    /// Whether the bake has bounced light.
    pub fn bounces(&self) -> bool {
        self.options.bounces > 0
    }

    /// The lights' samplers over the texel map.
    pub fn lighting(&self) -> DirectLighting<'_> {
        DirectLighting::new(self.scene, &self.texels, self.options)
    }

    /// Direct light of `tiles`, in the order given; `progress(1)` per tile.
    pub fn trace_tiles(
        &self,
        lighting: &DirectLighting,
        tiles: &[u32],
        progress: &(dyn Fn(u64) + Sync),
    ) -> Vec<TileOutput> {
        direct_tiles::TileTracer {
            lighting,
            tracer: self.tracer.as_ref(),
            emitter_object: &self.emitter_object,
            unshadowed: cell_split::UnshadowedLight::new(self.scene),
        }
        .trace(tiles, progress)
    }

    /// The bounce cells, cut where the atlas's unshadowed light (`unshadowed`, texel order,
    /// from every tile) changes sharply.
    pub fn layout(&self, lighting: &DirectLighting, unshadowed: &[f32]) -> CellLayout<'_> {
        CellLayout::build(
            self.scene,
            &self.texels,
            self.tracer.as_ref(),
            self.options.indirect_cell,
            self.options.seed,
            lighting.ray_offset,
            lighting.far,
            unshadowed,
        )
    }

    /// The bounce cells `field`, laid out before (`layout`, on this plan's scene and options,
    /// maybe on another machine), made ready to trace again without laying them out
    /// (`CellLayout::from_field`); `probe_rays` as their layout counted them.
    pub fn layout_from_field(
        &self,
        lighting: &DirectLighting,
        field: CellField,
        probe_rays: u64,
    ) -> CellLayout<'_> {
        CellLayout::from_field(
            self.scene,
            &self.texels,
            self.tracer.as_ref(),
            field,
            probe_rays,
            self.options.seed,
            lighting.ray_offset,
            lighting.far,
        )
    }

    /// Bounce rays of `cells` of `layout`, in the order given, as a shard stores them;
    /// reports `progress_units` in all, spread over them.
    pub fn trace_cells(
        &self,
        layout: &CellLayout,
        cells: &[u32],
        progress_units: u64,
        progress: &(dyn Fn(u64) + Sync),
    ) -> shard::ShardCells {
        indirect::CellRays {
            scene: self.scene,
            texels: &self.texels,
            tracer: self.tracer.as_ref(),
            layout,
            samples: self.options.indirect_samples,
        }
        .trace(cells, progress_units, progress)
    }

    /// The bake from every tile's output (tile order) and, with bounces, the cells' layout
    /// (`CellLayout::field`) and every cell's bounce rays, traced in cell order.
    pub fn assemble(
        &self,
        tiles: Vec<TileOutput>,
        bounced: Option<(CellField, shard::ShardCells)>,
    ) -> Bake {
        assemble_parts(
            self.scene,
            self.options,
            &self.texels,
            &self.emitter_object,
            tiles,
            bounced.map(|(field, cells)| (field, CellsTraced::Outputs(cells))),
        )
    }
}

/// Per light of `scene`, the toggleable object that emits it (an emissive toggleable mesh).
pub(crate) fn emitter_objects(scene: &Scene) -> Vec<Option<u32>> {
    scene
        .lights
        .iter()
        .map(|l| emitter_of(scene, &l.kind))
        .collect()
}

/// `Plan::assemble` from the parts of a plan assembling needs: no tracer, so a merge of
/// shards (`shard::merge`) builds no BVH.
pub(crate) fn assemble_parts(
    scene: &Scene,
    options: &BakeOptions,
    texels: &TexelMap,
    emitter_object: &[Option<u32>],
    tiles: Vec<TileOutput>,
    bounced: Option<(CellField, CellsTraced)>,
) -> Bake {
    let bounced = bounced.map(|(field, cells)| match cells {
        CellsTraced::Outputs(cells) => {
            let (table, stats) = shard::gather(vec![cells], field.cell_count());
            indirect::indirect_of_table(scene, texels, field, options, table, stats)
        }
        CellsTraced::Table(table, stats) => {
            indirect::indirect_of_table(scene, texels, field, options, table, stats)
        }
    });
    assemble::assemble_bake(scene, options, texels, tiles, bounced, emitter_object)
}

/// The cells' bounce rays as `assemble_parts` is given them: every cell's, traced in cell
/// order on this machine, or their gather table made already (`shard::merge`).
pub(crate) enum CellsTraced {
    Outputs(shard::ShardCells),
    Table(indirect::GatherTable, indirect::IndirectStats),
}

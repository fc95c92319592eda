//! Bounced light's bake: where every cell's bounce rays land, and under which condition.
//!
//! Irradiance from one more bounce at a cell c, with cosine-distributed rays (pdf cos θ/π),
//! is E_{k+1}(c) = 1/M Σ_j ρ(y_j) · E_k(y_j): the albedo at the point y_j the ray reaches,
//! times the irradiance there (docs/architecture.md, "Bounced light"). E_0 is the direct
//! light map, read per cell. Emission seen by a bounce ray is not counted: direct light
//! already samples every emitter (next-event estimation).
//!
//! Which point a ray reaches depends on the state. A ray that passes toggleable objects
//! t₁…t_k (nearest first) before its first static hit y has k + 1 candidate vertices: the
//! first hit on tᵢ, which exists iff tᵢ is shown and t₁…tᵢ₋₁ are hidden (P = {tᵢ}, A =
//! {t₁…tᵢ₋₁}), and y, which exists iff all of them are hidden (A = {t₁…t_k}). Recording
//! every candidate with its condition makes the table serve every state exactly: under state
//! E the entries whose condition holds are the hits a rebake of E finds with the same rays.
//! Every bounce reads the same table, so every segment of a multi-bounce path is conditioned
//! exactly, not only the first.
//!
//! The table is linear in the direct light, so light changes (on/off, intensity, colour)
//! carry their bounced light with them for any number of bounces.

use std::hash::Hasher;

use rayon::prelude::*;

use super::cells::{CellField, CellLayout, Landing};
use super::condition::Condition;
use super::raster::{TexelMap, NO_TEXEL};
use super::ray_tracer::Tracer;
use super::shard::{ShardCells, ShardCellsBuilder};
use super::BakeOptions;
use crate::scene::Scene;

/// `count` of a cell's M bounce rays reach cell `source` under condition `condition`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct GatherEntry {
    /// The cell the rays reach (back cells included).
    pub source: u32,
    /// The condition under which they reach it, an index into `Indirect::conditions`.
    pub condition: u32,
    /// How many of the cell's M rays reach it so.
    pub count: u32,
}

/// Everything composing bounced light needs.
#[derive(Clone, Debug, PartialEq)]
pub struct Indirect {
    /// Bounces composed (1 = light reflected once before it reaches a texel).
    pub bounces: u32,
    /// Bounce rays per cell (M).
    pub samples_per_cell: u32,
    /// The cells, the cell of each texel and how each texel reads them.
    pub field: CellField,
    /// Albedo of each cell's surface, linear RGB.
    pub cell_albedo: Vec<[f32; 3]>,
    /// The distinct conditions entries refer to.
    pub conditions: Vec<Condition>,
    /// Cell c's entries are `entries[entry_start[c] .. entry_start[c + 1]]`.
    pub entry_start: Vec<u32>,
    /// Every cell's entries, cell after cell, each cell's sorted by source then condition.
    pub entries: Vec<GatherEntry>,
}

impl Indirect {
    pub(crate) fn cell_entries(&self, cell: usize) -> &[GatherEntry] {
        &self.entries[self.entry_start[cell] as usize..self.entry_start[cell + 1] as usize]
    }

    /// Bytes of the cells, the per-texel cell index and the stencils.
    pub fn field_bytes(&self) -> u64 {
        let field = &self.field;
        (field.cell_mesh.len() * 4
            + self.cell_albedo.len() * 12
            + field.texel_cell.len() * 4
            + field.stencils.len() * 24) as u64
    }

    /// Bytes of the gather table: entries, offsets and conditions.
    pub fn table_bytes(&self) -> u64 {
        (self.entry_start.len() * 4
            + self.entries.len() * 12
            + self
                .conditions
                .iter()
                .map(|c| 8 + 4 * (c.present.len() + c.absent.len()))
                .sum::<usize>()) as u64
    }

    /// Bytes this takes in memory and on disk (the arrays' payloads).
    pub fn data_bytes(&self) -> u64 {
        self.field_bytes() + self.table_bytes()
    }
}

/// What baking bounced light did, for the report. Where a ray ends is taken with every
/// object shown: its first hit then.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct IndirectStats {
    /// Cells in the layout, back cells among them (left 0 in one cell's stats).
    pub cells: u64,
    /// Of them, back cells (behind double-sided surfaces).
    pub back_cells: u64,
    /// Bounce rays traced: M per cell, less those `CellLayout::bounce_ray` gives none for.
    pub bounce_rays: u64,
    /// Candidate vertices recorded (a ray past toggleable objects has several).
    pub candidates: u64,
    /// Rays that left the scene (no surface ahead).
    pub escaped: u64,
    /// Rays whose first hit is the back of a one-sided surface (black by definition).
    pub one_sided_backs: u64,
    /// Rays that met a surface but no cell there: the light they would carry is lost.
    pub lost: Vec<LostHit>,
}

/// A bounce ray that met a surface and found no cell there: the cell it left, the atlas
/// texel under its hit (`NO_TEXEL` when off every chart) and the albedo there, so that a
/// caller holding a state's direct light can say how much bounced energy such rays lose.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LostHit {
    /// The cell the ray left.
    pub cell: u32,
    /// The texel under the hit (its source texel in a gutter), or `NO_TEXEL` off every chart.
    pub texel: u32,
    /// The albedo of the triangle hit, linear RGB.
    pub albedo: [f32; 3],
}

/// What tracing cells' bounce rays needs: the scene, its texel map and tracer, the cells,
/// and the rays per cell (M).
pub(crate) struct CellRays<'a> {
    pub scene: &'a Scene,
    pub texels: &'a TexelMap,
    pub tracer: &'a dyn Tracer,
    pub layout: &'a CellLayout<'a>,
    pub samples: u32,
}

/// Cells traced in parallel at a time before their candidates join the compact table: one
/// candidate as traced is (source, `Condition`, count), 64 bytes, and as stored 12, so only a
/// chunk of cells ever holds the first form (a million cells' would be tens of GB).
const CELLS_PER_CHUNK: usize = 4096;

impl CellRays<'_> {
    /// Traces `cells` in parallel, chunk by chunk; their candidates in the order given, in
    /// the compact form a shard stores (`ShardCells`). Reports `progress_units` in all,
    /// spread over the cells given.
    pub fn trace(
        &self,
        cells: &[u32],
        progress_units: u64,
        progress: &(dyn Fn(u64) + Sync),
    ) -> ShardCells {
        // The i-th cell reports the units ⌊(i+1)·U/C⌋ − ⌊i·U/C⌋, so all together report U.
        let units_through = |done: u64| done * progress_units / cells.len().max(1) as u64;
        let mut built = ShardCellsBuilder::with_capacity(cells.len());
        for (chunk_index, chunk) in cells.chunks(CELLS_PER_CHUNK).enumerate() {
            let first = chunk_index * CELLS_PER_CHUNK;
            let traced: Vec<CellCandidates> = chunk
                .par_iter()
                .enumerate()
                .map(|(offset, &cell)| {
                    let traced = cell_candidates(
                        self.scene,
                        self.texels,
                        self.tracer,
                        self.layout,
                        cell,
                        self.samples,
                    );
                    let position = (first + offset) as u64;
                    let units = units_through(position + 1) - units_through(position);
                    if units > 0 {
                        progress(units);
                    }
                    traced
                })
                .collect();
            for (&cell, (candidates, stats)) in chunk.iter().zip(traced) {
                built.push_cell(cell, candidates, stats);
            }
        }
        if cells.is_empty() {
            progress(progress_units);
        }
        built.finish()
    }
}

/// A gather table in the making: `Indirect`'s conditions, entry offsets and entries.
pub(crate) struct GatherTable {
    pub conditions: Vec<Condition>,
    pub entry_start: Vec<u32>,
    pub entries: Vec<GatherEntry>,
}

/// The bounce table of `field`'s cells from their gather table (in cell order, conditions
/// numbered in the order the entries first name them) and their rays' `stats` (whose cell
/// counts are set here).
pub(crate) fn indirect_of_table(
    scene: &Scene,
    texels: &TexelMap,
    field: CellField,
    options: &BakeOptions,
    table: GatherTable,
    mut stats: IndirectStats,
) -> (Indirect, IndirectStats) {
    stats.cells = field.cell_count() as u64;
    stats.back_cells = field.back_of.len() as u64;
    let cell_albedo = super::cell_albedo::cell_albedo(scene, texels, &field);
    (
        Indirect {
            bounces: options.bounces,
            samples_per_cell: options.indirect_samples,
            field,
            cell_albedo,
            conditions: table.conditions,
            entry_start: table.entry_start,
            entries: table.entries,
        },
        stats,
    )
}

/// A multiply-rotate hasher (FxHash's) for the conditions' interning: far cheaper than
/// SipHash on a few object ids, and only ever hashes the bake's own conditions.
#[derive(Default)]
pub(crate) struct FoldHasher(u64);

impl FoldHasher {
    fn add(&mut self, word: u64) {
        self.0 = (self.0.rotate_left(5) ^ word).wrapping_mul(0x517c_c1b7_2722_0a95);
    }
}

impl Hasher for FoldHasher {
    fn finish(&self) -> u64 {
        self.0
    }

    fn write(&mut self, bytes: &[u8]) {
        for chunk in bytes.chunks(8) {
            let mut word = [0u8; 8];
            word[..chunk.len()].copy_from_slice(chunk);
            self.add(u64::from_le_bytes(word));
        }
    }

    fn write_u32(&mut self, value: u32) {
        self.add(value as u64);
    }

    fn write_usize(&mut self, value: usize) {
        self.add(value as u64);
    }
}

/// One cell's candidate vertices over its M rays, merged: (source cell, condition, count),
/// sorted by source then condition; and what its rays did.
pub(crate) type CellCandidates = (Vec<(u32, Condition, u32)>, IndirectStats);

/// One cell's candidate vertices over its M rays, merged: (source cell, condition, count),
/// sorted by source then condition.
fn cell_candidates(
    scene: &Scene,
    texels: &TexelMap,
    tracer: &dyn Tracer,
    layout: &CellLayout,
    cell: u32,
    samples: u32,
) -> CellCandidates {
    let mut found: Vec<(u32, Condition)> = Vec::new();
    let mut stats = IndirectStats::default();
    let rays: Vec<obvhs::ray::Ray> = (0..samples)
        .filter_map(|j| layout.bounce_ray(scene, texels, cell, j))
        .collect();
    stats.bounce_rays = rays.len() as u64;
    tracer.bounce_batch(&rays, &mut |index, fixed, hits| {
        let ray = rays[index];
        // The first hit with every object shown: the nearest toggleable one, else the fixed.
        match hits.first().map(|h| h.hit).or(fixed) {
            None => stats.escaped += 1,
            Some(first) => match layout.landing(scene, texels, &ray, first.triangle, first.t) {
                Landing::Cell(_) => {}
                Landing::OneSidedBack => stats.one_sided_backs += 1,
                Landing::NoCell => stats.lost.push(LostHit {
                    cell,
                    texel: texel_under(scene, texels, &ray, first.triangle, first.t),
                    albedo: scene.triangles[first.triangle as usize].albedo.to_array(),
                }),
            },
        }
        let mut passed: Vec<u32> = Vec::with_capacity(hits.len());
        for object_hit in hits {
            let source = layout.hit_cell(
                scene,
                texels,
                &ray,
                object_hit.hit.triangle,
                object_hit.hit.t,
            );
            if let Some(source) = source {
                let mut absent = passed.clone();
                absent.sort_unstable();
                found.push((
                    source,
                    Condition {
                        present: vec![object_hit.object],
                        absent,
                    },
                ));
            }
            passed.push(object_hit.object);
        }
        if let Some(hit) = fixed {
            if let Some(source) = layout.hit_cell(scene, texels, &ray, hit.triangle, hit.t) {
                passed.sort_unstable();
                found.push((
                    source,
                    Condition {
                        present: Vec::new(),
                        absent: passed,
                    },
                ));
            }
        }
    });
    stats.candidates = found.len() as u64;
    found.sort_unstable();
    let mut merged: Vec<(u32, Condition, u32)> = Vec::with_capacity(found.len());
    for (source, condition) in found {
        match merged.last_mut() {
            Some(last) if last.0 == source && last.1 == condition => last.2 += 1,
            _ => merged.push((source, condition, 1)),
        }
    }
    (merged, stats)
}

/// The atlas texel under a hit on `triangle` at distance `t` (its source texel if a gutter),
/// or `NO_TEXEL`.
fn texel_under(
    scene: &Scene,
    texels: &TexelMap,
    ray: &obvhs::ray::Ray,
    triangle: u32,
    t: f32,
) -> u32 {
    let surface = &scene.triangles[triangle as usize];
    let point = glam::Vec3::from(ray.origin + ray.direction * t);
    let uv = surface.atlas_uv_at(surface.barycentric(point));
    let (width, height) = (texels.atlas.width, texels.atlas.height);
    let x = (uv.x * width as f32).floor();
    let y = (uv.y * height as f32).floor();
    if !(x >= 0.0 && y >= 0.0 && x < width as f32 && y < height as f32) {
        return NO_TEXEL;
    }
    texels.source[y as usize * width as usize + x as usize]
}

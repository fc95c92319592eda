//! The last stage of a bake: the tiles' direct light and the cells' gather table, traced on
//! one machine or on many (`shard`), become one `Bake`. Static lights' unconditional light
//! folds into the base map B, faint blocks are pruned, every term's blocks are laid out in
//! one data array, and the report is written. Everything here runs in tile and cell order,
//! so the same pieces give the same bake, bit for bit, however they were traced.

use std::collections::BTreeMap;

use super::direct_tiles::{TermKey, TileOutput};
use super::indirect::{Indirect, IndirectStats};
use super::raster::{self, TexelMap};
use super::{Bake, BakeOptions, BakeReport, BakedLight, BakedMesh, Block, Term};
use crate::scene::{LightKind, Scene};

/// Every (light, condition)'s RGB blocks, per tile in tile order.
type Gathered = BTreeMap<TermKey, Vec<(u32, Vec<f32>)>>;

/// The bake of `scene` from every tile's direct light (`tiles`, in tile order) and, with
/// bounces, the bounced light's table and what tracing it did.
pub fn assemble_bake(
    scene: &Scene,
    options: &BakeOptions,
    texels: &TexelMap,
    tiles: Vec<TileOutput>,
    bounced: Option<(Indirect, IndirectStats)>,
    emitter_object: &[Option<u32>],
) -> Bake {
    let mut shadow_rays = 0;
    let mut gathered: Gathered = BTreeMap::new();
    for output in tiles {
        shadow_rays += output.shadow_rays;
        for (key, values) in output.terms {
            gathered.entry(key).or_default().push((output.tile, values));
        }
    }
    let peaks = light_peaks(&gathered, scene.lights.len());
    let assembled = assemble_terms(scene, options, gathered);
    let mut report = bake_report(scene, options, texels, shadow_rays, &assembled.pruned);
    for (light, peak) in scene.lights.iter().zip(&peaks) {
        if *peak <= 0.0 {
            report.notes.push(format!(
                "light '{}' reaches no texel: it is outside its range of everything, points away, or is shadowed everywhere",
                light.name
            ));
        }
    }
    let (indirect, indirect_stats) = match bounced {
        Some((indirect, stats)) => (Some(indirect), stats),
        None => (None, IndirectStats::default()),
    };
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
        emitter_object,
        &assembled.shadowed_static,
        &mut report.notes,
    );
    Bake {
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
    }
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

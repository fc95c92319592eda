//! The direct-light stage of a bake: tiles traced one by one, each a pure function of its
//! tile, so that any set of tiles can be traced on any machine (`shard`) and gathered after.
//!
//! Every light sample a texel takes is a shadow ray; static geometry on it kills it, the set
//! of toggleable objects on it becomes its condition. A tile's output is, per (light,
//! condition), the RGB block of its texels' summed samples, the shadow rays it traced, and
//! per texel the unshadowed luminance of its first slot that cuts bounce cells
//! (`cell_split::UnshadowedLight`, summed on the way: no second pass over the samples).

use std::collections::BTreeMap;

use rayon::prelude::*;

use super::cell_split::UnshadowedLight;
use super::condition::Condition;
use super::direct_lighting::{self, DirectLighting};
use super::ray_tracer::{ShadowRay, Tracer};
use crate::scene::AtlasSpec;

/// A term's key: (light, condition).
pub type TermKey = (u32, Condition);

/// One tile's direct light.
#[derive(Clone, Debug, PartialEq)]
pub struct TileOutput {
    /// The tile, an index in the atlas's tile order.
    pub tile: u32,
    /// Its (term, RGB block of `tile_size² × 3`) pairs, in key order.
    pub terms: Vec<(TermKey, Vec<f32>)>,
    /// Shadow rays its texels traced: one per light sample that carries any light.
    pub shadow_rays: u64,
    /// Per texel (tile order, `tile_size²`; 0 past the atlas's edge), the unshadowed
    /// luminance `cell_split` cuts cells by.
    pub unshadowed: Vec<f32>,
}

/// What tracing tiles needs, shared by all of them.
pub(crate) struct TileTracer<'a> {
    pub lighting: &'a DirectLighting<'a>,
    pub tracer: &'a dyn Tracer,
    /// Per light, the toggleable object that emits it (its terms' P set).
    pub emitter_object: &'a [Option<u32>],
    pub unshadowed: UnshadowedLight,
}

impl TileTracer<'_> {
    /// Traces `tiles` in parallel; their outputs in the order given. `progress(1)` per tile.
    pub fn trace(&self, tiles: &[u32], progress: &(dyn Fn(u64) + Sync)) -> Vec<TileOutput> {
        tiles
            .par_iter()
            .map(|&tile| {
                let output = self.trace_tile(tile);
                progress(1);
                output
            })
            .collect()
    }

    /// One tile's direct light.
    pub fn trace_tile(&self, tile: u32) -> TileOutput {
        let atlas: AtlasSpec = self.lighting.texels.atlas;
        let size = atlas.tile_size;
        let (x0, y0) = atlas.tile_origin(tile);
        let mut tile_terms: BTreeMap<TermKey, Vec<f32>> = BTreeMap::new();
        let mut unshadowed = vec![0.0f32; (size * size) as usize];
        let mut entries: Vec<TexelEntry> = Vec::new();
        let mut samples: Vec<direct_lighting::TexelSample> = Vec::new();
        let mut shadow_rays: Vec<ShadowRay> = Vec::new();
        let mut rays = 0u64;
        for local_y in 0..size {
            for local_x in 0..size {
                let (x, y) = (x0 + local_x, y0 + local_y);
                if x >= atlas.width || y >= atlas.height {
                    continue;
                }
                let texel = (y * atlas.width + x) as usize;
                entries.clear();
                samples.clear();
                rays += self
                    .lighting
                    .for_each_sample(texel, |sample| samples.push(*sample));
                let own_mesh = self.lighting.texels.owner_mesh[texel];
                let mut unshadowed_sum = glam::Vec3::ZERO;
                for sample in &samples {
                    self.unshadowed.add(&mut unshadowed_sum, own_mesh, sample);
                }
                unshadowed[(local_y * size + local_x) as usize] =
                    UnshadowedLight::luminance(unshadowed_sum);
                shadow_rays.clear();
                shadow_rays.extend(samples.iter().map(|sample| ShadowRay {
                    ray: sample.ray,
                    group: sample.light,
                }));
                // Consecutive samples mostly share their entry (one light's unoccluded
                // samples), so the last one matched is tried first.
                let mut last = 0usize;
                self.tracer.shadow_batch(&shadow_rays, &mut |index, hits| {
                    let sample = &samples[index];
                    let found = match entries.get(last) {
                        Some(entry) if entry.holds(sample.light, hits) => Some(last),
                        _ => entries.iter().position(|e| e.holds(sample.light, hits)),
                    };
                    match found {
                        Some(at) => {
                            entries[at].value += sample.weighted_irradiance;
                            last = at;
                        }
                        None => {
                            // A light's P set is its emitter object, whatever the sample.
                            let present = match self.emitter_object[sample.light as usize] {
                                Some(object) => vec![object],
                                None => Vec::new(),
                            };
                            last = entries.len();
                            entries.push(TexelEntry {
                                light: sample.light,
                                condition: Condition {
                                    present,
                                    absent: hits.to_vec(),
                                },
                                value: sample.weighted_irradiance,
                            });
                        }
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
        TileOutput {
            tile,
            terms: tile_terms.into_iter().collect(),
            shadow_rays: rays,
            unshadowed,
        }
    }
}

/// One texel's accumulated light under one (light, condition).
struct TexelEntry {
    light: u32,
    condition: Condition,
    value: glam::Vec3,
}

impl TexelEntry {
    /// Whether a sample of `light` whose shadow ray met the toggleable objects `hits` adds
    /// to this entry (the P set follows from the light). The ids are compared one by one:
    /// they are few, mostly none, and a `memcmp` call per sample cost a third of the bake.
    #[inline]
    fn holds(&self, light: u32, hits: &[u32]) -> bool {
        let absent = &self.condition.absent;
        self.light == light
            && absent.len() == hits.len()
            && absent.iter().zip(hits).all(|(a, b)| a == b)
    }
}

/// The atlas's unshadowed luminance (texel order) from every tile's output.
pub fn unshadowed_map<'a>(
    atlas: AtlasSpec,
    tiles: impl IntoIterator<Item = &'a TileOutput>,
) -> Vec<f32> {
    let size = atlas.tile_size as usize;
    let width = atlas.width as usize;
    let mut map = vec![0.0f32; atlas.texel_count()];
    for output in tiles {
        let (x0, y0) = atlas.tile_origin(output.tile);
        for (local, &value) in output.unshadowed.iter().enumerate() {
            let (x, y) = (x0 as usize + local % size, y0 as usize + local / size);
            if x < width && y < atlas.height as usize {
                map[y * width + x] = value;
            }
        }
    }
    map
}

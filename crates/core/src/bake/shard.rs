//! A bake split into shards that any machine can trace, and merged into the very bake one
//! machine makes, bit for bit.
//!
//! The bake's stages (`Plan`): plan, trace the tiles' direct light, lay the bounce cells out
//! (cut by the tiles' unshadowed light), trace the cells' bounce rays, assemble. Tracing is
//! nearly all of the work and is a pure function of each tile and each cell, so shard I of N
//! traces the tiles t with t mod N = I (stage `direct`) and, once every direct shard is done,
//! the cells c with c mod N = I (stage `bounce`). The cells are laid out by the whole
//! atlas's unshadowed light, which the direct shards carry: once, by stage `layout`
//! (`lay_out`, written to a layout file), whose cells every bounce shard then traces
//! (`trace_bounce_shared`, recording the layout's digest only), or, without it, by every
//! bounce shard itself (`trace_bounce`, carrying the layout it traced). Striding by index
//! spreads each shard's work over the whole atlas, so costly regions are shared evenly. The
//! plan and the cell layout are rebuilt the same on every machine from the scene and the
//! options; `merge` checks that the shards are one complete set of one scene and one set of
//! options and that every bounce shard traced the same layout (the layout file's, or one
//! bounce shard's), then assembles them in tile and cell order, as `bake` does, with that
//! layout: it lays no cells out and builds no BVH.
//!
//! Running the shards is an existing engine's business (Slurm job arrays, a Kubernetes
//! Indexed Job: `deploy/`); this module only cuts and joins.

use std::fmt;
use std::str::FromStr;

use thiserror::Error;

use super::cells::CellField;
use super::direct_tiles::{self, TileOutput};
use super::{Bake, BakeOptions, Plan, TexelMap};
use crate::scene::Scene;

mod cells;
mod layout;
pub use cells::ShardCells;
pub(crate) use cells::{gather, ShardCellsBuilder};
pub use layout::{lay_out, trace_bounce_shared, SharedLayout};

/// Shard `index` of `count` (0 ≤ index < count), written `I/N`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct ShardSpec {
    index: u32,
    count: u32,
}

/// The largest shard count: far more than any farm runs for one bake, and small enough that
/// a shard's file names and lists stay small.
pub const MAX_SHARDS: u32 = 4096;

impl ShardSpec {
    /// Shard `index` of `count`; `ShardError::Spec` unless index < count and count is 1 to
    /// `MAX_SHARDS`.
    pub fn new(index: u32, count: u32) -> Result<ShardSpec, ShardError> {
        if count == 0 || count > MAX_SHARDS || index >= count {
            return Err(ShardError::Spec(format!(
                "{index}/{count}: the index must be below the count, and the count between 1 and {MAX_SHARDS}"
            )));
        }
        Ok(ShardSpec { index, count })
    }

    pub(crate) fn index(self) -> u32 {
        self.index
    }

    pub(crate) fn count(self) -> u32 {
        self.count
    }

    /// The items of `0..total` this shard traces: every `count`-th from `index`.
    pub fn items(self, total: usize) -> Vec<u32> {
        (self.index as usize..total)
            .step_by(self.count as usize)
            .map(|item| item as u32)
            .collect()
    }

    /// Whether this shard traces item `item`.
    pub fn owns(self, item: u32) -> bool {
        item % self.count == self.index
    }
}

impl fmt::Display for ShardSpec {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}/{}", self.index, self.count)
    }
}

impl FromStr for ShardSpec {
    type Err = ShardError;

    fn from_str(text: &str) -> Result<ShardSpec, ShardError> {
        let bad = || ShardError::Spec(format!("'{text}' is not I/N (for instance 0/4)"));
        let (index, count) = text.split_once('/').ok_or_else(bad)?;
        let index = index.trim().parse().map_err(|_| bad())?;
        let count = count.trim().parse().map_err(|_| bad())?;
        ShardSpec::new(index, count)
    }
}

/// What went wrong cutting or joining shards.
#[derive(Debug, Error)]
pub enum ShardError {
    /// A shard that cannot be: not `I/N`, out of range, or a bounce stage of a bake without
    /// bounced light.
    #[error("bad shard {0}")]
    Spec(String),
    /// The shards given are not every index of one count once each (none, two splits, one
    /// twice, some missing), or bounce shards were given for a bake without bounced light.
    #[error("the shards are not one complete set: {0}")]
    Incomplete(String),
    /// A shard holds other tiles or cells than its index says, or does not fit the plan:
    /// blocks of the wrong size, unsorted terms, an unknown light, another cell layout.
    #[error("shard {shard} does not hold what its index says: {reason}")]
    Mismatch {
        /// The shard at fault.
        shard: ShardSpec,
        /// What is wrong with what it holds.
        reason: String,
    },
    /// A bounce shard traced another cell layout than the others (of other direct shards,
    /// or of another build), or holds one that does not fit the bake.
    #[error(
        "bounce shard {shard} traced another cell layout than bounce shard {reference}: {reason}"
    )]
    Layout {
        /// The shard at fault.
        shard: ShardSpec,
        /// The shard whose layout the merge takes.
        reference: ShardSpec,
        /// What differs.
        reason: String,
    },
    /// A bounce shard traced another cell layout than the layout file's (stage `layout`).
    #[error("bounce shard {shard} traced another cell layout than the layout file: {reason}")]
    LayoutFile {
        /// The shard at fault.
        shard: ShardSpec,
        /// What differs.
        reason: String,
    },
    /// The layout file's cells do not fit the bake (its cell size or its atlas).
    #[error("the layout file's cells do not fit the bake: {0}")]
    LayoutUnfit(String),
}

/// A direct shard's output: its tiles' direct light, in tile order.
#[derive(Clone, Debug, PartialEq)]
pub struct DirectShard {
    /// Which shard it is.
    pub spec: ShardSpec,
    /// Its tiles' direct light, in tile order.
    pub tiles: Vec<TileOutput>,
}

/// A bounce shard's output: its cells' bounce rays, in cell order, of a layout of
/// `cell_count` cells, and that layout.
#[derive(Clone, Debug, PartialEq)]
pub struct BounceShard {
    /// Which shard it is.
    pub spec: ShardSpec,
    /// Cells in the whole layout it traced.
    pub cell_count: u32,
    /// The cell layout it traced (the same for every bounce shard of one bake).
    pub layout: ShardLayout,
    /// Its cells' bounce rays, in cell order.
    pub cells: ShardCells,
}

/// The cell layout a bounce shard traced, as far as it was kept: `merge` needs one shard's
/// layout whole and, of the others, only proof that theirs is the same.
#[derive(Clone, Debug, PartialEq)]
pub enum ShardLayout {
    /// The layout itself, and its digest if known (a shard file records it).
    Whole {
        /// The cells.
        field: CellField,
        /// `field_digest(field)`, if known.
        digest: Option<u64>,
    },
    /// Only its digest (`store::indirect_file::field_digest`): read from a shard file
    /// without the layout.
    Digest(u64),
}

impl ShardLayout {
    /// The layout and its digest, if whole, leaving its digest (or 0) in its place.
    fn take_whole(&mut self) -> Option<(CellField, Option<u64>)> {
        match self {
            ShardLayout::Whole { digest, .. } => {
                let left = ShardLayout::Digest(digest.unwrap_or_default());
                match std::mem::replace(self, left) {
                    ShardLayout::Whole { field, digest } => Some((field, digest)),
                    ShardLayout::Digest(_) => None,
                }
            }
            ShardLayout::Digest(_) => None,
        }
    }
}

/// Stage `direct` of shard `spec`: its tiles' direct light. `progress(1)` per tile.
pub fn trace_direct(plan: &Plan, spec: ShardSpec, progress: &(dyn Fn(u64) + Sync)) -> DirectShard {
    let lighting = plan.lighting();
    let tiles = spec.items(plan.scene.atlas.tile_count());
    DirectShard {
        spec,
        tiles: plan.trace_tiles(&lighting, &tiles, progress),
    }
}

/// The atlas's unshadowed light from a complete set of direct shards' tiles
/// (`direct_tiles::unshadowed_map`); the stage `bounce` lays its cells out by it.
pub fn unshadowed_light(plan: &Plan, shards: &[DirectShard]) -> Result<Vec<f32>, ShardError> {
    check_direct(plan.scene, shards)?;
    Ok(direct_tiles::unshadowed_map(
        plan.scene.atlas,
        shards.iter().flat_map(|s| &s.tiles),
    ))
}

/// Stage `bounce` of shard `spec`: its cells' bounce rays, the cells laid out by the atlas's
/// unshadowed light (`unshadowed_light`). Reports `bounce_units(plan, spec)` units of
/// progress in all.
pub fn trace_bounce(
    plan: &Plan,
    spec: ShardSpec,
    unshadowed: &[f32],
    progress: &(dyn Fn(u64) + Sync),
) -> Result<BounceShard, ShardError> {
    layout::no_bounces_refused(plan)?;
    let lighting = plan.lighting();
    let layout = plan.layout(&lighting, unshadowed);
    let cell_count = layout.field.cell_count();
    let cells = spec.items(cell_count);
    let cells = plan.trace_cells(&layout, &cells, bounce_units(plan, spec), progress);
    Ok(BounceShard {
        spec,
        cell_count: cell_count as u32,
        layout: ShardLayout::Whole {
            field: layout.field,
            digest: None,
        },
        cells,
    })
}

/// The progress units of a shard's bounce stage: as many as its stage `direct` has tiles.
pub fn bounce_units(plan: &Plan, spec: ShardSpec) -> u64 {
    spec.items(plan.scene.atlas.tile_count()).len() as u64
}

/// The bake of `scene` with `options` from one complete set of direct shards and, with
/// bounces, one complete set of bounce shards: `MergePlan::new(scene, options).merge(…)`.
pub fn merge(
    scene: &Scene,
    options: &BakeOptions,
    direct: Vec<DirectShard>,
    bounce: Vec<BounceShard>,
) -> Result<Bake, ShardError> {
    MergePlan::new(scene, options).merge(direct, bounce)
}

/// What `merge` assembles shards with: of a bake's plan, the texel map and which object
/// emits each light, but no tracer (no BVH) and no cell layout (the bounce shards carry it).
pub struct MergePlan<'a> {
    scene: &'a Scene,
    options: &'a BakeOptions,
    texels: TexelMap,
    emitter_object: Vec<Option<u32>>,
}

impl<'a> MergePlan<'a> {
    /// The merge plan of a bake of `scene` with `options` (builds the texel map).
    pub fn new(scene: &'a Scene, options: &'a BakeOptions) -> MergePlan<'a> {
        MergePlan {
            scene,
            options,
            texels: TexelMap::build(scene, options),
            emitter_object: super::emitter_objects(scene),
        }
    }

    /// The bake from one complete set of direct shards and, with bounces, one complete set
    /// of bounce shards (each set in any order; the two sets may have different counts), all
    /// of which traced the same cell layout; assembled with the layout of the first bounce
    /// shard that carries it whole.
    pub fn merge(
        &self,
        direct: Vec<DirectShard>,
        bounce: Vec<BounceShard>,
    ) -> Result<Bake, ShardError> {
        self.merge_with(direct, bounce, None)
    }

    /// `merge`, assembled with the layout `shared` (stage `layout`'s) if given, which every
    /// bounce shard must have traced (`ShardError::LayoutFile` names the first that did not):
    /// then no bounce shard need carry the layout whole.
    pub fn merge_with(
        &self,
        mut direct: Vec<DirectShard>,
        mut bounce: Vec<BounceShard>,
        shared: Option<SharedLayout>,
    ) -> Result<Bake, ShardError> {
        let (scene, options) = (self.scene, self.options);
        direct.sort_by_key(|s| s.spec);
        bounce.sort_by_key(|s| s.spec);
        check_direct(scene, &direct)?;
        let mut tiles: Vec<TileOutput> = direct.into_iter().flat_map(|s| s.tiles).collect();
        tiles.sort_by_key(|t| t.tile);
        let bounced = if options.bounces == 0 {
            if !bounce.is_empty() {
                return Err(ShardError::Incomplete(
                    "bounce shards were given for a bake without bounced light".into(),
                ));
            }
            None
        } else {
            check_set(bounce.iter().map(|s| s.spec), "bounce")?;
            let field = layout::one_layout(scene, options, &mut bounce, shared)?;
            for shard in &bounce {
                holds_exactly_its_own(
                    shard.spec,
                    shard.cells.ids().iter().copied(),
                    field.cell_count(),
                    "cells",
                )?;
            }
            let shards = bounce.into_iter().map(|s| s.cells).collect();
            let (table, stats) = cells::gather(shards, field.cell_count());
            Some((field, super::CellsTraced::Table(table, stats)))
        };
        Ok(super::assemble_parts(
            scene,
            options,
            &self.texels,
            &self.emitter_object,
            tiles,
            bounced,
        ))
    }
}

/// That `shards` are one complete set (every index of one count, once) and that each holds
/// exactly its own tiles of the plan's atlas.
fn check_direct(scene: &Scene, shards: &[DirectShard]) -> Result<(), ShardError> {
    check_set(shards.iter().map(|s| s.spec), "direct")?;
    let tile_count = scene.atlas.tile_count();
    let texels = (scene.atlas.tile_size * scene.atlas.tile_size) as usize;
    for shard in shards {
        holds_exactly_its_own(
            shard.spec,
            shard.tiles.iter().map(|t| t.tile),
            tile_count,
            "tiles",
        )?;
        let block = texels * 3;
        if let Some(tile) = shard.tiles.iter().find(|t| {
            t.unshadowed.len() != texels
                || t.terms.iter().any(|(_, values)| values.len() != block)
                || t.terms.windows(2).any(|w| w[0].0 >= w[1].0)
                || t.terms
                    .iter()
                    .any(|((light, _), _)| *light as usize >= scene.lights.len())
        }) {
            return Err(ShardError::Mismatch {
                shard: shard.spec,
                reason: format!(
                    "tile {} holds blocks of the wrong size, unsorted terms or an unknown light",
                    tile.tile
                ),
            });
        }
    }
    Ok(())
}

/// That shard `spec` holds `held`, exactly its own items of `0..total`, in order.
fn holds_exactly_its_own(
    spec: ShardSpec,
    held: impl Iterator<Item = u32>,
    total: usize,
    what: &str,
) -> Result<(), ShardError> {
    let expected = spec.items(total);
    if held.ne(expected.iter().copied()) {
        return Err(ShardError::Mismatch {
            shard: spec,
            reason: format!("it does not hold exactly its {} {what}", expected.len()),
        });
    }
    Ok(())
}

/// That `specs` are every index of one count, each once.
fn check_set(specs: impl Iterator<Item = ShardSpec>, stage: &str) -> Result<(), ShardError> {
    let mut specs: Vec<ShardSpec> = specs.collect();
    specs.sort();
    let Some(first) = specs.first() else {
        return Err(ShardError::Incomplete(format!(
            "no {stage} shard was given"
        )));
    };
    let count = first.count;
    if let Some(other) = specs.iter().find(|s| s.count != count) {
        return Err(ShardError::Incomplete(format!(
            "{stage} shards of two splits: {first} and {other}"
        )));
    }
    if let Some(pair) = specs.windows(2).find(|w| w[0] == w[1]) {
        return Err(ShardError::Incomplete(format!(
            "{stage} shard {} was given twice",
            pair[0]
        )));
    }
    let missing: Vec<String> = (0..count)
        .filter(|&index| specs.binary_search(&ShardSpec { index, count }).is_err())
        .map(|index| format!("{index}/{count}"))
        .collect();
    if !missing.is_empty() {
        return Err(ShardError::Incomplete(format!(
            "{stage} shard{} {} missing",
            if missing.len() == 1 { "" } else { "s" },
            missing.join(", ")
        )));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn specs_parse_and_refuse_what_is_not_a_shard() {
        let spec: ShardSpec = "2/4".parse().expect("a shard");
        assert_eq!((spec.index(), spec.count()), (2, 4));
        assert_eq!(spec.to_string(), "2/4");
        for bad in ["4/4", "1/0", "x/2", "1", "-1/3", "1/5000", ""] {
            assert!(bad.parse::<ShardSpec>().is_err(), "{bad} was taken");
        }
    }

    #[test]
    fn the_shards_of_one_count_own_every_item_once() {
        let total = 23;
        let mut owners = vec![0; total];
        for index in 0..5 {
            let spec = ShardSpec::new(index, 5).expect("a shard");
            for item in spec.items(total) {
                assert!(spec.owns(item));
                owners[item as usize] += 1;
            }
        }
        assert!(owners.iter().all(|&n| n == 1), "{owners:?}");
    }

    #[test]
    fn an_incomplete_or_doubled_set_is_named() {
        let spec = |i, n| ShardSpec::new(i, n).expect("a shard");
        let complete = [spec(1, 3), spec(0, 3), spec(2, 3)];
        assert!(check_set(complete.into_iter(), "direct").is_ok());
        let missing = check_set([spec(0, 3), spec(2, 3)].into_iter(), "direct");
        assert!(missing.is_err_and(|e| e.to_string().contains("1/3 missing")));
        let twice = check_set([spec(0, 2), spec(0, 2), spec(1, 2)].into_iter(), "bounce");
        assert!(twice.is_err_and(|e| e.to_string().contains("0/2 was given twice")));
        let mixed = check_set([spec(0, 2), spec(1, 3)].into_iter(), "direct");
        assert!(mixed.is_err_and(|e| e.to_string().contains("two splits")));
        assert!(check_set(std::iter::empty(), "direct").is_err());
    }
}

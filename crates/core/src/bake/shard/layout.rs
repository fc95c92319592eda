//! The cell layout of a sharded bake: laid out once (stage `layout`) and shared by every
//! bounce shard, or laid out by each bounce shard itself (without a layout stage), and the
//! one layout `merge` assembles with, checked to be the one every bounce shard traced.
//!
//! Laying the cells out (texel points, the gather probe, grouping, stencils) costs about
//! two thirds of tracing every cell's bounce rays, so paid by each of N bounce shards it was
//! most of a sharded bake's excess CPU. Stage `layout` pays it once and writes the cells
//! (`store::layout_file`); a bounce shard rebuilds what tracing needs from them
//! (`CellLayout::from_field`: the texel points, no light needed) and records only the
//! layout's digest.

use super::{BounceShard, ShardError, ShardLayout, ShardSpec};
use crate::bake::cells::CellField;
use crate::bake::{BakeOptions, Plan};
use crate::scene::Scene;
use crate::store::indirect_file::field_digest;

/// A cell layout laid out once for every bounce shard of a bake (stage `layout`).
#[derive(Clone, Debug, PartialEq)]
pub struct SharedLayout {
    /// The cells.
    pub field: CellField,
    /// `field_digest(field)`: what a bounce shard that traced it records.
    pub digest: u64,
    /// Rays the gather probe traced to lay it out (`CellLayout::probe_rays`).
    pub probe_rays: u64,
}

impl SharedLayout {
    /// The layout `field`, its digest computed.
    pub fn new(field: CellField, probe_rays: u64) -> SharedLayout {
        SharedLayout {
            digest: field_digest(&field),
            field,
            probe_rays,
        }
    }
}

/// Stage `layout`: the bake's cells, laid out by the atlas's unshadowed light
/// (`shard::unshadowed_light`), once for every bounce shard.
pub fn lay_out(plan: &Plan, unshadowed: &[f32]) -> Result<SharedLayout, ShardError> {
    no_bounces_refused(plan)?;
    let layout = plan.layout(&plan.lighting(), unshadowed);
    Ok(SharedLayout::new(layout.field, layout.probe_rays))
}

/// Stage `bounce` of shard `spec` with the cells stage `layout` laid out: its cells' bounce
/// rays, the very ones `shard::trace_bounce` traces, but no cells laid out; the shard
/// records the layout's digest only (`ShardLayout::Digest`). Reports
/// `bounce_units(plan, spec)` units of progress in all.
pub fn trace_bounce_shared(
    plan: &Plan,
    spec: ShardSpec,
    shared: SharedLayout,
    progress: &(dyn Fn(u64) + Sync),
) -> Result<BounceShard, ShardError> {
    no_bounces_refused(plan)?;
    fits(plan.scene, plan.options, &shared.field).map_err(ShardError::LayoutUnfit)?;
    let layout = plan.layout_from_field(&plan.lighting(), shared.field, shared.probe_rays);
    let cell_count = layout.field.cell_count();
    let cells = spec.items(cell_count);
    let units = super::bounce_units(plan, spec);
    let cells = plan.trace_cells(&layout, &cells, units, progress);
    Ok(BounceShard {
        spec,
        cell_count: cell_count as u32,
        layout: ShardLayout::Digest(shared.digest),
        cells,
    })
}

/// `ShardError::Spec` for a bake without bounced light: it has no layout or bounce stage.
pub(super) fn no_bounces_refused(plan: &Plan) -> Result<(), ShardError> {
    if plan.bounces() {
        Ok(())
    } else {
        Err(ShardError::Spec(
            "the bake has no bounced light (bounces 0): there is no layout or bounce stage".into(),
        ))
    }
}

/// That `field` is of the bake's cell size and atlas, else what differs.
fn fits(scene: &Scene, options: &BakeOptions, field: &CellField) -> Result<(), String> {
    if field.cell_size != options.indirect_cell
        || field.texel_cell.len() != scene.atlas.texel_count()
    {
        return Err(format!(
            "its cells of {} texels over {} texels do not fit the bake (cells of {}, {} texels)",
            field.cell_size,
            field.texel_cell.len(),
            options.indirect_cell,
            scene.atlas.texel_count()
        ));
    }
    Ok(())
}

/// Where the layout `merge` assembles with comes from.
#[derive(Clone, Copy)]
enum Reference {
    /// The first bounce shard that carries it whole.
    Shard(ShardSpec),
    /// The layout file (stage `layout`).
    File,
}

/// The cell layout every one of `shards` (sorted, non-empty) traced: `shared` (the layout
/// file's) if given, else taken from the first shard that carries it whole.
/// `ShardError::Layout` (or `LayoutFile`) names the first shard whose layout (its digest, or
/// its cell count) differs; `LayoutUnfit` or `Layout` if the layout does not fit the bake.
pub(super) fn one_layout(
    scene: &Scene,
    options: &BakeOptions,
    shards: &mut [BounceShard],
    shared: Option<SharedLayout>,
) -> Result<CellField, ShardError> {
    let (reference, field, mut digest) = match shared {
        Some(shared) => (Reference::File, shared.field, Some(shared.digest)),
        None => {
            let Some(found) = shards.iter_mut().find_map(|s| {
                s.layout
                    .take_whole()
                    .map(|(field, digest)| (Reference::Shard(s.spec), field, digest))
            }) else {
                return Err(ShardError::Incomplete(
                    "no bounce shard carries its cell layout whole, and there is no layout file (stage layout) to take it from".into(),
                ));
            };
            found
        }
    };
    let differs = |shard: ShardSpec, reason: String| match reference {
        Reference::Shard(reference) => ShardError::Layout {
            shard,
            reference,
            reason,
        },
        Reference::File => ShardError::LayoutFile { shard, reason },
    };
    if let Err(reason) = fits(scene, options, &field) {
        return Err(match reference {
            Reference::Shard(reference) => differs(reference, reason),
            Reference::File => ShardError::LayoutUnfit(reason),
        });
    }
    for shard in shards.iter() {
        if shard.cell_count as usize != field.cell_count() {
            return Err(differs(
                shard.spec,
                format!(
                    "it traced {} cells, the other {}",
                    shard.cell_count,
                    field.cell_count()
                ),
            ));
        }
        let same = match &shard.layout {
            _ if matches!(reference, Reference::Shard(r) if r == shard.spec) => true,
            ShardLayout::Whole {
                digest: Some(theirs),
                ..
            } if digest.is_some() => Some(*theirs) == digest,
            ShardLayout::Whole { field: theirs, .. } => *theirs == field,
            ShardLayout::Digest(theirs) => {
                *theirs == *digest.get_or_insert_with(|| field_digest(&field))
            }
        };
        if !same {
            return Err(differs(
                shard.spec,
                "its cells or stencils differ (the bounce shards were traced from different direct shards or by different builds)".into(),
            ));
        }
    }
    Ok(field)
}

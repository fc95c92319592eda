//! `Session::apply`: a batch of changes as one step, all or nothing. The steps, in order:
//! the batch checked and applied to a copy of the state (`next_state`); the new term
//! weights and the tiles whose direct light they change, recomposited (`recomposite_direct`);
//! the bounced light planned from those (`plan_bounce`); every dirty tile's update made
//! (`tile_updates`: an entry of its own, re-encoded where a texel may have left its PNG
//! band, else deferred: the change's deferred tiles are one shared layer of the store,
//! whose texels are computed when first read); the state saved, then tiles and state
//! published together (`publish`); and last the writer's own copies moved on, and the change
//! announced.

use std::sync::Arc;
use std::time::Instant;

use rayon::iter::Either;
use rayon::prelude::*;

use super::{
    exact_tile, final_tile, next_version, served_png, tile_reads, Applied, ChangeEvent,
    NamedChange, Session, SessionError, VersionedState, Writer,
};
use crate::cache::{
    dirty_tiles, light_factors, term_weights, DeferredLayer, Model, StateTexels, TileEntry,
};
use crate::compose;
use crate::live::bounced::BouncePlan;
use crate::live::png_band::Checked;
use crate::state::{self, Change, LightingState};

/// Tiles whose direct light a change recomposited, with their new RGBA (ascending by tile).
type NewDirect = Vec<(u32, Arc<Vec<f32>>)>;

/// A looked-at tile's new entry, and the band check it was given.
type TileUpdate = (u32, TileEntry, Checked);

/// Every direct tile of a state (RGBA, tile order), shared by the tiles deferred in it.
pub(super) type DirectTiles = Arc<Vec<Arc<Vec<f32>>>>;

/// A change's tile updates: the looked-at tiles' entries and checks (ascending), and the
/// rest, deferred, as one layer (None: no tile deferred).
struct TileUpdates {
    looked: Vec<TileUpdate>,
    layer: Option<DeferredLayer>,
}

/// A change computed, not yet published: what `Session::prepare` gives.
struct Prepared {
    version: u64,
    weights: crate::cache::TermWeights,
    new_direct: NewDirect,
    direct_after: Option<DirectTiles>,
    plan: Option<BouncePlan>,
    /// Every tile with new linear values, ascending.
    dirty: Vec<u32>,
    updates: TileUpdates,
}

impl Session {
    /// Applies a batch of changes as one step: all or nothing.
    pub fn apply(&self, changes: &[NamedChange]) -> Result<Applied, SessionError> {
        let mut writer = self
            .writer
            .lock()
            .unwrap_or_else(|poisoned| poisoned.into_inner());
        let next = self.next_state(&writer.state, changes)?;
        let started = Instant::now();
        if next == writer.state {
            return Ok(Applied {
                version: self.tiles.version(),
                changed: false,
                dirty_tiles: Vec::new(),
                png_tiles: Vec::new(),
                recomposite_ms: started.elapsed().as_secs_f64() * 1e3,
                bounce_method: None,
                state: self.current(),
            });
        }
        // Computed on one of rayon's workers: its parallel steps then start from inside the
        // pool, not each from outside it (a wake-up of the pool and a sleep of this thread
        // apiece). Published from here.
        let prepared = {
            let writer: &Writer = &writer;
            rayon::scope(|_| self.prepare(writer, &next))
        }?;
        let Prepared {
            version,
            weights,
            new_direct,
            direct_after,
            plan,
            dirty,
            updates,
        } = prepared;
        let bounce_method = plan.as_ref().map(|p| p.method);
        let mut checks = Vec::with_capacity(updates.looked.len());
        let entries: Vec<(u32, TileEntry)> = updates
            .looked
            .into_iter()
            .map(|(tile, entry, checked)| {
                checks.push((tile, checked));
                (tile, entry)
            })
            .collect();
        let (published, png_tiles) = self.publish(version, &next, entries, updates.layer)?;
        // The writer's own copies move on only once the change is published.
        if let (Some(live), Some(plan)) = (writer.bounce.as_mut(), plan) {
            live.commit(plan);
        }
        for (tile, checked) in checks {
            writer.bands.commit(tile, checked);
        }
        match direct_after {
            Some(direct) => writer.direct = direct,
            // Shared with nothing (no tile was deferred to it): replaced in place.
            None => {
                let direct = Arc::make_mut(&mut writer.direct);
                for (tile, rgba) in new_direct {
                    direct[tile as usize] = rgba;
                }
            }
        }
        writer.state = next;
        writer.weights = weights;
        let recomposite_ms = started.elapsed().as_secs_f64() * 1e3;
        // Sent under the writer lock, so events leave in version order. No subscriber: fine.
        let _ = self.events.send(ChangeEvent {
            version,
            tiles: dirty.clone(),
            png_tiles: png_tiles.clone(),
        });
        Ok(Applied {
            version,
            changed: true,
            dirty_tiles: dirty,
            png_tiles,
            recomposite_ms,
            bounce_method,
            state: published,
        })
    }

    /// Everything a change to `next` computes before it is published: the new weights, the
    /// recomposited direct tiles, the bounced light's plan and every dirty tile's update.
    fn prepare(&self, writer: &Writer, next: &LightingState) -> Result<Prepared, SessionError> {
        let weights = term_weights(&self.bake, next, self.model);
        let new_direct = self.recomposite_direct(writer, &weights, next);
        // With bounced light, the bounced light and the texels of tiles deferred at this
        // version are made from the direct tiles after it: a new array of them (the same
        // tiles, `new_direct` replaced).
        let direct_after = writer
            .bounce
            .as_ref()
            .map(|_| direct_after(&writer.direct, &new_direct));
        let plan = self.plan_bounce(writer, direct_after.as_ref(), &new_direct, next);
        let recomposited = new_direct.iter().map(|(tile, _)| *tile);
        let dirty = match &plan {
            Some(plan) => merged(recomposited, &plan.dirty_tiles),
            None => recomposited.collect(),
        };
        let version = next_version(self.tiles.version())?;
        let texels = plan
            .as_ref()
            .zip(direct_after.as_ref())
            .map(|(plan, direct)| self.state_texels(writer, plan, direct));
        let updates = self.tile_updates(
            writer,
            &new_direct,
            plan.as_ref(),
            texels.as_ref(),
            &dirty,
            version,
        )?;
        Ok(Prepared {
            version,
            weights,
            new_direct,
            direct_after,
            plan,
            dirty,
            updates,
        })
    }

    /// The state after `changes`, each checked before anything moves (a refused batch
    /// changes nothing).
    fn next_state(
        &self,
        current: &LightingState,
        changes: &[NamedChange],
    ) -> Result<LightingState, SessionError> {
        let mut next = current.clone();
        for named in changes {
            let change = match named.change {
                // + 0.0 turns −0 into +0, so equal intensities compare equal bit for bit.
                Change::LightIntensity(rgb) => {
                    Change::LightIntensity(state::validate_intensity(rgb)?.map(|c| c + 0.0))
                }
                other => other,
            };
            let target = state::resolve(&*self.bake, &named.name, change)?;
            state::apply(&mut next, target, change);
        }
        Ok(next)
    }

    /// The tiles whose direct light moves from the writer's weights to `weights` (and its
    /// visibility to `next`'s), recomposited in parallel.
    fn recomposite_direct(
        &self,
        writer: &Writer,
        weights: &crate::cache::TermWeights,
        next: &LightingState,
    ) -> NewDirect {
        let dirty = dirty_tiles(
            &self.index,
            &writer.weights,
            weights,
            &writer.state.visible,
            &next.visible,
        );
        dirty
            .par_iter()
            .map(|&tile| {
                let rgba = compose::compose_tile_vec(
                    &self.bake,
                    &self.index,
                    weights,
                    &next.visible,
                    tile,
                );
                (tile, Arc::new(rgba))
            })
            .collect()
    }

    /// The bounced light of `next`, when the bake has any. It moves wherever the direct
    /// light or the visibility moved it. A change of light factors alone may be summed from
    /// light vectors, within a bound of the exact cells: where the tolerance leaves room for
    /// it, and under the exact model (whose terms are all non-negative, as the bound needs).
    /// `direct_after`: every direct tile after the change, of which `new_direct` are new.
    fn plan_bounce(
        &self,
        writer: &Writer,
        direct_after: Option<&DirectTiles>,
        new_direct: &NewDirect,
        next: &LightingState,
    ) -> Option<BouncePlan> {
        let approximate = self.options.png_tolerance >= 1 && self.model == Model::Exact;
        writer
            .bounce
            .as_ref()
            .zip(direct_after)
            .map(|(live, direct)| {
                live.plan(
                    &self.bake,
                    direct,
                    new_direct,
                    &next.visible,
                    &light_factors(&self.bake, &writer.state),
                    &light_factors(&self.bake, next),
                    approximate,
                )
            })
    }

    /// Every dirty tile's update at `version`. Where neither its direct light changed nor any
    /// texel can have left its PNG band, the served PNG stands and the texels wait for a
    /// reader (deferred, in the change's layer, to `texels`); else its final RGBA is made,
    /// checked against the bands and re-encoded where one left. Texels summed from light
    /// vectors are not the exact ones: those are deferred too, to be propagated when first
    /// read.
    fn tile_updates(
        &self,
        writer: &Writer,
        new_direct: &NewDirect,
        plan: Option<&BouncePlan>,
        texels: Option<&StateTexels>,
        dirty: &[u32],
        version: u64,
    ) -> Result<TileUpdates, SessionError> {
        // Which tiles need a look, and the looks (the work), in one parallel pass; both
        // lists stay ascending.
        let (looked, defer): (Vec<Result<TileUpdate, SessionError>>, Vec<u32>) =
            dirty.par_iter().partition_map(|&tile| {
                if self.needs_look(writer, new_direct, plan, tile) {
                    Either::Left(
                        self.looked_update(writer, new_direct, plan, texels, tile, version),
                    )
                } else {
                    Either::Right(tile)
                }
            });
        let looked = looked
            .into_iter()
            .collect::<Result<Vec<_>, SessionError>>()?;
        // The rest (with bounced light, most of a change's tiles) share the state's texels:
        // one layer, no entry of their own.
        let layer = match texels {
            Some(texels) if !defer.is_empty() => {
                Some(DeferredLayer::new(version, texels.clone(), defer))
            }
            _ => None,
        };
        Ok(TileUpdates { looked, layer })
    }

    /// Whether dirty tile `tile` must be looked at: its direct light changed, or a texel may
    /// have left its PNG band.
    fn needs_look(
        &self,
        writer: &Writer,
        new_direct: &NewDirect,
        plan: Option<&BouncePlan>,
        tile: u32,
    ) -> bool {
        if new_direct.binary_search_by_key(&tile, |(t, _)| *t).is_ok() {
            return true;
        }
        let cells: &[[f32; 3]] = plan.map_or(&[], |p| p.cells.as_slice());
        let margins = plan.and_then(|p| p.margins.as_deref().map(Vec::as_slice));
        let reads = tile_reads(writer.bounce.as_ref(), tile);
        writer
            .bands
            .may_have_left(tile, reads.cells, cells, margins)
    }

    /// The entry of a tile that must be looked at: its final RGBA checked against the bands
    /// and re-encoded where a texel left (its exact texels deferred when summed).
    fn looked_update(
        &self,
        writer: &Writer,
        new_direct: &NewDirect,
        plan: Option<&BouncePlan>,
        texels: Option<&StateTexels>,
        tile: u32,
        version: u64,
    ) -> Result<TileUpdate, SessionError> {
        let direct = tile_direct(writer, new_direct, tile);
        let cells = plan.map(|p| &p.cells);
        let margins = plan.and_then(|p| p.margins.as_deref().map(Vec::as_slice));
        let reads = tile_reads(writer.bounce.as_ref(), tile);
        let cell_values: &[[f32; 3]] = cells.map_or(&[], |c| c.as_slice());
        let served = self.tiles.served_png(tile as usize);
        let live_reads = writer.bounce.as_ref().map(|live| live.reads().as_ref());
        let rgba = final_tile(live_reads, cells, tile, direct);
        let direct_changed = new_direct.binary_search_by_key(&tile, |(t, _)| *t).is_ok();
        let checked = writer
            .bands
            .check(&reads, &rgba, cell_values, margins, direct_changed);
        let png = match &checked.resend {
            None => served,
            Some(pixels) => {
                let atlas = self.bake.atlas;
                served_png(atlas.tile_size, pixels.clone(), version, || {
                    format!("tile {:?}", atlas.tile_coords(tile))
                })?
            }
        };
        let entry = match (margins, texels) {
            (Some(_), Some(texels)) => TileEntry::deferred(version, texels.clone(), tile, png),
            _ => TileEntry::with_png(version, rgba, png),
        };
        Ok((tile, entry, checked))
    }

    /// The planned state's exact texels, any tile's made when first read from `direct`, the
    /// direct tiles after the change.
    fn state_texels(
        &self,
        writer: &Writer,
        plan: &BouncePlan,
        direct: &DirectTiles,
    ) -> StateTexels {
        let (bake, exact, direct) = (self.bake.clone(), plan.exact.clone(), direct.clone());
        let reads = writer.bounce.as_ref().map(|live| live.reads().clone());
        Arc::new(move |tile| {
            let rgba = direct.get(tile as usize).map_or(&[][..], |t| t.as_slice());
            exact_tile(&bake, reads.as_deref(), Some(exact.as_ref()), tile, rgba)
        })
    }

    /// `next` at `version` saved (with a state file: on disk before anyone can see it, so a
    /// change that was answered survives a kill), then its tiles and state published in one
    /// step (a reader of the state waits for the tiles). Answers the published state and the
    /// tiles whose served PNG changed.
    fn publish(
        &self,
        version: u64,
        next: &LightingState,
        entries: Vec<(u32, TileEntry)>,
        layer: Option<DeferredLayer>,
    ) -> Result<(Arc<VersionedState>, Vec<u32>), SessionError> {
        if let Some(file) = &self.state_file {
            file.write(&self.bake, version, next)?;
        }
        let published = Arc::new(VersionedState {
            version,
            state: next.clone(),
        });
        let mut current = self
            .published
            .write()
            .unwrap_or_else(|poisoned| poisoned.into_inner());
        let png_tiles = self.tiles.commit_layered(version, entries, layer);
        *current = published.clone();
        Ok((published, png_tiles))
    }
}

/// Tile `tile`'s direct light after the change: recomposited, or the writer's.
fn tile_direct<'a>(writer: &'a Writer, new_direct: &'a NewDirect, tile: u32) -> &'a [f32] {
    match new_direct.binary_search_by_key(&tile, |(t, _)| *t) {
        Ok(at) => &new_direct[at].1,
        Err(_) => &writer.direct[tile as usize],
    }
}

/// The union of two ascending lists of tiles, ascending.
fn merged(first: impl Iterator<Item = u32>, second: &[u32]) -> Vec<u32> {
    let mut union = Vec::with_capacity(second.len() + 64);
    let mut second = second.iter().copied().peekable();
    for tile in first {
        while let Some(next) = second.next_if(|&next| next < tile) {
            union.push(next);
        }
        second.next_if_eq(&tile);
        union.push(tile);
    }
    union.extend(second);
    union
}

/// The direct tiles `direct` with `new_direct` replaced: a new array (the same one when
/// nothing was recomposited).
fn direct_after(direct: &DirectTiles, new_direct: &NewDirect) -> DirectTiles {
    if new_direct.is_empty() {
        return direct.clone();
    }
    let mut after = direct.as_ref().clone();
    for (tile, rgba) in new_direct {
        after[*tile as usize] = rgba.clone();
    }
    Arc::new(after)
}

#[cfg(test)]
mod tests {
    use super::merged;

    #[test]
    fn merged_lists_are_the_ascending_union() {
        assert_eq!(
            merged([1, 4, 9].into_iter(), &[0, 4, 5, 10]),
            vec![0, 1, 4, 5, 9, 10]
        );
        assert_eq!(merged([3].into_iter(), &[]), vec![3]);
        assert_eq!(merged(std::iter::empty(), &[2, 7]), vec![2, 7]);
    }
}

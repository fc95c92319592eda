//! `Session::apply`: a batch of changes as one step, all or nothing. The steps, in order:
//! the batch checked and applied to a copy of the state (`next_state`); the new term
//! weights and the tiles whose direct light they change, recomposited (`recomposite_direct`);
//! the bounced light planned from those (`plan_bounce`); every dirty tile's entry made
//! (`tile_updates`: re-encoded where a texel may have left its PNG band, else deferred); the
//! state saved, then tiles and state published together (`publish`); and last the writer's
//! own copies moved on, and the change announced.

use std::sync::Arc;
use std::time::Instant;

use rayon::prelude::*;

use super::{
    exact_tile, final_tile, next_version, served_png, tile_reads, Applied, ChangeEvent,
    NamedChange, Session, SessionError, VersionedState, Writer,
};
use crate::cache::{dirty_tiles, light_factors, term_weights, DeferredRgba, Model, TileEntry};
use crate::compose;
use crate::live::bounced::BouncePlan;
use crate::live::png_band::Checked;
use crate::state::{self, Change, LightingState};

/// Tiles whose direct light a change recomposited, with their new RGBA (ascending by tile).
type NewDirect = Vec<(u32, Arc<Vec<f32>>)>;

/// A dirty tile's new entry, and the band check it was given (None: deferred unchecked).
type TileUpdate = (u32, TileEntry, Option<Checked>);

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
        let weights = term_weights(&self.bake, &next, self.model);
        let new_direct = self.recomposite_direct(&writer, &weights, &next);
        let plan = self.plan_bounce(&writer, &new_direct, &next);
        let bounce_method = plan.as_ref().map(|p| p.method);
        let mut dirty: Vec<u32> = new_direct.iter().map(|(tile, _)| *tile).collect();
        if let Some(plan) = &plan {
            dirty.extend_from_slice(&plan.dirty_tiles);
            dirty.sort_unstable();
            dirty.dedup();
        }
        let version = next_version(self.tiles.version())?;
        let updates = self.tile_updates(&writer, &new_direct, plan.as_ref(), &dirty, version)?;
        let mut checks = Vec::new();
        let entries: Vec<(u32, TileEntry)> = updates
            .into_iter()
            .map(|(tile, entry, checked)| {
                if let Some(checked) = checked {
                    checks.push((tile, checked));
                }
                (tile, entry)
            })
            .collect();
        let (published, png_tiles) = self.publish(version, &next, entries)?;
        // The writer's own copies move on only once the change is published.
        if let (Some(live), Some(plan)) = (writer.bounce.as_mut(), plan) {
            live.commit(plan);
        }
        for (tile, checked) in checks {
            writer.bands.commit(tile, checked);
        }
        for (tile, rgba) in new_direct {
            writer.direct[tile as usize] = rgba;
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
    fn plan_bounce(
        &self,
        writer: &Writer,
        new_direct: &NewDirect,
        next: &LightingState,
    ) -> Option<BouncePlan> {
        let approximate = self.options.png_tolerance >= 1 && self.model == Model::Exact;
        writer.bounce.as_ref().map(|live| {
            live.plan(
                &self.bake,
                &writer.direct,
                new_direct,
                &next.visible,
                &light_factors(&self.bake, &writer.state),
                &light_factors(&self.bake, next),
                approximate,
            )
        })
    }

    /// Every dirty tile's entry at `version` (ascending by tile). Where neither its direct
    /// light changed nor any texel can have left its PNG band, the served PNG stands and the
    /// texels wait for a reader (deferred); else its final RGBA is made, checked against the
    /// bands and re-encoded where one left. Texels summed from light vectors are not the
    /// exact ones: those are deferred too, to be propagated when first read.
    fn tile_updates(
        &self,
        writer: &Writer,
        new_direct: &NewDirect,
        plan: Option<&BouncePlan>,
        dirty: &[u32],
        version: u64,
    ) -> Result<Vec<TileUpdate>, SessionError> {
        let looks: Vec<bool> = dirty
            .par_iter()
            .map(|&tile| self.needs_look(writer, new_direct, plan, tile))
            .collect();
        let mut look = Vec::new();
        let mut defer = Vec::new();
        for (&tile, needs) in dirty.iter().zip(looks) {
            if needs {
                look.push(tile);
            } else {
                defer.push(tile);
            }
        }
        // The looks are the work, done in parallel.
        let mut updates: Vec<TileUpdate> = look
            .par_iter()
            .map(|&tile| self.looked_update(writer, new_direct, plan, tile, version))
            .collect::<Result<_, SessionError>>()?;
        // The rest (with bounced light, most of a change's tiles) only share the state's
        // exact texels: made on one thread, so the reference counts they share do not bounce
        // between cores, from one snapshot of the served tiles.
        let served = self.tiles.snapshot();
        updates.extend(defer.iter().map(|&tile| {
            let png = served
                .tiles
                .get(tile as usize)
                .map(|entry| entry.served_png())
                .unwrap_or_default();
            let direct = tile_direct(writer, new_direct, tile);
            let entry = TileEntry::deferred(version, self.exact_texels(plan, tile, direct), png);
            (tile, entry, None)
        }));
        updates.sort_unstable_by_key(|(tile, _, _)| *tile);
        Ok(updates)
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
        tile: u32,
        version: u64,
    ) -> Result<TileUpdate, SessionError> {
        let direct = tile_direct(writer, new_direct, tile);
        let cells = plan.map(|p| &p.cells);
        let margins = plan.and_then(|p| p.margins.as_deref().map(Vec::as_slice));
        let reads = tile_reads(writer.bounce.as_ref(), tile);
        let cell_values: &[[f32; 3]] = cells.map_or(&[], |c| c.as_slice());
        let served = self
            .tiles
            .tile(tile as usize)
            .map(|(_, entry)| entry.served_png())
            .unwrap_or_default();
        let rgba = final_tile(&self.bake, cells, tile, &direct);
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
        let entry = match margins {
            None => TileEntry::with_png(version, rgba, png),
            Some(_) => TileEntry::deferred(version, self.exact_texels(plan, tile, direct), png),
        };
        Ok((tile, entry, Some(checked)))
    }

    /// Tile `tile`'s exact texels in the planned state, made when first read.
    fn exact_texels(
        &self,
        plan: Option<&BouncePlan>,
        tile: u32,
        direct: Arc<Vec<f32>>,
    ) -> DeferredRgba {
        let (bake, exact) = (self.bake.clone(), plan.map(|p| p.exact.clone()));
        Box::new(move || exact_tile(&bake, exact.as_deref(), tile, &direct))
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
        let png_tiles = self.tiles.commit(version, entries);
        *current = published.clone();
        Ok((published, png_tiles))
    }
}

/// Tile `tile`'s direct light after the change: recomposited, or the writer's.
fn tile_direct(writer: &Writer, new_direct: &NewDirect, tile: u32) -> Arc<Vec<f32>> {
    match new_direct.binary_search_by_key(&tile, |(t, _)| *t) {
        Ok(at) => new_direct[at].1.clone(),
        Err(_) => writer.direct[tile as usize].clone(),
    }
}

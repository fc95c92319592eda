//! A light change's bounced light as a weighted sum of per-light cell vectors, no gather pass.
//!
//! For a fixed visibility state E the bounce operator P_E (`compose::bounce::propagate`) is
//! linear in the direct light X_0, and a light's direct light is linear in its factor w_l
//! (`cache::light_factors`): so the bounced light of a state that differs from a base state
//! x only in light factors is
//!
//!   I = P_E(X_0) = I_x + Σ_l r_l ⊙ V_l,   r_l = (w_l − w_l,x) ⊘ Δw_l,
//!
//! where V_l = P_E(ΔX_0) is the bounced light one earlier change Δw_l of light l alone added
//! (its first change in E: one pass of the gather table, kept). Later changes of any light
//! already met in E cost a sum over cells. The vectors depend on E alone, so a visibility
//! state met again (an object hidden and shown again) gets its base and vectors back from a
//! small stash of the last 16 visited, and its bounced light is a sum too.
//!
//! **Exactness.** The sum rounds differently from a fresh propagate of the state, so its
//! cells come with a per-cell bound on the difference (`margins`), which the PNG band keeps
//! off every slack (`png_band`); EXR answers use the exact propagate, run when first read
//! (`bounced::ExactCells`). The bound, in floats with unit roundoff u = 2⁻²⁴: every quantity
//! here is a sum of non-negative terms (lights, albedos, ray counts, the direct basis), and a
//! float sum of n such terms is within γ_n = n·u/(1 − n·u) of its real value, relative. A
//! state's exact cells are within γ·I of the real I, with n = N·(R + 2) + N + D for N
//! bounces, the longest resolved gather row R and D the most terms a texel's direct light
//! sums (plus its cell mean's one rounding). A vector's error is at most
//! γ·P_E(X_0 + X_0') ≤ 2γ·(I_before + I_after) (bounded by the served cells of the change it
//! was made in, each within a hair of the real ones). So
//!
//!   |I_served − I_real| ≤ γ·I_x + Σ_l |r_l|·bound_l + (k + 1)·u·|I_served|
//!
//! (k vectors summed, each sum rounding once), and the margin against the exact state's
//! cells adds their own γ·I. Because r_l is taken from the base state and not step by step,
//! the error does not grow with the number of changes: a light switched off and on again
//! has r_l = 0 and adds nothing.

use std::collections::{HashMap, VecDeque};
use std::sync::{Arc, OnceLock};

use rayon::prelude::*;

use crate::compose::bounce::ResolvedGather;

/// Unit roundoff of f32.
const UNIT_ROUNDOFF: f32 = f32::EPSILON / 2.0;

/// Visibility states whose vectors are kept besides the current one.
const STASHED_STATES: usize = 16;

/// V_l: the bounced light one change Δw of one light added in one visibility state.
#[derive(Debug)]
pub struct LightVector {
    /// Δw: the change of the light's factor (RGB) this vector is the bounced light of.
    delta: [f32; 3],
    /// V = P_E(ΔX_0), per cell.
    change: Vec<[f32; 3]>,
    /// Per cell, a bound on |V − V_real| (largest channel).
    bound: Vec<f32>,
}

/// Served cells from the vectors: the bounced light and a bound on its distance from the
/// exact state's.
pub struct Summed {
    /// I = I_x + Σ_l r_l ⊙ V_l: the bounced light per cell (linear RGB).
    pub(crate) cells: Arc<Vec<[f32; 3]>>,
    /// Per cell, a bound on |cells − exact cells| (largest channel; see the module's bound).
    pub(crate) margins: Arc<Vec<f32>>,
}

/// What is kept of one visibility state: a base state propagated exactly in it, the light
/// vectors made in it, and its resolved gather table.
struct Visit {
    /// I_x: the last cells propagated exactly in this visibility state.
    base: Arc<Vec<[f32; 3]>>,
    /// w_x: every light's factor in that state.
    base_factors: Vec<[f32; 3]>,
    /// Per light, its vector in this visibility state.
    vectors: HashMap<u32, Arc<LightVector>>,
    gather: Arc<ResolvedGather>,
    /// The margins of the base state itself (no light differs from it), made when first
    /// asked: a state met again as it was costs no pass over the cells.
    base_margins: OnceLock<Arc<Vec<f32>>>,
}

/// The current visibility state's vectors and base, and those of states met before.
pub struct LightVectors {
    /// γ of the bound (see the module's comment).
    gamma: f32,
    current: Visit,
    /// Visibility states met before, newest last.
    stash: VecDeque<(Vec<bool>, Visit)>,
}

/// γ_n for a float computation of depth n over non-negative terms (`gamma` of the module's
/// bound): `bounces` passes over rows of at most `longest_row` entries, on a direct light of
/// at most `direct_terms` terms a texel.
pub fn bound_gamma(bounces: u32, longest_row: usize, direct_terms: usize) -> f32 {
    let bounces = bounces as f64;
    let depth = bounces * (longest_row as f64 + 2.0) + bounces + direct_terms as f64 + 2.0;
    let nu = depth * UNIT_ROUNDOFF as f64;
    (nu / (1.0 - nu).max(f64::MIN_POSITIVE)) as f32
}

impl Visit {
    /// The ratios r_l = (w_l − w_l,x) ⊘ Δw_l of the lights whose factors differ from the base
    /// state's, if every such light has a vector that can express it (a channel its vector's
    /// Δw lacks cannot be scaled from it). `extra` is a vector being made now for a light
    /// that has none.
    fn ratios<'a>(
        &'a self,
        factors: &[[f32; 3]],
        extra: Option<(u32, &'a Arc<LightVector>)>,
    ) -> Option<Vec<([f32; 3], &'a Arc<LightVector>)>> {
        let mut ratios = Vec::new();
        for (light, (now, base)) in factors.iter().zip(&self.base_factors).enumerate() {
            if now == base {
                continue;
            }
            let light = light as u32;
            let vector = match extra {
                Some((l, vector)) if l == light => vector,
                _ => self.vectors.get(&light)?,
            };
            let mut ratio = [0.0f32; 3];
            for channel in 0..3 {
                let difference = now[channel] - base[channel];
                if difference == 0.0 {
                    continue;
                }
                if vector.delta[channel] == 0.0 {
                    return None;
                }
                ratio[channel] = difference / vector.delta[channel];
            }
            ratios.push((ratio, vector));
        }
        Some(ratios)
    }

    /// I = I_x + Σ_l r_l ⊙ V_l for light factors `factors`, with its bound.
    fn sum(
        &self,
        gamma: f32,
        factors: &[[f32; 3]],
        extra: Option<(u32, &Arc<LightVector>)>,
    ) -> Option<Summed> {
        let ratios = self.ratios(factors, extra)?;
        if ratios.is_empty() {
            // I = I_x: the base's cells as they are, with their margins.
            let margins = self.base_margins.get_or_init(|| {
                let margins = self.base.par_iter().with_min_len(1024);
                Arc::new(
                    margins
                        .map(|base| margin(gamma, gamma * largest(base), base, 1))
                        .collect(),
                )
            });
            return Some(Summed {
                cells: self.base.clone(),
                margins: margins.clone(),
            });
        }
        let (cells, margins): (Vec<[f32; 3]>, Vec<f32>) = self
            .base
            .par_iter()
            .enumerate()
            .with_min_len(1024)
            .map(|(cell, base)| {
                let mut value = *base;
                let mut deviation = gamma * largest(base);
                for (ratio, vector) in &ratios {
                    let change = vector.change[cell];
                    for channel in 0..3 {
                        value[channel] += ratio[channel] * change[channel];
                    }
                    deviation += largest(ratio) * vector.bound[cell];
                }
                (value, margin(gamma, deviation, &value, ratios.len() + 1))
            })
            .unzip();
        Some(Summed {
            cells: Arc::new(cells),
            margins: Arc::new(margins),
        })
    }
}

/// A summed cell's margin against the exact state's: its `deviation` from the real value
/// before the sum's own roundings, plus `sums` roundings of the sum `value`, plus the exact
/// cell's own γ·I.
fn margin(gamma: f32, deviation: f32, value: &[f32; 3], sums: usize) -> f32 {
    let deviation = deviation + sums as f32 * UNIT_ROUNDOFF * largest(value);
    // Against the exact state's cells, which are within γ·I of the real ones too.
    deviation + gamma * (largest(value) + deviation)
}

impl LightVectors {
    /// No vectors yet; `base` is the exact bounced light of a state with light factors
    /// `factors`, in a visibility state whose resolved table is `gather`.
    pub fn new(
        gamma: f32,
        base: Arc<Vec<[f32; 3]>>,
        factors: Vec<[f32; 3]>,
        gather: Arc<ResolvedGather>,
    ) -> LightVectors {
        LightVectors {
            gamma,
            current: Visit {
                base,
                base_factors: factors,
                vectors: HashMap::new(),
                gather,
                base_margins: OnceLock::new(),
            },
            stash: VecDeque::new(),
        }
    }

    /// I = I_x + Σ_l r_l ⊙ V_l for a state of light factors `factors` in the current
    /// visibility state, with the bound on its distance from the exact state's cells; None
    /// when a light that differs from the base state has no vector (or one that cannot
    /// express it).
    pub fn sum(&self, factors: &[[f32; 3]]) -> Option<Summed> {
        self.current.sum(self.gamma, factors, None)
    }

    /// The same in visibility state `visible`, met before: the sum and that state's
    /// resolved table; None if it was not met (or the sum cannot be made there).
    pub fn sum_visited(
        &self,
        visible: &[bool],
        factors: &[[f32; 3]],
    ) -> Option<(Summed, Arc<ResolvedGather>)> {
        let (_, visit) = self.stash.iter().find(|(state, _)| state == visible)?;
        let summed = visit.sum(self.gamma, factors, None)?;
        Some((summed, visit.gather.clone()))
    }

    /// A new vector for light `light`: `change` = P_E(ΔX_0) for its factor's change `delta`
    /// from the state with cells `before`, with what the sum then serves. None when the
    /// vector cannot express the change, or the light already has one.
    pub fn sum_with_new(
        &self,
        factors: &[[f32; 3]],
        light: u32,
        delta: [f32; 3],
        change: Vec<[f32; 3]>,
        before: &[[f32; 3]],
    ) -> Option<(Arc<LightVector>, Summed)> {
        if self.current.vectors.contains_key(&light) {
            return None;
        }
        // The bound 2γ·(I_before + I_after), I_after = I_before + V within a hair.
        let gamma = self.gamma;
        let bound = change
            .par_iter()
            .zip(before)
            .with_min_len(1024)
            .map(|(v, b)| {
                let after = [b[0] + v[0], b[1] + v[1], b[2] + v[2]];
                2.0 * gamma * (largest(b) + largest(&after)) * (1.0 + 4.0 * UNIT_ROUNDOFF)
            })
            .collect();
        let vector = Arc::new(LightVector {
            delta,
            change,
            bound,
        });
        let summed = self.current.sum(gamma, factors, Some((light, &vector)))?;
        Some((vector, summed))
    }

    /// Keeps `vector` as light `light`'s in the current visibility state.
    pub fn keep(&mut self, light: u32, vector: Arc<LightVector>) {
        self.current.vectors.insert(light, vector);
    }

    /// A new base state in the same visibility state: its exact cells and light factors (the
    /// vectors stay: they depend on the visibility state alone).
    pub fn rebase(&mut self, base: Arc<Vec<[f32; 3]>>, factors: Vec<[f32; 3]>) {
        self.current.base = base;
        self.current.base_factors = factors;
        self.current.base_margins = OnceLock::new();
    }

    /// Moves to visibility state `visible` (leaving `leaving`, which is kept), whose exact
    /// cells `base` for light factors `factors` were just propagated through `gather`; its
    /// vectors come back if it was met before.
    pub fn switch(
        &mut self,
        leaving: &[bool],
        visible: &[bool],
        base: Arc<Vec<[f32; 3]>>,
        factors: Vec<[f32; 3]>,
        gather: Arc<ResolvedGather>,
    ) {
        let vectors = self
            .take_visited(visible)
            .map(|visit| visit.vectors)
            .unwrap_or_default();
        let visit = Visit {
            base,
            base_factors: factors,
            vectors,
            gather,
            base_margins: OnceLock::new(),
        };
        self.stash_current(leaving, visit);
    }

    /// Moves to visibility state `visible`, met before (`sum_visited` served it), leaving
    /// `leaving`. Should it no longer be kept (it is: the writer lock is held from the sum
    /// to here), the state gets a base no light factors match, so the next change
    /// propagates.
    pub fn restore(&mut self, leaving: &[bool], visible: &[bool], gather: Arc<ResolvedGather>) {
        let visit = self.take_visited(visible).unwrap_or_else(|| Visit {
            base: self.current.base.clone(),
            base_factors: vec![[f32::NAN; 3]; self.current.base_factors.len()],
            vectors: HashMap::new(),
            gather,
            base_margins: OnceLock::new(),
        });
        self.stash_current(leaving, visit);
    }

    fn take_visited(&mut self, visible: &[bool]) -> Option<Visit> {
        let at = self.stash.iter().position(|(state, _)| state == visible)?;
        self.stash.remove(at).map(|(_, visit)| visit)
    }

    fn stash_current(&mut self, leaving: &[bool], next: Visit) {
        let left = std::mem::replace(&mut self.current, next);
        self.stash.push_back((leaving.to_vec(), left));
        if self.stash.len() > STASHED_STATES {
            self.stash.pop_front();
        }
    }

    /// Lights with a vector in the current visibility state.
    pub fn lights(&self) -> usize {
        self.current.vectors.len()
    }
}

fn largest(rgb: &[f32; 3]) -> f32 {
    rgb[0].abs().max(rgb[1].abs()).max(rgb[2].abs())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn gather() -> Arc<ResolvedGather> {
        Arc::new(ResolvedGather::default())
    }

    fn vectors(base: Vec<[f32; 3]>, factors: Vec<[f32; 3]>) -> LightVectors {
        LightVectors::new(bound_gamma(3, 100, 4), Arc::new(base), factors, gather())
    }

    #[test]
    fn a_sum_scales_each_lights_vector_by_its_change_since_the_base() {
        let mut set = vectors(vec![[1.0, 1.0, 1.0], [2.0, 2.0, 2.0]], vec![[1.0; 3]; 2]);
        // Light 0 from 1 to 3: its vector is the bounced light of Δw = 2.
        let made = set
            .sum_with_new(
                &[[3.0; 3], [1.0; 3]],
                0,
                [2.0; 3],
                vec![[0.5; 3], [0.25; 3]],
                &[[1.0; 3], [2.0; 3]],
            )
            .expect("a vector for light 0");
        assert_eq!(*made.1.cells, vec![[1.5; 3], [2.25; 3]]);
        set.keep(0, made.0);
        // Back to 1: r = 0, the base exactly; to 2: half the vector.
        let back = set
            .sum(&[[1.0; 3], [1.0; 3]])
            .expect("light 0 has a vector");
        assert_eq!(*back.cells, vec![[1.0; 3], [2.0; 3]]);
        let half = set
            .sum(&[[2.0; 3], [1.0; 3]])
            .expect("light 0 has a vector");
        assert_eq!(*half.cells, vec![[1.25; 3], [2.125; 3]]);
        assert!(half
            .margins
            .iter()
            .zip(back.margins.iter())
            .all(|(h, b)| h > b));
        // Light 1 has no vector: no sum.
        assert!(set.sum(&[[1.0; 3], [2.0; 3]]).is_none());
    }

    #[test]
    fn the_base_state_met_again_is_its_own_cells_with_the_sums_margins() {
        let base = vec![[1.0, 2.0, 3.0], [0.5; 3]];
        let set = vectors(base.clone(), vec![[1.0; 3]]);
        let first = set.sum(&[[1.0; 3]]).expect("the base state");
        let again = set.sum(&[[1.0; 3]]).expect("the base state");
        assert_eq!(*first.cells, base);
        assert!(Arc::ptr_eq(&first.margins, &again.margins), "made once");
        // The margins of a sum of no vector: the base's γ·I and one rounding.
        let gamma = bound_gamma(3, 100, 4);
        for (cell, value) in base.iter().enumerate() {
            let expected = margin(gamma, gamma * largest(value), value, 1);
            assert_eq!(first.margins[cell], expected);
            assert!(expected > gamma * largest(value));
        }
    }

    #[test]
    fn a_channel_the_vector_lacks_cannot_be_scaled() {
        let mut set = vectors(vec![[1.0; 3]], vec![[1.0; 3]]);
        let red_only = [2.0, 1.0, 1.0];
        let (vector, _) = set
            .sum_with_new(
                &[red_only],
                0,
                [1.0, 0.0, 0.0],
                vec![[0.5, 0.0, 0.0]],
                &[[1.0; 3]],
            )
            .expect("a red vector");
        set.keep(0, vector);
        assert!(set.sum(&[[3.0, 1.0, 1.0]]).is_some());
        assert!(set.sum(&[[2.0, 2.0, 1.0]]).is_none(), "green is not in it");
    }

    #[test]
    fn a_visibility_state_met_again_gets_its_vectors_back() {
        let mut set = vectors(vec![[1.0; 3]], vec![[1.0; 3]]);
        let (vector, _) = set
            .sum_with_new(&[[2.0; 3]], 0, [1.0; 3], vec![[1.0; 3]], &[[1.0; 3]])
            .expect("a vector");
        set.keep(0, vector);
        let (all, hidden) = ([true, true], [true, false]);
        set.switch(
            &all,
            &hidden,
            Arc::new(vec![[0.5; 3]]),
            vec![[2.0; 3]],
            gather(),
        );
        assert_eq!(set.lights(), 0);
        // Back in the first state with light 0 at 2: its base (at 1) and vector sum it.
        let (back, _) = set
            .sum_visited(&all, &[[2.0; 3]])
            .expect("the first state was met");
        assert_eq!(*back.cells, vec![[2.0; 3]]);
        assert!(set.sum_visited(&[false, false], &[[2.0; 3]]).is_none());
        set.restore(&hidden, &all, gather());
        assert_eq!(set.lights(), 1);
        let off = set.sum(&[[0.0; 3]]).expect("the vector is back");
        assert_eq!(*off.cells, vec![[0.0; 3]]);
        // And the hidden state's base is kept for a return there.
        let (hidden_again, _) = set.sum_visited(&hidden, &[[2.0; 3]]).expect("kept");
        assert_eq!(*hidden_again.cells, vec![[0.5; 3]]);
    }

    #[test]
    fn the_bound_grows_with_the_work() {
        assert!(bound_gamma(3, 1000, 8) > bound_gamma(3, 100, 8));
        assert!(bound_gamma(3, 100, 8) > bound_gamma(1, 100, 8));
        let gamma = bound_gamma(3, 1000, 8);
        assert!(gamma > 3000.0 * UNIT_ROUNDOFF && gamma < 1e-3, "{gamma}");
    }
}

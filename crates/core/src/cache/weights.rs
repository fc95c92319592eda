//! The weight of every term in a state.
//!
//! Exact model: w = I_l if the term's condition holds (P ⊆ E, A ∩ E = ∅), else 0, so
//! L = B + Σ w·v. Poster's model: w = I_l · (1 − |A ∩ E|), and each light's sum is clamped,
//! L = B + Σ_l max(0, Σ_{terms of l} w·v) = B + Σ_l I_l·max(0, C_l − Σ_{m∈E} S_{m→l}).
//! I_l is the light's set intensity (0 when off; 1 for static lights, which nobody changes;
//! 0 when the light is emitted by a hidden object).

use serde::{Deserialize, Serialize};

use crate::bake::Bake;
use crate::state::LightingState;

/// How a state's light map is made from the bake's terms (the module doc's formulas).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Model {
    /// Condition-keyed terms: equals a from-scratch bake of the state.
    #[default]
    Exact,
    /// The poster's model (Öztürk & Akyüz 2017): per-light base minus per-object shadows,
    /// clamped. Named `paper` on the command line, in the API and in bakes' reports.
    #[serde(rename = "paper")]
    Poster,
}

impl std::str::FromStr for Model {
    type Err = String;
    fn from_str(text: &str) -> Result<Self, Self::Err> {
        match text {
            "exact" => Ok(Model::Exact),
            "paper" => Ok(Model::Poster),
            other => Err(format!(
                "unknown model '{other}' (expected 'exact' or 'paper')"
            )),
        }
    }
}

impl Model {
    /// Its name on the command line, in the API and in bakes' reports: `exact` or `paper`.
    pub fn name(self) -> &'static str {
        match self {
            Model::Exact => "exact",
            Model::Poster => "paper",
        }
    }
}

/// Per term, its RGB weight in one state under one model.
#[derive(Clone, Debug, PartialEq)]
pub struct TermWeights {
    /// The model they are weights of.
    pub model: Model,
    /// Per term of `Bake::terms`, in order, its RGB weight w.
    pub per_term: Vec<[f32; 3]>,
}

/// I_l per light in a state.
pub fn light_factors(bake: &Bake, state: &LightingState) -> Vec<[f32; 3]> {
    bake.lights
        .iter()
        .zip(&state.lights)
        .map(|(light, setting)| {
            if light
                .emitter_object
                .is_some_and(|m| !state.visible[m as usize])
            {
                [0.0; 3]
            } else if light.is_static {
                [1.0; 3]
            } else {
                setting.effective()
            }
        })
        .collect()
}

/// Every term's RGB weight in `state` under `model`: w = I_l · h, where h is 1 if the term's
/// condition holds and 0 if not, except under the poster's model for a term no object emits,
/// where h = 1 − |A ∩ E|.
pub fn term_weights(bake: &Bake, state: &LightingState, model: Model) -> TermWeights {
    let factors = light_factors(bake, state);
    let per_term = bake
        .terms
        .iter()
        .map(|term| {
            let intensity = factors[term.light as usize];
            let scale = match model {
                Model::Exact => term.condition.holds(&state.visible) as u32 as f32,
                Model::Poster if term.condition.present.is_empty() => {
                    1.0 - term.condition.blocking_count(&state.visible) as f32
                }
                Model::Poster => term.condition.holds(&state.visible) as u32 as f32,
            };
            // 0 · anything is +0 here (no −0), so unchanged weights compare equal bit for bit.
            if scale == 0.0 {
                [0.0; 3]
            } else {
                intensity.map(|i| i * scale)
            }
        })
        .collect();
    TermWeights { model, per_term }
}

//! The lighting states the evaluation reaches: random ones from a fixed seed, and designed ones.
//!
//! A random state is the initial state (every light on as authored, every object visible)
//! with 1 to `MAX_CHANGES` changes, as a user makes them: a modifiable light switched off, a
//! modifiable light dimmed (to 20–90 %, sometimes tinted), or a toggleable object hidden. The
//! generator is SplitMix64, so the same seed gives the same states on every machine.

use serde::{Deserialize, Serialize};

use relight_core::bake::Bake;
use relight_core::live::NamedChange;
use relight_core::state::{Change, LightingState};

/// The most changes one random state makes from the initial state.
pub const MAX_CHANGES: u64 = 4;

/// SplitMix64 (Steele, Lea, Flood 2014): small, fast, and good enough for picking states.
pub struct SplitMix64(u64);

impl SplitMix64 {
    pub fn new(seed: u64) -> SplitMix64 {
        SplitMix64(seed)
    }

    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }

    /// Uniform in [0, 1).
    pub fn unit(&mut self) -> f32 {
        (self.next_u64() >> 40) as f32 / (1u64 << 24) as f32
    }

    /// Uniform in 0..n (n > 0).
    pub fn below(&mut self, n: u64) -> u64 {
        self.next_u64() % n
    }
}

/// A state the evaluation visits, with a human-readable description of what changed.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct EvalState {
    pub name: String,
    pub description: String,
    pub state: LightingState,
}

/// `count` random states of `bake`'s lights and objects, from `seed`.
pub fn random_states(bake: &Bake, count: usize, seed: u64) -> Vec<EvalState> {
    let mut rng = SplitMix64::new(seed);
    let modifiable: Vec<usize> = (0..bake.lights.len())
        .filter(|&i| !bake.lights[i].is_static)
        .collect();
    let objects = bake.objects.len();
    let targets = modifiable.len() + objects;
    let initial = LightingState::initial(bake.lights.len(), objects);
    (0..count)
        .map(|n| {
            let mut state = initial.clone();
            let mut said = Vec::new();
            if targets > 0 {
                let changes = (1 + rng.below(MAX_CHANGES)).min(targets as u64);
                let mut chosen: Vec<usize> = Vec::new();
                while chosen.len() < changes as usize {
                    let pick = rng.below(targets as u64) as usize;
                    if !chosen.contains(&pick) {
                        chosen.push(pick);
                    }
                }
                for pick in chosen {
                    if pick < modifiable.len() {
                        let light = modifiable[pick];
                        let name = &bake.lights[light].name;
                        if rng.unit() < 0.4 {
                            state.lights[light].on = false;
                            said.push(format!("{name} off"));
                        } else {
                            let level = 0.2 + 0.7 * rng.unit();
                            let rgb = if rng.unit() < 0.3 {
                                [
                                    level,
                                    level * (0.6 + 0.4 * rng.unit()),
                                    level * (0.3 + 0.7 * rng.unit()),
                                ]
                            } else {
                                [level; 3]
                            };
                            // Two decimals: states are easy to retype with `--set`.
                            let rgb = rgb.map(|c| (c * 100.0).round() / 100.0);
                            state.lights[light].intensity = rgb;
                            said.push(format!("{name} at {}", format_rgb(rgb)));
                        }
                    } else {
                        let object = pick - modifiable.len();
                        state.visible[object] = false;
                        said.push(format!("{} hidden", bake.objects[object].name));
                    }
                }
            }
            EvalState {
                name: format!("random_{:02}", n + 1),
                description: said.join(", "),
                state,
            }
        })
        .collect()
}

/// The designed state where the poster's model does worst: every object visible (every
/// shadow subtracted at once), every light on as authored.
pub fn all_on(bake: &Bake) -> EvalState {
    EvalState {
        name: "all_on".into(),
        description: "all objects visible, all lights on as authored".into(),
        state: LightingState::initial(bake.lights.len(), bake.objects.len()),
    }
}

fn format_rgb(rgb: [f32; 3]) -> String {
    if rgb[0] == rgb[1] && rgb[1] == rgb[2] {
        format!("{}", rgb[0])
    } else {
        format!("({}, {}, {})", rgb[0], rgb[1], rgb[2])
    }
}

/// The named changes that take `from` to `to` (lights by name, objects by name).
pub fn changes_between(bake: &Bake, from: &LightingState, to: &LightingState) -> Vec<NamedChange> {
    let mut changes = Vec::new();
    for (i, (a, b)) in from.lights.iter().zip(&to.lights).enumerate() {
        if bake.lights[i].is_static {
            continue;
        }
        let name = &bake.lights[i].name;
        if a.intensity != b.intensity {
            changes.push(NamedChange::new(
                name.clone(),
                Change::LightIntensity(b.intensity),
            ));
        }
        if a.on != b.on {
            changes.push(NamedChange::new(name.clone(), Change::LightOn(b.on)));
        }
    }
    for (i, (a, b)) in from.visible.iter().zip(&to.visible).enumerate() {
        if a != b {
            changes.push(NamedChange::new(
                bake.objects[i].name.clone(),
                Change::ObjectVisible(*b),
            ));
        }
    }
    changes
}

/// The `--set` arguments that make `state` from the initial state (for the report).
pub fn set_arguments(bake: &Bake, state: &LightingState) -> Vec<String> {
    let initial = LightingState::initial(bake.lights.len(), bake.objects.len());
    changes_between(bake, &initial, state)
        .into_iter()
        .map(|named| match named.change {
            Change::LightOn(on) => format!("{}.on={on}", named.name),
            Change::LightIntensity([r, g, b]) if r == g && g == b => {
                format!("{}.intensity={r}", named.name)
            }
            Change::LightIntensity([r, g, b]) => format!("{}.intensity={r},{g},{b}", named.name),
            Change::ObjectVisible(visible) => format!("{}.visible={visible}", named.name),
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn splitmix_is_deterministic_and_in_range() {
        let (mut a, mut b) = (SplitMix64::new(7), SplitMix64::new(7));
        for _ in 0..1000 {
            let (x, y) = (a.unit(), b.unit());
            assert_eq!(x, y);
            assert!((0.0..1.0).contains(&x));
            assert!(a.below(5) < 5);
            b.below(5);
        }
    }
}

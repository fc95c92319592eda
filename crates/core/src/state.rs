//! A lighting state: for every light, on/off and an RGB intensity multiplier; for every
//! toggleable object, whether it is visible. Shared vocabulary of `rebake`, the cache, the
//! compositor and the server, and the parser of `--set name.field=value`.
//!
//! `intensity` multiplies the light's authored emission (glTF colour × intensity) per channel:
//! `[1,1,1]` is the light as authored, `[2,2,2]` twice as bright.

use serde::{Deserialize, Serialize};
use thiserror::Error;

/// Largest intensity multiplier accepted on any channel.
pub const MAX_INTENSITY: f32 = 1.0e6;

/// One light's setting: switched on or off, and its RGB intensity multiplier (kept while off).
/// The default is on, as authored (`[1, 1, 1]`).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct LightSetting {
    /// Whether the light shines.
    pub on: bool,
    /// Per-channel factor on the authored emission (linear RGB): finite, ≥ 0 and at most
    /// `MAX_INTENSITY` (`validate_intensity`).
    pub intensity: [f32; 3],
}

impl Default for LightSetting {
    fn default() -> Self {
        LightSetting {
            on: true,
            intensity: [1.0; 3],
        }
    }
}

impl LightSetting {
    /// The per-channel factor this setting applies: I if on, 0 if off.
    pub fn effective(&self) -> [f32; 3] {
        if self.on {
            self.intensity
        } else {
            [0.0; 3]
        }
    }
}

/// A whole lighting state: a setting per light and a visibility per toggleable object, both in
/// the bake's order (`Bake::lights`, `Bake::objects`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct LightingState {
    /// Per light, in the bake's light order.
    pub lights: Vec<LightSetting>,
    /// Per toggleable object, in the bake's object order: whether it is shown.
    pub visible: Vec<bool>,
}

impl LightingState {
    /// Every light on as authored, every object visible.
    pub fn initial(light_count: usize, object_count: usize) -> Self {
        LightingState {
            lights: vec![LightSetting::default(); light_count],
            visible: vec![true; object_count],
        }
    }
}

/// One change to a state.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Change {
    /// Switch a light on (true) or off (false).
    LightOn(bool),
    /// Set a light's RGB intensity multiplier.
    LightIntensity([f32; 3]),
    /// Show (true) or hide (false) a toggleable object.
    ObjectVisible(bool),
}

/// Why a change could not be parsed or applied; nothing was changed.
#[derive(Debug, Error, PartialEq)]
pub enum StateError {
    /// The `--set` text is not `NAME.FIELD=VALUE` (or the name is empty): the whole text.
    #[error("--set expects NAME.FIELD=VALUE (FIELD is on, intensity or visible), got {0:?}")]
    Syntax(String),
    /// The field is none of `on`, `intensity` and `visible`.
    #[error("unknown field {field:?} in {text:?}: use on, intensity or visible")]
    UnknownField {
        /// The field given.
        field: String,
        /// The whole `--set` text.
        text: String,
    },
    /// The value of `on` or `visible` is not a boolean word: the value given.
    #[error("{0:?} is not a boolean (true/false)")]
    NotBool(String),
    /// The intensity is neither one number nor three comma-separated ones: the value given.
    #[error("intensity {0:?} must be one number or three comma-separated numbers")]
    BadIntensity(String),
    /// A channel of the intensity is not finite, negative, or above the maximum.
    #[error("intensity {value:?} is invalid: every channel must be finite, ≥ 0 and ≤ {max}")]
    IntensityRange {
        /// The intensity given (RGB).
        value: [f32; 3],
        /// The largest value a channel may have (`MAX_INTENSITY`).
        max: f32,
    },
    /// No light has this name: the name, and what it might have meant.
    #[error("no light named {0:?}{1}")]
    UnknownLight(String, NameHint),
    /// No toggleable object has this name: the name, and what it might have meant.
    #[error("no toggleable object named {0:?}{1}")]
    UnknownObject(String, NameHint),
    /// The light of this name is static (`relight_static` or `--static`): it cannot change.
    #[error("light {0:?} is static (marked relight_static or --static) and cannot be changed")]
    StaticLight(String),
}

/// What an unknown name might have meant: the nearest names (by edit distance, ignoring
/// case), or, when none is near and there are few, all of them. Shown after the error.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct NameHint {
    /// The names within the edit-distance limit, nearest first (at most `NEAREST_SHOWN`).
    pub nearest: Vec<String>,
    /// Every name, when none is near and there are at most `ALL_NAMES_SHOWN`.
    pub all: Vec<String>,
    /// The name is of the other kind (an object asked for as a light, or a light as an
    /// object): the fields that kind takes, shown instead.
    pub other_kind: Option<Box<str>>,
}

/// Most names listed when none is near.
const ALL_NAMES_SHOWN: usize = 8;
/// Most near names suggested.
const NEAREST_SHOWN: usize = 3;

impl NameHint {
    /// The hint for `name` among `candidates`: those within an edit distance of a third of
    /// the name's length (at least 2), nearest first.
    pub fn for_name(name: &str, candidates: &[&str]) -> NameHint {
        let wanted = name.to_lowercase();
        let limit = (wanted.chars().count() / 3).max(2);
        let mut near: Vec<(usize, &str)> = candidates
            .iter()
            .map(|c| (edit_distance(&wanted, &c.to_lowercase()), *c))
            .filter(|(d, _)| *d <= limit)
            .collect();
        near.sort();
        near.truncate(NEAREST_SHOWN);
        let all = if near.is_empty() && candidates.len() <= ALL_NAMES_SHOWN {
            candidates.iter().map(|c| c.to_string()).collect()
        } else {
            Vec::new()
        };
        NameHint {
            nearest: near.into_iter().map(|(_, c)| c.to_string()).collect(),
            all,
            other_kind: None,
        }
    }
}

impl std::fmt::Display for NameHint {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let quoted = |names: &[String]| {
            names
                .iter()
                .map(|n| format!("{n:?}"))
                .collect::<Vec<_>>()
                .join(" or ")
        };
        if let Some(fields) = &self.other_kind {
            write!(f, "; it is {fields}")
        } else if !self.nearest.is_empty() {
            write!(f, "; did you mean {}?", quoted(&self.nearest))
        } else if !self.all.is_empty() {
            write!(
                f,
                "; the scene has {}",
                quoted(&self.all).replace(" or ", ", ")
            )
        } else {
            Ok(())
        }
    }
}

/// Levenshtein distance between `a` and `b`, by characters.
fn edit_distance(a: &str, b: &str) -> usize {
    let b: Vec<char> = b.chars().collect();
    let mut row: Vec<usize> = (0..=b.len()).collect();
    for (i, ca) in a.chars().enumerate() {
        let mut diagonal = row[0];
        row[0] = i + 1;
        for (j, cb) in b.iter().enumerate() {
            let substitution = diagonal + usize::from(ca != *cb);
            diagonal = row[j + 1];
            row[j + 1] = substitution.min(row[j] + 1).min(diagonal + 1);
        }
    }
    row[b.len()]
}

/// Checks an intensity triple: finite, non-negative, at most `MAX_INTENSITY`.
pub fn validate_intensity(value: [f32; 3]) -> Result<[f32; 3], StateError> {
    if value
        .iter()
        .all(|c| c.is_finite() && *c >= 0.0 && *c <= MAX_INTENSITY)
    {
        Ok(value)
    } else {
        Err(StateError::IntensityRange {
            value,
            max: MAX_INTENSITY,
        })
    }
}

/// Parses `lamp.on=false`, `ceiling.intensity=2,1.5,1`, `box_a.visible=false`.
pub fn parse_set(text: &str) -> Result<(String, Change), StateError> {
    let (target, value) = text
        .split_once('=')
        .ok_or_else(|| StateError::Syntax(text.into()))?;
    let (name, field) = target
        .rsplit_once('.')
        .ok_or_else(|| StateError::Syntax(text.into()))?;
    if name.is_empty() {
        return Err(StateError::Syntax(text.into()));
    }
    let value = value.trim();
    let change = match field {
        "on" => Change::LightOn(parse_bool(value)?),
        "visible" => Change::ObjectVisible(parse_bool(value)?),
        "intensity" => {
            let parts: Result<Vec<f32>, _> =
                value.split(',').map(|p| p.trim().parse::<f32>()).collect();
            let rgb = match parts
                .map_err(|_| StateError::BadIntensity(value.into()))?
                .as_slice()
            {
                [v] => [*v; 3],
                [r, g, b] => [*r, *g, *b],
                _ => return Err(StateError::BadIntensity(value.into())),
            };
            Change::LightIntensity(validate_intensity(rgb)?)
        }
        other => {
            return Err(StateError::UnknownField {
                field: other.into(),
                text: text.into(),
            })
        }
    };
    Ok((name.to_string(), change))
}

fn parse_bool(value: &str) -> Result<bool, StateError> {
    match value {
        "true" | "1" | "on" | "yes" => Ok(true),
        "false" | "0" | "off" | "no" => Ok(false),
        other => Err(StateError::NotBool(other.into())),
    }
}

/// The names a state is addressed by: lights (with whether each is static) and objects.
pub trait StateNames {
    /// Every light's name, in state order, with whether the light is static.
    fn light_names(&self) -> Vec<(&str, bool)>;
    /// Every toggleable object's name, in state order.
    fn object_names(&self) -> Vec<&str>;
}

/// Resolves a named change to light or object indices, refusing unknown names and static lights.
pub fn resolve(names: &dyn StateNames, name: &str, change: Change) -> Result<Target, StateError> {
    match change {
        Change::LightOn(_) | Change::LightIntensity(_) => {
            let lights = names.light_names();
            let index = lights.iter().position(|(n, _)| *n == name).ok_or_else(|| {
                let candidates: Vec<&str> = lights.iter().map(|(n, _)| *n).collect();
                let mut hint = NameHint::for_name(name, &candidates);
                if names.object_names().contains(&name) {
                    hint.other_kind = Some(format!(
                        "a toggleable object: its field is visible ({name}.visible=false, or {{\"visible\": false}} over HTTP)"
                    ).into());
                }
                StateError::UnknownLight(name.into(), hint)
            })?;
            if lights[index].1 {
                return Err(StateError::StaticLight(name.into()));
            }
            Ok(Target::Light(index))
        }
        Change::ObjectVisible(_) => {
            let objects = names.object_names();
            objects
                .iter()
                .position(|n| *n == name)
                .map(Target::Object)
                .ok_or_else(|| {
                    let mut hint = NameHint::for_name(name, &objects);
                    if names.light_names().iter().any(|(n, _)| *n == name) {
                        hint.other_kind = Some(format!(
                            "a light: its fields are on and intensity ({name}.on=false, or {{\"on\": false}} over HTTP)"
                        ).into());
                    }
                    StateError::UnknownObject(name.into(), hint)
                })
        }
    }
}

/// What a named change addresses, by index into the state.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Target {
    /// The light at this index of `LightingState::lights`.
    Light(usize),
    /// The object at this index of `LightingState::visible`.
    Object(usize),
}

/// Applies a resolved change to a state.
pub fn apply(state: &mut LightingState, target: Target, change: Change) {
    match (target, change) {
        (Target::Light(i), Change::LightOn(on)) => state.lights[i].on = on,
        (Target::Light(i), Change::LightIntensity(rgb)) => state.lights[i].intensity = rgb,
        (Target::Object(i), Change::ObjectVisible(visible)) => state.visible[i] = visible,
        _ => {}
    }
}

/// Parses and applies every `--set` to a copy of `state`; nothing changes on error.
pub fn apply_sets(
    names: &dyn StateNames,
    state: &LightingState,
    sets: &[String],
) -> Result<LightingState, StateError> {
    let mut next = state.clone();
    for text in sets {
        let (name, change) = parse_set(text)?;
        let target = resolve(names, &name, change)?;
        apply(&mut next, target, change);
    }
    Ok(next)
}

#[cfg(test)]
mod tests {
    use super::*;

    struct Names;
    impl StateNames for Names {
        fn light_names(&self) -> Vec<(&str, bool)> {
            vec![("lamp", false), ("sun", true)]
        }
        fn object_names(&self) -> Vec<&str> {
            vec!["box_a"]
        }
    }

    #[test]
    fn parses_every_field() {
        assert_eq!(
            parse_set("lamp.on=false"),
            Ok(("lamp".into(), Change::LightOn(false)))
        );
        assert_eq!(
            parse_set("a.b.intensity=2,1.5,1"),
            Ok(("a.b".into(), Change::LightIntensity([2.0, 1.5, 1.0])))
        );
        assert_eq!(
            parse_set("lamp.intensity=3"),
            Ok(("lamp".into(), Change::LightIntensity([3.0; 3])))
        );
        assert_eq!(
            parse_set("box_a.visible=0"),
            Ok(("box_a".into(), Change::ObjectVisible(false)))
        );
    }

    #[test]
    fn refuses_bad_input_by_cause() {
        assert!(matches!(
            parse_set("lamp=false"),
            Err(StateError::Syntax(_))
        ));
        assert!(matches!(
            parse_set("lamp.colour=1"),
            Err(StateError::UnknownField { .. })
        ));
        assert!(matches!(
            parse_set("lamp.on=maybe"),
            Err(StateError::NotBool(_))
        ));
        assert!(matches!(
            parse_set("lamp.intensity=1,2"),
            Err(StateError::BadIntensity(_))
        ));
        assert!(matches!(
            parse_set("lamp.intensity=-1"),
            Err(StateError::IntensityRange { .. })
        ));
        assert!(matches!(
            parse_set("lamp.intensity=NaN"),
            Err(StateError::IntensityRange { .. })
        ));
        assert!(matches!(
            parse_set("lamp.intensity=1e7"),
            Err(StateError::IntensityRange { .. })
        ));
        let state = LightingState::initial(2, 1);
        assert!(matches!(
            apply_sets(&Names, &state, &["nope.on=false".into()]),
            Err(StateError::UnknownLight(name, _)) if name == "nope"
        ));
        assert!(matches!(
            apply_sets(&Names, &state, &["lamp.visible=false".into()]),
            Err(StateError::UnknownObject(name, _)) if name == "lamp"
        ));
        assert_eq!(
            apply_sets(&Names, &state, &["sun.on=false".into()]),
            Err(StateError::StaticLight("sun".into()))
        );
    }

    #[test]
    fn a_name_of_the_other_kind_says_which_fields_it_takes() {
        let state = LightingState::initial(2, 1);
        let object_as_light = apply_sets(&Names, &state, &["box_a.on=false".into()])
            .err()
            .map(|e| e.to_string())
            .unwrap_or_default();
        assert!(
            object_as_light.contains("no light named \"box_a\"")
                && object_as_light.contains("toggleable object")
                && object_as_light.contains("visible"),
            "{object_as_light}"
        );
        let light_as_object = apply_sets(&Names, &state, &["lamp.visible=false".into()])
            .err()
            .map(|e| e.to_string())
            .unwrap_or_default();
        assert!(
            light_as_object.contains("a light") && light_as_object.contains("on and intensity"),
            "{light_as_object}"
        );
    }

    #[test]
    fn unknown_names_suggest_the_nearest() {
        assert_eq!(edit_distance("kitten", "sitting"), 3);
        assert_eq!(edit_distance("", "abc"), 3);
        assert_eq!(edit_distance("same", "same"), 0);
        let names = ["Point_Orientation", "Point_Desk", "Spot_Hall", "Sun"];
        let hint = NameHint::for_name("point_orientaton", &names);
        assert_eq!(hint.nearest, ["Point_Orientation"]);
        let text = StateError::UnknownLight("point_orientaton".into(), hint).to_string();
        assert!(
            text.starts_with("no light named \"point_orientaton\"")
                && text.ends_with("; did you mean \"Point_Orientation\"?"),
            "{text}"
        );
        // Nothing near: a short list is shown whole, a long one not at all.
        let hint = NameHint::for_name("garage", &names);
        assert!(hint.nearest.is_empty());
        assert!(
            hint.to_string().contains("\"Spot_Hall\", \"Sun\""),
            "{hint}"
        );
        let many: Vec<String> = (0..20).map(|i| format!("light_{i}")).collect();
        let many: Vec<&str> = many.iter().map(String::as_str).collect();
        assert_eq!(NameHint::for_name("garage", &many).to_string(), "");
    }

    #[test]
    fn applies_in_order_on_a_copy() {
        let state = LightingState::initial(2, 1);
        let next = apply_sets(
            &Names,
            &state,
            &["lamp.on=false".into(), "box_a.visible=false".into()],
        )
        .unwrap();
        assert!(!next.lights[0].on && !next.visible[0]);
        assert!(state.lights[0].on, "the input state is untouched");
    }
}

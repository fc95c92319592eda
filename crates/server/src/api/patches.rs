//! Request bodies: the changes `PATCH /api/lights/{name}`, `PATCH /api/objects/{name}` and
//! `POST /api/state` take, unknown fields refused (a misspelt field is an error, not a
//! silent no-op), each turned into the engine's `NamedChange`s.

use std::collections::BTreeMap;

use serde::{Deserialize, Deserializer};

use crate::error::ApiError;
use relight_core::live::NamedChange;
use relight_core::state::Change;

/// `PATCH /api/lights/{name}`, and one light of `POST /api/state`.
#[derive(Clone, Debug, Default, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LightPatch {
    /// Switches the light on or off (absent: left as it is).
    pub on: Option<bool>,
    /// The new multiplier of the light's authored emission, per channel: `[r, g, b]`, or one
    /// number for all three (absent: left as it is). Each channel must be finite, ≥ 0 and at
    /// most `MAX_INTENSITY` (1e6), else 422.
    #[serde(default, deserialize_with = "three_channels")]
    pub intensity: Option<[f32; 3]>,
}

/// `[r, g, b]`, or one number for all three (as `--set NAME.intensity=2` takes), naming the
/// length when there are more or fewer channels (serde's own array reader calls a fourth
/// element "trailing characters").
fn three_channels<'de, D: Deserializer<'de>>(
    deserializer: D,
) -> Result<Option<[f32; 3]>, D::Error> {
    struct Channels;
    impl<'de> serde::de::Visitor<'de> for Channels {
        type Value = Option<[f32; 3]>;

        fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
            f.write_str("3 channels [r, g, b] or one number")
        }

        fn visit_none<E: serde::de::Error>(self) -> Result<Self::Value, E> {
            Ok(None)
        }

        fn visit_unit<E: serde::de::Error>(self) -> Result<Self::Value, E> {
            Ok(None)
        }

        fn visit_f64<E: serde::de::Error>(self, value: f64) -> Result<Self::Value, E> {
            Ok(Some([value as f32; 3]))
        }

        fn visit_i64<E: serde::de::Error>(self, value: i64) -> Result<Self::Value, E> {
            Ok(Some([value as f32; 3]))
        }

        fn visit_u64<E: serde::de::Error>(self, value: u64) -> Result<Self::Value, E> {
            Ok(Some([value as f32; 3]))
        }

        fn visit_seq<A: serde::de::SeqAccess<'de>>(
            self,
            mut seq: A,
        ) -> Result<Self::Value, A::Error> {
            let mut channels: Vec<f32> = Vec::with_capacity(3);
            while let Some(channel) = seq.next_element::<f32>()? {
                channels.push(channel);
            }
            <[f32; 3]>::try_from(channels)
                .map(Some)
                .map_err(|channels| {
                    serde::de::Error::invalid_length(channels.len(), &"3 channels [r, g, b]")
                })
        }
    }
    deserializer.deserialize_any(Channels)
}

/// `PATCH /api/objects/{name}`, and one object of `POST /api/state`.
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ObjectPatch {
    /// Shows (true) or hides (false) the object; required.
    pub visible: bool,
}

/// `POST /api/state`: many changes applied as one atomic step.
#[derive(Clone, Debug, Default, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StatePatch {
    /// Changes to lights, by name (absent: none).
    #[serde(default)]
    pub lights: BTreeMap<String, LightPatch>,
    /// Changes to toggleable objects, by name (absent: none).
    #[serde(default)]
    pub objects: BTreeMap<String, ObjectPatch>,
}

impl LightPatch {
    /// The session changes this patch makes to the light `name`; 422 if it gives neither
    /// `on` nor `intensity`.
    pub fn changes(&self, name: &str) -> Result<Vec<NamedChange>, ApiError> {
        let mut changes = Vec::new();
        if let Some(on) = self.on {
            changes.push(NamedChange::new(name, Change::LightOn(on)));
        }
        if let Some(intensity) = self.intensity {
            changes.push(NamedChange::new(name, Change::LightIntensity(intensity)));
        }
        if changes.is_empty() {
            return Err(ApiError::unprocessable(format!(
                "nothing to change for light {name:?}: give \"on\" and/or \"intensity\""
            )));
        }
        Ok(changes)
    }
}

impl ObjectPatch {
    /// The session change this patch makes to the object `name`.
    pub fn change(&self, name: &str) -> NamedChange {
        NamedChange::new(name, Change::ObjectVisible(self.visible))
    }
}

impl StatePatch {
    /// Every change of the patch, lights first, to be applied as one step; 422 for a light
    /// patch that changes nothing.
    pub fn changes(&self) -> Result<Vec<NamedChange>, ApiError> {
        let mut changes = Vec::new();
        for (name, patch) in &self.lights {
            changes.extend(patch.changes(name)?);
        }
        changes.extend(self.objects.iter().map(|(name, patch)| patch.change(name)));
        Ok(changes)
    }
}

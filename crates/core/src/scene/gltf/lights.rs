//! KHR_lights_punctual lights (point, spot, directional) with their `relight_static` and
//! `relight_angular_radius` marks, checked before and after the glTF parser sees them; and
//! the notes on the scene's light balance (no light at all; emitters too faint to matter).

use glam::{Mat4, Vec3};

use super::Loader;
use crate::scene::light::{Light, LightKind};
use crate::scene::{marks, SceneError};

/// Light intensities the glTF parser would only call "invalid type" (a string "NaN", say)
/// are reported by light name before parsing (`root` is the file's JSON).
pub(super) fn check_light_numbers(root: &serde_json::Value) -> Result<(), SceneError> {
    let Some(lights) = root
        .pointer("/extensions/KHR_lights_punctual/lights")
        .and_then(|l| l.as_array())
    else {
        return Ok(());
    };
    for (index, light) in lights.iter().enumerate() {
        let Some(intensity) = light.get("intensity") else {
            continue;
        };
        if intensity
            .as_f64()
            .is_some_and(|v| v.is_finite() && v >= 0.0)
        {
            continue;
        }
        let node_name = root["nodes"].as_array().and_then(|nodes| {
            nodes.iter().enumerate().find_map(|(i, node)| {
                (node
                    .pointer("/extensions/KHR_lights_punctual/light")
                    .and_then(|l| l.as_u64())
                    == Some(index as u64))
                .then(|| {
                    node["name"]
                        .as_str()
                        .map(str::to_string)
                        .unwrap_or_else(|| format!("node{i}"))
                })
            })
        });
        return Err(SceneError::BadLight {
            light: node_name.unwrap_or_else(|| format!("light {index}")),
            reason: format!("intensity {intensity} is negative or not a number"),
        });
    }
    Ok(())
}

impl Loader<'_> {
    pub(super) fn add_light(
        &mut self,
        node: &gltf::Node,
        name: &str,
        light: &gltf::khr_lights_punctual::Light,
        world: Mat4,
    ) -> Result<(), SceneError> {
        let bad = |reason: String| SceneError::BadLight {
            light: name.into(),
            reason,
        };
        let intensity = light.intensity();
        if !intensity.is_finite() || intensity < 0.0 {
            return Err(bad(format!(
                "intensity {intensity} is negative or not a number"
            )));
        }
        let color = Vec3::from(light.color());
        if !color.is_finite() || color.min_element() < 0.0 {
            return Err(bad(format!("colour {color} is negative or not a number")));
        }
        let range = light.range();
        if let Some(range) = range {
            if !(range.is_finite() && range > 0.0) {
                return Err(bad(format!("range {range} must be a positive number")));
            }
        }
        let position = world.transform_point3(Vec3::ZERO).to_array();
        let direction = world.transform_vector3(Vec3::NEG_Z).normalize_or_zero();
        if direction == Vec3::ZERO
            && !matches!(light.kind(), gltf::khr_lights_punctual::Kind::Point)
        {
            return Err(bad(
                "its node transform collapses the light's direction".into()
            ));
        }
        let extras = marks::extras_value(node.extras());
        let kind = match light.kind() {
            gltf::khr_lights_punctual::Kind::Point => LightKind::Point { position, range },
            gltf::khr_lights_punctual::Kind::Spot {
                inner_cone_angle,
                outer_cone_angle,
            } => {
                if !(0.0..=std::f32::consts::FRAC_PI_2).contains(&outer_cone_angle)
                    || !(0.0..=outer_cone_angle).contains(&inner_cone_angle)
                {
                    return Err(bad(format!(
                        "spot cone angles inner {inner_cone_angle}, outer {outer_cone_angle} must satisfy 0 ≤ inner ≤ outer ≤ π/2"
                    )));
                }
                LightKind::Spot {
                    position,
                    direction: direction.to_array(),
                    inner_cone_angle,
                    outer_cone_angle,
                    range,
                }
            }
            gltf::khr_lights_punctual::Kind::Directional => {
                let angular_radius = extras
                    .get("relight_angular_radius")
                    .and_then(serde_json::Value::as_f64)
                    .unwrap_or(0.0) as f32;
                if !(0.0..0.5).contains(&angular_radius) {
                    return Err(bad(format!(
                        "relight_angular_radius {angular_radius} must be in [0, 0.5) radians"
                    )));
                }
                LightKind::Directional {
                    direction: direction.to_array(),
                    angular_radius,
                }
            }
        };
        let is_static = match &self.overrides.static_lights {
            Some(list) => list.iter().any(|n| n == name),
            None => marks::flag(&extras, "relight_static"),
        };
        self.lights.push(Light {
            name: name.to_string(),
            kind,
            emission: (color * intensity).to_array(),
            is_static,
        });
        Ok(())
    }
}

/// An emissive mesh this many times fainter than the brightest lamp (or fainter still) is
/// reported: it adds nothing visible, which is almost never what was meant.
const FAINT_EMITTER_RATIO: f32 = 1e-6;
/// Most faint emissive meshes named in the note.
const FAINT_EMITTERS_NAMED: usize = 5;

impl Loader<'_> {
    /// Notes what makes a bake black or an emitter invisible: a scene without any light, and
    /// emissive meshes whose intensity (luminance × area, in cd, as seen face-on) is a
    /// millionth of the brightest point or spot light's or less — typically an emission
    /// exported without KHR_materials_emissive_strength beside lamps exported in candela.
    pub(super) fn note_light_balance(&mut self) {
        if self.lights.is_empty() {
            self.report.notes.push(
                "the scene has no light (no KHR_lights_punctual light and no emissive \
                 material): every texel will be black"
                    .into(),
            );
            return;
        }
        let Some((lamp, lamp_cd)) = self
            .lights
            .iter()
            .filter(|l| matches!(l.kind, LightKind::Point { .. } | LightKind::Spot { .. }))
            .map(|l| (l.name.as_str(), Vec3::from(l.emission).max_element()))
            .max_by(|a, b| a.1.total_cmp(&b.1))
        else {
            return;
        };
        let faint: Vec<String> = self
            .lights
            .iter()
            .filter_map(|l| {
                let LightKind::Area {
                    triangles, area, ..
                } = &l.kind
                else {
                    return None;
                };
                let luminance = triangles
                    .iter()
                    .map(|&t| self.raw_triangles[t as usize].emission.max_element())
                    .fold(0.0f32, f32::max);
                let candela = luminance * area;
                (candela <= lamp_cd * FAINT_EMITTER_RATIO).then(|| {
                    format!(
                        "'{}' ({luminance} cd/m² over {area} m², about {candela} cd)",
                        l.name
                    )
                })
            })
            .collect();
        if faint.is_empty() {
            return;
        }
        let more = faint.len().saturating_sub(FAINT_EMITTERS_NAMED);
        self.report.notes.push(format!(
            "emissive {} {}{} a millionth as bright as lamp '{lamp}' ({lamp_cd} cd) or less and \
             will add nothing visible; was the emission exported without its strength \
             (KHR_materials_emissive_strength)?",
            if faint.len() == 1 { "mesh" } else { "meshes" },
            faint[..faint.len().min(FAINT_EMITTERS_NAMED)].join(", "),
            if more > 0 {
                format!(" and {more} more are")
            } else if faint.len() == 1 {
                " is".to_string()
            } else {
                " are".to_string()
            },
        ));
    }
}

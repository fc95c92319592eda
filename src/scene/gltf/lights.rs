//! KHR_lights_punctual lights (point, spot, directional) with their `relight_static` and
//! `relight_angular_radius` marks, checked before and after the glTF parser sees them.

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

//! KHR_lights_punctual lights of a `SceneBuilder`: the point, spot and directional lights
//! callers describe, the calls that put each on a node of its own, what is checked of a light
//! on writing, and its glTF JSON.

use super::node::NodeContent;
use super::{NodeId, SceneBuilder};
use crate::glb::{json_f32, json_f32s};
use crate::transform::Transform;
use anyhow::{ensure, Result};
use serde_json::{json, Value};

/// A point light (KHR_lights_punctual `point`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PointLight {
    /// Linear RGB in [0,1].
    pub color: [f32; 3],
    /// Luminous intensity in candela.
    pub intensity_cd: f32,
    /// Distance beyond which the light may be cut off; `None` is unlimited.
    pub range: Option<f32>,
    /// Position in the parent's frame (the world, unless made a child).
    pub position: [f32; 3],
}

/// A spot light (KHR_lights_punctual `spot`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SpotLight {
    /// Linear RGB in [0,1].
    pub color: [f32; 3],
    /// Luminous intensity on the axis, in candela.
    pub intensity_cd: f32,
    /// Distance beyond which the light may be cut off; `None` is unlimited.
    pub range: Option<f32>,
    /// Position in the parent's frame (the world, unless made a child).
    pub position: [f32; 3],
    /// Where the cone points, in the parent's frame; need not be normalized.
    pub direction: [f32; 3],
    /// Radians from the axis where the falloff starts.
    pub inner_cone: f32,
    /// Radians from the axis where the light ends; `inner_cone < outer_cone <= π/2`.
    pub outer_cone: f32,
}

/// A directional light (KHR_lights_punctual `directional`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DirectionalLight {
    /// Linear RGB in [0,1].
    pub color: [f32; 3],
    /// Illuminance in lux on a surface facing the light.
    pub illuminance_lux: f32,
    /// Direction the light travels in; need not be normalized.
    pub direction: [f32; 3],
}

#[derive(Clone, Copy, Debug)]
enum LightKind {
    Point,
    Spot { inner_cone: f32, outer_cone: f32 },
    Directional,
}

#[derive(Clone, Debug)]
pub(super) struct Light {
    name: String,
    kind: LightKind,
    color: [f32; 3],
    intensity: f32,
    range: Option<f32>,
}

impl SceneBuilder {
    /// A point light on a node of its own named `name`; the light gets the same name.
    pub fn point_light(
        &mut self,
        name: impl Into<String>,
        light: &PointLight,
        extras: Option<Value>,
    ) -> NodeId {
        let name = name.into();
        let index = self.push_light(
            &name,
            LightKind::Point,
            light.color,
            light.intensity_cd,
            light.range,
        );
        let transform = Transform::at(light.position);
        self.push_node(name, transform, NodeContent::Light(index, None), extras)
    }

    /// A spot light on a node of its own, rotated so that its -Z points along `direction`.
    pub fn spot_light(
        &mut self,
        name: impl Into<String>,
        light: &SpotLight,
        extras: Option<Value>,
    ) -> NodeId {
        let name = name.into();
        let kind = LightKind::Spot {
            inner_cone: light.inner_cone,
            outer_cone: light.outer_cone,
        };
        let index = self.push_light(&name, kind, light.color, light.intensity_cd, light.range);
        let transform = Transform::at(light.position);
        let content = NodeContent::Light(index, Some(light.direction));
        self.push_node(name, transform, content, extras)
    }

    /// A directional light on a node of its own at the origin, rotated so that its -Z points
    /// along `direction`.
    pub fn directional_light(
        &mut self,
        name: impl Into<String>,
        light: &DirectionalLight,
        extras: Option<Value>,
    ) -> NodeId {
        let name = name.into();
        let kind = LightKind::Directional;
        let index = self.push_light(&name, kind, light.color, light.illuminance_lux, None);
        let content = NodeContent::Light(index, Some(light.direction));
        self.push_node(name, Transform::IDENTITY, content, extras)
    }

    fn push_light(
        &mut self,
        name: &str,
        kind: LightKind,
        color: [f32; 3],
        intensity: f32,
        range: Option<f32>,
    ) -> usize {
        self.lights.push(Light {
            name: name.to_string(),
            kind,
            color,
            intensity,
            range,
        });
        self.lights.len() - 1
    }
}

/// A colour in [0,1], a finite, non-negative intensity, a positive range if any, and a spot's
/// cones `0 <= inner < outer <= π/2`.
pub(super) fn validate_light(light: &Light) -> Result<()> {
    let name = &light.name;
    ensure!(
        light.color.iter().all(|c| (0.0..=1.0).contains(c)),
        "light {name:?}: colour must lie in [0,1]"
    );
    ensure!(
        light.intensity.is_finite() && light.intensity >= 0.0,
        "light {name:?}: intensity must be finite and non-negative"
    );
    if let Some(range) = light.range {
        ensure!(
            range.is_finite() && range > 0.0,
            "light {name:?}: range must be positive"
        );
    }
    if let LightKind::Spot {
        inner_cone,
        outer_cone,
    } = light.kind
    {
        ensure!(
            0.0 <= inner_cone
                && inner_cone < outer_cone
                && outer_cone <= std::f32::consts::FRAC_PI_2,
            "spot {name:?}: need 0 <= inner ({inner_cone}) < outer ({outer_cone}) <= π/2"
        );
    }
    Ok(())
}

pub(super) fn light_json(light: &Light) -> Value {
    let kind = match light.kind {
        LightKind::Point => "point",
        LightKind::Spot { .. } => "spot",
        LightKind::Directional => "directional",
    };
    let mut l = json!({
        "name": light.name,
        "type": kind,
        "color": json_f32s(&light.color),
        "intensity": json_f32(light.intensity),
    });
    if let Some(range) = light.range {
        l["range"] = json_f32(range);
    }
    if let LightKind::Spot {
        inner_cone,
        outer_cone,
    } = light.kind
    {
        l["spot"] =
            json!({"innerConeAngle": json_f32(inner_cone), "outerConeAngle": json_f32(outer_cone)});
    }
    l
}

//! Light sources as glTF defines them (KHR_lights_punctual) plus emissive meshes as area lights.
//!
//! Units follow the glTF extension: point and spot intensity in candela (lm/sr), directional
//! illuminance in lux (lm/m²), emissive surfaces in cd/m² (nits). `emission` is colour × intensity.

use glam::Vec3;
use serde::{Deserialize, Serialize};

/// What kind of emitter a light is, with its geometry in world space.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum LightKind {
    /// A point light, emitting the same intensity (cd) in every direction.
    Point {
        /// World-space position (the node's origin).
        position: [f32; 3],
        /// Distance past which the light is cut off, faded by glTF's window
        /// clamp(1 − (d/range)⁴, 0, 1); `None` reaches everywhere.
        range: Option<f32>,
    },
    /// A spot light: a point light inside a cone, faded between the inner and outer angle.
    Spot {
        /// World-space position (the node's origin).
        position: [f32; 3],
        /// Unit vector the spot points along (the node's −Z).
        direction: [f32; 3],
        /// Half-angle in radians of the cone of full intensity (0 ≤ inner ≤ outer).
        inner_cone_angle: f32,
        /// Half-angle in radians past which nothing is emitted (at most π/2).
        outer_cone_angle: f32,
        /// As a point light's `range`.
        range: Option<f32>,
    },
    /// A directional light (a sun): illuminance in lux from one direction, or from a small
    /// disc around it.
    Directional {
        /// Unit vector the light travels along (the node's −Z).
        direction: [f32; 3],
        /// Half-angle of the sun's disc in radians; 0 is a perfectly sharp light.
        angular_radius: f32,
    },
    /// An emissive mesh: luminance lives on its triangles (`SceneTriangle::emission`).
    Area {
        /// Index into `Scene::meshes` of the emissive mesh.
        mesh: u32,
        /// Indices into `Scene::triangles` of the emitting triangles.
        triangles: Vec<u32>,
        /// Total emitting area in scene units².
        area: f32,
    },
}

impl LightKind {
    /// Every kind's name (`name`), as bakes and the API spell them: a stored light of a kind
    /// not listed here is refused as corrupt, so a new kind is added here and in `name`.
    pub const NAMES: [&'static str; 4] = ["point", "spot", "directional", "area"];

    /// The kind's name in bakes and on the wire.
    pub fn name(&self) -> &'static str {
        match self {
            LightKind::Point { .. } => "point",
            LightKind::Spot { .. } => "spot",
            LightKind::Directional { .. } => "directional",
            LightKind::Area { .. } => "area",
        }
    }
}

/// A light addressed by its glTF node name.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Light {
    /// Its node's unique name (for an area light, its mesh instance's), by which states and
    /// the API address it.
    pub name: String,
    /// Its kind and geometry.
    #[serde(flatten)]
    pub kind: LightKind,
    /// colour × intensity, in the light kind's unit (cd, lux; (1,1,1) for area lights, whose
    /// luminance is per triangle).
    pub emission: [f32; 3],
    /// Marked `relight_static`: nobody can change it at run time.
    pub is_static: bool,
}

impl Light {
    /// `emission` as a vector: colour × intensity in the kind's unit (cd, lux), linear RGB.
    pub(crate) fn emission(&self) -> Vec3 {
        Vec3::from(self.emission)
    }
}

#[cfg(test)]
mod kind_names {
    use super::LightKind;

    #[test]
    fn every_kind_is_named_and_listed() {
        let kinds = [
            LightKind::Point {
                position: [0.0; 3],
                range: None,
            },
            LightKind::Spot {
                position: [0.0; 3],
                direction: [0.0, -1.0, 0.0],
                inner_cone_angle: 0.1,
                outer_cone_angle: 0.2,
                range: None,
            },
            LightKind::Directional {
                direction: [0.0, -1.0, 0.0],
                angular_radius: 0.0,
            },
            LightKind::Area {
                mesh: 0,
                triangles: Vec::new(),
                area: 1.0,
            },
        ];
        let names: Vec<&str> = kinds.iter().map(LightKind::name).collect();
        assert_eq!(names, LightKind::NAMES);
    }
}

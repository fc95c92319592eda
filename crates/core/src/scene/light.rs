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
    Point {
        position: [f32; 3],
        range: Option<f32>,
    },
    Spot {
        position: [f32; 3],
        /// Unit vector the spot points along (the node's −Z).
        direction: [f32; 3],
        inner_cone_angle: f32,
        outer_cone_angle: f32,
        range: Option<f32>,
    },
    Directional {
        /// Unit vector the light travels along (the node's −Z).
        direction: [f32; 3],
        /// Half-angle of the sun's disc in radians; 0 is a perfectly sharp light.
        angular_radius: f32,
    },
    /// An emissive mesh: luminance lives on its triangles (`SceneTriangle::emission`).
    Area {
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
    pub name: String,
    #[serde(flatten)]
    pub kind: LightKind,
    /// colour × intensity, in the light kind's unit (cd, lux; (1,1,1) for area lights, whose
    /// luminance is per triangle).
    pub emission: [f32; 3],
    /// Marked `relight_static`: nobody can change it at run time.
    pub is_static: bool,
}

impl Light {
    pub fn emission(&self) -> Vec3 {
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

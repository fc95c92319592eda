//! Materials of a `SceneBuilder`: the calls that add them, what is checked of them on
//! writing, and their glTF JSON (a fully rough dielectric, optionally emissive, with
//! KHR_materials_emissive_strength for a strength other than 1).

use super::{MaterialId, SceneBuilder, KHR_MATERIALS_EMISSIVE_STRENGTH};
use crate::glb::{json_f32, json_f32s};
use anyhow::{ensure, Result};
use serde_json::{json, Value};

#[derive(Clone, Debug)]
pub(super) struct Material {
    name: String,
    base_color: [f32; 4],
    emissive_factor: [f32; 3],
    pub(super) emissive_strength: f32,
    double_sided: bool,
}

impl SceneBuilder {
    /// A non-emissive, single-sided, fully rough dielectric material.
    pub fn material(&mut self, name: impl Into<String>, base_color: [f32; 4]) -> MaterialId {
        self.emissive_material(name, base_color, [0.0; 3], 1.0, false)
    }

    /// An emissive material: luminance = `emissive_factor` × `emissive_strength` cd/m²
    /// (`emissive_factor` in [0,1]; a strength other than 1 is written with
    /// KHR_materials_emissive_strength).
    pub fn emissive_material(
        &mut self,
        name: impl Into<String>,
        base_color: [f32; 4],
        emissive_factor: [f32; 3],
        emissive_strength: f32,
        double_sided: bool,
    ) -> MaterialId {
        self.materials.push(Material {
            name: name.into(),
            base_color,
            emissive_factor,
            emissive_strength,
            double_sided,
        });
        MaterialId(self.materials.len() - 1)
    }
}

/// Colours in [0,1] (brighter emission goes in the strength), a finite, non-negative strength.
pub(super) fn validate_material(material: &Material) -> Result<()> {
    let name = &material.name;
    ensure!(
        material.base_color.iter().all(|c| (0.0..=1.0).contains(c)),
        "material {name:?}: base colour must lie in [0,1]"
    );
    ensure!(
        material
            .emissive_factor
            .iter()
            .all(|c| (0.0..=1.0).contains(c)),
        "material {name:?}: emissive factor must lie in [0,1] (use the strength for more)"
    );
    ensure!(
        material.emissive_strength.is_finite() && material.emissive_strength >= 0.0,
        "material {name:?}: emissive strength must be finite and non-negative"
    );
    Ok(())
}

pub(super) fn material_json(material: &Material) -> Value {
    let mut m = json!({
        "name": material.name,
        "pbrMetallicRoughness": {
            "baseColorFactor": json_f32s(&material.base_color),
            "metallicFactor": 0.0,
            "roughnessFactor": 1.0,
        },
    });
    if material.emissive_factor != [0.0; 3] {
        m["emissiveFactor"] = json_f32s(&material.emissive_factor);
    }
    if material.emissive_strength != 1.0 {
        m["extensions"] = json!({
            KHR_MATERIALS_EMISSIVE_STRENGTH: {"emissiveStrength": json_f32(material.emissive_strength)}
        });
    }
    if material.double_sided {
        m["doubleSided"] = json!(true);
    }
    m
}

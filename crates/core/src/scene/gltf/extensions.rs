//! `extensionsRequired`, decided one extension at a time before the glTF parser's validation
//! sees them (it refuses every required extension it was not built with): those that change
//! neither geometry nor light transport as the baker sees it are accepted and taken off the
//! list; compressed geometry (Draco, meshopt) is accepted and decoded (`draco`, `meshopt`);
//! every other required extension is refused, by name, with what to do about it.

use std::collections::HashMap;

use crate::scene::SceneError;

/// Required extensions the loader accepts, and why each is harmless to a light-map bake.
const ACCEPTED: &[(&str, &str)] = &[
    (
        "KHR_lights_punctual",
        "read as point, spot and directional lights",
    ),
    (
        "KHR_materials_emissive_strength",
        "read as emission × strength",
    ),
    (
        "KHR_mesh_quantization",
        "integer vertex attributes are read and dequantized",
    ),
    (
        "EXT_mesh_gpu_instancing",
        "every instance becomes a mesh instance of its own",
    ),
    (
        "KHR_texture_transform",
        "read for alpha tests and the albedo sampled per bounce cell",
    ),
    (
        "KHR_materials_variants",
        "the default material of each primitive is used",
    ),
    ("KHR_materials_unlit", "the base colour is still the albedo"),
    (
        "KHR_materials_pbrSpecularGlossiness",
        "its diffuse factor × diffuse texture is the albedo",
    ),
    (
        "KHR_draco_mesh_compression",
        "Draco geometry is decoded (draco-core)",
    ),
    (
        "EXT_meshopt_compression",
        "meshopt geometry is decoded (meshoptimizer)",
    ),
    (
        "KHR_meshopt_compression",
        "meshopt geometry is decoded (meshoptimizer)",
    ),
    (
        "KHR_texture_basisu",
        "textures that only exist as KTX2 fall back to the factor",
    ),
    (
        "EXT_texture_webp",
        "WebP images are decoded (in preference to a fallback source)",
    ),
];

/// Required material extensions that change how a surface reflects specularly, transmits or
/// scatters light, never its diffuse albedo, which is all a light-map bake of diffuse
/// irradiance reads: accepted, with a note that the bake ignores them.
const DIFFUSE_NEUTRAL: &[&str] = &[
    "KHR_materials_anisotropy",
    "KHR_materials_clearcoat",
    "KHR_materials_dispersion",
    "KHR_materials_ior",
    "KHR_materials_iridescence",
    "KHR_materials_sheen",
    "KHR_materials_specular",
    "KHR_materials_transmission",
    "KHR_materials_volume",
];

/// Texture extensions whose images relight cannot decode.
pub(super) const UNDECODABLE_TEXTURES: &[&str] = &["KHR_texture_basisu"];

/// What `accept_required` found: whether KHR_mesh_quantization is in use (required or
/// merely used), and a note for each required extension accepted but ignored.
#[derive(Debug)]
pub(super) struct Accepted {
    pub quantized: bool,
    pub notes: Vec<String>,
}

/// Checks `root.extensions_required`: refuses the first one the baker cannot honour, and
/// removes the accepted ones so that the parser's validation does not refuse them.
pub(super) fn accept_required(
    path: &std::path::Path,
    root: &mut gltf::json::Root,
) -> Result<Accepted, SceneError> {
    let mut notes = Vec::new();
    for name in &root.extensions_required {
        if ACCEPTED.iter().any(|(accepted, _)| accepted == name) {
            continue;
        }
        if DIFFUSE_NEUTRAL.contains(&name.as_str()) {
            notes.push(format!(
                "the file requires {name}; it changes specular, transmitted or scattered light, \
                 not the diffuse albedo a light map is baked with, so the bake ignores it"
            ));
            continue;
        }
        let reason = format!(
            "it requires the glTF extension {name}, which relight does not support (it \
             accepts {}); export without it",
            ACCEPTED
                .iter()
                .map(|(accepted, _)| *accepted)
                .chain(DIFFUSE_NEUTRAL.iter().copied())
                .collect::<Vec<_>>()
                .join(", ")
        );
        return Err(SceneError::UnsupportedExtension {
            path: path.into(),
            extension: name.clone(),
            reason,
        });
    }
    root.extensions_required.clear();
    let quantized = root
        .extensions_used
        .iter()
        .any(|e| e == "KHR_mesh_quantization");
    Ok(Accepted { quantized, notes })
}

/// Textures (by index) whose image is only given through an extension relight cannot decode,
/// and that extension, from the file's raw JSON: the parser drops texture extensions.
pub(super) fn undecodable_textures(root: Option<&serde_json::Value>) -> HashMap<usize, String> {
    let Some(textures) = root
        .and_then(|r| r.get("textures"))
        .and_then(|t| t.as_array())
    else {
        return HashMap::new();
    };
    textures
        .iter()
        .enumerate()
        .filter(|(_, texture)| texture.get("source").is_none())
        .filter_map(|(index, texture)| {
            let extensions = texture.get("extensions")?.as_object()?;
            let name = UNDECODABLE_TEXTURES
                .iter()
                .find(|name| extensions.contains_key(**name))?;
            Some((index, name.to_string()))
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_accepted_extension_has_a_reason_and_an_unknown_one_is_refused_by_name() {
        assert!(ACCEPTED.iter().all(|(_, why)| !why.is_empty()));
        let mut root: gltf::json::Root = serde_json::from_str(
            r#"{"asset":{"version":"2.0"},"extensionsRequired":["KHR_texture_transform",
                "KHR_draco_mesh_compression", "EXT_meshopt_compression", "EXT_made_up"]}"#,
        )
        .unwrap();
        let error = accept_required(std::path::Path::new("s.gltf"), &mut root).unwrap_err();
        let text = error.to_string();
        assert!(text.contains("EXT_made_up"), "{text}");
        assert!(!text.contains("names KHR_draco"), "{text}");
    }

    #[test]
    fn material_extensions_that_keep_the_diffuse_albedo_are_accepted_with_a_note() {
        let mut root: gltf::json::Root = serde_json::from_str(
            r#"{"asset":{"version":"2.0"},"extensionsRequired":["KHR_materials_clearcoat",
                "KHR_materials_iridescence","KHR_texture_transform"]}"#,
        )
        .unwrap();
        let accepted = accept_required(std::path::Path::new("s.gltf"), &mut root).unwrap();
        assert!(root.extensions_required.is_empty());
        assert_eq!(accepted.notes.len(), 2, "{:?}", accepted.notes);
        assert!(accepted.notes[0].contains("KHR_materials_clearcoat"));
        assert!(accepted.notes[1].contains("KHR_materials_iridescence"));
        let mut refused: gltf::json::Root = serde_json::from_str(
            r#"{"asset":{"version":"2.0"},"extensionsRequired":["KHR_materials_made_up"]}"#,
        )
        .unwrap();
        let text = accept_required(std::path::Path::new("s.gltf"), &mut refused)
            .err()
            .map(|e| e.to_string())
            .unwrap_or_default();
        assert!(
            text.contains("KHR_materials_made_up") && text.contains("KHR_materials_sheen"),
            "{text}"
        );
    }
}

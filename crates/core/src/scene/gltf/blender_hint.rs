//! What to tick in Blender's glTF exporter. Its defaults leave out punctual lights and custom
//! properties, so a scene made in Blender can arrive with no lamp and no `relight_*` mark;
//! when `asset.generator` names Blender and either is missing, the bake summary says which
//! export options bring them along.

use super::Loader;
use crate::scene::LightKind;

impl Loader<'_> {
    /// Notes the exporter options a Blender file seems to have been exported without.
    pub(super) fn note_blender_export(&mut self) {
        let Some(root) = self.raw_json.as_ref() else {
            return;
        };
        let from_blender = root["asset"]["generator"]
            .as_str()
            .is_some_and(|g| g.to_ascii_lowercase().contains("blender"));
        if !from_blender {
            return;
        }
        let punctual = self.lights.iter().any(|l| {
            matches!(
                l.kind,
                LightKind::Point { .. } | LightKind::Spot { .. } | LightKind::Directional { .. }
            )
        });
        if !punctual {
            self.report.notes.push(
                "the file was exported by Blender with no punctual light: in the glTF \
                 exporter, tick Include → Data → Punctual Lights (Lighting Mode: Standard) to \
                 bring its lamps along"
                    .into(),
            );
        }
        let marked = root["nodes"].as_array().is_some_and(|nodes| {
            nodes.iter().any(|node| {
                node["extras"]
                    .as_object()
                    .is_some_and(|extras| extras.keys().any(|k| k.starts_with("relight_")))
            })
        });
        if !marked && self.overrides.toggleable.is_none() && self.overrides.static_lights.is_none()
        {
            self.report.notes.push(
                "the file was exported by Blender with no relight_* mark on any node: if \
                 objects were marked relight_toggleable or lights relight_static as custom \
                 properties, tick Include → Data → Custom Properties in the glTF exporter (or \
                 name them with --toggleable and --static)"
                    .into(),
            );
        }
    }
}

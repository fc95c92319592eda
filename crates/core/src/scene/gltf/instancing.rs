//! EXT_mesh_gpu_instancing: a node's mesh drawn once per instance, each at the node's world
//! transform × the instance's TRANSLATION, ROTATION and SCALE. Every instance becomes a mesh
//! instance of its own (named `node[i]`), so it casts shadows and owns its own light-map
//! texels, exactly like a mesh used by several nodes. The parser drops node extensions, so
//! they are read from the file's raw JSON; their accessors are read through `accessor`.

use std::collections::HashMap;

use glam::{Mat4, Quat, Vec3};

use super::accessor::{self, Attribute};
use super::Loader;
use crate::scene::SceneError;

/// Most instances one node may have: 2^16. Every instance is a mesh instance with its own
/// square of the atlas, and a few bytes of file each could otherwise ask for millions.
pub(super) const MAX_INSTANCES: usize = 1 << 16;

/// Each node's EXT_mesh_gpu_instancing object, by node index, from the file's raw JSON.
pub(super) fn instanced_nodes(
    root: Option<&serde_json::Value>,
) -> HashMap<usize, serde_json::Value> {
    let Some(nodes) = root.and_then(|r| r.get("nodes")).and_then(|n| n.as_array()) else {
        return HashMap::new();
    };
    nodes
        .iter()
        .enumerate()
        .filter_map(|(index, node)| {
            let extension = node.pointer("/extensions/EXT_mesh_gpu_instancing")?;
            Some((index, extension.clone()))
        })
        .collect()
}

impl Loader<'_> {
    /// The instance transforms of `node` (object space of the node), or `None` if it is not
    /// instanced.
    pub(super) fn instances(
        &self,
        node: &gltf::Node,
        name: &str,
    ) -> Result<Option<Vec<Mat4>>, SceneError> {
        let Some(extension) = self.instanced.get(&node.index()) else {
            return Ok(None);
        };
        let bad = |reason: String| SceneError::BadNode {
            node: node.index(),
            name: name.into(),
            reason: format!("EXT_mesh_gpu_instancing: {reason}"),
        };
        let attributes = extension
            .get("attributes")
            .and_then(|a| a.as_object())
            .ok_or_else(|| bad("has no attributes".into()))?;
        let accessor_of = |attribute: Attribute| -> Result<Option<gltf::Accessor>, SceneError> {
            let Some(value) = attributes.get(&attribute.name()) else {
                return Ok(None);
            };
            let index = value
                .as_u64()
                .ok_or_else(|| bad(format!("{} is not an accessor index", attribute.name())))?;
            self.gltf
                .accessors()
                .nth(index as usize)
                .map(Some)
                .ok_or_else(|| {
                    bad(format!(
                        "{} accessor {index} does not exist",
                        attribute.name()
                    ))
                })
        };
        let read = |attribute: Attribute, accessor: &gltf::Accessor| {
            let prefix = format!("{} accessor {}", attribute.name(), accessor.index());
            move |reason: String| bad(format!("{prefix} {reason}"))
        };
        let (quantized, buffers) = (self.quantized, self.buffers);
        let vec3s = |attribute: Attribute| -> Result<Option<Vec<Vec3>>, SceneError> {
            let Some(accessor) = accessor_of(attribute)? else {
                return Ok(None);
            };
            let values = accessor::read_floats::<3>(&accessor, attribute, buffers, quantized)
                .map_err(read(attribute, &accessor))?;
            Ok(Some(values.into_iter().map(Vec3::from).collect()))
        };
        let translations = vec3s(Attribute::Translation)?;
        let scales = vec3s(Attribute::Scale)?;
        let rotations: Option<Vec<Quat>> = match accessor_of(Attribute::Rotation)? {
            None => None,
            Some(accessor) => Some(
                accessor::read_floats::<4>(&accessor, Attribute::Rotation, buffers, quantized)
                    .map_err(read(Attribute::Rotation, &accessor))?
                    .into_iter()
                    .map(Quat::from_array)
                    .collect(),
            ),
        };
        let counts: Vec<usize> = [
            translations.as_ref().map(Vec::len),
            rotations.as_ref().map(Vec::len),
            scales.as_ref().map(Vec::len),
        ]
        .into_iter()
        .flatten()
        .collect();
        let count = *counts
            .first()
            .ok_or_else(|| bad("has none of TRANSLATION, ROTATION and SCALE".into()))?;
        if count > MAX_INSTANCES {
            return Err(bad(format!(
                "has {count} instances; at most {MAX_INSTANCES} are baked (each gets its own \
                 light-map square)"
            )));
        }
        if counts.iter().any(|&c| c != count) {
            return Err(bad(format!(
                "TRANSLATION, ROTATION and SCALE have different counts ({counts:?})"
            )));
        }
        (0..count)
            .map(|i| {
                let t = translations.as_ref().map_or(Vec3::ZERO, |v| v[i]);
                let s = scales.as_ref().map_or(Vec3::ONE, |v| v[i]);
                let r = rotations.as_ref().map_or(Quat::IDENTITY, |v| v[i]);
                if !(t.is_finite() && s.is_finite() && r.is_finite()) || r.length() < 1e-6 {
                    return Err(bad(format!(
                        "instance {i} has a transform that is not finite or a zero rotation"
                    )));
                }
                Ok(Mat4::from_scale_rotation_translation(s, r.normalize(), t))
            })
            .collect::<Result<Vec<_>, _>>()
            .map(Some)
    }
}

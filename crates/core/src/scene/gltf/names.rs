//! Names a scene is addressed by: the names given on the command line must exist, and names
//! must be unique among lights and toggleable objects (an emissive toggleable object is
//! legitimately both). An unknown name is answered with the nearest known ones.

use std::collections::{BTreeMap, HashSet};

use super::Loader;
use crate::scene::{LightKind, SceneError};
use crate::state::NameHint;

impl Loader<'_> {
    /// Checks `--toggleable` and `--static` names (marking the static lights) and refuses
    /// duplicated names.
    pub(super) fn check_names(&mut self) -> Result<(), SceneError> {
        if let Some(list) = &self.overrides.toggleable {
            if let Some(name) = list.iter().find(|n| !self.used_toggleable.contains(*n)) {
                let nodes: Vec<&str> = self.meshes.iter().map(|m| m.name.as_str()).collect();
                return Err(SceneError::UnknownName {
                    flag: "--toggleable",
                    name: name.clone(),
                    expected: "a mesh node",
                    hint: NameHint::for_name(name, &nodes),
                });
            }
        }
        if let Some(list) = &self.overrides.static_lights {
            for name in list {
                match self.lights.iter_mut().find(|l| &l.name == name) {
                    Some(light) => light.is_static = true,
                    None => {
                        let lights: Vec<&str> =
                            self.lights.iter().map(|l| l.name.as_str()).collect();
                        return Err(SceneError::UnknownName {
                            flag: "--static",
                            name: name.clone(),
                            expected: "a light",
                            hint: NameHint::for_name(name, &lights),
                        });
                    }
                }
            }
        }
        let mut counts: BTreeMap<&str, usize> = BTreeMap::new();
        for name in self
            .lights
            .iter()
            .map(|l| l.name.as_str())
            .chain(self.objects.iter().map(|o| o.name.as_str()))
        {
            *counts.entry(name).or_default() += 1;
        }
        // An emissive toggleable object is legitimately both a light and an object.
        let emissive_objects: HashSet<&str> = self
            .lights
            .iter()
            .filter_map(|l| match &l.kind {
                LightKind::Area { mesh, .. } => {
                    self.meshes[*mesh as usize].object.map(|_| l.name.as_str())
                }
                _ => None,
            })
            .collect();
        let duplicates: Vec<String> = counts
            .iter()
            .filter(|(name, count)| **count > 1 + emissive_objects.contains(*name) as usize)
            .map(|(name, _)| name.to_string())
            .collect();
        if !duplicates.is_empty() {
            return Err(SceneError::DuplicateNames(duplicates));
        }
        Ok(())
    }
}

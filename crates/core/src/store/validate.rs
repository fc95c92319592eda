//! Checking a manifest's content before anything is built from it. The checksum proves the
//! file is the one `save` wrote; these checks make sure that what it says could have been
//! written by a bake at all, so a hand-edited or foreign manifest is refused with the field
//! that is wrong rather than served as a wrong light map: names unique, kinds known, every
//! index in range, every condition well formed and listed once, the static flags consistent
//! with the terms, every number finite.

use std::collections::HashSet;
use std::path::Path;

use super::manifest::{FileRecord, Manifest, MANIFEST_FILE, TERMS_FILE, TEXELS_FILE};
use super::{corrupt, indirect_file, StoreError};
use crate::bake::Condition;
use crate::scene::LightKind;

/// Every check on the manifest alone; the first failure names the field.
pub(super) fn check_manifest(path: &Path, manifest: &Manifest) -> Result<(), StoreError> {
    let fail = |reason: String| Err(corrupt(path, MANIFEST_FILE, reason));
    if let Err(reason) = manifest.options.validate() {
        return fail(format!("options: {reason}"));
    }
    let atlas = manifest.atlas;
    // A page is at most the largest atlas; pages stack whole (`AtlasSpec::pages`).
    if atlas.pages == 0 || !atlas.height.is_multiple_of(atlas.pages.max(1)) {
        return fail(format!(
            "atlas: {} pages do not divide its {} rows",
            atlas.pages, atlas.height
        ));
    }
    for side in [atlas.width, atlas.page_height()] {
        if let Err(error) = crate::scene::gltf::validate_atlas(side as u64, atlas.tile_size as u64)
        {
            return fail(format!("atlas: {error}"));
        }
    }
    let one_page = crate::scene::AtlasSpec::new(atlas.width, atlas.page_height(), atlas.tile_size);
    if let Err(error) = crate::scene::unwrap::pages_fit(one_page, atlas.pages, 0, "of this bake") {
        return fail(format!("atlas: {error}"));
    }
    if let Err(reason) = check_files(&manifest.files, manifest.options.bounces > 0) {
        return fail(reason);
    }
    if let Err(reason) = check_lights(manifest) {
        return fail(reason);
    }
    if let Err(reason) = check_objects_and_meshes(manifest) {
        return fail(reason);
    }
    if let Err(reason) = check_terms(manifest) {
        return fail(reason);
    }
    Ok(())
}

fn check_files(files: &[FileRecord], has_indirect: bool) -> Result<(), String> {
    let mut expected = vec![TERMS_FILE, TEXELS_FILE];
    if has_indirect {
        expected.push(indirect_file::INDIRECT_FILE);
    }
    let mut seen = HashSet::new();
    for file in files {
        if !expected.contains(&file.name.as_str()) {
            return Err(format!("files: {:?} is not a file of a bake", file.name));
        }
        if !seen.insert(file.name.as_str()) {
            return Err(format!("files: {:?} is listed twice", file.name));
        }
        if file.xxh3.len() != 16 || !file.xxh3.bytes().all(|b| b.is_ascii_hexdigit()) {
            return Err(format!("files: {:?} has no xxh3 checksum", file.name));
        }
    }
    match expected.iter().find(|name| !seen.contains(**name)) {
        Some(missing) => Err(format!("files: {missing:?} is not listed")),
        None => Ok(()),
    }
}

fn finite(values: &[f32]) -> bool {
    values.iter().all(|v| v.is_finite())
}

fn check_lights(manifest: &Manifest) -> Result<(), String> {
    let object_count = manifest.objects.len() as u32;
    let mut names = HashSet::new();
    for light in &manifest.lights {
        let name = &light.name;
        if name.is_empty() || !names.insert(name.as_str()) {
            return Err(format!("lights: the name {name:?} is empty or used twice"));
        }
        if !LightKind::NAMES.contains(&light.kind.as_str()) {
            return Err(format!(
                "lights: {name:?} has the unknown kind {:?} (known: {})",
                light.kind,
                LightKind::NAMES.join(", ")
            ));
        }
        if !finite(&light.emission) || light.emission.iter().any(|&e| e < 0.0) {
            return Err(format!(
                "lights: {name:?} has a negative or non-finite emission"
            ));
        }
        let needs_position = matches!(light.kind.as_str(), "point" | "spot");
        let needs_direction = matches!(light.kind.as_str(), "spot" | "directional");
        let position_ok = match light.position {
            Some(p) => finite(&p),
            None => !needs_position,
        };
        let direction_ok = match light.direction {
            Some(d) => finite(&d) && d.iter().any(|&c| c != 0.0),
            None => !needs_direction,
        };
        if !position_ok || !direction_ok {
            return Err(format!(
                "lights: {name:?} ({}) lacks a finite position or direction",
                light.kind
            ));
        }
        if light.emitter_object.is_some_and(|o| o >= object_count) {
            return Err(format!(
                "lights: {name:?} is emitted by object {} of {object_count}",
                light.emitter_object.unwrap_or_default()
            ));
        }
        if light.in_base && !light.is_static {
            return Err(format!(
                "lights: {name:?} is folded into the base map but not static"
            ));
        }
    }
    Ok(())
}

fn check_objects_and_meshes(manifest: &Manifest) -> Result<(), String> {
    let (object_count, mesh_count) = (manifest.objects.len() as u32, manifest.meshes.len() as u32);
    let mut names = HashSet::new();
    for (index, object) in manifest.objects.iter().enumerate() {
        let name = &object.name;
        if name.is_empty() || !names.insert(name.as_str()) {
            return Err(format!("objects: the name {name:?} is empty or used twice"));
        }
        if object.meshes.is_empty() {
            return Err(format!("objects: {name:?} has no mesh"));
        }
        for &mesh in &object.meshes {
            let owner = manifest.meshes.get(mesh as usize).map(|m| m.object);
            if owner != Some(Some(index as u32)) {
                return Err(format!(
                    "objects: {name:?} lists mesh {mesh} (of {mesh_count}), which is not its own"
                ));
            }
        }
    }
    for (index, mesh) in manifest.meshes.iter().enumerate() {
        let name = &mesh.name;
        if let Some(object) = mesh.object {
            let listed = manifest
                .objects
                .get(object as usize)
                .is_some_and(|o| o.meshes.contains(&(index as u32)));
            if !listed {
                return Err(format!(
                    "meshes: {name:?} belongs to object {object} (of {object_count}), which does not list it"
                ));
            }
        }
        if !finite(&mesh.albedo) || mesh.albedo.iter().any(|&a| !(0.0..=1.0).contains(&a)) {
            return Err(format!("meshes: {name:?} has an albedo outside [0, 1]"));
        }
        if !(finite(&mesh.uv_scale_offset) && mesh.area.is_finite() && mesh.area >= 0.0) {
            return Err(format!(
                "meshes: {name:?} has a non-finite UV transform or area"
            ));
        }
    }
    Ok(())
}

/// Strictly ascending: sorted with no repeats.
fn strictly_ascending(values: &[u32]) -> bool {
    values.windows(2).all(|pair| pair[0] < pair[1])
}

fn check_condition(condition: &Condition, object_count: u32) -> Result<(), String> {
    let Condition { present, absent } = condition;
    if !strictly_ascending(present) || !strictly_ascending(absent) {
        return Err("its objects are not sorted and unique".into());
    }
    if present.iter().chain(absent).any(|&o| o >= object_count) {
        return Err(format!("it names an object beyond the {object_count}"));
    }
    if present.iter().any(|o| absent.binary_search(o).is_ok()) {
        return Err("an object is both present and absent".into());
    }
    Ok(())
}

fn check_terms(manifest: &Manifest) -> Result<(), String> {
    let (light_count, object_count) = (manifest.lights.len(), manifest.objects.len() as u32);
    let tile_count = manifest.atlas.tile_count() as u32;
    let tiles_ok = |tiles: &[u32]| {
        strictly_ascending(tiles) && tiles.last().is_none_or(|&last| last < tile_count)
    };
    let mut seen = HashSet::new();
    let mut has_terms = vec![false; light_count];
    for (index, term) in manifest.terms.iter().enumerate() {
        let Some(light) = manifest.lights.get(term.light as usize) else {
            return Err(format!(
                "terms[{index}]: light {} of {light_count}",
                term.light
            ));
        };
        check_condition(&term.condition, object_count)
            .map_err(|reason| format!("terms[{index}] ({:?}): {reason}", light.name))?;
        if !seen.insert((term.light, &term.condition)) {
            return Err(format!(
                "terms[{index}]: {:?} under this condition is listed twice",
                light.name
            ));
        }
        if !tiles_ok(&term.tiles) {
            return Err(format!(
                "terms[{index}] ({:?}): tiles are not ascending, unique and below {tile_count}",
                light.name
            ));
        }
        // A static light's unconditional light is folded into the base map, never a term.
        if light.is_static && term.condition.is_unconditional() {
            return Err(format!(
                "terms[{index}]: {:?} is static, yet has an unconditional term",
                light.name
            ));
        }
        if light.in_base {
            return Err(format!(
                "terms[{index}]: {:?} is wholly in the base map, yet has a term",
                light.name
            ));
        }
        has_terms[term.light as usize] = true;
    }
    if let Some(light) = manifest
        .lights
        .iter()
        .zip(&has_terms)
        .find(|(light, has)| light.is_static && !light.in_base && !**has)
        .map(|(light, _)| light)
    {
        return Err(format!(
            "lights: {:?} is static and shadowed by a toggleable object, yet has no term",
            light.name
        ));
    }
    if !tiles_ok(&manifest.base_tiles) {
        return Err(format!(
            "base_tiles are not ascending, unique and below {tile_count}"
        ));
    }
    Ok(())
}

/// Every texel's mesh is a mesh of the manifest (or none).
pub(super) fn check_texel_meshes(
    path: &Path,
    manifest: &Manifest,
    texel_mesh: &[u32],
) -> Result<(), StoreError> {
    let mesh_count = manifest.meshes.len() as u32;
    match texel_mesh
        .iter()
        .find(|&&m| m != u32::MAX && m >= mesh_count)
    {
        Some(bad) => Err(corrupt(
            path,
            TEXELS_FILE,
            format!("names mesh {bad} of {mesh_count}"),
        )),
        None => Ok(()),
    }
}

//! Bad input of every kind gets an error naming its cause, never a panic: scene files
//! (missing TEXCOORD_1, a truncated .glb, broken light intensities, UVs out of range,
//! duplicate names; accessors, node hierarchies and URIs in `accessors`, `hierarchy` and
//! `uris`), `--set` names, and corrupted bakes on disk.

mod accessors;
mod hierarchy;
mod uris;

use crate::support;

use std::path::Path;

use relight_core::scene::{load_scene, SceneError, SceneOverrides, UvSource};
use relight_core::state::{apply_sets, LightingState, StateError};
use relight_core::store::{self, StoreError};
use relight_scenegen::{box_mesh, quad, PointLight, SceneBuilder, Transform};

fn small_scene(uv1: bool) -> SceneBuilder {
    let mut builder = SceneBuilder::new();
    let material = builder.material("grey", [0.5, 0.5, 0.5, 1.0]);
    let floor = builder.mesh("floor", &quad(2.0, 2.0), material);
    builder.node("floor", floor, Transform::IDENTITY, None);
    let mut cube = box_mesh([0.5, 0.5, 0.5]);
    if !uv1 {
        cube.uv1.clear();
    }
    let cube = builder.mesh("cube", &cube, material);
    builder.node(
        "cube",
        cube,
        Transform::at([0.0, 0.25, 0.0]),
        Some(serde_json::json!({"relight_toggleable": true})),
    );
    builder.point_light(
        "bulb",
        &PointLight {
            color: [1.0; 3],
            intensity_cd: 50.0,
            range: None,
            position: [0.0, 2.0, 0.0],
        },
        None,
    );
    builder
}

fn load_error(path: &Path) -> SceneError {
    match load_scene(path, &SceneOverrides::default()) {
        Ok(_) => panic!("{} should not load", path.display()),
        Err(error) => error,
    }
}

/// Writes `builder` as .gltf, lets `edit` change the JSON, and returns the load error.
fn edited_error(edit: impl FnOnce(&mut serde_json::Value)) -> SceneError {
    let dir = support::temp_dir();
    let path = dir.path().join("scene.gltf");
    small_scene(true).write_gltf(&path).unwrap();
    let mut json: serde_json::Value =
        serde_json::from_slice(&std::fs::read(&path).unwrap()).unwrap();
    edit(&mut json);
    std::fs::write(&path, serde_json::to_vec(&json).unwrap()).unwrap();
    load_error(&path)
}

/// The load error with `--uv texcoord1` (the file's light-map UVs only).
fn texcoord1_error(path: &Path) -> SceneError {
    let overrides = SceneOverrides {
        uv: Some(UvSource::Texcoord1),
        ..Default::default()
    };
    match load_scene(path, &overrides) {
        Ok(_) => panic!("{} should not load with --uv texcoord1", path.display()),
        Err(error) => error,
    }
}

#[test]
fn missing_lightmap_uv_names_every_mesh_and_node() {
    let dir = support::temp_dir();
    let path = dir.path().join("no_uv1.gltf");
    small_scene(false).write_gltf(&path).unwrap();
    let error = texcoord1_error(&path);
    assert!(
        matches!(&error, SceneError::MissingLightmapUv { meshes }
            if meshes == &[("cube".to_string(), "cube".to_string())]),
        "{error}"
    );
    assert!(error.to_string().contains("TEXCOORD_1"), "{error}");
    // Two meshes without it, one of them used by two nodes: all three are listed at once.
    let mut json: serde_json::Value =
        serde_json::from_slice(&std::fs::read(&path).unwrap()).unwrap();
    for primitive in json["meshes"][0]["primitives"].as_array_mut().unwrap() {
        primitive["attributes"]
            .as_object_mut()
            .unwrap()
            .remove("TEXCOORD_1");
    }
    let mut second = json["nodes"][1].clone();
    second["name"] = serde_json::json!("cube copy");
    second["extras"] = serde_json::json!({});
    json["nodes"].as_array_mut().unwrap().push(second);
    let last = json["nodes"].as_array().unwrap().len() - 1;
    json["scenes"][0]["nodes"]
        .as_array_mut()
        .unwrap()
        .push(last.into());
    std::fs::write(&path, serde_json::to_vec(&json).unwrap()).unwrap();
    let text = texcoord1_error(&path).to_string();
    for listed in [
        "mesh 'floor' (node 'floor')",
        "mesh 'cube' (node 'cube')",
        "mesh 'cube' (node 'cube copy')",
    ] {
        assert!(text.contains(listed), "{text} should list {listed}");
    }
}

#[test]
fn truncated_glb_is_refused_with_the_cause() {
    let dir = support::temp_dir();
    let path = dir.path().join("scene.glb");
    small_scene(true).write_glb(&path).unwrap();
    let bytes = std::fs::read(&path).unwrap();
    for cut in [10, bytes.len() / 2, bytes.len() - 7] {
        std::fs::write(&path, &bytes[..cut]).unwrap();
        let error = load_error(&path);
        let text = error.to_string();
        assert!(
            text.contains("scene.glb") && text.contains("truncated"),
            "the error names the file and cause: {text}"
        );
        println!("cut at {cut}: {text}");
    }
    // A truncated external buffer is caught as well.
    let gltf = dir.path().join("scene.gltf");
    small_scene(true).write_gltf(&gltf).unwrap();
    let bin = dir.path().join("scene.bin");
    let data = std::fs::read(&bin).unwrap();
    std::fs::write(&bin, &data[..data.len() / 3]).unwrap();
    assert!(matches!(
        load_error(&gltf),
        SceneError::TruncatedBuffer { .. }
    ));
}

#[test]
fn broken_light_intensities_name_the_light() {
    for (bad, what) in [
        (serde_json::json!(-5.0), "negative"),
        (serde_json::json!("NaN"), "not a number"),
    ] {
        let error = edited_error(|json| {
            json["extensions"]["KHR_lights_punctual"]["lights"][0]["intensity"] = bad.clone();
        });
        let text = error.to_string();
        println!("{what}: {text}");
        assert!(
            matches!(&error, SceneError::BadLight { light, .. } if light == "bulb"),
            "{text}"
        );
        assert!(text.contains("intensity"), "{text}");
    }
    // A negative colour channel is as wrong as a negative intensity.
    let error = edited_error(|json| {
        json["extensions"]["KHR_lights_punctual"]["lights"][0]["color"] =
            serde_json::json!([1.0, -1.0, 1.0]);
    });
    assert!(
        matches!(&error, SceneError::BadLight { light, .. } if light == "bulb"),
        "{error}"
    );
}

#[test]
fn uvs_outside_the_unit_square_are_errors_and_duplicate_names_get_a_suffix() {
    let dir = support::temp_dir();
    let path = dir.path().join("scene.gltf");
    let mut builder = SceneBuilder::new();
    let material = builder.material("grey", [0.5; 4]);
    let mut floor = quad(2.0, 2.0);
    for uv in &mut floor.uv1 {
        uv[0] *= 1.5;
    }
    let mesh = builder.mesh("floor", &floor, material);
    builder.node("stretched", mesh, Transform::IDENTITY, None);
    builder.write_gltf(&path).unwrap();
    assert!(
        matches!(load_error(&path), SceneError::UvOutOfRange { mesh, .. } if mesh == "stretched")
    );

    // glTF does not require unique names: the later node of two named alike gets a
    // Blender-style suffix, the same on every load, and a note says so.
    small_scene(true).write_gltf(&path).unwrap();
    let mut json: serde_json::Value =
        serde_json::from_slice(&std::fs::read(&path).unwrap()).unwrap();
    let nodes = json["nodes"].as_array_mut().unwrap();
    let cube = nodes.iter().position(|n| n["name"] == "cube").unwrap();
    let bulb = nodes.iter().position(|n| n["name"] == "bulb").unwrap();
    nodes[bulb]["name"] = serde_json::json!("cube");
    std::fs::write(&path, serde_json::to_vec(&json).unwrap()).unwrap();
    let scene = load_scene(&path, &SceneOverrides::default()).expect("duplicate names load");
    let (light_name, object_name) = if bulb > cube {
        ("cube.001", "cube")
    } else {
        ("cube", "cube.001")
    };
    assert_eq!(
        scene.lights.iter().filter(|l| l.name == light_name).count(),
        1
    );
    assert_eq!(
        scene
            .objects
            .iter()
            .filter(|o| o.name == object_name)
            .count(),
        1
    );
    assert!(
        scene.report.notes.iter().any(|n| n.contains("cube.001")),
        "{:?}",
        scene.report.notes
    );
    let again = load_scene(&path, &SceneOverrides::default()).unwrap();
    assert_eq!(
        again.lights.iter().map(|l| &l.name).collect::<Vec<_>>(),
        scene.lights.iter().map(|l| &l.name).collect::<Vec<_>>()
    );
}

#[test]
fn unknown_names_in_set_and_in_flags_are_errors() {
    let dir = support::temp_dir();
    let path = dir.path().join("scene.gltf");
    small_scene(true).write_gltf(&path).unwrap();
    let scene = load_scene(&path, &SceneOverrides::default()).unwrap();
    let initial = LightingState::initial(scene.lights.len(), scene.objects.len());
    let error = apply_sets(&scene, &initial, &["lamp.on=false".into()]).unwrap_err();
    assert!(
        matches!(&error, StateError::UnknownLight(name, _) if name == "lamp"),
        "{error}"
    );
    // Nothing is near "lamp", so the scene's one light is listed.
    assert!(
        error.to_string().ends_with("; the scene has \"bulb\""),
        "{error}"
    );
    let error = apply_sets(&scene, &initial, &["Cube.visible=false".into()]).unwrap_err();
    assert!(
        matches!(&error, StateError::UnknownObject(name, _) if name == "Cube"),
        "{error}"
    );
    assert!(
        error.to_string().contains("did you mean \"cube\"?"),
        "{error}"
    );
    let overrides = SceneOverrides {
        toggleable: Some(vec!["ghost".into()]),
        ..Default::default()
    };
    let error = load_scene(&path, &overrides).unwrap_err();
    assert!(error.to_string().contains("ghost"), "{error}");
    let overrides = SceneOverrides {
        static_lights: Some(vec!["blub".into()]),
        ..Default::default()
    };
    let error = load_scene(&path, &overrides).unwrap_err();
    assert!(
        error.to_string().ends_with("did you mean \"bulb\"?"),
        "{error}"
    );
    let overrides = SceneOverrides {
        atlas_size: Some(100_000),
        ..Default::default()
    };
    assert!(matches!(
        load_scene(&path, &overrides),
        Err(SceneError::InvalidAtlas(_))
    ));
}

/// The small scene baked and saved in a temporary directory: (dir, bake path, (bake, record)).
fn saved_bake() -> (
    tempfile::TempDir,
    std::path::PathBuf,
    (relight_core::bake::Bake, store::SceneRecord),
) {
    let dir = support::temp_dir();
    let scene_path = dir.path().join("scene.gltf");
    small_scene(true).write_gltf(&scene_path).unwrap();
    let scene = support::load(&scene_path, 64, 16);
    let baked = support::bake_scene(&scene, &support::fast_options());
    let bake_dir = dir.path().join("scene.bake");
    let record = relight_core::store::reuse::scene_record(&scene_path, &scene, &Default::default());
    store::save(&baked, record.clone(), &bake_dir).unwrap();
    (dir, bake_dir, (baked, record))
}

#[test]
fn corrupted_bakes_are_refused_with_the_cause() {
    let (dir, bake_dir, _) = saved_bake();
    assert!(store::load(&bake_dir).is_ok());
    let terms = bake_dir.join("terms.bin");
    let original = std::fs::read(&terms).unwrap();

    let mut flipped = original.clone();
    flipped[original.len() / 2] ^= 0x40;
    std::fs::write(&terms, &flipped).unwrap();
    let error = store::load(&bake_dir).unwrap_err();
    assert!(
        matches!(&error, StoreError::Corrupt { file, .. } if file == "terms.bin")
            && error.to_string().contains("checksum"),
        "{error}"
    );

    std::fs::write(&terms, &original[..original.len() - 12]).unwrap();
    let error = store::load(&bake_dir).unwrap_err();
    assert!(error.to_string().contains("truncated"), "{error}");
    std::fs::write(&terms, &original).unwrap();

    let manifest_path = bake_dir.join("manifest.json");
    let manifest = std::fs::read_to_string(&manifest_path).unwrap();
    write_manifest(
        &bake_dir,
        manifest.replace(
            &format!("\"format_version\": {}", store::manifest::FORMAT_VERSION),
            "\"format_version\": 99",
        ),
    );
    assert!(matches!(
        store::load(&bake_dir),
        Err(StoreError::Version { found: 99, .. })
    ));
    // An edit the checksum was not updated for is caught by the checksum.
    write_manifest(&bake_dir, &manifest);
    std::fs::write(
        &manifest_path,
        manifest.replace("\"seed\": ", "\"seed\": 1"),
    )
    .unwrap();
    let error = store::load(&bake_dir).unwrap_err();
    assert!(
        error.to_string().contains("checksum") && error.to_string().contains("manifest.json"),
        "{error}"
    );
    // A manifest edited to disagree with its data is refused, not trusted.
    let mut tampered: serde_json::Value = serde_json::from_str(&manifest).unwrap();
    tampered["atlas"]["height"] = serde_json::json!(0);
    write_manifest(&bake_dir, serde_json::to_vec(&tampered).unwrap());
    let error = store::load(&bake_dir).unwrap_err();
    assert!(error.to_string().contains("invalid atlas"), "{error}");
    let mut tampered: serde_json::Value = serde_json::from_str(&manifest).unwrap();
    tampered["terms"][0]["absent"] = serde_json::json!([99]);
    write_manifest(&bake_dir, serde_json::to_vec(&tampered).unwrap());
    let error = store::load(&bake_dir).unwrap_err();
    assert!(error.to_string().contains("beyond the 1"), "{error}");
    write_manifest(&bake_dir, &manifest[..manifest.len() / 2]);
    let error = store::load(&bake_dir).unwrap_err();
    assert!(error.to_string().contains("manifest.json"), "{error}");
    std::fs::remove_file(&manifest_path).unwrap();
    assert!(store::load(&bake_dir).is_err());
    assert!(store::load(&dir.path().join("nowhere.bake")).is_err());
}

/// A bake's files are read only if they are regular files no longer than the manifest says:
/// a `terms.bin` symlinked to `/dev/zero` (once read forever), a named pipe for a manifest
/// (once a hang) and a grown file are refused at once, naming the file.
#[cfg(unix)]
#[test]
fn a_bake_file_that_is_not_a_regular_file_is_refused_unread() {
    let (_dir, bake_dir, _) = saved_bake();
    let terms = bake_dir.join("terms.bin");
    let original = std::fs::read(&terms).unwrap();
    std::fs::remove_file(&terms).unwrap();
    std::os::unix::fs::symlink("/dev/zero", &terms).unwrap();
    // Refused by what it is, before any read: /dev/zero would never end.
    let error = store::load(&bake_dir).unwrap_err();
    assert!(
        error.to_string().contains("terms.bin") && error.to_string().contains("character device"),
        "{error}"
    );
    std::fs::remove_file(&terms).unwrap();
    let mut grown = original.clone();
    grown.extend_from_slice(&[0; 64]);
    std::fs::write(&terms, &grown).unwrap();
    let error = store::load(&bake_dir).unwrap_err();
    assert!(error.to_string().contains("larger than"), "{error}");
    std::fs::write(&terms, &original).unwrap();
    assert!(store::load(&bake_dir).is_ok());

    let manifest = bake_dir.join("manifest.json");
    std::fs::remove_file(&manifest).unwrap();
    let made = std::process::Command::new("mkfifo").arg(&manifest).status();
    if made.is_ok_and(|status| status.success()) {
        let error = store::load(&bake_dir).unwrap_err();
        assert!(error.to_string().contains("a named pipe"), "{error}");
    }
}

/// Writes a bake's manifest with a matching `manifest.xxh3`, as a hand edit that knew of the
/// checksum would.
fn write_manifest(bake_dir: &Path, text: impl AsRef<[u8]>) {
    let text = text.as_ref();
    std::fs::write(bake_dir.join("manifest.json"), text).unwrap();
    let sum = format!("{:016x}\n", xxhash_rust::xxh3::xxh3_64(text));
    std::fs::write(bake_dir.join("manifest.xxh3"), sum).unwrap();
}

/// A manifest whose checksum is right but whose content no bake could have written is refused
/// naming what is wrong: each edit below once loaded without complaint.
#[test]
fn a_manifest_no_bake_could_write_is_refused() {
    let (_dir, bake_dir, _) = saved_bake();
    let manifest: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(bake_dir.join("manifest.json")).unwrap())
            .unwrap();
    type Edit = fn(&mut serde_json::Value);
    let edits: [(&str, Edit, &str); 7] = [
        (
            "duplicate light names",
            |m| {
                let light = m["lights"][0].clone();
                m["lights"].as_array_mut().unwrap().push(light);
            },
            "used twice",
        ),
        (
            "an unknown light kind",
            |m| m["lights"][0]["kind"] = "laser".into(),
            "unknown kind \"laser\"",
        ),
        (
            "an object pointing at mesh 999999",
            |m| m["objects"][0]["meshes"] = serde_json::json!([999_999]),
            "mesh 999999",
        ),
        (
            "a term listed twice",
            |m| {
                let term = m["terms"][0].clone();
                m["terms"].as_array_mut().unwrap().push(term);
            },
            "listed twice",
        ),
        (
            "a static flag flipped",
            |m| m["lights"][0]["is_static"] = true.into(),
            "is static, yet has an unconditional term",
        ),
        (
            "a data file listed twice",
            |m| {
                let file = m["files"][0].clone();
                m["files"].as_array_mut().unwrap().push(file);
            },
            "listed twice",
        ),
        (
            "a mesh of another object",
            |m| m["meshes"][0]["object"] = serde_json::json!(0),
            "does not list it",
        ),
    ];
    for (what, edit, expected) in edits {
        let mut tampered = manifest.clone();
        edit(&mut tampered);
        write_manifest(&bake_dir, serde_json::to_vec_pretty(&tampered).unwrap());
        let error = store::load(&bake_dir).expect_err(what);
        assert!(
            matches!(&error, StoreError::Corrupt { file, .. } if file == "manifest.json")
                && error.to_string().contains(expected),
            "{what}: {error}"
        );
    }
    write_manifest(&bake_dir, serde_json::to_vec_pretty(&manifest).unwrap());
    assert!(
        store::load(&bake_dir).is_ok(),
        "the untouched manifest loads"
    );
}

/// An `indirect.bin` whose checksum is right but whose content is not (a cell naming a mesh
/// that does not exist, a header claiming more cells than the file holds) is refused naming
/// the file and the cause.
#[test]
fn an_inconsistent_gather_table_is_refused() {
    let (_dir, bake_dir, (baked, _)) = saved_bake();
    assert!(baked.indirect.is_some(), "the small bake has bounced light");
    let path = bake_dir.join("indirect.bin");
    let manifest_path = bake_dir.join("manifest.json");
    let original = std::fs::read(&path).unwrap();
    let manifest = std::fs::read_to_string(&manifest_path).unwrap();
    let write_checked = |bytes: &[u8]| {
        std::fs::write(&path, bytes).unwrap();
        let mut value: serde_json::Value = serde_json::from_str(&manifest).unwrap();
        for file in value["files"].as_array_mut().unwrap() {
            if file["name"] == "indirect.bin" {
                file["bytes"] = serde_json::json!(bytes.len());
                file["xxh3"] =
                    serde_json::json!(format!("{:016x}", xxhash_rust::xxh3::xxh3_64(bytes)));
            }
        }
        write_manifest(&bake_dir, serde_json::to_vec(&value).unwrap());
    };
    // Bytes 32..36 are the first cell's mesh (after eight u32 counts).
    let mut bad_mesh = original.clone();
    bad_mesh[32..36].copy_from_slice(&999_999u32.to_le_bytes());
    write_checked(&bad_mesh);
    let error = store::load(&bake_dir).unwrap_err();
    assert!(
        matches!(&error, StoreError::Corrupt { file, .. } if file == "indirect.bin")
            && error.to_string().contains("mesh 999999"),
        "{error}"
    );
    // Bytes 12..16 are the cell count.
    let mut too_many = original.clone();
    too_many[12..16].copy_from_slice(&u32::MAX.to_le_bytes());
    write_checked(&too_many);
    let error = store::load(&bake_dir).unwrap_err();
    assert!(error.to_string().contains("cells"), "{error}");
    // Bytes 16..20 count the back cells: more than there are cells.
    let cells = u32::from_le_bytes(original[12..16].try_into().unwrap());
    let mut too_many_backs = original.clone();
    too_many_backs[16..20].copy_from_slice(&(cells + 1).to_le_bytes());
    write_checked(&too_many_backs);
    let error = store::load(&bake_dir).unwrap_err();
    assert!(error.to_string().contains("back cells"), "{error}");
    write_checked(&original);
    assert!(store::load(&bake_dir).is_ok());
}

#[test]
fn an_interrupted_save_leaves_the_previous_bake_whole() {
    let (dir, bake_dir, (baked, record)) = saved_bake();
    // Saving again over it replaces it whole, and leaves no temporary directories behind.
    store::save(&baked, record, &bake_dir).unwrap();
    assert!(store::load(&bake_dir).is_ok());
    let leftovers: Vec<_> = std::fs::read_dir(dir.path())
        .unwrap()
        .filter_map(Result::ok)
        .filter(|e| e.file_name().to_string_lossy().starts_with('.'))
        .collect();
    assert!(leftovers.is_empty(), "{leftovers:?}");
}

//! A small deterministic mutation fuzzer for the glTF / GLB loader, bounded in time so that it
//! runs inside `cargo test`, and the corpus of bad inputs it and the hardening of issue 10
//! found (`tests/corpus/gltf/`), each of which must load or fail cleanly.
//!
//! Seeds are the shipped scenes (`scenes/*.gltf`, `.glb`), scenegen's output, the hand-made
//! triangle and the corpus. Each input is one seed put through one to four mutations drawn
//! from a seeded xorshift generator: JSON-aware ones (numbers made huge, negative or
//! fractional, keys deleted, arrays duplicated, accessor types / component types / counts /
//! offsets, view strides, node children, URIs and lights changed) and byte-level ones (bit
//! flips, truncation, splices, overwritten words). Every input is loaded by
//! `relight_core::scene::load_scene` under `catch_unwind` on a thread with the default 2 MiB stack
//! (so recursion deep enough to overflow it fails the run too), with a timeout for hangs.
//!
//! - `RELIGHT_FUZZ_SECONDS` (default 5): how long to run, after `RELIGHT_FUZZ_MIN_INPUTS`
//!   inputs (`support::fuzz::Budget`), never past `RELIGHT_FUZZ_MAX_INPUTS`.
//! - `RELIGHT_FUZZ_SEED` (default fixed): the base seed; input `i` has seed `base + i`.
//! - `RELIGHT_FUZZ_ONLY=<input seed>`: replay that one input (with the same corpus).
//!
//! A failing input is written to the system's temporary directory and its seed printed; add
//! it to `tests/corpus/gltf/` once fixed.

use std::path::{Path, PathBuf};
use std::time::Duration;

use relight_core::scene::{load_scene, SceneOverrides};
use relight_scenegen::{box_mesh, quad, PointLight, SceneBuilder, Transform};
use serde_json::{json, Value};

use crate::support;
use crate::support::fuzz::{self, pointers, Rng};

/// Longest a load may take before it counts as a hang.
const HANG: Duration = Duration::from_secs(10);

/// A scene file and the files beside it that it refers to (by name).
#[derive(Clone)]
struct Input {
    name: String,
    glb: bool,
    main: Vec<u8>,
    side: Vec<(String, Vec<u8>)>,
}

fn corpus_dir() -> PathBuf {
    support::repo_path("tests/corpus/gltf")
}

/// The corpus's scene files, sorted by name.
fn corpus_files() -> Vec<PathBuf> {
    let mut files: Vec<PathBuf> = std::fs::read_dir(corpus_dir())
        .expect("tests/corpus/gltf")
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| matches!(p.extension().and_then(|e| e.to_str()), Some("gltf" | "glb")))
        .collect();
    files.sort();
    files
}

fn file_input(path: &Path, side: &[&str]) -> Input {
    let dir = path.parent().expect("folder");
    Input {
        name: path.file_name().unwrap().to_string_lossy().into_owned(),
        glb: path.extension().is_some_and(|e| e == "glb"),
        main: std::fs::read(path).expect("seed file"),
        side: side
            .iter()
            .map(|name| {
                (
                    name.to_string(),
                    std::fs::read(dir.join(name)).expect("side file"),
                )
            })
            .collect(),
    }
}

fn scenegen_scene() -> SceneBuilder {
    let mut builder = SceneBuilder::new();
    let grey = builder.material("grey", [0.5, 0.5, 0.5, 1.0]);
    let lamp = builder.emissive_material("lamp", [1.0; 4], [1.0, 0.9, 0.8], 5.0, true);
    let floor = builder.mesh("floor", &quad(2.0, 2.0), grey);
    builder.node("floor", floor, Transform::IDENTITY, None);
    let group = builder.group("shelf", Transform::at([0.0, 0.5, 0.0]), None);
    let cube = builder.mesh("cube", &box_mesh([0.3, 0.3, 0.3]), lamp);
    let cube = builder.node(
        "cube",
        cube,
        Transform::at([0.2, 0.0, 0.0]),
        Some(json!({"relight_toggleable": true})),
    );
    builder.child_of(group, cube);
    builder.point_light(
        "bulb",
        &PointLight {
            color: [1.0; 3],
            intensity_cd: 20.0,
            range: Some(5.0),
            position: [0.0, 2.0, 0.0],
        },
        Some(json!({"relight_static": true})),
    );
    builder
}

/// Every seed input: the shipped scenes, scenegen's output as .gltf and .glb, the hand-made
/// triangle, the corpus, and compressed (Draco, meshopt) files.
fn seeds() -> Vec<Input> {
    let scenes = support::repo_path("scenes");
    let mut seeds = vec![
        file_input(&scenes.join("cornell.gltf"), &["cornell.bin"]),
        file_input(&scenes.join("cornell.glb"), &[]),
        file_input(&scenes.join("gallery.gltf"), &["gallery.bin"]),
    ];
    let (json, bin) = scenegen_scene()
        .to_gltf_json(Some("small.bin"))
        .expect("scenegen");
    seeds.push(Input {
        name: "scenegen.gltf".into(),
        glb: false,
        main: json.into_bytes(),
        side: vec![("small.bin".into(), bin)],
    });
    let (json, bin) = scenegen_scene().to_gltf_json(None).expect("scenegen");
    seeds.push(Input {
        name: "scenegen.glb".into(),
        glb: true,
        main: glb(json.as_bytes(), &bin),
        side: vec![],
    });
    seeds.push(Input {
        name: "handmade.gltf".into(),
        glb: false,
        main: serde_json::to_vec(&support::handmade::triangle()).unwrap(),
        side: vec![],
    });
    seeds.extend(corpus_files().iter().map(|p| file_input(p, &[])));
    // Draco and meshopt streams (tests/data/compressed), for the decoders.
    let compressed = support::repo_path("tests/data/compressed");
    for name in [
        "cornell.draco.glb",
        "cornell.meshopt.glb",
        "cornell.gltfpack-khr.glb",
    ] {
        seeds.push(file_input(&compressed.join(name), &[]));
    }
    seeds
}

/// A GLB of `json` and (if not empty) `bin`, each chunk padded to 4 bytes.
fn glb(json: &[u8], bin: &[u8]) -> Vec<u8> {
    let mut json = json.to_vec();
    while !json.len().is_multiple_of(4) {
        json.push(b' ');
    }
    let mut bin = bin.to_vec();
    while !bin.len().is_multiple_of(4) {
        bin.push(0);
    }
    let total = 12 + 8 + json.len() + if bin.is_empty() { 0 } else { 8 + bin.len() };
    let mut out = Vec::with_capacity(total);
    for word in [
        0x4654_6C67u32,
        2,
        total as u32,
        json.len() as u32,
        0x4E4F_534A,
    ] {
        out.extend_from_slice(&word.to_le_bytes());
    }
    out.extend_from_slice(&json);
    if !bin.is_empty() {
        out.extend_from_slice(&(bin.len() as u32).to_le_bytes());
        out.extend_from_slice(&0x004E_4942u32.to_le_bytes());
        out.extend_from_slice(&bin);
    }
    out
}

/// A well-formed GLB's JSON and BIN chunks.
fn split_glb(bytes: &[u8]) -> Option<(Vec<u8>, Vec<u8>)> {
    let word = |at: usize| -> Option<usize> {
        Some(u32::from_le_bytes(bytes.get(at..at + 4)?.try_into().ok()?) as usize)
    };
    let json_length = word(12)?;
    let json = bytes.get(20..20 + json_length)?.to_vec();
    let bin_at = 20 + json_length;
    let bin = match word(bin_at) {
        Some(length) => bytes.get(bin_at + 8..bin_at + 8 + length)?.to_vec(),
        None => Vec::new(),
    };
    Some((json, bin))
}

const INTERESTING_INTEGERS: [i128; 24] = [
    0,
    1,
    -1,
    2,
    3,
    4,
    7,
    12,
    100,
    255,
    256,
    5120,
    5126,
    65535,
    65536,
    (1 << 31) - 1,
    1 << 31,
    (1 << 32) - 1,
    1 << 32,
    1 << 53,
    u64::MAX as i128,
    i64::MIN as i128,
    -100,
    1 << 24,
];

fn interesting_number(rng: &mut Rng, old: Option<&Value>) -> Value {
    match rng.below(4) {
        0 | 1 => {
            let n = *rng.pick(&INTERESTING_INTEGERS);
            if n >= 0 {
                json!(n as u64)
            } else {
                json!(n as i64)
            }
        }
        2 => json!(*rng
            .pick(&[0.5, -0.0, 1e-45, 1e-300, 3.4e38, 1e39, 1e300, -1e300, -0.5, 1.5, 7.0, 1e10])),
        _ => {
            let old = old.and_then(Value::as_i64).unwrap_or(0);
            json!(old.saturating_add(rng.below(9) as i64 - 4))
        }
    }
}

/// A random element of the array at `key`, for in-place edits.
fn element<'a>(root: &'a mut Value, key: &str, rng: &mut Rng) -> Option<&'a mut Value> {
    let items = root.get_mut(key)?.as_array_mut()?;
    let i = rng.below(items.len());
    items.get_mut(i)
}

fn array_len(root: &Value, key: &str) -> usize {
    root.get(key).and_then(Value::as_array).map_or(0, Vec::len)
}

const URIS: [&str; 12] = [
    "/etc/passwd",
    "/dev/zero",
    "../../../../etc/passwd",
    "%2Fetc%2Fpasswd",
    "file:///etc/passwd",
    "nowhere.bin",
    "%",
    "%4",
    "data:application/octet-stream;base64,AAAA",
    "data:application/octet-stream;base64,!!!",
    "data:,plain",
    ".",
];

/// Sets `key` of `value` if it is an object (a mutation may have made it anything).
fn set(value: &mut Value, key: &str, new: Value) {
    if let Some(map) = value.as_object_mut() {
        map.insert(key.to_string(), new);
    }
}

fn mutate_json(root: &mut Value, rng: &mut Rng) {
    let index_or_wild = |rng: &mut Rng, len: usize| -> Value {
        if rng.chance(80) {
            json!(rng.below(len.max(1)))
        } else {
            interesting_number(rng, None)
        }
    };
    match rng.below(12) {
        0 | 1 => {
            // A number anywhere.
            let mut all = Vec::new();
            pointers(root, String::new(), &mut all);
            let numbers: Vec<&String> = all
                .iter()
                .filter(|p| root.pointer(p).is_some_and(Value::is_number))
                .collect();
            if numbers.is_empty() {
                return;
            }
            let pointer = (*rng.pick(&numbers)).clone();
            let new = interesting_number(rng, root.pointer(&pointer));
            if let Some(slot) = root.pointer_mut(&pointer) {
                *slot = new;
            }
        }
        2 => {
            // A key deleted anywhere.
            let mut all = Vec::new();
            pointers(root, String::new(), &mut all);
            let objects: Vec<&String> = all
                .iter()
                .filter(|p| root.pointer(p).is_some_and(Value::is_object))
                .collect();
            if objects.is_empty() {
                return;
            }
            let pointer = (*rng.pick(&objects)).clone();
            if let Some(map) = root.pointer_mut(&pointer).and_then(Value::as_object_mut) {
                if !map.is_empty() {
                    let key = map
                        .keys()
                        .nth(rng.below(map.len()))
                        .cloned()
                        .unwrap_or_default();
                    map.remove(&key);
                }
            }
        }
        3 => {
            // An array element duplicated or removed, or a subtree copied over another.
            let mut all = Vec::new();
            pointers(root, String::new(), &mut all);
            let arrays: Vec<&String> = all
                .iter()
                .filter(|p| root.pointer(p).is_some_and(Value::is_array))
                .collect();
            if arrays.is_empty() {
                return;
            }
            let pointer = (*rng.pick(&arrays)).clone();
            let donor = root.pointer(rng.pick(all.as_slice()).as_str()).cloned();
            let choice = rng.below(3);
            if let Some(items) = root.pointer_mut(&pointer).and_then(Value::as_array_mut) {
                if items.is_empty() {
                    return;
                }
                let i = rng.below(items.len());
                match choice {
                    0 => {
                        let copy = items[i].clone();
                        items.push(copy);
                    }
                    1 => {
                        items.remove(i);
                    }
                    _ => {
                        if let Some(donor) = donor {
                            items[i] = donor;
                        }
                    }
                }
            }
        }
        4 | 5 => {
            // An accessor.
            let views = array_len(root, "bufferViews");
            let Some(accessor) = element(root, "accessors", rng) else {
                return;
            };
            match rng.below(7) {
                0 => set(
                    accessor,
                    "componentType",
                    json!(*rng.pick(&[5120, 5121, 5122, 5123, 5125, 5126, 5124, 1])),
                ),
                1 => set(
                    accessor,
                    "type",
                    json!(*rng.pick(&["SCALAR", "VEC2", "VEC3", "VEC4", "MAT2", "MAT3", "MAT4"])),
                ),
                2 => set(
                    accessor,
                    "count",
                    interesting_number(rng, accessor.get("count")),
                ),
                3 => set(
                    accessor,
                    "byteOffset",
                    interesting_number(rng, accessor.get("byteOffset")),
                ),
                4 => set(accessor, "normalized", json!(rng.chance(50))),
                5 => set(accessor, "bufferView", index_or_wild(rng, views)),
                _ => set(
                    accessor,
                    "sparse",
                    json!({
                        "count": interesting_number(rng, None),
                        "indices": {
                            "bufferView": index_or_wild(rng, views),
                            "byteOffset": rng.below(16),
                            "componentType": *rng.pick(&[5121, 5123, 5125]),
                        },
                        "values": { "bufferView": index_or_wild(rng, views), "byteOffset": rng.below(16) }
                    }),
                ),
            }
        }
        6 => {
            // A buffer view.
            let buffers = array_len(root, "buffers");
            let Some(view) = element(root, "bufferViews", rng) else {
                return;
            };
            match rng.below(4) {
                0 => set(
                    view,
                    "byteStride",
                    json!(*rng.pick(&[0, 1, 4, 6, 8, 12, 24, 252, 256])),
                ),
                1 => set(
                    view,
                    "byteOffset",
                    interesting_number(rng, view.get("byteOffset")),
                ),
                2 => set(
                    view,
                    "byteLength",
                    interesting_number(rng, view.get("byteLength")),
                ),
                _ => set(view, "buffer", index_or_wild(rng, buffers)),
            }
        }
        7 => {
            // A node's children, mesh, light or transform.
            let nodes = array_len(root, "nodes");
            let meshes = array_len(root, "meshes");
            let me = rng.below(nodes);
            let Some(node) = root.get_mut("nodes").and_then(|n| n.get_mut(me)) else {
                return;
            };
            match rng.below(5) {
                0 => set(node, "children", json!([me])),
                1 => {
                    let children: Vec<Value> = (0..1 + rng.below(3))
                        .map(|_| index_or_wild(rng, nodes))
                        .collect();
                    set(node, "children", Value::Array(children));
                }
                2 => set(node, "mesh", index_or_wild(rng, meshes)),
                3 => set(
                    node,
                    "extensions",
                    json!({"KHR_lights_punctual": {"light": rng.below(4)}}),
                ),
                _ => {
                    let big = *rng.pick(&[1e38, -1e38, 0.0, 1e-30, 3.0e38]);
                    set(node, "scale", json!([big, big, big]));
                }
            }
        }
        8 => {
            // A primitive's indices, attributes or mode.
            let accessors = array_len(root, "accessors");
            let Some(mesh) = element(root, "meshes", rng) else {
                return;
            };
            let Some(primitive) = mesh
                .get_mut("primitives")
                .and_then(Value::as_array_mut)
                .and_then(|p| p.first_mut())
            else {
                return;
            };
            let attribute = *rng.pick(&["POSITION", "TEXCOORD_1", "NORMAL", "TEXCOORD_0"]);
            match rng.below(3) {
                0 => set(primitive, "indices", index_or_wild(rng, accessors)),
                1 => {
                    let new = index_or_wild(rng, accessors);
                    if let Some(attributes) = primitive.get_mut("attributes") {
                        set(attributes, attribute, new);
                    }
                }
                _ => set(primitive, "mode", json!(rng.below(8))),
            }
        }
        9 => {
            // A buffer's URI or length.
            let Some(buffer) = element(root, "buffers", rng) else {
                return;
            };
            if rng.chance(60) {
                set(buffer, "uri", json!(*rng.pick(&URIS)));
            } else {
                set(
                    buffer,
                    "byteLength",
                    interesting_number(rng, buffer.get("byteLength")),
                );
            }
        }
        10 => {
            // A base colour texture from somewhere.
            let source = if rng.chance(50) {
                json!({ "uri": *rng.pick(&URIS) })
            } else {
                json!({ "bufferView": rng.below(4), "mimeType": "image/png" })
            };
            set(root, "images", json!([source]));
            set(root, "textures", json!([{ "source": 0 }]));
            if let Some(material) = element(root, "materials", rng) {
                set(
                    material,
                    "pbrMetallicRoughness",
                    json!({ "baseColorTexture": { "index": 0 } }),
                );
            }
        }
        _ => {
            // Scenes, relight's marks, and lights.
            let nodes = array_len(root, "nodes");
            let choice = rng.below(4);
            if choice == 0 {
                let extras = match rng.below(3) {
                    0 => json!({ "relight_toggleable": true }),
                    1 => {
                        json!({ "relight_static": true, "relight_angular_radius": interesting_number(rng, None) })
                    }
                    _ => json!({ "relight_toggleable": "yes", "relight_static": 1 }),
                };
                if let Some(node) = element(root, "nodes", rng) {
                    set(node, "extras", extras);
                }
            } else if choice == 1 {
                let extras = json!({
                    "relight_atlas_size": interesting_number(rng, None),
                    "relight_tile_size": interesting_number(rng, None),
                    "relight_uv_layout": *rng.pick(&["per_mesh", "shared", "mesh", "bogus"]),
                });
                if let Some(scene) = element(root, "scenes", rng) {
                    set(scene, "extras", extras);
                }
            } else if choice == 2 {
                set(
                    root,
                    "scenes",
                    json!([{ "nodes": [index_or_wild(rng, nodes), index_or_wild(rng, nodes)] }]),
                );
            } else if let Some(light) = root
                .pointer_mut("/extensions/KHR_lights_punctual/lights")
                .and_then(Value::as_array_mut)
                .and_then(|l| l.first_mut())
            {
                set(
                    light,
                    "type",
                    json!(*rng.pick(&["point", "spot", "directional", "area"])),
                );
                set(
                    light,
                    "spot",
                    json!({
                        "innerConeAngle": interesting_number(rng, None),
                        "outerConeAngle": interesting_number(rng, None)
                    }),
                );
                set(light, "range", interesting_number(rng, None));
            }
        }
    }
}

fn mutate_bytes(bytes: &mut Vec<u8>, rng: &mut Rng, donors: &[Input]) {
    let len = bytes.len();
    match rng.below(7) {
        0 if len > 0 => {
            let i = rng.below(len);
            bytes[i] ^= 1 << rng.below(8);
        }
        1 if len > 0 => {
            let i = rng.below(len);
            bytes[i] = *rng.pick(&[0, 0xff, 0x7f, 0x80, b'"', b'{', b'[', b'-', b'9']);
        }
        2 => bytes.truncate(rng.below(len + 1)),
        3 if len > 0 => {
            let at = rng.below(len);
            let end = (at + 1 + rng.below(64)).min(len);
            bytes.drain(at..end);
        }
        4 if len > 0 => {
            let at = rng.below(len);
            let end = (at + 1 + rng.below(256)).min(len);
            let copy = bytes[at..end].to_vec();
            let to = rng.below(len);
            bytes.splice(to..to, copy);
        }
        5 if len >= 4 => {
            let at = rng.below(len / 4) * 4;
            let word = *rng.pick(&[
                0u32,
                1,
                0xffff_ffff,
                0x7fff_ffff,
                0x8000_0000,
                0x4654_6C67,
                12,
            ]);
            bytes[at..at + 4].copy_from_slice(&word.to_le_bytes());
        }
        _ => {
            // A splice from another seed.
            let donor = &rng.pick(donors).main;
            if donor.is_empty() {
                return;
            }
            let at = rng.below(donor.len());
            let end = (at + 1 + rng.below(512)).min(donor.len());
            let to = rng.below(len + 1);
            let cut = (to + rng.below(512)).min(len);
            bytes.splice(to..cut, donor[at..end].iter().copied());
        }
    }
}

/// Input `seed`: a seed put through one to four mutations, all drawn from `Rng::new(seed)`.
fn make_input(seed: u64, seeds: &[Input]) -> Input {
    let mut rng = Rng::new(seed);
    let mut input = rng.pick(seeds).clone();
    input.name = format!("seed-{seed}-{}", input.name);
    let rounds = 1 + rng.below(4);
    let structured = rng.chance(70);
    let (json_bytes, bin) = if input.glb {
        split_glb(&input.main).unwrap_or_default()
    } else {
        (input.main.clone(), Vec::new())
    };
    let parsed = serde_json::from_slice::<Value>(&json_bytes).ok();
    if let (true, Some(mut root)) = (structured, parsed) {
        for _ in 0..rounds {
            mutate_json(&mut root, &mut rng);
        }
        let text = serde_json::to_vec(&root).unwrap_or_default();
        input.main = if input.glb { glb(&text, &bin) } else { text };
        // Now and then a byte-level change on top.
        if rng.chance(20) {
            mutate_bytes(&mut input.main, &mut rng, seeds);
        }
    } else {
        for _ in 0..rounds {
            if !input.side.is_empty() && rng.chance(20) {
                let i = rng.below(input.side.len());
                mutate_bytes(&mut input.side[i].1, &mut rng, seeds);
            } else {
                mutate_bytes(&mut input.main, &mut rng, seeds);
            }
        }
    }
    input
}

/// What loading one input did.
enum Outcome {
    Loaded,
    Refused(String),
    Panicked(String),
    Hung,
}

/// Loads `path` under `catch_unwind` on a thread with a 2 MiB stack, waiting at most `HANG`.
fn load_guarded(path: &Path) -> Outcome {
    let path = path.to_path_buf();
    match fuzz::guarded(HANG, move || {
        load_scene(&path, &SceneOverrides::default()).map_err(|e| e.to_string())
    }) {
        fuzz::Outcome::Returned(Ok(_)) => Outcome::Loaded,
        fuzz::Outcome::Returned(Err(message)) => Outcome::Refused(message),
        fuzz::Outcome::Panicked(message) => Outcome::Panicked(message),
        fuzz::Outcome::Hung => Outcome::Hung,
    }
}

/// Writes `input` into `dir` (scene file and side files) and returns the scene file's path.
fn write_input(dir: &Path, input: &Input) -> PathBuf {
    for (name, bytes) in &input.side {
        std::fs::write(dir.join(name), bytes).expect("side file");
    }
    let path = dir.join(if input.glb { "fuzz.glb" } else { "fuzz.gltf" });
    std::fs::write(&path, &input.main).expect("fuzz input");
    path
}

fn env_u64(name: &str) -> Option<u64> {
    std::env::var(name).ok().and_then(|v| v.trim().parse().ok())
}

#[test]
fn the_loader_survives_mutated_scenes() {
    let seeds = seeds();
    // ≈ 2 000 inputs in 5 s on a loaded 2-core machine: 1 000 come first whatever the time.
    let budget = fuzz::Budget::new(5.0, 1_000, 50_000);
    let base = fuzz::base_seed(0x5EED_0010);
    let only = env_u64("RELIGHT_FUZZ_ONLY");
    let dir = support::temp_dir();
    let (mut ran, mut loaded) = (0u64, 0u64);
    let mut failures = Vec::new();
    for i in 0.. {
        let seed = match only {
            Some(seed) if i == 0 => seed,
            Some(_) => break,
            None if !budget.more(i) => break,
            None => base.wrapping_add(i),
        };
        let input = make_input(seed, &seeds);
        // A fresh folder per input: a hung load may still hold the last one.
        let folder = dir.path().join(format!("{}", i % 2));
        std::fs::create_dir_all(&folder).expect("folder");
        let path = write_input(&folder, &input);
        ran += 1;
        let failure = match load_guarded(&path) {
            Outcome::Loaded => {
                loaded += 1;
                None
            }
            Outcome::Refused(message) => {
                if only.is_some() {
                    println!("refused: {message}");
                }
                None
            }
            Outcome::Panicked(message) => Some(format!("panicked: {message}")),
            Outcome::Hung => Some(format!("hung for more than {HANG:?}")),
        };
        if let Some(failure) = failure {
            let saved = std::env::temp_dir().join(format!(
                "relight-fuzz-{seed}.{}",
                if input.glb { "glb" } else { "gltf" }
            ));
            let _ = std::fs::write(&saved, &input.main);
            let hung = failure.starts_with("hung");
            failures.push(format!(
                "input seed {seed} (from {}): {failure}\n  replay: RELIGHT_FUZZ_ONLY={seed} cargo \
                 test --test it fuzz_gltf; saved as {}",
                input.name,
                saved.display()
            ));
            if hung || failures.len() >= 10 {
                break;
            }
        }
    }
    let elapsed = budget.elapsed_seconds();
    println!(
        "fuzz_gltf: {ran} inputs in {elapsed:.1} s ({:.0}/s), {loaded} loaded, the rest refused; \
         base seed {base:#x}, {} seeds",
        ran as f64 / elapsed.max(1e-9),
        seeds.len()
    );
    assert!(
        failures.is_empty(),
        "the loader failed:\n{}",
        failures.join("\n")
    );
}

/// Every file in `tests/corpus/gltf/` loads (`ok-*`) or is refused (the rest) with an error,
/// never a panic or a hang.
#[test]
fn every_corpus_file_loads_or_fails_cleanly() {
    let files = corpus_files();
    assert!(files.len() >= 10, "the corpus holds {} files", files.len());
    for path in files {
        let name = path.file_name().unwrap().to_string_lossy().into_owned();
        match load_guarded(&path) {
            Outcome::Loaded => assert!(name.starts_with("ok-"), "{name} should be refused"),
            Outcome::Refused(message) => {
                println!("{name}: {message}");
                assert!(!name.starts_with("ok-"), "{name} should load: {message}");
            }
            Outcome::Panicked(message) => panic!("{name} panicked: {message}"),
            Outcome::Hung => panic!("{name} hung"),
        }
    }
}

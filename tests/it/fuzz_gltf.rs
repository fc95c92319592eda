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
//! it to `tests/corpus/gltf/` once fixed. The JSON-aware mutations: `json_mutations`.

mod json_mutations;

use std::path::{Path, PathBuf};
use std::time::Duration;

use relight_core::scene::{load_scene, SceneOverrides};
use relight_scenegen::{box_mesh, quad, PointLight, SceneBuilder, Transform};
use serde_json::{json, Value};

use crate::support;
use crate::support::fuzz::{self, Rng};

use json_mutations::mutate_json;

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

//! A bounded mutation fuzzer for the bake loader, and the corpus of bad bakes it and issue 10
//! found (`tests/corpus/bake/`, as JSON-patch edits of a fresh bake's manifest).
//!
//! Each input is a small real bake (cornell, 32² atlas, one bounce) with one to three
//! mutations: of the manifest's JSON (re-signed, so the content checks are what is tested,
//! not the checksum), of a data file's bytes (with the manifest's length and checksum
//! updated, so the decoders are what is tested), of the manifest's raw bytes, or unsigned
//! (which the checksum must refuse). Every input is loaded with `store::load` on its own
//! thread under `catch_unwind` with a timeout; a bake that loads is then served: a session
//! is built on it and every object and light toggled. Any panic or hang fails the test with
//! the input's seed.
//!
//! - `RELIGHT_FUZZ_SECONDS` (default 5): how long to run, after `RELIGHT_FUZZ_MIN_INPUTS`
//!   inputs (`support::fuzz::Budget`), never past `RELIGHT_FUZZ_MAX_INPUTS`.
//! - `RELIGHT_FUZZ_SEED`: the base seed; input `i` has seed `base + i`.

use std::path::{Path, PathBuf};
use std::time::Duration;

use serde_json::Value;

use crate::support;
use crate::support::fuzz::{self, Outcome, Rng};
use relight_core::bake::{Bake, BakeOptions};
use relight_core::cache::Model;
use relight_core::live::{NamedChange, Session};
use relight_core::state::Change;
use relight_core::store;

const HANG: Duration = Duration::from_secs(20);
const DATA_FILES: [&str; 3] = ["terms.bin", "texels.bin", "indirect.bin"];

/// The files of a bake, by name.
#[derive(Clone)]
struct BakeFiles(Vec<(String, Vec<u8>)>);

impl BakeFiles {
    fn read(dir: &Path) -> BakeFiles {
        let mut files: Vec<(String, Vec<u8>)> = std::fs::read_dir(dir)
            .expect("bake directory")
            .filter_map(Result::ok)
            .map(|e| {
                let name = e.file_name().to_string_lossy().into_owned();
                (name, std::fs::read(e.path()).expect("bake file"))
            })
            .collect();
        files.sort();
        BakeFiles(files)
    }

    fn write(&self, dir: &Path) {
        let _ = std::fs::remove_dir_all(dir);
        std::fs::create_dir_all(dir).expect("input directory");
        for (name, bytes) in &self.0 {
            std::fs::write(dir.join(name), bytes).expect("input file");
        }
    }

    fn get_mut(&mut self, name: &str) -> &mut Vec<u8> {
        &mut self
            .0
            .iter_mut()
            .find(|(n, _)| n == name)
            .unwrap_or_else(|| panic!("no {name} in the bake"))
            .1
    }

    fn manifest(&self) -> Value {
        let bytes = &self
            .0
            .iter()
            .find(|(n, _)| n == "manifest.json")
            .expect("manifest")
            .1;
        serde_json::from_slice(bytes).expect("manifest JSON")
    }

    /// Writes `text` as the manifest and signs it as `save` would.
    fn set_manifest(&mut self, text: Vec<u8>) {
        *self.get_mut("manifest.xxh3") =
            format!("{:016x}\n", xxhash_rust::xxh3::xxh3_64(&text)).into_bytes();
        *self.get_mut("manifest.json") = text;
    }

    /// After a data file changed: its length and checksum in the manifest, and the signature.
    fn record_data_file(&mut self, name: &str) {
        let bytes = self.get_mut(name).clone();
        let mut manifest = self.manifest();
        if let Some(files) = manifest.get_mut("files").and_then(Value::as_array_mut) {
            for file in files
                .iter_mut()
                .filter(|f| f.is_object() && f["name"] == name)
            {
                file["bytes"] = bytes.len().into();
                file["xxh3"] = format!("{:016x}", xxhash_rust::xxh3::xxh3_64(&bytes)).into();
            }
        }
        self.set_manifest(serde_json::to_vec_pretty(&manifest).expect("JSON"));
    }
}

fn fuzz_bake(dir: &Path) -> (PathBuf, Bake) {
    let options = BakeOptions {
        bounces: 1,
        ..support::fast_options()
    };
    let scene = support::load(&support::repo_path("scenes/cornell.gltf"), 32, 8);
    let baked = support::bake_scene(&scene, &options);
    let path = dir.join("seed.bake");
    let record = store::reuse::scene_record(Path::new("cornell.gltf"), &scene, &Default::default());
    store::save(&baked, record, &path).expect("saving the seed bake");
    (path, baked)
}

/// Loads the bake at `dir` and, if it loads, serves it: a session, every object and light
/// toggled. Returns whether it loaded.
fn load_and_serve(dir: PathBuf) -> Result<(), String> {
    let (bake, _) = store::load(&dir).map_err(|e| e.to_string())?;
    let objects: Vec<String> = bake.objects.iter().map(|o| o.name.clone()).collect();
    let lights: Vec<String> = bake
        .lights
        .iter()
        .filter(|l| !l.is_static)
        .map(|l| l.name.clone())
        .collect();
    let session = Session::new(bake, Model::Exact, None).map_err(|e| e.to_string())?;
    for name in &objects {
        let _ = session.apply(&[NamedChange::new(
            name.as_str(),
            Change::ObjectVisible(false),
        )]);
    }
    for name in &lights {
        let _ = session.apply(&[NamedChange::new(name.as_str(), Change::LightOn(false))]);
    }
    let _ = session.atlas(relight_core::live::AtlasFormat::Exr { half: true });
    Ok(())
}

/// One input: the seed bake's files with the mutations `seed` draws. Also whether the
/// input must be refused (an unsigned edit).
fn mutated(original: &BakeFiles, seed: u64) -> (BakeFiles, bool) {
    let mut rng = Rng::new(seed);
    let mut files = original.clone();
    let mut must_fail = false;
    for _ in 0..1 + rng.below(3) {
        match rng.below(10) {
            0..=3 => {
                let mut manifest = files.manifest();
                fuzz::mutate_json(&mut manifest, &mut rng);
                files.set_manifest(serde_json::to_vec_pretty(&manifest).expect("JSON"));
            }
            4..=7 => {
                let name = *rng.pick(&DATA_FILES);
                fuzz::mutate_bytes(files.get_mut(name), &mut rng);
                files.record_data_file(name);
            }
            8 => {
                let mut text = files.get_mut("manifest.json").clone();
                fuzz::mutate_bytes(&mut text, &mut rng);
                files.set_manifest(text);
                // The manifest may be JSON no more: the last mutation.
                break;
            }
            _ => {
                let before = files.get_mut("manifest.json").clone();
                fuzz::mutate_bytes(files.get_mut("manifest.json"), &mut rng);
                must_fail = *files.get_mut("manifest.json") != before;
                break;
            }
        }
    }
    (files, must_fail)
}

#[test]
fn the_bake_loader_survives_mutated_bakes() {
    let dir = support::temp_dir();
    let (seed_path, _) = fuzz_bake(dir.path());
    let original = BakeFiles::read(&seed_path);
    // ≈ 750 inputs in 5 s on a loaded 2-core machine: 300 come first whatever the time.
    let budget = fuzz::Budget::new(5.0, 300, 20_000);
    let base = fuzz::base_seed(0x5eed_ba4e);
    let (mut inputs, mut loaded) = (0u64, 0u64);
    let input_dir = dir.path().join("input.bake");
    while budget.more(inputs) {
        let seed = base + inputs;
        let (files, must_fail) = mutated(&original, seed);
        files.write(&input_dir);
        let path = input_dir.clone();
        let failure = match fuzz::guarded(HANG, move || load_and_serve(path)) {
            Outcome::Returned(Ok(())) if must_fail => Some("an unsigned edit loaded".to_string()),
            Outcome::Returned(Ok(())) => {
                loaded += 1;
                None
            }
            Outcome::Returned(Err(_)) => None,
            Outcome::Panicked(message) => Some(format!("panicked: {message}")),
            Outcome::Hung => Some(format!("hung for {HANG:?}")),
        };
        if let Some(failure) = failure {
            let kept = std::env::temp_dir().join(format!("relight-fuzz-bake-{seed}"));
            files.write(&kept);
            panic!(
                "input seed {seed} {failure}; the bake is kept in {} \
                 (RELIGHT_FUZZ_SEED={seed} replays it first)",
                kept.display()
            );
        }
        inputs += 1;
    }
    eprintln!(
        "fuzz_bake: {inputs} mutated bakes in {:.1} s, {loaded} loaded and were served, 0 panics, 0 hangs",
        budget.elapsed_seconds()
    );
    assert!(
        inputs >= budget.min_inputs() && loaded > 0,
        "the fuzzer ran {inputs} inputs ({loaded} loaded); it must run at least {} and some \
         mutations must leave a bake that loads",
        budget.min_inputs()
    );
}

/// One corpus entry: JSON-patch edits (replace, remove, copy) of a fresh bake's manifest, and
/// what the refusal must say.
#[derive(serde::Deserialize)]
struct CorpusCase {
    what: String,
    edits: Vec<Edit>,
    error: String,
}

#[derive(serde::Deserialize)]
#[serde(tag = "op", rename_all = "lowercase")]
enum Edit {
    Replace {
        path: String,
        value: Value,
    },
    Remove {
        path: String,
    },
    /// Appends a copy of `from` to the array at `path`.
    Copy {
        from: String,
        path: String,
    },
}

fn apply(manifest: &mut Value, edit: &Edit) {
    match edit {
        Edit::Replace { path, value } => {
            *manifest
                .pointer_mut(path)
                .unwrap_or_else(|| panic!("no {path}")) = value.clone();
        }
        Edit::Remove { path } => {
            let (parent, key) = path.rsplit_once('/').expect("a child path");
            match manifest.pointer_mut(parent) {
                Some(Value::Object(map)) => {
                    map.remove(key);
                }
                Some(Value::Array(items)) => {
                    items.remove(key.parse::<usize>().expect("an index"));
                }
                _ => panic!("no {parent}"),
            }
        }
        Edit::Copy { from, path } => {
            let copy = manifest
                .pointer(from)
                .unwrap_or_else(|| panic!("no {from}"))
                .clone();
            match manifest.pointer_mut(path) {
                Some(Value::Array(items)) => items.push(copy),
                _ => panic!("{path} is not an array"),
            }
        }
    }
}

#[test]
fn every_bad_bake_in_the_corpus_is_refused_by_its_cause() {
    let dir = support::temp_dir();
    let (seed_path, _) = fuzz_bake(dir.path());
    let original = BakeFiles::read(&seed_path);
    let corpus = support::repo_path("tests/corpus/bake");
    let mut cases: Vec<PathBuf> = std::fs::read_dir(&corpus)
        .expect("tests/corpus/bake")
        .filter_map(Result::ok)
        .map(|e| e.path())
        .filter(|p| p.extension().is_some_and(|e| e == "json"))
        .collect();
    cases.sort();
    assert!(cases.len() >= 5, "the corpus has its cases");
    let input_dir = dir.path().join("case.bake");
    for path in &cases {
        let case: CorpusCase = serde_json::from_slice(&std::fs::read(path).expect("read"))
            .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        let mut manifest = original.manifest();
        for edit in &case.edits {
            apply(&mut manifest, edit);
        }
        let mut files = original.clone();
        files.set_manifest(serde_json::to_vec_pretty(&manifest).expect("JSON"));
        files.write(&input_dir);
        let target = input_dir.clone();
        match fuzz::guarded(HANG, move || load_and_serve(target)) {
            Outcome::Returned(Err(error)) => assert!(
                error.contains(&case.error),
                "{}: {}: {error}",
                path.display(),
                case.what
            ),
            Outcome::Returned(Ok(())) => panic!("{}: {} loaded", path.display(), case.what),
            Outcome::Panicked(message) => panic!("{}: panicked: {message}", path.display()),
            Outcome::Hung => panic!("{}: hung", path.display()),
        }
    }
}

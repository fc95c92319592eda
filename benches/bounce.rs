//! Bounced light's budget on `gallery` (1024² atlas), measured in one run beside the
//! direct-only bake of the same scene:
//!
//! - bake time: `bake::bake` with `--bounces 0` and with the default bounces (one bake each,
//!   both timed in this process, one after the other);
//! - bake size: both written with `store::save`, bytes on disk;
//! - a light toggle and an object toggle through `Session::apply` on the bounced bake
//!   (weights, dirty tiles, recomposite of direct light, the bounced light's gather passes,
//!   PNG of every tile that changed, commit), against the direct-only bake's whole-atlas
//!   recomposite (`compose::compose_atlas`, the figure the budget is set against) and its own
//!   light toggle; medians of interleaved runs.
//!
//! Run: `cargo bench --bench bounce` (about three minutes here). Targets (issue 9): bake time
//! ≤ 4×, bake size ≤ 3×, a toggle ≤ 3× the direct-only whole-atlas recomposite.

use std::path::Path;
use std::time::Instant;

use relight_core::bake::{self, Bake, BakeOptions};
use relight_core::cache::{term_weights, Model, TileIndex};
use relight_core::compose;
use relight_core::live::{NamedChange, Session};
use relight_core::scene::{load_scene, Scene, SceneOverrides};
use relight_core::state::{Change, LightingState};
use relight_core::store::{self, SceneRecord};

fn median(mut values: Vec<f64>) -> f64 {
    values.sort_by(f64::total_cmp);
    values[values.len() / 2]
}

fn directory_bytes(path: &Path) -> u64 {
    std::fs::read_dir(path)
        .map(|entries| {
            entries
                .filter_map(|e| e.ok())
                .filter_map(|e| e.metadata().ok())
                .map(|m| m.len())
                .sum()
        })
        .unwrap_or(0)
}

fn timed_bake(scene: &Scene, options: &BakeOptions) -> (Bake, f64) {
    let started = Instant::now();
    let baked = bake::bake(scene, options, &|_| {});
    (baked, started.elapsed().as_secs_f64())
}

/// Milliseconds of `apply` for a change that flips each call.
fn flip(session: &Session, name: &str, light: bool, on: &mut bool) -> (f64, usize, usize) {
    *on = !*on;
    let change = if light {
        Change::LightOn(*on)
    } else {
        Change::ObjectVisible(*on)
    };
    let started = Instant::now();
    let applied = session
        .apply(&[NamedChange::new(name, change)])
        .expect("toggle");
    (
        started.elapsed().as_secs_f64() * 1e3,
        applied.dirty_tiles.len(),
        applied.png_tiles.len(),
    )
}

fn main() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let scene_path = root.join("scenes/gallery.gltf");
    let scene = load_scene(&scene_path, &SceneOverrides::default()).expect("gallery loads");
    let bounced_options = BakeOptions::default();
    let direct_options = BakeOptions {
        bounces: 0,
        ..bounced_options.clone()
    };
    println!(
        "gallery {}×{}, {} bounces, {} rays per {}² cell; load average {}",
        scene.atlas.width,
        scene.atlas.height,
        bounced_options.bounces,
        bounced_options.indirect_samples,
        bounced_options.indirect_cell,
        std::fs::read_to_string("/proc/loadavg")
            .unwrap_or_default()
            .trim()
    );
    let (direct, direct_seconds) = timed_bake(&scene, &direct_options);
    let (bounced, bounced_seconds) = timed_bake(&scene, &bounced_options);
    let dir = tempfile::tempdir().expect("temporary directory");
    let sizes = saved_sizes(
        &scene,
        &scene_path,
        [(&direct, &direct_options), (&bounced, &bounced_options)],
        dir.path(),
    );

    let indirect = bounced.indirect.as_ref().expect("bounced light");
    println!(
        "cells {}, gather entries {}, conditions {}, indirect data {:.1} MiB",
        indirect.field.cell_count(),
        indirect.entries.len(),
        indirect.conditions.len(),
        indirect.data_bytes() as f64 / (1 << 20) as f64
    );

    let toggles = time_toggles(&direct, &bounced);
    print_table(
        bounced.atlas.tile_count(),
        [direct_seconds, bounced_seconds],
        sizes,
        toggles,
    );
}

/// Bytes on disk of each of `bakes` (the direct-only, then the bounced one), each written with
/// `store::save` into `dir`.
fn saved_sizes(
    scene: &Scene,
    scene_path: &Path,
    bakes: [(&Bake, &BakeOptions); 2],
    dir: &Path,
) -> [u64; 2] {
    let record = |options: &BakeOptions| SceneRecord {
        path: scene_path.display().to_string(),
        hash: scene.content_hash.clone(),
        overrides: serde_json::to_value(options).unwrap_or_default(),
        unwrapper: None,
    };
    let [(direct, direct_options), (bounced, bounced_options)] = bakes;
    store::save(direct, record(direct_options), &dir.join("d.bake")).expect("save");
    store::save(bounced, record(bounced_options), &dir.join("b.bake")).expect("save");
    [
        directory_bytes(&dir.join("d.bake")),
        directory_bytes(&dir.join("b.bake")),
    ]
}

/// The interleaved runs' milliseconds, and the tiles the last toggles of the bounced bake
/// touched (recomposited, PNGs changed).
struct Toggles {
    light: String,
    object: String,
    /// The direct-only bake's whole-atlas recomposite.
    whole: Vec<f64>,
    /// The light toggled on the direct-only bake.
    direct_toggle: Vec<f64>,
    light_toggle: Vec<f64>,
    object_toggle: Vec<f64>,
    light_tiles: (usize, usize),
    object_tiles: (usize, usize),
}

/// 15 interleaved rounds of: the direct-only bake's whole-atlas recomposite (the budget's
/// yardstick), its light toggle, and a light and an object toggle on the bounced bake.
fn time_toggles(direct: &Bake, bounced: &Bake) -> Toggles {
    let direct_index = TileIndex::new(direct);
    let initial = LightingState::initial(direct.lights.len(), direct.objects.len());
    let weights = term_weights(direct, &initial, Model::Exact);
    let direct_session = Session::new(direct.clone(), Model::Exact, None).expect("session");
    let bounced_session = Session::new(bounced.clone(), Model::Exact, None).expect("session");
    let light = bounced
        .lights
        .iter()
        .find(|l| !l.is_static && l.kind == "spot")
        .or_else(|| bounced.lights.iter().find(|l| !l.is_static))
        .expect("a modifiable light")
        .name
        .clone();
    let object = bounced.objects[0].name.clone();

    let (mut whole, mut direct_toggle, mut light_toggle, mut object_toggle) =
        (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    let (mut direct_on, mut light_on, mut object_on) = (true, true, true);
    let (mut light_tiles, mut object_tiles) = ((0, 0), (0, 0));
    for _ in 0..15 {
        let started = Instant::now();
        std::hint::black_box(compose::compose_atlas(
            direct,
            &direct_index,
            &weights,
            &initial.visible,
        ));
        whole.push(started.elapsed().as_secs_f64() * 1e3);
        direct_toggle.push(flip(&direct_session, &light, true, &mut direct_on).0);
        let (ms, dirty, png) = flip(&bounced_session, &light, true, &mut light_on);
        light_toggle.push(ms);
        light_tiles = (dirty, png);
        let (ms, dirty, png) = flip(&bounced_session, &object, false, &mut object_on);
        object_toggle.push(ms);
        object_tiles = (dirty, png);
    }
    Toggles {
        light,
        object,
        whole,
        direct_toggle,
        light_toggle,
        object_toggle,
        light_tiles,
        object_tiles,
    }
}

/// The budget table: bake time and size (direct-only, bounced), the whole-atlas recomposite,
/// and the toggles against it.
fn print_table(tiles: usize, seconds: [f64; 2], sizes: [u64; 2], toggles: Toggles) {
    let [direct_seconds, bounced_seconds] = seconds;
    let [direct_bytes, bounced_bytes] = sizes;
    let Toggles {
        light,
        object,
        whole,
        direct_toggle,
        light_toggle,
        object_toggle,
        light_tiles,
        object_tiles,
    } = toggles;
    let whole = median(whole);
    println!();
    println!("| measure | direct only | with bounced light | ratio | target |");
    println!("|---|---|---|---|---|");
    println!(
        "| bake time | {direct_seconds:.1} s | {bounced_seconds:.1} s | {:.2}× | ≤ 4× |",
        bounced_seconds / direct_seconds
    );
    println!(
        "| bake size | {:.1} MiB | {:.1} MiB | {:.2}× | ≤ 3× |",
        direct_bytes as f64 / (1 << 20) as f64,
        bounced_bytes as f64 / (1 << 20) as f64,
        bounced_bytes as f64 / direct_bytes as f64
    );
    println!("| whole-atlas recomposite | {whole:.1} ms | | 1× | |");
    println!(
        "| toggle {light} (light) | {:.1} ms | {:.1} ms ({} of {tiles} tiles recomposited, {} PNGs changed) | {:.2}× | ≤ 3× |",
        median(direct_toggle.clone()),
        median(light_toggle.clone()),
        light_tiles.0,
        light_tiles.1,
        median(light_toggle) / whole
    );
    println!(
        "| toggle {object} (object) | | {:.1} ms ({} of {tiles} tiles recomposited, {} PNGs changed) | {:.2}× | ≤ 3× |",
        median(object_toggle.clone()),
        object_tiles.0,
        object_tiles.1,
        median(object_toggle) / whole
    );
}

//! One light toggle on `gallery` (1024² atlas, 32² tiles, default bake options), three ways:
//!
//! - `toggle/<light>`: `Session::apply` of one on/off change: weights, dirty tiles,
//!   recomposite and PNG-encode of the dirty tiles in parallel, atomic commit. This is the
//!   work between an HTTP request arriving and its response, without the HTTP. Each
//!   iteration flips the light, so every one is a real change. Benched for the light whose
//!   toggle dirties the most tiles and for the one that dirties the fewest.
//! - `recomposite/atlas`: a whole-atlas compose of the same state (what a cache-less server
//!   would do per change), and `recomposite/atlas_and_tile_pngs` with every tile's PNG too.
//! - `rebake/state`: `bake::rebake` of that state from scratch (the reference).
//!
//! The bake is cached in `out/gallery.bake` (the same cache `relight serve
//! scenes/gallery.gltf` uses) and reused while current. After criterion's report, a summary
//! prints medians of its own timing runs and the ratios.
//!
//! Then **a change's cost with bounced light**: the same four changes (the two spots, a small
//! sculpture hidden, the sunlit plinth hidden) through `Session::apply` on the default
//! 3-bounce bake and on the direct-only bake (`out/gallery_direct.bake`), each at PNG
//! tolerance 0 and 1, interleaved round by round: median time, tiles whose linear values
//! changed, tiles re-sent (and at tolerance 1 how many of them the contract required: a
//! texel of the served PNG out of its band in the exact new state), and the bytes of the
//! bundle a client fetches to catch up (`GET /api/bundle`), with the 3-bounce/direct ratios
//! at each tolerance. That table alone:
//! `RELIGHT_BENCH_BOUNCED_ONLY=1 cargo bench --bench toggle`.
//!
//! Run: `cargo bench --bench toggle`.

use std::hint::black_box;
use std::path::Path;
use std::time::{Duration, Instant};

use criterion::Criterion;
use rayon::prelude::*;
use relight_core::bake::{self, Bake, BakeOptions};
use relight_core::cache::{term_weights, Model, Snapshot};
use relight_core::compose;
use relight_core::encode;
use relight_core::live::bounced::BounceMethod;
use relight_core::live::{LiveOptions, NamedChange, Persistence, Session};
use relight_core::scene::{Scene, SceneOverrides};
use relight_core::state::{Change, LightingState};
use relight_core::store::reuse::bake_or_reuse;

struct Setup {
    scene: Scene,
    options: BakeOptions,
    session: Session,
    /// (light name, tiles its toggle dirties), most first.
    lights: Vec<(String, usize)>,
}

fn setup() -> Setup {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let scene_path = root.join("scenes/gallery.gltf");
    let (overrides, options) = (SceneOverrides::default(), BakeOptions::default());
    let started = Instant::now();
    let obtained = bake_or_reuse(
        &scene_path,
        &root.join("out/gallery.bake"),
        &overrides,
        &options,
        &|_| {},
    )
    .expect("baking gallery");
    println!(
        "gallery bake: {:?} in {:.1} s",
        obtained.provenance,
        started.elapsed().as_secs_f64()
    );
    let (scene, baked) = (obtained.scene, obtained.bake);
    let atlas = baked.atlas;
    println!(
        "gallery: {}×{} atlas, {}² tiles ({} tiles), {} terms",
        atlas.width,
        atlas.height,
        atlas.tile_size,
        atlas.tile_count(),
        baked.terms.len()
    );
    let session = Session::new(baked, Model::Exact, None).expect("session");
    let mut lights: Vec<(String, usize)> = session
        .bake()
        .lights
        .iter()
        .filter(|l| !l.is_static)
        .map(|light| {
            let off = session
                .apply(&[NamedChange::new(light.name.clone(), Change::LightOn(false))])
                .expect("off");
            session
                .apply(&[NamedChange::new(light.name.clone(), Change::LightOn(true))])
                .expect("on");
            (light.name.clone(), off.dirty_tiles.len())
        })
        .collect();
    lights.sort_by_key(|(_, dirty)| std::cmp::Reverse(*dirty));
    for (name, dirty) in &lights {
        println!(
            "  toggling {name:<16} dirties {dirty:>5} of {} tiles",
            atlas.tile_count()
        );
    }
    Setup {
        scene,
        options,
        session,
        lights,
    }
}

/// Flips `light` on each call: every call is a real change.
fn toggler<'a>(session: &'a Session, light: &'a str) -> impl FnMut() -> usize + 'a {
    let mut on = true;
    move || {
        on = !on;
        let applied = session
            .apply(&[NamedChange::new(light, Change::LightOn(on))])
            .expect("toggle");
        applied.dirty_tiles.len()
    }
}

fn state_with_off(setup: &Setup, light: &str) -> LightingState {
    let bake = setup.session.bake();
    let mut state = LightingState::initial(bake.lights.len(), bake.objects.len());
    let index = bake
        .lights
        .iter()
        .position(|l| l.name == light)
        .expect("light");
    state.lights[index].on = false;
    state
}

fn compose_atlas(setup: &Setup, state: &LightingState) -> relight_core::lightmap::LightMap {
    compose::compose_state(
        setup.session.bake(),
        setup.session.index(),
        state,
        Model::Exact,
    )
}

fn compose_atlas_and_pngs(setup: &Setup, state: &LightingState) -> usize {
    let bake = setup.session.bake();
    let weights = term_weights(bake, state, Model::Exact);
    let size = bake.atlas.tile_size;
    let exposure = setup.session.default_exposure();
    (0..bake.atlas.tile_count() as u32)
        .into_par_iter()
        .map(|tile| {
            let rgba = compose::compose_tile_vec(
                bake,
                setup.session.index(),
                &weights,
                &state.visible,
                tile,
            );
            encode::encode_png(size, size, &rgba, exposure)
                .expect("png")
                .len()
        })
        .sum()
}

fn median(mut seconds: Vec<f64>) -> f64 {
    seconds.sort_by(f64::total_cmp);
    seconds[seconds.len() / 2]
}

fn load_average() -> String {
    let text = std::fs::read_to_string("/proc/loadavg").unwrap_or_default();
    text.split_whitespace()
        .take(3)
        .collect::<Vec<_>>()
        .join(" ")
}

fn main() {
    // The bounced-cost table alone (minutes less): RELIGHT_BENCH_BOUNCED_ONLY=1.
    if std::env::var_os("RELIGHT_BENCH_BOUNCED_ONLY").is_some() {
        bounced_costs();
        return;
    }
    let setup = setup();
    let widest = setup.lights.first().cloned().expect("a modifiable light");
    let narrowest = setup.lights.last().cloned().expect("a modifiable light");
    let state = state_with_off(&setup, &widest.0);
    bench_with_criterion(&setup, [&widest.0, &narrowest.0], &state);

    let load_before = load_average();
    let medians = interleaved_medians(&setup, &widest.0, &narrowest.0, &state);
    print_summary(&setup, &load_before, &widest, &narrowest, medians);
    drop(setup);
    bounced_costs();
}

/// Criterion's groups: `toggle/<light>` for each of `lights`, `recomposite/atlas` and
/// `recomposite/atlas_and_tile_pngs` of `state`, and `rebake/state`; then its summary.
fn bench_with_criterion(setup: &Setup, lights: [&String; 2], state: &LightingState) {
    let mut criterion = Criterion::default().configure_from_args();
    {
        let mut group = criterion.benchmark_group("toggle");
        for light in lights {
            let mut toggle = toggler(&setup.session, light);
            group.bench_function(light.as_str(), |b| b.iter(|| black_box(toggle())));
        }
        group.finish();
    }
    {
        let mut group = criterion.benchmark_group("recomposite");
        group.sample_size(20);
        group.bench_function("atlas", |b| {
            b.iter(|| black_box(compose_atlas(setup, state)))
        });
        group.bench_function("atlas_and_tile_pngs", |b| {
            b.iter(|| black_box(compose_atlas_and_pngs(setup, state)))
        });
        group.finish();
    }
    {
        let mut group = criterion.benchmark_group("rebake");
        group
            .sample_size(10)
            .warm_up_time(Duration::from_secs(1))
            .measurement_time(Duration::from_secs(10));
        group.bench_function("state", |b| {
            b.iter(|| black_box(bake::rebake(&setup.scene, &setup.options, state)))
        });
        group.finish();
    }
    criterion.final_summary();
}

/// Rounds of the summary's own timing runs.
const SUMMARY_ROUNDS: usize = 15;

/// Our own medians, for the ratios: `widest` off and on, `narrowest` off and on, the
/// whole-atlas recomposite of `state` without and with tile PNGs, and its rebake (every
/// fifth round). The machine may be shared: the measurements are interleaved round by round,
/// so a change in load hits all of them alike.
fn interleaved_medians(
    setup: &Setup,
    widest: &str,
    narrowest: &str,
    state: &LightingState,
) -> [f64; 7] {
    let mut samples: [Vec<f64>; 7] = Default::default();
    let time = |samples: &mut Vec<f64>, run: &mut dyn FnMut()| {
        let started = Instant::now();
        run();
        samples.push(started.elapsed().as_secs_f64());
    };
    for round in 0..SUMMARY_ROUNDS {
        for (slot, light, on) in [
            (0, widest, false),
            (1, widest, true),
            (2, narrowest, false),
            (3, narrowest, true),
        ] {
            time(&mut samples[slot], &mut || {
                black_box(
                    setup
                        .session
                        .apply(&[NamedChange::new(light, Change::LightOn(on))])
                        .expect("toggle"),
                );
            });
        }
        time(&mut samples[4], &mut || {
            black_box(compose_atlas(setup, state));
        });
        time(&mut samples[5], &mut || {
            black_box(compose_atlas_and_pngs(setup, state));
        });
        if round % 5 == 2 {
            time(&mut samples[6], &mut || {
                black_box(bake::rebake(&setup.scene, &setup.options, state));
            });
        }
    }
    samples.map(median)
}

/// The summary of `medians` (as `interleaved_medians` returns them) and their ratios;
/// `widest` and `narrowest` are (light, tiles its toggle dirties).
fn print_summary(
    setup: &Setup,
    load_before: &str,
    widest: &(String, usize),
    narrowest: &(String, usize),
    medians: [f64; 7],
) {
    let ((widest, widest_dirty), (narrowest, narrowest_dirty)) = (widest, narrowest);
    let [wide_off, wide_on, narrow_off, narrow_on, atlas, atlas_pngs, rebake] = medians;
    let toggle_wide = (wide_off + wide_on) / 2.0;
    let toggle_narrow = (narrow_off + narrow_on) / 2.0;
    let ms = |s: f64| s * 1e3;
    let tiles = setup.session.bake().atlas.tile_count();
    println!(
        "\nsummary (medians of {SUMMARY_ROUNDS} interleaved rounds, 3 for rebake; {} rayon threads; load average {load_before} before, {} after)",
        rayon::current_num_threads(),
        load_average()
    );
    println!(
        "  toggle {widest:<16} ({widest_dirty:>4}/{tiles} tiles dirty)  {:>10.3} ms (off {:.3}, on {:.3})",
        ms(toggle_wide),
        ms(wide_off),
        ms(wide_on)
    );
    println!(
        "  toggle {narrowest:<16} ({narrowest_dirty:>4}/{tiles} tiles dirty)  {:>10.3} ms (off {:.3}, on {:.3})",
        ms(toggle_narrow),
        ms(narrow_off),
        ms(narrow_on)
    );
    println!(
        "  whole-atlas recomposite                  {:>10.3} ms",
        ms(atlas)
    );
    println!(
        "  whole-atlas recomposite + tile PNGs      {:>10.3} ms",
        ms(atlas_pngs)
    );
    println!(
        "  rebake of the state                      {:>10.3} ms",
        ms(rebake)
    );
    println!("ratios:");
    println!(
        "  recomposite / toggle {widest}: {:.1}×   rebake / toggle {widest}: {:.0}×",
        atlas / toggle_wide,
        rebake / toggle_wide
    );
    println!(
        "  recomposite / toggle {narrowest}: {:.1}×   rebake / toggle {narrowest}: {:.0}×",
        atlas / toggle_narrow,
        rebake / toggle_narrow
    );
    println!("  rebake / recomposite: {:.0}×", rebake / atlas);
}

/// One change the bounced-cost table measures: a light switched, or an object shown.
struct Flip {
    name: &'static str,
    light: bool,
}

const fn flip(name: &'static str, light: bool) -> Flip {
    Flip { name, light }
}

const FLIPS: [Flip; 4] = [
    flip("spot_display", true),
    flip("spot_sculpture", true),
    flip("sculpture_1", false),
    flip("plinth_sun", false),
];

/// One call: milliseconds, tiles changed, tiles re-sent, bundle bytes, whether the bounced
/// light was summed from light vectors (no gather pass), and how many of the re-sent tiles
/// had a texel that the exact state's encoding puts out of its band (`out_of_band`).
type Call = (f64, usize, usize, usize, bool, usize);

/// Per flip, its calls.
type FlipSamples = Vec<Vec<Call>>;

/// Rounds of the bounced-cost table: each flips every change off and on once.
const BOUNCED_ROUNDS: usize = 15;

/// Sessions on the 3-bounce and the direct-only gallery at tolerances 0 and 1.
fn bounced_costs() {
    let (bounced, direct) = gallery_bakes();
    let sessions = bounced_and_direct_sessions(&bounced, &direct);
    let whole_png = sessions[1]
        .1
        .atlas(relight_core::live::AtlasFormat::png(
            sessions[1].1.default_exposure(),
        ))
        .expect("whole atlas")
        .bytes
        .len();
    let samples = time_flips(&sessions);
    println!(
        "\na change's cost with bounced light (gallery {}², medians of {} changes, off and on interleaved; whole-atlas PNG {whole_png} B; load average {})",
        bounced.atlas.width,
        BOUNCED_ROUNDS * 2,
        load_average()
    );
    println!(
        "  {:<16} {:<22} {:>9} {:>8} {:>8} {:>9} {:>8}",
        "change", "bake, PNG tolerance", "ms", "changed", "re-sent", "bundle B", "of PNG"
    );
    let medians: Vec<Vec<[f64; 4]>> = samples
        .iter()
        .map(|per_flip| {
            per_flip
                .iter()
                .map(|calls| {
                    let pick = |f: fn(&Call) -> f64| median(calls.iter().map(f).collect());
                    [
                        pick(|c| c.0),
                        pick(|c| c.1 as f64),
                        pick(|c| c.2 as f64),
                        pick(|c| c.3 as f64),
                    ]
                })
                .collect()
        })
        .collect();
    for (flip_index, flip) in FLIPS.iter().enumerate() {
        print_flip(flip_index, flip, &sessions, &samples, &medians, whole_png);
    }
}

/// The gallery baked with the default 3 bounces (`out/gallery.bake`) and direct-only
/// (`out/gallery_direct.bake`), each reused while current.
fn gallery_bakes() -> (Bake, Bake) {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let scene_path = root.join("scenes/gallery.gltf");
    let bounced_options = BakeOptions::default();
    let direct_options = BakeOptions {
        bounces: 0,
        ..bounced_options.clone()
    };
    let load = |cache: &str, options: &BakeOptions| {
        bake_or_reuse(
            &scene_path,
            &root.join(cache),
            &SceneOverrides::default(),
            options,
            &|_| {},
        )
        .expect("baking gallery")
        .bake
    };
    let bounced = load("out/gallery.bake", &bounced_options);
    let direct = load("out/gallery_direct.bake", &direct_options);
    (bounced, direct)
}

/// (label, session) at tolerances 0 and 1; the bounced and direct sessions of one tolerance
/// side by side.
fn bounced_and_direct_sessions(bounced: &Bake, direct: &Bake) -> Vec<(String, Session)> {
    [0u8, 1]
        .iter()
        .flat_map(|&png_tolerance| {
            [("3 bounces", bounced), ("direct", direct)].map(|(what, bake)| {
                let options = LiveOptions { png_tolerance };
                let (session, _) = Session::open_with(
                    bake.clone(),
                    Model::Exact,
                    None,
                    Persistence::None,
                    options,
                )
                .expect("session");
                (format!("{what}, tolerance {png_tolerance}"), session)
            })
        })
        .collect()
}

/// Every flip off and on `BOUNCED_ROUNDS` times on every session, interleaved: per session,
/// per flip, its calls.
fn time_flips(sessions: &[(String, Session)]) -> Vec<FlipSamples> {
    let mut samples: Vec<FlipSamples> = vec![vec![Vec::new(); FLIPS.len()]; sessions.len()];
    for round in 0..BOUNCED_ROUNDS * 2 {
        for (flip_index, flip) in FLIPS.iter().enumerate() {
            for (session_index, (_, session)) in sessions.iter().enumerate() {
                let on = round % 2 == 1;
                let change = if flip.light {
                    Change::LightOn(on)
                } else {
                    Change::ObjectVisible(on)
                };
                let since = session.tiles().version();
                let before = session.tiles().snapshot();
                let started = Instant::now();
                let applied = session
                    .apply(&[NamedChange::new(flip.name, change)])
                    .expect("change");
                let ms = started.elapsed().as_secs_f64() * 1e3;
                // Sessions come as tolerance 0 (two), then tolerance 1 (two).
                let tolerance = (session_index / 2) as u8;
                let out = out_of_band(session, &before, &applied.png_tiles, tolerance);
                let bundle = session.png_bundle(since).expect("bundle");
                let bytes = relight_server::bundle::encode(
                    session.bake().atlas,
                    &bundle,
                    relight_server::bundle::TileFormat::Png,
                    session.default_exposure(),
                )
                .len();
                let summed = applied.bounce_method == Some(BounceMethod::Summed);
                samples[session_index][flip_index].push((
                    ms,
                    applied.dirty_tiles.len(),
                    applied.png_tiles.len(),
                    bytes,
                    summed,
                    out,
                ));
            }
        }
    }
    samples
}

/// How many of `png_tiles` (re-sent by the change after `before`) held in `before` a texel
/// more than `tolerance` steps from the exact new encoding, or another alpha: those the
/// contract requires (the rest had a texel within the summed cells' bound of its band's edge).
fn out_of_band(session: &Session, before: &Snapshot, png_tiles: &[u32], tolerance: u8) -> usize {
    let after = session.tiles().snapshot();
    let exposure = session.default_exposure();
    let out =
        |(i, (s, e)): (usize, (&u8, &u8))| s.abs_diff(*e) > if i % 4 == 3 { 0 } else { tolerance };
    png_tiles
        .iter()
        .map(|&tile| tile as usize)
        .filter(|&tile| {
            let exact = encode::png_pixels(after.tiles[tile].rgba(), exposure);
            before.tiles[tile]
                .png_pixels
                .iter()
                .zip(&exact)
                .enumerate()
                .any(out)
        })
        .count()
}

/// One flip's rows: its medians on every session, how often it was summed and at what
/// time, and the 3-bounce/direct ratios at each tolerance.
fn print_flip(
    flip_index: usize,
    flip: &Flip,
    sessions: &[(String, Session)],
    samples: &[FlipSamples],
    medians: &[Vec<[f64; 4]>],
    whole_png: usize,
) {
    for (session_index, (label, _)) in sessions.iter().enumerate() {
        let [ms, changed, resent, bytes] = medians[session_index][flip_index];
        println!(
            "  {:<16} {label:<22} {ms:>9.2} {changed:>8} {resent:>8} {bytes:>9} {:>7.1}%",
            flip.name,
            100.0 * bytes / whole_png as f64
        );
    }
    // A light met again in a visibility state, or a visibility state met again, is summed
    // from light vectors; the first meeting runs the passes.
    for (session_index, (label, _)) in sessions.iter().enumerate() {
        let calls = &samples[session_index][flip_index];
        let (summed, passes): (Vec<&Call>, Vec<&Call>) = calls.iter().partition(|c| c.4);
        if summed.is_empty() {
            continue;
        }
        let time = |calls: &[&Call]| {
            if calls.is_empty() {
                f64::NAN
            } else {
                median(calls.iter().map(|c| c.0).collect())
            }
        };
        println!(
            "  {:<16} {label}: summed in {} of {} changes, median {:.2} ms; with gather passes {:.2} ms ({} changes)",
            flip.name,
            summed.len(),
            calls.len(),
            time(&summed),
            time(&passes),
            passes.len()
        );
    }
    for (session_index, (label, _)) in sessions.iter().enumerate().skip(2) {
        let calls = &samples[session_index][flip_index];
        let resent: usize = calls.iter().map(|c| c.2).sum();
        let required: usize = calls.iter().map(|c| c.5).sum();
        println!(
            "  {:<16} {label}: {required} of the {resent} tiles re-sent had a texel out of its band",
            flip.name
        );
    }
    for tolerance in [0, 1] {
        let [bounced_ms, _, _, bounced_bytes] = medians[tolerance * 2][flip_index];
        let [direct_ms, _, _, direct_bytes] = medians[tolerance * 2 + 1][flip_index];
        println!(
            "  {:<16} ratio 3 bounces / direct at tolerance {tolerance}: time {:.1}×, bytes {:.2}×",
            flip.name,
            bounced_ms / direct_ms,
            bounced_bytes / direct_bytes
        );
    }
}

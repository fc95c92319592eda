//! Where `relight serve` gets its bake: a scene's bake is cached on disk and reused while the
//! scene file, the overrides and the bake options are unchanged, and baked again when any of
//! them changes or the cached bake is unreadable; a `.bake` directory is loaded as it is.
//! Then the binary itself: `relight serve` with no argument, in a directory holding
//! `scenes/cornell.gltf`, bakes into `out/cornell.bake`, serves, shuts down on Ctrl-C (SIGINT),
//! and reuses the bake on the next start.

use std::path::Path;

use crate::support::{self, repo_path};
use relight_core::bake::BakeOptions;
use relight_core::scene::SceneOverrides;
use relight_core::store::reuse::{bake_or_reuse, Provenance};

fn tiny_options() -> BakeOptions {
    BakeOptions {
        area_samples: 2,
        subsamples: 1,
        ..Default::default()
    }
}

fn tiny_overrides() -> SceneOverrides {
    SceneOverrides {
        atlas_size: Some(128),
        tile_size: Some(32),
        ..Default::default()
    }
}

/// A copy of the cornell scene (gltf + bin) under `dir/scenes/`.
fn copy_cornell(dir: &Path) -> std::path::PathBuf {
    let scenes = dir.join("scenes");
    std::fs::create_dir_all(&scenes).expect("mkdir");
    for name in ["cornell.gltf", "cornell.bin"] {
        std::fs::copy(repo_path(&format!("scenes/{name}")), scenes.join(name))
            .expect("copy the scene");
    }
    scenes.join("cornell.gltf")
}

#[test]
fn a_current_bake_is_reused_and_any_change_bakes_again() {
    let dir = tempfile::tempdir().expect("temp dir");
    let scene = copy_cornell(dir.path());
    // How `relight serve` names the cache directory (`out/<stem>.bake`) is the binary's
    // business and tested there (`cli::source`); this tests the reuse policy itself.
    let bake_dir = &dir.path().join("out/cornell.bake");
    let (options, overrides) = (tiny_options(), tiny_overrides());
    let obtain = |overrides: &SceneOverrides, options: &BakeOptions| {
        let obtained =
            bake_or_reuse(&scene, bake_dir, overrides, options, &|_| {}).expect("obtain");
        (obtained.bake, obtained.provenance)
    };

    let (first, provenance) = obtain(&overrides, &options);
    assert!(
        matches!(provenance, Provenance::Baked { .. }),
        "nothing cached yet: {provenance:?}"
    );
    assert!(bake_dir.join("manifest.json").is_file());
    let (again, provenance) = obtain(&overrides, &options);
    assert_eq!(provenance, Provenance::Reused);
    assert_eq!(again, first, "the reused bake is the one that was baked");

    let other_options = BakeOptions {
        seed: options.seed + 1,
        ..options.clone()
    };
    assert!(
        matches!(
            obtain(&overrides, &other_options).1,
            Provenance::Baked { .. }
        ),
        "other options bake again"
    );
    assert_eq!(obtain(&overrides, &other_options).1, Provenance::Reused);

    let other_overrides = SceneOverrides {
        atlas_size: Some(64),
        ..overrides.clone()
    };
    assert!(
        matches!(
            obtain(&other_overrides, &other_options).1,
            Provenance::Baked { .. }
        ),
        "other overrides bake again"
    );
    assert_eq!(
        obtain(&other_overrides, &other_options).1,
        Provenance::Reused
    );

    // The same scene with different bytes (trailing whitespace is still valid glTF).
    let mut text = std::fs::read_to_string(&scene).expect("read");
    text.push_str("\n ");
    std::fs::write(&scene, text).expect("write");
    assert!(
        matches!(
            obtain(&other_overrides, &other_options).1,
            Provenance::Baked { .. }
        ),
        "a changed scene file bakes again"
    );
    assert_eq!(
        obtain(&other_overrides, &other_options).1,
        Provenance::Reused
    );

    // A damaged cache is baked again, not served and not fatal.
    let terms = bake_dir.join("terms.bin");
    let length = std::fs::metadata(&terms).expect("terms.bin").len();
    std::fs::OpenOptions::new()
        .write(true)
        .open(&terms)
        .and_then(|f| f.set_len(length / 2))
        .expect("truncate");
    assert!(
        matches!(
            obtain(&other_overrides, &other_options).1,
            Provenance::Baked { .. }
        ),
        "a damaged bake is baked again"
    );

    // A .bake directory is loaded as it is, whatever the options say (that a directory is
    // taken for a bake is tested in `cli::source`; `relight serve out/cornell.bake` below).
    let (loaded, _) = relight_core::store::load(bake_dir).expect("load");
    assert_eq!(loaded.atlas.width, 64);
}

#[test]
fn a_missing_scene_or_bake_is_an_error_that_names_it() {
    let dir = tempfile::tempdir().expect("temp dir");
    let missing = dir.path().join("nowhere.gltf");
    let error = bake_or_reuse(
        &missing,
        &dir.path().join("nowhere.bake"),
        &SceneOverrides::default(),
        &tiny_options(),
        &|_| {},
    )
    .err()
    .expect("no scene");
    assert!(format!("{error:#}").contains("nowhere.gltf"), "{error:#}");
    let error = relight_core::store::load(&dir.path().join("nothing.bake")).expect_err("no bake");
    assert!(format!("{error:#}").contains("nothing.bake"), "{error:#}");
}

/// Runs `relight serve` with `args` in `cwd`, waits until it listens, GETs /api/health, sends
/// SIGINT and returns everything it logged.
fn serve_once(cwd: &Path, args: &[&str]) -> String {
    let server = support::ServeProcess::start(cwd, args);
    let runtime = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .expect("runtime");
    let health: serde_json::Value = runtime.block_on(async {
        let response = reqwest::get(server.url("/api/health"))
            .await
            .expect("GET /api/health");
        response.json().await.expect("JSON")
    });
    assert_eq!(health["status"], "ok");
    let (status, log) = server.interrupt();
    assert!(
        status.success(),
        "relight serve exited with {status}:\n{log}"
    );
    log
}

#[test]
fn serve_with_no_argument_bakes_the_default_scene_once_and_reuses_it() {
    let dir = tempfile::tempdir().expect("temp dir");
    copy_cornell(dir.path());
    let args = [
        "--addr",
        "127.0.0.1:0",
        "--atlas-size",
        "128",
        "--area-samples",
        "2",
        "--subsamples",
        "1",
    ];
    let first = serve_once(dir.path(), &args);
    assert!(
        first.contains("baked scenes/cornell.gltf into out/cornell.bake"),
        "{first}"
    );
    assert!(first.contains("shutting down"), "{first}");
    assert!(dir.path().join("out/cornell.bake/manifest.json").is_file());
    let second = serve_once(dir.path(), &args);
    assert!(
        second.contains("reused the current bake of scenes/cornell.gltf"),
        "{second}"
    );
    // Other options: baked again.
    let third = serve_once(
        dir.path(),
        &[
            "--addr",
            "127.0.0.1:0",
            "--atlas-size",
            "128",
            "--area-samples",
            "3",
            "--subsamples",
            "1",
        ],
    );
    assert!(third.contains("baked scenes/cornell.gltf"), "{third}");
    // The bake directory itself.
    let fourth = serve_once(dir.path(), &["out/cornell.bake", "--addr", "127.0.0.1:0"]);
    assert!(fourth.contains("loaded out/cornell.bake"), "{fourth}");
}

/// The signal handlers are installed before the address is announced: SIGINT or SIGTERM sent
/// the moment `serving on` is logged stops the server cleanly (exit 0, "shutting down"),
/// never by the default action. (CI once saw SIGINT kill a server that had already answered a
/// request, because Ctrl-C was listened for only once the accept loop first polled it.)
#[test]
fn a_signal_sent_as_soon_as_the_address_is_logged_shuts_down_cleanly() {
    let dir = tempfile::tempdir().expect("temp dir");
    copy_cornell(dir.path());
    let args = ["--addr", "127.0.0.1:0", "--atlas-size", "64"];
    for round in 0..4 {
        let server = support::ServeProcess::start(dir.path(), &args);
        let (status, log) = if round % 2 == 0 {
            server.interrupt()
        } else {
            server.terminate()
        };
        assert!(
            status.success(),
            "round {round}: exited with {status}:\n{log}"
        );
        let said = if round % 2 == 0 { "Ctrl-C" } else { "SIGTERM" };
        assert!(
            log.contains(&format!("{said}: shutting down")),
            "round {round}:\n{log}"
        );
    }
}

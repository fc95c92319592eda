//! Browser tests of the preview page and the three.js example page, started by `cargo test`:
//! bakes a small cornell with the real binary, starts `relight serve` on an ephemeral port,
//! and runs the Playwright tests in `tests/browser/` (`node --test`, one file at a time)
//! against it in headless Chromium.
//!
//! Needs `/usr/bin/chromium` (or `RELIGHT_CHROMIUM`), `node`, `tests/browser/node_modules` and
//! `web/three/node_modules`.
//! When any is missing the test first runs `.ci/install-browser-deps` itself (Debian's
//! chromium and the pinned npm packages; skip that with `RELIGHT_NO_BROWSER_INSTALL=1`), so a
//! plain `cargo test` on a fresh machine runs the browser tests too. If they are still missing
//! the test prints why and passes, unless `RELIGHT_REQUIRE_BROWSER` is set (CI sets it): then
//! it fails.
//! `RELIGHT_BROWSER_ATLAS_SIZE` and `RELIGHT_BROWSER_TILE_SIZE` change the bake (default
//! 128 and 16), `RELIGHT_BROWSER_BOUNCES` its bounces (default 3), and `RELIGHT_BROWSER_SCENE`
//! the scene (default `scenes/cornell.gltf`), for
//! the figures at other sizes: `RELIGHT_BROWSER_SCENE=scenes/gallery.gltf
//! RELIGHT_BROWSER_ATLAS_SIZE=1024 RELIGHT_BROWSER_TILE_SIZE=32 cargo test --release --test it
//! browser -- --nocapture`.

use std::io::{BufRead, BufReader, Write};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::{mpsc, Arc, Mutex};
use std::time::Duration;

use crate::support::repo_path;

const DEFAULT_CHROMIUM: &str = "/usr/bin/chromium";

fn chromium() -> PathBuf {
    std::env::var_os("RELIGHT_CHROMIUM")
        .map(PathBuf::from)
        .unwrap_or_else(|| DEFAULT_CHROMIUM.into())
}

/// What the browser tests need that this machine lacks.
fn missing_prerequisites() -> Vec<String> {
    let mut missing = Vec::new();
    if !chromium().is_file() {
        missing.push(format!("Chromium at {}", chromium().display()));
    }
    let node = Command::new("node").arg("--version").output();
    if !node.is_ok_and(|output| output.status.success()) {
        missing.push("node".to_string());
    }
    if !repo_path("tests/browser/node_modules/playwright-core/package.json").is_file() {
        missing.push("tests/browser/node_modules (npm ci --prefix tests/browser)".to_string());
    }
    if !repo_path("web/three/node_modules/three/package.json").is_file() {
        missing.push("web/three/node_modules (npm ci --prefix web/three)".to_string());
    }
    missing
}

/// `relight serve`, killed when dropped; its log is kept for failure messages.
struct Server {
    child: Child,
    log: Arc<Mutex<String>>,
}

impl Server {
    fn log(&self) -> String {
        self.log.lock().map(|l| l.clone()).unwrap_or_default()
    }
}

impl Drop for Server {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// Starts `relight serve BAKE --addr 127.0.0.1:0` and reads the bound address from its log.
fn serve(bake: &Path) -> (Server, String) {
    let mut child = Command::new(env!("CARGO_BIN_EXE_relight"))
        .arg("serve")
        .arg(bake)
        .args(["--addr", "127.0.0.1:0"])
        .env("RUST_LOG", "info")
        .env("NO_COLOR", "1")
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("start relight serve");
    let stderr = child.stderr.take().expect("piped stderr");
    let log = Arc::new(Mutex::new(String::new()));
    let (address_tx, address_rx) = mpsc::channel();
    let kept = log.clone();
    std::thread::spawn(move || {
        for line in BufReader::new(stderr).lines().map_while(Result::ok) {
            if let Some(at) = line.find("serving on http://") {
                let url: String = line[at + "serving on ".len()..]
                    .chars()
                    .take_while(|c| !c.is_whitespace() && *c != '\u{1b}')
                    .collect();
                let _ = address_tx.send(url);
            }
            if let Ok(mut log) = kept.lock() {
                log.push_str(&line);
                log.push('\n');
            }
        }
    });
    let server = Server { child, log };
    match address_rx.recv_timeout(Duration::from_secs(60)) {
        Ok(url) => (server, url),
        Err(_) => panic!(
            "relight serve printed no \"serving on http://…\" line within 60 s:\n{}",
            server.log()
        ),
    }
}

fn size_from_env(name: &str, default: u32) -> String {
    std::env::var(name)
        .ok()
        .and_then(|v| v.parse::<u32>().ok())
        .unwrap_or(default)
        .to_string()
}

#[test]
fn preview_page_in_headless_chromium() {
    let mut missing = missing_prerequisites();
    if !missing.is_empty() && std::env::var_os("RELIGHT_NO_BROWSER_INSTALL").is_none() {
        let _ = writeln!(
            std::io::stderr(),
            "browser tests: installing {} with .ci/install-browser-deps",
            missing.join(", ")
        );
        let installed = Command::new("bash")
            .arg(repo_path(".ci/install-browser-deps"))
            .status();
        if !installed.is_ok_and(|status| status.success()) {
            let _ = writeln!(
                std::io::stderr(),
                "browser tests: .ci/install-browser-deps failed"
            );
        }
        missing = missing_prerequisites();
    }
    if !missing.is_empty() {
        let what = format!(
            "the browser tests need {}; run .ci/install-browser-deps",
            missing.join(", ")
        );
        assert!(
            std::env::var_os("RELIGHT_REQUIRE_BROWSER").is_none(),
            "RELIGHT_REQUIRE_BROWSER is set, but {what}"
        );
        // Straight to stderr, not `eprintln!`: the test harness would hide that on success.
        let _ = writeln!(
            std::io::stderr(),
            "SKIPPED browser tests: {what} (set RELIGHT_REQUIRE_BROWSER=1 to fail instead)"
        );
        return;
    }

    let dir = tempfile::tempdir().expect("temp dir");
    let bake = dir.path().join("scene.bake");
    let scene =
        std::env::var("RELIGHT_BROWSER_SCENE").unwrap_or_else(|_| "scenes/cornell.gltf".into());
    let atlas_size = size_from_env("RELIGHT_BROWSER_ATLAS_SIZE", 128);
    let tile_size = size_from_env("RELIGHT_BROWSER_TILE_SIZE", 16);
    let baked = Command::new(env!("CARGO_BIN_EXE_relight"))
        .arg("bake")
        .arg(repo_path(&scene))
        .arg("-o")
        .arg(&bake)
        .args(["--atlas-size", &atlas_size, "--tile-size", &tile_size])
        .args(["--area-samples", "4"])
        .args(["--bounces", &size_from_env("RELIGHT_BROWSER_BOUNCES", 3)])
        .output()
        .expect("run relight bake");
    assert!(
        baked.status.success(),
        "relight bake failed:\n{}",
        String::from_utf8_lossy(&baked.stderr)
    );

    let (server, url) = serve(&bake);
    let mut tests: Vec<PathBuf> = std::fs::read_dir(repo_path("tests/browser"))
        .expect("tests/browser")
        .filter_map(|entry| entry.ok().map(|e| e.path()))
        .filter(|path| path.to_string_lossy().ends_with(".test.mjs"))
        .collect();
    tests.sort();
    assert!(!tests.is_empty(), "no *.test.mjs in tests/browser");
    println!("browser tests against {url} ({atlas_size}² atlas, {tile_size}² tiles)");
    // One file at a time: they share the server and its state. Then the preview once more
    // with its pages asking for PNG tiles (`?tiles=png`) instead of raw pixels.
    let preview: Vec<PathBuf> = tests
        .iter()
        .filter(|path| path.ends_with("preview.test.mjs"))
        .cloned()
        .collect();
    for (tiles, files) in [("rgba", &tests), ("png", &preview)] {
        let status = Command::new("node")
            .arg("--test")
            .arg("--test-concurrency=1")
            .args(files)
            .current_dir(repo_path("."))
            .env("RELIGHT_BASE_URL", &url)
            .env("RELIGHT_CHROMIUM", chromium())
            .env("RELIGHT_BROWSER_TILES", tiles)
            .status()
            .expect("run node --test");
        assert!(
            status.success(),
            "the browser tests with {tiles} tiles failed ({status}); the server's log:\n{}",
            server.log()
        );
    }
}

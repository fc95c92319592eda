//! `relight serve [SCENE_OR_BAKE]`: get a bake (`source`: load it, reuse it or bake it), start a
//! live session over it (resumed from the state saved beside the bake) and serve it over HTTP
//! until Ctrl-C. Its log lines keep the target `relight` they had when they were written in
//! `main.rs`.

use std::net::SocketAddr;
use std::path::{Path, PathBuf};

use anyhow::{bail, Context, Result};

use relight_core::bake::Bake;
use relight_core::cache::Model;
use relight_core::encode::Exposure;
use relight_core::live::{LiveOptions, Persistence, Restored, Session, StateFile};
use relight_core::scene::Scene;
use relight_core::store::{self, reuse};
use relight_server::AppState;
use relight_server::SceneGlb;

use super::args::{BakeArgs, SceneArgs};
use super::progress;
use super::source::{BakeSource, DEFAULT_CACHE_DIR};

/// The `serve` command's arguments.
pub struct Serve {
    pub scene_or_bake: Option<PathBuf>,
    pub addr: SocketAddr,
    pub model: Model,
    pub exposure: Option<f32>,
    pub png_tolerance: u8,
    pub bake_dir: Option<PathBuf>,
    pub state_file: Option<PathBuf>,
    pub reset_state: bool,
    /// The three.js package of the example page (None: the source tree's).
    pub three_dir: Option<PathBuf>,
    pub scene_args: SceneArgs,
    pub bake_args: BakeArgs,
    /// Token, Host names, CORS origins, connection limit and timeouts (checked already).
    pub http: relight_server::ServeConfig,
}

/// Where the preview page's geometry comes from.
enum Geometry {
    /// The scene just baked from, or found current for the reused bake: no second parse.
    Loaded(Box<Scene>),
    /// The scene file the bake in this directory records (parsed and checked against it).
    Recorded(PathBuf),
}

impl Geometry {
    fn glb(self) -> SceneGlb {
        match self {
            Geometry::Loaded(scene) => SceneGlb::for_scene(&scene),
            Geometry::Recorded(dir) => SceneGlb::for_bake_dir(&dir),
        }
    }
}

pub fn run(args: &Serve) -> Result<()> {
    if let Some(e) = args.exposure.filter(|e| Exposure::new(*e).is_none()) {
        bail!("--exposure {e} must be a positive number");
    }
    let mut source =
        BakeSource::from_argument(args.scene_or_bake.as_deref(), Path::new(DEFAULT_CACHE_DIR));
    if let (
        BakeSource::Scene {
            bake_dir: cached, ..
        },
        Some(chosen),
    ) = (&mut source, &args.bake_dir)
    {
        *cached = chosen.clone();
    }
    // The address first: a port that is taken fails the start before any bake is loaded or
    // made and before the state file is touched. Connections wait in the backlog meanwhile.
    let addr = args.addr;
    let listener = std::net::TcpListener::bind(addr)
        .and_then(|listener| listener.set_nonblocking(true).map(|()| listener))
        .with_context(|| format!("listening on {addr}"))?;
    let started = std::time::Instant::now();
    let (baked, geometry) = obtain(&source, &args.scene_args, &args.bake_args)?;
    let (width, height, tiles, terms) = (
        baked.atlas.width,
        baked.atlas.height,
        baked.atlas.tile_count(),
        baked.terms.len(),
    );
    let bake_dir = match &source {
        BakeSource::Bake(dir) => dir,
        BakeSource::Scene { bake_dir, .. } => bake_dir,
    };
    let state_path = args
        .state_file
        .clone()
        .unwrap_or_else(|| StateFile::beside(bake_dir));
    let persistence = Persistence::File {
        file: StateFile::new(&state_path, &baked),
        reset: args.reset_state,
    };
    let options = LiveOptions {
        png_tolerance: args.png_tolerance,
    };
    let (session, restored) =
        Session::open_with(baked, args.model, args.exposure, persistence, options).with_context(
            || {
                format!(
                    "starting the live session (state file {}; --state-file to put it elsewhere)",
                    state_path.display()
                )
            },
        )?;
    log_restored(&state_path, restored.as_ref(), args.reset_state);
    tracing::info!(
            target: "relight",
        "{width}×{height} atlas, {tiles} tiles, {terms} terms, model {}, PNG exposure {:.4}; ready in {:.2} s",
        args.model.name(),
        session.default_exposure(),
        started.elapsed().as_secs_f64()
    );
    let scene_glb = geometry.glb();
    if let SceneGlb::Unavailable(reason) = &scene_glb {
        tracing::warn!(target: "relight", "the preview page will show the atlas only: {reason}");
    }
    let three_dir = args
        .three_dir
        .clone()
        .unwrap_or_else(relight_server::default_three_dir);
    let app = AppState::with_three_dir(session, scene_glb, three_dir);
    let runtime = tokio::runtime::Runtime::new().context("starting the async runtime")?;
    runtime.block_on(async {
        // Before the address is announced, so that a signal sent once it is cannot kill the
        // process by the default action.
        let shutdown = relight_server::shutdown_signal();
        let listener = tokio::net::TcpListener::from_std(listener)
            .with_context(|| format!("listening on {addr}"))?;
        tracing::info!(
            target: "relight",
            "serving on http://{}",
            listener.local_addr().unwrap_or(addr)
        );
        if args.http.token.is_some() {
            tracing::info!(target: "relight", "changes need the bearer token; reads are open");
        }
        relight_server::serve_with(listener, app, args.http.clone(), shutdown)
            .await
            .context("serving")
    })
}

/// Says where the state came from: the saved file, or the scene (none saved, or a reset).
fn log_restored(path: &Path, restored: Option<&Restored>, reset: bool) {
    let path = path.display();
    match restored {
        Some(_) if reset => {
            tracing::info!(target: "relight", "--reset-state: the state saved in {path} was discarded")
        }
        Some(restored) => {
            tracing::info!(
                target: "relight",
                "resumed the state saved in {path} at version {}",
                restored.version
            );
            if restored.other_bake {
                tracing::warn!(
                    target: "relight",
                    "{path} was saved for another bake of this scene: its lights and objects were kept by name"
                );
            }
            if !restored.dropped.is_empty() {
                tracing::warn!(
                    target: "relight",
                    "{path} names what this bake cannot change, ignored: {}",
                    restored.dropped.join(", ")
                );
            }
        }
        None => {
            tracing::info!(target: "relight", "no saved state: starting from the scene's; saving to {path}")
        }
    }
}

/// Loads, reuses or bakes the bake of `source`, showing a progress bar only if it bakes, and
/// logs which it did.
fn obtain(
    source: &BakeSource,
    scene_args: &SceneArgs,
    bake_args: &BakeArgs,
) -> Result<(Bake, Geometry)> {
    match source {
        BakeSource::Bake(dir) => {
            let (baked, _) =
                store::load(dir).with_context(|| format!("loading the bake {}", dir.display()))?;
            tracing::info!(target: "relight", "loaded {}", dir.display());
            Ok((baked, Geometry::Recorded(dir.clone())))
        }
        BakeSource::Scene { scene, bake_dir } => {
            // Hidden until a bake starts (a reused bake shows nothing); its size unknown here.
            let bar = progress::BakeProgress::new(Vec::new(), true);
            let obtained = reuse::bake_or_reuse(
                scene,
                bake_dir,
                &scene_args.overrides(),
                &bake_args.options(),
                &|n| bar.inc(n),
            )?;
            bar.finish();
            match obtained.provenance {
                reuse::Provenance::Reused => tracing::info!(
                target: "relight",
                        "reused the current bake of {} in {}",
                        scene.display(),
                        bake_dir.display()
                    ),
                reuse::Provenance::Baked { seconds } => tracing::info!(
                target: "relight",
                        "baked {} into {} in {seconds:.1} s",
                        scene.display(),
                        bake_dir.display()
                    ),
            }
            // A reused bake is current for this scene's content, but may record another path
            // to it; the geometry is then taken from the recorded file, as the bake says.
            let geometry = if obtained.manifest.scene.path == scene.display().to_string() {
                Geometry::Loaded(Box::new(obtained.scene))
            } else {
                Geometry::Recorded(bake_dir.clone())
            };
            Ok((obtained.bake, geometry))
        }
    }
}

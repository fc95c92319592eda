//! The `relight` command line: a thin layer over the library.

use std::path::{Path, PathBuf};

use anyhow::{bail, Context, Result};
use clap::{Args, Parser, Subcommand};
use indicatif::{ProgressBar, ProgressStyle};

use relight::bake::{Bake, BakeOptions};
use relight::cache::{Model, TileIndex};
use relight::scene::{load_scene, SceneOverrides, UvLayout};
use relight::state::{apply_sets, LightingState};
use relight::{bake, compose, encode, store};

mod cli;

#[derive(Parser)]
#[command(
    name = "relight",
    version,
    about = "Bake glTF light maps once, relight them live"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Bake a glTF scene into condition-keyed light terms (a .bake directory).
    Bake {
        scene: PathBuf,
        #[arg(short, long)]
        output: PathBuf,
        #[command(flatten)]
        scene_args: SceneArgs,
        #[command(flatten)]
        bake_args: BakeArgs,
    },
    /// Compose the light map of one state from a bake.
    Compose {
        bake: PathBuf,
        /// exact (condition-keyed terms) or paper (Öztürk & Akyüz 2017)
        #[arg(long, default_value = "exact")]
        model: Model,
        #[command(flatten)]
        state_output: StateOutput,
    },
    /// Bake one state from scratch (the reference), without terms.
    Rebake {
        scene: PathBuf,
        #[command(flatten)]
        scene_args: SceneArgs,
        #[command(flatten)]
        bake_args: BakeArgs,
        #[command(flatten)]
        state_output: StateOutput,
    },
    /// Write the poster's B, C_l and S_{m→l} as layers of one EXR.
    Export {
        bake: PathBuf,
        #[arg(short, long)]
        output: PathBuf,
    },
    /// Show a bake's lights, objects, terms and memory.
    Inspect { bake: PathBuf },
    /// Serve a bake over HTTP, recompositing only the tiles each change touches.
    ///
    /// SCENE_OR_BAKE is a .bake directory (loaded as is) or a scene file (baked into
    /// --bake-dir, reused while the scene file, overrides and options are unchanged).
    /// Without it: scenes/cornell.gltf, cached in out/cornell.bake.
    Serve {
        scene_or_bake: Option<PathBuf>,
        #[arg(long, default_value = "127.0.0.1:8080")]
        addr: std::net::SocketAddr,
        /// exact (condition-keyed terms) or paper (Öztürk & Akyüz 2017)
        #[arg(long, default_value = "exact")]
        model: Model,
        /// PNG exposure multiplier (default: the median lit texel of the initial state maps to 0.5).
        #[arg(long)]
        exposure: Option<f32>,
        /// Where a scene's bake is cached (default: out/<scene>.bake).
        #[arg(long)]
        bake_dir: Option<PathBuf>,
        #[command(flatten)]
        scene_args: SceneArgs,
        #[command(flatten)]
        bake_args: BakeArgs,
    },
    /// Measure speed against accuracy: bake sweeps, ways to reach a state, pruning, where the
    /// poster's model fails; writes report.md, charts (PNG, SVG), heat maps, CSV and JSON.
    ///
    /// --atlas-size defaults to 256 here (64 with --quick), not to the scene's own size.
    Eval {
        scene: PathBuf,
        #[arg(short, long)]
        output: PathBuf,
        /// Random states to reach (default 24; 4 with --quick).
        #[arg(long)]
        states: Option<usize>,
        /// Tiny sizes and sample counts (for tests; the figures mean little).
        #[arg(long)]
        quick: bool,
        #[command(flatten)]
        scene_args: SceneArgs,
    },
}

#[derive(Args, Clone)]
struct SceneArgs {
    /// Exactly these mesh nodes are toggleable (replaces the file's marks; empty for none).
    #[arg(long, value_delimiter = ',', num_args = 0..)]
    toggleable: Option<Vec<String>>,
    /// Exactly these lights are static (replaces the file's marks; empty for none).
    #[arg(long = "static", value_delimiter = ',', num_args = 0..)]
    static_lights: Option<Vec<String>>,
    /// Atlas side in texels (default: the scene's relight_atlas_size, else 512).
    #[arg(long)]
    atlas_size: Option<u32>,
    /// Tile side in texels (default: the scene's relight_tile_size, else 32).
    #[arg(long)]
    tile_size: Option<u32>,
    /// atlas (TEXCOORD_1 is one shared atlas) or per_mesh (one UV square per mesh, packed).
    #[arg(long)]
    uv_layout: Option<UvLayout>,
}

impl SceneArgs {
    fn overrides(&self) -> SceneOverrides {
        let clean = |list: &Option<Vec<String>>| {
            list.as_ref()
                .map(|names| names.iter().filter(|n| !n.is_empty()).cloned().collect())
        };
        SceneOverrides {
            toggleable: clean(&self.toggleable),
            static_lights: clean(&self.static_lights),
            atlas_size: self.atlas_size,
            tile_size: self.tile_size,
            uv_layout: self.uv_layout,
        }
    }
}

#[derive(Args, Clone)]
struct BakeArgs {
    /// Sub-texel samples per side (n² per texel).
    #[arg(long, default_value_t = BakeOptions::default().subsamples)]
    subsamples: u32,
    /// Samples per sub-texel sample of every area light.
    #[arg(long, default_value_t = BakeOptions::default().area_samples)]
    area_samples: u32,
    /// Samples of a directional light with an angular radius.
    #[arg(long, default_value_t = BakeOptions::default().directional_samples)]
    directional_samples: u32,
    #[arg(long, default_value_t = BakeOptions::default().seed)]
    seed: u32,
    /// Texels of dilation into chart gutters.
    #[arg(long, default_value_t = BakeOptions::default().dilation)]
    dilation: u32,
    /// Drop term tiles whose peak is at most this fraction of their light's peak (0 keeps all).
    #[arg(long, default_value_t = 0.0)]
    prune: f32,
    /// Diffuse bounces of indirect light (0: direct light only).
    #[arg(long, default_value_t = BakeOptions::default().bounces)]
    bounces: u32,
    /// Bounce rays per indirect cell.
    #[arg(long, default_value_t = BakeOptions::default().indirect_samples)]
    indirect_samples: u32,
    /// Side, in texels, of the atlas blocks indirect cells are cut from.
    #[arg(long, default_value_t = BakeOptions::default().indirect_cell)]
    indirect_cell: u32,
}

impl BakeArgs {
    fn options(&self) -> BakeOptions {
        BakeOptions {
            subsamples: self.subsamples,
            area_samples: self.area_samples,
            directional_samples: self.directional_samples,
            seed: self.seed,
            dilation: self.dilation,
            prune_threshold: self.prune,
            bounces: self.bounces,
            indirect_samples: self.indirect_samples,
            indirect_cell: self.indirect_cell,
            ..BakeOptions::default()
        }
    }
}

/// A state to produce and where to write its light map.
#[derive(Args, Clone)]
struct StateOutput {
    /// NAME.FIELD=VALUE: lamp.on=false, box_a.visible=false, ceiling.intensity=2,1.5,1
    #[arg(long = "set")]
    sets: Vec<String>,
    /// .exr (linear) or .png (tone-mapped)
    #[arg(short, long)]
    output: PathBuf,
    #[command(flatten)]
    output_args: OutputArgs,
}

#[derive(Args, Clone)]
struct OutputArgs {
    /// EXR as f16 (values above 65504 clamp to it).
    #[arg(long)]
    half: bool,
    /// PNG exposure multiplier (default: the median lit texel maps to 0.5).
    #[arg(long)]
    exposure: Option<f32>,
}

fn main() {
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env().unwrap_or_else(|_| "info".into()),
        )
        .with_writer(std::io::stderr)
        .init();
    if let Err(error) = run(Cli::parse()) {
        eprintln!("error: {error:#}");
        std::process::exit(1);
    }
}

fn run(cli: Cli) -> Result<()> {
    match cli.command {
        Command::Bake {
            scene,
            output,
            scene_args,
            bake_args,
        } => run_bake(&scene, &output, &scene_args, &bake_args),
        Command::Compose {
            bake,
            model,
            state_output,
        } => run_compose(&bake, model, &state_output),
        Command::Rebake {
            scene,
            scene_args,
            bake_args,
            state_output,
        } => {
            let overrides = scene_args.overrides();
            let options = bake_args.options();
            options.validate().map_err(anyhow::Error::msg)?;
            let scene_data = load_scene(&scene, &overrides)?;
            let initial = LightingState::initial(scene_data.lights.len(), scene_data.objects.len());
            let state = apply_sets(&scene_data, &initial, &state_output.sets)?;
            let started = std::time::Instant::now();
            let map = bake::rebake(&scene_data, &options, &state);
            eprintln!(
                "rebaked {}×{} in {:.2} s",
                map.width,
                map.height,
                started.elapsed().as_secs_f64()
            );
            write_output(&map, &state_output)
        }
        Command::Export { bake, output } => {
            let (baked, _) = store::load(&bake)?;
            let layers = store::export::export_poster_exr(&baked, &output)?;
            eprintln!(
                "wrote {layers} layers (B, C(light), S(object->light)) to {}",
                output.display()
            );
            Ok(())
        }
        Command::Inspect { bake } => {
            let (baked, manifest) = store::load(&bake)?;
            print!("{}", inspect_text(&baked, &manifest));
            Ok(())
        }
        Command::Serve {
            scene_or_bake,
            addr,
            model,
            exposure,
            bake_dir,
            scene_args,
            bake_args,
        } => run_serve(
            scene_or_bake.as_deref(),
            addr,
            model,
            exposure,
            bake_dir,
            &scene_args,
            &bake_args,
        ),
        Command::Eval {
            scene,
            output,
            states,
            quick,
            scene_args,
        } => run_eval(&scene, &output, states, quick, &scene_args),
    }
}

fn run_serve(
    scene_or_bake: Option<&Path>,
    addr: std::net::SocketAddr,
    model: Model,
    exposure: Option<f32>,
    bake_dir: Option<PathBuf>,
    scene_args: &SceneArgs,
    bake_args: &BakeArgs,
) -> Result<()> {
    use cli::source::{BakeSource, DEFAULT_CACHE_DIR};
    use relight::server::preview::SceneGlb;
    use relight::store::reuse::{bake_or_reuse, Provenance};
    if let Some(e) = exposure.filter(|e| !(e.is_finite() && *e > 0.0)) {
        bail!("--exposure {e} must be a positive number");
    }
    let mut source = BakeSource::from_argument(scene_or_bake, Path::new(DEFAULT_CACHE_DIR));
    if let (
        BakeSource::Scene {
            bake_dir: cached, ..
        },
        Some(chosen),
    ) = (&mut source, bake_dir)
    {
        *cached = chosen;
    }
    let started = std::time::Instant::now();
    let bar = ProgressBar::hidden();
    bar.set_style(
        ProgressStyle::with_template("baking {bar:40} {pos}/{len} tiles  {elapsed} (eta {eta})")
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    let progress = |n| {
        if bar.is_hidden() {
            bar.set_draw_target(indicatif::ProgressDrawTarget::stderr());
        }
        bar.inc(n)
    };
    // The scene is parsed once: for a scene source, the preview geometry is built from the
    // scene just baked or found current (unless the reused bake records another scene path,
    // when the recorded file is what the light map belongs to).
    let (baked, what, scene_glb): (Bake, String, Box<dyn FnOnce() -> SceneGlb>) = match &source {
        BakeSource::Bake(dir) => {
            let (baked, _) =
                store::load(dir).with_context(|| format!("loading the bake {}", dir.display()))?;
            let dir = dir.clone();
            (
                baked,
                format!("loaded {}", dir.display()),
                Box::new(move || SceneGlb::for_bake_dir(&dir)),
            )
        }
        BakeSource::Scene { scene, bake_dir } => {
            let obtained = bake_or_reuse(
                scene,
                bake_dir,
                &scene_args.overrides(),
                &bake_args.options(),
                &progress,
            )?;
            let what = match obtained.provenance {
                Provenance::Reused => format!(
                    "reused the current bake of {} in {}",
                    scene.display(),
                    bake_dir.display()
                ),
                Provenance::Baked { seconds } => format!(
                    "baked {} into {} in {seconds:.1} s",
                    scene.display(),
                    bake_dir.display()
                ),
            };
            let recorded_here = obtained.manifest.scene.path == scene.display().to_string();
            let (loaded, bake_dir) = (obtained.scene, bake_dir.clone());
            let glb: Box<dyn FnOnce() -> SceneGlb> = if recorded_here {
                Box::new(move || SceneGlb::for_scene(&loaded))
            } else {
                Box::new(move || SceneGlb::for_bake_dir(&bake_dir))
            };
            (obtained.bake, what, glb)
        }
    };
    bar.finish_and_clear();
    tracing::info!("{what}");
    let (width, height, tiles, terms) = (
        baked.atlas.width,
        baked.atlas.height,
        baked.atlas.tile_count(),
        baked.terms.len(),
    );
    let session = relight::live::Session::new(baked, model, exposure)
        .context("composing the initial light map")?;
    tracing::info!(
        "{width}×{height} atlas, {tiles} tiles, {terms} terms, model {}, PNG exposure {:.4}; ready in {:.2} s",
        model.name(),
        session.default_exposure(),
        started.elapsed().as_secs_f64()
    );
    let scene_glb = scene_glb();
    if let SceneGlb::Unavailable(reason) = &scene_glb {
        tracing::warn!("the preview page will show the atlas only: {reason}");
    }
    let app = relight::server::AppState::with_scene_glb(session, scene_glb);
    let runtime = tokio::runtime::Runtime::new().context("starting the async runtime")?;
    runtime.block_on(async {
        let listener = tokio::net::TcpListener::bind(addr)
            .await
            .with_context(|| format!("listening on {addr}"))?;
        tracing::info!(
            "serving on http://{}",
            listener.local_addr().unwrap_or(addr)
        );
        relight::server::serve(listener, app, relight::server::ctrl_c())
            .await
            .context("serving")
    })
}

fn run_eval(
    scene: &Path,
    output: &Path,
    states: Option<usize>,
    quick: bool,
    scene_args: &SceneArgs,
) -> Result<()> {
    if states == Some(0) {
        bail!("--states must be at least 1");
    }
    let options = relight::eval::EvalOptions {
        overrides: scene_args.overrides(),
        states,
        quick,
    };
    let bar = ProgressBar::new(0);
    bar.set_style(
        ProgressStyle::with_template("eval {bar:30} {pos}/{len} {elapsed_precise} {wide_msg}")
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    let started = std::time::Instant::now();
    let progress = |done: u64, total: u64, what: &str| {
        bar.set_length(total);
        bar.set_position(done);
        bar.set_message(what.to_string());
    };
    let results = relight::eval::run(scene, output, &options, &progress)
        .with_context(|| format!("evaluating {}", scene.display()))?;
    bar.finish_and_clear();
    let h = &results.headline;
    eprintln!(
        "evaluated {} in {:.0} s; wrote {} files to {}",
        scene.display(),
        started.elapsed().as_secs_f64(),
        results.files.len(),
        output.display()
    );
    println!(
        "exact model vs rebake (same samples), worst relative error: {:.3e}",
        h.exact_worst_relative_same_samples
    );
    println!(
        "poster's model vs rebake (same samples): worst relative {:.3}, mean relative {:.4}",
        h.paper_worst_relative_same_samples, h.paper_mean_relative_same_samples
    );
    println!(
        "dirty-tile / whole-atlas recomposite time: {:.3} (median per state)",
        h.dirty_over_whole.median
    );
    for (samples, ratio) in &h.dirty_over_rebake {
        println!(
            "dirty-tile recomposite / rebake at {samples} area samples: {:.2e}",
            ratio.median
        );
    }
    println!("pruning bounds hold: {}", h.prune_bounds_hold);
    println!("report: {}", output.join("report.md").display());
    Ok(())
}

fn run_bake(
    scene: &Path,
    output: &Path,
    scene_args: &SceneArgs,
    bake_args: &BakeArgs,
) -> Result<()> {
    let overrides = scene_args.overrides();
    let options = bake_args.options();
    let loaded = load_scene(scene, &overrides)?;
    let bar = ProgressBar::new(loaded.atlas.tile_count() as u64);
    bar.set_style(
        ProgressStyle::with_template("baking {bar:40} {pos}/{len} tiles  {elapsed} (eta {eta})")
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    let (baked, manifest, seconds) =
        store::reuse::bake_into(scene, &loaded, &overrides, &options, output, &|n| {
            bar.inc(n)
        })?;
    drop(loaded);
    bar.finish_and_clear();
    let report = &baked.report;
    println!("baked {} → {}", scene.display(), output.display());
    println!(
        "  atlas {}×{} in {}×{} tiles; {} texels covered, {} dilated",
        baked.atlas.width,
        baked.atlas.height,
        baked.atlas.tiles_x(),
        baked.atlas.tiles_y(),
        report.covered_texels,
        report.dilated_texels
    );
    println!(
        "  {} shadow rays in {seconds:.2} s ({:.2} M rays/s, {:.0} texels/s)",
        report.shadow_rays,
        report.shadow_rays as f64 / seconds / 1e6,
        (report.covered_texels + report.dilated_texels) as f64 / seconds
    );
    println!(
        "  {} lights, {} toggleable objects, {} terms in {} tile blocks, base map on {} tiles, {:.1} MiB",
        baked.lights.len(),
        baked.objects.len(),
        baked.terms.len(),
        baked.terms.iter().map(|t| t.blocks.len()).sum::<usize>(),
        baked.base.len(),
        manifest.files.iter().map(|f| f.bytes).sum::<u64>() as f64 / (1024.0 * 1024.0)
    );
    println!("  light-map layout: {}", report.uv_layout);
    for light in baked.lights.iter().filter(|l| l.in_base) {
        println!(
            "  static light '{}' is folded into the base map",
            light.name
        );
    }
    for (mesh, slots) in &report.overlapping_charts {
        println!("  warning: mesh '{mesh}' has overlapping light-map charts ({slots} sub-texel samples covered twice)");
    }
    if report.shared_slots > 0 {
        println!(
            "  warning: {} sub-texel samples are claimed by charts of two meshes",
            report.shared_slots
        );
    }
    if report.degenerate_triangles > 0 || report.zero_uv_area_triangles > 0 {
        println!(
            "  note: {} degenerate triangles and {} triangles with zero light-map UV area were skipped",
            report.degenerate_triangles, report.zero_uv_area_triangles
        );
    }
    for note in &report.notes {
        println!("  note: {note}");
    }
    Ok(())
}

fn run_compose(bake_dir: &Path, model: Model, state_output: &StateOutput) -> Result<()> {
    let (baked, _) = store::load(bake_dir)?;
    let initial = LightingState::initial(baked.lights.len(), baked.objects.len());
    let state = apply_sets(&baked, &initial, &state_output.sets)?;
    let map = compose::compose_state(&baked, &TileIndex::new(&baked), &state, model);
    write_output(&map, state_output)
}

fn write_output(map: &relight::lightmap::LightMap, state_output: &StateOutput) -> Result<()> {
    let (output, args) = (&state_output.output, &state_output.output_args);
    let exposure = match args.exposure {
        Some(e) if e.is_finite() && e > 0.0 => e,
        Some(e) => bail!("--exposure {e} must be a positive number"),
        None => encode::auto_exposure(&map.rgba),
    };
    encode::write_lightmap(map, output, args.half, exposure)
        .with_context(|| format!("writing {}", output.display()))?;
    eprintln!("wrote {}", output.display());
    Ok(())
}

fn inspect_text(baked: &Bake, manifest: &store::Manifest) -> String {
    use std::fmt::Write;
    let mut text = String::new();
    let block_bytes = baked.block_len() as u64 * 4;
    let _ = writeln!(
        text,
        "bake of {} (scene hash {})",
        manifest.scene.path, manifest.scene.hash
    );
    let _ = writeln!(
        text,
        "atlas {}×{}, tiles {}² ({} tiles)",
        baked.atlas.width,
        baked.atlas.height,
        baked.atlas.tile_size,
        baked.atlas.tile_count()
    );
    let _ = writeln!(
        text,
        "options {}",
        serde_json::to_string(&baked.options).unwrap_or_default()
    );
    let _ = writeln!(text, "lights:");
    for (i, light) in baked.lights.iter().enumerate() {
        let terms: Vec<_> = baked.terms.iter().filter(|t| t.light == i as u32).collect();
        let blocks: usize = terms.iter().map(|t| t.blocks.len()).sum();
        let state = if light.in_base {
            "static, in base map"
        } else if light.is_static {
            "static, shadowed by toggleables"
        } else {
            "modifiable"
        };
        let _ = writeln!(
            text,
            "  {:<20} {:<12} {:<32} {:>5} terms {:>7} blocks {:>9.2} MiB",
            light.name,
            light.kind,
            state,
            terms.len(),
            blocks,
            (blocks as u64 * block_bytes) as f64 / 1048576.0
        );
    }
    let _ = writeln!(text, "objects:");
    for (i, object) in baked.objects.iter().enumerate() {
        let terms = baked
            .terms
            .iter()
            .filter(|t| t.condition.mentions(i as u32))
            .count();
        let _ = writeln!(
            text,
            "  {:<20} {} meshes, named by {terms} terms",
            object.name,
            object.meshes.len()
        );
    }
    let _ = writeln!(text, "memory by term kind:");
    let mut kinds: std::collections::BTreeMap<String, (usize, usize)> = Default::default();
    for term in &baked.terms {
        let kind = match term.condition.absent.len() {
            0 if term.condition.present.is_empty() => "unshadowed by toggleables".to_string(),
            0 => "emitted by a toggleable".to_string(),
            1 => "behind 1 toggleable".to_string(),
            n => format!("behind {n} toggleables"),
        };
        let entry = kinds.entry(kind).or_default();
        entry.0 += 1;
        entry.1 += term.blocks.len();
    }
    kinds.insert("base map".into(), (1, baked.base.len()));
    for (kind, (terms, blocks)) in kinds {
        let _ = writeln!(
            text,
            "  {kind:<28} {terms:>6} terms {blocks:>8} blocks {:>9.2} MiB",
            (blocks as u64 * block_bytes) as f64 / 1048576.0
        );
    }
    if baked.options.prune_threshold > 0.0 {
        let _ = writeln!(
            text,
            "pruning: threshold {} of each light's peak dropped {} blocks; any texel of any state is off by at most {:.4} lux × the largest intensity multiplier",
            baked.options.prune_threshold, baked.report.pruned_blocks, baked.report.pruned_error_bound
        );
    } else {
        let _ = writeln!(
            text,
            "pruning: none (every term block kept; compose is exact)"
        );
    }
    let total: u64 = manifest.files.iter().map(|f| f.bytes).sum();
    let _ = writeln!(
        text,
        "on disk: {:.2} MiB in {} files",
        total as f64 / 1048576.0,
        manifest.files.len()
    );
    text
}

//! The `relight` command line: the clap types and one module per command, over the library.
//!
//! `args` holds the argument groups commands share, `progress` the progress bars, `cpu_time`
//! the process's CPU seconds for the bake summary, `source`
//! where `serve` gets its bake (and the default scene and cache paths). Each command loads
//! its scene or bake once and threads it through.

mod args;
mod bake;
mod compare;
mod compose;
mod cpu_time;
mod eval;
mod export;
mod inspect;
mod progress;
mod rebake;
mod serve;
mod shard;
mod source;
mod unwrap;

use std::path::PathBuf;

use anyhow::Result;
use clap::{Parser, Subcommand};

use relight_core::cache::Model;

use args::{BakeArgs, HttpArgs, SceneArgs, StateOutput};

#[derive(Parser)]
#[command(
    name = "relight",
    version,
    about = "Bake glTF light maps once, relight them live"
)]
pub struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Bake a glTF scene into condition-keyed light terms (a .bake directory).
    ///
    /// With --shard I/N, trace one shard of one stage into OUTPUT, a directory of shard
    /// files (`direct-I-of-N.shard`, `bounce-I-of-N.shard`) that `relight merge` joins into
    /// the bake one machine makes. Stage `direct` first, for every I; then, with bounces,
    /// stage `layout` once (any I/N: it lays the cells out from every direct shard in OUTPUT
    /// into OUTPUT/cells.layout) and stage `bounce` for every I (with the cells of
    /// cells.layout; without it, each lays them out itself). deploy/ runs them on Slurm or
    /// Kubernetes.
    Bake {
        scene: PathBuf,
        #[arg(short, long)]
        output: PathBuf,
        /// Trace only shard I of N (0 ≤ I < N) of --stage.
        #[arg(long, value_name = "I/N")]
        shard: Option<relight_core::bake::shard::ShardSpec>,
        /// The stage --shard traces: direct (tiles), layout (bounced light's cells, laid out
        /// once for every bounce shard) or bounce (the cells' bounce rays).
        #[arg(long, default_value = "direct", requires = "shard")]
        stage: shard::ShardStage,
        #[command(flatten)]
        scene_args: SceneArgs,
        #[command(flatten)]
        bake_args: BakeArgs,
    },
    /// Join shard files (`relight bake --shard`) into one bake, byte-identical to the bake one
    /// machine makes; refuses an incomplete, doubled or mixed set. The scene is read again
    /// from the path the shards recorded.
    Merge {
        /// Directories holding the shard files (and the layout file, cells.layout, if stage
        /// layout ran: the cells are then taken from it).
        #[arg(required = true)]
        shard_dirs: Vec<PathBuf>,
        #[arg(short, long)]
        output: PathBuf,
    },
    /// Compose the light map of one state from a bake.
    Compose {
        bake: PathBuf,
        /// exact (condition-keyed terms) or paper (Öztürk & Akyüz 2017)
        #[arg(long, default_value = "exact")]
        model: Model,
        /// Write only this page of a bake of several pages (default: every page, stacked).
        #[arg(long)]
        page: Option<u32>,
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
    /// Print a light map's relative RMSE and ratio of means against a reference (both EXR,
    /// the same size), luminance over the reference's chart interiors: eval's measure
    /// against Cycles, for bakes made by hand.
    Compare {
        candidate: PathBuf,
        reference: PathBuf,
        /// The reference is a Cycles bake of the oracle (E/π in Blender watts, 683 lm/W):
        /// its texels are multiplied by 683·π to lux. Without it both are relight's (lux).
        #[arg(long)]
        cycles: bool,
        /// The candidate is a Cycles bake too (its texels multiplied by 683·π to lux):
        /// Cycles at fewer samples against Cycles converged.
        #[arg(long)]
        cycles_candidate: bool,
        /// Compare where this EXR's A is 1 (a Cycles bake of the same atlas: its coverage)
        /// instead of where the reference's is.
        #[arg(long, value_name = "EXR")]
        mask: Option<PathBuf>,
        /// A second reference of the same scene, baked with another seed: also print the
        /// candidate's error against the truth with the references' own noise taken out,
        /// √(mean (o − r₁)(o − r₂)) / mean r̄, and that noise (charts where REFERENCE's A is 1).
        #[arg(long, value_name = "EXR", conflicts_with = "mask")]
        second_reference: Option<PathBuf>,
    },
    /// Serve a bake over HTTP, recompositing only the tiles each change touches.
    ///
    /// SCENE_OR_BAKE is a .bake directory (loaded as is) or a scene file (baked into
    /// --bake-dir, reused while the scene file, overrides and options are unchanged).
    /// Without it: scenes/cornell.gltf, cached in out/cornell.bake.
    Serve {
        scene_or_bake: Option<PathBuf>,
        /// HOST:PORT to listen on; HOST may be a name (localhost:8090), resolved at start.
        #[arg(long, default_value = "127.0.0.1:8080", value_parser = args::socket_address)]
        addr: std::net::SocketAddr,
        /// exact (condition-keyed terms) or paper (Öztürk & Akyüz 2017)
        #[arg(long, default_value = "exact")]
        model: Model,
        /// PNG exposure multiplier (default: the median lit texel of the initial state maps to 0.5).
        #[arg(long)]
        exposure: Option<f32>,
        /// A served tile PNG stays within this many 8-bit steps of the exact state's
        /// encoding, and is re-sent only when a texel would leave that band (0: every PNG is
        /// byte-identical to a fresh encode of the state). EXR is always exact.
        #[arg(long, default_value_t = relight_core::live::DEFAULT_PNG_TOLERANCE)]
        png_tolerance: u8,
        /// Where a scene's bake is cached (default: out/<scene>.bake).
        #[arg(long)]
        bake_dir: Option<PathBuf>,
        /// Where the lights and objects are saved after every change and resumed from at
        /// start (default: NAME.state.json beside the bake directory NAME).
        #[arg(long)]
        state_file: Option<PathBuf>,
        /// Start from the scene's own lights and objects, discarding the saved state (the
        /// version keeps counting).
        #[arg(long)]
        reset_state: bool,
        /// The `three` npm package the three.js example page (/examples/three/) loads
        /// (default: web/three/node_modules/three of the source tree relight was built from;
        /// `npm ci --prefix web/three` installs it).
        #[arg(long)]
        three_dir: Option<PathBuf>,
        #[command(flatten)]
        scene_args: SceneArgs,
        #[command(flatten)]
        bake_args: BakeArgs,
        #[command(flatten)]
        http_args: HttpArgs,
    },
    /// Write the scene back with generated light-map UVs (TEXCOORD_1), everything else kept.
    ///
    /// OUTPUT ends in .glb (binary glTF) or .gltf (the buffer embedded as a data URI). The
    /// UVs are those `bake` with the same scene options would use; the scene's extras record
    /// the atlas size and `relight_uv_layout: "atlas"`, so a later bake of OUTPUT lays it out
    /// the same. A mesh used by several nodes is copied per node (each has its own charts).
    Unwrap {
        scene: PathBuf,
        #[arg(short, long)]
        output: PathBuf,
        #[command(flatten)]
        scene_args: SceneArgs,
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
        /// Diffuse bounces of the service's bake (the bounce sweep runs regardless).
        #[arg(long)]
        bounces: Option<u32>,
        #[command(flatten)]
        cycles: eval::CyclesArgs,
        #[command(flatten)]
        scene_args: SceneArgs,
    },
}

/// Runs the command `cli` names.
pub fn run(cli: Cli) -> Result<()> {
    match cli.command {
        Command::Bake {
            scene,
            output,
            shard: None,
            scene_args,
            bake_args,
            ..
        } => bake::run(&scene, &output, &scene_args, &bake_args),
        Command::Bake {
            scene,
            output,
            shard: Some(spec),
            stage,
            scene_args,
            bake_args,
        } => shard::run_stage(&scene, &output, &scene_args, &bake_args, spec, stage),
        Command::Merge { shard_dirs, output } => shard::run_merge(&shard_dirs, &output),
        Command::Compose {
            bake,
            model,
            page,
            state_output,
        } => compose::run(&bake, model, page, &state_output),
        Command::Rebake {
            scene,
            scene_args,
            bake_args,
            state_output,
        } => rebake::run(&scene, &scene_args, &bake_args, &state_output),
        Command::Export { bake, output } => export::run(&bake, &output),
        Command::Inspect { bake } => inspect::run(&bake),
        Command::Compare {
            candidate,
            reference,
            cycles,
            cycles_candidate,
            mask,
            second_reference,
        } => {
            let units = compare::Units {
                candidate_is_cycles: cycles_candidate,
                references_are_cycles: cycles,
            };
            let second = second_reference.as_deref();
            compare::run(&candidate, &reference, units, mask.as_deref(), second)
        }
        Command::Serve {
            scene_or_bake,
            addr,
            model,
            exposure,
            png_tolerance,
            bake_dir,
            state_file,
            reset_state,
            three_dir,
            scene_args,
            bake_args,
            http_args,
        } => serve::run(&serve::Serve {
            http: http_args.config(addr)?,
            scene_or_bake,
            addr,
            model,
            exposure,
            png_tolerance,
            bake_dir,
            state_file,
            reset_state,
            three_dir,
            scene_args,
            bake_args,
        }),
        Command::Unwrap {
            scene,
            output,
            scene_args,
        } => unwrap::run(&scene, &output, &scene_args),
        Command::Eval {
            scene,
            output,
            states,
            quick,
            bounces,
            cycles,
            scene_args,
        } => eval::run(
            &scene,
            &output,
            states,
            quick,
            bounces,
            &cycles,
            &scene_args,
        ),
    }
}

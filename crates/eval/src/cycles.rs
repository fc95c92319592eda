//! Blender Cycles as a second baker in `relight eval` (`--cycles-python PATH`, opt-in): the
//! bake-quality chart gains Cycles' own time-against-error curve beside relight's, both
//! measured against one converged Cycles reference, so "relight is N× faster at equal error"
//! is a measurement, not a claim.
//!
//! The oracle's scripts (`cycles_bake.py`, `atlas_vs_meshes.py`; `../shared/oracle` unless
//! `--oracle DIR`) run under the given python with `bpy`. They are not part of relight and not
//! copied into it: this module only starts them and reads what they print.
//!
//! Two layouts (`CyclesLayout`):
//!
//! - **atlas** (the default: equal footprint). The scene is written back with relight's own
//!   atlas UVs as TEXCOORD_1 (`scene::rewrite`, as `relight unwrap` does) and Cycles bakes
//!   that atlas in one image (`cycles_bake.py --out`) at the atlas size. Every baker's texel
//!   is then the same patch of surface. Cycles jitters its samples over the central half of
//!   each texel (Blender's bake differentials carry a factor ½), so `eval::run` bakes relight
//!   with `CYCLES_TEXEL_FOOTPRINT` too: both estimate the same mean, compared texel by texel
//!   with no resampling (`compare_atlases`).
//! - **per-mesh** (issue 13's own set-up). `cycles_bake.py --per-mesh`, `resolution`² per
//!   mesh over its TEXCOORD_1; relight's atlases are compared by the oracle's
//!   `atlas_vs_meshes.py` (bilinear resampling onto the reference's texels), so relight's
//!   texels and Cycles' cover different patches: its error floors near 1 % at shadow edges
//!   whatever its samples, a difference of footprint, not of accuracy.
//!
//! In both, the reference has `reference_samples` (1024) at the bake's bounce count
//! (`--direct-only` for 0), emitters kept as lights; Cycles' curve is the same bake with
//! another seed at each of `samples`, timed by Cycles' own bake time (import and set-up
//! excluded, as issue 13 timed it); all errors are over chart interiors (reference coverage
//! eroded by 2 texels), relative RMSE of luminance Y pooled over every mesh.
//!
//! Equal error: for each Cycles point, the time relight needs for the same error on the front
//! of its whole sweep (`pareto_front`), interpolated in log–log between its two neighbours;
//! the ratio of the two times is the speed-up (and the service's own curve beside it).

use std::path::{Path, PathBuf};
use std::process::Command;

use anyhow::{bail, ensure, Context, Result};
use serde::{Deserialize, Serialize};

use relight_core::bake::BakeOptions;
use relight_core::scene::rewrite::{self, Container};
use relight_core::scene::{load_scene_with_source, Scene, SceneOverrides};

use crate::measure::{alpha_coverage, compare_atlases, read_exr, read_same_size, Pooled, EROSION};

/// The footprint of a Blender Cycles bake's texel, as a fraction of the texel's side (see
/// `BakeOptions::texel_footprint`): Blender jitters its samples over the central half.
pub const CYCLES_TEXEL_FOOTPRINT: f32 = 0.5;

/// Lux per Cycles texel: the oracle's DIFFUSE bake stores E/π in Blender watts, 683 lm/W
/// (`cycles_bake.py`'s UNITS), so E [lx] = texel · 683 · π.
pub const LUX_PER_CYCLES_TEXEL: f64 = 683.0 * std::f64::consts::PI;

/// Which texels Cycles bakes.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum CyclesLayout {
    /// relight's own atlas, written into the scene as TEXCOORD_1: the same texels as relight.
    #[default]
    Atlas,
    /// One `resolution`² image per mesh over the file's TEXCOORD_1.
    PerMesh,
}

impl CyclesLayout {
    /// The layout's name in `--cycles-layout` and a reference's `bake.json`: `atlas` or
    /// `per-mesh`.
    pub fn name(self) -> &'static str {
        match self {
            CyclesLayout::Atlas => "atlas",
            CyclesLayout::PerMesh => "per-mesh",
        }
    }
}

impl std::str::FromStr for CyclesLayout {
    type Err = anyhow::Error;
    fn from_str(s: &str) -> Result<CyclesLayout> {
        match s {
            "atlas" => Ok(CyclesLayout::Atlas),
            "per-mesh" => Ok(CyclesLayout::PerMesh),
            _ => bail!("unknown Cycles layout {s:?} (atlas or per-mesh)"),
        }
    }
}

/// Where the oracle is and what it bakes.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CyclesOptions {
    /// A python with `bpy` 4.5, numpy and OpenEXR (the oracle's venv).
    pub python: PathBuf,
    /// The folder holding `cycles_bake.py` and `atlas_vs_meshes.py`.
    pub oracle: PathBuf,
    /// Cycles' curve: samples per texel.
    pub samples: Vec<u32>,
    /// The converged reference's samples per texel.
    pub reference_samples: u32,
    /// Which texels Cycles bakes.
    pub layout: CyclesLayout,
    /// The per-mesh layout's texels per side, per mesh (the atlas layout bakes at the atlas
    /// size).
    pub resolution: u32,
    /// A reference baked before, to use instead of baking one: a `cycles_bake.py --per-mesh`
    /// folder, or an atlas reference folder of an earlier run (`reference.exr` and its
    /// `bake.json`); its `bake.json` gives its layout, samples, resolution and bounces.
    pub reuse_reference: Option<PathBuf>,
    /// Leave out of every comparison the texels a spot lights between its inner and outer
    /// cone (`spot_penumbra_texels`), as the oracle's README advises: Blender's cone falloff
    /// is not glTF's there. Atlas layout only.
    pub inner_cones_only: bool,
}

impl CyclesOptions {
    /// The oracle's `python` and folder, with the defaults: Cycles' curve at 16, 64 and 256
    /// samples per texel, a 1024-sample reference, the atlas layout, 128² texels per mesh
    /// for the per-mesh layout, no reused reference, and every texel compared.
    pub fn new(python: PathBuf, oracle: PathBuf) -> CyclesOptions {
        CyclesOptions {
            python,
            oracle,
            samples: vec![16, 64, 256],
            reference_samples: 1024,
            layout: CyclesLayout::Atlas,
            resolution: 128,
            reuse_reference: None,
            inner_cones_only: false,
        }
    }

    /// Checks, before anything runs, that the python and both scripts exist and that a reused
    /// reference was baked for this run: its layout, `bounces` and, on the atlas layout,
    /// `atlas_size`.
    pub fn check(&self, bounces: u32, atlas_size: u32) -> Result<()> {
        ensure!(
            self.python.is_file(),
            "--cycles-python {} is not a file",
            self.python.display()
        );
        for script in ["cycles_bake.py", "atlas_vs_meshes.py"] {
            let path = self.oracle.join(script);
            ensure!(
                path.is_file(),
                "the oracle script {} does not exist (give the oracle's folder with --oracle)",
                path.display()
            );
        }
        ensure!(
            !self.samples.is_empty() && self.samples.iter().all(|&s| s > 0),
            "Cycles sample counts (--cycles-samples) must be positive"
        );
        ensure!(
            self.reference_samples > 0 && self.resolution > 0,
            "--cycles-reference-samples and --cycles-resolution must be positive"
        );
        ensure!(
            !self.inner_cones_only || self.layout == CyclesLayout::Atlas,
            "--cycles-inner-cones compares texel by texel: it needs --cycles-layout atlas"
        );
        if let Some(dir) = &self.reuse_reference {
            check_reused(dir, self.layout, bounces, atlas_size)?;
        }
        Ok(())
    }
}

/// The whole number `name` of a reference's `bake.json` (`listing`), or an error naming both.
fn listed_number(listing: &Path, meta: &serde_json::Value, name: &str) -> Result<u64> {
    meta[name]
        .as_u64()
        .with_context(|| format!("{} has no {name}", listing.display()))
}

/// A reused reference folder must have been baked for this run: its `bake.json`'s layout
/// (`mode`; the per-mesh script writes "per-mesh"), its bounces and, on the atlas layout, its
/// size. Returns the listing's path and contents.
fn check_reused(
    dir: &Path,
    layout: CyclesLayout,
    bounces: u32,
    atlas_size: u32,
) -> Result<(PathBuf, serde_json::Value)> {
    let (listing, meta) = read_listing(dir)?;
    let baked = match meta["mode"].as_str() {
        Some("atlas") => CyclesLayout::Atlas,
        _ => CyclesLayout::PerMesh,
    };
    ensure!(
        baked == layout,
        "the reference {} is a {} bake; this run compares on the {} layout (--cycles-layout)",
        dir.display(),
        baked.name(),
        layout.name()
    );
    let field = |name: &str| listed_number(&listing, &meta, name);
    let baked_bounces = field("bounces")?;
    ensure!(
        baked_bounces == u64::from(bounces),
        "the reference {} was baked with {baked_bounces} bounces, the bake here has {bounces} \
         (--bounces)",
        dir.display()
    );
    let resolution = field("res")?;
    ensure!(
        layout == CyclesLayout::PerMesh || resolution == u64::from(atlas_size),
        "the atlas reference {} is {resolution}² texels, the atlas here {atlas_size}² \
         (--atlas-size)",
        dir.display()
    );
    Ok((listing, meta))
}

/// One point of a curve: a bake's time and its error against the Cycles reference.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CurvePoint {
    /// The setting: relight's area-light samples, or Cycles' samples per texel
    /// (`pareto_front` relabels relight's points "n×n sub-texel, a area").
    pub label: String,
    /// Bake time, seconds: relight's whole term bake, or Cycles' own bake time (import and
    /// set-up excluded).
    pub seconds: f64,
    /// Relative RMSE of luminance over chart interiors, every mesh pooled.
    pub rel_rmse: f64,
    /// Σ candidate / Σ reference of luminance over the same texels (1: the means agree).
    pub ratio_of_means: f64,
}

/// relight's bake against Cycles at equal error.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct EqualError {
    /// The Cycles point's samples per texel.
    pub cycles_samples: u32,
    /// Its relative RMSE of luminance: the error relight must match.
    pub rel_rmse: f64,
    /// Its bake time, seconds.
    pub cycles_seconds: f64,
    /// On the front of relight's whole sweep (`pareto_front`: the fastest setting for each
    /// error); None where it does not reach that error.
    pub relight_seconds: Option<f64>,
    /// Cycles' time over `relight_seconds`: how many times faster relight is at that error.
    pub speed_up: Option<f64>,
    /// The two sweep settings around that error on the front ("n×n sub-texel, a area").
    pub relight_settings: Option<(String, String)>,
    /// The same on the curve of the service's own sub-texel count alone.
    pub service_seconds: Option<f64>,
    /// Cycles' time over `service_seconds`.
    pub service_speed_up: Option<f64>,
    /// Where even relight's fastest setting has less error than this Cycles point (no
    /// neighbours bracket it): that setting, and the speed-up it bounds from below
    /// (Cycles' time over its time).
    pub fastest_is_better: Option<(String, f64)>,
}

/// Everything the Cycles comparison measured.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct CyclesComparison {
    /// Which texels Cycles baked.
    pub layout: CyclesLayout,
    /// The converged reference's samples per texel (a reused reference's own).
    pub reference_samples: u32,
    /// Texels per side: per mesh, or of the whole atlas.
    pub reference_resolution: u32,
    /// Cycles' bake time of the reference, seconds (a reused one's from its `bake.json`, 0
    /// if it gives none).
    pub reference_seconds: f64,
    /// Bounces of every Cycles bake: the service's bake's (0 bakes direct light only).
    pub bounces: u32,
    /// relight's sweep, per sub-texel count: (subsamples, points labelled by area samples).
    pub relight: Vec<(u32, Vec<CurvePoint>)>,
    /// Cycles on the reference's texels.
    pub cycles: Vec<CurvePoint>,
    /// Per Cycles point, in the same order: the time relight needs for its error.
    pub equal_error: Vec<EqualError>,
    /// The atlas layout's per-chart, per-mesh and whole-scene ratios of means per colour
    /// channel of `channels_of` against the reference (`eval::chart_channels`).
    #[serde(default)]
    pub channels: Vec<super::chart_channels::ChannelRatios>,
    /// Which relight atlas `channels` measures (its sweep setting).
    #[serde(default)]
    pub channels_of: String,
    /// What was skipped and why.
    pub notes: Vec<String>,
    /// The commands that reproduce the Cycles side.
    pub commands: Vec<String>,
}

impl CyclesComparison {
    /// relight's curve at `subsamples`² sub-texel samples (empty if the sweep had none).
    pub fn relight_curve(&self, subsamples: u32) -> &[CurvePoint] {
        self.relight
            .iter()
            .find(|(n, _)| *n == subsamples)
            .map(|(_, points)| points.as_slice())
            .unwrap_or_default()
    }
}

/// A relight sweep atlas written as EXR, to compare.
pub struct RelightAtlas {
    /// Sub-texel samples per side.
    pub subsamples: u32,
    /// Area-light samples.
    pub area_samples: u32,
    /// The full term bake's time, seconds.
    pub seconds: f64,
    /// The EXR: the bake's initial state, exact model, lux.
    pub exr: PathBuf,
}

/// Runs the comparison in `work` (created): the reference, Cycles' curve, and every relight
/// atlas of `relight` compared with the reference. `options` are checked first
/// (`CyclesOptions::check`, which `eval::run` does before it writes anything). `bake` is the
/// service's bake: its bounces are baked by Cycles too, and its sub-texel count names
/// relight's curve for equal error. `overrides` are those `scene` was laid out with (the
/// atlas layout writes the scene again with them).
#[allow(clippy::too_many_arguments)]
pub fn compare(
    options: &CyclesOptions,
    scene_path: &Path,
    scene: &Scene,
    overrides: &SceneOverrides,
    bake: &BakeOptions,
    relight: &[RelightAtlas],
    work: &Path,
    step: &mut dyn FnMut(&str),
) -> Result<CyclesComparison> {
    let (bounces, service_subsamples) = (bake.bounces, bake.subsamples);
    std::fs::create_dir_all(work).with_context(|| format!("creating {}", work.display()))?;
    let layout = options.layout;
    let mut result = CyclesComparison {
        layout,
        reference_samples: options.reference_samples,
        reference_resolution: match layout {
            CyclesLayout::Atlas => scene.atlas.width,
            CyclesLayout::PerMesh => options.resolution,
        },
        bounces,
        ..CyclesComparison::default()
    };
    let mut light_args: Vec<String> = vec!["--emission".into()];
    if bounces == 0 {
        light_args.push("--direct-only".into());
    } else {
        light_args.extend(["--bounces".into(), bounces.to_string()]);
    }
    let target = |name: &str| -> Vec<String> {
        let path = match layout {
            CyclesLayout::Atlas => work.join(format!("{name}.exr")),
            CyclesLayout::PerMesh => work.join(name),
        };
        vec![
            match layout {
                CyclesLayout::Atlas => "--out",
                CyclesLayout::PerMesh => "--per-mesh",
            }
            .into(),
            path_arg(&path),
        ]
    };

    // The scene Cycles bakes: the input, or (atlas layout) the input with relight's atlas UVs.
    let cycles_scene = match layout {
        CyclesLayout::PerMesh => scene_path.to_path_buf(),
        CyclesLayout::Atlas => {
            step("Cycles: the scene with relight's atlas as TEXCOORD_1");
            ensure!(
                scene.atlas.width == scene.atlas.height,
                "the atlas layout needs a square atlas ({}×{})",
                scene.atlas.width,
                scene.atlas.height
            );
            write_atlas_scene(scene_path, scene, overrides, &work.join("scene_atlas.glb"))?
        }
    };
    let resolution = result.reference_resolution.to_string();

    step("Cycles: converged reference");
    let reference = match &options.reuse_reference {
        Some(dir) => {
            reuse_reference(dir, &mut result)?;
            dir.clone()
        }
        None => {
            let dir = work.join("reference");
            let mut args = match layout {
                CyclesLayout::Atlas => {
                    std::fs::create_dir_all(&dir)
                        .with_context(|| format!("creating {}", dir.display()))?;
                    vec!["--out".into(), path_arg(&dir.join(ATLAS_REFERENCE))]
                }
                CyclesLayout::PerMesh => vec!["--per-mesh".into(), path_arg(&dir)],
            };
            args.extend(sampling(
                &resolution,
                options.reference_samples,
                &light_args,
            ));
            let (line, output) = run_bake(options, &cycles_scene, &args)?;
            result.commands.push(line);
            result.reference_seconds = bake_seconds(&output)?;
            if layout == CyclesLayout::Atlas {
                write_atlas_listing(&dir, &result)?;
            }
            dir
        }
    };

    let mapping = work.join("mapping.json");
    if layout == CyclesLayout::PerMesh {
        let mut map = serde_json::Map::new();
        for mesh in &scene.meshes {
            map.insert(mesh.name.clone(), serde_json::json!(mesh.uv_scale_offset));
        }
        std::fs::write(&mapping, serde_json::to_vec_pretty(&map)?)
            .with_context(|| format!("writing {}", mapping.display()))?;
    }
    let excluded = options
        .inner_cones_only
        .then(|| spot_penumbra_texels(scene, bake));
    if let Some(excluded) = &excluded {
        let count = excluded.iter().filter(|&&e| e).count();
        result.notes.push(format!(
            "{count} texels lit from between a spot's inner and outer cone are left out of \
             every comparison (--cycles-inner-cones: Blender's cone falloff is not glTF's there)"
        ));
    }
    for atlas in relight {
        step(&format!(
            "Cycles reference vs relight {} area samples, {}² sub-texel",
            atlas.area_samples, atlas.subsamples
        ));
        let (rel_rmse, ratio_of_means) = match layout {
            CyclesLayout::Atlas => compare_atlases(
                &atlas.exr,
                1.0,
                &reference.join(ATLAS_REFERENCE),
                LUX_PER_CYCLES_TEXEL,
                None,
                excluded.as_deref(),
            )?,
            CyclesLayout::PerMesh => {
                resampled_onto_meshes(options, &atlas.exr, &mapping, &reference)?
            }
        };
        let point = CurvePoint {
            label: atlas.area_samples.to_string(),
            seconds: atlas.seconds,
            rel_rmse,
            ratio_of_means,
        };
        match result
            .relight
            .iter_mut()
            .find(|(n, _)| *n == atlas.subsamples)
        {
            Some((_, points)) => points.push(point),
            None => result.relight.push((atlas.subsamples, vec![point])),
        }
    }

    // Per chart and channel: the service's sub-texel curve's most converged atlas, whose
    // direct light is nearest the reference's, so what differs is bounced light.
    let converged = relight
        .iter()
        .filter(|a| a.subsamples == service_subsamples)
        .max_by_key(|a| a.area_samples);
    if let (CyclesLayout::Atlas, Some(atlas)) = (layout, converged) {
        step("Cycles reference vs relight, per chart and channel");
        let (width, height, r) = read_exr(&reference.join(ATLAS_REFERENCE))?;
        let c = read_same_size(&atlas.exr, (width, height))?;
        let mut covered = alpha_coverage(&r);
        if let Some(excluded) = &excluded {
            for (covered, &excluded) in covered.iter_mut().zip(excluded.iter()) {
                *covered &= !excluded;
            }
        }
        let compared = super::chart_channels::interior_texels(&covered, width, height, EROSION);
        let reference_lux: Vec<f32> = r
            .iter()
            .map(|&v| (v as f64 * LUX_PER_CYCLES_TEXEL) as f32)
            .collect();
        let options = BakeOptions {
            subsamples: atlas.subsamples,
            area_samples: atlas.area_samples,
            ..bake.clone()
        };
        let texels = relight_core::bake::TexelMap::build(scene, &options);
        result.channels =
            super::chart_channels::channel_ratios(scene, &texels, &c, &reference_lux, &compared);
        result.channels_of = format!(
            "{0}×{0} sub-texel, {1} area samples",
            atlas.subsamples, atlas.area_samples
        );
    }

    for &samples in &options.samples {
        step(&format!("Cycles: {samples} samples per texel"));
        let name = format!("cycles_{samples}spp");
        let mut args = target(&name);
        args.extend(sampling(&resolution, samples, &light_args));
        // Another seed than the reference's 0, so the two do not share samples.
        args.extend(["--seed".into(), "1".into()]);
        let (line, output) = run_bake(options, &cycles_scene, &args)?;
        result.commands.push(line);
        let seconds = bake_seconds(&output)?;
        let (rel_rmse, ratio_of_means) = match layout {
            CyclesLayout::Atlas => compare_atlases(
                &work.join(format!("{name}.exr")),
                1.0,
                &reference.join(ATLAS_REFERENCE),
                1.0,
                None,
                excluded.as_deref(),
            )?,
            CyclesLayout::PerMesh => compare_per_mesh(&work.join(&name), &reference)?,
        };
        result.cycles.push(CurvePoint {
            label: samples.to_string(),
            seconds,
            rel_rmse,
            ratio_of_means,
        });
    }
    let service = result.relight_curve(service_subsamples);
    let front = pareto_front(&result.relight);
    result.equal_error = result
        .cycles
        .iter()
        .zip(&options.samples)
        .map(|(point, &samples)| equal_error(point, samples, &front, service))
        .collect();
    Ok(result)
}

/// `cycles_bake.py`'s resolution, samples and light arguments.
fn sampling(resolution: &str, samples: u32, light_args: &[String]) -> Vec<String> {
    let mut args = vec![
        "--res".to_string(),
        resolution.to_string(),
        "--samples".into(),
        samples.to_string(),
    ];
    args.extend(light_args.iter().cloned());
    args
}

/// The atlas reference's image inside its folder (beside its `bake.json`).
const ATLAS_REFERENCE: &str = "reference.exr";

/// Writes `scene_path` again as a .glb at `output` with `scene`'s atlas UVs as TEXCOORD_1
/// (`scene::rewrite`), after checking that loading it with `overrides` gives that atlas.
fn write_atlas_scene(
    scene_path: &Path,
    scene: &Scene,
    overrides: &SceneOverrides,
    output: &Path,
) -> Result<PathBuf> {
    let (loaded, source) = load_scene_with_source(scene_path, overrides)
        .with_context(|| format!("loading {} with its source", scene_path.display()))?;
    ensure!(
        loaded.atlas == scene.atlas && loaded.triangles.len() == scene.triangles.len(),
        "{} laid out again is not the atlas the bake uses",
        scene_path.display()
    );
    let written = rewrite::rewrite(&loaded, &source, Container::Glb)
        .with_context(|| format!("writing {} with relight's atlas UVs", scene_path.display()))?;
    relight_core::files::write_atomic(output, &written.bytes)
        .map_err(|e| anyhow::anyhow!("cannot write {}: {}", e.path.display(), e.source))?;
    Ok(output.to_path_buf())
}

/// The atlas reference's `bake.json` (the per-mesh script writes its own): what
/// `reuse_reference` reads back.
fn write_atlas_listing(dir: &Path, result: &CyclesComparison) -> Result<()> {
    let listing = dir.join("bake.json");
    let meta = serde_json::json!({
        "mode": CyclesLayout::Atlas.name(),
        "file": ATLAS_REFERENCE,
        "res": result.reference_resolution,
        "samples": result.reference_samples,
        "bounces": result.bounces,
        "seed": 0,
        "times_s": { "bake": result.reference_seconds },
        "commands": result.commands,
    });
    std::fs::write(&listing, serde_json::to_vec_pretty(&meta)?)
        .with_context(|| format!("writing {}", listing.display()))
}

/// relight's atlas `exr` against the per-mesh `reference` by the oracle's
/// `atlas_vs_meshes.py` (bilinear onto the reference's texels through `mapping`).
fn resampled_onto_meshes(
    options: &CyclesOptions,
    exr: &Path,
    mapping: &Path,
    reference: &Path,
) -> Result<(f64, f64)> {
    let out = Command::new(&options.python)
        .arg(options.oracle.join("atlas_vs_meshes.py"))
        .arg(exr)
        .arg(mapping)
        .arg(reference)
        .output()
        .with_context(|| format!("starting {}", options.python.display()))?;
    ensure!(
        out.status.success(),
        "atlas_vs_meshes.py on {} failed: {}",
        exr.display(),
        String::from_utf8_lossy(&out.stderr).trim()
    );
    let report: serde_json::Value = serde_json::from_slice(&out.stdout)
        .with_context(|| format!("reading atlas_vs_meshes.py's report on {}", exr.display()))?;
    let overall = &report["overall"];
    match (
        overall["rel_rmse"].as_f64(),
        overall["ratio_of_means"].as_f64(),
    ) {
        (Some(rel_rmse), Some(ratio)) => Ok((rel_rmse, ratio)),
        _ => bail!(
            "atlas_vs_meshes.py's report on {} has no overall rel_rmse",
            exr.display()
        ),
    }
}

/// Takes a reference baked before: its samples, resolution and bake time from its
/// `bake.json`, refused if its layout, bounces or (atlas) size differ from the run's.
fn reuse_reference(dir: &Path, result: &mut CyclesComparison) -> Result<()> {
    let (listing, meta) = check_reused(
        dir,
        result.layout,
        result.bounces,
        result.reference_resolution,
    )?;
    let field = |name: &str| listed_number(&listing, &meta, name);
    let resolution = u32::try_from(field("res")?)?;
    result.reference_samples = u32::try_from(field("samples")?)?;
    result.reference_resolution = resolution;
    result.reference_seconds = meta["times_s"]["bake"].as_f64().unwrap_or(0.0);
    result.notes.push(format!(
        "the reference was baked before and reused: {}",
        dir.display()
    ));
    Ok(())
}

/// Relative RMSE and ratio of means of a per-mesh Cycles bake `candidate` against the per-mesh
/// reference `reference`, same resolution, pooled over every mesh the reference lists
/// (`Pooled`). Both are in the same units (texels), so the ratio is unit-free.
pub fn compare_per_mesh(candidate: &Path, reference: &Path) -> Result<(f64, f64)> {
    let (listing, meta) = read_listing(reference)?;
    let meshes = meta["meshes"]
        .as_object()
        .with_context(|| format!("{} lists no meshes", listing.display()))?;
    let mut pooled = Pooled::default();
    for (name, entry) in meshes {
        let file = entry["file"]
            .as_str()
            .with_context(|| format!("{}: mesh {name} has no file", listing.display()))?;
        let (width, height, r) = read_exr(&reference.join(file))?;
        let c = read_same_size(&candidate.join(file), (width, height))?;
        pooled.add((width, height), (&c, 1.0), (&r, 1.0), &alpha_coverage(&r));
    }
    pooled.finish(&reference.display())
}

/// The texels (one flag per atlas texel) some light sample of which sees a spot from between
/// its inner and its outer cone: cos θ_outer < cos θ < cos θ_inner, θ the angle between the
/// spot's axis and the direction to the sample's point. There glTF's falloff (relight:
/// ((cos θ − cos θ_outer) / (cos θ_inner − cos θ_outer))²) and Blender's (a smoothstep blend
/// over spot_size = 2·θ_outer) are different functions; inside the inner cone both are 1.
/// The slots are `options`' (no ray is traced), so a texel counts when any of its slots
/// lies in a penumbra.
pub fn spot_penumbra_texels(scene: &Scene, options: &BakeOptions) -> Vec<bool> {
    use relight_core::scene::LightKind;
    let texels = relight_core::bake::TexelMap::build(scene, options);
    // A spot has one sample per slot whatever the counts: draw one of every other light too.
    let one_sample = BakeOptions {
        area_samples: 1,
        directional_samples: 1,
        ..options.clone()
    };
    let lighting = relight_core::bake::DirectLighting::new(scene, &texels, &one_sample);
    let cones: Vec<Option<(glam::Vec3, f32, f32)>> = scene
        .lights
        .iter()
        .map(|light| match &light.kind {
            LightKind::Spot {
                direction,
                inner_cone_angle,
                outer_cone_angle,
                ..
            } => Some((
                glam::Vec3::from(*direction).normalize_or_zero(),
                inner_cone_angle.cos(),
                outer_cone_angle.cos(),
            )),
            _ => None,
        })
        .collect();
    if cones.iter().all(Option::is_none) {
        return vec![false; texels.source.len()];
    }
    (0..texels.source.len())
        .map(|texel| {
            let mut in_penumbra = false;
            lighting.for_each_sample(texel, |sample| {
                if let Some(Some((axis, cos_inner, cos_outer))) = cones.get(sample.light as usize) {
                    // The ray runs from the point to the spot: the spot sees −direction.
                    let towards_point = -glam::Vec3::from(sample.ray.direction).normalize_or_zero();
                    let cos_theta = towards_point.dot(*axis);
                    in_penumbra |= cos_theta > *cos_outer && cos_theta < *cos_inner;
                }
            });
            in_penumbra
        })
        .collect()
}

/// A per-mesh folder's `bake.json` (its path, for messages, and its JSON).
fn read_listing(dir: &Path) -> Result<(PathBuf, serde_json::Value)> {
    let listing = dir.join("bake.json");
    let bytes =
        std::fs::read(&listing).with_context(|| format!("reading {}", listing.display()))?;
    let meta =
        serde_json::from_slice(&bytes).with_context(|| format!("parsing {}", listing.display()))?;
    Ok((listing, meta))
}

fn path_arg(path: &Path) -> String {
    path.display().to_string()
}

/// Runs `cycles_bake.py SCENE ARGS…`: the command line (for the report) and its stdout.
fn run_bake(options: &CyclesOptions, scene: &Path, args: &[String]) -> Result<(String, String)> {
    let script = options.oracle.join("cycles_bake.py");
    let line = format!(
        "{} {} {} {}",
        options.python.display(),
        script.display(),
        scene.display(),
        args.join(" ")
    );
    let out = Command::new(&options.python)
        .arg(&script)
        .arg(scene)
        .args(args)
        .output()
        .with_context(|| format!("starting {}", options.python.display()))?;
    ensure!(
        out.status.success(),
        "`{line}` failed: {}",
        String::from_utf8_lossy(&out.stderr)
            .lines()
            .rev()
            .take(5)
            .collect::<Vec<_>>()
            .join(" / ")
    );
    Ok((line, String::from_utf8_lossy(&out.stdout).into_owned()))
}

/// Cycles' own bake time from the script's summary line (`… setup 1.23s bake 4.56s …`).
fn bake_seconds(output: &str) -> Result<f64> {
    output
        .lines()
        .rev()
        .find_map(|line| {
            let after = line.split(" bake ").nth(1)?;
            after.split('s').next()?.trim().parse::<f64>().ok()
        })
        .with_context(|| {
            format!(
                "cycles_bake.py printed no bake time: {}",
                output.lines().last().unwrap_or("")
            )
        })
}

/// Cycles' point `point` (at `samples`) against relight's `front` (`pareto_front`) and the
/// service's own curve `service`.
fn equal_error(
    point: &CurvePoint,
    samples: u32,
    front: &[CurvePoint],
    service: &[CurvePoint],
) -> EqualError {
    let relight_seconds = time_at_error(front, point.rel_rmse);
    let service_seconds = time_at_error(service, point.rel_rmse);
    EqualError {
        cycles_samples: samples,
        rel_rmse: point.rel_rmse,
        cycles_seconds: point.seconds,
        relight_seconds,
        speed_up: relight_seconds.map(|t| point.seconds / t),
        relight_settings: bracket(front, point.rel_rmse)
            .map(|(a, b)| (a.label.clone(), b.label.clone())),
        service_seconds,
        service_speed_up: service_seconds.map(|t| point.seconds / t),
        fastest_is_better: front
            .first()
            .filter(|fastest| fastest.rel_rmse < point.rel_rmse)
            .map(|fastest| (fastest.label.clone(), point.seconds / fastest.seconds)),
    }
}

/// The fastest of relight's settings for each error: every sweep point (labelled "n×n
/// sub-texel, a area") in order of time, keeping those with less error than every faster one.
/// Time then falls with error along it, as `time_at_error` needs.
pub fn pareto_front(sweep: &[(u32, Vec<CurvePoint>)]) -> Vec<CurvePoint> {
    let mut all: Vec<CurvePoint> = sweep
        .iter()
        .flat_map(|(n, points)| {
            points.iter().map(move |p| CurvePoint {
                label: format!("{n}×{n} sub-texel, {} area", p.label),
                ..p.clone()
            })
        })
        .filter(|p| p.seconds > 0.0 && p.rel_rmse.is_finite())
        .collect();
    all.sort_by(|a, b| a.seconds.total_cmp(&b.seconds));
    let mut front: Vec<CurvePoint> = Vec::new();
    for point in all {
        if front
            .last()
            .is_none_or(|last| point.rel_rmse < last.rel_rmse)
        {
            front.push(point);
        }
    }
    front
}

/// The first two neighbours of a curve, both timed, whose errors bracket `target`.
fn bracket(curve: &[CurvePoint], target: f64) -> Option<(&CurvePoint, &CurvePoint)> {
    curve.windows(2).find_map(|pair| {
        let (a, b) = (&pair[0], &pair[1]);
        let (high, low) = (a.rel_rmse.max(b.rel_rmse), a.rel_rmse.min(b.rel_rmse));
        (target <= high && target >= low && a.seconds > 0.0 && b.seconds > 0.0).then_some((a, b))
    })
}

/// The time a curve (points in order of increasing samples) needs for error `target`:
/// log–log interpolation between the two points around it, log t = log t₀ + (log e − log e₀) ·
/// (log t₁ − log t₀) / (log e₁ − log e₀). None when no two neighbours bracket it.
pub fn time_at_error(curve: &[CurvePoint], target: f64) -> Option<f64> {
    if target <= 0.0 || target.is_nan() {
        return None;
    }
    let (a, b) = bracket(curve, target)?;
    if a.rel_rmse == b.rel_rmse {
        return Some(a.seconds.min(b.seconds));
    }
    let s = (target.ln() - a.rel_rmse.ln()) / (b.rel_rmse.ln() - a.rel_rmse.ln());
    Some((a.seconds.ln() + s * (b.seconds.ln() - a.seconds.ln())).exp())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn point(seconds: f64, rel_rmse: f64) -> CurvePoint {
        CurvePoint {
            label: String::new(),
            seconds,
            rel_rmse,
            ratio_of_means: 1.0,
        }
    }

    #[test]
    fn equal_error_interpolates_in_log_log_and_refuses_to_extrapolate() {
        // Error ∝ t^−½: 0.04 at 1 s, 0.02 at 4 s; 0.02·√2 is reached at 2 s.
        let curve = [point(1.0, 0.04), point(4.0, 0.02), point(16.0, 0.01)];
        let t = time_at_error(&curve, 0.02 * 2f64.sqrt()).expect("bracketed");
        assert!((t - 2.0).abs() < 1e-9, "{t}");
        let end = time_at_error(&curve, 0.01).expect("the last point");
        assert!((end - 16.0).abs() < 1e-9, "{end}");
        assert_eq!(time_at_error(&curve, 0.005), None);
        assert_eq!(time_at_error(&curve, 0.08), None);
        assert_eq!(time_at_error(&[], 0.02), None);
    }

    #[test]
    fn the_front_keeps_the_fastest_setting_for_each_error() {
        let sweep = vec![
            (
                1,
                vec![point(1.0, 0.10), point(2.0, 0.08), point(4.0, 0.07)],
            ),
            (
                2,
                vec![point(1.5, 0.06), point(3.0, 0.04), point(6.0, 0.03)],
            ),
        ];
        let front = pareto_front(&sweep);
        let seconds: Vec<f64> = front.iter().map(|p| p.seconds).collect();
        // 2 s and 4 s on one sub-texel sample are beaten by 1.5 s on four.
        assert_eq!(seconds, [1.0, 1.5, 3.0, 6.0]);
        assert_eq!(front[1].label, "2×2 sub-texel,  area");
        let t = time_at_error(&front, 0.05).expect("on the front");
        let bracketed = equal_error(&point(10.0, 0.05), 64, &front, &sweep[1].1);
        assert_eq!(bracketed.relight_seconds, Some(t));
        assert!((bracketed.speed_up.expect("a speed-up") - 10.0 / t).abs() < 1e-12);
        assert_eq!(bracketed.fastest_is_better, None);
        // Cycles noisier than relight's fastest point: no bracket, a bound from below.
        let noisy = equal_error(&point(5.0, 0.5), 16, &front, &sweep[1].1);
        assert_eq!(noisy.speed_up, None);
        let (label, bound) = noisy.fastest_is_better.expect("a bound");
        assert_eq!((label.as_str(), bound), ("1×1 sub-texel,  area", 5.0));
        assert!(t > 1.5 && t < 3.0, "{t}");
    }

    /// cornell's spot has a penumbra some texels see it from, not all; with its inner cone
    /// widened to the outer, none; without spots, none.
    #[test]
    fn spot_penumbrae_are_the_texels_between_the_cones() {
        use relight_core::scene::{load_scene, LightKind};
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenes/cornell.gltf");
        let overrides = SceneOverrides {
            atlas_size: Some(64),
            ..SceneOverrides::default()
        };
        let mut scene = load_scene(&path, &overrides).expect("cornell loads");
        let options = BakeOptions {
            area_samples: 1,
            ..BakeOptions::default()
        };
        let count = |scene: &Scene| {
            spot_penumbra_texels(scene, &options)
                .iter()
                .filter(|&&p| p)
                .count()
        };
        let texels = relight_core::bake::TexelMap::build(&scene, &options).lit_texels();
        let penumbra = count(&scene);
        assert!(
            penumbra > 0 && penumbra < texels / 2,
            "{penumbra} of {texels}"
        );
        for light in &mut scene.lights {
            if let LightKind::Spot {
                inner_cone_angle,
                outer_cone_angle,
                ..
            } = &mut light.kind
            {
                *inner_cone_angle = *outer_cone_angle;
            }
        }
        assert_eq!(count(&scene), 0, "a hard-edged spot has no penumbra");
        scene
            .lights
            .retain(|light| !matches!(light.kind, LightKind::Spot { .. }));
        assert_eq!(count(&scene), 0);
    }

    /// Only the covered texels' interiors count: a 12 × 12 map, covered on its left 8
    /// columns, whose right 4 are far off; and a relative error of 0.05 is 0.05.
    /// A per-mesh folder of one 8 × 8 mesh: covered where `covered(x, y)`, value `value`.
    fn per_mesh_dir(dir: &Path, value: impl Fn(usize, usize) -> f32) {
        std::fs::create_dir_all(dir).expect("dir");
        let mut rgba = Vec::new();
        for y in 0..8 {
            for x in 0..8 {
                let v = value(x, y);
                rgba.extend([v, v, v, if x < 7 { 1.0 } else { 0.0 }]);
            }
        }
        let exr = relight_core::encode::exr_codec::encode_exr(8, 8, &rgba, false).expect("exr");
        std::fs::write(dir.join("m.exr"), exr).expect("write");
        std::fs::write(
            dir.join("bake.json"),
            r#"{"meshes": {"m": {"file": "m.exr"}}}"#,
        )
        .expect("write");
    }

    #[test]
    fn per_mesh_comparison_pools_chart_interiors_only() {
        let root = std::env::temp_dir().join(format!("relight-cycles-test-{}", std::process::id()));
        let (reference, candidate) = (root.join("ref"), root.join("cand"));
        per_mesh_dir(&reference, |_, _| 1.0);
        // 10 % high in the interior, wildly off at the edges (which erosion leaves out).
        per_mesh_dir(&candidate, |x, y| {
            if (2..5).contains(&x) && (2..6).contains(&y) {
                1.1
            } else {
                50.0
            }
        });
        let (rel_rmse, ratio) = compare_per_mesh(&candidate, &reference).expect("compares");
        std::fs::remove_dir_all(&root).ok();
        // Interior: columns 2..=4 (column 7 uncovered, so 5 and 6 are within 2 of it), rows 2..=5.
        assert!((rel_rmse - 0.1).abs() < 1e-5, "{rel_rmse}");
        assert!((ratio - 1.1).abs() < 1e-5, "{ratio}");
    }

    #[test]
    fn atlas_comparison_is_texel_by_texel_in_lux() {
        let root =
            std::env::temp_dir().join(format!("relight-cycles-atlas-{}", std::process::id()));
        let (reference, candidate) = (root.join("ref"), root.join("cand"));
        // The reference in Cycles texels (1 = 683π lx), relight's atlas in lux, 5 % low
        // inside; relight has no alpha of its own (its A says nothing to the comparison).
        per_mesh_dir(&reference, |_, _| 1.0);
        per_mesh_dir(&candidate, |x, _| {
            if x < 5 {
                0.95 * LUX_PER_CYCLES_TEXEL as f32
            } else {
                0.0
            }
        });
        let (rel_rmse, ratio) = compare_atlases(
            &candidate.join("m.exr"),
            1.0,
            &reference.join("m.exr"),
            LUX_PER_CYCLES_TEXEL,
            None,
            None,
        )
        .expect("compares");
        let mismatched = compare_atlases(
            &candidate.join("m.exr"),
            1.0,
            &reference.join("m.exr"),
            1.0,
            None,
            None,
        )
        .expect("compares");
        std::fs::remove_dir_all(&root).ok();
        assert!((rel_rmse - 0.05).abs() < 1e-5, "{rel_rmse}");
        assert!((ratio - 0.95).abs() < 1e-5, "{ratio}");
        // The same images without the unit: wildly off, so the scale is what made it agree.
        assert!(mismatched.1 > 1000.0, "{mismatched:?}");
    }

    #[test]
    fn the_bake_time_is_read_from_the_summary_line() {
        let out =
            "Fra:1 …\nbaked 512x512 spp=16 passes=['DIRECT'] bounces=0 margin=2: setup 0.41s \
                   bake 1.60s coverage 0.10s -> /tmp/c.exr\n";
        assert_eq!(bake_seconds(out).expect("a time"), 1.60);
        assert!(bake_seconds("no summary").is_err());
    }
}

//! Blender Cycles as a second baker in `relight eval` (`--cycles-python PATH`, opt-in): the
//! bake-quality chart gains Cycles' own time-against-error curve beside relight's, both
//! measured against one converged Cycles reference, so "relight is N× faster at equal error"
//! is a measurement, not a claim.
//!
//! The oracle's scripts (`cycles_bake.py`, `atlas_vs_meshes.py`; `../shared/oracle` unless
//! `--oracle DIR`) run under the given python with `bpy`. They are not part of relight and not
//! copied into it: this module only starts them and reads what they print.
//!
//! - The reference: `cycles_bake.py --per-mesh` at `reference_samples` (1024), `resolution`²
//!   per mesh, the bake's bounce count (`--direct-only` for 0), emitters kept as lights.
//! - Cycles' curve: `cycles_bake.py --per-mesh` at the reference's resolution (another seed),
//!   at each of `samples`, timed by Cycles' own bake time (import and set-up excluded, as
//!   issue 13 timed it), compared with the reference texel by texel on the same grid
//!   (`compare_per_mesh`: the comparer's chart interiors and metric, without resampling).
//! - relight's atlases are compared with the reference by the oracle's `atlas_vs_meshes.py`
//!   (bilinear resampling onto the reference's texels, chart interiors eroded by 2 texels,
//!   relative RMSE of luminance Y pooled over all meshes).
//! - Equal error: for each Cycles point, the time relight's curve (the service's sub-texel
//!   count) needs for the same error, interpolated in log–log between its two neighbours;
//!   the ratio of the two times is the speed-up.

use std::path::{Path, PathBuf};
use std::process::Command;

use anyhow::{bail, ensure, Context, Result};
use serde::{Deserialize, Serialize};

use crate::bake::BakeOptions;
use crate::scene::Scene;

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
    /// The reference's texels per side, per mesh.
    pub resolution: u32,
    /// A per-mesh reference baked before (a `cycles_bake.py --per-mesh` folder) to use instead
    /// of baking one; its `bake.json` gives its samples, resolution and bounces.
    pub reuse_reference: Option<PathBuf>,
}

impl CyclesOptions {
    pub fn new(python: PathBuf, oracle: PathBuf) -> CyclesOptions {
        CyclesOptions {
            python,
            oracle,
            samples: vec![16, 64, 256],
            reference_samples: 1024,
            resolution: 128,
            reuse_reference: None,
        }
    }

    /// Checks that the python and both scripts exist before anything runs.
    pub fn check(&self) -> Result<()> {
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
        Ok(())
    }
}

/// One point of a curve: a bake's time and its error against the Cycles reference.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CurvePoint {
    pub label: String,
    pub seconds: f64,
    /// Relative RMSE of luminance over chart interiors, every mesh pooled.
    pub rel_rmse: f64,
    pub ratio_of_means: f64,
}

/// relight's bake against Cycles at equal error.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct EqualError {
    pub cycles_samples: u32,
    pub rel_rmse: f64,
    pub cycles_seconds: f64,
    /// None where relight's curve does not reach that error.
    pub relight_seconds: Option<f64>,
    pub speed_up: Option<f64>,
}

/// Everything the Cycles comparison measured.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct CyclesComparison {
    pub reference_samples: u32,
    pub reference_resolution: u32,
    pub reference_seconds: f64,
    pub bounces: u32,
    /// relight's sweep, per sub-texel count: (subsamples, points labelled by area samples).
    pub relight: Vec<(u32, Vec<CurvePoint>)>,
    /// Cycles per mesh, at the reference's resolution.
    pub cycles: Vec<CurvePoint>,
    pub equal_error: Vec<EqualError>,
    /// What was skipped and why.
    pub notes: Vec<String>,
    /// The commands that reproduce the Cycles side.
    pub commands: Vec<String>,
}

/// A relight sweep atlas written as EXR, to compare.
pub struct RelightAtlas {
    pub subsamples: u32,
    pub area_samples: u32,
    pub seconds: f64,
    pub exr: PathBuf,
}

/// Runs the comparison in `work` (created): the reference, Cycles' curve, and every relight
/// atlas of `relight` compared with the reference. `options` are checked first
/// (`CyclesOptions::check`, which `eval::run` does before it writes anything). `bake` is the service's bake: its bounces
/// are baked by Cycles too, and its sub-texel count names relight's curve for equal error.
pub fn compare(
    options: &CyclesOptions,
    scene_path: &Path,
    scene: &Scene,
    bake: &BakeOptions,
    relight: &[RelightAtlas],
    work: &Path,
    step: &mut dyn FnMut(&str),
) -> Result<CyclesComparison> {
    let (bounces, service_subsamples) = (bake.bounces, bake.subsamples);
    std::fs::create_dir_all(work).with_context(|| format!("creating {}", work.display()))?;
    let mut result = CyclesComparison {
        reference_samples: options.reference_samples,
        reference_resolution: options.resolution,
        bounces,
        ..CyclesComparison::default()
    };
    let mapping = work.join("mapping.json");
    let mut map = serde_json::Map::new();
    for mesh in &scene.meshes {
        map.insert(mesh.name.clone(), serde_json::json!(mesh.uv_scale_offset));
    }
    std::fs::write(&mapping, serde_json::to_vec_pretty(&map)?)
        .with_context(|| format!("writing {}", mapping.display()))?;
    let light_args: Vec<String> = if bounces == 0 {
        vec!["--direct-only".into()]
    } else {
        vec!["--bounces".into(), bounces.to_string()]
    };

    step("Cycles: converged reference");
    let reference = match &options.reuse_reference {
        Some(dir) => {
            reuse_reference(dir, bounces, &mut result)?;
            dir.clone()
        }
        None => {
            let reference = work.join("reference");
            let mut args = vec![
                "--per-mesh".to_string(),
                path_arg(&reference),
                "--res".into(),
                options.resolution.to_string(),
                "--samples".into(),
                options.reference_samples.to_string(),
                "--emission".into(),
            ];
            args.extend(light_args.iter().cloned());
            let (line, output) = run_bake(options, scene_path, &args)?;
            result.commands.push(line);
            result.reference_seconds = bake_seconds(&output)?;
            reference
        }
    };
    let resolution = result.reference_resolution;

    let compare_atlas = |exr: &Path, scale: f64| -> Result<(f64, f64)> {
        let out = Command::new(&options.python)
            .arg(options.oracle.join("atlas_vs_meshes.py"))
            .arg(exr)
            .arg(&mapping)
            .arg(&reference)
            .arg("--atlas-scale")
            .arg(scale.to_string())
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
    };

    for atlas in relight {
        step(&format!(
            "Cycles reference vs relight {} area samples, {}² sub-texel",
            atlas.area_samples, atlas.subsamples
        ));
        let (rel_rmse, ratio_of_means) = compare_atlas(&atlas.exr, 1.0)?;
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

    for &samples in &options.samples {
        step(&format!("Cycles: {samples} samples per mesh"));
        let dir = work.join(format!("cycles_{samples}spp"));
        let mut args = vec![
            "--per-mesh".to_string(),
            path_arg(&dir),
            "--res".into(),
            resolution.to_string(),
            "--samples".into(),
            samples.to_string(),
            "--emission".into(),
            // Another seed than the reference's 0, so the two do not share samples.
            "--seed".into(),
            "1".into(),
        ];
        args.extend(light_args.iter().cloned());
        let (line, output) = run_bake(options, scene_path, &args)?;
        result.commands.push(line);
        let seconds = bake_seconds(&output)?;
        let (rel_rmse, ratio_of_means) = compare_per_mesh(&dir, &reference)?;
        result.cycles.push(CurvePoint {
            label: samples.to_string(),
            seconds,
            rel_rmse,
            ratio_of_means,
        });
    }
    let curve = result
        .relight
        .iter()
        .find(|(n, _)| *n == service_subsamples)
        .map(|(_, points)| points.as_slice())
        .unwrap_or_default();
    result.equal_error = result
        .cycles
        .iter()
        .zip(&options.samples)
        .map(|(point, &samples)| {
            let relight_seconds = time_at_error(curve, point.rel_rmse);
            EqualError {
                cycles_samples: samples,
                rel_rmse: point.rel_rmse,
                cycles_seconds: point.seconds,
                relight_seconds,
                speed_up: relight_seconds.map(|t| point.seconds / t),
            }
        })
        .collect();
    Ok(result)
}

/// Takes a reference baked before: its samples, resolution and bake time from its
/// `bake.json`, refused if it was baked with other bounces than the bake it judges.
fn reuse_reference(dir: &Path, bounces: u32, result: &mut CyclesComparison) -> Result<()> {
    let (listing, meta) = read_listing(dir)?;
    let field = |name: &str| {
        meta[name]
            .as_u64()
            .with_context(|| format!("{} has no {name}", listing.display()))
    };
    let baked_bounces = field("bounces")?;
    ensure!(
        baked_bounces == bounces as u64,
        "the reference {} was baked with {baked_bounces} bounces, the bake here has {bounces}",
        dir.display()
    );
    result.reference_samples = u32::try_from(field("samples")?)?;
    result.reference_resolution = u32::try_from(field("res")?)?;
    result.reference_seconds = meta["times_s"]["bake"].as_f64().unwrap_or(0.0);
    result.notes.push(format!(
        "the reference was baked before and reused: {}",
        dir.display()
    ));
    Ok(())
}

/// Erosion of the compared texels, as `atlas_vs_meshes.py`'s default: a texel counts only if
/// every texel within this Chebyshev distance is covered (chart interiors).
const EROSION: i64 = 2;
/// Rec. 709 luminance weights, the comparer's default channel.
const LUMA: [f64; 3] = [0.2126, 0.7152, 0.0722];

/// Relative RMSE and ratio of means of a per-mesh Cycles bake `candidate` against the per-mesh
/// reference `reference`, same resolution, pooled over every mesh the reference lists:
/// rel RMSE = √(mean (o − r)²) / mean r over chart interiors (reference A = 1 on the texel and
/// on every texel within `EROSION`), on luminance Y. Both are in the same units (texels), so
/// the ratio is unit-free.
pub fn compare_per_mesh(candidate: &Path, reference: &Path) -> Result<(f64, f64)> {
    let (listing, meta) = read_listing(reference)?;
    let meshes = meta["meshes"]
        .as_object()
        .with_context(|| format!("{} lists no meshes", listing.display()))?;
    let (mut squared, mut sum_reference, mut sum_candidate, mut count) = (0.0, 0.0, 0.0, 0usize);
    for (name, entry) in meshes {
        let file = entry["file"]
            .as_str()
            .with_context(|| format!("{}: mesh {name} has no file", listing.display()))?;
        let (width, height, r) = read_exr(&reference.join(file))?;
        let (cw, ch, c) = read_exr(&candidate.join(file))?;
        ensure!(
            (cw, ch) == (width, height),
            "{}: {cw}×{ch}, the reference is {width}×{height}",
            candidate.join(file).display()
        );
        let (w, h) = (width as i64, height as i64);
        let covered = |x: i64, y: i64| {
            (0..w).contains(&x) && (0..h).contains(&y) && r[((y * w + x) * 4 + 3) as usize] == 1.0
        };
        for y in 0..h {
            for x in 0..w {
                let interior = (-EROSION..=EROSION)
                    .all(|dy| (-EROSION..=EROSION).all(|dx| covered(x + dx, y + dy)));
                if !interior {
                    continue;
                }
                let at = ((y * w + x) * 4) as usize;
                let luma = |p: &[f32]| (0..3).map(|k| LUMA[k] * p[at + k] as f64).sum::<f64>();
                let (o, e) = (luma(&c), luma(&r));
                squared += (o - e) * (o - e);
                sum_reference += e;
                sum_candidate += o;
                count += 1;
            }
        }
    }
    ensure!(
        count > 0 && sum_reference > 0.0,
        "no lit chart interior to compare in {}",
        reference.display()
    );
    let mean = sum_reference / count as f64;
    Ok((
        (squared / count as f64).sqrt() / mean,
        sum_candidate / sum_reference,
    ))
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

/// An EXR's size and RGBA.
fn read_exr(path: &Path) -> Result<(u32, u32, Vec<f32>)> {
    let bytes = std::fs::read(path).with_context(|| format!("reading {}", path.display()))?;
    crate::encode::exr_codec::decode_exr(&bytes)
        .with_context(|| format!("decoding {}", path.display()))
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

/// The time a curve (points in order of increasing samples) needs for error `target`:
/// log–log interpolation between the two points around it, log t = log t₀ + (log e − log e₀) ·
/// (log t₁ − log t₀) / (log e₁ − log e₀). None when no two neighbours bracket it.
pub fn time_at_error(curve: &[CurvePoint], target: f64) -> Option<f64> {
    if target <= 0.0 || target.is_nan() {
        return None;
    }
    curve.windows(2).find_map(|pair| {
        let (a, b) = (&pair[0], &pair[1]);
        let (high, low) = (a.rel_rmse.max(b.rel_rmse), a.rel_rmse.min(b.rel_rmse));
        if !(target <= high && target >= low) || a.seconds <= 0.0 || b.seconds <= 0.0 {
            return None;
        }
        if a.rel_rmse == b.rel_rmse {
            return Some(a.seconds.min(b.seconds));
        }
        let s = (target.ln() - a.rel_rmse.ln()) / (b.rel_rmse.ln() - a.rel_rmse.ln());
        Some((a.seconds.ln() + s * (b.seconds.ln() - a.seconds.ln())).exp())
    })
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
        let exr = crate::encode::exr_codec::encode_exr(8, 8, &rgba, false).expect("exr");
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
    fn the_bake_time_is_read_from_the_summary_line() {
        let out =
            "Fra:1 …\nbaked 512x512 spp=16 passes=['DIRECT'] bounces=0 margin=2: setup 0.41s \
                   bake 1.60s coverage 0.10s -> /tmp/c.exr\n";
        assert_eq!(bake_seconds(out).expect("a time"), 1.60);
        assert!(bake_seconds("no summary").is_err());
    }
}

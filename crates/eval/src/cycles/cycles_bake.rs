//! `cycles_bake.py`, the oracle's Blender script: the arguments every bake of one comparison
//! shares, running it under the oracle's python, and reading Cycles' own bake time from what
//! it prints.

use std::path::{Path, PathBuf};
use std::process::Command;

use anyhow::{ensure, Context, Result};

use super::options::CyclesOptions;

/// What every `cycles_bake.py` run of one comparison shares: the oracle, the scene Cycles
/// bakes, the resolution and the light arguments.
pub(super) struct CyclesBake<'a> {
    /// Where the oracle is.
    pub options: &'a CyclesOptions,
    /// The scene Cycles bakes: the input, or (atlas layout) the input with relight's atlas.
    pub scene: PathBuf,
    /// `--res`: texels per side, per mesh or of the whole atlas.
    pub resolution: String,
    /// The bounces and emitters (`light_arguments`).
    pub light_args: Vec<String>,
}

impl CyclesBake<'_> {
    /// `target` (`--out FILE` or `--per-mesh DIR`), then the resolution, `samples` and the
    /// light arguments (`sampling`).
    pub fn arguments(&self, mut target: Vec<String>, samples: u32) -> Vec<String> {
        target.extend(sampling(&self.resolution, samples, &self.light_args));
        target
    }

    /// Runs the script on the scene with `args` (`run_bake`).
    pub fn run(&self, args: &[String]) -> Result<(String, String)> {
        run_bake(self.options, &self.scene, args)
    }
}

/// Emitters kept as lights, and the bake's bounces (`--direct-only` for 0).
pub(super) fn light_arguments(bounces: u32) -> Vec<String> {
    let mut light_args: Vec<String> = vec!["--emission".into()];
    if bounces == 0 {
        light_args.push("--direct-only".into());
    } else {
        light_args.extend(["--bounces".into(), bounces.to_string()]);
    }
    light_args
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

pub(super) fn path_arg(path: &Path) -> String {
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
pub(super) fn bake_seconds(output: &str) -> Result<f64> {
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_bake_time_is_read_from_the_summary_line() {
        let out =
            "Fra:1 …\nbaked 512x512 spp=16 passes=['DIRECT'] bounces=0 margin=2: setup 0.41s \
                   bake 1.60s coverage 0.10s -> /tmp/c.exr\n";
        assert_eq!(bake_seconds(out).expect("a time"), 1.60);
        assert!(bake_seconds("no summary").is_err());
    }
}

//! The converged Cycles reference: baked for this run, or reused from an earlier one, and its
//! `bake.json` (the per-mesh script writes its own; the atlas layout's is written here), which
//! a reused reference is checked against before anything runs.

use std::path::{Path, PathBuf};

use anyhow::{ensure, Context, Result};

use super::comparison::CyclesComparison;
use super::cycles_bake::{bake_seconds, path_arg, CyclesBake};
use super::layout::CyclesLayout;

/// The atlas reference's image inside its folder (beside its `bake.json`).
pub(super) const ATLAS_REFERENCE: &str = "reference.exr";

/// The reference every curve is measured against: its folder, `work/reference` baked here at
/// the reference's samples (seed 0, as its `bake.json` records), or the reused one's
/// (`reuse_reference`). Baking one records its command and bake time in `result`
/// and, on the atlas layout, writes its `bake.json`.
pub(super) fn converged(
    baker: &CyclesBake,
    work: &Path,
    result: &mut CyclesComparison,
) -> Result<PathBuf> {
    let options = baker.options;
    let layout = options.layout;
    match &options.reuse_reference {
        Some(dir) => {
            reuse_reference(dir, result)?;
            Ok(dir.clone())
        }
        None => {
            let dir = work.join("reference");
            let target = match layout {
                CyclesLayout::Atlas => {
                    std::fs::create_dir_all(&dir)
                        .with_context(|| format!("creating {}", dir.display()))?;
                    vec!["--out".into(), path_arg(&dir.join(ATLAS_REFERENCE))]
                }
                CyclesLayout::PerMesh => vec!["--per-mesh".into(), path_arg(&dir)],
            };
            let args = baker.arguments(target, options.reference_samples);
            let (line, output) = baker.run(&args)?;
            result.commands.push(line);
            result.reference_seconds = bake_seconds(&output)?;
            if layout == CyclesLayout::Atlas {
                write_atlas_listing(&dir, result)?;
            }
            Ok(dir)
        }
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

/// A per-mesh folder's `bake.json` (its path, for messages, and its JSON).
pub(super) fn read_listing(dir: &Path) -> Result<(PathBuf, serde_json::Value)> {
    let listing = dir.join("bake.json");
    let bytes =
        std::fs::read(&listing).with_context(|| format!("reading {}", listing.display()))?;
    let meta =
        serde_json::from_slice(&bytes).with_context(|| format!("parsing {}", listing.display()))?;
    Ok((listing, meta))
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
pub(super) fn check_reused(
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

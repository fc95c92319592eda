//! The per-mesh layout's comparisons: Cycles' per-mesh bakes against the per-mesh reference,
//! texel by texel on its own grid (`compare_per_mesh`), and relight's atlas resampled onto it
//! by the oracle's `atlas_vs_meshes.py` through `mapping.json` (`resampled_onto_meshes`).

use std::path::Path;
use std::process::Command;

use anyhow::{bail, ensure, Context, Result};

use relight_core::scene::Scene;

use super::options::CyclesOptions;
use super::reference::read_listing;
use crate::measure::{alpha_coverage, read_exr, read_same_size, Pooled};

/// Writes `mapping`, what `atlas_vs_meshes.py` resamples relight's atlas through: each mesh's
/// name and its `uv_scale_offset`.
pub(super) fn write_mapping(scene: &Scene, mapping: &Path) -> Result<()> {
    let mut map = serde_json::Map::new();
    for mesh in &scene.meshes {
        map.insert(mesh.name.clone(), serde_json::json!(mesh.uv_scale_offset));
    }
    std::fs::write(mapping, serde_json::to_vec_pretty(&map)?)
        .with_context(|| format!("writing {}", mapping.display()))
}

/// relight's atlas `exr` against the per-mesh `reference` by the oracle's
/// `atlas_vs_meshes.py` (bilinear onto the reference's texels through `mapping`).
pub(super) fn resampled_onto_meshes(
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cycles::fixtures::per_mesh_dir;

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
}

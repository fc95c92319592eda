//! `relight-scenegen`: writes one generated scene to a file, `.glb` or `.gltf` (+ `.bin`) by
//! its extension. The scale scene is made this way on demand rather than checked in:
//!
//!     cargo run -p relight-scenegen --release -- atrium /tmp/atrium.glb
//!
//! Scenes: `atrium` (268 k triangles), `atrium-small`, `interior` (64 rooms, 1.36 M triangles of
//! instanced furniture, 64 lamps), `interior-small`, `cornell`, `cornell-box` (walls one
//! mesh of three materials, a double-sided panel: for bounced light against Cycles),
//! `gallery`, `gallery-per-mesh` (its meshes' TEXCOORD_1 each over its own square, for Cycles'
//! per-mesh bakes), `studio` (area lights only).

use anyhow::{bail, Context, Result};
use relight_scenegen as scenegen;
use std::path::PathBuf;

fn main() -> Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let [name, out] = args.as_slice() else {
        bail!(
            "usage: relight-scenegen atrium|atrium-small|interior|interior-small|cornell|cornell-box|gallery|gallery-per-mesh|studio OUT.glb|OUT.gltf"
        );
    };
    let scene = match name.as_str() {
        "atrium" => scenegen::atrium(scenegen::AtriumSize::FULL)?,
        "atrium-small" => scenegen::atrium(scenegen::AtriumSize::SMALL)?,
        "interior" => scenegen::interior(scenegen::InteriorSize::FULL)?,
        "interior-small" => scenegen::interior(scenegen::InteriorSize::SMALL)?,
        "cornell" => scenegen::cornell(),
        "cornell-box" => scenegen::cornell_box(),
        "gallery" => scenegen::gallery()?,
        "gallery-per-mesh" => scenegen::gallery_per_mesh()?,
        "studio" => scenegen::studio(),
        other => {
            bail!("unknown scene '{other}' (expected atrium, atrium-small, interior, interior-small, cornell, cornell-box, gallery, gallery-per-mesh or studio)")
        }
    };
    let out = PathBuf::from(out);
    let glb = out
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("glb"));
    if glb {
        scene.write_glb(&out)
    } else {
        scene.write_gltf(&out)
    }
    .with_context(|| format!("writing {}", out.display()))?;
    let (meshes, triangles) = scene
        .meshes()
        .fold((0, 0), |(m, t), mesh| (m + 1, t + mesh.triangle_count()));
    println!(
        "wrote {} ({triangles} triangles in {meshes} meshes)",
        out.display()
    );
    Ok(())
}

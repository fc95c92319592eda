//! Writes the scenes the project ships: `cornell.gltf` + `cornell.bin`, `cornell.glb`, and
//! `gallery.gltf` + `gallery.bin`.
//!
//! Usage: `cargo run --example make_scenes [-- OUT_DIR]` (default `scenes/`).

use anyhow::{bail, Context, Result};
use relight_scenegen as scenegen;
use std::path::PathBuf;

fn main() -> Result<()> {
    let mut args = std::env::args_os().skip(1);
    let out_dir = PathBuf::from(args.next().unwrap_or_else(|| "scenes".into()));
    if args.next().is_some() {
        bail!("usage: make_scenes [OUT_DIR]");
    }
    std::fs::create_dir_all(&out_dir).with_context(|| format!("creating {}", out_dir.display()))?;

    let cornell = scenegen::cornell();
    cornell.write_gltf(out_dir.join("cornell.gltf"))?;
    cornell.write_glb(out_dir.join("cornell.glb"))?;
    let gallery = scenegen::gallery()?;
    gallery.write_gltf(out_dir.join("gallery.gltf"))?;

    for name in [
        "cornell.gltf",
        "cornell.bin",
        "cornell.glb",
        "gallery.gltf",
        "gallery.bin",
    ] {
        let path = out_dir.join(name);
        let bytes = std::fs::metadata(&path)
            .with_context(|| format!("reading {}", path.display()))?
            .len();
        println!("{:>10} bytes  {}", bytes, path.display());
    }
    Ok(())
}

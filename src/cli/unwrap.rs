//! `relight unwrap SCENE -o OUT.glb|OUT.gltf`: the scene file written back with a generated
//! TEXCOORD_1 (the light-map UVs the bake of SCENE would use), everything else kept
//! (`scene::rewrite`). Takes the scene options of `bake`; writes a temporary file beside the
//! output and renames it into place, so a refused or failed run leaves nothing behind.

use std::path::Path;

use anyhow::{bail, Context, Result};

use relight_core::files;
use relight_core::scene::load_scene_with_source;
use relight_core::scene::rewrite::{self, Container};

use super::args::SceneArgs;

pub fn run(scene: &Path, output: &Path, scene_args: &SceneArgs) -> Result<()> {
    let container = container_of(output)?;
    check_output(scene, output)?;
    let overrides = scene_args.overrides();
    let (loaded, source) = load_scene_with_source(scene, &overrides)?;
    let written = rewrite::rewrite(&loaded, &source, container)
        .with_context(|| format!("writing {} back with light-map UVs", scene.display()))?;
    files::write_atomic(output, &written.bytes)
        .map_err(|e| anyhow::anyhow!("cannot write {}: {}", e.path.display(), e.source))?;
    println!("unwrapped {} → {}", scene.display(), output.display());
    println!(
        "  atlas {}×{} (relight_atlas_size, relight_uv_layout \"atlas\" in the scene's extras); {}",
        loaded.atlas.width, loaded.atlas.height, loaded.report.uv_layout
    );
    println!(
        "  TEXCOORD_1 on {} primitives: {} triangles; {} vertices, {} once split at chart seams{}",
        written.primitives,
        written.triangles,
        written.vertices_before,
        written.vertices_after,
        match written.copied_meshes {
            0 => String::new(),
            n => format!("; {n} meshes copied for the second and later nodes sharing a mesh"),
        }
    );
    for note in &written.image_notes {
        println!("  note: {note}");
    }
    if written.embedded_images > 0 {
        println!("  {} images embedded", written.embedded_images);
    }
    println!("  {} bytes", written.bytes.len());
    if !written.materials_reading_texcoord1.is_empty() {
        println!(
            "  warning: materials {} read TEXCOORD_1 for a texture; it now holds the light-map \
             UVs",
            written.materials_reading_texcoord1.join(", ")
        );
    }
    for note in &loaded.report.notes {
        println!("  note: {note}");
    }
    Ok(())
}

/// .glb or .gltf, by the output's extension.
fn container_of(output: &Path) -> Result<Container> {
    let extension = output
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase);
    match extension.as_deref() {
        Some("glb") => Ok(Container::Glb),
        Some("gltf") => Ok(Container::Gltf),
        _ => bail!(
            "{}: the output must end in .glb (binary glTF) or .gltf (glTF with the buffer \
             embedded)",
            output.display()
        ),
    }
}

/// The output's folder exists, and the output is not the input.
fn check_output(scene: &Path, output: &Path) -> Result<()> {
    let folder = match output.parent() {
        Some(dir) if !dir.as_os_str().is_empty() => dir,
        _ => Path::new("."),
    };
    if !folder.is_dir() {
        bail!(
            "{}: the output's folder {} does not exist",
            output.display(),
            folder.display()
        );
    }
    let same = match (scene.canonicalize(), output.canonicalize()) {
        (Ok(a), Ok(b)) => a == b,
        _ => false,
    };
    if same {
        bail!(
            "{} is the input scene; write the unwrapped file somewhere else (the input is \
             never overwritten)",
            output.display()
        );
    }
    Ok(())
}

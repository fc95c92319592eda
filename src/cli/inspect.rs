//! `relight inspect BAKE`: a bake's lights, objects, terms, memory per term kind and pruning.

use std::fmt::Write;
use std::path::Path;

use anyhow::Result;

use relight_core::bake::Bake;
use relight_core::store;

pub fn run(bake: &Path) -> Result<()> {
    let (baked, manifest) = store::load(bake)?;
    print!("{}", inspect_text(&baked, &manifest));
    Ok(())
}

fn inspect_text(baked: &Bake, manifest: &store::Manifest) -> String {
    let mut text = String::new();
    let block_bytes = baked.block_len() as u64 * 4;
    write_header(&mut text, baked, manifest);
    write_lights(&mut text, baked, block_bytes);
    write_objects(&mut text, baked);
    write_memory_by_kind(&mut text, baked, block_bytes);
    write_light_memory(&mut text, baked, block_bytes);
    write_pruning(&mut text, baked);
    let total: u64 = manifest.files.iter().map(|f| f.bytes).sum();
    let _ = writeln!(
        text,
        "on disk: {:.2} MiB in {} files",
        total as f64 / 1048576.0,
        manifest.files.len()
    );
    text
}

/// The bake's scene, atlas and options.
fn write_header(text: &mut String, baked: &Bake, manifest: &store::Manifest) {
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
}

/// Per light: its kind, whether it is static, and its terms, blocks and memory.
fn write_lights(text: &mut String, baked: &Bake, block_bytes: u64) {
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
}

/// Per toggleable object: its meshes and the terms that name it.
fn write_objects(text: &mut String, baked: &Bake) {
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
}

/// Terms, blocks and memory by the kind of condition the terms hold under, and the base map.
fn write_memory_by_kind(text: &mut String, baked: &Bake, block_bytes: u64) {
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
}

/// The memory of the direct light's term blocks, and what the bounced light holds.
fn write_light_memory(text: &mut String, baked: &Bake, block_bytes: u64) {
    let direct_bytes: u64 = baked
        .terms
        .iter()
        .map(|t| t.blocks.len() as u64)
        .sum::<u64>()
        .saturating_add(baked.base.len() as u64)
        * block_bytes;
    let _ = writeln!(
        text,
        "direct light: {:.2} MiB of term blocks",
        direct_bytes as f64 / 1048576.0
    );
    match &baked.indirect {
        Some(indirect) => {
            let field = &indirect.field;
            let _ = writeln!(
                text,
                "bounced light: {} bounces, {} cells of {}² texels, {} rays per cell, {} gather entries under {} conditions, {:.2} MiB (cells and stencils {:.2}, gather table {:.2})",
                indirect.bounces,
                field.cell_count(),
                field.cell_size,
                indirect.samples_per_cell,
                indirect.entries.len(),
                indirect.conditions.len(),
                indirect.data_bytes() as f64 / 1048576.0,
                indirect.field_bytes() as f64 / 1048576.0,
                indirect.table_bytes() as f64 / 1048576.0,
            );
        }
        None => {
            let _ = writeln!(text, "bounced light: none (baked with --bounces 0)");
        }
    }
}

/// What pruning dropped, and the error it allows.
fn write_pruning(text: &mut String, baked: &Bake) {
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
}

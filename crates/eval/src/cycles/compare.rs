//! The comparison against Cycles, one run of it as steps: the scene Cycles bakes, the
//! converged reference, relight's sweep against it (relight's curves), the per-chart channel
//! ratios, Cycles' own curve, and relight's time at each Cycles point's error.

use std::path::{Path, PathBuf};

use anyhow::{ensure, Context, Result};

use relight_core::bake::BakeOptions;
use relight_core::scene::{Scene, SceneOverrides};

use super::atlas_scene::write_atlas_scene;
use super::comparison::{CurvePoint, CyclesComparison};
use super::cycles_bake::{bake_seconds, light_arguments, path_arg, CyclesBake};
use super::equal_error::{equal_error, pareto_front};
use super::layout::CyclesLayout;
use super::options::CyclesOptions;
use super::per_mesh::{compare_per_mesh, resampled_onto_meshes, write_mapping};
use super::reference::{self, ATLAS_REFERENCE};
use super::spot_penumbra::spot_penumbra_texels;
use super::texel::LUX_PER_CYCLES_TEXEL;
use crate::chart_channels::{self, ChannelRatios};
use crate::measure::{alpha_coverage, compare_atlases, read_exr, read_same_size, EROSION};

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
    let baker = CyclesBake {
        options,
        scene: scene_cycles_bakes(layout, scene_path, scene, overrides, work, step)?,
        // The run's own resolution, also when a reused reference lists another.
        resolution: result.reference_resolution.to_string(),
        light_args: light_arguments(bounces),
    };

    step("Cycles: converged reference");
    let reference = reference::converged(&baker, work, &mut result)?;

    let mapping = work.join("mapping.json");
    if layout == CyclesLayout::PerMesh {
        write_mapping(scene, &mapping)?;
    }
    let excluded = excluded_texels(options, scene, bake, &mut result);
    let against = Against {
        reference: &reference,
        excluded: excluded.as_deref(),
    };
    relight_curves(options, relight, &mapping, &against, &mut result, step)?;

    // Per chart and channel: the service's sub-texel curve's most converged atlas, whose
    // direct light is nearest the reference's, so what differs is bounced light.
    let converged = relight
        .iter()
        .filter(|a| a.subsamples == service_subsamples)
        .max_by_key(|a| a.area_samples);
    if let (CyclesLayout::Atlas, Some(atlas)) = (layout, converged) {
        step("Cycles reference vs relight, per chart and channel");
        result.channels = chart_channel_ratios(scene, bake, atlas, &against)?;
        result.channels_of = format!(
            "{0}×{0} sub-texel, {1} area samples",
            atlas.subsamples, atlas.area_samples
        );
    }

    cycles_curve(&baker, work, &against, &mut result, step)?;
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

/// What every bake is compared with: the reference's folder, and the texels left out
/// (`--cycles-inner-cones`; None compares every covered texel).
struct Against<'a> {
    /// The converged reference's folder (`reference::converged`).
    reference: &'a Path,
    /// One flag per atlas texel, true where it is left out (`excluded_texels`).
    excluded: Option<&'a [bool]>,
}

/// The scene Cycles bakes: the input, or (atlas layout) the input with relight's atlas UVs,
/// written into `work` (a step of its own).
fn scene_cycles_bakes(
    layout: CyclesLayout,
    scene_path: &Path,
    scene: &Scene,
    overrides: &SceneOverrides,
    work: &Path,
    step: &mut dyn FnMut(&str),
) -> Result<PathBuf> {
    Ok(match layout {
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
    })
}

/// The texels `--cycles-inner-cones` leaves out of every comparison (`spot_penumbra_texels`),
/// with a note in `result` of how many; None without it.
fn excluded_texels(
    options: &CyclesOptions,
    scene: &Scene,
    bake: &BakeOptions,
    result: &mut CyclesComparison,
) -> Option<Vec<bool>> {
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
    excluded
}

/// relight's curves: every atlas of its sweep against the reference (a step each), one curve
/// per sub-texel count in `result.relight`, its points labelled by area samples.
fn relight_curves(
    options: &CyclesOptions,
    relight: &[RelightAtlas],
    mapping: &Path,
    against: &Against,
    result: &mut CyclesComparison,
    step: &mut dyn FnMut(&str),
) -> Result<()> {
    let reference = against.reference;
    for atlas in relight {
        step(&format!(
            "Cycles reference vs relight {} area samples, {}² sub-texel",
            atlas.area_samples, atlas.subsamples
        ));
        let (rel_rmse, ratio_of_means) = match options.layout {
            CyclesLayout::Atlas => compare_atlases(
                &atlas.exr,
                1.0,
                &reference.join(ATLAS_REFERENCE),
                LUX_PER_CYCLES_TEXEL,
                None,
                against.excluded,
            )?,
            CyclesLayout::PerMesh => {
                resampled_onto_meshes(options, &atlas.exr, mapping, reference)?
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
    Ok(())
}

/// The atlas layout's ratios of means of relight's `atlas` against the reference per chart,
/// mesh and colour channel, over chart interiors of the reference's coverage less the
/// excluded texels.
fn chart_channel_ratios(
    scene: &Scene,
    bake: &BakeOptions,
    atlas: &RelightAtlas,
    against: &Against,
) -> Result<Vec<ChannelRatios>> {
    let (width, height, r) = read_exr(&against.reference.join(ATLAS_REFERENCE))?;
    let c = read_same_size(&atlas.exr, (width, height))?;
    let mut covered = alpha_coverage(&r);
    if let Some(excluded) = against.excluded {
        for (covered, &excluded) in covered.iter_mut().zip(excluded.iter()) {
            *covered &= !excluded;
        }
    }
    let compared = chart_channels::interior_texels(&covered, width, height, EROSION);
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
    Ok(chart_channels::channel_ratios(
        scene,
        &texels,
        &c,
        &reference_lux,
        &compared,
    ))
}

/// Cycles' own curve: a bake at each of `options.samples` (a step each), compared with the
/// reference, into `result.cycles` and its command into `result.commands`.
fn cycles_curve(
    baker: &CyclesBake,
    work: &Path,
    against: &Against,
    result: &mut CyclesComparison,
    step: &mut dyn FnMut(&str),
) -> Result<()> {
    let layout = baker.options.layout;
    let reference = against.reference;
    for &samples in &baker.options.samples {
        step(&format!("Cycles: {samples} samples per texel"));
        let name = format!("cycles_{samples}spp");
        let mut args = baker.arguments(bake_target(layout, work, &name), samples);
        // Another seed than the reference's 0, so the two do not share samples.
        args.extend(["--seed".into(), "1".into()]);
        let (line, output) = baker.run(&args)?;
        result.commands.push(line);
        let seconds = bake_seconds(&output)?;
        let (rel_rmse, ratio_of_means) = match layout {
            CyclesLayout::Atlas => compare_atlases(
                &work.join(format!("{name}.exr")),
                1.0,
                &reference.join(ATLAS_REFERENCE),
                1.0,
                None,
                against.excluded,
            )?,
            CyclesLayout::PerMesh => compare_per_mesh(&work.join(&name), reference)?,
        };
        result.cycles.push(CurvePoint {
            label: samples.to_string(),
            seconds,
            rel_rmse,
            ratio_of_means,
        });
    }
    Ok(())
}

/// Where a bake named `name` goes in `work`: `--out NAME.exr` (atlas) or `--per-mesh NAME`.
fn bake_target(layout: CyclesLayout, work: &Path, name: &str) -> Vec<String> {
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
}

//! Time to a fixed error (criterion): how long the bake takes to reach a given relative RMSE,
//! by each route to it.
//!
//! For each case (scene, bounces, target error), every point of `relight eval`'s sweep (1, 2
//! and 4 sub-texel slots per side × 1 to 64 area samples) is baked once, untimed, and compared
//! with a converged reference of the initial state (eval's 4096 light samples per texel and its
//! seed, spread over 8×8 slots) by the Cycles comparison's measure: relative RMSE of luminance
//! over chart interiors, the texels the reference's raster covers, 2 eroded
//! (`eval::measure::compare_light_maps`). Every bake, the reference too,
//! spreads its slots over the texel's central half, as eval does when it compares with Cycles
//! (`CYCLES_TEXEL_FOOTPRINT`): the README's equal-error figures are read at that footprint. Then, per sub-texel count, the bake with the fewest
//! area samples that reaches the target is timed whole (`bake::bake`, every condition term,
//! both cores): `time_to_error/CASE/sN` for N×N slots. The fastest of them is the bake's time
//! to that error; the others show what the wrong sub-texel count costs at the same error.
//!
//! The errors are against relight's own reference: noise only. Bias (units, falloffs, the
//! texel's footprint) is what `relight eval --cycles-python` measures, against Cycles.
//!
//! Run: `cargo bench --bench error` (about five minutes here).

use std::hint::black_box;
use std::path::Path;
use std::time::Duration;

use criterion::{criterion_group, criterion_main, Criterion};
use relight_core::bake::{self, BakeOptions, TexelMap};
use relight_core::lightmap::LightMap;
use relight_core::scene::{load_scene, LightKind, Scene, SceneOverrides};
use relight_core::state::LightingState;
use relight_eval::cycles::CYCLES_TEXEL_FOOTPRINT;
use relight_eval::measure::compare_light_maps;
use relight_eval::{EvalOptions, Plan};

/// One bake-to-error case.
struct Case {
    name: &'static str,
    scene: Scene,
    bounces: u32,
    /// Relative RMSE to reach.
    target: f64,
}

fn scene_path(name: &str) -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("scenes")
        .join(name)
}

fn cases() -> Vec<Case> {
    let at_256 = SceneOverrides {
        atlas_size: Some(256),
        ..Default::default()
    };
    let cornell = load_scene(&scene_path("cornell.gltf"), &at_256).expect("cornell loads");
    let mut cornell_area = cornell.clone();
    cornell_area
        .lights
        .retain(|light| matches!(light.kind, LightKind::Area { .. }));
    // Gallery at 128²: its reference (7 lights at 4096 samples per texel) is the slow part.
    let at_128 = SceneOverrides {
        atlas_size: Some(128),
        ..Default::default()
    };
    let gallery = load_scene(&scene_path("gallery.gltf"), &at_128).expect("gallery loads");
    vec![
        Case {
            name: "cornell_area_direct",
            scene: cornell_area.clone(),
            bounces: 0,
            target: 0.02,
        },
        Case {
            name: "cornell_area_3_bounces",
            scene: cornell_area,
            bounces: 3,
            target: 0.03,
        },
        Case {
            name: "gallery_128_direct",
            scene: gallery,
            bounces: 0,
            target: 0.3,
        },
    ]
}

/// The options of one bake of the sweep: the plan's service bake at these sample counts.
fn options(plan: &Plan, subsamples: u32, area_samples: u32) -> BakeOptions {
    BakeOptions {
        subsamples,
        area_samples,
        directional_samples: area_samples,
        ..plan.bake.clone()
    }
}

/// Per sub-texel count, the fewest area samples of the sweep that reach `case.target` over
/// the `covered` texels' interiors, with the error they reach (printed with every point tried).
fn routes_to_target(
    case: &Case,
    plan: &Plan,
    reference: &LightMap,
    covered: &[bool],
) -> Vec<(u32, u32, f64)> {
    let initial = LightingState::initial(case.scene.lights.len(), case.scene.objects.len());
    let mut routes = Vec::new();
    for &subsamples in &plan.sweep_subsamples {
        let mut tried = Vec::new();
        let reached = plan.sweep_area_samples.iter().find_map(|&area_samples| {
            let light_map = bake::rebake(
                &case.scene,
                &options(plan, subsamples, area_samples),
                &initial,
            );
            let (error, _) =
                compare_light_maps(&light_map, reference, covered).expect("lit chart interiors");
            tried.push(format!("{area_samples}: {error:.4}"));
            (error <= case.target).then_some((subsamples, area_samples, error))
        });
        println!(
            "{}: {subsamples}×{subsamples} sub-texel, area samples → rel. RMSE: {}{}",
            case.name,
            tried.join(", "),
            if reached.is_none() {
                format!(" (target {} not reached)", case.target)
            } else {
                String::new()
            }
        );
        routes.extend(reached);
    }
    routes
}

fn time_to_error(c: &mut Criterion) {
    for case in cases() {
        let mut plan = Plan::new(&EvalOptions::default());
        plan.bake.bounces = case.bounces;
        plan.set_texel_footprint(CYCLES_TEXEL_FOOTPRINT);
        // Eval's reference samples (4096 per texel), spread over the most slots a bake takes.
        let reference_options = BakeOptions {
            subsamples: 8,
            area_samples: 64,
            directional_samples: 64,
            bounces: case.bounces,
            ..plan.reference.clone()
        };
        let initial = LightingState::initial(case.scene.lights.len(), case.scene.objects.len());
        let reference = bake::rebake(&case.scene, &reference_options, &initial);
        // The texels the reference's raster covers itself (not dilated into): its charts.
        let texels = TexelMap::build(&case.scene, &reference_options);
        let covered: Vec<bool> = (0..texels.source.len())
            .map(|texel| texels.source[texel] == texel as u32)
            .collect();
        let routes = routes_to_target(&case, &plan, &reference, &covered);
        if routes.is_empty() {
            println!(
                "{}: no point of the sweep reaches {}",
                case.name, case.target
            );
            continue;
        }
        let mut group = c.benchmark_group(format!("time_to_error/{}", case.name));
        group
            .sample_size(10)
            .measurement_time(Duration::from_secs(10))
            .warm_up_time(Duration::from_secs(1));
        for (subsamples, area_samples, error) in routes {
            println!(
                "{}: timing {subsamples}×{subsamples} sub-texel × {area_samples} area samples \
                 (rel. RMSE {error:.4} ≤ {})",
                case.name, case.target
            );
            let options = options(&plan, subsamples, area_samples);
            group.bench_function(format!("s{subsamples}"), |b| {
                b.iter(|| black_box(bake::bake(&case.scene, &options, &|_| {})))
            });
        }
        group.finish();
    }
}

criterion_group!(benches, time_to_error);
criterion_main!(benches);

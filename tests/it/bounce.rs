//! Bounced light where it can go wrong: the furnace (energy over many bounces), colour
//! bleeding, leaks through a wall one texel thick and across charts packed side by side, and
//! bounds: no negative, non-finite or runaway texel.
//!
//! Here: the scenes and measures the parts share, bounces 0 against more, and the bake's
//! progress. `energy`: the furnace and light exchanged between close plates;
//! `colour_bleeding`: a red wall's light on a white floor, and the Cornell box's colours;
//! `leaks`: thin walls, chart edges and corners; `gather_edges`: cells cut where what a
//! surface sees jumps.

mod changed_passes;
mod colour_bleeding;
mod energy;
mod gather_edges;
mod leaks;

use std::path::PathBuf;

use crate::support;

use relight_core::bake::{Bake, BakeOptions};
use relight_core::cache::{term_weights, Model, TileIndex};
use relight_core::compose;
use relight_core::lightmap::LightMap;
use relight_core::state::LightingState;
use relight_scenegen::{box_mesh, quad, room, DirectionalLight, SceneBuilder, Transform};

struct Case {
    _dir: tempfile::TempDir,
    path: PathBuf,
}

fn write(builder: &SceneBuilder) -> Case {
    let dir = support::temp_dir();
    let path = dir.path().join("case.gltf");
    builder.write_gltf(&path).expect("write case scene");
    Case { _dir: dir, path }
}

fn options(bounces: u32) -> BakeOptions {
    BakeOptions {
        subsamples: 1,
        area_samples: 16,
        bounces,
        indirect_samples: 128,
        indirect_cell: 4,
        ..BakeOptions::default()
    }
}

/// The initial state's light map, and its direct part alone.
fn total_and_direct(baked: &Bake) -> (LightMap, LightMap) {
    let index = TileIndex::new(baked);
    let state = LightingState::initial(baked.lights.len(), baked.objects.len());
    let total = compose::compose_state(baked, &index, &state, Model::Exact);
    let weights = term_weights(baked, &state, Model::Exact);
    let direct = compose::compose_atlas(baked, &index, &weights, &state.visible);
    for map in [&total, &direct] {
        assert!(
            map.rgba.iter().all(|v| v.is_finite() && *v >= 0.0),
            "negative or non-finite texel"
        );
    }
    (total, direct)
}

/// Texels owned by the mesh named `name`, with their UV in that mesh's own TEXCOORD_1.
fn mesh_texels(baked: &Bake, name: &str) -> Vec<(usize, [f32; 2])> {
    let mesh = baked
        .meshes
        .iter()
        .position(|m| m.name == name)
        .unwrap_or_else(|| panic!("no mesh {name}")) as u32;
    let [su, sv, ou, ov] = baked.meshes[mesh as usize].uv_scale_offset;
    let width = baked.atlas.width as usize;
    baked
        .texel_mesh
        .iter()
        .enumerate()
        .filter(|(_, &m)| m == mesh)
        .map(|(texel, _)| {
            let x = ((texel % width) as f32 + 0.5) / baked.atlas.width as f32;
            let y = ((texel / width) as f32 + 0.5) / baked.atlas.height as f32;
            (texel, [(x - ou) / su, (y - ov) / sv])
        })
        .collect()
}

fn rgb(map: &LightMap, texel: usize) -> [f32; 3] {
    [
        map.rgba[texel * 4],
        map.rgba[texel * 4 + 1],
        map.rgba[texel * 4 + 2],
    ]
}

/// The six inner faces of a `size` room (floor at y = 0) moved by `offset`, as meshes and
/// nodes named `{prefix}floor`, `{prefix}ceiling`, … of `material`.
fn add_room(
    builder: &mut SceneBuilder,
    prefix: &str,
    size: [f32; 3],
    offset: [f32; 3],
    material: relight_scenegen::MaterialId,
) {
    let faces = room(size);
    for (name, mut mesh) in [
        ("floor", faces.floor),
        ("ceiling", faces.ceiling),
        ("back", faces.back),
        ("front", faces.front),
        ("left", faces.left),
        ("right", faces.right),
    ] {
        for p in &mut mesh.positions {
            for (coordinate, shift) in p.iter_mut().zip(offset) {
                *coordinate += shift;
            }
        }
        let name = format!("{prefix}{name}");
        let mesh = builder.mesh(name.clone(), &mesh, material);
        builder.node(name, mesh, Transform::IDENTITY, None);
    }
}

/// A sun over a floor with a box: the box's shadowed faces get bounced light only, and the
/// bake with `--bounces 0` has none of it (direct light is unchanged by bounces).
#[test]
fn bounces_zero_is_direct_light_only_and_bounces_add_to_it() {
    let mut builder = SceneBuilder::new();
    let white = builder.material("white", [0.8, 0.8, 0.8, 1.0]);
    let floor = builder.mesh("floor", &quad(6.0, 6.0), white);
    builder.node("floor", floor, Transform::IDENTITY, None);
    let cube = builder.mesh("cube", &box_mesh([1.0, 1.0, 1.0]), white);
    builder.node("cube", cube, Transform::at([0.0, 0.5, 0.0]), None);
    builder.directional_light(
        "sun",
        &DirectionalLight {
            color: [1.0; 3],
            illuminance_lux: 1000.0,
            direction: [-1.0, -0.5, 0.0],
        },
        None,
    );
    let case = write(&builder);
    let scene = support::load(&case.path, 64, 16);
    let direct_only = support::bake_scene(&scene, &options(0));
    let bounced = support::bake_scene(&scene, &options(2));
    assert!(direct_only.indirect.is_none());
    let (total0, direct0) = total_and_direct(&direct_only);
    let (total2, direct2) = total_and_direct(&bounced);
    assert_eq!(total0.rgba, direct0.rgba, "bounces 0 adds nothing");
    assert_eq!(
        direct0.rgba, direct2.rgba,
        "bounces leave direct light as it was"
    );
    let gained: f32 = mesh_texels(&bounced, "cube")
        .iter()
        .map(|&(t, _)| rgb(&total2, t)[1] - rgb(&direct2, t)[1])
        .sum();
    assert!(gained > 0.0, "the cube gets bounced light from the floor");
}

/// The bake reports exactly `progress_units` of progress, with bounces and without.
#[test]
fn progress_adds_up_to_its_units() {
    let scene = support::load(&support::repo_path("scenes/cornell.gltf"), 32, 8);
    for bounces in [0, 2] {
        let options = BakeOptions {
            subsamples: 1,
            area_samples: 1,
            indirect_samples: 4,
            bounces,
            ..BakeOptions::default()
        };
        let done = std::sync::atomic::AtomicU64::new(0);
        relight_core::bake::bake(&scene, &options, &|n| {
            done.fetch_add(n, std::sync::atomic::Ordering::Relaxed);
        });
        assert_eq!(
            done.into_inner(),
            relight_core::bake::progress_units(&scene, &options),
            "bounces {bounces}"
        );
    }
}

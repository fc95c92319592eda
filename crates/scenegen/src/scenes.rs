//! The two scenes the project ships, built in code so they can be regenerated exactly:
//!
//! - `cornell`: a closed 5 m room with coloured side walls, an emissive ceiling panel, a point
//!   lamp, a spot and four toggleable boxes whose shadows overlap; per-mesh square light-map
//!   UVs (the baker packs them).
//! - `gallery`: a 24 × 6 × 14 m hall lit by a static sun through a window, three lamps, two
//!   spots and two emissive panels, with 26 toggleable objects arranged to make shadows
//!   overlap (occluders in a row, clusters under an area light, a nested display group);
//!   one shared 1024² light-map atlas.

use super::builder::{DirectionalLight, MaterialId, NodeId, PointLight, SceneBuilder, SpotLight};
use super::shapes::{box_mesh, quad_facing, room, wall_with_opening};
use super::transform::Transform;
use anyhow::Result;
use serde_json::{json, Value};

/// Node extras marking a mesh node as an object that can be shown or hidden.
pub fn toggleable_extras() -> Option<Value> {
    Some(json!({"relight_toggleable": true}))
}

/// Node extras marking a light as static (it never changes, so it may be baked into B).
pub fn static_extras() -> Option<Value> {
    Some(json!({"relight_static": true}))
}

const WARM_WHITE: [f32; 3] = [1.0, 0.85, 0.65];
const LAMP_COLOR: [f32; 3] = [1.0, 0.9, 0.75];
const WHITE: [f32; 3] = [1.0, 1.0, 1.0];

/// A box of `size` standing on the floor (or on whatever is at `base_y`) at `(x, z)`,
/// turned `degrees` about its vertical axis.
pub(crate) fn standing(size: [f32; 3], x: f32, base_y: f32, z: f32, degrees: f32) -> Transform {
    Transform::at([x, base_y + 0.5 * size[1], z]).rotated_y(degrees.to_radians())
}

/// Adds a box mesh and the node showing it; mesh and node share `name`.
pub(crate) fn add_box(
    scene: &mut SceneBuilder,
    name: &str,
    size: [f32; 3],
    material: MaterialId,
    transform: Transform,
    extras: Option<Value>,
) -> NodeId {
    let mesh = scene.mesh(name, &box_mesh(size), material);
    scene.node(name, mesh, transform, extras)
}

/// Size of the Cornell room's cube, in metres.
pub const CORNELL_SIZE: f32 = 5.0;

/// The Cornell-style test room. Nodes:
/// `room_floor`, `room_ceiling`, `room_back`, `room_front`, `room_left` (red),
/// `room_right` (green); the area light `ceiling`; lights `lamp` and `spot`; toggleable
/// boxes `box_a` … `box_d`.
pub fn cornell() -> SceneBuilder {
    let mut scene = SceneBuilder::new();
    scene.scene_extras(json!({"relight_atlas_size": 512, "relight_tile_size": 32}));

    let wall = scene.material("wall_white", [0.7, 0.7, 0.7, 1.0]);
    let floor = scene.material("floor_grey", [0.5, 0.5, 0.5, 1.0]);
    let red = scene.material("wall_red", [0.63, 0.065, 0.05, 1.0]);
    let green = scene.material("wall_green", [0.14, 0.45, 0.091, 1.0]);
    // Luminance 5000 × WARM_WHITE cd/m² (≈ 4300 cd/m² luma) over 1.44 m² at 4.95 m: the
    // floor below gets ≈ 250 lux.
    let panel = scene.emissive_material(
        "ceiling_panel",
        [0.8, 0.8, 0.8, 1.0],
        WARM_WHITE,
        5000.0,
        false,
    );
    let box_grey = scene.material("box_grey", [0.72, 0.72, 0.72, 1.0]);
    let box_blue = scene.material("box_blue", [0.45, 0.55, 0.75, 1.0]);
    let box_ochre = scene.material("box_ochre", [0.8, 0.65, 0.35, 1.0]);

    let s = CORNELL_SIZE;
    let surfaces = room([s, s, s]);
    for (name, mesh, material) in [
        ("room_floor", &surfaces.floor, floor),
        ("room_ceiling", &surfaces.ceiling, wall),
        ("room_back", &surfaces.back, wall),
        ("room_front", &surfaces.front, wall),
        ("room_left", &surfaces.left, red),
        ("room_right", &surfaces.right, green),
    ] {
        let mesh = scene.mesh(name, mesh, material);
        scene.node(name, mesh, Transform::IDENTITY, None);
    }

    let panel_mesh = scene.mesh("ceiling", &quad_facing(1.2, 1.2, [0.0, -1.0, 0.0]), panel);
    scene.node(
        "ceiling",
        panel_mesh,
        Transform::at([0.0, s - 0.05, 0.0]),
        None,
    );

    scene.point_light(
        "lamp",
        &PointLight {
            color: LAMP_COLOR,
            intensity_cd: 1500.0,
            range: None,
            position: [-1.9, 3.5, -1.7],
        },
        None,
    );
    let spot_position = [1.9, 4.6, 1.9];
    let spot_target = [-0.15, 0.0, -0.1];
    scene.spot_light(
        "spot",
        &SpotLight {
            color: WHITE,
            intensity_cd: 4000.0,
            range: Some(12.0),
            position: spot_position,
            direction: [0, 1, 2].map(|k| spot_target[k] - spot_position[k]),
            inner_cone: 0.3,
            outer_cone: 0.5,
        },
        None,
    );

    // Four boxes around the room's centre. box_a (tall) and box_b lie on one line from the
    // lamp, so behind box_b the lamp's shadow rays cross both.
    let boxes = [
        ("box_a", [0.6, 2.2, 0.6], -0.7, -0.6, 20.0, box_grey),
        ("box_b", [0.9, 0.9, 0.9], 0.5, 0.5, -15.0, box_blue),
        ("box_c", [0.5, 0.5, 0.5], -0.6, 0.6, 10.0, box_ochre),
        ("box_d", [0.4, 1.3, 0.4], 0.7, -0.7, 35.0, box_grey),
    ];
    for (name, size, x, z, degrees, material) in boxes {
        add_box(
            &mut scene,
            name,
            size,
            material,
            standing(size, x, 0.0, z, degrees),
            toggleable_extras(),
        );
    }
    scene
}

/// Size of the gallery hall `[X, Y, Z]`, in metres.
pub const GALLERY_SIZE: [f32; 3] = [24.0, 6.0, 14.0];
/// The window in the back wall (z = -7): `[x0, y0, x1, y1]` in world x and y.
pub const GALLERY_WINDOW: [f32; 4] = [-3.0, 2.0, 3.0, 4.5];
/// Direction the sun's light travels in.
pub const GALLERY_SUN_DIRECTION: [f32; 3] = [0.25, -0.6, 0.76];
/// Light-map atlas of the gallery: size, and the free texels between charts.
pub const GALLERY_ATLAS_SIZE: u32 = 1024;
pub const GALLERY_CHART_GAP_TEXELS: u32 = 4;
const _: () = assert!(
    GALLERY_CHART_GAP_TEXELS >= 3,
    "charts need at least 3 texels between them"
);

/// The gallery hall. Lights: `sun` (static), `lamp_row`, `lamp_west`, `lamp_east`,
/// `spot_display`, `spot_sculpture`, and the emissive panels `panel_west` and `panel_east`
/// (double-sided). Toggleable: `row_1` … `row_5`, `cluster_1` … `cluster_4`,
/// `hanging_1` … `hanging_3`, `plinth_sun`, `sculpture_sun`, `plinth_1` … `plinth_4`,
/// `sculpture_1` … `sculpture_4`, and in the group `display_group` (with the nested
/// `display_subgroup`) `display_plinth`, `display_sculpture`, `display_top`, `display_side`.
/// Static: `bench_1` … `bench_3` and the `room_*` surfaces. Fails only if the atlas cannot
/// be packed.
pub fn gallery() -> Result<SceneBuilder> {
    let mut scene = SceneBuilder::new();
    scene.scene_extras(json!({"relight_atlas_size": GALLERY_ATLAS_SIZE, "relight_tile_size": 32}));
    // The order of these steps is the order of the file's materials, meshes, nodes and lights.
    let materials = gallery_materials(&mut scene);
    gallery_hall(&mut scene, &materials)?;
    gallery_lights(&mut scene, &materials);
    gallery_sun_patch(&mut scene, &materials);
    gallery_row(&mut scene, &materials);
    gallery_cluster(&mut scene, &materials);
    gallery_hanging(&mut scene, &materials);
    gallery_plinths(&mut scene, &materials);
    gallery_display(&mut scene, &materials);
    gallery_benches(&mut scene, &materials);
    scene.pack_shared_atlas(GALLERY_ATLAS_SIZE, GALLERY_CHART_GAP_TEXELS)?;
    Ok(scene)
}

/// The gallery's materials, made in this order (their indices are part of the file).
struct GalleryMaterials {
    wall: MaterialId,
    floor: MaterialId,
    plinth: MaterialId,
    terracotta: MaterialId,
    bronze: MaterialId,
    blue: MaterialId,
    marble: MaterialId,
    wood: MaterialId,
    panel_west: MaterialId,
    panel_east: MaterialId,
}

fn gallery_materials(scene: &mut SceneBuilder) -> GalleryMaterials {
    let wall = scene.material("wall_white", [0.7, 0.7, 0.7, 1.0]);
    let floor = scene.material("floor_grey", [0.5, 0.5, 0.5, 1.0]);
    let plinth = scene.material("plinth_white", [0.85, 0.85, 0.82, 1.0]);
    let terracotta = scene.material("terracotta", [0.7, 0.35, 0.2, 1.0]);
    let bronze = scene.material("bronze", [0.55, 0.4, 0.2, 1.0]);
    let blue = scene.material("blue", [0.25, 0.35, 0.6, 1.0]);
    let marble = scene.material("marble", [0.8, 0.78, 0.75, 1.0]);
    let wood = scene.material("bench_wood", [0.45, 0.3, 0.18, 1.0]);
    // 3000 cd/m² over 2.88 m² at 5.95 m: ≈ 250 lux below (red channel).
    let panel_west = scene.emissive_material(
        "panel_west",
        [0.8, 0.8, 0.8, 1.0],
        WARM_WHITE,
        3000.0,
        false,
    );
    // Hanging at 4.2 m, lit on both faces: 2000 cd/m² over 2 m² gives ≈ 240 lux 4.2 m below.
    let panel_east =
        scene.emissive_material("panel_east", [0.8, 0.8, 0.8, 1.0], WHITE, 2000.0, true);

    GalleryMaterials {
        wall,
        floor,
        plinth,
        terracotta,
        bronze,
        blue,
        marble,
        wood,
        panel_west,
        panel_east,
    }
}

/// The hall's six surfaces; the back wall has the window.
fn gallery_hall(scene: &mut SceneBuilder, m: &GalleryMaterials) -> Result<()> {
    let [width, height, depth] = GALLERY_SIZE;
    let surfaces = room(GALLERY_SIZE);
    for (name, mesh, material) in [
        ("room_floor", &surfaces.floor, m.floor),
        ("room_ceiling", &surfaces.ceiling, m.wall),
        ("room_front", &surfaces.front, m.wall),
        ("room_left", &surfaces.left, m.wall),
        ("room_right", &surfaces.right, m.wall),
    ] {
        let mesh = scene.mesh(name, mesh, material);
        scene.node(name, mesh, Transform::IDENTITY, None);
    }
    let [wx0, wy0, wx1, wy1] = GALLERY_WINDOW;
    let back = wall_with_opening(
        width,
        height,
        [wx0 + 0.5 * width, wy0, wx1 + 0.5 * width, wy1],
    )?;
    let back = scene.mesh("room_back", &back, m.wall);
    scene.node(
        "room_back",
        back,
        Transform::at([0.0, 0.0, -0.5 * depth]),
        None,
    );

    Ok(())
}

/// The sun (static), three lamps, two spots, and the two emissive panels.
fn gallery_lights(scene: &mut SceneBuilder, m: &GalleryMaterials) {
    let height = GALLERY_SIZE[1];
    scene.directional_light(
        "sun",
        &DirectionalLight {
            color: [1.0, 0.95, 0.85],
            illuminance_lux: 2000.0,
            direction: GALLERY_SUN_DIRECTION,
        },
        static_extras(),
    );
    for (name, intensity_cd, position) in [
        ("lamp_row", 200.0, [4.0, 4.0, 4.0]),
        ("lamp_west", 250.0, [-9.5, 4.5, 4.0]),
        ("lamp_east", 250.0, [9.5, 4.5, -4.5]),
    ] {
        let light = PointLight {
            color: LAMP_COLOR,
            intensity_cd,
            range: None,
            position,
        };
        scene.point_light(name, &light, None);
    }
    for (name, intensity_cd, position, target, inner_cone, outer_cone) in [
        (
            "spot_display",
            600.0,
            [0.5, 5.6, 6.5],
            [-2.0, 0.75, 3.5],
            0.25,
            0.45,
        ),
        (
            "spot_sculpture",
            500.0,
            [-8.0, 5.6, -3.0],
            [-10.5, 1.2, -5.5],
            0.2,
            0.4,
        ),
    ] {
        let light = SpotLight {
            color: WHITE,
            intensity_cd,
            range: Some(15.0),
            position,
            direction: [0, 1, 2].map(|k| target[k] - position[k]),
            inner_cone,
            outer_cone,
        };
        scene.spot_light(name, &light, None);
    }
    let panel = scene.mesh(
        "panel_west",
        &quad_facing(2.4, 1.2, [0.0, -1.0, 0.0]),
        m.panel_west,
    );
    scene.node(
        "panel_west",
        panel,
        Transform::at([-7.0, height - 0.05, 0.0]),
        None,
    );
    let panel = scene.mesh(
        "panel_east",
        &quad_facing(2.0, 1.0, [0.0, -1.0, 0.0]),
        m.panel_east,
    );
    scene.node("panel_east", panel, Transform::at([6.0, 4.2, -2.5]), None);
}

/// A plinth and a sculpture in the sun patch below the window.
fn gallery_sun_patch(scene: &mut SceneBuilder, m: &GalleryMaterials) {
    // In the sun patch below the window.
    let size = [0.6, 1.0, 0.6];
    add_box(
        scene,
        "plinth_sun",
        size,
        m.plinth,
        standing(size, 1.0, 0.0, -3.0, 0.0),
        toggleable_extras(),
    );
    let size = [0.35, 0.6, 0.35];
    let on_top = standing(size, 1.0, 1.0, -3.0, 30.0);
    add_box(
        scene,
        "sculpture_sun",
        size,
        m.bronze,
        on_top,
        toggleable_extras(),
    );
}

/// Five pillars in a row behind lamp_row: one shadow ray crosses them all.
fn gallery_row(scene: &mut SceneBuilder, m: &GalleryMaterials) {
    // A row of pillars leading away from lamp_row, shorter the farther they stand: behind the
    // row, one shadow ray from the floor to the lamp crosses all five.
    for (k, height) in [2.5, 2.2, 1.9, 1.6, 1.3].into_iter().enumerate() {
        let size = [0.4, height, 0.4];
        let x = 6.0 + 0.6 * k as f32;
        let name = format!("row_{}", k + 1);
        add_box(
            scene,
            &name,
            size,
            m.marble,
            standing(size, x, 0.0, 4.0, 0.0),
            toggleable_extras(),
        );
    }
}

/// A tight cluster under panel_west, whose penumbrae overlap.
fn gallery_cluster(scene: &mut SceneBuilder, m: &GalleryMaterials) {
    // A tight cluster under panel_west: its penumbrae overlap.
    for (name, size, x, z, degrees, material) in [
        ("cluster_1", [0.5, 1.2, 0.5], -7.4, -0.35, 0.0, m.terracotta),
        ("cluster_2", [0.6, 0.8, 0.6], -6.6, -0.3, 25.0, m.blue),
        ("cluster_3", [0.4, 1.6, 0.4], -7.2, 0.45, 10.0, m.marble),
        ("cluster_4", [0.7, 0.5, 0.5], -6.4, 0.6, -30.0, m.bronze),
    ] {
        add_box(
            scene,
            name,
            size,
            material,
            standing(size, x, 0.0, z, degrees),
            toggleable_extras(),
        );
    }
}

/// Three objects hanging in the air below panel_east.
fn gallery_hanging(scene: &mut SceneBuilder, m: &GalleryMaterials) {
    // Objects hanging in the air below panel_east.
    for (name, size, center, degrees, material) in [
        (
            "hanging_1",
            [0.5, 0.5, 0.5],
            [5.6, 3.0, -2.7],
            15.0,
            m.terracotta,
        ),
        (
            "hanging_2",
            [0.4, 0.8, 0.4],
            [6.5, 2.8, -2.2],
            -20.0,
            m.blue,
        ),
        (
            "hanging_3",
            [0.6, 0.3, 0.6],
            [6.1, 3.5, -3.3],
            40.0,
            m.marble,
        ),
    ] {
        let transform = Transform::at(center).rotated_y(f32::to_radians(degrees));
        add_box(scene, name, size, material, transform, toggleable_extras());
    }
}

/// Four plinths with sculptures along the side walls.
fn gallery_plinths(scene: &mut SceneBuilder, m: &GalleryMaterials) {
    // Plinths with sculptures along the side walls.
    for (k, (x, z, sculpture_size, degrees, material)) in [
        (-10.5, -5.5, [0.3, 0.7, 0.3], 20.0, m.bronze),
        (-10.5, 5.5, [0.45, 0.45, 0.45], 45.0, m.terracotta),
        (10.5, -5.5, [0.25, 0.9, 0.25], 10.0, m.marble),
        (10.5, 1.0, [0.5, 0.3, 0.35], -25.0, m.blue),
    ]
    .into_iter()
    .enumerate()
    {
        let size = [0.6, 1.0, 0.6];
        let name = format!("plinth_{}", k + 1);
        add_box(
            scene,
            &name,
            size,
            m.plinth,
            standing(size, x, 0.0, z, 0.0),
            toggleable_extras(),
        );
        let name = format!("sculpture_{}", k + 1);
        let on_top = standing(sculpture_size, x, 1.0, z, degrees);
        add_box(
            scene,
            &name,
            sculpture_size,
            material,
            on_top,
            toggleable_extras(),
        );
    }
}

/// The display group: nested, turned and scaled groups of boxes.
fn gallery_display(scene: &mut SceneBuilder, m: &GalleryMaterials) {
    // A display: a turned and scaled group holding a m.plinth, two sculptures and a nested,
    // turned and scaled subgroup with a non-uniformly scaled box.
    let group_transform = Transform::at([-2.0, 0.0, 3.5])
        .rotated_y(30f32.to_radians())
        .scaled([1.25; 3]);
    let group = scene.group("display_group", group_transform, None);
    let size = [1.6, 0.6, 0.8];
    let child = add_box(
        scene,
        "display_plinth",
        size,
        m.plinth,
        standing(size, 0.0, 0.0, 0.0, 0.0),
        toggleable_extras(),
    );
    scene.child_of(group, child);
    let size = [0.4, 0.9, 0.4];
    let child = add_box(
        scene,
        "display_sculpture",
        size,
        m.bronze,
        standing(size, -0.4, 0.6, 0.0, 45.0),
        toggleable_extras(),
    );
    scene.child_of(group, child);
    let size = [0.5, 0.4, 0.5];
    let child = add_box(
        scene,
        "display_side",
        size,
        m.terracotta,
        standing(size, 1.3, 0.0, 0.5, 15.0),
        toggleable_extras(),
    );
    scene.child_of(group, child);
    let subgroup_transform = Transform::at([0.4, 0.6, 0.0])
        .rotated_y((-20f32).to_radians())
        .scaled([0.8; 3]);
    let subgroup = scene.group("display_subgroup", subgroup_transform, None);
    scene.child_of(group, subgroup);
    let top_transform = Transform::at([0.0, 0.3, 0.0]).scaled([1.0, 2.0, 1.0]);
    let child = add_box(
        scene,
        "display_top",
        [0.3, 0.3, 0.3],
        m.blue,
        top_transform,
        toggleable_extras(),
    );
    scene.child_of(subgroup, child);
}

/// Three static benches.
fn gallery_benches(scene: &mut SceneBuilder, m: &GalleryMaterials) {
    // Static benches.
    let size = [2.0, 0.45, 0.5];
    for (name, x, z, degrees) in [
        ("bench_1", 3.0, -1.6, 0.0),
        ("bench_2", -4.0, 1.5, 90.0),
        ("bench_3", 8.0, 0.5, 0.0),
    ] {
        add_box(
            scene,
            name,
            size,
            m.wood,
            standing(size, x, 0.0, z, degrees),
            None,
        );
    }
}

#[cfg(test)]
mod tests {
    use super::super::test_support::{ParsedNode, ParsedScene};
    use super::*;
    use glam::Vec3;
    use std::collections::HashSet;

    fn names(parsed: &ParsedScene) -> HashSet<&str> {
        parsed.nodes.iter().map(|n| n.name.as_str()).collect()
    }

    fn toggleable_names(parsed: &ParsedScene) -> Vec<&str> {
        parsed
            .nodes
            .iter()
            .filter(|n| parsed.is_toggleable(n))
            .map(|n| n.name.as_str())
            .collect()
    }

    fn light_type<'a>(parsed: &'a ParsedScene, name: &str) -> &'a str {
        parsed.light(name).0["type"].as_str().expect("type")
    }

    /// Mesh nodes that are solid objects (not room surfaces or panels).
    fn objects(parsed: &ParsedScene) -> Vec<&ParsedNode> {
        parsed
            .nodes
            .iter()
            .filter(|n| {
                n.mesh.is_some()
                    && !n.name.starts_with("room_")
                    && !n.name.starts_with("panel")
                    && n.name != "ceiling"
            })
            .collect()
    }

    /// Floor points on a grid over `[x0, x1] × [z0, z1]`.
    fn floor_grid(x0: f32, x1: f32, z0: f32, z1: f32, steps: usize) -> Vec<Vec3> {
        let mut points = Vec::new();
        for i in 0..=steps {
            for j in 0..=steps {
                let x = x0 + (x1 - x0) * i as f32 / steps as f32;
                let z = z0 + (z1 - z0) * j as f32 / steps as f32;
                points.push(Vec3::new(x, 1e-3, z));
            }
        }
        points
    }

    /// The largest number of `candidates` that one shadow ray from the floor to `light`
    /// crosses, over the points of a floor grid not covered by an object.
    fn most_occluders_on_one_ray(
        parsed: &ParsedScene,
        light: Vec3,
        candidates: &[&str],
        grid: &[Vec3],
    ) -> usize {
        let objects = objects(parsed);
        grid.iter()
            .filter(|&&p| !objects.iter().any(|n| parsed.contains(n, p)))
            .map(|&p| {
                candidates
                    .iter()
                    .filter(|name| parsed.segment_crosses(parsed.node(name), p, light))
                    .count()
            })
            .max()
            .unwrap_or(0)
    }

    /// Solid objects neither stick out of the room nor into each other (their world bounds
    /// may touch, as a sculpture on a plinth does).
    fn assert_objects_fit(parsed: &ParsedScene, room: [f32; 3]) {
        let objects = objects(parsed);
        let bounds: Vec<(Vec3, Vec3)> = objects.iter().map(|n| parsed.world_bounds(n)).collect();
        let room_min = Vec3::new(-0.5 * room[0], 0.0, -0.5 * room[2]);
        let room_max = Vec3::new(0.5 * room[0], room[1], 0.5 * room[2]);
        for (node, (lo, hi)) in objects.iter().zip(&bounds) {
            assert!(
                lo.cmpge(room_min - 1e-4).all() && hi.cmple(room_max + 1e-4).all(),
                "{} leaves the room",
                node.name
            );
        }
        for i in 0..objects.len() {
            for j in i + 1..objects.len() {
                let (alo, ahi) = bounds[i];
                let (blo, bhi) = bounds[j];
                let overlap = ahi.min(bhi) - alo.max(blo);
                assert!(
                    overlap.min_element() <= 1e-4,
                    "{} and {} intersect ({overlap:?})",
                    objects[i].name,
                    objects[j].name
                );
            }
        }
    }

    fn assert_accepted_by_gltf_crate(scene: &SceneBuilder) {
        let (text, bin) = scene.to_gltf_json(None).expect("valid");
        let glb = super::super::glb::glb_bytes(&text, &bin);
        let document = gltf::Gltf::from_slice(&glb).expect("gltf crate accepts it");
        for mesh in document.meshes() {
            for primitive in mesh.primitives() {
                assert!(
                    primitive.get(&gltf::Semantic::TexCoords(1)).is_some(),
                    "{:?} lacks TEXCOORD_1",
                    mesh.name()
                );
            }
        }
    }

    #[test]
    fn cornell_holds_the_named_lights_and_objects() {
        let scene = cornell();
        assert_accepted_by_gltf_crate(&scene);
        let parsed = ParsedScene::new(&scene);
        assert_eq!(
            parsed.json["scenes"][0]["extras"],
            json!({"relight_atlas_size": 512, "relight_tile_size": 32})
        );
        let all = names(&parsed);
        assert_eq!(all.len(), parsed.nodes.len(), "node names are unique");
        for name in [
            "room_floor",
            "room_ceiling",
            "room_back",
            "room_front",
            "room_left",
            "room_right",
            "ceiling",
            "lamp",
            "spot",
        ] {
            assert!(all.contains(name), "{name}");
        }
        assert_eq!(
            toggleable_names(&parsed),
            ["box_a", "box_b", "box_c", "box_d"]
        );

        let (lamp, lamp_at, _) = parsed.light("lamp");
        assert_eq!(lamp["type"], "point");
        let lamp_cd = lamp["intensity"].as_f64().expect("intensity");
        assert!((1000.0..=2000.0).contains(&lamp_cd));
        assert!((lamp_at.y - 3.5).abs() < 0.2);
        let (spot, spot_at, spot_dir) = parsed.light("spot");
        assert_eq!(spot["type"], "spot");
        assert_eq!(spot["intensity"], 4000.0);
        assert_eq!(spot["range"], 12.0);
        assert_eq!(
            spot["spot"],
            json!({"innerConeAngle": 0.3, "outerConeAngle": 0.5})
        );
        // The spot is aimed at the floor between the boxes, and all boxes are in its cone.
        let t = -spot_at.y / spot_dir.y;
        let hit = spot_at + t * spot_dir;
        assert!(
            hit.x.abs() < 0.5 && hit.z.abs() < 0.5,
            "spot aims at {hit:?}"
        );
        for name in ["box_a", "box_b", "box_c", "box_d"] {
            let center = parsed.node(name).world.transform_point3(Vec3::ZERO);
            let angle = (center - spot_at).normalize().dot(spot_dir).acos();
            assert!(angle < 0.5, "{name} outside the spot cone ({angle} rad)");
        }

        // The area light: single-sided emissive quad facing down just below the ceiling.
        let panel = parsed.node("ceiling");
        let mesh = &parsed.json["meshes"][panel.mesh.expect("mesh")];
        let material = &parsed.json["materials"][mesh["primitives"][0]["material"]
            .as_u64()
            .expect("material") as usize];
        assert!(material.get("doubleSided").is_none());
        let strength = material["extensions"]["KHR_materials_emissive_strength"]["emissiveStrength"]
            .as_f64()
            .expect("strength") as f32;
        let factor: Vec<f32> = material["emissiveFactor"]
            .as_array()
            .expect("emissive")
            .iter()
            .map(|v| v.as_f64().expect("f") as f32)
            .collect();
        let (lo, hi) = parsed.world_bounds(panel);
        assert!((hi.y - lo.y).abs() < 1e-6 && hi.y < CORNELL_SIZE && hi.y > CORNELL_SIZE - 0.2);
        let normal = parsed.accessor_f32(
            mesh["primitives"][0]["attributes"]["NORMAL"]
                .as_u64()
                .expect("normal") as usize,
        );
        assert_eq!(&normal[..3], &[0.0, -1.0, 0.0]);
        // Irradiance at the floor centre from the panel (red channel), by numeric integration
        // of L·cosθ·cosθ'/d² over the panel: "a few hundred lux".
        let luminance = factor[0] * strength;
        let steps = 40;
        let (mut irradiance, cell) = (
            0.0f32,
            (hi.x - lo.x) * (hi.z - lo.z) / (steps * steps) as f32,
        );
        for i in 0..steps {
            for j in 0..steps {
                let p = Vec3::new(
                    lo.x + (hi.x - lo.x) * (i as f32 + 0.5) / steps as f32,
                    hi.y,
                    lo.z + (hi.z - lo.z) * (j as f32 + 0.5) / steps as f32,
                );
                let cos = p.y / p.length();
                irradiance += luminance * cos * cos / p.length_squared() * cell;
            }
        }
        assert!(
            (150.0..=500.0).contains(&irradiance),
            "floor gets {irradiance} lux"
        );

        assert_objects_fit(&parsed, [CORNELL_SIZE; 3]);
        // Behind box_b, one shadow ray to the lamp passes through box_a and box_b.
        let grid = floor_grid(-2.4, 2.4, -2.4, 2.4, 96);
        let boxes = ["box_a", "box_b", "box_c", "box_d"];
        assert!(most_occluders_on_one_ray(&parsed, lamp_at, &boxes, &grid) >= 2);
    }

    #[test]
    fn gallery_holds_the_named_lights_and_objects() {
        let scene = gallery().expect("gallery builds");
        assert_accepted_by_gltf_crate(&scene);
        let parsed = ParsedScene::new(&scene);
        assert_eq!(
            parsed.json["scenes"][0]["extras"],
            json!({"relight_atlas_size": 1024, "relight_tile_size": 32})
        );
        let all = names(&parsed);
        assert_eq!(all.len(), parsed.nodes.len(), "node names are unique");

        let lights = parsed.json["extensions"]["KHR_lights_punctual"]["lights"]
            .as_array()
            .expect("lights");
        let emissive_nodes: Vec<&str> = ["panel_west", "panel_east"]
            .into_iter()
            .filter(|n| all.contains(n))
            .collect();
        assert!(lights.len() + emissive_nodes.len() >= 8);
        assert_eq!(light_type(&parsed, "sun"), "directional");
        assert_eq!(parsed.node("sun").extras, json!({"relight_static": true}));
        assert_eq!(parsed.light("sun").0["intensity"], 2000.0);
        for name in ["lamp_row", "lamp_west", "lamp_east"] {
            assert_eq!(light_type(&parsed, name), "point");
        }
        for name in ["spot_display", "spot_sculpture"] {
            assert_eq!(light_type(&parsed, name), "spot");
        }
        let double_sided: Vec<bool> = emissive_nodes
            .iter()
            .map(|name| {
                let mesh = parsed.node(name).mesh.expect("mesh");
                let material = parsed.json["meshes"][mesh]["primitives"][0]["material"]
                    .as_u64()
                    .expect("material");
                let material = &parsed.json["materials"][material as usize];
                assert!(material["emissiveFactor"].is_array());
                material["doubleSided"] == json!(true)
            })
            .collect();
        assert_eq!(double_sided, [false, true]);

        let toggleable = toggleable_names(&parsed);
        assert!(toggleable.len() >= 24, "{} toggleable", toggleable.len());
        for name in ["bench_1", "bench_2", "bench_3"] {
            assert!(!parsed.is_toggleable(parsed.node(name)));
        }
        // The display group nests two levels deep under turned, scaled parents.
        let top = parsed.node("display_top");
        let subgroup = parsed.node_index("display_subgroup");
        let group = parsed.node_index("display_group");
        assert_eq!(top.parent, Some(subgroup));
        assert_eq!(parsed.nodes[subgroup].parent, Some(group));
        assert!(
            parsed.json["nodes"][group]["scale"].is_array()
                && parsed.json["nodes"][group]["rotation"].is_array()
        );
        // display_top sits on the display plinth.
        let (top_lo, _) = parsed.world_bounds(top);
        let (_, plinth_hi) = parsed.world_bounds(parsed.node("display_plinth"));
        assert!(
            (top_lo.y - plinth_hi.y).abs() < 1e-4,
            "{top_lo:?} vs {plinth_hi:?}"
        );

        assert_objects_fit(&parsed, GALLERY_SIZE);

        // One shadow ray from the floor to lamp_row crosses all five pillars of the row.
        let (_, lamp_row, _) = parsed.light("lamp_row");
        let row = ["row_1", "row_2", "row_3", "row_4", "row_5"];
        let grid = floor_grid(8.0, 11.0, 3.5, 4.5, 60);
        assert_eq!(most_occluders_on_one_ray(&parsed, lamp_row, &row, &grid), 5);

        // Several objects stand under panel_west, within its footprint grown by a metre.
        let (panel_lo, panel_hi) = parsed.world_bounds(parsed.node("panel_west"));
        let under = objects(&parsed)
            .into_iter()
            .filter(|n| {
                let c = n.world.transform_point3(Vec3::ZERO);
                c.x > panel_lo.x - 1.0
                    && c.x < panel_hi.x + 1.0
                    && c.z > panel_lo.z - 1.0
                    && c.z < panel_hi.z + 1.0
            })
            .count();
        assert!(under >= 4, "{under} objects under panel_west");

        // The sun comes in through the window: the floor around plinth_sun sees the sky
        // through the opening, and the plinth stands in that patch.
        let (_, _, sun) = parsed.light("sun");
        assert!(sun.y < 0.0 && sun.z > 0.0);
        let [wx0, wy0, wx1, wy1] = GALLERY_WINDOW;
        let through_window = |p: Vec3| {
            let t = (-0.5 * GALLERY_SIZE[2] - p.z) / -sun.z;
            let q = p - t * sun;
            t > 0.0 && q.x > wx0 && q.x < wx1 && q.y > wy0 && q.y < wy1
        };
        let sunlit = floor_grid(-12.0, 12.0, -7.0, 7.0, 96)
            .into_iter()
            .filter(|&p| through_window(p))
            .count();
        assert!(sunlit > 100, "only {sunlit} sunlit floor samples");
        let (lo, hi) = parsed.world_bounds(parsed.node("plinth_sun"));
        assert!(through_window(Vec3::new(
            0.5 * (lo.x + hi.x),
            hi.y,
            0.5 * (lo.z + hi.z)
        )));
    }

    #[test]
    fn gallery_charts_share_one_atlas_without_overlap() {
        let scene = gallery().expect("gallery builds");
        let gap = GALLERY_CHART_GAP_TEXELS as f32 / GALLERY_ATLAS_SIZE as f32;
        let mut charts = Vec::new();
        for (mesh_index, mesh) in scene.meshes().enumerate() {
            for chart in mesh.uv1_charts() {
                let mut lo = [f32::INFINITY; 2];
                let mut hi = [f32::NEG_INFINITY; 2];
                for k in chart.vertices.clone() {
                    let uv = mesh.uv1[k as usize];
                    for axis in 0..2 {
                        assert!((0.0..=1.0).contains(&uv[axis]));
                        lo[axis] = lo[axis].min(uv[axis]);
                        hi[axis] = hi[axis].max(uv[axis]);
                    }
                }
                // The border keeps the gap too.
                assert!(
                    lo[0] >= gap - 1e-6
                        && lo[1] >= gap - 1e-6
                        && hi[0] <= 1.0 - gap + 1e-6
                        && hi[1] <= 1.0 - gap + 1e-6
                );
                charts.push((mesh_index, lo, hi));
            }
        }
        assert!(charts.len() > 150, "{} charts", charts.len());
        for (i, (am, alo, ahi)) in charts.iter().enumerate() {
            for (bm, blo, bhi) in &charts[i + 1..] {
                let x = (blo[0] - ahi[0]).max(alo[0] - bhi[0]);
                let y = (blo[1] - ahi[1]).max(alo[1] - bhi[1]);
                assert!(
                    x.max(y) >= gap - 1e-6,
                    "charts of meshes {am} and {bm} are {} texels apart",
                    x.max(y) * GALLERY_ATLAS_SIZE as f32
                );
            }
        }
    }

    #[test]
    fn cornell_meshes_fill_their_own_squares() {
        let scene = cornell();
        for (mesh_index, mesh) in scene.meshes().enumerate() {
            assert_eq!(mesh.uv1.len(), mesh.positions.len());
            assert!(mesh.uv1.iter().flatten().all(|v| (0.0..=1.0).contains(v)));
            let spread = |axis: usize| {
                let values = mesh.uv1.iter().map(|uv| uv[axis]);
                values.clone().fold(f32::NEG_INFINITY, f32::max)
                    - values.fold(f32::INFINITY, f32::min)
            };
            assert!(
                spread(0) > 0.9 && spread(1) > 0.9,
                "mesh {mesh_index} does not fill its square"
            );
        }
        assert_eq!(scene.meshes().count(), 11);
    }

    #[test]
    fn scenes_are_deterministic() {
        let a = cornell().to_gltf_json(Some("a.bin")).expect("valid");
        let b = cornell().to_gltf_json(Some("a.bin")).expect("valid");
        assert!(a == b);
        let a = gallery().and_then(|g| g.to_gltf_json(None)).expect("valid");
        let b = gallery().and_then(|g| g.to_gltf_json(None)).expect("valid");
        assert!(a == b);
    }
}

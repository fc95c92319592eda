//! `atrium`: the scale scene, generated on demand (never checked in at full size). An
//! open-roofed courtyard with two colonnades of round columns joined by arches, planters of
//! foliage cards down the middle, four walls and a subdivided floor; lit by a sun through the
//! open roof, point lamps, two spots and an emissive panel. Only the walls carry TEXCOORD_1,
//! so the loader unwraps every other mesh (and repacks the walls' charts with them): curved
//! surfaces (columns, arches), thin ones (cards) and many small parts.
//!
//! `AtriumSize::FULL` has 268 k triangles in 124 meshes (`cargo run -p relight-scenegen
//! --release -- atrium OUT.glb`); `AtriumSize::SMALL` is the same scene in a few thousand
//! triangles, for tests.

use super::builder::{DirectionalLight, MaterialId, PointLight, SceneBuilder, SpotLight};
use super::marks::{static_extras, toggleable_extras};
use super::procedural::{arch, cylinder, foliage_cards, ground_grid, Scatter};
use super::shapes::{box_mesh, quad_facing, room, MeshData};
use super::transform::Transform;
use anyhow::Result;
use serde_json::json;

/// How finely the atrium is built.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct AtriumSize {
    /// Arches per colonnade (columns per colonnade: one more).
    pub bays: u32,
    /// Quads around a column.
    pub column_sides: u32,
    /// Quads up a column.
    pub column_rings: u32,
    /// Steps along an arch's half circle.
    pub arch_segments: u32,
    /// Cards per plant (two triangles by two).
    pub cards_per_plant: u32,
    /// Floor quads along X and Z.
    pub floor_cells: [u32; 2],
}

impl AtriumSize {
    /// 268 234 triangles, 124 meshes: the scale test.
    pub const FULL: AtriumSize = AtriumSize {
        bays: 11,
        column_sides: 48,
        column_rings: 64,
        arch_segments: 96,
        cards_per_plant: 400,
        floor_cells: [160, 120],
    };
    /// The same scene in about four thousand triangles.
    pub const SMALL: AtriumSize = AtriumSize {
        bays: 2,
        column_sides: 12,
        column_rings: 4,
        arch_segments: 8,
        cards_per_plant: 24,
        floor_cells: [8, 6],
    };
}

/// Courtyard width (X), wall height, depth (Z), in metres.
const SIZE: [f32; 3] = [40.0, 12.0, 30.0];
const COLUMN_HEIGHT: f32 = 7.0;
const COLUMN_RADIUS: f32 = 0.45;
/// The colonnades run along X at z = ±`COLONNADE_Z`.
const COLONNADE_Z: f32 = 8.0;
const COLONNADE_LENGTH: f32 = 34.0;

fn without_uv1(mut mesh: MeshData) -> MeshData {
    mesh.uv1.clear();
    mesh.charts.clear();
    mesh
}

/// The atrium at `size` (see the module docs for what it holds).
pub fn atrium(size: AtriumSize) -> Result<SceneBuilder> {
    let mut scene = SceneBuilder::new();
    scene.scene_extras(json!({"relight_atlas_size": 2048, "relight_tile_size": 32}));
    // The order of these steps is the order of the file's materials, meshes, nodes and lights.
    let materials = atrium_materials(&mut scene);
    atrium_floor_and_walls(&mut scene, size, &materials);
    atrium_colonnades(&mut scene, size, &materials);
    atrium_planters(&mut scene, size, &materials);
    atrium_panel(&mut scene, &materials);
    atrium_lights(&mut scene);
    Ok(scene)
}

/// The atrium's materials, made in this order (their indices are part of the file).
struct AtriumMaterials {
    stone: MaterialId,
    floor_tile: MaterialId,
    plaster: MaterialId,
    leaf: MaterialId,
    clay: MaterialId,
    panel: MaterialId,
}

fn atrium_materials(scene: &mut SceneBuilder) -> AtriumMaterials {
    let stone = scene.material("stone", [0.72, 0.68, 0.6, 1.0]);
    let floor_tile = scene.material("floor_tile", [0.45, 0.42, 0.38, 1.0]);
    let plaster = scene.material("plaster", [0.8, 0.78, 0.72, 1.0]);
    let leaf = scene.material("leaf", [0.2, 0.45, 0.15, 1.0]);
    let clay = scene.material("clay", [0.6, 0.3, 0.18, 1.0]);
    // 2000 cd/m² over 6 m²: ≈ 120 lux 5 m in front of it.
    let panel = scene.emissive_material(
        "panel",
        [0.8, 0.8, 0.8, 1.0],
        [1.0, 0.95, 0.85],
        2000.0,
        false,
    );
    AtriumMaterials {
        stone,
        floor_tile,
        plaster,
        leaf,
        clay,
        panel,
    }
}

/// The subdivided floor and the four walls, the only meshes that keep TEXCOORD_1; no roof.
fn atrium_floor_and_walls(scene: &mut SceneBuilder, size: AtriumSize, m: &AtriumMaterials) {
    let [width, _, depth] = SIZE;
    let floor = scene.mesh(
        "floor",
        &ground_grid(width, depth, size.floor_cells),
        m.floor_tile,
    );
    scene.node("floor", floor, Transform::IDENTITY, None);
    let walls = room(SIZE);
    for (name, mesh) in [
        ("wall_back", &walls.back),
        ("wall_front", &walls.front),
        ("wall_left", &walls.left),
        ("wall_right", &walls.right),
    ] {
        let mesh = scene.mesh(name, mesh, m.plaster);
        scene.node(name, mesh, Transform::IDENTITY, None);
    }
}

/// The two colonnades: round columns on square bases, joined by arches.
fn atrium_colonnades(scene: &mut SceneBuilder, size: AtriumSize, m: &AtriumMaterials) {
    let columns = size.bays + 1;
    let spacing = COLONNADE_LENGTH / size.bays as f32;
    let column = cylinder(
        COLUMN_RADIUS,
        COLUMN_HEIGHT,
        size.column_sides,
        size.column_rings,
    );
    let base = without_uv1(box_mesh([1.2, 0.5, 1.2]));
    let bay_arch = arch(spacing, 0.5, 0.9, size.arch_segments);
    for (row, z) in [("n", -COLONNADE_Z), ("s", COLONNADE_Z)] {
        for i in 0..columns {
            let x = -0.5 * COLONNADE_LENGTH + spacing * i as f32;
            let name = format!("column_{row}{i}");
            let mesh = scene.mesh(name.as_str(), &column, m.stone);
            scene.node(name.as_str(), mesh, Transform::at([x, 0.5, z]), None);
            let name = format!("base_{row}{i}");
            let mesh = scene.mesh(name.as_str(), &base, m.stone);
            scene.node(name.as_str(), mesh, Transform::at([x, 0.25, z]), None);
            if i + 1 < columns {
                let name = format!("arch_{row}{i}");
                let mesh = scene.mesh(name.as_str(), &bay_arch, m.stone);
                let at = [x + 0.5 * spacing, 0.5 + COLUMN_HEIGHT, z];
                scene.node(name.as_str(), mesh, Transform::at(at), None);
            }
        }
    }
}

/// Planters with plants down the middle, between the colonnades; every third toggleable.
fn atrium_planters(scene: &mut SceneBuilder, size: AtriumSize, m: &AtriumMaterials) {
    let columns = size.bays + 1;
    let spacing = COLONNADE_LENGTH / size.bays as f32;
    let mut scatter = Scatter::new(2017);
    let planter = without_uv1(box_mesh([1.0, 0.6, 1.0]));
    for (row, z) in [("n", -3.0f32), ("s", 3.0)] {
        for i in 0..columns {
            let x = -0.5 * COLONNADE_LENGTH + spacing * i as f32;
            let extras = (i % 3 == 1).then(toggleable_extras).flatten();
            let name = format!("planter_{row}{i}");
            let mesh = scene.mesh(name.as_str(), &planter, m.clay);
            scene.node(name.as_str(), mesh, Transform::at([x, 0.3, z]), None);
            let name = format!("plant_{row}{i}");
            let cards = foliage_cards(size.cards_per_plant, 0.4, 2.2, &mut scatter);
            let mesh = scene.mesh(name.as_str(), &cards, m.leaf);
            scene.node(name.as_str(), mesh, Transform::at([x, 0.6, z]), extras);
        }
    }
}

/// The emissive panel on the back wall.
fn atrium_panel(scene: &mut SceneBuilder, m: &AtriumMaterials) {
    let depth = SIZE[2];
    let panel_mesh = without_uv1(quad_facing(4.0, 1.5, [0.0, 0.0, 1.0]));
    let panel_mesh = scene.mesh("panel", &panel_mesh, m.panel);
    scene.node(
        "panel",
        panel_mesh,
        Transform::at([0.0, 6.0, -0.5 * depth + 0.05]),
        None,
    );
}

/// The sun (static) through the open roof, four point lamps down the middle, and two spots
/// on the side walls.
fn atrium_lights(scene: &mut SceneBuilder) {
    let [width, height, _] = SIZE;
    scene.directional_light(
        "sun",
        &DirectionalLight {
            color: [1.0, 0.95, 0.85],
            illuminance_lux: 20000.0,
            direction: [0.4, -1.0, 0.3],
        },
        static_extras(),
    );
    for (i, x) in [-12.0f32, -4.0, 4.0, 12.0].into_iter().enumerate() {
        scene.point_light(
            format!("lamp_{i}"),
            &PointLight {
                color: [1.0, 0.85, 0.65],
                intensity_cd: 800.0,
                range: None,
                position: [x, 4.5, 0.0],
            },
            None,
        );
    }
    for (name, x) in [
        ("spot_west", -0.5 * width + 1.0),
        ("spot_east", 0.5 * width - 1.0),
    ] {
        scene.spot_light(
            name,
            &SpotLight {
                color: [1.0, 1.0, 1.0],
                intensity_cd: 5000.0,
                range: None,
                position: [x, 0.8 * height, 0.0],
                direction: [-x.signum(), -0.6, 0.0],
                inner_cone: 0.3,
                outer_cone: 0.5,
            },
            None,
        );
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn counts(scene: &SceneBuilder) -> (usize, usize, usize) {
        let meshes: Vec<&MeshData> = scene.meshes().collect();
        let triangles = meshes.iter().map(|m| m.triangle_count()).sum();
        let with_uv1 = meshes.iter().filter(|m| !m.uv1.is_empty()).count();
        (meshes.len(), triangles, with_uv1)
    }

    #[test]
    fn the_full_atrium_is_the_size_the_scale_test_asks_for() {
        let (meshes, triangles, with_uv1) = counts(&atrium(AtriumSize::FULL).expect("builds"));
        assert!(meshes >= 100, "{meshes} meshes");
        assert!(triangles >= 250_000, "{triangles} triangles");
        assert_eq!(with_uv1, 4, "only the walls keep TEXCOORD_1");
    }

    #[test]
    fn the_small_atrium_writes_a_valid_file() {
        let scene = atrium(AtriumSize::SMALL).expect("builds");
        let (meshes, triangles, _) = counts(&scene);
        assert!(triangles < 5_000, "{triangles} triangles");
        assert_eq!(meshes, 1 + 4 + 3 * 2 + 3 * 2 + 2 * 2 + 3 * 2 * 2 + 1);
        let bytes = scene.to_glb_bytes().expect("writes");
        let gltf = gltf::Gltf::from_slice(&bytes).expect("a valid GLB");
        assert_eq!(gltf.document.meshes().count(), meshes);
        assert_eq!(
            gltf.document
                .nodes()
                .filter(|n| n.extras().is_some() && n.mesh().is_some())
                .count(),
            2,
            "plants n1 and s1 are toggleable"
        );
    }
}

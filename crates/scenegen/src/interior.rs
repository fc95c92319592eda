//! `interior`: the big scene of issue 23's goal 5, generated on demand (never checked in at
//! full size). A floor of rooms on a grid, each room closed (floor, ceiling, four walls) with
//! a doorway to each neighbour, lit by one pendant lamp of limited range under its ceiling,
//! and furnished with **instanced** meshes: every table, chair, shelf, shade and sculpture is
//! one glTF mesh shown by many nodes. No mesh carries TEXCOORD_1: the loader unwraps every
//! instance into its own charts, on as many atlas pages as the density asks for.
//!
//! `InteriorSize::FULL` has 64 rooms, 64 lights, 40 toggleable objects (32 sculptures and the
//! 8 tables of one row) and 1 364 096 triangles (`cargo run -p relight-scenegen --release --
//! interior OUT.glb`); `InteriorSize::SMALL` is four rooms of low-poly furniture, for tests.

use super::builder::{MaterialId, MeshId, PointLight, SceneBuilder};
use super::light_colors::{LAMP_COLOR, WARM_WHITE, WHITE};
use super::marks::toggleable_extras;
use super::shapes::{box_mesh, quad_facing, wall_with_opening, MeshData};
use super::transform::Transform;
use anyhow::Result;
use glam::Vec3;
use serde_json::json;

/// How large and how finely the interior is built.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct InteriorSize {
    /// Rooms along X and along Z.
    pub rooms: [u32; 2],
    /// Quads around and up a sculpture (a lathed vase).
    pub sculpture: [u32; 2],
    /// Quads around and up a table's or a chair's leg.
    pub leg: [u32; 2],
}

impl InteriorSize {
    /// 64 rooms, 1 364 096 triangles: the big scene.
    pub const FULL: InteriorSize = InteriorSize {
        rooms: [8, 8],
        sculpture: [96, 64],
        leg: [24, 8],
    };
    /// Four rooms in a few thousand triangles.
    pub const SMALL: InteriorSize = InteriorSize {
        rooms: [2, 2],
        sculpture: [12, 4],
        leg: [6, 1],
    };
}

/// A room's inner side (X and Z) and height, in metres.
const ROOM: f32 = 6.0;
const HEIGHT: f32 = 3.2;
/// Half a wall's thickness: each room's faces stand this far inside its cell of the grid.
const HALF_WALL: f32 = 0.05;
/// A doorway's width and height, centred in its wall (so the two faces of a shared wall
/// open at the same place).
const DOORWAY: [f32; 2] = [1.0, 2.2];
/// A pendant's luminous intensity (cd) and its range (m): it reaches the next rooms through
/// the doorways, not the whole floor.
const LAMP_CD: f32 = 600.0;
const LAMP_RANGE: f32 = 10.0;

/// The interior at `size` (see the module docs for what it holds).
pub fn interior(size: InteriorSize) -> Result<SceneBuilder> {
    let mut scene = SceneBuilder::new();
    scene.scene_extras(json!({"relight_atlas_size": 2048, "relight_tile_size": 32}));
    let materials = InteriorMaterials::new(&mut scene);
    let shell = ShellMeshes::new(&mut scene, &materials)?;
    let furniture = Furniture::new(&mut scene, size, &materials);
    let [rooms_x, rooms_z] = size.rooms;
    for i in 0..rooms_x {
        for j in 0..rooms_z {
            let room = Room { i, j, size };
            room.shell(&mut scene, &shell);
            room.furnish(&mut scene, &furniture);
            room.lamp(&mut scene);
        }
    }
    Ok(scene)
}

/// The interior's materials, made in this order (their indices are part of the file).
struct InteriorMaterials {
    floor: MaterialId,
    plaster: MaterialId,
    ceiling: MaterialId,
    wood: MaterialId,
    fabric: MaterialId,
    glaze_red: MaterialId,
    glaze_blue: MaterialId,
    shade: MaterialId,
}

impl InteriorMaterials {
    fn new(scene: &mut SceneBuilder) -> Self {
        InteriorMaterials {
            floor: scene.material("oak_floor", [0.55, 0.4, 0.25, 1.0]),
            plaster: scene.material("plaster", [0.8, 0.78, 0.72, 1.0]),
            ceiling: scene.material("ceiling", [0.85, 0.85, 0.85, 1.0]),
            wood: scene.material("walnut", [0.35, 0.22, 0.14, 1.0]),
            fabric: scene.material("fabric", [0.2, 0.35, 0.55, 1.0]),
            glaze_red: scene.material("glaze_red", [0.75, 0.15, 0.1, 1.0]),
            glaze_blue: scene.material("glaze_blue", [0.1, 0.25, 0.7, 1.0]),
            shade: scene.material("shade", [0.9, 0.88, 0.8, 1.0]),
        }
    }
}

/// A mesh without TEXCOORD_1 (the loader unwraps each of its instances).
fn unwrapped(mut mesh: MeshData) -> MeshData {
    mesh.uv1.clear();
    mesh.charts.clear();
    mesh
}

/// `parts` moved by their offsets and joined into one mesh, without TEXCOORD_1.
fn joined(parts: &[(MeshData, [f32; 3])]) -> MeshData {
    let mut mesh = MeshData::default();
    for (part, offset) in parts {
        let base = mesh.positions.len() as u32;
        let offset = Vec3::from(*offset);
        mesh.positions.extend(
            part.positions
                .iter()
                .map(|p| (Vec3::from(*p) + offset).to_array()),
        );
        mesh.normals.extend_from_slice(&part.normals);
        mesh.uv0.extend_from_slice(&part.uv0);
        mesh.indices.extend(part.indices.iter().map(|i| i + base));
    }
    mesh
}

/// A vase: a surface of revolution (`procedural::lathe`) of radius
/// r(y) = r₀ · (1 + 0.35 sin(2π y / h) − 0.25 y / h) from y = 0 to h = `height`.
fn vase(radius: f32, height: f32, sides: u32, rings: u32) -> MeshData {
    let tau = std::f32::consts::TAU;
    let r = |y: f32| radius * (1.0 + 0.35 * (tau * y / height).sin() - 0.25 * y / height);
    let dr = |y: f32| radius * (0.35 * tau / height * (tau * y / height).cos() - 0.25 / height);
    super::procedural::lathe(height, sides, rings, &r, &dr)
}

/// A leg: an upright cylinder (see `procedural::cylinder`).
fn leg(radius: f32, height: f32, size: InteriorSize) -> MeshData {
    super::procedural::cylinder(radius, height, size.leg[0], size.leg[1])
}

/// The meshes every room's shell shares: a floor, a ceiling, a plain wall and a wall with a
/// doorway (each instanced four times per room at most).
struct ShellMeshes {
    floor: MeshId,
    ceiling: MeshId,
    wall: MeshId,
    doorway: MeshId,
}

impl ShellMeshes {
    fn new(scene: &mut SceneBuilder, m: &InteriorMaterials) -> Result<Self> {
        let side = ROOM - 2.0 * HALF_WALL;
        let floor = unwrapped(quad_facing(side, side, [0.0, 1.0, 0.0]));
        let ceiling = unwrapped(quad_facing(side, side, [0.0, -1.0, 0.0]));
        // Both walls face +Z from z = 0, x ∈ [-side/2, side/2], y ∈ [0, HEIGHT].
        let wall = unwrapped(quad_facing(side, HEIGHT, [0.0, 0.0, 1.0]));
        let [door_width, door_height] = DOORWAY;
        let opening = [
            0.5 * (side - door_width),
            0.0,
            0.5 * (side + door_width),
            door_height,
        ];
        let doorway = unwrapped(wall_with_opening(side, HEIGHT, opening)?);
        Ok(ShellMeshes {
            floor: scene.mesh("floor", &floor, m.floor),
            ceiling: scene.mesh("ceiling", &ceiling, m.ceiling),
            // quad_facing is centred on y = 0; the wall's node lifts it by HEIGHT / 2.
            wall: scene.mesh("wall", &wall, m.plaster),
            doorway: scene.mesh("wall_doorway", &doorway, m.plaster),
        })
    }
}

/// The furniture meshes, each shown in every room.
struct Furniture {
    table: MeshId,
    chair: MeshId,
    shelf: MeshId,
    shade: MeshId,
    sculptures: [MeshId; 2],
}

impl Furniture {
    fn new(scene: &mut SceneBuilder, size: InteriorSize, m: &InteriorMaterials) -> Self {
        let table_leg = leg(0.03, 0.72, size);
        let table = joined(&[
            (box_mesh([1.6, 0.06, 0.9]), [0.0, 0.75, 0.0]),
            (table_leg.clone(), [0.72, 0.0, 0.38]),
            (table_leg.clone(), [-0.72, 0.0, 0.38]),
            (table_leg.clone(), [0.72, 0.0, -0.38]),
            (table_leg, [-0.72, 0.0, -0.38]),
        ]);
        let chair_leg = leg(0.02, 0.45, size);
        let chair = joined(&[
            (box_mesh([0.45, 0.05, 0.45]), [0.0, 0.475, 0.0]),
            (box_mesh([0.45, 0.5, 0.04]), [0.0, 0.75, -0.2]),
            (chair_leg.clone(), [0.2, 0.0, 0.2]),
            (chair_leg.clone(), [-0.2, 0.0, 0.2]),
            (chair_leg.clone(), [0.2, 0.0, -0.2]),
            (chair_leg, [-0.2, 0.0, -0.2]),
        ]);
        let shelf = unwrapped(box_mesh([1.2, 1.8, 0.35]));
        let shade = unwrapped(super::procedural::cylinder(0.22, 0.18, 48, 6));
        let [sides, rings] = size.sculpture;
        let sculpture = vase(0.3, 1.4, sides, rings);
        Furniture {
            table: scene.mesh("table", &table, m.wood),
            chair: scene.mesh("chair", &chair, m.fabric),
            shelf: scene.mesh("shelf", &shelf, m.wood),
            shade: scene.mesh("shade", &shade, m.shade),
            sculptures: [
                scene.mesh("sculpture_red", &sculpture, m.glaze_red),
                scene.mesh("sculpture_blue", &sculpture, m.glaze_blue),
            ],
        }
    }
}

/// Room (i, j) of the grid: x ∈ [i·ROOM, (i + 1)·ROOM], z ∈ [j·ROOM, (j + 1)·ROOM].
struct Room {
    i: u32,
    j: u32,
    size: InteriorSize,
}

impl Room {
    fn name(&self, what: &str) -> String {
        format!("{what}_{}_{}", self.i, self.j)
    }

    fn centre(&self) -> [f32; 3] {
        [
            (self.i as f32 + 0.5) * ROOM,
            0.0,
            (self.j as f32 + 0.5) * ROOM,
        ]
    }

    fn at(&self, dx: f32, y: f32, dz: f32) -> Transform {
        let [x, _, z] = self.centre();
        Transform::at([x + dx, y, z + dz])
    }

    /// Floor, ceiling and four inward walls; a wall shared with a neighbour has a doorway.
    fn shell(&self, scene: &mut SceneBuilder, shell: &ShellMeshes) {
        let [rooms_x, rooms_z] = self.size.rooms;
        scene.node(
            self.name("floor"),
            shell.floor,
            self.at(0.0, 0.0, 0.0),
            None,
        );
        let ceiling = self.at(0.0, HEIGHT, 0.0);
        scene.node(self.name("ceiling"), shell.ceiling, ceiling, None);
        let inner = 0.5 * ROOM - HALF_WALL;
        // (name, has a neighbour, offset of the wall from the centre, rotation about +Y that
        // turns +Z into the wall's inward normal).
        let walls = [
            ("wall_n", self.j > 0, [0.0, -inner], 0.0f32),
            (
                "wall_s",
                self.j + 1 < rooms_z,
                [0.0, inner],
                std::f32::consts::PI,
            ),
            (
                "wall_w",
                self.i > 0,
                [-inner, 0.0],
                std::f32::consts::FRAC_PI_2,
            ),
            (
                "wall_e",
                self.i + 1 < rooms_x,
                [inner, 0.0],
                -std::f32::consts::FRAC_PI_2,
            ),
        ];
        for (name, shared, [dx, dz], angle) in walls {
            let (mesh, y) = if shared {
                (shell.doorway, 0.0)
            } else {
                (shell.wall, 0.5 * HEIGHT)
            };
            scene.node(
                self.name(name),
                mesh,
                self.at(dx, y, dz).rotated_y(angle),
                None,
            );
        }
    }

    /// A table with four chairs, a shelf on the north wall, a sculpture in a corner (every
    /// other room's toggleable; the tables of row j = 0 too) and the lamp's shade.
    fn furnish(&self, scene: &mut SceneBuilder, f: &Furniture) {
        let table_extras = (self.j == 0).then(toggleable_extras).flatten();
        scene.node(
            self.name("table"),
            f.table,
            self.at(0.3, 0.0, 0.4),
            table_extras,
        );
        for (k, (dx, dz, angle)) in [
            (0.3, -0.25, 0.0f32),
            (0.3, 1.05, std::f32::consts::PI),
            (-0.75, 0.4, std::f32::consts::FRAC_PI_2),
            (1.35, 0.4, -std::f32::consts::FRAC_PI_2),
        ]
        .into_iter()
        .enumerate()
        {
            let at = self.at(dx, 0.0, dz).rotated_y(angle);
            scene.node(self.name(&format!("chair{k}")), f.chair, at, None);
        }
        let shelf = self.at(-1.6, 0.9, -0.5 * ROOM + HALF_WALL + 0.2);
        scene.node(self.name("shelf"), f.shelf, shelf, None);
        let parity = ((self.i + self.j) % 2) as usize;
        let sculpture_extras = (parity == 0).then(toggleable_extras).flatten();
        let corner = self.at(1.9, 0.0, -1.9);
        scene.node(
            self.name("sculpture"),
            f.sculptures[parity],
            corner,
            sculpture_extras,
        );
        let shade = self.at(0.0, HEIGHT - 0.6, 0.0);
        scene.node(self.name("shade"), f.shade, shade, None);
    }

    /// The pendant: a point light just under its shade, of limited range, its colour
    /// changing from room to room.
    fn lamp(&self, scene: &mut SceneBuilder) {
        let colors = [WARM_WHITE, LAMP_COLOR, WHITE];
        let color = colors[((self.i * 3 + self.j) % 3) as usize];
        let [x, _, z] = self.centre();
        scene.point_light(
            self.name("lamp"),
            &PointLight {
                color,
                intensity_cd: LAMP_CD,
                range: Some(LAMP_RANGE),
                position: [x, HEIGHT - 0.7, z],
            },
            None,
        );
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn triangles(scene: &SceneBuilder) -> usize {
        let gltf = gltf::Gltf::from_slice(&scene.to_glb_bytes().expect("writes")).expect("GLB");
        gltf.document
            .nodes()
            .filter_map(|n| n.mesh())
            .flat_map(|m| m.primitives())
            .map(|p| p.indices().map_or(0, |a| a.count() / 3))
            .sum()
    }

    #[test]
    fn the_full_interior_is_the_size_goal_5_asks_for() {
        let scene = interior(InteriorSize::FULL).expect("builds");
        let bytes = scene.to_glb_bytes().expect("writes");
        let gltf = gltf::Gltf::from_slice(&bytes).expect("a valid GLB");
        let toggleable = gltf
            .document
            .nodes()
            .filter(|n| n.extras().is_some() && n.mesh().is_some())
            .count();
        assert!(toggleable >= 32, "{toggleable} toggleable objects");
        let lights = gltf
            .document
            .nodes()
            .filter(|n| n.light().is_some())
            .count();
        assert!(lights >= 64, "{lights} lights");
        assert!(
            gltf.document.meshes().count() < 16,
            "furniture is instanced"
        );
        let instanced: usize = triangles(&scene);
        assert!(instanced >= 1_000_000, "{instanced} triangles");
    }

    #[test]
    fn the_small_interior_instances_its_meshes() {
        let scene = interior(InteriorSize::SMALL).expect("builds");
        let bytes = scene.to_glb_bytes().expect("writes");
        let gltf = gltf::Gltf::from_slice(&bytes).expect("a valid GLB");
        let nodes_with_mesh = gltf.document.nodes().filter(|n| n.mesh().is_some()).count();
        // Per room: floor, ceiling, 4 walls, table, 4 chairs, shelf, sculpture, shade.
        assert_eq!(nodes_with_mesh, 4 * 14);
        assert_eq!(gltf.document.meshes().count(), 10);
        assert!(triangles(&scene) < 8_000);
    }
}

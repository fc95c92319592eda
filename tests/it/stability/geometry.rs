//! Geometry that trips methods up: a wall one texel thick leaks nothing, flat floors under
//! grazing light and coplanar surfaces show no acne, and degenerate triangles and awkward UV
//! charts bake without a bad texel.

use crate::support;

use relight_core::bake::{self, BakeOptions};
use relight_core::lightmap::LightMap;
use relight_core::scene::{load_scene, Scene, SceneOverrides};
use relight_scenegen::{box_mesh, quad, MeshData, PointLight, SceneBuilder, Transform};

use super::{all_visibility_states, check, load, toggleable, with_floor, write};

#[test]
fn no_leak_through_a_wall_one_texel_thick() {
    // A 4 m floor at 128² is 3.1 cm per texel; the wall is that thick, 1 m high, across the
    // floor at x = 0, and the lamp stands low on the left.
    let mut builder = with_floor(4.0);
    let white = builder.material("white", [0.8; 4]);
    let texel = 4.0 / 128.0;
    let wall = builder.mesh("wall", &box_mesh([texel, 1.0, 4.0]), white);
    builder.node("wall", wall, Transform::at([0.0, 0.5, 0.0]), None);
    builder.point_light(
        "lamp",
        &PointLight {
            color: [1.0; 3],
            intensity_cd: 50.0,
            range: None,
            position: [-0.5, 0.3, 0.0],
        },
        None,
    );
    let case = write(&builder);
    let scene = support::load(&case.path, 256, 32);
    let map = bake::rebake(
        &scene,
        &support::fast_options(),
        &all_visibility_states(&scene)[0],
    );
    let (dark, lit) = floor_sides(&scene, &map);
    println!(
        "thin wall: brightest floor texel behind the wall {dark:e} lux, in front {lit:.1} lux"
    );
    assert!(lit > 1.0, "the lamp side is lit");
    assert_eq!(dark, 0.0, "light leaked through the wall");
}

/// Brightest floor texel with x > 1 texel behind the wall, and in front of it (x < 0).
fn floor_sides(scene: &Scene, map: &LightMap) -> (f32, f32) {
    let texels = support::texel_map(scene, 1, 0, 1);
    let floor = scene.meshes.iter().position(|m| m.name == "floor").unwrap() as u32;
    let (mut dark, mut lit) = (0.0f32, 0.0f32);
    for (texel, &mesh) in texels.owner_mesh.iter().enumerate() {
        let triangle = texels.slot_triangle[texel];
        if mesh != floor || triangle == bake::raster::NO_TRIANGLE {
            continue;
        }
        let (x, y) = (texel as u32 % map.width, texel as u32 / map.width);
        let position = support::world_position(scene, triangle as usize, x, y, map.width);
        if position.x > 0.05 {
            dark = dark.max(map.texel(x, y)[0]);
        } else if position.x < -0.02 {
            lit = lit.max(map.texel(x, y)[0]);
        }
    }
    (dark, lit)
}

#[test]
fn no_acne_on_flat_floors_at_grazing_light_and_on_coplanar_surfaces() {
    for degrees in [80.0f32, 88.0] {
        let mut builder = with_floor(10.0);
        // A rug exactly coplanar with the floor, and the sun at a grazing angle.
        let red = builder.material("rug", [0.7, 0.1, 0.1, 1.0]);
        let rug = builder.mesh("rug", &quad(3.0, 3.0), red);
        builder.node("rug", rug, Transform::IDENTITY, None);
        let angle = degrees.to_radians();
        builder.directional_light(
            "sun",
            &relight_scenegen::DirectionalLight {
                color: [1.0; 3],
                illuminance_lux: 1000.0,
                direction: [angle.sin(), -angle.cos(), 0.0],
            },
            None,
        );
        let case = write(&builder);
        let scene = load(&case, 128, 32);
        let options = BakeOptions {
            dilation: 0,
            ..support::fast_options()
        };
        let map = bake::rebake(&scene, &options, &all_visibility_states(&scene)[0]);
        let texels = support::texel_map(&scene, options.subsamples, 0, options.seed);
        let expected = 1000.0 * angle.cos();
        let mut worst = 0.0f32;
        for (texel, &source) in texels.source.iter().enumerate() {
            if source == bake::raster::NO_TEXEL {
                continue;
            }
            let value = map.rgba[texel * 4];
            worst = worst.max((value - expected).abs() / expected);
        }
        println!("grazing sun at {degrees}° on a floor with a coplanar rug: worst deviation from E·cos θ {worst:.2e}");
        assert!(worst < 1e-4, "shadow acne: a texel deviates by {worst}");
    }
}

/// One triangle: world positions and light-map UVs.
type UvTriangle = ([[f32; 3]; 3], [[f32; 2]; 3]);

/// A mesh of explicit triangles, flat normals.
fn triangles_mesh(triangles: &[UvTriangle]) -> MeshData {
    let mut mesh = MeshData::default();
    for (positions, uvs) in triangles {
        let [a, b, c] = positions.map(glam::Vec3::from);
        let normal = (b - a).cross(c - a).normalize_or_zero();
        let normal = if normal == glam::Vec3::ZERO {
            glam::Vec3::Y
        } else {
            normal
        };
        for k in 0..3 {
            mesh.indices.push(mesh.positions.len() as u32);
            mesh.positions.push(positions[k]);
            mesh.normals.push(normal.to_array());
            mesh.uv0.push(uvs[k]);
            mesh.uv1.push(uvs[k]);
        }
    }
    mesh
}

#[test]
fn degenerate_geometry_and_awkward_uv_charts() {
    let mut builder = SceneBuilder::new();
    let grey = builder.material("grey", [0.5; 4]);
    let up = |x0: f32, z0: f32, x1: f32, z1: f32| [[x0, 0.0, z0], [x1, 0.0, z1], [x1, 0.0, z0]];
    // Left half of the atlas: a floor of two triangles, plus a zero-area triangle, a triangle
    // with zero UV area, and a triangle overlapping the first one's chart (same mesh).
    let floor = triangles_mesh(&[
        (
            [[-1.0, 0.0, -1.0], [-1.0, 0.0, 1.0], [0.0, 0.0, 1.0]],
            [[0.0, 0.0], [0.0, 1.0], [0.5, 1.0]],
        ),
        (
            [[-1.0, 0.0, -1.0], [0.0, 0.0, 1.0], [0.0, 0.0, -1.0]],
            [[0.0, 0.0], [0.5, 1.0], [0.5, 0.0]],
        ),
        (
            [[0.5, 0.0, 0.5], [0.5, 0.0, 0.5], [0.6, 0.0, 0.6]],
            [[0.1, 0.1], [0.2, 0.1], [0.1, 0.2]],
        ),
        (
            [[-0.5, 0.0, -0.5], [-0.4, 0.0, 0.5], [-0.4, 0.0, -0.5]],
            [[0.3, 0.3], [0.3, 0.3], [0.3, 0.3]],
        ),
        (
            [[-0.9, 0.0, -0.9], [-0.9, 0.0, -0.5], [-0.5, 0.0, -0.5]],
            [[0.05, 0.05], [0.05, 0.25], [0.25, 0.25]],
        ),
    ]);
    let floor = builder.mesh("floor", &floor, grey);
    builder.node("floor", floor, Transform::IDENTITY, None);
    // Right half: a second mesh whose chart touches the first at u = 0.5, toggleable.
    let right = triangles_mesh(&[
        (
            up(0.0, 1.0, 1.0, -1.0),
            [[0.5, 1.0], [1.0, 0.0], [1.0, 1.0]],
        ),
        (
            [[0.0, 0.0, 1.0], [0.0, 0.0, -1.0], [1.0, 0.0, -1.0]],
            [[0.5, 1.0], [0.5, 0.0], [1.0, 0.0]],
        ),
    ]);
    let right = builder.mesh("right", &right, grey);
    builder.node(
        "right",
        right,
        Transform::at([0.0, 0.001, 0.0]),
        toggleable(),
    );
    let white = builder.material("white", [0.8; 4]);
    let cube = builder.mesh("cube", &box_mesh([0.4, 0.4, 0.4]), white);
    builder.node("cube", cube, Transform::at([0.0, 1.0, 0.0]), toggleable());
    builder.point_light(
        "lamp",
        &PointLight {
            color: [1.0; 3],
            intensity_cd: 60.0,
            range: None,
            position: [0.2, 2.5, 0.1],
        },
        None,
    );
    let case = write(&builder);
    let overrides = SceneOverrides {
        atlas_size: Some(64),
        tile_size: Some(16),
        uv_layout: Some(relight_core::scene::UvLayout::SharedAtlas),
        ..Default::default()
    };
    let scene = load_scene(&case.path, &overrides).unwrap();
    assert_eq!(
        scene.report.degenerate_triangles, 1,
        "the zero-area triangle is counted"
    );
    assert!(
        scene.report.zero_uv_area_triangles >= 1,
        "the zero-UV-area triangle is counted"
    );
    let baked = support::bake_scene(&scene, &support::fast_options());
    assert!(
        baked
            .report
            .overlapping_charts
            .iter()
            .any(|(mesh, slots)| mesh == "floor" && *slots > 0),
        "overlapping charts within the floor are reported: {:?}",
        baked.report.overlapping_charts
    );
    check(
        "degenerate triangles, zero-area and touching charts",
        &scene,
        &support::fast_options(),
        &all_visibility_states(&scene),
    );
}

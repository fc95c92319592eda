//! `gallery`, one of the two scenes the project ships (scenes/gallery.gltf), built in code so
//! it can be regenerated exactly: a 24 × 6 × 14 m hall lit by a static sun through a window,
//! three lamps, two spots and two emissive panels, with 26 toggleable objects arranged to make
//! shadows overlap (occluders in a row, clusters under an area light, a nested display group,
//! all in `objects`); one shared 1024² light-map atlas.

mod objects;

use super::builder::{DirectionalLight, MaterialId, PointLight, SceneBuilder, SpotLight};
use super::light_colors::{LAMP_COLOR, WARM_WHITE, WHITE};
use super::marks::static_extras;
use super::shapes::{quad_facing, room, wall_with_opening};
use super::transform::Transform;
use anyhow::Result;
use objects::{
    gallery_benches, gallery_cluster, gallery_display, gallery_hanging, gallery_plinths,
    gallery_row, gallery_sun_patch,
};
use serde_json::json;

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
    let mut scene = gallery_per_mesh()?;
    scene.pack_shared_atlas(GALLERY_ATLAS_SIZE, GALLERY_CHART_GAP_TEXELS)?;
    Ok(scene)
}

/// The gallery with every mesh's TEXCOORD_1 over its own [0, 1]² square, as many exporters
/// write them (relight packs the squares into its atlas): what Cycles' per-mesh bakes
/// (`cycles_bake.py --per-mesh`) need to give a small object as many texels as a large one.
pub fn gallery_per_mesh() -> Result<SceneBuilder> {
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene_checks::{
        assert_accepted_by_gltf_crate, assert_objects_fit, floor_grid, light_type,
        most_occluders_on_one_ray, names, objects, toggleable_names,
    };
    use crate::test_support::ParsedScene;
    use glam::Vec3;
    use std::collections::HashSet;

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
        assert_lights(&parsed, &all);

        let toggleable = toggleable_names(&parsed);
        assert!(toggleable.len() >= 24, "{} toggleable", toggleable.len());
        for name in ["bench_1", "bench_2", "bench_3"] {
            assert!(!parsed.is_toggleable(parsed.node(name)));
        }
        assert_display_group_nests(&parsed);

        assert_objects_fit(&parsed, GALLERY_SIZE);

        // One shadow ray from the floor to lamp_row crosses all five pillars of the row.
        let (_, lamp_row, _) = parsed.light("lamp_row");
        let row = ["row_1", "row_2", "row_3", "row_4", "row_5"];
        let grid = floor_grid(8.0, 11.0, 3.5, 4.5, 60);
        assert_eq!(most_occluders_on_one_ray(&parsed, lamp_row, &row, &grid), 5);

        let under = objects_under_panel_west(&parsed);
        assert!(under >= 4, "{under} objects under panel_west");

        assert_sun_reaches_plinth_sun(&parsed);
    }

    /// At least eight lights, emissive panels counted: the static sun, three point lamps, two
    /// spots, and the panels, of which only panel_east is double-sided.
    fn assert_lights(parsed: &ParsedScene, all: &HashSet<&str>) {
        let lights = parsed.json["extensions"]["KHR_lights_punctual"]["lights"]
            .as_array()
            .expect("lights");
        let emissive_nodes: Vec<&str> = ["panel_west", "panel_east"]
            .into_iter()
            .filter(|n| all.contains(n))
            .collect();
        assert!(lights.len() + emissive_nodes.len() >= 8);
        assert_eq!(light_type(parsed, "sun"), "directional");
        assert_eq!(parsed.node("sun").extras, json!({"relight_static": true}));
        assert_eq!(parsed.light("sun").0["intensity"], 2000.0);
        for name in ["lamp_row", "lamp_west", "lamp_east"] {
            assert_eq!(light_type(parsed, name), "point");
        }
        for name in ["spot_display", "spot_sculpture"] {
            assert_eq!(light_type(parsed, name), "spot");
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
    }

    /// The display group nests two levels deep under turned, scaled parents, and display_top
    /// sits on the display plinth.
    fn assert_display_group_nests(parsed: &ParsedScene) {
        let top = parsed.node("display_top");
        let subgroup = parsed.node_index("display_subgroup");
        let group = parsed.node_index("display_group");
        assert_eq!(top.parent, Some(subgroup));
        assert_eq!(parsed.nodes[subgroup].parent, Some(group));
        assert!(
            parsed.json["nodes"][group]["scale"].is_array()
                && parsed.json["nodes"][group]["rotation"].is_array()
        );
        let (top_lo, _) = parsed.world_bounds(top);
        let (_, plinth_hi) = parsed.world_bounds(parsed.node("display_plinth"));
        assert!(
            (top_lo.y - plinth_hi.y).abs() < 1e-4,
            "{top_lo:?} vs {plinth_hi:?}"
        );
    }

    /// How many objects stand under panel_west, within its footprint grown by a metre.
    fn objects_under_panel_west(parsed: &ParsedScene) -> usize {
        let (panel_lo, panel_hi) = parsed.world_bounds(parsed.node("panel_west"));
        objects(parsed)
            .into_iter()
            .filter(|n| {
                let c = n.world.transform_point3(Vec3::ZERO);
                c.x > panel_lo.x - 1.0
                    && c.x < panel_hi.x + 1.0
                    && c.z > panel_lo.z - 1.0
                    && c.z < panel_hi.z + 1.0
            })
            .count()
    }

    /// The sun comes in through the window: the floor around plinth_sun sees the sky
    /// through the opening, and the plinth stands in that patch.
    fn assert_sun_reaches_plinth_sun(parsed: &ParsedScene) {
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

    /// The per-mesh gallery is the gallery before its atlas: the same triangles, each mesh's
    /// TEXCOORD_1 within its own unit square and covering more of it than of the shared atlas
    /// (twenty times more for most), so the meshes overlap.
    #[test]
    fn the_per_mesh_gallery_gives_every_mesh_its_own_square() {
        let (packed, per_mesh) = (
            gallery().expect("builds"),
            gallery_per_mesh().expect("builds"),
        );
        let pairs: Vec<_> = packed.meshes().zip(per_mesh.meshes()).collect();
        assert_eq!(pairs.len(), packed.meshes().count());
        assert_eq!(pairs.len(), per_mesh.meshes().count());
        // Σ ½ |(b − a) × (c − a)| over the triangles, in TEXCOORD_1.
        let uv_area = |mesh: &crate::shapes::MeshData| -> f32 {
            mesh.indices
                .chunks_exact(3)
                .map(|t| {
                    let [a, b, c] = [0, 1, 2].map(|k| mesh.uv1[t[k] as usize]);
                    0.5 * ((b[0] - a[0]) * (c[1] - a[1]) - (c[0] - a[0]) * (b[1] - a[1])).abs()
                })
                .sum()
        };
        let mut several_times = 0;
        for (atlas, own) in pairs {
            assert!(atlas.positions == own.positions && atlas.indices == own.indices);
            assert!(own.uv1.iter().flatten().all(|t| (0.0..=1.0).contains(t)));
            let (own, atlas) = (uv_area(own), uv_area(atlas));
            assert!(own > atlas, "{own} {atlas}");
            several_times += usize::from(own > 20.0 * atlas);
        }
        assert!(several_times >= 20, "{several_times}");
    }

    #[test]
    fn gallery_is_deterministic() {
        let a = gallery().and_then(|g| g.to_gltf_json(None)).expect("valid");
        let b = gallery().and_then(|g| g.to_gltf_json(None)).expect("valid");
        assert!(a == b);
    }
}

//! The objects standing in the gallery, each group placed to make shadows overlap: a plinth
//! and sculpture in the sun patch, a row of pillars behind a lamp, a cluster under an area
//! light, objects hanging below the other, plinths with sculptures along the walls, the
//! nested display group (all toggleable), and three static benches.

use super::GalleryMaterials;
use crate::builder::SceneBuilder;
use crate::marks::toggleable_extras;
use crate::standing_box::{add_box, standing};
use crate::transform::Transform;

/// A plinth and a sculpture in the sun patch below the window.
pub(super) fn gallery_sun_patch(scene: &mut SceneBuilder, m: &GalleryMaterials) {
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
pub(super) fn gallery_row(scene: &mut SceneBuilder, m: &GalleryMaterials) {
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
pub(super) fn gallery_cluster(scene: &mut SceneBuilder, m: &GalleryMaterials) {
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
pub(super) fn gallery_hanging(scene: &mut SceneBuilder, m: &GalleryMaterials) {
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
pub(super) fn gallery_plinths(scene: &mut SceneBuilder, m: &GalleryMaterials) {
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
pub(super) fn gallery_display(scene: &mut SceneBuilder, m: &GalleryMaterials) {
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
pub(super) fn gallery_benches(scene: &mut SceneBuilder, m: &GalleryMaterials) {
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

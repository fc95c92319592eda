//! Shadow rays that skip the toggleable BVH (issue 13): the bake's batched query
//! (`TexelShadows`, boxes picked per texel and light) must answer every light sample exactly as
//! the two walks did (static any-hit, then all toggleable hits), on the shipped scenes and on
//! rays built to graze a toggleable panel's box, and it must actually skip.

use crate::support;

use glam::Vec3A;
use obvhs::ray::Ray;
use relight_core::bake::direct_lighting::TexelSample;
use relight_core::bake::object_bounds::{Bounds, NearBoxes};
use relight_core::bake::ray_tracer::{ShadowRay, Tracer};
use relight_core::bake::tracer::{NearTriangles, SceneTracer};
use relight_core::bake::{DirectLighting, TexelMap};
use relight_scenegen::{quad_facing, toggleable_extras, SceneBuilder, Transform};

/// The two walks' answer for one ray: None if static geometry blocks it, else the objects.
fn two_walks(tracer: &SceneTracer, ray: Ray) -> Option<Vec<u32>> {
    if tracer.static_blocked(ray) {
        return None;
    }
    let mut objects = Vec::new();
    tracer.toggleable_hits(ray, &mut objects);
    Some(objects)
}

/// Over every texel: how many samples, how many toggleable crossings, and how many
/// (texel, light) groups had no toggleable box near their segments (walks all skipped).
struct Checked {
    samples: usize,
    crossings: usize,
    groups: usize,
    skipped_groups: usize,
    /// Groups whose segments test no static triangle and walk no static BVH.
    static_free_groups: usize,
    /// Groups whose segments walk the static BVH.
    static_walk_groups: usize,
}

fn check_scene(path: &str, atlas_size: u32) -> Checked {
    let scene = support::load(&support::repo_path(path), atlas_size, 16);
    let options = support::fast_options();
    let texels = TexelMap::build(&scene, &options);
    let lighting = DirectLighting::new(&scene, &texels, &options);
    let tracer = SceneTracer::new(&scene);
    let mut samples: Vec<TexelSample> = Vec::new();
    let mut checked = Checked {
        samples: 0,
        crossings: 0,
        groups: 0,
        skipped_groups: 0,
        static_free_groups: 0,
        static_walk_groups: 0,
    };
    let mut near = NearBoxes::default();
    let mut near_static = NearTriangles::default();
    for texel in 0..scene.atlas.texel_count() {
        samples.clear();
        lighting.for_each_sample(texel, |s| samples.push(*s));
        // Each unblocked sample, in order: (light, origin, end, objects on it).
        let key = |s: &TexelSample, objects: &[u32]| {
            let end = s.ray.origin + s.ray.direction * s.ray.tmax;
            (s.light, s.ray.origin, end, objects.to_vec())
        };
        let expected: Vec<_> = samples
            .iter()
            .filter_map(|s| two_walks(&tracer, s.ray).map(|objects| key(s, &objects)))
            .collect();
        // Through the bake's interface (`Tracer::shadow_batch`, the BVH's texel batches).
        let rays: Vec<ShadowRay> = samples
            .iter()
            .map(|s| ShadowRay {
                ray: s.ray,
                group: s.light,
            })
            .collect();
        let mut got = Vec::new();
        Tracer::shadow_batch(&tracer, &rays, &mut |i, objects| {
            got.push(key(&samples[i], objects))
        });
        assert_eq!(got, expected, "{path}: texel {texel}");
        checked.crossings += expected.iter().map(|e| e.3.len()).sum::<usize>();
        checked.samples += samples.len();
        for light in 0..scene.lights.len() as u32 {
            let mut region = Bounds::EMPTY;
            samples
                .iter()
                .filter(|s| s.light == light)
                .for_each(|s| region.add_segment(&s.ray));
            if region.is_empty() {
                continue;
            }
            tracer.toggleables_near(&region, &mut near);
            checked.groups += 1;
            checked.skipped_groups += near.is_empty() as usize;
            tracer.static_near(&region, &mut near_static);
            checked.static_free_groups += near_static.is_empty() as usize;
            checked.static_walk_groups += near_static.walks() as usize;
        }
    }
    checked
}

#[test]
fn batched_shadow_queries_answer_as_the_two_walks_on_cornell_and_gallery() {
    for (path, size) in [("scenes/cornell.gltf", 64), ("scenes/gallery.gltf", 64)] {
        let checked = check_scene(path, size);
        assert!(
            checked.samples > 10_000,
            "{path}: {} samples",
            checked.samples
        );
        assert!(
            checked.crossings > 100,
            "{path}: rays cross toggleable objects"
        );
        assert!(
            checked.skipped_groups * 5 > checked.groups,
            "{path}: {} of {} texel-light groups skip the toggleable walk",
            checked.skipped_groups,
            checked.groups
        );
        // Cornell (14 static triangles): a texel's segments to a light meet few of them, and
        // the planes they start and end on are dropped, so most groups test none at all.
        // Gallery's sun segments cross the whole room: some groups must still walk.
        println!(
            "{path}: {} groups, {} free of static tests, {} walk",
            checked.groups, checked.static_free_groups, checked.static_walk_groups
        );
        if path.contains("cornell") {
            assert!(
                checked.static_free_groups * 2 > checked.groups,
                "{path}: {} of {} groups free of static tests",
                checked.static_free_groups,
                checked.groups
            );
        } else {
            assert!(checked.static_walk_groups > 0, "{path}: some groups walk");
        }
    }
}

/// A static floor at y = 990 and, 1000 m up (where coordinates round coarsely, 6e-5 m an
/// ulp), a 1 × 1 m panel in the plane y = 1000: a box of zero thickness, toggleable or static.
fn panel_scene(toggleable: bool) -> (tempfile::TempDir, SceneTracer) {
    let mut builder = SceneBuilder::new();
    let white = builder.material("white", [0.5, 0.5, 0.5, 1.0]);
    let floor = builder.mesh("floor", &quad_facing(4.0, 4.0, [0.0, 1.0, 0.0]), white);
    builder.node("floor", floor, Transform::at([0.0, 990.0, 0.0]), None);
    let panel = builder.mesh("panel", &quad_facing(1.0, 1.0, [0.0, -1.0, 0.0]), white);
    let extras = toggleable.then(toggleable_extras).flatten();
    builder.node("panel", panel, Transform::at([0.0, 1000.0, 0.0]), extras);
    let dir = support::temp_dir();
    let path = dir.path().join("panel.gltf");
    builder.write_gltf(&path).expect("write scene");
    let scene = support::load(&path, 64, 16);
    assert_eq!(scene.objects.len(), toggleable as usize);
    (dir, SceneTracer::new(&scene))
}

#[test]
fn rays_that_graze_or_end_on_a_flat_panel_are_never_wrongly_skipped() {
    let (_dir, tracer) = panel_scene(true);
    let mut objects = Vec::new();
    let (mut rays, mut crossing) = (0, 0);
    // Ends on and just around the panel's edges and corners, from below at many angles, and
    // segments in its plane; each answered by the per-ray query exactly as by the walks.
    let edge = [-0.5f32, -0.5 + 1e-6, 0.5 - 1e-6, 0.5, 0.5 + 1e-6];
    for &x in &edge {
        for &z in &edge {
            for k in 0..16 {
                let angle = k as f32 * 0.39;
                let from = Vec3A::new(3.0 * angle.cos(), 995.0 - k as f32 * 0.3, 3.0 * angle.sin());
                for end in [
                    Vec3A::new(x, 1000.0, z),
                    Vec3A::new(x, 1000.0 + 1e-4, z),
                    Vec3A::new(x, 1000.0 - 1e-4, z),
                ] {
                    let span = end - from;
                    let ray = Ray::new(from, span / span.length(), 0.0, span.length());
                    let expected = two_walks(&tracer, ray);
                    let clear = tracer.shadow_condition(ray, &mut objects);
                    assert_eq!(clear.then(|| objects.clone()), expected, "ray to {end}");
                    rays += 1;
                    crossing += expected.is_some_and(|o| !o.is_empty()) as usize;
                }
            }
            let along = Ray::new(Vec3A::new(x - 2.0, 1000.0, z), Vec3A::X, 0.0, 4.0);
            let expected = two_walks(&tracer, along);
            let clear = tracer.shadow_condition(along, &mut objects);
            assert_eq!(
                clear.then(|| objects.clone()),
                expected,
                "in-plane ray at z {z}"
            );
        }
    }
    assert!(
        crossing > rays / 10,
        "{crossing} of {rays} rays cross the panel"
    );
    assert!(crossing < rays, "some rays miss the panel");
}

/// The static answer of a batch through the bake's interface: for each ray, blocked or not.
fn batch_blocked(tracer: &SceneTracer, rays: &[Ray]) -> Vec<bool> {
    let batch: Vec<ShadowRay> = rays
        .iter()
        .map(|&ray| ShadowRay { ray, group: 0 })
        .collect();
    let mut blocked = vec![true; rays.len()];
    Tracer::shadow_batch(tracer, &batch, &mut |i, _| blocked[i] = false);
    blocked
}

#[test]
fn segments_tested_against_their_near_triangles_answer_as_the_static_walk() {
    let (_dir, tracer) = panel_scene(false);
    let ray_to = |from: Vec3A, end: Vec3A| {
        let span = end - from;
        Ray::new(from, span / span.length(), 0.0, span.length())
    };
    let edge = [-0.5f32, -0.5 + 1e-6, 0.5 - 1e-6, 0.5, 0.5 + 1e-6];
    let mut rays = Vec::new();
    // Through, onto and just around the panel's edges from below; ending on its plane, just
    // below it and just above it.
    for &x in &edge {
        for &z in &edge {
            for k in 0..8 {
                let angle = k as f32 * 0.79;
                let from = Vec3A::new(3.0 * angle.cos(), 995.0 - k as f32 * 0.6, 3.0 * angle.sin());
                for dy in [0.0, -1e-4, 1e-4, 2.0] {
                    rays.push(ray_to(from, Vec3A::new(x, 1000.0 + dy, z)));
                }
            }
            // In the panel's plane, and grazing it from just below.
            rays.push(ray_to(
                Vec3A::new(x - 2.0, 1000.0, z),
                Vec3A::new(x + 2.0, 1000.0, z),
            ));
            rays.push(ray_to(
                Vec3A::new(x - 2.0, 999.999, z),
                Vec3A::new(x + 2.0, 1000.0, z),
            ));
        }
    }
    // Leaving the floor at grazing angles from heights around the plane test's margin
    // (16 ulps of 1000 m ≈ 1.9 mm) and the rays' own lift (32 ulps ≈ 3.8 mm), and from on it.
    for height in [0.0f32, 1e-4, 1e-3, 1.9e-3, 2.5e-3, 3.8e-3, 1e-2] {
        for slope in [1e-5f32, 1e-3, 0.1, 1.0] {
            let from = Vec3A::new(-1.7, 990.0 + height, 0.3);
            rays.push(ray_to(from, from + Vec3A::new(3.0, 3.0 * slope, 0.1)));
            rays.push(ray_to(from, from + Vec3A::new(3.0, -3.0 * slope, 0.1)));
        }
    }
    let expected: Vec<bool> = rays.iter().map(|&ray| tracer.static_blocked(ray)).collect();
    // One ray a batch (its region is its own box, planes dropped where it lies beside them)
    // and all rays in one batch (one region over all of them): both as the walk answers.
    for (i, &ray) in rays.iter().enumerate() {
        assert_eq!(
            batch_blocked(&tracer, &[ray]),
            [expected[i]],
            "ray {i}: {ray:?}"
        );
    }
    assert_eq!(batch_blocked(&tracer, &rays), expected);
    let blocked = expected.iter().filter(|&&b| b).count();
    assert!(
        blocked > 10 && blocked < rays.len() - 10,
        "{blocked} of {} blocked",
        rays.len()
    );
}

//! The texels `--cycles-inner-cones` leaves out: those a spot lights from between its inner and
//! outer cone, where Blender's cone falloff is not glTF's.

use relight_core::bake::BakeOptions;
use relight_core::scene::Scene;

/// The texels (one flag per atlas texel) some light sample of which sees a spot from between
/// its inner and its outer cone: cos θ_outer < cos θ < cos θ_inner, θ the angle between the
/// spot's axis and the direction to the sample's point. There glTF's falloff (relight:
/// ((cos θ − cos θ_outer) / (cos θ_inner − cos θ_outer))²) and Blender's (a smoothstep blend
/// over spot_size = 2·θ_outer) are different functions; inside the inner cone both are 1.
/// The slots are `options`' (no ray is traced), so a texel counts when any of its slots
/// lies in a penumbra.
pub fn spot_penumbra_texels(scene: &Scene, options: &BakeOptions) -> Vec<bool> {
    use relight_core::scene::LightKind;
    let texels = relight_core::bake::TexelMap::build(scene, options);
    // A spot has one sample per slot whatever the counts: draw one of every other light too.
    let one_sample = BakeOptions {
        area_samples: 1,
        directional_samples: 1,
        ..options.clone()
    };
    let lighting = relight_core::bake::DirectLighting::new(scene, &texels, &one_sample);
    let cones: Vec<Option<(glam::Vec3, f32, f32)>> = scene
        .lights
        .iter()
        .map(|light| match &light.kind {
            LightKind::Spot {
                direction,
                inner_cone_angle,
                outer_cone_angle,
                ..
            } => Some((
                glam::Vec3::from(*direction).normalize_or_zero(),
                inner_cone_angle.cos(),
                outer_cone_angle.cos(),
            )),
            _ => None,
        })
        .collect();
    if cones.iter().all(Option::is_none) {
        return vec![false; texels.source.len()];
    }
    (0..texels.source.len())
        .map(|texel| {
            let mut in_penumbra = false;
            lighting.for_each_sample(texel, |sample| {
                if let Some(Some((axis, cos_inner, cos_outer))) = cones.get(sample.light as usize) {
                    // The ray runs from the point to the spot: the spot sees −direction.
                    let towards_point = -glam::Vec3::from(sample.ray.direction).normalize_or_zero();
                    let cos_theta = towards_point.dot(*axis);
                    in_penumbra |= cos_theta > *cos_outer && cos_theta < *cos_inner;
                }
            });
            in_penumbra
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use std::path::Path;

    use relight_core::scene::SceneOverrides;

    use super::*;

    /// cornell's spot has a penumbra some texels see it from, not all; with its inner cone
    /// widened to the outer, none; without spots, none.
    #[test]
    fn spot_penumbrae_are_the_texels_between_the_cones() {
        use relight_core::scene::{load_scene, LightKind};
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenes/cornell.gltf");
        let overrides = SceneOverrides {
            atlas_size: Some(64),
            ..SceneOverrides::default()
        };
        let mut scene = load_scene(&path, &overrides).expect("cornell loads");
        let options = BakeOptions {
            area_samples: 1,
            ..BakeOptions::default()
        };
        let count = |scene: &Scene| {
            spot_penumbra_texels(scene, &options)
                .iter()
                .filter(|&&p| p)
                .count()
        };
        let texels = relight_core::bake::TexelMap::build(&scene, &options).lit_texels();
        let penumbra = count(&scene);
        assert!(
            penumbra > 0 && penumbra < texels / 2,
            "{penumbra} of {texels}"
        );
        for light in &mut scene.lights {
            if let LightKind::Spot {
                inner_cone_angle,
                outer_cone_angle,
                ..
            } = &mut light.kind
            {
                *inner_cone_angle = *outer_cone_angle;
            }
        }
        assert_eq!(count(&scene), 0, "a hard-edged spot has no penumbra");
        scene
            .lights
            .retain(|light| !matches!(light.kind, LightKind::Spot { .. }));
        assert_eq!(count(&scene), 0);
    }
}

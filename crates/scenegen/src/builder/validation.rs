//! What a `SceneBuilder` checks before it writes anything: the hierarchy, then every node,
//! material, mesh and light, so that a mistake surfaces as one error message instead of a
//! file that is invalid or useless for light maps.

use super::lights::validate_light;
use super::material::validate_material;
use super::mesh::validate_mesh;
use super::SceneBuilder;
use anyhow::Result;

impl SceneBuilder {
    /// Checks everything that could make the written file invalid or useless for light maps.
    /// Returns each node's parent.
    pub(super) fn validate(&self) -> Result<Vec<Option<usize>>> {
        let parents = self.parents()?;
        self.validate_nodes()?;
        for material in &self.materials {
            validate_material(material)?;
        }
        for mesh in &self.meshes {
            validate_mesh(mesh, self.materials.len())?;
        }
        for light in &self.lights {
            validate_light(light)?;
        }
        Ok(parents)
    }
}

#[cfg(test)]
mod tests {
    use super::super::{DirectionalLight, NodeId, SpotLight};
    use super::*;
    use crate::shapes::quad;
    use crate::transform::Transform;

    #[test]
    fn mistakes_are_reported_on_writing() {
        let error = |scene: &SceneBuilder| {
            format!(
                "{:#}",
                scene.to_gltf_json(None).expect_err("should be rejected")
            )
        };
        let mut scene = SceneBuilder::new();
        let grey = scene.material("grey", [0.5; 4]);
        let a = scene.mesh("a", &quad(1.0, 1.0), grey);
        let b = scene.mesh("b", &quad(1.0, 1.0), grey);
        let na = scene.node("same", a, Transform::IDENTITY, None);
        let nb = scene.node("same", b, Transform::IDENTITY, None);
        assert!(error(&scene).contains("used more than once"));

        let mut shared = SceneBuilder::new();
        let grey = shared.material("grey", [0.5; 4]);
        let mesh = shared.mesh("mesh", &quad(1.0, 1.0), grey);
        shared.node("first", mesh, Transform::IDENTITY, None);
        shared.node("second", mesh, Transform::IDENTITY, None);
        assert!(error(&shared).contains("node of its own"));

        let mut cycle = SceneBuilder::new();
        let x = cycle.group("x", Transform::IDENTITY, None);
        let y = cycle.group("y", Transform::IDENTITY, None);
        cycle.child_of(x, y).child_of(y, x);
        assert!(error(&cycle).contains("cycle"));
        assert!(cycle.pack_shared_atlas(64, 3).is_err());

        let mut two_parents = scene.clone();
        let g = two_parents.group("g", Transform::IDENTITY, None);
        two_parents.child_of(na, nb).child_of(g, nb);
        assert!(error(&two_parents).contains("child of both"));

        let mut dangling = SceneBuilder::new();
        let real = dangling.group("real", Transform::IDENTITY, None);
        dangling.child_of(NodeId(7), real);
        assert!(error(&dangling).contains("does not exist"));

        let mut dark = SceneBuilder::new();
        let sun = DirectionalLight {
            color: [1.0; 3],
            illuminance_lux: 1.0,
            direction: [0.0; 3],
        };
        dark.directional_light("sun", &sun, None);
        assert!(error(&dark).contains("no direction"));

        let mut cones = SceneBuilder::new();
        let spot = SpotLight {
            color: [1.0; 3],
            intensity_cd: 1.0,
            range: None,
            position: [0.0; 3],
            direction: [0.0, -1.0, 0.0],
            inner_cone: 0.5,
            outer_cone: 0.3,
        };
        cones.spot_light("spot", &spot, None);
        assert!(error(&cones).contains("inner"));

        let mut broken = SceneBuilder::new();
        let grey = broken.material("grey", [0.5; 4]);
        let mut mesh = quad(1.0, 1.0);
        mesh.indices.push(7);
        let mesh = broken.mesh("broken", &mesh, grey);
        broken.node("broken", mesh, Transform::IDENTITY, None);
        assert!(error(&broken).contains("broken"));

        let mut bright = SceneBuilder::new();
        bright.emissive_material("hot", [1.0; 4], [2.0, 1.0, 1.0], 1.0, false);
        assert!(error(&bright).contains("emissive factor"));
    }
}

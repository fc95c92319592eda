//! Packing every mesh of a `SceneBuilder` into one shared light-map atlas, each mesh measured
//! in the world frame of the node that shows it (the layout itself is `AtlasLayout`'s).

use super::node::NodeContent;
use super::SceneBuilder;
use crate::atlas_layout::AtlasLayout;
use crate::shapes::MeshData;
use anyhow::Result;
use glam::Mat4;

impl SceneBuilder {
    /// Moves every mesh's light-map charts into one shared `atlas_size`² atlas (see
    /// `AtlasLayout`), measuring each mesh in the world frame of the node that shows it.
    pub fn pack_shared_atlas(&mut self, atlas_size: u32, gap_texels: u32) -> Result<AtlasLayout> {
        let worlds = self.world_matrices()?;
        let mut mesh_world = vec![Mat4::IDENTITY; self.meshes.len()];
        for (node, world) in self.nodes.iter().zip(&worlds) {
            if let NodeContent::Mesh(mesh) = node.content {
                if let Some(slot) = mesh_world.get_mut(mesh.0) {
                    *slot = *world;
                }
            }
        }
        let items: Vec<(&MeshData, Mat4)> = self
            .meshes
            .iter()
            .map(|m| &m.data)
            .zip(mesh_world)
            .collect();
        let layout = AtlasLayout::pack(&items, atlas_size, gap_texels)?;
        for (index, mesh) in self.meshes.iter_mut().enumerate() {
            layout.apply(index, &mut mesh.data);
        }
        Ok(layout)
    }
}

#[cfg(test)]
mod tests {
    use super::super::MeshId;
    use super::*;
    use crate::shapes::quad;
    use crate::transform::Transform;

    #[test]
    fn shared_atlas_uses_world_sizes() {
        let mut scene = SceneBuilder::new();
        let grey = scene.material("grey", [0.5; 4]);
        let small = scene.mesh("small", &quad(1.0, 1.0), grey);
        let large = scene.mesh("large", &quad(1.0, 1.0), grey);
        scene.node("small", small, Transform::IDENTITY, None);
        let group = scene.group("group", Transform::IDENTITY.scaled([2.0; 3]), None);
        let node = scene.node("large", large, Transform::IDENTITY, None);
        scene.child_of(group, node);
        let layout = scene.pack_shared_atlas(256, 3).expect("fits");
        let width = |mesh: usize| {
            layout
                .placements
                .iter()
                .find(|p| p.mesh == mesh)
                .map(|p| p.texels[2])
                .expect("placed")
        };
        let (s, l) = (width(0), width(1));
        assert!(
            (i64::from(l) - 2 * i64::from(s)).abs() <= 2,
            "small {s}, large {l}"
        );
        let uv = &scene.mesh_data(MeshId(1)).expect("mesh").uv1;
        assert!(uv.iter().flatten().all(|v| (0.0..=1.0).contains(v)));
    }
}

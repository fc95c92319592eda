//! What a shard file's or a layout file's content must fit (`shard_file`, `layout_file`):
//! the counts of the scene it is read for, against which every index read is checked.

/// What a shard file's or a layout file's content must fit: the scene it is read for.
#[derive(Clone, Copy, Debug)]
pub struct ShardLimits {
    /// Lights in the scene: every term's light must be below it.
    pub lights: u32,
    /// Toggleable objects: every condition's object ids must be below it.
    pub objects: u32,
    /// Tiles in the atlas: every tile id must be below it.
    pub tiles: u32,
    /// Texels per tile.
    pub tile_texels: usize,
    /// Texels in the atlas: every lost hit's texel must be below it (or be no texel).
    pub atlas_texels: u32,
    /// Meshes in the scene: every cell's mesh must be below it.
    pub meshes: u32,
}

impl ShardLimits {
    /// The limits of `scene`'s shards.
    pub fn of(scene: &crate::scene::Scene) -> ShardLimits {
        let atlas = scene.atlas;
        ShardLimits {
            lights: scene.lights.len() as u32,
            objects: scene.objects.len() as u32,
            tiles: atlas.tile_count() as u32,
            tile_texels: (atlas.tile_size * atlas.tile_size) as usize,
            atlas_texels: atlas.texel_count() as u32,
            meshes: scene.meshes.len() as u32,
        }
    }
}

//! The term↔tile index: for every tile, the terms that are non-zero on it (with where their
//! data is); for every term, its tiles; for every object, the tiles holding its own texels.

use crate::bake::Bake;

/// A term present on a tile: its index and the offset of its block in `Bake::data`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct TileTerm {
    /// The term, an index into `Bake::terms`.
    pub term: u32,
    /// The term's light, an index into `Bake::lights`.
    pub light: u32,
    /// Where its block's floats start in `Bake::data`.
    pub offset: u64,
}

pub(crate) const NO_OBJECT: u32 = u32::MAX;

/// A bake's terms, base map and objects indexed by tile: what composing a tile reads, and
/// which tiles a change of weights or of visibility dirties.
#[derive(Clone, Debug)]
pub struct TileIndex {
    /// Per tile, its terms sorted by (light, term).
    pub tile_terms: Vec<Vec<TileTerm>>,
    /// Per tile, the offset of its base-map block, if the base map is non-zero there.
    pub tile_base: Vec<Option<u64>>,
    /// Per term, the tiles it is non-zero on (ascending).
    pub term_tiles: Vec<Vec<u32>>,
    /// Per object, the tiles holding texels it owns (ascending).
    pub object_tiles: Vec<Vec<u32>>,
    /// Per texel, the toggleable object owning it, or `NO_OBJECT`.
    pub texel_object: Vec<u32>,
}

impl TileIndex {
    /// Indexes `bake`: each term's blocks and the base map's by tile, and each toggleable
    /// object's texels by the tiles that hold them.
    pub fn new(bake: &Bake) -> TileIndex {
        let atlas = bake.atlas;
        let tile_count = atlas.tile_count();
        let mut tile_terms: Vec<Vec<TileTerm>> = vec![Vec::new(); tile_count];
        let mut term_tiles = Vec::with_capacity(bake.terms.len());
        for (term_index, term) in bake.terms.iter().enumerate() {
            for block in &term.blocks {
                tile_terms[block.tile as usize].push(TileTerm {
                    term: term_index as u32,
                    light: term.light,
                    offset: block.offset,
                });
            }
            term_tiles.push(term.blocks.iter().map(|b| b.tile).collect());
        }
        for terms in &mut tile_terms {
            terms.sort_by_key(|t| (t.light, t.term));
        }
        let mut tile_base = vec![None; tile_count];
        for block in &bake.base {
            tile_base[block.tile as usize] = Some(block.offset);
        }
        let texel_object: Vec<u32> = (0..atlas.texel_count())
            .map(|texel| bake.texel_object(texel).unwrap_or(NO_OBJECT))
            .collect();
        let mut object_tiles: Vec<Vec<u32>> = vec![Vec::new(); bake.objects.len()];
        for (texel, &object) in texel_object.iter().enumerate() {
            if object == NO_OBJECT {
                continue;
            }
            let (x, y) = (texel as u32 % atlas.width, texel as u32 / atlas.width);
            let tile = atlas.tile_of(x, y);
            object_tiles[object as usize].push(tile);
        }
        for tiles in &mut object_tiles {
            tiles.sort_unstable();
            tiles.dedup();
        }
        TileIndex {
            tile_terms,
            tile_base,
            term_tiles,
            object_tiles,
            texel_object,
        }
    }

    /// Bytes of term data a whole-atlas compose reads.
    pub fn term_bytes(&self, bake: &Bake) -> u64 {
        let blocks: usize = self.tile_terms.iter().map(Vec::len).sum::<usize>() + bake.base.len();
        (blocks * bake.block_len() * 4) as u64
    }
}

//! A bounce shard file's `cells` section (`shard_file`): the layout's cell count, then per
//! cell its id, its rays' stats (4 × u64), lost hits (count, then cell, texel, 3 × f32
//! albedo) and candidates (count, then source, condition, count), little-endian.

use super::le_bytes::{put_condition, put_f32s, put_u32, put_u64, Reader};
use crate::bake::indirect::LostHit;
use crate::bake::shard::{BounceShard, ShardCells, ShardCellsBuilder};

/// The `cells` section of `shard`.
pub(crate) fn encode(shard: &BounceShard) -> Vec<u8> {
    let mut out = Vec::new();
    put_u32(&mut out, shard.cell_count);
    for i in 0..shard.cells.len() {
        let cell = shard.cells.cell(i);
        put_u32(&mut out, cell.id);
        for count in cell.stats {
            put_u64(&mut out, count);
        }
        put_u32(&mut out, cell.lost.len() as u32);
        for lost in cell.lost {
            put_u32(&mut out, lost.cell);
            put_u32(&mut out, lost.texel);
            put_f32s(&mut out, &lost.albedo);
        }
        put_u32(&mut out, cell.candidates.len() as u32);
        for (source, condition, count) in cell.candidates {
            put_u32(&mut out, source);
            put_condition(&mut out, condition);
            put_u32(&mut out, count);
        }
    }
    out
}

/// The layout's cell count and the cells of a `cells` section, every index checked: cells
/// below the count, condition ids below `objects`, texels below `atlas_texels`. Decoded
/// straight into `ShardCells` (each distinct condition kept once).
pub(crate) fn decode(
    bytes: &[u8],
    objects: u32,
    atlas_texels: u32,
) -> Result<(u32, ShardCells), String> {
    let mut reader = Reader::new(bytes);
    let cell_count = reader.u32()?;
    // A cell takes at least 44 bytes: its id, stats and two counts.
    let mut cells = ShardCellsBuilder::with_capacity(reader.left() / 44);
    while reader.left() > 0 {
        let cell = reader.u32()?;
        if cell >= cell_count {
            return Err(format!("cell {cell} of {cell_count}"));
        }
        let stats = [reader.u64()?, reader.u64()?, reader.u64()?, reader.u64()?];
        cells.start_cell(cell, stats);
        let lost = reader.count(20, "lost hits")?;
        for _ in 0..lost {
            let hit = LostHit {
                cell: reader.u32()?,
                texel: reader.u32()?,
                albedo: [reader.f32()?, reader.f32()?, reader.f32()?],
            };
            if hit.cell >= cell_count
                || (hit.texel >= atlas_texels && hit.texel != crate::bake::raster::NO_TEXEL)
            {
                return Err(format!(
                    "a lost hit of cell {} at texel {}",
                    hit.cell, hit.texel
                ));
            }
            cells.push_lost(hit);
        }
        let count = reader.count(16, "candidates")?;
        for _ in 0..count {
            let source = reader.u32()?;
            if source >= cell_count {
                return Err(format!(
                    "a ray of cell {cell} reaches cell {source} of {cell_count}"
                ));
            }
            // Most candidates are unconditional (|P| = |A| = 0): no condition is made for them.
            if reader.skip_zeros::<8>() {
                cells.push_unconditional(source, reader.u32()?);
            } else {
                let condition = reader.condition(objects)?;
                cells.push_candidate(source, condition, reader.u32()?);
            }
        }
    }
    Ok((cell_count, cells.finish()))
}

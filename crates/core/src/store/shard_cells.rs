//! A bounce shard file's `cells` section (`shard_file`): the layout's cell count, then per
//! cell its id, its rays' stats (4 × u64), lost hits (count, then cell, texel, 3 × f32
//! albedo) and candidates (count, then source, condition, count), little-endian.

use super::le_bytes::{put_condition, put_f32s, put_u32, put_u64, Reader};
use crate::bake::indirect::{CellOutput, IndirectStats, LostHit};
use crate::bake::shard::BounceShard;

/// The `cells` section of `shard`.
pub(crate) fn encode(shard: &BounceShard) -> Vec<u8> {
    let mut cells = Vec::new();
    put_u32(&mut cells, shard.cell_count);
    for cell in &shard.cells {
        put_u32(&mut cells, cell.cell);
        let stats = &cell.stats;
        for count in [
            stats.bounce_rays,
            stats.candidates,
            stats.escaped,
            stats.one_sided_backs,
        ] {
            put_u64(&mut cells, count);
        }
        put_u32(&mut cells, stats.lost.len() as u32);
        for lost in &stats.lost {
            put_u32(&mut cells, lost.cell);
            put_u32(&mut cells, lost.texel);
            put_f32s(&mut cells, &lost.albedo);
        }
        put_u32(&mut cells, cell.candidates.len() as u32);
        for (source, condition, count) in &cell.candidates {
            put_u32(&mut cells, *source);
            put_condition(&mut cells, condition);
            put_u32(&mut cells, *count);
        }
    }
    cells
}

/// The layout's cell count and the cells of a `cells` section, every index checked: cells
/// below the count, condition ids below `objects`, texels below `atlas_texels`.
pub(crate) fn decode(
    bytes: &[u8],
    objects: u32,
    atlas_texels: u32,
) -> Result<(u32, Vec<CellOutput>), String> {
    let mut reader = Reader::new(bytes);
    let cell_count = reader.u32()?;
    let mut cells = Vec::new();
    while reader.left() > 0 {
        let cell = reader.u32()?;
        if cell >= cell_count {
            return Err(format!("cell {cell} of {cell_count}"));
        }
        let mut stats = IndirectStats {
            bounce_rays: reader.u64()?,
            candidates: reader.u64()?,
            escaped: reader.u64()?,
            one_sided_backs: reader.u64()?,
            ..IndirectStats::default()
        };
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
            stats.lost.push(hit);
        }
        let count = reader.count(16, "candidates")?;
        let mut candidates = Vec::with_capacity(count);
        for _ in 0..count {
            let source = reader.u32()?;
            if source >= cell_count {
                return Err(format!(
                    "a ray of cell {cell} reaches cell {source} of {cell_count}"
                ));
            }
            let condition = reader.condition(objects)?;
            candidates.push((source, condition, reader.u32()?));
        }
        cells.push(CellOutput {
            cell,
            candidates,
            stats,
        });
    }
    Ok((cell_count, cells))
}

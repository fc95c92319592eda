//! `indirect.bin`: bounced light's cells and gather table, little-endian.
//!
//! Layout: eight u32 counts (bounces, samples per cell, cell size, cells C, back cells B,
//! texels T, conditions K, entries N), then per cell its mesh (u32) and albedo (3 × f32),
//! per back cell its front cell (u32; back cells are the last B cells), per texel its
//! cell (u32) and stencil (4 × u32 cells, 4 × u16 weights), per condition |P|, |A| and their
//! object ids (u32 each), C + 1 entry offsets (u32), and N entries (source, condition,
//! count: 3 × u32). Decoding checks every count against the file's length and every index
//! against what it indexes, so a decoded table can be gathered without bounds surprises.
//!
//! A bounce shard carries its cell layout (`encode_field`): cell size, cells C, back cells B
//! and texels T (u32 each), per cell its mesh, per back cell its front cell, and per texel its
//! cell and stencil, as above; `decode_field` checks it as `decode` does.

use super::le_bytes::{put_condition, put_u32, Put, Reader};
use super::sink::Sink;
use crate::bake::cells::{CellField, Stencil, NO_CELL, STENCIL_ONE};
use crate::bake::indirect::{GatherEntry, Indirect};

/// The file's name in the bake directory; present only in bakes with bounces.
pub(crate) const INDIRECT_FILE: &str = "indirect.bin";

/// The bounce table `indirect` as the bytes of `indirect.bin`, in the layout above, put
/// into `out` as they are made.
pub(crate) fn encode_into(indirect: &Indirect, out: &mut impl Put) {
    let field = &indirect.field;
    for count in [
        indirect.bounces,
        indirect.samples_per_cell,
        field.cell_size,
        field.cell_mesh.len() as u32,
        field.back_of.len() as u32,
        field.texel_cell.len() as u32,
        indirect.conditions.len() as u32,
        indirect.entries.len() as u32,
    ] {
        put_u32(out, count);
    }
    for (mesh, albedo) in field.cell_mesh.iter().zip(&indirect.cell_albedo) {
        let mut cell = [0u8; 16];
        cell[..4].copy_from_slice(&mesh.to_le_bytes());
        for (bytes, channel) in cell[4..].chunks_exact_mut(4).zip(albedo) {
            bytes.copy_from_slice(&channel.to_le_bytes());
        }
        out.put(&cell);
    }
    put_texels(field, out);
    for condition in &indirect.conditions {
        put_condition(out, condition);
    }
    for &start in &indirect.entry_start {
        put_u32(out, start);
    }
    for entry in &indirect.entries {
        let mut bytes = [0u8; 12];
        for (word, value) in
            bytes
                .chunks_exact_mut(4)
                .zip([entry.source, entry.condition, entry.count])
        {
            word.copy_from_slice(&value.to_le_bytes());
        }
        out.put(&bytes);
    }
}

/// The back cells' front cells, then every texel's cell and stencil, as both the indirect
/// file and a `layout` section hold them (`read_back_cells`, `read_texels` read them back).
fn put_texels(field: &CellField, out: &mut impl Put) {
    for &front in &field.back_of {
        put_u32(out, front);
    }
    for (cell, stencil) in field.texel_cell.iter().zip(&field.stencils) {
        let mut texel = [0u8; 28];
        let words = std::iter::once(*cell).chain(stencil.cells);
        for (bytes, word) in texel[..20].chunks_exact_mut(4).zip(words) {
            bytes.copy_from_slice(&word.to_le_bytes());
        }
        for (bytes, weight) in texel[20..].chunks_exact_mut(2).zip(stencil.weights) {
            bytes.copy_from_slice(&weight.to_le_bytes());
        }
        out.put(&texel);
    }
}

/// The cells `field` as the bytes of a bounce shard's `layout` section (module doc).
pub(crate) fn encode_field(field: &CellField) -> Vec<u8> {
    let mut out = Vec::with_capacity(16 + 4 * field.cell_mesh.len() + 28 * field.texel_cell.len());
    encode_field_into(field, &mut out);
    out
}

/// `encode_field`, put into `out` as it is made.
pub(crate) fn encode_field_into(field: &CellField, out: &mut impl Put) {
    for count in [
        field.cell_size,
        field.cell_mesh.len() as u32,
        field.back_of.len() as u32,
        field.texel_cell.len() as u32,
    ] {
        put_u32(out, count);
    }
    for &mesh in &field.cell_mesh {
        put_u32(out, mesh);
    }
    put_texels(field, out);
}

/// The digest of the cells `field`: xxh3-64 of `encode_field(field)`, what a bounce shard
/// file records as its `layout` section's checksum (hashed as it is encoded, never whole).
pub fn field_digest(field: &CellField) -> u64 {
    let mut hasher = Sink::hasher();
    encode_field_into(field, &mut hasher);
    hasher.digest()
}

/// Reads a `layout` section (`encode_field`) back into the cells, checking every count
/// against the length and every index against `limits` (its `objects` unused).
pub(crate) fn decode_field(bytes: &[u8], limits: &Limits) -> Result<CellField, String> {
    let mut r = Reader::new(bytes);
    let cell_size = r.u32()?;
    if cell_size == 0 {
        return Err("a cell size of 0".into());
    }
    let cells = r.count(4, "cells")?;
    let back_cells = r.count(4, "back cells")?;
    if back_cells > cells {
        return Err(format!("has {back_cells} back cells of {cells} cells"));
    }
    let texels = r.count(28, "texels")?;
    if texels != limits.texels {
        return Err(format!("has {texels} texels, the atlas {}", limits.texels));
    }
    let mut cell_mesh = Vec::with_capacity(cells);
    for _ in 0..cells {
        let mesh = r.u32()?;
        if mesh >= limits.meshes {
            return Err(format!("a cell names mesh {mesh} of {}", limits.meshes));
        }
        cell_mesh.push(mesh);
    }
    let front_count = cells - back_cells;
    let back_of = read_back_cells(&mut r, &cell_mesh, front_count, back_cells)?;
    let (texel_cell, stencils) = read_texels(&mut r, texels, front_count)?;
    if r.left() != 0 {
        return Err(format!("has {} bytes past its data", r.left()));
    }
    Ok(CellField {
        cell_size,
        cell_mesh,
        texel_cell,
        stencils,
        back_of,
    })
}

/// What the rest of the bake says the table must fit.
pub(crate) struct Limits {
    /// Texels in the atlas: the table must have one entry per texel.
    pub texels: usize,
    /// Meshes in the bake: every cell's mesh must be below it.
    pub meshes: u32,
    /// Toggleable objects in the bake: every condition's object ids must be below it.
    pub objects: u32,
}

/// Reads `indirect.bin` back into a bounce table, checking every count against the length
/// and every index against `limits`. An error says what in the file is wrong.
pub(crate) fn decode(bytes: &[u8], limits: &Limits) -> Result<Indirect, String> {
    let mut r = Reader::new(bytes);
    let header = read_header(&mut r, limits)?;
    let cells = header.cells;
    let (cell_mesh, cell_albedo) = read_cells(&mut r, cells, limits)?;
    let front_count = cells - header.back_cells;
    let back_of = read_back_cells(&mut r, &cell_mesh, front_count, header.back_cells)?;
    let (texel_cell, stencils) = read_texels(&mut r, header.texels, front_count)?;
    let mut conditions = Vec::with_capacity(header.condition_count);
    for _ in 0..header.condition_count {
        conditions.push(r.condition(limits.objects)?);
    }
    let entry_start = read_entry_start(&mut r, cells, header.entry_count)?;
    let entries = read_entries(&mut r, &header)?;
    if r.left() != 0 {
        return Err(format!("has {} bytes past its data", r.left()));
    }
    Ok(Indirect {
        bounces: header.bounces,
        samples_per_cell: header.samples_per_cell,
        field: CellField {
            cell_size: header.cell_size,
            cell_mesh,
            texel_cell,
            stencils,
            back_of,
        },
        cell_albedo,
        conditions,
        entry_start,
        entries,
    })
}

/// The file's eight counts, checked.
struct Header {
    bounces: u32,
    samples_per_cell: u32,
    cell_size: u32,
    cells: usize,
    back_cells: usize,
    texels: usize,
    condition_count: usize,
    entry_count: usize,
}

/// Reads the eight counts, each checked against the bytes left and against `limits` as it
/// is read.
fn read_header(r: &mut Reader, limits: &Limits) -> Result<Header, String> {
    let bounces = r.u32()?;
    let samples_per_cell = r.u32()?;
    let cell_size = r.u32()?;
    if bounces == 0 || bounces > 16 || samples_per_cell == 0 || cell_size == 0 {
        return Err(format!(
            "bounces {bounces}, samples {samples_per_cell} or cell size {cell_size} out of range"
        ));
    }
    let cells = r.count(16, "cells")?;
    let back_cells = r.count(4, "back cells")?;
    if back_cells > cells {
        return Err(format!("has {back_cells} back cells of {cells} cells"));
    }
    let texels = r.count(28, "texels")?;
    if texels != limits.texels {
        return Err(format!("has {texels} texels, the atlas {}", limits.texels));
    }
    let condition_count = r.count(8, "conditions")?;
    let entry_count = r.count(12, "entries")?;
    Ok(Header {
        bounces,
        samples_per_cell,
        cell_size,
        cells,
        back_cells,
        texels,
        condition_count,
        entry_count,
    })
}

/// Per cell, its mesh and its albedo.
type CellsRead = (Vec<u32>, Vec<[f32; 3]>);

/// Reads `cells` cells' meshes (each below `limits.meshes`) and albedos (finite, not
/// negative).
fn read_cells(r: &mut Reader, cells: usize, limits: &Limits) -> Result<CellsRead, String> {
    let mut cell_mesh = Vec::with_capacity(cells);
    let mut cell_albedo = Vec::with_capacity(cells);
    for _ in 0..cells {
        let mesh = r.u32()?;
        if mesh >= limits.meshes {
            return Err(format!("a cell names mesh {mesh} of {}", limits.meshes));
        }
        let albedo = [r.f32()?, r.f32()?, r.f32()?];
        if !albedo.iter().all(|a| a.is_finite() && *a >= 0.0) {
            return Err(format!("a cell has albedo {albedo:?}"));
        }
        cell_mesh.push(mesh);
        cell_albedo.push(albedo);
    }
    Ok((cell_mesh, cell_albedo))
}

/// Reads each back cell's front cell: one of the `front_count` front cells, of the same mesh.
fn read_back_cells(
    r: &mut Reader,
    cell_mesh: &[u32],
    front_count: usize,
    back_cells: usize,
) -> Result<Vec<u32>, String> {
    let mut back_of = Vec::with_capacity(back_cells);
    for back in 0..back_cells {
        let front = r.u32()?;
        if front as usize >= front_count
            || cell_mesh[front as usize] != cell_mesh[front_count + back]
        {
            return Err(format!(
                "back cell {back} names front cell {front} (of {front_count}, or of another mesh)"
            ));
        }
        back_of.push(front);
    }
    Ok(back_of)
}

/// Reads every texel's cell and stencil: front cells only, stencil weights summing to 0 or
/// `STENCIL_ONE`.
fn read_texels(
    r: &mut Reader,
    texels: usize,
    front_count: usize,
) -> Result<(Vec<u32>, Vec<Stencil>), String> {
    // Texels read front cells only.
    let front_index = |cell: u32| -> Result<u32, String> {
        if cell as usize >= front_count {
            Err(format!(
                "a texel reads cell {cell}, not a front cell (of {front_count})"
            ))
        } else {
            Ok(cell)
        }
    };
    let mut texel_cell = Vec::with_capacity(texels);
    let mut stencils = Vec::with_capacity(texels);
    for _ in 0..texels {
        let cell = r.u32()?;
        texel_cell.push(if cell == NO_CELL {
            cell
        } else {
            front_index(cell)?
        });
        let mut stencil = Stencil::EMPTY;
        for c in stencil.cells.iter_mut() {
            *c = r.u32()?;
        }
        for w in stencil.weights.iter_mut() {
            *w = r.u16()?;
        }
        let mut sum = 0u32;
        for (&c, &w) in stencil.cells.iter().zip(&stencil.weights) {
            if w > 0 {
                front_index(c)?;
                sum += w as u32;
            }
        }
        if sum != 0 && sum != STENCIL_ONE as u32 {
            return Err(format!(
                "a stencil's weights sum to {sum}, not {STENCIL_ONE}"
            ));
        }
        stencils.push(stencil);
    }
    Ok((texel_cell, stencils))
}

/// Reads the `cells + 1` entry offsets: from 0 to `entry_count`, in order.
fn read_entry_start(r: &mut Reader, cells: usize, entry_count: usize) -> Result<Vec<u32>, String> {
    let mut entry_start = Vec::with_capacity(cells + 1);
    for _ in 0..=cells {
        entry_start.push(r.u32()?);
    }
    if entry_start.first() != Some(&0)
        || entry_start.last().copied() != Some(entry_count as u32)
        || entry_start.windows(2).any(|w| w[0] > w[1])
    {
        return Err("entry offsets do not run from 0 to the entry count in order".into());
    }
    Ok(entry_start)
}

/// Reads the gather entries: each a cell, a condition of the file and a count of 1 to the
/// samples per cell.
fn read_entries(r: &mut Reader, header: &Header) -> Result<Vec<GatherEntry>, String> {
    let (cells, condition_count, samples_per_cell) = (
        header.cells,
        header.condition_count,
        header.samples_per_cell,
    );
    let cell_index = |cell: u32| -> Result<u32, String> {
        if cell as usize >= cells {
            Err(format!("names cell {cell} of {cells}"))
        } else {
            Ok(cell)
        }
    };
    let mut entries = Vec::with_capacity(header.entry_count);
    for _ in 0..header.entry_count {
        let source = cell_index(r.u32()?)?;
        let condition = r.u32()?;
        if condition as usize >= condition_count {
            return Err(format!(
                "an entry names condition {condition} of {condition_count}"
            ));
        }
        let count = r.u32()?;
        if count == 0 || count > samples_per_cell {
            return Err(format!(
                "an entry counts {count} of {samples_per_cell} rays"
            ));
        }
        entries.push(GatherEntry {
            source,
            condition,
            count,
        });
    }
    Ok(entries)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn field() -> CellField {
        let stencil = |a: u32, b: u32| Stencil {
            cells: [a, b, NO_CELL, NO_CELL],
            weights: [STENCIL_ONE - 1000, 1000, 0, 0],
        };
        CellField {
            cell_size: 4,
            cell_mesh: vec![0, 1, 1],
            texel_cell: vec![0, 1, NO_CELL, 1],
            stencils: vec![stencil(0, 1), stencil(1, 0), Stencil::EMPTY, stencil(1, 1)],
            back_of: vec![1],
        }
    }

    fn limits() -> Limits {
        Limits {
            texels: 4,
            meshes: 2,
            objects: 0,
        }
    }

    #[test]
    fn a_cell_layout_reads_back_as_written_and_its_digest_is_its_bytes() {
        let field = field();
        let bytes = encode_field(&field);
        assert_eq!(decode_field(&bytes, &limits()).expect("decodes"), field);
        assert_eq!(field_digest(&field), xxhash_rust::xxh3::xxh3_64(&bytes));
        let mut moved = field.clone();
        moved.texel_cell[0] = 1;
        assert_ne!(field_digest(&moved), field_digest(&field));
    }

    #[test]
    fn a_cell_layout_that_does_not_fit_is_refused() {
        let bytes = encode_field(&field());
        let short = decode_field(&bytes[..bytes.len() - 1], &limits());
        assert!(short.is_err());
        let other_atlas = Limits {
            texels: 5,
            ..limits()
        };
        assert!(decode_field(&bytes, &other_atlas).is_err_and(|e| e.contains("texels")));
        let fewer_meshes = Limits {
            meshes: 1,
            ..limits()
        };
        assert!(decode_field(&bytes, &fewer_meshes).is_err_and(|e| e.contains("mesh")));
        // A texel reading the back cell (cell 2) is refused: texels read front cells only.
        let mut back = field();
        back.texel_cell[1] = 2;
        assert!(decode_field(&encode_field(&back), &limits()).is_err());
    }
}

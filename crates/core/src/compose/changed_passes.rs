//! A state's passes recomputed only where they can change, with the very bits of the whole
//! passes (`bounce::propagate`).
//!
//! X_{k+1}(c) depends on nothing but c's resolved row and X_k at the row's sources. So when
//! a change makes X_0' differ from X_0 in a set of cells D_0 and resolves the rows R again
//! (the cells an object toggle conditions), X_{k+1}' can differ from X_{k+1} only in
//! C_{k+1} = R ∪ readers(D_k), where D_k are the cells whose X_k' differs; every other cell
//! keeps its X_{k+1} bit for bit, and the cells of C_{k+1} are gathered with the same
//! arithmetic as a whole pass (`bounce::gathered_cell`), so they too get the bits a whole
//! pass gives. I = Σ_k X_k is summed again, in bounce order, where some X_k moved.
//!
//! Where rooms are closed, a change's cells stay in a few rooms for every bounce; in an open
//! hall every cell sees the change after one bounce and the pass covers all cells (when
//! C_{k+1} holds more than half of them the whole pass is run, which costs no more).

use std::sync::Arc;

use rayon::prelude::*;

use super::bounce::{gathered_cell, reflected, summed, Passes, ResolvedGather};
use crate::bake::indirect::Indirect;

/// The gather table transposed: per source cell, the cells with an entry reading it
/// (whatever its condition), ascending.
#[derive(Clone, Debug, Default)]
pub struct Readers {
    start: Vec<u32>,
    cells: Vec<u32>,
}

impl Readers {
    /// The readers of every cell of `indirect`'s table.
    pub fn new(indirect: &Indirect) -> Readers {
        let count = indirect.field.cell_count();
        let mut start = vec![0u32; count + 1];
        for cell in 0..count {
            for source in sources(indirect, cell) {
                if let Some(n) = start.get_mut(source as usize + 1) {
                    *n += 1;
                }
            }
        }
        for i in 1..start.len() {
            start[i] += start[i - 1];
        }
        let mut next = start.clone();
        let mut cells = vec![0u32; start.last().copied().unwrap_or(0) as usize];
        for cell in 0..count {
            for source in sources(indirect, cell) {
                if let Some(at) = next.get_mut(source as usize) {
                    cells[*at as usize] = cell as u32;
                    *at += 1;
                }
            }
        }
        Readers { start, cells }
    }

    /// The cells reading `source`.
    pub fn of(&self, source: u32) -> &[u32] {
        let source = source as usize;
        match (self.start.get(source), self.start.get(source + 1)) {
            (Some(&from), Some(&to)) => &self.cells[from as usize..to as usize],
            _ => &[],
        }
    }
}

/// The distinct sources `cell`'s entries read (its entries are by source, so a repeat is
/// its neighbour).
fn sources(indirect: &Indirect, cell: usize) -> impl Iterator<Item = u32> + '_ {
    let entries = indirect.cell_entries(cell);
    entries
        .iter()
        .enumerate()
        .filter(move |(i, entry)| *i == 0 || entries[i - 1].source != entry.source)
        .map(|(_, entry)| entry.source)
}

/// The cells whose value differs bit for bit between `new` and `old`.
fn differing(new: &[[f32; 3]], old: &[[f32; 3]]) -> Vec<u32> {
    new.iter()
        .zip(old)
        .enumerate()
        .filter(|(_, (a, b))| a.map(f32::to_bits) != b.map(f32::to_bits))
        .map(|(cell, _)| cell as u32)
        .collect()
}

/// The passes of a state whose X_0 is `direct` and whose table is `gather`, from those of a
/// state (`before`, from `direct_before`) whose table differed at most in the rows of
/// `changed_rows`: the bits `bounce::propagate_passes(indirect, gather, direct)` gives.
pub fn propagate_changed(
    indirect: &Indirect,
    gather: &ResolvedGather,
    direct: &[[f32; 3]],
    before: &Passes,
    direct_before: &[[f32; 3]],
    changed_rows: &[u32],
    readers: &Readers,
) -> Passes {
    let count = indirect.field.cell_count();
    let inverse_samples = 1.0 / indirect.samples_per_cell.max(1) as f32;
    let mut changed = differing(direct, direct_before);
    let mut moved = vec![false; count];
    let mut bounces: Vec<Vec<[f32; 3]>> = Vec::with_capacity(before.bounces.len());
    let mut marked = vec![false; count];
    for old in &before.bounces {
        let previous = bounces.last().map_or(direct, |x| x.as_slice());
        let reflected = reflected(indirect, previous);
        let mut candidates: Vec<u32> = Vec::new();
        for &cell in changed_rows
            .iter()
            .chain(changed.iter().flat_map(|&source| readers.of(source)))
        {
            if let Some(flag) = marked.get_mut(cell as usize) {
                if !*flag {
                    *flag = true;
                    candidates.push(cell);
                }
            }
        }
        for &cell in &candidates {
            marked[cell as usize] = false;
        }
        tracing::debug!(
            "changed passes: bounce {} gathers {} of {count} cells ({} moved before it)",
            bounces.len() + 1,
            candidates.len(),
            changed.len()
        );
        let gathered = |cell: usize| gathered_cell(gather, &reflected, inverse_samples, cell);
        let next: Vec<[f32; 3]> = if candidates.len() > count / 2 {
            (0..count)
                .into_par_iter()
                .with_min_len(256)
                .map(gathered)
                .collect()
        } else {
            let fresh: Vec<(u32, [f32; 3])> = candidates
                .par_iter()
                .with_min_len(64)
                .map(|&cell| (cell, gathered(cell as usize)))
                .collect();
            let mut next = old.clone();
            for (cell, value) in fresh {
                next[cell as usize] = value;
            }
            next
        };
        changed = differing(&next, old);
        for &cell in &changed {
            moved[cell as usize] = true;
        }
        bounces.push(next);
    }
    let mut total = (*before.total).clone();
    for (cell, t) in total.iter_mut().enumerate() {
        if moved[cell] {
            *t = summed(bounces.iter().map(|x| &x[cell]));
        }
    }
    Passes {
        bounces,
        total: Arc::new(total),
    }
}

//! A bounce shard's cells as `merge` joins them (`ShardCells`): per cell its id, its rays'
//! stats and lost hits, and its candidates as gather entries whose conditions index the
//! shard's own distinct conditions, decoded from a shard file straight into this form
//! (`store::shard_cells`), and built so as tracing goes (`indirect::CellRays::trace`): never
//! as one `Condition` per candidate.
//! `gather` joins a complete set, in cell order, into the bake's gather table, for a merge
//! of shards as for one machine's cells (one shard of them all): the same table either way.

use std::collections::HashMap;
use std::hash::BuildHasherDefault;

use crate::bake::condition::Condition;
use crate::bake::indirect::{FoldHasher, GatherEntry, GatherTable, IndirectStats, LostHit};

/// One bounce shard's cells, in cell order (module doc).
#[derive(Clone, Debug, PartialEq)]
pub struct ShardCells {
    ids: Vec<u32>,
    /// Per cell: bounce rays, candidates, escaped, one-sided backs (`IndirectStats`).
    stats: Vec<[u64; 4]>,
    /// Cell i's lost hits are `lost[lost_start[i]..lost_start[i + 1]]`.
    lost_start: Vec<u32>,
    lost: Vec<LostHit>,
    /// Cell i's entries are `entries[entry_start[i]..entry_start[i + 1]]`.
    entry_start: Vec<u32>,
    /// Conditions index `conditions`.
    entries: Vec<GatherEntry>,
    /// The distinct conditions, in the order the entries first name them.
    conditions: Vec<Condition>,
}

/// One cell of a `ShardCells`, for encoding.
pub(crate) struct CellView<'a> {
    pub id: u32,
    pub stats: [u64; 4],
    pub lost: &'a [LostHit],
    /// (source, condition, count), by source then condition.
    pub candidates: Vec<(u32, &'a Condition, u32)>,
}

impl ShardCells {
    /// Cells held.
    pub fn len(&self) -> usize {
        self.ids.len()
    }

    /// Whether it holds no cell.
    pub fn is_empty(&self) -> bool {
        self.ids.is_empty()
    }

    /// The cells' ids, in order.
    pub fn ids(&self) -> &[u32] {
        &self.ids
    }

    /// Bounce rays its cells traced.
    pub fn bounce_rays(&self) -> u64 {
        self.stats.iter().map(|s| s[0]).sum()
    }

    /// Cell i.
    pub(crate) fn cell(&self, i: usize) -> CellView<'_> {
        let lost = &self.lost[self.lost_start[i] as usize..self.lost_start[i + 1] as usize];
        let entries = &self.entries[self.entry_start[i] as usize..self.entry_start[i + 1] as usize];
        CellView {
            id: self.ids[i],
            stats: self.stats[i],
            lost,
            candidates: entries
                .iter()
                .map(|e| (e.source, &self.conditions[e.condition as usize], e.count))
                .collect(),
        }
    }
}

/// Builds a `ShardCells` cell by cell, interning conditions as they come.
pub(crate) struct ShardCellsBuilder {
    cells: ShardCells,
    ids: HashMap<Condition, u32, BuildHasherDefault<FoldHasher>>,
    unconditional: Option<u32>,
    last: u32,
}

impl ShardCellsBuilder {
    /// A builder for about `cells` cells.
    pub(crate) fn with_capacity(cells: usize) -> ShardCellsBuilder {
        let mut lost_start = Vec::with_capacity(cells + 1);
        lost_start.push(0);
        let mut entry_start = Vec::with_capacity(cells + 1);
        entry_start.push(0);
        ShardCellsBuilder {
            cells: ShardCells {
                ids: Vec::with_capacity(cells),
                stats: Vec::with_capacity(cells),
                lost_start,
                lost: Vec::new(),
                entry_start,
                entries: Vec::new(),
                conditions: Vec::new(),
            },
            ids: HashMap::default(),
            unconditional: None,
            last: u32::MAX,
        }
    }

    /// One traced cell (`indirect::CellRays::trace`): its id, its merged candidates and
    /// what its rays did.
    pub(crate) fn push_cell(
        &mut self,
        id: u32,
        candidates: Vec<(u32, Condition, u32)>,
        stats: IndirectStats,
    ) {
        self.start_cell(
            id,
            [
                stats.bounce_rays,
                stats.candidates,
                stats.escaped,
                stats.one_sided_backs,
            ],
        );
        for hit in stats.lost {
            self.push_lost(hit);
        }
        for (source, condition, count) in candidates {
            self.push_candidate(source, condition, count);
        }
    }

    /// Closes the cell before (if any) and opens cell `id` with `stats`.
    pub(crate) fn start_cell(&mut self, id: u32, stats: [u64; 4]) {
        self.close_cell();
        self.cells.ids.push(id);
        self.cells.stats.push(stats);
    }

    fn close_cell(&mut self) {
        let cells = &mut self.cells;
        if cells.entry_start.len() == cells.ids.len() {
            cells.entry_start.push(cells.entries.len() as u32);
            cells.lost_start.push(cells.lost.len() as u32);
        }
    }

    /// A lost hit of the open cell.
    pub(crate) fn push_lost(&mut self, hit: LostHit) {
        self.cells.lost.push(hit);
    }

    /// A candidate of the open cell.
    pub(crate) fn push_candidate(&mut self, source: u32, condition: Condition, count: u32) {
        // Most candidates are unconditional or meet the condition the one before met: both
        // are found unhashed.
        let conditions = &mut self.cells.conditions;
        let id = match self.unconditional {
            Some(id) if condition.is_unconditional() => id,
            _ if conditions.get(self.last as usize) == Some(&condition) => self.last,
            _ => match self.ids.get(&condition) {
                Some(&id) => id,
                None => {
                    let id = conditions.len() as u32;
                    if condition.is_unconditional() {
                        self.unconditional = Some(id);
                    }
                    self.ids.insert(condition.clone(), id);
                    conditions.push(condition);
                    id
                }
            },
        };
        self.last = id;
        self.cells.entries.push(GatherEntry {
            source,
            condition: id,
            count,
        });
    }

    /// An unconditional candidate of the open cell (`push_candidate` of the unconditional
    /// condition, without making one).
    pub(crate) fn push_unconditional(&mut self, source: u32, count: u32) {
        let Some(id) = self.unconditional else {
            return self.push_candidate(source, Condition::default(), count);
        };
        self.last = id;
        self.cells.entries.push(GatherEntry {
            source,
            condition: id,
            count,
        });
    }

    /// The cells built.
    pub(crate) fn finish(mut self) -> ShardCells {
        self.close_cell();
        self.cells
    }
}

/// The gather table and the rays' stats of every cell of `shards`, in cell order: `shards`
/// are one complete set sorted by index, shard i holding exactly the cells c with
/// c mod N = i (`holds_exactly_its_own`), of `cell_count` cells. Conditions are numbered in
/// the order the cells' entries first name them, whatever the shards.
pub(crate) fn gather(
    mut shards: Vec<ShardCells>,
    cell_count: usize,
) -> (GatherTable, IndirectStats) {
    let count = shards.len().max(1);
    let entries: usize = shards.iter().map(|s| s.entries.len()).sum();
    let lost: usize = shards.iter().map(|s| s.lost.len()).sum();
    let mut table = GatherTable {
        conditions: Vec::new(),
        entry_start: Vec::with_capacity(cell_count + 1),
        entries: Vec::with_capacity(entries),
    };
    let mut stats = IndirectStats {
        lost: Vec::with_capacity(lost),
        ..IndirectStats::default()
    };
    for shard in &shards {
        for cell in &shard.stats {
            stats.bounce_rays += cell[0];
            stats.candidates += cell[1];
            stats.escaped += cell[2];
            stats.one_sided_backs += cell[3];
        }
    }
    // Per shard, its conditions' ids in the table (u32::MAX: not met yet in it); `ids`, every
    // condition's, whichever shard met it first.
    let mut global: Vec<Vec<u32>> = shards
        .iter()
        .map(|s| vec![u32::MAX; s.conditions.len()])
        .collect();
    let mut ids: HashMap<Condition, u32, BuildHasherDefault<FoldHasher>> = HashMap::default();
    table.entry_start.push(0);
    for cell in 0..cell_count {
        let (at, i) = (cell % count, cell / count);
        let shard = &mut shards[at];
        let map = &mut global[at];
        let lost = shard.lost_start[i] as usize..shard.lost_start[i + 1] as usize;
        stats.lost.extend_from_slice(&shard.lost[lost]);
        let entries = shard.entry_start[i] as usize..shard.entry_start[i + 1] as usize;
        for entry in &shard.entries[entries] {
            let local = entry.condition as usize;
            if map[local] == u32::MAX {
                // Met first in this shard, perhaps met before in another.
                let condition = std::mem::take(&mut shard.conditions[local]);
                map[local] = *ids.entry(condition).or_insert_with_key(|condition| {
                    table.conditions.push(condition.clone());
                    table.conditions.len() as u32 - 1
                });
            }
            table.entries.push(GatherEntry {
                condition: map[local],
                ..*entry
            });
        }
        table.entry_start.push(table.entries.len() as u32);
    }
    (table, stats)
}

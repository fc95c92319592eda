//! The condition of a baked contribution: the toggleable objects that must be present (P:
//! the light is emitted by them) and those that must be absent (A: the shadow ray passes
//! through them). A contribution shows in visibility state E exactly when P ⊆ E and A ∩ E = ∅.

use serde::{Deserialize, Serialize};

/// When a baked contribution shows: the toggleable objects that must be present (P) and those
/// that must be absent (A). It holds in visibility state E exactly when P ⊆ E and A ∩ E = ∅.
// Hash is derived, equality written out below: the same relation (both sets' ids in order).
#[allow(clippy::derived_hash_with_manual_eq)]
#[derive(Clone, Debug, Default, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
pub struct Condition {
    /// P, sorted, no repeats.
    pub present: Vec<u32>,
    /// A, sorted, no repeats.
    pub absent: Vec<u32>,
}

/// The derived equality, but with the ids compared in place: the sets are few ids, mostly
/// none, and the derived slice comparison calls `memcmp` per set, which cost a gather pass
/// and the bake's hot loops more than the comparison itself.
impl PartialEq for Condition {
    #[inline]
    fn eq(&self, other: &Condition) -> bool {
        same_ids(&self.present, &other.present) && same_ids(&self.absent, &other.absent)
    }
}

/// a == b for short id lists, element by element (no library call).
#[inline]
fn same_ids(a: &[u32], b: &[u32]) -> bool {
    a.len() == b.len() && a.iter().zip(b).all(|(x, y)| x == y)
}

impl Condition {
    pub(crate) fn is_unconditional(&self) -> bool {
        self.present.is_empty() && self.absent.is_empty()
    }

    /// P ⊆ E and A ∩ E = ∅, with E given as a visibility flag per object.
    pub fn holds(&self, visible: &[bool]) -> bool {
        self.present.iter().all(|&m| visible[m as usize])
            && !self.absent.iter().any(|&m| visible[m as usize])
    }

    /// |A ∩ E|: how many visible objects this contribution passes through (the poster's model
    /// subtracts it that many times).
    pub fn blocking_count(&self, visible: &[bool]) -> usize {
        self.absent.iter().filter(|&&m| visible[m as usize]).count()
    }

    /// Whether object m appears in the condition at all.
    pub fn mentions(&self, object: u32) -> bool {
        self.present.binary_search(&object).is_ok() || self.absent.binary_search(&object).is_ok()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn holds_exactly_when_present_visible_and_absent_hidden() {
        let condition = Condition {
            present: vec![0],
            absent: vec![1, 2],
        };
        assert!(condition.holds(&[true, false, false]));
        assert!(!condition.holds(&[false, false, false]));
        assert!(!condition.holds(&[true, true, false]));
        assert!(!condition.holds(&[true, false, true]));
        assert_eq!(condition.blocking_count(&[true, true, true]), 2);
        assert!(Condition::default().holds(&[true, true]));
    }
}

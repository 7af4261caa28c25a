//! The core's identifiers: clients, transfers, store batches, and the leases that keep ship
//! and transfer ids unique across crashes.

use std::fmt;

use serde::{Deserialize, Serialize};

/// A client connection, numbered by the shell in the order it accepted them.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct ClientId(pub u64);

impl fmt::Display for ClientId {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "c{}", self.0)
    }
}

/// One transfer of a ship between two cells: the source cell's index in the top 16 bits and
/// the source's own sequence number below, so ids are unique in the grid by construction, and
/// a destination can tell which of a source's transfers are older than another.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
pub struct TransferId(pub u64);

/// Bits of a [`TransferId`] below the source cell's index.
pub const TRANSFER_SEQ_BITS: u32 = 48;

impl TransferId {
    /// The `seq`-th transfer of the cell with grid index `cell`.
    pub fn new(cell: usize, seq: u64) -> TransferId {
        TransferId(((cell as u64) << TRANSFER_SEQ_BITS) | (seq & ((1 << TRANSFER_SEQ_BITS) - 1)))
    }

    /// The source cell's grid index.
    pub fn source(self) -> usize {
        (self.0 >> TRANSFER_SEQ_BITS) as usize
    }

    /// The source's sequence number.
    pub fn seq(self) -> u64 {
        self.0 & ((1 << TRANSFER_SEQ_BITS) - 1)
    }
}

impl fmt::Display for TransferId {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{:016x}", self.0)
    }
}

/// A batch of store writes, numbered from 1 in the order the core hands them out; the store
/// commits them in that order.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Default)]
pub struct BatchId(pub u64);

impl fmt::Display for BatchId {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "b{}", self.0)
    }
}

/// Ids handed out from a range whose end is committed before any id of it is used (the
/// hi/lo scheme): after a crash the counter restarts at the committed end, so no id is ever
/// used twice, whatever was lost; a crash wastes at most one block.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Lease {
    /// The next id to hand out.
    pub next: u64,
    /// The committed end (exclusive): ids below it may be used.
    pub committed: u64,
    /// An end asked of the store and not committed yet.
    pub requested: Option<u64>,
    /// The last id of the range (inclusive).
    pub last: u64,
}

/// Ids a lease asks for at a time.
pub const LEASE_BLOCK: u64 = 64;

impl Lease {
    /// A lease over `first..=last` whose committed end is `committed` (a fresh store: `first`).
    pub fn new(first: u64, last: u64, committed: u64) -> Lease {
        let committed = committed.clamp(first, last.saturating_add(1));
        Lease { next: committed, committed, requested: None, last }
    }

    /// Every id of `first..=last` usable at once (a server without a store: nothing survives
    /// it, so nothing needs committing).
    pub fn unlimited(first: u64, last: u64) -> Lease {
        let end = last.saturating_add(1);
        Lease { next: first.min(end), committed: end, requested: None, last }
    }

    /// The next id, if the committed range has one.
    pub fn take(&mut self) -> Option<u64> {
        (self.next < self.committed).then(|| {
            self.next += 1;
            self.next - 1
        })
    }

    /// A new end to commit when fewer than half a block (or fewer than `demand` ids) are
    /// left and none is asked for yet.
    pub fn wants(&mut self, demand: u64) -> Option<u64> {
        let end = self.last.saturating_add(1);
        let left = self.committed - self.next;
        if self.requested.is_some() || self.committed >= end || left >= (LEASE_BLOCK / 2).max(demand) {
            return None;
        }
        let want = (self.committed + LEASE_BLOCK).max(self.next + demand + LEASE_BLOCK / 2).min(end);
        self.requested = Some(want);
        Some(want)
    }

    /// The store committed `end`.
    pub fn committed_to(&mut self, end: u64) {
        self.committed = self.committed.max(end);
        if self.requested.is_some_and(|r| r <= self.committed) {
            self.requested = None;
        }
    }

    /// Whether every id of the range is used.
    pub fn exhausted(&self) -> bool {
        self.next > self.last
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn transfer_ids_carry_their_source_and_order() {
        let a = TransferId::new(3, 41);
        assert_eq!((a.source(), a.seq()), (3, 41));
        assert!(TransferId::new(3, 40) < a && a < TransferId::new(3, 42));
        assert_eq!(a.to_string(), "0003000000000029");
    }

    #[test]
    fn a_lease_hands_out_only_committed_ids_and_restarts_past_them() {
        let mut l = Lease::new(100, 1000, 100);
        assert_eq!(l.take(), None, "nothing committed yet");
        let end = l.wants(0).unwrap();
        assert_eq!(end, 164);
        assert_eq!(l.wants(0), None, "one request at a time");
        l.committed_to(end);
        let used: Vec<u64> = (0..40).map_while(|_| l.take()).collect();
        assert_eq!(used.first(), Some(&100));
        assert_eq!(used.len(), 40);
        // Fewer than half a block left: ask for more.
        assert_eq!(l.wants(0), Some(228));
        // A crash now: a new lease starts at the committed end, past every id used.
        let after = Lease::new(100, 1000, 164);
        assert_eq!(after.next, 164);
        assert!(used.iter().all(|&u| u < after.next));
    }

    #[test]
    fn a_lease_ends_at_its_last_id() {
        let mut l = Lease::new(0, 9, 0);
        let end = l.wants(0).unwrap();
        l.committed_to(end);
        assert_eq!(l.committed, 10);
        assert_eq!((0..20).map_while(|_| l.take()).count(), 10);
        assert!(l.exhausted() && l.wants(0).is_none() && l.take().is_none());
        // A demand larger than a block is met in one request.
        let mut big = Lease::new(0, 10_000, 0);
        assert_eq!(big.wants(500), Some(532));
    }

    #[test]
    fn ids_print_as_the_logs_name_them() {
        assert_eq!(ClientId(7).to_string(), "c7");
        assert_eq!(BatchId(12).to_string(), "b12");
        assert_eq!(TransferId::new(0xffff, u64::MAX).to_string(), "ffffffffffffffff");
        // A sequence number past 48 bits wraps within its cell, never into the cell's bits.
        let wrapped = TransferId::new(2, (1 << TRANSFER_SEQ_BITS) + 5);
        assert_eq!((wrapped.source(), wrapped.seq()), (2, 5));
    }

    #[test]
    fn a_lease_is_exhausted_only_past_its_last_id() {
        let mut l = Lease::new(5, 7, 8);
        assert_eq!((l.next, l.committed), (8, 8), "a committed end past the range is its end");
        assert!(l.exhausted() && l.take().is_none() && l.wants(1).is_none());
        let mut l = Lease::new(5, 7, 7);
        assert!(!l.exhausted(), "the last id is still to use");
        assert_eq!(l.wants(0), Some(8));
        l.committed_to(8);
        assert_eq!((l.take(), l.take()), (Some(7), None));
        assert!(l.exhausted());
        // A committed end below the range starts at its first id.
        let l = Lease::new(5, 7, 0);
        assert_eq!((l.next, l.committed, l.requested), (5, 5, None));
    }

    #[test]
    fn a_lease_keeps_its_highest_commit_and_its_request_until_met() {
        let mut l = Lease::new(0, 1000, 0);
        let want = l.wants(0).unwrap();
        l.committed_to(want - 1);
        assert_eq!(l.committed, want - 1);
        assert_eq!(l.requested, Some(want), "a commit short of the request leaves it asked");
        assert_eq!(l.wants(0), None);
        l.committed_to(want);
        assert_eq!(l.requested, None);
        // An older, lower commit arriving late takes nothing back.
        l.committed_to(10);
        assert_eq!(l.committed, want);
        // With plenty left, nothing is asked; with a demand above what is left, it is.
        assert_eq!(l.wants(0), None);
        assert_eq!(l.wants(200), Some(200 + LEASE_BLOCK / 2));
    }

    #[test]
    fn an_unlimited_lease_hands_out_its_whole_range_and_asks_for_nothing() {
        let mut l = Lease::unlimited(3, 6);
        assert_eq!((l.next, l.committed, l.requested, l.last), (3, 7, None, 6));
        assert_eq!(l.wants(100), None);
        assert_eq!((0..10).map_while(|_| l.take()).collect::<Vec<_>>(), vec![3, 4, 5, 6]);
        assert!(l.exhausted());
        // The whole u64 range: its end saturates instead of wrapping to 0.
        let mut all = Lease::unlimited(u64::MAX - 1, u64::MAX);
        assert_eq!(all.committed, u64::MAX);
        assert_eq!(all.take(), Some(u64::MAX - 1));
    }
}

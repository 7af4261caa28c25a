//! A table of values by ship id kept as two arrays sorted by id: the ids alone (4 bytes an
//! entry, so a search stays in a few cache lines) and the values beside them.
//!
//! A server holds one table per client, each of hundreds of ships, and walks it once or
//! twice a tick (counting the budget, encoding, taking an ack), most of those walks in
//! increasing id order. Hundreds of clients' tables do not stay in the cache from one turn to
//! the next, and a hash map's lookups each waited on memory twice (its control bytes, then
//! the entry). Here a walk in id order reads both arrays forward, and a lookup out of order
//! searches the ids and then reads one value.

/// Values by id, sorted (see the module docs).
#[derive(Debug, Clone)]
pub struct IdTable<T> {
    ids: Vec<u32>,
    values: Vec<T>,
    /// Scratch of [`Self::insert_missing`].
    pending: Vec<(u32, T)>,
}

impl<T> Default for IdTable<T> {
    fn default() -> Self {
        IdTable { ids: Vec::new(), values: Vec::new(), pending: Vec::new() }
    }
}

/// How far [`IdTable::find_from`] looks ahead one entry at a time before it bisects what is
/// left (a walk over the ships in view skips a few entries at a time).
const SCAN: usize = 4;

impl<T> IdTable<T> {
    /// Entries.
    #[cfg(test)]
    fn len(&self) -> usize {
        self.ids.len()
    }

    /// The value of `id`.
    pub fn get(&self, id: u32) -> Option<&T> {
        self.find_from(0, id).ok().map(|at| &self.values[at])
    }

    /// Where `id` is (`Ok`) or would go (`Err`), searching from entry `from` on: a walk in
    /// increasing id order passes each answer's position (or insertion point) back as the next
    /// `from`. Every id before `from` must be less than `id` (else the answer is wrong, but
    /// still within the table).
    pub fn find_from(&self, from: usize, id: u32) -> Result<usize, usize> {
        let from = from.min(self.ids.len());
        let rest = &self.ids[from..];
        for (i, &x) in rest.iter().take(SCAN).enumerate() {
            if x >= id {
                return if x == id { Ok(from + i) } else { Err(from + i) };
            }
        }
        let skip = SCAN.min(rest.len());
        let at = from + skip + rest[skip..].partition_point(|&x| x < id);
        if self.ids.get(at) == Some(&id) {
            Ok(at)
        } else {
            Err(at)
        }
    }

    /// The value at position `at` (from [`Self::find_from`]).
    pub fn value(&self, at: usize) -> &T {
        &self.values[at]
    }

    /// The value at position `at`, to change.
    pub fn value_mut(&mut self, at: usize) -> &mut T {
        &mut self.values[at]
    }

    /// Removes `id`, if held, and gives its value.
    pub fn remove(&mut self, id: u32) -> Option<T> {
        let at = self.find_from(0, id).ok()?;
        self.ids.remove(at);
        Some(self.values.remove(at))
    }
}

impl<T: Copy> IdTable<T> {
    /// Adds each of `ids` that the table does not hold, with `value`, calling `fresh` with
    /// each one added, in one walk and one merge when `ids` are increasing (an id out of order
    /// is searched from the beginning; one repeated is added once).
    pub fn insert_missing(&mut self, ids: impl IntoIterator<Item = u32>, value: T, mut fresh: impl FnMut(u32)) {
        let mut pending = std::mem::take(&mut self.pending);
        pending.clear();
        let (mut from, mut last, mut most) = (0, None, None);
        for id in ids {
            if last.is_some_and(|l| id <= l) {
                from = 0;
            }
            last = Some(id);
            // Past every id before it, it cannot be pending yet.
            let in_order = most.is_none_or(|m| id > m);
            most = most.max(Some(id));
            match self.find_from(from, id) {
                Ok(at) => from = at,
                Err(at) => {
                    from = at;
                    if in_order || !pending.iter().any(|&(p, _)| p == id) {
                        pending.push((id, value));
                        fresh(id);
                    }
                }
            }
        }
        pending.sort_unstable_by_key(|e| e.0);
        self.insert_sorted(&mut pending);
        self.pending = pending;
    }

    /// Adds the entries of `new` (drained), which must be in increasing id order and hold no
    /// id the table holds, in one merge from the back: a tick's new ships cost one pass over
    /// the table, not one shift each.
    ///
    /// # Panics
    ///
    /// In debug builds, if `new` is out of order or repeats an id the table holds.
    pub(super) fn insert_sorted(&mut self, new: &mut Vec<(u32, T)>) {
        debug_assert!(new.windows(2).all(|w| w[0].0 < w[1].0), "new entries out of order");
        let Some(&(_, fill)) = new.first() else { return };
        let (old, add) = (self.ids.len(), new.len());
        self.ids.resize(old + add, 0);
        self.values.resize(old + add, fill);
        // Fill from the back: the largest of what is left of either goes last.
        let (mut i, mut w) = (old, old + add);
        while let Some(&(id, v)) = new.last() {
            if i > 0 && self.ids[i - 1] > id {
                i -= 1;
                w -= 1;
                self.ids[w] = self.ids[i];
                self.values[w] = self.values[i];
            } else {
                debug_assert!(i == 0 || self.ids[i - 1] != id, "id {id} inserted twice");
                w -= 1;
                self.ids[w] = id;
                self.values[w] = v;
                new.pop();
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::collections::BTreeMap;

    /// A small deterministic generator (xorshift), so the test needs no crate.
    fn next(state: &mut u64) -> u64 {
        *state ^= *state << 13;
        *state ^= *state >> 7;
        *state ^= *state << 17;
        *state
    }

    #[test]
    fn the_table_is_a_sorted_map_under_random_inserts_removes_and_walks() {
        let mut state = 0x9e37_79b9_7f4a_7c15u64;
        let mut table: IdTable<u64> = IdTable::default();
        let mut model: BTreeMap<u32, u64> = BTreeMap::new();
        for round in 0..400u64 {
            // Insert a batch of new ids (some rounds none), remove a few, change some values.
            let mut new: Vec<(u32, u64)> = Vec::new();
            for _ in 0..(next(&mut state) % 12) {
                let id = (next(&mut state) % 600) as u32;
                if !model.contains_key(&id) && !new.iter().any(|e| e.0 == id) {
                    new.push((id, round * 1000 + u64::from(id)));
                }
            }
            new.sort_unstable_by_key(|e| e.0);
            for &(id, v) in &new {
                model.insert(id, v);
            }
            table.insert_sorted(&mut new);
            assert!(new.is_empty(), "insert_sorted drains its input");
            for _ in 0..(next(&mut state) % 4) {
                let id = (next(&mut state) % 600) as u32;
                assert_eq!(table.remove(id), model.remove(&id), "remove {id}");
            }
            // A walk in increasing id order over a random subset of ids, held or not.
            let mut from = 0;
            let mut probe: Vec<u32> = (0..20).map(|_| (next(&mut state) % 620) as u32).collect();
            probe.sort_unstable();
            probe.dedup();
            for &id in &probe {
                let found = table.find_from(from, id);
                let at = match found {
                    Ok(at) => {
                        assert_eq!(Some(table.value(at)), model.get(&id), "walk finds {id}");
                        *table.value_mut(at) += 1;
                        *model.get_mut(&id).expect("held") += 1;
                        at
                    }
                    Err(at) => {
                        assert!(!model.contains_key(&id), "walk missed {id}");
                        at
                    }
                };
                assert_eq!(found, table.find_from(0, id), "a walk's answer is a search's");
                from = at;
            }
            assert_eq!(table.len(), model.len());
            let got: Vec<(u32, u64)> = table.ids.iter().copied().zip(table.values.iter().copied()).collect();
            let want: Vec<(u32, u64)> = model.iter().map(|(&k, &v)| (k, v)).collect();
            assert_eq!(got, want, "round {round}");
            for id in 0..620 {
                assert_eq!(table.get(id), model.get(&id));
            }
        }
    }

    #[test]
    fn missing_ids_are_added_once_in_order_or_not() {
        let mut table: IdTable<()> = IdTable::default();
        let mut told = Vec::new();
        table.insert_missing([3, 5, 9], (), |id| told.push(id));
        table.insert_missing([1, 5, 7, 9, 12], (), |id| told.push(id));
        assert_eq!(told, [3, 5, 9, 1, 7, 12]);
        // Out of order and repeated: each added once, the table still sorted.
        table.insert_missing([20, 15, 20, 3, 15, 2], (), |id| told.push(id));
        assert_eq!(told[6..], [20, 15, 2]);
        assert_eq!(table.ids, [1, 2, 3, 5, 7, 9, 12, 15, 20]);
        assert_eq!(table.remove(7), Some(()));
        assert_eq!(table.remove(7), None);
        table.insert_missing([7], (), |id| told.push(id));
        assert_eq!(told.last(), Some(&7), "a removed id is new again");
    }

    #[test]
    fn inserts_land_before_between_and_after_what_is_held() {
        let mut table: IdTable<u32> = IdTable::default();
        table.insert_sorted(&mut vec![(10, 10), (20, 20)]);
        table.insert_sorted(&mut vec![(1, 1), (15, 15), (30, 30), (31, 31)]);
        assert_eq!(table.ids, [1, 10, 15, 20, 30, 31]);
        assert_eq!(table.values, [1, 10, 15, 20, 30, 31]);
        // find_from past its scan: the bisection of the rest.
        let ids: Vec<(u32, u32)> = (100..200).map(|i| (i * 2, i)).collect();
        table.insert_sorted(&mut ids.clone());
        assert_eq!(table.find_from(0, 300), Ok(6 + 50));
        assert_eq!(table.find_from(3, 301), Err(6 + 51));
        assert_eq!(table.find_from(0, 0), Err(0));
        assert_eq!(table.find_from(0, 1000), Err(table.len()));
        assert_eq!(table.find_from(table.len() + 5, 1000), Err(table.len()));
    }
}

//! The ships a session knows: the snapshot interpolation buffer, the ships of the newest
//! snapshot, and each ship's hull from its class.
//!
//! Snapshots are ordered by world time, which every server of a grid shares (tick numbers
//! are per server). A snapshot newer than every one before is the *newest*; an older one
//! that was not seen yet is *late* (a datagram overtaken on the way): it is counted, and its
//! states serve the receiver as baselines, but it is not buffered, since the ships were posed
//! past it already; the same world time twice is a duplicate and is dropped.

use std::collections::HashMap;

use swell_shared::net::interp::InterpBuffer;
use swell_shared::net::protocol::{ShipState, Snapshot, Welcome};

/// A ship's hull as a client draws it, m.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Hull {
    /// Waterline length.
    pub length_m: f32,
    /// Beam.
    pub beam_m: f32,
    /// Keel to deck.
    pub depth_m: f32,
    /// Equilibrium draft (how deep the hull presses the water: its wake's source).
    pub draft_m: f32,
}

/// The hull of a ship whose class is not known: a mid-sized ship.
pub const DEFAULT_HULL: Hull = Hull { length_m: 32.0, beam_m: 8.5, depth_m: 6.4, draft_m: 2.6 };

/// Most ships whose hull a session remembers (a server spawning more is refused).
const MAX_HULLS: usize = 1 << 16;

/// Where a snapshot went.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Placed {
    /// Newer than every snapshot before.
    Newest,
    /// Older than the newest, not seen before: counted, not buffered.
    Late,
    /// A world time already buffered, or older than everything in a full buffer.
    Dropped,
}

/// Snapshots and hulls.
#[derive(Debug, Default)]
pub(super) struct Ships {
    buffer: Option<InterpBuffer>,
    newest_us: Option<i64>,
    ids: Vec<u32>,
    hulls: HashMap<u32, Hull>,
    classes: HashMap<String, Hull>,
    tick_us: Option<i64>,
}

impl Ships {
    /// Takes a Welcome's classes (each ship's class arrives as `ShipClasses` on the stream
    /// before the first snapshot that carries it). The first one sizes the buffer to the server's
    /// tick; after a migration the buffer is kept (world time is one for the grid).
    pub(super) fn welcome(&mut self, w: &Welcome) {
        for c in &w.ship_classes {
            let class = c.class();
            let hull = Hull {
                length_m: class.length_m as f32,
                beam_m: class.beam_m as f32,
                depth_m: class.hull_depth() as f32,
                draft_m: class.equilibrium_draft() as f32,
            };
            self.classes.insert(c.name.clone(), hull);
        }
        let tick_us = (1e6 / w.server_tick_hz).round() as i64;
        self.tick_us.get_or_insert(tick_us);
        self.buffer.get_or_insert_with(|| InterpBuffer::new(tick_us));
    }

    /// A ship entered the world; false if too many are known already.
    pub(super) fn spawned(&mut self, id: u32, class: &str) -> bool {
        if self.hulls.len() >= MAX_HULLS && !self.hulls.contains_key(&id) {
            return false;
        }
        self.hulls.insert(id, self.classes.get(class).copied().unwrap_or(DEFAULT_HULL));
        true
    }

    pub(super) fn removed(&mut self, id: u32) {
        self.hulls.remove(&id);
    }

    /// Whether ship `id`'s class is known.
    pub(super) fn knows(&self, id: u32) -> bool {
        self.hulls.contains_key(&id)
    }

    /// Whether a snapshot at `t_us` would be the newest.
    pub(super) fn is_newest(&self, t_us: i64) -> bool {
        self.newest_us.is_none_or(|t| t_us > t)
    }

    /// Buffers `s` (posed, its ships in id order) if it is the newest; a late one (`newest`
    /// false: its time is past what the replicas were posed at) only counts, unless its
    /// time is one the buffer holds.
    pub(super) fn push(&mut self, s: &mut Snapshot, newest: bool) -> Placed {
        let Some(buffer) = self.buffer.as_mut() else { return Placed::Dropped };
        s.ships.sort_by_key(|x| x.id);
        if !newest {
            return if buffer.holds(s.server_time_us) { Placed::Dropped } else { Placed::Late };
        }
        if !buffer.push(s.clone()) {
            return Placed::Dropped;
        }
        self.newest_us = Some(s.server_time_us);
        self.ids.clear();
        self.ids.extend(s.ships.iter().map(|x| x.id));
        Placed::Newest
    }

    /// The server's tick, us (100 ms before a Welcome).
    pub(super) fn tick_us(&self) -> i64 {
        self.tick_us.unwrap_or(100_000)
    }

    /// The ships of the newest snapshot, in id order.
    pub(super) fn ids(&self) -> &[u32] {
        &self.ids
    }

    /// Ship `id` at world time `t_us`, interpolated between the snapshots around it.
    pub(super) fn sample(&self, id: u32, t_us: i64) -> Option<ShipState> {
        self.buffer.as_ref()?.sample(id, t_us)
    }

    #[cfg(test)]
    pub(super) fn newest_us(&self) -> Option<i64> {
        self.newest_us
    }

    #[cfg(test)]
    pub(super) fn buffered(&self) -> usize {
        self.buffer.as_ref().map_or(0, InterpBuffer::len)
    }

    pub(super) fn hull(&self, id: u32) -> Hull {
        self.hulls.get(&id).copied().unwrap_or(DEFAULT_HULL)
    }
}

//! What each client is sent at phase 5: the ships in its view, within its byte budget, the
//! most needed first, and none of them stale for longer than a stated bound.
//!
//! **Interest.** A client is sent the ships within the scene's `view_radius_m` of its own
//! ship. The tick builds one [`SpatialIndex`] (a uniform grid of cells one view radius on a
//! side, as one sorted array) over every ship; a client's query visits the at most 3 x 3 cells
//! around its ship, so its cost is proportional to the ships near it, not to the world.
//!
//! **Budget.** Each tick a client gets at most [`Replication::tick_budget`] bytes: the
//! scene's `snapshot_budget_bytes_per_s` times the tick, capped by its datagram size; less
//! the datagram's frame ([`HEADER_BYTES_MAX`]), that is a budget of bits for the packed ships
//! ([`ship_bits_budget`]), each ship costing its packed entry (`packed::Sender::cost_bits`:
//! a delta against what the client acknowledged, usually a byte or two, or the whole state,
//! at most `full_bits` = `packed::full_bits_max` of the tick's ids and positions). Its
//! own ship always goes first. Half of what is left goes to the ships updated longest ago
//! (a round robin, which makes the staleness bound below hold), the other half by a
//! priority accumulator (Fiedler, "State synchronization"): every tick each ship in view
//! adds its weight, [`weight`], to its priority (more for ships that are near, fast, or far
//! from where the client last saw them dead-reckoned, and a lump for a ship that just came
//! into view); the highest priorities are tried in turn, each sent if it still fits (no more
//! tried than could fit at the least entry's [`ENTRY_BITS_MIN`] bits each, so a budget that
//! skips a few dear ships may leave a few bits unused), and a ship sent starts again from
//! zero. `tests::Plain` writes the choice out plainly, and the fast one is tested against it.
//!
//! **Staleness bound.** Let `n` be the ships in a client's view (its own excluded) and
//! `m` = [`round_robin_ships`]`(bits, full_bits)` (at least that many go by age each tick: each
//! costs at most `full_bits`). A ship that stays in view is sent again at most
//! [`staleness_bound_ticks`]`(n, bits, full_bits)` =
//! `ceil(n / m)` ticks after it was last sent, and a ship that comes into view is sent
//! at most that many ticks after the tick it came into view. Proof: order ships by
//! (tick last sent, id), a ship new to the view ranking just after those sent at the tick it
//! appeared. Once ship `i` is sent, no ship becomes older than it (a ship sent gets the
//! newest rank; a newcomer ranks after it), at most `n - 1` are older, and every tick that
//! does not send `i` sends `m` of those older ones, which then rank after `i`. So `i` is among
//! the `m` oldest after at most `ceil(n / m)` ticks. `server/tests/interest.rs` measures it.

use swell_shared::net::protocol::ShipState;
use swell_shared::scene::ServerRules;

/// A client's interest settings (the scene's `[server]` table).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Replication {
    /// Ships within this distance of a client's own ship are sent to it, m.
    pub view_radius_m: f64,
    /// Snapshot bytes a client is sent per second at most.
    pub budget_bytes_per_s: u32,
}

impl Default for Replication {
    fn default() -> Self {
        Replication::of(&ServerRules::default())
    }
}

impl Replication {
    /// The settings of a validated scene's `[server]` table.
    pub fn of(rules: &ServerRules) -> Replication {
        Replication { view_radius_m: rules.view_radius_m, budget_bytes_per_s: rules.snapshot_budget_bytes_per_s }
    }

    /// The bytes one tick's snapshot to a client may take: the budget's share of a tick of
    /// `tick_us`, at most the client's `max_datagram`.
    pub fn tick_budget(&self, tick_us: i64, max_datagram: usize) -> usize {
        let share = f64::from(self.budget_bytes_per_s) * tick_us.max(1) as f64 * 1e-6;
        (share.floor() as usize).min(max_datagram)
    }
}

/// The most bytes a snapshot datagram takes around its packed ships: the message tag, the
/// tick and the time (varints, 9 bytes at most each), the wind (two f32), the sea probe (a
/// tag and three f64), and the packed bytes' length (a varint, 3 bytes up to 65,535).
pub const HEADER_BYTES_MAX: usize = 1 + 9 + 9 + 8 + 25 + 3;

/// The fewest bits a ship's packed entry takes (an id gap, the mode, the baseline's age,
/// the orders bit and the residual bit, one bit each).
pub const ENTRY_BITS_MIN: usize = 5;

/// The bits left for packed ships in a tick budget of `budget` bytes: the budget less the
/// frame, the ship count's code (at most 33 bits) and the last byte's padding (7).
pub fn ship_bits_budget(budget: usize) -> usize {
    budget.saturating_sub(HEADER_BYTES_MAX).saturating_mul(8).saturating_sub(33 + 7)
}

/// Ships that go by age (oldest first) every tick with `bits` for ships, each costing at most
/// `full_bits` (the own ship's share comes off first).
pub fn round_robin_ships(bits: usize, full_bits: usize) -> usize {
    bits.saturating_sub(full_bits) / 2 / full_bits.max(1)
}

/// The most ticks between two updates of a ship in a view of `in_view` ships (the client's
/// own excluded) with `bits` a tick for ships of at most `full_bits` each; `None` if the
/// budget sends no ship by age.
pub fn staleness_bound_ticks(in_view: usize, bits: usize, full_bits: usize) -> Option<u64> {
    let m = round_robin_ships(bits, full_bits);
    (m > 0).then(|| in_view.max(1).div_ceil(m) as u64)
}

/// The ships of one tick by grid cell: indices into the tick's ship list, sorted by
/// (row, column), so a cell's ships are one run of the array.
#[derive(Debug, Default)]
pub struct SpatialIndex {
    cell_m: f64,
    /// (row, column, index).
    keys: Vec<(i64, i64, u32)>,
}

impl SpatialIndex {
    /// The index of `positions` in cells `cell_m` on a side. A position that is not finite
    /// lands in some cell but is never within a distance of anything.
    pub fn build(cell_m: f64, positions: impl Iterator<Item = [f64; 2]>) -> SpatialIndex {
        let cell_m = if cell_m.is_finite() && cell_m > 0.0 { cell_m } else { 1.0 };
        let mut keys: Vec<(i64, i64, u32)> = positions
            .enumerate()
            .map(|(i, p)| {
                let (r, c) = Self::cell(cell_m, p);
                (r, c, i as u32)
            })
            .collect();
        keys.sort_unstable();
        SpatialIndex { cell_m, keys }
    }

    fn cell(cell_m: f64, p: [f64; 2]) -> (i64, i64) {
        // `as` saturates, and NaN goes to 0: every position has a cell.
        ((p[1] / cell_m).floor() as i64, (p[0] / cell_m).floor() as i64)
    }

    /// Calls `visit(index)` for every ship whose cell touches the square of half side `r`
    /// around `centre`: a superset of the ships within `r` (the caller tests the distance).
    pub fn near(&self, centre: [f64; 2], r: f64, mut visit: impl FnMut(usize)) {
        let (r0, c0) = Self::cell(self.cell_m, [centre[0] - r, centre[1] - r]);
        let (r1, c1) = Self::cell(self.cell_m, [centre[0] + r, centre[1] + r]);
        // A radius of one cell spans three rows; a larger one than the index was built for
        // still works, just with more rows.
        for row in r0..=r1.min(r0.saturating_add(64)) {
            let lo = self.keys.partition_point(|k| (k.0, k.1) < (row, c0));
            let hi = self.keys.partition_point(|k| (k.0, k.1) <= (row, c1));
            for k in &self.keys[lo..hi.max(lo)] {
                visit(k.2 as usize);
            }
        }
    }
}

/// What a client last had of one ship in its view.
#[derive(Debug, Clone, Copy)]
struct Track {
    /// Accumulated priority.
    priority: f64,
    /// Age rank: `2 k` when last sent at tick `k`, `2 k + 1` when it came into view at `k`
    /// unsent.
    rank: i64,
    /// The tick it was last in view.
    seen: i64,
    /// What was last sent of it, for the dead-reckoning error.
    sent: Option<Sent>,
}

/// The part of a ship's state last sent that its dead reckoning reads, and its time (40
/// bytes where the whole state is 64: a server walks one track per ship in view per client
/// per tick).
#[derive(Debug, Clone, Copy)]
struct Sent {
    position: [f64; 2],
    velocity: [f32; 2],
    heading: f32,
    time_us: i64,
}

impl Sent {
    fn of(s: &ShipState, time_us: i64) -> Sent {
        Sent {
            position: [s.position[0], s.position[1]],
            velocity: [s.velocity[0], s.velocity[1]],
            heading: s.heading,
            time_us,
        }
    }
}

/// A lump of priority for a ship that came into view: sent within a tick or two.
pub const PRIORITY_NEW: f64 = 1_000.0;

/// The priority a ship in view gains in one tick: 1, plus up to 4 for nearness, up to 2 for
/// speed (full at 8 m/s), up to 8 for how far the client's dead reckoning of what it was last
/// sent has drifted (full at 2 m, counting a heading change at 10 m a radian).
pub fn weight(distance_m: f64, view_radius_m: f64, speed_mps: f64, drift_m: f64) -> f64 {
    let unit = |x: f64| if x.is_finite() { x.clamp(0.0, 1.0) } else { 1.0 };
    1.0 + 4.0 * unit(1.0 - distance_m / view_radius_m) + 2.0 * unit(speed_mps / 8.0) + 8.0 * unit(drift_m / 2.0)
}

/// How far `now` is from `sent` dead-reckoned to `now_us` along its velocity, m.
fn drift(s: &Sent, now: &ShipState, now_us: i64) -> f64 {
    let dt = (now_us - s.time_us) as f64 * 1e-6;
    let dx = s.position[0] + f64::from(s.velocity[0]) * dt - now.position[0];
    let dy = s.position[1] + f64::from(s.velocity[1]) * dt - now.position[1];
    (dx * dx + dy * dy).sqrt() + 10.0 * turn(f64::from(s.heading), f64::from(now.heading)).abs()
}

/// The turn from heading `from` to `to` the short way round, rad, for headings within
/// [-pi, pi] (ships' are wrapped so): within [-pi, pi].
fn turn(from: f64, to: f64) -> f64 {
    use std::f64::consts::{PI, TAU};
    let d = to - from;
    if d > PI {
        d - TAU
    } else if d < -PI {
        d + TAU
    } else {
        d
    }
}

/// One client's view: what it was sent of every ship in view.
///
/// The tracks are one array sorted by id, not a map: the tick sorts the ships its query
/// finds by id and walks both in step, so a client's tracks are read in order (hundreds of
/// clients' tracks do not stay in the cache from one tick to the next, and a map's lookups
/// each waited on memory: half of the choice's time in the profile of
/// `cargo bench -p swell-server --bench snapshots`).
#[derive(Debug, Default)]
pub struct Interest {
    /// (id, track) of the ships in view at the last choice, by id.
    tracks: Vec<(u32, Track)>,
    /// Ships in view at the last tick (its own excluded).
    pub in_view: usize,
    /// The largest gap between two updates of a ship in view so far, ticks.
    pub staleness_max_ticks: i64,
    /// Scratch: this tick's candidates, the ships in view as marks by rank of id, the
    /// tracks being built, the tracks of the ships sent, and a batch of ships and their costs.
    scratch: Vec<Candidate>,
    marks: Vec<u64>,
    spare: Vec<(u32, Track)>,
    sent: Vec<(u32, u32)>,
    costs: Vec<usize>,
    batch: Vec<u32>,
    /// Scratch: every candidate's cost, by track, when all are counted at once.
    all_costs: Vec<usize>,
    /// Ships sent by priority at the last choice.
    by_priority_last: usize,
    /// What [`Interest::view`] found, for the choice's second half.
    viewed: Viewed,
    /// Whether the last choice sent the whole view (its own ship too).
    pub sent_whole: bool,
}

/// The view of [`Interest::view`]: its tick's index, its own ship's place in the frame, its
/// centre and radius (its ships are the candidates kept in [`Interest::scratch`]).
#[derive(Debug, Default, Clone, Copy)]
struct Viewed {
    k: i64,
    own_index: Option<usize>,
    centre: [f64; 2],
    r: f64,
}

/// Candidates whose costs are counted together: their lookups, each likely a cache miss (a
/// client's baselines do not stay in the cache from one tick to the next), overlap, and at
/// most this many are counted beyond what the budget takes.
const COST_BATCH: usize = 16;

/// A ship in view this tick, with what the choice sorts by.
#[derive(Debug, Clone, Copy)]
struct Candidate {
    rank: i64,
    id: u32,
    priority: f64,
    index: u32,
    /// Where its track is in [`Interest::tracks`].
    track: u32,
}

/// A tick's ships, indexed, for every client's choice.
#[derive(Debug)]
pub struct Frame<'a> {
    /// The tick's index.
    pub k: i64,
    /// The tick's snapshot number and world time.
    pub tick: u64,
    /// World time of the tick, µs.
    pub time_us: i64,
    /// The ships stepped to this tick.
    pub ships: &'a [ShipState],
    /// Their index.
    pub index: SpatialIndex,
    /// (id, index into `ships`), by id.
    by_id: Vec<(u32, u32)>,
    /// Per ship, where it is in `by_id`.
    rank: Vec<u32>,
    /// Per ship, its horizontal speed, m/s.
    speed: Vec<f64>,
    /// Index into `ships` plus one by id (0: none), when the ids are dense (at most
    /// [`DENSE_IDS_PER_SHIP`] per ship); empty otherwise, and `by_id` is searched. Every
    /// client's choice and costs look ships up by id; a table read is one load of a few
    /// kilobytes that every client shares, a search a chain of ten.
    dense: Vec<u32>,
}

/// The most ids per frame ship for which a frame keeps a table by id (a server's ids are
/// handed out in order, so its frame's ids are dense).
pub const DENSE_IDS_PER_SHIP: usize = 4;

impl<'a> Frame<'a> {
    /// The frame of `ships` for views of radius `view_radius_m`.
    pub fn new(k: i64, tick: u64, time_us: i64, ships: &'a [ShipState], view_radius_m: f64) -> Frame<'a> {
        let index = SpatialIndex::build(view_radius_m, ships.iter().map(|s| [s.position[0], s.position[1]]));
        let mut by_id: Vec<(u32, u32)> = ships.iter().enumerate().map(|(i, s)| (s.id, i as u32)).collect();
        by_id.sort_unstable();
        let mut rank = vec![0u32; ships.len()];
        for (r, &(_, i)) in by_id.iter().enumerate() {
            rank[i as usize] = r as u32;
        }
        let speed = ships
            .iter()
            .map(|s| {
                let (vx, vy) = (f64::from(s.velocity[0]), f64::from(s.velocity[1]));
                (vx * vx + vy * vy).sqrt()
            })
            .collect();
        let span = by_id.last().map_or(0, |e| e.0 as usize + 1);
        let mut dense = Vec::new();
        if span <= DENSE_IDS_PER_SHIP * ships.len().max(1) {
            dense.resize(span, 0);
            // An id held twice (a world holds each once) keeps its first ship.
            for &(id, i) in by_id.iter().rev() {
                dense[id as usize] = i + 1;
            }
        }
        Frame { k, tick, time_us, ships, index, by_id, rank, speed, dense }
    }

    /// Ship `id` of this tick, if it is in the frame.
    pub fn ship(&self, id: u32) -> Option<&ShipState> {
        self.index_of(id).map(|i| &self.ships[i])
    }

    /// `marks` cleared to one bit per ship of this frame, by rank in id order.
    fn clear_marks(&self, marks: &mut Vec<u64>) {
        marks.clear();
        marks.resize(self.ships.len().div_ceil(64), 0);
    }

    /// Marks frame ship `i` (by its rank in id order) in `marks` from [`Self::clear_marks`].
    fn mark(&self, marks: &mut [u64], i: usize) {
        let rank = self.rank[i] as usize;
        marks[rank / 64] |= 1 << (rank % 64);
    }

    /// The `(id, index into ships)` of the ships marked in `marks`, in increasing order of
    /// id: the marks read in order, so without a sort.
    fn marked<'m>(&'m self, marks: &'m [u64]) -> impl Iterator<Item = (u32, u32)> + 'm {
        marks.iter().enumerate().flat_map(move |(w, &word)| {
            let mut bits = word;
            std::iter::from_fn(move || {
                (bits != 0).then(|| {
                    let rank = w * 64 + bits.trailing_zeros() as usize;
                    bits &= bits - 1;
                    self.by_id[rank]
                })
            })
        })
    }

    /// Where ship `id` is in [`Frame::ships`], if it is in the frame.
    pub fn index_of(&self, id: u32) -> Option<usize> {
        if !self.dense.is_empty() {
            return self.dense.get(id as usize).and_then(|&i| i.checked_sub(1)).map(|i| i as usize);
        }
        let at = self.by_id.binary_search_by_key(&id, |e| e.0).ok()?;
        Some(self.by_id[at].1 as usize)
    }
}

impl Interest {
    /// Puts `chosen` (indices into `frame.ships`, each at most once) in increasing order of
    /// id, as a packed snapshot lists them: by marks of their ranks in id order, so without
    /// a sort.
    pub fn order_by_id(&mut self, frame: &Frame, chosen: &mut Vec<usize>) {
        frame.clear_marks(&mut self.marks);
        for &i in chosen.iter() {
            frame.mark(&mut self.marks, i);
        }
        chosen.clear();
        chosen.extend(frame.marked(&self.marks).map(|(_, i)| i as usize));
    }

    /// The ships to send this tick to a client whose ship is `own` (if it is in the frame),
    /// as indices into [`Frame::ships`], within `bits` (see [`ship_bits_budget`]): its own
    /// first, then by age, then by priority; or, when the whole view fits, its own and then
    /// every ship in view in increasing id order, with no priority worked out.
    /// `cost(ships, out)` pushes onto `out` what each frame ship of `ships` costs this client,
    /// at most `full_bits` (it is asked for a few at a time, 16 ships a batch, or, when most of
    /// the view is likely sent, once for every ship in view, in increasing id order). The view is centred on its own ship, or on
    /// `fallback` when the frame does not hold it.
    #[allow(clippy::too_many_arguments)]
    pub fn choose(
        &mut self,
        frame: &Frame,
        own: Option<u32>,
        fallback: [f64; 2],
        r: f64,
        bits: usize,
        full_bits: usize,
        cost: impl FnMut(&[u32], &mut Vec<usize>),
    ) -> Vec<usize> {
        self.choose_counting(frame, own, fallback, r, bits, full_bits, None, cost)
    }

    /// [`Self::choose`], with every candidate counted at once (`Some(true)`), batch by batch
    /// (`Some(false)`), or as the view and the last tick suggest (`None`): the choice is the
    /// same (tested), only the order of the lookups differs.
    #[allow(clippy::too_many_arguments)]
    fn choose_counting(
        &mut self,
        frame: &Frame,
        own: Option<u32>,
        fallback: [f64; 2],
        r: f64,
        bits: usize,
        full_bits: usize,
        count_all: Option<bool>,
        cost: impl FnMut(&[u32], &mut Vec<usize>),
    ) -> Vec<usize> {
        self.view(frame, own, fallback, r);
        self.choose_viewed(frame, bits, full_bits, count_all, cost)
    }

    /// A choice's first half: the ships in view of a client whose ship is `own` (centred on
    /// it, or on `fallback` when the frame does not hold it; radius `r`), its own excluded,
    /// with their tracks, kept for [`Self::choose_in_view`] or [`Self::send_whole_view`].
    pub fn view(&mut self, frame: &Frame, own: Option<u32>, fallback: [f64; 2], r: f64) {
        let k = frame.k;
        let own_index = own.and_then(|id| frame.index_of(id));
        let centre = own_index.map_or(fallback, |i| [frame.ships[i].position[0], frame.ships[i].position[1]]);
        // The ships in view (its own excluded), marked by their rank in id order, so that
        // reading the marks in order gives them by id without a sort.
        let mut marks = std::mem::take(&mut self.marks);
        frame.clear_marks(&mut marks);
        let r2 = r * r;
        let d2 = |s: &ShipState| (s.position[0] - centre[0]).powi(2) + (s.position[1] - centre[1]).powi(2);
        frame.index.near(centre, r, |i| {
            let s = &frame.ships[i];
            let inside = d2(s) <= r2; // false for NaN
            if inside && Some(s.id) != own {
                frame.mark(&mut marks, i);
            }
        });
        // Each ship in view gets its weight, walking the old tracks (by id) in step; the
        // tracks of ships out of view are left behind.
        let mut cands = std::mem::take(&mut self.scratch);
        cands.clear();
        let mut tracks = std::mem::take(&mut self.spare);
        tracks.clear();
        let mut old = self.tracks.iter().peekable();
        let mut last: Option<u32> = None;
        for (id, i) in frame.marked(&marks) {
            if last == Some(id) {
                continue; // a frame holds an id once; if not, one of them is kept
            }
            last = Some(id);
            while old.next_if(|t| t.0 < id).is_some() {}
            let fresh = Track { priority: PRIORITY_NEW, rank: 2 * k + 1, seen: k, sent: None };
            let mut t = match old.next_if(|t| t.0 == id) {
                // Out of view for a while and back: new to the view again.
                Some(&(_, t)) if t.seen >= k - 1 => t,
                _ => fresh,
            };
            t.seen = k;
            // Its weight is added below, unless every candidate is sent (then every
            // priority is reset, and the weights would change nothing).
            cands.push(Candidate { rank: t.rank, id, priority: t.priority, index: i, track: tracks.len() as u32 });
            tracks.push((id, t));
        }
        self.spare = std::mem::replace(&mut self.tracks, tracks);
        self.marks = marks;
        self.in_view = cands.len();
        self.scratch = cands;
        self.viewed = Viewed { k, own_index, centre, r };
    }

    /// The whole view of [`Self::view`], its own ship (if in the frame) among the others, as
    /// indices into `frame.ships` in increasing id order (as a packed snapshot lists them),
    /// into `out`.
    pub fn whole_view(&self, frame: &Frame, out: &mut Vec<usize>) {
        out.clear();
        let own = self.viewed.own_index.map(|i| (frame.ships[i].id, i));
        let mut own = own.into_iter().peekable();
        for c in &self.scratch {
            if let Some((_, i)) = own.next_if(|&(id, _)| id < c.id) {
                out.push(i);
            }
            out.push(c.index as usize);
        }
        out.extend(own.map(|(_, i)| i));
    }

    /// Records that every ship of [`Self::view`] was sent (the whole view fit the budget of
    /// `bits` with ships of at most `full_bits`): what [`Self::choose_in_view`] records when
    /// it sends them all.
    pub fn send_whole_view(&mut self, frame: &Frame, bits: usize, full_bits: usize) {
        let cands = std::mem::take(&mut self.scratch);
        let m = round_robin_ships(bits, full_bits).min(cands.len());
        self.by_priority_last = cands.len() - m;
        let mut sent = std::mem::take(&mut self.sent);
        sent.clear();
        sent.extend(cands.iter().map(|c| (c.track, c.index)));
        self.record_sent(frame, &sent);
        self.sent = sent;
        self.scratch = cands;
        self.sent_whole = true;
    }

    /// The second half of [`Self::choose`], after [`Self::view`].
    pub fn choose_in_view(
        &mut self,
        frame: &Frame,
        bits: usize,
        full_bits: usize,
        cost: impl FnMut(&[u32], &mut Vec<usize>),
    ) -> Vec<usize> {
        self.choose_viewed(frame, bits, full_bits, None, cost)
    }

    /// [`Self::choose_in_view`], counting as [`Self::choose_counting`] says.
    fn choose_viewed(
        &mut self,
        frame: &Frame,
        bits: usize,
        full_bits: usize,
        count_all: Option<bool>,
        mut cost: impl FnMut(&[u32], &mut Vec<usize>),
    ) -> Vec<usize> {
        let Viewed { own_index, centre, r, .. } = self.viewed;
        let mut cands = std::mem::take(&mut self.scratch);
        let d2 = |s: &ShipState| (s.position[0] - centre[0]).powi(2) + (s.position[1] - centre[1]).powi(2);
        let mut out: Vec<usize> = Vec::new();
        let mut sent = std::mem::take(&mut self.sent);
        sent.clear();
        let mut costs = std::mem::take(&mut self.costs);
        let mut batch = std::mem::take(&mut self.batch);
        let mut used = 0;
        if let Some(i) = own_index {
            costs.clear();
            cost(&[i as u32], &mut costs);
            let c = costs.first().map_or(full_bits, |&c| c.min(full_bits));
            if c <= bits {
                used += c;
                out.push(i);
            }
        }
        let m = round_robin_ships(bits, full_bits).min(cands.len());
        // When most of the view is likely sent (at most twice what was sent last tick, and a
        // batch), every candidate is counted at once, in id order (the candidates' order
        // now, and the order in which the sender keeps its baselines, so that its table is
        // read forward): `all[c.track]` is then candidate `c`'s cost. Else each batch is
        // counted as it is reached. The costs, and so the choice, are the same either way.
        let mut all = std::mem::take(&mut self.all_costs);
        all.clear();
        if count_all.unwrap_or(cands.len() <= 2 * (m + self.by_priority_last + COST_BATCH)) {
            batch.clear();
            batch.extend(cands.iter().map(|c| c.index));
            cost(&batch, &mut all);
        }
        let counted = all.len() == cands.len();
        // Every candidate fits: all are sent, whatever their ages and priorities, so neither
        // is worked out (the choice is the one the two rounds below make, tested).
        let whole = counted.then(|| all.iter().map(|&b| b.min(full_bits)).sum::<usize>()).filter(|&w| used + w <= bits);
        if let Some(whole) = whole {
            used += whole;
            out.extend(cands.iter().map(|c| c.index as usize));
            sent.extend(cands.iter().map(|c| (c.track, c.index)));
            self.by_priority_last = cands.len() - m;
        } else {
            // Each candidate's weight: its priority grows by it.
            for c in cands.iter_mut() {
                let (t, s) = (&mut self.tracks[c.track as usize].1, &frame.ships[c.index as usize]);
                let drift = t.sent.as_ref().map_or(0.0, |sent| drift(sent, s, frame.time_us));
                t.priority += weight(d2(s).sqrt(), r, frame.speed[c.index as usize], drift);
                c.priority = t.priority;
            }
            let mut cost_of = |group: &[Candidate], costs: &mut Vec<usize>| {
                costs.clear();
                if counted {
                    costs.extend(group.iter().map(|c| all[c.track as usize]));
                } else {
                    batch.clear();
                    batch.extend(group.iter().map(|c| c.index));
                    cost(&batch, costs);
                }
            };
            // By age: the `m` oldest (at most `full_bits` each, so all of them fit).
            if m > 0 && m < cands.len() {
                cands.select_nth_unstable_by_key(m - 1, |c| (c.rank, c.id));
            }
            cost_of(&cands[..m], &mut costs);
            for (c, &b) in cands[..m].iter().zip(&costs) {
                used += b.min(full_bits);
                out.push(c.index as usize);
                sent.push((c.track, c.index));
            }
            // By priority: the rest of the budget, highest first. The candidates are ordered a
            // slice at a time (each slice selected from what is left, then sorted), as many as
            // were sent by priority last tick first, so the many that do not fit are never
            // sorted; each slice's costs are counted in batches of `COST_BATCH`.
            let rest = &mut cands[m..];
            let room = bits.saturating_sub(used) / ENTRY_BITS_MIN + 1;
            let by_priority = |a: &Candidate, b: &Candidate| b.priority.total_cmp(&a.priority).then(a.id.cmp(&b.id));
            let top = room.min(rest.len());
            let (mut lo, mut slice) = (0, self.by_priority_last + COST_BATCH);
            let mut by_priority_sent = 0;
            'slices: while lo < top {
                let hi = (lo + slice).min(top);
                let left = &mut rest[lo..];
                if hi - lo < left.len() {
                    left.select_nth_unstable_by(hi - lo - 1, by_priority);
                }
                left[..hi - lo].sort_unstable_by(by_priority);
                for group in rest[lo..hi].chunks(COST_BATCH) {
                    cost_of(group, &mut costs);
                    for (c, &b) in group.iter().zip(&costs) {
                        if used + ENTRY_BITS_MIN > bits {
                            break 'slices;
                        }
                        let b = b.min(full_bits);
                        if used + b <= bits {
                            used += b;
                            out.push(c.index as usize);
                            sent.push((c.track, c.index));
                            by_priority_sent += 1;
                        }
                    }
                }
                lo = hi;
                slice *= 2;
            }
            self.by_priority_last = by_priority_sent;
        }
        self.all_costs = all;
        self.costs = costs;
        self.batch = batch;
        debug_assert!(used <= bits.max(full_bits));
        self.record_sent(frame, &sent);
        self.sent_whole = out.len() == cands.len() + usize::from(own_index.is_some());
        self.sent = sent;
        self.scratch = cands;
        out
    }

    /// The tracks of the ships `sent` (track, frame index) as sent this tick.
    fn record_sent(&mut self, frame: &Frame, sent: &[(u32, u32)]) {
        let k = self.viewed.k;
        for &(at, i) in sent {
            let t = &mut self.tracks[at as usize].1;
            let s = &frame.ships[i as usize];
            if t.rank % 2 == 0 {
                self.staleness_max_ticks = self.staleness_max_ticks.max(k - t.rank / 2);
            }
            *t = Track { priority: 0.0, rank: 2 * k, seen: k, sent: Some(Sent::of(s, frame.time_us)) };
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use swell_shared::net::codec;
    use swell_shared::net::protocol::ServerMessage;

    fn ship(id: u32, x: f64, y: f64) -> ShipState {
        ShipState {
            id,
            position: [x, y, 0.25],
            velocity: [1.0, 0.0, 0.0],
            heading: 0.5,
            pitch: 0.01,
            roll: -0.02,
            sea_height_m: 0.3,
        }
    }

    #[test]
    fn the_header_bound_holds_for_any_tick_time_and_probe() {
        use swell_shared::net::protocol::{PackedSnapshot, SeaProbe};
        for (tick, server_time_us) in [(0, 0), (7, -5), (u64::MAX, i64::MIN), (1 << 40, i64::MAX)] {
            for probe in [None, Some(SeaProbe { at: [1e8, -1e8], height_m: -3.5 })] {
                for n in [0usize, 1, 250, 251, 1_200, 16_384] {
                    let msg = ServerMessage::Snapshot(PackedSnapshot {
                        tick,
                        server_time_us,
                        wind: [1.0, 2.0],
                        probe,
                        ships: vec![7; n],
                    });
                    let len = codec::encode(&msg).unwrap().len();
                    assert!(len <= HEADER_BYTES_MAX + n, "tick {tick} time {server_time_us} bytes {n}: {len}");
                }
            }
        }
    }

    #[test]
    fn the_index_finds_exactly_what_a_scan_finds() {
        let mut x = 12_345u64;
        let mut rnd = || {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            (x % 20_000) as f64 - 10_000.0
        };
        let mut ps: Vec<[f64; 2]> = (0..3_000).map(|_| [rnd(), rnd()]).collect();
        ps.push([f64::NAN, 0.0]);
        ps.push([f64::INFINITY, 1e300]);
        let index = SpatialIndex::build(700.0, ps.iter().copied());
        for c in 0..50 {
            let centre = [rnd(), rnd()];
            let r = if c % 2 == 0 { 700.0 } else { 1_900.0 };
            let within = |p: &[f64; 2]| (p[0] - centre[0]).powi(2) + (p[1] - centre[1]).powi(2) <= r * r;
            let mut found = Vec::new();
            index.near(centre, r, |i| found.push(i));
            let mut got: Vec<usize> = found.into_iter().filter(|&i| within(&ps[i])).collect();
            got.sort_unstable();
            let want: Vec<usize> = (0..ps.len()).filter(|&i| within(&ps[i])).collect();
            assert_eq!(got, want, "centre {centre:?} radius {r}");
        }
        let mut any = false;
        index.near([f64::NAN, 0.0], 700.0, |_| any = true);
        let _ = any; // visits something or not; the caller's distance test excludes it
    }

    #[test]
    fn the_budget_is_the_share_of_a_tick_capped_by_the_datagram() {
        let r = Replication { view_radius_m: 2_000.0, budget_bytes_per_s: 16_000 };
        assert_eq!(r.tick_budget(100_000, 1_200), 1_200);
        assert_eq!(r.tick_budget(50_000, 1_200), 800);
        let bits = ship_bits_budget(1_200);
        assert_eq!(bits, (1_200 - 55) * 8 - 40);
        assert_eq!(round_robin_ships(bits, 120), (bits - 120) / 240);
        assert_eq!(staleness_bound_ticks(100, bits, 120), Some(100u64.div_ceil(((bits - 120) / 240) as u64)));
        assert_eq!(staleness_bound_ticks(100, 239, 120), None);
        assert!(staleness_bound_ticks(100, 360, 120).is_some());
    }

    /// ARCHITECTURE.md's figure: ids up to 4,096 within 10 km, a 1,200-byte datagram.
    #[test]
    fn a_full_view_of_a_thousand_is_refreshed_within_28_ticks() {
        let full = swell_shared::net::packed::full_bits_max(4_096, 10_000.0);
        assert_eq!(full, 124);
        let bits = ship_bits_budget(1_200);
        assert_eq!(round_robin_ships(bits, full), 36);
        assert_eq!(staleness_bound_ticks(999, bits, full), Some(28));
        // The load test's: the fleet's 450 ships, ids under 512 within 2,048 m.
        let fleet = swell_shared::net::packed::full_bits_max(511, 2_048.0);
        assert_eq!(staleness_bound_ticks(450, bits, fleet), Some(12));
    }

    /// The short way round, as the remainder's formula gives it, on headings across the wrap.
    #[test]
    fn a_turn_goes_the_short_way_round() {
        use std::f64::consts::{PI, TAU};
        assert!((turn(3.0, -3.0) - (TAU - 6.0)).abs() < 1e-12);
        assert!((turn(-3.0, 3.0) + (TAU - 6.0)).abs() < 1e-12);
        assert_eq!(turn(0.1, 0.3), 0.3 - 0.1);
        for a in -40..=40 {
            for b in -40..=40 {
                let (from, to) = (f64::from(a) * PI / 40.0, f64::from(b) * PI / 40.0);
                let want = (to - from + PI).rem_euclid(TAU) - PI;
                let got = turn(from, to);
                assert!(got.abs() <= PI, "{from} to {to}: {got}");
                // Equal, or the two ends of the same half turn.
                assert!((got - want).abs() < 1e-12 || (got.abs() - PI).abs() < 1e-12, "{from} to {to}: {got} {want}");
            }
        }
    }

    /// A frame finds every ship by id, and no other, with its table (dense ids) and by search
    /// (sparse ones) alike.
    #[test]
    fn a_frame_finds_each_ship_by_id_dense_or_sparse() {
        for (stride, dense) in [(1u32, true), (3, true), (5, false), (1_000_003, false)] {
            let ships: Vec<ShipState> = (0..200u32).rev().map(|i| ship(i * stride + 2, f64::from(i), 0.0)).collect();
            let frame = Frame::new(1, 1, 0, &ships, 2_000.0);
            assert_eq!(!frame.dense.is_empty(), dense, "stride {stride}");
            for (i, s) in ships.iter().enumerate() {
                assert_eq!(frame.index_of(s.id), Some(i), "stride {stride}: ship {}", s.id);
                assert_eq!(frame.ship(s.id).map(|x| x.id), Some(s.id));
            }
            let held: std::collections::HashSet<u32> = ships.iter().map(|s| s.id).collect();
            for id in (0..1_000).chain([u32::MAX, 200 * stride + 2, 199 * stride + 3]) {
                if !held.contains(&id) {
                    assert_eq!(frame.index_of(id), None, "stride {stride}: id {id}");
                }
            }
        }
        assert_eq!(Frame::new(1, 1, 0, &[], 2_000.0).index_of(0), None);
    }

    /// A frame's ships in any order choose the same ships as the same ships in id order,
    /// tick after tick (the view is read by rank of id, not by position in the frame), and
    /// `order_by_id` lists any choice by id.
    #[test]
    fn the_choice_does_not_depend_on_the_frames_order() {
        let sorted: Vec<ShipState> =
            (0..300u32).map(|i| ship(i * 2 + 1, f64::from(i % 17) * 90.0, f64::from(i / 17) * 90.0)).collect();
        let mut shuffled = sorted.clone();
        let mut x = 99u64;
        for i in (1..shuffled.len()).rev() {
            x = x.wrapping_mul(6_364_136_223_846_793_005).wrapping_add(1_442_695_040_888_963_407);
            shuffled.swap(i, (x >> 33) as usize % (i + 1));
        }
        let cost = |ships: &[ShipState]| {
            let ships = ships.to_vec();
            move |is: &[u32], out: &mut Vec<usize>| {
                out.extend(is.iter().map(|&i| 9 + ships[i as usize].id as usize % 50))
            }
        };
        let (mut a, mut b) = (Interest::default(), Interest::default());
        for k in 1..=20 {
            let (fa, fb) = (
                Frame::new(k, k as u64, k * 100_000, &sorted, 2_000.0),
                Frame::new(k, k as u64, k * 100_000, &shuffled, 2_000.0),
            );
            let mut ca = a.choose(&fa, Some(41), [0.0; 2], 1_000.0, 2_500, 120, cost(&sorted));
            let mut cb = b.choose(&fb, Some(41), [0.0; 2], 1_000.0, 2_500, 120, cost(&shuffled));
            let ids = |f: &Frame, c: &[usize]| c.iter().map(|&i| f.ships[i].id).collect::<Vec<_>>();
            assert_eq!(ids(&fa, &ca), ids(&fb, &cb), "tick {k}");
            assert!(ca.len() > 20 && ca.len() < a.in_view, "tick {k}: {} of {} in view", ca.len(), a.in_view);
            a.order_by_id(&fa, &mut ca);
            b.order_by_id(&fb, &mut cb);
            let (ia, ib) = (ids(&fa, &ca), ids(&fb, &cb));
            assert!(ib.windows(2).all(|w| w[0] < w[1]), "tick {k}: {ib:?}");
            assert_eq!(ia, ib, "tick {k}");
        }
    }

    /// Counting every candidate at once (in id order) or batch by batch gives the same
    /// choice, tick after tick, with budgets that send most of the view and few of it; the
    /// automatic rule counts all at once exactly when the view is at most twice what was
    /// sent by age and priority last tick, and a batch.
    #[test]
    fn counting_all_at_once_or_in_batches_chooses_alike() {
        let ships: Vec<ShipState> =
            (0..300u32).map(|i| ship(i * 3 + 2, f64::from(i % 17) * 80.0, f64::from(i / 17) * 80.0)).collect();
        let cost = |i: u32| 9 + (ships[i as usize].id as usize * 37) % 100;
        let mut interests = [Interest::default(), Interest::default(), Interest::default()];
        for k in 1..=24i64 {
            // Budgets that send all (40,000 bits), a third, or a handful of the view.
            let bits = [40_000, 6_000, 900][(k % 3) as usize];
            let frame = Frame::new(k, k as u64, k * 100_000, &ships, 2_000.0);
            let mut outs = Vec::new();
            for (n, interest) in interests.iter_mut().enumerate() {
                let (last, m) = (interest.by_priority_last, round_robin_ships(bits, 120));
                let mut calls: Vec<Vec<u32>> = Vec::new();
                let count_all = [Some(true), Some(false), None][n];
                let mut out =
                    interest.choose_counting(&frame, Some(20), [0.0; 2], 1_200.0, bits, 120, count_all, |is, out| {
                        calls.push(is.to_vec());
                        out.extend(is.iter().map(|&i| cost(i)));
                    });
                let in_view = interest.in_view;
                let all_at_once = calls.len() > 1 && calls[1].len() == in_view;
                let expected = match count_all {
                    Some(all) => all,
                    None => in_view <= 2 * (m.min(in_view) + last + COST_BATCH),
                };
                assert_eq!(
                    all_at_once,
                    expected,
                    "tick {k}, interest {n}: calls {:?}",
                    calls.iter().map(Vec::len).collect::<Vec<_>>()
                );
                if all_at_once {
                    let ids: Vec<u32> = calls[1].iter().map(|&i| ships[i as usize].id).collect();
                    assert!(ids.windows(2).all(|w| w[0] < w[1]), "tick {k}: counted out of id order");
                    assert_eq!(calls.len(), 2, "tick {k}: counted again after counting all");
                } else {
                    assert!(calls.iter().skip(1).all(|c| c.len() <= COST_BATCH.max(m)), "tick {k}");
                }
                // Its own first; the order of the rest is the rounds' (by age, then priority)
                // or, when every candidate fits, id order: the snapshot lists them by id.
                assert_eq!(out.first().map(|&i| ships[i].id), Some(20), "tick {k}, interest {n}");
                interest.order_by_id(&frame, &mut out);
                outs.push((out, in_view, interest.staleness_max_ticks));
            }
            assert_eq!(outs[0], outs[1], "tick {k}: all at once against batches");
            assert_eq!(outs[0], outs[2], "tick {k}: the rule against batches");
            // Its own and at most every ship in view.
            let (sent, in_view) = (outs[0].0.len(), outs[0].1);
            assert!(sent > 3 && sent <= in_view + 1, "tick {k}: {sent} of {in_view}");
            // The largest budget sends the whole view (all at once, every candidate fits, and
            // the rounds are skipped), the others part of it.
            assert_eq!(sent == in_view + 1, bits == 40_000, "tick {k}: {sent} of {in_view}");
            assert!(round_robin_ships(bits, 120) < in_view, "tick {k}: the by-age batch alone is the view");
        }
    }

    /// A view that fits whole, recorded as sent whole (`view`, `whole_view`,
    /// `send_whole_view`, as phase 5 does when the encoder says it fits), is the choice
    /// `choose` makes, and leaves the interest as `choose` does: over ticks whose budgets
    /// fit the view, do not, and fit it again, with ships moving in and out of view, two
    /// interests choose the same ships and agree on staleness at every tick.
    #[test]
    fn a_whole_view_recorded_as_sent_is_the_choice() {
        let cost = |s: &ShipState| 9 + (s.id as usize * 37) % 100;
        let (mut chosen, mut whole) = (Interest::default(), Interest::default());
        let mut wholes = 0;
        for k in 1..=40i64 {
            let ships: Vec<ShipState> = (0..300u32)
                .map(|i| {
                    let drift = (k as f64) * 40.0 * f64::from(i % 3); // some sail out of view
                    ship(i * 3 + 2, f64::from(i % 17) * 80.0 + drift, f64::from(i / 17) * 80.0)
                })
                .collect();
            let bits = if (k / 5) % 2 == 0 { 40_000 } else { 4_000 };
            let frame = Frame::new(k, k as u64, k * 100_000, &ships, 2_000.0);
            let costs = |is: &[u32], out: &mut Vec<usize>| out.extend(is.iter().map(|&i| cost(&ships[i as usize])));
            let mut a = chosen.choose(&frame, Some(20), [0.0; 2], 1_200.0, bits, 120, costs);
            chosen.order_by_id(&frame, &mut a);
            whole.view(&frame, Some(20), [0.0; 2], 1_200.0);
            let mut b = Vec::new();
            whole.whole_view(&frame, &mut b);
            let fits = b.iter().map(|&i| cost(&ships[i]).min(120)).sum::<usize>() <= bits;
            if whole.sent_whole && fits {
                whole.send_whole_view(&frame, bits, 120);
                wholes += 1;
            } else {
                b = whole.choose_in_view(&frame, bits, 120, costs);
                whole.order_by_id(&frame, &mut b);
            }
            assert!(b.windows(2).all(|w| ships[w[0]].id < ships[w[1]].id), "tick {k}: not in id order");
            assert_eq!(a, b, "tick {k}");
            assert_eq!(
                (chosen.in_view, chosen.staleness_max_ticks, chosen.by_priority_last, chosen.sent_whole),
                (whole.in_view, whole.staleness_max_ticks, whole.by_priority_last, whole.sent_whole),
                "tick {k}"
            );
        }
        assert!(wholes >= 10, "{wholes} ticks sent whole");
    }

    /// The weight as its doc states it: 1, up to 4 for nearness (linear in distance, none at
    /// the view's edge or beyond), up to 2 for speed (full at 8 m/s), up to 8 for drift (full
    /// at 2 m), and a term that is not a number counts in full.
    #[test]
    fn the_weight_is_its_four_terms() {
        let close = |a: f64, b: f64| (a - b).abs() < 1e-12;
        assert!(close(weight(1_000.0, 1_000.0, 0.0, 0.0), 1.0), "the floor");
        assert!(close(weight(0.0, 1_000.0, 0.0, 0.0), 5.0), "nearness in full");
        assert!(close(weight(250.0, 1_000.0, 0.0, 0.0), 4.0), "three quarters of nearness");
        assert!(close(weight(3_000.0, 1_000.0, 0.0, 0.0), 1.0), "beyond the view: none");
        assert!(close(weight(1_000.0, 1_000.0, 2.0, 0.0), 1.5), "a quarter of the speed term");
        assert!(close(weight(1_000.0, 1_000.0, 80.0, 0.0), 3.0), "speed caps at 8 m/s");
        assert!(close(weight(1_000.0, 1_000.0, -8.0, 0.0), 1.0), "a negative speed adds nothing");
        assert!(close(weight(1_000.0, 1_000.0, 0.0, 0.5), 3.0), "a quarter of the drift term");
        assert!(close(weight(1_000.0, 1_000.0, 0.0, 20.0), 9.0), "drift caps at 2 m");
        assert!(close(weight(500.0, 1_000.0, 4.0, 1.0), 1.0 + 2.0 + 1.0 + 4.0), "all four halfway");
        assert!(close(weight(1_000.0, 1_000.0, f64::NAN, f64::INFINITY), 11.0), "not numbers count in full");
        assert!(close(weight(0.0, 0.0, 0.0, 0.0), 5.0), "a zero radius: 0 / 0 counts in full");
    }

    /// The drift is the distance from the last state sent, dead-reckoned along its velocity
    /// to now, plus 10 m a radian of heading turned the short way round.
    #[test]
    fn the_drift_is_the_dead_reckoning_error_and_the_turn() {
        let sent = Sent { position: [100.0, -50.0], velocity: [2.0, -1.0], heading: 0.2, time_us: 1_000_000 };
        let at = |x: f64, y: f64, heading: f32| ShipState { position: [x, y, 0.0], heading, ..ship(1, 0.0, 0.0) };
        let close = |a: f64, b: f64| (a - b).abs() < 1e-6;
        // Two and a half seconds later, where the dead reckoning says: no drift.
        assert!(close(drift(&sent, &at(105.0, -52.5, 0.2), 3_500_000), 0.0));
        // Off by a 3-4-5 triangle.
        assert!(close(drift(&sent, &at(108.0, -48.5, 0.2), 3_500_000), 5.0));
        // Where it was sent, at the time it was sent.
        assert!(close(drift(&sent, &at(100.0, -50.0, 0.2), 1_000_000), 0.0));
        // A turn of 0.1 rad counts 1 m.
        assert!(close(drift(&sent, &at(105.0, -52.5, 0.3), 3_500_000), 1.0));
        assert!(close(drift(&sent, &at(105.0, -52.5, 0.1), 3_500_000), 1.0));
        // Across the wrap, the short way round.
        let wrapped = Sent { heading: 3.1, ..sent };
        let turned = 10.0 * (std::f64::consts::TAU - f64::from(3.1f32) - f64::from(3.1f32));
        assert!(close(drift(&wrapped, &at(105.0, -52.5, -3.1), 3_500_000), turned));
    }

    /// A tick's budget is the floor of its share; a tick of zero or less counts as one
    /// microsecond.
    #[test]
    fn a_ticks_budget_is_the_floor_of_its_share() {
        let r = Replication { view_radius_m: 2_000.0, budget_bytes_per_s: 1_000_000 };
        assert_eq!(r.tick_budget(1_999, 65_535), 1_999, "1,999 us of a megabyte a second");
        assert_eq!(r.tick_budget(0, 65_535), 1, "a zero tick counts one microsecond");
        assert_eq!(r.tick_budget(-5, 65_535), 1, "and so does a negative one");
        let slow = Replication { view_radius_m: 2_000.0, budget_bytes_per_s: 15 };
        assert_eq!(slow.tick_budget(100_000, 1_200), 1, "1.5 bytes a tick is 1");
        assert_eq!(ship_bits_budget(0), 0);
        assert_eq!(ship_bits_budget(HEADER_BYTES_MAX + 5), 0, "40 bits of frame and count");
        assert_eq!(ship_bits_budget(HEADER_BYTES_MAX + 6), 8);
        assert_eq!(round_robin_ships(1_000, 0), 500, "a zero cost counts as one bit");
        assert_eq!(staleness_bound_ticks(0, 1_000, 100), Some(1), "an empty view counts as one ship");
    }

    /// An index built with a cell that is not a positive number uses 1 m cells, and a query
    /// far wider than its cells visits at most 65 rows of them.
    #[test]
    fn an_index_with_no_usable_cell_size_uses_a_metre_and_caps_its_rows() {
        let ps: Vec<[f64; 2]> = (0..100).map(|i| [0.5, f64::from(i) + 0.5]).collect();
        for cell in [0.0, -3.0, f64::NAN, f64::INFINITY] {
            let index = SpatialIndex::build(cell, ps.iter().copied());
            assert_eq!(index.cell_m, 1.0, "cell {cell}");
            let mut found = Vec::new();
            index.near([0.5, 0.5], 0.25, |i| found.push(i));
            assert_eq!(found, vec![0], "cell {cell}: only the first metre's ship");
        }
        let index = SpatialIndex::build(1.0, ps.iter().copied());
        let mut found = Vec::new();
        index.near([0.5, 50.5], 1_000.0, |i| found.push(i));
        found.sort_unstable();
        // Rows from -950 on, 65 of them: none reach the ships at 0 m and up.
        assert!(found.is_empty(), "{found:?}");
        // Cells of 10 m: a query of 4 m around (15, 15) touches cells 1 of each axis only.
        let grid: Vec<[f64; 2]> = (0..30).flat_map(|i| (0..30).map(move |j| [f64::from(i), f64::from(j)])).collect();
        let tens = SpatialIndex::build(10.0, grid.iter().copied());
        let mut seen = Vec::new();
        tens.near([15.0, 15.0], 4.0, |i| seen.push(grid[i]));
        seen.sort_by(|a, b| a.partial_cmp(b).unwrap());
        let want: Vec<[f64; 2]> = (10..20).flat_map(|i| (10..20).map(move |j| [f64::from(i), f64::from(j)])).collect();
        assert_eq!(seen, want, "the 100 ships of cell (1, 1)");
        // Rows -3 to 63 asked for, -3 to 61 visited (65 rows): ships 0 to 61.
        index.near([0.5, 30.5], 33.0, |i| found.push(i));
        found.sort_unstable();
        assert_eq!(found, (0..=61).collect::<Vec<_>>());
    }

    /// A ship that leaves the view for a tick comes back new to it (its lump of priority, and
    /// ranked as new at the tick it came back), and one that stays keeps its track; the
    /// largest gap between updates counts only ships that had been sent.
    #[test]
    fn a_ship_back_in_view_after_a_tick_away_is_new_again() {
        fn frame_of(k: i64, ships: &[ShipState]) -> Frame<'_> {
            Frame::new(k, k as u64, k * 100_000, ships, 2_000.0)
        }
        // Its own ship at the origin, ship 1 in view at 100 m, ship 2 at 500 m or far away.
        let near = |x2: f64| vec![ship(0, 0.0, 0.0), ship(1, 100.0, 0.0), ship(2, x2, 0.0)];
        let mut interest = Interest::default();
        let costs = |is: &[u32], out: &mut Vec<usize>| out.extend(is.iter().map(|_| 100));
        // A budget of nothing but the own ship: the others' tracks age unsent.
        let ticks = [(1, 500.0), (2, 500.0), (3, 9_000.0), (4, 500.0)];
        for (k, x2) in ticks {
            let ships = near(x2);
            let frame = frame_of(k, &ships);
            let out = interest.choose(&frame, Some(0), [0.0; 2], 1_000.0, 100, 100, costs);
            assert_eq!(out, vec![0], "tick {k}");
        }
        let track = |i: &Interest, id: u32| i.tracks.iter().find(|t| t.0 == id).map(|t| t.1);
        let one = track(&interest, 1).expect("ship 1 in view");
        let two = track(&interest, 2).expect("ship 2 back in view");
        assert_eq!(one.rank, 2 + 1, "ship 1 has been in view, unsent, since tick 1");
        assert_eq!(two.rank, 2 * 4 + 1, "ship 2 is new again at tick 4");
        let w = |d: f64| weight(d, 1_000.0, 1.0, 0.0);
        assert!((one.priority - (PRIORITY_NEW + 4.0 * w(100.0))).abs() < 1e-9, "{}", one.priority);
        assert!((two.priority - (PRIORITY_NEW + w(500.0))).abs() < 1e-9, "{}", two.priority);
        assert_eq!(interest.staleness_max_ticks, 0, "nothing was sent twice");
        // Now everything fits: ship 1 was never sent, so no gap is counted for it.
        let ships = near(500.0);
        interest.choose(&frame_of(5, &ships), Some(0), [0.0; 2], 1_000.0, 10_000, 100, costs);
        assert_eq!(interest.staleness_max_ticks, 0);
        let sent = track(&interest, 1).unwrap();
        assert_eq!((sent.rank, sent.priority), (2 * 5, 0.0));
        // Sent again three ticks later: a gap of three.
        for k in 6..=8 {
            let budget = if k == 8 { 10_000 } else { 100 };
            interest.choose(&frame_of(k, &ships), Some(0), [0.0; 2], 1_000.0, budget, 100, costs);
        }
        assert_eq!(interest.staleness_max_ticks, 3);
        // A client whose choice skipped a tick (it was sent nothing at tick 9): at tick 10
        // every ship is new to its view again, though none left it.
        interest.choose(&frame_of(10, &ships), Some(0), [0.0; 2], 1_000.0, 100, 100, costs);
        let again = track(&interest, 1).unwrap();
        assert_eq!((again.rank, again.priority), (2 * 10 + 1, PRIORITY_NEW + w(100.0)));
    }

    /// The choice as the module's doc states it, written plainly (a map of tracks, whole
    /// sorts, no batches, slices or shortcuts): the reference for the fast one.
    #[derive(Default)]
    struct Plain {
        tracks: std::collections::BTreeMap<u32, Track>,
        staleness_max_ticks: i64,
    }

    impl Plain {
        /// The ids sent (own first, then the rest by id) and the ships in view.
        fn choose(
            &mut self,
            frame: &Frame,
            own: Option<u32>,
            r: f64,
            bits: usize,
            full: usize,
            cost: &dyn Fn(usize) -> usize,
        ) -> (Vec<u32>, usize) {
            let (k, ships) = (frame.k, frame.ships);
            let own_index = own.and_then(|id| ships.iter().position(|s| s.id == id));
            let centre = own_index.map_or([0.0; 2], |i| [ships[i].position[0], ships[i].position[1]]);
            let d2 = |s: &ShipState| (s.position[0] - centre[0]).powi(2) + (s.position[1] - centre[1]).powi(2);
            let mut view: Vec<usize> =
                (0..ships.len()).filter(|&i| d2(&ships[i]) <= r * r && Some(ships[i].id) != own).collect();
            view.sort_by_key(|&i| ships[i].id);
            // New to the view, or back after a tick or more away: a fresh track.
            let mut tracks = std::collections::BTreeMap::new();
            for &i in &view {
                let fresh = Track { priority: PRIORITY_NEW, rank: 2 * k + 1, seen: k, sent: None };
                let mut t = self.tracks.get(&ships[i].id).copied().filter(|t| t.seen >= k - 1).unwrap_or(fresh);
                t.seen = k;
                tracks.insert(ships[i].id, t);
            }
            self.tracks = tracks;
            let (mut used, mut out) = (0, Vec::new());
            if let Some(i) = own_index {
                if cost(i).min(full) <= bits {
                    used += cost(i).min(full);
                    out.push(ships[i].id);
                }
            }
            for &i in &view {
                let t = self.tracks.get_mut(&ships[i].id).unwrap();
                let drift = t.sent.as_ref().map_or(0.0, |sent| drift(sent, &ships[i], frame.time_us));
                t.priority += weight(d2(&ships[i]).sqrt(), r, frame.speed[i], drift);
            }
            // The m oldest, then by priority (ties by id) while an entry still fits, trying at
            // most as many as could fit at the least entry's cost.
            let m = round_robin_ships(bits, full).min(view.len());
            let mut by_age = view.clone();
            by_age.sort_by_key(|&i| (self.tracks[&ships[i].id].rank, ships[i].id));
            let mut sent: Vec<usize> = by_age[..m].to_vec();
            used += sent.iter().map(|&i| cost(i).min(full)).sum::<usize>();
            let mut rest = by_age[m..].to_vec();
            let priority = |i: usize| self.tracks[&ships[i].id].priority;
            rest.sort_by(|&a, &b| priority(b).total_cmp(&priority(a)).then(ships[a].id.cmp(&ships[b].id)));
            rest.truncate(bits.saturating_sub(used) / ENTRY_BITS_MIN + 1);
            for &i in &rest {
                if used + ENTRY_BITS_MIN > bits {
                    break;
                }
                if used + cost(i).min(full) <= bits {
                    used += cost(i).min(full);
                    sent.push(i);
                }
            }
            assert!(used <= bits.max(full));
            for &i in &sent {
                let t = self.tracks.get_mut(&ships[i].id).unwrap();
                if t.rank % 2 == 0 {
                    self.staleness_max_ticks = self.staleness_max_ticks.max(k - t.rank / 2);
                }
                *t = Track { priority: 0.0, rank: 2 * k, seen: k, sent: Some(Sent::of(&ships[i], frame.time_us)) };
            }
            let mut rest_ids: Vec<u32> = sent.iter().map(|&i| ships[i].id).collect();
            rest_ids.sort_unstable();
            out.extend(rest_ids);
            (out, view.len())
        }
    }

    /// The fast choice, counting all at once, in batches or by its rule, is the plain one,
    /// tick after tick: 300 ships that sail, turn (so that the dead reckoning drifts) and
    /// leave the view and come back; budgets that send the whole view, part of it, a few or
    /// only the own ship; costs of 5 bits (the least) to more than a whole state; and an own
    /// ship that is sometimes missing from the frame.
    #[test]
    fn the_choice_is_the_documented_rounds_written_plainly() {
        use std::f64::consts::{PI, TAU};
        let full = 120;
        let (mut fast, mut plain) = ([Interest::default(), Interest::default(), Interest::default()], Plain::default());
        let (mut whole, mut part, mut least) = (0, 0, 0);
        for k in 1..=80i64 {
            let t = k as f64 * 0.1;
            let ships: Vec<ShipState> = (0..300u32)
                .map(|i| {
                    let (fi, lattice) = (f64::from(i), [f64::from(i % 20) * 90.0, f64::from(i / 20) * 90.0]);
                    // Every 13th swings 1,500 m either way along x, in and out of view.
                    let swing = if i % 13 == 0 { 1_500.0 * (t * 0.8 + fi).sin() } else { 0.0 };
                    let v = [(fi * 0.7).cos() * f64::from(i % 9), (fi * 0.7).sin() * f64::from(i % 9)];
                    // Every third strays off its reported course, and two in three turn: both
                    // drift from what the client dead-reckons.
                    let bend = if i % 3 == 0 { 4.0 * (t * 0.5).sin() * f64::from(i % 4) } else { 0.0 };
                    ShipState {
                        position: [lattice[0] + v[0] * t + swing, lattice[1] + v[1] * t + bend, 0.0],
                        velocity: [v[0] as f32, v[1] as f32, 0.0],
                        heading: ((fi * 0.37 + t * 0.05 * f64::from(i % 3)).rem_euclid(TAU) - PI) as f32,
                        ..ship(i * 3 + 2, 0.0, 0.0)
                    }
                })
                .collect();
            let frame = Frame::new(k, k as u64, k * 100_000, &ships, 2_000.0);
            let own = if k % 17 == 0 { Some(9_999) } else { Some(62) };
            // Every fifth tick every entry costs the least; else 5 to 134 bits by id and tick.
            let cost = |i: usize| {
                if k % 5 == 0 {
                    ENTRY_BITS_MIN
                } else {
                    5 + ((u64::from(ships[i].id) * 2_654_435_761 + k as u64 * 40_503) % 130) as usize
                }
            };
            let bits = [40_000, 3_000, 900, 245, 130, 61, 5 * 37, 8_000][(k % 8) as usize];
            let (want, in_view) = plain.choose(&frame, own, 1_000.0, bits, full, &cost);
            for (n, interest) in fast.iter_mut().enumerate() {
                let count_all = [Some(true), Some(false), None][n];
                let costs = |is: &[u32], out: &mut Vec<usize>| out.extend(is.iter().map(|&i| cost(i as usize)));
                let mut got = interest.choose_counting(&frame, own, [0.0; 2], 1_000.0, bits, full, count_all, costs);
                let own_first = own == Some(62) && got.first().map(|&i| ships[i].id) == Some(62);
                let mut ids: Vec<u32> = got.drain(..).map(|i| ships[i].id).collect();
                if own_first {
                    ids[1..].sort_unstable();
                } else {
                    ids.sort_unstable();
                }
                assert_eq!(ids, want, "tick {k}, counting {count_all:?}: {bits} bits");
                assert_eq!(
                    (interest.in_view, interest.staleness_max_ticks),
                    (in_view, plain.staleness_max_ticks),
                    "tick {k}, counting {count_all:?}"
                );
            }
            let others = want.len() - usize::from(own == Some(62) && want.first() == Some(&62));
            whole += usize::from(others == in_view);
            part += usize::from(others > 0 && others < in_view);
            least += usize::from(k % 5 == 0 && others > 0 && others < in_view);
        }
        assert!(whole >= 5 && part >= 40 && least >= 8, "whole {whole}, part {part}, least-cost parts {least}");
        assert!(plain.staleness_max_ticks > 2, "{}", plain.staleness_max_ticks);
    }

    /// Every choice fits its budget, sends its own ship first, and at least `m` by age.
    #[test]
    fn a_choice_fits_its_bits_and_sends_the_oldest() {
        let ships: Vec<ShipState> = (0..400).map(|i| ship(i, (i % 20) as f64 * 50.0, (i / 20) as f64 * 50.0)).collect();
        let frame = Frame::new(1, 1, 100_000, &ships, 2_000.0);
        let mut interest = Interest::default();
        let cost = |i: usize| 9 + (i * 37) % 100;
        let (bits, full) = (2_000, 120);
        let costs = |ships: &[u32], out: &mut Vec<usize>| out.extend(ships.iter().map(|&i| cost(i as usize)));
        let out = interest.choose(&frame, Some(7), [0.0; 2], 2_000.0, bits, full, costs);
        assert_eq!(out[0], 7, "own ship first");
        let used: usize = out.iter().map(|&i| cost(i)).sum();
        assert!(used <= bits, "{used} bits of {bits}");
        assert!(out.len() > round_robin_ships(bits, full), "{} ships", out.len());
        assert_eq!(interest.in_view, 399);
    }
}

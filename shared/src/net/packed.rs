//! Quantised, delta-compressed sailing states against the last acknowledged baseline.
//!
//! A ship's replicated state is its sailing state and its orders, quantised
//! ([`SailCode`]): position in 1/128 m steps (an error of at most 3.9 mm an axis, 5.5 mm horizontally), heading in 2^16
//! steps a turn (at most 4.8e-5 rad), speed in 1/256 m/s steps, helm in 1/127 and sail in
//! 1/255. Heave, pitch and roll are not part of it: every process poses a ship from its own
//! sea.
//!
//! **Baselines and acks.** A [`Sender`] (one per client, on the server) remembers what it
//! sent at each of the last [`HISTORY_TICKS`] ticks; the client's [`Receiver`] decodes and
//! answers with an [`Ack`] (the newest tick it decoded and a mask of the 32 before), which
//! rides in its datagrams. On an ack the sender takes each ship's state in those ticks as
//! that ship's baseline: a state the client provably holds. A forged ack (a tick never sent,
//! or long gone) names no stored tick and changes nothing. A ship's baseline only moves
//! forward (a forgotten ship's acks of ticks before the forget are ignored), so a receiver
//! drops a ship's states older than [`REORDER_TICKS`] before the newest baseline it was sent
//! against: it holds a few states a ship, not [`HISTORY_TICKS`] of them, and a snapshot
//! overtaken by more than that is [`PackedError::Stale`], no news.
//!
//! **Prediction.** Against a baseline the sender does not send the state but its difference
//! from the baseline advanced to this tick by the shared sailing model
//! ([`crate::buoyancy::sailing::step`]) under the baseline's orders; the receiver runs the
//! same prediction from the same quantised baseline, so the difference is exact. A ship
//! that holds its orders costs its id gap, its baseline's age and one bit.
//!
//! **Bit layout** (most significant bit first, codes as in [`super::bits`]): the ship count
//! (exp-Golomb), then per ship in increasing id order: the id gap from the previous ship
//! (exp-Golomb); a mode bit. Mode 0, a full state: the position's 2048 m cell (signed
//! exp-Golomb each axis) and the offset within it (18 bits each), heading (16), speed (16),
//! helm (8), sail (8). Mode 1, a delta: the baseline's age in ticks less one (exp-Golomb);
//! an orders bit (then helm and sail, 16 bits); a residual bit (then the four differences,
//! signed exp-Golomb). The last byte is padded with zeros.
//!
//! **On the wire** since protocol 4: [`super::protocol::PackedSnapshot::ships`] holds these
//! bits and [`super::protocol::Input::ack`] the acks; the server's budget counts each ship's
//! bits ([`Sender::cost_bits`], with [`full_bits_max`] for the staleness bound; the server
//! keeps each entry as counted, [`Sender::plan_many`], and writes it from there,
//! [`Sender::encode_planned`]), and a client
//! poses what it decodes on its own sea (`buoyancy::replica`). `swell-report replication`
//! measures the codec on the server's simulation of a fleet.
//!
//! Decoding never panics and never changes the receiver on an error: every field is bounded,
//! a baseline it does not hold is [`PackedError::NoBaseline`], and bits left over are
//! [`PackedError::Trailing`].

use std::collections::VecDeque;
use std::f64::consts::{PI, TAU};
use std::sync::atomic::{AtomicU64, Ordering};

use super::bits::{gamma_bits, BitChunk, BitError, BitReader, BitSink, BitWriter};
use super::sorted::IdTable;
use crate::buoyancy::sailing::{self, SailParams, SailState, ShipInput};
use crate::buoyancy::Wind;
use crate::hash::IdMap;

/// Position steps per metre.
pub const POS_PER_M: f64 = 128.0;
/// Heading steps per turn.
pub const HEADING_STEPS: f64 = 65_536.0;
/// Speed steps per m/s.
pub const SPEED_PER_MPS: f64 = 256.0;
/// Bits of a position's offset within its cell (a cell of 2^18 / 128 = 2048 m).
pub const CELL_BITS: u32 = 18;
/// Ticks a sender keeps what it sent, and a receiver keeps what it decoded (beyond each
/// ship's newest state).
pub const HISTORY_TICKS: u64 = 64;
/// Ticks of a ship's states a receiver keeps before the oldest baseline the sender may
/// still use (the newest it was sent against), so that a snapshot overtaken by up to about
/// this many ticks of newer ones still decodes.
pub const REORDER_TICKS: u64 = 4;
/// Ships whose baselines [`Sender::plan_many`] looks up together.
pub const COST_LOOKAHEAD: usize = 16;
/// Most ships in one packed snapshot.
pub const MAX_PACKED_SHIPS: u64 = 65_536;
/// Largest |position| coded, m (the protocol's bound).
pub const MAX_POSITION_M: f64 = super::validate::MAX_ABS_POSITION_M;

/// A ship's sailing state and orders, quantised.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct SailCode {
    /// x, 1/128 m steps.
    pub x: i64,
    /// y, 1/128 m steps.
    pub y: i64,
    /// Heading, 2^-16 turn steps from +x.
    pub heading: u16,
    /// Speed, 1/256 m/s steps.
    pub speed: u16,
    /// Helm, 1/127 steps.
    pub helm: i8,
    /// Sail, 1/255 steps.
    pub sail: u8,
}

/// The shared sailing model a prediction runs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Model {
    /// Every ship's sailing performance.
    pub params: SailParams,
    /// The wind ships sail in.
    pub wind: Wind,
}

impl SailCode {
    /// The code of a sailing state under `input`; `None` if a value is not finite or out of
    /// range (|position| over [`MAX_POSITION_M`], speed over 255 m/s).
    pub fn quantise(s: &SailState, input: ShipInput) -> Option<SailCode> {
        let ok = s.x.is_finite() && s.y.is_finite() && s.heading.is_finite() && s.speed.is_finite();
        if !ok || s.x.abs() > MAX_POSITION_M || s.y.abs() > MAX_POSITION_M || !(0.0..=255.0).contains(&s.speed) {
            return None;
        }
        let input = input.clamped();
        Some(SailCode {
            x: (s.x * POS_PER_M).round() as i64,
            y: (s.y * POS_PER_M).round() as i64,
            heading: ((s.heading / TAU * HEADING_STEPS).round() as i64).rem_euclid(65_536) as u16,
            speed: (s.speed * SPEED_PER_MPS).round() as u16,
            helm: (input.helm * 127.0).round() as i8,
            sail: (input.sail * 255.0).round() as u8,
        })
    }

    /// The sailing state it stands for.
    pub fn state(&self) -> SailState {
        let h = f64::from(self.heading) * TAU / HEADING_STEPS;
        SailState {
            x: self.x as f64 / POS_PER_M,
            y: self.y as f64 / POS_PER_M,
            heading: if h > PI { h - TAU } else { h },
            speed: f64::from(self.speed) / SPEED_PER_MPS,
        }
    }

    /// The orders it stands for.
    pub fn input(&self) -> ShipInput {
        ShipInput { helm: f64::from(self.helm) / 127.0, sail: f64::from(self.sail) / 255.0 }
    }

    /// This state sailed `dt_s` on with its orders, quantised: what both ends predict.
    pub fn predict(&self, dt_s: f64, model: &Model) -> SailCode {
        let mut s = self.state();
        let wind_from = model.wind.dir + PI; // as `Ship::step` calls the sail model
        sailing::step(&mut s, &model.params, self.input(), model.wind.speed, wind_from, dt_s);
        let mut p = SailCode::quantise(&s, self.input()).unwrap_or(*self);
        (p.helm, p.sail) = (self.helm, self.sail);
        p
    }
}

/// Which ticks a receiver decoded: the newest, and bit `i` of `mask` for tick `newest - 1 - i`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct Ack {
    /// The newest tick decoded.
    pub newest: u64,
    /// The 32 ticks before it.
    pub mask: u32,
}

/// Why a packed snapshot did not decode (the receiver is unchanged).
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum PackedError {
    /// The bits ended early or a code was too long.
    #[error("packed ships: {0}")]
    Bits(#[from] BitError),
    /// More ships than [`MAX_PACKED_SHIPS`].
    #[error("packed ships: {0} ships, at most {MAX_PACKED_SHIPS}")]
    TooMany(u64),
    /// An id past `u32::MAX`.
    #[error("packed ships: ship id {0} out of range")]
    Id(u64),
    /// A position out of range.
    #[error("packed ships: ship {id}: position out of range")]
    Position {
        /// The ship.
        id: u32,
    },
    /// A delta against a tick this receiver does not hold for the ship.
    #[error("packed ships: ship {id}: no baseline at tick {tick}")]
    NoBaseline {
        /// The ship.
        id: u32,
        /// The baseline's tick.
        tick: u64,
    },
    /// A tick already decoded.
    #[error("packed ships: tick {0} already decoded")]
    Duplicate(u64),
    /// A tick older than every one the receiver holds, or a delta against a state older
    /// than the ones it keeps of that ship (a snapshot overtaken by newer ones).
    #[error("packed ships: tick {0} is older than the history")]
    Stale(u64),
    /// Bits left after the last ship.
    #[error("packed ships: {0} bits left over")]
    Trailing(usize),
}

/// What a sender holds of a ship as the client's baseline.
#[derive(Debug, Clone, Copy)]
struct Base {
    tick: u64,
    time_us: i64,
    code: SailCode,
}

/// Predictions shared by the senders of one tick. A ship's baseline at tick `t` is the state
/// every client was sent of it at `t`, so its prediction to this tick is the same for every
/// client whose baseline is that tick: a server counting hundreds of clients' budgets asks
/// this once per ship and baseline tick instead of once per client.
pub trait Predictions {
    /// `base`, ship `id`'s state at tick `base_tick` and time `base_time_us`, predicted to
    /// `time_us` under `model` (what [`SailCode::predict`] gives: an implementation may only
    /// return a prediction it made of exactly these arguments).
    fn predict(
        &self,
        id: u32,
        base_tick: u64,
        base_time_us: i64,
        base: &SailCode,
        time_us: i64,
        model: &Model,
    ) -> SailCode;
}

/// No sharing: every prediction made on the spot.
#[derive(Debug, Clone, Copy, Default)]
pub struct OwnPredictions;

impl Predictions for OwnPredictions {
    fn predict(&self, _: u32, _: u64, base_time_us: i64, base: &SailCode, time_us: i64, model: &Model) -> SailCode {
        base.predict((time_us - base_time_us) as f64 * 1e-6, model)
    }
}

/// A ship's entry as [`Sender::plan_many`] counted it for one client and tick, for
/// [`Sender::encode_planned`] to write as counted.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Planned {
    /// The sender's serial.
    sender: u64,
    tick: u64,
    time_us: i64,
    /// The tick of the baseline it was counted against.
    base_tick: Option<u64>,
    code: SailCode,
    id: u32,
    bits: u32,
    /// Its entry's body, or `None` if the encoder must write it afresh.
    body: Option<Body>,
}

impl Planned {
    /// The bits this ship adds to the snapshot: its entry, and an id gap of at most its id
    /// (what [`Sender::cost_bits`] counts).
    pub fn bits(&self) -> usize {
        self.bits as usize
    }

    /// The ship.
    pub fn id(&self) -> u32 {
        self.id
    }
}

impl Default for Planned {
    /// A plan of no tick, which no encoder uses (a place holder in a table of plans).
    fn default() -> Planned {
        let code = SailCode { x: 0, y: 0, heading: 0, speed: 0, helm: 0, sail: 0 };
        Planned {
            sender: u64::MAX,
            tick: u64::MAX,
            time_us: i64::MIN,
            base_tick: None,
            code,
            id: 0,
            bits: 0,
            body: None,
        }
    }
}

/// An entry's body (after the id gap) as planned.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Body {
    /// The delta's bits, mode bit first, and whether its prediction was exact.
    Delta(BitChunk, bool),
    /// The full state.
    Full,
}

/// What a sender sent at one tick.
#[derive(Debug)]
struct Sent {
    tick: u64,
    time_us: i64,
    ships: Vec<(u32, SailCode)>,
    /// Taken from an ack already (a tick is acked in up to 33 acks: take it once).
    acked: bool,
}

/// The most bits one ship's entry takes in a snapshot whose ids are at most `max_id` and
/// whose positions are at most `max_abs_m` from the origin on each axis: a full state's
/// (a sender sends a ship whole whenever its delta would be longer, so no entry is).
pub fn full_bits_max(max_id: u32, max_abs_m: f64) -> usize {
    // Coordinates within [-q, q] steps: cells from (-q) >> CELL_BITS to q >> CELL_BITS, the
    // widest of their codes on either end.
    let q = (max_abs_m.clamp(0.0, MAX_POSITION_M) * POS_PER_M).ceil() as i64;
    let cell = super::bits::signed_bits(q >> CELL_BITS).max(super::bits::signed_bits((-q) >> CELL_BITS));
    gamma_bits(u64::from(max_id)) + 1 + 2 * (cell + CELL_BITS as usize) + 16 + 16 + 8 + 8
}

/// Counts of what a sender sent.
#[derive(Debug, Default, Clone, Copy, PartialEq, Eq, serde::Serialize)]
pub struct SenderCounts {
    /// Ships sent whole.
    pub full: u64,
    /// Ships sent as deltas.
    pub delta: u64,
    /// Deltas whose prediction was exact (one bit of residual).
    pub exact: u64,
    /// Acked ticks taken.
    pub acks: u64,
    /// Acked ticks not sent (forged, or older than the history).
    pub acks_unknown: u64,
}

/// What a sender holds of one ship (64 bytes: a server holds one per ship per client, and
/// the budget and the encoder each look it up once a ship a tick).
#[derive(Debug, Clone, Copy, Default)]
struct Held {
    /// Its newest acknowledged state.
    base: Option<Base>,
    /// The tick it was last sent.
    last_sent: Option<u64>,
}

impl Held {
    /// Its baseline if usable at `tick`.
    fn baseline(&self, tick: u64) -> Option<Base> {
        self.base.filter(|b| b.tick < tick && (tick - b.tick <= HISTORY_TICKS || self.last_sent == Some(b.tick)))
    }
}

/// Senders made so far in this process: each takes the next as its serial.
static SENDERS: AtomicU64 = AtomicU64::new(0);

/// The server's side of one client (see the module docs).
#[derive(Debug)]
pub struct Sender {
    /// What was sent at each recent tick, oldest first: (tick, time, ships).
    history: VecDeque<Sent>,
    /// Whether each encode so far was of a newer tick than the one before (a server's
    /// are): the history is then in increasing tick order, and when it holds consecutive
    /// ticks an ack finds each at its offset from the oldest.
    history_ordered: bool,
    /// Each ship's baseline and last tick sent, by id (the budget, the encoder and the acks
    /// walk it in id order: see [`IdTable`]).
    held: IdTable<Held>,
    /// Scratch: ships new to `held`, added after a walk.
    new_held: Vec<(u32, Held)>,
    /// Scratch: per entry an encode wrote, where its ship is in `held` (or would go) and
    /// whether it went as a delta (exactly predicted or not) or whole.
    written: Vec<(Result<usize, usize>, Option<bool>)>,
    /// Ships forgotten, each with the newest tick sent when it was: an ack of that tick or
    /// an older one, arriving late, gives it no baseline (the client forgot it too).
    forgotten: IdMap<u64>,
    /// What it sent.
    pub counts: SenderCounts,
    /// This sender among the process's (a plan names the sender that made it).
    serial: u64,
}

impl Default for Sender {
    fn default() -> Self {
        Sender {
            history: VecDeque::new(),
            history_ordered: true,
            held: IdTable::default(),
            new_held: Vec::new(),
            written: Vec::new(),
            forgotten: IdMap::default(),
            counts: SenderCounts::default(),
            serial: SENDERS.fetch_add(1, Ordering::Relaxed),
        }
    }
}

impl Sender {
    /// A sender with nothing acknowledged.
    pub fn new() -> Self {
        Self::default()
    }

    /// The packed snapshot of `ships` (in increasing id order; others are skipped) at `tick`
    /// and world time `time_us`.
    pub fn encode(&mut self, tick: u64, time_us: i64, ships: &[(u32, SailCode)], model: &Model) -> Vec<u8> {
        self.encode_shared(tick, time_us, ships, model, &OwnPredictions)
    }

    /// [`Self::encode`] with its predictions from `shared` (see [`Predictions`]).
    pub fn encode_shared(
        &mut self,
        tick: u64,
        time_us: i64,
        ships: &[(u32, SailCode)],
        model: &Model,
        shared: &dyn Predictions,
    ) -> Vec<u8> {
        self.encode_entries(tick, time_us, ships.iter().map(|&(id, code)| (id, code, None)), model, shared)
    }

    /// [`Self::encode_shared`] of the ships of `plans` (from [`Self::plan_many`] with this
    /// tick's model, in increasing id order; others are skipped), each written as it was
    /// counted. A plan that another sender made, or this one for another tick or time or
    /// against another baseline than it holds now (an ack came since), is not used: that
    /// ship is encoded afresh, so the bytes are always [`Self::encode_shared`]'s.
    pub fn encode_planned<'p>(
        &mut self,
        tick: u64,
        time_us: i64,
        plans: impl ExactSizeIterator<Item = &'p Planned>,
        model: &Model,
        shared: &dyn Predictions,
    ) -> Vec<u8> {
        self.encode_entries(tick, time_us, plans.map(|p| (p.id, p.code, Some(p))), model, shared)
    }

    /// Writes the ships of `entries` in increasing id order (others are skipped), each
    /// ship's entry from its plan when that plan is this sender's of this tick, and records
    /// them as sent.
    fn encode_entries<'p>(
        &mut self,
        tick: u64,
        time_us: i64,
        entries: impl ExactSizeIterator<Item = (u32, SailCode, Option<&'p Planned>)>,
        model: &Model,
        shared: &dyn Predictions,
    ) -> Vec<u8> {
        self.encode_counted(tick, time_us, entries, None, model, shared).unwrap_or_default()
    }

    /// [`Self::encode_shared`] of `ships` (in increasing id order; others are skipped) if
    /// they fit: if the sum of each one's cost, as [`Self::cost_bits_shared`] counts it and
    /// at most `full_bits`, is at most `bits`. Else `None`, and the sender is unchanged. A
    /// server whose client's whole view fits its budget counts and writes each ship once.
    #[allow(clippy::too_many_arguments)]
    pub fn encode_within(
        &mut self,
        tick: u64,
        time_us: i64,
        ships: impl ExactSizeIterator<Item = (u32, SailCode)>,
        bits: usize,
        full_bits: usize,
        model: &Model,
        shared: &dyn Predictions,
    ) -> Option<Vec<u8>> {
        let entries = ships.map(|(id, code)| (id, code, None));
        self.encode_counted(tick, time_us, entries, Some((bits, full_bits)), model, shared)
    }

    /// [`Self::encode_entries`], and with `budget` (bits, and the most a ship counts) only if
    /// the ships' costs fit it: every entry is written before anything is recorded, so a
    /// snapshot over the budget leaves the sender as it was.
    fn encode_counted<'p>(
        &mut self,
        tick: u64,
        time_us: i64,
        entries: impl ExactSizeIterator<Item = (u32, SailCode, Option<&'p Planned>)>,
        budget: Option<(usize, usize)>,
        model: &Model,
        shared: &dyn Predictions,
    ) -> Option<Vec<u8>> {
        let mut kept = Vec::with_capacity(entries.len());
        let mut prev: Option<u32> = None;
        for (id, code, plan) in entries {
            if prev.is_some_and(|p| id <= p) || kept.len() as u64 >= MAX_PACKED_SHIPS {
                continue;
            }
            prev = Some(id);
            kept.push((id, code, plan));
        }
        let mut w = BitWriter::new();
        w.gamma(kept.len() as u64);
        let mut prev: Option<u32> = None;
        let mut scratch = BitWriter::new();
        // The ids are increasing: one walk through the table. What each entry was (where
        // its ship is held, and whether it went as a delta, exactly) is recorded after.
        let mut from = 0;
        let mut used = 0;
        let mut written = std::mem::take(&mut self.written);
        written.clear();
        for &(id, code, plan) in &kept {
            w.gamma(prev.map_or(u64::from(id), |p| u64::from(id - p - 1)));
            prev = Some(id);
            let found = self.held.find_from(from, id);
            from = found.unwrap_or_else(|at| at);
            let base = found.ok().and_then(|at| self.held.value(at).baseline(tick));
            let mine = (self.serial, tick, time_us, base.map(|b| b.tick));
            let planned = plan.filter(|p| (p.sender, p.tick, p.time_us, p.base_tick) == mine).map(|p| p.body);
            let body = planned.unwrap_or_else(|| body_of(base.as_ref(), id, tick, time_us, &code, model, shared));
            let delta_written = match body {
                Some(Body::Delta(chunk, exact)) => {
                    w.chunk(&chunk);
                    Some(exact)
                }
                Some(Body::Full) => None,
                // A delta longer than a chunk: written out, and sent if still the shorter.
                None => base.and_then(|b| {
                    scratch.clear();
                    let exact = delta(&b, id, &mut scratch, tick, time_us, &code, model, shared);
                    (scratch.bit_len() <= full_body_bits(&code)).then(|| {
                        w.append(&scratch);
                        exact
                    })
                }),
            };
            if delta_written.is_none() {
                write_full(&mut w, &code);
            }
            if let Some((bits, full_bits)) = budget {
                // What `plan_of` counts: the delta's bits if sent so, else the whole state's.
                let body_bits = match (body, delta_written) {
                    (Some(Body::Delta(chunk, _)), _) => chunk.len(),
                    (None, Some(_)) => scratch.bit_len(),
                    _ => full_body_bits(&code),
                };
                used += (gamma_bits(u64::from(id)) + body_bits).min(full_bits);
                if used > bits {
                    self.written = written;
                    return None;
                }
            }
            written.push((found, delta_written));
        }
        for (&(id, _, _), &(found, delta_written)) in kept.iter().zip(&written) {
            match delta_written {
                Some(exact) => {
                    self.counts.delta += 1;
                    self.counts.exact += u64::from(exact);
                }
                None => self.counts.full += 1,
            }
            match found {
                Ok(at) => self.held.value_mut(at).last_sent = Some(tick),
                Err(_) => self.new_held.push((id, Held { base: None, last_sent: Some(tick) })),
            }
        }
        self.written = written;
        self.held.insert_sorted(&mut self.new_held);
        // The oldest tick's list, once it leaves the history, holds this one's (a sender
        // would otherwise allocate one a tick, and free one).
        // The history then holds at most HISTORY_TICKS ticks.
        let oldest = if self.history.len() as u64 >= HISTORY_TICKS { self.history.pop_front() } else { None };
        let mut ships = oldest.map(|h| h.ships).unwrap_or_default();
        ships.clear();
        ships.extend(kept.iter().map(|&(id, code, _)| (id, code)));
        self.history_ordered &= self.history.back().is_none_or(|h| h.tick < tick);
        self.history.push_back(Sent { tick, time_us, ships, acked: false });
        if !self.forgotten.is_empty() {
            let oldest = self.history.front().map_or(0, |h| h.tick);
            self.forgotten.retain(|_, &mut newest| newest >= oldest);
        }
        Some(w.finish())
    }

    /// The most bits ship `id` in state `code` adds to this client's snapshot of `tick`: its
    /// entry (a delta if it has a usable baseline and the delta is shorter, else whole) and
    /// an id gap of at most its id. What the budget counts: a delta's bits are counted, not
    /// written.
    pub fn cost_bits(&self, tick: u64, time_us: i64, id: u32, code: &SailCode, model: &Model) -> usize {
        self.cost_bits_shared(tick, time_us, id, code, model, &OwnPredictions)
    }

    /// [`Self::cost_bits`] with its prediction from `shared` (see [`Predictions`]).
    pub fn cost_bits_shared(
        &self,
        tick: u64,
        time_us: i64,
        id: u32,
        code: &SailCode,
        model: &Model,
        shared: &dyn Predictions,
    ) -> usize {
        self.plan_of(tick, time_us, id, code, self.held.get(id), model, shared).bits()
    }

    /// [`Self::cost_bits_shared`] of each of `ships`, pushed onto `out` in order (the bits
    /// of [`Self::plan_many`]'s plans).
    pub fn cost_bits_many<'c>(
        &self,
        tick: u64,
        time_us: i64,
        ships: impl IntoIterator<Item = (u32, &'c SailCode)>,
        model: &Model,
        shared: &dyn Predictions,
        out: &mut Vec<usize>,
    ) {
        self.plan_many(tick, time_us, ships, model, shared, |p| out.push(p.bits()));
    }

    /// Each of `ships` counted, with its entry kept as it was counted: `out` gets one
    /// [`Planned`] per ship, in order, whose [`Planned::bits`] is that ship's
    /// [`Self::cost_bits_shared`] and which [`Self::encode_planned`] writes without counting
    /// it again (a server counts nearly every ship in a client's view, and sends most of
    /// them). The baselines of up to [`COST_LOOKAHEAD`] ships are looked up before any of
    /// their costs is counted, so that the lookups, each likely a cache miss on a server
    /// (hundreds of clients' baselines do not stay in the cache from one tick to the next),
    /// overlap.
    pub fn plan_many<'c>(
        &self,
        tick: u64,
        time_us: i64,
        ships: impl IntoIterator<Item = (u32, &'c SailCode)>,
        model: &Model,
        shared: &dyn Predictions,
        mut out: impl FnMut(Planned),
    ) {
        let mut ships = ships.into_iter().peekable();
        // Ships in increasing id order are found by one walk through the table; one out of
        // order starts a search from its beginning.
        let (mut from, mut last) = (0, None);
        while ships.peek().is_some() {
            let mut held: [Option<(u32, &SailCode, Option<&Held>)>; COST_LOOKAHEAD] = [None; COST_LOOKAHEAD];
            for (slot, (id, code)) in held.iter_mut().zip(ships.by_ref()) {
                if last.is_none_or(|l| id < l) {
                    from = 0;
                }
                last = Some(id);
                let found = self.held.find_from(from, id);
                from = found.unwrap_or_else(|at| at);
                *slot = Some((id, code, found.ok().map(|at| self.held.value(at))));
            }
            for &(id, code, h) in held.iter().flatten() {
                out(self.plan_of(tick, time_us, id, code, h, model, shared));
            }
        }
    }

    #[allow(clippy::too_many_arguments)]
    fn plan_of(
        &self,
        tick: u64,
        time_us: i64,
        id: u32,
        code: &SailCode,
        held: Option<&Held>,
        model: &Model,
        shared: &dyn Predictions,
    ) -> Planned {
        let base = held.and_then(|h| h.baseline(tick));
        let full = full_body_bits(code);
        let body = body_of(base.as_ref(), id, tick, time_us, code, model, shared);
        let bits = match (body, base) {
            (Some(Body::Delta(chunk, _)), _) => chunk.len(),
            (Some(Body::Full), _) | (None, None) => full,
            // Longer than a chunk (a far position's long residuals): counted here, written
            // out by the encoder.
            (None, Some(b)) => {
                let p = shared.predict(id, b.tick, b.time_us, &b.code, time_us, model);
                delta_bits(tick, &b, code, &p).min(full)
            }
        };
        let bits = (gamma_bits(u64::from(id)) + bits) as u32;
        Planned { sender: self.serial, tick, time_us, base_tick: base.map(|b| b.tick), code: *code, id, bits, body }
    }

    /// Takes the client's ack: each ship in the acknowledged ticks gets that state as its
    /// baseline if it is newer than the one it has. A tick is taken once, however many acks
    /// name it.
    pub fn ack(&mut self, ack: Ack) {
        let ticks = std::iter::once(ack.newest)
            .chain((0..32).filter(|i| ack.mask & (1 << i) != 0).filter_map(|i| ack.newest.checked_sub(1 + i)));
        // In increasing tick order (each encode of a newer tick, as a server's are) and
        // consecutive (a snapshot every tick), the history holds tick `t` at `t - oldest`:
        // one read, where a bisection reads six entries, none of them likely in the cache.
        let ends = self.history.front().zip(self.history.back()).filter(|_| self.history_ordered);
        let consecutive = ends.filter(|(f, b)| b.tick - f.tick + 1 == self.history.len() as u64).map(|(f, _)| f.tick);
        for t in ticks {
            let found = match consecutive {
                Some(oldest) => t.checked_sub(oldest).map(|i| i as usize).filter(|&i| i < self.history.len()),
                // In order, by bisection; else (or on a miss) by a search through it all.
                None => self
                    .history
                    .binary_search_by_key(&t, |h| h.tick)
                    .ok()
                    .or_else(|| self.history.iter().position(|h| h.tick == t)),
            };
            let Some(sent) = found.and_then(|i| self.history.get_mut(i)) else {
                self.counts.acks_unknown += 1;
                continue;
            };
            if std::mem::replace(&mut sent.acked, true) {
                continue;
            }
            self.counts.acks += 1;
            // The tick's ships are in increasing id order: one walk through the table.
            let mut from = 0;
            for &(id, code) in &sent.ships {
                if !self.forgotten.is_empty() && self.forgotten.get(&id).is_some_and(|&newest| t <= newest) {
                    continue;
                }
                let base = Some(Base { tick: t, time_us: sent.time_us, code });
                match self.held.find_from(from, id) {
                    Ok(at) => {
                        from = at;
                        let held = self.held.value_mut(at);
                        if held.base.is_none_or(|b| b.tick < t) {
                            held.base = base;
                        }
                    }
                    // Sent, so held since, unless forgotten (skipped above): not reached
                    // through this API, but the ack's state would be held, as it always was.
                    Err(at) => {
                        from = at;
                        self.new_held.push((id, Held { base, last_sent: None }));
                    }
                }
            }
            self.held.insert_sorted(&mut self.new_held);
        }
    }

    /// Forgets a ship (out of the client's view, or gone): it is sent whole next time, and
    /// no ack of a tick sent before gives it a baseline again (the client drops what it had
    /// of the ship, so such a baseline would be one it no longer holds). Gives the newest
    /// tick sent (0 if none), for the client's [`Receiver::forget_through`].
    pub fn forget(&mut self, id: u32) -> u64 {
        self.held.remove(id);
        let newest = self.history.back().map(|h| h.tick);
        if let Some(newest) = newest {
            self.forgotten.insert(id, newest);
        }
        newest.unwrap_or(0)
    }
}

/// A ship's entry body against baseline `base`: its delta if it has a baseline and the delta
/// is no longer than the whole state, else the whole state; `None` for a delta longer than a
/// [`BitChunk`] holds (which the caller writes out, [`delta`], to compare).
#[allow(clippy::too_many_arguments)]
fn body_of(
    base: Option<&Base>,
    id: u32,
    tick: u64,
    time_us: i64,
    code: &SailCode,
    model: &Model,
    shared: &dyn Predictions,
) -> Option<Body> {
    let Some(b) = base else { return Some(Body::Full) };
    let mut chunk = BitChunk::new();
    let exact = delta(b, id, &mut chunk, tick, time_us, code, model, shared);
    if chunk.overflowed() {
        None
    } else if chunk.len() <= full_body_bits(code) {
        Some(Body::Delta(chunk, exact))
    } else {
        Some(Body::Full)
    }
}

/// Writes a ship's delta against its baseline `b` (mode bit included) into `w`; whether its
/// prediction was exact.
#[allow(clippy::too_many_arguments)]
fn delta(
    b: &Base,
    id: u32,
    w: &mut impl BitSink,
    tick: u64,
    time_us: i64,
    code: &SailCode,
    model: &Model,
    shared: &dyn Predictions,
) -> bool {
    w.bit(true);
    w.gamma(tick - b.tick - 1);
    let p = shared.predict(id, b.tick, b.time_us, &b.code, time_us, model);
    let orders = (code.helm, code.sail) != (p.helm, p.sail);
    w.bit(orders);
    if orders {
        w.bits(u64::from(code.helm as u8), 8);
        w.bits(u64::from(code.sail), 8);
    }
    let r = residual(code, &p);
    let exact = r == [0; 4];
    w.bit(!exact);
    if !exact {
        for v in r {
            w.signed(v);
        }
    }
    exact
}

/// A full state's entry without its id gap: the mode bit, the cell and offset of each axis,
/// heading, speed, helm and sail.
fn write_full(w: &mut BitWriter, code: &SailCode) {
    w.bit(false);
    for v in [code.x, code.y] {
        w.signed(v >> CELL_BITS);
        w.bits((v & ((1 << CELL_BITS) - 1)) as u64, CELL_BITS);
    }
    w.bits(u64::from(code.heading), 16);
    w.bits(u64::from(code.speed), 16);
    w.bits(u64::from(code.helm as u8), 8);
    w.bits(u64::from(code.sail), 8);
}

/// The bits [`write_full`] writes for `code`.
fn full_body_bits(code: &SailCode) -> usize {
    1 + [code.x, code.y].iter().map(|v| super::bits::signed_bits(v >> CELL_BITS) + CELL_BITS as usize).sum::<usize>()
        + 48
}

/// The bits [`delta`] writes for `code` against baseline `b` predicted to `p`.
fn delta_bits(tick: u64, b: &Base, code: &SailCode, p: &SailCode) -> usize {
    let orders = if (code.helm, code.sail) != (p.helm, p.sail) { 16 } else { 0 };
    let r = residual(code, p);
    let residuals = if r == [0; 4] { 0 } else { r.iter().map(|&v| super::bits::signed_bits(v)).sum() };
    1 + gamma_bits(tick - b.tick - 1) + 1 + orders + 1 + residuals
}

/// The differences of x, y, heading (the short way round) and speed.
fn residual(code: &SailCode, p: &SailCode) -> [i64; 4] {
    [
        code.x - p.x,
        code.y - p.y,
        i64::from(code.heading.wrapping_sub(p.heading) as i16),
        i64::from(code.speed) - i64::from(p.speed),
    ]
}

/// Where the states of `tick` and later begin in a ship's states (sorted by tick, as
/// [`Receiver::decode`] inserts them): `partition_point(|e| e.0 < tick)`, counted from the
/// newest end. A baseline is a few ticks old and a snapshot is usually the newest, so this
/// reads the last few states, where a bisection or a scan from the oldest reads through up
/// to [`HISTORY_TICKS`] states that are not in the cache (a swarm of hundreds of clients
/// holds hundreds of megabytes of them).
fn from_tick(c: &States, tick: u64) -> usize {
    c.len() - c.iter().rev().take_while(|e| e.0 >= tick).count()
}

/// A ship's decoded states, oldest first: (tick, time, code).
type States = VecDeque<(u64, i64, SailCode)>;

/// A ship's entry as its bits read, before its baseline is looked up.
#[derive(Debug, Clone, Copy)]
enum Entry {
    /// A whole state.
    Full(SailCode),
    /// A delta against the state of tick `at`: new orders, if sent, and the residual, if not
    /// zero.
    Delta { at: u64, orders: Option<(i8, u8)>, residual: Option<[i64; 4]> },
}

/// The client's side (see the module docs).
#[derive(Debug, Default, Clone, PartialEq)]
pub struct Receiver {
    /// Each ship's decoded states, oldest first: (tick, time, code). Ids are the server's
    /// (a client's map of its own server's ships), so the hash is [`IdMap`]'s.
    codes: IdMap<States>,
    /// Ticks decoded (the newest [`HISTORY_TICKS`]).
    decoded: VecDeque<u64>,
    /// The newest tick when every ship's old states were last dropped.
    swept: u64,
}

impl Receiver {
    /// A receiver holding nothing.
    pub fn new() -> Self {
        Self::default()
    }

    /// Decodes a packed snapshot of `tick` at world time `time_us`: every ship's state, in id
    /// order. On an error nothing changes.
    pub fn decode(
        &mut self,
        tick: u64,
        time_us: i64,
        bytes: &[u8],
        model: &Model,
    ) -> Result<Vec<(u32, SailCode)>, PackedError> {
        if self.decoded.contains(&tick) {
            return Err(PackedError::Duplicate(tick));
        }
        if self.decoded.back().is_some_and(|&n| tick.saturating_add(HISTORY_TICKS) < n) {
            return Err(PackedError::Stale(tick));
        }
        let mut r = BitReader::new(bytes);
        let n = r.gamma()?;
        if n > MAX_PACKED_SHIPS {
            return Err(PackedError::TooMany(n));
        }
        // First the bits, all of them: a delta's fields do not depend on its baseline. Then
        // the baselines, looked up COST_LOOKAHEAD ships at a time, so that their lookups, each
        // likely two cache misses in a swarm of hundreds of clients (a hash bucket, then the
        // ship's states), overlap instead of waiting one after the other. (A snapshot wrong
        // in two ways reports its bits' fault before its baselines'.)
        let max_q = (MAX_POSITION_M * POS_PER_M) as i64;
        // (Each entry takes at least three bits: no more room than the bytes can fill.)
        let mut raw: Vec<(u32, Entry)> = Vec::with_capacity((n as usize).min(r.remaining() / 3));
        let mut prev: Option<u32> = None;
        for _ in 0..n {
            let gap = r.gamma()?;
            let id = prev.map_or(gap, |p| u64::from(p) + 1 + gap);
            let id = u32::try_from(id).map_err(|_| PackedError::Id(id))?;
            prev = Some(id);
            let entry = if !r.bit()? {
                let mut xy = [0i64; 2];
                for v in &mut xy {
                    let cell = r.signed()?;
                    let off = r.bits(CELL_BITS)? as i64;
                    *v = cell.checked_mul(1 << CELL_BITS).and_then(|c| c.checked_add(off)).unwrap_or(i64::MAX);
                }
                if xy.iter().any(|v| v.abs() > max_q) {
                    return Err(PackedError::Position { id });
                }
                Entry::Full(SailCode {
                    x: xy[0],
                    y: xy[1],
                    heading: r.bits(16)? as u16,
                    speed: r.bits(16)? as u16,
                    helm: r.bits(8)? as u8 as i8,
                    sail: r.bits(8)? as u8,
                })
            } else {
                let age = r.gamma()?.saturating_add(1);
                let at = tick.checked_sub(age).ok_or(PackedError::NoBaseline { id, tick: 0 })?;
                let orders = if r.bit()? { Some((r.bits(8)? as u8 as i8, r.bits(8)? as u8)) } else { None };
                let residual = if r.bit()? { Some([r.signed()?, r.signed()?, r.signed()?, r.signed()?]) } else { None };
                Entry::Delta { at, orders, residual }
            };
            raw.push((id, entry));
        }
        if !r.only_padding_left() {
            return Err(PackedError::Trailing(r.remaining()));
        }
        let mut out = Vec::with_capacity(raw.len());
        // Per ship decoded, the tick of its baseline (none if sent whole).
        let mut bases: Vec<Option<u64>> = Vec::with_capacity(raw.len());
        for group in raw.chunks(COST_LOOKAHEAD) {
            let mut held: [Option<&States>; COST_LOOKAHEAD] = [None; COST_LOOKAHEAD];
            for (slot, (id, e)) in held.iter_mut().zip(group) {
                if matches!(e, Entry::Delta { .. }) {
                    *slot = self.codes.get(id);
                }
            }
            // Each one's newest and oldest states read, so that the loads of the states overlap
            // too: the newest for the baseline, the oldest for the commit below, which drops
            // old states from the front (often another cache line).
            std::hint::black_box(
                held.iter().flatten().flat_map(|c| c.front().into_iter().chain(c.back())).fold(0, |a, e| a ^ e.0),
            );
            for (&(id, e), held) in group.iter().zip(held) {
                let (at, orders, residual) = match e {
                    Entry::Full(code) => {
                        bases.push(None);
                        out.push((id, code));
                        continue;
                    }
                    Entry::Delta { at, orders, residual } => (at, orders, residual),
                };
                let Some((_, t_base, base)) = held.and_then(|c| c.get(from_tick(c, at))).filter(|e| e.0 == at).copied()
                else {
                    // Older than the oldest state kept of the ship: the states before a
                    // baseline go once it is used (a sender's baselines only move forward),
                    // so this snapshot was sent before one already decoded and comes late.
                    if held.and_then(VecDeque::front).is_some_and(|e| at < e.0) {
                        return Err(PackedError::Stale(tick));
                    }
                    return Err(PackedError::NoBaseline { id, tick: at });
                };
                bases.push(Some(at));
                let mut p = base.predict((time_us - t_base) as f64 * 1e-6, model);
                if let Some(o) = orders {
                    (p.helm, p.sail) = o;
                }
                if let Some(d) = residual {
                    p.x = p.x.checked_add(d[0]).unwrap_or(i64::MAX);
                    p.y = p.y.checked_add(d[1]).unwrap_or(i64::MAX);
                    p.heading = p.heading.wrapping_add(d[2] as u16);
                    p.speed = u16::try_from(i64::from(p.speed) + d[3]).map_err(|_| PackedError::Position { id })?;
                    if p.x.abs() > max_q || p.y.abs() > max_q {
                        return Err(PackedError::Position { id });
                    }
                }
                out.push((id, p));
            }
        }
        // Commit. A ship keeps its states of the last HISTORY_TICKS ticks and always its
        // newest, and none older than a baseline it was sent against: the sender's next
        // baselines of it are that one or newer. The ships decoded drop their old states at
        // once; every other ship's go once every HISTORY_TICKS ticks, so a decode touches the
        // ships it decodes, not every ship the client has seen (a ship out of view holds at
        // most HISTORY_TICKS + 1 states, and only its newest once two sweeps have passed).
        let newest = self.decoded.iter().copied().max().unwrap_or(0).max(tick);
        let old = |c: &VecDeque<(u64, i64, SailCode)>| c.len() > 1 && c[0].0 + HISTORY_TICKS < newest;
        for (&(id, code), &base) in out.iter().zip(&bases) {
            let c = self.codes.entry(id).or_default();
            c.insert(from_tick(c, tick), (tick, time_us, code));
            while old(c) || base.is_some_and(|at| c.len() > 1 && c[0].0.saturating_add(REORDER_TICKS) < at) {
                c.pop_front();
            }
        }
        if newest >= self.swept.saturating_add(HISTORY_TICKS) {
            self.swept = newest;
            for c in self.codes.values_mut() {
                while old(c) {
                    c.pop_front();
                }
            }
        }
        self.decoded.push_back(tick);
        self.decoded.make_contiguous().sort_unstable();
        while self.decoded.len() as u64 > HISTORY_TICKS {
            self.decoded.pop_front();
        }
        Ok(out)
    }

    /// The ack to send: the newest tick decoded and the 32 before it.
    pub fn ack(&self) -> Option<Ack> {
        let newest = *self.decoded.back()?;
        let mask = self
            .decoded
            .iter()
            .filter(|&&t| t < newest && newest - t <= 32)
            .fold(0u32, |m, &t| m | 1 << (newest - t - 1));
        Some(Ack { newest, mask })
    }

    /// Forgets a ship that left the world.
    pub fn forget(&mut self, id: u32) {
        self.codes.remove(&id);
    }

    /// Forgets ship `id`'s states of `tick` and older (the sender's [`Sender::forget`] gave
    /// `tick`: it uses none of them again); gives whether a newer state is still held, the
    /// ship back in the world since (its whole state can arrive before the removal, which
    /// comes on another path). With the newer state kept, the deltas the sender bases on it
    /// still decode.
    pub fn forget_through(&mut self, id: u32, tick: u64) -> bool {
        let Some(c) = self.codes.get_mut(&id) else { return false };
        while c.front().is_some_and(|e| e.0 <= tick) {
            c.pop_front();
        }
        if c.is_empty() {
            self.codes.remove(&id);
            return false;
        }
        true
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn model() -> Model {
        Model { params: SailParams::default(), wind: Wind { speed: 9.0, dir: 0.4 } }
    }

    struct Rng(u64);
    impl Rng {
        fn next(&mut self) -> u64 {
            self.0 ^= self.0 << 13;
            self.0 ^= self.0 >> 7;
            self.0 ^= self.0 << 17;
            self.0
        }
        fn unit(&mut self) -> f64 {
            (self.next() >> 11) as f64 / (1u64 << 53) as f64
        }
    }

    /// `n` ships sailing on the shared model at 10 Hz, some changing orders now and then.
    struct Fleet {
        ships: Vec<(u32, SailState, ShipInput)>,
        rng: Rng,
    }

    impl Fleet {
        fn new(n: u32) -> Fleet {
            let mut rng = Rng(0x2545_f491_4f6c_dd1d);
            let ships = (0..n)
                .map(|i| {
                    let s = SailState {
                        x: rng.unit() * 4_000.0 - 2_000.0,
                        y: rng.unit() * 4_000.0 - 2_000.0,
                        heading: rng.unit() * 6.0 - 3.0,
                        speed: rng.unit() * 6.0,
                    };
                    let input = ShipInput { helm: rng.unit() * 0.4 - 0.2, sail: rng.unit() };
                    (i * 3 + (i % 3), s, input) // increasing, with gaps
                })
                .collect();
            Fleet { ships, rng }
        }

        fn step(&mut self, m: &Model) -> Vec<(u32, SailCode)> {
            for (_, s, input) in &mut self.ships {
                if self.rng.unit() < 0.01 {
                    *input = ShipInput { helm: self.rng.unit() * 2.0 - 1.0, sail: self.rng.unit() };
                }
                // The server's ship sails on the orders as the code carries them.
                let q = SailCode::quantise(s, *input).unwrap().input();
                sailing::step(s, &m.params, q, m.wind.speed, m.wind.dir + PI, 0.1);
            }
            self.ships.iter().map(|(id, s, i)| (*id, SailCode::quantise(s, *i).unwrap())).collect()
        }
    }

    #[test]
    fn quantisation_is_within_half_a_step() {
        let s = SailState { x: -1_234.567_89, y: 98_765.432_1, heading: -3.0, speed: 7.77 };
        let c = SailCode::quantise(&s, ShipInput { helm: -0.33, sail: 0.5 }).unwrap();
        let back = c.state();
        assert!((back.x - s.x).abs() <= 0.5 / POS_PER_M && (back.y - s.y).abs() <= 0.5 / POS_PER_M);
        assert!((back.heading - s.heading).abs() <= 0.5 * TAU / HEADING_STEPS + 1e-12);
        assert!((back.speed - s.speed).abs() <= 0.5 / SPEED_PER_MPS);
        assert!((c.input().helm + 0.33).abs() <= 0.5 / 127.0);
        for bad in [f64::NAN, f64::INFINITY, 2e8] {
            assert!(SailCode::quantise(&SailState { x: bad, ..s }, ShipInput::default()).is_none());
        }
        assert!(SailCode::quantise(&SailState { speed: -1.0, ..s }, ShipInput::default()).is_none());
    }

    /// Through loss of snapshots and of acks, every snapshot that arrives decodes to exactly
    /// what was sent, and a ship that holds its orders is mostly sent in a few bits.
    #[test]
    fn deltas_decode_exactly_through_loss() {
        let m = model();
        let mut fleet = Fleet::new(300);
        let (mut tx, mut rx) = (Sender::new(), Receiver::new());
        let mut rng = Rng(77);
        let mut acks: VecDeque<(u64, Ack)> = VecDeque::new();
        let (mut bytes, mut updates, mut decoded, mut full_early) = (0usize, 0usize, 0, 0);
        for tick in 1..=200u64 {
            let ships = fleet.step(&m);
            let t_us = tick as i64 * 100_000;
            let packet = tx.encode(tick, t_us, &ships, &m);
            if tick > 50 {
                (bytes, updates) = (bytes + packet.len(), updates + ships.len());
            }
            if tick == 20 {
                full_early = tx.counts.full;
            }
            if rng.unit() < 0.2 {
                continue; // lost
            }
            let got = rx.decode(tick, t_us, &packet, &m).unwrap_or_else(|e| panic!("tick {tick}: {e}"));
            assert!(got == ships, "tick {tick}: decoded something else");
            decoded += 1;
            if rng.unit() < 0.8 {
                acks.push_back((tick + 2, rx.ack().unwrap())); // arrives two ticks later
            }
            while acks.front().is_some_and(|a| a.0 <= tick) {
                tx.ack(acks.pop_front().unwrap().1);
            }
        }
        assert!(decoded > 140);
        let per_ship = bytes as f64 / updates as f64;
        // The server's state is not on the grid, so a prediction from the quantised baseline
        // is often a step off: still a couple of bytes a ship.
        assert!(per_ship < 2.5, "{per_ship:.2} bytes a ship update; counts {:?}", tx.counts);
        assert_eq!(tx.counts.full, full_early, "whole states after the start: {:?}", tx.counts);
    }

    /// A plan is what the encoder would write: over a fleet with loss and acks, every ship's
    /// `Planned::bits` is `cost_bits`, and the encoding from the plans is byte for byte the
    /// encoding afresh (by a twin sender fed the same ticks and acks). A plan is used: a
    /// plan whose body is changed changes the bytes. And it is used only where it is still
    /// true: the twin's plans (another sender), plans from before an ack that moved the
    /// baselines, and plans of another tick are not used, however their bodies read.
    #[test]
    fn plans_are_written_as_counted_and_only_by_their_own_sender() {
        let m = model();
        let mut fleet = Fleet::new(120);
        let (mut tx, mut twin, mut rx) = (Sender::new(), Sender::new(), Receiver::new());
        let mut rng = Rng(5);
        let mut pending: Option<Ack> = None;
        let mut used = 0;
        for tick in 1..=60u64 {
            let ships = fleet.step(&m);
            let t_us = tick as i64 * 100_000;
            let mut plans = Vec::new();
            tx.plan_many(tick, t_us, ships.iter().map(|(id, c)| (*id, c)), &m, &OwnPredictions, |p| plans.push(p));
            for (p, (id, c)) in plans.iter().zip(&ships) {
                assert_eq!((p.id(), p.bits()), (*id, tx.cost_bits(tick, t_us, *id, c, &m)), "tick {tick}");
            }
            // In any order, the same plans: the baselines of ships in increasing id order are
            // found by one walk through the sender's table, others by a search.
            let mut order: Vec<usize> = (0..ships.len()).collect();
            for i in (1..order.len()).rev() {
                order.swap(i, (rng.unit() * (i + 1) as f64) as usize % (i + 1));
            }
            let mut shuffled = Vec::new();
            let in_order = order.iter().map(|&i| (ships[i].0, &ships[i].1));
            tx.plan_many(tick, t_us, in_order, &m, &OwnPredictions, |p| shuffled.push(p));
            assert_eq!(shuffled.len(), plans.len());
            for (&i, p) in order.iter().zip(&shuffled) {
                assert_eq!(*p, plans[i], "tick {tick}: ship {} planned out of order", ships[i].0);
            }
            // Every plan's delta made to read as a whole state: had the encoder used any
            // of them, its bytes would differ.
            let tampered: Vec<Planned> = plans
                .iter()
                .map(|p| Planned { body: p.body.map(|b| if let Body::Delta(..) = b { Body::Full } else { b }), ..*p })
                .collect();
            let deltas = plans.iter().filter(|p| matches!(p.body, Some(Body::Delta(..)))).count();
            if tick % 7 == 3 {
                // An ack between counting and encoding moves baselines: the plans that named
                // the old ones are not used (a delta against the old baseline would differ).
                let ack = pending.take().expect("an ack to take");
                tx.ack(ack);
                twin.ack(ack);
            }
            let counted =
                |c: SenderCounts, was: SenderCounts| (c.full - was.full, c.delta - was.delta, c.exact - was.exact);
            let (tx_was, twin_was) = (tx.counts, twin.counts);
            // Another sender's plans are not used, tampered or not.
            let twin_bytes = twin.encode_planned(tick, t_us, tampered.iter(), &m, &OwnPredictions);
            let bytes = match tick % 7 {
                // Plans of another tick are not used.
                5 => {
                    let late: Vec<Planned> = tampered.iter().map(|p| Planned { tick: tick + 1, ..*p }).collect();
                    tx.encode_planned(tick, t_us, late.iter(), &m, &OwnPredictions)
                }
                // Its own plans of this tick are used (the tampered entries are whole
                // states: another valid encoding of the same ships).
                6 => {
                    let bytes = tx.encode_planned(tick, t_us, tampered.iter(), &m, &OwnPredictions);
                    assert!(deltas == 0 || bytes != twin_bytes, "tick {tick}: the plans were not used");
                    used += usize::from(deltas > 0);
                    twin_bytes.clone()
                }
                _ => tx.encode_planned(tick, t_us, plans.iter(), &m, &OwnPredictions),
            };
            assert_eq!(bytes, twin_bytes, "tick {tick}: the plans wrote other bytes");
            if tick % 7 != 6 {
                // What was sent is counted alike, from plans or afresh.
                let (a, b) = (counted(tx.counts, tx_was), counted(twin.counts, twin_was));
                assert_eq!(a, b, "tick {tick}: whole, delta and exact counts");
                assert!(tick < 3 || a.1 > 0 && a.2 > 0, "tick {tick}: no deltas or no exact ones: {a:?}");
            }
            let got = rx.decode(tick, t_us, &twin_bytes, &m).unwrap_or_else(|e| panic!("tick {tick}: {e}"));
            assert!(got == ships, "tick {tick}: decoded something else");
            let ack = rx.ack().unwrap();
            if tick % 7 == 2 {
                pending = Some(ack); // taken between the next tick's counting and encoding
            } else if rng.unit() < 0.8 {
                tx.ack(ack);
                twin.ack(ack);
            }
        }
        assert!(used >= 7, "own plans tried in only {used} ticks");
    }

    /// An ack finds its tick in the history however the ticks were encoded: in order (by
    /// bisection) or not (by a search through it all).
    #[test]
    fn an_ack_finds_its_tick_out_of_order_too() {
        let m = model();
        let code = SailCode { x: 1_000, y: -2_000, heading: 7, speed: 300, helm: 0, sail: 128 };
        for order in [[10u64, 11, 12], [10, 12, 11], [12, 11, 10]] {
            let mut tx = Sender::new();
            for t in order {
                tx.encode(t, t as i64 * 100_000, &[(4, code)], &m);
            }
            let full = tx.cost_bits(13, 1_300_000, 4, &code, &m);
            for t in order {
                tx.ack(Ack { newest: t, mask: 0 });
            }
            assert_eq!(tx.counts.acks, 3, "{order:?}: {:?}", tx.counts);
            let delta = tx.cost_bits(13, 1_300_000, 4, &code, &m);
            assert!(delta < full, "{order:?}: {delta} bits against {full} with no baseline");
        }
    }

    /// `encode_within` writes what `encode_shared` writes whenever the ships' costs (each as
    /// `cost_bits_shared` counts it, capped) fit the budget, exactly at it too, and below it
    /// writes nothing and changes nothing: two senders fed alike, one through each, send
    /// the same bytes tick after tick, with acks and ships sent whole, by delta and by
    /// overlong delta.
    #[test]
    fn encoding_within_a_budget_is_encoding_or_nothing() {
        let m = model();
        let mut fleet = Fleet::new(60);
        let (mut a, mut b) = (Sender::new(), Sender::new());
        let mut rx = Receiver::new();
        let (mut refused, mut fitted) = (0, 0);
        for tick in 1..=40u64 {
            let t_us = tick as i64 * 100_000;
            let mut ships = fleet.step(&m);
            if tick % 7 == 0 {
                ships[5].1.x += 900_000; // far off its prediction: a long delta
            }
            let full = full_bits_max(ships.iter().map(|s| s.0).max().unwrap(), 20_000.0);
            let costs: usize = ships.iter().map(|(id, c)| a.cost_bits(tick, t_us, *id, c, &m).min(full)).sum();
            // Under the sum, at it, or well over it, in turn.
            let bits = [costs - 1, costs, costs + 500][(tick % 3) as usize];
            let within = a.encode_within(tick, t_us, ships.iter().copied(), bits, full, &m, &OwnPredictions);
            if bits < costs {
                assert_eq!(within, None, "tick {tick}: {bits} bits for {costs}");
                refused += 1;
                // Nothing changed: the same bytes as the other sender's next.
                continue;
            }
            let bytes = b.encode(tick, t_us, &ships, &m);
            assert_eq!(within.as_ref(), Some(&bytes), "tick {tick}");
            assert_eq!(a.counts, b.counts, "tick {tick}");
            fitted += 1;
            rx.decode(tick, t_us, &bytes, &m).unwrap();
            if let Some(ack) = rx.ack().filter(|_| tick % 2 == 0) {
                a.ack(ack);
                b.ack(ack);
            }
        }
        assert!(refused >= 10 && fitted >= 20, "{refused} refused, {fitted} fitted");
        assert!(a.counts.delta > 100 && a.counts.full >= 60 && a.counts.exact > 0, "{:?}", a.counts);
    }

    /// The receiver's limits, each at its edge: a snapshot exactly [`HISTORY_TICKS`] behind
    /// the newest decodes and one more is stale; a count of [`MAX_PACKED_SHIPS`] passes the
    /// count's check (its bits then run out) and one more does not; a position exactly at
    /// the coded range's end decodes, whole or as a delta, and one step past it, on either
    /// axis alone, does not.
    #[test]
    fn the_receivers_limits_hold_at_their_edges() {
        let m = model();
        let code = SailCode { x: 1_000, y: -2_000, heading: 7, speed: 300, helm: 0, sail: 128 };
        let whole = |tick: u64| Sender::new().encode(tick, tick as i64 * 100_000, &[(4, code)], &m);
        let mut rx = Receiver::new();
        rx.decode(100, 10_000_000, &whole(100), &m).unwrap();
        assert_eq!(rx.decode(35, 3_500_000, &whole(35), &m), Err(PackedError::Stale(35)));
        assert!(rx.decode(36, 3_600_000, &whole(36), &m).is_ok(), "64 ticks behind is within the history");

        let count = |n: u64| {
            let mut w = BitWriter::new();
            w.gamma(n);
            Receiver::new().decode(1, 100_000, &w.finish(), &m)
        };
        assert!(matches!(count(MAX_PACKED_SHIPS), Err(PackedError::Bits(_))), "{:?}", count(MAX_PACKED_SHIPS));
        assert_eq!(count(MAX_PACKED_SHIPS + 1), Err(PackedError::TooMany(MAX_PACKED_SHIPS + 1)));

        let max_q = (MAX_POSITION_M * POS_PER_M) as i64;
        let full = |x: i64, y: i64| {
            let mut w = BitWriter::new();
            w.gamma(1);
            w.gamma(4);
            write_full(&mut w, &SailCode { x, y, ..code });
            w.finish()
        };
        for (x, y, ok) in [(max_q, -max_q, true), (max_q + 1, 0, false), (0, -max_q - 1, false)] {
            let got = Receiver::new().decode(1, 100_000, &full(x, y), &m);
            assert_eq!(got.is_ok(), ok, "whole state at ({x}, {y}): {got:?}");
            if !ok {
                assert_eq!(got, Err(PackedError::Position { id: 4 }));
            }
        }
        // A delta against a state near the end, its residual taking it to the end or past.
        let near = SailCode { x: max_q - 40, y: -(max_q - 40), ..code };
        let p = near.predict(0.1, &m);
        let delta = |x: i64, y: i64| {
            let mut w = BitWriter::new();
            w.gamma(1);
            w.gamma(4);
            let base = Base { tick: 1, time_us: 100_000, code: near };
            delta(&base, 4, &mut w, 2, 200_000, &SailCode { x, y, ..p }, &m, &OwnPredictions);
            w.finish()
        };
        for (x, y, ok) in [(max_q, -max_q, true), (max_q + 1, p.y, false), (p.x, -max_q - 1, false)] {
            let mut rx = Receiver::new();
            rx.decode(1, 100_000, &full(near.x, near.y), &m).unwrap();
            let got = rx.decode(2, 200_000, &delta(x, y), &m);
            assert_eq!(
                got.map(|v| v[0].1.x),
                if ok { Ok(x) } else { Err(PackedError::Position { id: 4 }) },
                "delta to ({x}, {y})"
            );
        }
    }

    /// An ack takes each tick it names that the history holds once, and counts every other
    /// it names as unknown: with a snapshot every tick (each found at its offset from the
    /// oldest), every third tick (found by bisection), and after an encode out of order (by
    /// a search), against a model of the history kept apart from the sender.
    #[test]
    fn an_ack_takes_each_tick_of_the_history_once_and_no_other() {
        let m = model();
        let code = SailCode { x: 1_000, y: -2_000, heading: 7, speed: 300, helm: 0, sail: 128 };
        let mut x = 0x9e37_79b9_7f4a_7c15u64;
        for (gap, disorder) in [(1u64, false), (3, false), (1, true)] {
            let mut tx = Sender::new();
            let mut sent: Vec<u64> = (1..=200).filter(|t| t % gap == 0).collect();
            if disorder {
                sent.swap(10, 11);
            }
            for &t in &sent {
                tx.encode(t, t as i64 * 100_000, &[(4, code)], &m);
            }
            let held: Vec<u64> = sent[sent.len() - HISTORY_TICKS as usize..].to_vec();
            let (mut taken, mut unknown) = (std::collections::BTreeSet::new(), 0u64);
            for newest in (100..=215).step_by(3) {
                x ^= x << 13;
                x ^= x >> 7;
                x ^= x << 17;
                let mask = x as u32;
                tx.ack(Ack { newest, mask });
                let named = std::iter::once(newest)
                    .chain((0..32).filter(|i| mask & (1 << i) != 0).filter_map(|i| newest.checked_sub(1 + i)));
                for t in named {
                    if held.contains(&t) {
                        taken.insert(t);
                    } else {
                        unknown += 1;
                    }
                }
                assert_eq!(
                    (tx.counts.acks, tx.counts.acks_unknown),
                    (taken.len() as u64, unknown),
                    "gap {gap}, disorder {disorder}, ack of {newest}"
                );
                // The baseline is the newest tick taken, at that tick's time.
                let base = tx.held.get(4).and_then(|h| h.base).map(|b| (b.tick, b.time_us));
                assert_eq!(base, taken.last().map(|&t| (t, t as i64 * 100_000)), "gap {gap}, ack of {newest}");
            }
            assert!(taken.len() > 40, "gap {gap}: {} ticks taken", taken.len());
        }
    }

    /// What the budget counts bounds what the encoder writes: every tick, the bytes are at
    /// most the ship count's code, the sum of `cost_bits` and a byte's padding, and no ship
    /// costs more than `full_bits_max` of the tick's ids and coordinates.
    #[test]
    fn cost_bits_bound_the_snapshot_and_the_full_state_bounds_every_cost() {
        let m = model();
        let mut fleet = Fleet::new(200);
        let (mut tx, mut rx) = (Sender::new(), Receiver::new());
        for tick in 1..=60u64 {
            let ships = fleet.step(&m);
            let t_us = tick as i64 * 100_000;
            let max_id = ships.iter().map(|s| s.0).max().unwrap();
            let max_abs = fleet.ships.iter().map(|s| s.1.x.abs().max(s.1.y.abs())).fold(0.0, f64::max);
            let full = full_bits_max(max_id, max_abs);
            let costs: Vec<usize> = ships.iter().map(|(id, c)| tx.cost_bits(tick, t_us, *id, c, &m)).collect();
            // Counted many at a time (120 ships: several lookahead batches), the same.
            let mut many = Vec::new();
            tx.cost_bits_many(tick, t_us, ships.iter().map(|(id, c)| (*id, c)), &m, &OwnPredictions, &mut many);
            assert_eq!(many, costs, "tick {tick}");
            assert!(costs.iter().all(|&c| c <= full), "tick {tick}: a cost over {full} bits: {costs:?}");
            let bound = gamma_bits(ships.len() as u64) + costs.iter().sum::<usize>() + 7;
            let packet = tx.encode(tick, t_us, &ships, &m);
            assert!(packet.len() * 8 <= bound, "tick {tick}: {} bits, bound {bound}", packet.len() * 8);
            rx.decode(tick, t_us, &packet, &m).unwrap();
            tx.ack(rx.ack().unwrap());
        }
        assert!(tx.counts.delta > 10_000, "{:?}", tx.counts);
    }

    /// Every entry costs exactly what the encoder writes (a delta's bits are counted, not
    /// written): a snapshot is exactly the ship count's code, each cost less its id's code
    /// plus its id gap's, padded to a byte. Encoding in another wind than the costs were
    /// counted in still decodes exactly.
    #[test]
    fn costs_are_exact_and_encoding_in_another_wind_still_decodes() {
        let m = model();
        let gusty = Model { wind: Wind { speed: m.wind.speed + 3.0, dir: m.wind.dir + 0.4 }, ..m };
        let mut fleet = Fleet::new(120);
        let (mut tx, mut rx) = (Sender::new(), Receiver::new());
        for tick in 1..=40u64 {
            let ships = fleet.step(&m);
            let t_us = tick as i64 * 100_000;
            let costs: Vec<usize> = ships.iter().map(|(id, c)| tx.cost_bits(tick, t_us, *id, c, &m)).collect();
            // Counted many at a time (120 ships: several lookahead batches), the same.
            let mut many = Vec::new();
            tx.cost_bits_many(tick, t_us, ships.iter().map(|(id, c)| (*id, c)), &m, &OwnPredictions, &mut many);
            assert_eq!(many, costs, "tick {tick}");
            // Every fifth tick is encoded in another wind than its costs were counted in.
            let enc = if tick % 5 == 0 { gusty } else { m };
            let before = tx.counts;
            let packet = tx.encode(tick, t_us, &ships, &enc);
            let got = rx.decode(tick, t_us, &packet, &enc).unwrap_or_else(|e| panic!("tick {tick}: {e}"));
            assert!(got == ships, "tick {tick}: decoded something else");
            if tick % 5 != 0 {
                let mut bits = gamma_bits(ships.len() as u64);
                let mut prev: Option<u32> = None;
                for ((id, _), cost) in ships.iter().zip(&costs) {
                    let gap = prev.map_or(u64::from(*id), |p| u64::from(id - p - 1));
                    bits += cost - gamma_bits(u64::from(*id)) + gamma_bits(gap);
                    prev = Some(*id);
                }
                assert_eq!(packet.len(), bits.div_ceil(8), "tick {tick}: {:?}", tx.counts);
            }
            if tick > 3 {
                assert!(tx.counts.delta > before.delta, "tick {tick}: no deltas to check");
            }
            tx.ack(rx.ack().unwrap());
        }
    }

    /// What a sender may still name, a receiver still holds: a baseline exactly
    /// `HISTORY_TICKS` old (every ack since lost), and a ship's only state however old, when
    /// the ship was not sent since (a sender uses its last state sent as the baseline).
    #[test]
    fn the_oldest_baselines_a_sender_names_still_decode() {
        let m = model();
        let mut fleet = Fleet::new(3);
        let quiet = fleet.ships[1].0;
        let (mut tx, mut rx) = (Sender::new(), Receiver::new());
        let send = |tx: &mut Sender, rx: &mut Receiver, tick: u64, ships: &[(u32, SailCode)]| {
            let packet = tx.encode(tick, tick as i64 * 100_000, ships, &m);
            let got = rx.decode(tick, tick as i64 * 100_000, &packet, &m);
            assert_eq!(got.as_deref(), Ok(ships), "tick {tick}");
        };
        send(&mut tx, &mut rx, 1, &fleet.step(&m));
        tx.ack(rx.ack().unwrap());
        // Acks of ticks 2 to 64 lost: at tick 65 the baseline is 64 ticks old.
        let mut last = Vec::new();
        for tick in 2..=HISTORY_TICKS + 1 {
            last = fleet.step(&m);
            send(&mut tx, &mut rx, tick, &last);
        }
        assert_eq!((tx.counts.full, tx.counts.delta), (3, 3 * HISTORY_TICKS), "every later ship against tick 1");
        // A fresh client: one ship sent once, whole, then not for 150 ticks (two sweeps and
        // more), then in the state that one predicts, against it.
        let (mut tx, mut rx) = (Sender::new(), Receiver::new());
        let t0 = 1;
        send(&mut tx, &mut rx, t0, &last);
        tx.ack(rx.ack().unwrap());
        let at = last.iter().find(|s| s.0 == quiet).unwrap().1;
        for tick in t0 + 1..t0 + 151 {
            let ships: Vec<_> = fleet.step(&m).into_iter().filter(|s| s.0 != quiet).collect();
            send(&mut tx, &mut rx, tick, &ships);
            tx.ack(rx.ack().unwrap());
        }
        let full = tx.counts.full;
        let tick = t0 + 151;
        let mut ships = fleet.step(&m);
        ships.iter_mut().filter(|s| s.0 == quiet).for_each(|s| s.1 = at.predict(151.0 * 0.1, &m));
        send(&mut tx, &mut rx, tick, &ships);
        assert_eq!(tx.counts.full, full, "the quiet ship went whole");
    }

    /// An encoder skips a ship listed out of id order (its entries must rise), counts the
    /// deltas whose prediction was exact, and keeps `HISTORY_TICKS` ticks of what it sent, no
    /// more; its receiver keeps as many ticks decoded.
    #[test]
    fn the_encoder_skips_ids_out_of_order_counts_exact_deltas_and_bounds_its_history() {
        let m = model();
        let mut fleet = Fleet::new(4);
        let (mut tx, mut rx) = (Sender::new(), Receiver::new());
        let ships = fleet.step(&m);
        let (a, b, c, d) = (ships[0], ships[1], ships[2], ships[3]);
        let packet = tx.encode(1, 100_000, &[b, a, b, c, d], &m);
        assert_eq!(rx.decode(1, 100_000, &packet, &m).unwrap(), vec![b, c, d]);
        for tick in 2..=200u64 {
            tx.ack(rx.ack().unwrap());
            let ships = fleet.step(&m);
            let packet = tx.encode(tick, tick as i64 * 100_000, &ships, &m);
            rx.decode(tick, tick as i64 * 100_000, &packet, &m).unwrap();
        }
        let n = tx.counts;
        assert!(n.exact > 100 && n.exact <= n.delta, "{n:?}");
        assert_eq!(tx.history.len() as u64, HISTORY_TICKS);
        assert_eq!(rx.decoded.len() as u64, HISTORY_TICKS, "the receiver's ticks decoded");
    }

    /// A whole ship's entry is exactly `full_body_bits` and its id's code, `cost_bits` is
    /// exactly that for a ship without a baseline, and `full_bits_max` is reached by the
    /// worst ship it bounds (the largest id, the most negative coordinates) and by no more:
    /// 124 bits for ids to 4,096 within 10 km (ARCHITECTURE.md's figure).
    #[test]
    fn whole_states_cost_exactly_what_they_take_and_the_bound_is_tight() {
        let m = model();
        let tx = Sender::new();
        for (id, max_abs) in [(0u32, 0.0), (4_096, 10_000.0), (511, 2_048.0), (u32::MAX, MAX_POSITION_M), (77, 1.0)] {
            let full = full_bits_max(id, max_abs);
            for (x, y) in [(-max_abs, -max_abs), (max_abs, max_abs), (0.0, -max_abs), (0.3 * max_abs, 0.0)] {
                let c =
                    SailCode::quantise(&SailState { x, y, heading: 3.0, speed: 7.5 }, ShipInput::default()).unwrap();
                let mut w = BitWriter::new();
                write_full(&mut w, &c);
                assert_eq!(w.bit_len(), full_body_bits(&c), "id {id} at ({x}, {y})");
                let cost = tx.cost_bits(1, 100_000, id, &c, &m);
                assert_eq!(cost, gamma_bits(u64::from(id)) + w.bit_len(), "id {id} at ({x}, {y})");
                assert!(cost <= full, "id {id} at ({x}, {y}): {cost} bits, bound {full}");
                if x == -max_abs && y == -max_abs {
                    assert_eq!(cost, full, "the bound is not reached by its worst ship: id {id}, {max_abs} m");
                }
            }
        }
        assert_eq!(full_bits_max(4_096, 10_000.0), 124);
        assert_eq!(full_bits_max(511, 2_048.0), 110);
    }

    /// Ships sent one tick in four (as interest management sends them), only every fourth
    /// tick's ack arriving and some snapshots lost: a ship's baseline can only come from an
    /// ack's mask (up to three ticks back), and never from a tick that was lost. Every
    /// snapshot that arrives decodes, no ship is sent whole after the start, and a forged ack
    /// is counted and changes nothing.
    #[test]
    fn baselines_come_from_the_acks_mask() {
        let m = model();
        let mut fleet = Fleet::new(80);
        let (mut tx, mut rx) = (Sender::new(), Receiver::new());
        let mut full_after_start = 0;
        for tick in 1..=120u64 {
            let all = fleet.step(&m);
            // Ships of id class g (id mod 4) on ticks of class g.
            let ships: Vec<(u32, SailCode)> = all.into_iter().filter(|s| u64::from(s.0 % 4) == tick % 4).collect();
            let t_us = tick as i64 * 100_000;
            let before = tx.counts.full;
            let packet = tx.encode(tick, t_us, &ships, &m);
            if tick > 8 {
                full_after_start += tx.counts.full - before;
            }
            if tick % 12 == 7 {
                continue; // lost: its states must never become baselines
            }
            let got = rx.decode(tick, t_us, &packet, &m).unwrap_or_else(|e| panic!("tick {tick}: {e}"));
            assert!(got == ships, "tick {tick}: decoded something else");
            if tick % 4 == 0 {
                tx.ack(rx.ack().unwrap());
            }
        }
        assert_eq!(full_after_start, 0, "ships sent whole after the start: {:?}", tx.counts);
        assert!(tx.counts.delta >= 1_800, "{:?}", tx.counts);
        assert_eq!(tx.counts.acks, 120 - 10, "each decoded tick taken once: {:?}", tx.counts);
        assert_eq!(tx.counts.acks_unknown, 0, "{:?}", tx.counts);
        let before = tx.counts;
        tx.ack(Ack { newest: 1_000_000, mask: 0 });
        assert_eq!(tx.counts.acks_unknown, 1, "a forged ack is counted: {:?}", tx.counts);
        assert_eq!(tx.counts.acks, before.acks);
    }

    /// A ship whose state is far from its prediction (it jumped 100 km and turned about: a
    /// grid's handover, a fuzzed record) is sent whole: its delta would be longer, and no
    /// entry may pass the bound the budget counts with.
    #[test]
    fn a_delta_longer_than_the_whole_state_is_sent_whole() {
        let m = model();
        let (mut tx, mut rx) = (Sender::new(), Receiver::new());
        let s = SailState { x: 10.0, y: 20.0, heading: 0.5, speed: 3.0 };
        let c = SailCode::quantise(&s, ShipInput { helm: 0.0, sail: 1.0 }).unwrap();
        let p = tx.encode(1, 100_000, &[(9, c)], &m);
        rx.decode(1, 100_000, &p, &m).unwrap();
        tx.ack(rx.ack().unwrap());
        let far = SailState { x: 100_010.0, y: -99_980.0, heading: -2.6, speed: 12.0 };
        let jumped = SailCode::quantise(&far, ShipInput { helm: -1.0, sail: 0.2 }).unwrap();
        let p = tx.encode(2, 200_000, &[(9, jumped)], &m);
        assert_eq!(tx.counts.full, 2, "{:?}", tx.counts);
        assert!(p.len() * 8 <= gamma_bits(1) + full_bits_max(9, 100_010.0) + 7, "{} bytes", p.len());
        assert_eq!(rx.decode(2, 200_000, &p, &m).unwrap(), vec![(9, jumped)]);
    }

    /// Appending one writer to another is writing its bits after.
    #[test]
    fn an_appended_writer_reads_back_in_order() {
        let (mut a, mut b) = (BitWriter::new(), BitWriter::new());
        a.bits(0b101, 3);
        b.gamma(1_000);
        b.bits(0x3ffff, 18);
        b.signed(-77);
        a.append(&b);
        a.bit(true);
        let bytes = a.finish();
        let mut r = BitReader::new(&bytes);
        assert_eq!(r.bits(3).unwrap(), 0b101);
        assert_eq!(r.gamma().unwrap(), 1_000);
        assert_eq!(r.bits(18).unwrap(), 0x3ffff);
        assert_eq!(r.signed().unwrap(), -77);
        assert!(r.bit().unwrap());
        assert!(r.only_padding_left());
        b.clear();
        assert_eq!(b.bit_len(), 0);
    }

    /// Snapshots delivered out of order (most held back up to three ticks, one in ten by
    /// twelve) and duplicated: whatever decodes is exactly what was sent, a duplicate is
    /// refused, every snapshot that arrives in order decodes, every one overtaken by at most
    /// three ticks of newer ones decodes too, and one that arrives later than the baselines
    /// the receiver keeps is `Stale` (no news), never a fault (a client refuses a server on
    /// a fault).
    #[test]
    fn reordered_and_duplicated_snapshots_decode_exactly_or_not_at_all() {
        let m = model();
        let mut fleet = Fleet::new(120);
        let (mut tx, mut rx) = (Sender::new(), Receiver::new());
        let mut rng = Rng(31);
        // (arrives at tick, tick, time, packet, what was sent)
        type InFlight = (u64, u64, i64, Vec<u8>, Vec<(u32, SailCode)>);
        let mut in_flight: Vec<InFlight> = Vec::new();
        let (mut late, mut late_ok, mut stale, mut newest) = (0, 0, 0, 0u64);
        for tick in 1..=300u64 {
            let ships = fleet.step(&m);
            let t_us = tick as i64 * 100_000;
            let packet = tx.encode(tick, t_us, &ships, &m);
            let arrives = tick + if tick % 10 == 5 { 12 } else { rng.next() % 4 };
            in_flight.push((arrives, tick, t_us, packet, ships));
            let (now, later): (Vec<_>, Vec<_>) = in_flight.drain(..).partition(|p| p.0 <= tick);
            in_flight = later;
            for (_, k, t, packet, sent) in now {
                let in_order = k > newest;
                let overtaken_by = newest.saturating_sub(k);
                let before = rx.clone();
                match rx.decode(k, t, &packet, &m) {
                    Ok(got) => {
                        assert!(got == sent, "tick {k}: decoded something else");
                        late_ok += usize::from(!in_order);
                        assert_eq!(rx.decode(k, t, &packet, &m), Err(PackedError::Duplicate(k)));
                    }
                    Err(e) => {
                        assert!(!in_order, "tick {k} arrived in order and failed: {e}");
                        assert!(overtaken_by > 3, "tick {k} overtaken by {overtaken_by} ticks failed: {e}");
                        assert_eq!(e, PackedError::Stale(k), "tick {k} overtaken by {overtaken_by} ticks");
                        assert!(rx == before, "tick {k}: a refused snapshot changed the receiver");
                        stale += 1;
                    }
                }
                late += usize::from(!in_order);
                newest = newest.max(k);
                if let Some(a) = rx.ack() {
                    tx.ack(a);
                }
            }
        }
        assert!(late > 50 && late_ok > 25 && stale >= 20, "{late} late, {late_ok} of them decoded, {stale} stale");
    }

    /// A ship the server forgets (it left the world; the client forgets it on the event)
    /// gets no baseline from an ack of a tick sent before, however late that ack comes: it is
    /// sent whole next, and its acks after that give it baselines again. The forgotten
    /// entries go once their ticks leave the history.
    #[test]
    fn an_ack_from_before_a_forget_gives_no_baseline() {
        let m = model();
        let mut fleet = Fleet::new(3);
        let (mut tx, mut rx) = (Sender::new(), Receiver::new());
        let id = fleet.ships[1].0;
        let mut tick = 0u64;
        let mut send = |tx: &mut Sender, rx: &mut Receiver| {
            tick += 1;
            let ships = fleet.step(&m);
            let packet = tx.encode(tick, tick as i64 * 100_000, &ships, &m);
            (rx.decode(tick, tick as i64 * 100_000, &packet, &m), tick)
        };
        assert!(send(&mut tx, &mut rx).0.is_ok());
        let late_ack = rx.ack().expect("tick 1 decoded");
        tx.forget(id);
        rx.forget(id);
        tx.ack(late_ack); // it was in flight
        let full = tx.counts.full;
        let (got, _) = send(&mut tx, &mut rx);
        assert!(got.is_ok(), "the ship sent against a baseline the client dropped: {got:?}");
        assert_eq!(tx.counts.full, full + 1, "the forgotten ship alone goes whole");
        tx.ack(rx.ack().unwrap());
        let full = tx.counts.full;
        assert!(send(&mut tx, &mut rx).0.is_ok());
        assert_eq!(tx.counts.full, full, "an ack after the forget gives baselines again");
        assert_eq!(tx.forgotten.len(), 1);
        for _ in 0..HISTORY_TICKS {
            assert!(send(&mut tx, &mut rx).0.is_ok());
        }
        assert!(tx.forgotten.is_empty(), "kept past its ticks: {:?}", tx.forgotten);
    }

    /// A ship that leaves and comes back, whose whole state (a datagram) arrives before the
    /// news that it left (the stream): the removal names the newest tick sent before it, so
    /// the client drops only the states the sender will not name again, keeps the return's,
    /// and the deltas sent against it decode. Forgetting the ship whole, as before protocol
    /// 7, refuses every snapshot after the late removal until the baseline ages out.
    #[test]
    fn a_removal_overtaken_by_the_ships_return_keeps_the_return() {
        let m = model();
        for whole in [false, true] {
            let mut fleet = Fleet::new(3);
            let (mut tx, mut rx) = (Sender::new(), Receiver::new());
            let id = fleet.ships[1].0;
            let mut tick = 0u64;
            let mut send = |tx: &mut Sender, rx: &mut Receiver, skip: Option<u32>| {
                tick += 1;
                let mut ships = fleet.step(&m);
                ships.retain(|s| Some(s.0) != skip);
                let packet = tx.encode(tick, tick as i64 * 100_000, &ships, &m);
                let got = rx.decode(tick, tick as i64 * 100_000, &packet, &m);
                if got.is_ok() {
                    tx.ack(rx.ack().expect("decoded"));
                }
                got.map(|g| g.iter().any(|s| s.0 == id))
            };
            for _ in 0..5 {
                assert_eq!(send(&mut tx, &mut rx, None), Ok(true));
            }
            // The ship leaves (the server forgets it), is out of the world for a tick, and
            // comes back whole; the client decodes that and acks it before the removal comes.
            let removed = tx.forget(id);
            assert_eq!(removed, 5, "the newest tick sent");
            assert_eq!(send(&mut tx, &mut rx, Some(id)), Ok(false));
            let full = tx.counts.full;
            assert_eq!(send(&mut tx, &mut rx, None), Ok(true));
            assert_eq!(tx.counts.full, full + 1, "the returning ship goes whole");
            if whole {
                rx.forget(id);
            } else {
                assert!(rx.forget_through(id, removed), "the return's state is kept");
            }
            let next = send(&mut tx, &mut rx, None);
            if whole {
                assert_eq!(next, Err(PackedError::NoBaseline { id, tick: 7 }), "the old rule's fault");
            } else {
                assert_eq!(next, Ok(true), "a delta against the return");
                for _ in 0..3 {
                    assert_eq!(send(&mut tx, &mut rx, None), Ok(true));
                }
                // A removal in order (no return since) drops every state of the ship.
                let removed = tx.forget(id);
                assert!(!rx.forget_through(id, removed), "nothing newer than the removal");
                assert_eq!(send(&mut tx, &mut rx, Some(id)), Ok(false));
                assert_eq!(send(&mut tx, &mut rx, None), Ok(true), "back whole again");
                assert!(!rx.forget_through(9_999, 3), "a ship never held");
            }
        }
    }

    /// A receiver keeps of each ship no state older than `REORDER_TICKS` before the newest
    /// baseline it was sent against (and always its newest): a client acking every tick holds
    /// a few states a ship, not `HISTORY_TICKS` of them.
    #[test]
    fn a_receiver_drops_the_states_no_baseline_can_name() {
        let m = model();
        let mut fleet = Fleet::new(40);
        let (mut tx, mut rx) = (Sender::new(), Receiver::new());
        for tick in 1..=100u64 {
            let ships = fleet.step(&m);
            let t_us = tick as i64 * 100_000;
            let packet = tx.encode(tick, t_us, &ships, &m);
            rx.decode(tick, t_us, &packet, &m).unwrap();
            // Acks a tick late, as a client's reach the server.
            if tick > 1 {
                let mut a = rx.ack().unwrap();
                a.newest -= 1;
                a.mask >>= 1;
                tx.ack(a);
            }
        }
        // Baselines two ticks old: states from REORDER_TICKS before those to the newest.
        let most = rx.codes.values().map(VecDeque::len).max().unwrap();
        assert_eq!(most as u64, REORDER_TICKS + 3, "states held of a ship");
        assert_eq!(rx.codes.len(), 40);
    }

    /// Counting back from the newest state finds where a tick's states begin exactly as a
    /// bisection does, in wrapped deques, with repeated ticks, before and past the ends.
    #[test]
    fn states_of_a_tick_begin_where_a_bisection_says() {
        let mut rng = Rng(5);
        let code = SailCode { x: 0, y: 0, heading: 0, speed: 0, helm: 0, sail: 0 };
        for n in 0..70usize {
            let mut c: VecDeque<(u64, i64, SailCode)> = VecDeque::new();
            let mut t = 10 + rng.next() % 5;
            for _ in 0..n {
                t += rng.next() % 3; // steps of 0 repeat a tick
                c.push_back((t, 0, code));
            }
            for _ in 0..rng.next() % 40 {
                c.pop_front(); // the ring wraps: its front is not at the buffer's start
                c.push_back((t + 3, 0, code));
                t += 3;
            }
            for q in 0..t + 3 {
                assert_eq!(from_tick(&c, q), c.partition_point(|e| e.0 < q), "{n} states, tick {q}");
            }
        }
    }

    #[test]
    fn forged_acks_and_garbage_change_nothing() {
        let m = model();
        let mut fleet = Fleet::new(40);
        let (mut tx, mut rx) = (Sender::new(), Receiver::new());
        let first = fleet.step(&m);
        let p1 = tx.encode(1, 100_000, &first, &m);
        rx.decode(1, 100_000, &p1, &m).unwrap();
        // Acks of ticks never sent: no baseline, so the next snapshot is whole and decodes.
        for forged in
            [Ack { newest: 999, mask: u32::MAX }, Ack { newest: u64::MAX, mask: 1 }, Ack { newest: 0, mask: 7 }]
        {
            tx.ack(forged);
        }
        assert_eq!(tx.counts.acks, 0);
        let second = fleet.step(&m);
        let p2 = tx.encode(2, 200_000, &second, &m);
        assert_eq!(tx.counts.delta, 0);
        // Garbage never panics, and what does not decode changes nothing (what happens to
        // decode is undone here, so that tick 2 stays free for the real packet).
        let mut rng = Rng(5);
        let (mut errors, mut flips) = (0, 0);
        for k in 0..3_000u64 {
            let mut g: Vec<u8> = (0..rng.next() % 64).map(|_| rng.next() as u8).collect();
            if k % 3 == 0 {
                g = p2.clone();
                let i = (rng.next() as usize) % g.len();
                g[i] ^= 1 << (rng.next() % 8);
                flips += 1;
            }
            let before = rx.clone();
            match rx.decode(2, 200_000, &g, &m) {
                Err(_) => {
                    errors += 1;
                    assert_eq!(rx, before, "a failed decode changed the receiver");
                }
                Ok(_) => rx = before,
            }
        }
        assert!(errors > 1_500 && flips == 1_000, "{errors} errors");
        let mut clean = Receiver::new();
        clean.decode(1, 100_000, &p1, &m).unwrap();
        assert_eq!(rx.decode(2, 200_000, &p2, &m).unwrap(), clean.decode(2, 200_000, &p2, &m).unwrap());
        assert_eq!(rx, clean);
        // A delta against a baseline the receiver never had.
        tx.ack(Ack { newest: 2, mask: 0 });
        let third = fleet.step(&m);
        let p3 = tx.encode(3, 300_000, &third, &m);
        assert!(tx.counts.delta > 0);
        assert!(matches!(Receiver::new().decode(3, 300_000, &p3, &m), Err(PackedError::NoBaseline { .. })));
        assert_eq!(rx.decode(3, 300_000, &p3, &m).unwrap(), third);
        assert_eq!(rx.decode(1_000, 100_000_000, &p2, &m).map(|v| v.len()), Ok(40));
        assert_eq!(rx.decode(900, 90_000_000, &p2, &m), Err(PackedError::Stale(900)));
        assert_eq!(rx.decode(2, 200_000, &p2, &m), Err(PackedError::Duplicate(2)));
        let mut trailing = p2.clone();
        trailing.push(0xff);
        assert!(matches!(clean.decode(9, 900_000, &trailing, &m), Err(PackedError::Trailing(_))));
    }
}

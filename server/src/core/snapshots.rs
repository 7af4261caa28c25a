//! Phase 5 of the tick: this tick's snapshot to every welcomed client: the ships in its view,
//! within its byte budget, the most needed first (see [`super::interest`]), preceded on the
//! stream by the classes of the ships in it that the client was not told yet (its Welcome
//! names no ship), so a client joins a world of any size for the same small cost and still
//! learns every ship it sees. Each client's
//! choice reads only the tick's frame and writes only its own interest, so from
//! [`PARALLEL_CLIENTS`] clients on they are chosen for across the threads of the current
//! rayon pool, and the outputs are the same, in the same order, for any thread count.

use rayon::prelude::*;
use std::sync::OnceLock;
use swell_shared::net::codec;

use swell_shared::net::packed::{self, Model, Planned, Predictions, SailCode};
use swell_shared::net::protocol::{Event, PackedSnapshot, SeaProbe, ServerMessage, ShipClassOf};

use swell_shared::net::validate::MAX_SHIPS;

use super::interest::{ship_bits_budget, Frame};
use super::sessions::Session;
use super::{ClientId, Output, Server};

/// Clients from which phase 5 chooses across the rayon pool.
const PARALLEL_CLIENTS: usize = 32;

/// Baseline ages (ticks) whose predictions the clients of a tick share: a client that acks
/// on time holds baselines two to four ticks old.
const SHARED_AGES: usize = 8;

/// One prediction: the baseline's tick, time and state, and the state predicted from it.
type Slot = OnceLock<(u64, i64, SailCode, SailCode)>;

/// This tick's predictions, made once for every client whose baseline of a ship is the same
/// tick (see [`packed::Predictions`]): the first client to need one makes it, the others
/// read it. A prediction is a pure function of its arguments, so the snapshots are the same
/// whichever client made it and for any thread count.
struct TickPredictions<'a> {
    frame: &'a Frame<'a>,
    tick: u64,
    time_us: i64,
    model: Model,
    /// Per frame ship, per age `1..=SHARED_AGES`.
    slots: &'a [[Slot; SHARED_AGES]],
}

/// The slots of [`TickPredictions`], kept by the server from tick to tick: a world of 1,000
/// ships has 8,000 of them (over half a megabyte), which a tick would otherwise allocate,
/// fault in and fill again.
#[derive(Debug, Default)]
pub(super) struct PredictionSlots(Vec<[Slot; SHARED_AGES]>);

impl PredictionSlots {
    /// `n` rows of empty slots.
    fn empty(&mut self, n: usize) -> &[[Slot; SHARED_AGES]] {
        self.0.truncate(n);
        for slot in self.0.iter_mut().flatten() {
            slot.take();
        }
        self.0.resize_with(n, || std::array::from_fn(|_| OnceLock::new()));
        &self.0
    }
}

impl Predictions for TickPredictions<'_> {
    fn predict(
        &self,
        id: u32,
        base_tick: u64,
        base_time_us: i64,
        base: &SailCode,
        time_us: i64,
        model: &Model,
    ) -> SailCode {
        let own = || packed::OwnPredictions.predict(id, base_tick, base_time_us, base, time_us, model);
        let age = self.tick.wrapping_sub(base_tick);
        if !(1..=SHARED_AGES as u64).contains(&age) || time_us != self.time_us || *model != self.model {
            return own();
        }
        let Some(i) = self.frame.index_of(id) else { return own() };
        let (t, at, b, p) = self.slots[i][age as usize - 1].get_or_init(|| (base_tick, base_time_us, *base, own()));
        if (*t, *at, b) == (base_tick, base_time_us, base) {
            *p
        } else {
            own()
        }
    }
}

impl Server {
    /// Phase 5.
    pub(super) fn send_snapshots(&mut self) {
        if !self.clients.sessions.values().any(Session::served) {
            return;
        }
        let mut snapshot = self.sim.snapshot();
        // A ship that arrived or came back at phase 4 is still at its old time: it is in the
        // next tick's snapshot, stepped to that tick like every other. A ship whose state does
        // not quantise (out of the wire's range) is not sent.
        let now = self.sim.time().as_micros();
        let entities = self.sim.ships();
        let codes: Vec<Option<SailCode>> = entities
            .iter()
            .map(|e| (e.time_us == now).then(|| SailCode::quantise(&e.ship.sail, e.input)).flatten())
            .collect();
        let mut keep = codes.iter().map(Option::is_some);
        snapshot.ships.retain(|_| keep.next().unwrap_or(false));
        let sent: Vec<usize> = (0..entities.len()).filter(|&i| codes[i].is_some()).collect();
        // Per frame ship: its class, its code, and where its sea height was taken.
        let classes: Vec<&str> = sent.iter().map(|&i| entities[i].ship.class.name.as_str()).collect();
        let codes: Vec<SailCode> = sent.iter().filter_map(|&i| codes[i]).collect();
        let probes: Vec<SeaProbe> = sent
            .iter()
            .map(|&i| {
                let e = &entities[i];
                SeaProbe { at: [e.ship.sail.x, e.ship.sail.y], height_m: e.sea_height_m }
            })
            .collect();
        // The prediction's wind, as the datagram carries it (f32), so both ends use the same.
        let w = self.sim.wind();
        let wind = [w.speed as f32, w.dir as f32];
        let model = Model {
            params: self.sim.ship_params().0,
            wind: swell_shared::buoyancy::Wind { speed: f64::from(wind[0]), dir: f64::from(wind[1]) },
        };
        let r = self.config.replication;
        let (tick, time_us) = (snapshot.tick, snapshot.server_time_us);
        let frame = Frame::new(self.k, tick, time_us, &snapshot.ships, r.view_radius_m);
        let max_id = snapshot.ships.iter().map(|x| x.id).max().unwrap_or(0);
        let max_abs = snapshot.ships.iter().map(|x| x.position[0].abs().max(x.position[1].abs())).fold(0.0, f64::max);
        let full_bits = packed::full_bits_max(max_id, max_abs);
        let tick_us = self.config.tick_us;
        let shared =
            TickPredictions { frame: &frame, tick, time_us, model, slots: self.predictions.empty(frame.ships.len()) };
        let mut playing: Vec<_> = self.clients.sessions.iter_mut().filter(|(_, s)| s.served()).collect();
        // `plans` is a thread's table of the entries as counted, by frame index, which the
        // encoder writes without counting them again (it checks that each is this client's).
        let one = |plans: &mut Vec<Planned>, (client, s): &mut (&ClientId, &mut Session)| {
            let bits = ship_bits_budget(r.tick_budget(tick_us, s.max_datagram));
            let own = s.ship();
            // A client whose ship is not in this tick's frame sees around the origin.
            s.interest.view(&frame, own, [0.0; 2], r.view_radius_m);
            // A client whose whole view fit last tick likely fits again: then each ship is
            // counted and written in one walk through its baselines, and the choice only
            // records that all went (the same bytes as a choice that sent all of them).
            let mut chosen = Vec::new();
            let mut whole = None;
            if s.interest.sent_whole {
                s.interest.whole_view(&frame, &mut chosen);
                let ships = chosen.iter().map(|&i| (frame.ships[i].id, codes[i]));
                whole = s.packed.encode_within(tick, time_us, ships, bits, full_bits, &model, &shared);
            }
            let bytes = match whole {
                Some(bytes) => {
                    s.interest.send_whole_view(&frame, bits, full_bits);
                    bytes
                }
                None => {
                    let (interest, sender) = (&mut s.interest, &s.packed);
                    if plans.len() < frame.ships.len() {
                        plans.resize(frame.ships.len(), Planned::default());
                    }
                    let cost = |ships: &[u32], out: &mut Vec<usize>| {
                        let mut at = ships.iter();
                        let ships = ships.iter().map(|&i| (frame.ships[i as usize].id, &codes[i as usize]));
                        sender.plan_many(tick, time_us, ships, &model, &shared, |p| {
                            if let Some(&i) = at.next() {
                                plans[i as usize] = p;
                            }
                            out.push(p.bits());
                        });
                    };
                    chosen = interest.choose_in_view(&frame, bits, full_bits, cost);
                    interest.order_by_id(&frame, &mut chosen);
                    let entries = chosen.iter().map(|&i| &plans[i]);
                    s.packed.encode_planned(tick, time_us, entries, &model, &shared)
                }
            };
            // The classes of ships it sees for the first time go first, on the stream (the
            // ships in id order: one walk through the set told).
            let mut fresh: Vec<u32> = Vec::new();
            s.classes_told.insert_missing(chosen.iter().map(|&i| frame.ships[i].id), (), |id| fresh.push(id));
            // `fresh` is in the order of `chosen`: one pass finds each one's ship.
            let mut at = chosen.iter();
            let untold: Vec<ShipClassOf> = fresh
                .iter()
                .filter_map(|&id| at.find(|&&i| frame.ships[i].id == id))
                .map(|&i| ShipClassOf { id: frame.ships[i].id, class: classes[i].to_string() })
                .collect();
            let probe = own.and_then(|id| frame.index_of(id)).map(|i| probes[i]);
            let message =
                ServerMessage::Snapshot(PackedSnapshot { tick, server_time_us: time_us, wind, probe, ships: bytes });
            let datagram = match codec::encode(&message) {
                Ok(bytes) if bytes.len() <= s.max_datagram => Some(bytes),
                // A datagram too small for even the frame: nothing to send it.
                Ok(_) | Err(_) => None,
            };
            (**client, untold, datagram)
        };
        // Handing work to the pool costs the tick a wake-up of its threads, which on a loaded
        // machine (handshakes on every core) is milliseconds: only many clients are worth it.
        type Sends = (ClientId, Vec<ShipClassOf>, Option<Vec<u8>>);
        let sends: Vec<Sends> = if playing.len() >= PARALLEL_CLIENTS {
            playing.par_iter_mut().map_init(Vec::new, one).collect()
        } else {
            let mut plans = Vec::new();
            playing.iter_mut().map(|c| one(&mut plans, c)).collect()
        };
        for (client, untold, datagram) in sends {
            for ships in untold.chunks(MAX_SHIPS) {
                let message = ServerMessage::Event(Event::ShipClasses { ships: ships.to_vec() });
                self.outputs.push_back(Output::Send { client, message });
            }
            if let Some(bytes) = datagram {
                self.outputs.push_back(Output::Datagram { client, bytes });
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use swell_shared::buoyancy::{SailParams, Wind};
    use swell_shared::net::packed::OwnPredictions;
    use swell_shared::net::protocol::ShipState;

    fn ship(id: u32, x: f64) -> ShipState {
        ShipState {
            id,
            position: [x, 0.0, 0.0],
            velocity: [2.0, 0.0, 0.0],
            heading: 0.0,
            pitch: 0.0,
            roll: 0.0,
            sea_height_m: 0.0,
        }
    }

    /// Whatever the order of the calls, a shared prediction is the one the client would have
    /// made itself: a call at another time, under another model, of a baseline of an age the
    /// tick does not share (0, 9, from the future), of a ship not in the frame, or of another
    /// state at the same tick than the one cached, is predicted afresh and never returns or
    /// leaves behind a prediction made of other arguments. Each case comes twice, with two
    /// different values, so that a cache keyed on too little would answer the second with
    /// the first.
    #[test]
    fn a_shared_prediction_is_the_clients_own() {
        let ships = [ship(4, 0.0), ship(9, 300.0)];
        let (tick, time_us) = (100u64, 10_000_000i64);
        let frame = Frame::new(tick as i64, tick, time_us, &ships, 1_000.0);
        let model = Model { params: SailParams::default(), wind: Wind { speed: 9.0, dir: 0.4 } };
        let windier = |speed: f64| Model { wind: Wind { speed, ..model.wind }, ..model };
        let code = |x: i64| SailCode { x, y: -50, heading: 900, speed: 1_024, helm: 10, sail: 200 };
        let mut slots = PredictionSlots::default();
        // A row left from a larger frame: `empty` must clear it.
        slots.empty(3)[0][0].set((99, 9_900_000, code(1), code(2))).unwrap();
        let shared = TickPredictions { frame: &frame, tick, time_us, model, slots: slots.empty(ships.len()) };
        let base_time = |t: u64| time_us - (tick - t.min(tick)) as i64 * 100_000;
        let mut calls = Vec::new();
        for (id, age) in [(4u32, 2u64), (9, 1), (9, 8)] {
            let t = tick - age;
            calls.extend([
                (id, t, base_time(t), code(100), time_us + 100_000, model),
                (id, t, base_time(t), code(100), time_us + 300_000, model),
                (id, t, base_time(t), code(100), time_us, windier(2.0)),
                (id, t, base_time(t), code(100), time_us, windier(25.0)),
                (id, t, base_time(t), code(100), time_us, model),
                (id, t, base_time(t), code(100), time_us, model),
                (id, t, base_time(t), code(700), time_us, model),
                (id, t, base_time(t) + 5, code(100), time_us, model),
            ]);
        }
        for t in [tick, tick + 3, tick - 9, tick - 40] {
            calls.extend([
                (4, t, base_time(t), code(100), time_us, model),
                (4, t, base_time(t), code(300), time_us, model),
            ]);
        }
        calls.extend([
            (77, tick - 2, base_time(tick - 2), code(100), time_us, model),
            (77, tick - 2, base_time(tick - 2), code(900), time_us, model),
        ]);
        // The case tests what it says: the two calls of each pair predict different states.
        for pair in calls.chunks(2) {
            let [a, b] =
                [pair[0], pair[1]].map(|(id, t, at, base, to, m)| OwnPredictions.predict(id, t, at, &base, to, &m));
            assert!(a != b || pair[0] == pair[1], "a pair that predicts the same: {pair:?}");
        }
        for (i, (id, t, at, base, to, m)) in calls.into_iter().enumerate() {
            let got = shared.predict(id, t, at, &base, to, &m);
            let own = OwnPredictions.predict(id, t, at, &base, to, &m);
            assert_eq!(got, own, "call {i}: ship {id}, baseline tick {t} at {at} us, to {to} us");
        }
        // The calls at the tick's own time and model filled the slots of their ages.
        let filled = |i: usize, age: usize| shared.slots[i][age - 1].get().is_some();
        assert!(filled(0, 2) && filled(1, 1) && filled(1, 8), "the shared predictions were not kept");
        assert!(!filled(0, 1), "the stale row from the larger frame survived");
    }
}

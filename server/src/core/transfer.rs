//! The grid's side of the core: which ships this cell owns, how it hands them to
//! neighbours and takes them from them, and how it comes back after a crash (phase 4 of
//! the tick, and the transfer timers).
//!
//! A transfer `T` of ship `S` from source `A` to destination `B` goes through explicit
//! states at `A` ([`Step`]):
//!
//! 1. **Persisting.** At phase 4 `A` sees `S` past the hysteresis band inside `B`'s cell, with
//!    its link to `B` up. It takes `S` out of its simulation and writes `S` as
//!    *outgoing(T, B)* with epoch `e + 1`.
//! 2. **Offered.** Once that write is committed ([`super::Input::Committed`]), `A` sends
//!    `Offer(T, state)` and waits [`OFFER_TIMEOUT_US`] for the answer.
//! 3. `B`, at its phase 4, writes `S` as owned at `e + 1` and *accepted(T)* in one batch,
//!    simulates `S` from the offered state's time, and answers `Accepted(T)` only after that
//!    batch commits ("send only after commit").
//! 4. On `Accepted`, `A` deletes `S` (log: *committed*) and migrates the player who steers it.
//!
//! If `B` refuses (it aborted `T`, or holds `S` already), `A` takes `S` back. If no answer
//! comes in time, `A` is **Resolving**: it asks `Resolve(T)` every [`RESOLVE_RETRY_US`] while
//! its link to `B` is up. `B` answers *held* if it accepted `T`; if not, it commits
//! *aborted(T)* first, so that a late offer of `T` is refused forever, and answers *not
//! held*, and `A` takes `S` back. An offer that the link reports as never sent
//! ([`super::Input::LinkFailed`]'s `unsent`) provably never reached `B`: `A` takes `S` back
//! at once instead of waiting for `B`. A ship is never offered to a neighbour whose link is
//! down: it sails on here, so one dead neighbour freezes nothing.
//!
//! At any moment exactly one store owns `S`: `A`'s *outgoing(T)* counts as owned until
//! `B` has *accepted(T)*. While `T` is unresolved `S` is simulated by nobody; it catches up
//! in one step (the spring is exact for any step) when it lands.
//!
//! Transfer ids carry the source's index and a sequence number from a lease (unique
//! across crashes by construction). Every message from a source says below which sequence
//! all its transfers are resolved; the destination forgets its records below that floor and
//! refuses any offer below it, so its table stays small.

use std::collections::{BTreeMap, BTreeSet, VecDeque};

use swell_shared::buoyancy::{ShipClass, ShipInput};
use swell_shared::grid::{CellId, Grid, SHIP_ID_BITS};
use swell_shared::scene::Scene;
use swell_shared::WorldTime;
use tracing::{error, info, warn};

use super::ids::{Lease, TransferId, TRANSFER_SEQ_BITS};
use super::link_message::LinkMessage;
use super::persist::{Incoming, Meta, Outcome, OutgoingLog, ShipStatus, StoreOp, StoredShip, StoredState};
use super::record::ShipRecord;
use super::sessions::Clients;
use super::{CellConfig, Gated, Output, Server};
use crate::sim::Simulation;

/// How long an offer waits for its answer before the source asks how it ended, µs.
pub const OFFER_TIMEOUT_US: i64 = 2_000_000;
/// How often an unresolved transfer is asked about, µs.
pub const RESOLVE_RETRY_US: i64 = 500_000;
/// How long a ship taken back stays before it is offered again, µs.
pub const RETRY_AFTER_US: i64 = 1_000_000;
/// Finished transfers kept in the store's transfer log.
pub const LOG_KEEP: usize = 256;

/// Where a transfer this cell started stands.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Step {
    /// Its outgoing record is being committed; the offer leaves after.
    Persisting,
    /// Offered; the answer is awaited until `deadline`.
    Offered {
        /// When to start asking.
        deadline: WorldTime,
    },
    /// The answer was lost: ask again at `next`.
    Resolving {
        /// The next question.
        next: WorldTime,
    },
}

/// A transfer this cell started and has not finished.
#[derive(Debug, Clone)]
pub struct Outgoing {
    /// Where the ship goes.
    pub dest: CellId,
    /// The ship as offered.
    pub record: ShipRecord,
    /// Where it stands.
    pub step: Step,
}

/// A neighbour's link as the core knows it.
#[derive(Debug, Clone, Default)]
struct Link {
    up: bool,
    client_cert: Option<Vec<u8>>,
}

/// A scene ship to place on a first start.
#[derive(Debug, Clone)]
struct Spawn {
    class: ShipClass,
    at: (f64, f64, f64),
    input: ShipInput,
}

/// What phase 4 decided, for the server to apply.
#[derive(Debug, Default)]
pub(super) struct Effects {
    pub ops: Vec<StoreOp>,
    pub gated: Vec<Gated>,
    pub outputs: Vec<Output>,
    /// Ships that arrived or came back (their players may be elsewhere).
    pub arrived: Vec<u32>,
}

/// The cell's state.
#[derive(Debug)]
pub(super) struct Cell {
    pub id: CellId,
    index: usize,
    grid: Grid,
    save_interval_us: i64,
    last_save: Option<WorldTime>,
    /// Ownership epoch of every ship simulated here.
    pub epochs: BTreeMap<u32, u64>,
    /// Transfers started here and not finished.
    pub outgoing: BTreeMap<TransferId, Outgoing>,
    /// Transfers started here whose end is not committed yet (the floor sent to neighbours
    /// stays below them, so a destination never forgets a transfer our store may still ask
    /// about after a crash).
    unsettled: BTreeSet<TransferId>,
    /// How the transfers offered to us ended (above each source's floor).
    incoming: BTreeMap<TransferId, Incoming>,
    floors: BTreeMap<CellId, u64>,
    /// Finished transfers in the store's log, oldest first.
    log: BTreeSet<TransferId>,
    links: BTreeMap<CellId, Link>,
    /// Ships taken back, and until when they stay.
    cooldown: BTreeMap<u32, WorldTime>,
    /// Transfer sequence numbers.
    pub transfers: Lease,
    /// Whether the scene's ships are placed.
    pub seeded: bool,
    spawns: Vec<Spawn>,
    /// Neighbours' messages since the last tick.
    pub inbox: Vec<(CellId, LinkMessage)>,
    /// Offers the link never sent.
    unsent: Vec<TransferId>,
    /// Tokens of ships handed on lately: a player who comes back with one is sent on.
    forwarded: BTreeMap<u64, (CellId, u32, WorldTime)>,
}

/// How long a handed-on ship's token is still forwarded, µs.
pub const FORWARD_FOR_US: i64 = 60_000_000;
/// Forwarded tokens kept, at most.
pub const MAX_FORWARDED: usize = 4096;

impl Cell {
    /// The cell's state from its store; fills `sim` with the ships it owns. Returns the cell,
    /// the ship id lease, and the (ship, token) pairs of the restored ships.
    #[allow(clippy::type_complexity)]
    pub fn restore(
        cc: &CellConfig,
        scene: &Scene,
        sim: &mut Simulation,
        stored: &StoredState,
    ) -> anyhow::Result<(Cell, Lease, Vec<(u32, u64)>)> {
        let grid = cc.grid.clone();
        let index = grid
            .index(cc.cell)
            .ok_or_else(|| anyhow::anyhow!("--cell {}: the grid has {} x {} cells", cc.cell, grid.cols, grid.rows))?;
        let first = (index as u64) << SHIP_ID_BITS;
        let last = first + (1 << SHIP_ID_BITS) - 1;
        let ships = Lease::new(first, last, stored.meta.ship_ids_end.map_or(first, |e| e as u64));
        let transfers = Lease::new(0, (1 << TRANSFER_SEQ_BITS) - 1, stored.meta.transfers_end.unwrap_or(0));
        let mut epochs = BTreeMap::new();
        let mut outgoing = BTreeMap::new();
        let mut tokens = Vec::new();
        for s in stored.ships.values() {
            match s.status {
                ShipStatus::Owned => match s.record.entity() {
                    Ok(e) => {
                        let id = e.id;
                        if sim.insert(e).is_ok() {
                            epochs.insert(id, s.record.epoch);
                            tokens.extend(s.record.token.map(|t| (id, t)));
                        }
                    }
                    Err(e) => error!(ship = s.record.id, error = %e, "a stored ship is unusable; skipped"),
                },
                ShipStatus::Outgoing { transfer, dest } => {
                    warn!(%transfer, ship = s.record.id, %dest, "transfer unresolved at start; asking the destination");
                    tokens.extend(s.record.token.map(|t| (s.record.id, t)));
                    let step = Step::Resolving { next: WorldTime::ZERO };
                    outgoing.insert(transfer, Outgoing { dest, record: s.record.clone(), step });
                }
            }
        }
        let spawns = scene
            .ships
            .iter()
            .filter(|sp| grid.cell_of(sp.x_m, sp.y_m) == Some(cc.cell))
            .filter_map(|sp| {
                let class = scene.class_of(sp)?.clone();
                Some(Spawn { class, at: (sp.x_m, sp.y_m, sp.heading_rad), input: sp.input() })
            })
            .collect();
        info!(cell = %cc.cell, restored = epochs.len(), unresolved = outgoing.len(), "store opened");
        let links = grid.neighbours(cc.cell).into_iter().map(|n| (n, Link::default())).collect();
        let log = stored.outgoing.iter().filter(|(_, o)| o.outcome != Outcome::Pending).map(|(t, _)| *t).collect();
        let unsettled = outgoing.keys().copied().collect();
        let cell = Cell {
            id: cc.cell,
            index,
            grid,
            save_interval_us: cc.save_interval_us.clamp(1, 1_000_000),
            last_save: None,
            epochs,
            outgoing,
            unsettled,
            incoming: stored.incoming.clone(),
            floors: stored.floors.clone(),
            log,
            links,
            cooldown: BTreeMap::new(),
            transfers,
            seeded: stored.meta.seeded,
            spawns,
            inbox: Vec::new(),
            unsent: Vec::new(),
            forwarded: BTreeMap::new(),
        };
        Ok((cell, ships, tokens))
    }

    /// Whether `ship` is on its way out.
    pub fn is_outgoing(&self, ship: u32) -> bool {
        self.outgoing.values().any(|o| o.record.id == ship)
    }

    /// Where a token's ship went lately, if it went.
    pub fn forwarded(&self, token: u64, now: WorldTime) -> Option<(CellId, u32)> {
        self.forwarded.get(&token).filter(|f| f.2 > now).map(|f| (f.0, f.1))
    }

    /// The output that sends `client` to `dest` with `token` (None without the
    /// destination's certificate).
    pub fn migrate(&self, client: super::ClientId, dest: CellId, token: u64, ship: u32) -> Option<Output> {
        let cert_der = self.links.get(&dest).and_then(|l| l.client_cert.clone())?;
        let addr = self.grid.cell(dest)?.addr.clone();
        Some(Output::Migrate { client, to: dest, addr, cert_der, resume_token: token, ship })
    }

    /// Where this cell's new players start.
    pub fn spawn_point(&self) -> (f64, f64, f64) {
        self.grid.cell(self.id).map_or((0.0, 0.0, 0.0), |c| c.spawn)
    }

    /// Ship ids the cell needs soon beyond the next one (the scene's ships before seeding).
    pub fn id_demand(&self) -> u64 {
        if self.seeded {
            0
        } else {
            self.spawns.len() as u64
        }
    }

    /// Whether every ship's state is due to be saved at `t` (and the save is counted).
    pub fn save_due(&mut self, t: WorldTime) -> bool {
        let due = self.last_save.is_none_or(|l| t.as_micros() - l.as_micros() >= self.save_interval_us);
        if due {
            self.last_save = Some(t);
        }
        due
    }

    pub fn link_up(&mut self, cell: CellId, client_cert: Vec<u8>) {
        let Some(l) = self.links.get_mut(&cell) else { return };
        *l = Link { up: true, client_cert: Some(client_cert) };
        info!(to = %cell, "grid link to neighbour up");
        for o in self.outgoing.values_mut().filter(|o| o.dest == cell) {
            if let Step::Resolving { next } = &mut o.step {
                *next = WorldTime::ZERO; // ask at once
            }
        }
    }

    pub fn link_failed(&mut self, cell: CellId, unsent: Vec<LinkMessage>) {
        if let Some(l) = self.links.get_mut(&cell) {
            if l.up {
                warn!(to = %cell, "grid link to neighbour down");
            }
            l.up = false;
        }
        for m in unsent {
            if let LinkMessage::Offer { transfer, .. } = m {
                if self
                    .outgoing
                    .get(&transfer)
                    .is_some_and(|o| o.dest == cell && matches!(o.step, Step::Offered { .. }))
                {
                    self.unsent.push(transfer);
                }
            }
        }
    }

    fn is_up(&self, cell: CellId) -> bool {
        self.links.get(&cell).is_some_and(|l| l.up)
    }

    /// The earliest transfer timer on a link that is up.
    pub fn next_deadline(&self) -> Option<WorldTime> {
        self.outgoing
            .values()
            .filter(|o| self.is_up(o.dest))
            .filter_map(|o| match o.step {
                Step::Offered { deadline } => Some(deadline),
                Step::Resolving { next } => Some(next),
                Step::Persisting => None,
            })
            .min()
    }

    /// Every transfer of ours below this sequence number ended, durably.
    fn resolved_below(&self) -> u64 {
        self.unsettled.first().map_or(self.transfers.next, |t| t.seq())
    }

    /// The end of `t` is committed.
    pub fn settled(&mut self, t: TransferId) {
        self.unsettled.remove(&t);
    }

    /// The transfer timers: unanswered offers become questions, questions are asked again.
    pub fn timers(&mut self, now: WorldTime, outputs: &mut VecDeque<Output>) {
        let below = self.resolved_below();
        let up: BTreeSet<CellId> = self.links.iter().filter(|(_, l)| l.up).map(|(c, _)| *c).collect();
        for (t, o) in &mut self.outgoing {
            let due = match o.step {
                Step::Offered { deadline } => deadline <= now,
                Step::Resolving { next } => next <= now,
                Step::Persisting => false,
            };
            if !due || !up.contains(&o.dest) {
                continue;
            }
            if matches!(o.step, Step::Offered { .. }) {
                warn!(transfer = %t, ship = o.record.id, dest = %o.dest, "transfer unanswered; resolving");
            }
            outputs.push_back(Output::Link {
                to: o.dest,
                message: LinkMessage::Resolve { transfer: *t, resolved_below: below },
            });
            o.step = Step::Resolving { next: WorldTime::from_micros(now.as_micros() + RESOLVE_RETRY_US) };
        }
    }

    /// The outgoing record of `t` is durable: send the offer (or, with the link down, take the
    /// ship back at the next tick: it was never sent).
    pub fn send_offer(&mut self, now: WorldTime, t: TransferId, outputs: &mut VecDeque<Output>) {
        let below = self.resolved_below();
        let up = self.outgoing.get(&t).is_some_and(|o| self.is_up(o.dest));
        let Some(o) = self.outgoing.get_mut(&t).filter(|o| o.step == Step::Persisting) else { return };
        if !up {
            self.unsent.push(t);
            return;
        }
        let message = LinkMessage::Offer { transfer: t, record: Box::new(o.record.clone()), resolved_below: below };
        outputs.push_back(Output::Link { to: o.dest, message });
        o.step = Step::Offered { deadline: WorldTime::from_micros(now.as_micros() + OFFER_TIMEOUT_US) };
    }

    /// The counters as the store keeps them.
    pub fn meta(&self, ships: &Lease) -> Meta {
        Meta {
            ship_ids_end: Some(ships.requested.unwrap_or(ships.committed) as u32),
            transfers_end: Some(self.transfers.requested.unwrap_or(self.transfers.committed)),
            seeded: self.seeded,
        }
    }

    /// Phase 4: the neighbours' messages, offers the link never sent, then ships that left.
    fn handoffs(&mut self, t: WorldTime, sim: &mut Simulation, clients: &mut Clients, fx: &mut Effects) {
        for (from, message) in std::mem::take(&mut self.inbox) {
            self.on_message(t, from, message, sim, clients, fx);
        }
        for tr in std::mem::take(&mut self.unsent) {
            if self.outgoing.contains_key(&tr) {
                info!(transfer = %tr, "offer never sent (link down)");
                self.reclaim(t, tr, sim, fx);
            }
        }
        self.leaving(t, sim, clients, fx);
    }

    fn on_message(
        &mut self,
        t: WorldTime,
        from: CellId,
        message: LinkMessage,
        sim: &mut Simulation,
        clients: &mut Clients,
        fx: &mut Effects,
    ) {
        let transfer = message.transfer();
        let reply = |fx: &mut Effects, message: LinkMessage| {
            fx.gated.push(Gated::Output(Box::new(Output::Link { to: from, message })))
        };
        let Some(src) = self.grid.index(from) else { return };
        match message {
            LinkMessage::Offer { record, resolved_below, .. } => {
                if transfer.source() != src {
                    return reply(fx, LinkMessage::Refused { transfer, reason: "not your transfer".into() });
                }
                self.raise_floor(from, src, resolved_below, fx);
                if transfer.seq() < self.floors.get(&from).copied().unwrap_or(0) {
                    return reply(fx, LinkMessage::Refused { transfer, reason: "a resolved transfer".into() });
                }
                match self.incoming.get(&transfer) {
                    Some(Incoming::Aborted) => {
                        warn!(%transfer, ship = record.id, %from, "transfer refused: it was aborted");
                        return reply(
                            fx,
                            LinkMessage::Refused { transfer, reason: format!("transfer {transfer} was aborted") },
                        );
                    }
                    Some(Incoming::Accepted { .. }) => return reply(fx, LinkMessage::Accepted { transfer }),
                    None => {}
                }
                let here = sim.ships().iter().any(|e| e.id == record.id)
                    || self.outgoing.values().any(|o| o.record.id == record.id);
                if here {
                    warn!(%transfer, ship = record.id, %from, "transfer refused: the ship is here");
                    return reply(
                        fx,
                        LinkMessage::Refused { transfer, reason: format!("ship {} is already here", record.id) },
                    );
                }
                let entity = match record.entity() {
                    Ok(e) => e,
                    Err(e) => {
                        return reply(fx, LinkMessage::Refused { transfer, reason: e.chars().take(200).collect() })
                    }
                };
                let (id, epoch) = (entity.id, record.epoch);
                if sim.insert(entity).is_err() {
                    return;
                }
                self.epochs.insert(id, epoch);
                if let Some(token) = record.token {
                    clients.tokens.insert(token, id);
                }
                let accepted = Incoming::Accepted { ship: id, epoch, from };
                self.incoming.insert(transfer, accepted);
                fx.ops.push(StoreOp::PutShip(Box::new(StoredShip {
                    record: *record.clone(),
                    status: ShipStatus::Owned,
                })));
                fx.ops.push(StoreOp::PutIncoming(transfer, accepted));
                info!(%transfer, ship = id, epoch, %from, time_us = record.time_us, "transfer accepted");
                fx.arrived.push(id);
                reply(fx, LinkMessage::Accepted { transfer });
            }
            LinkMessage::Resolve { resolved_below, .. } => {
                if transfer.source() != src {
                    return;
                }
                self.raise_floor(from, src, resolved_below, fx);
                let held = match self.incoming.get(&transfer) {
                    Some(Incoming::Accepted { .. }) => true,
                    Some(Incoming::Aborted) => false,
                    None if transfer.seq() < self.floors.get(&from).copied().unwrap_or(0) => {
                        warn!(%transfer, %from, "resolve of a transfer below its floor ignored");
                        return;
                    }
                    None => {
                        self.incoming.insert(transfer, Incoming::Aborted);
                        fx.ops.push(StoreOp::PutIncoming(transfer, Incoming::Aborted));
                        false
                    }
                };
                info!(%transfer, %from, held, "transfer resolve answered");
                reply(fx, LinkMessage::Resolved { transfer, held });
            }
            LinkMessage::Accepted { .. } | LinkMessage::Resolved { held: true, .. } => {
                if self.outgoing.get(&transfer).is_some_and(|o| o.dest == from && o.step != Step::Persisting) {
                    self.finish(t, transfer, sim, clients, fx);
                }
            }
            LinkMessage::Refused { ref reason, .. } => {
                if self.outgoing.get(&transfer).is_some_and(|o| o.dest == from && o.step != Step::Persisting) {
                    warn!(%transfer, %from, reason, "transfer refused");
                    self.reclaim(t, transfer, sim, fx);
                }
            }
            LinkMessage::Resolved { held: false, .. } => {
                if self.outgoing.get(&transfer).is_some_and(|o| o.dest == from && o.step != Step::Persisting) {
                    info!(%transfer, %from, held = false, "transfer resolved");
                    self.reclaim(t, transfer, sim, fx);
                }
            }
        }
    }

    /// `from` says all its transfers below `below` are resolved: forget our records of them.
    fn raise_floor(&mut self, from: CellId, src: usize, below: u64, fx: &mut Effects) {
        let floor = self.floors.get(&from).copied().unwrap_or(0);
        if below <= floor {
            return;
        }
        self.floors.insert(from, below);
        fx.ops.push(StoreOp::PutFloor(from, below));
        let stale: Vec<TransferId> =
            self.incoming.range(TransferId::new(src, 0)..TransferId::new(src, below)).map(|(t, _)| *t).collect();
        for t in stale {
            self.incoming.remove(&t);
            fx.ops.push(StoreOp::DeleteIncoming(t));
        }
    }

    /// The destination holds the ship: forget it here and send its player there.
    fn finish(
        &mut self,
        t: WorldTime,
        transfer: TransferId,
        sim: &mut Simulation,
        clients: &mut Clients,
        fx: &mut Effects,
    ) {
        let Some(o) = self.outgoing.remove(&transfer) else { return };
        let id = o.record.id;
        debug_assert!(!sim.ships().iter().any(|e| e.id == id));
        fx.ops.push(StoreOp::DeleteShip(id));
        self.log_outcome(transfer, &o, Outcome::Committed, fx);
        info!(%transfer, ship = id, epoch = o.record.epoch, dest = %o.dest, "transfer committed");
        let token = clients.tokens.token_of(id);
        clients.tokens.remove_ship(id);
        let steering = clients.steering(id);
        if let Some(token) = token {
            let until = WorldTime::from_micros(t.as_micros() + FORWARD_FOR_US);
            self.forwarded.insert(token, (o.dest, id, until));
            self.forwarded.retain(|_, f| f.2 > t);
            while self.forwarded.len() > MAX_FORWARDED {
                let oldest = *self.forwarded.iter().min_by_key(|(_, f)| f.2).expect("non-empty").0;
                self.forwarded.remove(&oldest);
            }
        }
        if let (Some(client), Some(token)) = (steering, token) {
            match self.migrate(client, o.dest, token, id) {
                Some(out) => fx.outputs.push(out),
                None => {
                    warn!(ship = id, dest = %o.dest, "no certificate of the destination; the player is not migrated")
                }
            }
            clients.release_ship(id);
        }
        fx.outputs.extend(clients.ship_left(id, steering));
    }

    /// The destination refused or aborted the transfer, or never got it: the ship is ours again.
    fn reclaim(&mut self, t: WorldTime, transfer: TransferId, sim: &mut Simulation, fx: &mut Effects) {
        let Some(o) = self.outgoing.remove(&transfer) else { return };
        let id = o.record.id;
        fx.ops.push(StoreOp::PutShip(Box::new(StoredShip { record: o.record.clone(), status: ShipStatus::Owned })));
        self.log_outcome(transfer, &o, Outcome::Reclaimed, fx);
        info!(%transfer, ship = id, dest = %o.dest, "transfer aborted; ship reclaimed");
        match o.record.entity().map(|e| sim.insert(e)) {
            Ok(Ok(())) => {
                self.epochs.insert(id, o.record.epoch);
                self.cooldown.insert(id, WorldTime::from_micros(t.as_micros() + RETRY_AFTER_US));
                fx.arrived.push(id);
            }
            _ => error!(ship = id, "the reclaimed record is unusable"),
        }
    }

    fn log_outcome(&mut self, transfer: TransferId, o: &Outgoing, outcome: Outcome, fx: &mut Effects) {
        let log = OutgoingLog { ship: o.record.id, epoch: o.record.epoch, dest: o.dest, outcome };
        fx.ops.push(StoreOp::PutOutgoing(transfer, log));
        fx.gated.push(Gated::Settled(transfer));
        self.log.insert(transfer);
        while self.log.len() > LOG_KEEP {
            let oldest = self.log.pop_first().expect("non-empty");
            fx.ops.push(StoreOp::DeleteOutgoing(oldest));
        }
    }

    /// Ships past the hysteresis band in a neighbour's cell, with the link to it up, are
    /// taken out and offered (the offer leaves once the outgoing record is committed).
    fn leaving(&mut self, t: WorldTime, sim: &mut Simulation, clients: &Clients, fx: &mut Effects) {
        self.cooldown.retain(|_, until| *until > t);
        let leaving: Vec<(u32, CellId)> = sim
            .ships()
            .iter()
            .filter(|e| !self.cooldown.contains_key(&e.id))
            .filter_map(|e| {
                let dest = self.grid.owner_after(self.id, e.ship.sail.x, e.ship.sail.y);
                (dest != self.id && self.is_up(dest)).then_some((e.id, dest))
            })
            .collect();
        for (id, dest) in leaving {
            let Some(seq) = self.transfers.take() else { break }; // a lease is on its way
            let transfer = TransferId::new(self.index, seq);
            let Some(entity) = sim.remove(id) else { continue };
            let epoch = self.epochs.remove(&id).unwrap_or(0) + 1;
            let record = ShipRecord::of(&entity, epoch, clients.tokens.token_of(id));
            info!(
                %transfer, ship = id, epoch, %dest, x = record.sail[0], y = record.sail[1], time_us = record.time_us,
                "transfer offered"
            );
            let status = ShipStatus::Outgoing { transfer, dest };
            fx.ops.push(StoreOp::PutShip(Box::new(StoredShip { record: record.clone(), status })));
            let log = OutgoingLog { ship: id, epoch, dest, outcome: Outcome::Pending };
            fx.ops.push(StoreOp::PutOutgoing(transfer, log));
            self.outgoing.insert(transfer, Outgoing { dest, record, step: Step::Persisting });
            self.unsettled.insert(transfer);
            fx.gated.push(Gated::Offer(transfer));
        }
    }
}

impl Server {
    /// Phase 4.
    pub(super) fn handoffs(&mut self, t: WorldTime) {
        let Some(cell) = &mut self.cell else { return };
        let mut fx = Effects::default();
        cell.handoffs(t, &mut self.sim, &mut self.clients, &mut fx);
        self.outputs.extend(fx.outputs);
        for op in fx.ops {
            self.write(op);
        }
        for item in fx.gated {
            self.after_commit(item);
        }
        for ship in fx.arrived {
            self.arrived_unsteered(ship, t);
        }
    }

    /// Places the scene's ships inside this cell on a first start, once their ids are
    /// committed (phase 1).
    pub(super) fn seed_scene(&mut self) {
        let Some(cell) = &mut self.cell else { return };
        let lease = &mut self.clients.lease;
        if cell.seeded || lease.committed - lease.next < cell.spawns.len() as u64 {
            return;
        }
        let mut placed = Vec::new();
        for sp in std::mem::take(&mut cell.spawns) {
            let id = lease.take().expect("counted") as u32;
            let (x, y, heading) = sp.at;
            if self.sim.spawn_with_id(id, sp.class, x, y, heading).is_ok() {
                self.sim.set_input(id, sp.input);
                cell.epochs.insert(id, 0);
                placed.push(id);
            }
        }
        cell.seeded = true;
        let meta = cell.meta(&self.clients.lease);
        info!(ships = placed.len(), "scene ships placed");
        for id in placed {
            if let Some(record) = self.record_of(id) {
                self.write(StoreOp::PutShip(Box::new(StoredShip { record, status: ShipStatus::Owned })));
            }
        }
        self.write(StoreOp::PutMeta(meta));
    }
}

//! The server's core: one synchronous state machine that makes every decision, in the shape
//! of quinn-proto's `Connection`. It never touches a socket, a clock, a task, a file or the
//! environment (a test reads this folder's sources and checks).
//!
//! - [`Server::handle`]`(now, input)` takes one [`Input`]: a client connected, a message on
//!   its stream, a datagram, a disconnect, a deadline passed, a neighbour's message, a link
//!   up or failed, a store commit, a shutdown. `now` is the world time as the driver's clock
//!   reads it.
//! - [`Server::poll_output`] hands out what to do: a datagram or a stream message to a client,
//!   close a client, persist a batch, a message to a neighbour, migrate a client.
//! - [`Server::poll_timeout`] says when to call again with [`Input::Timeout`]: the next tick,
//!   or a transfer's or a client's timer.
//!
//! Game state changes in one place only, the tick (`tick.rs`), whose phases run in order:
//!
//! 1. apply the inputs received since the last tick (joins and leaves; the newest `seq` per
//!    ship);
//! 2. advance the simulation;
//! 3. resolve shots and world edits;
//! 4. handoffs (the grid's transfer protocol: [`transfer`]);
//! 5. snapshots: each client's ships in view within its byte budget ([`interest`]);
//! 6. persistence (one batch of everything this tick decided).
//!
//! Between ticks the core only queues inputs, answers clock pings, and runs the transfer
//! protocol's timers. The drivers are `crate::serve` (QUIC endpoint, connection tasks, the
//! store thread, the grid's link tasks) and the in-process harness of the tests, which runs
//! several cells and clients in virtual time.

pub mod ids;
pub mod interest;
pub mod limits;
pub mod link_message;
pub mod persist;
pub mod players;
pub mod record;
pub mod requests;
pub mod sessions;
pub mod transfer;

mod snapshots;
mod tick;
mod tokens;

use std::collections::VecDeque;
use std::net::SocketAddr;

use swell_shared::grid::{CellId, Grid};
use swell_shared::net::protocol::{ClientMessage, ServerMessage};
use swell_shared::scene::{OnDisconnect, Scene};
use swell_shared::WorldTime;

pub use self::ids::{BatchId, ClientId, Lease, TransferId};
pub use self::interest::Replication;
pub use self::limits::{Admission, Limits};
pub use self::link_message::LinkMessage;
pub use self::persist::{Batch, Incoming, Meta, Outcome, OutgoingLog, ShipStatus, StoreOp, StoredShip, StoredState};
pub use self::record::{ClassRecord, ShipRecord};
use crate::sim::Simulation;

use self::players::Unsteered;
use self::requests::Requests;
use self::sessions::Clients;
use self::transfer::Cell;

/// What the core is told.
#[derive(Debug, Clone)]
pub enum Input {
    /// A client's connection is up. `max_datagram` is the most bytes one datagram to it may
    /// carry.
    Connected {
        /// The connection.
        client: ClientId,
        /// Its address.
        remote: SocketAddr,
        /// The largest datagram it takes, bytes.
        max_datagram: usize,
    },
    /// A decoded, validated message on the client's stream (Hello, Fire, EditWorld).
    Request {
        /// The connection.
        client: ClientId,
        /// The message.
        message: ClientMessage,
    },
    /// A decoded, validated datagram (Ping, Input), and the world time it was read.
    Datagram {
        /// The connection.
        client: ClientId,
        /// The message.
        message: ClientMessage,
        /// When the driver read it (a pong's receive time).
        received: WorldTime,
    },
    /// Bytes from a client that did not decode or validate.
    Malformed {
        /// The connection.
        client: ClientId,
    },
    /// The client's stream carried a frame that does not decode or validate: the stream is
    /// unframed from there on, so the connection ends.
    Unframed {
        /// The connection.
        client: ClientId,
    },
    /// The client's stream writer has waited long for the client to read (or, `lost`, its
    /// queue overflowed and a message was dropped).
    StreamBlocked {
        /// The connection.
        client: ClientId,
        /// Whether a message was lost.
        lost: bool,
    },
    /// The client's stream writer is moving again.
    StreamDrained {
        /// The connection.
        client: ClientId,
    },
    /// The client's connection is gone.
    Disconnected {
        /// The connection.
        client: ClientId,
    },
    /// A deadline from [`Server::poll_timeout`] has passed.
    Timeout,
    /// A neighbour's message.
    Link {
        /// The neighbour.
        from: CellId,
        /// What it said.
        message: LinkMessage,
    },
    /// Our link to `cell` is up and authenticated.
    LinkUp {
        /// The neighbour.
        cell: CellId,
        /// The certificate its players' connections trust (DER), for migrating players.
        client_cert: Vec<u8>,
    },
    /// Our link to `cell` failed. `unsent` are the messages that never left this process: the
    /// neighbour provably never received them.
    LinkFailed {
        /// The neighbour.
        cell: CellId,
        /// Messages never handed to the transport.
        unsent: Vec<LinkMessage>,
    },
    /// The store committed every batch up to and including `batch`.
    Committed {
        /// The newest committed batch.
        batch: BatchId,
    },
    /// Stop serving: tell every client, save every ship.
    Shutdown {
        /// Why (at most 256 bytes).
        reason: String,
    },
}

/// What the core asks its driver to do.
#[derive(Debug, Clone, PartialEq)]
pub enum Output {
    /// Send these bytes (one encoded [`ServerMessage`]) as a datagram.
    Datagram {
        /// The connection.
        client: ClientId,
        /// The encoded message.
        bytes: Vec<u8>,
    },
    /// Send a message on the client's stream.
    Send {
        /// The connection.
        client: ClientId,
        /// The message.
        message: ServerMessage,
    },
    /// Close the client's connection.
    Close {
        /// The connection.
        client: ClientId,
        /// Why.
        reason: String,
    },
    /// Commit this batch (after every earlier one) and answer [`Input::Committed`].
    Persist(Batch),
    /// Send a message to a neighbour.
    Link {
        /// The neighbour.
        to: CellId,
        /// The message.
        message: LinkMessage,
    },
    /// The client's ship now belongs to `to`: tell the client (an `Event::Migrate` on its
    /// stream) to connect there with `resume_token`.
    Migrate {
        /// The connection.
        client: ClientId,
        /// The new owner.
        to: CellId,
        /// Where its players connect (`host:port`).
        addr: String,
        /// Its players' certificate (DER).
        cert_der: Vec<u8>,
        /// The token the new owner accepts.
        resume_token: u64,
        /// The ship.
        ship: u32,
    },
}

/// How a core runs.
#[derive(Debug, Clone)]
pub struct Config {
    /// The tick period, µs.
    pub tick_us: i64,
    /// Take world edits from clients.
    pub allow_world_edits: bool,
    /// Unix time (µs) of world time 0, for the Welcome.
    pub epoch_unix_us: i64,
    /// 32 secret random bytes: resume tokens are keyed hashes of a counter under them.
    pub secret: [u8; 32],
    /// What the core allows a peer.
    pub limits: Limits,
    /// The scene's rule for a ship whose player is gone.
    pub on_disconnect: OnDisconnect,
    /// What each client is sent: its view radius and its snapshot budget.
    pub replication: Replication,
    /// Run as one cell of a grid.
    pub cell: Option<CellConfig>,
}

/// A grid cell's settings.
#[derive(Debug, Clone)]
pub struct CellConfig {
    /// The grid.
    pub grid: Grid,
    /// This cell.
    pub cell: CellId,
    /// How often every owned ship is saved, µs (at most 1 s).
    pub save_interval_us: i64,
}

/// Shots fired and world edits taken and refused, for the status report.
#[derive(Debug, Default, Clone, Copy, PartialEq, Eq, serde::Serialize)]
pub struct RequestCounts {
    /// Shots fired.
    pub shots: u64,
    /// Shots refused (range, rate).
    pub shots_refused: u64,
    /// World edits taken.
    pub world_edits: u64,
    /// World edits refused.
    pub world_edits_refused: u64,
    /// Datagrams and frames that did not decode or validate.
    pub malformed: u64,
}

/// The tick's timing as the core sees it (its own duration only the driver can measure).
#[derive(Debug, Default, Clone, Copy, PartialEq, Eq)]
pub struct TickTiming {
    /// Ticks run.
    pub ticks: u64,
    /// Ticks skipped because the tick ran late.
    pub skipped: u64,
    /// The latest start of a tick after its world time, µs.
    pub late_max_us: i64,
    /// How late the last tick started, µs.
    pub last_late_us: i64,
}

/// Writes not yet handed out, and outputs that wait for a commit.
#[derive(Debug, Default)]
struct Persistence {
    /// Whether there is a store (a grid cell); without one nothing waits.
    enabled: bool,
    /// Writes decided since the last batch.
    ops: Vec<StoreOp>,
    /// The newest batch handed out.
    emitted: BatchId,
    /// The newest batch committed.
    committed: BatchId,
    /// Outputs and actions waiting for a batch to commit, in order.
    gated: VecDeque<(BatchId, Gated)>,
}

/// What waits for a commit.
#[derive(Debug)]
enum Gated {
    /// Send this.
    Output(Box<Output>),
    /// Send the offer of this transfer (its outgoing record is durable now).
    Offer(TransferId),
    /// A lease's new end is durable: (ship ids end, transfer sequence end).
    Leases(Option<u32>, Option<u64>),
    /// The end of this transfer of ours is durable.
    Settled(TransferId),
}

/// The state machine. See the module docs.
#[derive(Debug)]
pub struct Server {
    config: Config,
    sim: Simulation,
    /// The world as Welcomes send it (changes with world edits).
    world_toml: String,
    /// Index of the last tick run.
    k: i64,
    timing: TickTiming,
    clients: Clients,
    /// Players' ships nobody steers now, and since when.
    unsteered: Unsteered,
    requests: Requests,
    /// The grid's side of the core (transfers, leases, links), if this is a cell.
    cell: Option<Cell>,
    persist: Persistence,
    outputs: VecDeque<Output>,
    shutting_down: bool,
    /// Phase 5's shared predictions, kept from tick to tick (see [`snapshots::PredictionSlots`]).
    predictions: snapshots::PredictionSlots,
}

impl Server {
    /// A standalone server over `sim` (which holds the scene's ships), starting at `now`.
    /// Its ticks run on the same lattice as a grid's (multiples of the tick from the epoch),
    /// so world time is always a whole number of ticks.
    pub fn new(config: Config, sim: Simulation, world_toml: String, now: WorldTime) -> Server {
        let first_id = sim.next_id() as u64;
        let clients = Clients::new(&config.secret, Lease::unlimited(first_id, u32::MAX as u64), config.limits);
        Server::assemble(config, sim, world_toml, clients, Unsteered::new(), None, now)
    }

    /// A grid cell over `sim` (without ships), continuing from what its store holds
    /// (`stored`; empty on a first start, when the scene's ships inside the cell are placed
    /// as soon as the first ids are committed). Ticks run on the grid's lattice of world
    /// times (multiples of the tick from the epoch), so every cell steps a ship at the same
    /// instants. The first outputs are a batch with the new leases.
    pub fn restore(
        config: Config,
        mut sim: Simulation,
        scene: &Scene,
        world_toml: String,
        stored: StoredState,
        now: WorldTime,
    ) -> anyhow::Result<Server> {
        let cc = config.cell.clone().ok_or_else(|| anyhow::anyhow!("Server::restore needs a cell config"))?;
        let (cell, ships_lease, restored) = Cell::restore(&cc, scene, &mut sim, &stored)?;
        let mut clients = Clients::new(&config.secret, ships_lease, config.limits);
        let mut unsteered = Unsteered::new();
        for (ship, token) in restored {
            clients.tokens.insert(token, ship);
            if sim.ships().iter().any(|e| e.id == ship) {
                unsteered.insert(ship, (None, now)); // its player has the rule's grace to come back
            }
        }
        let mut server = Server::assemble(config, sim, world_toml, clients, unsteered, Some(cell), now);
        server.request_leases();
        server.flush();
        Ok(server)
    }

    /// The parts both constructors share. Tick `k` runs at world time `k * tick_us` (the
    /// grid's lattice from the epoch, a standalone server's too), so world time is always a
    /// whole number of ticks; the first tick is the next one after `now`. A cell persists.
    fn assemble(
        config: Config,
        sim: Simulation,
        world_toml: String,
        clients: Clients,
        unsteered: Unsteered,
        cell: Option<Cell>,
        now: WorldTime,
    ) -> Server {
        let k = now.as_micros().div_euclid(config.tick_us.max(1));
        let persist = Persistence { enabled: cell.is_some(), ..Persistence::default() };
        Server {
            config,
            sim,
            world_toml,
            k,
            timing: TickTiming::default(),
            clients,
            unsteered,
            requests: Requests::default(),
            cell,
            persist,
            outputs: VecDeque::new(),
            shutting_down: false,
            predictions: snapshots::PredictionSlots::default(),
        }
    }

    /// Takes one input at world time `now`.
    pub fn handle(&mut self, now: WorldTime, input: Input) {
        match input {
            Input::Connected { client, remote, max_datagram } => {
                let out = self.clients.connected(now, client, remote, max_datagram);
                self.outputs.extend(out);
            }
            Input::Request { client, message } => {
                let out = self.clients.request(now, client, message);
                self.outputs.extend(out);
            }
            Input::Datagram { client, message, received } => {
                let out = self.clients.datagram(client, message, received, now);
                self.outputs.extend(out);
            }
            Input::Malformed { client } => {
                self.requests.counts.malformed += 1;
                let out = self.clients.malformed(client, now);
                self.outputs.extend(out);
            }
            Input::Unframed { client } => {
                self.requests.counts.malformed += 1;
                let out = self.clients.unframed(client, now);
                self.outputs.extend(out);
            }
            Input::StreamBlocked { client, lost } => {
                let out = self.clients.blocked(client, lost, now);
                self.outputs.extend(out);
            }
            Input::StreamDrained { client } => self.clients.drained(client),
            Input::Disconnected { client } => self.clients.disconnected(client, now),
            Input::Timeout => self.timeout(now),
            Input::Link { from, message } => {
                if let Some(c) = &mut self.cell {
                    c.inbox.push((from, message));
                }
            }
            Input::LinkUp { cell, client_cert } => {
                if let Some(c) = &mut self.cell {
                    c.link_up(cell, client_cert);
                }
            }
            Input::LinkFailed { cell, unsent } => {
                if let Some(c) = &mut self.cell {
                    c.link_failed(cell, unsent);
                }
            }
            Input::Committed { batch } => self.committed(now, batch),
            Input::Shutdown { reason } => self.shutdown(&reason),
        }
    }

    /// Whether a connection attempt from `remote` may go on: caps per address and in all,
    /// handshakes in progress, and a Retry for an unproven address when loaded.
    pub fn admit(&mut self, now: WorldTime, remote: SocketAddr, validated: bool) -> Admission {
        if self.shutting_down {
            return Admission::Refuse("the server is shutting down");
        }
        self.clients.admit(now, remote, validated)
    }

    /// The next thing to do, if any.
    pub fn poll_output(&mut self) -> Option<Output> {
        self.outputs.pop_front()
    }

    /// When to call [`Server::handle`] with [`Input::Timeout`] next: the next tick, or an
    /// earlier timer.
    pub fn poll_timeout(&self) -> Option<WorldTime> {
        if self.shutting_down {
            return None;
        }
        let next_tick = self.tick_time(self.k + 1);
        let timers = [self.clients.next_deadline(), self.cell.as_ref().and_then(Cell::next_deadline)];
        Some(timers.into_iter().flatten().fold(next_tick, |a, b| a.min(b)))
    }

    fn tick_time(&self, k: i64) -> WorldTime {
        WorldTime::from_micros(k.saturating_mul(self.config.tick_us.max(1)))
    }

    fn timeout(&mut self, now: WorldTime) {
        if self.shutting_down {
            return;
        }
        for out in self.clients.expire(now) {
            self.outputs.push_back(out);
        }
        if let Some(c) = &mut self.cell {
            c.timers(now, &mut self.outputs);
        }
        if now >= self.tick_time(self.k + 1) {
            // The newest tick whose time has come; ticks between are skipped (the spring is
            // exact for any step, so a late tick steps the whole gap at once).
            let tick_us = self.config.tick_us.max(1);
            let due = now.as_micros().div_euclid(tick_us).max(self.k + 1);
            self.timing.skipped += (due - self.k - 1) as u64;
            self.k = due;
            let t = self.tick_time(due);
            self.timing.last_late_us = now.as_micros() - t.as_micros();
            self.timing.late_max_us = self.timing.late_max_us.max(self.timing.last_late_us);
            self.timing.ticks += 1;
            self.tick(t);
        }
    }

    /// Hands out the writes decided so far as one batch.
    fn flush(&mut self) {
        if !self.persist.enabled || self.persist.ops.is_empty() {
            return;
        }
        let id = BatchId(self.persist.emitted.0 + 1);
        self.persist.emitted = id;
        self.outputs.push_back(Output::Persist(Batch { id, ops: std::mem::take(&mut self.persist.ops) }));
    }

    /// Queues a write.
    fn write(&mut self, op: StoreOp) {
        if self.persist.enabled {
            self.persist.ops.push(op);
        }
    }

    /// Does `item` once everything decided so far is durable: at once when nothing waits.
    fn after_commit(&mut self, item: Gated) {
        let p = &mut self.persist;
        let frontier = if !p.ops.is_empty() { BatchId(p.emitted.0 + 1) } else { p.emitted };
        if p.enabled && frontier > p.committed {
            p.gated.push_back((frontier, item));
        } else {
            let now = self.sim.time();
            self.release(now, item);
        }
    }

    fn committed(&mut self, now: WorldTime, batch: BatchId) {
        if batch > self.persist.emitted {
            return; // a commit of a batch we never made: not ours to believe
        }
        self.persist.committed = self.persist.committed.max(batch);
        while self.persist.gated.front().is_some_and(|(b, _)| *b <= self.persist.committed) {
            let (_, item) = self.persist.gated.pop_front().expect("checked");
            self.release(now, item);
        }
    }

    fn release(&mut self, now: WorldTime, item: Gated) {
        match item {
            Gated::Output(out) => self.outputs.push_back(*out),
            Gated::Offer(t) => {
                if let Some(c) = &mut self.cell {
                    c.send_offer(now, t, &mut self.outputs);
                }
            }
            Gated::Settled(t) => {
                if let Some(c) = &mut self.cell {
                    c.settled(t);
                }
            }
            Gated::Leases(ships, transfers) => {
                if let Some(end) = ships {
                    self.clients.lease.committed_to(end as u64);
                }
                if let (Some(end), Some(c)) = (transfers, &mut self.cell) {
                    c.transfers.committed_to(end);
                }
            }
        }
    }

    /// Asks the store for new lease ends where fewer than half a block of ids is left.
    fn request_leases(&mut self) {
        let Some(cell) = &mut self.cell else { return };
        let ships = self.clients.lease.wants(cell.id_demand());
        let transfers = cell.transfers.wants(0);
        if ships.is_none() && transfers.is_none() {
            return;
        }
        let meta = cell.meta(&self.clients.lease);
        self.write(StoreOp::PutMeta(meta));
        self.after_commit(Gated::Leases(ships.map(|s| s as u32), transfers));
    }

    fn shutdown(&mut self, reason: &str) {
        if self.shutting_down {
            return;
        }
        for out in self.clients.shutdown(reason) {
            self.outputs.push_back(out);
        }
        self.save_all();
        self.flush();
        self.shutting_down = true;
    }

    /// The simulation (read only: only the tick changes it).
    pub fn sim(&self) -> &Simulation {
        &self.sim
    }

    /// Clients connected (whether welcomed or not).
    pub fn client_count(&self) -> usize {
        self.clients.len()
    }

    /// Requests handled.
    pub fn request_counts(&self) -> RequestCounts {
        self.requests.counts
    }

    /// The tick's timing so far.
    pub fn timing(&self) -> TickTiming {
        self.timing
    }

    /// This cell, if the core is one.
    pub fn cell_id(&self) -> Option<CellId> {
        self.cell.as_ref().map(|c| c.id)
    }

    /// Transfers this cell started that are not finished.
    pub fn transfers_in_flight(&self) -> usize {
        self.cell.as_ref().map_or(0, |c| c.outgoing.len())
    }

    /// Ships on their way out of this cell (in no simulation until their transfer ends).
    pub fn outgoing_ships(&self) -> Vec<u32> {
        self.cell.as_ref().map_or_else(Vec::new, |c| c.outgoing.values().map(|o| o.record.id).collect())
    }

    /// Whether [`Input::Shutdown`] was taken.
    pub fn is_shut_down(&self) -> bool {
        self.shutting_down
    }

    /// Whether every batch handed out is committed.
    pub fn is_durable(&self) -> bool {
        self.persist.ops.is_empty() && self.persist.committed >= self.persist.emitted
    }
}

#[cfg(test)]
mod tests;

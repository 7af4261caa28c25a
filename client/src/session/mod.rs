//! The client's session with the servers: one synchronous state machine, in the manner of
//! quinn-proto's `Connection`. It never touches a socket, a clock, a task, a file or the
//! environment: the current local time is passed in, and drivers do the I/O.
//!
//! ```text
//!             Input (with now)                        Output
//! driver ──► Session::handle ──► protocol decisions ──► poll_output()   ──► driver (bytes)
//!                                                  ──► poll_event()    ──► window / headless
//!                                                  ──► poll_timeout()  ──► driver's timer
//! ```
//!
//! - **Inputs** ([`Input`]): a connection is open (its stream too), a stream message, a
//!   datagram with the local time the driver received it, a malformed message (the driver
//!   could not decode or validate it), a connection closed, a local [`Command`] (helm and
//!   sail, a shot, a world edit, quit), and a timeout.
//! - **Outputs** ([`Output`]): connect to a [`Target`], a datagram or a stream message on a
//!   connection, close a connection. Every output names its connection ([`ConnId`]); every
//!   input from the network names the connection it came on, so what a server said before
//!   the client left it can never be taken for what the next server says.
//! - **Events** ([`Event`]) are what a driver shows or measures: joined, world changed,
//!   snapshots, clock samples, explosions, migrating, ended. The queue is bounded
//!   ([`MAX_PENDING_EVENTS`]; the oldest go first, counted in [`Counters::events_dropped`]).
//!
//! The protocol decisions live here: the Hello after the connection opens; the Welcome
//! checked (protocol version, world, seed; after a migration the same seed) within
//! [`HANDSHAKE_TIMEOUT_US`]; clock pings and
//! inputs at 10 Hz from the Welcome on, an input at once when the helm or sail changes;
//! shots and world edits on the stream, queued while no server has welcomed the client;
//! snapshots ordered by world time; on `Migrate`, a connection to the named server with the
//! token it names, the clock sync and the interpolation buffer kept (world time is one for
//! a grid), and the old connection closed once the new server has welcomed the client.
//!
//! Anything a server sends that does not fit (a message on the wrong channel or at the
//! wrong moment, a pong for no ping of ours, a world with another seed, a migration of
//! another ship, a snapshot far ahead of the synced clock) is counted ([`Counters`]) and
//! changes nothing.
//!
//! One session is one player. Sessions share nothing, so a process can drive many (a
//! swarm): each needs only its own driver link and its own `now`.

mod clock;
mod io;
mod predict;
mod replicas;
mod ships;
mod world;

#[cfg(test)]
mod tests;

use std::collections::VecDeque;

use swell_shared::buoyancy::ShipInput;
use swell_shared::net::clock::ClockSync;
use swell_shared::net::codec;
use swell_shared::net::packed::PackedError;
use swell_shared::net::protocol::{
    self, ClientHello, ClientMessage, ClockPing, Fire, ServerMessage, ShipState, Welcome, PROTOCOL_VERSION,
};
use swell_shared::net::validate::{Validate, MAX_ABS_POSITION_M, MAX_WORLD_TOML_BYTES};
use swell_shared::sea::BandChoice;
use swell_shared::WorldParams;

pub use io::{Command, Config, ConnId, Counters, End, Event, Explosion, Input, LocalTime, Output, Target};
pub use replicas::Posing;
pub use ships::Hull;

/// How long a server has, from the connect output, to welcome the client, us.
pub const HANDSHAKE_TIMEOUT_US: i64 = 20_000_000;
/// Shots and world edits held while no server has welcomed the client (the oldest go
/// first).
pub const MAX_QUEUED_REQUESTS: usize = 64;
/// Events held for a driver that has not taken them (the oldest go first).
pub const MAX_PENDING_EVENTS: usize = 4096;
/// How far ahead of the synced server time a snapshot may claim to be, us.
pub const MAX_SNAPSHOT_LEAD_US: i64 = 10_000_000;
/// The shortest time between two inputs sent to carry an ack (an ack covers the 32 ticks
/// before it, so a skipped one loses nothing), us.
pub const ACK_PERIOD_US: i64 = 50_000;

/// Where the session stands with its current connection.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Phase {
    /// Waiting for the driver to open the connection.
    Connecting,
    /// Hello sent, waiting for the Welcome.
    Hello,
    /// Welcomed: pings, inputs and requests flow.
    Joined,
    /// Over.
    Ended,
}

/// The client's session (see the module docs).
#[derive(Debug)]
pub struct Session {
    name: String,
    interp_delay_us: i64,
    phase: Phase,
    /// The connection joined or being joined, and its target.
    conn: ConnId,
    target: Target,
    /// The connection a migration is leaving: its snapshots and events still count until
    /// the new server's Welcome.
    leaving: Option<ConnId>,
    deadline: Option<LocalTime>,
    own_ship: Option<u32>,
    resume_token: Option<u64>,
    world: world::World,
    clock: clock::Clock,
    ships: ships::Ships,
    replicas: replicas::Replicas,
    prediction: predict::Prediction,
    /// The connection whose snapshots the receiver decodes (its server's ticks).
    decoding: Option<ConnId>,
    ack_sent: Option<LocalTime>,
    steer: (f32, f32),
    input_seq: u32,
    shots: u32,
    queued: VecDeque<ClientMessage>,
    outputs: VecDeque<Output>,
    events: VecDeque<Event>,
    counters: Counters,
}

impl Session {
    /// A session that connects to `config.target` first (its first output).
    pub fn new(config: Config, now: LocalTime) -> Self {
        let mut s = Session {
            name: config.name,
            interp_delay_us: config.interp_delay_us.max(0),
            phase: Phase::Connecting,
            conn: ConnId(0),
            target: config.target.clone(),
            leaving: None,
            deadline: Some(now.saturating_add_us(HANDSHAKE_TIMEOUT_US)),
            own_ship: None,
            resume_token: None,
            world: world::World::default(),
            clock: clock::Clock::default(),
            ships: ships::Ships::default(),
            replicas: replicas::Replicas::new(config.posing),
            prediction: predict::Prediction::default(),
            decoding: None,
            ack_sent: None,
            steer: (0.0, 0.0),
            input_seq: 0,
            shots: 0,
            queued: VecDeque::new(),
            outputs: VecDeque::new(),
            events: VecDeque::new(),
            counters: Counters::default(),
        };
        s.outputs.push_back(Output::Connect { conn: s.conn, target: config.target });
        s
    }

    /// Takes one input at local time `now`.
    pub fn handle(&mut self, now: LocalTime, input: Input) {
        if self.phase == Phase::Ended {
            return;
        }
        match input {
            Input::Connected { conn } => self.on_connected(conn),
            Input::Stream { conn, message } => {
                if self.admit(conn, &message) {
                    self.on_stream(now, conn, message);
                }
            }
            Input::Datagram { conn, message, received } => {
                if self.admit(conn, &message) {
                    self.on_datagram(conn, message, received);
                }
            }
            Input::Malformed { conn, error } => {
                if self.listens_to(conn) {
                    self.counters.malformed += 1;
                    tracing::debug!(%conn, error, "malformed message dropped");
                }
            }
            Input::Closed { conn, reason } => self.on_closed(conn, reason),
            Input::Command(c) => self.on_command(now, c),
            Input::Timeout => self.on_timeout(now),
        }
    }

    /// The next thing for the driver to do.
    pub fn poll_output(&mut self) -> Option<Output> {
        self.outputs.pop_front()
    }

    /// The next thing that happened.
    pub fn poll_event(&mut self) -> Option<Event> {
        self.events.pop_front()
    }

    /// When to hand the session an [`Input::Timeout`] (`None`: only inputs wake it).
    pub fn poll_timeout(&self) -> Option<LocalTime> {
        match self.phase {
            Phase::Joined => self.clock.next_ping(),
            Phase::Connecting | Phase::Hello => self.deadline,
            Phase::Ended => None,
        }
    }

    /// The world (`None` before the first Welcome).
    pub fn world(&self) -> Option<&WorldParams> {
        self.world.params()
    }

    /// Counts the worlds received: a renderer rebuilds its sea when it changes.
    pub fn world_version(&self) -> u64 {
        self.world.version()
    }

    /// Whether the server takes world edits.
    pub fn world_edits(&self) -> bool {
        self.world.edits()
    }

    /// The bands the server computes (its snapshots' sea heights are theirs).
    pub fn sea_bands(&self) -> &[BandChoice] {
        self.world.bands()
    }

    /// Unix time of the world's epoch, us.
    pub fn epoch_unix_us(&self) -> Option<i64> {
        self.world.epoch_unix_us()
    }

    /// The ship this client steers.
    pub fn own_ship(&self) -> Option<u32> {
        self.own_ship
    }

    /// The newest Welcome's resume token.
    pub fn resume_token(&self) -> Option<u64> {
        self.resume_token
    }

    /// The clock sync.
    pub fn clock(&self) -> &ClockSync {
        self.clock.sync()
    }

    /// The newest clock exchange's round trip, us.
    pub fn rtt_us(&self) -> Option<i64> {
        self.clock.rtt_us()
    }

    /// Server world time at `now`, us: the clock sync's, slewed and non-decreasing once it
    /// is locked; before the first pong the Welcome's time advanced by the local time since.
    pub fn server_time(&mut self, now: LocalTime) -> Option<i64> {
        self.clock.server_time(now)
    }

    /// The own ship now, predicted (see `predict.rs`): its newest state from the server
    /// sailed on to the synced server time under the orders given since, posed with the
    /// heave, pitch and roll of its newest pose on this client's sea. What a window draws for
    /// the player, so the helm answers at once; `None` before its first state.
    pub fn own_predicted(&mut self, now: LocalTime) -> Option<ShipState> {
        let t = self.clock.server_time(now)?;
        let own = self.own_ship?;
        let wind = swell_shared::buoyancy::Wind::of_world(self.world.params()?);
        let tick_us = self.ships.tick_us();
        let s = self.prediction.at(t, tick_us, self.replicas.sailing(), wind)?;
        let posed = self.ships.sample(own, t);
        let (sin, cos) = s.heading.sin_cos();
        Some(ShipState {
            id: own,
            position: [s.x, s.y, posed.map_or(0.0, |p| p.position[2])],
            velocity: [(s.speed * cos) as f32, (s.speed * sin) as f32, posed.map_or(0.0, |p| p.velocity[2])],
            heading: s.heading as f32,
            pitch: posed.map_or(0.0, |p| p.pitch),
            roll: posed.map_or(0.0, |p| p.roll),
            sea_height_m: posed.map_or(0.0, |p| p.sea_height_m),
        })
    }

    /// How far behind the served server time ships are shown, us.
    pub fn interp_delay_us(&self) -> i64 {
        self.interp_delay_us
    }

    /// The world time to show ships at: the server time at `now` less the delay.
    pub fn render_time(&mut self, now: LocalTime) -> Option<i64> {
        self.server_time(now).map(|t| t.saturating_sub(self.interp_delay_us))
    }

    /// The ships of the newest snapshot, in id order.
    pub fn ships(&self) -> &[u32] {
        self.ships.ids()
    }

    /// Ship `id` at world time `t_us`, from the interpolation buffer.
    pub fn ship_at(&self, id: u32, t_us: i64) -> Option<ShipState> {
        self.ships.sample(id, t_us)
    }

    /// A ship's hull (its class's, or a mid-sized default when the class is not known).
    pub fn hull(&self, id: u32) -> Hull {
        self.ships.hull(id)
    }

    /// What was counted and refused.
    pub fn counters(&self) -> &Counters {
        &self.counters
    }

    /// Whether inputs from `conn` still count; counts them stale if not.
    fn listens_to(&mut self, conn: ConnId) -> bool {
        let ok = conn == self.conn || self.leaving == Some(conn);
        if !ok {
            self.counters.stale += 1;
        }
        ok
    }

    /// Whether a decoded message from `conn` may go on: a connection listened to, and a
    /// message that validates (the driver validates too; the session does not rely on it).
    fn admit(&mut self, conn: ConnId, message: &ServerMessage) -> bool {
        if !self.listens_to(conn) {
            return false;
        }
        if let Err(e) = message.validate() {
            self.counters.malformed += 1;
            tracing::debug!(%conn, error = %e, "invalid message dropped");
            return false;
        }
        true
    }

    fn refuse(&mut self, conn: ConnId, why: &str) {
        self.counters.refused += 1;
        tracing::debug!(%conn, why, "message refused");
    }

    fn emit(&mut self, event: Event) {
        if self.events.len() >= MAX_PENDING_EVENTS {
            self.events.pop_front();
            self.counters.events_dropped += 1;
        }
        self.events.push_back(event);
    }

    fn on_connected(&mut self, conn: ConnId) {
        if conn != self.conn || self.phase != Phase::Connecting {
            self.counters.stale += 1;
            return;
        }
        self.phase = Phase::Hello;
        let hello = ClientHello {
            protocol_version: PROTOCOL_VERSION,
            client_name: self.name.clone(),
            resume_token: self.target.resume_token,
        };
        self.outputs.push_back(Output::Stream { conn, message: ClientMessage::Hello(hello) });
    }

    fn on_stream(&mut self, now: LocalTime, conn: ConnId, message: ServerMessage) {
        let current = conn == self.conn;
        match message {
            ServerMessage::Welcome(w) if current && self.phase == Phase::Hello => self.on_welcome(now, w),
            ServerMessage::Rejected { reason } if current && self.phase == Phase::Hello => {
                self.end(End::Rejected { reason });
            }
            ServerMessage::Event(e) if !current || self.phase == Phase::Joined => self.on_event(now, conn, e),
            ServerMessage::Welcome(_) | ServerMessage::Rejected { .. } | ServerMessage::Event(_) => {
                self.refuse(conn, "a stream message out of turn");
            }
            ServerMessage::Pong(_) | ServerMessage::Snapshot(_) => {
                self.refuse(conn, "a datagram's message on the stream")
            }
        }
    }

    fn on_welcome(&mut self, now: LocalTime, w: Welcome) {
        let changed = match self.world.welcome(&w) {
            Ok(changed) => changed,
            Err(reason) => return self.end(End::Failed { reason: format!("{}: {reason}", self.joining()) }),
        };
        if let Some(world) = changed {
            self.emit(Event::WorldChanged { from_us: w.server_time_us, world, sea_bands: w.sea_bands.clone() });
        }
        self.ships.welcome(&w);
        if let Some(world) = self.world.params() {
            self.replicas.welcome(&w, world);
        }
        self.decoding = Some(self.conn);
        self.clock.anchor(now, w.server_time_us);
        if let Some(old) = self.leaving.take() {
            self.outputs.push_back(Output::Close { conn: old, reason: "migrated".into() });
        }
        self.phase = Phase::Joined;
        self.deadline = None;
        self.own_ship = Some(w.your_ship);
        self.resume_token = Some(w.resume_token);
        self.emit(Event::Joined { conn: self.conn, ship: w.your_ship, resume_token: w.resume_token });
        while let Some(message) = self.queued.pop_front() {
            self.send_request(message);
        }
        self.clock.start(now);
        self.on_timeout(now);
    }

    fn on_event(&mut self, now: LocalTime, conn: ConnId, event: protocol::Event) {
        use protocol::Event as E;
        match event {
            E::Explosion { id, time_us, position, radius_m, energy_j } => {
                self.emit(Event::Explosion(Explosion { id, time_us, position, radius_m, energy_j }));
            }
            E::ShipClasses { ships } => {
                if !ships.iter().all(|s| self.ships.spawned(s.id, &s.class)) {
                    self.refuse(conn, "too many ships");
                }
                for s in ships.iter().filter(|s| self.ships.knows(s.id)) {
                    self.replicas.class_told(s.id, &s.class);
                }
            }
            // A removal overtaken by the ship's return (its whole state came as a datagram,
            // newer than the removal's tick) leaves the ship in the world.
            E::ShipRemoved { id, tick } => {
                if self.replicas.removed(id, tick) {
                    self.ships.removed(id);
                    self.emit(Event::ShipRemoved { id });
                }
            }
            E::WorldChanged { time_us, world_toml, sea_bands } => match self.world.change(&world_toml, &sea_bands) {
                Ok(world) => {
                    self.replicas.world_changed(time_us, world.clone(), &sea_bands);
                    self.emit(Event::WorldChanged { from_us: time_us, world, sea_bands })
                }
                Err(why) => self.refuse(conn, &why),
            },
            E::ServerShutdown { reason } if conn == self.conn => self.end(End::Shutdown { reason }),
            // The server a migration leaves may go away: the client is on its way.
            E::ServerShutdown { .. } => {}
            E::Migrate { addr, cert_der, resume_token, ship } => {
                if conn != self.conn {
                    self.refuse(conn, "a migration from a server being left");
                } else if Some(ship) != self.own_ship {
                    self.refuse(conn, "a migration of another ship");
                } else if addr.is_empty() || cert_der.is_empty() {
                    self.refuse(conn, "a migration without an address or a certificate");
                } else {
                    self.migrate(now, Target { addr, cert_der, resume_token: Some(resume_token) }, ship);
                }
            }
        }
    }

    /// Leaves for `target`: the clock and the buffer stay, pings and inputs pause until
    /// its Welcome, requests queue.
    fn migrate(&mut self, now: LocalTime, target: Target, ship: u32) {
        self.leaving = Some(self.conn);
        self.conn = ConnId(self.conn.0.wrapping_add(1));
        self.phase = Phase::Connecting;
        self.deadline = Some(now.saturating_add_us(HANDSHAKE_TIMEOUT_US));
        self.clock.stop();
        self.emit(Event::Migrating { ship, to: target.addr.clone() });
        self.target = target.clone();
        self.outputs.push_back(Output::Connect { conn: self.conn, target });
    }

    fn on_datagram(&mut self, conn: ConnId, message: ServerMessage, received: LocalTime) {
        match message {
            ServerMessage::Pong(p) => match self.clock.on_pong(&p, received) {
                Ok(sample) => self.emit(Event::ClockSample(sample)),
                Err(why) => self.refuse(conn, &why),
            },
            ServerMessage::Snapshot(s) => {
                if self.world.params().is_none() {
                    return self.refuse(conn, "a snapshot before the Welcome");
                }
                if self.decoding != Some(conn) {
                    // Another server's ticks: its baselines are not this receiver's.
                    self.counters.stale += 1;
                    return;
                }
                let lead =
                    self.clock.offset_us(received).map(|o| s.server_time_us as f64 - (received.as_micros() as f64 + o));
                if lead.is_some_and(|l| l > MAX_SNAPSHOT_LEAD_US as f64) {
                    return self.refuse(conn, "a snapshot far ahead of the synced clock");
                }
                let decoded = match self.replicas.decode(&s) {
                    Ok(d) => d,
                    // The same datagram twice, or one older than every baseline: no news.
                    Err(PackedError::Duplicate(_) | PackedError::Stale(_)) => {
                        self.counters.dropped_snapshots += 1;
                        return;
                    }
                    Err(e) => return self.refuse(conn, &e.to_string()),
                };
                if self.phase == Phase::Joined
                    && self.ack_sent.is_none_or(|t| received.as_micros().saturating_sub(t.as_micros()) >= ACK_PERIOD_US)
                {
                    self.ack_sent = Some(received);
                    self.send_input();
                }
                if let Some(own) = self.own_ship.and_then(|id| decoded.iter().find(|d| d.0 == id)) {
                    self.prediction.on_state(s.server_time_us, own.1);
                }
                let message = ServerMessage::Snapshot(s);
                let wire_bytes = codec::encode(&message).map_or(0, |b| b.len());
                let ServerMessage::Snapshot(s) = message else { unreachable!("built above") };
                let newest = self.ships.is_newest(s.server_time_us);
                let mut posed = if newest || self.replicas.flat() {
                    let posed = self.replicas.pose(s.tick, s.server_time_us, &decoded);
                    self.counters.unposed = self.replicas.unposed;
                    posed
                } else {
                    protocol::Snapshot { tick: s.tick, server_time_us: s.server_time_us, ships: Vec::new() }
                };
                let newest = match self.ships.push(&mut posed, newest) {
                    ships::Placed::Newest => {
                        self.counters.snapshots += 1;
                        true
                    }
                    ships::Placed::Late => {
                        self.counters.late_snapshots += 1;
                        false
                    }
                    ships::Placed::Dropped => {
                        self.counters.dropped_snapshots += 1;
                        return;
                    }
                };
                self.emit(Event::Snapshot { conn, snapshot: posed, decoded, probe: s.probe, wire_bytes, newest });
            }
            ServerMessage::Welcome(_) | ServerMessage::Rejected { .. } | ServerMessage::Event(_) => {
                self.refuse(conn, "a stream message in a datagram");
            }
        }
    }

    fn on_closed(&mut self, conn: ConnId, reason: String) {
        if self.leaving == Some(conn) {
            self.leaving = None;
        } else if conn != self.conn {
            self.counters.stale += 1;
        } else if self.phase == Phase::Joined {
            self.end(End::Lost { reason });
        } else {
            self.end(End::Failed { reason: format!("{}: {reason}", self.joining()) });
        }
    }

    fn on_command(&mut self, now: LocalTime, command: Command) {
        match command {
            Command::Steer { helm, sail } => {
                let clean = protocol::Input { seq: 0, helm, sail, ack: None }.sanitize();
                let steer = (clean.helm, clean.sail);
                if steer != self.steer {
                    self.steer = steer;
                    if self.phase == Phase::Joined {
                        self.send_input();
                        // It reaches the server half a round trip from now.
                        if let Some(t) = self.clock.server_time(now) {
                            let arrives = t.saturating_add(self.clock.rtt_us().unwrap_or(0) / 2);
                            let orders = ShipInput { helm: f64::from(steer.0), sail: f64::from(steer.1) };
                            self.prediction.on_steer(arrives, orders);
                        }
                    }
                }
            }
            Command::Fire { target } => {
                if target.iter().all(|x| x.is_finite() && x.abs() <= MAX_ABS_POSITION_M) {
                    self.shots = self.shots.wrapping_add(1);
                    self.request(ClientMessage::Fire(Fire { seq: self.shots, target }));
                } else {
                    self.counters.refused += 1;
                    tracing::debug!(?target, "shot at a point off the world refused");
                }
            }
            Command::EditWorld { world_toml } => {
                if world_toml.len() <= MAX_WORLD_TOML_BYTES {
                    self.request(ClientMessage::EditWorld { world_toml });
                } else {
                    self.counters.refused += 1;
                    tracing::debug!(bytes = world_toml.len(), "world edit over the size limit refused");
                }
            }
            Command::Quit => self.end(End::Quit),
        }
    }

    fn on_timeout(&mut self, now: LocalTime) {
        match self.phase {
            Phase::Connecting | Phase::Hello => {
                if self.deadline.is_some_and(|d| now >= d) {
                    let reason =
                        format!("{}: no Welcome within {} s", self.joining(), HANDSHAKE_TIMEOUT_US / 1_000_000);
                    self.end(End::Failed { reason });
                }
            }
            Phase::Joined => {
                if let Some(ping) = self.clock.ping(now) {
                    self.send_ping(ping);
                    self.send_input();
                }
            }
            Phase::Ended => {}
        }
    }

    fn send_ping(&mut self, ping: ClockPing) {
        self.outputs.push_back(Output::Datagram { conn: self.conn, message: ClientMessage::Ping(ping) });
    }

    fn send_input(&mut self) {
        self.input_seq = self.input_seq.wrapping_add(1);
        let input =
            protocol::Input { seq: self.input_seq, helm: self.steer.0, sail: self.steer.1, ack: self.replicas.ack() };
        self.outputs.push_back(Output::Datagram { conn: self.conn, message: ClientMessage::Input(input) });
    }

    /// A shot or a world edit: sent now if a server has welcomed the client, else queued.
    fn request(&mut self, message: ClientMessage) {
        if self.phase == Phase::Joined {
            return self.send_request(message);
        }
        if self.queued.len() >= MAX_QUEUED_REQUESTS {
            self.queued.pop_front();
            self.counters.requests_dropped += 1;
        }
        self.queued.push_back(message);
    }

    fn send_request(&mut self, message: ClientMessage) {
        self.counters.requests_sent += 1;
        self.outputs.push_back(Output::Stream { conn: self.conn, message });
    }

    /// What the session is doing while not joined, for error messages.
    fn joining(&self) -> String {
        match self.own_ship {
            Some(ship) => format!("migrating ship {ship} to {}", self.target.addr),
            None => format!("connecting to {}", self.target.addr),
        }
    }

    fn end(&mut self, end: End) {
        let reason = match &end {
            End::Quit => "bye",
            End::Shutdown { .. } => "server shutdown",
            End::Rejected { .. } => "rejected",
            End::Lost { .. } | End::Failed { .. } => "failed",
        };
        for conn in self.leaving.take().into_iter().chain([self.conn]) {
            self.outputs.push_back(Output::Close { conn, reason: reason.into() });
        }
        self.phase = Phase::Ended;
        self.deadline = None;
        self.clock.stop();
        self.emit(Event::Ended(end));
    }
}

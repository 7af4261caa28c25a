//! Client connections between ticks: admission (caps per address and in all, handshakes in
//! progress, Retry when loaded), what each message may do before the tick (a Hello waits for
//! phase 1, the newest input waits for phase 1, shots and world edits wait for phase 3, a
//! clock ping is answered at once), the rate limit on every kind of message and the abuse
//! score that ends a connection, and the deadline for a client that does not read its stream.
//!
//! A connection identifies its ship; nothing in a payload can.

use std::collections::{BTreeMap, BTreeSet, VecDeque};
use std::net::{IpAddr, SocketAddr};

use swell_shared::buoyancy::ShipInput;
use swell_shared::net::protocol::{ClientHello, ClientMessage, ClockPong, Event, ServerMessage};
use swell_shared::net::sorted::IdTable;
use swell_shared::net::{codec, packed};
use swell_shared::WorldTime;
use tracing::warn;

use super::ids::{ClientId, Lease};
use super::interest::Interest;
use super::limits::{Abuse, Admission, Bucket, Limits, LogGate, EDIT_RATE, INPUT_RATE, PING_RATE, SHOT_RATE};
use super::tokens::Tokens;
use super::Output;

/// How long a connection may take to say Hello, µs.
pub const HELLO_TIMEOUT_US: i64 = 5_000_000;
/// Shots and world edits a connection may have waiting for the next tick; more are dropped.
pub const MAX_QUEUED_REQUESTS: usize = 16;

/// Where a connection stands.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum State {
    /// Connected, no Hello yet.
    AwaitingHello { deadline: WorldTime },
    /// Its Hello waits for phase 1.
    Joining,
    /// Welcomed at `since`; steers `ship`.
    Playing { ship: u32, since: WorldTime },
    /// Refused, closed or moved on: its messages are ignored; the driver closes it.
    Done,
}

/// One connection.
#[derive(Debug)]
pub(super) struct Session {
    pub remote: SocketAddr,
    pub max_datagram: usize,
    pub state: State,
    /// The newest input `seq` taken on this connection.
    last_seq: Option<u32>,
    /// The newest input not yet applied.
    pub pending_input: Option<ShipInput>,
    /// Shots and world edits waiting for phase 3.
    requests: VecDeque<ClientMessage>,
    malformed: u64,
    inputs: Bucket,
    pings: Bucket,
    shots: Bucket,
    edits: Bucket,
    abuse: Abuse,
    /// Since when its stream has not been read.
    blocked_since: Option<WorldTime>,
    /// What it was sent of the ships in its view.
    pub interest: Interest,
    /// The ships whose classes it was told (in a `ShipClasses` before the first snapshot
    /// that carried each); a ship that leaves the world leaves the set.
    pub classes_told: IdTable<()>,
    /// Its packed snapshots' baselines and history.
    pub packed: packed::Sender,
    /// Whether a datagram of it was taken (a ping or an input): snapshots go only to a
    /// connection heard on the datagram path, so one that says Hello and vanishes, or whose
    /// datagrams never arrive, costs phase 5 nothing. A client sends a ping and an input as
    /// soon as it is welcomed.
    pub heard: bool,
}

impl Session {
    fn new(remote: SocketAddr, max_datagram: usize, now: WorldTime) -> Session {
        let deadline = WorldTime::from_micros(now.as_micros().saturating_add(HELLO_TIMEOUT_US));
        Session {
            remote,
            max_datagram,
            state: State::AwaitingHello { deadline },
            last_seq: None,
            pending_input: None,
            requests: VecDeque::new(),
            malformed: 0,
            inputs: Bucket::new(INPUT_RATE, now),
            pings: Bucket::new(PING_RATE, now),
            shots: Bucket::new(SHOT_RATE, now),
            edits: Bucket::new(EDIT_RATE, now),
            abuse: Abuse::new(now),
            blocked_since: None,
            interest: Interest::default(),
            classes_told: IdTable::default(),
            packed: packed::Sender::new(),
            heard: false,
        }
    }

    /// Whether phase 5 sends it snapshots: it plays, and was heard on the datagram path.
    pub fn served(&self) -> bool {
        self.heard && self.ship().is_some()
    }

    /// The ship it steers.
    pub fn ship(&self) -> Option<u32> {
        match self.state {
            State::Playing { ship, .. } => Some(ship),
            _ => None,
        }
    }
}

/// Session `s`'s earliest deadline, if it has one: its Hello due, or its blocked stream's
/// patience of `stall_us`.
fn deadline_of(s: &Session, stall_us: i64) -> Option<WorldTime> {
    if s.state == State::Done {
        return None;
    }
    let hello = match s.state {
        State::AwaitingHello { deadline } => Some(deadline),
        _ => None,
    };
    let stalled = s.blocked_since.map(|b| WorldTime::from_micros(b.as_micros().saturating_add(stall_us)));
    hello.into_iter().chain(stalled).min()
}

/// A player's ship whose connection ended: who steered it, and for how long.
#[derive(Debug, Clone, Copy)]
pub(super) struct Departure {
    pub ship: u32,
    pub address: IpAddr,
    pub played_us: i64,
}

/// Every connection, the tokens, and the ship id lease.
#[derive(Debug)]
pub(super) struct Clients {
    pub sessions: BTreeMap<ClientId, Session>,
    /// Admitted connections still in their handshake: their address and since when.
    handshakes: BTreeMap<ClientId, (IpAddr, WorldTime)>,
    next_client: u64,
    pub tokens: Tokens,
    /// Ship ids: committed before use (see [`Lease`]).
    pub lease: Lease,
    /// Hellos in the order they came, for phase 1.
    pub hellos: VecDeque<(ClientId, ClientHello)>,
    /// Players' ships whose connection ended since the last tick.
    pub departed: Vec<Departure>,
    /// New players placed so far (spreads their spawn points).
    pub players: u32,
    pub limits: Limits,
    pub log: LogGate,
    /// Sessions that may have a deadline: every one awaiting its Hello or with its stream
    /// blocked is here (put in where either begins); one with neither stays until the next
    /// [`Clients::expire`] takes it out.
    timed: BTreeSet<ClientId>,
}

impl Clients {
    pub fn new(secret: &[u8; 32], lease: Lease, limits: Limits) -> Clients {
        Clients {
            sessions: BTreeMap::new(),
            handshakes: BTreeMap::new(),
            next_client: 0,
            tokens: Tokens::new(secret),
            lease,
            hellos: VecDeque::new(),
            departed: Vec::new(),
            players: 0,
            limits,
            log: LogGate::default(),
            timed: BTreeSet::new(),
        }
    }

    pub fn len(&self) -> usize {
        self.sessions.len()
    }

    fn count_from(&self, ip: IpAddr) -> usize {
        self.sessions.values().filter(|s| s.remote.ip() == ip).count()
            + self.handshakes.values().filter(|(a, _)| *a == ip).count()
    }

    /// Why one more connection from `ip` would break a cap.
    fn over_cap(&self, ip: IpAddr) -> Option<&'static str> {
        if self.sessions.len() + self.handshakes.len() >= self.limits.max_clients {
            Some("the server is full")
        } else if self.count_from(ip) >= self.limits.max_clients_per_address {
            Some("too many connections from this address")
        } else {
            None
        }
    }

    /// Whether a connection attempt from `remote` may go on (see [`Admission`]);
    /// `validated` says whether its address is proven (it answered a Retry).
    pub fn admit(&mut self, now: WorldTime, remote: SocketAddr, validated: bool) -> Admission {
        let decision = if let Some(why) = self.over_cap(remote.ip()) {
            Admission::Refuse(why)
        } else if !validated && self.handshakes.len() >= self.limits.retry_above {
            Admission::Retry
        } else if self.handshakes.len() >= self.limits.max_handshakes {
            Admission::Refuse("too many handshakes in progress")
        } else {
            self.next_client += 1;
            let id = ClientId(self.next_client);
            self.handshakes.insert(id, (remote.ip(), now));
            Admission::Accept(id)
        };
        if let Admission::Refuse(why) = decision {
            if let Some(held) = self.log.allow("refused", now) {
                warn!(%remote, why, held_back = held, "connection refused");
            }
        }
        decision
    }

    /// The handshake of `client` is done (a connection the core never admitted, as the
    /// in-process harness makes them, is admitted here if the caps allow).
    pub fn connected(
        &mut self,
        now: WorldTime,
        client: ClientId,
        remote: SocketAddr,
        max_datagram: usize,
    ) -> Option<Output> {
        let admitted = self.handshakes.remove(&client).is_some();
        if !admitted && !self.sessions.contains_key(&client) {
            if let Some(why) = self.over_cap(remote.ip()) {
                return Some(Output::Close { client, reason: why.into() });
            }
            self.next_client = self.next_client.max(client.0);
        }
        if let std::collections::btree_map::Entry::Vacant(v) = self.sessions.entry(client) {
            v.insert(Session::new(remote, max_datagram, now));
            self.timed.insert(client); // it awaits its Hello
        }
        None
    }

    /// An offence of `client`: counted, and past the limit its connection ends.
    fn offend(&mut self, client: ClientId, now: WorldTime, what: &'static str) -> Option<Output> {
        let s = self.sessions.get_mut(&client)?;
        if !s.abuse.offend(now) || s.state == State::Done {
            return None;
        }
        if let Some(held) = self.log.allow("abusive", now) {
            warn!(%client, remote = %s.remote, last = what, held_back = held, "abusive client closed");
        }
        self.end(client);
        Some(Output::Close { client, reason: format!("too many bad or excess messages ({what})") })
    }

    /// A message on the client's stream.
    pub fn request(&mut self, now: WorldTime, client: ClientId, message: ClientMessage) -> Option<Output> {
        let s = self.sessions.get_mut(&client)?;
        match (message, s.state) {
            (ClientMessage::Hello(h), State::AwaitingHello { .. }) => {
                s.state = State::Joining;
                self.hellos.push_back((client, h));
                None
            }
            (m @ ClientMessage::Fire(_), State::Playing { .. }) if s.shots.take(now) => {
                (s.requests.len() < MAX_QUEUED_REQUESTS).then(|| s.requests.push_back(m));
                None
            }
            (m @ ClientMessage::EditWorld { .. }, State::Playing { .. }) if s.edits.take(now) => {
                (s.requests.len() < MAX_QUEUED_REQUESTS).then(|| s.requests.push_back(m));
                None
            }
            (_, State::Done) => None,
            // Over the rate, a second Hello, a request before the Welcome, a datagram-only
            // message on the stream.
            _ => self.offend(client, now, "stream"),
        }
    }

    /// A datagram; a pong goes out at once, stamped with the time the driver read the ping.
    pub fn datagram(
        &mut self,
        client: ClientId,
        message: ClientMessage,
        received: WorldTime,
        now: WorldTime,
    ) -> Option<Output> {
        let s = self.sessions.get_mut(&client)?;
        if s.state == State::Done {
            return None;
        }
        match message {
            ClientMessage::Ping(p) if s.pings.take(now) => {
                s.heard = true;
                let pong = ClockPong::reply(&p, received.as_micros(), now.as_micros().max(received.as_micros()));
                let bytes = codec::encode(&ServerMessage::Pong(pong)).ok()?;
                Some(Output::Datagram { client, bytes })
            }
            ClientMessage::Input(i) if s.inputs.take(now) => {
                s.heard = true;
                // An ack is news whatever the input's order: what it names was decoded.
                if let Some(ack) = i.ack {
                    s.packed.ack(ack);
                }
                if s.last_seq.is_none_or(|l| i.seq > l) && s.ship().is_some() {
                    s.last_seq = Some(i.seq);
                    let i = i.sanitize();
                    s.pending_input = Some(ShipInput { helm: i.helm as f64, sail: i.sail as f64 });
                }
                None
            }
            _ => self.offend(client, now, "datagram"),
        }
    }

    pub fn malformed(&mut self, client: ClientId, now: WorldTime) -> Option<Output> {
        let s = self.sessions.get_mut(&client)?;
        s.malformed += 1;
        if s.malformed.is_power_of_two() {
            if let Some(held) = self.log.allow("malformed", now) {
                warn!(%client, remote = %s.remote, malformed = s.malformed, held_back = held, "malformed datagram dropped");
            }
        }
        self.offend(client, now, "malformed")
    }

    /// A frame on the client's stream did not decode: nothing after it can be read, so the
    /// connection ends.
    pub fn unframed(&mut self, client: ClientId, now: WorldTime) -> Option<Output> {
        let s = self.sessions.get(&client)?;
        if s.state == State::Done {
            return None;
        }
        if let Some(held) = self.log.allow("unframed", now) {
            warn!(%client, remote = %s.remote, held_back = held, "a frame that does not decode: closed");
        }
        self.end(client);
        Some(Output::Close { client, reason: "a frame on its stream did not decode".into() })
    }

    /// The client's stream writer could not hand over a message within its patience
    /// (`lost`: the queue overflowed and a message was lost, so the client's view is broken).
    pub fn blocked(&mut self, client: ClientId, lost: bool, now: WorldTime) -> Option<Output> {
        let s = self.sessions.get_mut(&client)?;
        if lost {
            self.end(client);
            return Some(Output::Close { client, reason: "its stream queue overflowed".into() });
        }
        s.blocked_since.get_or_insert(now);
        self.timed.insert(client);
        None
    }

    pub fn drained(&mut self, client: ClientId) {
        if let Some(s) = self.sessions.get_mut(&client) {
            s.blocked_since = None;
        }
    }

    /// The connection is gone.
    pub fn disconnected(&mut self, client: ClientId, now: WorldTime) {
        self.handshakes.remove(&client);
        if let Some(s) = self.sessions.remove(&client) {
            if let State::Playing { ship, since } = s.state {
                let played_us = now.as_micros() - since.as_micros();
                self.departed.push(Departure { ship, address: s.remote.ip(), played_us });
            }
        }
    }

    /// Ends a session here (its ship, if any, departs); the driver closes the connection.
    pub fn end(&mut self, client: ClientId) {
        let Some(s) = self.sessions.get_mut(&client) else { return };
        if let State::Playing { ship, .. } = s.state {
            self.departed.push(Departure { ship, address: s.remote.ip(), played_us: 0 });
        }
        s.state = State::Done;
    }

    /// The earliest deadline: a Hello due, or a stalled stream's patience. Asked after every
    /// few messages the driver takes: it reads the sessions of [`Clients::timed`] (a few),
    /// not every session.
    pub fn next_deadline(&self) -> Option<WorldTime> {
        let stall = self.limits.stall_us;
        let next = self.timed.iter().filter_map(|c| self.sessions.get(c)).filter_map(|s| deadline_of(s, stall)).min();
        debug_assert_eq!(
            next,
            self.sessions.values().filter_map(|s| deadline_of(s, stall)).min(),
            "a deadline not timed"
        );
        next
    }

    /// Closes connections that did not say Hello in time, or leave their stream unread.
    pub fn expire(&mut self, now: WorldTime) -> Vec<Output> {
        let stall = self.limits.stall_us;
        let due: Vec<(ClientId, &'static str)> = self
            .timed
            .iter()
            .filter_map(|c| self.sessions.get(c).map(|s| (c, s)))
            .filter(|(_, s)| s.state != State::Done)
            .filter_map(|(c, s)| {
                if matches!(s.state, State::AwaitingHello { deadline } if deadline <= now) {
                    Some((*c, "no Hello in time"))
                } else if s.blocked_since.is_some_and(|b| b.as_micros().saturating_add(stall) <= now.as_micros()) {
                    Some((*c, "it does not read its stream"))
                } else {
                    None
                }
            })
            .collect();
        let out = due
            .into_iter()
            .map(|(client, reason)| {
                if let Some(held) = self.log.allow("expired", now) {
                    warn!(%client, reason, held_back = held, "connection closed");
                }
                self.end(client);
                Output::Close { client, reason: reason.into() }
            })
            .collect();
        // Those with no deadline now (welcomed, drained, ended or gone) leave the set.
        let sessions = &self.sessions;
        self.timed.retain(|c| sessions.get(c).and_then(|s| deadline_of(s, stall)).is_some());
        out
    }

    /// The shutdown event for every welcomed client.
    pub fn shutdown(&self, reason: &str) -> Vec<Output> {
        self.playing()
            .map(|(client, _)| Output::Send {
                client,
                message: ServerMessage::Event(Event::ServerShutdown { reason: reason.to_string() }),
            })
            .collect()
    }

    /// Welcomed connections and their ships.
    pub fn playing(&self) -> impl Iterator<Item = (ClientId, u32)> + '_ {
        self.sessions.iter().filter_map(|(c, s)| s.ship().map(|ship| (*c, ship)))
    }

    /// The connection that steers `ship`.
    pub fn steering(&self, ship: u32) -> Option<ClientId> {
        self.playing().find(|(_, s)| *s == ship).map(|(c, _)| c)
    }

    /// `message` to every welcomed client.
    pub fn broadcast(&mut self, message: &ServerMessage) -> Vec<Output> {
        let mut out = Vec::new();
        for (client, s) in &self.sessions {
            if s.ship().is_some() {
                out.push(Output::Send { client: *client, message: message.clone() });
            }
        }
        out
    }

    /// Ship `id` left the world (removed, or handed on): `ShipRemoved` to every welcomed
    /// client that was told of it, except `except`, and out of every connection's classes
    /// told and baselines. A client never told of a ship has nothing of it to drop, so a
    /// flood of ships that come and go costs each of them nothing.
    pub fn ship_left(&mut self, id: u32, except: Option<ClientId>) -> Vec<Output> {
        let mut out = Vec::new();
        for (client, s) in &mut self.sessions {
            if s.classes_told.remove(id).is_none() {
                continue;
            }
            let tick = s.packed.forget(id);
            if s.ship().is_some() && Some(*client) != except {
                let message = ServerMessage::Event(Event::ShipRemoved { id, tick });
                out.push(Output::Send { client: *client, message });
            }
        }
        out
    }

    /// Shots and world edits waiting, with the ship of the connection that sent them.
    pub fn take_requests(&mut self) -> Vec<(ClientId, u32, ClientMessage)> {
        let mut out = Vec::new();
        for (c, s) in &mut self.sessions {
            if let Some(ship) = s.ship() {
                out.extend(s.requests.drain(..).map(|m| (*c, ship, m)));
            }
        }
        out
    }

    /// The connection moved on with its ship (migrated): it steers nothing here now.
    pub fn release_ship(&mut self, ship: u32) {
        for s in self.sessions.values_mut() {
            if s.ship() == Some(ship) {
                s.state = State::Done;
            }
        }
    }
}

//! Phase 1 of the tick: players leave, join and steer.
//!
//! A player's ship whose connection ended follows the scene's rule
//! (`[server] on_disconnect`): removed at once, or kept for `keep_for_s` for its player to
//! resume it. A session shorter than [`MIN_PLAY_US`] earns no grace (a Hello and a vanish is
//! not a player), and an address keeps at most [`MAX_KEPT_PER_ADDRESS`] ships waiting, so
//! ships without a player never pile up. Scene ships, which no player ever steered, stay.
//!
//! A Hello with a token resumes the token's ship if nobody steers it, and hands out a fresh
//! token (the old one is retired and refused from then on). A token of a ship in use, or a
//! retired one, is refused; a token of a ship on its way to a neighbour waits for the
//! transfer's answer; a token of a ship handed on lately is sent on to its new owner; an
//! unknown one gets a new ship.

use std::collections::BTreeMap;
use std::net::IpAddr;

use swell_shared::buoyancy::ShipInput;
use swell_shared::net::protocol::{ClientHello, ServerMessage, ShipClassInfo, Welcome, PROTOCOL_VERSION};
use swell_shared::net::validate::check_version;
use swell_shared::scene::OnDisconnect;
use swell_shared::WorldTime;
use tracing::{info, warn};

use super::ids::ClientId;
use super::sessions::{Departure, State};
use super::{Output, Server, ShipStatus, StoreOp, StoredShip};

/// A session shorter than this earns its ship no grace, µs.
pub const MIN_PLAY_US: i64 = 5_000_000;
/// Ships kept for players of one address, at most (the oldest goes first).
pub const MAX_KEPT_PER_ADDRESS: usize = 16;

/// Players' ships that nobody steers, with the address of the player who left and since when.
pub(super) type Unsteered = BTreeMap<u32, (Option<IpAddr>, WorldTime)>;

/// What a Hello came to.
enum Join {
    /// Welcomed, refused or sent on.
    Done,
    /// Try again next tick (no ship id committed yet, or its ship is between cells).
    Wait,
}

impl Server {
    /// Phase 1: departures and the disconnect rule, joins, inputs.
    pub(super) fn apply_inputs(&mut self, t: WorldTime) {
        for d in std::mem::take(&mut self.clients.departed) {
            self.depart(t, d);
        }
        self.expire_kept(t);
        self.seed_scene();
        for _ in 0..self.clients.hellos.len() {
            let Some((client, hello)) = self.clients.hellos.pop_front() else { break };
            if let Join::Wait = self.join(t, client, &hello) {
                self.clients.hellos.push_back((client, hello));
            }
        }
        for s in self.clients.sessions.values_mut() {
            if let (Some(ship), Some(input)) = (s.ship(), s.pending_input.take()) {
                self.sim.set_input(ship, input);
            }
        }
    }

    fn depart(&mut self, t: WorldTime, d: Departure) {
        if self.clients.steering(d.ship).is_some() || !self.sim.ships().iter().any(|e| e.id == d.ship) {
            return;
        }
        // Its ship drifts to a stop.
        self.sim.set_input(d.ship, ShipInput::default());
        let keep = matches!(self.config.on_disconnect, OnDisconnect::KeepForS(s) if s > 0.0);
        if !keep || d.played_us < MIN_PLAY_US {
            return self.remove_ship(d.ship, "its player left");
        }
        self.unsteered.insert(d.ship, (Some(d.address), t));
        let mut mine: Vec<(WorldTime, u32)> =
            self.unsteered.iter().filter(|(_, (a, _))| *a == Some(d.address)).map(|(s, (_, at))| (*at, *s)).collect();
        mine.sort();
        while mine.len() > MAX_KEPT_PER_ADDRESS {
            let (_, oldest) = mine.remove(0);
            self.remove_ship(oldest, "its address keeps too many ships waiting");
        }
    }

    /// Removes kept ships whose grace is over.
    fn expire_kept(&mut self, t: WorldTime) {
        let grace_us = match self.config.on_disconnect {
            OnDisconnect::KeepForS(s) => (s * 1e6) as i64,
            OnDisconnect::Remove => 0,
        };
        let due: Vec<u32> = self
            .unsteered
            .iter()
            .filter(|(_, (_, since))| since.as_micros().saturating_add(grace_us) <= t.as_micros())
            .map(|(s, _)| *s)
            .collect();
        for ship in due {
            self.remove_ship(ship, "nobody came back for it");
        }
    }

    /// Takes a player's ship out of the world for good.
    pub(super) fn remove_ship(&mut self, ship: u32, why: &'static str) {
        self.unsteered.remove(&ship);
        if self.sim.remove(ship).is_none() {
            return;
        }
        self.clients.tokens.remove_ship(ship);
        if let Some(c) = &mut self.cell {
            c.epochs.remove(&ship);
        }
        self.write(StoreOp::RetireShip(ship));
        if let Some(held) = self.clients.log.allow("removed", self.sim.time()) {
            info!(ship, why, held_back = held, "ship removed");
        }
        let out = self.clients.ship_left(ship, None);
        self.outputs.extend(out);
    }

    /// A player's ship arrived (or came back) with nobody here steering it yet.
    pub(super) fn arrived_unsteered(&mut self, ship: u32, t: WorldTime) {
        if self.clients.tokens.token_of(ship).is_some() && self.clients.steering(ship).is_none() {
            self.unsteered.entry(ship).or_insert((None, t));
        }
    }

    fn join(&mut self, t: WorldTime, client: ClientId, hello: &ClientHello) -> Join {
        if !self.clients.sessions.get(&client).is_some_and(|s| s.state == State::Joining) {
            return Join::Done;
        }
        if let Err(e) = check_version(hello) {
            self.refuse(client, e.to_string());
            return Join::Done;
        }
        let token = hello.resume_token;
        if token.is_some_and(|tk| self.clients.tokens.is_retired(tk, t)) {
            self.refuse(client, "this resume token was used already".into());
            return Join::Done;
        }
        let token_ship = token.and_then(|tk| self.clients.tokens.ship_of(tk));
        if let Some(ship) = token_ship {
            if self.clients.steering(ship).is_some() {
                self.refuse(client, "this ship is in use".into());
                return Join::Done;
            }
            if self.cell.as_ref().is_some_and(|c| c.is_outgoing(ship)) {
                return Join::Wait; // between cells: the transfer's answer decides where it is
            }
        }
        if let (None, Some(tk), Some(c)) = (token_ship, token, &self.cell) {
            if let Some(out) = c.forwarded(tk, t).and_then(|(dest, ship)| c.migrate(client, dest, tk, ship)) {
                info!(%client, "a token of a ship handed on: sent on");
                self.outputs.push_back(out);
                self.clients.end(client);
                return Join::Done;
            }
        }
        let resumed = token_ship.filter(|s| self.sim.ships().iter().any(|e| e.id == *s));
        let ship = match resumed {
            Some(s) => s,
            None => match self.spawn_player() {
                Some(s) => s,
                None if self.clients.lease.exhausted() => {
                    self.refuse(client, "this server has no ship ids left".into());
                    return Join::Done;
                }
                None => return Join::Wait,
            },
        };
        self.unsteered.remove(&ship);
        let token = self.clients.tokens.rotate(ship, t);
        if let Some(record) = self.record_of(ship) {
            // The new token (and a new ship) survive a crash from the next commit on.
            self.write(StoreOp::PutShip(Box::new(StoredShip { record, status: ShipStatus::Owned })));
        }
        let welcome = self.welcome(ship, token);
        // Rate limited like every line a client can cause: a flood of joins would otherwise
        // format and write a line each inside the tick.
        if let Some(held) = self.clients.log.allow("welcomed", t) {
            info!(%client, ship, resumed = resumed.is_some(), name = %hello.client_name, held_back = held, "welcomed");
        }
        self.outputs.push_back(Output::Send { client, message: ServerMessage::Welcome(welcome) });
        // Nobody is told of the new ship here: each client that sees it is told its class
        // before the first snapshot that carries it (phase 5).
        // A resumed ship was played before: its grace does not start over.
        let since = if resumed.is_some() { WorldTime::from_micros(t.as_micros() - MIN_PLAY_US) } else { t };
        if let Some(s) = self.clients.sessions.get_mut(&client) {
            s.state = State::Playing { ship, since };
        }
        Join::Done
    }

    fn refuse(&mut self, client: ClientId, reason: String) {
        if let Some(held) = self.clients.log.allow("hello refused", self.sim.time()) {
            warn!(%client, reason, held_back = held, "hello refused");
        }
        self.clients.end(client);
        self.outputs.push_back(Output::Send { client, message: ServerMessage::Rejected { reason: reason.clone() } });
        self.outputs.push_back(Output::Close { client, reason });
    }

    /// A ship for a new player, from a committed id; None when no id is committed yet.
    fn spawn_player(&mut self) -> Option<u32> {
        let id = self.clients.lease.take()? as u32;
        let k = self.clients.players;
        self.clients.players += 1;
        let placed = match &self.cell {
            Some(c) => {
                let spawn = c.spawn_point();
                self.sim.spawn_player_at_with_id(id, spawn, k)
            }
            None => self.sim.spawn_player_with_id(id, k),
        };
        if let Err(e) = placed {
            warn!(error = %e, "a player's ship could not be placed");
            return None;
        }
        if let Some(c) = &mut self.cell {
            c.epochs.insert(id, 0);
        }
        Some(id)
    }

    /// The Welcome: the world and its classes, nothing per ship, so neither its size nor its
    /// cost grows with the world (a flood of joins costs the tick little). Which class each
    /// ship is comes on the stream before the first snapshot that carries it
    /// (`Event::ShipClasses`, phase 5).
    fn welcome(&self, ship: u32, token: u64) -> Welcome {
        let classes = self.sim.all_classes().iter().map(ShipClassInfo::from).collect();
        Welcome {
            protocol_version: PROTOCOL_VERSION,
            server_tick_hz: 1e6 / self.config.tick_us.max(1) as f64,
            world_toml: self.world_toml.clone(),
            seed: self.sim.world().seed,
            epoch_unix_us: self.config.epoch_unix_us,
            your_ship: ship,
            resume_token: token,
            server_time_us: self.sim.time().as_micros(),
            ship_classes: classes,
            sailing: self.sim.ship_params().0,
            spring: self.sim.ship_params().1,
            world_edits: self.config.allow_world_edits,
            sea_bands: self.sim.sea_bands(),
        }
    }
}

//! The ships a client poses itself: each packed snapshot decoded against what this client
//! acknowledged, and every ship in view posed on the client's own sea with the server's
//! plane fit and spring ([`Replica`]), sailed on by the shared sailing model between
//! updates. Nothing vertical crosses the wire: what the interpolation buffer holds is this
//! client's own reconstruction.
//!
//! The sea is a CPU sea of the server's bands (the Welcome's `sea_bands`), one per world
//! the servers described, each from the world time it holds; it is computed only at the
//! times of newest snapshots (10 a second at 10 Hz), and only with [`Posing::Sea`]. With
//! [`Posing::Flat`] (a load generator that runs hundreds of sessions) the ships are the
//! decoded sailing states at sea level, unposed.

use std::collections::HashMap;

use swell_shared::buoyancy::replica::Replica;
use swell_shared::buoyancy::{SailParams, ShipClass, SpringParams, Wind};
use swell_shared::net::packed::{PackedError, Receiver, SailCode};
use swell_shared::net::protocol::{PackedSnapshot, ShipState, Snapshot, Welcome};
use swell_shared::sea::cascade::FieldSet;
use swell_shared::sea::BandChoice;
use swell_shared::{SeaState, WorldParams, WorldTime};

/// How a session poses the ships it decodes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Posing {
    /// On its own CPU sea of the server's bands, with the server's plane fit and spring.
    #[default]
    Sea,
    /// Not at all: each ship at sea level, level, where its sailing state puts it.
    Flat,
}

/// A ship not updated for this long has left the view (the staleness bound of a full view
/// is seconds; a ship still in view comes again well within this), us.
pub const REPLICA_TIMEOUT_US: i64 = 10_000_000;

/// Worlds kept for snapshots older than the newest edit.
const MAX_SEAS: usize = 3;

#[derive(Debug)]
struct Tracked {
    replica: Replica,
    updated_us: i64,
}

/// A world from a time on, and its sea once a pose needed it.
#[derive(Debug)]
struct Sea {
    from_us: i64,
    world: WorldParams,
    bands: Vec<BandChoice>,
    sea: Option<SeaState>,
}

/// Decoding and posing (see the module docs).
#[derive(Debug, Default)]
pub(super) struct Replicas {
    posing: Posing,
    classes: HashMap<String, ShipClass>,
    class_of: HashMap<u32, String>,
    sailing: SailParams,
    spring: SpringParams,
    /// The current connection's receiver (tick numbers, and so baselines, are per server).
    receiver: Receiver,
    replicas: HashMap<u32, Tracked>,
    seas: Vec<Sea>,
    posed_us: Option<i64>,
    /// Ships posed at sea level because their class is unknown or the sea failed.
    pub(super) unposed: u64,
}

impl Replicas {
    pub(super) fn new(posing: Posing) -> Replicas {
        Replicas { posing, sailing: SailParams::default(), spring: SpringParams::default(), ..Default::default() }
    }

    /// How every ship sails (the Welcome's).
    pub(super) fn sailing(&self) -> &SailParams {
        &self.sailing
    }

    /// Whether ships are left unposed.
    pub(super) fn flat(&self) -> bool {
        self.posing == Posing::Flat
    }

    /// A Welcome (the first, or a migration's: a new server, so a new receiver) on `world`.
    /// Its classes are validated by the message's own validation.
    pub(super) fn welcome(&mut self, w: &Welcome, world: &WorldParams) {
        for c in &w.ship_classes {
            self.classes.insert(c.name.clone(), c.class());
        }
        (self.sailing, self.spring) = (w.sailing, w.spring);
        self.receiver = Receiver::new();
        if self.seas.last().is_none_or(|s| s.world != *world || s.bands != w.sea_bands) {
            self.world_changed(w.server_time_us, world.clone(), &w.sea_bands);
        }
    }

    pub(super) fn world_changed(&mut self, from_us: i64, world: WorldParams, bands: &[BandChoice]) {
        let from_us = if self.seas.is_empty() { i64::MIN } else { from_us };
        self.seas.retain(|s| s.from_us < from_us);
        self.seas.push(Sea { from_us, world, bands: bands.to_vec(), sea: None });
        if self.seas.len() > MAX_SEAS {
            self.seas.remove(0);
        }
    }

    pub(super) fn class_told(&mut self, id: u32, class: &str) {
        self.class_of.insert(id, class.to_string());
    }

    /// Ship `id` left the world after snapshot `tick`: its states of then and before are
    /// dropped, and, unless a newer one is held (the ship came back, its whole state ahead of
    /// the removal), its class and replica too. Gives whether the ship is gone.
    pub(super) fn removed(&mut self, id: u32, tick: u64) -> bool {
        if self.receiver.forget_through(id, tick) {
            return false;
        }
        self.class_of.remove(&id);
        self.replicas.remove(&id);
        true
    }

    /// Decodes `s`; on an error nothing changes.
    pub(super) fn decode(&mut self, s: &PackedSnapshot) -> Result<Vec<(u32, SailCode)>, PackedError> {
        self.receiver.decode(s.tick, s.server_time_us, &s.ships, &s.model(self.sailing))
    }

    /// The ack for the next input.
    pub(super) fn ack(&self) -> Option<swell_shared::net::packed::Ack> {
        self.receiver.ack()
    }

    /// Poses every ship in view at `t_us` (a newest snapshot's time), with `updates` from
    /// it: the posed snapshot for the interpolation buffer, its ships in id order.
    pub(super) fn pose(&mut self, tick: u64, t_us: i64, updates: &[(u32, SailCode)]) -> Snapshot {
        if self.posing == Posing::Flat {
            let ships = updates.iter().map(|&(id, c)| flat_state(id, &c)).collect();
            return Snapshot { tick, server_time_us: t_us, ships };
        }
        if self.posed_us.is_some_and(|p| t_us <= p) {
            return Snapshot { tick, server_time_us: t_us, ships: Vec::new() };
        }
        self.posed_us = Some(t_us);
        let Some(i) = self.seas.iter().rposition(|s| s.from_us <= t_us) else {
            return Snapshot { tick, server_time_us: t_us, ships: Vec::new() };
        };
        let Sea { world, bands, sea, .. } = &mut self.seas[i];
        let wind = Wind::of_world(world);
        if sea.is_none() {
            // The server's field set: every height a plane fit reads, in half the transforms.
            let built = if bands.is_empty() {
                world.all_bands().and_then(|all| SeaState::with_fields(world.clone(), &all, FieldSet::Displacement))
            } else {
                SeaState::with_fields(world.clone(), bands, FieldSet::Displacement)
            };
            match built {
                Ok(s) => *sea = Some(s),
                Err(e) => {
                    tracing::warn!(error = %e, "the client's sea could not be built: ships unposed");
                    self.unposed += updates.len() as u64;
                    let ships = updates.iter().map(|&(id, c)| flat_state(id, &c)).collect();
                    return Snapshot { tick, server_time_us: t_us, ships };
                }
            }
        }
        let sea = sea.as_mut().expect("built above");
        sea.update(WorldTime::from_micros(t_us));
        let sea: &SeaState = sea;
        let mut got: HashMap<u32, SailCode> = updates.iter().copied().collect();
        // Ships in view: advanced with their update, or sailed on; gone after the timeout.
        self.replicas.retain(|id, r| t_us - r.updated_us <= REPLICA_TIMEOUT_US || got.contains_key(id));
        for (id, r) in &mut self.replicas {
            let update = got.remove(id).map(|c| (c.state(), c.input()));
            if update.is_some() {
                r.updated_us = t_us;
            }
            r.replica.advance(t_us, update, wind, sea);
        }
        for (id, c) in got {
            let class = self.class_of.get(&id).and_then(|name| self.classes.get(name));
            let Some(class) = class else {
                // A datagram that overtook its class on the stream: posed from the next one.
                self.unposed += 1;
                continue;
            };
            match Replica::new(class.clone(), c.state(), c.input(), t_us, sea) {
                Ok(mut replica) => {
                    (replica.ship.sail_params, replica.ship.spring_params) = (self.sailing, self.spring);
                    self.replicas.insert(id, Tracked { replica, updated_us: t_us });
                }
                Err(_) => self.unposed += 1,
            }
        }
        let mut ships: Vec<ShipState> = self.replicas.iter().map(|(&id, r)| posed_state(id, &r.replica, sea)).collect();
        ships.sort_unstable_by_key(|s| s.id);
        Snapshot { tick, server_time_us: t_us, ships }
    }
}

/// A decoded state at sea level.
fn flat_state(id: u32, c: &SailCode) -> ShipState {
    let s = c.state();
    let (sin, cos) = s.heading.sin_cos();
    ShipState {
        id,
        position: [s.x, s.y, 0.0],
        velocity: [(s.speed * cos) as f32, (s.speed * sin) as f32, 0.0],
        heading: s.heading as f32,
        pitch: 0.0,
        roll: 0.0,
        sea_height_m: 0.0,
    }
}

/// A replica's pose as the buffer holds it (the sea height under it on this client's sea).
fn posed_state(id: u32, r: &Replica, sea: &SeaState) -> ShipState {
    let (p, s) = (r.pose(), &r.ship.sail);
    let (sin, cos) = s.heading.sin_cos();
    let mut h = [0.0];
    sea.water_heights(&[s.x], &[s.y], &mut h);
    ShipState {
        id,
        position: p.position,
        velocity: [(s.speed * cos) as f32, (s.speed * sin) as f32, r.ship.spring.velocity[2] as f32],
        heading: p.heading as f32,
        pitch: p.pitch as f32,
        roll: p.roll as f32,
        sea_height_m: h[0],
    }
}

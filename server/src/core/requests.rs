//! Phase 3 of the tick: shots and world edits, judged against the tick's world time.
//!
//! A shot carries at most [`FIRE_RANGE_M`] from its ship, at most one per
//! [`FIRE_INTERVAL_S`]; its explosion comes at the tick's time plus the flight at
//! [`SHOT_SPEED_MPS`], and every client hears of it. A world edit is taken only by a server
//! that allows them and is not a grid cell (every cell computes one world), keeps the seed,
//! and holds from just after this tick: this tick's snapshot was computed on the old sea.

use std::collections::BTreeMap;

use swell_shared::net::protocol::{ClientMessage, Event, Fire, ServerMessage};
use swell_shared::scene;
use swell_shared::WorldTime;
use tracing::{debug, info, warn};

use super::{RequestCounts, Server};

/// Farthest a shot carries, m.
pub const FIRE_RANGE_M: f64 = 600.0;
/// Shortest time between two shots of one ship, s.
pub const FIRE_INTERVAL_S: f64 = 1.0;
/// Speed of a shot in flight, m/s (the explosion comes at distance / speed after firing).
pub const SHOT_SPEED_MPS: f64 = 300.0;
/// A shot's splash: radius (m) and energy (J) of its explosion on the sea.
pub const SHOT_SPLASH: (f32, f32) = (6.0, 2.0e6);

/// The requests' own state.
#[derive(Debug, Default)]
pub(super) struct Requests {
    pub counts: RequestCounts,
    next_event: u64,
    last_shot: BTreeMap<u32, WorldTime>,
}

impl Requests {
    /// Forgets the shots that no longer hold a ship back: the map holds only the ships that
    /// fired within the last [`FIRE_INTERVAL_S`], not every ship that ever fired (a server that
    /// runs for weeks sees millions of ships come and go).
    fn forget_old_shots(&mut self, t: WorldTime) {
        let interval_us = (FIRE_INTERVAL_S * 1e6) as i64;
        self.last_shot.retain(|_, l| t.as_micros().saturating_sub(l.as_micros()) < interval_us);
    }
}

impl Server {
    /// Phase 3.
    pub(super) fn resolve_requests(&mut self, t: WorldTime) {
        self.requests.forget_old_shots(t);
        for (_client, ship, message) in self.clients.take_requests() {
            match message {
                ClientMessage::Fire(f) => self.fire(t, ship, f),
                ClientMessage::EditWorld { world_toml } => self.edit_world(t, world_toml),
                _ => {}
            }
        }
    }

    fn fire(&mut self, t: WorldTime, ship: u32, fire: Fire) {
        let Some(from) = self.sim.ships().iter().find(|e| e.id == ship).map(|e| [e.ship.sail.x, e.ship.sail.y]) else {
            return; // its ship is on its way to a neighbour
        };
        let r = &mut self.requests;
        let dist = ((fire.target[0] - from[0]).powi(2) + (fire.target[1] - from[1]).powi(2)).sqrt();
        // The table holds exactly the ships that fired within the interval before `t`
        // (`forget_old_shots` ran at this tick's time).
        let soon = r.last_shot.contains_key(&ship);
        // A NaN distance (from a non-finite target) is out of range too.
        if dist.is_nan() || dist > FIRE_RANGE_M || soon {
            r.counts.shots_refused += 1;
            debug!(ship, dist, soon, "shot refused");
            return;
        }
        r.last_shot.insert(ship, t);
        r.counts.shots += 1;
        let id = r.next_event;
        r.next_event += 1;
        info!(ship, event = id, x = fire.target[0], y = fire.target[1], "shot fired");
        let ev = ServerMessage::Event(Event::Explosion {
            id,
            time_us: t.add_secs(dist / SHOT_SPEED_MPS).as_micros(),
            position: fire.target,
            radius_m: SHOT_SPLASH.0,
            energy_j: SHOT_SPLASH.1,
        });
        let out = self.clients.broadcast(&ev);
        self.outputs.extend(out);
    }

    fn edit_world(&mut self, t: WorldTime, world_toml: String) {
        let refused = |s: &mut Server, why: &str| {
            s.requests.counts.world_edits_refused += 1;
            warn!(why, "world edit refused");
        };
        if !self.config.allow_world_edits {
            return refused(self, "this server does not take them (--allow-world-edits)");
        }
        if self.cell.is_some() {
            return refused(self, "a grid cell's world is the whole grid's");
        }
        let world = match scene::world_from_toml(&world_toml, "EditWorld.world_toml") {
            Ok(w) if w.seed == self.sim.world().seed => w,
            Ok(_) => return refused(self, "the seed is the world's and never changes"),
            Err(e) => return refused(self, &e.to_string()),
        };
        if let Err(e) = self.sim.set_world(world) {
            return refused(self, &format!("{e:#}"));
        }
        info!("world edited");
        self.requests.counts.world_edits += 1;
        self.world_toml = world_toml.clone();
        let ev = ServerMessage::Event(Event::WorldChanged {
            time_us: t.as_micros() + 1,
            world_toml,
            sea_bands: self.sim.sea_bands(),
        });
        let out = self.clients.broadcast(&ev);
        self.outputs.extend(out);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_shot_table_forgets_ships_once_their_interval_is_over() {
        let mut r = Requests::default();
        let at = |s: f64| WorldTime::from_micros((s * 1e6) as i64);
        for ship in 0..1000 {
            r.last_shot.insert(ship, at(10.0 + f64::from(ship) * 1e-3));
        }
        r.forget_old_shots(at(10.5));
        assert_eq!(r.last_shot.len(), 1000, "every ship fired within the last second");
        r.forget_old_shots(at(11.5));
        assert_eq!(r.last_shot.len(), 499, "ships 501 to 999 fired after 10.5 s");
        r.forget_old_shots(at(12.0));
        assert!(r.last_shot.is_empty(), "a second after the last shot nothing is held");
    }
}

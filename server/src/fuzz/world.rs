//! The `world_toml` target: world parameters as a client sends them in a world edit and a
//! server in its Welcome, into the server's simulation.

use swell_shared::net::validate::{Validate, MAX_WORLD_TOML_BYTES};
use swell_shared::scene;
use swell_shared::WorldTime;

use super::cell::{self, T0_US};
use crate::core::ShipRecord;
use crate::sim::Simulation;

/// `world_toml`: the text as world parameters (and as a scene file: the same validator, and
/// ship classes); a world that validates survives its TOML round trip exactly (a client
/// computes the sea of the text it is sent), and then replaces the world of a simulation
/// with a ship in it, which ticks, and whose ship and snapshot stay valid.
pub fn world_toml(data: &[u8]) {
    let Ok(text) = std::str::from_utf8(data) else { return };
    if text.len() > MAX_WORLD_TOML_BYTES {
        return; // the wire refuses it before anything parses it
    }
    let _ = scene::parse(text, "fuzz");
    let Ok(world) = scene::world_from_toml(text, "fuzz") else { return };
    let sent = scene::world_to_toml(&world).expect("a valid world encodes as TOML");
    let back = scene::world_from_toml(&sent, "round trip").unwrap_or_else(|e| panic!("{e}\n{sent}"));
    assert_eq!(back, world, "the world changed in its TOML round trip:\n{sent}");

    let start = WorldTime::from_micros(T0_US);
    let mut sim = Simulation::with_plan(&cell::scene(), start, cell::plan()).expect("the fuzz scene simulates");
    if sim.set_world(world).is_err() {
        return;
    }
    sim.tick(0.1);
    for e in sim.ships() {
        ShipRecord::of(e, 0, None).validate().unwrap_or_else(|e| panic!("a ship in the new world: {e}"));
    }
    sim.snapshot().validate().unwrap_or_else(|e| panic!("a snapshot of the new world: {e}"));
}

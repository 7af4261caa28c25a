//! The server's simulation: the sea and the ships it owns, advanced one tick at a time.

use swell_shared::buoyancy::{Ship, ShipInput, Wind};
use swell_shared::scene::Scene;
use swell_shared::{SeaState, WorldTime};

/// One ship and its standing orders.
#[derive(Debug)]
pub struct ShipEntity {
    /// Stable id within this server.
    pub id: u32,
    /// The simulated ship.
    pub ship: Ship,
    /// The input applied this tick.
    pub input: ShipInput,
}

/// Counters of the work done, for logs and plans.
#[derive(Debug, Default, Clone, Copy, serde::Serialize)]
pub struct WorkCounters {
    /// Ticks run.
    pub ticks: u64,
    /// Sea evaluations (one per tick with ships, or with a sea to serve).
    pub sea_updates: u64,
    /// Plane fits (one per ship per tick).
    pub buoyancy_fits: u64,
}

/// The authoritative world of one server.
#[derive(Debug)]
pub struct Simulation {
    sea: SeaState,
    ships: Vec<ShipEntity>,
    wind: Wind,
    time: WorldTime,
    tick: u64,
    counters: WorkCounters,
}

impl Simulation {
    /// Builds the world of a validated scene at world time `start`.
    pub fn new(scene: &Scene, start: WorldTime) -> anyhow::Result<Self> {
        let sea = SeaState::new(scene.world.clone())?;
        let mut ships = Vec::new();
        for (i, spawn) in scene.ships.iter().enumerate() {
            let class = scene.class_of(spawn).expect("validated scene").clone();
            let ship = Ship::new(class, spawn.x_m, spawn.y_m, spawn.heading_rad)?;
            ships.push(ShipEntity { id: i as u32, ship, input: spawn.input() });
        }
        // Ships sail in the local wind: the first spectrum's (the wind sea).
        let w = &scene.world.spectra[0];
        let wind = Wind { speed: w.wind_speed_mps, dir: w.wind_dir_rad };
        Ok(Simulation { sea, ships, wind, time: start, tick: 0, counters: WorkCounters::default() })
    }

    /// Advances by `dt` seconds. The phases, in order:
    ///
    /// 1. advance the clock (world time is integer microseconds);
    /// 2. inputs: standing orders, clamped (network inputs join here);
    /// 3. sample the sea: evaluate the cascades at the new time;
    /// 4. sail, fit planes and spring every ship against that sea.
    pub fn tick(&mut self, dt: f64) {
        self.time = self.time.add_secs(dt);
        self.tick += 1;
        self.counters.ticks += 1;
        for s in &mut self.ships {
            s.input = s.input.clamped();
        }
        if self.ships.is_empty() {
            return; // nothing to pose; the sea is a function of time for whoever asks
        }
        self.sea.update(self.time);
        self.counters.sea_updates += 1;
        let t = self.time.as_secs_f64();
        for s in &mut self.ships {
            s.ship.step(dt, s.input, self.wind, &self.sea, t);
            self.counters.buoyancy_fits += 1;
        }
    }

    /// The current world time.
    pub fn time(&self) -> WorldTime {
        self.time
    }

    /// Ticks run.
    pub fn tick_number(&self) -> u64 {
        self.tick
    }

    /// The ships.
    pub fn ships(&self) -> &[ShipEntity] {
        &self.ships
    }

    /// Work counters.
    pub fn counters(&self) -> WorkCounters {
        self.counters
    }
}

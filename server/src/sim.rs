//! The server's simulation: the sea and the ships it owns, advanced one tick at a time.

use rayon::prelude::*;
use swell_shared::buoyancy::{SailParams, Ship, ShipClass, ShipInput, SpringParams, Wind};
use swell_shared::net::protocol::{ShipState, Snapshot};
use swell_shared::planner::{self, Role, RolePlan};
use swell_shared::scene::Scene;
use swell_shared::sea::BandChoice;
use swell_shared::surface::WaterSurface;
use swell_shared::{SeaState, WorldTime};

/// One ship and its orders.
#[derive(Debug)]
pub struct ShipEntity {
    /// Stable id within this server.
    pub id: u32,
    /// The simulated ship.
    pub ship: Ship,
    /// The input applied from the next tick on.
    pub input: ShipInput,
    /// The water height under the ship's centre at the last tick, m.
    pub sea_height_m: f64,
    /// World time (us) of the ship's state. Every ship steps from its own time, so a ship
    /// handed over from another server (whose state is at that server's tick) continues
    /// exactly where it left off.
    pub time_us: i64,
}

/// Counters of the work done, for logs and plans: what actually ran, so a test can prove
/// that work the plan leaves out runs zero times.
#[derive(Debug, Default, Clone, Copy, serde::Serialize)]
pub struct WorkCounters {
    /// Ticks run.
    pub ticks: u64,
    /// Sea evaluations (one per tick with ships).
    pub sea_updates: u64,
    /// Band evaluations (one evolution and the plan's packed 2D transforms each: two on a
    /// server, which computes the displacement fields only).
    pub band_updates: u64,
    /// Packed 2D inverse transforms of the cascades (the plan's `transforms_per_step` a sea
    /// update).
    pub cascade_transforms: u64,
    /// Plane fits (one per ship per tick).
    pub buoyancy_fits: u64,
    /// Foam passes (a server draws nothing: always 0).
    pub foam_passes: u64,
    /// eWave steps (wakes are a client picture: always 0 on a server).
    pub ewave_steps: u64,
}

/// The largest significant wave height (4 standard deviations of the sea's height) a server
/// simulates, m: a tenth of the largest height the wire carries
/// ([`swell_shared::net::validate::MAX_ABS_SEA_HEIGHT_M`]), which is then 40 standard
/// deviations out. The stormiest seas measured are near 20 m; the scene's artistic
/// amplitude (up to 100) could make one of 300 m whose heights no snapshot carries (fuzz
/// finding, issue #14).
pub const MAX_SIGNIFICANT_HEIGHT_M: f64 = swell_shared::net::validate::MAX_ABS_SEA_HEIGHT_M / 10.0;

/// Refuses a sea whose heights the wire could not carry (see [`MAX_SIGNIFICANT_HEIGHT_M`]).
fn check_heights(sea: &SeaState) -> anyhow::Result<()> {
    let variance: f64 = sea.cascades().iter().map(|c| c.variance_expected()).sum();
    let hs = 4.0 * variance.sqrt();
    if hs.is_nan() || hs > MAX_SIGNIFICANT_HEIGHT_M {
        anyhow::bail!(
            "world.spectra: the sea's significant wave height would be {hs:.1} m, over the \
             {MAX_SIGNIFICANT_HEIGHT_M} m a server simulates (lower the amplitude or the wind)"
        );
    }
    Ok(())
}

/// The authoritative world of one server.
#[derive(Debug)]
pub struct Simulation {
    sea: SeaState,
    plan: RolePlan,
    /// The scene (for re-planning after a world edit), and whether the plan is the full one.
    scene: Scene,
    full: bool,
    ships: Vec<ShipEntity>,
    classes: Vec<ShipClass>,
    /// [`Self::all_classes`], kept as ships arrive (a Welcome names them for every join).
    all_classes: Vec<ShipClass>,
    wind: Wind,
    time: WorldTime,
    tick: u64,
    next_id: u32,
    counters: WorkCounters,
    batch: Batch,
}

/// The scratch of a tick's batched height queries, kept from tick to tick.
#[derive(Debug, Default)]
struct Batch {
    /// Every sample of every ship that steps, ship after ship (each ship's hull samples, then
    /// its centre).
    xs: Vec<f64>,
    ys: Vec<f64>,
    heights: Vec<f64>,
    /// Each ship's `(first point, points, dt)`; no points for a ship that waits this tick.
    spans: Vec<(usize, usize, f64)>,
}

/// Points of one task of the batched height queries, and the fewest points a tick hands to
/// the thread pool: a smaller batch runs on the ticking thread.
pub const BATCH_CHUNK: usize = 1024;

impl Simulation {
    /// Builds the world of a validated scene at world time `start`, computing what the
    /// planner says the server needs ([`swell_shared::planner`]).
    pub fn new(scene: &Scene, start: WorldTime) -> anyhow::Result<Self> {
        let plan = planner::plan_scene(scene, &planner::ClientView::default())?.server;
        Self::with_plan(scene, start, plan)
    }

    /// Builds the world of a validated scene computing everything: every band at the
    /// scene's sizes (what `--full` runs, the reference of the plan's agreement).
    pub fn full(scene: &Scene, start: WorldTime) -> anyhow::Result<Self> {
        let mut sim = Self::with_plan(scene, start, RolePlan::full(&scene.world, Role::Server)?)?;
        sim.full = true;
        Ok(sim)
    }

    /// Builds the world of a validated scene running `plan` (a server plan).
    pub fn with_plan(scene: &Scene, start: WorldTime, plan: RolePlan) -> anyhow::Result<Self> {
        let mut sim = Self::empty(scene, start, plan)?;
        for spawn in &scene.ships {
            let class = scene.class_of(spawn).expect("validated scene").clone();
            let id = sim.spawn(class, spawn.x_m, spawn.y_m, spawn.heading_rad)?;
            sim.set_input(id, spawn.input());
        }
        Ok(sim)
    }

    /// Replaces the world's parameters from the next tick on (an artist's edit in local
    /// mode): the scene is planned again, the sea rebuilt on the new plan's bands, and ships
    /// sail in the new wind; ships keep their state. On an error nothing changes.
    pub fn set_world(&mut self, world: swell_shared::WorldParams) -> anyhow::Result<()> {
        let mut scene = self.scene.clone();
        scene.world = world;
        let plan = if self.full {
            RolePlan::full(&scene.world, Role::Server)?
        } else {
            planner::plan_scene(&scene, &planner::ClientView::default())?.server
        };
        let sea = plan.sea(scene.world.clone())?;
        check_heights(&sea)?;
        self.wind = Wind::of_world(&scene.world);
        (self.sea, self.plan, self.scene) = (sea, plan, scene);
        Ok(())
    }

    /// The world's parameters.
    pub fn world(&self) -> &swell_shared::WorldParams {
        self.sea.world()
    }

    /// How every ship of this world sails and springs: the defaults (`Ship::new`; store and
    /// transfer records carry them). What a Welcome tells a client and what packed
    /// snapshots predict with.
    pub fn ship_params(&self) -> (SailParams, SpringParams) {
        (SailParams::default(), SpringParams::default())
    }

    /// The wind ships sail in.
    pub fn wind(&self) -> Wind {
        self.wind
    }

    /// The ship classes this world spawns from.
    pub fn classes(&self) -> &[ShipClass] {
        &self.classes
    }

    /// Every class a ship of this world can be: the scene's, the players' default when the
    /// scene has none, and any other class of a ship that has been in the world (one handed
    /// over by a neighbour), each once, by name. What a Welcome tells a client, so it can pose
    /// every ship it will see.
    pub fn all_classes(&self) -> &[ShipClass] {
        &self.all_classes
    }

    /// Adds `class` to [`Self::all_classes`] if no class of its name is there. A class stays
    /// when its last ship leaves: a Welcome that names one class more costs nothing, and
    /// classes never change.
    fn know_class(&mut self, class: &ShipClass) {
        if !self.all_classes.iter().any(|c| c.name == class.name) {
            self.all_classes.push(class.clone());
        }
    }

    /// The world of a validated scene at world time `start`, on the planner's bands, without
    /// the scene's ships (a grid cell places those it owns itself).
    pub fn without_ships(scene: &Scene, start: WorldTime) -> anyhow::Result<Self> {
        let plan = planner::plan_scene(scene, &planner::ClientView::default())?.server;
        Self::empty(scene, start, plan)
    }

    /// [`Simulation::without_ships`] on a plan already made for `scene` (the fuzz targets
    /// start thousands of cells of one scene, and plan it once).
    pub fn without_ships_planned(scene: &Scene, start: WorldTime, plan: RolePlan) -> anyhow::Result<Self> {
        Self::empty(scene, start, plan)
    }

    /// The world of `scene` running `plan`, with no ship yet.
    fn empty(scene: &Scene, start: WorldTime, plan: RolePlan) -> anyhow::Result<Self> {
        let sea = plan.sea(scene.world.clone())?;
        check_heights(&sea)?;
        // Ships sail in the local wind: the first spectrum's (the wind sea).
        let wind = Wind::of_world(&scene.world);
        Ok(Simulation {
            sea,
            plan,
            scene: scene.clone(),
            full: false,
            ships: Vec::new(),
            classes: scene.ship_classes.clone(),
            all_classes: if scene.ship_classes.is_empty() { vec![default_class()] } else { scene.ship_classes.clone() },
            wind,
            time: start,
            tick: 0,
            next_id: 0,
            counters: WorkCounters::default(),
            batch: Batch::default(),
        })
    }

    /// Sets the id the next spawned ship gets (a grid cell starts at its own range).
    pub fn set_next_id(&mut self, id: u32) {
        self.next_id = id;
    }

    /// The id the next spawned ship gets.
    pub fn next_id(&self) -> u32 {
        self.next_id
    }

    /// Adds a ship whose state is at world time `entity.time_us` (restored from a store or
    /// handed over by a neighbour); it steps from there at the next tick. Fails if the id is
    /// taken.
    pub fn insert(&mut self, entity: ShipEntity) -> anyhow::Result<()> {
        if self.ships.iter().any(|s| s.id == entity.id) {
            anyhow::bail!("ship {} is already here", entity.id);
        }
        self.know_class(&entity.ship.class);
        self.ships.push(entity);
        Ok(())
    }

    /// Takes a ship out of the world (handed to a neighbour).
    pub fn remove(&mut self, id: u32) -> Option<ShipEntity> {
        let i = self.ships.iter().position(|s| s.id == id)?;
        Some(self.ships.remove(i))
    }

    /// Adds a ship; returns its id.
    pub fn spawn(&mut self, class: ShipClass, x: f64, y: f64, heading: f64) -> anyhow::Result<u32> {
        let id = self.next_id;
        self.spawn_with_id(id, class, x, y, heading)?;
        self.next_id = self.next_id.max(id + 1);
        Ok(id)
    }

    /// Adds a ship with an id its caller chose (the core hands ids out from a committed
    /// lease). Fails if the id is taken.
    pub fn spawn_with_id(&mut self, id: u32, class: ShipClass, x: f64, y: f64, heading: f64) -> anyhow::Result<()> {
        if self.ships.iter().any(|s| s.id == id) {
            anyhow::bail!("ship {id} is already here");
        }
        let ship = Ship::new(class, x, y, heading)?;
        self.know_class(&ship.class);
        let time_us = self.time.as_micros();
        self.ships.push(ShipEntity { id, ship, input: ShipInput::default(), sea_height_m: 0.0, time_us });
        Ok(())
    }

    /// Adds a ship for a new player: the scene's first class (or a default sloop), placed on a
    /// ring around the origin so that players do not spawn on top of each other.
    pub fn spawn_player(&mut self) -> anyhow::Result<u32> {
        let id = self.next_id;
        self.spawn_player_with_id(id, id)?;
        self.next_id = self.next_id.max(id + 1);
        Ok(id)
    }

    /// [`Simulation::spawn_player`] for the `k`-th player, with id `id`.
    pub fn spawn_player_with_id(&mut self, id: u32, k: u32) -> anyhow::Result<()> {
        let class = self.classes.first().cloned().unwrap_or_else(default_class);
        let k = k as f64;
        let (r, a) = (60.0 + 15.0 * k, 2.399_963 * k); // golden angle
        self.spawn_with_id(id, class, r * a.cos(), r * a.sin(), a + std::f64::consts::FRAC_PI_2)
    }

    /// Adds a ship for the `k`-th new player of a grid cell at the cell's spawn point
    /// `(x, y, heading)`: each player starts 30 m behind the one before, along the heading.
    pub fn spawn_player_at(&mut self, at: (f64, f64, f64), k: u32) -> anyhow::Result<u32> {
        let id = self.next_id;
        self.spawn_player_at_with_id(id, at, k)?;
        self.next_id = self.next_id.max(id + 1);
        Ok(id)
    }

    /// [`Simulation::spawn_player_at`] with id `id`.
    pub fn spawn_player_at_with_id(&mut self, id: u32, at: (f64, f64, f64), k: u32) -> anyhow::Result<()> {
        let class = self.classes.first().cloned().unwrap_or_else(default_class);
        let (x, y, heading) = at;
        let back = 30.0 * k as f64;
        self.spawn_with_id(id, class, x - back * heading.cos(), y - back * heading.sin(), heading)
    }

    /// Sets a ship's input (clamped); false if there is no such ship.
    pub fn set_input(&mut self, id: u32, input: ShipInput) -> bool {
        match self.ships.iter_mut().find(|s| s.id == id) {
            Some(s) => {
                s.input = input.clamped();
                true
            }
            None => false,
        }
    }

    /// Advances to world time `t` (at least one microsecond later than now, else a no-op).
    /// The phases, in order:
    ///
    /// 1. advance the clock (world time is integer microseconds);
    /// 2. sample the sea: evaluate the cascades at the new time;
    /// 3. sail, fit planes and spring every ship against that sea;
    /// 4. measure the water height under every ship (sent in snapshots).
    pub fn advance_to(&mut self, t: WorldTime) {
        if t.as_micros() <= self.time.as_micros() {
            return;
        }
        self.time = t;
        self.tick += 1;
        self.counters.ticks += 1;
        if self.ships.is_empty() {
            return; // nothing to pose; the sea is a function of time for whoever asks
        }
        self.sea.update(t);
        self.counters.sea_updates += 1;
        let sea = self.sea.counters();
        self.counters.band_updates = sea.band_updates;
        self.counters.cascade_transforms = sea.transforms;
        let secs = t.as_secs_f64();
        // Every ship steps in three phases, each across the threads of the current rayon pool
        // (the global one, sized by `--threads`) once the batch has a chunk of points (a world
        // smaller than that runs on this thread: handing it to the pool costs more than the
        // work, and under load the pool's wake-ups wait for a core): sail and place the hull's samples (and the
        // centre, whose height the snapshot carries); the water height under every sample of
        // every ship in one batch; plane fit and spring. Every ship and every query reads only
        // the sea and its own inputs, and the batch answers each point as a single query does,
        // so the world is bitwise the same for any thread count (`server/tests/threads.rs`)
        // and the same as `Ship::step` on the sea.
        let (sea, wind, now) = (&self.sea, self.wind, t.as_micros());
        let Batch { xs, ys, heights, spans } = &mut self.batch;
        spans.clear();
        let mut total = 0;
        for s in &self.ships {
            // A ship handed over by a server that ticks ahead of us waits for our clock.
            let dt = (now - s.time_us) as f64 * 1e-6;
            let len = if dt.is_finite() && dt > 0.0 { s.ship.class.sample_count() + 1 } else { 0 };
            spans.push((total, len, dt));
            total += len;
        }
        xs.resize(total, 0.0);
        ys.resize(total, 0.0);
        heights.resize(total, 0.0);
        {
            let (mut xr, mut yr) = (&mut xs[..], &mut ys[..]);
            let mut parts = Vec::with_capacity(self.ships.len());
            for (s, &(_, len, dt)) in self.ships.iter_mut().zip(spans.iter()) {
                let (x, rest_x) = std::mem::take(&mut xr).split_at_mut(len);
                let (y, rest_y) = std::mem::take(&mut yr).split_at_mut(len);
                (xr, yr) = (rest_x, rest_y);
                parts.push((s, x, y, dt));
            }
            let sail = |(s, x, y, dt): &mut (&mut ShipEntity, &mut [f64], &mut [f64], f64)| {
                if x.is_empty() || !s.ship.sail(*dt, s.input, wind) {
                    return;
                }
                s.time_us = now;
                let n = x.len() - 1;
                s.ship.sample_positions(&mut x[..n], &mut y[..n]);
                (x[n], y[n]) = (s.ship.sail.x, s.ship.sail.y);
            };
            if total < BATCH_CHUNK {
                parts.iter_mut().for_each(sail);
            } else {
                parts.par_iter_mut().for_each(sail);
            }
        }
        if total < BATCH_CHUNK {
            sea.water_heights(xs, ys, heights);
        } else {
            xs.par_chunks(BATCH_CHUNK)
                .zip(ys.par_chunks(BATCH_CHUNK))
                .zip(heights.par_chunks_mut(BATCH_CHUNK))
                .for_each(|((x, y), h)| sea.water_heights(x, y, h));
        }
        let (xs, ys, heights) = (&xs[..], &ys[..], &heights[..]);
        let settle = |(s, &(start, len, dt)): (&mut ShipEntity, &(usize, usize, f64))| -> u64 {
            if len == 0 {
                return 0;
            }
            let (n, span) = (len - 1, start..start + len - 1);
            s.ship.settle(&xs[span.clone()], &ys[span.clone()], &heights[span], dt, secs);
            s.sea_height_m = heights[start + n];
            1
        };
        let fits: u64 = if total < BATCH_CHUNK {
            self.ships.iter_mut().zip(spans.iter()).map(settle).sum()
        } else {
            self.ships.par_iter_mut().zip(spans.par_iter()).map(settle).sum()
        };
        self.counters.buoyancy_fits += fits;
    }

    /// Advances by `dt` seconds (rounded to the microsecond).
    pub fn tick(&mut self, dt: f64) {
        self.advance_to(self.time.add_secs(dt));
    }

    /// The snapshot of this tick: every ship's pose and the sea height under it.
    pub fn snapshot(&self) -> Snapshot {
        let ships = self
            .ships
            .iter()
            .map(|s| {
                let p = &s.ship.pose;
                let (sin, cos) = s.ship.sail.heading.sin_cos();
                let v = s.ship.sail.speed;
                ShipState {
                    id: s.id,
                    position: p.position,
                    velocity: [(v * cos) as f32, (v * sin) as f32, s.ship.spring.velocity[2] as f32],
                    heading: p.heading as f32,
                    pitch: p.pitch as f32,
                    roll: p.roll as f32,
                    sea_height_m: s.sea_height_m,
                }
            })
            .collect();
        Snapshot { tick: self.tick, server_time_us: self.time.as_micros(), ships }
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

    /// The plan this server runs.
    pub fn plan(&self) -> &RolePlan {
        &self.plan
    }

    /// The bands the server computes and their sizes (sent in the Welcome).
    pub fn sea_bands(&self) -> Vec<BandChoice> {
        self.sea.band_choices()
    }

    /// The server's sea.
    pub fn sea(&self) -> &SeaState {
        &self.sea
    }
}

/// The water height under `(x, y)` as every process computes it for the snapshots' check:
/// [`WaterSurface::water_height`] of the sea (the robust query on the bilinear sea).
pub fn sea_height(sea: &SeaState, x: f64, y: f64) -> f64 {
    sea.water_height(x, y)
}

/// The default player class, the one the planner plans a ship-less scene's bands for.
fn default_class() -> ShipClass {
    planner::default_player_class()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Fuzz finding (`world_toml`): a swell at amplitude 80 made a sea of 300 m significant
    /// height, and a snapshot a sea height of -1425 m, beyond what the wire carries.
    #[test]
    fn a_sea_whose_heights_the_wire_cannot_carry_is_refused_and_nothing_changes() {
        let calm = swell_shared::scene::load(concat!(env!("CARGO_MANIFEST_DIR"), "/../scenes/calm_lake.toml"))
            .expect("the calm lake");
        let mut sim = Simulation::new(&calm, WorldTime::from_micros(0)).expect("the calm lake");
        let storm = swell_shared::scene::load(concat!(env!("CARGO_MANIFEST_DIR"), "/../scenes/storm.toml"))
            .expect("the storm scene");
        sim.set_world(storm.world.clone()).expect("the storm (Hs 13.6 m) is simulated");
        let text = include_str!("../../fuzz/regressions/world_toml/amplitude_80_swell_heights_beyond_the_wire");
        let wild = swell_shared::scene::world_from_toml(text, "finding").expect("it validates as a world");
        let e = sim.set_world(wild).expect_err("refused").to_string();
        assert!(e.contains("significant wave height") && e.contains("over the 100 m"), "{e}");
        assert_eq!(sim.world(), &storm.world, "a refused world changes nothing");
    }
}

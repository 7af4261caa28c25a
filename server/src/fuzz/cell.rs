//! A real core in a small world, driven in virtual time the way `crate::serve` drives it,
//! with the oracles every core-feeding target shares: whatever the input, every output is
//! acceptable to its receiver and every simulated ship stays a valid record.

use std::net::SocketAddr;
use std::sync::OnceLock;

use swell_shared::grid::{CellId, Grid, SHIP_ID_BITS};
use swell_shared::net::codec;
use swell_shared::net::protocol::{ClientHello, ClientMessage, ServerMessage, PROTOCOL_VERSION};
use swell_shared::net::validate::{decode_checked, Validate};
use swell_shared::planner::{self, RolePlan};
use swell_shared::scene::{self, Scene};
use swell_shared::WorldTime;

use crate::core::{
    CellConfig, ClientId, Config, Input, Meta, Output, Server, ShipRecord, ShipStatus, StoreOp, StoredShip, StoredState,
};
use crate::sim::{ShipEntity, Simulation};

/// One 16 x 16 band over shallow water and one small class: a tick costs microseconds.
pub const SCENE: &str = r#"
name = "Fuzz"
description = "A breeze over shallow water, one small band: cheap ticks for the fuzz targets."

[world]
seed = 11
depth_m = 8.0
choppiness = 0.5

[[world.spectra]]
wind_speed_mps = 9.0
wind_dir_rad = 0.0
fetch_m = 2000.0

[world.bands]
count = 1
largest_patch_m = 64.0
ratio = 5.23
n = 16

[[ship_classes]]
name = "sloop"
length_m = 18.0
beam_m = 5.5
draft_m = 2.0
mass_kg = 60000.0
layout = { kind = "grid", along = 4, across = 2 }

[[ships]]
class = "sloop"
x_m = 90.0
y_m = 0.0
sail = 1.0
"#;

/// Three 60 m cells in a row; the fuzzed core is the middle one, (1, 0).
pub const GRID: &str = r#"
[grid]
cols = 3
rows = 1
cell_size_m = 60.0
origin_m = [0.0, -30.0]
hysteresis_m = 1.5
epoch_unix_s = 1700000000.0

[[cell]]
x = 0
y = 0
addr = "127.0.0.1:4400"
link = "127.0.0.1:5400"

[[cell]]
x = 1
y = 0
addr = "127.0.0.1:4401"
link = "127.0.0.1:5401"
spawn = [100.0, 0.0, 0.0]

[[cell]]
x = 2
y = 0
addr = "127.0.0.1:4402"
link = "127.0.0.1:5402"
"#;

/// The tick, µs.
pub const TICK_US: i64 = 100_000;
/// World time of the first tick: a thousand seconds after the epoch, on the tick lattice.
pub const T0_US: i64 = 1_000_000_000;
/// The fuzzed cell and its neighbours.
pub const HERE: CellId = CellId { x: 1, y: 0 };
/// The neighbours of [`HERE`].
pub const NEIGHBOURS: [CellId; 2] = [CellId { x: 0, y: 0 }, CellId { x: 2, y: 0 }];
/// The first ship id of cell `index` of the grid.
pub fn first_id(index: usize) -> u32 {
    (index as u32) << SHIP_ID_BITS
}

/// The small scene, parsed once per process (parsing it for every input was a quarter of a
/// cell target's time).
pub fn scene() -> Scene {
    static SCENE_PARSED: OnceLock<Scene> = OnceLock::new();
    SCENE_PARSED.get_or_init(|| scene::parse(SCENE, "fuzz scene").expect("the fuzz scene is valid")).clone()
}

/// The server's plan of [`scene`], made once per process (planning is most of the cost of
/// starting a core on so small a sea).
pub fn plan() -> RolePlan {
    static PLAN: OnceLock<RolePlan> = OnceLock::new();
    PLAN.get_or_init(|| {
        planner::plan_scene(&scene(), &planner::ClientView::default()).expect("the fuzz scene plans").server
    })
    .clone()
}

/// The small grid, parsed once per process.
pub fn grid() -> Grid {
    static GRID_PARSED: OnceLock<Grid> = OnceLock::new();
    GRID_PARSED.get_or_init(|| Grid::parse(GRID, "fuzz grid").expect("the fuzz grid is valid")).clone()
}

/// A ship of the scene's class at `(x, y)`, sailing, at world time `time_us`.
pub fn entity(id: u32, x: f64, y: f64, time_us: i64) -> ShipEntity {
    let class = scene().ship_classes[0].clone();
    let mut ship = swell_shared::buoyancy::Ship::new(class, x, y, 0.0).expect("valid class");
    ship.sail.speed = 2.5;
    ship.time = time_us as f64 * 1e-6;
    let input = swell_shared::buoyancy::ShipInput { helm: 0.2, sail: 1.0 };
    ShipEntity { id, ship, input, sea_height_m: 0.1, time_us }
}

/// What the fuzzed cell's store holds at its start: two owned ships of its own, one well
/// inside, one past the hysteresis band in the east neighbour's cell (it is offered there at
/// the first tick, so transfers of ours are in flight for the fuzzed answers).
pub fn stored_state() -> StoredState {
    let mut s = StoredState { meta: Meta { seeded: true, ..Meta::default() }, ..StoredState::default() };
    let t = T0_US - TICK_US;
    for (id, x) in [(first_id(1) + 10_000, 90.0), (first_id(1) + 10_001, 122.0)] {
        let record = ShipRecord::of(&entity(id, x, 0.0, t), 3, Some(0xC0FFEE + id as u64));
        s.ships.insert(id, StoredShip { record, status: ShipStatus::Owned });
    }
    s
}

/// A core and its driver's view: the time, the connected client, the batches committed.
#[derive(Debug)]
pub struct Driven {
    /// The core.
    pub core: Server,
    /// Its world time.
    pub now: WorldTime,
    /// The player's connection.
    pub client: ClientId,
}

fn config(cell: Option<CellConfig>) -> Config {
    Config {
        tick_us: TICK_US,
        allow_world_edits: cell.is_none(),
        epoch_unix_us: 1_700_000_000_000_000,
        secret: [7; 32],
        limits: crate::core::Limits::default(),
        on_disconnect: Default::default(),
        replication: Default::default(),
        cell,
    }
}

impl Driven {
    /// A standalone server (world edits allowed) with one welcomed player.
    pub fn standalone() -> Driven {
        let scene = scene();
        let now = WorldTime::from_micros(T0_US);
        let sim = Simulation::with_plan(&scene, now, plan()).expect("the fuzz scene simulates");
        let world_toml = scene::world_to_toml(&scene.world).expect("encodes");
        let core = Server::new(config(None), sim, world_toml, now);
        Driven::joined(core, now)
    }

    /// The middle cell of the grid, restored from `stored`, both links up, with one welcomed
    /// player; `None` if the core refuses to start (a restore error is an answer, not a crash).
    pub fn cell(stored: StoredState) -> Option<Driven> {
        let scene = scene();
        let now = WorldTime::from_micros(T0_US);
        let sim = Simulation::without_ships_planned(&scene, now, plan()).expect("the fuzz scene simulates");
        let world_toml = scene::world_to_toml(&scene.world).expect("encodes");
        let cc = CellConfig { grid: grid(), cell: HERE, save_interval_us: 200_000 };
        let mut core = Server::restore(config(Some(cc)), sim, &scene, world_toml, stored, now).ok()?;
        for (i, n) in NEIGHBOURS.into_iter().enumerate() {
            core.handle(now, Input::LinkUp { cell: n, client_cert: vec![0x30, i as u8] });
        }
        Some(Driven::joined(core, now))
    }

    fn joined(core: Server, now: WorldTime) -> Driven {
        let mut d = Driven { core, now, client: ClientId(1) };
        d.drain();
        let remote = SocketAddr::from(([127, 0, 0, 1], 50_000));
        d.input(Input::Connected { client: d.client, remote, max_datagram: 1200 });
        let hello = ClientHello { protocol_version: PROTOCOL_VERSION, client_name: "fuzz".into(), resume_token: None };
        d.input(Input::Request { client: d.client, message: ClientMessage::Hello(hello) });
        // A ping, as a client's first datagram: snapshots go only to a connection heard on
        // the datagram path, and the drain checks every datagram the core sends.
        let ping = ClientMessage::Ping(swell_shared::net::protocol::ClockPing { client_send_us: 0, seq: 1 });
        d.input(Input::Datagram { client: d.client, message: ping, received: d.now });
        d.ticks(2);
        d
    }

    /// Hands the core one input and carries out what it asks.
    pub fn input(&mut self, input: Input) {
        self.core.handle(self.now, input);
        self.drain();
    }

    /// Runs the core up to and through its next `n` ticks (and any timer before them).
    pub fn ticks(&mut self, n: usize) {
        for _ in 0..n {
            let tick = self.core.timing().ticks;
            // A timer may come first; at most a few before the tick (they are spaced in time).
            for _ in 0..16 {
                let Some(at) = self.core.poll_timeout() else { return };
                self.now = self.now.max(at);
                self.input(Input::Timeout);
                if self.core.timing().ticks > tick {
                    break;
                }
            }
            self.check_ships();
        }
    }

    /// Carries out every output, checking that its receiver would take it; commits every
    /// batch at once.
    fn drain(&mut self) {
        while let Some(out) = self.core.poll_output() {
            match out {
                Output::Datagram { bytes, .. } => {
                    if let Err(e) = decode_checked::<ServerMessage>(&bytes) {
                        panic!("the core sent a datagram that a client refuses: {e}");
                    }
                }
                Output::Send { message, .. } => {
                    message
                        .validate()
                        .unwrap_or_else(|e| panic!("the core sent a stream message a client refuses: {e}"));
                    codec::encode(&message).unwrap_or_else(|e| panic!("a stream message does not encode: {e}"));
                }
                Output::Link { message, .. } => {
                    message
                        .validate()
                        .unwrap_or_else(|e| panic!("the core sent a link message a neighbour refuses: {e}"));
                    codec::encode(&message).unwrap_or_else(|e| panic!("a link message does not encode: {e}"));
                }
                Output::Migrate { addr, cert_der, .. } => {
                    assert!(addr.len() <= 256 && cert_der.len() <= 16 * 1024, "a migration a client refuses");
                }
                Output::Persist(batch) => {
                    for op in &batch.ops {
                        check_op(op);
                    }
                    self.core.handle(self.now, Input::Committed { batch: batch.id });
                }
                Output::Close { .. } => {}
            }
        }
    }

    /// Every ship the core simulates is a record that validates (finite, on the wire's range):
    /// one that is not could be neither saved, nor handed over, nor sent.
    pub fn check_ships(&self) {
        for e in self.core.sim().ships() {
            let record = ShipRecord::of(e, 0, None);
            if let Err(why) = record.validate() {
                panic!("hostile input left an invalid ship in the simulation: {why}");
            }
        }
    }
}

/// A store write encodes (the store fails a batch that does not) and its ship validates.
fn check_op(op: &StoreOp) {
    if let StoreOp::PutShip(s) = op {
        codec::encode(s.as_ref()).unwrap_or_else(|e| panic!("a ship row does not encode: {e}"));
        s.record.validate().unwrap_or_else(|e| panic!("the core wrote an invalid ship: {e}"));
    }
}

//! An in-process grid in virtual time, in the manner of quinn-proto's `Pair`: several cells
//! (each a [`Server`] core with a store model, [`StoredState`]) and players, joined by a
//! simulated network with latency, reordering, cut links and crashes. Nothing here sleeps
//! or touches a socket: a run of minutes of world time takes milliseconds.
//!
//! - A core's outputs are routed at once: datagrams and stream messages to players, batches
//!   to its store (committed in order after a random delay, then answered with
//!   `Committed`), link messages to the neighbour (delivered after a random latency, so
//!   messages can overtake each other, or lost if the link is cut or the neighbour dead).
//! - A crash drops a core with everything not committed and every message in flight to it;
//!   a restart rebuilds the core from its store's committed state alone.
//! - [`Net::check`] asserts the invariants after every step: every ship that was ever
//!   durable has exactly one owner in the committed stores (unless the disconnect rule
//!   retired it, `StoreOp::RetireShip`: then it has none, by decision); no ship is simulated by two
//!   cores; no ship id is ever issued twice.

use std::cmp::Reverse;
use std::collections::{BTreeMap, BTreeSet, BinaryHeap};

use swell_server::core::{
    CellConfig, ClientId, Config, Incoming, Input, Limits, LinkMessage, Output, Server, ShipStatus, StoreOp,
    StoredState,
};
use swell_server::sim::Simulation;
use swell_shared::grid::{CellId, Grid};
use swell_shared::net::codec;
use swell_shared::net::protocol::{
    ClientHello, ClientMessage, Event, Input as ShipInputMsg, ServerMessage, PROTOCOL_VERSION,
};
use swell_shared::scene::{self, Scene};
use swell_shared::WorldTime;

/// A small, cheap world: one 16 x 16 band over shallow water, a steady breeze to the east.
pub const SCENE: &str = r#"
name = "Harness"
description = "A breeze over shallow water, one small band: cheap ticks for the in-process grid."

[world]
seed = 11
depth_m = 8.0
choppiness = 0.5

[[world.spectra]]
label = "breeze"
wind_speed_mps = 9.0
wind_dir_rad = 0.0
fetch_m = 2000.0
gamma = 3.3
amplitude = 1.0
spreading = { model = "donelan-banner" }

[world.bands]
count = 1
largest_patch_m = 64.0
ratio = 5.23
n = 16
"#;

/// The tick, µs (10 Hz, as the server runs by default).
pub const TICK_US: i64 = 100_000;
/// A cell's side, m.
pub const CELL_M: f64 = 60.0;

pub fn ms(t: i64) -> WorldTime {
    WorldTime::from_micros(t * 1000)
}

/// SplitMix64: the harness's own randomness, from one seed.
#[derive(Debug, Clone)]
pub struct Rng(u64);

impl Rng {
    pub fn new(seed: u64) -> Rng {
        Rng(seed)
    }
    pub fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        swell_shared::hash::mix64(self.0)
    }
    /// Uniform in `lo..hi` (µs or counts).
    pub fn range(&mut self, lo: i64, hi: i64) -> i64 {
        lo + (self.next() % (hi - lo).max(1) as u64) as i64
    }
}

/// Where the network is cut or slow.
#[derive(Debug, Clone, Copy)]
pub struct Faults {
    /// Link latency, µs.
    pub latency_us: (i64, i64),
    /// Store commit delay, µs.
    pub commit_us: (i64, i64),
}

impl Default for Faults {
    fn default() -> Self {
        Faults { latency_us: (500, 30_000), commit_us: (200, 20_000) }
    }
}

#[derive(Debug)]
enum Ev {
    /// An input for a cell's core (dropped if the cell restarted or died since).
    ToCore { cell: usize, life: u32, input: Input },
    /// The store of `cell` commits its oldest pending batch.
    Commit { cell: usize, life: u32 },
    /// A cell's timer.
    Timer { cell: usize, life: u32, generation: u64 },
    /// Every player sends its input.
    PlayerTick,
}

/// One cell: its core (None while dead), its store's committed state, and the batches handed
/// to the store and not committed yet.
pub struct Node {
    pub id: CellId,
    pub core: Option<Server>,
    pub store: StoredState,
    pending: Vec<swell_server::core::Batch>,
    life: u32,
    timer_generation: u64,
    timer_at: Option<WorldTime>,
    /// A fault to spring at a precise point of the protocol (once).
    pub trap: Option<Trap>,
    /// Batches committed, for the tests.
    pub commits: u64,
}

/// A fault at a precise point of the transfer protocol.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Trap {
    /// The destination dies when an offer arrives, before it handles (or persists) it.
    CrashOnOffer,
    /// The destination dies right after its store commits an acceptance, before it acks.
    CrashAfterAcceptCommit,
    /// The source dies right after its offer leaves.
    CrashAfterOfferSent,
    /// When an offer arrives, the link back to its source is cut (the answer is lost).
    CutRepliesOnOffer,
    /// The link to the destination fails just as the source sends its offer.
    CutOnOfferSent,
}

/// A player: a connection to one cell at a time.
#[derive(Debug, Clone)]
pub struct Player {
    pub at: Option<(usize, ClientId, u32)>,
    pub ship: Option<u32>,
    pub token: Option<u64>,
    pub helm: f32,
    pub sail: f32,
    seq: u32,
    pub welcomes: u32,
    pub migrations: u32,
    pub refusals: u32,
    pub snapshots: u64,
    pub shutdown: bool,
    /// Keeps its connection to the source open when told to migrate, as a real client does
    /// until it hangs up (see [`Net::hang_up_source`]); by default it hangs up at once.
    pub linger: bool,
    /// Connects to the destination when told to migrate (true by default); one that does not
    /// leaves its ship to arrive with nobody steering it.
    pub follows: bool,
    /// The source's connection it keeps open: cell and client.
    pub lingering: Option<(usize, ClientId)>,
    /// Datagrams and messages the source sent on that connection after the Migrate.
    pub after_migrate: u64,
}

/// The whole grid.
pub struct Net {
    pub now: WorldTime,
    pub grid: Grid,
    scene: Scene,
    world_toml: String,
    pub nodes: Vec<Node>,
    pub players: Vec<Player>,
    queue: BinaryHeap<Reverse<(WorldTime, u64)>>,
    events: BTreeMap<u64, Ev>,
    seq: u64,
    next_client: u64,
    /// Directed links cut by the test: (from, to).
    pub cut: BTreeSet<(usize, usize)>,
    /// Links the cores were told are up: (from, to).
    up: BTreeSet<(usize, usize)>,
    pub rng: Rng,
    pub faults: Faults,
    /// Every ship id that was ever durable (in some committed store).
    pub durable_ever: BTreeSet<u32>,
    issued_ever: BTreeSet<u32>,
    present_prev: BTreeSet<u32>,
    /// Link messages delivered and lost, for the tests.
    pub delivered: u64,
    pub lost: u64,
}

/// A grid of `cols` x 1 cells of [`CELL_M`], boundaries at x = k * CELL_M, spawns near the
/// east edge of each cell facing east.
pub fn grid_text(cols: u32) -> String {
    let mut t = format!(
        "[grid]\ncols = {cols}\nrows = 1\ncell_size_m = {CELL_M}\norigin_m = [0.0, {}]\nhysteresis_m = 1.5\nepoch_unix_s = 1700000000.0\n",
        -CELL_M / 2.0
    );
    for x in 0..cols {
        let spawn_x = (x as f64 + 1.0) * CELL_M - 4.0;
        t += &format!(
            "[[cell]]\nx = {x}\ny = 0\naddr = \"127.0.0.1:{}\"\nlink = \"127.0.0.1:{}\"\nspawn = [{spawn_x}, 0.0, 0.0]\n",
            4400 + x,
            5400 + x
        );
    }
    t
}

impl Net {
    /// A grid of `cols` cells, all started at world time 1000 s.
    pub fn new(cols: u32, seed: u64) -> Net {
        Net::with_scene(cols, seed, SCENE)
    }

    pub fn with_scene(cols: u32, seed: u64, scene_text: &str) -> Net {
        let grid = Grid::parse(&grid_text(cols), "harness grid").expect("grid");
        let scene = scene::parse(scene_text, "harness scene").expect("scene");
        let world_toml = scene::world_to_toml(&scene.world).expect("world");
        let nodes = (0..cols)
            .map(|x| Node {
                id: CellId { x, y: 0 },
                core: None,
                store: StoredState::default(),
                pending: Vec::new(),
                life: 0,
                timer_generation: 0,
                timer_at: None,
                trap: None,
                commits: 0,
            })
            .collect();
        let mut net = Net {
            now: ms(1_000_000),
            grid,
            scene,
            world_toml,
            nodes,
            players: Vec::new(),
            queue: BinaryHeap::new(),
            events: BTreeMap::new(),
            seq: 0,
            next_client: 0,
            cut: BTreeSet::new(),
            up: BTreeSet::new(),
            rng: Rng::new(seed),
            faults: Faults::default(),
            durable_ever: BTreeSet::new(),
            issued_ever: BTreeSet::new(),
            present_prev: BTreeSet::new(),
            delivered: 0,
            lost: 0,
        };
        for i in 0..cols as usize {
            net.start(i);
        }
        net.schedule(net.now, Ev::PlayerTick);
        net
    }

    fn config(&self, i: usize) -> Config {
        let mut secret = [0u8; 32];
        secret[0] = i as u8;
        secret[1] = self.nodes[i].life as u8;
        Config {
            tick_us: TICK_US,
            allow_world_edits: false,
            epoch_unix_us: self.grid.epoch_unix_us,
            secret,
            limits: Limits::default(),
            on_disconnect: self.scene.server.on_disconnect,
            replication: swell_server::core::Replication::of(&self.scene.server),
            cell: Some(CellConfig { grid: self.grid.clone(), cell: self.nodes[i].id, save_interval_us: 200_000 }),
        }
    }

    /// Starts (or restarts) cell `i` from its store's committed state.
    pub fn start(&mut self, i: usize) {
        assert!(self.nodes[i].core.is_none(), "cell {i} is running");
        self.nodes[i].life += 1;
        let sim = Simulation::without_ships(&self.scene, self.now).expect("sim");
        let core = Server::restore(
            self.config(i),
            sim,
            &self.scene,
            self.world_toml.clone(),
            self.nodes[i].store.clone(),
            self.now,
        )
        .expect("restore");
        self.nodes[i].core = Some(core);
        self.nodes[i].pending.clear();
        self.nodes[i].timer_at = None;
        self.after(i);
        self.refresh_links();
    }

    /// Kills cell `i`: what it had not committed is gone, its players are disconnected.
    pub fn crash(&mut self, i: usize) {
        if self.nodes[i].core.take().is_none() {
            return;
        }
        self.nodes[i].pending.clear();
        for p in &mut self.players {
            if p.at.is_some_and(|(c, ..)| c == i) {
                p.at = None;
            }
        }
        self.refresh_links();
    }

    pub fn alive(&self, i: usize) -> bool {
        self.nodes[i].core.is_some()
    }

    /// Tells each core which of its links changed state.
    pub fn refresh_links(&mut self) {
        let n = self.nodes.len();
        for a in 0..n {
            for b in 0..n {
                if a == b || !self.grid.neighbours(self.nodes[a].id).contains(&self.nodes[b].id) {
                    continue;
                }
                let ok = self.alive(a) && self.alive(b) && !self.cut.contains(&(a, b));
                let was = self.up.contains(&(a, b));
                if ok && !was {
                    self.up.insert((a, b));
                    let input = Input::LinkUp { cell: self.nodes[b].id, client_cert: vec![b as u8] };
                    self.input(a, input);
                } else if !ok && was {
                    self.up.remove(&(a, b));
                    if self.alive(a) {
                        self.input(a, Input::LinkFailed { cell: self.nodes[b].id, unsent: vec![] });
                    }
                }
            }
        }
    }

    fn schedule(&mut self, at: WorldTime, ev: Ev) {
        self.seq += 1;
        self.events.insert(self.seq, ev);
        self.queue.push(Reverse((at, self.seq)));
    }

    /// Hands `input` to cell `i` now, then carries out its outputs.
    pub fn input(&mut self, i: usize, input: Input) {
        let now = self.now;
        if self.nodes[i].core.is_none() {
            return;
        }
        if let Input::Link { message: LinkMessage::Offer { .. }, from } = &input {
            match self.nodes[i].trap {
                Some(Trap::CrashOnOffer) => {
                    self.nodes[i].trap = None;
                    self.crash(i);
                    return;
                }
                Some(Trap::CutRepliesOnOffer) => {
                    self.nodes[i].trap = None;
                    let j = self.grid.index(*from).expect("cell");
                    self.cut.insert((i, j));
                    self.refresh_links();
                }
                _ => {}
            }
        }
        let Some(core) = self.nodes[i].core.as_mut() else { return };
        core.handle(now, input);
        self.after(i);
    }

    /// Routes every output of cell `i` and re-arms its timer.
    fn after(&mut self, i: usize) {
        while let Some(out) = self.nodes[i].core.as_mut().and_then(|c| c.poll_output()) {
            self.route(i, out);
        }
        let Some(core) = self.nodes[i].core.as_ref() else { return };
        let at = core.poll_timeout();
        if at != self.nodes[i].timer_at {
            self.nodes[i].timer_at = at;
            self.nodes[i].timer_generation += 1;
            if let Some(at) = at {
                let (life, generation) = (self.nodes[i].life, self.nodes[i].timer_generation);
                self.schedule(at.max(self.now), Ev::Timer { cell: i, life, generation });
            }
        }
    }

    fn route(&mut self, i: usize, out: Output) {
        let life = self.nodes[i].life;
        match out {
            Output::Persist(batch) => {
                let (lo, hi) = self.faults.commit_us;
                assert!(!batch.ops.is_empty(), "cell {i} handed out {:?}, which writes nothing", batch.id);
                let last = self.nodes[i].pending.len();
                self.nodes[i].pending.push(batch);
                // Commits happen in order: each after the one before.
                let delay = self.rng.range(lo, hi) + last as i64 * lo;
                self.schedule(WorldTime::from_micros(self.now.as_micros() + delay), Ev::Commit { cell: i, life });
            }
            Output::Link { to, message } => {
                let j = self.grid.index(to).expect("a grid cell");
                let is_offer = matches!(message, LinkMessage::Offer { .. });
                if is_offer && self.nodes[i].trap == Some(Trap::CutOnOfferSent) {
                    self.nodes[i].trap = None;
                    self.cut.insert((i, j));
                    self.up.remove(&(i, j));
                }
                if !self.up.contains(&(i, j)) {
                    // The link is down: the message never leaves.
                    self.lost += 1;
                    let input = Input::LinkFailed { cell: to, unsent: vec![message] };
                    let from_now = WorldTime::from_micros(self.now.as_micros() + 1);
                    self.schedule(from_now, Ev::ToCore { cell: i, life, input });
                } else {
                    let (lo, hi) = self.faults.latency_us;
                    let at = WorldTime::from_micros(self.now.as_micros() + self.rng.range(lo, hi));
                    let input = Input::Link { from: self.nodes[i].id, message };
                    let to_life = self.nodes[j].life;
                    self.schedule(at, Ev::ToCore { cell: j, life: to_life, input });
                }
                if is_offer && self.nodes[i].trap == Some(Trap::CrashAfterOfferSent) {
                    self.nodes[i].trap = None;
                    self.crash(i);
                }
            }
            Output::Datagram { client, .. } | Output::Send { client, .. } if self.lingering(i, client).is_some() => {
                let p = self.lingering(i, client).expect("lingering");
                self.players[p].after_migrate += 1;
            }
            Output::Datagram { client, bytes } => {
                let Some(p) = self.player_of(i, client) else { return };
                if let Ok(ServerMessage::Snapshot(_)) = codec::decode::<ServerMessage>(&bytes) {
                    self.players[p].snapshots += 1;
                }
            }
            Output::Send { client, message } => {
                let Some(p) = self.player_of(i, client) else { return };
                match message {
                    ServerMessage::Welcome(w) => {
                        let pl = &mut self.players[p];
                        pl.ship = Some(w.your_ship);
                        pl.token = Some(w.resume_token);
                        pl.welcomes += 1;
                    }
                    ServerMessage::Rejected { .. } => self.players[p].refusals += 1,
                    ServerMessage::Event(Event::ServerShutdown { .. }) => self.players[p].shutdown = true,
                    _ => {}
                }
            }
            Output::Close { client, .. } => {
                if let Some(p) = self.player_of(i, client) {
                    self.players[p].at = None;
                    self.input(i, Input::Disconnected { client });
                }
            }
            Output::Migrate { client, to, resume_token, ship, .. } => {
                let Some(p) = self.player_of(i, client) else { return };
                self.players[p].migrations += 1;
                self.players[p].token = Some(resume_token);
                assert_eq!(self.players[p].ship, Some(ship), "migrated another player's ship");
                self.players[p].at = None;
                if self.players[p].linger {
                    self.players[p].lingering = Some((i, client));
                } else {
                    self.input(i, Input::Disconnected { client });
                }
                let j = self.grid.index(to).expect("a grid cell");
                if self.players[p].follows {
                    self.connect(p, j);
                }
            }
        }
    }

    /// The player that keeps `client` open on `cell` after its Migrate.
    fn lingering(&self, cell: usize, client: ClientId) -> Option<usize> {
        self.players.iter().position(|p| p.lingering == Some((cell, client)))
    }

    /// Player `p` hangs up the source's connection it kept open after its Migrate.
    pub fn hang_up_source(&mut self, p: usize) {
        if let Some((cell, client)) = self.players[p].lingering.take() {
            self.input(cell, Input::Disconnected { client });
        }
    }

    fn player_of(&self, cell: usize, client: ClientId) -> Option<usize> {
        self.players.iter().position(|p| p.at.is_some_and(|(c, id, _)| c == cell && id == client))
    }

    /// A new player joins cell `cell` with helm and sail.
    pub fn join(&mut self, cell: usize, helm: f32, sail: f32) -> usize {
        self.players.push(Player {
            at: None,
            ship: None,
            token: None,
            helm,
            sail,
            seq: 0,
            welcomes: 0,
            migrations: 0,
            refusals: 0,
            snapshots: 0,
            shutdown: false,
            linger: false,
            follows: true,
            lingering: None,
            after_migrate: 0,
        });
        let p = self.players.len() - 1;
        self.connect(p, cell);
        p
    }

    /// Player `p` connects to `cell` (with its token, if it has one).
    pub fn connect(&mut self, p: usize, cell: usize) {
        if !self.alive(cell) {
            return;
        }
        self.next_client += 1;
        let client = ClientId(self.next_client);
        self.players[p].at = Some((cell, client, self.nodes[cell].life));
        let remote = "127.0.0.1:9".parse().expect("addr");
        self.input(cell, Input::Connected { client, remote, max_datagram: 1200 });
        let hello = ClientHello {
            protocol_version: PROTOCOL_VERSION,
            client_name: format!("player{p}"),
            resume_token: self.players[p].token,
        };
        self.input(cell, Input::Request { client, message: ClientMessage::Hello(hello) });
    }

    /// Player `p` hangs up.
    pub fn leave(&mut self, p: usize) {
        if let Some((cell, client, _)) = self.players[p].at.take() {
            self.input(cell, Input::Disconnected { client });
        }
    }

    /// Runs the world until `until`, checking the invariants after every event.
    pub fn run_until(&mut self, until: WorldTime) {
        while let Some(Reverse((at, seq))) = self.queue.peek().copied() {
            if at > until {
                break;
            }
            self.queue.pop();
            self.now = self.now.max(at);
            let ev = self.events.remove(&seq).expect("event");
            self.step(ev);
            self.check();
        }
        self.now = self.now.max(until);
    }

    /// Runs for `ms` milliseconds of world time.
    pub fn run_ms(&mut self, ms: i64) {
        let until = WorldTime::from_micros(self.now.as_micros() + ms * 1000);
        self.run_until(until);
    }

    fn step(&mut self, ev: Ev) {
        match ev {
            Ev::ToCore { cell, life, input } => {
                if self.nodes[cell].life == life && self.alive(cell) {
                    if matches!(input, Input::Link { .. }) {
                        self.delivered += 1;
                    }
                    self.input(cell, input);
                } else if matches!(input, Input::Link { .. }) {
                    self.lost += 1;
                }
            }
            Ev::Commit { cell, life } => {
                if self.nodes[cell].life != life || !self.alive(cell) || self.nodes[cell].pending.is_empty() {
                    return;
                }
                let batch = self.nodes[cell].pending.remove(0);
                self.nodes[cell].store.apply(&batch);
                self.nodes[cell].commits += 1;
                let mut accepts = false;
                for op in &batch.ops {
                    match op {
                        StoreOp::PutShip(s) => {
                            self.durable_ever.insert(s.record.id);
                        }
                        // The disconnect rule took it out of the world: it has no owner now,
                        // by decision (a transfer's delete is not this op).
                        StoreOp::RetireShip(id) => {
                            self.durable_ever.remove(id);
                        }
                        StoreOp::PutIncoming(_, Incoming::Accepted { .. }) => accepts = true,
                        _ => {}
                    }
                }
                if accepts && self.nodes[cell].trap == Some(Trap::CrashAfterAcceptCommit) {
                    self.nodes[cell].trap = None;
                    self.crash(cell);
                    return;
                }
                self.input(cell, Input::Committed { batch: batch.id });
            }
            Ev::Timer { cell, life, generation } => {
                if self.nodes[cell].life == life && self.nodes[cell].timer_generation == generation {
                    self.nodes[cell].timer_at = None;
                    self.input(cell, Input::Timeout);
                    // Every timer that was due has run: a next timeout at or before now would
                    // have a driver call the core again and again at the same instant.
                    let next = self.nodes[cell].core.as_ref().and_then(Server::poll_timeout);
                    assert!(
                        next.is_none_or(|t| t > self.now),
                        "cell {cell}'s next timeout {next:?} is not after the timeout it ran at {:?}",
                        self.now
                    );
                }
            }
            Ev::PlayerTick => {
                for p in 0..self.players.len() {
                    let Some((cell, client, _)) = self.players[p].at else { continue };
                    if self.players[p].ship.is_none() {
                        continue;
                    }
                    self.players[p].seq += 1;
                    let pl = &self.players[p];
                    let message =
                        ClientMessage::Input(ShipInputMsg { seq: pl.seq, helm: pl.helm, sail: pl.sail, ack: None });
                    self.input(cell, Input::Datagram { client, message, received: self.now });
                }
                let next = WorldTime::from_micros(self.now.as_micros() + TICK_US);
                self.schedule(next, Ev::PlayerTick);
            }
        }
    }

    /// Every ship simulated by a live core: id -> cells.
    pub fn simulated(&self) -> BTreeMap<u32, Vec<usize>> {
        let mut out: BTreeMap<u32, Vec<usize>> = BTreeMap::new();
        for (i, n) in self.nodes.iter().enumerate() {
            if let Some(c) = &n.core {
                for e in c.sim().ships() {
                    out.entry(e.id).or_default().push(i);
                }
            }
        }
        out
    }

    /// The owner of each ship by the committed stores alone: a store that holds it owned, or
    /// the one that holds it outgoing under a transfer nobody accepted.
    pub fn durable_owners(&self) -> BTreeMap<u32, Vec<usize>> {
        let accepted: BTreeSet<_> = self
            .nodes
            .iter()
            .flat_map(|n| {
                n.store.incoming.iter().filter(|(_, i)| matches!(i, Incoming::Accepted { .. })).map(|(t, _)| *t)
            })
            .collect();
        let mut out: BTreeMap<u32, Vec<usize>> = BTreeMap::new();
        for (i, n) in self.nodes.iter().enumerate() {
            for (id, s) in &n.store.ships {
                let owns = match s.status {
                    ShipStatus::Owned => true,
                    ShipStatus::Outgoing { transfer, .. } => !accepted.contains(&transfer),
                };
                if owns {
                    out.entry(*id).or_default().push(i);
                }
            }
        }
        out
    }

    /// Every ship id present anywhere: live sims, stores (committed or pending), offers in flight.
    fn present(&self) -> BTreeSet<u32> {
        let mut out: BTreeSet<u32> = self.simulated().keys().copied().collect();
        for n in &self.nodes {
            out.extend(n.store.ships.keys());
            for b in &n.pending {
                for op in &b.ops {
                    if let StoreOp::PutShip(s) = op {
                        out.insert(s.record.id);
                    }
                }
            }
            if let Some(c) = &n.core {
                out.extend(c.outgoing_ships());
            }
        }
        for ev in self.events.values() {
            if let Ev::ToCore { input: Input::Link { message: LinkMessage::Offer { record, .. }, .. }, .. } = ev {
                out.insert(record.id);
            }
        }
        out
    }

    /// The invariants (see the module docs).
    pub fn check(&mut self) {
        for (id, cells) in self.simulated() {
            assert!(cells.len() == 1, "t={}: ship {id} simulated by cells {cells:?}", self.now.as_micros());
        }
        let owners = self.durable_owners();
        for id in &self.durable_ever {
            let n = owners.get(id).map_or(0, Vec::len);
            assert_eq!(n, 1, "t={}: ship {id} has {n} durable owners: {:?}", self.now.as_micros(), owners.get(id));
        }
        let present = self.present();
        for (i, node) in self.nodes.iter().enumerate() {
            let Some(c) = &node.core else { continue };
            for e in c.sim().ships() {
                if !self.present_prev.contains(&e.id) {
                    assert!(
                        self.issued_ever.insert(e.id),
                        "t={}: cell {i} issued ship id {} a second time",
                        self.now.as_micros(),
                        e.id
                    );
                }
            }
        }
        self.present_prev = present;
    }

    /// Heals every cut link, restarts every dead cell and runs until no transfer has been in
    /// flight and no offer on the wire for 3 s on end (longer than a ship taken back waits
    /// before it is offered again), at most `max_ms`.
    pub fn settle(&mut self, max_ms: i64) {
        self.cut.clear();
        for i in 0..self.nodes.len() {
            self.nodes[i].trap = None;
            if !self.alive(i) {
                self.start(i);
            }
        }
        self.refresh_links();
        for p in 0..self.players.len() {
            self.players[p].sail = 0.0; // heave to: stop crossing
        }
        let end = self.now.as_micros() + max_ms * 1000;
        let mut quiet_ms = 0;
        while self.now.as_micros() < end {
            self.run_ms(100);
            let offers = self
                .events
                .values()
                .any(|e| matches!(e, Ev::ToCore { input: Input::Link { message: LinkMessage::Offer { .. }, .. }, .. }));
            let quiet =
                !offers && self.nodes.iter().all(|n| n.core.as_ref().is_some_and(|c| c.transfers_in_flight() == 0));
            quiet_ms = if quiet { quiet_ms + 100 } else { 0 };
            if quiet_ms >= 3_000 {
                return;
            }
        }
        let state: Vec<String> = self
            .nodes
            .iter()
            .map(|n| match &n.core {
                Some(c) => format!(
                    "{}: pending {} in flight {} durable {} ships {:?} outgoing {:?}",
                    n.id,
                    n.pending.len(),
                    c.transfers_in_flight(),
                    c.is_durable(),
                    c.sim().ships().iter().map(|e| (e.id, e.ship.sail.x as i64)).collect::<Vec<_>>(),
                    c.outgoing_ships()
                ),
                None => format!("{}: dead", n.id),
            })
            .collect();
        panic!("the grid did not settle within {max_ms} ms: {state:#?}");
    }

    /// The cell that simulates `ship`.
    pub fn cell_of(&self, ship: u32) -> Option<usize> {
        self.simulated().get(&ship).and_then(|c| c.first().copied())
    }

    /// A ship's x (m) where it is simulated.
    pub fn x_of(&self, ship: u32) -> Option<f64> {
        let c = self.cell_of(ship)?;
        self.nodes[c].core.as_ref()?.sim().ships().iter().find(|e| e.id == ship).map(|e| e.ship.sail.x)
    }

    /// The epoch a store holds for `ship`.
    pub fn stored_epoch(&self, i: usize, ship: u32) -> Option<u64> {
        self.nodes[i].store.ships.get(&ship).map(|s| s.record.epoch)
    }
}

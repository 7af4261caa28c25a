//! One cell of a grid of servers: which ships it owns, how it hands them to neighbours and
//! takes them from them, and how it comes back after a crash.
//!
//! A transfer of ship `S` from source `A` to destination `B` is two-phase, with an id `T`
//! and an ownership epoch:
//!
//! 1. `A` sees `S` more than the hysteresis band inside `B`'s cell after a tick. It takes
//!    `S` out of its simulation and commits `S` as *outgoing(T, B)* with epoch `e + 1`.
//! 2. `A` sends `Offer(T, state)` over the authenticated link.
//! 3. `B` commits, in one transaction, `S` as owned at `e + 1` and *accepted(T)*, then
//!    acknowledges, and simulates `S` from the world time of the offered state.
//! 4. On the acknowledgement `A` deletes `S` (transfer log: *committed*) and tells the
//!    player who steers `S` to connect to `B`.
//!
//! If `B` refuses (it has aborted `T`, or already holds `S`), `A` takes `S` back. If the
//! answer never comes (a crash, a cut link), or `A` restarts and finds `S` outgoing, `A` asks
//! `B` `Resolve(T)` until it gets an answer: `B` answers *held* if it accepted `T`; if not,
//! it commits *aborted(T)* first, so that a late offer of `T` is refused forever, and
//! answers *not held*, and `A` takes `S` back. Every step is a committed transaction before
//! the next message, so at any moment exactly one store says it owns `S` (the outgoing state
//! counts as owned until resolved), and a crash anywhere leaves either `A`'s outgoing record
//! (resolved later) or `B`'s accepted record: never none, never both owning. While a transfer
//! is unresolved the ship is simulated by nobody; it catches up in one step (the spring is
//! exact for any step) when it resolves.
//!
//! Fault injection, for the tests only: `SWELL_FAULT=<point>` makes the process abort at
//! that point: `dest-crash-before-persist`, `dest-crash-before-ack` (after the commit of
//! step 3, before the acknowledgement), `source-crash-after-offer` (once the offer's bytes
//! are acknowledged by the destination's transport, before its answer is read);
//! `dest-stall-before-ack` holds each acknowledgement for 4 s instead. Production never sets
//! it.

use std::collections::HashMap;
use std::net::SocketAddr;
use std::path::PathBuf;
use std::sync::{Arc, Mutex, OnceLock};
use std::time::{Duration, Instant};

use swell_shared::grid::{CellId, Grid};
use swell_shared::net::protocol::Event;
use swell_shared::scene::Scene;
use tracing::{error, info, warn};

use crate::link::{LinkHandler, LinkNode, LinkRequest, LinkResponse, Secret};
use crate::sim::{ShipEntity, Simulation};
use crate::store::{Acceptance, ShipRecord, ShipStatus, Store};

/// How a cell runs.
#[derive(Debug, Clone)]
pub struct GridOptions {
    /// The validated grid.
    pub grid: Grid,
    /// This server's cell.
    pub cell: CellId,
    /// The grid secret.
    pub secret: Secret,
    /// The store's file.
    pub store: PathBuf,
    /// Where the server link listens.
    pub link_bind: SocketAddr,
    /// How often every owned ship's state is committed (at most 1 s).
    pub save_interval: Duration,
}

/// What the cell needs from the server that runs it.
pub trait GridHost: Send + Sync + 'static {
    /// A ship arrived (or came back): simulate it from its own time; `token` resumes it.
    fn arrive(&self, entity: ShipEntity, token: Option<u64>);
    /// A ship left for good: tell its player `event` (a migration), forget its token.
    fn departed(&self, ship: u32, event: Option<Event>);
}

/// Whether the test-only fault `point` is set (see the module docs).
pub fn fault_is(point: &str) -> bool {
    std::env::var("SWELL_FAULT").is_ok_and(|v| v == point)
}

fn crash_if(point: &str) {
    if fault_is(point) {
        eprintln!("SWELL_FAULT={point}: aborting now");
        std::process::abort();
    }
}

fn crash_source_after_offer() {
    crash_if("source-crash-after-offer");
}

fn random_u64() -> u64 {
    let mut b = [0u8; 8];
    ring::rand::SecureRandom::fill(&ring::rand::SystemRandom::new(), &mut b).expect("system randomness");
    u64::from_le_bytes(b)
}

/// A cell just opened, and the resume tokens (token, ship) of the ships it restored.
pub type Opened = (Arc<GridCell>, Vec<(u64, u32)>);

/// One running cell.
pub struct GridCell {
    grid: Grid,
    cell: CellId,
    store: Store,
    link: Arc<LinkNode>,
    save_interval: Duration,
    /// Ownership epoch of every ship simulated here.
    epochs: Mutex<HashMap<u32, u64>>,
    /// Transfers found outgoing at start, to resolve.
    unresolved: Mutex<Vec<(u64, CellId, ShipRecord)>>,
    last_save: Mutex<Instant>,
    /// Duration of the latest and the longest save of the owned ships, ms.
    commit_ms: Mutex<(f64, f64)>,
    /// Ships taken back after a refused or aborted transfer, and until when they stay.
    cooldown: Mutex<HashMap<u32, Instant>>,
    host: OnceLock<Arc<dyn GridHost>>,
}

/// How long a ship taken back stays before it is offered again.
const RETRY_AFTER: Duration = Duration::from_secs(1);

impl std::fmt::Debug for GridCell {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("GridCell").field("cell", &self.cell).field("store", &self.store.path()).finish_non_exhaustive()
    }
}

impl GridCell {
    /// Opens the cell's store and link, and fills `sim` with the ships the store says this
    /// cell owns (or, on a first start, with the scene's ships that lie in this cell).
    /// Returns the cell and the resume tokens of the restored ships.
    pub fn open(
        opts: GridOptions,
        scene: &Scene,
        world_toml: &str,
        client_cert: Vec<u8>,
        sim: &mut Simulation,
    ) -> anyhow::Result<Opened> {
        let first_id = opts.grid.first_ship_id(opts.cell).ok_or_else(|| {
            anyhow::anyhow!("--cell {}: the grid has {} x {} cells", opts.cell, opts.grid.cols, opts.grid.rows)
        })?;
        let store = Store::open(&opts.store)?;
        let restored = store.load()?;
        sim.set_next_id(restored.next_id.unwrap_or(first_id));
        let mut epochs = HashMap::new();
        let mut tokens = Vec::new();
        let mut unresolved = Vec::new();
        for s in restored.ships {
            match s.status {
                ShipStatus::Owned => {
                    let e = s.record.entity().map_err(|e| anyhow::anyhow!("{}: {e}", opts.store.display()))?;
                    epochs.insert(e.id, s.record.epoch);
                    if let Some(t) = s.record.token {
                        tokens.push((t, e.id));
                    }
                    sim.insert(e)?;
                }
                ShipStatus::Outgoing { transfer, dest } => unresolved.push((transfer, dest, s.record)),
            }
        }
        info!(
            cell = %opts.cell, store = %opts.store.display(), restored = epochs.len(), unresolved = unresolved.len(),
            "store opened"
        );
        if !restored.seeded {
            for spawn in &scene.ships {
                if opts.grid.cell_of(spawn.x_m, spawn.y_m) == Some(opts.cell) {
                    let class = scene.class_of(spawn).expect("validated scene").clone();
                    let id = sim.spawn(class, spawn.x_m, spawn.y_m, spawn.heading_rad)?;
                    sim.set_input(id, spawn.input());
                    epochs.insert(id, 0);
                }
            }
        }
        let link = LinkNode::bind(opts.link_bind, opts.grid.clone(), opts.cell, opts.secret, world_toml, client_cert)?;
        info!(cell = %opts.cell, link = %link.local_addr()?, "grid link listening");
        let cell = Arc::new(GridCell {
            grid: opts.grid,
            cell: opts.cell,
            store,
            link,
            save_interval: opts.save_interval.min(Duration::from_secs(1)),
            epochs: Mutex::new(epochs),
            unresolved: Mutex::new(unresolved),
            last_save: Mutex::new(Instant::now()),
            commit_ms: Mutex::new((0.0, 0.0)),
            cooldown: Mutex::new(HashMap::new()),
            host: OnceLock::new(),
        });
        cell.save(sim, &HashMap::new());
        Ok((cell, tokens))
    }

    /// Starts serving the link and resolving the transfers found outgoing.
    pub fn start(self: &Arc<Self>, host: Arc<dyn GridHost>) {
        let _ = self.host.set(host);
        tokio::spawn(self.link.clone().serve(self.clone()));
        for (transfer, dest, record) in std::mem::take(&mut *self.unresolved.lock().expect("lock")) {
            warn!(transfer = %format!("{transfer:016x}"), ship = record.id, dest = %dest, "transfer unresolved at start; asking the destination");
            tokio::spawn(self.clone().resolve(transfer, dest, record));
        }
    }

    /// This cell.
    pub fn cell(&self) -> CellId {
        self.cell
    }

    /// Where this cell's `k`-th new player starts.
    pub fn spawn_point(&self) -> (f64, f64, f64) {
        self.grid.cell(self.cell).map_or((0.0, 0.0, 0.0), |c| c.spawn)
    }

    /// How many ships this cell has spawned so far (places the next player).
    pub fn spawned(&self, sim: &Simulation) -> u32 {
        sim.next_id().saturating_sub(self.grid.first_ship_id(self.cell).unwrap_or(0))
    }

    /// Closes the link.
    pub fn close(&self) {
        self.link.close();
    }

    fn host(&self) -> Option<&Arc<dyn GridHost>> {
        self.host.get()
    }

    fn records(&self, sim: &Simulation, tokens: &HashMap<u64, u32>) -> Vec<ShipRecord> {
        let epochs = self.epochs.lock().expect("lock");
        sim.ships()
            .iter()
            .map(|e| {
                let token = tokens.iter().find(|(_, s)| **s == e.id).map(|(t, _)| *t);
                ShipRecord::of(e, epochs.get(&e.id).copied().unwrap_or(0), token)
            })
            .collect()
    }

    /// Commits every owned ship's state now.
    pub fn save(&self, sim: &Simulation, tokens: &HashMap<u64, u32>) {
        let t0 = Instant::now();
        if let Err(e) = self.store.save_owned(&self.records(sim, tokens), sim.next_id()) {
            error!(error = %e, "saving the ships failed");
        }
        let ms = t0.elapsed().as_secs_f64() * 1e3;
        let mut c = self.commit_ms.lock().expect("lock");
        *c = (ms, c.1.max(ms));
        *self.last_save.lock().expect("lock") = Instant::now();
    }

    /// The latest and the longest save of the owned ships (one redb commit), ms.
    pub fn commit_ms(&self) -> (f64, f64) {
        *self.commit_ms.lock().expect("lock")
    }

    /// After each tick, under the server's lock: hands every ship that is now a neighbour's
    /// to it (step 1 here, the rest in a task), and commits the ships' state when due.
    pub fn after_tick(self: &Arc<Self>, sim: &mut Simulation, tokens: &HashMap<u64, u32>) {
        let mut cooldown = self.cooldown.lock().expect("lock");
        let now = Instant::now();
        cooldown.retain(|_, until| *until > now);
        let leaving: Vec<(u32, CellId)> = sim
            .ships()
            .iter()
            .filter(|e| !cooldown.contains_key(&e.id))
            .filter_map(|e| {
                let dest = self.grid.owner_after(self.cell, e.ship.sail.x, e.ship.sail.y);
                (dest != self.cell).then_some((e.id, dest))
            })
            .collect();
        drop(cooldown);
        for (id, dest) in leaving {
            let Some(entity) = sim.remove(id) else { continue };
            let epoch = self.epochs.lock().expect("lock").get(&id).copied().unwrap_or(0) + 1;
            let token = tokens.iter().find(|(_, s)| **s == id).map(|(t, _)| *t);
            let record = ShipRecord::of(&entity, epoch, token);
            let transfer = random_u64();
            if let Err(e) = self.store.begin_outgoing(&record, transfer, dest) {
                error!(ship = id, error = %e, "could not record the transfer; the ship stays");
                let _ = sim.insert(entity);
                continue;
            }
            self.epochs.lock().expect("lock").remove(&id);
            info!(
                transfer = %format!("{transfer:016x}"), ship = id, epoch, dest = %dest,
                x = record.sail[0], y = record.sail[1], time_us = record.time_us, "transfer offered"
            );
            tokio::spawn(self.clone().offer(transfer, dest, record));
        }
        let due = self.last_save.lock().expect("lock").elapsed() >= self.save_interval;
        if due {
            self.save(sim, tokens);
        }
    }

    async fn offer(self: Arc<Self>, transfer: u64, dest: CellId, record: ShipRecord) {
        let req = LinkRequest::Offer { transfer, record: Box::new(record.clone()) };
        let hook = fault_is("source-crash-after-offer").then_some(crash_source_after_offer as fn());
        match self.link.request(dest, &req, Duration::from_secs(2), hook).await {
            Ok(LinkResponse::Accepted { .. }) | Ok(LinkResponse::Resolved { held: true, .. }) => {
                self.committed(transfer, dest, record).await
            }
            Ok(LinkResponse::Refused { reason, .. }) => {
                warn!(transfer = %format!("{transfer:016x}"), ship = record.id, dest = %dest, reason, "transfer refused");
                self.reclaimed(transfer, dest, record)
            }
            Ok(LinkResponse::Resolved { held: false, .. }) => self.reclaimed(transfer, dest, record),
            Err(e) => {
                warn!(transfer = %format!("{transfer:016x}"), ship = record.id, dest = %dest, error = %format!("{e:#}"), "transfer unanswered; resolving");
                self.resolve(transfer, dest, record).await
            }
        }
    }

    /// Asks `dest` how `transfer` ended until it answers.
    async fn resolve(self: Arc<Self>, transfer: u64, dest: CellId, record: ShipRecord) {
        let mut tries = 0u64;
        loop {
            tokio::time::sleep(Duration::from_millis(300)).await;
            tries += 1;
            match self.link.request(dest, &LinkRequest::Resolve { transfer }, Duration::from_secs(2), None).await {
                Ok(LinkResponse::Resolved { held: true, .. }) | Ok(LinkResponse::Accepted { .. }) => {
                    info!(transfer = %format!("{transfer:016x}"), ship = record.id, dest = %dest, held = true, "transfer resolved");
                    return self.committed(transfer, dest, record).await;
                }
                Ok(LinkResponse::Resolved { held: false, .. }) => {
                    info!(transfer = %format!("{transfer:016x}"), ship = record.id, dest = %dest, held = false, "transfer resolved");
                    return self.reclaimed(transfer, dest, record);
                }
                // Any other answer says nothing about the transfer: ask again.
                Ok(r) if tries.is_power_of_two() => {
                    warn!(transfer = %format!("{transfer:016x}"), answer = ?r, "no resolution yet");
                }
                Ok(_) => {}
                Err(e) if tries.is_power_of_two() => {
                    warn!(transfer = %format!("{transfer:016x}"), ship = record.id, dest = %dest, tries, error = %format!("{e:#}"), "transfer still unresolved");
                }
                Err(_) => {}
            }
        }
    }

    async fn committed(&self, transfer: u64, dest: CellId, record: ShipRecord) {
        let mut wait = Duration::from_millis(100);
        while let Err(e) = self.store.commit_outgoing(transfer, &record, dest) {
            error!(transfer = %format!("{transfer:016x}"), error = %e, "could not commit the transfer; retrying");
            tokio::time::sleep(wait).await;
            wait = (wait * 2).min(Duration::from_secs(5));
        }
        info!(transfer = %format!("{transfer:016x}"), ship = record.id, epoch = record.epoch, dest = %dest, "transfer committed");
        let migrate = match (record.token, self.grid.cell(dest)) {
            (Some(token), Some(spec)) => match self.link.client_cert_of(dest).await {
                Ok(cert_der) => {
                    Some(Event::Migrate { addr: spec.addr.clone(), cert_der, resume_token: token, ship: record.id })
                }
                Err(e) => {
                    warn!(ship = record.id, error = %format!("{e:#}"), "no certificate of the destination; the player is not migrated");
                    None
                }
            },
            _ => None,
        };
        if let Some(h) = self.host() {
            h.departed(record.id, migrate);
        }
    }

    fn reclaimed(&self, transfer: u64, dest: CellId, record: ShipRecord) {
        if let Err(e) = self.store.reclaim_outgoing(transfer, &record, dest) {
            // The ship stays outgoing in the store: the next start resolves it again.
            error!(transfer = %format!("{transfer:016x}"), error = %e, "could not record the reclaim");
        }
        info!(transfer = %format!("{transfer:016x}"), ship = record.id, dest = %dest, "transfer aborted; ship reclaimed");
        match record.entity() {
            Ok(e) => {
                self.epochs.lock().expect("lock").insert(e.id, record.epoch);
                self.cooldown.lock().expect("lock").insert(e.id, Instant::now() + RETRY_AFTER);
                if let Some(h) = self.host() {
                    h.arrive(e, record.token);
                }
            }
            Err(e) => error!(ship = record.id, error = %e, "the reclaimed record is unusable"),
        }
    }
}

impl LinkHandler for GridCell {
    async fn handle(&self, from: CellId, req: LinkRequest) -> LinkResponse {
        match req {
            LinkRequest::Offer { transfer, record } => {
                crash_if("dest-crash-before-persist");
                let t = format!("{transfer:016x}");
                match self.store.accept_incoming(transfer, from, &record) {
                    Ok(Acceptance::Accepted) => {
                        info!(transfer = %t, ship = record.id, epoch = record.epoch, from = %from, time_us = record.time_us, "transfer accepted");
                        crash_if("dest-crash-before-ack");
                        match record.entity() {
                            Ok(e) => {
                                self.epochs.lock().expect("lock").insert(e.id, record.epoch);
                                if let Some(h) = self.host() {
                                    h.arrive(e, record.token);
                                }
                            }
                            Err(e) => error!(ship = record.id, error = %e, "accepted an unusable record"),
                        }
                        if fault_is("dest-stall-before-ack") {
                            tokio::time::sleep(Duration::from_secs(4)).await;
                        }
                        LinkResponse::Accepted { transfer }
                    }
                    Ok(Acceptance::AlreadyAccepted) => LinkResponse::Accepted { transfer },
                    Ok(Acceptance::Refused(reason)) => {
                        warn!(transfer = %t, ship = record.id, from = %from, reason, "transfer refused");
                        LinkResponse::Refused { transfer, reason }
                    }
                    Err(e) => {
                        error!(transfer = %t, error = %e, "could not persist an offered ship");
                        LinkResponse::Refused { transfer, reason: "the destination's store failed".into() }
                    }
                }
            }
            LinkRequest::Resolve { transfer } => match self.store.resolve_incoming(transfer) {
                Ok(held) => {
                    info!(transfer = %format!("{transfer:016x}"), from = %from, held, "transfer resolve answered");
                    LinkResponse::Resolved { transfer, held }
                }
                Err(e) => {
                    // No answer is safe: the source keeps asking.
                    error!(error = %e, "could not answer a resolve query");
                    LinkResponse::Refused { transfer, reason: "store failure; ask again".into() }
                }
            },
        }
    }
}

#[cfg(test)]
mod tests {
    use swell_shared::buoyancy::ShipInput;
    use swell_shared::net::codec;
    use swell_shared::WorldTime;

    use crate::sim::Simulation;
    use crate::store::ShipRecord;

    /// A ship handed from one simulation to another at a tick of the shared lattice (through
    /// the record and the wire codec) moves exactly as if it had stayed, whatever the second
    /// simulation's own start time.
    #[test]
    fn a_handed_over_ship_moves_exactly_as_if_it_had_stayed() {
        let scene = swell_shared::scene::parse(include_str!("../../scenes/calm_lake.toml"), "calm_lake").unwrap();
        let dt = 50_000;
        let t = |k: i64| WorldTime::from_micros(1_000_000_000_000 + k * dt);
        let input = ShipInput { helm: 0.4, sail: 1.0 };
        let mut stays = Simulation::without_ships(&scene, t(0)).unwrap();
        let mut source = Simulation::without_ships(&scene, t(0)).unwrap();
        let mut dest = Simulation::without_ships(&scene, t(-7)).unwrap();
        for sim in [&mut stays, &mut source] {
            let id = sim.spawn_player_at((3.0, -2.0, 0.3), 0).unwrap();
            sim.set_input(id, input);
        }
        let id = stays.ships()[0].id;
        for k in 1..=60 {
            for sim in [&mut stays, &mut source, &mut dest] {
                sim.advance_to(t(k));
            }
            if k == 25 {
                let e = source.remove(id).unwrap();
                let bytes = codec::encode(&ShipRecord::of(&e, 1, None)).unwrap();
                dest.insert(codec::decode::<ShipRecord>(&bytes).unwrap().entity().unwrap()).unwrap();
            }
        }
        let (a, b) = (&stays.ships()[0], &dest.ships()[0]);
        assert_eq!(a.ship.pose, b.ship.pose);
        assert_eq!(a.ship.spring, b.ship.spring);
        assert_eq!(a.ship.sail, b.ship.sail);
        assert_eq!(a.time_us, b.time_us);
        assert!(a.ship.sail.speed > 0.2, "never got under way: {:?}", a.ship.sail);
        assert!(source.ships().is_empty());
    }
}

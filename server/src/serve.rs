//! The QUIC server: accepts connections, runs the tick loop, sends snapshots.
//!
//! One connection per client (ALPN `swell/2`). The client opens one bidirectional stream
//! for `Hello` / `Welcome` and the reliable events that follow; clock pings, inputs and
//! snapshots travel as datagrams (see [`swell_shared::net::protocol`]). A connection's
//! identity decides which ship its inputs steer; nothing in a payload can. A client that
//! reconnects with the resume token of its Welcome gets its ship back.

use std::collections::HashMap;
use std::net::SocketAddr;
use std::path::PathBuf;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Duration;

use anyhow::Context;
use bytes::Bytes;
use swell_shared::buoyancy::ShipInput;
use swell_shared::net::codec;
use swell_shared::net::protocol::{
    ClientMessage, ClockPong, Event, ServerMessage, ShipClassInfo, ShipClassOf, Welcome, PROTOCOL_VERSION,
};
use swell_shared::net::validate::{check_version, decode_checked};
use swell_shared::scene::{self, Scene};
use swell_shared::WorldTime;
use tokio::sync::{mpsc, watch};
use tracing::{debug, info, warn};

use crate::clock::ServerClock;
use crate::frame;
use crate::grid::{GridCell, GridHost, GridOptions};
use crate::health::Health;
use crate::sim::Simulation;
use crate::tls;

/// How to run a server.
#[derive(Debug, Clone)]
pub struct ServerOptions {
    /// The validated scene.
    pub scene: Scene,
    /// Address to bind (port 0 picks a free one).
    pub bind: SocketAddr,
    /// Tick rate, Hz.
    pub tick_hz: f64,
    /// World time at start.
    pub start_time: WorldTime,
    /// Stop after this long (None: until a signal).
    pub duration: Option<Duration>,
    /// Print a JSON status line a second on stdout.
    pub json: bool,
    /// Also write the bound address here.
    pub port_file: Option<PathBuf>,
    /// Write the certificate (DER) here (default: a file in the temporary folder).
    pub cert_out: Option<PathBuf>,
    /// The world clock to serve (default: a new one reading `start_time` now). A client that
    /// embeds the server passes its own, so both read the same world time.
    pub clock: Option<ServerClock>,
    /// Take [`ClientMessage::EditWorld`] from clients (the client's embedded local server
    /// does; a dedicated server only with `--allow-world-edits`).
    pub allow_world_edits: bool,
    /// Compute everything (every band at the scene's sizes) instead of the planner's server
    /// plan.
    pub full: bool,
}

/// Farthest a shot carries, m.
pub const FIRE_RANGE_M: f64 = 600.0;
/// Shortest time between two shots of one ship, s.
pub const FIRE_INTERVAL_S: f64 = 1.0;
/// Speed of a shot in flight, m/s (the explosion comes at distance / speed after firing).
pub const SHOT_SPEED_MPS: f64 = 300.0;
/// A shot's splash: radius (m) and energy (J) of its explosion on the sea.
pub const SHOT_SPLASH: (f32, f32) = (6.0, 2.0e6);

/// What a server may run besides its clients' endpoint: a grid cell, a health endpoint,
/// a drain period.
#[derive(Debug, Clone)]
pub struct Extras {
    /// Run as one cell of a grid.
    pub grid: Option<GridOptions>,
    /// Serve `GET /healthz` here.
    pub health_bind: Option<SocketAddr>,
    /// The longest a shutdown (SIGTERM) may take to drain.
    pub grace: Duration,
}

impl Default for Extras {
    fn default() -> Self {
        Extras { grid: None, health_bind: None, grace: Duration::from_secs(5) }
    }
}

/// A connected client, as the tick loop sees it.
#[derive(Debug)]
struct Client {
    connection: quinn::Connection,
    ship: u32,
    events: mpsc::UnboundedSender<Event>,
}

/// Everything the tasks share.
#[derive(Debug)]
struct Shared {
    sim: Simulation,
    clients: HashMap<usize, Client>,
    /// resume token -> ship
    tokens: HashMap<u64, u32>,
    /// The world as the Welcome sends it (changes with world edits).
    world_toml: String,
    /// Id of the next explosion event.
    next_event: u64,
    /// Shots fired, world edits taken and refused.
    counts: EventCounts,
    /// World time of each ship's last shot.
    last_shot: HashMap<u32, WorldTime>,
    /// The grid cell this server is, if it is one.
    grid: Option<Arc<GridCell>>,
}

/// Reliable client requests handled, for the JSON report.
#[derive(Debug, Default, Clone, Copy, serde::Serialize)]
struct EventCounts {
    shots: u64,
    shots_refused: u64,
    world_edits: u64,
    world_edits_refused: u64,
}

type State = Arc<Mutex<Shared>>;

fn random_u64() -> u64 {
    let mut b = [0u8; 8];
    ring::rand::SecureRandom::fill(&ring::rand::SystemRandom::new(), &mut b).expect("system randomness");
    u64::from_le_bytes(b)
}

/// Runs a server until its duration ends or SIGINT/SIGTERM arrives.
pub async fn serve(opts: ServerOptions) -> anyhow::Result<()> {
    serve_with(opts, Extras::default()).await
}

/// The grid's view of the server: ships arrive into the simulation, players of ships that
/// left are told where to go.
#[derive(Debug)]
struct Host(std::sync::Weak<Mutex<Shared>>);

impl GridHost for Host {
    fn arrive(&self, entity: crate::sim::ShipEntity, token: Option<u64>) {
        let Some(state) = self.0.upgrade() else { return };
        let mut st = state.lock().expect("state lock");
        let (id, class) = (entity.id, entity.ship.class.name.clone());
        if let Err(e) = st.sim.insert(entity) {
            warn!(ship = id, error = %e, "arriving ship not inserted");
            return;
        }
        if let Some(t) = token {
            st.tokens.insert(t, id);
        }
        for c in st.clients.values() {
            let _ = c.events.send(Event::ShipSpawned { id, class: class.clone() });
        }
    }

    fn departed(&self, ship: u32, migrate: Option<Event>) {
        let Some(state) = self.0.upgrade() else { return };
        let mut st = state.lock().expect("state lock");
        st.tokens.retain(|_, s| *s != ship);
        for c in st.clients.values() {
            let ev = if c.ship == ship { migrate.clone() } else { Some(Event::ShipRemoved { id: ship }) };
            if let Some(ev) = ev {
                let _ = c.events.send(ev);
            }
        }
    }
}

/// [`serve`] with a grid cell, a health endpoint and a drain period.
pub async fn serve_with(opts: ServerOptions, extras: Extras) -> anyhow::Result<()> {
    if !(opts.tick_hz.is_finite() && opts.tick_hz > 0.0 && opts.tick_hz <= 1000.0) {
        anyhow::bail!("--tick-hz {}: must be a rate in (0, 1000] Hz", opts.tick_hz);
    }
    let (config, cert) = tls::server_config()?;
    let endpoint = quinn::Endpoint::server(config, opts.bind).with_context(|| format!("binding {}", opts.bind))?;
    let addr = endpoint.local_addr()?;
    println!("listening {addr}");
    if let Some(p) = &opts.port_file {
        std::fs::write(p, addr.to_string()).with_context(|| format!("writing {}", p.display()))?;
    }
    let cert_path =
        opts.cert_out.clone().unwrap_or_else(|| std::env::temp_dir().join(format!("swell-server-{}.der", addr.port())));
    std::fs::write(&cert_path, cert.as_ref()).with_context(|| format!("writing {}", cert_path.display()))?;
    info!(%addr, cert = %cert_path.display(), sha256 = %tls::fingerprint(cert.as_ref()), "listening; clients trust the certificate with --cert");

    let world_toml = scene::world_to_toml(&opts.scene.world)?;
    let (clock, sim, grid, tokens) = match extras.grid.clone() {
        None => {
            let clock = opts.clock.unwrap_or_else(|| ServerClock::new(opts.start_time));
            let sim = if opts.full {
                Simulation::full(&opts.scene, opts.start_time)?
            } else {
                Simulation::new(&opts.scene, opts.start_time)?
            };
            (clock, sim, None, HashMap::new())
        }
        Some(g) => {
            // One world clock for the whole grid, ticking on one lattice of world times.
            let tick_us = ((1e6 / opts.tick_hz).round() as i64).max(1);
            let clock = ServerClock::grid(g.grid.epoch_unix_us, tick_us);
            let mut sim = Simulation::without_ships(&opts.scene, clock.start())?;
            let (cell, tokens) = GridCell::open(g, &opts.scene, &world_toml, cert.as_ref().to_vec(), &mut sim)?;
            (clock, sim, Some(cell), tokens.into_iter().collect())
        }
    };
    if opts.json {
        let bands: Vec<_> = sim.sea_bands().iter().map(|b| serde_json::json!({ "index": b.index, "n": b.n })).collect();
        let features: Vec<_> =
            sim.plan().features.iter().map(|f| serde_json::json!({ "name": f.name, "enabled": f.enabled })).collect();
        println!("{}", serde_json::json!({ "plan": { "full": opts.full, "bands": bands, "features": features } }));
    }
    let state: State = Arc::new(Mutex::new(Shared {
        sim,
        clients: HashMap::new(),
        tokens,
        world_toml: world_toml.clone(),
        next_event: 0,
        counts: EventCounts::default(),
        last_shot: HashMap::new(),
        grid: grid.clone(),
    }));
    if let Some(g) = &grid {
        g.start(Arc::new(Host(Arc::downgrade(&state))));
    }
    let health = Health::new();
    if let Some(bind) = extras.health_bind {
        let addr = crate::health::serve(bind, health.clone()).await?;
        info!(%addr, "health endpoint: GET /healthz");
    }
    #[cfg(feature = "agones")]
    let mut agones = crate::agones::Agones::from_env();
    #[cfg(feature = "agones")]
    agones.start().await;
    let (stop_tx, stop_rx) = watch::channel(false);

    // Connection tasks still running (each ends once its client has heard of a shutdown).
    let live = Arc::new(AtomicUsize::new(0));
    let acceptor = {
        let (endpoint, state, stop, live) = (endpoint.clone(), state.clone(), stop_rx.clone(), live.clone());
        let welcome =
            WelcomeTemplate { seed: opts.scene.world.seed, tick_hz: opts.tick_hz, world_edits: opts.allow_world_edits };
        tokio::spawn(accept_loop(endpoint, state, clock, welcome, stop, live))
    };
    health.set_serving(true);
    let reason = tick_loop(&opts, &state, clock, stop_rx.clone()).await;
    info!(reason, grace_s = extras.grace.as_secs_f64(), "shutting down");
    let drain_deadline = tokio::time::Instant::now() + extras.grace;
    health.set_draining();
    if let Some(g) = &grid {
        let st = state.lock().expect("state lock");
        g.save(&st.sim, &st.tokens);
        info!(ships = st.sim.ships().len(), "ships saved");
    }
    {
        let st = state.lock().expect("state lock");
        for c in st.clients.values() {
            let _ = c.events.send(Event::ServerShutdown { reason: reason.to_string() });
        }
    }
    // Each connection finishes its event stream (the shutdown event included) and ends;
    // then the endpoint closes and waits for the peers to acknowledge.
    let _ = stop_tx.send(true);
    let deadline = (tokio::time::Instant::now() + Duration::from_secs(3)).min(drain_deadline);
    while live.load(Ordering::Acquire) > 0 && tokio::time::Instant::now() < deadline {
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
    endpoint.close(0u32.into(), b"server shutting down");
    let idle = drain_deadline.saturating_duration_since(tokio::time::Instant::now()).min(Duration::from_secs(2));
    let _ = tokio::time::timeout(idle, endpoint.wait_idle()).await;
    acceptor.abort();
    if let Some(g) = &grid {
        g.close();
    }
    #[cfg(feature = "agones")]
    agones.shutdown().await;
    let _ = std::fs::remove_file(&cert_path);
    Ok(())
}

/// What every Welcome shares.
#[derive(Debug, Clone)]
struct WelcomeTemplate {
    seed: u64,
    tick_hz: f64,
    world_edits: bool,
}

async fn accept_loop(
    endpoint: quinn::Endpoint,
    state: State,
    clock: ServerClock,
    welcome: WelcomeTemplate,
    stop: watch::Receiver<bool>,
    live: Arc<AtomicUsize>,
) {
    let mut next_id = 0usize;
    while let Some(incoming) = endpoint.accept().await {
        let id = next_id;
        next_id += 1;
        let (state, welcome, stop, live) = (state.clone(), welcome.clone(), stop.clone(), live.clone());
        live.fetch_add(1, Ordering::AcqRel);
        tokio::spawn(async move {
            let remote = incoming.remote_address();
            match connection(incoming, id, state.clone(), clock, welcome, stop).await {
                Ok(()) => info!(%remote, conn = id, "disconnected"),
                Err(e) => info!(%remote, conn = id, error = %format!("{e:#}"), "connection closed"),
            }
            disconnect(&state, id);
            live.fetch_sub(1, Ordering::AcqRel);
        });
    }
}

async fn connection(
    incoming: quinn::Incoming,
    id: usize,
    state: State,
    clock: ServerClock,
    welcome: WelcomeTemplate,
    mut stop: watch::Receiver<bool>,
) -> anyhow::Result<()> {
    let conn = incoming.await?;
    let remote = conn.remote_address();
    info!(%remote, conn = id, "connected");
    let (mut send, mut recv) = tokio::time::timeout(Duration::from_secs(5), conn.accept_bi())
        .await
        .context("no hello stream within 5 s")??;
    let hello = match tokio::time::timeout(Duration::from_secs(5), frame::read::<ClientMessage>(&mut recv))
        .await
        .context("no hello within 5 s")??
    {
        Some(ClientMessage::Hello(h)) => h,
        other => anyhow::bail!("expected Hello, got {other:?}"),
    };
    if let Err(e) = check_version(&hello) {
        frame::write(&mut send, &ServerMessage::Rejected { reason: e.to_string() }).await?;
        let _ = send.finish();
        anyhow::bail!("rejected: {e}");
    }
    let (ship, token, resumed, world_toml, ship_classes, ships, sea_bands) = {
        let mut st = state.lock().expect("state lock");
        let known = hello.resume_token.and_then(|t| st.tokens.get(&t).copied().map(|s| (s, t)));
        let taken = known.is_some_and(|(s, _)| st.clients.values().any(|c| c.ship == s));
        let (ship, token, resumed) = match known {
            Some((s, t)) if !taken => (s, t, true),
            _ => {
                let s = match st.grid.clone() {
                    Some(g) => {
                        let k = g.spawned(&st.sim);
                        st.sim.spawn_player_at(g.spawn_point(), k)?
                    }
                    None => st.sim.spawn_player()?,
                };
                let t = random_u64();
                st.tokens.insert(t, s);
                let class =
                    st.sim.ships().iter().find(|e| e.id == s).map_or(String::new(), |e| e.ship.class.name.clone());
                for c in st.clients.values() {
                    let _ = c.events.send(Event::ShipSpawned { id: s, class: class.clone() });
                }
                (s, t, false)
            }
        };
        let classes = st
            .sim
            .classes()
            .iter()
            .map(|c| ShipClassInfo {
                name: c.name.clone(),
                length_m: c.length_m as f32,
                beam_m: c.beam_m as f32,
                depth_m: c.hull_depth() as f32,
                draft_m: c.equilibrium_draft() as f32,
            })
            .collect::<Vec<_>>();
        let ships = st.sim.ships().iter().map(|e| ShipClassOf { id: e.id, class: e.ship.class.name.clone() }).collect();
        (ship, token, resumed, st.world_toml.clone(), classes, ships, st.sim.sea_bands())
    };
    frame::write(
        &mut send,
        &ServerMessage::Welcome(Welcome {
            protocol_version: PROTOCOL_VERSION,
            server_tick_hz: welcome.tick_hz,
            world_toml,
            seed: welcome.seed,
            epoch_unix_us: epoch_unix_us(clock),
            your_ship: ship,
            resume_token: token,
            server_time_us: clock.now().as_micros(),
            ship_classes,
            ships,
            world_edits: welcome.world_edits,
            sea_bands,
        }),
    )
    .await?;
    info!(%remote, conn = id, ship, resumed, client = %hello.client_name, "welcomed");
    let (events_tx, mut events_rx) = mpsc::unbounded_channel();
    state.lock().expect("state lock").clients.insert(id, Client { connection: conn.clone(), ship, events: events_tx });
    let writer = tokio::spawn(async move {
        while let Some(ev) = events_rx.recv().await {
            if frame::write(&mut send, &ServerMessage::Event(ev)).await.is_err() {
                break;
            }
        }
        let _ = send.finish();
    });
    // Reliable requests (shots, world edits) arrive on the Hello stream; a frame read is not
    // cancel-safe, so it runs in its own task.
    let requests = {
        let (state, allow) = (state.clone(), welcome.world_edits);
        tokio::spawn(async move {
            loop {
                match frame::read::<ClientMessage>(&mut recv).await {
                    Ok(Some(msg)) => on_request(&state, clock, id, ship, allow, msg),
                    Ok(None) => break,
                    Err(e) => {
                        warn!(conn = id, error = %e, "bad request frame; ignoring the stream from here");
                        break;
                    }
                }
            }
        })
    };
    let mut last_seq = None;
    let mut rejected = 0u64;
    loop {
        tokio::select! {
            dg = conn.read_datagram() => {
                let bytes = match dg {
                    Ok(b) => b,
                    Err(quinn::ConnectionError::ApplicationClosed(_)) | Err(quinn::ConnectionError::LocallyClosed) => break,
                    Err(e) => return Err(e.into()),
                };
                let t_recv = clock.now().as_micros();
                match decode_checked::<ClientMessage>(&bytes) {
                    Ok(ClientMessage::Ping(p)) => {
                        let pong = ClockPong::reply(&p, t_recv, clock.now().as_micros());
                        let _ = conn.send_datagram(Bytes::from(codec::encode(&ServerMessage::Pong(pong))?));
                    }
                    Ok(ClientMessage::Input(i)) => {
                        if last_seq.is_none_or(|s| i.seq > s) {
                            last_seq = Some(i.seq);
                            let i = i.sanitize();
                            state.lock().expect("state lock").sim.set_input(ship, ShipInput { helm: i.helm as f64, sail: i.sail as f64 });
                        }
                    }
                    Ok(ClientMessage::Hello(_)) => debug!(conn = id, "second hello ignored"),
                    Ok(ClientMessage::Fire(_) | ClientMessage::EditWorld { .. }) => {
                        debug!(conn = id, "stream-only request in a datagram ignored");
                    }
                    Err(e) => {
                        rejected += 1;
                        if rejected.is_power_of_two() {
                            warn!(conn = id, rejected, error = %e, "malformed datagram dropped");
                        }
                    }
                }
            }
            _ = stop.changed() => break,
        }
    }
    // Dropping the client's entry closes its event channel: the writer sends what is queued
    // (a shutdown event, say), finishes the stream and ends.
    requests.abort();
    disconnect(&state, id);
    let _ = tokio::time::timeout(Duration::from_secs(1), writer).await;
    if *stop.borrow() {
        // Shutting down: the client closes once it has read the shutdown event; closing
        // first could discard the event in flight.
        let _ = tokio::time::timeout(Duration::from_secs(1), conn.closed()).await;
    }
    Ok(())
}

/// Handles a reliable request of connection `id` (whose ship is `ship`).
fn on_request(state: &State, clock: ServerClock, id: usize, ship: u32, allow_world_edits: bool, msg: ClientMessage) {
    let mut st = state.lock().expect("state lock");
    let now = clock.now();
    match msg {
        ClientMessage::Fire(fire) => {
            let Some(from) = st.sim.ships().iter().find(|e| e.id == ship).map(|e| [e.ship.sail.x, e.ship.sail.y])
            else {
                return;
            };
            let last = st.last_shot.get(&ship).copied();
            let dist = ((fire.target[0] - from[0]).powi(2) + (fire.target[1] - from[1]).powi(2)).sqrt();
            let soon =
                last.is_some_and(|l: WorldTime| (now.as_micros() - l.as_micros()) as f64 * 1e-6 < FIRE_INTERVAL_S);
            if dist > FIRE_RANGE_M || soon {
                st.counts.shots_refused += 1;
                debug!(conn = id, ship, dist, soon, "shot refused");
                return;
            }
            st.last_shot.insert(ship, now);
            st.counts.shots += 1;
            let event_id = st.next_event;
            st.next_event += 1;
            let ev = Event::Explosion {
                id: event_id,
                time_us: now.add_secs(dist / SHOT_SPEED_MPS).as_micros(),
                position: fire.target,
                radius_m: SHOT_SPLASH.0,
                energy_j: SHOT_SPLASH.1,
            };
            info!(conn = id, ship, event = event_id, x = fire.target[0], y = fire.target[1], "shot fired");
            for c in st.clients.values() {
                let _ = c.events.send(ev.clone());
            }
        }
        ClientMessage::EditWorld { world_toml } => {
            if !allow_world_edits {
                st.counts.world_edits_refused += 1;
                warn!(conn = id, "world edit refused: this server does not take them (--allow-world-edits)");
                return;
            }
            if st.grid.is_some() {
                // Every cell of a grid computes one world: one cell cannot change it alone.
                st.counts.world_edits_refused += 1;
                warn!(conn = id, "world edit refused: a grid cell's world is the whole grid's");
                return;
            }
            let world = match scene::world_from_toml(&world_toml, "EditWorld.world_toml") {
                Ok(w) if w.seed == st.sim.world().seed => w,
                Ok(w) => {
                    st.counts.world_edits_refused += 1;
                    warn!(conn = id, seed = w.seed, "world edit refused: the seed is the world's and never changes");
                    return;
                }
                Err(e) => {
                    st.counts.world_edits_refused += 1;
                    warn!(conn = id, error = %e, "world edit refused");
                    return;
                }
            };
            if let Err(e) = st.sim.set_world(world) {
                st.counts.world_edits_refused += 1;
                warn!(conn = id, error = %e, "world edit refused");
                return;
            }
            st.counts.world_edits += 1;
            st.world_toml = world_toml.clone();
            info!(conn = id, "world edited");
            let ev = Event::WorldChanged { time_us: now.as_micros(), world_toml, sea_bands: st.sim.sea_bands() };
            for c in st.clients.values() {
                let _ = c.events.send(ev.clone());
            }
        }
        _ => debug!(conn = id, "datagram-only message on the stream ignored"),
    }
}

/// Forgets a connection; its ship drifts to a stop and waits for its owner to come back.
fn disconnect(state: &State, id: usize) {
    let mut st = state.lock().expect("state lock");
    if let Some(c) = st.clients.remove(&id) {
        st.sim.set_input(c.ship, ShipInput::default());
    }
}

fn epoch_unix_us(clock: ServerClock) -> i64 {
    let unix = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map_or(0, |d| d.as_micros() as i64);
    unix - clock.now().as_micros()
}

/// Tick durations over one reporting window.
#[derive(Debug, Default)]
struct TickStats {
    count: u32,
    sum_ms: f64,
    max_ms: f64,
    late_ms: f64,
    skipped: u64,
}

/// The fixed-rate loop. World time of tick `k` is `start + k dt` in whole microseconds; a
/// tick that starts late runs the sim over the whole gap in one step (the spring is exact
/// for any step), so world time never falls behind the clock. Returns why it stopped.
async fn tick_loop(
    opts: &ServerOptions,
    state: &State,
    clock: ServerClock,
    mut stop: watch::Receiver<bool>,
) -> &'static str {
    let dt_us = ((1e6 / opts.tick_hz).round() as i64).max(1);
    let start = clock.start();
    let period = Duration::from_micros(dt_us as u64);
    let mut k: i64 = 0;
    let mut window = TickStats::default();
    let mut last_report = tokio::time::Instant::now();
    let began = tokio::time::Instant::now();
    let mut term = SigTerm::new();
    loop {
        let deadline = tokio::time::Instant::from_std(clock.started()) + period * (k as u32 + 1);
        tokio::select! {
            _ = tokio::time::sleep_until(deadline) => {}
            _ = tokio::signal::ctrl_c() => return "SIGINT",
            _ = term.recv() => return "SIGTERM",
            _ = stop.changed() => return "stopped",
        }
        if opts.duration.is_some_and(|d| began.elapsed() >= d) {
            return "duration reached";
        }
        let now = clock.now().as_micros() - start.as_micros();
        let due = (now / dt_us).max(k + 1);
        window.skipped += (due - k - 1) as u64;
        window.late_ms = window.late_ms.max((now - due * dt_us) as f64 / 1e3);
        k = due;
        let t0 = std::time::Instant::now();
        let t = WorldTime::from_micros(start.as_micros() + k * dt_us);
        {
            let mut st = state.lock().expect("state lock");
            st.sim.advance_to(t);
            broadcast(&st);
            let Shared { sim, tokens, grid, .. } = &mut *st;
            if let Some(g) = grid {
                g.after_tick(sim, tokens);
            }
        }
        let ms = t0.elapsed().as_secs_f64() * 1e3;
        window.count += 1;
        window.sum_ms += ms;
        window.max_ms = window.max_ms.max(ms);
        if last_report.elapsed() >= Duration::from_secs(1) {
            report(state, &window, opts.json);
            window = TickStats::default();
            last_report = tokio::time::Instant::now();
        }
    }
}

/// Sends this tick's snapshot to every client, fitted to its datagram size.
fn broadcast(st: &Shared) {
    if st.clients.is_empty() {
        return;
    }
    let snapshot = st.sim.snapshot();
    for c in st.clients.values() {
        let Some(max) = c.connection.max_datagram_size() else { continue };
        let centre = snapshot.ships.iter().find(|s| s.id == c.ship).map_or([0.0; 3], |s| s.position);
        match snapshot.encode_within(max, centre) {
            Ok(fitted) => {
                let _ = c.connection.send_datagram(Bytes::from(fitted.bytes));
            }
            Err(e) => warn!(error = %e, "snapshot does not fit a datagram"),
        }
    }
}

/// SIGTERM where the platform has it; never elsewhere.
struct SigTerm {
    #[cfg(unix)]
    signal: Option<tokio::signal::unix::Signal>,
}

impl SigTerm {
    fn new() -> Self {
        SigTerm {
            #[cfg(unix)]
            signal: tokio::signal::unix::signal(tokio::signal::unix::SignalKind::terminate()).ok(),
        }
    }

    async fn recv(&mut self) {
        #[cfg(unix)]
        if let Some(s) = self.signal.as_mut() {
            s.recv().await;
            return;
        }
        std::future::pending::<()>().await
    }
}

fn report(state: &State, w: &TickStats, json: bool) {
    let st = state.lock().expect("state lock");
    let sim = &st.sim;
    let mean = if w.count > 0 { w.sum_ms / w.count as f64 } else { 0.0 };
    if json {
        let ships: Vec<_> = sim
            .ships()
            .iter()
            .map(|s| {
                let p = &s.ship.pose;
                serde_json::json!({
                    "id": s.id, "position_m": p.position, "heading_rad": p.heading, "pitch_rad": p.pitch,
                    "roll_rad": p.roll, "speed_mps": s.ship.sail.speed, "sea_height_m": s.sea_height_m,
                })
            })
            .collect();
        println!(
            "{}",
            serde_json::json!({
                "tick": sim.tick_number(), "world_time_us": sim.time().as_micros(), "tick_mean_ms": mean,
                "tick_max_ms": w.max_ms, "tick_late_ms": w.late_ms, "ticks_skipped": w.skipped,
                "clients": st.clients.len(), "counters": sim.counters(), "requests": st.counts, "ships": ships,
                "grid": st.grid.as_ref().map(|g| serde_json::json!({
                    "cell": g.cell().to_string(), "store_commit_ms": g.commit_ms().0,
                    "store_commit_max_ms": g.commit_ms().1,
                })),
            })
        );
    } else {
        info!(
            tick = sim.tick_number(),
            t_s = sim.time().as_secs_f64(),
            ticks = w.count,
            mean_ms = format!("{mean:.2}"),
            max_ms = format!("{:.2}", w.max_ms),
            late_ms = format!("{:.2}", w.late_ms),
            skipped = w.skipped,
            clients = st.clients.len(),
            ships = sim.ships().len(),
            "tick"
        );
    }
}

//! The headless client: connect, sync the clock, compute the sea on the CPU from the
//! Welcome, interpolate snapshots, and measure how well all of it agrees with the server.

use std::collections::BTreeMap;
use std::net::SocketAddr;
use std::path::PathBuf;
use std::time::{Duration, Instant};

use anyhow::Context;
use bytes::Bytes;
use serde_json::json;
use swell_server::{frame, tls};
use swell_shared::net::clock::{ClockSample, ClockSync};
use swell_shared::net::codec;
use swell_shared::net::interp::{lerp, InterpBuffer};
use swell_shared::net::protocol::{
    ClientHello, ClientMessage, ClockPing, Event, Fire, Input, ServerMessage, Snapshot, Welcome, PROTOCOL_VERSION,
};
use swell_shared::net::validate::decode_checked;
use swell_shared::surface::WaterSurface;
use swell_shared::{scene, SeaState, WorldTime};

/// What the headless client does.
#[derive(Debug, Clone)]
pub struct HeadlessOptions {
    /// Server address.
    pub connect: SocketAddr,
    /// The server's certificate (DER), the only one trusted.
    pub cert: PathBuf,
    /// Seconds to stay connected.
    pub duration: f64,
    /// Print JSON lines instead of text.
    pub json: bool,
    /// Offset injected into this client's own clock, ms.
    pub clock_skew_ms: f64,
    /// Resume token from an earlier Welcome.
    pub resume: Option<u64>,
    /// Interpolation delay behind the newest snapshot, ms.
    pub interp_delay_ms: f64,
    /// Write `tick digest` lines of every decoded snapshot here.
    pub snapshot_log: Option<PathBuf>,
    /// Helm and sail to send.
    pub helm: f32,
    /// Sail setting to send.
    pub sail: f32,
    /// Test aid: also send this many hostile datagrams a tick (random bytes, truncated
    /// messages, NaN inputs), to prove the server shrugs them off.
    pub hostile: u32,
    /// Fire at this point once a second (tests and demos).
    pub fire_at: Option<[f64; 2]>,
    /// Send this world as an edit one second after joining (a scene file's world).
    pub edit_world: Option<swell_shared::WorldParams>,
    /// Scripted helm: a square wave of this period between `+helm` and `-helm`, starting
    /// at `+helm` for a quarter period.
    pub helm_period_s: Option<f64>,
    /// Shared with a window: the session publishes the world, the clock offset and the
    /// snapshots here, and takes the helm and sail from it.
    pub live: Option<std::sync::Arc<std::sync::Mutex<Live>>>,
}

/// Explosions kept for a window that has not taken them yet.
const MAX_PENDING_EXPLOSIONS: usize = 256;

/// A ship's hull (length, beam, depth, equilibrium draft, m) when its class is not known: a
/// mid-sized ship.
pub const DEFAULT_HULL: [f32; 4] = [32.0, 8.5, 6.4, 2.6];

/// What a running session shares with the window that draws it.
#[derive(Debug)]
pub struct Live {
    /// The world from the Welcome (None until it arrives), replaced by world edits.
    pub world: Option<swell_shared::WorldParams>,
    /// Counts the worlds received: the window rebuilds its sea when this changes.
    pub world_version: u64,
    /// Whether the server takes world edits.
    pub world_edits: bool,
    /// Length, beam, depth and equilibrium draft of each ship, m, from its class.
    pub hulls: std::collections::HashMap<u32, [f32; 4]>,
    /// Explosions received and not yet taken by the window.
    pub explosions: Vec<Event>,
    /// Reliable requests (shots, world edits) for the session to send.
    pub requests: Vec<ClientMessage>,
    /// Round-trip time of the newest clock exchange, ms.
    pub rtt_ms: Option<f64>,
    /// The ship this client steers.
    pub ship: u32,
    /// Server time minus local time, us, as the clock sync serves it (None until a pong).
    pub offset_us: Option<i64>,
    /// Received snapshots, for interpolation.
    pub buffer: InterpBuffer,
    /// The ships of the newest snapshot.
    pub ids: Vec<u32>,
    /// Helm and sail to send.
    pub input: (f32, f32),
    /// Why the session ended, once it has.
    pub ended: Option<String>,
}

impl Live {
    /// An empty share.
    pub fn new() -> Self {
        Live {
            world: None,
            world_version: 0,
            world_edits: false,
            hulls: Default::default(),
            explosions: Vec::new(),
            requests: Vec::new(),
            rtt_ms: None,
            ship: 0,
            offset_us: None,
            buffer: InterpBuffer::new(100_000),
            ids: Vec::new(),
            input: (0.0, 0.0),
            ended: None,
        }
    }

    /// The client's local clock, us (no skew: the window's).
    pub fn local_now_us() -> i64 {
        LocalClock { skew_us: 0 }.now_us()
    }
}

impl Default for Live {
    fn default() -> Self {
        Live::new()
    }
}

/// The client's own clock: Unix time in microseconds plus the injected skew.
#[derive(Debug, Clone, Copy)]
struct LocalClock {
    skew_us: i64,
}

impl LocalClock {
    fn now_us(&self) -> i64 {
        let unix =
            std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map_or(0, |d| d.as_micros() as i64);
        unix + self.skew_us
    }
}

/// Running measurements.
#[derive(Debug, Default)]
struct Stats {
    received: u64,
    ticks: BTreeMap<u64, ()>,
    /// Largest disagreement of the snapshots too old to be affected by a world edit.
    sea_disagreement_m: f64,
    sea_checks: u64,
    /// The newest snapshots' times and ships, with their disagreement: a world edit's event
    /// (reliable stream) can arrive after snapshots of the edited world (datagrams), which
    /// are then checked again against the new sea.
    recent: std::collections::VecDeque<Checked>,
    interp_err_m: f64,
    interp_checks: u64,
    rtt_ms: Vec<f64>,
    decode_errors: u64,
    explosions: u64,
    world_changes: u64,
    requests_sent: u64,
    /// Snapshots lost on the connections before the current one.
    lost_before: u64,
}

/// A snapshot's time, its ships' (x, y, server sea height), and their largest disagreement
/// with this client's sea.
type Checked = (i64, Vec<(f64, f64, f64)>, f64);

/// The client's seas: the Welcome's, then one per world edit, each from its start time on,
/// so a snapshot is checked against the sea the server had at its tick.
#[derive(Debug)]
struct Seas {
    seas: Vec<(i64, SeaState)>,
    retired: swell_shared::sea::SeaCounters,
}

impl Seas {
    fn at(&mut self, t_us: i64) -> &mut SeaState {
        let i = self.seas.iter().rposition(|(from, _)| *from <= t_us).unwrap_or(0);
        &mut self.seas[i].1
    }

    fn newest(&self) -> &SeaState {
        &self.seas.last().expect("the Welcome's sea").1
    }

    /// The work of every sea this session built.
    fn counters(&self) -> swell_shared::sea::SeaCounters {
        let mut c = self.retired;
        for (_, s) in &self.seas {
            c.transforms += s.counters().transforms;
            c.band_updates += s.counters().band_updates;
        }
        c
    }

    fn change(&mut self, from_us: i64, sea: SeaState) {
        self.seas.push((from_us, sea));
        if self.seas.len() > 3 {
            // Snapshots older than two edits ago are long gone; keep its work in the counters.
            let (_, old) = self.seas.remove(0);
            self.retired.transforms += old.counters().transforms;
            self.retired.band_updates += old.counters().band_updates;
        }
    }
}

/// The sea a client checks the server's heights on: the bands the server computes.
fn check_sea(world: swell_shared::WorldParams, bands: &[swell_shared::sea::BandChoice]) -> anyhow::Result<SeaState> {
    Ok(if bands.is_empty() { SeaState::new(world)? } else { SeaState::with_bands(world, bands)? })
}

/// Hull sizes by class name, from the Welcome.
fn class_sizes(w: &Welcome) -> std::collections::HashMap<String, [f32; 4]> {
    w.ship_classes.iter().map(|c| (c.name.clone(), [c.length_m, c.beam_m, c.depth_m, c.draft_m])).collect()
}

/// Snapshots missing between the first and the last tick seen on one connection.
fn lost(ticks: &BTreeMap<u64, ()>) -> u64 {
    let span = ticks.keys().next().zip(ticks.keys().next_back()).map_or(0, |(a, b)| b - a + 1);
    span.saturating_sub(ticks.len() as u64)
}

/// The own ship's sample at `m` against the straight line from `a` to `b` at `m`'s time, m.
fn off_line(a: &OwnSample, m: &OwnSample, b: &OwnSample) -> f64 {
    let u = (m.t_us - a.t_us) as f64 / (b.t_us - a.t_us).max(1) as f64;
    (0..3).map(|i| (a.p[i] + (b.p[i] - a.p[i]) * u - m.p[i]).powi(2)).sum::<f64>().sqrt()
}

/// Per handoff (a change of connection between consecutive own-ship samples): the worse of
/// the two samples at the seam against the line between its neighbours; and the largest of
/// the same measure away from seams.
fn seams(own: &[OwnSample], ship: u32) -> (Vec<serde_json::Value>, Option<f64>) {
    let mut handoffs = Vec::new();
    let mut interior: Option<f64> = None;
    for w in own.windows(3) {
        let [a, m, b] = w else { continue };
        if a.connection == m.connection && m.connection == b.connection {
            let e = off_line(a, m, b);
            interior = Some(interior.map_or(e, |x| x.max(e)));
        }
    }
    for (i, w) in own.windows(2).enumerate() {
        if w[0].connection == w[1].connection || i == 0 || i + 2 >= own.len() {
            continue;
        }
        let (a, m, s, n) = (&own[i - 1], &own[i], &own[i + 1], &own[i + 2]);
        let jump = off_line(a, m, s).max(off_line(m, s, n));
        handoffs.push(json!({
            "ship": ship, "at_us": s.t_us, "gap_us": s.t_us - m.t_us, "jump_m": jump,
        }));
    }
    (handoffs, interior)
}

/// The own ship at one snapshot, and which connection brought it.
#[derive(Debug, Clone, Copy)]
struct OwnSample {
    t_us: i64,
    p: [f64; 3],
    connection: u32,
}

/// One connection to a server: the Welcome and the task that reads the event stream.
struct Session {
    conn: quinn::Connection,
    /// The reliable stream's send half: shots and world edits go here.
    send: quinn::SendStream,
    welcome: Welcome,
    events: tokio::sync::mpsc::UnboundedReceiver<ServerMessage>,
    reader: tokio::task::JoinHandle<()>,
}

/// Connects to `addr`, trusting exactly `cert_der`, and says hello with `resume`.
async fn join(
    endpoint: &quinn::Endpoint,
    addr: SocketAddr,
    cert_der: Vec<u8>,
    resume: Option<u64>,
) -> anyhow::Result<Session> {
    let config = tls::client_config(cert_der.into())?;
    let conn =
        endpoint.connect_with(config, addr, "localhost")?.await.with_context(|| format!("connecting to {addr}"))?;
    let (mut send, mut recv) = conn.open_bi().await?;
    frame::write(
        &mut send,
        &ClientMessage::Hello(ClientHello {
            protocol_version: PROTOCOL_VERSION,
            client_name: "headless".into(),
            resume_token: resume,
        }),
    )
    .await?;
    let welcome = match frame::read::<ServerMessage>(&mut recv).await?.context("the server closed before Welcome")? {
        ServerMessage::Welcome(w) => w,
        ServerMessage::Rejected { reason } => anyhow::bail!("rejected by the server: {reason}"),
        other => anyhow::bail!("expected Welcome, got {other:?}"),
    };
    // Frames are read by their own task: a frame read is not cancel-safe, so it must not
    // sit in the select of the session loop where other branches would drop it half-way.
    let (events_tx, events) = tokio::sync::mpsc::unbounded_channel();
    let reader = tokio::spawn(async move {
        while let Ok(Some(msg)) = frame::read::<ServerMessage>(&mut recv).await {
            if events_tx.send(msg).is_err() {
                break;
            }
        }
    });
    Ok(Session { conn, send, welcome, events, reader })
}

/// Runs the headless client; returns the summary object.
///
/// A server of a grid may hand the client's ship to a neighbour and send
/// [`Event::Migrate`]: the client then connects there (trusting the certificate the event
/// carries, which came over the connection it already trusts) with the token it names, and
/// goes on with the same clock sync and interpolation buffer: world time is one for the
/// whole grid. Each handoff is measured (`handoffs` in the summary): the own ship's
/// snapshot on either side of the seam against the straight line between its neighbours
/// (`jump_m`); away from seams the same measure (`interior_jump_max_m`) is the curvature of
/// the motion alone, so a jump at the seam stands out above it.
pub async fn run(opts: HeadlessOptions) -> anyhow::Result<serde_json::Value> {
    let clock = LocalClock { skew_us: (opts.clock_skew_ms * 1e3).round() as i64 };
    let cert =
        std::fs::read(&opts.cert).with_context(|| format!("reading the server certificate {}", opts.cert.display()))?;
    let endpoint = quinn::Endpoint::client("127.0.0.1:0".parse().expect("address"))?;
    let Session { mut conn, mut send, mut welcome, mut events, mut reader } =
        join(&endpoint, opts.connect, cert, opts.resume).await?;
    let world = scene::world_from_toml(&welcome.world_toml, "Welcome.world_toml")?;
    let sizes = class_sizes(&welcome);
    if let Some(live) = &opts.live {
        let mut l = live.lock().expect("live lock");
        l.world = Some(world.clone());
        l.world_version += 1;
        l.world_edits = welcome.world_edits;
        l.ship = welcome.your_ship;
        l.buffer = InterpBuffer::new((1e6 / welcome.server_tick_hz).round() as i64);
        for s in &welcome.ships {
            l.hulls.insert(s.id, sizes.get(&s.class).copied().unwrap_or(DEFAULT_HULL));
        }
    }
    // The server's snapshots carry the heights of the bands it computes: check on those.
    let mut seas = Seas { seas: vec![(i64::MIN, check_sea(world, &welcome.sea_bands)?)], retired: Default::default() };
    let mut pending: Vec<ClientMessage> = opts
        .edit_world
        .iter()
        .map(|w| -> anyhow::Result<_> { Ok(ClientMessage::EditWorld { world_toml: scene::world_to_toml(w)? }) })
        .collect::<anyhow::Result<_>>()?;
    let true_offset_ms = opts.clock_skew_ms;
    let mut sync = ClockSync::new();
    let mut stats = Stats::default();
    let tick_us = (1e6 / welcome.server_tick_hz).round() as i64;
    let mut history = History {
        buffer: InterpBuffer::new(tick_us),
        last_two: Vec::new(),
        own: Vec::new(),
        connection: 0,
        ship: welcome.your_ship,
    };
    let mut log = match &opts.snapshot_log {
        Some(p) => Some(std::fs::File::create(p)?),
        None => None,
    };
    let mut migrations = Vec::new();
    let started = Instant::now();
    let end = started + Duration::from_secs_f64(opts.duration);
    let mut ping = tokio::time::interval(Duration::from_millis(100));
    let mut second = tokio::time::interval(Duration::from_secs(1));
    second.tick().await;
    let mut seq = 0u32;
    let mut shutdown = None;
    // Offsets are reported as "client clock minus server clock" once the world epoch is
    // taken out, so the true value is exactly the injected skew.
    let est_offset_ms = |sync: &ClockSync, local: i64, epoch_unix_us: i64| {
        sync.offset_us(local).map(|o| -(o + epoch_unix_us as f64) / 1e3)
    };
    loop {
        tokio::select! {
            _ = tokio::time::sleep_until(end.into()) => break,
            _ = ping.tick() => {
                seq = seq.wrapping_add(1);
                // Reliable requests: the window's, and the scripted shot and edit.
                if let Some(live) = &opts.live {
                    pending.append(&mut live.lock().expect("live lock").requests);
                }
                if let Some(target) = opts.fire_at.filter(|_| seq % 10 == 0) {
                    pending.push(ClientMessage::Fire(Fire { seq: seq / 10, target }));
                }
                if started.elapsed() > Duration::from_secs(1) {
                    for m in pending.drain(..) {
                        frame::write(&mut send, &m).await?;
                        stats.requests_sent += 1;
                    }
                }
                let (mut helm, sail) = opts.live.as_ref().map_or((opts.helm, opts.sail), |l| l.lock().expect("live lock").input);
                if let Some(p) = opts.helm_period_s {
                    let phase = (started.elapsed().as_secs_f64() / p + 0.25).rem_euclid(1.0);
                    if phase >= 0.5 {
                        helm = -helm;
                    }
                }
                let msgs = [
                    ClientMessage::Ping(ClockPing { client_send_us: clock.now_us(), seq }),
                    ClientMessage::Input(Input { seq, helm, sail }),
                ];
                for m in msgs {
                    let _ = conn.send_datagram(Bytes::from(codec::encode(&m)?));
                }
                for i in 0..opts.hostile {
                    let _ = conn.send_datagram(Bytes::from(hostile_datagram(seq, i)?));
                }
            }
            _ = second.tick() => {
                if opts.json {
                    let local = clock.now_us();
                    println!("{}", json!({
                        "t_s": started.elapsed().as_secs_f64(),
                        "clock_offset_est_ms": est_offset_ms(&sync, local, welcome.epoch_unix_us),
                        "clock_uncertainty_ms": sync.uncertainty_us().map(|u| u / 1e3),
                        "locked": sync.locked(),
                        "snapshots_received": stats.received,
                        "own_ship": sync.server_time(local)
                            .and_then(|now| history.buffer.sample(welcome.your_ship, now - (opts.interp_delay_ms * 1e3) as i64))
                            .map(|s| s.position),
                    }));
                }
            }
            ev = events.recv() => match ev {
                Some(ServerMessage::Event(Event::ServerShutdown { reason })) => { shutdown = Some(reason); break; }
                Some(ServerMessage::Event(Event::WorldChanged { time_us, world_toml, sea_bands })) => {
                    let world = scene::world_from_toml(&world_toml, "WorldChanged.world_toml")?;
                    stats.world_changes += 1;
                    seas.change(time_us, check_sea(world.clone(), &sea_bands)?);
                    for (t, points, err) in stats.recent.iter_mut().filter(|(t, ..)| *t >= time_us) {
                        *err = sea_check(&mut seas, *t, points);
                    }
                    if let Some(live) = &opts.live {
                        let mut l = live.lock().expect("live lock");
                        l.world = Some(world);
                        l.world_version += 1;
                    }
                }
                Some(ServerMessage::Event(ev @ Event::Explosion { .. })) => {
                    stats.explosions += 1;
                    if let Some(live) = &opts.live {
                        let mut l = live.lock().expect("live lock");
                        if l.explosions.len() >= MAX_PENDING_EXPLOSIONS {
                            l.explosions.remove(0); // a window that is not taking them keeps the newest
                        }
                        l.explosions.push(ev);
                    }
                }
                Some(ServerMessage::Event(Event::ShipSpawned { id, class })) => {
                    if let Some(live) = &opts.live {
                        live.lock().expect("live lock").hulls.insert(id, sizes.get(&class).copied().unwrap_or(DEFAULT_HULL));
                    }
                }
                Some(ServerMessage::Event(Event::Migrate { addr, cert_der, resume_token, ship })) => {
                    let target = tokio::net::lookup_host(&addr).await.ok().and_then(|mut a| a.next())
                        .with_context(|| format!("migrating to {addr}: cannot resolve it"))?;
                    let next = join(&endpoint, target, cert_der, Some(resume_token)).await
                        .with_context(|| format!("migrating ship {ship} to {addr}"))?;
                    reader.abort();
                    conn.close(0u32.into(), b"migrated");
                    history.connection += 1;
                    stats.lost_before += lost(&stats.ticks);
                    stats.ticks.clear();
                    migrations.push(json!({"ship": ship, "to": addr, "local_time_s": started.elapsed().as_secs_f64()}));
                    Session { conn, send, welcome, events, reader } = next;
                    if let Some(live) = &opts.live {
                        live.lock().expect("live lock").ship = welcome.your_ship;
                    }
                }
                Some(_) => {}
                None => break,
            },
            dg = conn.read_datagram() => {
                let Ok(bytes) = dg else {
                    // Closed: a shutdown event may still sit in the channel.
                    while let Ok(msg) = events.try_recv() {
                        if let ServerMessage::Event(Event::ServerShutdown { reason }) = msg {
                            shutdown = Some(reason);
                        }
                    }
                    break;
                };
                let t3 = clock.now_us();
                match decode_checked::<ServerMessage>(&bytes) {
                    Ok(ServerMessage::Pong(p)) => {
                        if let Ok(s) = ClockSample::from_exchange(p.client_send_us, p.server_recv_us, p.server_send_us, t3) {
                            stats.rtt_ms.push(s.delay_us as f64 / 1e3);
                            let _ = sync.add_sample(s);
                            if let Some(live) = &opts.live {
                                let mut l = live.lock().expect("live lock");
                                l.offset_us = sync.server_time(t3).map(|st| st - t3);
                                l.rtt_ms = Some(s.delay_us as f64 / 1e3);
                            }
                        }
                    }
                    Ok(ServerMessage::Snapshot(s)) => {
                        if let Some(live) = &opts.live {
                            let mut l = live.lock().expect("live lock");
                            l.ids = s.ships.iter().map(|x| x.id).collect();
                            l.buffer.push(s.clone());
                        }
                        on_snapshot(s, &mut seas, &mut history, &mut stats, log.as_mut())?
                    }
                    Ok(_) => {}
                    Err(_) => stats.decode_errors += 1,
                }
            }
        }
    }
    reader.abort();
    conn.close(0u32.into(), b"bye");
    endpoint.wait_idle().await;
    let local = clock.now_us();
    stats.rtt_ms.sort_by(f64::total_cmp);
    let (handoffs, interior) = seams(&history.own, welcome.your_ship);
    Ok(json!({
        "summary": {
            "ship_id": welcome.your_ship,
            "resume_token": welcome.resume_token,
            "clock_offset_est_ms": est_offset_ms(&sync, local, welcome.epoch_unix_us),
            "clock_offset_true_ms": true_offset_ms,
            "clock_uncertainty_ms": sync.uncertainty_us().map(|u| u / 1e3),
            "clock_drift_ppm": sync.drift_ppm(),
            "rtt_ms": stats.rtt_ms.get(stats.rtt_ms.len() / 2),
            "rtt_min_ms": stats.rtt_ms.first(),
            "snapshots_received": stats.received,
            "snapshots_lost": stats.lost_before + lost(&stats.ticks),
            "sea_height_disagreement_m": stats.recent.iter().fold(stats.sea_disagreement_m, |m, r| m.max(r.2)),
            "sea_height_checks": stats.sea_checks,
            "interp_pose_err_m": stats.interp_err_m,
            "interp_checks": stats.interp_checks,
            "decode_errors": stats.decode_errors,
            "explosions_received": stats.explosions,
            "world_changes_received": stats.world_changes,
            "requests_sent": stats.requests_sent,
            "server_shutdown": shutdown,
            "sea_bands": seas.newest().band_choices(),
            // What this client ran: its CPU check sea's transforms; it draws nothing, so no
            // foam, spray or eWave (fields the renderer's counters share).
            "counters": {
                "cascade_transforms": seas.counters().transforms,
                "band_updates": seas.counters().band_updates,
                "foam_passes": 0,
                "spray_passes": 0,
                "ewave_steps": 0,
            },
            "migrations": migrations,
            "handoffs": handoffs,
            "handoff_jump_max_m": handoffs.iter().filter_map(|h| h["jump_m"].as_f64()).fold(None, |m: Option<f64>, x| Some(m.map_or(x, |m| m.max(x)))),
            "interior_jump_max_m": interior,
        }
    }))
}

/// Received snapshots: the interpolation buffer that rendering reads, and the two newest
/// for the lost-snapshot measurement.
#[derive(Debug)]
struct History {
    buffer: InterpBuffer,
    last_two: Vec<Snapshot>,
    /// Every snapshot of the own ship, for the handoff measure.
    own: Vec<OwnSample>,
    /// How many times the client has migrated.
    connection: u32,
    /// The own ship.
    ship: u32,
}

/// Checks a snapshot against the client's own sea, logs its digest, and measures what
/// interpolation would have shown had the previous one been lost.
fn on_snapshot(
    mut s: Snapshot,
    seas: &mut Seas,
    history: &mut History,
    stats: &mut Stats,
    log: Option<&mut std::fs::File>,
) -> anyhow::Result<()> {
    // Order by world time, which every server of a grid shares (tick numbers are per server).
    if stats.ticks.insert(s.tick, ()).is_some()
        || history.last_two.last().is_some_and(|b| b.server_time_us >= s.server_time_us)
    {
        return Ok(()); // duplicate or out of order: the newer state is already applied
    }
    stats.received += 1;
    s.ships.sort_by_key(|x| x.id); // canonical order: the server sorts by distance from us
    if let Some(f) = log {
        use std::io::Write;
        let canonical = codec::encode(&s)?;
        writeln!(f, "{} {}", s.tick, tls::fingerprint(&canonical))?;
    }
    let points: Vec<_> = s.ships.iter().map(|x| (x.position[0], x.position[1], x.sea_height_m)).collect();
    let err = sea_check(seas, s.server_time_us, &points);
    stats.sea_checks += points.len() as u64;
    stats.recent.push_back((s.server_time_us, points, err));
    if stats.recent.len() > RECHECK_SNAPSHOTS {
        let (_, _, old) = stats.recent.pop_front().expect("non-empty");
        stats.sea_disagreement_m = stats.sea_disagreement_m.max(old);
    }
    // The previous snapshot, interpolated from its neighbours alone.
    if let [a, m] = &history.last_two[..] {
        let u = (m.server_time_us - a.server_time_us) as f64 / (s.server_time_us - a.server_time_us) as f64;
        for ship in &m.ships {
            let (Some(sa), Some(sb)) =
                (a.ships.iter().find(|x| x.id == ship.id), s.ships.iter().find(|x| x.id == ship.id))
            else {
                continue;
            };
            let p = lerp(sa, sb, u).position;
            let e = (0..3).map(|i| (p[i] - ship.position[i]).powi(2)).sum::<f64>().sqrt();
            stats.interp_err_m = stats.interp_err_m.max(e);
            stats.interp_checks += 1;
        }
    }
    if let Some(own) = s.ships.iter().find(|x| x.id == history.ship) {
        history.own.push(OwnSample { t_us: s.server_time_us, p: own.position, connection: history.connection });
    }
    history.last_two.push(s.clone());
    if history.last_two.len() > 2 {
        history.last_two.remove(0);
    }
    history.buffer.push(s);
    Ok(())
}

/// Snapshots kept for a re-check when a world edit arrives late (2 s at 10 Hz).
const RECHECK_SNAPSHOTS: usize = 20;

/// The largest difference between the server's sea heights at `points` (x, y, height) and
/// this client's sea at `t_us`.
fn sea_check(seas: &mut Seas, t_us: i64, points: &[(f64, f64, f64)]) -> f64 {
    let sea = seas.at(t_us);
    sea.update(WorldTime::from_micros(t_us));
    points.iter().map(|&(x, y, h)| (sea.water_height(x, y) - h).abs()).fold(0.0, f64::max)
}

/// A hostile datagram: an input with NaN or huge values, a truncated message, or noise.
fn hostile_datagram(seq: u32, i: u32) -> anyhow::Result<Vec<u8>> {
    let h = swell_shared::hash::mix64(((seq as u64) << 32) | i as u64);
    Ok(match h % 4 {
        0 => codec::encode(&ClientMessage::Input(Input { seq: seq + 1_000_000, helm: f32::NAN, sail: f32::INFINITY }))?,
        1 => codec::encode(&ClientMessage::Input(Input { seq: seq + 1_000_000, helm: 1e30, sail: -5.0 }))?,
        2 => {
            let mut b = codec::encode(&ClientMessage::Ping(ClockPing { client_send_us: i64::MAX, seq }))?;
            b.truncate(b.len() / 2);
            b
        }
        _ => (0..(h % 200) as usize).map(|k| swell_shared::hash::mix64(h ^ k as u64) as u8).collect(),
    })
}

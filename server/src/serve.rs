//! The I/O shell around [`crate::core::Server`]: the QUIC endpoint, one task per connection
//! ([`crate::connection`]), and one driver task that owns the core. The driver feeds the core
//! every input from a bounded channel with the clock's world time, sleeps until its
//! `poll_timeout`, and carries out its outputs: datagrams and stream messages to clients,
//! closes, store batches and link messages (to [`crate::grid`]'s store thread and link
//! tasks). It decides nothing.

use std::collections::HashMap;
use std::time::Duration;

use anyhow::Context;
use bytes::Bytes;
use swell_shared::net::protocol::{Event, ServerMessage};
use swell_shared::scene;
use tokio::sync::mpsc;
use tracing::{info, warn};

use crate::clock::ServerClock;
use crate::connection::{self, ClientHandle, ToDriver};
use crate::core::{Admission, ClientId, Config, Input, Output, Replication, Server};
use crate::grid::GridShell;
use crate::health::Health;
use crate::signal::SigTerm;
use crate::sim::Simulation;
use crate::status::{self, TickStats};
use crate::tls;

pub use crate::options::{Extras, ServerOptions};

/// Inputs waiting for the driver, at most.
const INPUT_QUEUE: usize = 8192;

/// Runs a server until its duration ends or SIGINT/SIGTERM arrives.
pub async fn serve(opts: ServerOptions) -> anyhow::Result<()> {
    serve_with(opts, Extras::default()).await
}

fn random_secret() -> [u8; 32] {
    let mut b = [0u8; 32];
    ring::rand::SecureRandom::fill(&ring::rand::SystemRandom::new(), &mut b).expect("system randomness");
    b
}

/// [`serve`] with a grid cell, a health endpoint and a drain period.
pub async fn serve_with(opts: ServerOptions, extras: Extras) -> anyhow::Result<()> {
    if !(opts.tick_hz.is_finite() && opts.tick_hz > 0.0 && opts.tick_hz <= 1000.0) {
        anyhow::bail!("--tick-hz {}: must be a rate in (0, 1000] Hz", opts.tick_hz);
    }
    let tick_us = ((1e6 / opts.tick_hz).round() as i64).max(1);
    let pose_log = extras.pose_log.as_deref().map(crate::pose_log::PoseLog::create).transpose()?;
    let (server_config, cert) = tls::server_config()?;
    let endpoint = crate::udp::endpoint(opts.bind, Some(server_config))?;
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
    let (tx, rx) = mpsc::channel(INPUT_QUEUE);
    let (clock, core, grid) = match &extras.grid {
        None => {
            let clock = opts.clock.unwrap_or_else(|| ServerClock::new(opts.start_time));
            let unix_now =
                std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map_or(0, |d| d.as_micros());
            let epoch_unix_us = unix_now as i64 - clock.now().as_micros();
            let sim = if opts.full {
                Simulation::full(&opts.scene, clock.now())?
            } else {
                Simulation::new(&opts.scene, clock.now())?
            };
            let config = Config {
                tick_us,
                allow_world_edits: opts.allow_world_edits,
                epoch_unix_us,
                secret: random_secret(),
                limits: opts.limits,
                on_disconnect: opts.scene.server.on_disconnect,
                replication: Replication::of(&opts.scene.server),
                cell: None,
            };
            (clock, Server::new(config, sim, world_toml, clock.now()), None)
        }
        Some(g) => {
            let clock = ServerClock::grid(g.grid.epoch_unix_us, tick_us);
            let config = Config {
                tick_us,
                allow_world_edits: false,
                epoch_unix_us: g.grid.epoch_unix_us,
                secret: random_secret(),
                limits: opts.limits,
                on_disconnect: opts.scene.server.on_disconnect,
                replication: Replication::of(&opts.scene.server),
                cell: Some(g.core_config()),
            };
            let (core, shell) =
                GridShell::open(g, &opts.scene, &world_toml, cert.as_ref().to_vec(), config, clock.now(), tx.clone())?;
            (clock, core, Some(shell))
        }
    };
    if opts.json {
        let sim = core.sim();
        let bands: Vec<_> = sim.sea_bands().iter().map(|b| serde_json::json!({ "index": b.index, "n": b.n })).collect();
        let features: Vec<_> =
            sim.plan().features.iter().map(|f| serde_json::json!({ "name": f.name, "enabled": f.enabled })).collect();
        let (fields, transforms) = (sim.plan().fields, sim.plan().transforms_per_step);
        println!(
            "{}",
            serde_json::json!({ "plan": {
                "full": opts.full, "bands": bands, "fields": fields, "transforms_per_tick": transforms,
                "features": features,
            } })
        );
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
    let acceptor = tokio::spawn(accept_loop(endpoint.clone(), tx.clone()));
    health.set_serving(true);
    let mut driver = Driver {
        core,
        clock,
        tx,
        rx,
        clients: HashMap::new(),
        grid,
        health,
        json: opts.json,
        commit_ms: None,
        pose_log,
    };
    let reason = driver.run(opts.duration).await;
    info!(reason, grace_s = extras.grace.as_secs_f64(), "shutting down");
    driver.health.set_draining();
    driver.drain(reason, extras.grace).await;
    endpoint.close(0u32.into(), b"server shutting down");
    let _ = tokio::time::timeout(Duration::from_secs(2).min(extras.grace), endpoint.wait_idle()).await;
    acceptor.abort();
    #[cfg(feature = "agones")]
    agones.shutdown().await;
    let _ = std::fs::remove_file(&cert_path);
    Ok(())
}

/// Hands every connection attempt to the driver, which asks the core to admit it.
async fn accept_loop(endpoint: quinn::Endpoint, tx: mpsc::Sender<ToDriver>) {
    while let Some(incoming) = endpoint.accept().await {
        if tx.send(ToDriver::Incoming(Box::new(incoming))).await.is_err() {
            break;
        }
    }
}

/// Messages the driver takes from its queue at once, after the one that woke it.
const DRAIN: usize = 64;

/// The task that owns the core.
struct Driver {
    core: Server,
    clock: ServerClock,
    tx: mpsc::Sender<ToDriver>,
    rx: mpsc::Receiver<ToDriver>,
    clients: HashMap<ClientId, ClientHandle>,
    grid: Option<GridShell>,
    health: std::sync::Arc<Health>,
    json: bool,
    commit_ms: Option<status::CommitMs>,
    pose_log: Option<crate::pose_log::PoseLog>,
}

impl Driver {
    /// Feeds the core until the duration ends or a signal comes; returns why it stopped.
    async fn run(&mut self, duration: Option<Duration>) -> &'static str {
        let began = tokio::time::Instant::now();
        let end = duration.map(|d| began + d);
        let mut report = tokio::time::interval(Duration::from_secs(1));
        report.tick().await;
        let mut window = TickStats::new(&self.core);
        let mut term = SigTerm::new();
        self.dispatch();
        loop {
            let wake = self.core.poll_timeout().map(|t| tokio::time::Instant::from_std(self.clock.instant_at(t)));
            tokio::select! {
                m = self.rx.recv() => match m {
                    Some(m) => {
                        self.take(m);
                        // What else is waiting, taken before the loop asks the core for its
                        // next deadline again (a question over every session) and sets up
                        // its wake-ups: 500 clients' datagrams are some 5,000 messages a
                        // second. At most `DRAIN` of them, so a due tick waits for at most
                        // that many messages' handling (an ack of a 170-ship view is some
                        // 13 us: under a millisecond in all).
                        for _ in 0..DRAIN {
                            let Ok(m) = self.rx.try_recv() else { break };
                            self.take(m);
                        }
                    }
                    None => return "stopped",
                },
                _ = sleep_until(wake) => {
                    let ticks = self.core.timing().ticks;
                    let (t0, cpu0) = (std::time::Instant::now(), status::thread_cpu_ms());
                    self.core.handle(self.clock.now(), Input::Timeout);
                    if self.core.timing().ticks > ticks {
                        let (ms, cpu_ms) = (t0.elapsed().as_secs_f64() * 1e3, status::thread_cpu_ms() - cpu0);
                        window.add(ms, cpu_ms, self.core.timing().last_late_us);
                        self.health.ticked();
                        self.log_poses();
                    }
                }
                _ = report.tick() => {
                    status::report(&self.core, &window, self.commit_ms, self.json);
                    window = TickStats::new(&self.core);
                    if let Some(log) = self.pose_log.as_mut() {
                        log.flush();
                    }
                }
                _ = sleep_until(end) => return "duration reached",
                _ = tokio::signal::ctrl_c() => return "SIGINT",
                _ = term.recv() => return "SIGTERM",
            }
            self.dispatch();
        }
    }

    /// Every ship's pose after the tick just run, to the pose log if there is one.
    fn log_poses(&mut self) {
        let Some(log) = self.pose_log.as_mut() else { return };
        let sim = self.core.sim();
        let t = sim.time().as_micros();
        for s in sim.ships() {
            let p = &s.ship.pose;
            log.pose(t, s.id, p.position, p.heading, p.pitch, p.roll);
        }
    }

    fn take(&mut self, m: ToDriver) {
        let now = self.clock.now();
        match m {
            ToDriver::Core(input) => {
                if let Input::Disconnected { client } = &input {
                    self.clients.remove(client);
                }
                self.core.handle(now, input);
            }
            ToDriver::Incoming(incoming) => {
                let incoming = *incoming;
                match self.core.admit(now, incoming.remote_address(), incoming.remote_address_validated()) {
                    Admission::Accept(client) => {
                        tokio::spawn(connection::run(incoming, client, self.tx.clone(), self.clock));
                    }
                    Admission::Retry if incoming.may_retry() => {
                        let _ = incoming.retry();
                    }
                    Admission::Retry | Admission::Refuse(_) => incoming.refuse(),
                }
            }
            ToDriver::Joined { client, handle } => {
                let (remote, max_datagram) =
                    (handle.conn.remote_address(), handle.conn.max_datagram_size().unwrap_or(0));
                self.clients.insert(client, handle);
                self.core.handle(now, Input::Connected { client, remote, max_datagram });
            }
            ToDriver::Committed { batch, ms } => {
                let max = self.commit_ms.map_or(ms, |c| c.1.max(ms));
                self.commit_ms = Some((ms, max));
                self.core.handle(now, Input::Committed { batch });
            }
        }
    }

    /// Carries out every output the core has.
    fn dispatch(&mut self) {
        while let Some(out) = self.core.poll_output() {
            match out {
                Output::Datagram { client, bytes } => {
                    if let Some(c) = self.clients.get(&client) {
                        let _ = c.conn.send_datagram(Bytes::from(bytes));
                    }
                }
                Output::Send { client, message } => self.send(client, message),
                Output::Migrate { client, addr, cert_der, resume_token, ship, .. } => {
                    self.send(client, ServerMessage::Event(Event::Migrate { addr, cert_der, resume_token, ship }))
                }
                Output::Close { client, reason } => {
                    if let Some(c) = self.clients.get(&client) {
                        c.conn.close(1u32.into(), reason.as_bytes());
                    }
                }
                Output::Persist(batch) => match &self.grid {
                    Some(g) => g.persist(batch),
                    None => warn!(batch = %batch.id, "a batch without a store"),
                },
                Output::Link { to, message } => {
                    if let Some(g) = &self.grid {
                        g.link(to, message);
                    }
                }
            }
        }
    }

    fn send(&mut self, client: ClientId, message: ServerMessage) {
        let Some(c) = self.clients.get(&client) else { return };
        if c.events.try_send(message).is_err() {
            // A message is lost: the core closes the client.
            self.core.handle(self.clock.now(), Input::StreamBlocked { client, lost: true });
        }
    }

    /// Shuts down within `grace`: the core tells every client and saves every ship; the
    /// queues close so each writer finishes its stream; then the last batch must commit.
    async fn drain(&mut self, reason: &str, grace: Duration) {
        let deadline = tokio::time::Instant::now() + grace;
        self.core.handle(self.clock.now(), Input::Shutdown { reason: reason.to_string() });
        self.dispatch();
        let ships = self.core.sim().ships().len();
        let conns: Vec<quinn::Connection> = self.clients.drain().map(|(_, h)| h.conn).collect();
        let close_by = (tokio::time::Instant::now() + Duration::from_secs(3)).min(deadline);
        for c in conns {
            // Each client closes once it has read the shutdown event.
            let _ = tokio::time::timeout_at(close_by, c.closed()).await;
        }
        let Some(g) = self.grid.take() else { return };
        while !self.core.is_durable() {
            match tokio::time::timeout_at(deadline, self.rx.recv()).await {
                Ok(Some(ToDriver::Committed { batch, .. })) => {
                    self.core.handle(self.clock.now(), Input::Committed { batch })
                }
                Ok(Some(_)) => {}
                Ok(None) | Err(_) => break,
            }
        }
        if self.core.is_durable() {
            info!(ships, "ships saved");
        } else {
            warn!(ships, "the last save did not commit within the grace period");
        }
        g.close();
    }
}

async fn sleep_until(at: Option<tokio::time::Instant>) {
    match at {
        Some(at) => tokio::time::sleep_until(at).await,
        None => std::future::pending().await,
    }
}

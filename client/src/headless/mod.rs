//! The headless client: a [`Session`] driven over the quinn driver ([`crate::net`]) by an
//! async loop, a [`Script`] of test knobs, and the measurements of how well everything
//! agrees with the server ([`measure`]): it syncs the clock, computes the sea on the CPU
//! from the Welcome, follows the snapshots and prints a summary.
//!
//! A server of a grid may hand the client's ship to a neighbour and send `Event::Migrate`:
//! the session then connects there (trusting the certificate the event carries, which came
//! over the connection it already trusts) with the token it names, and goes on with the
//! same clock sync and interpolation buffer: world time is one for the whole grid. Each
//! handoff is measured (`handoffs` in the summary): the own ship's snapshot on either side
//! of the seam against the straight line between its neighbours (`jump_m`); away from seams
//! the same measure (`interior_jump_max_m`) is the curvature of the motion alone, so a jump
//! at the seam stands out above it.

mod measure;
mod script;

use std::net::SocketAddr;
use std::path::PathBuf;

use anyhow::Context;
use serde_json::json;
use swell_shared::net::protocol::ClientMessage;

use crate::net::{self, LocalClock, Transmit};
use crate::session::{self, Config, End, Event, Input, LocalTime, Output, Session, Target};
use measure::Measure;
pub use script::Script;

/// What the headless client does.
#[derive(Debug, Clone)]
pub struct Options {
    /// Server address.
    pub connect: SocketAddr,
    /// The server's certificate (DER), the only one trusted.
    pub cert: PathBuf,
    /// Seconds to stay connected, from the Welcome.
    pub duration: f64,
    /// Print a JSON line a second.
    pub json: bool,
    /// Resume token from an earlier Welcome.
    pub resume: Option<u64>,
    /// Interpolation delay behind the synced server time, ms.
    pub interp_delay_ms: f64,
    /// Offset injected into this client's own clock, ms (the true offset the summary
    /// compares its estimate with).
    pub clock_skew_ms: f64,
    /// Write `tick digest` lines of every snapshot taken here.
    pub snapshot_log: Option<PathBuf>,
    /// Write the poses the client reconstructs here (`--pose-log`): at each newest
    /// snapshot's world time, one `time_us id x y z heading pitch roll` line per ship it
    /// shows, the server's pose log's format.
    pub pose_log: Option<PathBuf>,
    /// The test knobs' commands.
    pub script: Script,
}

/// Runs the headless client; returns the summary object.
pub async fn run(opts: Options) -> anyhow::Result<serde_json::Value> {
    let clock = LocalClock::new((opts.clock_skew_ms * 1e3).round() as i64);
    let cert_der =
        std::fs::read(&opts.cert).with_context(|| format!("reading the server certificate {}", opts.cert.display()))?;
    let log = match &opts.snapshot_log {
        Some(p) => Some(std::fs::File::create(p).with_context(|| format!("creating {}", p.display()))?),
        None => None,
    };
    let pose_log = opts.pose_log.as_deref().map(swell_server::pose_log::PoseLog::create).transpose()?;
    // The network driver on a thread of its own: it stamps each datagram as it arrives (the
    // clock samples' receive times) while this loop poses the ships on its own sea.
    let mut link = net::Link::spawn_thread(clock)?;
    let target = Target { addr: opts.connect.to_string(), cert_der, resume_token: opts.resume };
    let config = Config {
        target,
        name: "headless".into(),
        interp_delay_us: (opts.interp_delay_ms * 1e3).round() as i64,
        posing: session::Posing::Sea,
    };
    let mut session = Session::new(config, clock.now());
    let mut script = script::Running::new(opts.script.clone());
    session.handle(clock.now(), Input::Command(script.start()));
    let mut run =
        Run { measure: None, log, pose_log, joined_at: None, next_report: 0, migrations: Vec::new(), shutdown: None };
    let end = loop {
        while let Some(out) = session.poll_output() {
            let ping = match &out {
                Output::Datagram { conn, message: ClientMessage::Ping(p) } => Some((*conn, p.seq)),
                _ => None,
            };
            link.send(Transmit::Output(out)).await?;
            for i in 0..ping.map_or(0, |_| script.hostile()) {
                let (conn, seq) = ping.expect("a ping");
                link.send(Transmit::RawDatagram { conn, bytes: script::hostile_datagram(seq, i)? }).await?;
            }
        }
        if let Some(end) = run.events(&mut session, clock.now())? {
            break end;
        }
        let now = clock.now();
        let Some(joined) = run.joined_at else {
            // Not yet welcomed: only the session's deadline and the network wake it.
            let deadline = session.poll_timeout();
            wait(&mut session, &mut link, clock, deadline).await?;
            continue;
        };
        let since = |t: LocalTime| t.as_micros() - joined.as_micros();
        if since(now) as f64 >= opts.duration * 1e6 {
            session.handle(now, Input::Command(session::Command::Quit));
            continue;
        }
        for c in script.due(since(now)) {
            session.handle(now, Input::Command(c));
        }
        if since(now) >= run.next_report {
            // One line, even after a stall: the next one a whole second on.
            run.next_report = (since(now) / 1_000_000 + 1) * 1_000_000;
            if opts.json {
                println!("{}", run.report(&mut session, now, since(now)));
            }
        }
        let end_at = joined.saturating_add_us((opts.duration * 1e6).round() as i64);
        let at = |us: i64| joined.saturating_add_us(us);
        let deadline = [session.poll_timeout(), script.next_due_us().map(at), Some(at(run.next_report)), Some(end_at)]
            .into_iter()
            .flatten()
            .min();
        wait(&mut session, &mut link, clock, deadline).await?;
    };
    link.finish().await;
    match end {
        End::Rejected { reason } => anyhow::bail!("rejected by the server: {reason}"),
        End::Failed { reason } => anyhow::bail!(reason),
        End::Shutdown { reason } => run.shutdown = Some(reason),
        End::Quit | End::Lost { .. } => {}
    }
    let measure = run.measure.context("the session ended before a Welcome")?;
    Ok(measure.summary(&session, clock.now().as_micros(), opts.clock_skew_ms, run.shutdown, run.migrations))
}

/// Waits for the next input (handed to the session) or until `deadline` (then the
/// session's timeout, if it is due).
async fn wait(
    session: &mut Session,
    link: &mut net::Link,
    clock: LocalClock,
    deadline: Option<LocalTime>,
) -> anyhow::Result<()> {
    let sleep = tokio::time::sleep(deadline.map_or(std::time::Duration::from_secs(3600), |d| clock.until(d)));
    tokio::select! {
        input = link.recv() => {
            let input = input.context("the network driver stopped")?;
            session.handle(clock.now(), input);
        }
        _ = sleep => {}
    }
    let now = clock.now();
    if session.poll_timeout().is_some_and(|t| t <= now) {
        session.handle(now, Input::Timeout);
    }
    Ok(())
}

/// The run's state outside the session: measurements, times, what the summary lists.
#[derive(Debug)]
struct Run {
    /// Built at the first Welcome (it needs the world).
    measure: Option<Measure>,
    log: Option<std::fs::File>,
    pose_log: Option<swell_server::pose_log::PoseLog>,
    joined_at: Option<LocalTime>,
    /// Next JSON line, us after the Welcome.
    next_report: i64,
    migrations: Vec<serde_json::Value>,
    shutdown: Option<String>,
}

impl Run {
    /// Takes the session's events into the measurements; the end, once it comes.
    fn events(&mut self, session: &mut Session, now: LocalTime) -> anyhow::Result<Option<End>> {
        while let Some(ev) = session.poll_event() {
            match ev {
                Event::Joined { .. } if self.measure.is_none() => {
                    let world = session.world().context("joined without a world")?.clone();
                    self.measure = Some(Measure::new(world, session.sea_bands(), self.log.take())?);
                    self.joined_at = Some(now);
                    self.next_report = 1_000_000;
                }
                Event::Joined { .. } => {}
                Event::WorldChanged { from_us, world, sea_bands } => {
                    if let Some(m) = self.measure.as_mut() {
                        m.on_world_changed(from_us, world, &sea_bands)?;
                    }
                }
                Event::Snapshot { conn, snapshot, decoded, probe, newest, .. } => {
                    if let (Some(m), Some(ship)) = (self.measure.as_mut(), session.own_ship()) {
                        m.on_snapshot(conn, &snapshot, &decoded, probe, newest, ship)?;
                    }
                    if let (Some(log), true) = (self.pose_log.as_mut(), newest) {
                        let t = snapshot.server_time_us;
                        for &id in session.ships() {
                            if let Some(s) = session.ship_at(id, t) {
                                let (h, p, r) = (f64::from(s.heading), f64::from(s.pitch), f64::from(s.roll));
                                log.pose(t, id, s.position, h, p, r);
                            }
                        }
                    }
                }
                Event::ClockSample(s) => {
                    if let Some(m) = self.measure.as_mut() {
                        m.on_clock_sample(&s);
                    }
                }
                Event::Explosion(_) => {
                    if let Some(m) = self.measure.as_mut() {
                        m.on_explosion();
                    }
                }
                Event::ShipRemoved { .. } => {}
                Event::Migrating { ship, to } => {
                    let local_time_s = self.joined_at.map_or(0.0, |j| (now.as_micros() - j.as_micros()) as f64 / 1e6);
                    self.migrations.push(json!({"ship": ship, "to": to, "local_time_s": local_time_s}));
                }
                Event::Ended(end) => return Ok(Some(end)),
            }
        }
        Ok(None)
    }

    /// The JSON line of one second.
    fn report(&self, session: &mut Session, now: LocalTime, since_us: i64) -> serde_json::Value {
        let own = session
            .own_ship()
            .zip(session.render_time(now))
            .and_then(|(ship, t)| session.ship_at(ship, t))
            .map(|s| s.position);
        let sync = session.clock();
        json!({
            "t_s": since_us as f64 / 1e6,
            "clock_offset_est_ms": measure::offset_est_ms(session, now.as_micros()),
            "clock_uncertainty_ms": sync.uncertainty_us().map(|u| u / 1e3),
            "locked": sync.locked(),
            "snapshots_received": self.measure.as_ref().map_or(0, Measure::received),
            "own_ship": own,
        })
    }
}

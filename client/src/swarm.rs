//! `swell-client swarm`: many full protocol clients in one process, for load tests.
//!
//! Each client is a [`Session`] (clock sync, inputs, and whatever else the session speaks)
//! over its own driver ([`crate::net::Link`]); every driver shares **one** quinn endpoint
//! (one UDP socket) and **one** tokio runtime. The swarm computes no sea: nothing it
//! measures needs one. Clients start [`Options::ramp_ms`] apart (500 handshakes at once
//! are a denial of service, not a load test), each stays [`Options::duration`] seconds
//! from its Welcome, and each changes its orders (helm and sail) every few seconds, on a
//! schedule hashed from its index, so ships turn and change speed.
//!
//! What each client measures, as it sees it:
//! - **bytes**: each snapshot's datagram payload (its canonical encoding, which is the
//!   bytes the server sent: the codec has one encoding per message), per second joined;
//! - **ship updates**: ship states decoded; `bytes_per_ship_update` is all the payload
//!   bytes over all the ship states;
//! - **ships in view**: ships in each newest snapshot (the server sends a subset of the
//!   view per tick under its byte budget, so this is what arrives per tick, and
//!   `ships_seen_mean` is how many distinct ships a client saw over its run);
//! - **staleness**: the longest world-time gap between two updates of one ship. A gap only
//!   counts while the ship was surely in view the whole time: at both ends within
//!   `view_radius_m - 2 * MAX_SPEED_MPS * gap` of the client's own ship (both may have
//!   moved towards the edge at full speed), so a ship that sailed out of view and back is
//!   not taken for a starved one. At the end each ship's open gap (from its last update to
//!   the last snapshot) counts the same way, so a ship never updated again is caught, but a
//!   ship that left the world (the server's `ShipRemoved`: its player quit, or it was
//!   handed on) stops counting there;
//! - **snapshot gap**: the longest world-time gap between two snapshots a client took,
//!   and the time from the connect to the Welcome and to the first snapshot.
//!
//! `pose_err_max_m` / `pose_err_max_rad` are `null`: the swarm's sessions decode the packed
//! sailing states but pose nothing (`Posing::Flat`: a CPU sea and hundreds of ships' plane
//! fits per session would measure the swarm's machine, not the server). The agreement of a
//! client's own poses with the server's is measured by a headless client's `--pose-log`
//! (`tests/tests/pose_log.rs`).

use std::collections::HashMap;
use std::net::SocketAddr;
use std::path::PathBuf;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;
use std::time::Duration;

use anyhow::Context;
use serde_json::json;
use swell_shared::hash::mix64;
use swell_shared::net::protocol::Snapshot;

use crate::net::{self, LocalClock, Transmit};
use crate::session::{Command, Config, End, Event, Input, LocalTime, Posing, Session, Target};

/// Most clients one swarm runs (each holds a session, a driver and a QUIC connection).
pub const MAX_CLIENTS: usize = 2_000;
/// Longest run, s.
pub const MAX_DURATION_S: f64 = 3_600.0;
/// Longest gap between two clients' starts, ms.
pub const MAX_RAMP_MS: f64 = 10_000.0;
/// The fastest a ship sails, m/s, for the staleness filter (sailing ships make under 8).
pub const MAX_SPEED_MPS: f64 = 15.0;
/// How often a client changes its orders: every 3 to 6 s.
const ORDERS_EVERY_US: (i64, i64) = (3_000_000, 6_000_000);
/// How far behind the server's time ships are shown (the session's interpolation), us.
const INTERP_DELAY_US: i64 = 150_000;

/// What the swarm does.
#[derive(Debug, Clone)]
pub struct Options {
    /// Server address.
    pub connect: SocketAddr,
    /// The server's certificate (DER).
    pub cert: PathBuf,
    /// Clients.
    pub clients: usize,
    /// Seconds each client stays, from its Welcome.
    pub duration: f64,
    /// Milliseconds between two clients' starts.
    pub ramp_ms: f64,
    /// The server's view radius, m (the staleness filter's).
    pub view_radius_m: f64,
    /// A JSON progress line a second.
    pub json: bool,
}

impl Options {
    /// Checks the numbers, naming the flag and value that is wrong.
    pub fn check(&self) -> anyhow::Result<()> {
        if self.clients == 0 || self.clients > MAX_CLIENTS {
            anyhow::bail!("--clients {}: must be between 1 and {MAX_CLIENTS}", self.clients);
        }
        if !(self.duration.is_finite() && self.duration > 0.0 && self.duration <= MAX_DURATION_S) {
            anyhow::bail!("--duration {}: must be more than 0 and at most {MAX_DURATION_S} s", self.duration);
        }
        if !(self.ramp_ms.is_finite() && (0.0..=MAX_RAMP_MS).contains(&self.ramp_ms)) {
            anyhow::bail!("--ramp-ms {}: must be between 0 and {MAX_RAMP_MS} ms", self.ramp_ms);
        }
        if !(self.view_radius_m.is_finite() && self.view_radius_m > 0.0) {
            anyhow::bail!("--view-radius-m {}: must be a positive number of metres", self.view_radius_m);
        }
        Ok(())
    }
}

/// Counts every client adds to as it goes (the progress lines).
#[derive(Debug, Default)]
struct Progress {
    joined: AtomicU64,
    ended: AtomicU64,
    snapshots: AtomicU64,
}

/// One client's measurements.
#[derive(Debug, Default)]
struct Stats {
    index: usize,
    welcome_ms: Option<f64>,
    first_snapshot_ms: Option<f64>,
    /// Local time of the Welcome and of the end, us.
    joined_us: Option<i64>,
    ended_us: Option<i64>,
    snapshots: u64,
    ship_states: u64,
    bytes: u64,
    in_view_sum: u64,
    /// Each ship's last update: world time and horizontal position.
    last: HashMap<u32, (i64, [f64; 2])>,
    newest_us: Option<i64>,
    own_at_newest: Option<[f64; 2]>,
    staleness_max_us: i64,
    snapshot_gap_max_us: i64,
    orders: u64,
    end: Option<String>,
    malformed: u64,
    refused: u64,
}

impl Stats {
    /// Whether a ship at `a` and at `b` (own ship at `oa` and `ob`) stayed in view over `gap_us`.
    fn surely_in_view(&self, radius_m: f64, gap_us: i64, ends: [([f64; 2], [f64; 2]); 2]) -> bool {
        let r = radius_m - 2.0 * MAX_SPEED_MPS * gap_us as f64 * 1e-6;
        ends.iter().all(|(p, own)| (p[0] - own[0]).hypot(p[1] - own[1]) <= r)
    }

    #[allow(clippy::too_many_arguments)]
    fn on_snapshot(
        &mut self,
        s: Snapshot,
        wire_bytes: usize,
        newest: bool,
        own: Option<u32>,
        since_start_ms: f64,
        radius_m: f64,
    ) {
        self.snapshots += 1;
        self.first_snapshot_ms.get_or_insert(since_start_ms);
        self.ship_states += s.ships.len() as u64;
        let t = s.server_time_us;
        let own_pos = own.and_then(|id| s.ships.iter().find(|x| x.id == id)).map(|x| [x.position[0], x.position[1]]);
        if newest {
            self.in_view_sum += s.ships.len() as u64;
            if let Some(prev) = self.newest_us {
                self.snapshot_gap_max_us = self.snapshot_gap_max_us.max(t - prev);
            }
            self.newest_us = Some(t);
            if own_pos.is_some() {
                self.own_at_newest = own_pos;
            }
        }
        for ship in &s.ships {
            let p = [ship.position[0], ship.position[1]];
            let before = self.last.get(&ship.id).copied();
            if let (Some((t0, p0)), Some(o)) = (before, own_pos) {
                let gap = t - t0;
                // The own ship's position at the earlier end is not kept per ship; its
                // position now stands for both ends, with its motion in the margin.
                if gap > self.staleness_max_us && self.surely_in_view(radius_m, gap, [(p0, o), (p, o)]) {
                    self.staleness_max_us = gap;
                }
            }
            if before.is_none_or(|(t0, _)| t > t0) {
                self.last.insert(ship.id, (t, p));
            }
        }
        self.bytes += wire_bytes as u64;
    }

    /// Ship `id` left the world: its gap since its last update is not staleness.
    fn on_removed(&mut self, id: u32) {
        self.last.remove(&id);
    }

    /// Counts each ship's open gap at the end.
    fn close(&mut self, radius_m: f64) {
        let (Some(t), Some(o)) = (self.newest_us, self.own_at_newest) else { return };
        let open: Vec<_> = self.last.values().map(|&(t0, p)| (t - t0, p)).collect();
        for (gap, p) in open {
            if gap > self.staleness_max_us && self.surely_in_view(radius_m, gap, [(p, o), (p, o)]) {
                self.staleness_max_us = gap;
            }
        }
    }

    fn seconds_joined(&self) -> f64 {
        match (self.joined_us, self.ended_us) {
            (Some(a), Some(b)) if b > a => (b - a) as f64 * 1e-6,
            _ => 0.0,
        }
    }
}

/// A number in [0, 1) from `(client, n, what)`: the swarm's orders and schedule, hashed
/// from the client's index (no global random state).
fn unit(client: usize, n: u64, what: u64) -> f64 {
    (mix64(mix64(client as u64) ^ mix64(n.wrapping_mul(4) + what)) >> 11) as f64 / (1u64 << 53) as f64
}

/// Client `i`'s `n`-th orders: helm in [-0.3, 0.3], sail in [0.3, 1], and the wait before
/// the next, us.
fn orders(i: usize, n: u64) -> (Command, i64) {
    let helm = (0.6 * unit(i, n, 0) - 0.3) as f32;
    let sail = (0.3 + 0.7 * unit(i, n, 1)) as f32;
    let (lo, hi) = ORDERS_EVERY_US;
    let wait = lo + ((hi - lo) as f64 * unit(i, n, 2)) as i64;
    (Command::Steer { helm, sail }, wait)
}

/// Runs the swarm; returns the summary object.
pub async fn run(opts: Options) -> anyhow::Result<serde_json::Value> {
    opts.check()?;
    let cert_der =
        std::fs::read(&opts.cert).with_context(|| format!("reading the server certificate {}", opts.cert.display()))?;
    let clock = LocalClock::new(0);
    let endpoint = net::client_endpoint()?;
    let target = Target { addr: opts.connect.to_string(), cert_der, resume_token: None };
    let progress = Arc::new(Progress::default());
    let started = std::time::Instant::now();
    let mut tasks = tokio::task::JoinSet::new();
    for i in 0..opts.clients {
        let (endpoint, target, progress, opts) = (endpoint.clone(), target.clone(), progress.clone(), opts.clone());
        let delay = Duration::from_secs_f64(opts.ramp_ms * 1e-3 * i as f64);
        tasks.spawn(async move {
            tokio::time::sleep(delay).await;
            client(i, endpoint, clock, target, &opts, &progress).await
        });
    }
    let mut stats = Vec::with_capacity(opts.clients);
    let mut tick = tokio::time::interval(Duration::from_secs(1));
    tick.tick().await;
    loop {
        tokio::select! {
            done = tasks.join_next() => match done {
                Some(r) => stats.push(r.context("a swarm client panicked")?),
                None => break,
            },
            _ = tick.tick(), if opts.json => println!("{}", json!({
                "t_s": started.elapsed().as_secs_f64(),
                "joined": progress.joined.load(Ordering::Relaxed),
                "ended": progress.ended.load(Ordering::Relaxed),
                "snapshots": progress.snapshots.load(Ordering::Relaxed),
            })),
        }
    }
    endpoint.wait_idle().await;
    stats.sort_by_key(|s| s.index);
    Ok(summary(&opts, &stats, started.elapsed().as_secs_f64()))
}

/// One client, from its start to its end.
async fn client(
    i: usize,
    endpoint: quinn::Endpoint,
    clock: LocalClock,
    target: Target,
    opts: &Options,
    progress: &Progress,
) -> Stats {
    let mut st = Stats { index: i, ..Stats::default() };
    let start = clock.now();
    let ms_since_start = |t: LocalTime| (t.as_micros() - start.as_micros()) as f64 * 1e-3;
    let mut link = net::Link::spawn(endpoint, clock);
    // Hundreds of sessions in one process: the ships as decoded, unposed (no sea).
    let config = Config { target, name: format!("swarm-{i}"), interp_delay_us: INTERP_DELAY_US, posing: Posing::Flat };
    let mut session = Session::new(config, start);
    let mut next_orders: Option<LocalTime> = None;
    let duration_us = (opts.duration * 1e6).round() as i64;
    let end = 'run: loop {
        while let Some(out) = session.poll_output() {
            if link.send(Transmit::Output(out)).await.is_err() {
                break 'run "the network driver stopped".to_string();
            }
        }
        let now = clock.now();
        while let Some(ev) = session.poll_event() {
            match ev {
                Event::Joined { .. } if st.joined_us.is_none() => {
                    st.joined_us = Some(now.as_micros());
                    st.welcome_ms = Some(ms_since_start(now));
                    progress.joined.fetch_add(1, Ordering::Relaxed);
                    next_orders = Some(now);
                }
                Event::ShipRemoved { id } => st.on_removed(id),
                Event::Snapshot { snapshot, wire_bytes, newest, .. } => {
                    progress.snapshots.fetch_add(1, Ordering::Relaxed);
                    let (own, since) = (session.own_ship(), ms_since_start(now));
                    st.on_snapshot(snapshot, wire_bytes, newest, own, since, opts.view_radius_m);
                }
                Event::Ended(end) => {
                    break 'run match end {
                        End::Quit => "quit".to_string(),
                        other => format!("{other:?}"),
                    }
                }
                _ => {}
            }
        }
        if let Some(joined) = st.joined_us {
            if now.as_micros() - joined >= duration_us {
                session.handle(now, Input::Command(Command::Quit));
                continue;
            }
            if next_orders.is_some_and(|t| t <= now) {
                let (command, wait) = orders(i, st.orders);
                st.orders += 1;
                session.handle(now, Input::Command(command));
                next_orders = Some(now.saturating_add_us(wait));
                continue;
            }
        }
        let end_at = st.joined_us.map(|j| LocalTime::from_micros(j.saturating_add(duration_us)));
        let deadline = [session.poll_timeout(), next_orders, end_at].into_iter().flatten().min();
        let sleep = tokio::time::sleep(deadline.map_or(Duration::from_secs(3600), |d| clock.until(d)));
        tokio::select! {
            input = link.recv() => match input {
                Some(input) => session.handle(clock.now(), input),
                None => break 'run "the network driver stopped".to_string(),
            },
            _ = sleep => {}
        }
        let now = clock.now();
        if session.poll_timeout().is_some_and(|t| t <= now) {
            session.handle(now, Input::Timeout);
        }
    };
    while let Some(out) = session.poll_output() {
        let _ = link.send(Transmit::Output(out)).await;
    }
    link.finish().await;
    st.ended_us = Some(clock.now().as_micros());
    st.end = Some(end);
    st.malformed = session.counters().malformed;
    st.refused = session.counters().refused;
    st.close(opts.view_radius_m);
    progress.ended.fetch_add(1, Ordering::Relaxed);
    st
}

/// Mean and max of `v` (nulls when empty).
fn mean_max(v: &[f64]) -> serde_json::Value {
    if v.is_empty() {
        return json!({"mean": null, "max": null});
    }
    let mean = v.iter().sum::<f64>() / v.len() as f64;
    json!({"mean": mean, "max": v.iter().copied().fold(f64::MIN, f64::max)})
}

/// The `q`-quantile of sorted `v` (nearest rank).
fn quantile(v: &[f64], q: f64) -> Option<f64> {
    if v.is_empty() {
        return None;
    }
    let k = ((q * v.len() as f64).ceil() as usize).clamp(1, v.len());
    Some(v[k - 1])
}

fn summary(opts: &Options, stats: &[Stats], wall_s: f64) -> serde_json::Value {
    let joined: Vec<&Stats> = stats.iter().filter(|s| s.joined_us.is_some()).collect();
    let rate: Vec<f64> =
        joined.iter().filter(|s| s.seconds_joined() > 0.0).map(|s| s.bytes as f64 / s.seconds_joined()).collect();
    let (bytes, states): (u64, u64) = joined.iter().fold((0, 0), |(b, n), s| (b + s.bytes, n + s.ship_states));
    let in_view: Vec<f64> =
        joined.iter().filter(|s| s.snapshots > 0).map(|s| s.in_view_sum as f64 / s.snapshots as f64).collect();
    let seen: Vec<f64> = joined.iter().map(|s| s.last.len() as f64).collect();
    let mut stale: Vec<f64> = joined.iter().map(|s| s.staleness_max_us as f64 * 1e-3).collect();
    stale.sort_by(f64::total_cmp);
    let gaps: Vec<f64> = joined.iter().map(|s| s.snapshot_gap_max_us as f64 * 1e-3).collect();
    let mut welcome: Vec<f64> = joined.iter().filter_map(|s| s.welcome_ms).collect();
    welcome.sort_by(f64::total_cmp);
    let mut first: Vec<f64> = joined.iter().filter_map(|s| s.first_snapshot_ms).collect();
    first.sort_by(f64::total_cmp);
    let mut ends: HashMap<&str, u64> = HashMap::new();
    for s in stats {
        *ends.entry(s.end.as_deref().unwrap_or("none")).or_default() += 1;
    }
    json!({"summary": {
        "clients": opts.clients,
        "clients_joined": joined.len(),
        "clients_without_snapshots": stats.iter().filter(|s| s.snapshots == 0).count(),
        "duration_s": opts.duration,
        "ramp_ms": opts.ramp_ms,
        "wall_s": wall_s,
        "view_radius_m": opts.view_radius_m,
        "bytes_per_s_per_client": mean_max(&rate),
        "bytes_per_ship_update": if states > 0 { Some(bytes as f64 / states as f64) } else { None },
        "ship_updates": states,
        "snapshots": joined.iter().map(|s| s.snapshots).sum::<u64>(),
        "ships_in_view_mean": mean_max(&in_view)["mean"],
        "ships_seen_mean": mean_max(&seen)["mean"],
        "staleness_max_ms": stale.last(),
        "staleness_max_ms_per_client": {"p50": quantile(&stale, 0.5), "p99": quantile(&stale, 0.99), "max": stale.last()},
        "clients_staleness_over_1s": stale.iter().filter(|&&s| s > 1_000.0).count(),
        "snapshot_gap_max_ms": mean_max(&gaps),
        "welcome_ms": {"p50": quantile(&welcome, 0.5), "max": welcome.last()},
        "first_snapshot_ms": {"p50": quantile(&first, 0.5), "max": first.last()},
        "orders_sent": stats.iter().map(|s| s.orders).sum::<u64>(),
        "malformed": stats.iter().map(|s| s.malformed).sum::<u64>(),
        "refused": stats.iter().map(|s| s.refused).sum::<u64>(),
        "ends": ends,
        "pose_err_max_m": null,
        "pose_err_max_rad": null,
        "pose_err_note": "not measured here: the swarm's sessions pose nothing (no sea for hundreds of clients); a headless client's --pose-log against the server's is the measure (tests/tests/pose_log.rs)",
    }})
}

#[cfg(test)]
mod tests {
    use super::*;

    fn opts(clients: usize) -> Options {
        Options {
            connect: "127.0.0.1:1".parse().unwrap(),
            cert: PathBuf::from("cert.der"),
            clients,
            duration: 1.0,
            ramp_ms: 0.0,
            view_radius_m: 2_000.0,
            json: false,
        }
    }

    #[test]
    fn bad_counts_are_refused_by_name() {
        assert!(opts(1).check().is_ok());
        assert!(opts(MAX_CLIENTS).check().is_ok());
        for n in [0, MAX_CLIENTS + 1] {
            let e = opts(n).check().unwrap_err().to_string();
            assert!(e.contains("--clients") && e.contains(&n.to_string()), "{e}");
        }
        let mut o = opts(1);
        o.duration = f64::NAN;
        assert!(o.check().unwrap_err().to_string().contains("--duration"));
        o.duration = 1.0;
        o.ramp_ms = -1.0;
        assert!(o.check().unwrap_err().to_string().contains("--ramp-ms"));
    }

    #[test]
    fn orders_stay_in_range_and_differ_between_clients() {
        let mut seen = std::collections::HashSet::new();
        for i in 0..50 {
            for n in 0..5 {
                let (Command::Steer { helm, sail }, wait) = orders(i, n) else { panic!("not a steer") };
                assert!((-0.3..=0.3).contains(&helm) && (0.3..=1.0).contains(&sail), "{helm} {sail}");
                assert!((ORDERS_EVERY_US.0..=ORDERS_EVERY_US.1).contains(&wait), "{wait}");
                seen.insert(helm.to_bits());
            }
        }
        assert!(seen.len() > 200, "{} distinct helms of 250", seen.len());
    }

    fn snap(t_us: i64, ships: &[(u32, f64)]) -> Snapshot {
        use swell_shared::net::protocol::ShipState;
        let ships = ships
            .iter()
            .map(|&(id, x)| ShipState {
                id,
                position: [x, 0.0, 0.0],
                velocity: [0.0; 3],
                heading: 0.0,
                pitch: 0.0,
                roll: 0.0,
                sea_height_m: 0.0,
            })
            .collect();
        Snapshot { tick: (t_us / 100_000) as u64, server_time_us: t_us, ships }
    }

    /// A ship updated every other snapshot has a 200 ms staleness; one far out at the edge
    /// that goes unseen does not count (it may have left the view); one near that is never
    /// updated again counts through its open gap.
    #[test]
    fn staleness_counts_gaps_in_view_only() {
        let mut st = Stats::default();
        let r = 2_000.0;
        st.on_snapshot(snap(0, &[(1, 0.0), (2, 100.0), (3, 1_990.0), (4, 50.0)]), 100, true, Some(1), 0.0, r);
        st.on_snapshot(snap(100_000, &[(1, 0.0)]), 100, true, Some(1), 0.0, r);
        st.on_snapshot(snap(200_000, &[(1, 0.0), (2, 100.0), (4, 50.0)]), 100, true, Some(1), 0.0, r);
        assert_eq!(st.staleness_max_us, 200_000);
        st.on_snapshot(snap(5_000_000, &[(1, 0.0), (2, 100.0), (3, 1_990.0)]), 100, true, Some(1), 0.0, r);
        // Ship 2: 4.8 s between updates near the middle; ship 3 at the edge does not count.
        assert_eq!(st.staleness_max_us, 4_800_000);
        st.on_snapshot(snap(10_000_000, &[(1, 0.0), (2, 100.0)]), 100, true, Some(1), 0.0, r);
        st.close(r);
        // Ship 4 was last updated at 0.2 s, 50 m away: open for 9.8 s.
        assert_eq!(st.staleness_max_us, 9_800_000);
        assert_eq!(st.snapshot_gap_max_us, 5_000_000);
        assert_eq!(st.ship_states, 4 + 1 + 3 + 3 + 2);
        assert!(st.bytes > 0);
    }

    /// A ship that left the world (its player quit) is not stale from then to the end; one
    /// that stays and goes unsent is.
    #[test]
    fn a_ship_that_left_the_world_is_not_stale() {
        let (mut st, r) = (Stats::default(), 2_000.0);
        st.on_snapshot(snap(0, &[(1, 0.0), (2, 100.0), (3, 200.0)]), 100, true, Some(1), 0.0, r);
        st.on_snapshot(snap(1_000_000, &[(1, 0.0), (3, 200.0)]), 100, true, Some(1), 0.0, r);
        st.on_removed(2);
        st.on_snapshot(snap(3_000_000, &[(1, 0.0)]), 100, true, Some(1), 0.0, r);
        st.close(r);
        // Ship 3's open gap (2 s) counts; ship 2's (3 s) does not.
        assert_eq!(st.staleness_max_us, 2_000_000);
    }
}

//! The session against a scripted server in virtual time, in the manner of quinn-proto's
//! tests: no sockets, no clock, no threads; every case runs in milliseconds.

use std::collections::VecDeque;

use swell_shared::buoyancy::{SailParams, SailState, ShipInput, SpringParams, Wind};
use swell_shared::hash::mix64;
use swell_shared::net::clock::LOCK_SAMPLES;
use swell_shared::net::packed::{Model, SailCode, Sender};
use swell_shared::net::protocol::{
    ClientMessage, ClockPong, Event as Wire, PackedSnapshot, SeaProbe, ServerMessage, ShipClassInfo, ShipClassOf,
    ShipState, Welcome, WireLayout, PROTOCOL_VERSION,
};
use swell_shared::scene;

use super::clock::PING_PERIOD_US;
use super::ships::DEFAULT_HULL;
use super::*;

/// Unix time (us) of the scripted world's epoch.
const EPOCH_UNIX_US: i64 = 1_700_000_000_000_000;
/// The scripted server's clock runs this far ahead of the client's (world time minus local
/// time, us): the epoch taken out and a 3.7 s skew.
const OFFSET_US: i64 = -EPOCH_UNIX_US + 3_700_000;
/// The client's clock at the start of a case (a Unix time, as the drivers' is).
const T0: LocalTime = LocalTime::from_micros(EPOCH_UNIX_US + 40_000_000);
const TICK_US: i64 = 100_000;

fn world_toml(wind: f64) -> String {
    let text = include_str!("../../../scenes/calm_lake.toml")
        .replace("wind_speed_mps = 3.0", &format!("wind_speed_mps = {wind:.1}"));
    scene::world_to_toml(&scene::parse(&text, "calm_lake").unwrap().world).unwrap()
}

fn welcome(ship: u32, token: u64, server_time_us: i64) -> Welcome {
    Welcome {
        protocol_version: PROTOCOL_VERSION,
        server_tick_hz: 1e6 / TICK_US as f64,
        world_toml: world_toml(3.0),
        seed: 7,
        epoch_unix_us: EPOCH_UNIX_US,
        your_ship: ship,
        resume_token: token,
        server_time_us,
        sea_bands: Vec::new(),
        ship_classes: vec![ShipClassInfo {
            name: "sloop".into(),
            length_m: 12.0,
            beam_m: 4.0,
            draft_m: 1.5,
            mass_kg: 25_000.0,
            block_coefficient: 0.55,
            layout: WireLayout::Grid { along: 4, across: 2 },
        }],
        sailing: SailParams::default(),
        spring: SpringParams::default(),
        world_edits: true,
    }
}

/// A packed snapshot at tick `k` (world time `t_us`) of ships at `(id, x)` sailing east at
/// 5 m/s, each sent whole (so it decodes whatever the receiver holds).
fn packed(k: u64, t_us: i64, ships: &[(u32, f64)]) -> PackedSnapshot {
    let model = Model { params: SailParams::default(), wind: Wind { speed: 3.0, dir: 0.0 } };
    let mut codes: Vec<(u32, SailCode)> = ships
        .iter()
        .map(|&(id, x)| {
            let s = SailState { x, y: 0.0, heading: 0.0, speed: 5.0 };
            (id, SailCode::quantise(&s, ShipInput { helm: 0.0, sail: 1.0 }).expect("in range"))
        })
        .collect();
    codes.sort_by_key(|c| c.0);
    let ships = Sender::new().encode(k, t_us, &codes, &model);
    PackedSnapshot { tick: k, server_time_us: t_us, wind: [3.0, 0.0], probe: None, ships }
}

/// A snapshot at tick `k` of a server whose ships move 0.5 m a tick (ship 2 sits at 100 m).
fn snapshot(k: u64) -> PackedSnapshot {
    packed(k, k as i64 * TICK_US, &[(2, 100.0), (1, 0.5 * k as f64)])
}

fn target(addr: &str, token: Option<u64>) -> Target {
    Target { addr: addr.into(), cert_der: vec![1, 2, 3], resume_token: token }
}

fn config() -> Config {
    // Posed at sea level: these cases are about order and time (posing has its own case).
    Config {
        target: target("127.0.0.1:4433", None),
        name: "test".into(),
        interp_delay_us: 150_000,
        posing: Posing::Flat,
    }
}

/// A scripted server on a link with fixed one-way delays and a seeded jitter, and the
/// session under test, in virtual time.
struct Pair {
    s: Session,
    now: LocalTime,
    /// Server world time minus the client's local time, us.
    offset_us: i64,
    up_us: i64,
    down_us: i64,
    /// Uniform extra delay on each leg, 0 ..= jitter_us.
    jitter_us: i64,
    /// Inputs on their way to the client, with their arrival times.
    to_client: VecDeque<(LocalTime, Input)>,
    /// Everything the session sent, in order.
    sent: Vec<Output>,
    /// Events taken from the session.
    events: Vec<Event>,
    /// The server's next snapshot tick, if it sends snapshots.
    next_tick: Option<u64>,
    conn: ConnId,
}

impl Pair {
    fn new() -> Pair {
        Pair {
            s: Session::new(config(), T0),
            now: T0,
            offset_us: OFFSET_US,
            up_us: 20_000,
            down_us: 20_000,
            jitter_us: 0,
            to_client: VecDeque::new(),
            sent: Vec::new(),
            events: Vec::new(),
            next_tick: None,
            conn: ConnId(0),
        }
    }

    /// A pair whose session the server has welcomed (ship 1, token 77).
    fn joined() -> Pair {
        let mut p = Pair::new();
        p.join();
        p
    }

    /// The connection opens and the server welcomes the session (ship 1, token 77), then
    /// names its ship's class, as a server does before its first snapshot.
    fn join(&mut self) {
        let p = self;
        p.take_outputs();
        p.s.handle(p.now, Input::Connected { conn: ConnId(0) });
        let st = p.server_time(p.now);
        p.s.handle(p.now, Input::Stream { conn: ConnId(0), message: ServerMessage::Welcome(welcome(1, 77, st)) });
        let own = Wire::ShipClasses { ships: vec![ShipClassOf { id: 1, class: "sloop".into() }] };
        p.s.handle(p.now, Input::Stream { conn: ConnId(0), message: ServerMessage::Event(own) });
        p.take_outputs();
        p.take_events();
    }

    fn server_time(&self, local: LocalTime) -> i64 {
        local.as_micros() + self.offset_us
    }

    fn jitter(&self, key: u64) -> i64 {
        if self.jitter_us == 0 {
            0
        } else {
            (mix64(key) % (self.jitter_us as u64 + 1)) as i64
        }
    }

    /// Takes the session's outputs; the scripted server answers pings with pongs.
    fn take_outputs(&mut self) -> Vec<Output> {
        let mut out = Vec::new();
        while let Some(o) = self.s.poll_output() {
            if let Output::Datagram { conn, message: ClientMessage::Ping(ping) } = &o {
                let up = self.up_us + self.jitter(u64::from(ping.seq) << 1);
                let down = self.down_us + self.jitter((u64::from(ping.seq) << 1) | 1);
                let at_server = self.server_time(self.now.saturating_add_us(up));
                let pong = ClockPong::reply(ping, at_server, at_server);
                let arrives = self.now.saturating_add_us(up + down);
                let message = ServerMessage::Pong(pong);
                self.deliver(arrives, Input::Datagram { conn: *conn, message, received: arrives });
            }
            out.push(o.clone());
            self.sent.push(o);
        }
        out
    }

    fn take_events(&mut self) -> Vec<Event> {
        let mut ev = Vec::new();
        while let Some(e) = self.s.poll_event() {
            ev.push(e.clone());
            self.events.push(e);
        }
        ev
    }

    /// Queues `input` to arrive at `at`, in arrival order.
    fn deliver(&mut self, at: LocalTime, input: Input) {
        let i = self.to_client.partition_point(|(t, _)| *t <= at);
        self.to_client.insert(i, (at, input));
    }

    /// Runs the pair to local time `until`: each step takes the earliest of the session's
    /// timeout, an arrival and the server's next snapshot.
    fn run_until(&mut self, until: LocalTime) {
        loop {
            self.take_outputs();
            let snap = self
                .next_tick
                .map(|k| LocalTime::from_micros(k as i64 * TICK_US - self.offset_us).saturating_add_us(self.down_us));
            let next =
                [self.s.poll_timeout(), self.to_client.front().map(|(t, _)| *t), snap].into_iter().flatten().min();
            let Some(next) = next.filter(|t| *t <= until) else { break };
            self.now = self.now.max(next);
            if snap == Some(next) {
                let k = self.next_tick.unwrap();
                self.next_tick = Some(k + 1);
                let message = ServerMessage::Snapshot(snapshot(k));
                self.s.handle(self.now, Input::Datagram { conn: self.conn, message, received: self.now });
            } else if self.to_client.front().is_some_and(|(t, _)| *t == next) {
                let (_, input) = self.to_client.pop_front().unwrap();
                self.s.handle(self.now, input);
            } else {
                self.s.handle(self.now, Input::Timeout);
            }
            self.take_events();
        }
        self.now = until.max(self.now);
    }

    fn pings(&self) -> Vec<i64> {
        self.sent
            .iter()
            .filter_map(|o| match o {
                Output::Datagram { message: ClientMessage::Ping(p), .. } => Some(p.client_send_us),
                _ => None,
            })
            .collect()
    }
}

fn datagram(conn: ConnId, message: ServerMessage, at: LocalTime) -> Input {
    Input::Datagram { conn, message, received: at }
}

#[test]
fn connects_says_hello_and_joins() {
    let now = T0;
    let mut s = Session::new(config(), now);
    assert_eq!(s.poll_output(), Some(Output::Connect { conn: ConnId(0), target: target("127.0.0.1:4433", None) }));
    assert_eq!(s.poll_output(), None);
    assert_eq!(s.poll_timeout(), Some(now.saturating_add_us(HANDSHAKE_TIMEOUT_US)));
    s.handle(now, Input::Connected { conn: ConnId(0) });
    let Some(Output::Stream { conn: ConnId(0), message: ClientMessage::Hello(h) }) = s.poll_output() else {
        panic!("no Hello")
    };
    assert_eq!((h.protocol_version, h.client_name.as_str(), h.resume_token), (PROTOCOL_VERSION, "test", None));
    assert!(s.world().is_none() && s.phase != Phase::Joined);
    s.handle(now, Input::Stream { conn: ConnId(0), message: ServerMessage::Welcome(welcome(5, 99, 1_000_000)) });
    assert_eq!(s.poll_event(), Some(Event::Joined { conn: ConnId(0), ship: 5, resume_token: 99 }));
    assert_eq!(s.phase, Phase::Joined);
    assert_eq!((s.own_ship(), s.resume_token(), s.world_version(), s.world_edits()), (Some(5), Some(99), 1, true));
    assert_eq!(s.world().unwrap().seed, 7);
    // The Welcome names classes, not ships: a ship's class arrives before its first snapshot.
    assert_eq!(s.hull(5), DEFAULT_HULL);
    let own = Wire::ShipClasses { ships: vec![ShipClassOf { id: 5, class: "sloop".into() }] };
    s.handle(now, Input::Stream { conn: ConnId(0), message: ServerMessage::Event(own) });
    assert_eq!(s.hull(5).length_m, 12.0);
    assert_eq!(s.hull(6), DEFAULT_HULL);
    // A ping and an input go out at once; before the first pong the Welcome's time is served.
    let out: Vec<_> = std::iter::from_fn(|| s.poll_output()).collect();
    assert!(
        matches!(
            out[..],
            [
                Output::Datagram { message: ClientMessage::Ping(_), .. },
                Output::Datagram { message: ClientMessage::Input(_), .. },
            ]
        ),
        "{out:?}"
    );
    assert_eq!(s.server_time(now.saturating_add_us(250_000)), Some(1_250_000));
}

#[test]
fn pings_follow_a_10_hz_grid_without_bursts() {
    let mut p = Pair::joined();
    let start = p.now;
    p.run_until(start.saturating_add_us(1_000_000));
    let want: Vec<i64> = (0..=10).map(|k| start.as_micros() + k * PING_PERIOD_US).collect();
    assert_eq!(p.pings(), want, "pings at 0, 100, ..., 1000 ms");
    // A timeout taken early does nothing; one taken 30 ms late sends one ping, and the
    // next stays on the grid.
    let next = p.s.poll_timeout().unwrap();
    p.s.handle(next.saturating_add_us(-1), Input::Timeout);
    assert!(p.take_outputs().is_empty());
    p.now = next.saturating_add_us(30_000);
    p.s.handle(p.now, Input::Timeout);
    assert_eq!(p.take_outputs().len(), 2, "one ping and one input");
    assert_eq!(p.s.poll_timeout(), Some(next.saturating_add_us(PING_PERIOD_US)));
    // 350 ms late: still one ping, and the grid resumes after it.
    let next = p.s.poll_timeout().unwrap();
    p.now = next.saturating_add_us(350_000);
    p.s.handle(p.now, Input::Timeout);
    assert_eq!(p.take_outputs().len(), 2);
    assert_eq!(p.s.poll_timeout(), Some(next.saturating_add_us(4 * PING_PERIOD_US)));
}

#[test]
fn clock_sync_converges_to_the_known_offset() {
    let mut p = Pair::joined();
    p.jitter_us = 8_000;
    p.run_until(p.now.saturating_add_us(5_000_000));
    let samples = p.events.iter().filter(|e| matches!(e, Event::ClockSample(_))).count();
    assert_eq!(samples, 50, "a sample per ping");
    assert!(p.s.clock().locked() && samples >= LOCK_SAMPLES);
    let est = p.s.clock().offset_us(p.now.as_micros()).unwrap();
    let err = est - OFFSET_US as f64;
    // Equal minimum delays each way: the best samples bound the offset to the jitter's
    // luck, well under a millisecond over 50 samples.
    assert!(err.abs() < 1_000.0, "offset error {err} us");
    assert!(err.abs() <= p.s.clock().uncertainty_us().unwrap(), "error {err} us beyond the uncertainty");
    let served = p.s.server_time(p.now).unwrap();
    assert!((served - p.server_time(p.now)).abs() < 1_000, "served {served}");
    let rtt = p.s.rtt_us().unwrap();
    assert!((40_000..=56_000).contains(&rtt), "{rtt}");
}

#[test]
fn an_asymmetric_link_biases_by_half_the_asymmetry_within_the_uncertainty() {
    let mut p = Pair::new();
    (p.up_us, p.down_us) = (10_000, 30_000);
    p.join();
    p.run_until(p.now.saturating_add_us(3_000_000));
    let err = p.s.clock().offset_us(p.now.as_micros()).unwrap() - OFFSET_US as f64;
    assert!((err - -10_000.0).abs() < 1.0, "bias {err} us, expected -10 ms");
    assert!(err.abs() <= p.s.clock().uncertainty_us().unwrap());
}

#[test]
fn snapshots_in_and_out_of_order_fill_the_buffer() {
    let mut p = Pair::joined();
    let c = ConnId(0);
    for k in [0, 1, 3, 2, 2, 4, 1] {
        p.s.handle(p.now, datagram(c, ServerMessage::Snapshot(snapshot(k)), p.now));
    }
    let got: Vec<_> = p
        .take_events()
        .into_iter()
        .filter_map(|e| match e {
            Event::Snapshot { snapshot, newest, .. } => Some((snapshot.tick, newest)),
            _ => None,
        })
        .collect();
    assert_eq!(got, [(0, true), (1, true), (3, true), (2, false), (4, true)]);
    let n = p.s.counters();
    assert_eq!((n.snapshots, n.late_snapshots, n.dropped_snapshots), (4, 1, 2));
    // A late snapshot is decoded (its states become baselines) but not buffered: the ships
    // were posed past it already.
    assert_eq!(p.s.ships.buffered(), 4);
    assert_eq!(p.s.ships.newest_us(), Some(4 * TICK_US));
    assert_eq!(p.s.ships(), [1, 2], "ships in id order");
    // Between ticks 1 and 3, ship 1 at tick 2.5 is at 1.25 m, on the line.
    let mid = p.s.ship_at(1, 2 * TICK_US + TICK_US / 2).unwrap();
    assert!((mid.position[0] - 1.25).abs() < 1e-9, "{mid:?}");
    // A snapshot event carries the ships in id order too.
    p.s.handle(p.now, datagram(c, ServerMessage::Snapshot(snapshot(5)), p.now));
    let Some(Event::Snapshot { snapshot, .. }) = p.s.poll_event() else { panic!() };
    assert_eq!(snapshot.ships.iter().map(|s| s.id).collect::<Vec<_>>(), [1, 2]);
}

#[test]
fn interpolated_ships_follow_the_synced_clock() {
    let mut p = Pair::joined();
    p.next_tick = Some(((p.server_time(p.now) / TICK_US) + 1) as u64);
    p.run_until(p.now.saturating_add_us(3_000_000));
    // The server's tick k is at k * 100 ms; the client shows the ships 150 ms behind its
    // synced server time, between the two snapshots around that time.
    let now = p.now;
    let t = p.s.render_time(now).unwrap();
    assert!((t - (p.server_time(now) - 150_000)).abs() < 1_000, "render time {t}");
    let own = p.s.ship_at(1, t).unwrap();
    assert!((own.position[0] - 0.5 * t as f64 / TICK_US as f64).abs() < 1e-6, "{own:?}");
    assert!(p.s.counters().snapshots >= 29, "{:?}", p.s.counters());
}

#[test]
fn a_migration_connects_with_the_token_and_keeps_the_clock() {
    let mut p = Pair::joined();
    p.next_tick = Some(((p.server_time(p.now) / TICK_US) + 1) as u64);
    p.run_until(p.now.saturating_add_us(2_000_000));
    let offset = p.s.clock().offset_us(p.now.as_micros()).unwrap();
    let served = p.s.server_time(p.now).unwrap();
    let before = p.s.counters().snapshots;
    let migrate = Wire::Migrate { addr: "127.0.0.1:5000".into(), cert_der: vec![9; 8], resume_token: 4242, ship: 1 };
    p.s.handle(p.now, Input::Stream { conn: ConnId(0), message: ServerMessage::Event(migrate) });
    let next = target("127.0.0.1:5000", Some(4242));
    assert_eq!(
        p.s.poll_output(),
        Some(Output::Connect { conn: ConnId(1), target: Target { cert_der: vec![9; 8], ..next } })
    );
    assert_eq!(p.s.poll_event(), Some(Event::Migrating { ship: 1, to: "127.0.0.1:5000".into() }));
    assert_ne!(p.s.phase, Phase::Joined);
    // While connecting: no pings or inputs; shots queue; the old server's snapshots count.
    p.s.handle(p.now, Input::Command(Command::Fire { target: [10.0, 20.0] }));
    let sent = p.sent.len();
    p.run_until(p.now.saturating_add_us(300_000));
    assert_eq!(p.sent.len(), sent, "nothing sent while migrating: {:?}", &p.sent[sent..]);
    assert!(p.s.counters().snapshots > before, "the old server's snapshots were dropped");
    // The new connection opens: a Hello with the token; its Welcome closes the old one.
    p.s.handle(p.now, Input::Connected { conn: ConnId(1) });
    let Some(Output::Stream { conn: ConnId(1), message: ClientMessage::Hello(h) }) = p.s.poll_output() else {
        panic!("no Hello on the new connection")
    };
    assert_eq!(h.resume_token, Some(4242));
    // Its Welcome names the epoch by its own clocks, a microsecond off: the same world.
    let st = p.server_time(p.now);
    let w = Welcome { epoch_unix_us: EPOCH_UNIX_US + 1, ..welcome(1, 4243, st) };
    p.s.handle(p.now, Input::Stream { conn: ConnId(1), message: ServerMessage::Welcome(w) });
    let out = p.take_outputs();
    assert_eq!(out[0], Output::Close { conn: ConnId(0), reason: "migrated".into() });
    assert!(
        matches!(&out[1], Output::Stream { conn: ConnId(1), message: ClientMessage::Fire(f) } if f.target == [10.0, 20.0])
    );
    assert!(matches!(out[2], Output::Datagram { conn: ConnId(1), message: ClientMessage::Ping(_) }), "{out:?}");
    assert!(p.take_events().contains(&Event::Joined { conn: ConnId(1), ship: 1, resume_token: 4243 }));
    assert_eq!(p.s.world_version(), 1, "the same world: no change");
    assert_eq!(p.s.epoch_unix_us(), Some(EPOCH_UNIX_US + 1), "the newest server's epoch");
    // The same clock sync goes on: the offset and the served time continue.
    assert!((p.s.clock().offset_us(p.now.as_micros()).unwrap() - offset).abs() < 1.0);
    assert!(p.s.server_time(p.now).unwrap() >= served);
    // The old connection is gone: what it still brings is stale.
    let stale = p.s.counters().stale;
    let (n, buffered) = (p.s.counters().snapshots, p.s.ships.buffered());
    p.s.handle(p.now, datagram(ConnId(0), ServerMessage::Snapshot(snapshot(1_000_000)), p.now));
    assert_eq!((p.s.counters().stale, p.s.counters().snapshots, p.s.ships.buffered()), (stale + 1, n, buffered));
    // The new server's snapshots go on in the same buffer, and pongs feed the same sync.
    p.conn = ConnId(1);
    p.run_until(p.now.saturating_add_us(1_000_000));
    assert!(p.s.counters().snapshots > n);
    let err = p.s.clock().offset_us(p.now.as_micros()).unwrap() - OFFSET_US as f64;
    assert!(err.abs() < 1.0, "{err}");
}

#[test]
fn a_failed_migration_ends_with_the_reason() {
    let mut p = Pair::joined();
    let migrate = Wire::Migrate { addr: "10.9.9.9:1".into(), cert_der: vec![1], resume_token: 1, ship: 1 };
    p.s.handle(p.now, Input::Stream { conn: ConnId(0), message: ServerMessage::Event(migrate) });
    p.take_outputs();
    p.take_events();
    p.s.handle(p.now, Input::Closed { conn: ConnId(1), reason: "timed out".into() });
    let out = p.take_outputs();
    assert!(out.contains(&Output::Close { conn: ConnId(0), reason: "failed".into() }), "{out:?}");
    let reason = "migrating ship 1 to 10.9.9.9:1: timed out".to_string();
    assert_eq!(p.take_events(), [Event::Ended(End::Failed { reason })]);
    assert!(p.s.phase == Phase::Ended && p.s.poll_timeout().is_none());
    // Nothing more happens.
    p.s.handle(p.now, Input::Timeout);
    p.s.handle(p.now, Input::Command(Command::Fire { target: [0.0, 0.0] }));
    assert!(p.take_outputs().is_empty() && p.take_events().is_empty());
}

#[test]
fn a_migration_to_another_world_fails() {
    let mut p = Pair::joined();
    let migrate = Wire::Migrate { addr: "127.0.0.1:5000".into(), cert_der: vec![1], resume_token: 1, ship: 1 };
    p.s.handle(p.now, Input::Stream { conn: ConnId(0), message: ServerMessage::Event(migrate) });
    p.s.handle(p.now, Input::Connected { conn: ConnId(1) });
    let other = world_toml(3.0).replace("seed = 7", "seed = 8");
    let w = Welcome { seed: 8, world_toml: other, ..welcome(1, 2, 0) };
    p.s.handle(p.now, Input::Stream { conn: ConnId(1), message: ServerMessage::Welcome(w) });
    let reason = "migrating ship 1 to 127.0.0.1:5000: the new server's world has seed 8, this one 7".to_string();
    assert_eq!(p.take_events().last(), Some(&Event::Ended(End::Failed { reason })));
    assert_eq!(p.s.world().unwrap().seed, 7);
}

#[test]
fn the_handshake_has_a_deadline_and_a_rejection_ends() {
    let mut s = Session::new(config(), T0);
    s.poll_output();
    s.handle(T0, Input::Connected { conn: ConnId(0) });
    s.poll_output();
    let deadline = s.poll_timeout().unwrap();
    s.handle(deadline.saturating_add_us(-1), Input::Timeout);
    assert_ne!(s.phase, Phase::Ended);
    s.handle(deadline, Input::Timeout);
    let reason = "connecting to 127.0.0.1:4433: no Welcome within 20 s".to_string();
    assert_eq!(s.poll_event(), Some(Event::Ended(End::Failed { reason })));

    let mut s = Session::new(config(), T0);
    s.handle(T0, Input::Connected { conn: ConnId(0) });
    let message = ServerMessage::Rejected { reason: "full".into() };
    s.handle(T0, Input::Stream { conn: ConnId(0), message });
    assert_eq!(s.poll_event(), Some(Event::Ended(End::Rejected { reason: "full".into() })));

    let mut s = Session::new(config(), T0);
    s.handle(T0, Input::Closed { conn: ConnId(0), reason: "refused".into() });
    let reason = "connecting to 127.0.0.1:4433: refused".to_string();
    assert_eq!(s.poll_event(), Some(Event::Ended(End::Failed { reason })));
}

#[test]
fn shutdown_ends_and_a_lost_connection_ends() {
    let mut p = Pair::joined();
    let message = ServerMessage::Event(Wire::ServerShutdown { reason: "SIGTERM".into() });
    p.s.handle(p.now, Input::Stream { conn: ConnId(0), message });
    assert_eq!(p.take_outputs(), [Output::Close { conn: ConnId(0), reason: "server shutdown".into() }]);
    assert_eq!(p.take_events(), [Event::Ended(End::Shutdown { reason: "SIGTERM".into() })]);

    let mut p = Pair::joined();
    p.s.handle(p.now, Input::Closed { conn: ConnId(0), reason: "idle".into() });
    assert_eq!(p.take_events(), [Event::Ended(End::Lost { reason: "idle".into() })]);

    let mut p = Pair::joined();
    p.s.handle(p.now, Input::Command(Command::Quit));
    assert_eq!(p.take_outputs(), [Output::Close { conn: ConnId(0), reason: "bye".into() }]);
    assert_eq!(p.take_events(), [Event::Ended(End::Quit)]);
}

#[test]
fn commands_become_inputs_shots_and_edits() {
    let mut p = Session::new(config(), T0);
    // Before the Welcome: steering is remembered, requests queue.
    p.handle(T0, Input::Command(Command::Steer { helm: 0.5, sail: f32::NAN }));
    p.handle(T0, Input::Command(Command::EditWorld { world_toml: world_toml(4.0) }));
    p.handle(T0, Input::Command(Command::Fire { target: [f64::NAN, 0.0] }));
    assert_eq!(p.counters().refused, 1, "a shot at NaN is refused");
    p.handle(T0, Input::Connected { conn: ConnId(0) });
    p.handle(T0, Input::Stream { conn: ConnId(0), message: ServerMessage::Welcome(welcome(1, 1, 0)) });
    let out: Vec<_> = std::iter::from_fn(|| p.poll_output()).collect();
    let messages: Vec<_> = out
        .iter()
        .filter_map(|o| match o {
            Output::Stream { message, .. } | Output::Datagram { message, .. } => Some(message.clone()),
            _ => None,
        })
        .collect();
    assert!(matches!(messages[0], ClientMessage::Hello(_)));
    assert!(matches!(&messages[1], ClientMessage::EditWorld { world_toml } if world_toml.contains("4.0")));
    assert!(matches!(messages[2], ClientMessage::Ping(_)));
    assert_eq!(messages[3], ClientMessage::Input(protocol::Input { seq: 1, helm: 0.5, sail: 0.0, ack: None }));
    // Joined: a change of helm goes out at once; the same helm again sends nothing.
    p.handle(T0, Input::Command(Command::Steer { helm: 9.0, sail: 0.0 }));
    let input = protocol::Input { seq: 2, helm: 1.0, sail: 0.0, ack: None };
    assert_eq!(p.poll_output(), Some(Output::Datagram { conn: ConnId(0), message: ClientMessage::Input(input) }));
    p.handle(T0, Input::Command(Command::Steer { helm: 1.0, sail: 0.0 }));
    assert_eq!(p.poll_output(), None);
    for k in 1..=3 {
        p.handle(T0, Input::Command(Command::Fire { target: [k as f64, 0.0] }));
        let fire = ClientMessage::Fire(Fire { seq: k, target: [k as f64, 0.0] });
        assert_eq!(p.poll_output(), Some(Output::Stream { conn: ConnId(0), message: fire }));
    }
    assert_eq!(p.counters().requests_sent, 4);
}

#[test]
fn server_events_reach_the_driver_and_the_world() {
    let mut p = Pair::joined();
    let c = ConnId(0);
    let stream = |e: Wire| Input::Stream { conn: c, message: ServerMessage::Event(e) };
    p.s.handle(p.now, stream(Wire::ShipClasses { ships: vec![ShipClassOf { id: 8, class: "sloop".into() }] }));
    assert_eq!(p.s.hull(8).beam_m, 4.0);
    p.s.handle(p.now, stream(Wire::ShipRemoved { id: 8, tick: 0 }));
    assert_eq!(p.s.hull(8), DEFAULT_HULL);
    assert_eq!(p.take_events(), vec![Event::ShipRemoved { id: 8 }], "the driver is told");
    // Ships beyond the Welcome's, as they come into view.
    let classes = vec![ShipClassOf { id: 900, class: "sloop".into() }, ShipClassOf { id: 901, class: "nope".into() }];
    p.s.handle(p.now, stream(Wire::ShipClasses { ships: classes }));
    assert_eq!(p.s.hull(900).beam_m, 4.0);
    assert_eq!(p.s.hull(901), DEFAULT_HULL, "a class the Welcome did not name");
    let bang = Explosion { id: 3, time_us: 5_000_000, position: [1.0, 2.0], radius_m: 6.0, energy_j: 2e6 };
    p.s.handle(p.now, stream(bang.to_event()));
    let toml = world_toml(5.0);
    p.s.handle(p.now, stream(Wire::WorldChanged { time_us: 9_000_000, world_toml: toml.clone(), sea_bands: vec![] }));
    let ev = p.take_events();
    assert_eq!(ev[0], Event::Explosion(bang));
    let Event::WorldChanged { from_us, world, .. } = &ev[1] else { panic!("{ev:?}") };
    assert_eq!((*from_us, world.spectra[0].wind_speed_mps), (9_000_000, 5.0));
    assert_eq!((p.s.world_version(), p.s.world().unwrap().spectra[0].wind_speed_mps), (2, 5.0));
}

/// What a hostile message must leave as it was.
#[derive(Debug, PartialEq)]
struct Fingerprint {
    world: Option<WorldParams>,
    world_version: u64,
    own_ship: Option<u32>,
    ships: Vec<u32>,
    ship_1: Option<ShipState>,
    buffered: usize,
    offset_us: Option<f64>,
    timeout: Option<LocalTime>,
    joined: bool,
    hull_1: Hull,
}

fn fingerprint(s: &Session, now: LocalTime) -> Fingerprint {
    Fingerprint {
        world: s.world().cloned(),
        world_version: s.world_version(),
        own_ship: s.own_ship(),
        ships: s.ships().to_vec(),
        ship_1: s.ship_at(1, 150_000),
        buffered: s.ships.buffered(),
        offset_us: s.clock().offset_us(now.as_micros()),
        timeout: s.poll_timeout(),
        joined: s.phase == Phase::Joined,
        hull_1: s.hull(1),
    }
}

#[test]
fn hostile_input_is_counted_and_changes_nothing() {
    let mut p = Pair::joined();
    p.next_tick = Some(((p.server_time(p.now) / TICK_US) + 1) as u64);
    p.run_until(p.now.saturating_add_us(1_500_000));
    let (c, now) = (ConnId(0), p.now);
    let before = fingerprint(&p.s, now);
    let counted = *p.s.counters();
    let mut nan = snapshot(1);
    nan.probe = Some(SeaProbe { at: [0.0, f64::NAN], height_m: 0.0 });
    // A tick not decoded yet, whose bits are garbage.
    let mut garbage = snapshot(p.next_tick.unwrap() + 100);
    garbage.ships = vec![0xff; 12];
    let last_ping = p
        .sent
        .iter()
        .rev()
        .find_map(|o| match o {
            Output::Datagram { message: ClientMessage::Ping(ping), .. } => Some(*ping),
            _ => None,
        })
        .unwrap();
    let st = p.server_time(now);
    let forged = ClockPong {
        seq: last_ping.seq,
        client_send_us: last_ping.client_send_us,
        server_recv_us: st,
        server_send_us: st - 1,
    };
    let unknown = ClockPong { seq: 999_999, client_send_us: now.as_micros(), server_recv_us: st, server_send_us: st };
    let future = packed(9, st + 3_600_000_000, &[(1, 1e6)]);
    let other_seed = world_toml(3.0).replace("seed = 7", "seed = 8");
    let event = |e: Wire| ServerMessage::Event(e);
    let hostile = vec![
        Input::Malformed { conn: c, error: "truncated".into() },
        datagram(c, ServerMessage::Snapshot(nan), now),
        datagram(c, ServerMessage::Snapshot(garbage), now),
        datagram(c, ServerMessage::Pong(forged), now),
        datagram(c, ServerMessage::Pong(unknown), now),
        datagram(c, ServerMessage::Snapshot(future), now),
        datagram(c, ServerMessage::Welcome(welcome(2, 2, st)), now),
        Input::Stream { conn: c, message: ServerMessage::Welcome(welcome(2, 2, st)) },
        Input::Stream { conn: c, message: ServerMessage::Snapshot(snapshot(2)) },
        Input::Stream { conn: c, message: ServerMessage::Rejected { reason: "late".into() } },
        Input::Stream {
            conn: c,
            message: event(Wire::WorldChanged { time_us: st, world_toml: "seed = [".into(), sea_bands: vec![] }),
        },
        Input::Stream {
            conn: c,
            message: event(Wire::WorldChanged { time_us: st, world_toml: other_seed, sea_bands: vec![] }),
        },
        Input::Stream {
            conn: c,
            message: event(Wire::Migrate { addr: "x:1".into(), cert_der: vec![1], resume_token: 1, ship: 2 }),
        },
        Input::Stream {
            conn: c,
            message: event(Wire::Migrate { addr: String::new(), cert_der: vec![1], resume_token: 1, ship: 1 }),
        },
        Input::Connected { conn: c },
        Input::Connected { conn: ConnId(7) },
        datagram(ConnId(7), ServerMessage::Snapshot(snapshot(3)), now),
        Input::Closed { conn: ConnId(7), reason: "who".into() },
    ];
    for input in hostile {
        p.s.handle(now, input);
    }
    assert!(p.take_outputs().is_empty(), "hostile input made the session send");
    assert!(p.take_events().is_empty(), "hostile input made events");
    assert_eq!(fingerprint(&p.s, now), before);
    let n = *p.s.counters();
    assert_eq!(n.malformed - counted.malformed, 2, "{n:?}");
    assert_eq!(n.refused - counted.refused, 12, "{n:?}");
    assert_eq!(n.stale - counted.stale, 4, "{n:?}");
    // The real pong of that ping still counts after its forgery was refused.
    let real = ClockPong { server_send_us: st, ..forged };
    p.s.handle(now, datagram(c, ServerMessage::Pong(real), now));
    assert!(matches!(p.take_events()[..], [Event::ClockSample(_)]));
    // A duplicate of it does not.
    p.s.handle(now, datagram(c, ServerMessage::Pong(real), now));
    assert_eq!(p.s.counters().refused, n.refused + 1);
}

#[test]
fn random_inputs_never_panic_and_the_event_queue_is_bounded() {
    // Seeded random inputs of every kind, from every connection, at random times.
    let mut p = Pair::joined();
    let mut now = p.now;
    for i in 0..40_000u64 {
        let h = mix64(0x5e55_1011 ^ i);
        now = now.saturating_add_us((h % 50_000) as i64 - 10_000);
        // Mostly the current connection, some from others.
        let conn = ConnId(((h >> 8) % 4).saturating_sub(2) as u32);
        let k = (h >> 16) % 64;
        let t = (h >> 24) as i64 % 1_000_000_000 - 100_000_000;
        let input = match (h >> 40) % 10 {
            0 => datagram(conn, ServerMessage::Snapshot(packed(k, t, &[(1, 1.0)])), now),
            1 => datagram(
                conn,
                ServerMessage::Pong(ClockPong {
                    seq: k as u32,
                    client_send_us: t,
                    server_recv_us: t,
                    server_send_us: t + 5,
                }),
                now,
            ),
            2 => Input::Stream {
                conn,
                message: ServerMessage::Event(Wire::ShipClasses {
                    ships: vec![ShipClassOf { id: k as u32, class: "sloop".into() }],
                }),
            },
            3 => Input::Stream {
                conn,
                message: ServerMessage::Event(Wire::Explosion {
                    id: k,
                    time_us: t,
                    position: [1.0, 1.0],
                    radius_m: 1.0,
                    energy_j: 1.0,
                }),
            },
            4 => Input::Command(Command::Steer { helm: (t % 3) as f32, sail: f32::from_bits(h as u32) }),
            5 => Input::Command(Command::Fire { target: [f64::from_bits(h), 0.0] }),
            6 => Input::Malformed { conn, error: String::new() },
            7 => Input::Stream { conn, message: ServerMessage::Welcome(welcome(k as u32, k, t)) },
            8 => Input::Connected { conn },
            _ => Input::Timeout,
        };
        p.s.handle(now, input);
        while p.s.poll_output().is_some() {}
        assert!(p.s.events.len() <= MAX_PENDING_EVENTS);
    }
    assert_ne!(p.s.phase, Phase::Ended, "random well-formed input ended the session");
    // A driver that takes no events loses the oldest, never the newest.
    while p.s.poll_event().is_some() {}
    let dropped = p.s.counters().events_dropped;
    let stream = |id: u64| Input::Stream {
        conn: ConnId(0),
        message: ServerMessage::Event(Wire::Explosion {
            id,
            time_us: 0,
            position: [0.0; 2],
            radius_m: 1.0,
            energy_j: 1.0,
        }),
    };
    for id in 0..MAX_PENDING_EVENTS as u64 + 10 {
        p.s.handle(now, stream(id));
    }
    assert_eq!(p.s.counters().events_dropped - dropped, 10);
    let Some(Event::Explosion(first)) = p.s.poll_event() else { panic!() };
    assert_eq!(first.id, 10, "the oldest went first");
}

/// The session is sans-IO: none of its files uses tokio, quinn, sockets, the system clock,
/// the environment or files.
#[test]
fn the_session_imports_no_io() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("src/session");
    let mut checked = 0;
    for entry in std::fs::read_dir(&dir).unwrap() {
        let path = entry.unwrap().path();
        // This file reads the others (test-only); it is not part of the session.
        if path.file_name().is_some_and(|n| n == "tests.rs") {
            continue;
        }
        let text = std::fs::read_to_string(&path).unwrap();
        for (i, line) in text.lines().enumerate() {
            let code = line.split("//").next().unwrap_or("");
            for banned in
                ["tokio", "quinn", "Instant", "SystemTime", "std::env", "std::fs", "std::net", "std::thread", "std::io"]
            {
                assert!(!code.contains(banned), "{}:{}: uses {banned}: {line}", path.display(), i + 1);
            }
        }
        let uses: Vec<_> = text.lines().filter(|l| l.trim_start().starts_with("use ")).collect();
        assert!(!uses.is_empty() || text.lines().count() < 5, "{}: no use lines read", path.display());
        checked += 1;
    }
    assert!(checked >= 4, "only {checked} session files found in {}", dir.display());
}

/// With `Posing::Sea` every ship in view is posed on the client's own sea with the server's
/// plane fit and spring: a ship missing from a snapshot sails on, a removed one goes, and a
/// ship whose class has not arrived is left out until it has.
#[test]
fn ships_are_posed_on_the_clients_own_sea_and_sail_on_between_updates() {
    let mut p = Pair::new();
    p.s = Session::new(Config { posing: Posing::Sea, ..config() }, T0);
    p.join();
    let c = ConnId(0);
    let spawned = Wire::ShipClasses { ships: vec![ShipClassOf { id: 2, class: "sloop".into() }] };
    p.s.handle(p.now, Input::Stream { conn: c, message: ServerMessage::Event(spawned) });
    let posed = |p: &mut Pair, k: u64, ships: &[(u32, f64)]| {
        p.s.handle(p.now, datagram(c, ServerMessage::Snapshot(packed(k, k as i64 * TICK_US, ships)), p.now));
        let events = p.take_events();
        events
            .into_iter()
            .find_map(|e| match e {
                Event::Snapshot { snapshot, .. } => Some(snapshot),
                _ => None,
            })
            .expect("a snapshot event")
    };
    for k in 0..10 {
        let s = posed(&mut p, k, &[(1, 0.5 * k as f64), (2, 100.0 + 0.5 * k as f64), (9, 50.0)]);
        assert_eq!(s.ships.iter().map(|x| x.id).collect::<Vec<_>>(), [1, 2], "ship 9's class is unknown");
        for x in &s.ships {
            assert!((x.position[2] - x.sea_height_m).abs() < 2.0, "tick {k}: {x:?}");
            assert!(x.pitch.abs() < 0.1 && x.roll.abs() < 0.1, "tick {k}: {x:?}");
            assert!(x.sea_height_m.abs() < 2.0 && x.sea_height_m != 0.0, "tick {k}: on a sea: {x:?}");
        }
    }
    assert_eq!(p.s.replicas.unposed, 10);
    let at = |s: &protocol::Snapshot, id: u32| *s.ships.iter().find(|x| x.id == id).expect("posed");
    // Ship 2 is not sent for five ticks: it is still posed, sailing on.
    let mut x2 = at(&posed(&mut p, 10, &[(1, 5.0), (2, 105.0)]), 2).position[0];
    for k in 11..16 {
        let s = posed(&mut p, k, &[(1, 0.5 * k as f64)]);
        let now = at(&s, 2).position[0];
        assert!(now > x2 + 0.1, "tick {k}: ship 2 at {now} m, {x2} m a tick before: it does not sail on");
        x2 = now;
    }
    // Its class arrives: ship 9 is posed from its next state.
    let told = Wire::ShipClasses { ships: vec![ShipClassOf { id: 9, class: "sloop".into() }] };
    p.s.handle(p.now, Input::Stream { conn: c, message: ServerMessage::Event(told) });
    let s = posed(&mut p, 16, &[(1, 8.0), (9, 50.0)]);
    assert_eq!(s.ships.iter().map(|x| x.id).collect::<Vec<_>>(), [1, 2, 9]);
    // Ship 9 left after tick 15 and came back: its whole state of tick 16 overtook the news,
    // which leaves it in the world (protocol 7). Ship 2 left after tick 16: it goes.
    let overtaken = Wire::ShipRemoved { id: 9, tick: 15 };
    p.s.handle(p.now, Input::Stream { conn: c, message: ServerMessage::Event(overtaken) });
    assert_eq!(p.take_events(), vec![], "a removal older than the ship's state");
    let removed = Wire::ShipRemoved { id: 2, tick: 16 };
    p.s.handle(p.now, Input::Stream { conn: c, message: ServerMessage::Event(removed) });
    assert_eq!(p.take_events(), vec![Event::ShipRemoved { id: 2 }]);
    let s = posed(&mut p, 17, &[(1, 8.5)]);
    assert_eq!(s.ships.iter().map(|x| x.id).collect::<Vec<_>>(), [1, 9]);
    // Not updated for longer than the timeout: out of view.
    let late = 17 + (replicas::REPLICA_TIMEOUT_US / TICK_US) as u64 + 1;
    let s = posed(&mut p, late, &[(1, 30.0)]);
    assert_eq!(s.ships.iter().map(|x| x.id).collect::<Vec<_>>(), [1]);
}

/// The acks of the inputs the session sent since the last look.
fn input_acks(p: &mut Pair) -> Vec<Option<swell_shared::net::packed::Ack>> {
    let inputs = p.take_outputs().into_iter().filter_map(|o| match o {
        Output::Datagram { message: ClientMessage::Input(i), .. } => Some(i.ack),
        _ => None,
    });
    inputs.collect()
}

/// Each decoded snapshot's ack goes out in an input at once, but not more often than
/// `ACK_PERIOD_US`.
#[test]
fn acks_ride_in_inputs() {
    let mut p = Pair::joined();
    let c = ConnId(0);
    p.s.handle(p.now, datagram(c, ServerMessage::Snapshot(snapshot(1)), p.now));
    p.s.handle(p.now, datagram(c, ServerMessage::Snapshot(snapshot(2)), p.now));
    let acks = input_acks(&mut p);
    assert_eq!(acks, [Some(swell_shared::net::packed::Ack { newest: 1, mask: 0 })], "one ack within the period");
    p.now = p.now.saturating_add_us(ACK_PERIOD_US);
    p.s.handle(p.now, datagram(c, ServerMessage::Snapshot(snapshot(3)), p.now));
    let acks = input_acks(&mut p);
    assert_eq!(acks, [Some(swell_shared::net::packed::Ack { newest: 3, mask: 0b11 })]);
}

//! The core's rules against hostile and careless clients, in process and in virtual time:
//! caps and admission, rate limits and the abuse score, the disconnect rule (no ghost
//! ships), one resume per token, the deadline of a client that does not read, and a Welcome
//! whose size does not grow with the world. Each runs in well under a second.

use std::net::{IpAddr, Ipv4Addr, SocketAddr};

use swell_server::core::limits::{ABUSE_LIMIT, EDIT_RATE, PING_RATE, SHOT_RATE};
use swell_server::core::players::{MAX_KEPT_PER_ADDRESS, MIN_PLAY_US};
use swell_server::core::sessions::{HELLO_TIMEOUT_US, MAX_QUEUED_REQUESTS};
use swell_server::core::{Admission, ClientId, Config, Input, Limits, Output, Replication, Server};
use swell_server::sim::Simulation;
use swell_shared::net::codec;
use swell_shared::net::protocol::{
    ClientHello, ClientMessage, ClockPing, Event, Fire, Input as InputMsg, ServerMessage, PROTOCOL_VERSION,
};
use swell_shared::scene::{self, OnDisconnect, Scene};
use swell_shared::WorldTime;

const TICK_US: i64 = 100_000;

/// The open ocean's ships on a small sea (one band of 16^2: the rules do not depend on the
/// sea, and a tick costs microseconds).
fn scene() -> Scene {
    scene::parse(&small_sea(include_str!("../../scenes/open_ocean.toml")), "open_ocean").unwrap()
}

fn small_sea(text: &str) -> String {
    // One band of 16: too small to place around a peak, so a scene's `peak_cells` goes too.
    let text: String = text.lines().filter(|l| !l.starts_with("peak_cells")).map(|l| format!("{l}\n")).collect();
    let text = text.as_str();
    let s = text.replacen("count = 4", "count = 1", 1).replacen("n = 128", "n = 16", 1);
    assert_ne!(s, text, "the scene's bands changed shape");
    s
}

/// A standalone core and the outputs it handed out, in virtual time.
struct Rig {
    core: Server,
    now: WorldTime,
    out: Vec<Output>,
    next: u64,
    scene_ships: usize,
}

impl Rig {
    fn new(scene: &Scene, on_disconnect: OnDisconnect, limits: Limits) -> Rig {
        Rig::taking_edits(scene, on_disconnect, limits, false)
    }

    /// [`Rig::new`], taking world edits or not.
    fn taking_edits(scene: &Scene, on_disconnect: OnDisconnect, limits: Limits, allow_world_edits: bool) -> Rig {
        let now = WorldTime::from_micros(1_000_000_000);
        let sim = Simulation::new(scene, now).unwrap();
        let scene_ships = sim.ships().len();
        let config = Config {
            tick_us: TICK_US,
            allow_world_edits,
            epoch_unix_us: 0,
            secret: [7; 32],
            limits,
            on_disconnect,
            replication: Replication::of(&scene.server),
            cell: None,
        };
        let core = Server::new(config, sim, "[world]\n".into(), now);
        Rig { core, now, out: Vec::new(), next: 1_000, scene_ships }
    }

    fn handle(&mut self, input: Input) {
        self.core.handle(self.now, input);
        self.drain();
    }

    fn drain(&mut self) {
        while let Some(o) = self.core.poll_output() {
            self.out.push(o);
        }
    }

    /// Runs every deadline up to `now + us`.
    fn advance(&mut self, us: i64) {
        let end = WorldTime::from_micros(self.now.as_micros() + us);
        while let Some(t) = self.core.poll_timeout().filter(|t| *t <= end) {
            self.now = self.now.max(t);
            self.handle(Input::Timeout);
            // Every timer that was due has run (or a driver would spin at this instant).
            let next = self.core.poll_timeout();
            assert!(next.is_none_or(|t| t > self.now), "next timeout {next:?} not after {:?}", self.now);
        }
        self.now = end;
    }

    fn tick(&mut self) {
        self.advance(TICK_US);
    }

    /// A connection from `ip` through the core's admission, its handshake done.
    fn connect_from(&mut self, ip: IpAddr) -> Option<ClientId> {
        self.connect_sized(ip, 1200)
    }

    /// A connection from `ip` whose datagrams hold at most `max_datagram` bytes.
    fn connect_sized(&mut self, ip: IpAddr, max_datagram: usize) -> Option<ClientId> {
        let remote = SocketAddr::new(ip, 40_000 + (self.next % 20_000) as u16);
        self.next += 1;
        match self.core.admit(self.now, remote, true) {
            Admission::Accept(client) => {
                self.handle(Input::Connected { client, remote, max_datagram });
                Some(client)
            }
            _ => None,
        }
    }

    /// A connection from a fresh address.
    fn connect_try(&mut self) -> Option<ClientId> {
        let ip = IpAddr::V4(Ipv4Addr::new(10, 0, (self.next / 250) as u8, (self.next % 250) as u8 + 1));
        self.connect_from(ip)
    }

    fn connect(&mut self) -> ClientId {
        self.connect_try().expect("admitted")
    }

    fn hello(&mut self, client: ClientId, token: Option<u64>) {
        let hello = ClientHello { protocol_version: PROTOCOL_VERSION, client_name: "t".into(), resume_token: token };
        self.handle(Input::Request { client, message: ClientMessage::Hello(hello) });
    }

    /// A clock ping from `client` (snapshots go only to a connection heard on the datagram
    /// path).
    fn ping(&mut self, client: ClientId) {
        let message = ClientMessage::Ping(ClockPing { client_send_us: 0, seq: 1 });
        self.handle(Input::Datagram { client, message, received: self.now });
    }

    /// The Welcome `client` got (ship, token), taking it out of the outputs.
    fn welcome(&mut self, client: ClientId) -> Option<(u32, u64)> {
        let i = self.out.iter().position(
            |o| matches!(o, Output::Send { client: c, message: ServerMessage::Welcome(_) } if *c == client),
        )?;
        match self.out.remove(i) {
            Output::Send { message: ServerMessage::Welcome(w), .. } => Some((w.your_ship, w.resume_token)),
            _ => unreachable!(),
        }
    }

    fn closed(&self, client: ClientId) -> bool {
        self.out.iter().any(|o| matches!(o, Output::Close { client: c, .. } if *c == client))
    }

    fn rejected(&self, client: ClientId) -> bool {
        self.out
            .iter()
            .any(|o| matches!(o, Output::Send { client: c, message: ServerMessage::Rejected { .. } } if *c == client))
    }

    fn ships(&self) -> usize {
        self.core.sim().ships().len()
    }

    fn has_ship(&self, id: u32) -> bool {
        self.core.sim().ships().iter().any(|e| e.id == id)
    }

    /// A new player, welcomed: its connection, ship and token (the Welcome taken out of the
    /// outputs).
    fn player(&mut self) -> (ClientId, u32, u64) {
        let c = self.connect();
        self.hello(c, None);
        self.tick();
        let (ship, token) = self.welcome(c).expect("welcomed");
        (c, ship, token)
    }

    /// A player who joins, plays `played_us` and vanishes: its ship and token.
    fn play_and_vanish(&mut self, played_us: i64) -> (ClientId, u32, u64) {
        let (c, ship, token) = self.player();
        self.advance(played_us);
        self.handle(Input::Disconnected { client: c });
        (c, ship, token)
    }
}

#[test]
fn ghosts_leave_no_ship_behind() {
    let mut rig = Rig::new(&scene(), OnDisconnect::KeepForS(60.0), Limits::default());
    for _ in 0..500 {
        let c = rig.connect();
        rig.hello(c, None);
        rig.handle(Input::Disconnected { client: c });
        rig.tick();
        assert_eq!(rig.ships(), rig.scene_ships, "a Hello and a vanish left a ship");
    }
    // A Hello, a Welcome, and gone a moment later: not a player, no grace.
    for _ in 0..200 {
        rig.play_and_vanish(MIN_PLAY_US / 2);
        rig.tick();
        assert_eq!(rig.ships(), rig.scene_ships, "a short session kept its ship");
    }
    assert_eq!(rig.core.client_count(), 0);
}

/// Snapshots go only to a connection heard on the datagram path: one that says Hello and
/// sends no datagram is welcomed and its ship placed, but phase 5 spends nothing on it (a
/// ghost flood's connections vanish before they would); its first ping brings its
/// snapshots, one a tick from the next tick on.
#[test]
fn snapshots_wait_for_the_first_datagram() {
    let mut rig = Rig::new(&scene(), OnDisconnect::Remove, Limits::default());
    let ships = rig.ships();
    let c = rig.connect();
    rig.hello(c, None);
    let snapshots = |rig: &Rig| {
        rig.out
            .iter()
            .filter(|o| match o {
                Output::Datagram { client, bytes } if *client == c => {
                    matches!(codec::decode::<ServerMessage>(bytes), Ok(ServerMessage::Snapshot(_)))
                }
                _ => false,
            })
            .count()
    };
    for _ in 0..5 {
        rig.tick();
    }
    rig.welcome(c).expect("welcomed");
    assert_eq!(rig.ships(), ships + 1, "its ship is placed");
    assert_eq!(snapshots(&rig), 0, "snapshots to a connection never heard");
    rig.ping(c);
    assert_eq!(snapshots(&rig), 0, "a snapshot out of the tick");
    rig.tick();
    assert_eq!(snapshots(&rig), 1);
    for _ in 0..4 {
        rig.tick();
    }
    assert_eq!(snapshots(&rig), 5);
}

/// No datagram to a connection is larger than it takes: the byte budget bounds the ships,
/// and a connection too small for even the snapshot's frame gets none, while one of the
/// usual size gets one every tick.
#[test]
fn a_snapshot_fits_the_connections_datagram_size() {
    let mut rig = Rig::new(&scene(), OnDisconnect::Remove, Limits::default());
    let sizes = [8usize, 24, 48, 96, 1200];
    let clients: Vec<(ClientId, usize)> = sizes
        .iter()
        .enumerate()
        .map(|(i, &size)| {
            let ip = IpAddr::V4(Ipv4Addr::new(10, 9, 0, i as u8 + 1));
            (rig.connect_sized(ip, size).expect("admitted"), size)
        })
        .collect();
    for &(c, _) in &clients {
        rig.hello(c, None);
    }
    rig.tick();
    for &(c, _) in &clients {
        rig.welcome(c).expect("welcomed");
        rig.ping(c);
    }
    rig.out.clear();
    for _ in 0..5 {
        rig.tick();
    }
    for &(c, size) in &clients {
        let sent: Vec<usize> = rig
            .out
            .iter()
            .filter_map(|o| match o {
                Output::Datagram { client, bytes } if *client == c => Some(bytes.len()),
                _ => None,
            })
            .collect();
        assert!(sent.iter().all(|&n| n <= size), "datagrams of {sent:?} bytes to a connection of {size}");
        match size {
            8 => assert!(sent.is_empty(), "{sent:?} to a connection smaller than a frame"),
            1200 => assert_eq!(sent.len(), 5, "one snapshot a tick"),
            _ => {}
        }
    }
}

#[test]
fn a_departed_player_keeps_the_ship_for_the_rule_then_it_goes() {
    let mut rig = Rig::new(&scene(), OnDisconnect::KeepForS(60.0), Limits::default());
    let (_, ship, token) = rig.play_and_vanish(MIN_PLAY_US + TICK_US);
    rig.tick();
    assert!(rig.has_ship(ship), "kept for a resume");
    // It comes back within the grace: the same ship and a fresh token.
    rig.advance(30_000_000);
    let c = rig.connect();
    rig.hello(c, Some(token));
    rig.tick();
    let (again, token2) = rig.welcome(c).expect("resumed");
    assert_eq!(again, ship);
    assert_ne!(token2, token, "tokens rotate on every resume");
    // The old token is refused from now on.
    let thief = rig.connect();
    rig.hello(thief, Some(token));
    rig.tick();
    assert!(rig.rejected(thief) && rig.closed(thief), "a retired token was taken");
    // Gone again, for good this time: removed once the grace is over, and only then.
    rig.handle(Input::Disconnected { client: c });
    rig.advance(59_000_000);
    assert!(rig.has_ship(ship));
    rig.advance(1_200_000);
    assert!(!rig.has_ship(ship), "still there after the grace");
    assert_eq!(rig.ships(), rig.scene_ships);
}

#[test]
fn the_remove_rule_removes_at_once_and_an_address_keeps_few_ships_waiting() {
    let mut rig = Rig::new(&scene(), OnDisconnect::Remove, Limits::default());
    let (_, ship, _) = rig.play_and_vanish(MIN_PLAY_US * 2);
    rig.tick();
    assert!(!rig.has_ship(ship));

    // One address that plays and leaves over and over keeps at most MAX_KEPT_PER_ADDRESS.
    let mut rig = Rig::new(&scene(), OnDisconnect::KeepForS(600.0), Limits::default());
    let ip = IpAddr::V4(Ipv4Addr::new(192, 0, 2, 9));
    for _ in 0..(MAX_KEPT_PER_ADDRESS + 10) {
        let c = rig.connect_from(ip).expect("one at a time is within the cap");
        rig.hello(c, None);
        rig.tick();
        rig.welcome(c).expect("welcomed");
        rig.advance(MIN_PLAY_US + TICK_US);
        rig.handle(Input::Disconnected { client: c });
        rig.tick();
    }
    assert_eq!(rig.ships(), rig.scene_ships + MAX_KEPT_PER_ADDRESS);
}

#[test]
fn one_token_resumes_one_ship_at_a_time() {
    let mut rig = Rig::new(&scene(), OnDisconnect::KeepForS(60.0), Limits::default());
    let (_, ship, mut token) = rig.play_and_vanish(MIN_PLAY_US + TICK_US);
    for round in 0..100 {
        let (a, b) = (rig.connect(), rig.connect());
        rig.hello(a, Some(token));
        rig.hello(b, Some(token));
        rig.tick();
        let wa = rig.welcome(a);
        let wb = rig.welcome(b);
        let won = match (wa, wb) {
            (Some(w), None) => {
                assert!(rig.rejected(b), "round {round}: the loser is told");
                (a, w)
            }
            (None, Some(w)) => {
                assert!(rig.rejected(a), "round {round}: the loser is told");
                (b, w)
            }
            other => panic!("round {round}: {other:?}"),
        };
        assert_eq!(won.1 .0, ship, "round {round}: the token's ship");
        token = won.1 .1;
        rig.handle(Input::Disconnected { client: won.0 });
        rig.handle(Input::Disconnected { client: if won.0 == a { b } else { a } });
        rig.out.clear();
        rig.tick();
        assert_eq!(rig.ships(), rig.scene_ships + 1, "round {round}");
    }
}

#[test]
fn caps_bound_connections_per_address_in_all_and_in_handshake() {
    let limits =
        Limits { max_clients: 40, max_clients_per_address: 5, max_handshakes: 12, retry_above: 4, stall_us: 5_000_000 };
    let mut rig = Rig::new(&scene(), OnDisconnect::Remove, limits);
    let ip = IpAddr::V4(Ipv4Addr::new(198, 51, 100, 1));
    let admitted = (0..1000).filter(|_| rig.connect_from(ip).is_some()).count();
    assert_eq!(admitted, 5, "one address, 1000 attempts");
    let all = (0..1000).filter(|_| rig.connect_try().is_some()).count();
    assert_eq!(all + 5, 40, "in all");

    // Handshakes: unproven addresses must answer a Retry once a few are in progress, and
    // past the limit nobody starts one.
    let mut rig = Rig::new(&scene(), OnDisconnect::Remove, limits);
    let remote = |k: u8| SocketAddr::new(IpAddr::V4(Ipv4Addr::new(203, 0, 113, k)), 5000);
    let decisions: Vec<Admission> = (1..=4).map(|k| rig.core.admit(rig.now, remote(k), false)).collect();
    assert!(decisions.iter().all(|d| matches!(d, Admission::Accept(_))), "{decisions:?}");
    assert_eq!(rig.core.admit(rig.now, remote(5), false), Admission::Retry);
    let proven = (5..=30).map(|k| rig.core.admit(rig.now, remote(k), true)).collect::<Vec<_>>();
    assert_eq!(proven.iter().filter(|d| matches!(d, Admission::Accept(_))).count(), 8, "12 in handshake at most");
    assert!(matches!(proven.last(), Some(Admission::Refuse(_))));
}

#[test]
fn over_the_rate_is_dropped_and_abuse_ends_the_connection() {
    let mut rig = Rig::new(&scene(), OnDisconnect::Remove, Limits::default());
    let (c, ..) = rig.player();
    // A burst of shots: the bucket's burst goes through to the rules, the rest is dropped.
    let before = rig.core.request_counts();
    let target = rig.core.sim().ships()[0].ship.pose.position;
    for seq in 0..50 {
        let shot = Fire { seq, target: [target[0] + 30.0, target[1]] };
        rig.handle(Input::Request { client: c, message: ClientMessage::Fire(shot) });
    }
    rig.tick();
    let after = rig.core.request_counts();
    let judged = (after.shots + after.shots_refused) - (before.shots + before.shots_refused);
    assert!(judged <= SHOT_RATE.burst as u64, "{judged} shots reached the rules");
    assert!(!rig.closed(c), "50 shots is not yet abuse");

    // 100,000 inputs in one second: a few hundred taken, the rest dropped; abuse ends it.
    let mut sent = 0;
    while !rig.closed(c) && sent < 100_000 {
        let i = InputMsg { seq: sent as u32 + 1, helm: 0.1, sail: 1.0, ack: None };
        rig.now = WorldTime::from_micros(rig.now.as_micros() + 10);
        rig.handle(Input::Datagram { client: c, message: ClientMessage::Input(i), received: rig.now });
        sent += 1;
    }
    assert!(rig.closed(c), "a flood of inputs never closed the connection");
    assert!(sent < 2 * ABUSE_LIMIT as usize, "closed only after {sent} inputs");
    // An honest client alongside is untouched, and its pings are answered.
    let (honest, ..) = rig.player();
    let ping = ClockPing { seq: 1, client_send_us: 5 };
    rig.handle(Input::Datagram { client: honest, message: ClientMessage::Ping(ping), received: rig.now });
    assert!(rig.out.iter().any(|o| matches!(o, Output::Datagram { client, .. } if *client == honest)));
    // Ten a second of each kind never offends.
    for k in 0..600 {
        rig.advance(100_000);
        let i = InputMsg { seq: k + 1, helm: 0.0, sail: 0.5, ack: None };
        rig.handle(Input::Datagram { client: honest, message: ClientMessage::Input(i), received: rig.now });
        let p = ClockPing { seq: k + 2, client_send_us: 5 };
        rig.handle(Input::Datagram { client: honest, message: ClientMessage::Ping(p), received: rig.now });
    }
    assert!(!rig.closed(honest));
}

#[test]
fn malformed_bytes_past_the_abuse_limit_close_and_change_nothing() {
    let mut rig = Rig::new(&scene(), OnDisconnect::Remove, Limits::default());
    let (c, ship, _) = rig.player();
    let poses: Vec<_> = rig.core.sim().ships().iter().map(|e| e.ship.pose).collect();
    for _ in 0..ABUSE_LIMIT as usize {
        rig.handle(Input::Malformed { client: c });
    }
    assert!(!rig.closed(c));
    assert_eq!(poses, rig.core.sim().ships().iter().map(|e| e.ship.pose).collect::<Vec<_>>());
    rig.handle(Input::Malformed { client: c });
    assert!(rig.closed(c), "the limit is {ABUSE_LIMIT}");
    // Each is counted for the status report.
    assert_eq!(rig.core.request_counts().malformed, ABUSE_LIMIT as u64 + 1);
    // A frame on the stream that does not decode ends a connection at once.
    let d = rig.connect();
    rig.hello(d, None);
    rig.tick();
    rig.handle(Input::Unframed { client: d });
    assert!(rig.closed(d));
    assert_eq!(rig.core.request_counts().malformed, ABUSE_LIMIT as u64 + 2, "the unframed frame counted");
    rig.handle(Input::Disconnected { client: c });
    rig.tick();
    assert!(!rig.has_ship(ship));
}

#[test]
fn a_client_that_does_not_read_is_closed_after_the_deadline() {
    let limits = Limits::default();
    let mut rig = Rig::new(&scene(), OnDisconnect::Remove, limits);
    let slow = rig.connect();
    let other = rig.connect();
    for c in [slow, other] {
        rig.hello(c, None);
    }
    rig.tick();
    rig.handle(Input::StreamBlocked { client: slow, lost: false });
    rig.advance(limits.stall_us - TICK_US);
    assert!(!rig.closed(slow));
    // It read a little: patience starts over.
    rig.handle(Input::StreamDrained { client: slow });
    rig.handle(Input::StreamBlocked { client: slow, lost: false });
    rig.advance(limits.stall_us - TICK_US);
    assert!(!rig.closed(slow));
    rig.advance(2 * TICK_US);
    assert!(rig.closed(slow), "closed at the deadline");
    assert!(!rig.closed(other));
    // A closed connection's deadline is over: the core asks to be woken at the next tick,
    // not at once over and over.
    assert!(rig.core.poll_timeout().is_some_and(|t| t > rig.now), "a deadline in the past");
    // A queue that overflowed loses a message: that client is closed at once.
    rig.handle(Input::StreamBlocked { client: other, lost: true });
    assert!(rig.closed(other));
}

#[test]
fn a_connection_that_never_says_hello_is_closed() {
    let mut rig = Rig::new(&scene(), OnDisconnect::Remove, Limits::default());
    let c = rig.connect();
    rig.advance(4_000_000);
    assert!(!rig.closed(c));
    rig.advance(1_100_000);
    assert!(rig.closed(c));
}

#[test]
fn the_welcome_stays_small_in_a_world_of_five_thousand_ships() {
    // The same world with one ship and with 5,000: the Welcome names nothing per ship.
    let world = |ships: usize| {
        let mut text = small_sea(include_str!("../../scenes/calm_lake.toml"));
        text.push_str("\n[[ship_classes]]\nname = \"dinghy\"\nlength_m = 6.0\nbeam_m = 2.0\ndraft_m = 0.5\nmass_kg = 800.0\nblock_coefficient = 0.4\nlayout = { kind = \"grid\", along = 2, across = 2 }\n");
        for k in 0..ships {
            let (x, y) = ((k % 100) as f64 * 40.0, (k / 100) as f64 * 40.0);
            text.push_str(&format!(
                "\n[[ships]]\nclass = \"dinghy\"\nx_m = {x}\ny_m = {y}\nheading_rad = 0.0\nhelm = 0.0\nsail = 0.0\n"
            ));
        }
        let scene = scene::parse(&text, "many").unwrap_or_else(|e| panic!("{e}"));
        let mut rig = Rig::new(&scene, OnDisconnect::Remove, Limits::default());
        assert_eq!(rig.ships(), ships);
        let c = rig.connect();
        rig.hello(c, None);
        rig.ping(c);
        rig.tick();
        let w = rig
            .out
            .iter()
            .find_map(|o| match o {
                Output::Send { client, message: m @ ServerMessage::Welcome(_) } if *client == c => Some(m.clone()),
                _ => None,
            })
            .expect("welcomed");
        (rig, c, codec::encode(&w).unwrap().len())
    };
    let (_, _, one) = world(1);
    let (mut rig, c, many) = world(5000);
    assert!(many < 16 * 1024, "a Welcome of {many} bytes");
    // The ship ids and tokens are varints: a few bytes apart at most.
    assert!(many.abs_diff(one) <= 8, "a Welcome of {many} bytes with 5,000 ships, {one} with one");

    // Every ship is told before the first snapshot that carries it: in the order of the
    // outputs, every ship of every snapshot has had its class (5,000 ships 40 m apart:
    // thousands in a 2 km view, and the budget brings new ones every tick).
    let mut told = std::collections::HashSet::new();
    let (mut seen, mut snapshots, mut late) = (std::collections::HashSet::new(), 0, Vec::new());
    let mut rx = swell_shared::net::packed::Receiver::new();
    for _ in 0..30 {
        rig.tick();
        for o in std::mem::take(&mut rig.out) {
            match o {
                Output::Send { client, message: ServerMessage::Event(Event::ShipClasses { ships }) } if client == c => {
                    assert!(ships.iter().all(|s| s.class == "dinghy"), "a class not the ship's: {ships:?}");
                    assert!(ships.iter().all(|s| !told.contains(&s.id)), "a class told twice");
                    told.extend(ships.iter().map(|s| s.id));
                }
                Output::Datagram { client, bytes } if client == c => {
                    let Ok(ServerMessage::Snapshot(snap)) = codec::decode::<ServerMessage>(&bytes) else { continue };
                    snapshots += 1;
                    let model = snap.model(swell_shared::buoyancy::SailParams::default());
                    let ships = rx.decode(snap.tick, snap.server_time_us, &snap.ships, &model).expect("decodes");
                    late.extend(ships.iter().map(|s| s.0).filter(|id| !told.contains(id)));
                    seen.extend(ships.iter().map(|s| s.0));
                }
                _ => {}
            }
        }
    }
    assert!(snapshots >= 29, "{snapshots} snapshots");
    assert!(seen.len() > 500, "only {} ships seen: the test needs many", seen.len());
    assert!(
        late.is_empty(),
        "{} ships in snapshots before their class, e.g. {:?}",
        late.len(),
        &late[..late.len().min(5)]
    );
}

/// Phase 3's rules: a shot within range and past its ship's interval is fired and every
/// client hears its explosion at the flight's time; one too soon, too far or at a non-finite
/// target is refused and nobody hears of it; a world edit on a server that takes none is
/// refused and counted.
#[test]
fn shots_are_judged_by_range_and_interval_and_every_client_hears_the_explosion() {
    let mut rig = Rig::new(&scene(), OnDisconnect::Remove, Limits::default());
    let (shooter, other) = (rig.connect(), rig.connect());
    // The second player placed: its ship is off both axes (the first starts on y = 0, where a
    // distance with the y terms' sign wrong measures the same).
    rig.hello(other, None);
    rig.hello(shooter, None);
    rig.tick();
    let (ship, _) = rig.welcome(shooter).expect("welcomed");
    rig.welcome(other).expect("welcomed");
    let from = |rig: &Rig| {
        let e = rig.core.sim().ships().iter().find(|e| e.id == ship).expect("the shooter's ship");
        [e.ship.sail.x, e.ship.sail.y]
    };
    let mut seq = 0;
    let mut shoot = |rig: &mut Rig, target: [f64; 2]| {
        seq += 1;
        rig.handle(Input::Request { client: shooter, message: ClientMessage::Fire(Fire { seq, target }) });
        rig.out.clear();
        let sent = rig.now;
        rig.tick();
        let t = (sent, rig.now);
        let explosions: Vec<(ClientId, Event)> = rig
            .out
            .drain(..)
            .filter_map(|o| match o {
                Output::Send { client, message: ServerMessage::Event(e @ Event::Explosion { .. }) } => {
                    Some((client, e))
                }
                _ => None,
            })
            .collect();
        (rig.core.request_counts(), explosions, t)
    };
    // In range: fired, and both clients hear it at the tick's time plus the flight.
    let p = from(&rig);
    assert!(p[0].abs() > 20.0 && p[1].abs() > 20.0, "the shooter starts off the axes: {p:?}");
    let target = [p[0] + 240.0, p[1] + 180.0]; // 300 m: one second of flight
    let (counts, heard, t) = shoot(&mut rig, target);
    assert_eq!((counts.shots, counts.shots_refused), (1, 0));
    let clients: Vec<ClientId> = heard.iter().map(|(c, _)| *c).collect();
    assert!(clients.contains(&shooter) && clients.contains(&other) && clients.len() == 2, "{clients:?}");
    let Event::Explosion { id: first_id, time_us, position, radius_m, energy_j } = heard[0].1.clone() else {
        unreachable!()
    };
    // Judged at the tick after it arrived (the ship at rest, where it was): the explosion
    // comes exactly one flight of 300 m after that tick.
    assert_eq!(from(&rig), p, "the shooter's ship moved");
    assert_eq!(time_us, t.1.as_micros() + 1_000_000, "explosion at {time_us} us, sent in {t:?}");
    assert_eq!((position, radius_m, energy_j), (target, 6.0, 2.0e6));
    // Too soon (a tick later), too far (700 m: the ship sails at most a few metres in the
    // tick), or at no finite point: refused, heard by nobody.
    for (wait_us, dx) in [(0, 10.0), (1_100_000, 700.0), (1_100_000, f64::NAN)] {
        rig.advance(wait_us);
        let p = from(&rig);
        let target = [p[0] + dx, p[1]];
        let before = rig.core.request_counts();
        let (after, heard, _) = shoot(&mut rig, target);
        assert_eq!((after.shots, after.shots_refused), (before.shots, before.shots_refused + 1), "{target:?}");
        assert!(heard.is_empty(), "a refused shot at {target:?} was heard");
    }
    // Past the interval, in range again: fired.
    rig.advance(1_100_000);
    let p = from(&rig);
    let (counts, heard, _) = shoot(&mut rig, [p[0] - 50.0, p[1]]);
    assert_eq!(counts.shots, 2);
    assert_eq!(heard.len(), 2);
    // A new event id: a client takes each explosion once, by its id.
    let ids: Vec<u64> = heard.iter().map(|(_, e)| if let Event::Explosion { id, .. } = e { *id } else { 0 }).collect();
    assert!(ids.iter().all(|&id| id != first_id) && ids[0] == ids[1], "ids {ids:?} after {first_id}");
    // A world edit: this server takes none.
    rig.handle(Input::Request {
        client: shooter,
        message: ClientMessage::EditWorld { world_toml: "[world]\n".into() },
    });
    rig.tick();
    let counts = rig.core.request_counts();
    assert_eq!((counts.world_edits, counts.world_edits_refused), (0, 1));
}

/// A shutdown tells each welcomed client once, with its reason, and nobody still joining;
/// after it no connection is admitted and the core asks for no more timeouts.
#[test]
fn a_shutdown_tells_every_welcomed_client_once_and_admits_no_one() {
    let mut rig = Rig::new(&scene(), OnDisconnect::Remove, Limits::default());
    let (a, b, joining, silent) = (rig.connect(), rig.connect(), rig.connect(), rig.connect());
    for c in [a, b] {
        rig.hello(c, None);
    }
    rig.tick();
    assert!(rig.welcome(a).is_some() && rig.welcome(b).is_some());
    rig.hello(joining, None); // its Hello waits for the next tick
    rig.out.clear();
    assert!(rig.core.poll_timeout().is_some() && !rig.core.is_shut_down());
    let told = |rig: &Rig| -> Vec<(ClientId, String)> {
        rig.out
            .iter()
            .filter_map(|o| match o {
                Output::Send { client, message: ServerMessage::Event(Event::ServerShutdown { reason }) } => {
                    Some((*client, reason.clone()))
                }
                _ => None,
            })
            .collect()
    };
    rig.handle(Input::Shutdown { reason: "maintenance at noon".into() });
    let mut want = vec![(a, "maintenance at noon".to_string()), (b, "maintenance at noon".to_string())];
    want.sort();
    let mut got = told(&rig);
    got.sort();
    assert_eq!(got, want, "the welcomed clients, each once; not {joining:?} or {silent:?}");
    rig.handle(Input::Shutdown { reason: "again".into() });
    assert_eq!(told(&rig).len(), 2, "a second shutdown tells nobody again");
    assert!(rig.core.is_shut_down());
    assert_eq!(rig.core.poll_timeout(), None);
    let remote = SocketAddr::new(IpAddr::V4(Ipv4Addr::new(192, 0, 2, 9)), 4000);
    assert_eq!(rig.core.admit(rig.now, remote, true), Admission::Refuse("the server is shutting down"));
}

/// A connection steers its ship with the newest input it sent, sanitised; an input sent
/// before its Welcome, or older than one taken, steers nothing.
#[test]
fn only_the_newest_input_steers_and_only_once_welcomed() {
    let mut rig = Rig::new(&scene(), OnDisconnect::Remove, Limits::default());
    let c = rig.connect();
    rig.hello(c, None);
    let input = |rig: &mut Rig, seq: u32, helm: f32, sail: f32| {
        let message = ClientMessage::Input(InputMsg { seq, helm, sail, ack: None });
        rig.handle(Input::Datagram { client: c, message, received: rig.now });
    };
    input(&mut rig, 9, 0.9, 0.9); // still joining
    rig.tick();
    let (ship, _) = rig.welcome(c).expect("welcomed");
    let steer = |rig: &Rig| {
        let e = rig.core.sim().ships().iter().find(|e| e.id == ship).expect("its ship");
        (e.input.helm, e.input.sail)
    };
    let start = steer(&rig);
    assert_ne!(start, (0.9f32 as f64, 0.9f32 as f64), "an input before the Welcome steered the ship");
    input(&mut rig, 3, 0.5, 0.25);
    rig.tick();
    assert_eq!(steer(&rig), (0.5, 0.25));
    input(&mut rig, 2, -0.5, 1.0); // older than the one taken
    rig.tick();
    assert_eq!(steer(&rig), (0.5, 0.25), "an older input steered the ship");
    input(&mut rig, 3, -0.5, 1.0); // the same seq again
    rig.tick();
    assert_eq!(steer(&rig), (0.5, 0.25), "a repeated input steered the ship");
    // Two in one tick: the newer wins whatever the order they arrive in.
    input(&mut rig, 6, -0.75, 0.5);
    input(&mut rig, 5, 0.75, 0.5);
    rig.tick();
    assert_eq!(steer(&rig), (-0.75, 0.5));
    input(&mut rig, 7, f32::NAN, 7.0);
    rig.tick();
    assert_eq!(steer(&rig), (0.0, 1.0), "a non-finite helm is 0 and the sail at most 1");
    input(&mut rig, 8, -3.0, -2.0);
    rig.tick();
    assert_eq!(steer(&rig), (-1.0, 0.0));
}

/// An address's cap counts its handshakes still in progress as well as its connections,
/// and a handshake that ends frees its place; a connection the core never admitted (the
/// in-process harness makes them) is held to the same caps, and the ids handed out after it
/// never repeat its id.
#[test]
fn handshakes_in_progress_count_against_their_address() {
    let limits = Limits {
        max_clients: 40,
        max_clients_per_address: 3,
        max_handshakes: 12,
        retry_above: 100,
        stall_us: 5_000_000,
    };
    let mut rig = Rig::new(&scene(), OnDisconnect::Remove, limits);
    let ip = IpAddr::V4(Ipv4Addr::new(198, 51, 100, 7));
    let remote = |port: u16| SocketAddr::new(ip, port);
    let accept = |a: Admission| match a {
        Admission::Accept(c) => c,
        other => panic!("refused: {other:?}"),
    };
    let pending: Vec<ClientId> = (0..3).map(|k| accept(rig.core.admit(rig.now, remote(4000 + k), true))).collect();
    let full = Admission::Refuse("too many connections from this address");
    assert_eq!(rig.core.admit(rig.now, remote(4100), true), full, "three handshakes in progress");
    // One handshake done: still three from the address.
    rig.handle(Input::Connected { client: pending[0], remote: remote(4000), max_datagram: 1200 });
    assert_eq!(rig.core.admit(rig.now, remote(4101), true), full, "a connection and two handshakes");
    // One that fails in its handshake frees its place.
    rig.handle(Input::Disconnected { client: pending[1] });
    let again = accept(rig.core.admit(rig.now, remote(4102), true));
    assert!(again > pending[2], "ids in order: {again:?} after {pending:?}");
    // A connection never admitted, from the full address: closed. From another: taken, and
    // the next id handed out is past its id.
    let stranger = ClientId(again.0 + 500);
    rig.handle(Input::Connected { client: stranger, remote: remote(4200), max_datagram: 1200 });
    assert!(rig.closed(stranger), "an unadmitted connection past its address's cap");
    // Told again of a connection it holds, with that connection's address at its cap, the
    // core changes nothing: the connection is not counted twice, nor closed.
    rig.handle(Input::Connected { client: pending[0], remote: remote(4000), max_datagram: 1200 });
    assert!(!rig.closed(pending[0]), "a connection closed for being told of twice");
    let elsewhere = SocketAddr::new(IpAddr::V4(Ipv4Addr::new(198, 51, 100, 8)), 4000);
    let outsider = ClientId(again.0 + 900);
    rig.handle(Input::Connected { client: outsider, remote: elsewhere, max_datagram: 1200 });
    assert!(!rig.closed(outsider));
    rig.hello(outsider, None);
    rig.tick();
    assert!(rig.welcome(outsider).is_some(), "the unadmitted connection plays");
    let next = accept(rig.core.admit(rig.now, elsewhere, true));
    assert!(next > outsider, "{next:?} handed out after a connection numbered {outsider:?}");
}

/// A world edit is taken only by a server started to take them, from a welcomed client:
/// every client hears the new world from the next microsecond, and the simulation runs it.
/// One that changes the seed, or does not parse, is refused, counted, heard by nobody, and
/// leaves the world as it was.
#[test]
fn a_world_edit_is_taken_only_where_allowed_and_never_changes_the_seed() {
    let scene = scene();
    let mut calmer = scene.world.clone();
    calmer.choppiness = 0.5;
    assert_ne!(calmer.choppiness, scene.world.choppiness);
    let edit = scene::world_to_toml(&calmer).unwrap();
    let reseeded =
        scene::world_to_toml(&swell_shared::WorldParams { seed: calmer.seed + 1, ..calmer.clone() }).unwrap();
    for allow in [false, true] {
        let mut rig = Rig::taking_edits(&scene, OnDisconnect::Remove, Limits::default(), allow);
        let (a, b) = (rig.connect(), rig.connect());
        rig.hello(a, None);
        rig.hello(b, None);
        rig.tick();
        assert!(rig.welcome(a).is_some() && rig.welcome(b).is_some());
        let send = |rig: &mut Rig, world_toml: &str| {
            rig.handle(Input::Request {
                client: a,
                message: ClientMessage::EditWorld { world_toml: world_toml.into() },
            });
            rig.out.clear();
            rig.tick();
            let heard: Vec<(ClientId, i64, String)> = rig
                .out
                .iter()
                .filter_map(|o| match o {
                    Output::Send {
                        client,
                        message: ServerMessage::Event(Event::WorldChanged { time_us, world_toml, .. }),
                    } => Some((*client, *time_us, world_toml.clone())),
                    _ => None,
                })
                .collect();
            let c = rig.core.request_counts();
            (heard, (c.world_edits, c.world_edits_refused), rig.core.sim().world().choppiness, rig.now)
        };
        let (heard, counts, choppiness, tick) = send(&mut rig, &edit);
        if allow {
            assert_eq!(counts, (1, 0));
            assert_eq!(choppiness, 0.5, "the simulation runs the new world");
            let from = tick.as_micros() + 1;
            let mut clients: Vec<ClientId> = heard.iter().map(|h| h.0).collect();
            clients.sort();
            assert_eq!(clients, vec![a.min(b), a.max(b)], "every client hears it");
            assert!(heard.iter().all(|h| h.1 == from && h.2 == edit), "{heard:?}, want from {from} us");
        } else {
            assert_eq!(counts, (0, 1), "a server started without --allow-world-edits");
            assert_eq!(choppiness, scene.world.choppiness);
            assert!(heard.is_empty());
        }
        let before = (counts.0, choppiness);
        for bad in [reseeded.as_str(), "[world]\nnot toml at all = = =", "choppiness = -3.0"] {
            let (heard, counts, choppiness, _) = send(&mut rig, bad);
            assert!(heard.is_empty(), "a refused edit was heard: {bad:?}");
            assert_eq!((counts.0, choppiness), before, "a refused edit changed the world: {bad:?}");
        }
        assert_eq!(rig.core.request_counts().world_edits_refused, if allow { 3 } else { 4 });
    }
}

/// Clock pings and world edits are held to their own rates, as shots and inputs are: a
/// burst of pings is answered up to the bucket's burst and then counts as abuse until the
/// connection ends; of a burst of world edits only the bucket's burst reaches phase 3.
#[test]
fn pings_and_world_edits_are_held_to_their_rates() {
    let mut rig = Rig::new(&scene(), OnDisconnect::Remove, Limits::default());
    let (c, ..) = rig.player();
    for _ in 0..10 {
        let message = ClientMessage::EditWorld { world_toml: "[world]\n".into() };
        rig.handle(Input::Request { client: c, message });
    }
    rig.tick();
    let counts = rig.core.request_counts();
    assert_eq!(counts.world_edits_refused, u64::from(EDIT_RATE.burst), "edits judged of 10 sent at once");
    assert!(!rig.closed(c), "10 edits is not yet abuse");
    rig.out.clear();
    let mut sent = 0u32;
    while !rig.closed(c) && sent < 10_000 {
        let message = ClientMessage::Ping(ClockPing { client_send_us: 0, seq: sent });
        rig.handle(Input::Datagram { client: c, message, received: rig.now });
        sent += 1;
    }
    let pongs = rig.out.iter().filter(|o| matches!(o, Output::Datagram { client, .. } if *client == c)).count();
    assert_eq!(pongs, PING_RATE.burst as usize, "pings answered of {sent} at one instant");
    assert!(rig.closed(c), "a flood of pings never closed the connection");
    // Closed at the first offence past the limit: the edits' four offences were forgiven over
    // the tick since (40 a second), so the pings over the burst make the whole score.
    assert_eq!(sent - PING_RATE.burst, ABUSE_LIMIT as u32 + 1, "closed after {sent} pings");
}

/// A ship that leaves the world is `ShipRemoved` to each welcomed client that was told of
/// it, once, naming the newest snapshot tick that client was sent; not to a client never
/// told of it (never heard on the datagram path, so never sent a snapshot), nor to one
/// whose connection the core ended and the driver has not yet closed. Every connection is
/// counted from its handshake until it is gone.
#[test]
fn a_ship_that_leaves_is_removed_only_from_the_views_that_held_it() {
    let mut rig = Rig::new(&scene(), OnDisconnect::Remove, Limits::default());
    let clients: Vec<ClientId> = (0..4).map(|_| rig.connect()).collect();
    assert_eq!(rig.core.client_count(), 4, "connections before their Hello");
    for &c in &clients {
        rig.hello(c, None);
    }
    rig.tick();
    let ships: Vec<u32> = clients.iter().map(|&c| rig.welcome(c).expect("welcomed").0).collect();
    let (a, b, ended, quiet) = (clients[0], clients[1], clients[2], clients[3]);
    for &c in &[a, b, ended] {
        rig.ping(c);
    }
    for _ in 0..3 {
        rig.tick();
    }
    let told = |rig: &Rig, c: ClientId, ship: u32| {
        rig.out.iter().any(|o| {
            matches!(o, Output::Send { client, message: ServerMessage::Event(Event::ShipClasses { ships }) }
                if *client == c && ships.iter().any(|s| s.id == ship))
        })
    };
    let newest_tick = |rig: &Rig, c: ClientId| {
        rig.out
            .iter()
            .filter_map(|o| match o {
                Output::Datagram { client, bytes } if *client == c => match codec::decode::<ServerMessage>(bytes) {
                    Ok(ServerMessage::Snapshot(s)) => Some(s.tick),
                    _ => None,
                },
                _ => None,
            })
            .max()
    };
    let gone = ships[1];
    assert!(told(&rig, a, gone) && told(&rig, ended, gone), "the test needs the ship in both views");
    assert!(!told(&rig, quiet, gone) && newest_tick(&rig, quiet).is_none(), "a connection never heard was sent a view");
    rig.handle(Input::Unframed { client: ended });
    assert!(rig.closed(ended));
    assert_eq!(rig.core.client_count(), 4, "an ended connection is counted until the driver closes it");
    rig.tick(); // the ended connection's ship departs
    assert!(!rig.has_ship(ships[2]));
    let a_newest = newest_tick(&rig, a).expect("snapshots to a client heard");
    assert!(a_newest > 0);
    rig.out.clear();
    rig.handle(Input::Disconnected { client: b });
    assert_eq!(rig.core.client_count(), 3);
    let removed = |rig: &Rig, c: ClientId| -> Vec<(u32, u64)> {
        rig.out
            .iter()
            .filter_map(|o| match o {
                Output::Send { client, message: ServerMessage::Event(Event::ShipRemoved { id, tick }) }
                    if *client == c =>
                {
                    Some((*id, *tick))
                }
                _ => None,
            })
            .collect()
    };
    for _ in 0..3 {
        rig.tick();
    }
    assert!(!rig.has_ship(gone), "the remove rule keeps no ship");
    assert_eq!(removed(&rig, a), vec![(gone, a_newest)], "told once, with the newest tick it was sent");
    assert_eq!(removed(&rig, ended), vec![], "an ended connection was told");
    assert_eq!(removed(&rig, quiet), vec![], "a client never told of the ship was told it left");
    assert_eq!(removed(&rig, b), vec![]);
}

/// A tick that comes late (an overloaded server) lets a client's buckets refill past what
/// one tick's interval allows; its queue of shots and world edits still holds only
/// `MAX_QUEUED_REQUESTS`, and phase 3 judges that many, not one more: of world edits, then
/// of shots.
#[test]
fn a_late_tick_judges_only_a_full_queue_of_requests() {
    let mut rig = Rig::new(&scene(), OnDisconnect::Remove, Limits::default());
    let (c, ..) = rig.player();
    let edit = ClientMessage::EditWorld { world_toml: "[world]\n".into() };
    let shot = ClientMessage::Fire(Fire { seq: 1, target: [0.0, 0.0] });
    for (message, rate) in [(edit, EDIT_RATE), (shot, SHOT_RATE)] {
        // The bucket's burst, then one at the bucket's rate for six seconds with no tick
        // run: every one is within the rate.
        let mut sent = 0;
        for k in 0..rate.burst + 6 * rate.per_s {
            if k >= rate.burst {
                rig.now = WorldTime::from_micros(rig.now.as_micros() + 1_000_000 / i64::from(rate.per_s));
            }
            rig.handle(Input::Request { client: c, message: message.clone() });
            sent += 1;
        }
        assert!(sent > MAX_QUEUED_REQUESTS as u32 + 1, "the test needs more than the queue holds");
        assert!(!rig.closed(c), "requests within the rate are no offence");
        let before = rig.core.request_counts();
        rig.tick();
        let after = rig.core.request_counts();
        let judged = (after.world_edits_refused - before.world_edits_refused)
            + (after.shots + after.shots_refused - before.shots - before.shots_refused);
        assert_eq!(judged, MAX_QUEUED_REQUESTS as u64, "judged of {sent} queued");
    }
}

/// The tick's timing as the status report reads it: ticks run on time are not late; a
/// driver that wakes 3.25 ticks after a tick was due runs one tick, at the newest tick time
/// that has come, skips the three before it and says how late it started.
#[test]
fn a_late_tick_is_counted_with_the_ticks_it_skipped_and_how_late_it_ran() {
    let mut rig = Rig::new(&scene(), OnDisconnect::Remove, Limits::default());
    rig.tick();
    rig.tick();
    let on_time = rig.core.timing();
    assert_eq!((on_time.ticks, on_time.skipped, on_time.last_late_us, on_time.late_max_us), (2, 0, 0, 0));
    let due = rig.core.poll_timeout().expect("the next tick");
    rig.now = WorldTime::from_micros(due.as_micros() + 3 * TICK_US + TICK_US / 4);
    rig.handle(Input::Timeout);
    let late = rig.core.timing();
    assert_eq!((late.ticks, late.skipped, late.last_late_us, late.late_max_us), (3, 3, TICK_US / 4, TICK_US / 4));
    let ran = rig.core.sim().time().as_micros();
    assert_eq!(ran, due.as_micros() + 3 * TICK_US, "the tick ran at the newest tick time that had come");
    rig.tick();
    let after = rig.core.timing();
    assert_eq!((after.ticks, after.skipped, after.last_late_us, after.late_max_us), (4, 3, 0, TICK_US / 4));
}

/// A connection's deadlines are kept to the microsecond, not to the next tick: a Hello due,
/// or a blocked stream's patience, that falls between two ticks is the core's next timeout,
/// and the connection is closed at that instant.
#[test]
fn deadlines_between_ticks_are_kept_to_the_microsecond() {
    let limits = Limits::default();
    let mut rig = Rig::new(&scene(), OnDisconnect::Remove, limits);
    rig.tick();
    rig.advance(37_000); // off the tick grid
    let silent = rig.connect();
    let due = WorldTime::from_micros(rig.now.as_micros() + HELLO_TIMEOUT_US);
    assert_ne!(due.as_micros() % TICK_US, 0, "the test needs a deadline between ticks");
    rig.advance(HELLO_TIMEOUT_US - 1);
    assert!(!rig.closed(silent), "closed before its Hello was due");
    assert_eq!(rig.core.poll_timeout(), Some(due), "the Hello's deadline is the next timeout");
    rig.advance(1);
    assert!(rig.closed(silent), "not closed when its Hello was due");

    let (slow, ..) = rig.player();
    rig.advance(29_000);
    rig.handle(Input::StreamBlocked { client: slow, lost: false });
    let due = WorldTime::from_micros(rig.now.as_micros() + limits.stall_us);
    assert_ne!(due.as_micros() % TICK_US, 0, "the test needs a deadline between ticks");
    rig.advance(limits.stall_us - 1);
    assert!(!rig.closed(slow), "closed before its patience ran out");
    assert_eq!(rig.core.poll_timeout(), Some(due), "the stalled stream's patience is the next timeout");
    rig.advance(1);
    assert!(rig.closed(slow), "not closed when its patience ran out");
}

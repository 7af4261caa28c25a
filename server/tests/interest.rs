//! Interest management and the snapshot budget, through the core in process and in virtual
//! time: a client is sent exactly the ships within its view radius, every datagram keeps to
//! its tick's budget, every ship in view is updated within the stated staleness bound
//! (`swell_server::core::interest`), and near ships are updated more often than far ones.

use std::collections::{BTreeMap, BTreeSet};
use std::net::{IpAddr, Ipv4Addr, SocketAddr};

use swell_server::core::interest::{ship_bits_budget, staleness_bound_ticks, Replication};
use swell_server::core::{Admission, Config, Input, Limits, Output, Server};
use swell_server::sim::Simulation;
use swell_shared::buoyancy::SailParams;
use swell_shared::net::codec;
use swell_shared::net::packed::{Receiver, SailCode};
use swell_shared::net::protocol::{
    ClientHello, ClientMessage, ClockPing, Input as Wire, ServerMessage, PROTOCOL_VERSION,
};
use swell_shared::scene::{self, OnDisconnect, Scene};
use swell_shared::WorldTime;

const TICK_US: i64 = 100_000;
const RADIUS_M: f64 = 600.0;
/// 600 bytes a tick at 10 Hz: about 40 whole packed ships (a client that acks nothing
/// gets nothing else), so the budget binds.
const BUDGET: u32 = 6_000;

/// A 21 x 21 lattice of sloops 100 m apart around the origin, half of them under sail, on a
/// small sea (one band of 16^2: interest does not depend on the sea).
fn scene() -> Scene {
    let base = include_str!("../../scenes/open_ocean.toml");
    let mut text = base.replacen("count = 4", "count = 1", 1).replacen("n = 128", "n = 16", 1);
    assert_ne!(text, base, "the scene's bands changed shape");
    text.push_str(&format!(
        "\n[server]\non_disconnect = \"remove\"\nview_radius_m = {RADIUS_M:.1}\nsnapshot_budget_bytes_per_s = {BUDGET}\n"
    ));
    for i in -10..=10 {
        for j in -10..=10 {
            let (x, y, sail) = (i as f64 * 100.0, j as f64 * 100.0, if (i + j) % 2 == 0 { 1.0 } else { 0.0 });
            let heading = (i * 7 + j * 3) as f64 * 0.1;
            text.push_str(&format!(
                "\n[[ships]]\nclass = \"sloop\"\nx_m = {x}\ny_m = {y}\nheading_rad = {heading}\nsail = {sail}\n"
            ));
        }
    }
    scene::parse(&text, "lattice").unwrap_or_else(|e| panic!("{e}"))
}

struct Rig {
    core: Server,
    now: WorldTime,
}

impl Rig {
    fn new(scene: &Scene) -> Rig {
        let now = WorldTime::from_micros(1_000_000_000);
        let sim = Simulation::new(scene, now).unwrap();
        let config = Config {
            tick_us: TICK_US,
            allow_world_edits: false,
            epoch_unix_us: 0,
            secret: [7; 32],
            limits: Limits::default(),
            on_disconnect: OnDisconnect::Remove,
            replication: Replication::of(&scene.server),
            cell: None,
        };
        Rig { core: Server::new(config, sim, "[world]\n".into(), now), now }
    }

    /// Runs to the next tick; the outputs.
    fn tick(&mut self) -> Vec<Output> {
        let end = WorldTime::from_micros(self.now.as_micros() + TICK_US);
        let mut out = Vec::new();
        while let Some(t) = self.core.poll_timeout().filter(|t| *t <= end) {
            self.now = self.now.max(t);
            self.core.handle(self.now, Input::Timeout);
            out.extend(std::iter::from_fn(|| self.core.poll_output()));
            let next = self.core.poll_timeout();
            assert!(next.is_none_or(|t| t > self.now), "next timeout {next:?} not after {:?}", self.now);
        }
        self.now = end;
        out
    }
}

/// The snapshot in a tick's outputs (exactly one datagram for the one client), decoded by
/// `rx`: its ships and the datagram's length.
fn snapshot_of(out: &[Output], rx: &mut Receiver) -> (Vec<(u32, SailCode)>, usize) {
    let mut datagrams = out.iter().filter_map(|o| match o {
        Output::Datagram { bytes, .. } => Some(bytes),
        _ => None,
    });
    let bytes = datagrams.next().expect("a snapshot this tick");
    assert!(datagrams.next().is_none(), "one datagram a tick");
    match codec::decode::<ServerMessage>(bytes).unwrap() {
        ServerMessage::Snapshot(s) => {
            let ships =
                rx.decode(s.tick, s.server_time_us, &s.ships, &s.model(SailParams::default())).expect("decodes");
            (ships, bytes.len())
        }
        other => panic!("not a snapshot: {other:?}"),
    }
}

/// A clock ping from `client`: snapshots go only to a connection heard on the datagram path.
fn ping(rig: &mut Rig, client: swell_server::core::ClientId) {
    let message = ClientMessage::Ping(ClockPing { client_send_us: 0, seq: 1 });
    rig.core.handle(rig.now, Input::Datagram { client, message, received: rig.now });
}

/// A client of `rig` welcomed: its id and ship.
fn join(rig: &mut Rig) -> (swell_server::core::ClientId, u32) {
    let remote = SocketAddr::new(IpAddr::V4(Ipv4Addr::new(10, 0, 0, 1)), 40_000);
    let Admission::Accept(client) = rig.core.admit(rig.now, remote, true) else { panic!("refused") };
    rig.core.handle(rig.now, Input::Connected { client, remote, max_datagram: 1_200 });
    let hello = ClientHello { protocol_version: PROTOCOL_VERSION, client_name: "t".into(), resume_token: None };
    rig.core.handle(rig.now, Input::Request { client, message: ClientMessage::Hello(hello) });
    ping(rig, client);
    let welcome = rig.tick();
    let own = welcome
        .iter()
        .find_map(|o| match o {
            Output::Send { message: ServerMessage::Welcome(w), .. } => Some(w.your_ship),
            _ => None,
        })
        .expect("welcomed");
    (client, own)
}

/// With acks, a ship that holds its orders costs a byte or two: at most 4 bytes a ship
/// update on average (the target), every ship in view in nearly every snapshot.
#[test]
fn acked_ships_cost_a_few_bytes_each() {
    let scene = scene();
    let mut rig = Rig::new(&scene);
    let (client, _) = join(&mut rig);
    let mut rx = Receiver::new();
    let (mut bytes, mut states) = (0usize, 0usize);
    for k in 0..60u32 {
        let (ships, len) = snapshot_of(&rig.tick(), &mut rx);
        if k >= 20 {
            (bytes, states) = (bytes + len, states + ships.len());
        }
        let ack = rx.ack();
        let message = ClientMessage::Input(Wire { seq: k + 1, helm: 0.0, sail: 1.0, ack });
        rig.core.handle(rig.now, Input::Datagram { client, message, received: rig.now });
    }
    let per_ship = bytes as f64 / states as f64;
    eprintln!("{states} ship states in 40 snapshots, {per_ship:.2} B each (datagram bytes / states)");
    assert!(per_ship <= 4.0, "{per_ship:.2} bytes a ship update");
    assert!(states >= 40 * 80, "only {states} ship states in 40 snapshots: the deltas do not fit the budget");
}

#[test]
fn every_ship_in_view_comes_within_the_bound_near_ones_more_often_and_none_beyond() {
    let scene = scene();
    let mut rig = Rig::new(&scene);
    let (_, own) = join(&mut rig);
    // A client that acknowledges nothing: every ship goes whole, so the budget binds.
    let mut rx = Receiver::new();

    let budget = Replication::of(&scene.server).tick_budget(TICK_US, 1_200);
    assert_eq!(budget, 600);
    // Ship id -> the tick it was last sent (or came into view); near and far update counts.
    let mut last: BTreeMap<u32, i64> = BTreeMap::new();
    let mut in_view_before: BTreeSet<u32> = BTreeSet::new();
    let (mut worst, mut n_max, mut bytes_sum) = (0i64, 0usize, 0usize);
    let (mut near, mut far) = ((0u64, 0u64), (0u64, 0u64)); // (updates, ship-ticks in view)
    const TICKS: i64 = 80;
    for k in 0..TICKS {
        let (ships, len) = snapshot_of(&rig.tick(), &mut rx);
        assert!(len <= budget, "tick {k}: a datagram of {len} bytes over the budget of {budget}");
        bytes_sum += len;
        let me = ships.iter().find(|s| s.0 == own).expect("the client's own ship in every snapshot").1.state();
        let centre = [me.x, me.y];
        let dist = |p: [f64; 3]| (p[0] - centre[0]).hypot(p[1] - centre[1]);
        // The truth: the core's ships after the tick are the snapshot's states.
        let in_view: BTreeMap<u32, f64> = rig
            .core
            .sim()
            .ships()
            .iter()
            .filter(|e| e.id != own)
            .map(|e| (e.id, dist(e.ship.pose.position)))
            .filter(|&(_, d)| d <= RADIUS_M)
            .collect();
        n_max = n_max.max(in_view.len());
        let sent: BTreeSet<u32> = ships.iter().map(|s| s.0).filter(|&id| id != own).collect();
        for id in &sent {
            assert!(in_view.contains_key(id), "tick {k}: ship {id} sent from beyond the view radius");
        }
        for (&id, &d) in &in_view {
            if !in_view_before.contains(&id) {
                last.insert(id, k - 1); // in view from this tick on: its clock starts now
            }
            let updated = sent.contains(&id);
            if updated {
                last.insert(id, k);
            }
            worst = worst.max(k - last[&id]);
            if k >= 10 {
                let bucket = if d < RADIUS_M / 3.0 {
                    &mut near
                } else if d > 2.0 * RADIUS_M / 3.0 {
                    &mut far
                } else {
                    continue;
                };
                bucket.0 += updated as u64;
                bucket.1 += 1;
            }
        }
        in_view_before = in_view.keys().copied().collect();
    }
    // As the core bounds a whole ship: from the world's largest id and coordinate.
    let ships = rig.core.sim().ships();
    let max_id = ships.iter().map(|e| e.id).max().unwrap_or(0);
    let max_abs = ships.iter().map(|e| e.ship.sail.x.abs().max(e.ship.sail.y.abs())).fold(0.0, f64::max);
    let full = swell_shared::net::packed::full_bits_max(max_id, max_abs);
    let bits = ship_bits_budget(budget);
    let bound = staleness_bound_ticks(n_max, bits, full).expect("a budget that sends ships by age") as i64;
    // Counted from the tick before it came into view, so a bound of b ticks shows as b + 1.
    assert!(worst <= bound + 1, "a ship in view went {worst} ticks without an update; the bound is {bound}");
    assert!(n_max > 80, "only {n_max} ships in view: the budget does not bind");
    assert!(worst > bound / 4, "every ship updated every {worst} ticks: the budget does not bind (bound {bound})");
    let rate = |(u, n): (u64, u64)| u as f64 / n as f64;
    assert!(
        rate(near) > 1.3 * rate(far),
        "near ships updated {:.3} a tick, far ones {:.3}: nearness earns no priority",
        rate(near),
        rate(far)
    );
    let mean = bytes_sum as f64 / TICKS as f64;
    assert!(mean > 0.85 * budget as f64, "snapshots of {mean:.0} bytes on average leave the budget of {budget} unused");
    eprintln!(
        "in view <= {n_max}, worst gap {worst} ticks (bound {bound}), near {:.3}/tick, far {:.3}/tick, {mean:.0} B/tick",
        rate(near),
        rate(far)
    );
}

/// Forty clients (so phase 5 runs across the pool) that ack on four different cadences and
/// each lose a different seventh of their snapshots hold baselines of many ages at once, and
/// the tick shares each ship's prediction among the clients whose baseline is the same tick:
/// every ship every client decodes is exactly the server's quantised state at that tick.
#[test]
fn every_client_decodes_the_servers_states_with_predictions_shared() {
    let scene = scene();
    let mut rig = Rig::new(&scene);
    let mut clients = Vec::new();
    for k in 0..40u8 {
        let remote = SocketAddr::new(IpAddr::V4(Ipv4Addr::new(10, 0, 1, k)), 40_000);
        let Admission::Accept(client) = rig.core.admit(rig.now, remote, true) else { panic!("refused") };
        rig.core.handle(rig.now, Input::Connected { client, remote, max_datagram: 1_200 });
        let hello = ClientHello { protocol_version: PROTOCOL_VERSION, client_name: "t".into(), resume_token: None };
        rig.core.handle(rig.now, Input::Request { client, message: ClientMessage::Hello(hello) });
        ping(&mut rig, client);
        clients.push((client, u64::from(k), Receiver::new()));
    }
    let (mut checked, mut bytes_after_start, mut states_after_start) = (0usize, 0usize, 0usize);
    for tick in 0..40u64 {
        let out = rig.tick();
        let truth: BTreeMap<u32, SailCode> = rig
            .core
            .sim()
            .ships()
            .iter()
            .filter_map(|e| SailCode::quantise(&e.ship.sail, e.input).map(|c| (e.id, c)))
            .collect();
        for (client, k, rx) in &mut clients {
            let snapshot = out.iter().find_map(|o| match o {
                Output::Datagram { client: c, bytes } if c == client => match codec::decode(bytes) {
                    Ok(ServerMessage::Snapshot(s)) => Some((s, bytes)),
                    _ => None, // the ping's pong
                },
                _ => None,
            });
            let Some((s, bytes)) = snapshot else { continue };
            if (tick + *k) % 7 == 0 {
                continue; // lost
            }
            let ships =
                rx.decode(s.tick, s.server_time_us, &s.ships, &s.model(SailParams::default())).expect("decodes");
            for (id, code) in &ships {
                assert_eq!(Some(code), truth.get(id), "tick {tick}, client {k}: ship {id}");
            }
            checked += ships.len();
            if tick >= 10 {
                (bytes_after_start, states_after_start) =
                    (bytes_after_start + bytes.len(), states_after_start + ships.len());
            }
            if tick % (*k % 4 + 1) == 0 {
                let message = ClientMessage::Input(Wire { seq: tick as u32 + 1, helm: 0.0, sail: 1.0, ack: rx.ack() });
                rig.core.handle(rig.now, Input::Datagram { client: *client, message, received: rig.now });
            }
        }
    }
    assert!(checked > 40 * 30 * 40, "only {checked} ship states checked");
    // Deltas, not whole states (about 14 bytes each), once the acks flow: the predictions
    // are what decoding rests on.
    let per_ship = bytes_after_start as f64 / states_after_start as f64;
    assert!(per_ship < 4.0, "{per_ship:.2} bytes a ship state");
}

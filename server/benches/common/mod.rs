//! What the server benches share: a core on a shipped scene, its tick run through, and
//! clients joined to it.

use std::net::{IpAddr, Ipv4Addr, SocketAddr};

use swell_server::core::{Admission, ClientId, Config, Input, Limits, Output, Replication, Server};
use swell_server::sim::Simulation;
use swell_shared::net::protocol::{ClientHello, ClientMessage, ClockPing, PROTOCOL_VERSION};
use swell_shared::scene::{self, OnDisconnect};
use swell_shared::WorldTime;

pub const TICK_US: i64 = 100_000;

/// A core on `scenes/{name}.toml` at 10 Hz whose caps never refuse a bench's clients, and
/// its start time.
pub fn core(name: &str) -> (Server, WorldTime) {
    let path = format!("{}/../scenes/{name}.toml", env!("CARGO_MANIFEST_DIR"));
    let scene = scene::load(&path).expect("a shipped scene");
    let now = WorldTime::from_micros(1_000_000_000);
    let sim = Simulation::new(&scene, now).expect("a world");
    let limits = Limits {
        max_clients: 100_000,
        max_clients_per_address: 100_000,
        max_handshakes: 100_000,
        ..Default::default()
    };
    let config = Config {
        tick_us: TICK_US,
        allow_world_edits: false,
        epoch_unix_us: 0,
        secret: [7; 32],
        limits,
        on_disconnect: OnDisconnect::Remove,
        replication: Replication::of(&scene.server),
        cell: None,
    };
    (Server::new(config, sim, "[world]\n".into(), now), now)
}

/// Runs the core to the end of the next tick, handing each output to `out`.
pub fn tick(core: &mut Server, now: &mut WorldTime, mut out: impl FnMut(Output)) {
    let end = WorldTime::from_micros(now.as_micros() + TICK_US);
    while let Some(t) = core.poll_timeout().filter(|t| *t <= end) {
        *now = (*now).max(t);
        core.handle(*now, Input::Timeout);
        while let Some(o) = core.poll_output() {
            out(o);
        }
    }
    *now = end;
}

/// Client `n` (from an address of its own) connects and says Hello; with `ping`, it also
/// sends its first datagram, as a client does once welcomed (snapshots go only to a
/// connection heard on the datagram path).
pub fn join(core: &mut Server, now: WorldTime, n: u32, ping: bool) -> ClientId {
    let remote = SocketAddr::new(IpAddr::V4(Ipv4Addr::from(0x0a00_0000 + n)), 40_000);
    let Admission::Accept(client) = core.admit(now, remote, true) else { panic!("refused") };
    core.handle(now, Input::Connected { client, remote, max_datagram: 1_200 });
    let hello = ClientHello { protocol_version: PROTOCOL_VERSION, client_name: "bench".into(), resume_token: None };
    core.handle(now, Input::Request { client, message: ClientMessage::Hello(hello) });
    if ping {
        let message = ClientMessage::Ping(ClockPing { client_send_us: 0, seq: 1 });
        core.handle(now, Input::Datagram { client, message, received: now });
    }
    client
}

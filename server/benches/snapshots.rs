//! What phase 5 costs with many players (issue #12's replication at scale, without the
//! network): the 400-ship fleet's tick through the sans-IO core with 200 clients joined, each
//! decoding its packed snapshots and acking them with an input every tick, as the client's
//! session does, so that deltas against acked baselines are what the tick encodes. Criterion's
//! time is the tick alone (100 ms of world time); decoding and acking run between ticks, untimed.

use std::collections::HashMap;
use std::net::{IpAddr, Ipv4Addr, SocketAddr};
use std::time::{Duration, Instant};

use criterion::{criterion_group, criterion_main, Criterion};
use swell_server::core::{Admission, ClientId, Config, Input, Limits, Output, Replication, Server};
use swell_server::sim::Simulation;
use swell_shared::buoyancy::SailParams;
use swell_shared::net::codec;
use swell_shared::net::packed::Receiver;
use swell_shared::net::protocol::{
    ClientHello, ClientMessage, ClockPing, Input as Wire, ServerMessage, PROTOCOL_VERSION,
};
use swell_shared::scene::{self, OnDisconnect};
use swell_shared::WorldTime;

const TICK_US: i64 = 100_000;
const CLIENTS: u32 = 200;

struct Rig {
    core: Server,
    now: WorldTime,
    receivers: HashMap<ClientId, (Receiver, u32)>,
    outputs: Vec<Output>,
}

impl Rig {
    fn new() -> Rig {
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../scenes/fleet.toml");
        let scene = scene::load(path).expect("the fleet");
        let now = WorldTime::from_micros(1_000_000_000);
        let sim = Simulation::new(&scene, now).expect("a world");
        let limits = Limits { max_clients: 10_000, max_clients_per_address: 10_000, ..Default::default() };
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
        let mut rig = Rig {
            core: Server::new(config, sim, "[world]\n".into(), now),
            now,
            receivers: HashMap::new(),
            outputs: vec![],
        };
        for n in 0..CLIENTS {
            let remote = SocketAddr::new(IpAddr::V4(Ipv4Addr::from(0x0a00_0000 + n)), 40_000);
            let Admission::Accept(client) = rig.core.admit(now, remote, true) else { panic!("refused") };
            rig.core.handle(now, Input::Connected { client, remote, max_datagram: 1_200 });
            let hello =
                ClientHello { protocol_version: PROTOCOL_VERSION, client_name: "player".into(), resume_token: None };
            rig.core.handle(now, Input::Request { client, message: ClientMessage::Hello(hello) });
            // Heard on the datagram path, as a client's first ping makes it.
            let message = ClientMessage::Ping(ClockPing { client_send_us: 0, seq: 1 });
            rig.core.handle(now, Input::Datagram { client, message, received: now });
            rig.receivers.insert(client, (Receiver::new(), 0));
        }
        rig
    }

    /// Runs the core to the end of the next tick, keeping its outputs.
    fn tick(&mut self) {
        let end = WorldTime::from_micros(self.now.as_micros() + TICK_US);
        while let Some(t) = self.core.poll_timeout().filter(|t| *t <= end) {
            self.now = self.now.max(t);
            self.core.handle(self.now, Input::Timeout);
            while let Some(o) = self.core.poll_output() {
                self.outputs.push(o);
            }
        }
        self.now = end;
    }

    /// Every client decodes its snapshots and acks them with an input.
    fn ack(&mut self) {
        for o in std::mem::take(&mut self.outputs) {
            let Output::Datagram { client, bytes } = o else { continue };
            let Ok(ServerMessage::Snapshot(snap)) = codec::decode::<ServerMessage>(&bytes) else { continue };
            let Some((rx, seq)) = self.receivers.get_mut(&client) else { continue };
            let model = snap.model(SailParams::default());
            if rx.decode(snap.tick, snap.server_time_us, &snap.ships, &model).is_err() {
                continue;
            }
            *seq += 1;
            let message = ClientMessage::Input(Wire { seq: *seq, helm: 0.0, sail: 0.5, ack: rx.ack() });
            self.core.handle(self.now, Input::Datagram { client, message, received: self.now });
        }
    }
}

fn snapshots(c: &mut Criterion) {
    let mut g = c.benchmark_group("fleet_tick");
    g.sample_size(20);
    let mut rig = Rig::new();
    for _ in 0..20 {
        rig.tick();
        rig.ack();
    }
    g.bench_function("200_clients_acking", |b| {
        b.iter_custom(|iters| {
            let mut took = Duration::ZERO;
            for _ in 0..iters {
                rig.ack();
                let t0 = Instant::now();
                rig.tick();
                took += t0.elapsed();
            }
            took
        })
    });
    g.finish();
}

criterion_group!(benches, snapshots);
criterion_main!(benches);

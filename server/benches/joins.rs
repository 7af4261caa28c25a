//! What a flood of joins costs the tick (issue #14's ghost test, without the network): the
//! 400-ship fleet's tick through the sans-IO core, calm, and with 25 connections that say
//! Hello and 25 that vanish every tick (the ghost attack's rate: 2,000 cycles in 8 s). Each
//! join is a Welcome and a ship placed and posed (a ghost sends no datagram, so it gets no
//! snapshot); each drop a ship removed. Criterion's time is one tick (100 ms of world time). The same on the open ocean, the CI ghost test's world.

use std::net::{IpAddr, Ipv4Addr, SocketAddr};

use criterion::{criterion_group, criterion_main, Criterion};
use swell_server::core::{Admission, ClientId, Config, Input, Limits, Replication, Server};
use swell_server::sim::Simulation;
use swell_shared::net::protocol::{ClientHello, ClientMessage, PROTOCOL_VERSION};
use swell_shared::scene::{self, OnDisconnect};
use swell_shared::WorldTime;

const TICK_US: i64 = 100_000;

fn core(name: &str) -> (Server, WorldTime) {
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

/// Runs the core to the end of the next tick, dropping its outputs.
fn tick(core: &mut Server, now: &mut WorldTime) {
    let end = WorldTime::from_micros(now.as_micros() + TICK_US);
    while let Some(t) = core.poll_timeout().filter(|t| *t <= end) {
        *now = (*now).max(t);
        core.handle(*now, Input::Timeout);
        while core.poll_output().is_some() {}
    }
    *now = end;
}

fn joins(c: &mut Criterion) {
    // The fleet (400 ships on rayon's pool) and the open ocean (2 ships: the CI ghost test's
    // world, whose tick is mostly the sea).
    for (scene, group) in [("fleet", "fleet_tick"), ("open_ocean", "open_ocean_tick")] {
        let mut g = c.benchmark_group(group);
        g.sample_size(20);
        let (mut calm, mut now) = core(scene);
        for _ in 0..5 {
            tick(&mut calm, &mut now);
        }
        g.bench_function("calm", |b| b.iter(|| tick(&mut calm, &mut now)));

        let (mut flood, mut now) = core(scene);
        let (mut live, mut n): (Vec<ClientId>, u32) = (Vec::new(), 0);
        g.bench_function("25_joins_25_drops", |b| {
            b.iter(|| {
                for client in live.drain(..) {
                    flood.handle(now, Input::Disconnected { client });
                }
                for _ in 0..25 {
                    n += 1;
                    let remote = SocketAddr::new(IpAddr::V4(Ipv4Addr::from(0x0a00_0000 + n)), 40_000);
                    let Admission::Accept(client) = flood.admit(now, remote, true) else { panic!("refused") };
                    flood.handle(now, Input::Connected { client, remote, max_datagram: 1_200 });
                    let hello = ClientHello {
                        protocol_version: PROTOCOL_VERSION,
                        client_name: "ghost".into(),
                        resume_token: None,
                    };
                    flood.handle(now, Input::Request { client, message: ClientMessage::Hello(hello) });
                    live.push(client);
                }
                tick(&mut flood, &mut now);
            })
        });
        g.finish();
    }
}

criterion_group!(benches, joins);
criterion_main!(benches);

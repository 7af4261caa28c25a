//! What phase 5 costs with many players (issue #12's replication at scale, without the
//! network): the 400-ship fleet's tick through the sans-IO core with 200 clients joined, each
//! decoding its packed snapshots and acking them with an input every tick, as the client's
//! session does, so that deltas against acked baselines are what the tick encodes.
//! `fleet_tick/200_clients_acking` times the tick alone (100 ms of world time), with decoding
//! and acking between ticks, untimed; `fleet_tick/200_clients_decoding` times the other side,
//! the 200 clients' decodes of one tick's snapshots (what a swarm of 200 does each tick),
//! and `fleet_tick/200_clients_acks_taken` the core's taking of their 200 acks (the
//! server's work between ticks: each ack gives baselines for up to 33 ticks).

mod common;

use std::collections::HashMap;
use std::time::{Duration, Instant};

use criterion::{criterion_group, criterion_main, Criterion};
use swell_server::core::{ClientId, Input, Output, Server};
use swell_shared::buoyancy::SailParams;
use swell_shared::net::codec;
use swell_shared::net::packed::Receiver;
use swell_shared::net::protocol::{ClientMessage, Input as Wire, ServerMessage};
use swell_shared::WorldTime;

const CLIENTS: u32 = 200;

struct Rig {
    core: Server,
    now: WorldTime,
    receivers: HashMap<ClientId, (Receiver, u32)>,
    outputs: Vec<Output>,
}

impl Rig {
    fn new() -> Rig {
        let (mut core, now) = common::core("fleet");
        let receivers = (0..CLIENTS).map(|n| (common::join(&mut core, now, n, true), (Receiver::new(), 0))).collect();
        Rig { core, now, receivers, outputs: vec![] }
    }

    /// Runs the core to the end of the next tick, keeping its outputs.
    fn tick(&mut self) {
        let outputs = &mut self.outputs;
        common::tick(&mut self.core, &mut self.now, |o| outputs.push(o));
    }

    /// Every client decodes its snapshots and acks them with an input; the time of the
    /// decodes, and of the core's taking the acks.
    fn ack(&mut self) -> (Duration, Duration) {
        let (mut decoding, mut taking) = (Duration::ZERO, Duration::ZERO);
        for o in std::mem::take(&mut self.outputs) {
            let Output::Datagram { client, bytes } = o else { continue };
            let t0 = Instant::now();
            let Ok(ServerMessage::Snapshot(snap)) = codec::decode::<ServerMessage>(&bytes) else { continue };
            let Some((rx, seq)) = self.receivers.get_mut(&client) else { continue };
            let model = snap.model(SailParams::default());
            let decoded = rx.decode(snap.tick, snap.server_time_us, &snap.ships, &model);
            decoding += t0.elapsed();
            if decoded.is_err() {
                continue;
            }
            *seq += 1;
            let message = ClientMessage::Input(Wire { seq: *seq, helm: 0.0, sail: 0.5, ack: rx.ack() });
            let t0 = Instant::now();
            self.core.handle(self.now, Input::Datagram { client, message, received: self.now });
            taking += t0.elapsed();
        }
        (decoding, taking)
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
    g.bench_function("200_clients_decoding", |b| {
        b.iter_custom(|iters| {
            let mut took = Duration::ZERO;
            for _ in 0..iters {
                rig.tick();
                took += rig.ack().0;
            }
            took
        })
    });
    g.bench_function("200_clients_acks_taken", |b| {
        b.iter_custom(|iters| {
            let mut took = Duration::ZERO;
            for _ in 0..iters {
                rig.tick();
                took += rig.ack().1;
            }
            took
        })
    });
    g.finish();
}

criterion_group!(benches, snapshots);
criterion_main!(benches);

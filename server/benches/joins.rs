//! What a flood of joins costs the tick (issue #14's ghost test, without the network): the
//! 400-ship fleet's tick through the sans-IO core, calm, and with 25 connections that say
//! Hello and 25 that vanish every tick (the ghost attack's rate: 2,000 cycles in 8 s). Each
//! join is a Welcome and a ship placed and posed (a ghost sends no datagram, so it gets no
//! snapshot); each drop a ship removed. Criterion's time is one tick (100 ms of world time).
//! The same on the open ocean, the CI ghost test's world.

mod common;

use criterion::{criterion_group, criterion_main, Criterion};
use swell_server::core::{ClientId, Input};

use common::{core, join, tick};

fn joins(c: &mut Criterion) {
    // The fleet (400 ships on rayon's pool) and the open ocean (2 ships: the CI ghost test's
    // world, whose tick is mostly the sea).
    for (scene, group) in [("fleet", "fleet_tick"), ("open_ocean", "open_ocean_tick")] {
        let mut g = c.benchmark_group(group);
        g.sample_size(20);
        let (mut calm, mut now) = core(scene);
        for _ in 0..5 {
            tick(&mut calm, &mut now, drop);
        }
        g.bench_function("calm", |b| b.iter(|| tick(&mut calm, &mut now, drop)));

        let (mut flood, mut now) = core(scene);
        let (mut live, mut n): (Vec<ClientId>, u32) = (Vec::new(), 0);
        g.bench_function("25_joins_25_drops", |b| {
            b.iter(|| {
                for client in live.drain(..) {
                    flood.handle(now, Input::Disconnected { client });
                }
                for _ in 0..25 {
                    n += 1;
                    live.push(join(&mut flood, now, n, false));
                }
                tick(&mut flood, &mut now, drop);
            })
        });
        g.finish();
    }
}

criterion_group!(benches, joins);
criterion_main!(benches);

//! Per-ship cost of `target_pose` + one spring step for 4..64 samples on the storm sea.

use criterion::{black_box, criterion_group, criterion_main, BenchmarkId, Criterion};
use swell_shared::buoyancy::{target_pose, Pose, PoseSpring, SampleLayout, ShipClass, SpringParams};
use swell_shared::{scene, SeaState, WorldTime};

/// The storm scene's sea at t = 1000 s: heights come from the FFT sea through the robust
/// (Newton) inversion, as on the server.
fn sea() -> SeaState {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../scenes/storm.toml");
    let world = scene::load(path).expect("scene").world;
    SeaState::at(world, WorldTime::from_micros(1_000_000_000)).expect("valid")
}

fn class(along: usize, across: usize) -> ShipClass {
    ShipClass {
        name: "bench".into(),
        length_m: 40.0,
        beam_m: 10.0,
        draft_m: 3.0,
        mass_kg: 1_025_000.0,
        block_coefficient: 1.0,
        layout: SampleLayout::Grid { along, across },
    }
}

fn bench(c: &mut Criterion) {
    let sea = sea();
    let params = SpringParams::default();
    let mut group = c.benchmark_group("target_pose+spring");
    for (along, across) in [(2, 2), (4, 2), (4, 4), (8, 4), (8, 8)] {
        let class = class(along, across);
        let start = Pose::level([0.0, 0.0, -class.equilibrium_draft()], 0.4);
        let mut spring = PoseSpring::at_rest(&start);
        let mut x = 0.0;
        group.bench_with_input(BenchmarkId::from_parameter(along * across), &class, |b, class| {
            b.iter(|| {
                x += 0.37; // move a little each tick so the samples change
                let prev = spring.pose();
                let target = target_pose(class, black_box(x), 5.0, 0.4, &sea, Some(&prev));
                spring.step(&target.pose, &params, black_box(1.0 / 30.0))
            })
        });
    }
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);

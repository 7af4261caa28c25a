//! Per-ship cost of the pose and spring for 4..64 samples on the storm sea: one ship at a
//! time (`target_pose` + one spring step, each sample its own height query), and a fleet
//! tick as the server runs it (every sample of 256 ships in one batch of height queries,
//! then each ship's plane fit and spring; criterion's time is for the 256 ships).

use criterion::{black_box, criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use swell_shared::buoyancy::{target_pose, Pose, PoseSpring, SampleLayout, Ship, ShipClass, SpringParams};
use swell_shared::{scene, SeaState, WorldTime};

/// The storm scene's sea at t = 1000 s: heights come from the FFT sea through the robust
/// (Newton) inversion, as on the server. `server`: the bands and fields the server's plan
/// computes; else every band and field at the scene's sizes.
fn sea(server: bool) -> SeaState {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../scenes/storm.toml");
    let scene = scene::load(path).expect("scene");
    let t = WorldTime::from_micros(1_000_000_000);
    if !server {
        return SeaState::at(scene.world, t).expect("valid");
    }
    let plan = swell_shared::planner::plan_scene(&scene, &Default::default()).expect("plan");
    let mut sea = plan.server.sea(scene.world).expect("valid");
    sea.update(t);
    sea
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

const LAYOUTS: [(usize, usize); 5] = [(2, 2), (4, 2), (4, 4), (8, 4), (8, 8)];

fn single(c: &mut Criterion) {
    let sea = sea(false);
    let params = SpringParams::default();
    let mut group = c.benchmark_group("target_pose+spring");
    for (along, across) in LAYOUTS {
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

/// Ships of a fleet tick.
const FLEET: usize = 256;

fn fleet(c: &mut Criterion) {
    for server in [true, false] {
        let sea = sea(server);
        let mut group = c.benchmark_group(if server { "fleet_tick_256/server_sea" } else { "fleet_tick_256/full_sea" });
        group.throughput(Throughput::Elements(FLEET as u64));
        for (along, across) in LAYOUTS {
            let class = class(along, across);
            let n = class.sample_count();
            let mut ships: Vec<Ship> = (0..FLEET)
                .map(|i| Ship::new(class.clone(), (i % 16) as f64 * 60.0, (i / 16) as f64 * 50.0, 0.4).expect("valid"))
                .collect();
            let (mut xs, mut ys, mut hs) = (vec![0.0; FLEET * n], vec![0.0; FLEET * n], vec![0.0; FLEET * n]);
            let mut t = 0.0;
            group.bench_function(BenchmarkId::from_parameter(n), |b| {
                b.iter(|| {
                    t += 0.1;
                    for (i, s) in ships.iter_mut().enumerate() {
                        s.sail.x += 0.37; // move a little each tick so the samples change
                        s.sample_positions(&mut xs[i * n..(i + 1) * n], &mut ys[i * n..(i + 1) * n]);
                    }
                    sea.water_heights(&xs, &ys, &mut hs);
                    for (i, s) in ships.iter_mut().enumerate() {
                        let r = i * n..(i + 1) * n;
                        s.settle(&xs[r.clone()], &ys[r.clone()], &hs[r], black_box(0.1), t);
                    }
                })
            });
        }
        group.finish();
    }
}

criterion_group!(benches, single, fleet);
criterion_main!(benches);

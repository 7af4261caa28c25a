//! The server poses its ships across rayon's threads: the world after any number of ticks is
//! bitwise the same for every thread count.

use swell_server::sim::Simulation;
use swell_shared::buoyancy::ShipInput;
use swell_shared::scene;
use swell_shared::WorldTime;

/// Ships added to the scene's in the thread-count test.
const SHIPS: usize = 160;

/// Every bit of the tick's snapshot and of each ship's sea height.
fn bits(sim: &Simulation) -> Vec<u64> {
    let snap = sim.snapshot();
    let mut out = vec![snap.tick, snap.server_time_us as u64];
    for s in &snap.ships {
        out.push(u64::from(s.id));
        out.extend(s.position.iter().map(|v| v.to_bits()));
        out.extend(s.velocity.iter().map(|v| u64::from(v.to_bits())));
        out.extend([s.heading, s.pitch, s.roll].iter().map(|v| u64::from(v.to_bits())));
        out.push(s.sea_height_m.to_bits());
    }
    out
}

/// The storm scene with 160 more ships of its classes on a grid, each with its own orders,
/// ticked 12 times at 10 Hz on a pool of `threads` threads: enough points that every tick
/// goes to the pool.
fn run(threads: usize) -> (Vec<u64>, u64) {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../scenes/storm.toml");
    let scene = scene::load(path).expect("scene");
    let mut sim = Simulation::new(&scene, WorldTime::from_micros(1_000_000_000)).expect("sim");
    let classes = sim.classes().to_vec();
    for i in 0..SHIPS {
        let class = classes[i % classes.len()].clone();
        let (x, y) = ((i % 16) as f64 * 90.0 - 700.0, (i / 16) as f64 * 70.0 - 350.0);
        let id = sim.spawn(class, x, y, i as f64 * 0.7).expect("spawn");
        sim.set_input(id, ShipInput { helm: (i as f64 * 0.37).sin(), sail: (i % 5) as f64 * 0.25 });
    }
    let points: usize = sim.ships().iter().map(|s| s.ship.class.sample_count() + 1).sum();
    assert!(points >= swell_server::sim::BATCH_CHUNK, "{points} points: the tick would not use the pool");
    let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().expect("pool");
    pool.install(|| {
        for _ in 0..12 {
            sim.tick(0.1);
        }
    });
    (bits(&sim), sim.counters().buoyancy_fits)
}

#[test]
fn ships_posed_on_any_number_of_threads_are_bitwise_identical() {
    let (one, fits) = run(1);
    assert_eq!(fits, 12 * (SHIPS as u64 + 2), "every ship fitted once per tick");
    for threads in [2, 3, 7] {
        let (many, fits_many) = run(threads);
        assert_eq!(fits_many, fits, "{threads} threads: fit count");
        assert_eq!(many.len(), one.len());
        let first = one.iter().zip(&many).position(|(a, b)| a != b);
        assert!(first.is_none(), "{threads} threads: bits differ from one thread's at word {first:?}");
    }
}

/// The batched tick (every ship's samples in one batch of height queries) poses every ship
/// bit for bit as `Ship::step` does for one ship at a time on the same sea: the batch is an
/// order of work, not another model.
#[test]
fn the_batched_tick_is_ship_step_bit_for_bit() {
    // 12 ships tick on the calling thread, 120 on the pool.
    for ships in [12, 120] {
        batched_tick_matches_ship_step(ships);
    }
}

fn batched_tick_matches_ship_step(count: usize) {
    use swell_shared::buoyancy::Wind;
    use swell_shared::surface::WaterSurface;
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../scenes/harbor_battle.toml");
    let scene = scene::load(path).expect("scene");
    let mut sim = Simulation::new(&scene, WorldTime::from_micros(2_000_000_000)).expect("sim");
    let classes = sim.classes().to_vec();
    for i in 0..count {
        let (x, y) = ((i % 12) as f64 * 45.0 - 250.0, (i / 12) as f64 * 60.0 + 30.0);
        let id = sim.spawn(classes[i % classes.len()].clone(), x, y, i as f64).expect("spawn");
        sim.set_input(id, ShipInput { helm: 0.3, sail: 1.0 });
    }
    let mut ships: Vec<_> = sim.ships().iter().map(|s| (s.ship.clone(), s.input)).collect();
    let mut sea = sim.plan().sea(scene.world.clone()).expect("sea");
    let w = &scene.world.spectra[0];
    let wind = Wind { speed: w.wind_speed_mps, dir: w.wind_dir_rad };
    for _ in 0..8 {
        let before = sim.time().as_micros();
        sim.tick(0.1);
        let t = sim.time();
        sea.update(t);
        for ((ship, input), got) in ships.iter_mut().zip(sim.ships()) {
            ship.step((t.as_micros() - before) as f64 * 1e-6, *input, wind, &sea, t.as_secs_f64());
            assert_eq!(&got.ship, ship, "ship {}", got.id);
            assert_eq!(got.sea_height_m.to_bits(), sea.water_height(ship.sail.x, ship.sail.y).to_bits());
        }
    }
    let points: usize = ships.iter().map(|(s, _)| s.class.sample_count() + 1).sum();
    assert_eq!(points >= swell_server::sim::BATCH_CHUNK, count > 100, "{count} ships: {points} points");
    assert!(ships.iter().any(|(s, _)| s.pose.pitch != 0.0 && s.sail.speed > 0.0), "nothing moved");
}

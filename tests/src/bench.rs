//! `swell-report bench --json`: the server's throughput figures, measured in one run.
//!
//! - `cascade_overhead_ratio_128`, `cascade_overhead_ratio_256`: a cascade step of the open
//!   ocean's four bands at `N = 128` and `N = 256`, every field (a client's set, four packed
//!   transforms a band), against the bare RustFFT transforms of the same count and size (each
//!   `N` row transforms twice, in place on dense buffers); `..._displacement` the same for
//!   the server's set (two a band). Step and bare rounds alternate, and each ratio is the
//!   ratio of the medians, so a burst of load on a shared machine moves both sides alike.
//! - `ship_pose_us`: the pose and spring of one ship at 4, 16 and 64 hull samples on one
//!   thread, as the server runs them (every sample of a fleet of 256 ships in one batch of
//!   height queries, then each ship's plane fit and spring), per ship, on the storm sea of
//!   the server's plan for the storm's own ships (`pose_sea`: four bands, its 18 m sloop keeps
//!   the finest); `ship_pose_us_one_at_a_time` the same with each sample its own query
//!   (`target_pose` then the spring step, the path before batching).
//! - `tick_ms_10k_ships`: the median server tick (`Simulation::advance_to` at 10 Hz: the sea
//!   step, sailing, the batched queries, plane fits and springs) of 10,000 ships of 16
//!   samples on the storm, on one thread and on every thread; `tick_ms_10k_ships_max` the
//!   slowest tick measured (a 10 Hz server skips a tick past 100 ms). `sea` is the plan of
//!   that fleet (its 40 m hulls let the planner drop the storm's finest band).
//! - `ships_per_tick_50ms_one_core`: from the one-thread ticks, the ships one core poses in a
//!   50 ms tick: `(50 ms - sea step) / (per-ship cost in the tick)`.
//!
//! The figures are timings on whatever machine runs the command: quote them with it.

use std::time::Instant;

use anyhow::Context;
use rustfft::num_complex::Complex32;
use rustfft::FftPlanner;
use serde_json::{json, Value};
use swell_server::sim::Simulation;
use swell_shared::buoyancy::{target_pose, PoseSpring, SampleLayout, Ship, ShipClass, ShipInput, SpringParams};
use swell_shared::cascade::FieldSet;
use swell_shared::scene::{self, Scene};
use swell_shared::sea::bands::BandSizes;
use swell_shared::sea::BandChoice;
use swell_shared::{SeaState, WorldTime};

/// Options of a bench run.
#[derive(Debug, Clone)]
pub struct Options {
    /// Folder of the shipped scenes.
    pub scenes: std::path::PathBuf,
    /// Seconds to spend on the whole run, shared between the figures (each still takes at
    /// least a few rounds).
    pub budget_s: f64,
    /// Ships of the tick figures.
    pub ships: usize,
}

/// The median of `v` (sorted in place).
fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

/// Runs `f` in rounds until `budget_s` is spent (at least `min_rounds`), returning the
/// seconds of each round.
fn rounds(budget_s: f64, min_rounds: usize, mut f: impl FnMut()) -> Vec<f64> {
    let start = Instant::now();
    let mut times = Vec::new();
    while times.len() < min_rounds || start.elapsed().as_secs_f64() < budget_s {
        let t = Instant::now();
        f();
        times.push(t.elapsed().as_secs_f64());
        if times.len() >= 10_000 {
            break;
        }
    }
    times
}

/// Step / bare of a cascade of the open ocean at `n` for `set`, with the two medians (ms).
fn cascade_ratio(scenes: &std::path::Path, n: usize, set: FieldSet, budget_s: f64) -> anyhow::Result<Value> {
    let mut world = scene::load(scenes.join("open_ocean.toml"))?.world;
    world.bands.n = BandSizes::All(n);
    let choices: Vec<BandChoice> = world.layout()?.iter().map(|s| BandChoice { index: s.index, n: s.n }).collect();
    let mut sea = SeaState::with_fields(world, &choices, set)?;
    let transforms = set.transforms() * choices.len();
    let fft = FftPlanner::<f32>::new().plan_fft_inverse(n);
    let mut bufs = vec![vec![Complex32::new(0.5, 0.25); n * n]; transforms];
    let mut scratch = vec![Complex32::new(0.0, 0.0); fft.get_inplace_scratch_len()];
    let mut t_us = 0i64;
    let (mut step, mut bare) = (Vec::new(), Vec::new());
    let start = Instant::now();
    // Alternate one step and one bare round, so that both see the same load.
    while step.len() < 5 || start.elapsed().as_secs_f64() < budget_s {
        t_us += 100_000; // a new time each round, so every step does the work
        let t = Instant::now();
        sea.update(WorldTime::from_micros(t_us));
        step.push(t.elapsed().as_secs_f64());
        let t = Instant::now();
        for buf in bufs.iter_mut() {
            fft.process_with_scratch(buf, &mut scratch);
            fft.process_with_scratch(buf, &mut scratch);
        }
        std::hint::black_box(&bufs);
        bare.push(t.elapsed().as_secs_f64());
    }
    let (s, b) = (median(&mut step), median(&mut bare));
    Ok(json!({ "ratio": s / b, "step_ms": s * 1e3, "bare_ms": b * 1e3, "bands": choices.len(), "n": n,
               "transforms": transforms, "rounds": step.len() }))
}

/// A hull of `samples` (4, 16 or 64) samples: 40 m by 10 m.
fn bench_class(samples: usize) -> ShipClass {
    let (along, across) = match samples {
        4 => (2, 2),
        16 => (4, 4),
        _ => (8, 8),
    };
    ShipClass {
        name: format!("bench{samples}"),
        length_m: 40.0,
        beam_m: 10.0,
        draft_m: 3.0,
        mass_kg: 1_025_000.0,
        block_coefficient: 1.0,
        layout: SampleLayout::Grid { along, across },
    }
}

/// The storm's sea of the server's plan at t = 1000 s.
fn storm_server_sea(storm: &Scene) -> anyhow::Result<SeaState> {
    let plan = swell_shared::planner::plan_scene(storm, &Default::default())?;
    let mut sea = plan.server.sea(storm.world.clone())?;
    sea.update(WorldTime::from_micros(1_000_000_000));
    Ok(sea)
}

/// Microseconds per ship of the batched pose and spring, and of the one-at-a-time path.
fn ship_pose(sea: &SeaState, samples: usize, budget_s: f64) -> anyhow::Result<(f64, f64)> {
    const FLEET: usize = 256;
    let class = bench_class(samples);
    let mut ships: Vec<Ship> = (0..FLEET)
        .map(|i| Ship::new(class.clone(), (i % 16) as f64 * 60.0, (i / 16) as f64 * 50.0, 0.4))
        .collect::<Result<_, _>>()?;
    let n = class.sample_count();
    let (mut xs, mut ys, mut hs) = (vec![0.0; FLEET * n], vec![0.0; FLEET * n], vec![0.0; FLEET * n]);
    let mut t = 0.0;
    let mut batched = rounds(budget_s / 2.0, 5, || {
        t += 0.1;
        for (i, s) in ships.iter_mut().enumerate() {
            s.sail.x += 0.37; // move a little each tick so the samples change
            s.sample_positions(&mut xs[i * n..(i + 1) * n], &mut ys[i * n..(i + 1) * n]);
        }
        sea.water_heights(&xs, &ys, &mut hs);
        for (i, s) in ships.iter_mut().enumerate() {
            let r = i * n..(i + 1) * n;
            s.settle(&xs[r.clone()], &ys[r.clone()], &hs[r], 0.1, t);
        }
    });
    let params = SpringParams::default();
    let mut springs: Vec<PoseSpring> = ships.iter().map(|s| PoseSpring::at_rest(&s.pose)).collect();
    let mut single = rounds(budget_s / 2.0, 5, || {
        for (s, spring) in ships.iter_mut().zip(springs.iter_mut()) {
            s.sail.x += 0.37;
            let prev = spring.pose();
            let target = target_pose(&class, s.sail.x, s.sail.y, 0.4, sea, Some(&prev));
            std::hint::black_box(spring.step(&target.pose, &params, 0.1));
        }
    });
    let per_ship = |v: &mut [f64]| median(v) * 1e6 / FLEET as f64;
    Ok((per_ship(&mut batched), per_ship(&mut single)))
}

/// The storm with `ships` ships of 16 samples on a grid 60 m by 50 m apart, sailing.
fn fleet(storm: &Scene, ships: usize) -> anyhow::Result<Simulation> {
    let class = bench_class(16);
    let mut scene = storm.clone();
    scene.ship_classes = vec![class.clone()];
    scene.ships.clear();
    let mut sim = Simulation::without_ships(&scene, WorldTime::from_micros(1_000_000_000))?;
    let side = (ships as f64).sqrt().ceil() as usize;
    for i in 0..ships {
        let (x, y) = ((i % side) as f64 * 60.0, (i / side) as f64 * 50.0);
        let id = sim.spawn(class.clone(), x, y, i as f64 * 0.7)?;
        sim.set_input(id, ShipInput { helm: (i as f64 * 0.37).sin() * 0.3, sail: 1.0 });
    }
    Ok(sim)
}

/// Median and slowest tick (ms) of `sim` at 10 Hz on a pool of `threads` threads, and the
/// median sea step alone (ms).
fn ticks(sim: &mut Simulation, threads: usize, budget_s: f64) -> anyhow::Result<(f64, f64)> {
    let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().context("thread pool")?;
    let mut times = pool.install(|| {
        sim.tick(0.1); // warm: the batch's buffers reach their size
        rounds(budget_s, 3, || sim.tick(0.1))
    });
    let max = times.iter().cloned().fold(0.0, f64::max);
    Ok((median(&mut times) * 1e3, max * 1e3))
}

/// The median sea step (ms) of `sim`'s plan on the storm.
fn sea_step_ms(storm: &Scene, sim: &Simulation, budget_s: f64) -> anyhow::Result<f64> {
    let mut sea = sim.plan().sea(storm.world.clone())?;
    let mut t_us = 0;
    let mut v = rounds(budget_s, 5, || {
        t_us += 100_000;
        sea.update(WorldTime::from_micros(t_us));
    });
    Ok(median(&mut v) * 1e3)
}

/// Runs every figure; one JSON object.
pub fn run(opts: &Options) -> anyhow::Result<Value> {
    anyhow::ensure!(
        opts.budget_s.is_finite() && opts.budget_s > 0.0,
        "--budget-s {}: must be a positive number of seconds",
        opts.budget_s
    );
    anyhow::ensure!((1..=1_000_000).contains(&opts.ships), "--ships {}: must be from 1 to 1000000", opts.ships);
    let wall = Instant::now();
    let b = opts.budget_s;
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let threads = rayon::current_num_threads();
    let mut cascade = serde_json::Map::new();
    for n in [128, 256] {
        for (set, name) in [(FieldSet::All, ""), (FieldSet::Displacement, "_displacement")] {
            cascade.insert(format!("{n}{name}"), cascade_ratio(&opts.scenes, n, set, 0.1 * b)?);
        }
    }
    let ratio = |k: &str| cascade[k]["ratio"].clone();
    let storm = scene::load(opts.scenes.join("storm.toml"))?;
    let sea = storm_server_sea(&storm)?;
    let (mut pose, mut pose_single) = (serde_json::Map::new(), serde_json::Map::new());
    for samples in [4, 16, 64] {
        let (batched, single) = ship_pose(&sea, samples, 0.05 * b)?;
        pose.insert(samples.to_string(), json!(batched));
        pose_single.insert(samples.to_string(), json!(single));
    }
    let mut sim = fleet(&storm, opts.ships)?;
    let sea_ms = sea_step_ms(&storm, &sim, 0.05 * b)?;
    let (one, one_max) = ticks(&mut sim, 1, 0.2 * b)?;
    let (all, all_max) = ticks(&mut sim, threads, 0.2 * b)?;
    let per_ship_ms = (one - sea_ms).max(1e-9) / opts.ships as f64;
    let ships_50ms = ((50.0 - sea_ms).max(0.0) / per_ship_ms).floor();
    let key =
        if opts.ships == 10_000 { "tick_ms_10k_ships".to_string() } else { format!("tick_ms_{}_ships", opts.ships) };
    let mut out = json!({
        "cores": cores,
        "threads": threads,
        "cascade_overhead_ratio_128": ratio("128"),
        "cascade_overhead_ratio_256": ratio("256"),
        "cascade_overhead_ratio_128_displacement": ratio("128_displacement"),
        "cascade_overhead_ratio_256_displacement": ratio("256_displacement"),
        "cascade": cascade,
        "ship_pose_us": pose,
        "pose_sea": { "scene": storm.name, "bands": sea.band_choices().iter().map(|c| json!({ "index": c.index, "n": c.n }))
                          .collect::<Vec<_>>(), "fields": sea.field_set() },
        "ship_pose_us_one_at_a_time": pose_single,
        "ships_per_tick_50ms_one_core": ships_50ms,
        "sea": { "scene": storm.name, "bands": sim.sea_bands().iter().map(|c| json!({ "index": c.index, "n": c.n }))
                     .collect::<Vec<_>>(), "fields": sim.plan().fields, "step_ms": sea_ms },
        "ships": opts.ships,
        "samples_per_ship": 16,
        "ticks": sim.tick_number(),
    });
    out[&key] = json!({ "one_thread": one, "all_threads": all });
    out[format!("{key}_max")] = json!({ "one_thread": one_max, "all_threads": all_max });
    out["wall_s"] = json!(wall.elapsed().as_secs_f64());
    Ok(out)
}

//! `swell-server`: the Swell dedicated server.
//!
//! - `swell-server [--scene SCENE] [--tick-hz HZ] [--duration S] [--json]` runs the world of
//!   a scene: the sea and the ships it owns, posed by plane-fit buoyancy, at a low tick rate.
//! - `swell-server plan SCENE [--json]` prints the resolved sea of a scene.

mod sim;

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::{Duration, Instant};

use anyhow::Context;
use clap::{Parser, Subcommand};
use swell_shared::scene::{self, Scene};
use swell_shared::WorldTime;

/// The default scene, compiled in so the server runs from anywhere.
const DEFAULT_SCENE: &str = include_str!("../../scenes/open_ocean.toml");

#[derive(Parser, Debug)]
#[command(name = "swell-server", version, about = "Swell dedicated server")]
struct Cli {
    #[command(subcommand)]
    command: Option<Command>,
    #[command(flatten)]
    run: RunArgs,
}

#[derive(clap::Args, Debug)]
struct RunArgs {
    /// Scene file (default: the built-in open ocean).
    #[arg(long)]
    scene: Option<PathBuf>,
    /// Tick rate, Hz.
    #[arg(long, default_value_t = 10.0)]
    tick_hz: f64,
    /// Stop after this many seconds of wall time (default: run until killed).
    #[arg(long)]
    duration: Option<f64>,
    /// World time at start, s since the epoch (default: 0).
    #[arg(long, default_value_t = 0.0)]
    start_time: f64,
    /// Print one JSON object per second on stdout instead of a log line on stderr.
    #[arg(long)]
    json: bool,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Print the resolved sea of a scene.
    Plan {
        /// Scene file.
        scene: PathBuf,
        /// One JSON object instead of a table.
        #[arg(long)]
        json: bool,
    },
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Some(Command::Plan { scene, json }) => plan(&scene, json),
        None => run(&cli.run),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("swell-server: {e:#}");
            ExitCode::from(2)
        }
    }
}

fn load_scene(path: Option<&PathBuf>) -> anyhow::Result<Scene> {
    match path {
        Some(p) => Ok(scene::load(p)?),
        None => Ok(scene::parse(DEFAULT_SCENE, "built-in open_ocean.toml")?),
    }
}

fn plan(path: &PathBuf, json: bool) -> anyhow::Result<()> {
    let scene = load_scene(Some(path))?;
    let plan = swell_shared::plan::scene_plan(&scene)?;
    if json {
        println!("{}", serde_json::to_string(&plan)?);
    } else {
        print!("{}", plan.to_table());
    }
    Ok(())
}

fn run(args: &RunArgs) -> anyhow::Result<()> {
    if !(args.tick_hz.is_finite() && args.tick_hz > 0.0 && args.tick_hz <= 1000.0) {
        anyhow::bail!("--tick-hz {}: must be a rate in (0, 1000] Hz", args.tick_hz);
    }
    let scene = load_scene(args.scene.as_ref())?;
    let start = WorldTime::from_secs_f64(args.start_time).context("--start-time must be finite")?;
    let mut sim = sim::Simulation::new(&scene, start)?;
    let dt = 1.0 / args.tick_hz;
    let period = Duration::from_secs_f64(dt);
    eprintln!("swell-server: scene {:?}, {} ships, tick {} Hz", scene.name, sim.ships().len(), args.tick_hz);
    let began = Instant::now();
    let mut next = began;
    let mut window = TickStats::default();
    let mut last_report = began;
    loop {
        if args.duration.is_some_and(|d| began.elapsed().as_secs_f64() >= d) {
            break;
        }
        let t0 = Instant::now();
        // Jitter: how late this tick started against its schedule.
        window.late_ms = window.late_ms.max(t0.saturating_duration_since(next).as_secs_f64() * 1e3);
        sim.tick(dt);
        let busy = t0.elapsed().as_secs_f64() * 1e3;
        window.add(busy);
        if last_report.elapsed() >= Duration::from_secs(1) {
            report(&sim, &window, args.json);
            window = TickStats::default();
            last_report = Instant::now();
        }
        next += period;
        let now = Instant::now();
        if next > now {
            std::thread::sleep(next - now);
        } else {
            next = now; // overloaded: do not try to catch up in a burst
        }
    }
    report(&sim, &window, args.json);
    Ok(())
}

/// Tick durations over one reporting window.
#[derive(Debug, Default)]
struct TickStats {
    count: u32,
    sum_ms: f64,
    max_ms: f64,
    late_ms: f64,
}

impl TickStats {
    fn add(&mut self, ms: f64) {
        self.count += 1;
        self.sum_ms += ms;
        self.max_ms = self.max_ms.max(ms);
    }
}

fn report(sim: &sim::Simulation, w: &TickStats, json: bool) {
    let mean = if w.count > 0 { w.sum_ms / w.count as f64 } else { 0.0 };
    if json {
        let ships: Vec<_> = sim
            .ships()
            .iter()
            .map(|s| {
                let p = &s.ship.pose;
                serde_json::json!({
                    "id": s.id,
                    "position_m": p.position,
                    "heading_rad": p.heading,
                    "pitch_rad": p.pitch,
                    "roll_rad": p.roll,
                    "speed_mps": s.ship.sail.speed,
                })
            })
            .collect();
        let line = serde_json::json!({
            "tick": sim.tick_number(),
            "world_time_us": sim.time().as_micros(),
            "tick_mean_ms": mean,
            "tick_max_ms": w.max_ms,
            "tick_late_ms": w.late_ms,
            "counters": sim.counters(),
            "ships": ships,
        });
        println!("{line}");
    } else {
        eprintln!(
            "tick {} t {:.1} s: {} ticks, mean {:.2} ms, max {:.2} ms, late {:.2} ms, {} ships",
            sim.tick_number(),
            sim.time().as_secs_f64(),
            w.count,
            mean,
            w.max_ms,
            w.late_ms,
            sim.ships().len()
        );
    }
}

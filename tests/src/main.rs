//! `swell-report`: figures of Swell's numerical methods, each measured against its oracle.
//!
//! - `swell-report [--quick] --out DIR [--scenes DIR] [--client PATH]`: the work-precision
//!   report: every study (see the library's docs) and the extreme-case suite, written to
//!   `DIR/report.md`, `DIR/report.json` and one PNG per plot. `--quick` runs small sizes
//!   (under a minute in a release build on two cores); without it, the full run the docs
//!   quote.
//! - `swell-report buoyancy [--scene SCENE] [--placements N] [--json]`: plane-fit pose error
//!   against a 1024-sample fit on the direct-sum sea, microseconds per ship, for 4 to 64
//!   samples; and the angular jerk the spring removes at 10 Hz.
//! - `swell-report ewave --scenario kelvin|explosion --out DIR [--n N]`: runs an eWave scenario
//!   on the CPU reference, writes `DIR/height.npy` (float32) and `DIR/meta.json`, and prints
//!   its measured figures as JSON.
//! - `swell-report attack --kind KIND --connect ADDR --cert FILE`: one attack on a running
//!   server (stream sink, ghosts, non-reader, connection flood, request flood, resume race),
//!   its figures as JSON.
//! - `swell-report ghosts [--scene scenes/fleet.toml] [--runs 8]`: the ghost attack measured,
//!   each run on a fresh server: the tick mean calm and during 2,000 cycles of connect, Hello
//!   and vanish, their ratio, the world's ships afterwards against the scene's, and the next
//!   client's wait for its Welcome, as JSON.
//! - `swell-report bench [--json] [--budget-s S] [--ships N]`: the server's throughput in one
//!   run: cascade step against bare RustFFT at 128 and 256, pose and spring per ship at 4, 16
//!   and 64 samples, the tick of 10,000 ships on one thread and on all, and the ships one
//!   core poses in 50 ms (see the library's `bench` module).
//! - `swell-report replication [--scene scenes/fleet.toml] [--ships 1000] [--clients 100]`:
//!   the packed, delta-coded ship states for every ship in one view at every tick through
//!   loss (bytes per ship update), and the interest choice for many clients (ships in view,
//!   microseconds per client per tick, staleness against its bound), as JSON.
//! - `swell-report scale [--ships 1000] [--clients 500] [--duration-s 20]`: a release
//!   `swell-server` on a generated fleet and one `swell-client swarm` against it: the tick
//!   with and without the clients, the cost per connection per tick and the swarm's summary,
//!   as JSON. `swell-report fleet-scene --ships N --out FILE` writes such a scene.
//! - `swell-report soak --minutes M`: players join, sail, fire and leave at random against a
//!   real server; RSS over time, tick lateness and whether ships are conserved, as JSON.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context;
use clap::{Parser, Subcommand};
use swell_shared::scene;
use swell_tests::study::Size;
use swell_tests::{attack, bench, buoyancy_study, ewave_report, ghosts, gpu_study, replication, report, scale, soak};

#[derive(Parser, Debug)]
#[command(name = "swell-report", version, about = "Error against run time for Swell's numerical methods")]
#[command(args_conflicts_with_subcommands = true)]
struct Cli {
    #[command(subcommand)]
    command: Option<Command>,
    #[command(flatten)]
    report: ReportArgs,
}

/// The report's flags (the form without a subcommand, or `swell-report report ...`).
#[derive(clap::Args, Debug, Clone)]
struct ReportArgs {
    /// Small sizes: every study in under a minute (release build, two cores).
    #[arg(long)]
    quick: bool,
    /// Output folder for report.md, report.json and the PNGs.
    #[arg(long)]
    out: Option<PathBuf>,
    /// Folder of the shipped scenes.
    #[arg(long, default_value = "scenes")]
    scenes: PathBuf,
    /// The swell-client binary for the GPU study (default: the one beside this binary).
    #[arg(long)]
    client: Option<PathBuf>,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// The work-precision report (the same as giving its flags with no subcommand).
    Report(ReportArgs),
    /// Plane-fit buoyancy: pose error and cost against sample count; spring jerk reduction.
    Buoyancy {
        /// Scene (default: scenes/storm.toml).
        #[arg(long, default_value = "scenes/storm.toml")]
        scene: PathBuf,
        /// Ship class of the scene to measure (default: its first).
        #[arg(long)]
        class: Option<String>,
        /// Placements (time, position, heading) to average the pose error over.
        #[arg(long, default_value_t = 6)]
        placements: usize,
        /// Tick rate of the jerk figure, Hz.
        #[arg(long, default_value_t = 10.0)]
        tick_hz: f64,
        /// Seconds sailed for the jerk figure.
        #[arg(long, default_value_t = 120.0)]
        seconds: f64,
        /// One JSON object instead of tables.
        #[arg(long)]
        json: bool,
    },
    /// eWave on the CPU reference: a Kelvin wake or an explosion ring, exported.
    Ewave {
        /// `kelvin` or `explosion`.
        #[arg(long)]
        scenario: String,
        /// Output folder.
        #[arg(long)]
        out: PathBuf,
        /// Grid size (power of two; Kelvin needs 512 or more).
        #[arg(long, default_value_t = 512)]
        n: usize,
    },
    /// One attack on a running server, as an independent QUIC client; its figures as JSON.
    Attack(attack::AttackArgs),
    /// Players join, sail, fire and leave at random against a real server for `--minutes`.
    Soak(soak::SoakArgs),
    /// The ghost attack measured: the tick calm and during it, ships conserved, over `--runs`.
    Ghosts(ghosts::GhostsArgs),
    /// The server's throughput: cascade overhead, pose per ship, ticks of 10,000 ships.
    Bench {
        /// One JSON object instead of a table.
        #[arg(long)]
        json: bool,
        /// Seconds to spend in all (shared between the figures).
        #[arg(long, default_value_t = 30.0)]
        budget_s: f64,
        /// Ships of the tick figures.
        #[arg(long, default_value_t = 10_000)]
        ships: usize,
        /// Folder of the shipped scenes.
        #[arg(long, default_value = "scenes")]
        scenes: PathBuf,
    },
    /// Replication at scale: bytes per ship update and the interest choice's cost, as JSON.
    Replication(replication::ReplicationArgs),
    /// A swarm of clients against a real server on a generated fleet: tick, cost per
    /// connection, staleness, as JSON.
    Scale(scale::ScaleArgs),
    /// Writes a scene of `--ships` ships on a jittered lattice (the base scene's sea).
    FleetScene(scale::FleetSceneArgs),
}

fn main() -> ExitCode {
    match run(Cli::parse()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("swell-report: {e:#}");
            ExitCode::from(2)
        }
    }
}

fn run_report(args: ReportArgs) -> anyhow::Result<()> {
    let out = args.out.context("--out DIR is required (where report.md, report.json and the PNGs go)")?;
    let scenes = if args.scenes.is_dir() {
        args.scenes
    } else {
        // Run from elsewhere than the checkout's root: the scenes beside this crate.
        let here = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../scenes");
        anyhow::ensure!(here.is_dir(), "--scenes {}: not a folder", args.scenes.display());
        here
    };
    let client = args.client.or_else(gpu_study::default_client);
    let command = format!("swell-report{} --out {}", if args.quick { " --quick" } else { "" }, out.display());
    let opts = report::Options {
        size: if args.quick { Size::Quick } else { Size::Full },
        out: out.clone(),
        scenes,
        client,
        command,
    };
    let r = report::run(&opts)?;
    report::write(&r, &out)?;
    let passed = r.extremes.iter().filter(|c| c.passed()).count();
    eprintln!(
        "swell-report: wrote {}/report.md, report.json and the plots in {:.1} s; extreme cases {passed}/{} as expected",
        out.display(),
        r.wall_s,
        r.extremes.len()
    );
    anyhow::ensure!(passed == r.extremes.len(), "some extreme cases did not give the expected outcome (see report.md)");
    Ok(())
}

fn run(cli: Cli) -> anyhow::Result<()> {
    let Some(command) = cli.command else {
        return run_report(cli.report);
    };
    match command {
        Command::Report(args) => run_report(args)?,
        Command::Buoyancy { scene, class, placements, tick_hz, seconds, json } => {
            let scene = scene::load(&scene)?;
            let classes: Vec<_> = match &class {
                Some(name) => {
                    vec![scene
                        .ship_classes
                        .iter()
                        .find(|c| &c.name == name)
                        .with_context(|| format!("--class {name}: not in the scene"))?
                        .clone()]
                }
                None => scene.ship_classes.clone(),
            };
            let first = classes.first().context("the scene has no ship classes")?;
            if !(tick_hz.is_finite() && tick_hz > 0.0 && seconds.is_finite() && seconds > 20.0) {
                anyhow::bail!("--tick-hz must be positive and --seconds more than 20");
            }
            let pose = buoyancy_study::pose_error(&scene, first, placements.max(1), 200)?;
            let jerks = classes
                .iter()
                .map(|c| buoyancy_study::jerk(&scene, c, tick_hz, seconds))
                .collect::<anyhow::Result<Vec<_>>>()?;
            if json {
                println!("{}", serde_json::json!({ "scene": scene.name, "pose_error": pose, "jerk": jerks }));
            } else {
                println!("scene {:?}\n", scene.name);
                buoyancy_study::print_tables(&pose, &jerks);
            }
        }
        Command::Ewave { scenario, out, n } => println!("{}", ewave_report::run(&scenario, n, &out)?),
        Command::Attack(a) => println!("{}", attack::run(&a)?),
        Command::Bench { json, budget_s, ships, scenes } => {
            let scenes =
                if scenes.is_dir() { scenes } else { PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../scenes") };
            let v = bench::run(&bench::Options { scenes, budget_s, ships })?;
            if json {
                println!("{v}");
            } else {
                println!("{}", serde_json::to_string_pretty(&v)?);
            }
        }
        Command::Replication(a) => println!("{}", replication::run(&a)?),
        Command::Scale(a) => println!("{}", scale::run(&a)?),
        Command::FleetScene(a) => println!("{}", scale::write_fleet_scene(&a)?),
        Command::Ghosts(a) => {
            let r = ghosts::run(&a)?;
            println!("{r}");
            anyhow::ensure!(r["ships_conserved"] == true, "ghost ships were left (see each run's ships_after)");
        }
        Command::Soak(a) => {
            let r = soak::run(&a)?;
            println!("{r}");
            anyhow::ensure!(r["ships_conserved"] == true, "ships were not conserved (see ships_at_end)");
        }
    }
    Ok(())
}

//! `swell-server`: the Swell dedicated server.
//!
//! - `swell-server [--scene SCENE] [--bind ADDR:PORT] [--tick-hz HZ] [--port-file FILE]
//!   [--cert-out FILE] [--duration S] [--json] [--full]` serves the world of a scene over QUIC: the sea
//!   and the ships it owns, posed by plane-fit buoyancy, at a low tick rate.
//! - `swell-server plan SCENE [--json]` prints the resolved sea of a scene and the planner's
//!   decisions for the server and a client. The server runs its plan unless `--full`.

use std::net::SocketAddr;
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Duration;

use anyhow::Context;
use clap::{Parser, Subcommand};
use swell_server::serve::{serve, ServerOptions};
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
    /// Address to listen on; port 0 picks a free port (printed on the first line of stdout).
    #[arg(long, default_value = "127.0.0.1:4433", env = "SWELL_BIND")]
    bind: SocketAddr,
    /// Tick rate, Hz.
    #[arg(long, default_value_t = 10.0)]
    tick_hz: f64,
    /// Also write the bound address to this file.
    #[arg(long)]
    port_file: Option<PathBuf>,
    /// Write the development certificate (DER) here; clients trust it with `--cert FILE`.
    #[arg(long)]
    cert_out: Option<PathBuf>,
    /// Stop after this many seconds (default: run until SIGINT or SIGTERM).
    #[arg(long)]
    duration: Option<f64>,
    /// World time at start, s since the epoch (default: 0).
    #[arg(long, default_value_t = 0.0)]
    start_time: f64,
    /// Print one JSON status object per second on stdout.
    #[arg(long)]
    json: bool,
    /// Let clients change the world's parameters (the tuning panel). Off on a dedicated
    /// server: anyone who can connect could change everyone's sea.
    #[arg(long)]
    allow_world_edits: bool,
    /// Compute everything (every band at the scene's sizes) instead of the planner's plan.
    #[arg(long)]
    full: bool,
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
        None => run(cli.run),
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

fn run(args: RunArgs) -> anyhow::Result<()> {
    tracing_subscriber::fmt()
        .with_writer(std::io::stderr)
        .with_ansi(std::io::IsTerminal::is_terminal(&std::io::stderr()))
        .with_env_filter(tracing_subscriber::EnvFilter::try_from_default_env().unwrap_or_else(|_| "info".into()))
        .init();
    let duration = match args.duration {
        Some(d) if d.is_finite() && d >= 0.0 => Some(Duration::from_secs_f64(d)),
        Some(d) => anyhow::bail!("--duration {d}: must be a non-negative number of seconds"),
        None => None,
    };
    let opts = ServerOptions {
        scene: load_scene(args.scene.as_ref())?,
        bind: args.bind,
        tick_hz: args.tick_hz,
        start_time: WorldTime::from_secs_f64(args.start_time).context("--start-time must be finite")?,
        duration,
        json: args.json,
        port_file: args.port_file,
        cert_out: args.cert_out,
        clock: None,
        allow_world_edits: args.allow_world_edits,
        full: args.full,
    };
    let runtime = tokio::runtime::Builder::new_multi_thread().worker_threads(2).enable_all().build()?;
    runtime.block_on(serve(opts))
}

//! `swell-client`: the Swell client.
//!
//! - `swell-client` alone: an embedded server on the default scene, joined over QUIC, and a
//!   window on its sea and ships (the README's main command; [`local`]).
//! - `swell-client --connect ADDR:PORT --cert FILE`: a window on a dedicated server.
//! - `swell-client headless --connect ADDR:PORT --cert FILE [--duration S] [--json] ...`:
//!   joins a server without a window, syncs its clock, checks the CPU sea against the server's,
//!   interpolates snapshots and prints a summary ([`mod@headless`]; `--headless` is an alias).
//! - `swell-client swarm --connect ADDR:PORT --cert FILE --clients N --duration S [--json]`:
//!   N full protocol clients in one process, on one endpoint and one runtime, and a summary
//!   of what they received ([`mod@swarm`]; the load test's and the README's figures).
//! - `swell-client offscreen --scene S --time T --width W --height H --out F.png [--camera
//!   X,Y,Z --look-at X,Y,Z | --chase SHIP] [--shot X,Y,AGE]`: one frame without a window
//!   ([`offscreen`]; `--offscreen` is an alias).
//!
//! Each subcommand takes only its own flags. Logs (the embedded server's too) go to stderr,
//! filtered by `RUST_LOG` ([`logs`]).
//! - `swell-client gpu-check --scene S [--json]`: GPU against CPU ([`gpu_check`]).
//! - `swell-client probe --scene S --x X --y Y --time T [--bicubic] [--json]`: the water height
//!   under a world point and the surface there, from the scene's parameters alone.
//! - `swell-client ewave-bench --n N [--steps S] [--regions R] [--json]`: eWave on the CPU
//!   reference and the GPU, ms/step and agreement; with `--regions`, the batched solver against
//!   as many separate ones ([`ewave_bench`]).

mod bindings;
mod camera;
mod context;
mod ewave_bench;
mod ewave_gpu;
mod gpu;
mod gpu_check;
mod headless;
mod interactive;
#[cfg(test)]
mod layout_check;
mod local;
mod logs;
mod net;
mod offscreen;
mod panel;
mod render;
mod session;
mod shaders;
mod ship_mesh;
mod ships;
mod sky;
mod sprays;
mod swarm;
mod timing;
mod wake;
mod window;

use std::net::SocketAddr;
use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context;
use clap::{Args, Parser, Subcommand};
use swell_shared::{scene, Filter, HeightMethod, SeaState, WorldTime};

#[derive(Parser, Debug)]
#[command(name = "swell-client", version, about = "Swell client: the sea on the GPU, ships from a server")]
struct Cli {
    #[command(subcommand)]
    command: Option<Command>,
    /// With no subcommand: the window's options.
    #[command(flatten)]
    window: WindowArgs,
}

/// The window (the default): an embedded server, or `--connect` to a dedicated one.
#[derive(Args, Debug, Clone)]
struct WindowArgs {
    /// Server to join (default: start an embedded server on the default scene).
    #[arg(long)]
    connect: Option<SocketAddr>,
    /// The server's certificate (DER, as written by `swell-server --cert-out`).
    #[arg(long)]
    cert: Option<PathBuf>,
    /// Close the window after this many frames.
    #[arg(long)]
    frames: Option<u64>,
    /// Print one JSON line with the frames drawn and the mean frame time at exit.
    #[arg(long)]
    json: bool,
    /// Write the last frame (the `--frames`th) as a PNG, copied from the window's surface
    /// texture just before it is presented (the window test checks its sky, sea and ship).
    #[arg(long, requires = "frames")]
    save_frame: Option<PathBuf>,
}

/// `swell-client headless`: join a server without a window and measure.
#[derive(Args, Debug)]
struct HeadlessArgs {
    /// Server to join.
    #[arg(long)]
    connect: Option<SocketAddr>,
    /// The server's certificate (DER, as written by `swell-server --cert-out`).
    #[arg(long)]
    cert: Option<PathBuf>,
    /// Seconds to stay connected.
    #[arg(long, default_value_t = 10.0)]
    duration: f64,
    /// JSON lines on stdout: one a second and a final `{"summary": ...}`.
    #[arg(long)]
    json: bool,
    /// Offset this client's own clock by this much (tests prove sync recovers it), ms.
    #[arg(long, default_value_t = 0.0, allow_hyphen_values = true)]
    clock_skew_ms: f64,
    /// Resume token from an earlier session: get the same ship back.
    #[arg(long)]
    resume: Option<u64>,
    /// Interpolation delay behind the newest snapshot, ms.
    #[arg(long, default_value_t = 150.0)]
    interp_delay_ms: f64,
    /// Write one `tick sha256` line per decoded snapshot (canonical encoding) here.
    #[arg(long)]
    snapshot_log: Option<PathBuf>,
    /// Write the poses this client reconstructs here: at each newest snapshot's world time,
    /// one `time_us id x y z heading pitch roll` line per ship it shows (as
    /// `swell-server --pose-log`).
    #[arg(long)]
    pose_log: Option<PathBuf>,
    /// Helm to send, -1 to 1.
    #[arg(long, default_value_t = 0.2, allow_hyphen_values = true)]
    helm: f32,
    /// Sail to send, 0 to 1.
    #[arg(long, default_value_t = 0.8)]
    sail: f32,
    /// Fire at this point (`X,Y`, m) once a second.
    #[arg(long, value_parser = parse_point, allow_hyphen_values = true)]
    fire_at: Option<[f64; 2]>,
    /// After a second, ask the server to change the world to this scene's (same seed; the
    /// server must take world edits).
    #[arg(long)]
    edit_world: Option<PathBuf>,
    /// Scripted helm: alternate between +helm and -helm, a square wave of this period (s)
    /// that starts at +helm for a quarter period, so the heading swings symmetrically about
    /// the start heading (a zig-zag; the grid tests sail across a boundary with it).
    #[arg(long)]
    helm_period_s: Option<f64>,
    /// Test aid: hostile datagrams to send each tick alongside the real ones.
    #[arg(long, default_value_t = 0, hide = true)]
    hostile: u32,
}

/// `swell-client swarm`: many clients in one process, for load tests.
#[derive(Args, Debug)]
struct SwarmArgs {
    /// Server to join.
    #[arg(long)]
    connect: Option<SocketAddr>,
    /// The server's certificate (DER, as written by `swell-server --cert-out`).
    #[arg(long)]
    cert: Option<PathBuf>,
    /// Clients, 1 to 2000.
    #[arg(long)]
    clients: usize,
    /// Seconds each client stays, from its Welcome.
    #[arg(long, default_value_t = 10.0)]
    duration: f64,
    /// Milliseconds between two clients' starts.
    #[arg(long, default_value_t = 10.0)]
    ramp_ms: f64,
    /// The server's view radius, m (only ships surely in view count for staleness).
    #[arg(long, default_value_t = 2_000.0)]
    view_radius_m: f64,
    /// JSON lines on stdout: progress once a second and a final `{"summary": ...}`.
    #[arg(long)]
    json: bool,
}

/// `swell-client offscreen`: one frame of a scene without a window.
#[derive(Args, Debug)]
struct OffscreenCli {
    /// Scene to render.
    #[arg(long)]
    scene: Option<PathBuf>,
    /// World time of the frame, s.
    #[arg(long, default_value_t = 0.0)]
    time: f64,
    /// Image width, pixels.
    #[arg(long, default_value_t = 960)]
    width: u32,
    /// Image height, pixels.
    #[arg(long, default_value_t = 540)]
    height: u32,
    /// Output PNG.
    #[arg(long)]
    out: Option<PathBuf>,
    /// Render this many more frames and report the frame time.
    #[arg(long)]
    bench_frames: Option<u32>,
    /// Seconds of wakes before the frame (the ships' straight tracks, in 0.5 s eWave steps);
    /// 0 to 120.
    #[arg(long, default_value_t = offscreen::WAKE_SPIN_UP_S)]
    wake_spin_up_s: f64,
    /// Foam and spray steps of 0.25 s before the frame; 0 to 240.
    #[arg(long, default_value_t = offscreen::FOAM_PRE_ROLL.0)]
    foam_pre_roll: u32,
    /// One JSON object on stdout (with --bench-frames).
    #[arg(long)]
    json: bool,
    /// Draw everything (every band at the scene's sizes, foam) instead of the planner's
    /// client plan for the view.
    #[arg(long)]
    full: bool,
    /// Sun elevation above the horizon, degrees (the time of day: low at dawn and dusk).
    #[arg(long, default_value_t = 25.0, allow_hyphen_values = true)]
    sun_elevation_deg: f64,
    /// Sun azimuth, degrees from east toward north.
    #[arg(long, default_value_t = 34.4, allow_hyphen_values = true)]
    sun_azimuth_deg: f64,
    /// Camera position `X,Y,Z`, m.
    #[arg(long, value_parser = parse_point3, allow_hyphen_values = true)]
    camera: Option<[f64; 3]>,
    /// Point the camera looks at, `X,Y,Z`, m.
    #[arg(long, value_parser = parse_point3, allow_hyphen_values = true)]
    look_at: Option<[f64; 3]>,
    /// A shot that went off `AGE` seconds before the frame at `X,Y` (m): `X,Y,AGE`; repeat
    /// for more.
    #[arg(long, value_parser = parse_point3, allow_hyphen_values = true)]
    shot: Vec<[f64; 3]>,
    /// The window's chase camera on the deck of the scene's ship of this index (0 is the
    /// first `[[ships]]`), riding its pitch and roll; `--look-yaw-deg` turns it from the bow.
    #[arg(long, conflicts_with_all = ["camera", "look_at"])]
    chase: Option<usize>,
    /// With `--chase`: degrees to port of dead ahead the deck camera looks.
    #[arg(long, default_value_t = 0.0, allow_hyphen_values = true)]
    look_yaw_deg: f64,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// The window (what `swell-client` alone runs).
    Window(WindowArgs),
    /// Join a server without a window: clock sync, the CPU sea against the server's,
    /// interpolation, a summary (`--headless` is an alias).
    Headless(HeadlessArgs),
    /// Many full protocol clients in one process: bytes, ships in view, staleness.
    Swarm(SwarmArgs),
    /// One deterministic frame of a scene to a PNG (`--offscreen` is an alias).
    Offscreen(OffscreenCli),
    /// eWave on the CPU reference and the GPU side by side: ms/step and agreement.
    EwaveBench(ewave_bench::EwaveBenchArgs),
    /// GPU against CPU: every band's displacement at t = 0, 1e4 and 1e9 s.
    GpuCheck {
        /// Scene file.
        #[arg(long)]
        scene: PathBuf,
        /// One JSON object instead of text.
        #[arg(long)]
        json: bool,
    },
    /// The sea at one world point and time, from the scene's parameters alone.
    Probe {
        /// Scene file.
        #[arg(long)]
        scene: PathBuf,
        /// World x (east), m.
        #[arg(long, allow_hyphen_values = true)]
        x: f64,
        /// World y (north), m.
        #[arg(long, allow_hyphen_values = true)]
        y: f64,
        /// World time, s since the epoch.
        #[arg(long)]
        time: f64,
        /// Bicubic instead of bilinear reconstruction.
        #[arg(long)]
        bicubic: bool,
        /// One JSON object instead of text.
        #[arg(long)]
        json: bool,
    },
}

/// The old spellings: `--headless ...` and `--offscreen ...` before any subcommand become the
/// `headless` and `offscreen` subcommands, so earlier command lines keep working.
fn with_aliases(args: impl Iterator<Item = std::ffi::OsString>) -> Vec<std::ffi::OsString> {
    let mut args: Vec<_> = args.collect();
    for (flag, sub) in [("--headless", "headless"), ("--offscreen", "offscreen")] {
        if let Some(i) = args.iter().skip(1).position(|a| a == flag) {
            args.remove(i + 1);
            args.insert(1, sub.into());
            break;
        }
    }
    args
}

fn main() -> ExitCode {
    let _warnings = logs::init();
    match run(Cli::parse_from(with_aliases(std::env::args_os()))) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("swell-client: {e:#}");
            ExitCode::from(2)
        }
    }
}

fn run(cli: Cli) -> anyhow::Result<()> {
    match cli.command {
        Some(Command::Probe { scene, x, y, time, bicubic, json }) => probe(scene, x, y, time, bicubic, json),
        Some(Command::GpuCheck { scene, json }) => gpu_check::run(scene, json),
        Some(Command::EwaveBench(args)) => ewave_bench::run(&args),
        Some(Command::Headless(cli)) => headless(cli),
        Some(Command::Swarm(cli)) => swarm(cli),
        Some(Command::Offscreen(cli)) => offscreen::run(offscreen::OffscreenArgs {
            scene: cli.scene.context("offscreen needs --scene SCENE")?,
            out: cli.out.context("offscreen needs --out FILE.png")?,
            time: cli.time,
            size: (cli.width, cli.height),
            sun_elevation_deg: cli.sun_elevation_deg,
            sun_azimuth_deg: cli.sun_azimuth_deg,
            bench_frames: cli.bench_frames,
            wake_spin_up_s: cli.wake_spin_up_s,
            foam_pre_roll: cli.foam_pre_roll,
            json: cli.json,
            full: cli.full,
            camera: cli.camera,
            look_at: cli.look_at,
            shots: cli.shot,
            chase: cli.chase.map(|ship| (ship, cli.look_yaw_deg)),
        }),
        Some(Command::Window(w)) => window(w),
        None => window(cli.window),
    }
}

fn window(w: WindowArgs) -> anyhow::Result<()> {
    match w.connect {
        Some(connect) => {
            let cert = w.cert.context("--connect needs --cert FILE (the server prints its path)")?;
            local::windowed(connect, cert, w.frames, w.save_frame, w.json)
        }
        None => local::run(w.frames, w.save_frame, w.json),
    }
}

fn headless(cli: HeadlessArgs) -> anyhow::Result<()> {
    let connect = cli.connect.context("--headless needs --connect ADDR:PORT")?;
    let cert = cli.cert.context("--headless needs --cert FILE (the server prints its path)")?;
    if !(cli.duration.is_finite() && cli.duration > 0.0 && cli.clock_skew_ms.is_finite()) {
        anyhow::bail!("--duration must be positive and --clock-skew-ms finite");
    }
    if !(cli.interp_delay_ms.is_finite() && (0.0..=10_000.0).contains(&cli.interp_delay_ms)) {
        anyhow::bail!("--interp-delay-ms {}: must be between 0 and 10000 ms", cli.interp_delay_ms);
    }
    if let Some(p) = cli.helm_period_s.filter(|p| !(p.is_finite() && *p > 0.0)) {
        anyhow::bail!("--helm-period-s {p}: must be a positive number of seconds");
    }
    let edit_world = match cli.edit_world.as_deref() {
        Some(path) => Some(scene::world_to_toml(&scene::load(path)?.world)?),
        None => None,
    };
    let script = headless::Script {
        helm: cli.helm,
        sail: cli.sail,
        helm_period_s: cli.helm_period_s,
        fire_at: cli.fire_at,
        edit_world,
        hostile: cli.hostile.min(100),
    };
    let opts = headless::Options {
        connect,
        cert,
        duration: cli.duration,
        json: cli.json,
        resume: cli.resume,
        interp_delay_ms: cli.interp_delay_ms,
        clock_skew_ms: cli.clock_skew_ms,
        snapshot_log: cli.snapshot_log,
        pose_log: cli.pose_log,
        script,
    };
    let rt = tokio::runtime::Builder::new_current_thread().enable_all().build()?;
    let summary = rt.block_on(headless::run(opts))?;
    print_summary(&summary, cli.json)
}

fn swarm(cli: SwarmArgs) -> anyhow::Result<()> {
    let opts = swarm::Options {
        connect: cli.connect.context("swarm needs --connect ADDR:PORT")?,
        cert: cli.cert.context("swarm needs --cert FILE (the server prints its path)")?,
        clients: cli.clients,
        duration: cli.duration,
        ramp_ms: cli.ramp_ms,
        view_radius_m: cli.view_radius_m,
        json: cli.json,
    };
    opts.check()?;
    let rt = tokio::runtime::Builder::new_multi_thread().enable_all().build()?;
    let summary = rt.block_on(swarm::run(opts))?;
    print_summary(&summary, cli.json)
}

/// A run's summary: one JSON line with `--json`, else pretty-printed.
fn print_summary(summary: &serde_json::Value, json: bool) -> anyhow::Result<()> {
    if json {
        println!("{summary}");
    } else {
        println!("{}", serde_json::to_string_pretty(summary)?);
    }
    Ok(())
}

/// `X,Y,Z` in metres, all finite.
fn parse_point3(s: &str) -> Result<[f64; 3], String> {
    let v: Vec<f64> = s.split(',').filter_map(|v| v.trim().parse::<f64>().ok().filter(|v| v.is_finite())).collect();
    match v[..] {
        [x, y, z] if s.split(',').count() == 3 => Ok([x, y, z]),
        _ => Err(format!("{s:?}: expected three finite numbers X,Y,Z")),
    }
}

/// `X,Y` in metres, both finite.
fn parse_point(s: &str) -> Result<[f64; 2], String> {
    let (x, y) = s.split_once(',').ok_or_else(|| format!("{s:?}: expected X,Y"))?;
    let p = |v: &str| v.trim().parse::<f64>().ok().filter(|v| v.is_finite());
    match (p(x), p(y)) {
        (Some(x), Some(y)) => Ok([x, y]),
        _ => Err(format!("{s:?}: expected two finite numbers X,Y")),
    }
}

fn probe(scene: PathBuf, x: f64, y: f64, time: f64, bicubic: bool, json: bool) -> anyhow::Result<()> {
    if !(x.is_finite() && y.is_finite()) {
        anyhow::bail!("--x and --y must be finite");
    }
    let scene = scene::load(&scene)?;
    let t = WorldTime::from_secs_f64(time).context("--time must be finite")?;
    let mut sea = SeaState::at(scene.world, t)?;
    let filter = if bicubic { Filter::Bicubic } else { Filter::Bilinear };
    sea.set_filter(filter);
    let q = sea.height_at(x, y, HeightMethod::robust());
    let [sx, sy] = sea.slope(q.source[0], q.source[1], filter);
    let d = sea.displacement(q.source[0], q.source[1], filter);
    let j = sea.jacobian(q.source[0], q.source[1], filter);
    if json {
        let v = serde_json::json!({
            "height_m": q.height_m,
            "residual_m": q.residual_m,
            "status": format!("{:?}", q.status),
            "source_m": q.source,
            "displacement_m": d,
            "slope": [sx, sy],
            "jacobian": j,
            "world_time_us": t.as_micros(),
        });
        println!("{v}");
    } else {
        println!(
            "height {:.4} m (residual {:.1e} m, {:?}) at ({x}, {y}), t = {time} s",
            q.height_m, q.residual_m, q.status
        );
        println!(
            "source point ({:.3}, {:.3}), displacement ({:.3}, {:.3}, {:.3}) m",
            q.source[0], q.source[1], d[0], d[1], d[2]
        );
        println!("slope ({sx:.4}, {sy:.4}), Jacobian {j:.4}");
    }
    Ok(())
}

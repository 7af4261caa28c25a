//! `swell-client`: the Swell client.
//!
//! The wgpu renderer and the window are not built yet (issue #5). What exists:
//!
//! `swell-client --headless --connect ADDR:PORT --cert FILE [--duration S] [--json]
//! [--clock-skew-ms MS] [--resume TOKEN] [--snapshot-log FILE]` joins a server, syncs its
//! clock, computes the sea on the CPU from the Welcome and checks it against the server's,
//! interpolates snapshots, and prints a summary (one JSON line a second with `--json`).
//!
//! `swell-client probe --scene SCENE --x X --y Y --time T [--bicubic] [--json]` prints the
//! water height under a world point and the surface there (displacement, slopes, Jacobian)
//! computed from the scene's parameters alone, as every client and server does.

mod ewave_bench;
mod ewave_gpu;
mod gpu;
mod headless;
mod render;
mod window;

use std::net::SocketAddr;
use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context;
use clap::{Parser, Subcommand};
use swell_shared::{scene, Filter, HeightMethod, SeaState, WorldTime};

#[derive(Parser, Debug)]
#[command(name = "swell-client", version, about = "Swell client (CPU sea; the renderer is not built yet)")]
struct Cli {
    #[command(subcommand)]
    command: Option<Command>,
    /// Run without a window: join a server and measure (see the module docs).
    #[arg(long)]
    headless: bool,
    /// Render one frame of a scene without a window, to `--out FILE.png`.
    #[arg(long)]
    offscreen: bool,
    /// Scene to render offscreen.
    #[arg(long)]
    scene: Option<PathBuf>,
    /// World time of the offscreen frame, s.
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
    /// With --offscreen: render this many more frames and report the frame time.
    #[arg(long)]
    bench_frames: Option<u32>,
    /// Close the window after this many frames.
    #[arg(long)]
    frames: Option<u64>,
    /// Sun elevation above the horizon, degrees.
    #[arg(long, default_value_t = 25.0, allow_hyphen_values = true)]
    sun_elevation_deg: f64,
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
    /// Helm to send, -1 to 1.
    #[arg(long, default_value_t = 0.2, allow_hyphen_values = true)]
    helm: f32,
    /// Sail to send, 0 to 1.
    #[arg(long, default_value_t = 0.8)]
    sail: f32,
    /// Test aid: hostile datagrams to send each tick alongside the real ones.
    #[arg(long, default_value_t = 0, hide = true)]
    hostile: u32,
}

#[derive(Subcommand, Debug)]
enum Command {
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

fn main() -> ExitCode {
    match run(Cli::parse()) {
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
        Some(Command::GpuCheck { scene, json }) => gpu_check(scene, json),
        Some(Command::EwaveBench(args)) => ewave_bench::run(&args),
        None if cli.headless => {
            let connect = cli.connect.context("--headless needs --connect ADDR:PORT")?;
            let cert = cli.cert.context("--headless needs --cert FILE (the server prints its path)")?;
            if !(cli.duration.is_finite() && cli.duration > 0.0 && cli.clock_skew_ms.is_finite()) {
                anyhow::bail!("--duration must be positive and --clock-skew-ms finite");
            }
            let opts = headless::HeadlessOptions {
                connect,
                cert,
                duration: cli.duration,
                json: cli.json,
                clock_skew_ms: cli.clock_skew_ms,
                resume: cli.resume,
                interp_delay_ms: cli.interp_delay_ms,
                snapshot_log: cli.snapshot_log,
                helm: cli.helm,
                sail: cli.sail,
                hostile: cli.hostile.min(100),
                live: None,
            };
            let rt = tokio::runtime::Builder::new_current_thread().enable_all().build()?;
            let summary = rt.block_on(headless::run(opts))?;
            if cli.json {
                println!("{summary}");
            } else {
                println!("{}", serde_json::to_string_pretty(&summary)?);
            }
            Ok(())
        }
        None if cli.offscreen => {
            let scene = cli.scene.context("--offscreen needs --scene SCENE")?;
            let out = cli.out.context("--offscreen needs --out FILE.png")?;
            anyhow::ensure!(
                (1..=8192).contains(&cli.width) && (1..=8192).contains(&cli.height),
                "--width and --height must be 1 to 8192"
            );
            anyhow::ensure!(
                cli.sun_elevation_deg.is_finite() && cli.sun_elevation_deg.abs() <= 90.0,
                "--sun-elevation-deg must be within [-90, 90]"
            );
            let scene = scene::load(&scene)?;
            let t = WorldTime::from_secs_f64(cli.time).context("--time must be finite")?;
            let view = render::View { sun_elevation: cli.sun_elevation_deg.to_radians(), ..Default::default() };
            let size = (cli.width, cli.height);
            // The scene's ships where they start, level at their equilibrium draft.
            let ships: Vec<render::ShipDraw> = scene
                .ships
                .iter()
                .filter_map(|s| {
                    let c = scene.class_of(s)?;
                    Some(render::ShipDraw {
                        position: [s.x_m, s.y_m, -c.equilibrium_draft()],
                        angles: [s.heading_rad as f32, 0.0, 0.0],
                        size: [c.length_m as f32, c.beam_m as f32, c.hull_depth() as f32],
                        color: [0.3, 0.2, 0.12],
                    })
                })
                .collect();
            let (rgba, adapter, frame_ms) = render::render_offscreen(
                gpu::Gpu::new()?,
                &scene.world,
                &ships,
                t,
                &view,
                size,
                cli.bench_frames.unwrap_or(0),
            )?;
            render::write_png(&out, &rgba, size)?;
            eprintln!("swell-client: {} ({}x{}) on {adapter}", out.display(), cli.width, cli.height);
            if let Some(n) = cli.bench_frames {
                let v = serde_json::json!({ "adapter": adapter, "width": size.0, "height": size.1, "frames": n, "frame_ms": frame_ms, "gpu_pass_ms": null });
                if cli.json {
                    println!("{v}");
                } else {
                    println!(
                        "{n} frames at {}x{}: {:.2} ms a frame on {adapter}",
                        size.0,
                        size.1,
                        frame_ms.unwrap_or(f64::NAN)
                    );
                }
            }
            Ok(())
        }
        None if cli.connect.is_some() => {
            let connect = cli.connect.context("checked")?;
            let cert = cli.cert.context("--connect needs --cert FILE (the server prints its path)")?;
            windowed(connect, cert, cli.frames, cli.json)
        }
        None => local(cli.frames, cli.json),
    }
}

/// The main job: an embedded server on the default scene, joined over QUIC like any other,
/// and the window drawing its sea and ships.
fn local(frames: Option<u64>, json: bool) -> anyhow::Result<()> {
    const DEFAULT_SCENE: &str = include_str!("../../scenes/open_ocean.toml");
    let scene = scene::parse(DEFAULT_SCENE, "built-in open_ocean.toml")?;
    let dir = std::env::temp_dir().join(format!("swell-local-{}", std::process::id()));
    std::fs::create_dir_all(&dir)?;
    let (port_file, cert) = (dir.join("port"), dir.join("cert.der"));
    let opts = swell_server::serve::ServerOptions {
        scene,
        bind: "127.0.0.1:0".parse().expect("address"),
        tick_hz: 10.0,
        start_time: WorldTime::ZERO,
        duration: None,
        json: false,
        port_file: Some(port_file.clone()),
        cert_out: Some(cert.clone()),
        clock: None,
    };
    std::thread::spawn(move || {
        let rt =
            tokio::runtime::Builder::new_multi_thread().worker_threads(1).enable_all().build().expect("tokio runtime");
        if let Err(e) = rt.block_on(swell_server::serve::serve(opts)) {
            eprintln!("swell-client: embedded server: {e:#}");
        }
    });
    let started = std::time::Instant::now();
    while !(port_file.exists() && cert.exists()) {
        anyhow::ensure!(started.elapsed().as_secs() < 20, "the embedded server did not start");
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    std::thread::sleep(std::time::Duration::from_millis(50));
    let addr = std::fs::read_to_string(&port_file)?.trim().parse()?;
    let result = windowed(addr, cert, frames, json);
    let _ = std::fs::remove_dir_all(&dir);
    result
}

/// A window on a server: a session thread (the headless client's loop, sharing what it
/// receives) and the window drawing it.
fn windowed(connect: SocketAddr, cert: PathBuf, frames: Option<u64>, json: bool) -> anyhow::Result<()> {
    let live = std::sync::Arc::new(std::sync::Mutex::new(headless::Live::new()));
    let opts = headless::HeadlessOptions {
        connect,
        cert,
        duration: 1e9,
        json: false,
        clock_skew_ms: 0.0,
        resume: None,
        interp_delay_ms: 150.0,
        snapshot_log: None,
        helm: 0.0,
        sail: 0.0,
        hostile: 0,
        live: Some(live.clone()),
    };
    let session = live.clone();
    std::thread::spawn(move || {
        let rt = tokio::runtime::Builder::new_current_thread().enable_all().build().expect("tokio runtime");
        let end = match rt.block_on(headless::run(opts)) {
            Ok(_) => "session ended".to_string(),
            Err(e) => format!("{e:#}"),
        };
        session.lock().expect("live lock").ended = Some(end);
    });
    let started = std::time::Instant::now();
    let world = loop {
        {
            let l = live.lock().expect("live lock");
            if let Some(w) = &l.world {
                break w.clone();
            }
            if let Some(e) = &l.ended {
                anyhow::bail!("could not join {connect}: {e}");
            }
        }
        anyhow::ensure!(started.elapsed().as_secs() < 20, "no Welcome from {connect} within 20 s");
        std::thread::sleep(std::time::Duration::from_millis(20));
    };
    let fallback = swell_server::clock::ServerClock::new(WorldTime::ZERO);
    let (drawn, frame_ms) = window::run(world, Box::new(move || fallback.now()), Some(live), frames)?;
    if json {
        println!("{}", serde_json::json!({ "frames": drawn, "frame_ms": frame_ms }));
    } else {
        eprintln!("swell-client: {drawn} frames, {frame_ms:.2} ms a frame");
    }
    Ok(())
}

fn gpu_check(scene: PathBuf, json: bool) -> anyhow::Result<()> {
    let world = scene::load(&scene)?.world;
    let gpu = gpu::GpuSea::new(gpu::Gpu::new()?, &world)?;
    let mut rows = Vec::new();
    let mut worst = 0.0f64;
    for t_s in [0.0, 1e4, 1e9] {
        let t = WorldTime::from_secs_f64(t_s).context("finite time")?;
        let cpu = SeaState::at(world.clone(), t)?;
        let gpu_fields = gpu.evaluate(t)?;
        for (band, got) in cpu.bands().iter().zip(&gpu_fields) {
            let nn = band.spec.n * band.spec.n;
            let mut err = 0.0f64;
            for i in 0..nn {
                let want = band.displacement(i);
                let have = [got[nn + i][0], got[nn + i][1], got[i][0]];
                for k in 0..3 {
                    err = err.max((want[k] as f64 - have[k] as f64).abs());
                }
            }
            worst = worst.max(err);
            rows.push(serde_json::json!({ "band": band.spec.index, "time_s": t_s, "max_abs_err_m": err }));
        }
    }
    // Foam: 20 steps of 0.1 s from t = 1e4 s on both paths (the GPU's starts from zero too).
    let (t0, dt, steps) = (WorldTime::from_secs_f64(1e4).context("finite")?, 0.1, 20);
    let gpu_foam = gpu.foam_steps(t0, dt, steps)?;
    let mut cpu = SeaState::new(world.clone())?;
    let mut cpu_foam: Vec<_> = cpu.bands().iter().map(|b| swell_shared::foam::FoamField::new(b.spec.n)).collect();
    for k in 1..=steps {
        cpu.update(t0.add_secs(dt * f64::from(k)));
        for (f, b) in cpu_foam.iter_mut().zip(cpu.bands()) {
            f.step(b, dt, &gpu.foam_params);
        }
    }
    let foam: Vec<_> = cpu_foam
        .iter()
        .zip(&gpu_foam)
        .enumerate()
        .map(|(b, (c, g))| {
            let err = c.energy().iter().zip(g).map(|(a, b)| (a - b).abs()).fold(0.0f32, f32::max);
            let max = c.energy().iter().copied().fold(0.0f32, f32::max);
            serde_json::json!({ "band": b, "max_abs_err": err, "max_energy": max })
        })
        .collect();
    let v = serde_json::json!({ "adapter": gpu.adapter(), "results": rows, "max_abs_err_m": worst, "foam": foam });
    if json {
        println!("{v}");
    } else {
        println!("adapter {}", gpu.adapter());
        for r in v["results"].as_array().into_iter().flatten() {
            println!(
                "band {} t = {:e} s: max |GPU - CPU| displacement {:.3e} m",
                r["band"],
                r["time_s"].as_f64().unwrap_or(0.0),
                r["max_abs_err_m"].as_f64().unwrap_or(f64::NAN)
            );
        }
    }
    Ok(())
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

//! The main job and the window on a server: `swell-client` alone starts an embedded server on
//! the default scene and joins it over QUIC like any other client; `--connect` joins a
//! dedicated one.

use std::net::SocketAddr;
use std::path::PathBuf;

use anyhow::Context;
use swell_shared::{scene, WorldTime};

use crate::net::{self, LocalClock};
use crate::session::{Config, Event, Posing, Session, Target};
use crate::window;

/// The main job: an embedded server on the default scene, joined over QUIC like any other,
/// and the window drawing its sea and ships (`save_frame`: see [`window::run`]).
pub fn run(frames: Option<u64>, save_frame: Option<PathBuf>, json: bool) -> anyhow::Result<()> {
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
        allow_world_edits: true,
        full: false,
        limits: Default::default(),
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
    let result = windowed(addr, cert, frames, save_frame, json);
    let _ = std::fs::remove_dir_all(&dir);
    result
}

/// A window on a server: the window thread owns the session and the network driver runs on
/// a thread of its own; the window waits for the Welcome's world, then draws.
pub fn windowed(
    connect: SocketAddr,
    cert: PathBuf,
    frames: Option<u64>,
    save_frame: Option<PathBuf>,
    json: bool,
) -> anyhow::Result<()> {
    let cert_der =
        std::fs::read(&cert).with_context(|| format!("reading the server certificate {}", cert.display()))?;
    let clock = LocalClock::new(0);
    let link = net::Link::spawn_thread(clock)?;
    let target = Target { addr: connect.to_string(), cert_der, resume_token: None };
    let config =
        Config { target, name: "window".into(), interp_delay_us: window::INTERP_DELAY_US, posing: Posing::Sea };
    let mut client = net::Client::new(Session::new(config, clock.now()), link, clock);
    // The session's handshake deadline bounds this wait.
    let world = loop {
        client.pump();
        while let Some(ev) = client.session.poll_event() {
            if let Event::Ended(end) = ev {
                anyhow::bail!("could not join {connect}: {end}");
            }
        }
        if let Some(w) = client.session.world() {
            break w.clone();
        }
        std::thread::sleep(std::time::Duration::from_millis(20));
    };
    let (drawn, frame_ms) = window::run(world, client, frames, save_frame)?;
    if json {
        println!("{}", serde_json::json!({ "frames": drawn, "frame_ms": frame_ms }));
    } else {
        eprintln!("swell-client: {drawn} frames, {frame_ms:.2} ms a frame");
    }
    Ok(())
}

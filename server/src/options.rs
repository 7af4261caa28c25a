//! How to run a server: the options of [`crate::serve::serve_with`].

use std::net::SocketAddr;
use std::path::PathBuf;
use std::time::Duration;

use swell_shared::scene::Scene;
use swell_shared::WorldTime;

use crate::clock::ServerClock;
use crate::grid::GridOptions;

/// How to run a server.
#[derive(Debug, Clone)]
pub struct ServerOptions {
    /// The validated scene.
    pub scene: Scene,
    /// Address to bind (port 0 picks a free one).
    pub bind: SocketAddr,
    /// Tick rate, Hz.
    pub tick_hz: f64,
    /// World time at start.
    pub start_time: WorldTime,
    /// Stop after this long (None: until a signal).
    pub duration: Option<Duration>,
    /// Print a JSON status line a second on stdout.
    pub json: bool,
    /// Also write the bound address here.
    pub port_file: Option<PathBuf>,
    /// Write the certificate (DER) here (default: a file in the temporary folder).
    pub cert_out: Option<PathBuf>,
    /// The world clock to serve (default: a new one reading `start_time` now).
    pub clock: Option<ServerClock>,
    /// Take world edits from clients (the client's embedded server does; a dedicated server
    /// only with `--allow-world-edits`).
    pub allow_world_edits: bool,
    /// Compute everything instead of the planner's server plan.
    pub full: bool,
    /// What the server allows a peer (connection caps).
    pub limits: crate::core::Limits,
}

/// What a server may run besides its clients' endpoint: a grid cell, a health endpoint,
/// a drain period.
#[derive(Debug, Clone)]
pub struct Extras {
    /// Run as one cell of a grid.
    pub grid: Option<GridOptions>,
    /// Serve `GET /healthz` here.
    pub health_bind: Option<SocketAddr>,
    /// The longest a shutdown (SIGTERM) may take to drain.
    pub grace: Duration,
    /// Write every ship's pose after each tick here (`--pose-log`).
    pub pose_log: Option<PathBuf>,
}

impl Default for Extras {
    fn default() -> Self {
        Extras { grid: None, health_bind: None, grace: Duration::from_secs(5), pose_log: None }
    }
}

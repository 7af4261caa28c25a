//! `swell-client`: the Swell client.
//!
//! The wgpu renderer, the window and networking are not built yet (issues #4 and #5). What
//! exists is the client's CPU sea, the oracle the GPU path will be checked against:
//!
//! `swell-client probe --scene SCENE --x X --y Y --time T [--bicubic] [--json]` prints the
//! water height under a world point and the surface there (displacement, slopes, Jacobian)
//! computed from the scene's parameters alone, as every client and server does.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context;
use clap::{Parser, Subcommand};
use swell_shared::{scene, Filter, HeightMethod, SeaState, WorldTime};

#[derive(Parser, Debug)]
#[command(name = "swell-client", version, about = "Swell client (CPU sea; the renderer is not built yet)")]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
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
    let Command::Probe { scene, x, y, time, bicubic, json } = cli.command;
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

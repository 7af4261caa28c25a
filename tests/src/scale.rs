//! `swell-report scale` and `swell-report fleet-scene`: replication at scale against a real
//! server process, driven by `swell-client swarm`.
//!
//! - [`fleet_scene`] writes a scene of any number of ships: the sea, classes and `[server]`
//!   settings of a base scene (`scenes/fleet.toml`), and ships on a jittered lattice over a
//!   square (hashed, so the same arguments give the same file), every class in turn, on
//!   standing orders, one in eight turning.
//! - [`run`] starts `swell-server --json` on such a scene, measures its tick with no
//!   client for `--idle-s` seconds, then runs one `swell-client swarm` of `--clients`
//!   clients and reads the server's status lines while every client is connected. It
//!   reports the tick's mean and p99 with the clients and without, the server's cost per
//!   connection per tick (`(mean with N - mean with 0) / N`) and the swarm's summary
//!   (bytes, ships in view, every connection's staleness, time to Welcome and to the first
//!   snapshot).
//!
//! The status line lists each second's ticks (wall time, and the ticking thread's CPU
//! time): `tick_p99_ms` is the p99 of every tick of the selected seconds,
//! `tick_cpu_p99_ms` the same of their CPU time (apart from waits for a core; the rayon
//! pool's share not counted), and `tick_p99_ms_upper` the p99 of the per-second maxima (the
//! figure of earlier runs, whose status lines had only the mean and max).

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use anyhow::Context;
use serde_json::{json, Value};
use swell_shared::hash::mix64;

use crate::server_proc::{beside, ServerProc};

/// What `swell-report scale` runs.
#[derive(clap::Args, Debug, Clone)]
pub struct ScaleArgs {
    /// The base scene (sea, classes, `[server]`); its ships are replaced by `--ships`.
    #[arg(long, default_value = "scenes/fleet.toml")]
    pub scene: PathBuf,
    /// Ships of the scene.
    #[arg(long, default_value_t = 1_000)]
    pub ships: usize,
    /// Side of the square they sail in, m.
    #[arg(long, default_value_t = 6_400.0)]
    pub side_m: f64,
    /// Swarm clients.
    #[arg(long, default_value_t = 500)]
    pub clients: usize,
    /// Seconds each swarm client stays.
    #[arg(long, default_value_t = 20.0)]
    pub duration_s: f64,
    /// Milliseconds between two swarm clients' starts.
    #[arg(long, default_value_t = 10.0)]
    pub ramp_ms: f64,
    /// Seconds of the tick with no client.
    #[arg(long, default_value_t = 8.0)]
    pub idle_s: f64,
    /// The `swell-server` binary (default: beside this one).
    #[arg(long)]
    pub server: Option<PathBuf>,
    /// The `swell-client` binary (default: beside this one).
    #[arg(long)]
    pub client: Option<PathBuf>,
    /// Folder for the scene, the certificate and the logs (default: a temporary one).
    #[arg(long)]
    pub dir: Option<PathBuf>,
}

/// What `swell-report fleet-scene` writes.
#[derive(clap::Args, Debug, Clone)]
pub struct FleetSceneArgs {
    /// The base scene.
    #[arg(long, default_value = "scenes/fleet.toml")]
    pub scene: PathBuf,
    /// Ships.
    #[arg(long)]
    pub ships: usize,
    /// Side of the square, m.
    #[arg(long, default_value_t = 6_400.0)]
    pub side_m: f64,
    /// Output scene file.
    #[arg(long)]
    pub out: PathBuf,
}

/// Most ships a generated scene holds.
pub const MAX_SHIPS: usize = 100_000;

fn unit(i: usize, what: u64) -> f64 {
    (mix64(mix64(i as u64) ^ what) >> 11) as f64 / (1u64 << 53) as f64
}

/// The text of a scene: `base`'s text up to its first `[[ships]]`, then `ships` ships over
/// a `side_m` square centred on the origin.
pub fn fleet_scene(base: &str, ships: usize, side_m: f64) -> anyhow::Result<String> {
    anyhow::ensure!((1..=MAX_SHIPS).contains(&ships), "--ships {ships}: must be between 1 and {MAX_SHIPS}");
    anyhow::ensure!(
        side_m.is_finite() && (10.0..=1e6).contains(&side_m),
        "--side-m {side_m}: must be between 10 m and 1000 km"
    );
    let parsed = swell_shared::scene::parse(base, "base").context("the base scene")?;
    anyhow::ensure!(!parsed.ship_classes.is_empty(), "the base scene has no [[ship_classes]]");
    let classes: Vec<String> = parsed.ship_classes.iter().map(|c| c.name.clone()).collect();
    let head = base.split("\n[[ships]]").next().unwrap_or(base);
    let mut out = String::with_capacity(head.len() + ships * 100);
    out.push_str(head.trim_end());
    out.push('\n');
    let per_side = (ships as f64).sqrt().ceil() as usize;
    let pitch = side_m / per_side as f64;
    for i in 0..ships {
        let (col, row) = (i % per_side, i / per_side);
        let x = -side_m / 2.0 + pitch * (col as f64 + 0.2 + 0.6 * unit(i, 1));
        let y = -side_m / 2.0 + pitch * (row as f64 + 0.2 + 0.6 * unit(i, 2));
        let heading = std::f64::consts::PI * (2.0 * unit(i, 3) - 1.0);
        let helm = if i % 8 == 3 { 0.3 * (2.0 * unit(i, 4) - 1.0) } else { 0.0 };
        let sail = 0.4 + 0.6 * unit(i, 5);
        out.push_str(&format!(
            "\n[[ships]]\nclass = \"{}\"\nx_m = {x:.1}\ny_m = {y:.1}\nheading_rad = {heading:.3}\nhelm = {helm:.2}\nsail = {sail:.2}\n",
            classes[i % classes.len()]
        ));
    }
    swell_shared::scene::parse(&out, "generated").context("the generated scene does not parse")?;
    Ok(out)
}

/// `swell-report fleet-scene`.
pub fn write_fleet_scene(a: &FleetSceneArgs) -> anyhow::Result<Value> {
    let base = std::fs::read_to_string(&a.scene).with_context(|| format!("reading {}", a.scene.display()))?;
    let text = fleet_scene(&base, a.ships, a.side_m)?;
    std::fs::write(&a.out, &text).with_context(|| format!("writing {}", a.out.display()))?;
    Ok(json!({"scene": a.out, "ships": a.ships, "side_m": a.side_m, "bytes": text.len()}))
}

/// Tick figures of the status lines whose `clients` is `clients` (all of them if `None`),
/// after the first `skip`.
pub fn tick_figures(lines: &[Value], clients: Option<u64>, skip: usize) -> Value {
    let sel: Vec<&Value> = lines
        .iter()
        .filter(|l| l.get("tick_mean_ms").is_some())
        .filter(|l| clients.is_none_or(|c| l["clients"].as_u64() == Some(c)))
        .skip(skip)
        .collect();
    let f = |k: &str| sel.iter().filter_map(|l| l[k].as_f64()).collect::<Vec<_>>();
    let means = f("tick_mean_ms");
    let maxes = f("tick_max_ms");
    // Every tick of the selected seconds (a status line lists its window's ticks).
    let every =
        |k: &str| sel.iter().filter_map(|l| l[k].as_array()).flatten().filter_map(Value::as_f64).collect::<Vec<_>>();
    let (ticks, cpu) = (every("tick_ms"), every("tick_cpu_ms"));
    json!({
        "seconds": sel.len(),
        "tick_mean_ms": (!means.is_empty()).then(|| means.iter().sum::<f64>() / means.len() as f64),
        "ticks": ticks.len(),
        "tick_p50_ms": crate::soak::percentile(ticks.clone(), 0.5),
        "tick_p99_ms": crate::soak::percentile(ticks.clone(), 0.99),
        "tick_cpu_p99_ms": crate::soak::percentile(cpu, 0.99),
        "tick_p99_ms_upper": crate::soak::percentile(maxes.clone(), 0.99),
        "tick_max_ms": maxes.iter().copied().reduce(f64::max),
        "tick_late_max_ms": f("tick_late_ms").into_iter().fold(None, |m: Option<f64>, v| Some(m.map_or(v, |m| m.max(v)))),
        "ticks_skipped": f("ticks_skipped").iter().sum::<f64>(),
        "ships": sel.last().and_then(|l| l["ships"].as_array()).map(Vec::len),
    })
}

/// Runs `swell-client swarm` against `server`; its summary and the wall time.
pub fn swarm(
    client: &Path,
    server: &ServerProc,
    clients: usize,
    duration_s: f64,
    ramp_ms: f64,
) -> anyhow::Result<Value> {
    let out = Command::new(client)
        .args(["swarm", "--connect", &server.addr.to_string(), "--cert"])
        .arg(&server.cert)
        .args(["--clients", &clients.to_string(), "--duration", &duration_s.to_string()])
        .args(["--ramp-ms", &ramp_ms.to_string(), "--json"])
        .stderr(Stdio::inherit())
        .output()
        .with_context(|| format!("running {}", client.display()))?;
    anyhow::ensure!(out.status.success(), "the swarm failed: {}", String::from_utf8_lossy(&out.stdout));
    let text = String::from_utf8_lossy(&out.stdout);
    let last = text.lines().rev().find(|l| l.contains("\"summary\"")).context("the swarm printed no summary")?;
    Ok(serde_json::from_str::<Value>(last)?["summary"].clone())
}

/// `swell-report scale`.
pub fn run(a: &ScaleArgs) -> anyhow::Result<Value> {
    let server_bin = a.server.clone().map_or_else(|| beside("swell-server"), Ok)?;
    let client_bin = a.client.clone().map_or_else(|| beside("swell-client"), Ok)?;
    let dir = a.dir.clone().unwrap_or_else(|| std::env::temp_dir().join(format!("swell-scale-{}", std::process::id())));
    std::fs::create_dir_all(&dir)?;
    let base = std::fs::read_to_string(&a.scene).with_context(|| format!("reading {}", a.scene.display()))?;
    let scene = dir.join("scene.toml");
    std::fs::write(&scene, fleet_scene(&base, a.ships, a.side_m)?)?;
    let max = (a.clients + 16).to_string();
    let server = ServerProc::start(&server_bin, &scene, &dir, &["--max-clients", &max, "--max-clients-per-ip", &max])?;
    std::thread::sleep(Duration::from_secs_f64(a.idle_s + 1.0));
    let idle_lines = server.lines().len();
    let started = Instant::now();
    let summary = swarm(&client_bin, &server, a.clients, a.duration_s, a.ramp_ms)?;
    let swarm_wall_s = started.elapsed().as_secs_f64();
    let lines = server.lines();
    let idle = tick_figures(&lines[..idle_lines], Some(0), 1);
    // The seconds with the most clients on (every client, unless some were refused).
    let most = lines.iter().filter_map(|l| l["clients"].as_u64()).max().unwrap_or(0);
    let loaded = tick_figures(&lines, Some(most), 0);
    let cost = match (idle["tick_mean_ms"].as_f64(), loaded["tick_mean_ms"].as_f64()) {
        (Some(i), Some(l)) if most > 0 => Some((l - i) / most as f64),
        _ => None,
    };
    Ok(json!({
        "ships_in_scene": a.ships,
        "side_m": a.side_m,
        "clients": a.clients,
        "clients_on_at_most": most,
        "idle": idle,
        "loaded": loaded,
        "cost_ms_per_client_per_tick": cost,
        "swarm_wall_s": swarm_wall_s,
        "swarm": summary,
    }))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_generated_fleet_parses_with_every_ship_inside_its_square() {
        let base = include_str!("../../scenes/fleet.toml");
        let text = fleet_scene(base, 1_000, 6_400.0).unwrap();
        let s = swell_shared::scene::parse(&text, "g").unwrap();
        assert_eq!(s.ships.len(), 1_000);
        assert!(s.ships.iter().all(|p| p.x_m.abs() <= 3_200.0 && p.y_m.abs() <= 3_200.0));
        assert_eq!(text, fleet_scene(base, 1_000, 6_400.0).unwrap(), "not the same file twice");
        assert!(fleet_scene(base, 0, 100.0).unwrap_err().to_string().contains("--ships 0"));
        assert!(fleet_scene(base, 10, f64::NAN).unwrap_err().to_string().contains("--side-m"));
    }

    #[test]
    fn the_tick_percentiles_are_of_every_listed_tick_of_the_selected_seconds() {
        // Three seconds with 2 clients, of ten ticks each (1 to 30 ms, one each), and one
        // second with 1 client whose ticks would lift every figure if it were counted.
        let mut lines: Vec<Value> = (0..3)
            .map(|s| {
                let ms: Vec<f64> = (1..=10).map(|i| f64::from(s * 10 + i)).collect();
                let cpu: Vec<f64> = ms.iter().map(|m| m / 2.0).collect();
                let mean = ms.iter().sum::<f64>() / 10.0;
                json!({"clients": 2, "tick_mean_ms": mean, "tick_max_ms": ms[9], "tick_ms": ms, "tick_cpu_ms": cpu})
            })
            .collect();
        lines.push(json!({"clients": 1, "tick_mean_ms": 500.0, "tick_max_ms": 900.0, "tick_ms": [900.0], "tick_cpu_ms": [900.0]}));
        let t = tick_figures(&lines, Some(2), 0);
        assert_eq!(t["ticks"], 30);
        // Of 30 sorted ticks, the p99 is at index round(29 * 0.99) = 29 and the p50 at 15.
        assert_eq!(t["tick_p99_ms"], 30.0);
        assert_eq!(t["tick_p50_ms"], 16.0);
        assert_eq!(t["tick_cpu_p99_ms"], 15.0);
        assert_eq!(t["tick_p99_ms_upper"], 30.0);
        assert_eq!(t["seconds"], 3);
        // Skipping the first second leaves twenty ticks, 11 to 30 ms.
        let t = tick_figures(&lines, Some(2), 1);
        assert_eq!((t["ticks"].as_u64(), t["tick_p50_ms"].as_f64()), (Some(20), Some(21.0)));
        // Lines without lists (an older server) give no percentiles, and the upper bound.
        let old: Vec<Value> =
            (0..5).map(|i| json!({"clients": 2, "tick_mean_ms": 1.0, "tick_max_ms": f64::from(i)})).collect();
        let t = tick_figures(&old, Some(2), 0);
        assert_eq!(
            (t["ticks"].as_u64(), t["tick_p99_ms"].is_null(), t["tick_p99_ms_upper"].as_f64()),
            (Some(0), true, Some(4.0))
        );
    }
}

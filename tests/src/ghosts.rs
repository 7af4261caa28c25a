//! `swell-report ghosts`: the ghost attack of issue #14, measured. Each run starts a real
//! `swell-server --json` on the scene, takes its tick calm, runs `swell-report attack --kind
//! ghosts` (connect, Hello and vanish, `--count` cycles, `--parallel` at once) at the lowest
//! CPU priority, and then checks what the attack left: the world's ships against the scene's,
//! no client, and the time a new client waits for its Welcome. It reports the tick mean calm
//! and during the attack, each the median of the server's per-second windows, and their
//! ratio; over several runs, how many stayed within 20%.
//!
//! The CI test of the open ocean (`tests/tests/attack.rs`) runs one run of this. The fleet's
//! figure (the bound of 20% on a tick that is real work) is a report, not a test: on
//! a shared 2-core machine one calm run's windows alone spread by 30 to 60%, so a single run
//! says little, and the figure is the count over several (REPORT.md "Attacks").

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::Duration;

use anyhow::Context;
use serde_json::{json, Value};

use crate::server_proc::{beside, ServerProc};

/// How `swell-report ghosts` runs.
#[derive(clap::Args, Debug, Clone)]
pub struct GhostsArgs {
    /// The scene.
    #[arg(long, default_value = "scenes/fleet.toml")]
    pub scene: PathBuf,
    /// Runs, each on a fresh server.
    #[arg(long, default_value_t = 8)]
    pub runs: usize,
    /// Cycles of connect, Hello and vanish in a run.
    #[arg(long, default_value_t = 2_000)]
    pub count: usize,
    /// Ghosts at once.
    #[arg(long, default_value_t = 8)]
    pub parallel: usize,
    /// The swell-server binary (default: the one beside this binary).
    #[arg(long)]
    pub server: Option<PathBuf>,
}

/// The calm seconds before the attack. Five windows (less the first, which holds the start)
/// and three after it: with two or three, one noisy second moved the calm median by 10 to 30%.
const CALM_BEFORE: Duration = Duration::from_secs(6);
/// After the attack, until the world is looked at: a session this short earns no grace, so its
/// ship goes at the next tick; the margin is for the last closes to arrive.
const SETTLE: Duration = Duration::from_millis(1500);
/// After the join, the calm windows that follow the attack.
const CALM_AFTER: Duration = Duration::from_millis(3500);
/// Most runs.
pub const MAX_RUNS: usize = 100;

fn median(v: Vec<f64>) -> Option<f64> {
    crate::soak::percentile(v, 0.5)
}

fn ships(line: &Value) -> usize {
    line["ships"].as_array().map_or(0, Vec::len)
}

/// `exe attack ...` at nice 19 (it stands for hosts elsewhere on the network; on 2 cores it
/// would otherwise take the server's share, while the server's own work for the attack, its
/// handshakes included, still counts); its JSON line.
fn attack(exe: &Path, server: &ServerProc, args: &[&str]) -> anyhow::Result<Value> {
    let out = Command::new("nice")
        .args(["-n", "19"])
        .arg(exe)
        .args(["attack", "--connect", &server.addr.to_string(), "--cert"])
        .arg(&server.cert)
        .args(args)
        .stderr(Stdio::inherit())
        .output()
        .with_context(|| format!("running {} attack", exe.display()))?;
    let text = String::from_utf8_lossy(&out.stdout);
    anyhow::ensure!(out.status.success(), "the attacker failed: {text}");
    Ok(serde_json::from_str(text.lines().last().context("the attacker printed nothing")?)?)
}

/// One run on a fresh server in `dir`.
pub fn run_once(server_bin: &Path, exe: &Path, a: &GhostsArgs, dir: &Path) -> anyhow::Result<Value> {
    std::fs::create_dir_all(dir)?;
    let server = ServerProc::start(server_bin, &a.scene, dir, &[])?;
    std::thread::sleep(CALM_BEFORE);
    let scene_ships = ships(&server.last().context("the server printed no status line")?);
    let field = |key: &str, from: usize, to: usize| -> Vec<f64> {
        let lines = server.lines();
        lines[from.min(lines.len())..to.min(lines.len())].iter().filter_map(|l| l[key].as_f64()).collect()
    };
    // Calm: the windows before the attack (less the first) and those after it; during: the
    // windows wholly inside it (each line reports the second before it).
    let before_to = server.lines().len();
    let (count, parallel) = (a.count.to_string(), a.parallel.to_string());
    let ghosts = attack(exe, &server, &["--kind", "ghosts", "--count", &count, "--parallel", &parallel])?;
    let during_to = server.lines().len();
    std::thread::sleep(SETTLE);
    let last = server.last().context("the server printed no status line")?;
    let join = attack(exe, &server, &["--kind", "connection-flood", "--count", "1", "--seconds", "0.1"])?;
    std::thread::sleep(CALM_AFTER);
    let calm = [field("tick_mean_ms", 1, before_to), field("tick_mean_ms", during_to + 2, usize::MAX)].concat();
    let calm_cpu =
        [field("tick_cpu_mean_ms", 1, before_to), field("tick_cpu_mean_ms", during_to + 2, usize::MAX)].concat();
    let during = field("tick_mean_ms", before_to + 1, during_to);
    let during_cpu = field("tick_cpu_mean_ms", before_to + 1, during_to);
    let (calm_ms, during_ms) = (median(calm.clone()), median(during.clone()));
    let ratio = calm_ms.zip(during_ms).map(|(c, d)| d / c);
    Ok(json!({
        "attack": ghosts,
        "scene_ships": scene_ships,
        "ships_after": ships(&last),
        "clients_after": last["clients"],
        "welcomed_after": join["welcomed"],
        "join_s": join["seconds"],
        "calm_ms": calm,
        "during_ms": during,
        "calm_cpu_ms": calm_cpu,
        "during_cpu_ms": during_cpu,
        "tick_mean_calm_ms": calm_ms,
        "tick_mean_during_ms": during_ms,
        "tick_cpu_mean_calm_ms": median(calm_cpu),
        "tick_cpu_mean_during_ms": median(during_cpu),
        "ratio": ratio,
    }))
}

/// `swell-report ghosts`: `--runs` runs, each printed to stderr as it ends; the summary.
pub fn run(a: &GhostsArgs) -> anyhow::Result<Value> {
    anyhow::ensure!((1..=MAX_RUNS).contains(&a.runs), "--runs {}: must be from 1 to {MAX_RUNS}", a.runs);
    anyhow::ensure!((1..=1_000_000).contains(&a.count), "--count {}: must be from 1 to 1000000", a.count);
    anyhow::ensure!((1..=256).contains(&a.parallel), "--parallel {}: must be from 1 to 256", a.parallel);
    let server_bin = a.server.clone().map_or_else(|| beside("swell-server"), Ok)?;
    let exe = std::env::current_exe()?;
    let root = std::env::temp_dir().join(format!("swell-ghosts-{}", std::process::id()));
    let mut runs = Vec::with_capacity(a.runs);
    for i in 0..a.runs {
        let r = run_once(&server_bin, &exe, a, &root.join(i.to_string()))?;
        eprintln!("run {}: {r}", i + 1);
        runs.push(r);
    }
    let _ = std::fs::remove_dir_all(&root);
    let ratios: Vec<f64> = runs.iter().filter_map(|r| r["ratio"].as_f64()).collect();
    let within = ratios.iter().filter(|&&r| r <= 1.2).count();
    let conserved = runs.iter().all(|r| r["ships_after"] == r["scene_ships"] && r["clients_after"] == 0);
    let max_join = runs.iter().filter_map(|r| r["join_s"].as_f64()).reduce(f64::max);
    Ok(json!({
        "scene": a.scene,
        "runs": runs,
        "ratios": ratios,
        "within_20_percent": within,
        "median_ratio": median(ratios.clone()),
        "max_ratio": ratios.iter().copied().reduce(f64::max),
        "ships_conserved": conserved,
        "max_join_s": max_join,
    }))
}

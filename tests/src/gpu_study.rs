//! Study 8, GPU against CPU: the real `swell-client gpu-check --json`, `swell-client
//! ewave-bench --json` where the client has it, and GPU time per pass from an offscreen
//! frame's `--bench-frames --json` (timestamp queries), run as subprocesses so that
//! this crate never links wgpu. With no adapter the study says so, with the client's own
//! error, and measures nothing.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Instant;

use serde_json::{json, Value};
use swell_shared::{SeaState, WorldTime};

use crate::study::{num, time_per_call, Plot, Series, Size, Study, Table};

/// The `swell-client` beside this executable (cargo puts a workspace's binaries together).
pub fn default_client() -> Option<PathBuf> {
    let exe = std::env::current_exe().ok()?;
    let dir = exe.parent()?;
    // Test binaries live one folder down, in deps/.
    [dir.to_path_buf(), dir.parent()?.to_path_buf()]
        .into_iter()
        .map(|d| d.join(format!("swell-client{}", std::env::consts::EXE_SUFFIX)))
        .find(|p| p.is_file())
}

/// Runs the client with `args`; `Ok(json)` on success, `Err(last stderr line)` otherwise.
fn client_json(client: &Path, args: &[&str]) -> Result<(Value, f64), String> {
    let runtime = std::env::temp_dir().join(format!("swell-report-xdg-{}", std::process::id()));
    let _ = std::fs::create_dir_all(&runtime);
    let mut cmd = Command::new(client);
    cmd.args(args);
    if std::env::var_os("XDG_RUNTIME_DIR").is_none() {
        cmd.env("XDG_RUNTIME_DIR", &runtime);
    }
    let start = Instant::now();
    let out = cmd.output();
    let wall = start.elapsed().as_secs_f64();
    let _ = std::fs::remove_dir_all(&runtime);
    let out = out.map_err(|e| format!("could not run {}: {e}", client.display()))?;
    if !out.status.success() {
        let err = String::from_utf8_lossy(&out.stderr);
        return Err(err.lines().rev().find(|l| !l.trim().is_empty()).unwrap_or("no message").trim().to_string());
    }
    let text = String::from_utf8_lossy(&out.stdout);
    let line = text.lines().rev().find(|l| l.trim_start().starts_with('{')).ok_or("no JSON on stdout")?;
    serde_json::from_str(line).map(|v| (v, wall)).map_err(|e| format!("bad JSON from the client: {e}"))
}

/// Whether the client has a subcommand (its `--help` succeeds).
fn has_subcommand(client: &Path, name: &str) -> bool {
    Command::new(client).args([name, "--help"]).output().is_ok_and(|o| o.status.success())
}

/// Runs the study on `scene` with `client` (None: not built).
pub fn run(scene: &Path, client: Option<&Path>, size: Size) -> anyhow::Result<Study> {
    let mut study = Study::new(
        "study8_gpu",
        "GPU against CPU",
        "the CPU cascades of swell-shared (the f32 FFT path tested against the direct sum in study 1)",
    );
    let world = swell_shared::scene::load(scene)?.world;
    let mut cpu = SeaState::new(world)?;
    let mut k = 0i64;
    let cpu_ms = time_per_call(size.pick(0.0, 0.2, 0.5), 3, || {
        k += 1;
        cpu.update(WorldTime::from_micros(k * 100_000));
    }) * 1e3;
    let mut table = Table::new(&format!("gpu-check on {}", scene.display()), &["band", "t s", "max |GPU - CPU| m"]);
    let mut timing = Table::new("Cost", &["what", "ms"]);
    timing.push(vec![json!("CPU cascade step, every band (this process, one thread)"), num(cpu_ms)]);
    let Some(client) = client else {
        study.notes.push(
            "no adapter measured: swell-client is not built beside swell-report (cargo build --release -p swell-client)"
                .into(),
        );
        study.tables.push(timing);
        return Ok(study);
    };
    let scene_arg = scene.to_string_lossy().into_owned();
    match client_json(client, &["gpu-check", "--scene", &scene_arg, "--json"]) {
        Err(e) => study.notes.push(format!("no adapter: swell-client gpu-check failed: {e}")),
        Ok((v, wall)) => {
            let adapter = v["adapter"].as_str().unwrap_or("unknown").to_string();
            study.notes.push(format!("Adapter: {adapter}."));
            let mut by_time: Vec<(f64, Series)> = Vec::new();
            for r in v["results"].as_array().into_iter().flatten() {
                let (band, t, err) = (
                    r["band"].as_f64().unwrap_or(f64::NAN),
                    r["time_s"].as_f64().unwrap_or(f64::NAN),
                    r["max_abs_err_m"].as_f64().unwrap_or(f64::NAN),
                );
                table.push(vec![num(band), num(t), num(err)]);
                let idx = match by_time.iter().position(|(tt, _)| *tt == t) {
                    Some(i) => i,
                    None => {
                        by_time.push((t, Series { name: format!("t = {t:e} s"), points: vec![] }));
                        by_time.len() - 1
                    }
                };
                by_time[idx].1.points.push((band, err.max(1e-12)));
            }
            timing.push(vec![
                json!(format!("swell-client gpu-check, whole command ({adapter}): device setup, 3 evaluations, 20 foam steps, CPU references")),
                num(wall * 1e3),
            ]);
            study.plots.push(Plot {
                title: format!("GPU against CPU cascades ({adapter})"),
                x_label: "band".into(),
                y_label: "max |GPU - CPU| displacement, m".into(),
                log_x: false,
                log_y: true,
                series: by_time.into_iter().map(|(_, s)| s).collect(),
            });
        }
    }
    if has_subcommand(client, "ewave-bench") {
        let n = size.pick("64", "256", "512");
        match client_json(client, &["ewave-bench", "--n", n, "--json"]) {
            Ok((v, _)) => {
                let mut bench = Table::new(&format!("swell-client ewave-bench --n {n} --json"), &["field", "value"]);
                if let Some(obj) = v.as_object() {
                    for (key, value) in obj {
                        bench.push(vec![json!(key), value.clone()]);
                    }
                }
                study.tables.push(bench);
            }
            Err(e) => study.notes.push(format!("swell-client ewave-bench failed: {e}")),
        }
    } else {
        study
            .notes
            .push("swell-client has no ewave-bench subcommand in this build: eWave on the GPU not measured.".into());
    }
    // Time per pass: one offscreen frame of the scene, then bench frames timed by the
    // client's timestamp queries (where the adapter has them).
    let frames = size.pick("2", "5", "10");
    let png = std::env::temp_dir().join(format!("swell-report-gpu-{}.png", std::process::id()));
    let png_arg = png.to_string_lossy().into_owned();
    let args = ["--offscreen", "--scene", &scene_arg, "--width", "480", "--height", "270", "--time", "30"];
    match client_json(client, &[&args[..], &["--out", &png_arg, "--bench-frames", frames, "--json"]].concat()) {
        Ok((v, _)) => {
            let mut passes = Table::new(
                &format!(
                    "GPU time per pass, 480 x 270, mean of {frames} frames ({})",
                    v["adapter"].as_str().unwrap_or("?")
                ),
                &["pass", "ms"],
            );
            match v["gpu_pass_ms"].as_object() {
                Some(obj) => {
                    for (pass, ms) in obj {
                        passes.push(vec![json!(pass), ms.clone()]);
                    }
                }
                None => study.notes.push("The adapter has no timestamp queries: no per-pass GPU times.".into()),
            }
            passes.push(vec![json!("whole frame (wall)"), v["frame_ms"].clone()]);
            study.tables.push(passes);
        }
        Err(e) => study.notes.push(format!("swell-client --offscreen --bench-frames failed: {e}")),
    }
    let _ = std::fs::remove_file(&png);
    study.tables.insert(0, table);
    study.tables.push(timing);
    Ok(study)
}

//! `swell-report ewave`: run an eWave scenario on the CPU reference and export its field.

use std::path::Path;

use anyhow::Context;
use serde_json::json;
use swell_shared::ewave::{explosion_scenario, kelvin_scenario, write_npy_f32};

/// Runs `scenario` ("kelvin" or "explosion") on an `n x n` grid, writes `out/height.npy` and
/// `out/meta.json`, and returns the measured figures.
pub fn run(scenario: &str, n: usize, out: &Path) -> anyhow::Result<serde_json::Value> {
    if !(n.is_power_of_two() && (64..=2048).contains(&n)) {
        anyhow::bail!("--n {n}: must be a power of two from 64 to 2048");
    }
    let started = std::time::Instant::now();
    let r = match scenario {
        "kelvin" => {
            if n < 512 {
                anyhow::bail!("--n {n}: the Kelvin scenario needs n >= 512 (64 wavelengths across)");
            }
            kelvin_scenario(n)
        }
        "explosion" => explosion_scenario(n),
        other => anyhow::bail!("--scenario {other}: expected kelvin or explosion"),
    };
    let seconds = started.elapsed().as_secs_f64();
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    write_npy_f32(out.join("height.npy"), &r.height, r.n, r.n)?;
    let metrics: Vec<_> = r
        .metrics
        .iter()
        .map(|m| json!({ "name": m.name, "value": m.value, "expected": m.expected, "unit": m.unit }))
        .collect();
    let meta = json!({
        "scenario": r.name,
        "n": r.n,
        "dx_m": r.dx,
        "origin_cells": r.origin,
        "origin_m": [r.origin[0] as f64 * r.dx, r.origin[1] as f64 * r.dx],
        "layout": "float32, row-major: row = y (north), column = x (east); cell (i, j) at origin + (j, i) dx",
        "steps_run": r.steps_run,
        "metrics": metrics,
    });
    std::fs::write(out.join("meta.json"), serde_json::to_string_pretty(&meta)?)?;
    Ok(
        json!({ "scenario": r.name, "n": r.n, "steps_run": r.steps_run, "wall_s_including_setup": seconds, "metrics": metrics }),
    )
}

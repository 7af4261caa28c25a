//! eWave on the GPU (`shaders/ewave.wgsl`, f32) against the CPU reference
//! (`swell_shared::ewave::EwaveSolver`, f64), through `swell-client ewave-bench --json`: a
//! moving hull with the grid following it by whole cells, and explosions injected at once,
//! inside a step and late, with a recentring mid-run. Runs on whatever adapter wgpu finds
//! (lavapipe in CI); with none it fails (it never skips): install a Vulkan driver
//! (`apt-get install mesa-vulkan-drivers` gives lavapipe).

use std::process::Command;

fn bench(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_swell-client"))
        .arg("ewave-bench")
        .args(args)
        .env("XDG_RUNTIME_DIR", std::env::temp_dir())
        .output()
        .unwrap()
}

fn agreement(scenario: &str) -> serde_json::Value {
    let out = bench(&["--n", "128", "--steps", "40", "--scenario", scenario, "--json"]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "ewave-bench failed (is a Vulkan driver installed?): {stderr}");
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    eprintln!("{v}");
    let a = &v["agreement"];
    let get = |k: &str| a[k].as_f64().unwrap_or_else(|| panic!("no {k} in {v}"));
    // The run made waves, foam and moved the grid, so the comparison means something.
    assert!(get("height_max_m") > 0.1, "no waves to compare: {v}");
    assert!(get("foam_max") > 0.01, "no foam to compare: {v}");
    assert!(v["recentres"].as_u64().unwrap() >= 1, "no recentring: {v}");
    assert_eq!(v["origin"], v["gpu_origin"], "the grids moved differently");
    // The bound of the issue: 1e-4 of the field's maximum, for h and for (Dx, Dy).
    assert!(get("height_rel") < 1e-4, "max|h_gpu - h_cpu| / max|h_cpu| = {:e} (allowed 1e-4)", get("height_rel"));
    assert!(
        get("displacement_rel") < 1e-4,
        "max|D_gpu - D_cpu| / max|D_cpu| = {:e} (allowed 1e-4)",
        get("displacement_rel")
    );
    // Foam is an energy in [0, 1]: the same 1e-4, absolute.
    assert!(get("foam_abs") < 1e-4, "max|foam_gpu - foam_cpu| = {:e} (allowed 1e-4)", get("foam_abs"));
    v
}

#[test]
fn gpu_ewave_matches_the_cpu_reference_for_a_moving_hull_with_the_grid_following() {
    agreement("kelvin");
}

#[test]
fn gpu_ewave_matches_the_cpu_reference_for_explosions_now_in_step_and_late() {
    agreement("explosion");
}

#[test]
fn ewave_bench_rejects_bad_sizes_with_a_clear_error() {
    for (args, needle) in [(["--n", "100"], "--n 100"), (["--steps", "0"], "--steps 0")] {
        let out = bench(&args);
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{stderr}");
        assert!(stderr.contains(needle), "error should name {needle}: {stderr}");
    }
}

//! Every WGSL file in `shaders/` parses and validates (naga, no GPU needed), and the GPU sea
//! equals the CPU sea on a real adapter (software Vulkan in CI).

use std::path::PathBuf;
use std::process::Command;

fn shaders() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../shaders")
}

#[test]
fn every_shader_parses_and_validates() {
    let mut count = 0;
    for entry in std::fs::read_dir(shaders()).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_none_or(|e| e != "wgsl") {
            continue;
        }
        let src = std::fs::read_to_string(&path).unwrap();
        let module = naga::front::wgsl::parse_str(&src)
            .unwrap_or_else(|e| panic!("{}: {}", path.display(), e.emit_to_string(&src)));
        naga::valid::Validator::new(naga::valid::ValidationFlags::all(), naga::valid::Capabilities::all())
            .validate(&module)
            .unwrap_or_else(|e| panic!("{}: {}", path.display(), e.emit_to_string(&src)));
        count += 1;
    }
    assert!(count >= 1, "no shaders found in {}", shaders().display());
}

/// `swell-client gpu-check --json` on a shipped scene. Runs on whatever adapter wgpu finds;
/// with none it fails (it never skips): install a Vulkan driver (`apt-get install
/// mesa-vulkan-drivers` gives lavapipe).
fn gpu_check(scene: &str) -> serde_json::Value {
    let scene = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join(format!("../scenes/{scene}.toml"));
    let out = Command::new(env!("CARGO_BIN_EXE_swell-client"))
        .args(["gpu-check", "--json", "--scene"])
        .arg(&scene)
        .env("XDG_RUNTIME_DIR", std::env::temp_dir())
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "gpu-check failed (is a Vulkan driver installed?): {stderr}");
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    eprintln!("{v}");
    v
}

#[test]
fn gpu_sea_matches_the_cpu_sea() {
    let v = gpu_check("open_ocean");
    let results = v["results"].as_array().unwrap();
    assert_eq!(results.len(), 12, "4 bands x 3 times");
    for r in results {
        let e = r["max_abs_err_m"].as_f64().unwrap();
        assert!(
            e < 1e-3,
            "band {} at t = {} s: |GPU - CPU| = {e} m (allowed 1e-3) on {}",
            r["band"],
            r["time_s"],
            v["adapter"]
        );
    }
}

#[test]
fn gpu_foam_matches_the_cpu_reference_on_a_breaking_sea() {
    let v = gpu_check("storm");
    let foam = v["foam"].as_array().unwrap();
    let most = foam.iter().map(|f| f["max_energy"].as_f64().unwrap()).fold(0.0, f64::max);
    assert!(most > 0.05, "the storm raised no foam to compare: {v}");
    for f in foam {
        // f32 Jacobians through two FFT paths, 20 steps: energy agrees to 1e-3 of its range.
        let e = f["max_abs_err"].as_f64().unwrap();
        assert!(e < 1e-3, "band {}: |GPU - CPU| foam = {e} (allowed 1e-3)", f["band"]);
    }
}

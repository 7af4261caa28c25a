//! The window under Xvfb: the client opens, renders frames on a real adapter and exits
//! cleanly on `--frames N`. Needs `xvfb-run` (Debian's xvfb) and a Vulkan driver; it fails
//! without them, it never skips.

use std::process::Command;

#[test]
fn window_opens_renders_and_exits_on_a_frame_limit() {
    let out = Command::new("xvfb-run")
        .args(["-a", "-s", "-screen 0 1280x800x24"])
        .arg(env!("CARGO_BIN_EXE_swell-client"))
        .args(["--frames", "3", "--json"])
        .env("XDG_RUNTIME_DIR", std::env::temp_dir())
        .output()
        .expect("xvfb-run (apt-get install xvfb) is needed for the window test");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "the window client failed: {stderr}");
    let stdout = String::from_utf8_lossy(&out.stdout);
    let last = stdout.lines().last().expect("output");
    let v: serde_json::Value = serde_json::from_str(last).unwrap_or_else(|e| panic!("{e}: {stdout}"));
    assert_eq!(v["frames"], 3, "{v}");
    assert!(v["frame_ms"].as_f64().unwrap() > 0.0);
    assert!(stderr.contains("window 1280x720"), "{stderr}");
}

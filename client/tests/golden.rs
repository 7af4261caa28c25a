//! Golden images on a real adapter (lavapipe in CI): offscreen frames of a few scenes and sun
//! angles against committed PNGs, by mean absolute error. On failure the actual and the
//! difference images are written beside the golden ones (`*.actual.png`, `*.diff.png`).

use std::path::Path;
use std::process::Command;

mod common;

use common::{mean_error, read_png, root};

fn write_png(path: &Path, rgba: &[u8], w: u32, h: u32) {
    let mut enc = png::Encoder::new(std::io::BufWriter::new(std::fs::File::create(path).unwrap()), w, h);
    enc.set_color(png::ColorType::Rgba);
    enc.set_depth(png::BitDepth::Eight);
    enc.write_header().unwrap().write_image_data(rgba).unwrap();
}

/// Mean absolute error per channel (0-255) allowed: the frames are deterministic on one
/// driver; this leaves room for another LLVM's rounding, not for a changed picture.
const MAX_MEAN_ERROR: f64 = 1.5;

fn check(name: &str, scene: &str, time: &str, sun: &str) {
    let golden = root().join(format!("client/tests/golden/{name}.png"));
    let actual = golden.with_extension("actual.png");
    let out = Command::new(env!("CARGO_BIN_EXE_swell-client"))
        .args(["--offscreen", "--scene"])
        .arg(root().join(format!("scenes/{scene}.toml")))
        .args(["--time", time, "--width", "192", "--height", "108", "--sun-elevation-deg", sun, "--out"])
        .arg(&actual)
        .env("XDG_RUNTIME_DIR", std::env::temp_dir())
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "offscreen render failed (is a Vulkan driver installed?): {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let (want, w, h) = read_png(&golden);
    let (got, gw, gh) = read_png(&actual);
    assert_eq!((w, h), (gw, gh));
    let mut diff = vec![255u8; got.len()];
    let mut sum = 0u64;
    for (i, (a, b)) in got.iter().zip(&want).enumerate() {
        if i % 4 != 3 {
            let d = a.abs_diff(*b);
            sum += d as u64;
            diff[i] = d.saturating_mul(8);
        }
    }
    let mean = sum as f64 / (w * h * 3) as f64;
    if mean > MAX_MEAN_ERROR {
        write_png(&golden.with_extension("diff.png"), &diff, w, h);
        panic!(
            "{name}: mean error {mean:.3} (allowed {MAX_MEAN_ERROR}); see {} and the .diff.png beside it",
            actual.display()
        );
    }
    let _ = std::fs::remove_file(&actual);
}

#[test]
fn open_ocean_sun_25() {
    check("open_ocean_sun25", "open_ocean", "100", "25");
}

#[test]
fn storm_sun_12() {
    check("storm_sun12", "storm", "100", "12");
}

#[test]
fn harbor_battle_sun_60() {
    check("harbor_battle_sun60", "harbor_battle", "3600", "60");
}

#[test]
fn a_changed_picture_fails() {
    // The metric can fail: another time of the same scene is far from the golden frame.
    let golden = root().join("client/tests/golden/open_ocean_sun25.png");
    let other = std::env::temp_dir().join(format!("swell-golden-other-{}.png", std::process::id()));
    let out = Command::new(env!("CARGO_BIN_EXE_swell-client"))
        .args(["--offscreen", "--scene"])
        .arg(root().join("scenes/open_ocean.toml"))
        .args(["--time", "130", "--width", "192", "--height", "108", "--sun-elevation-deg", "25", "--out"])
        .arg(&other)
        .env("XDG_RUNTIME_DIR", std::env::temp_dir())
        .output()
        .unwrap();
    assert!(out.status.success());
    let ((a, ..), (b, ..)) = (read_png(&golden), read_png(&other));
    let mean = mean_error(&a, &b);
    assert!(
        mean > 2.0 * MAX_MEAN_ERROR,
        "a different frame is within {mean:.3} of the golden one: the metric cannot fail"
    );
    let _ = std::fs::remove_file(other);
}

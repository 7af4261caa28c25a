//! The window under Xvfb: the client opens, renders frames on a real adapter, exits cleanly
//! on `--frames N`, and the last frame it presented (read back from the surface texture by
//! `--save-frame`) shows sky above the horizon, waves below it and the player's ship ahead of
//! the follow camera. Needs `xvfb-run` (Debian's xvfb) and a Vulkan driver; it fails without
//! them, it never skips.

use std::process::Command;

mod common;

/// Frames drawn. On lavapipe a 1280 x 720 frame takes seconds (the first one longest), so the
/// session's clock sync and first snapshots are in by the third and the player's ship is in
/// it; a driver that draws frames in milliseconds may need more.
const FRAMES: u64 = 3;

/// The mean and the standard deviation of luma (0-255) and the mean red and blue of the
/// pixels in the box of fractions `[x0, x1) x [y0, y1)` of the frame.
fn region(rgba: &[u8], w: u32, h: u32, (x0, x1): (f64, f64), (y0, y1): (f64, f64)) -> [f64; 4] {
    let (mut n, mut s, mut s2, mut r, mut b) = (0.0, 0.0, 0.0, 0.0, 0.0);
    for y in (y0 * f64::from(h)) as u32..(y1 * f64::from(h)) as u32 {
        for x in (x0 * f64::from(w)) as u32..(x1 * f64::from(w)) as u32 {
            let p = &rgba[((y * w + x) * 4) as usize..][..3];
            let l = 0.2126 * f64::from(p[0]) + 0.7152 * f64::from(p[1]) + 0.0722 * f64::from(p[2]);
            (n, s, s2, r, b) = (n + 1.0, s + l, s2 + l * l, r + f64::from(p[0]), b + f64::from(p[2]));
        }
    }
    let mean = s / n;
    [mean, (s2 / n - mean * mean).max(0.0).sqrt(), r / n, b / n]
}

/// Hull-coloured pixels (painted wood: red well above blue, where sky and sea are blue or
/// grey) in the box of fractions `[x0, x1) x [y0, y1)`.
fn hull_pixels(rgba: &[u8], w: u32, h: u32, (x0, x1): (f64, f64), (y0, y1): (f64, f64)) -> usize {
    let mut n = 0;
    for y in (y0 * f64::from(h)) as u32..(y1 * f64::from(h)) as u32 {
        for x in (x0 * f64::from(w)) as u32..(x1 * f64::from(w)) as u32 {
            let p = &rgba[((y * w + x) * 4) as usize..][..3];
            n += usize::from(i32::from(p[0]) > i32::from(p[2]) + HULL_RED_OVER_BLUE);
        }
    }
    n
}

/// Red over blue (levels) of a hull pixel.
const HULL_RED_OVER_BLUE: i32 = 12;

/// Regions of the follow camera's frame, as fractions of its width and height: the camera
/// looks 0.2 rad down with a 50-degree field, so the horizon is at 28% of the height; the
/// panel covers the left quarter, the scene's other ships' rigging the sky on the right.
/// The sky: 27% to 44% of the width, 3% to 20% of the height.
const SKY: ((f64, f64), (f64, f64)) = ((0.27, 0.44), (0.03, 0.2));
/// The sea: 60% to 95% of the width, 60% to 95% of the height.
const SEA: ((f64, f64), (f64, f64)) = ((0.6, 0.95), (0.6, 0.95));
/// The player's ship, 2.2 lengths + 20 m ahead of the eye and below it: about the centre.
const SHIP: ((f64, f64), (f64, f64)) = ((0.4, 0.6), (0.35, 0.75));
/// The sea below the ship: its columns, 80% to 95% of the height.
const BELOW: ((f64, f64), (f64, f64)) = ((0.4, 0.6), (0.8, 0.95));

/// Checks that a frame shows a bright, even sky (the sun's haze makes it grey as often as
/// blue), a darker, blue-ish sea with waves (its luma varies) and a ship about the centre;
/// the reasons where it does not.
fn sky_sea_and_ship(rgba: &[u8], w: u32, h: u32) -> Result<String, String> {
    let [sky, sky_sd, sky_r, sky_b] = region(rgba, w, h, SKY.0, SKY.1);
    let [sea, sea_sd, sea_r, sea_b] = region(rgba, w, h, SEA.0, SEA.1);
    let hull = hull_pixels(rgba, w, h, SHIP.0, SHIP.1);
    // The hull-coloured pixels of the sea below the ship (a warm sun's glints), scaled to the
    // ship's box: a ship is what stands well above that.
    let area = |r: ((f64, f64), (f64, f64))| (r.0 .1 - r.0 .0) * (r.1 .1 - r.1 .0);
    let glints = hull_pixels(rgba, w, h, BELOW.0, BELOW.1) as f64 * area(SHIP) / area(BELOW);
    let need = (3.0 * glints).max(200.0);
    let seen = format!(
        "sky luma {sky:.1} (sd {sky_sd:.1}, red {sky_r:.1}, blue {sky_b:.1}); sea luma {sea:.1} (sd {sea_sd:.1}, \
         red {sea_r:.1}, blue {sea_b:.1}); {hull} hull pixels about the centre (the sea's glints: {glints:.0} in \
         as much sea)"
    );
    let problems = [
        (sky > 100.0, "the sky is not bright"),
        (sky_sd < 15.0, "the sky is not even"),
        (sea < sky - 20.0, "the sea is not darker than the sky"),
        (sea_sd > 3.0, "the sea has no waves (flat luma)"),
        (sea_b > sea_r, "the sea is not blue-ish"),
        (hull as f64 >= need, "no ship about the centre"),
    ];
    match problems.iter().filter(|(ok, _)| !ok).map(|(_, why)| *why).collect::<Vec<_>>() {
        p if p.is_empty() => Ok(seen),
        p => Err(format!("{}: {seen}", p.join(", "))),
    }
}

#[test]
fn window_opens_renders_and_exits_on_a_frame_limit() {
    let png = std::env::temp_dir().join(format!("swell-window-{}.png", std::process::id()));
    let out = Command::new("xvfb-run")
        .args(["-a", "-s", "-screen 0 1280x800x24"])
        .arg(env!("CARGO_BIN_EXE_swell-client"))
        .args(["--frames", &FRAMES.to_string(), "--json", "--save-frame"])
        .arg(&png)
        .env("XDG_RUNTIME_DIR", std::env::temp_dir())
        .output()
        .expect("xvfb-run (apt-get install xvfb) is needed for the window test");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "the window client failed: {stderr}");
    let stdout = String::from_utf8_lossy(&out.stdout);
    let last = stdout.lines().last().expect("output");
    let v: serde_json::Value = serde_json::from_str(last).unwrap_or_else(|e| panic!("{e}: {stdout}"));
    assert_eq!(v["frames"], FRAMES, "{v}");
    assert!(v["frame_ms"].as_f64().unwrap() > 0.0);
    assert!(stderr.contains("window 1280x720"), "{stderr}");
    let (rgba, w, h) = common::read_png(&png);
    assert_eq!((w, h), (1280, 720));
    let seen = sky_sea_and_ship(&rgba, w, h).unwrap_or_else(|e| panic!("the saved frame ({}): {e}", png.display()));
    println!("{seen}");

    // The checks can fail: the same frame with the ship's box painted over by the sea below
    // it (rows from 80% to 95% of the height, the same columns, repeated), a black frame, and
    // one whose lower half is a flat copy of one of its sea pixels.
    let mut no_ship = rgba.clone();
    let (x0, x1) = ((SHIP.0 .0 * f64::from(w)) as u32, (SHIP.0 .1 * f64::from(w)) as u32);
    let (y0, y1) = ((SHIP.1 .0 * f64::from(h)) as u32, (SHIP.1 .1 * f64::from(h)) as u32);
    let (sea0, sea_rows) = (h * 4 / 5, h * 3 / 20);
    for y in y0..y1 {
        for x in x0..x1 {
            let from = (((sea0 + (y - y0) % sea_rows) * w + x) * 4) as usize;
            no_ship.copy_within(from..from + 4, ((y * w + x) * 4) as usize);
        }
    }
    let e = sky_sea_and_ship(&no_ship, w, h).expect_err("a frame without its ship passes");
    assert!(e.starts_with("no ship"), "{e}");
    let black = vec![0u8; rgba.len()];
    assert!(sky_sea_and_ship(&black, w, h).is_err(), "a black frame passes");
    let mut flat = rgba.clone();
    let px = ((h * 4 / 5 * w + w * 4 / 5) * 4) as usize;
    let sea_px: [u8; 4] = flat[px..px + 4].try_into().unwrap();
    for p in flat[(h / 2 * w * 4) as usize..].chunks_exact_mut(4) {
        p.copy_from_slice(&sea_px);
    }
    let e = sky_sea_and_ship(&flat, w, h).expect_err("a flat sea passes");
    assert!(e.contains("no waves"), "{e}");
    let _ = std::fs::remove_file(&png);
}

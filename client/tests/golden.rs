//! Golden images on a real adapter (lavapipe in CI): offscreen frames of a few scenes and sun
//! angles against committed PNGs, by three measures (`common::diff`): the whole frame's mean
//! error, the fraction of pixels that are off, and the worst 16 x 16 tile's mean error, so a
//! ship, a wake or a sky that is wrong fails even where the whole frame's mean barely moves.
//! On failure the actual and the difference images are written beside the golden ones
//! (`*.actual.png`, `*.diff.png`). Negative tests render the golden views with one thing
//! changed (no ships, no wake, another sun) and assert that the metric rejects each.

use std::path::Path;
use std::process::Command;

mod common;

use common::{diff, read_png, root, Diff};

fn write_png(path: &Path, rgba: &[u8], w: u32, h: u32) {
    let mut enc = png::Encoder::new(std::io::BufWriter::new(std::fs::File::create(path).unwrap()), w, h);
    enc.set_color(png::ColorType::Rgba);
    enc.set_depth(png::BitDepth::Eight);
    enc.write_header().unwrap().write_image_data(rgba).unwrap();
}

// What a golden frame may differ by. Re-rendered on lavapipe (Mesa's software Vulkan, the CI
// driver) on the machines this project has had, the goldens came back the same to the bit or
// a few levels off in a few pixels (`cargo test -p swell-client --test golden -- --nocapture`
// prints each golden's three measures): at most mean 0.003, 2 pixels off, worst tile 0.62 on
// the machine that made them, and mean 0.015, 0 pixels off, worst tile 0.07 on another
// machine (2026-12-24). Twice that would leave no room for another CPU's rasteriser rounding
// (llvmpipe's code depends on the CPU's vector width), which CI's machine may have; so the
// limits sit well above it and well below the changed pictures, each of which fails two of
// the three measures by at least twice the limit (ship removed from the overcast storm: mean
// 0.27, 157 pixels off, tile 20.05; wake missing: 2.05, 991, 13.8; sun 5 degrees higher: 9.63,
// 0, 14.8). A driver whose rounding differs more (another LLVM, a GPU) needs goldens of its own.

/// The whole frame's mean error per channel, 0-255 (measured: at most 0.015).
const MAX_MEAN_ERROR: f64 = 0.2;
/// The fraction of pixels off by more than `common::OFF_LEVEL` (measured: 2 pixels of the
/// 57,600, the explosion; allowed: 30).
const MAX_OFF_FRACTION: f64 = 30.0 / (320.0 * 180.0);
/// The worst 16 x 16 tile's mean error per channel, 0-255 (measured: 0.62, the explosion).
const MAX_WORST_TILE: f64 = 4.0;

/// Whether `d` is within what a golden frame may differ by.
fn within(d: &Diff) -> bool {
    d.mean <= MAX_MEAN_ERROR && d.off_fraction <= MAX_OFF_FRACTION && d.worst_tile <= MAX_WORST_TILE
}

/// The golden frames: name, scene, extra offscreen arguments (camera, sun, shots), all at
/// t = 100 s and 320 x 180 (`README.md`, "Golden images", has the commands that made them).
const GOLDENS: &[(&str, &str, &[&str])] = &[
    // The brigantine close up, sun ahead.
    ("hull_open_ocean", "open_ocean", &["--camera", "-30,-42,5", "--look-at", "0,0,2.5"]),
    // A sloop at 4.2 m/s from abeam: its turbulent wake, slick and bow water, its Kelvin waves.
    (
        "wake_harbor",
        "harbor_battle",
        &["--camera", "136,-94,25", "--look-at", "70,-148,0", "--sun-elevation-deg", "35"],
    ),
    // From the brigantine's deck (its pitch and roll) to starboard: the galleon on a crest.
    ("storm_deck", "storm", &["--chase", "1", "--look-yaw-deg", "-94", "--sun-elevation-deg", "25"]),
    (
        "dusk_open_ocean",
        "open_ocean",
        &["--camera", "-60,-30,8", "--look-at", "60,40,3", "--sun-elevation-deg", "3", "--sun-azimuth-deg", "30"],
    ),
    // A splash 0.6 s old (its column and crater foam) and a ring 3 s old, into the sun.
    (
        "explosion_harbor",
        "harbor_battle",
        &[
            "--camera",
            "20,-75,9",
            "--look-at",
            "55,-20,2",
            "--sun-elevation-deg",
            "20",
            "--sun-azimuth-deg",
            "60",
            "--shot",
            "45,-40,0.6",
            "--shot",
            "40,-25,3",
        ],
    ),
];

/// A scene file of the repository.
fn scene_file(scene: &str) -> std::path::PathBuf {
    root().join(format!("scenes/{scene}.toml"))
}

fn render(scene: &Path, time: &str, extra: &[&str], out: &Path) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_swell-client"))
        .args(["offscreen", "--scene"])
        .arg(scene)
        .args(["--time", time, "--width", "320", "--height", "180"])
        .args(extra)
        .arg("--out")
        .arg(out)
        .env("XDG_RUNTIME_DIR", std::env::temp_dir())
        .output()
        .unwrap()
}

/// The golden named `name`: its scene and extra arguments.
fn golden(name: &str) -> (&'static str, &'static [&'static str]) {
    let (_, scene, extra) = GOLDENS.iter().find(|g| g.0 == name).expect("a golden");
    (scene, extra)
}

/// Renders `scene` at t = `time` with the arguments `extra` and returns its pixels, or
/// panics with the client's error.
fn frame(scene: &Path, time: &str, extra: &[&str], out: &Path) -> (Vec<u8>, u32, u32) {
    let o = render(scene, time, extra, out);
    assert!(
        o.status.success(),
        "offscreen render failed (is a Vulkan driver installed?): {}",
        String::from_utf8_lossy(&o.stderr)
    );
    let px = read_png(out);
    let _ = std::fs::remove_file(out);
    px
}

/// A temporary file name of this process.
fn temp(name: &str) -> std::path::PathBuf {
    std::env::temp_dir().join(format!("swell-golden-{}-{name}", std::process::id()))
}

fn check(name: &str) {
    let (scene, extra) = golden(name);
    let golden = root().join(format!("client/tests/golden/{name}.png"));
    let actual = golden.with_extension("actual.png");
    let out = render(&scene_file(scene), "100", extra, &actual);
    assert!(
        out.status.success(),
        "offscreen render failed (is a Vulkan driver installed?): {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let (want, w, h) = read_png(&golden);
    let (got, gw, gh) = read_png(&actual);
    assert_eq!((w, h), (gw, gh));
    let d = diff(&got, &want, w, h);
    println!("{name}: {d}");
    if !within(&d) {
        let picture: Vec<u8> = got
            .iter()
            .zip(&want)
            .enumerate()
            .map(|(i, (a, b))| if i % 4 == 3 { 255 } else { a.abs_diff(*b).saturating_mul(8) })
            .collect();
        write_png(&golden.with_extension("diff.png"), &picture, w, h);
        panic!(
            "{name}: {d} (allowed: mean {MAX_MEAN_ERROR}, {:.4}% off, tile {MAX_WORST_TILE}); see {} and \
             the .diff.png beside it",
            MAX_OFF_FRACTION * 100.0,
            actual.display()
        );
    }
    let _ = std::fs::remove_file(&actual);
}

/// Asserts that the metric rejects `frame` against the golden `name`: `what` is what differs.
fn rejected(name: &str, frame: &[u8], what: &str) -> Diff {
    let (want, w, h) = read_png(&root().join(format!("client/tests/golden/{name}.png")));
    let d = diff(frame, &want, w, h);
    println!("{name} with {what}: {d}");
    assert!(!within(&d), "{name} with {what} passes as the golden frame ({d}): the metric cannot see it");
    d
}

#[test]
fn hull_close_up() {
    check("hull_open_ocean");
}

#[test]
fn wake_astern() {
    check("wake_harbor");
}

#[test]
fn storm_at_deck_height() {
    check("storm_deck");
}

#[test]
fn dusk() {
    check("dusk_open_ocean");
}

#[test]
fn explosion() {
    check("explosion_harbor");
}

#[test]
fn a_changed_picture_fails() {
    // Another time of the same view: the whole sea has moved on.
    let (scene, extra) = golden("hull_open_ocean");
    let (later, ..) = frame(&scene_file(scene), "130", extra, &temp("later.png"));
    let d = rejected("hull_open_ocean", &later, "the sea 30 s later");
    assert!(d.mean > 2.0 * MAX_MEAN_ERROR, "{d}");
}

#[test]
fn a_missing_ship_fails() {
    // The storm from the brigantine's deck without the galleon it looks at (a few hundred
    // of the 57,600 pixels; its wake goes with it): the whole-frame mean moves by little
    // (measured: mean 0.27, under the whole-frame bound of 1.5 this test had before), the
    // tiles over the hull do not (worst tile 20.05).
    let text = std::fs::read_to_string(scene_file("storm")).unwrap();
    let first = text.find("\n[[ships]]").expect("the storm has ships");
    let second = first + 1 + text[first + 1..].find("\n[[ships]]").expect("two ships");
    assert!(text[first..second].contains("\"galleon\""), "the storm's first ship is the galleon");
    let scene = temp("no_galleon.toml");
    std::fs::write(&scene, format!("{}{}", &text[..first], &text[second..])).unwrap();
    // The brigantine, the scene's second ship, is now its first.
    let (_, extra) = golden("storm_deck");
    assert_eq!(extra[..2], ["--chase", "1"]);
    let extra: Vec<&str> = ["--chase", "0"].into_iter().chain(extra[2..].iter().copied()).collect();
    let (empty, ..) = frame(&scene, "100", &extra, &temp("no_galleon.png"));
    let _ = std::fs::remove_file(&scene);
    rejected("storm_deck", &empty, "no galleon");
}

#[test]
fn a_missing_wake_fails() {
    // The sloop's wake golden with no interactive waves before the frame (eWave takes no
    // step): the ship is there, its Kelvin waves and turbulent wake are not.
    let (scene, extra) = golden("wake_harbor");
    let extra: Vec<&str> = extra.iter().copied().chain(["--wake-spin-up-s", "0"]).collect();
    let (no_wake, ..) = frame(&scene_file(scene), "100", &extra, &temp("no_wake.png"));
    rejected("wake_harbor", &no_wake, "no wake");
}

#[test]
fn a_wrong_sky_fails() {
    // The storm from the deck with the sun 5 degrees higher (30 instead of 25): a brighter
    // sky and a changed light on the sea, yet no pixel off by more than `common::OFF_LEVEL`
    // (measured: mean 9.6, 0 pixels off, worst tile 14.8); the mean and the tiles see it.
    let (scene, extra) = golden("storm_deck");
    let at = extra.iter().position(|a| *a == "--sun-elevation-deg").expect("the storm golden sets the sun") + 1;
    let mut extra = extra.to_vec();
    extra[at] = "30";
    let (sky, ..) = frame(&scene_file(scene), "100", &extra, &temp("sky.png"));
    rejected("storm_deck", &sky, "the sun at 30 degrees");
}

#[test]
fn the_measures_see_a_local_defect() {
    // No render: a 320 x 180 frame with a 20 x 20 block (a small ship) 40 levels off, where
    // the whole frame's mean moves by 0.28 of a level.
    let (w, h) = (320u32, 180u32);
    let a = vec![100u8; (w * h * 4) as usize];
    let mut b = a.clone();
    for y in 50..70 {
        for x in 100..120 {
            let i = ((y * w + x) * 4) as usize;
            b[i..i + 3].copy_from_slice(&[140, 140, 140]);
        }
    }
    assert!(within(&diff(&a, &a, w, h)));
    let d = diff(&a, &b, w, h);
    assert!((d.mean - 400.0 * 40.0 / 57_600.0).abs() < 1e-9, "{d}");
    assert!((d.off_fraction - 400.0 / 57_600.0).abs() < 1e-12, "{d}");
    // The block straddles four tiles; the worst holds 12 x 14 of its 256 pixels (x 100..112
    // in the tile from 96, y 50..64 in the tile from 48).
    assert!((d.worst_tile - 40.0 * 12.0 * 14.0 / 256.0).abs() < 1e-9, "{d}");
    assert!(!within(&d), "{d}");
}

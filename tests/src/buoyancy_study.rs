//! Buoyancy figures: plane-fit pose error against an oracle and cost per ship for a range of
//! sample counts, and the spring's reduction of angular jerk.

use std::time::Instant;

use serde_json::{json, Value};
use swell_shared::buoyancy::{rms_angular_jerk, target_pose, SampleLayout, Ship, ShipClass, ShipInput, Wind};
use swell_shared::oracle::DirectSum;
use swell_shared::scene::Scene;
use swell_shared::{SeaState, WorldTime};

/// A grid layout with `n` samples, as square as the hull's aspect allows.
fn layout_for(n: usize) -> SampleLayout {
    let (along, across) = match n {
        4 => (2, 2),
        8 => (4, 2),
        16 => (8, 2),
        32 => (8, 4),
        64 => (16, 4),
        1024 => (64, 16),
        _ => (n, 1),
    };
    SampleLayout::Grid { along, across }
}

fn with_layout(class: &ShipClass, n: usize) -> ShipClass {
    ShipClass { layout: layout_for(n), ..class.clone() }
}

/// Pose error of `n`-sample plane fits on the fast sea against 1024-sample fits on the
/// direct sum, over `poses` (time, x, y, heading) placements.
pub fn pose_error(scene: &Scene, class: &ShipClass, poses: usize) -> anyhow::Result<Value> {
    let placements: Vec<(f64, f64, f64, f64)> = (0..poses)
        .map(|i| {
            let f = i as f64;
            (100.0 + 37.0 * f, 61.0 * f - 150.0, 23.0 * f, 0.7 * f)
        })
        .collect();
    let oracle_class = with_layout(class, 1024);
    let mut oracle_poses = Vec::new();
    let mut seas = Vec::new();
    for &(t, x, y, heading) in &placements {
        let time = WorldTime::from_secs_f64(t).expect("finite");
        let oracle = DirectSum::new(&scene.world, time)?;
        oracle_poses.push(target_pose(&oracle_class, x, y, heading, &oracle, None).pose);
        seas.push(SeaState::at(scene.world.clone(), time)?);
    }
    let mut rows = Vec::new();
    // 1024 on the fast sea shows the floor that the FFT sea's reconstruction sets.
    for n in [4usize, 8, 16, 32, 64, 1024] {
        let c = with_layout(class, n);
        let (mut e_heave, mut e_pitch, mut e_roll) = (0.0f64, 0.0f64, 0.0f64);
        let mut micros = 0.0;
        for ((&(_, x, y, heading), sea), want) in placements.iter().zip(&seas).zip(&oracle_poses) {
            let reps = 200;
            let start = Instant::now();
            let mut got = target_pose(&c, x, y, heading, sea, None).pose;
            for _ in 1..reps {
                got = target_pose(&c, x, y, heading, sea, None).pose;
            }
            micros += start.elapsed().as_secs_f64() * 1e6 / reps as f64;
            e_heave += (got.position[2] - want.position[2]).powi(2);
            e_pitch += (got.pitch - want.pitch).powi(2);
            e_roll += (got.roll - want.roll).powi(2);
        }
        let k = placements.len() as f64;
        rows.push(json!({
            "samples": n,
            "heave_rms_m": (e_heave / k).sqrt(),
            "pitch_rms_rad": (e_pitch / k).sqrt(),
            "roll_rms_rad": (e_roll / k).sqrt(),
            "us_per_ship": micros / k,
        }));
    }
    Ok(
        json!({ "class": class.name, "placements": poses, "oracle": "1024-sample plane fit on f64 direct-sum heights", "rows": rows }),
    )
}

/// RMS angular jerk of the raw plane fit and of the sprung pose, sailing `seconds` at `hz`.
pub fn jerk(scene: &Scene, class: &ShipClass, hz: f64, seconds: f64) -> anyhow::Result<Value> {
    let mut sea = SeaState::new(scene.world.clone())?;
    let mut ship = Ship::new(class.clone(), 0.0, 0.0, 0.5)?;
    let w = &scene.world.spectra[0];
    let wind = Wind { speed: w.wind_speed_mps, dir: w.wind_dir_rad };
    let dt = 1.0 / hz;
    let (mut raw, mut sprung) = (Vec::new(), Vec::new());
    let steps = (seconds * hz) as usize;
    for i in 1..=steps {
        let t = WorldTime::from_secs_f64(i as f64 * dt).expect("finite");
        sea.update(t);
        ship.step(dt, ShipInput { helm: 0.1, sail: 0.5 }, wind, &sea, t.as_secs_f64());
        let target = ship.target.as_ref().expect("stepped").pose;
        raw.push((t.as_secs_f64(), target.pitch, target.roll));
        sprung.push((t.as_secs_f64(), ship.pose.pitch, ship.pose.roll));
    }
    // Skip the first 10 s while the spring settles from rest.
    let skip = (10.0 * hz) as usize;
    let (j_raw, j_sprung) = (rms_angular_jerk(&raw[skip..]), rms_angular_jerk(&sprung[skip..]));
    Ok(json!({
        "class": class.name,
        "tick_hz": hz,
        "seconds": seconds,
        "half_life_s": ship.spring_params.half_life_s,
        "jerk_rms_raw_rad_s3": j_raw,
        "jerk_rms_sprung_rad_s3": j_sprung,
        "reduction": j_raw / j_sprung,
    }))
}

/// Prints the tables of [`pose_error`] and [`jerk`] values.
pub fn print_tables(pose: &Value, jerks: &[Value]) {
    println!(
        "Plane-fit pose error against the oracle ({}), class {}, {} placements",
        pose["oracle"].as_str().unwrap_or(""),
        pose["class"],
        pose["placements"]
    );
    println!(
        "{:>8} {:>12} {:>14} {:>14} {:>12}",
        "samples", "heave rms m", "pitch rms rad", "roll rms rad", "us per ship"
    );
    for r in pose["rows"].as_array().into_iter().flatten() {
        println!(
            "{:>8} {:>12.4} {:>14.5} {:>14.5} {:>12.2}",
            r["samples"].as_u64().unwrap_or(0),
            r["heave_rms_m"].as_f64().unwrap_or(f64::NAN),
            r["pitch_rms_rad"].as_f64().unwrap_or(f64::NAN),
            r["roll_rms_rad"].as_f64().unwrap_or(f64::NAN),
            r["us_per_ship"].as_f64().unwrap_or(f64::NAN)
        );
    }
    println!();
    println!("Angular jerk (RMS of the third derivative of pitch and roll), raw plane fit against the spring");
    println!("{:>12} {:>7} {:>16} {:>16} {:>10}", "class", "Hz", "raw rad/s^3", "sprung rad/s^3", "reduction");
    for j in jerks {
        println!(
            "{:>12} {:>7} {:>16.4} {:>16.4} {:>9.1}x",
            j["class"].as_str().unwrap_or(""),
            j["tick_hz"].as_f64().unwrap_or(f64::NAN),
            j["jerk_rms_raw_rad_s3"].as_f64().unwrap_or(f64::NAN),
            j["jerk_rms_sprung_rad_s3"].as_f64().unwrap_or(f64::NAN),
            j["reduction"].as_f64().unwrap_or(f64::NAN)
        );
    }
}

//! The stiff and extreme case suite: one row per case, each finite and bounded or a clear
//! error, never a panic and never a NaN.
//!
//! Each case runs under `catch_unwind`, so a panic becomes a row that says so (and the
//! tests in `tests/tests/report.rs` fail on it) instead of ending the report. A case checks
//! its own outcome: [`Outcome::Bounded`] carries the measured quantity and the bound it
//! stayed within; [`Outcome::Error`] the error's text, which must name the field and the
//! value; [`Outcome::Failed`] a finite-but-wrong result, a NaN, or an error where a value
//! was expected.

use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::Path;

use serde::Serialize;
use swell_server::sim::Simulation;
use swell_shared::buoyancy::target_pose;
use swell_shared::ewave::{DampingConfig, EwaveConfig, EwaveSolver, Explosion};
use swell_shared::net::codec::encode;
use swell_shared::net::protocol::{ClientMessage, Input, PackedSnapshot, SeaProbe, ServerMessage};
use swell_shared::net::validate::decode_checked;
use swell_shared::sea::bands::{BandConfig, BandSizes};
use swell_shared::sea::height::DisplacedSurface;
use swell_shared::sea::oracle::DirectSum;
use swell_shared::sea::spectrum::Jonswap;
use swell_shared::sea::spreading::Spreading;
use swell_shared::{scene, Filter, HeightMethod, QueryStatus, SeaState, WorldParams, WorldTime};

/// What a case is expected to give.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub enum Expect {
    /// Finite values within a stated bound.
    Bounded,
    /// A clear error naming the field.
    Error,
}

/// What a case gave.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub enum Outcome {
    /// Finite and within the bound; the text says what was measured.
    Bounded(String),
    /// A clear error; the text is the error's message.
    Error(String),
    /// Wrong: a NaN, an unbounded value, a missing error, an error where a value was due.
    Failed(String),
    /// The case panicked (never acceptable).
    Panicked(String),
}

/// One row of the suite.
#[derive(Debug, Clone, Serialize)]
pub struct CaseResult {
    /// The case.
    pub name: String,
    /// What it is expected to give.
    pub expect: Expect,
    /// What it gave.
    pub outcome: Outcome,
}

impl CaseResult {
    /// True when the outcome is what the case expects.
    pub fn passed(&self) -> bool {
        matches!(
            (&self.expect, &self.outcome),
            (Expect::Bounded, Outcome::Bounded(_)) | (Expect::Error, Outcome::Error(_))
        )
    }
}

type CaseFn<'a> = Box<dyn Fn() -> Outcome + 'a>;

fn bounded(ok: bool, what: String) -> Outcome {
    if ok {
        Outcome::Bounded(what)
    } else {
        Outcome::Failed(what)
    }
}

/// An error outcome if `message` names `field` (and, where given, the value), else a failure.
fn named_error(message: String, field: &str, value: Option<&str>) -> Outcome {
    if message.contains(field) && value.is_none_or(|v| message.contains(v)) {
        Outcome::Error(message)
    } else {
        Outcome::Failed(format!("the error does not name {field} {}: {message}", value.unwrap_or("")))
    }
}

/// A one-spectrum world of the extreme-spectrum cases (64-point bands keep them quick).
fn world(u: f64, fetch: f64, gamma: f64, depth: Option<f64>) -> WorldParams {
    WorldParams {
        seed: 99,
        depth_m: depth,
        choppiness: 1.0,
        spectra: vec![Jonswap {
            label: "extreme".into(),
            wind_speed_mps: u,
            wind_dir_rad: 0.7,
            fetch_m: fetch,
            gamma,
            amplitude: 1.0,
            lowpass_k: None,
            spreading: Spreading::Hasselmann { swell: 0.0 },
        }],
        bands: BandConfig { n: BandSizes::All(64), ..Default::default() },
    }
}

/// Every field finite at t = 0 and 1e9 s, and the largest |height| of 40 queries each.
fn sea_extent(w: &WorldParams) -> Result<f64, String> {
    let mut max_h = 0.0f64;
    for t in [0.0, 1e9] {
        let sea =
            SeaState::at(w.clone(), WorldTime::from_secs_f64(t).unwrap_or_default()).map_err(|e| e.to_string())?;
        for b in sea.bands() {
            if !b.all_finite() {
                return Err(format!("a non-finite field value in band {} at t = {t} s", b.spec.index));
            }
        }
        for i in 0..40 {
            let q = sea.height_at(i as f64 * 13.7, i as f64 * -7.1, HeightMethod::robust());
            if !(q.height_m.is_finite() && q.residual_m.is_finite()) {
                return Err(format!("query {i} at t = {t} s gave {q:?}"));
            }
            max_h = max_h.max(q.height_m.abs());
        }
    }
    Ok(max_h)
}

fn spectrum_case(u: f64, fetch: f64, gamma: f64, depth: Option<f64>, bound: f64) -> Outcome {
    match sea_extent(&world(u, fetch, gamma, depth)) {
        Ok(h) => bounded(h <= bound, format!("max |h| {h:.3e} m (bound {bound} m), every field finite")),
        Err(e) => Outcome::Failed(e),
    }
}

fn scene_text_error(scenes: &Path, from: &str, to: &str, field: &str, value: &str) -> Outcome {
    let path = scenes.join("open_ocean.toml");
    let Ok(base) = std::fs::read_to_string(&path) else {
        return Outcome::Failed(format!("cannot read {}", path.display()));
    };
    if !base.contains(from) {
        return Outcome::Failed(format!("{} has no `{from}` to replace", path.display()));
    }
    match scene::parse(&base.replacen(from, to, 1), "open_ocean.toml") {
        Ok(_) => Outcome::Failed(format!("`{to}` was accepted")),
        Err(e) => named_error(e.to_string(), field, Some(value)),
    }
}

fn network_error<T: serde::Serialize>(msg: &T, decode: impl Fn(&[u8]) -> Result<(), String>, field: &str) -> Outcome {
    let bytes = match encode(msg) {
        Ok(b) => b,
        Err(e) => return Outcome::Failed(format!("encoding failed: {e}")),
    };
    match decode(&bytes) {
        Ok(()) => Outcome::Failed("the message was accepted".into()),
        Err(e) => named_error(e, field, None),
    }
}

fn ewave_solver() -> Result<EwaveSolver, String> {
    let mut c = EwaveConfig::new(64, 1.0);
    c.damping = DampingConfig::off();
    let mut s = EwaveSolver::new(c, [0, 0]).map_err(|e| e.to_string())?;
    s.add_explosion(Explosion { position: [32.0, 32.0], time: 0.0, radius: 4.0, energy: 1e6 })
        .map_err(|e| e.to_string())?;
    Ok(s)
}

fn ewave_big_step() -> Outcome {
    let mut s = match ewave_solver() {
        Ok(s) => s,
        Err(e) => return Outcome::Failed(e),
    };
    let e0 = s.spectral_energy();
    for _ in 0..3 {
        if let Err(e) = s.step(10.0) {
            return Outcome::Failed(e.to_string());
        }
    }
    let e1 = s.spectral_energy();
    let finite = s.height().iter().chain(s.potential()).all(|v| v.is_finite());
    let drift = (e1 - e0).abs() / e0;
    bounded(finite && drift < 1e-9, format!("3 steps of 10 s: finite, energy drift {drift:.1e} (bound 1e-9)"))
}

fn ewave_zero_step() -> Outcome {
    let mut s = match ewave_solver() {
        Ok(s) => s,
        Err(e) => return Outcome::Failed(e),
    };
    let (h, t) = (s.height().to_vec(), s.time());
    match s.step(0.0) {
        Ok(()) => bounded(
            s.height() == h.as_slice() && s.time() == t,
            "a no-op: height and time unchanged bit for bit".into(),
        ),
        Err(e) => Outcome::Failed(format!("dt 0 was refused: {e}")),
    }
}

fn ewave_bad_step(dt: f64) -> Outcome {
    let mut s = match ewave_solver() {
        Ok(s) => s,
        Err(e) => return Outcome::Failed(e),
    };
    match s.step(dt) {
        Ok(()) => Outcome::Failed(format!("dt {dt} was accepted")),
        Err(e) => {
            let unchanged = s.height().iter().all(|v| v.is_finite());
            if unchanged {
                named_error(e.to_string(), "time step", Some(&format!("{dt}")))
            } else {
                Outcome::Failed(format!("refused ({e}) but left a non-finite state"))
            }
        }
    }
}

fn folding(scenes: &Path) -> Outcome {
    let mut w = match scene::load(scenes.join("storm.toml")) {
        Ok(s) => s.world,
        Err(e) => return Outcome::Failed(e.to_string()),
    };
    w.choppiness = 3.5;
    let sea = match SeaState::at(w, WorldTime::from_secs_f64(500.0).unwrap_or_default()) {
        Ok(s) => s,
        Err(e) => return Outcome::Failed(e.to_string()),
    };
    let (mut folded_points, mut flagged, mut max_h) = (0, 0, 0.0f64);
    let count = 900;
    for i in 0..count {
        let (x, y) = ((i % 30) as f64 * 1.3, (i / 30) as f64 * 1.7);
        folded_points += usize::from(sea.jacobian(x, y, Filter::Bilinear) < 0.0);
        for method in [HeightMethod::fixed_point(4), HeightMethod::robust()] {
            let q = sea.height_at(x, y, method);
            if !(q.height_m.is_finite() && q.residual_m.is_finite()) {
                return Outcome::Failed(format!("non-finite query at ({x}, {y}): {q:?}"));
            }
            max_h = max_h.max(q.height_m.abs());
            match q.status {
                QueryStatus::Converged => {
                    let (d, j) = sea.displacement_and_jacobian(q.source[0], q.source[1]);
                    let r = (q.source[0] + d[0] - x).hypot(q.source[1] + d[1] - y);
                    if r > 1e-3 || swell_shared::sea::height::fold_determinant(j) <= 0.0 {
                        return Outcome::Failed(format!("a converged query at ({x}, {y}) is not an unfolded preimage"));
                    }
                }
                QueryStatus::NotConverged | QueryStatus::Folded => flagged += 1,
            }
        }
    }
    bounded(
        folded_points > 0 && flagged > 0 && max_h < 40.0,
        format!(
            "storm at choppiness 3.5: {folded_points}/{count} points folded, {flagged} queries flagged Folded or \
             NotConverged, every converged one a true preimage, max |h| {max_h:.1} m (bound 40 m)"
        ),
    )
}

fn slow_server(scenes: &Path) -> Outcome {
    let scene = match scene::load(scenes.join("storm.toml")) {
        Ok(s) => s,
        Err(e) => return Outcome::Failed(e.to_string()),
    };
    let mut sim = match Simulation::new(&scene, WorldTime::ZERO) {
        Ok(s) => s,
        Err(e) => return Outcome::Failed(format!("{e:#}")),
    };
    let (mut worst_angle, mut worst_heave) = (0.0f64, 0.0f64);
    for _ in 0..60 {
        sim.tick(2.0); // 0.5 Hz
        for s in sim.ships() {
            let p = &s.ship.pose;
            let values = [p.position[0], p.position[1], p.position[2], p.pitch, p.roll, p.heading, s.sea_height_m];
            if !values.iter().all(|v| v.is_finite()) {
                return Outcome::Failed(format!("ship {} has a non-finite pose {p:?}", s.id));
            }
            worst_angle = worst_angle.max(p.pitch.abs()).max(p.roll.abs());
            worst_heave = worst_heave.max((p.position[2] - s.sea_height_m).abs());
        }
    }
    bounded(
        !sim.ships().is_empty() && worst_angle < 0.6 && worst_heave < 20.0,
        format!(
            "storm, {} ships, 60 ticks of 2 s: max |pitch|, |roll| {worst_angle:.3} rad (bound 0.6), \
             max |keel - sea| {worst_heave:.2} m (bound 20)",
            sim.ships().len()
        ),
    )
}

fn late_time(scenes: &Path) -> Outcome {
    let w = match scene::load(scenes.join("open_ocean.toml")) {
        Ok(s) => s.world,
        Err(e) => return Outcome::Failed(e.to_string()),
    };
    let t = WorldTime::from_secs_f64(1e9).unwrap_or_default();
    let (sea, oracle) = match (SeaState::at(w.clone(), t), DirectSum::new(&w, t)) {
        (Ok(s), Ok(o)) => (s, o),
        (Err(e), _) | (_, Err(e)) => return Outcome::Failed(e.to_string()),
    };
    let mut worst = 0.0f64;
    for i in 0..6 {
        let (x, y) = (i as f64 * 311.3 - 700.0, i as f64 * -97.1 + 40.0);
        let (got, want) = (sea.height_at(x, y, HeightMethod::robust()), oracle.height_at(x, y));
        if !got.height_m.is_finite() {
            return Outcome::Failed(format!("non-finite height at ({x}, {y})"));
        }
        worst = worst.max((got.height_m - want.height_m).abs());
    }
    bounded(worst < 0.3, format!("open ocean at t = 1e9 s: max |height - oracle| {worst:.3} m over 6 points (bound 0.3 m, the bilinear floor)"))
}

fn grid_corner(scenes: &Path) -> Outcome {
    let scene = match scene::load(scenes.join("open_ocean.toml")) {
        Ok(s) => s,
        Err(e) => return Outcome::Failed(e.to_string()),
    };
    let w = &scene.world;
    let (Ok(layout), Some(class)) = (w.layout(), scene.ship_classes.first()) else {
        return Outcome::Failed("no layout or no ship class".into());
    };
    let t = WorldTime::from_secs_f64(100.0).unwrap_or_default();
    let (sea, oracle) = match (SeaState::at(w.clone(), t), DirectSum::new(w, t)) {
        (Ok(s), Ok(o)) => (s, o),
        (Err(e), _) | (_, Err(e)) => return Outcome::Failed(e.to_string()),
    };
    let (coarse, fine) = (layout[0], layout[layout.len() - 1]);
    // The origin (a corner of every band), the coarsest patch's far corner (its wrap), and a
    // sample corner of the finest band.
    let corners = [[0.0, 0.0], [coarse.patch_m, coarse.patch_m], [7.0 * fine.dx(), -3.0 * fine.dx()]];
    let (mut worst_h, mut worst_a) = (0.0f64, 0.0f64);
    for [x, y] in corners {
        let q = sea.height_at(x, y, HeightMethod::robust());
        let want = oracle.height_at(x, y);
        if !(q.height_m.is_finite() && q.converged()) {
            return Outcome::Failed(format!("query at the corner ({x}, {y}): {q:?}"));
        }
        worst_h = worst_h.max((q.height_m - want.height_m).abs());
        let (a, b) =
            (target_pose(class, x, y, 0.0, &sea, None).pose, target_pose(class, x, y, 0.0, &oracle, None).pose);
        if !(a.position.iter().all(|v| v.is_finite()) && a.pitch.is_finite() && a.roll.is_finite()) {
            return Outcome::Failed(format!("non-finite pose at ({x}, {y}): {a:?}"));
        }
        worst_h = worst_h.max((a.position[2] - b.position[2]).abs());
        worst_a = worst_a.max((a.pitch - b.pitch).abs()).max((a.roll - b.roll).abs());
    }
    bounded(
        worst_h < 0.3 && worst_a < 0.05,
        format!(
            "3 grid corners (origin, coarsest patch corner, finest sample corner): height and {} pose against the \
             oracle within {worst_h:.3} m (bound 0.3), angles within {worst_a:.4} rad (bound 0.05)",
            class.name
        ),
    )
}

/// Every case, in the order of the issue, with `scenes` the folder of the shipped scenes.
pub fn cases(scenes: &Path) -> Vec<(&'static str, Expect, CaseFn<'_>)> {
    vec![
        ("wind 0 m/s", Expect::Bounded, Box::new(|| spectrum_case(0.0, 1e5, 3.3, None, 0.0))),
        ("wind 75 m/s (hurricane)", Expect::Bounded, Box::new(|| spectrum_case(75.0, 1e5, 3.3, None, 60.0))),
        ("fetch 1 m", Expect::Bounded, Box::new(|| spectrum_case(10.0, 1.0, 3.3, None, 0.01))),
        ("fetch 1e7 m", Expect::Bounded, Box::new(|| spectrum_case(10.0, 1e7, 3.3, None, 6.0))),
        ("gamma 1", Expect::Bounded, Box::new(|| spectrum_case(10.0, 1e5, 1.0, None, 6.0))),
        ("gamma 20", Expect::Bounded, Box::new(|| spectrum_case(10.0, 1e5, 20.0, None, 6.0))),
        ("depth 0.3 m", Expect::Bounded, Box::new(|| spectrum_case(10.0, 1e5, 3.3, Some(0.3), 1.0))),
        ("choppiness past folding (storm x 3.5)", Expect::Bounded, Box::new(move || folding(scenes))),
        ("eWave dt 0", Expect::Bounded, Box::new(ewave_zero_step)),
        ("eWave dt 10 s", Expect::Bounded, Box::new(ewave_big_step)),
        ("eWave dt NaN", Expect::Error, Box::new(|| ewave_bad_step(f64::NAN))),
        ("eWave dt -1 s", Expect::Error, Box::new(|| ewave_bad_step(-1.0))),
        ("server tick 0.5 Hz", Expect::Bounded, Box::new(move || slow_server(scenes))),
        ("t = 1e9 s", Expect::Bounded, Box::new(move || late_time(scenes))),
        ("ship exactly on a grid corner", Expect::Bounded, Box::new(move || grid_corner(scenes))),
        (
            "NaN in a scene file (fetch_m = nan)",
            Expect::Error,
            Box::new(move || {
                scene_text_error(scenes, "fetch_m = 150000.0", "fetch_m = nan", "world.spectra[0].fetch_m", "NaN")
            }),
        ),
        (
            "infinity in a scene file (wind_speed_mps = inf)",
            Expect::Error,
            Box::new(move || {
                scene_text_error(
                    scenes,
                    "wind_speed_mps = 10.0",
                    "wind_speed_mps = inf",
                    "world.spectra[0].wind_speed_mps",
                    "inf",
                )
            }),
        ),
        (
            "NaN in a network message (snapshot sea probe)",
            Expect::Error,
            Box::new(|| {
                let probe = Some(SeaProbe { at: [0.0, 0.0], height_m: f64::NAN });
                let snap = PackedSnapshot { tick: 1, server_time_us: 0, wind: [9.0, 0.5], probe, ships: vec![0] };
                network_error(
                    &ServerMessage::Snapshot(snap),
                    |b| decode_checked::<ServerMessage>(b).map(drop).map_err(|e| e.to_string()),
                    "probe.height_m",
                )
            }),
        ),
        (
            "infinity in a network message (snapshot wind)",
            Expect::Error,
            Box::new(|| {
                let snap = PackedSnapshot {
                    tick: 1,
                    server_time_us: 0,
                    wind: [f32::INFINITY, 0.5],
                    probe: None,
                    ships: vec![0],
                };
                network_error(
                    &ServerMessage::Snapshot(snap),
                    |b| decode_checked::<ServerMessage>(b).map(drop).map_err(|e| e.to_string()),
                    "wind[0]",
                )
            }),
        ),
        (
            "NaN in a network message (input helm)",
            Expect::Error,
            Box::new(|| {
                let msg = ClientMessage::Input(Input { seq: 3, helm: f32::NAN, sail: 0.5, ack: None });
                network_error(&msg, |b| decode_checked::<ClientMessage>(b).map(drop).map_err(|e| e.to_string()), "helm")
            }),
        ),
    ]
}

/// Runs every case; a panic becomes an [`Outcome::Panicked`] row.
pub fn run(scenes: &Path) -> Vec<CaseResult> {
    cases(scenes)
        .into_iter()
        .map(|(name, expect, f)| {
            let outcome = catch_unwind(AssertUnwindSafe(&*f)).unwrap_or_else(|p| {
                let msg = p
                    .downcast_ref::<String>()
                    .cloned()
                    .or_else(|| p.downcast_ref::<&str>().map(|s| s.to_string()))
                    .unwrap_or_else(|| "a panic".into());
                Outcome::Panicked(msg)
            });
            CaseResult { name: name.into(), expect, outcome }
        })
        .collect()
}

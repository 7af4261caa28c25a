//! Study 4, eWave: step size against an analytic solution, beside two explicit baselines
//! ([`crate::wave_baselines`]).
//!
//! The problem: three standing waves on a periodic grid (1 m cells) over water 1 m deep,
//! released from rest, `h(x, t) = sum A cos(k.x) cos(w t)` with `w^2 = g k tanh(k d)`.
//! Each solver runs to `T` in steps of `dt`; the error is the RMS of `h - exact` at `T`
//! relative to the RMS of the initial field. A run is unstable when `|h|` passes ten times
//! its initial maximum (the exact solution never exceeds it) or stops being finite.

use std::time::Instant;

use serde_json::json;
use swell_shared::ewave::{DampingConfig, EwaveConfig, EwaveSolver, GRAVITY};

use crate::study::{num, Plot, Series, Size, Study, Table};
use crate::wave_baselines::{IwaveStyle, LeapfrogWave};

const DEPTH: f64 = 1.0;
const DX: f64 = 1.0;

/// The standing waves: integer wavenumbers `(m, n)` and amplitudes.
fn modes(n: usize) -> Vec<((i32, i32), f64)> {
    if n >= 128 {
        vec![((2, 1), 0.5), ((8, 3), 0.2), ((24, 10), 0.05)]
    } else {
        vec![((2, 1), 0.5), ((6, 2), 0.2), ((12, 5), 0.05)]
    }
}

/// The exact field at time `t`.
fn exact(n: usize, t: f64) -> Vec<f64> {
    let dk = std::f64::consts::TAU / (n as f64 * DX);
    let mut h = vec![0.0; n * n];
    for ((m, l), a) in modes(n) {
        let (kx, ky) = (m as f64 * dk, l as f64 * dk);
        let k = kx.hypot(ky);
        let w = (GRAVITY * k * (k * DEPTH).tanh()).sqrt();
        let c = a * (w * t).cos();
        for j in 0..n {
            for i in 0..n {
                h[j * n + i] += c * (kx * i as f64 * DX + ky * j as f64 * DX).cos();
            }
        }
    }
    h
}

/// Outcome of one solver at one step size.
struct Run {
    error: Option<f64>,
    ms_per_step: f64,
}

/// The three solvers behind one interface.
trait Stepper {
    fn advance(&mut self, dt: f64) -> anyhow::Result<()>;
    fn field(&self) -> &[f64];
}

impl Stepper for EwaveSolver {
    fn advance(&mut self, dt: f64) -> anyhow::Result<()> {
        Ok(self.step(dt)?)
    }
    fn field(&self) -> &[f64] {
        self.height()
    }
}

impl Stepper for IwaveStyle {
    fn advance(&mut self, dt: f64) -> anyhow::Result<()> {
        self.step(dt);
        Ok(())
    }
    fn field(&self) -> &[f64] {
        self.height()
    }
}

impl Stepper for LeapfrogWave {
    fn advance(&mut self, dt: f64) -> anyhow::Result<()> {
        self.step(dt);
        Ok(())
    }
    fn field(&self) -> &[f64] {
        self.height()
    }
}

/// Runs `steps` of `dt` from `h0`, stopping at the first step that leaves the bound.
fn run_one(solver: &mut impl Stepper, steps: usize, dt: f64, h0: &[f64], want: &[f64]) -> anyhow::Result<Run> {
    let limit = 10.0 * h0.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    let start = Instant::now();
    let mut done = 0usize;
    let mut stable = true;
    for _ in 0..steps {
        solver.advance(dt)?;
        done += 1;
        if !solver.field().iter().all(|v| v.is_finite() && v.abs() <= limit) {
            stable = false;
            break;
        }
    }
    let ms_per_step = start.elapsed().as_secs_f64() * 1e3 / done.max(1) as f64;
    let error = stable.then(|| {
        let norm = (h0.iter().map(|v| v * v).sum::<f64>() / h0.len() as f64).sqrt();
        let h = solver.field();
        let e2 = h.iter().zip(want).map(|(a, b)| (a - b).powi(2)).sum::<f64>() / h.len() as f64;
        e2.sqrt() / norm
    });
    Ok(Run { error, ms_per_step })
}

/// Runs the study.
pub fn run(size: Size) -> anyhow::Result<Study> {
    let n = size.pick(64, 128, 128);
    let total = size.pick(10.0, 20.0, 20.0);
    let dts: Vec<f64> = size.pick(
        vec![0.1, 0.5, 10.0],
        vec![0.05, 0.1, 0.2, 0.25, 0.5, 1.0, 2.0, 5.0, 10.0],
        vec![1.0 / 120.0, 1.0 / 60.0, 1.0 / 30.0, 0.05, 0.1, 0.2, 0.25, 0.5, 1.0, 2.0, 5.0, 10.0],
    );
    let h0 = exact(n, 0.0);
    let phi0 = vec![0.0; n * n];
    let mut study = Study::new(
        "study4_ewave",
        "eWave: step size against an analytic solution",
        "the closed-form standing-wave solution sum A cos(k.x) cos(w t), w^2 = g k tanh(k d), d = 1 m",
    );
    let mut table = Table::new(
        &format!("Relative RMS height error at T = {total} s ({n} x {n} grid, 1 m cells, depth 1 m)"),
        &[
            "dt s",
            "steps",
            "eWave error",
            "eWave ms/step",
            "iWave-style error",
            "iWave-style ms/step",
            "leapfrog wave eq. error",
            "leapfrog ms/step",
        ],
    );
    let mut lines = [
        Series { name: "eWave (exact operator)".into(), points: vec![] },
        Series { name: "iWave-style explicit (baseline)".into(), points: vec![] },
        Series { name: "leapfrog wave equation (baseline)".into(), points: vec![] },
    ];
    let mut first_unstable: [Option<f64>; 3] = [None; 3];
    for &dt in &dts {
        let steps = (total / dt).round() as usize;
        let want = exact(n, steps as f64 * dt);
        let mut config = EwaveConfig::new(n, DX);
        config.depth = DEPTH;
        config.damping = DampingConfig::off();
        let mut ew = EwaveSolver::new(config, [0, 0])?;
        ew.set_state(&h0, &phi0)?;
        let e = run_one(&mut ew, steps, dt, &h0, &want)?;
        let i = run_one(&mut IwaveStyle::new(n, DX, DEPTH, GRAVITY, &h0), steps, dt, &h0, &want)?;
        let l = run_one(&mut LeapfrogWave::new(n, DX, DEPTH, GRAVITY, &h0), steps, dt, &h0, &want)?;
        let cell = |r: &Run| r.error.map(num).unwrap_or(json!("unstable"));
        table.push(vec![
            num(dt),
            json!(steps),
            cell(&e),
            num(e.ms_per_step),
            cell(&i),
            num(i.ms_per_step),
            cell(&l),
            num(l.ms_per_step),
        ]);
        for (k, r) in [&e, &i, &l].into_iter().enumerate() {
            match r.error {
                Some(err) => lines[k].points.push((dt, err.max(1e-16))),
                None => {
                    first_unstable[k].get_or_insert(dt);
                }
            }
        }
    }
    let names = ["eWave", "iWave-style", "leapfrog wave equation"];
    let verdict: Vec<String> = names
        .iter()
        .zip(first_unstable)
        .map(|(name, u)| match u {
            Some(dt) => format!("{name} first unstable at dt = {dt} s"),
            None => format!("{name} stable at every step tried (up to {} s)", dts.last().copied().unwrap_or(0.0)),
        })
        .collect();
    study.notes.push(format!("{}.", verdict.join("; ")));
    study.notes.push(
        "The baselines (tests/src/wave_baselines.rs) are comparison solvers written for this report only: the \
         iWave-style one is explicit leapfrog in time on the exact spectral operator (so its error is the time \
         stepping's alone); the leapfrog wave equation is the non-dispersive shallow-water model with a 5-point \
         Laplacian, so it also carries a model error that no step size removes. eWave's error is rounding at \
         every step size. ms per step is the average over each run (eWave includes its foam and displacement \
         transforms)."
            .into(),
    );
    study.tables.push(table);
    study.plots.push(Plot {
        title: "Waves: error at T against step size (unstable runs omitted)".into(),
        x_label: "dt, s".into(),
        y_label: "relative RMS height error".into(),
        log_x: true,
        log_y: true,
        series: lines.to_vec(),
    });
    Ok(study)
}

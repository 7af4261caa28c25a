//! Study 5, the spring: step size against the exact continuous solution.
//!
//! The heave channel of [`swell_shared::buoyancy::spring::spring_step`] (critically damped,
//! the default 0.25 s half-life) follows a target `A sin(W t)` (A = 1 m, an 8 s swell),
//! sampled and held over each step as the server does, from rest at 0. The oracle is the
//! continuous solution of `x'' = -w^2 (x - A sin W t) - 2 w x'` in closed form (steady
//! response plus the decaying transient). Beside it, the same ODE integrated by
//! semi-implicit Euler (what a game engine would do), a baseline; and the step response
//! (a held target), for which the closed form is exact at any step.

use serde_json::json;
use swell_shared::buoyancy::spring::{spring_step, SpringParams};

use crate::study::{num, time_per_call, Plot, Series, Size, Study, Table};

const A: f64 = 1.0;
const PERIOD: f64 = 8.0;

/// The continuous solution at `t` of the critically damped spring (natural frequency `w`)
/// following `A sin(W t)` from rest at 0.
pub fn continuous(w: f64, t: f64) -> f64 {
    let big_w = std::f64::consts::TAU / PERIOD;
    // Steady response Im(H A e^{iWt}), H = w^2 / (w^2 - W^2 + 2 i w W).
    let (re, im) = (w * w - big_w * big_w, 2.0 * w * big_w);
    let d = re * re + im * im;
    let (hr, hi) = (w * w * re / d, -w * w * im / d);
    let (s, c) = (big_w * t).sin_cos();
    let steady = A * (hr * s + hi * c);
    // Transient (c1 + c2 t) e^{-wt} cancelling the steady state's x(0) and x'(0).
    let c1 = -A * hi;
    let c2 = -A * big_w * hr + w * c1;
    steady + (c1 + c2 * t) * (-w * t).exp()
}

/// Max |x - continuous| over `[0, total]` for the closed-form spring at step `dt`.
fn closed_form_error(p: &SpringParams, dt: f64, total: f64) -> f64 {
    let big_w = std::f64::consts::TAU / PERIOD;
    let (mut x, mut v, mut worst) = (0.0f64, 0.0f64, 0.0f64);
    let steps = (total / dt).round() as usize;
    for k in 1..=steps {
        let t = k as f64 * dt;
        let target = A * (big_w * t).sin();
        let (e, v2) = spring_step(x - target, v, p, dt);
        (x, v) = (target + e, v2);
        worst = worst.max((x - continuous(p.omega(), t)).abs());
    }
    worst
}

/// Max |x - continuous| for semi-implicit Euler, or None once it diverges past 100 A.
fn euler_error(p: &SpringParams, dt: f64, total: f64) -> Option<f64> {
    let (w, z) = (p.omega(), p.damping_ratio);
    let big_w = std::f64::consts::TAU / PERIOD;
    let (mut x, mut v, mut worst) = (0.0f64, 0.0f64, 0.0f64);
    let steps = (total / dt).round() as usize;
    for k in 1..=steps {
        let t = k as f64 * dt;
        let target = A * (big_w * t).sin();
        v += dt * (-w * w * (x - target) - 2.0 * z * w * v);
        x += dt * v;
        if !(x.is_finite() && x.abs() < 100.0 * A) {
            return None;
        }
        worst = worst.max((x - continuous(w, t)).abs());
    }
    Some(worst)
}

/// Max error of the step response `(1 + w t) e^{-w t}` (target 0 from 1 m at rest).
fn step_response_error(p: &SpringParams, dt: f64, total: f64) -> f64 {
    let w = p.omega();
    let (mut e, mut v, mut worst) = (1.0f64, 0.0f64, 0.0f64);
    for k in 1..=(total / dt).round() as usize {
        (e, v) = spring_step(e, v, p, dt);
        let t = k as f64 * dt;
        worst = worst.max((e - (1.0 + w * t) * (-w * t).exp()).abs());
    }
    worst
}

/// Runs the study.
pub fn run(size: Size) -> anyhow::Result<Study> {
    let p = SpringParams::default();
    let total = 60.0;
    let dts: Vec<f64> = size.pick(
        vec![0.1, 1.0],
        vec![1.0 / 120.0, 1.0 / 30.0, 0.1, 0.2, 0.5, 1.0, 2.0],
        vec![1.0 / 240.0, 1.0 / 120.0, 1.0 / 60.0, 1.0 / 30.0, 0.05, 0.1, 0.2, 0.3, 0.5, 1.0, 2.0, 4.0],
    );
    let mut study = Study::new(
        "study5_spring",
        "The spring: step size against the exact continuous solution",
        "the closed-form continuous solution of the critically damped spring following A sin(2 pi t / 8 s) from rest",
    );
    let mut table = Table::new(
        &format!(
            "Max heave error over {total} s, half-life {} s (w = {:.3} rad/s), A = {A} m",
            p.half_life_s,
            p.omega()
        ),
        &["dt s", "w dt", "closed form m", "semi-implicit Euler m", "held-target step response m"],
    );
    let mut lines = [
        Series { name: "closed form, sampled target".into(), points: vec![] },
        Series { name: "semi-implicit Euler (baseline)".into(), points: vec![] },
        Series { name: "closed form, held target (exact)".into(), points: vec![] },
    ];
    for &dt in &dts {
        let cf = closed_form_error(&p, dt, total);
        let eu = euler_error(&p, dt, total);
        let sr = step_response_error(&p, dt, total);
        table.push(vec![num(dt), num(p.omega() * dt), num(cf), eu.map(num).unwrap_or(json!("unstable")), num(sr)]);
        lines[0].points.push((dt, cf));
        if let Some(e) = eu {
            lines[1].points.push((dt, e));
        }
        lines[2].points.push((dt, sr.max(1e-17)));
    }
    let ns = time_per_call(size.pick(0.0, 0.02, 0.1), 1000, || {
        std::hint::black_box(spring_step(std::hint::black_box(0.3), 0.1, &p, 0.1));
    }) * 1e9;
    study.notes.push(format!(
        "One closed-form spring step costs {ns:.1} ns. With a sampled target the error is the sample-and-hold's, \
         first order in dt, and stays bounded by the target's own swing at any step; semi-implicit Euler loses \
         stability near w dt = 2 (it diverges past 100 A where marked). The held-target row is the closed form \
         against (1 + w t) e^(-w t) itself: rounding at every step size. Held-target errors of exactly 0 are \
         drawn at 1e-17."
    ));
    study.tables.push(table);
    study.plots.push(Plot {
        title: "Spring: max heave error against step size".into(),
        x_label: "dt, s".into(),
        y_label: "max |x - continuous|, m".into(),
        log_x: true,
        log_y: true,
        series: lines.to_vec(),
    });
    Ok(study)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_continuous_oracle_solves_the_ode_from_rest() {
        let w = SpringParams::default().omega();
        let big_w = std::f64::consts::TAU / PERIOD;
        let x = |t: f64| continuous(w, t);
        let h = 1e-4;
        assert!(x(0.0).abs() < 1e-12, "x(0) = {}", x(0.0));
        assert!(((x(h) - x(-h)) / (2.0 * h)).abs() < 1e-6, "x'(0) is not 0");
        for t in [0.3, 1.7, 5.0, 33.3] {
            let (v, a) = ((x(t + h) - x(t - h)) / (2.0 * h), (x(t + h) - 2.0 * x(t) + x(t - h)) / (h * h));
            let residual = a + w * w * (x(t) - A * (big_w * t).sin()) + 2.0 * w * v;
            assert!(residual.abs() < 1e-4, "t {t}: ODE residual {residual:e}");
        }
    }
}

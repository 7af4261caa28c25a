//! Exactness in time, energy conservation, late events, step-size
//! independence and determinism.

use super::{rel_diff, SplitMix64, TEST_SEED};
use crate::ewave::{DampingConfig, EwaveConfig, EwaveSolver, Explosion, HullSource};

fn quiet(n: usize, dx: f64, depth: f64) -> EwaveSolver {
    let mut cfg = EwaveConfig::new(n, dx);
    cfg.depth = depth;
    cfg.damping = DampingConfig::off();
    EwaveSolver::new(cfg, [0, 0]).unwrap()
}

fn random_state(s: &mut EwaveSolver, seed: u64) {
    let nn = s.n() * s.n();
    let mut rng = SplitMix64::new(seed);
    let h: Vec<f64> = (0..nn).map(|_| rng.symmetric()).collect();
    let phi: Vec<f64> = (0..nn).map(|_| 3.0 * rng.symmetric()).collect();
    s.set_state(&h, &phi).unwrap();
}

/// 50 steps of dt equal one step of 50 dt (f64, no sources or damping),
/// deep and finite depth. Tolerance 1e-5 relative (max-norm).
#[test]
fn fifty_small_steps_equal_one_big_step() {
    for depth in [f64::INFINITY, 3.0] {
        let mut a = quiet(64, 0.5, depth);
        random_state(&mut a, TEST_SEED);
        let mut b = quiet(64, 0.5, depth);
        random_state(&mut b, TEST_SEED);
        for _ in 0..50 {
            a.step(0.02).unwrap();
        }
        b.step(1.0).unwrap();
        let (dh, dp) = (rel_diff(b.height(), a.height()), rel_diff(b.potential(), a.potential()));
        println!("depth {depth}: rel diff h {dh:e}, phi {dp:e}");
        assert!(dh < 1e-5 && dp < 1e-5, "depth {depth}: allowed 1e-5, got h {dh:e} phi {dp:e}");
    }
}

/// `E = (rho dx^2/(2 n^2)) sum_k (g |H|^2 + a |Phi|^2)`, `a = k tanh(kd) = w^2/g`,
/// is conserved to 1e-9 relative for dt from 0.01 s to 10 s.
#[test]
fn quadratic_energy_is_conserved() {
    for depth in [f64::INFINITY, 2.0] {
        for dt in [0.01, 0.1, 1.0, 10.0] {
            let mut s = quiet(64, 1.0, depth);
            random_state(&mut s, TEST_SEED ^ 7);
            let e0 = s.spectral_energy();
            for _ in 0..5 {
                s.step(dt).unwrap();
            }
            let rel = (s.spectral_energy() - e0).abs() / e0;
            println!("depth {depth} dt {dt}: energy drift {rel:e}");
            assert!(rel < 1e-9, "depth {depth} dt {dt}: allowed 1e-9, got {rel:e}");
        }
    }
}

fn boom(time: f64) -> Explosion {
    Explosion { position: [20.3, 41.7], time, radius: 6.0, energy: 5.0e5 }
}

/// An explosion injected at its time and stepped T equals the same event
/// reported T late (evolution pre-applied), and one that falls inside a step.
/// Tolerance 1e-9 relative.
#[test]
fn late_explosion_is_exact() {
    let t = 7.3;
    let mut a = quiet(128, 1.0, f64::INFINITY);
    a.add_explosion(boom(0.0)).unwrap();
    a.step(t).unwrap();
    let mut b = quiet(128, 1.0, f64::INFINITY);
    b.step(t).unwrap();
    b.add_explosion(boom(0.0)).unwrap();
    let mut c = quiet(128, 1.0, f64::INFINITY);
    c.add_explosion(boom(2.9)).unwrap();
    c.step(t).unwrap();
    let mut d = quiet(128, 1.0, f64::INFINITY);
    d.step(t).unwrap();
    d.add_explosion(boom(2.9)).unwrap();
    let late = rel_diff(a.height(), b.height()).max(rel_diff(a.potential(), b.potential()));
    let inside = rel_diff(d.height(), c.height()).max(rel_diff(d.potential(), c.potential()));
    println!("late {late:e}, inside step {inside:e}");
    assert!(late < 1e-9, "late event: allowed 1e-9, got {late:e}");
    assert!(inside < 1e-9, "event inside a step: allowed 1e-9, got {inside:e}");
}

fn moving_run(dt: f64, steps: usize) -> EwaveSolver {
    let mut s = quiet(128, 0.5, f64::INFINITY);
    let mut hull = HullSource::new([10.0, 30.0], [3.0, 1.0], 4.0, 1.5, 0.0);
    hull.strength_rate = 0.2;
    s.add_hull(hull).unwrap();
    for _ in 0..steps {
        s.step(dt).unwrap();
    }
    s
}

/// A hull moving at constant velocity with linearly ramping strength:
/// 100 x 0.01 s vs 10 x 0.1 s after 1 s. The Duhamel integral is exact for
/// this forcing, so the tolerance is rounding-level: 1e-9 relative.
#[test]
fn moving_source_is_step_size_independent() {
    let a = moving_run(0.01, 100);
    let b = moving_run(0.1, 10);
    let c = moving_run(1.0, 1);
    let d1 = rel_diff(a.height(), b.height());
    let d2 = rel_diff(a.height(), c.height());
    println!("100x0.01 vs 10x0.1: {d1:e}; vs 1x1.0: {d2:e}");
    assert!(d1 < 1e-9, "allowed 1e-9, got {d1:e}");
    assert!(d2 < 1e-9, "one step: allowed 1e-9, got {d2:e}");
    let peak = a.height().iter().fold(0.0f64, |m, v| m.max(v.abs()));
    assert!(peak > 1e-3, "the hull must make waves, peak {peak}");
}

fn busy_run() -> EwaveSolver {
    let mut s = EwaveSolver::new(EwaveConfig::new(64, 1.0), [3, -5]).unwrap();
    random_state(&mut s, TEST_SEED ^ 99);
    s.add_hull(HullSource::new([30.0, -2.0], [2.0, 0.5], 6.0, 2.0, 0.3)).unwrap();
    s.add_explosion(boom(0.4)).unwrap();
    for k in 0..20 {
        s.step(0.05 + 0.01 * k as f64).unwrap();
        if k == 10 {
            s.recentre(5, -4);
        }
    }
    s
}

/// Two identical runs (hull, explosion, damping, foam, recentre) are
/// bit-identical.
#[test]
fn runs_are_deterministic() {
    let (a, b) = (busy_run(), busy_run());
    let bits = |s: &EwaveSolver| -> Vec<u64> {
        [s.height(), s.potential(), s.foam(), s.displacement_x()]
            .iter()
            .flat_map(|f| f.iter().map(|v| v.to_bits()))
            .collect()
    };
    assert!(bits(&a) == bits(&b), "two runs differ");
}

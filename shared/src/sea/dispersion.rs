//! Linear water-wave dispersion at finite or infinite depth, and the TMA depth factor.
//!
//! `omega^2 = g k tanh(k d)` (Airy wave theory). Deep water is a depth of `f64::INFINITY`
//! and goes through the same formulas: `k d` is clamped to 400, past which `tanh` is 1 and
//! `x sech^2 x` and `x / sinh x` are 0 to the last bit of an `f64`, so the deep limit is the
//! finite formula evaluated, not a second code path. At the clamp those values are known, so
//! the hyperbolic functions are not called there (the spectrum is evaluated millions of times
//! when a sea is built); a test checks that the result is the formula's to the bit.

/// Standard gravity, m/s^2 (the value every part of Swell uses).
pub const GRAVITY: f64 = 9.81;

/// `k d` past which the hyperbolic functions equal their deep limits in `f64`.
const KD_DEEP: f64 = 400.0;

#[inline]
fn kd(k: f64, depth: f64) -> f64 {
    (k * depth).min(KD_DEEP)
}

/// Angular frequency (rad/s) of a wave of wavenumber `k` (rad/m) at `depth` (m, may be
/// infinite). `k <= 0` gives 0.
pub fn omega(k: f64, depth: f64) -> f64 {
    if k <= 0.0 {
        return 0.0;
    }
    let x = kd(k, depth);
    let t = if x >= KD_DEEP { 1.0 } else { x.tanh() };
    (GRAVITY * k * t).sqrt()
}

/// Group speed `d omega / d k` (m/s).
pub fn group_speed(k: f64, depth: f64) -> f64 {
    if k <= 0.0 {
        // The shallow-water limit sqrt(g d); deep water has no finite limit at k = 0.
        return (GRAVITY * depth).sqrt();
    }
    let x = kd(k, depth);
    let w = omega(k, depth);
    if x >= KD_DEEP {
        return GRAVITY / (2.0 * w); // tanh x = 1, x sech^2 x = 0
    }
    let sech = 1.0 / x.cosh();
    GRAVITY * (x.tanh() + x * sech * sech) / (2.0 * w)
}

/// The TMA depth factor (Kitaigorodskii, Krasitskii and Zaslavskii 1975; Bouws et al. 1985)
/// in its exact form `phi = tanh^2(k d) / (1 + 2 k d / sinh(2 k d))`, which scales a
/// deep-water frequency spectrum to `depth`. It is 1 in deep water and `~ (k d)^2 / 2` in
/// shallow water.
pub fn tma_factor(k: f64, depth: f64) -> f64 {
    if k <= 0.0 {
        return 0.0;
    }
    let x = kd(k, depth);
    if x < 1e-6 {
        return 0.5 * x * x; // series; avoids 0/0 in 2x / sinh 2x
    }
    if x >= KD_DEEP {
        return 1.0; // tanh x = 1, 2x / sinh 2x = 0
    }
    let t = x.tanh();
    t * t / (1.0 + 2.0 * x / (2.0 * x).sinh())
}

/// The wavenumber (rad/m) of angular frequency `omega` (rad/s) at `depth`: the inverse of
/// [`omega`], by Newton's method from the deep or shallow guess, whichever is larger.
pub fn wavenumber(omega: f64, depth: f64) -> f64 {
    if omega <= 0.0 {
        return 0.0;
    }
    let deep = omega * omega / GRAVITY;
    let shallow = if depth.is_finite() { omega / (GRAVITY * depth).sqrt() } else { 0.0 };
    let mut k = deep.max(shallow);
    for _ in 0..50 {
        let f = self::omega(k, depth) - omega;
        let step = f / group_speed(k, depth);
        k -= step;
        if k <= 0.0 {
            k = 0.5 * deep.max(shallow);
        }
        if step.abs() <= 1e-15 * k {
            break;
        }
    }
    k
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn deep_limit_is_the_finite_formula() {
        for &k in &[1e-3, 0.05, 1.0, 30.0] {
            let w = omega(k, f64::INFINITY);
            assert!((w - (GRAVITY * k).sqrt()).abs() <= 1e-15 * w, "omega({k})");
            // A very deep but finite sea agrees exactly with infinity.
            assert_eq!(w, omega(k, 1e9));
            let cg = group_speed(k, f64::INFINITY);
            assert!((cg - 0.5 * w / k).abs() <= 1e-14 * cg, "cg({k}) = {cg}");
            assert_eq!(tma_factor(k, f64::INFINITY), 1.0);
        }
    }

    #[test]
    fn the_clamp_skips_the_hyperbolic_functions_without_changing_a_bit() {
        // The formulas evaluated at k d = 400, as they were before the shortcut.
        let x = KD_DEEP;
        for i in 0..2000 {
            let k = 1e-4 * 1.01f64.powi(i);
            let w = (GRAVITY * k * x.tanh()).sqrt();
            let sech = 1.0 / x.cosh();
            let cg = GRAVITY * (x.tanh() + x * sech * sech) / (2.0 * w);
            let t = x.tanh();
            let tma = t * t / (1.0 + 2.0 * x / (2.0 * x).sinh());
            for depth in [f64::INFINITY, 2.0 * KD_DEEP / k] {
                assert_eq!(omega(k, depth).to_bits(), w.to_bits(), "omega({k}, {depth})");
                assert_eq!(group_speed(k, depth).to_bits(), cg.to_bits(), "cg({k}, {depth})");
                assert_eq!(tma_factor(k, depth).to_bits(), tma.to_bits(), "tma({k}, {depth})");
            }
        }
    }

    #[test]
    fn shallow_limits() {
        let d = 0.3;
        let k = 1e-3;
        let c = (GRAVITY * d).sqrt();
        assert!((omega(k, d) / k - c).abs() < 1e-6 * c);
        assert!((group_speed(k, d) - c).abs() < 1e-6 * c);
        let x = k * d;
        assert!((tma_factor(k, d) / (0.5 * x * x) - 1.0).abs() < 1e-3);
    }

    #[test]
    fn group_speed_matches_a_finite_difference() {
        for &(k, d) in &[(0.1, 5.0), (2.0, 0.3), (0.01, 100.0), (0.5, f64::INFINITY)] {
            let h = 1e-6 * k;
            let fd = (omega(k + h, d) - omega(k - h, d)) / (2.0 * h);
            let cg = group_speed(k, d);
            assert!((fd - cg).abs() < 1e-6 * cg, "k {k} d {d}: {fd} vs {cg}");
        }
    }

    /// At `k = 0` the group speed is the shallow-water speed `sqrt(g d)` (and infinite in
    /// deep water); the TMA factor is `(k d)^2 / 2` where its series takes over (`k d` under
    /// 1e-6) and 0 on a sea of no depth, and the frequency and the wavenumber of nothing are 0.
    #[test]
    fn the_limits_at_zero() {
        for d in [0.3, 4.0, 1e4] {
            assert_eq!(group_speed(0.0, d), (GRAVITY * d).sqrt(), "depth {d}");
            assert_eq!(group_speed(-1.0, d), (GRAVITY * d).sqrt(), "depth {d}");
        }
        assert_eq!(group_speed(0.0, f64::INFINITY), f64::INFINITY);
        for (k, d) in [(1e-8, 1.0), (2e-7, 4.0), (1e-3, 1e-4)] {
            let x: f64 = k * d;
            let want = x.tanh().powi(2) / (1.0 + 2.0 * x / (2.0 * x).sinh());
            assert!((tma_factor(k, d) / want - 1.0).abs() < 1e-9, "k d = {x}: {} against {want}", tma_factor(k, d));
            assert!((tma_factor(k, d) / (0.5 * x * x) - 1.0).abs() < 1e-6, "k d = {x}");
        }
        assert_eq!(tma_factor(1.0, 0.0), 0.0, "no depth");
        assert_eq!((tma_factor(0.0, 5.0), tma_factor(-1.0, 5.0)), (0.0, 0.0));
        assert_eq!((omega(0.0, 5.0), omega(-2.0, f64::INFINITY)), (0.0, 0.0));
        assert_eq!((wavenumber(0.0, 5.0), wavenumber(-1.0, 5.0)), (0.0, 0.0));
    }

    #[test]
    fn wavenumber_inverts_omega() {
        for &d in &[0.3, 3.0, 40.0, f64::INFINITY] {
            for &w in &[0.05, 0.4, 1.3, 8.0, 40.0] {
                let k = wavenumber(w, d);
                let back = omega(k, d);
                assert!((back - w).abs() < 1e-12 * w, "d {d} w {w}: k {k} gives {back}");
            }
        }
    }
}

//! Foam of the interactive waves: the wind-wave foam model ([`crate::sea::foam`], its
//! [`FoamParams`]) driven by the interactive Jacobian, so the renderer adds two energies of
//! the same kind, made with the same tuning.
//!
//! With the choppy map `X = x + D(x)`, the Jacobian is
//! `J = (1 + dDx/dx)(1 + dDy/dy) - (dDx/dy)(dDy/dx)` (central differences on the periodic
//! grid; the wind-wave bands take theirs from their spectra). One step of `dt`, with the
//! Jacobian at the new time, exactly as `shared::foam::FoamField::step` (here in `f64`):
//!
//! ```text
//! a      = min(diffusion * dt, 0.2)                                    (explicit blur, stable)
//! blur   = (1 - 4a) e[i] + a (e[left] + e[right] + e[up] + e[down])    (periodic)
//! e'[i]  = min(1, exp(-dt / decay) blur + gain dt max(0, threshold - J[i]))
//! ```
//!
//! The GPU kernel `foam` in `shaders/ewave.wgsl` is the same step in `f32`.

pub use crate::sea::foam::FoamParams;

/// Advances `foam` by `dt` given the displacement fields at the new time.
pub(crate) fn step(p: &FoamParams, foam: &mut [f64], dxf: &[f64], dyf: &[f64], n: usize, dx: f64, dt: f64) {
    if !(dt.is_finite() && dt > 0.0) {
        return;
    }
    let inv = 0.5 / dx;
    let (thr, gain, decay, diffusion) =
        (f64::from(p.threshold), f64::from(p.gain), f64::from(p.decay_s), f64::from(p.diffusion));
    let a = (diffusion * dt).min(0.2);
    let fade = (-dt / decay.max(1e-3)).exp();
    let at = |f: &[f64], i: usize, j: usize| f[(j % n) * n + (i % n)];
    let src = foam.to_vec();
    for j in 0..n {
        for i in 0..n {
            let (ip, im, jp, jm) = (i + 1, i + n - 1, j + 1, j + n - 1);
            let dxx = (at(dxf, ip, j) - at(dxf, im, j)) * inv;
            let dxy = (at(dxf, i, jp) - at(dxf, i, jm)) * inv;
            let dyx = (at(dyf, ip, j) - at(dyf, im, j)) * inv;
            let dyy = (at(dyf, i, jp) - at(dyf, i, jm)) * inv;
            let jac = (1.0 + dxx) * (1.0 + dyy) - dxy * dyx;
            let idx = j * n + i;
            let blur = (1.0 - 4.0 * a) * src[idx]
                + a * (at(&src, ip, j) + at(&src, im, j) + at(&src, i, jp) + at(&src, i, jm));
            let inject = gain * dt * (thr - jac).max(0.0);
            let e = fade * blur + inject;
            foam[idx] = if e.is_finite() { e.min(1.0) } else { 0.0 };
        }
    }
}

/// Finite tuning with a positive decay time and non-negative gain and diffusion.
pub(crate) fn is_valid(p: &FoamParams) -> bool {
    [p.threshold, p.gain, p.decay_s, p.diffusion].iter().all(|v| v.is_finite())
        && p.gain >= 0.0
        && p.decay_s > 0.0
        && p.diffusion >= 0.0
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sea::bands::BandSpec;
    use crate::sea::cascade::{BandFields, FieldSet};
    use crate::sea::foam::FoamField;

    /// One step on a grid of 2 m cells, from foam already there, with each of the Jacobian's
    /// four derivatives non-zero, against the step written out: the derivatives of two plane
    /// waves in closed form (a central difference of `sin(k x)` is `cos(k x) sin(k dx) / dx`),
    /// the blur's neighbours found by wrapping signed indices.
    #[test]
    fn one_step_is_the_model_written_out() {
        let (n, dx, dt) = (16usize, 2.0, 0.1);
        let p = FoamParams { threshold: 0.9, gain: 10.0, decay_s: 2.5, diffusion: 1.5 };
        let l = n as f64 * dx;
        let k = |m: f64| std::f64::consts::TAU * m / l;
        let (k1, k2) = ([k(1.0), k(2.0)], [k(3.0), k(-1.0)]);
        let (amp1, amp2) = (2.0, 1.5);
        let th = |kk: [f64; 2], i: i64, j: i64| kk[0] * i as f64 * dx + kk[1] * j as f64 * dx;
        let cell = |i: i64, j: i64| (j.rem_euclid(n as i64) * n as i64 + i.rem_euclid(n as i64)) as usize;
        let mut dxf = vec![0.0; n * n];
        let mut dyf = vec![0.0; n * n];
        let mut rng = crate::ewave::tests::SplitMix64::new(7);
        let before: Vec<f64> = (0..n * n).map(|_| 0.5 + 0.5 * rng.symmetric()).collect();
        for j in 0..n as i64 {
            for i in 0..n as i64 {
                dxf[cell(i, j)] = amp1 * th(k1, i, j).sin();
                dyf[cell(i, j)] = amp2 * th(k2, i, j).cos();
            }
        }
        let mut foam = before.clone();
        step(&p, &mut foam, &dxf, &dyf, n, dx, dt);
        let a = f64::from(p.diffusion) * dt;
        let fade = (-dt / f64::from(p.decay_s)).exp();
        let (mut folded, mut capped) = (0, 0);
        for j in 0..n as i64 {
            for i in 0..n as i64 {
                let c1 = amp1 * th(k1, i, j).cos() / dx;
                let s2 = -amp2 * th(k2, i, j).sin() / dx;
                let (dxx, dxy) = (c1 * (k1[0] * dx).sin(), c1 * (k1[1] * dx).sin());
                let (dyx, dyy) = (s2 * (k2[0] * dx).sin(), s2 * (k2[1] * dx).sin());
                let jac = (1.0 + dxx) * (1.0 + dyy) - dxy * dyx;
                let near = [(1, 0), (-1, 0), (0, 1), (0, -1)].map(|(di, dj)| before[cell(i + di, j + dj)]);
                let blur = (1.0 - 4.0 * a) * before[cell(i, j)] + a * near.iter().sum::<f64>();
                let raw = fade * blur + f64::from(p.gain) * dt * (f64::from(p.threshold) - jac).max(0.0);
                folded += usize::from(jac < f64::from(p.threshold));
                capped += usize::from(raw > 1.0);
                let got = foam[cell(i, j)];
                assert!((got - raw.min(1.0)).abs() < 1e-12, "cell ({i}, {j}): {got} against {}", raw.min(1.0));
            }
        }
        // The case tests what it says: some cells fold and some do not, and some reach the cap.
        assert!(folded > 0 && folded < n * n && capped > 0, "folded {folded}, capped {capped}");
    }

    /// A step of 0, of less than 0 or of NaN leaves the foam as it was.
    #[test]
    fn a_step_that_is_not_forward_changes_nothing() {
        let n = 8;
        let before: Vec<f64> = (0..n * n).map(|i| (i % 7) as f64 / 7.0).collect();
        let dxf: Vec<f64> = (0..n * n).map(|i| 3.0 * (i as f64).sin()).collect();
        for dt in [0.0, -0.1, -1e9, f64::NAN, f64::INFINITY] {
            let mut foam = before.clone();
            step(&FoamParams::default(), &mut foam, &dxf, &dxf, n, 1.0, dt);
            assert_eq!(foam, before, "dt = {dt}");
        }
    }

    /// The eWave foam step and the wind-wave `FoamField::step` give the same energy (to f32
    /// rounding) for the same Jacobian: one model. `Dx = c sin(2 pi x / 8)` with `Dy = 0`
    /// has `J = 1 + dDx/dx`, which folds below the threshold on every eighth column.
    #[test]
    fn ewave_foam_is_the_wind_wave_foam_model() {
        let (n, dx, dt) = (16, 1.0, 0.1);
        let p = FoamParams::default();
        let w = std::f64::consts::TAU / 8.0;
        let dxf: Vec<f64> = (0..n * n).map(|i| 1.5 * (w * (i % n) as f64).sin()).collect();
        let dyf = vec![0.0; n * n];
        let spec = BandSpec { index: 0, patch_m: n as f64 * dx, n, k_min: 0.0, k_max: 1.0 };
        let mut band = BandFields::zeroed(spec, FieldSet::All);
        for i in 0..n * n {
            let (x, y) = (i % n, i / n);
            let ddx = (dxf[y * n + (x + 1) % n] - dxf[y * n + (x + n - 1) % n]) * 0.5 / dx;
            band.packed_mut(2)[i].im = ddx as f32; // Jxx; Jyy = Jxy = 0
        }
        let (mut ours, mut wind) = (vec![0.0; n * n], FoamField::new(n));
        for _ in 0..30 {
            step(&p, &mut ours, &dxf, &dyf, n, dx, dt);
            wind.step(&band, dt, &p);
        }
        let most = ours.iter().fold(0.0f64, |m, &e| m.max(e));
        assert!(most > 0.1, "the fold raised no foam: {most}");
        let err = ours.iter().zip(wind.energy()).fold(0.0f64, |m, (a, &b)| m.max((a - f64::from(b)).abs()));
        assert!(err < 1e-5, "eWave foam vs wind-wave foam: {err:e} (allowed 1e-5, f32 rounding)");
    }
}

//! Foam as "turbulent energy" (the talk's "Foam"): injected where a band's Jacobian falls
//! below a threshold (a wave top about to break), dissipated by blur and fade, summed over
//! bands by the renderer. A field per band, stepped with the band's fields; the CPU reference
//! of the GPU kernel in `shaders/sea_cascade.wgsl` (`foam`).
//!
//! One step of `dt`:
//!
//! ```text
//! a      = min(diffusion * dt, 0.2)                      (explicit blur weight, stable)
//! blur   = (1 - 4a) e[i] + a (e[left] + e[right] + e[up] + e[down])   (periodic)
//! e'[i]  = min(1, exp(-dt / decay) blur + gain dt max(0, threshold - J[i]))
//! ```
//!
//! Unlike the waves, foam has memory: it depends on the history of steps, not on the time
//! alone. Every client evolves it from its own frames; it is a picture, never state.

use crate::sea::cascade::BandFields;

/// Foam tuning.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FoamParams {
    /// Jacobian below which energy is injected (1 is a flat sea, 0 a fold).
    pub threshold: f32,
    /// Injection rate per unit of Jacobian deficit, 1/s.
    pub gain: f32,
    /// Fade time constant, s.
    pub decay_s: f32,
    /// Blur (diffusion) rate, 1/s, in grid cells.
    pub diffusion: f32,
}

impl Default for FoamParams {
    fn default() -> Self {
        FoamParams { threshold: 0.75, gain: 4.0, decay_s: 2.5, diffusion: 1.5 }
    }
}

/// One band's foam energy, `N x N`, in `[0, 1]`.
#[derive(Debug, Clone, PartialEq)]
pub struct FoamField {
    n: usize,
    energy: Vec<f32>,
    scratch: Vec<f32>,
}

impl FoamField {
    /// No foam on an `n x n` grid.
    pub fn new(n: usize) -> Self {
        FoamField { n, energy: vec![0.0; n * n], scratch: vec![0.0; n * n] }
    }

    /// The energy, row-major.
    pub fn energy(&self) -> &[f32] {
        &self.energy
    }

    /// Advances by `dt` seconds with the band's fields at the new time. A `dt` that is not a
    /// positive finite number changes nothing.
    ///
    /// # Panics
    ///
    /// If `band` is of another size.
    pub fn step(&mut self, band: &BandFields, dt: f64, p: &FoamParams) {
        assert_eq!(band.spec.n, self.n, "foam of another band size");
        if !(dt.is_finite() && dt > 0.0) {
            return;
        }
        let dt = dt as f32;
        let n = self.n;
        let a = (p.diffusion * dt).min(0.2);
        let fade = (-dt / p.decay_s.max(1e-3)).exp();
        for iy in 0..n {
            for ix in 0..n {
                let e = &self.energy;
                let at = |x: usize, y: usize| e[y * n + x];
                let i = iy * n + ix;
                let blur = (1.0 - 4.0 * a) * e[i]
                    + a * (at((ix + n - 1) % n, iy)
                        + at((ix + 1) % n, iy)
                        + at(ix, (iy + n - 1) % n)
                        + at(ix, (iy + 1) % n));
                let inject = p.gain * dt * (p.threshold - band.jacobian(i)).max(0.0);
                self.scratch[i] = (fade * blur + inject).min(1.0);
            }
        }
        std::mem::swap(&mut self.energy, &mut self.scratch);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sea::bands::BandSpec;

    fn band(n: usize, jac: impl Fn(usize) -> f32) -> BandFields {
        let spec = BandSpec { index: 0, patch_m: 10.0, n, k_min: 0.0, k_max: 1.0 };
        let mut f = BandFields::zeroed(spec, crate::sea::cascade::FieldSet::All);
        // J = (1 + Jxx)(1 + Jyy) - Jxy^2 with Jyy = Jxy = 0: J = 1 + Jxx.
        for i in 0..n * n {
            f.packed_mut(2)[i].im = jac(i) - 1.0;
        }
        f
    }

    #[test]
    fn injects_only_below_the_threshold_and_fades_exactly() {
        let p = FoamParams { diffusion: 0.0, ..Default::default() };
        let b = band(8, |i| if i == 10 { 0.0 } else { 1.0 });
        let mut f = FoamField::new(8);
        f.step(&b, 0.1, &p);
        let e0 = f.energy()[10];
        assert!((e0 - p.gain * 0.1 * p.threshold).abs() < 1e-6, "{e0}");
        assert!(f.energy().iter().enumerate().all(|(i, &e)| i == 10 || e == 0.0));
        let calm = band(8, |_| 1.0);
        f.step(&calm, 0.5, &p);
        let want = e0 * (-0.5f32 / p.decay_s).exp();
        assert!((f.energy()[10] - want).abs() < 1e-6, "{} vs {want}", f.energy()[10]);
    }

    /// One step on a rough field, from foam already there, with a blur weight under its cap
    /// and Jacobians above, below and far below the threshold, against the step written out in
    /// `f64` with the neighbours found by wrapping signed indices.
    #[test]
    fn one_step_is_the_model_written_out() {
        let n = 8usize;
        let p = FoamParams { threshold: 0.75, gain: 4.0, decay_s: 2.5, diffusion: 1.5 };
        let dt = 0.1;
        let jac = |i: usize| [1.3, 0.9, 0.7, 0.2, -0.4, -3.0][(i * 7) % 6];
        let b = band(n, jac);
        let mut f = FoamField::new(n);
        for (i, e) in f.energy.iter_mut().enumerate() {
            *e = ((i * 37 + 11) % 53) as f32 / 53.0;
        }
        let before = f.energy.clone();
        f.step(&b, dt, &p);
        let e =
            |x: i64, y: i64| f64::from(before[(y.rem_euclid(n as i64) * n as i64 + x.rem_euclid(n as i64)) as usize]);
        let a = f64::from(p.diffusion) * dt;
        assert!(a < 0.2, "the test needs a blur under its cap");
        let fade = (-dt / f64::from(p.decay_s)).exp();
        let (mut capped, mut injected) = (0, 0);
        for iy in 0..n as i64 {
            for ix in 0..n as i64 {
                let i = (iy * n as i64 + ix) as usize;
                let blur =
                    (1.0 - 4.0 * a) * e(ix, iy) + a * (e(ix - 1, iy) + e(ix + 1, iy) + e(ix, iy - 1) + e(ix, iy + 1));
                let deficit = (f64::from(p.threshold) - f64::from(jac(i))).max(0.0);
                let raw = fade * blur + f64::from(p.gain) * dt * deficit;
                capped += usize::from(raw > 1.0);
                injected += usize::from(deficit > 0.0 && raw < 1.0);
                let got = f64::from(f.energy()[i]);
                assert!((got - raw.min(1.0)).abs() < 1e-6, "cell ({ix}, {iy}): {got} vs {}", raw.min(1.0));
            }
        }
        assert!(capped > 0 && injected > 0, "the test needs capped and injected cells: {capped}, {injected}");
    }

    #[test]
    #[should_panic(expected = "another band size")]
    fn a_band_of_another_size_is_refused() {
        FoamField::new(8).step(&band(16, |_| 1.0), 0.1, &FoamParams::default());
    }

    #[test]
    fn blur_conserves_energy_and_stays_bounded() {
        let p = FoamParams { gain: 0.0, decay_s: 1e9, diffusion: 100.0, ..Default::default() };
        let mut f = FoamField::new(16);
        f.energy[5 * 16 + 7] = 1.0;
        let calm = band(16, |_| 1.0);
        for _ in 0..50 {
            f.step(&calm, 1.0, &p);
        }
        let total: f32 = f.energy().iter().sum();
        assert!((total - 1.0).abs() < 1e-4, "total {total}");
        assert!(f.energy().iter().all(|&e| (0.0..=1.0).contains(&e)));
        // Hostile steps change nothing; huge injection saturates at 1.
        let before = f.clone();
        for dt in [0.0, -1.0, f64::NAN, f64::INFINITY] {
            f.step(&calm, dt, &p);
        }
        assert_eq!(f, before);
        let folded = band(16, |_| -5.0);
        f.step(&folded, 10.0, &FoamParams::default());
        assert!(f.energy().iter().all(|&e| e == 1.0));
    }
}

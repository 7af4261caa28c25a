//! Foam of the interactive waves, with the same math as wind-wave foam.
//!
//! With the choppy map `X = x + D(x)`, the Jacobian is
//! `J = (1 + dDx/dx)(1 + dDy/dy) - (dDx/dy)(dDy/dx)` (central differences on
//! the periodic grid). Per step:
//! 1. injection `f += gain * max(0, threshold - J) * dt` (crests fold as J
//!    drops below the threshold),
//! 2. decay `f *= exp(-dt / decay_time)` (exact),
//! 3. blur: one explicit diffusion step `f += beta * (mean of 4 neighbours - f)`
//!    with `beta = min(4 blur dt / dx^2, 1/2)` (diffusivity `blur` m^2/s,
//!    clamped for stability),
//! 4. clamp to `[0, 1]`.

/// Foam parameters.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FoamConfig {
    /// Jacobian below which foam is injected.
    pub threshold: f64,
    /// Injection rate per unit Jacobian deficit, 1/s.
    pub gain: f64,
    /// e-folding decay time, s.
    pub decay_time: f64,
    /// Blur diffusivity, m^2/s.
    pub blur: f64,
}

impl Default for FoamConfig {
    fn default() -> Self {
        Self { threshold: 0.7, gain: 4.0, decay_time: 3.0, blur: 0.05 }
    }
}

impl FoamConfig {
    /// Advances `foam` by `dt` given the displacement fields.
    pub(crate) fn step(&self, foam: &mut [f64], dxf: &[f64], dyf: &[f64], n: usize, dx: f64, dt: f64) {
        let inv = 0.5 / dx;
        let decay = (-dt / self.decay_time).exp();
        let at = |f: &[f64], i: usize, j: usize| f[(j % n) * n + (i % n)];
        for j in 0..n {
            for i in 0..n {
                let (ip, im, jp, jm) = (i + 1, i + n - 1, j + 1, j + n - 1);
                let dxx = (at(dxf, ip, j) - at(dxf, im, j)) * inv;
                let dxy = (at(dxf, i, jp) - at(dxf, i, jm)) * inv;
                let dyx = (at(dyf, ip, j) - at(dyf, im, j)) * inv;
                let dyy = (at(dyf, i, jp) - at(dyf, i, jm)) * inv;
                let jac = (1.0 + dxx) * (1.0 + dyy) - dxy * dyx;
                let idx = j * n + i;
                let inject = self.gain * (self.threshold - jac).max(0.0) * dt;
                foam[idx] = (foam[idx] + inject) * decay;
            }
        }
        let beta = (4.0 * self.blur * dt / (dx * dx)).min(0.5);
        if beta > 0.0 {
            let src = foam.to_vec();
            for j in 0..n {
                for i in 0..n {
                    let mean = 0.25
                        * (at(&src, i + 1, j) + at(&src, i + n - 1, j) + at(&src, i, j + 1) + at(&src, i, j + n - 1));
                    let idx = j * n + i;
                    foam[idx] = src[idx] + beta * (mean - src[idx]);
                }
            }
        }
        for f in foam.iter_mut() {
            *f = if f.is_finite() { f.clamp(0.0, 1.0) } else { 0.0 };
        }
    }

    /// Finite, positive decay time, non-negative gain and blur.
    pub(crate) fn is_valid(&self) -> bool {
        self.threshold.is_finite()
            && self.gain.is_finite()
            && self.gain >= 0.0
            && self.decay_time.is_finite()
            && self.decay_time > 0.0
            && self.blur.is_finite()
            && self.blur >= 0.0
    }
}

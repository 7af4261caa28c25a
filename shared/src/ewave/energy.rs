//! Energy diagnostics of the solver state.

use super::fft::neg;
use super::EwaveSolver;
use rustfft::num_complex::Complex64;

impl EwaveSolver {
    /// Total wave energy `(rho dx^2 / (2 n^2)) sum_k (g |H|^2 + a |Phi|^2)`, J.
    pub fn spectral_energy(&mut self) -> f64 {
        let n = self.config.n;
        let g = self.config.gravity;
        for (z, (&h, &p)) in self.spec.iter_mut().zip(self.h.iter().zip(&self.phi)) {
            *z = Complex64::new(h, p);
        }
        self.fft.forward(&mut self.spec);
        let mut sum = 0.0;
        for j in 0..n {
            for i in 0..n {
                let idx = j * n + i;
                let z = self.spec[idx];
                let zm = self.spec[neg(j, n) * n + neg(i, n)].conj();
                let hk = (z + zm) * 0.5;
                let pk = (z - zm) * Complex64::new(0.0, -0.5);
                sum += g * hk.norm_sqr() + self.modes.a[idx] * pk.norm_sqr();
            }
        }
        let dx = self.config.dx;
        self.config.density * dx * dx * sum / (2.0 * (n * n) as f64)
    }

    /// Energy density per cell, `(rho/2)(g h^2 + phi (a phi))`, J/m^2.
    pub fn energy_density(&mut self) -> Vec<f64> {
        for (z, &p) in self.spec.iter_mut().zip(&self.phi) {
            *z = Complex64::new(p, 0.0);
        }
        self.fft.forward(&mut self.spec);
        for (z, &a) in self.spec.iter_mut().zip(&self.modes.a) {
            *z *= a;
        }
        self.fft.inverse(&mut self.spec);
        let (g, rho) = (self.config.gravity, self.config.density);
        (0..self.h.len()).map(|i| 0.5 * rho * (g * self.h[i] * self.h[i] + self.phi[i] * self.spec[i].re)).collect()
    }
}

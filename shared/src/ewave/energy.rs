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

#[cfg(test)]
mod tests {
    use super::super::tests::SplitMix64;
    use super::super::{EwaveConfig, EwaveSolver};

    fn solver(n: usize, dx: f64) -> EwaveSolver {
        EwaveSolver::new(EwaveConfig::new(n, dx), [0, 0]).expect("a valid config")
    }

    /// Each term alone against its closed form: a plane wave of height `A cos(k x)` holds
    /// `rho g A^2 L^2 / 4` (the mean of `cos^2` is a half), and one of potential `B cos(k x)`
    /// holds `rho a(k) B^2 L^2 / 4` with `a = k` in deep water; the cell densities sum to
    /// the same.
    #[test]
    fn a_plane_wave_holds_its_closed_form_energy() {
        let (n, dx) = (64, 1.5);
        let l = n as f64 * dx;
        let k = std::f64::consts::TAU * 3.0 / l;
        let wave: Vec<f64> = (0..n * n).map(|c| (k * (c % n) as f64 * dx).cos()).collect();
        let zero = vec![0.0; n * n];
        let (amp_h, amp_phi) = (0.7, 2.3);
        let mut s = solver(n, dx);
        let (g, rho) = (s.config.gravity, s.config.density);
        for (h, phi, expected) in [
            (wave.iter().map(|w| amp_h * w).collect::<Vec<_>>(), zero.clone(), rho * g * amp_h * amp_h * l * l / 4.0),
            (zero.clone(), wave.iter().map(|w| amp_phi * w).collect(), rho * k * amp_phi * amp_phi * l * l / 4.0),
        ] {
            s.set_state(&h, &phi).expect("a finite state");
            let spectral = s.spectral_energy();
            let cells: f64 = s.energy_density().iter().sum::<f64>() * dx * dx;
            assert!((spectral - expected).abs() < 1e-9 * expected, "spectral {spectral} against {expected}");
            assert!((cells - expected).abs() < 1e-9 * expected, "cells {cells} against {expected}");
        }
    }

    /// For any state the two agree (Parseval): the spectral sum is the cells' densities
    /// summed over the area.
    #[test]
    fn the_spectral_energy_is_the_cells_summed() {
        let (n, dx) = (64, 0.8);
        let mut rng = SplitMix64::new(11);
        let h: Vec<f64> = (0..n * n).map(|_| 0.3 * rng.symmetric()).collect();
        let phi: Vec<f64> = (0..n * n).map(|_| 1.1 * rng.symmetric()).collect();
        let mut s = solver(n, dx);
        s.set_state(&h, &phi).expect("a finite state");
        let spectral = s.spectral_energy();
        let cells: f64 = s.energy_density().iter().sum::<f64>() * dx * dx;
        assert!(spectral > 0.0 && (spectral - cells).abs() < 1e-9 * spectral, "spectral {spectral}, cells {cells}");
    }
}

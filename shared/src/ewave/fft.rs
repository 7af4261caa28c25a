//! 2-D complex FFT on an `n x n` row-major grid built from rustfft 1-D plans
//! (rows, transpose, rows, transpose), plus the wavenumber table.

use rustfft::num_complex::Complex64;
use rustfft::{Fft, FftPlanner};
use std::f64::consts::PI;
use std::fmt;
use std::sync::Arc;

/// Planned forward and inverse transforms of size `n x n`.
pub(crate) struct Fft2 {
    n: usize,
    forward: Arc<dyn Fft<f64>>,
    inverse: Arc<dyn Fft<f64>>,
    scratch: Vec<Complex64>,
}

impl fmt::Debug for Fft2 {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("Fft2").field("n", &self.n).finish()
    }
}

impl Fft2 {
    /// Plans both directions for an `n x n` grid.
    pub(crate) fn new(n: usize) -> Self {
        let mut planner = FftPlanner::new();
        let forward = planner.plan_fft_forward(n);
        let inverse = planner.plan_fft_inverse(n);
        let len = forward.get_inplace_scratch_len().max(inverse.get_inplace_scratch_len());
        Self { n, forward, inverse, scratch: vec![Complex64::new(0.0, 0.0); len] }
    }

    /// Unnormalised forward transform, `e^{-i k.x}`.
    pub(crate) fn forward(&mut self, data: &mut [Complex64]) {
        let plan = Arc::clone(&self.forward);
        self.run(plan.as_ref(), data);
    }

    /// Inverse transform, `e^{+i k.x}`, scaled by `1 / n^2`.
    pub(crate) fn inverse(&mut self, data: &mut [Complex64]) {
        let plan = Arc::clone(&self.inverse);
        self.run(plan.as_ref(), data);
        let s = 1.0 / (self.n * self.n) as f64;
        for z in data.iter_mut() {
            *z *= s;
        }
    }

    fn run(&mut self, plan: &dyn Fft<f64>, data: &mut [Complex64]) {
        debug_assert_eq!(data.len(), self.n * self.n);
        plan.process_with_scratch(data, &mut self.scratch);
        transpose(data, self.n);
        plan.process_with_scratch(data, &mut self.scratch);
        transpose(data, self.n);
    }
}

fn transpose(data: &mut [Complex64], n: usize) {
    for j in 0..n {
        for i in (j + 1)..n {
            data.swap(j * n + i, i * n + j);
        }
    }
}

/// Signed wavenumber of FFT bin `m` (rad/m); the Nyquist bin is negative.
pub(crate) fn wavenumber(m: usize, n: usize, dx: f64) -> f64 {
    let s = if m < n / 2 { m as f64 } else { m as f64 - n as f64 };
    2.0 * PI * s / (n as f64 * dx)
}

/// Index of the bin holding `-k` for bin `m`.
pub(crate) fn neg(m: usize, n: usize) -> usize {
    (n - m) % n
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A plane wave `e^{+i 2 pi (mx x + my y) / n}` transforms forward to `n^2` in bin
    /// `(mx, my)` (row-major: row `my`, column `mx`) and to nothing elsewhere, so the sign
    /// convention and the two transposes are the ones documented; the inverse brings it back.
    #[test]
    fn a_plane_wave_lands_in_its_own_bin_and_comes_back() {
        let n = 16;
        let mut fft = Fft2::new(n);
        for (mx, my) in [(1, 0), (0, 3), (2, 5), (15, 9), (8, 8)] {
            let wave: Vec<Complex64> = (0..n * n)
                .map(|c| {
                    let (x, y) = ((c % n) as f64, (c / n) as f64);
                    Complex64::from_polar(1.0, 2.0 * PI * (mx as f64 * x + my as f64 * y) / n as f64)
                })
                .collect();
            let mut data = wave.clone();
            fft.forward(&mut data);
            for (c, z) in data.iter().enumerate() {
                let want = if c == my * n + mx { (n * n) as f64 } else { 0.0 };
                assert!((z - Complex64::new(want, 0.0)).norm() < 1e-9, "wave ({mx}, {my}), bin {c}: {z}");
            }
            fft.inverse(&mut data);
            for (z, w) in data.iter().zip(&wave) {
                assert!((z - w).norm() < 1e-12, "wave ({mx}, {my}): {z} came back for {w}");
            }
        }
    }

    /// Bins below `n / 2` are positive, the Nyquist bin and those above are negative, `neg`
    /// pairs each bin with its mirror (0 and Nyquist with themselves).
    #[test]
    fn bins_have_signed_wavenumbers_and_mirrors() {
        let (n, dx) = (8, 0.5);
        let dk = 2.0 * PI / (n as f64 * dx);
        let want = [0.0, 1.0, 2.0, 3.0, -4.0, -3.0, -2.0, -1.0];
        for (m, s) in want.iter().enumerate() {
            assert!((wavenumber(m, n, dx) - s * dk).abs() < 1e-12, "bin {m}: {}", wavenumber(m, n, dx));
        }
        let mirrors: Vec<usize> = (0..n).map(|m| neg(m, n)).collect();
        assert_eq!(mirrors, [0, 7, 6, 5, 4, 3, 2, 1]);
    }

    /// The plans print as their size (rustfft's plans have no `Debug` of their own).
    #[test]
    fn a_plan_prints_its_size() {
        assert_eq!(format!("{:?}", Fft2::new(8)), "Fft2 { n: 8 }");
    }
}

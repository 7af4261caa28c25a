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

//! Comparison solvers for study 4. **Baselines only**: they exist to show where explicit
//! time stepping fails, and are not used anywhere in Swell.
//!
//! - [`IwaveStyle`]: the iWave scheme's time stepping (Tessendorf 2004: explicit,
//!   second-order leapfrog `h' = 2h - h_prev - g dt^2 A[h]`), with the vertical-derivative
//!   operator applied exactly in Fourier space (`A = k tanh(k d)`, where iWave convolves
//!   with a truncated kernel). Only the time discretisation differs from eWave, so any
//!   difference is the explicit stepping's. Stable while `w_max dt < 2`, `w_max` the
//!   frequency of the grid's shortest wave.
//! - [`LeapfrogWave`]: the shallow-water wave equation `h_tt = g d laplacian(h)` with the
//!   5-point Laplacian and leapfrog in time, the classic game-water solver. It is a model
//!   of the dispersive problem only where `k d` is small, and is stable while
//!   `c dt / dx <= 1/sqrt(2)`, `c = sqrt(g d)`.
//!
//! Both start from rest (`h_t = 0`) with the second-order Taylor start
//! `h_1 = h_0 + dt^2/2 h_tt(0)`, and both use the periodic grid of the eWave solver.

use rustfft::num_complex::Complex64;
use rustfft::{Fft, FftPlanner};
use std::sync::Arc;

/// Rows then columns through one 1-D plan (the grid is square).
#[derive(Clone)]
struct Fft2 {
    n: usize,
    forward: Arc<dyn Fft<f64>>,
    inverse: Arc<dyn Fft<f64>>,
    col: Vec<Complex64>,
}

impl std::fmt::Debug for Fft2 {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "Fft2({})", self.n)
    }
}

impl Fft2 {
    fn new(n: usize) -> Self {
        let mut p = FftPlanner::new();
        Fft2 {
            n,
            forward: p.plan_fft_forward(n),
            inverse: p.plan_fft_inverse(n),
            col: vec![Complex64::new(0.0, 0.0); n],
        }
    }

    fn run(&mut self, data: &mut [Complex64], forward: bool) {
        let plan = if forward { &self.forward } else { &self.inverse };
        plan.process(data);
        let n = self.n;
        for i in 0..n {
            for j in 0..n {
                self.col[j] = data[j * n + i];
            }
            plan.process(&mut self.col);
            for j in 0..n {
                data[j * n + i] = self.col[j];
            }
        }
    }
}

/// `k tanh(k d)` for every FFT bin of an `n x n` grid of spacing `dx` (rustfft order).
fn vertical_operator(n: usize, dx: f64, depth: f64) -> Vec<f64> {
    let freq = |m: usize| {
        let m = if m < n / 2 { m as f64 } else { m as f64 - n as f64 };
        std::f64::consts::TAU * m / (n as f64 * dx)
    };
    let mut a = vec![0.0; n * n];
    for j in 0..n {
        for i in 0..n {
            let k = freq(i).hypot(freq(j));
            a[j * n + i] = k * (k * depth).min(400.0).tanh();
        }
    }
    a
}

/// iWave-style explicit leapfrog with the exact spectral vertical-derivative operator.
#[derive(Debug, Clone)]
pub struct IwaveStyle {
    n: usize,
    g: f64,
    a: Vec<f64>,
    fft: Fft2,
    h: Vec<f64>,
    prev: Vec<f64>,
    work: Vec<Complex64>,
    started: bool,
}

impl IwaveStyle {
    /// A solver at rest with height `h0` on an `n x n` grid of spacing `dx`, depth `depth`.
    pub fn new(n: usize, dx: f64, depth: f64, g: f64, h0: &[f64]) -> Self {
        IwaveStyle {
            n,
            g,
            a: vertical_operator(n, dx, depth),
            fft: Fft2::new(n),
            h: h0.to_vec(),
            prev: h0.to_vec(),
            work: vec![Complex64::new(0.0, 0.0); n * n],
            started: false,
        }
    }

    /// `g A[h]` into `out` (one forward and one inverse 2-D FFT).
    fn accel(&mut self) -> Vec<f64> {
        for (w, &h) in self.work.iter_mut().zip(&self.h) {
            *w = Complex64::new(h, 0.0);
        }
        self.fft.run(&mut self.work, true);
        for (w, &a) in self.work.iter_mut().zip(&self.a) {
            *w *= a * self.g;
        }
        self.fft.run(&mut self.work, false);
        let scale = 1.0 / (self.n * self.n) as f64;
        self.work.iter().map(|w| w.re * scale).collect()
    }

    /// One step of `dt`.
    pub fn step(&mut self, dt: f64) {
        let acc = self.accel();
        let d2 = dt * dt;
        for ((h, p), a) in self.h.iter_mut().zip(self.prev.iter_mut()).zip(&acc) {
            let next = if self.started { 2.0 * *h - *p - d2 * a } else { *h - 0.5 * d2 * a };
            *p = *h;
            *h = next;
        }
        self.started = true;
    }

    /// The height field.
    pub fn height(&self) -> &[f64] {
        &self.h
    }
}

/// Leapfrog on the shallow-water wave equation with the 5-point Laplacian.
#[derive(Debug, Clone)]
pub struct LeapfrogWave {
    n: usize,
    c2_over_dx2: f64,
    h: Vec<f64>,
    prev: Vec<f64>,
    next: Vec<f64>,
    started: bool,
}

impl LeapfrogWave {
    /// A solver at rest with height `h0`, wave speed `sqrt(g depth)`.
    pub fn new(n: usize, dx: f64, depth: f64, g: f64, h0: &[f64]) -> Self {
        LeapfrogWave {
            n,
            c2_over_dx2: g * depth / (dx * dx),
            h: h0.to_vec(),
            prev: h0.to_vec(),
            next: vec![0.0; n * n],
            started: false,
        }
    }

    /// One step of `dt`.
    pub fn step(&mut self, dt: f64) {
        let n = self.n;
        let r = self.c2_over_dx2 * dt * dt;
        for j in 0..n {
            let (jm, jp) = ((j + n - 1) % n, (j + 1) % n);
            for i in 0..n {
                let (im, ip) = ((i + n - 1) % n, (i + 1) % n);
                let c = self.h[j * n + i];
                let lap = self.h[j * n + im] + self.h[j * n + ip] + self.h[jm * n + i] + self.h[jp * n + i] - 4.0 * c;
                self.next[j * n + i] =
                    if self.started { 2.0 * c - self.prev[j * n + i] + r * lap } else { c + 0.5 * r * lap };
            }
        }
        std::mem::swap(&mut self.prev, &mut self.h);
        std::mem::swap(&mut self.h, &mut self.next);
        self.started = true;
    }

    /// The height field.
    pub fn height(&self) -> &[f64] {
        &self.h
    }
}

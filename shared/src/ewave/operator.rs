//! The exact per-wavenumber exponential operator and its Duhamel integrals.
//!
//! State `(h, phi)` obeys `dh/dt = a phi`, `dphi/dt = -g h + F` with
//! `a = w^2 / g`. All coefficients are written with `sinc` forms so that the
//! `w -> 0` (k = 0) limit needs no special branch.

use rustfft::num_complex::Complex64;

/// Clamp on `k d` so that infinite depth goes through the same formula.
const KD_MAX: f64 = 400.0;

/// `(w, a)` for wavenumber magnitude `k`: `a = k tanh(k d)`, `w = sqrt(g a)`.
pub(crate) fn dispersion(k: f64, depth: f64, g: f64) -> (f64, f64) {
    if k <= 0.0 {
        return (0.0, 0.0);
    }
    let kd = (k * depth).min(KD_MAX);
    let a = k * kd.tanh();
    ((g * a).sqrt(), a)
}

/// `sin(x) / x`, accurate near 0.
pub(crate) fn sinc(x: f64) -> f64 {
    if x.abs() < 1e-4 {
        1.0 - x * x / 6.0
    } else {
        x.sin() / x
    }
}

/// Free propagator over `t`: `h' = c h + sh phi`, `phi' = c phi - sp h`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Propagator {
    /// `cos(w t)`.
    pub c: f64,
    /// `a t sinc(w t)`, the `phi -> h` coefficient.
    pub sh: f64,
    /// `g t sinc(w t)`, the `h -> phi` coefficient.
    pub sp: f64,
}

impl Propagator {
    /// Coefficients for angular frequency `w`, `a = w^2/g`, over time `t`.
    pub fn new(w: f64, a: f64, g: f64, t: f64) -> Self {
        let x = w * t;
        let s = sinc(x);
        Self { c: x.cos(), sh: a * t * s, sp: g * t * s }
    }

    /// Applies the propagator to a complex `(H, Phi)` pair.
    #[inline]
    pub(crate) fn apply(&self, h: Complex64, phi: Complex64) -> (Complex64, Complex64) {
        (h * self.c + phi * self.sh, phi * self.c - h * self.sp)
    }
}

/// `E_m(z) = int_0^1 u^m e^{z u} du` for `m = 0, 1` (returned as a pair).
pub(crate) fn e01(z: Complex64) -> (Complex64, Complex64) {
    if z.norm() < 1.0 {
        // Series: E_m(z) = sum_n z^n / (n! (n + m + 1)).
        let mut term = Complex64::new(1.0, 0.0);
        let mut e0 = Complex64::new(0.0, 0.0);
        let mut e1 = Complex64::new(0.0, 0.0);
        for n in 0..24 {
            let nf = n as f64;
            e0 += term / (nf + 1.0);
            e1 += term / (nf + 2.0);
            term = term * z / (nf + 1.0);
        }
        (e0, e1)
    } else {
        let ez = z.exp();
        let e0 = (ez - 1.0) / z;
        let e1 = (ez * (z - 1.0) + 1.0) / (z * z);
        (e0, e1)
    }
}

/// Exact response over a step `t` to the forcing
/// `F(s) = (f0 + f1 s / t) e^{-i omega_src s}` added to `dphi/dt`, for a mode
/// of frequency `w` (`a = w^2/g`). Returns `(dH, dPhi)`.
///
/// With `J_m^{+-} = e^{+-i w t} t E_m(-i (omega_src +- w) t)`:
/// `int cos(w(t-s)) (s/t)^m e^{-i omega_src s} ds = (J+ + J-)/2` and
/// `int sin(w(t-s)) ... ds = (J+ - J-)/(2i)`; then
/// `dH = (w/g) (f0 S_0 + f1 S_1)`, `dPhi = f0 C_0 + f1 C_1`.
pub(crate) fn moving_forcing(
    w: f64,
    g: f64,
    t: f64,
    omega_src: f64,
    f0: Complex64,
    f1: Complex64,
) -> (Complex64, Complex64) {
    let rot = Complex64::from_polar(1.0, w * t);
    let (p0, p1) = e01(Complex64::new(0.0, -(omega_src + w) * t));
    let (m0, m1) = e01(Complex64::new(0.0, -(omega_src - w) * t));
    let jp0 = rot * p0 * t;
    let jp1 = rot * p1 * t;
    let jm0 = rot.conj() * m0 * t;
    let jm1 = rot.conj() * m1 * t;
    let half = 0.5;
    let c0 = (jp0 + jm0) * half;
    let c1 = (jp1 + jm1) * half;
    let minus_i_half = Complex64::new(0.0, -0.5);
    let s0 = (jp0 - jm0) * minus_i_half;
    let s1 = (jp1 - jm1) * minus_i_half;
    let dh = (f0 * s0 + f1 * s1) * (w / g);
    let dphi = f0 * c0 + f1 * c1;
    (dh, dphi)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `a = k tanh(k d)` and `w^2 = g a` at finite depth, with the shallow-water and
    /// deep-water limits (`w = k sqrt(g d)`, `w^2 = g k`), and nothing for `k <= 0`.
    #[test]
    fn dispersion_is_the_finite_depth_relation() {
        let g = 9.81;
        for (k, d) in [(0.5, 2.0), (0.05, 3.0), (2.0, 0.7), (1.3, 40.0)] {
            let (w, a) = dispersion(k, d, g);
            let exact = k * (k * d).tanh();
            assert!((a - exact).abs() < 1e-15 * exact, "k {k}, d {d}: a {a} against {exact}");
            assert!((w * w - g * a).abs() < 1e-13 * g * a, "k {k}, d {d}: w {w}");
        }
        let (w, _) = dispersion(1e-3, 1.0, g);
        let shallow = 1e-3 * (g * 1.0f64).sqrt();
        assert!((w - shallow).abs() < 1e-6 * shallow, "shallow: {w} against {shallow}");
        let (w, a) = dispersion(0.8, f64::INFINITY, g);
        assert!(a == 0.8 && (w * w - g * 0.8).abs() < 1e-13, "deep: w {w}, a {a}");
        assert_eq!(dispersion(0.0, 5.0, g), (0.0, 0.0));
        assert_eq!(dispersion(-1.0, 5.0, g), (0.0, 0.0));
    }

    /// The series near 0 is `sin(x) / x` to rounding on both sides of its switch.
    #[test]
    fn sinc_is_sin_over_x_near_zero() {
        assert_eq!(sinc(0.0), 1.0);
        for x in [1e-6f64, 1e-5, 5e-5, 9.9e-5, 1e-4, 1.01e-4, 1e-3, 0.5, 3.0] {
            for x in [x, -x] {
                let exact = x.sin() / x;
                assert!((sinc(x) - exact).abs() < 4e-16, "sinc({x}) = {} against {exact}", sinc(x));
            }
        }
    }

    #[test]
    fn moving_forcing_matches_constant_closed_form() {
        let (g, t) = (9.81, 0.7);
        for &w in &[0.0, 1e-6, 0.3, 2.0, 40.0] {
            let f = Complex64::new(1.3, -0.4);
            let (dh, dphi) = moving_forcing(w, g, t, 0.0, f, Complex64::new(0.0, 0.0));
            let x = w * t;
            let eh = f * (t * t * 0.5 * sinc(0.5 * x).powi(2) * w * w / g);
            let ep = f * (t * sinc(x));
            assert!(
                (dh - eh).norm() < 1e-12 && (dphi - ep).norm() < 1e-12,
                "w={w}: dh {dh} vs {eh}, dphi {dphi} vs {ep}"
            );
        }
    }

    #[test]
    fn moving_forcing_matches_quadrature() {
        let (g, t, w, om) = (9.81, 1.3, 2.1, -2.05);
        let (f0, f1) = (Complex64::new(0.5, 0.2), Complex64::new(-0.3, 0.7));
        let (dh, dphi) = moving_forcing(w, g, t, om, f0, f1);
        let m = 20000;
        let (mut qh, mut qp) = (Complex64::new(0.0, 0.0), Complex64::new(0.0, 0.0));
        for i in 0..m {
            let s = (i as f64 + 0.5) * t / m as f64;
            let f = (f0 + f1 * (s / t)) * Complex64::from_polar(1.0, -om * s);
            qh += f * ((w / g) * (w * (t - s)).sin() * t / m as f64);
            qp += f * ((w * (t - s)).cos() * t / m as f64);
        }
        assert!((dh - qh).norm() < 1e-7 && (dphi - qp).norm() < 1e-7, "dh {dh} vs {qh}, dphi {dphi} vs {qp}");
    }
}

/// Per-bin wavenumber and dispersion tables of one grid (what a GPU port uploads).
#[derive(Debug, Clone)]
pub struct ModeTable {
    /// Cells per side.
    pub n: usize,
    /// Cell size, m.
    pub dx: f64,
    /// Gravity, m/s^2.
    pub g: f64,
    /// Signed wavenumber of each 1-D bin.
    pub k1: Vec<f64>,
    /// `w(k)` per 2-D bin, row-major (`ky` bin row, `kx` bin column).
    pub omega: Vec<f64>,
    /// `a(k) = w^2 / g` per 2-D bin.
    pub a: Vec<f64>,
}

impl ModeTable {
    /// The tables of an `n x n` grid of cell `dx` over water of `depth` (infinity allowed).
    pub fn new(n: usize, dx: f64, depth: f64, g: f64) -> Self {
        let k1: Vec<f64> = (0..n).map(|m| super::fft::wavenumber(m, n, dx)).collect();
        let mut omega = vec![0.0; n * n];
        let mut a = vec![0.0; n * n];
        for j in 0..n {
            for i in 0..n {
                let k = k1[i].hypot(k1[j]);
                let (w, aa) = dispersion(k, depth, g);
                omega[j * n + i] = w;
                a[j * n + i] = aa;
            }
        }
        Self { n, dx, g, k1, omega, a }
    }

    /// True for bins on the Nyquist row or column.
    #[inline]
    pub fn is_nyquist(&self, m: usize) -> bool {
        m == self.n / 2
    }
}

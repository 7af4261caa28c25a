//! Wave sources: moving pressure hulls and explosion impulses, and their
//! exact spectral responses.

use super::operator::{moving_forcing, ModeTable, Propagator};
use rustfft::num_complex::Complex64;
use std::f64::consts::PI;

/// Gaussian tail beyond which spectral contributions are skipped.
const MAX_EXPONENT: f64 = 40.0;

/// A ship hull modelled as a moving Gaussian pressure head.
///
/// The pressure is `p = rho g strength exp(-(xi^2/(2 sl^2) + eta^2/(2 sb^2)))`
/// with `sl = length / 4`, `sb = beam / 4` (length and beam are +-2 sigma
/// extents) and `xi, eta` the hull's along/across axes; a hull held still
/// settles into a depression of depth `strength` metres. Over a step the hull
/// moves at constant `velocity` and its strength changes at `strength_rate`;
/// both are integrated exactly.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HullSource {
    /// World position of the hull centre at the current solver time, m.
    pub position: [f64; 2],
    /// Velocity, m/s.
    pub velocity: [f64; 2],
    /// Heading of the hull's long axis, radians from +x toward +y.
    pub heading: f64,
    /// Length (+-2 sigma along the heading), m.
    pub length: f64,
    /// Beam (+-2 sigma across the heading), m.
    pub beam: f64,
    /// Pressure head (static depression depth), m.
    pub strength: f64,
    /// Rate of change of `strength`, m/s (for smooth start-ups).
    pub strength_rate: f64,
}

impl HullSource {
    /// A hull heading along its velocity (heading 0 when at rest).
    pub fn new(position: [f64; 2], velocity: [f64; 2], length: f64, beam: f64, strength: f64) -> Self {
        let heading = if velocity[0] == 0.0 && velocity[1] == 0.0 { 0.0 } else { velocity[1].atan2(velocity[0]) };
        Self { position, velocity, heading, length, beam, strength, strength_rate: 0.0 }
    }

    /// Finite values and positive dimensions.
    pub fn is_valid(&self) -> bool {
        let vals = [
            self.position[0],
            self.position[1],
            self.velocity[0],
            self.velocity[1],
            self.heading,
            self.length,
            self.beam,
            self.strength,
            self.strength_rate,
        ];
        vals.iter().all(|v| v.is_finite()) && self.length > 0.0 && self.beam > 0.0
    }
}

/// An explosion: an axisymmetric zero-volume crater
/// `h(k) = -A exp(-k^2 sigma^2 / 2)` (k = 0 removed), `sigma = radius / 2`,
/// with `A` set so the wave energy `rho/2 int (g h^2 + phi a phi) dA` of the
/// injected field equals `energy`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Explosion {
    /// World position, m.
    pub position: [f64; 2],
    /// Time of the event, s (may lie in the past: it is then injected with
    /// its evolution already applied).
    pub time: f64,
    /// Crater radius (2 sigma), m.
    pub radius: f64,
    /// Wave energy, J.
    pub energy: f64,
}

impl Explosion {
    /// Finite values, positive radius, non-negative energy.
    pub fn is_valid(&self) -> bool {
        [self.position[0], self.position[1], self.time, self.radius, self.energy].iter().all(|v| v.is_finite())
            && self.radius > 0.0
            && self.energy >= 0.0
    }
}

impl Explosion {
    /// Spectral amplitude `A` of the crater on the grid of `modes` (`h(k) = -A exp(-k^2
    /// sigma^2 / 2)` before the phase; negative: a crater), 0 for no energy.
    ///
    /// The unit crater's energy is `(rho dx^2 / (2 n^2)) g sum_k exp(-k^2 sigma^2)` over the
    /// bins off the Nyquist lines and `k = 0`; the sum is separable,
    /// `(sum_i exp(-k_i^2 sigma^2))^2 - 1`, so this costs `O(n)`, not `O(n^2)`.
    pub fn amplitude(&self, modes: &ModeTable, density: f64) -> f64 {
        let sigma = self.radius / 2.0;
        let s1: f64 =
            (0..modes.n).filter(|&i| !modes.is_nyquist(i)).map(|i| (-(modes.k1[i] * sigma).powi(2)).exp()).sum();
        let sum = s1 * s1 - 1.0;
        let n = modes.n;
        let unit = density * modes.dx * modes.dx * modes.g * sum / (2.0 * (n * n) as f64);
        if unit.is_nan() || unit <= 0.0 || self.energy <= 0.0 {
            return 0.0;
        }
        -(self.energy / unit).sqrt()
    }
}

/// `e^{-i k x}` for every 1-D bin.
fn phases(modes: &ModeTable, x: f64) -> Vec<Complex64> {
    modes.k1.iter().map(|&k| Complex64::from_polar(1.0, -k * x)).collect()
}

/// Adds the exact response over a step `t` of one hull to the packed
/// spectrum `out = H + i Phi`. `rel` is the hull position relative to the
/// world position of cell (0, 0) at the start of the step.
pub(crate) fn add_hull_response(modes: &ModeTable, hull: &HullSource, rel: [f64; 2], t: f64, out: &mut [Complex64]) {
    let n = modes.n;
    let (sl, sb) = (hull.length / 4.0, hull.beam / 4.0);
    let (ch, sh) = (hull.heading.cos(), hull.heading.sin());
    let norm = 2.0 * PI * sl * sb / (modes.dx * modes.dx);
    let (px, py) = (phases(modes, rel[0]), phases(modes, rel[1]));
    let g = modes.g;
    for (j, pyj) in py.iter().enumerate() {
        if modes.is_nyquist(j) {
            continue;
        }
        let ky = modes.k1[j];
        for (i, pxi) in px.iter().enumerate() {
            if modes.is_nyquist(i) || (i == 0 && j == 0) {
                continue;
            }
            let kx = modes.k1[i];
            let xi = kx * ch + ky * sh;
            let eta = -kx * sh + ky * ch;
            let expo = 0.5 * (xi * xi * sl * sl + eta * eta * sb * sb);
            if expo > MAX_EXPONENT {
                continue;
            }
            let shape = pxi * pyj * (-g * norm * (-expo).exp());
            let f0 = shape * hull.strength;
            let f1 = shape * (hull.strength_rate * t);
            let om = kx * hull.velocity[0] + ky * hull.velocity[1];
            let idx = j * n + i;
            let (dh, dphi) = moving_forcing(modes.omega[idx], g, t, om, f0, f1);
            out[idx] += dh + Complex64::new(0.0, 1.0) * dphi;
        }
    }
}

/// Adds an explosion that happened `age` seconds before the spectrum's time
/// to the packed spectrum `out = H + i Phi`. `rel` as for hulls.
pub(crate) fn add_explosion_response(
    modes: &ModeTable,
    e: &Explosion,
    rel: [f64; 2],
    age: f64,
    density: f64,
    out: &mut [Complex64],
) {
    let n = modes.n;
    let sigma = e.radius / 2.0;
    let g = modes.g;
    let shape = |i: usize, j: usize| -> f64 {
        if modes.is_nyquist(i) || modes.is_nyquist(j) || (i == 0 && j == 0) {
            return 0.0;
        }
        let k2 = modes.k1[i].powi(2) + modes.k1[j].powi(2);
        let expo = 0.5 * k2 * sigma * sigma;
        if expo > MAX_EXPONENT {
            0.0
        } else {
            (-expo).exp()
        }
    };
    let amp = e.amplitude(modes, density);
    if amp == 0.0 {
        return;
    }
    let (px, py) = (phases(modes, rel[0]), phases(modes, rel[1]));
    for (j, pyj) in py.iter().enumerate() {
        for (i, pxi) in px.iter().enumerate() {
            let s = shape(i, j);
            if s == 0.0 {
                continue;
            }
            let idx = j * n + i;
            let h0 = pxi * pyj * (amp * s);
            let p = Propagator::new(modes.omega[idx], modes.a[idx], g, age);
            let (h, phi) = p.apply(h0, Complex64::new(0.0, 0.0));
            out[idx] += h + Complex64::new(0.0, 1.0) * phi;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn hull() -> HullSource {
        HullSource::new([3.0, -4.0], [2.0, 1.0], 6.0, 2.0, 0.4)
    }

    /// A hull heads along its velocity (0 at rest), and is valid while every value is finite
    /// and its length and beam positive; an explosion while every value is finite, its radius
    /// positive and its energy not negative.
    #[test]
    fn validity_names_every_field() {
        let h = hull();
        assert_eq!(h.heading, 1f64.atan2(2.0));
        assert_eq!(h.strength_rate, 0.0);
        assert_eq!(HullSource::new([0.0; 2], [0.0; 2], 6.0, 2.0, 0.4).heading, 0.0);
        assert_eq!(HullSource::new([0.0; 2], [0.0, -2.0], 6.0, 2.0, 0.4).heading, -PI / 2.0);
        assert_eq!(HullSource::new([0.0; 2], [-1.0, 0.0], 6.0, 2.0, 0.4).heading, PI);
        assert!(h.is_valid());
        let fields: [fn(&mut HullSource) -> &mut f64; 9] = [
            |h| &mut h.position[0],
            |h| &mut h.position[1],
            |h| &mut h.velocity[0],
            |h| &mut h.velocity[1],
            |h| &mut h.heading,
            |h| &mut h.length,
            |h| &mut h.beam,
            |h| &mut h.strength,
            |h| &mut h.strength_rate,
        ];
        for (f, field) in fields.iter().enumerate() {
            for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
                let mut h = hull();
                *field(&mut h) = bad;
                assert!(!h.is_valid(), "field {f} = {bad}");
            }
        }
        for (length, beam) in [(0.0, 2.0), (-1.0, 2.0), (6.0, 0.0), (6.0, -2.0)] {
            assert!(!HullSource { length, beam, ..h }.is_valid(), "length {length}, beam {beam}");
        }
        assert!(HullSource { strength: -1.0, strength_rate: -3.0, ..h }.is_valid(), "a hull may lift");

        let e = Explosion { position: [1.0, 2.0], time: -3.0, radius: 4.0, energy: 0.0 };
        assert!(e.is_valid(), "no energy is valid");
        let fields: [fn(&mut Explosion) -> &mut f64; 5] =
            [|e| &mut e.position[0], |e| &mut e.position[1], |e| &mut e.time, |e| &mut e.radius, |e| &mut e.energy];
        for (f, field) in fields.iter().enumerate() {
            for bad in [f64::NAN, f64::INFINITY] {
                let mut e = e;
                *field(&mut e) = bad;
                assert!(!e.is_valid(), "field {f} = {bad}");
            }
        }
        for (radius, energy) in [(0.0, 1.0), (-4.0, 1.0), (4.0, -1e-9)] {
            assert!(!Explosion { radius, energy, ..e }.is_valid(), "radius {radius}, energy {energy}");
        }
    }

    /// The crater's amplitude is the energy's square root over the unit crater's energy,
    /// summed here over every 2-D bin off the Nyquist lines and k = 0 (the separable sum in
    /// the function), negative (a crater), and 0 for no energy.
    #[test]
    fn the_craters_amplitude_carries_its_energy() {
        let modes = ModeTable::new(32, 1.5, f64::INFINITY, 9.81);
        let (density, sigma) = (1025.0, 2.5);
        let e = Explosion { position: [0.0; 2], time: 0.0, radius: 2.0 * sigma, energy: 5e6 };
        let mut sum = 0.0;
        for j in (0..32).filter(|&j| !modes.is_nyquist(j)) {
            for i in (0..32).filter(|&i| !modes.is_nyquist(i)) {
                if i != 0 || j != 0 {
                    sum += (-(modes.k1[i].powi(2) + modes.k1[j].powi(2)) * sigma * sigma).exp();
                }
            }
        }
        let unit = density * 1.5 * 1.5 * 9.81 * sum / (2.0 * 32.0 * 32.0);
        let a = e.amplitude(&modes, density);
        assert!((a + (5e6 / unit).sqrt()).abs() < 1e-9 * a.abs(), "{a} against {}", -(5e6 / unit).sqrt());
        let four = Explosion { energy: 2e7, ..e }.amplitude(&modes, density);
        assert!((four - 2.0 * a).abs() < 1e-12 * a.abs(), "four times the energy, twice the amplitude");
        assert_eq!(Explosion { energy: 0.0, ..e }.amplitude(&modes, density), 0.0);
        assert_eq!(Explosion { energy: -1.0, ..e }.amplitude(&modes, density), 0.0);
        assert_eq!(e.amplitude(&modes, 0.0), 0.0, "no density: no unit energy");
        assert_eq!(e.amplitude(&modes, f64::NAN), 0.0);
    }

    /// An explosion's response is, bin by bin, the crater `A exp(-k^2 sigma^2 / 2)` shifted
    /// to its place by `exp(-i k.x)` and evolved over its age by the exact propagator (height
    /// `cos(w t)`, potential `-g sin(w t) / w`); the Nyquist lines and k = 0 get nothing, and it
    /// adds to what the spectrum held.
    #[test]
    fn an_explosions_response_is_its_evolved_crater() {
        let (n, dx, g, density) = (16, 2.0, 9.81, 1025.0);
        let modes = ModeTable::new(n, dx, f64::INFINITY, g);
        let e = Explosion { position: [0.0; 2], time: 0.0, radius: 5.0, energy: 1e6 };
        let (rel, age) = ([7.0, -3.0], 1.5);
        let mut out = vec![Complex64::new(0.25, -0.5); n * n];
        add_explosion_response(&modes, &e, rel, age, density, &mut out);
        let a = e.amplitude(&modes, density);
        let mut touched = 0;
        for j in 0..n {
            for i in 0..n {
                let got = out[j * n + i] - Complex64::new(0.25, -0.5);
                if modes.is_nyquist(i) || modes.is_nyquist(j) || (i == 0 && j == 0) {
                    assert_eq!(got, Complex64::new(0.0, 0.0), "bin ({i}, {j})");
                    continue;
                }
                let (kx, ky) = (modes.k1[i], modes.k1[j]);
                let h0 = Complex64::from_polar(1.0, -(kx * rel[0] + ky * rel[1]))
                    * (a * (-0.5 * (kx * kx + ky * ky) * 2.5 * 2.5).exp());
                let w = modes.omega[j * n + i];
                let want = h0 * (w * age).cos() + Complex64::new(0.0, 1.0) * (-h0 * g * (w * age).sin() / w);
                assert!((got - want).norm() < 1e-9 * a.abs(), "bin ({i}, {j}): {got} against {want}");
                touched += usize::from(got.norm() > 1e-6 * a.abs());
            }
        }
        assert!(touched > 50, "{touched} bins");
        let mut none = vec![Complex64::new(0.0, 0.0); n * n];
        add_explosion_response(&modes, &Explosion { energy: 0.0, ..e }, rel, age, density, &mut none);
        assert!(none.iter().all(|c| c.norm() == 0.0));
    }

    /// A hull's response does not depend on which way its long axis is named: heading it a
    /// quarter turn further with its length and beam swapped is the same pressure; a hull of
    /// no strength and no rate adds nothing, and the response is linear in the strength.
    #[test]
    fn a_hulls_response_is_its_pressure_shape() {
        let (n, dx, g) = (32, 1.0, 9.81);
        let modes = ModeTable::new(n, dx, f64::INFINITY, g);
        let (rel, t) = ([11.0, 6.5], 0.4);
        let response = |h: &HullSource| {
            let mut out = vec![Complex64::new(0.0, 0.0); n * n];
            add_hull_response(&modes, h, rel, t, &mut out);
            out
        };
        let h = HullSource { strength_rate: 0.3, ..hull() };
        let base = response(&h);
        let scale = base.iter().map(|c| c.norm()).fold(0.0, f64::max);
        assert!(scale > 1e-6, "{scale}");
        let turned = response(&HullSource { heading: h.heading + PI / 2.0, length: h.beam, beam: h.length, ..h });
        let off = base.iter().zip(&turned).map(|(a, b)| (a - b).norm()).fold(0.0, f64::max);
        assert!(off < 1e-9 * scale, "{off} of {scale}");
        let elongated = response(&HullSource { length: 2.0 * h.length, ..h });
        let off = base.iter().zip(&elongated).map(|(a, b)| (a - b).norm()).fold(0.0, f64::max);
        assert!(off > 1e-3 * scale, "the length matters");
        assert!(response(&HullSource { strength: 0.0, strength_rate: 0.0, ..h }).iter().all(|c| c.norm() == 0.0));
        let double = response(&HullSource { strength: 2.0 * h.strength, strength_rate: 2.0 * h.strength_rate, ..h });
        let off = base.iter().zip(&double).map(|(a, b)| (2.0 * a - b).norm()).fold(0.0, f64::max);
        assert!(off < 1e-9 * scale, "linear: {off} of {scale}");
        for (i, c) in base.iter().enumerate() {
            let (bi, bj) = (i % n, i / n);
            if modes.is_nyquist(bi) || modes.is_nyquist(bj) || i == 0 {
                assert_eq!(*c, Complex64::new(0.0, 0.0), "bin ({bi}, {bj})");
            }
        }
    }
}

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

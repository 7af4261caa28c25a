//! The oracle: a direct `f64` sum over every wave component of every band.
//!
//! Slow (`O(modes)` per point) and obviously right, in the manner of RustFFT's naive DFT: it
//! takes the same `h0` as the cascades ([`crate::sea::cells::ModeEnergies::h0`], which is the
//! definition of the sea) and evaluates
//!
//! ```text
//! h(x, t)  = sum over k of h(k, t) exp(i k.x),  h(k, t) = h0(k) e^{-iwt} + conj(h0(-k)) e^{iwt}
//! D(x, t)  = sum of i lambda (k / |k|) h(k, t) exp(i k.x)
//! ```
//!
//! with no packing, no transposes and no `f32`. The FFT fields are tested against it at
//! grid points, and the height queries against [`height_at`](DirectSum::height_at), Newton's
//! method on the oracle's own exact derivatives.

use rustfft::num_complex::Complex64;

use crate::sea::bands::BandError;
use crate::sea::cells::ModeEnergies;
use crate::sea::dispersion;
use crate::sea::height::{self, DisplacedSurface, HeightMethod, HeightQuery};
use crate::sea::time::{turns, WorldTime};
use crate::world::WorldParams;

/// One mode: wavevector and complex amplitude at the oracle's time.
#[derive(Debug, Clone, Copy)]
struct Component {
    kx: f64,
    ky: f64,
    amp: Complex64,
}

/// The sea of a world at one time as an explicit list of components.
#[derive(Debug, Clone)]
pub struct DirectSum {
    lambda: f64,
    components: Vec<Component>,
}

/// Everything at one point, in `f64`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OracleSample {
    /// `(Dx, Dy, h)`, m.
    pub displacement: [f64; 3],
    /// `(dh/dx, dh/dy)`.
    pub slope: [f64; 2],
    /// `(dDx/dx, dDy/dy, dDx/dy)`.
    pub derivatives: [f64; 3],
}

impl OracleSample {
    /// The eight fields in the order of [`crate::cascade::BandFields::fields`]:
    /// `Dx, Dy, h, dh/dx, dh/dy, dDx/dx, dDy/dy, dDx/dy`.
    pub fn fields(&self) -> [f64; 8] {
        let ([dx, dy, h], [sx, sy], [jxx, jyy, jxy]) = (self.displacement, self.slope, self.derivatives);
        [dx, dy, h, sx, sy, jxx, jyy, jxy]
    }
}

impl DirectSum {
    /// The components of every band of `world` at time `t`.
    pub fn new(world: &WorldParams, t: WorldTime) -> Result<Self, BandError> {
        Self::with_bands(world, t, None)
    }

    /// The components of the bands in `bands` only (all when None).
    pub fn with_bands(world: &WorldParams, t: WorldTime, bands: Option<&[usize]>) -> Result<Self, BandError> {
        let mut components = Vec::new();
        let depth = world.depth();
        for spec in world.layout()? {
            if bands.is_some_and(|b| !b.contains(&spec.index)) {
                continue;
            }
            let half = (spec.n / 2) as i32;
            let dk = spec.dk();
            let energies = ModeEnergies::new(world, &spec);
            for n in -half..half {
                for m in -half..half {
                    let h0 = energies.h0(m, n);
                    let h0n = energies.h0(-m, -n);
                    if h0 == Complex64::new(0.0, 0.0) && h0n == Complex64::new(0.0, 0.0) {
                        continue;
                    }
                    let (kx, ky) = (m as f64 * dk, n as f64 * dk);
                    let w = dispersion::omega(kx.hypot(ky), depth);
                    let ph = std::f64::consts::TAU * turns(w / std::f64::consts::TAU, t);
                    let e = Complex64::from_polar(1.0, -ph);
                    components.push(Component { kx, ky, amp: h0 * e + h0n.conj() * e.conj() });
                }
            }
        }
        Ok(DirectSum { lambda: world.choppiness, components })
    }

    /// Number of components (both `k` and `-k` are listed).
    pub fn len(&self) -> usize {
        self.components.len()
    }

    /// True when the sea is flat.
    pub fn is_empty(&self) -> bool {
        self.components.is_empty()
    }

    /// The sum of `|h(k)|^2`: the exact spatial variance of the height field, m^2.
    pub fn variance(&self) -> f64 {
        self.components.iter().map(|c| c.amp.norm_sqr()).sum()
    }

    /// Everything at the undisplaced point `(x, y)`.
    pub fn sample(&self, x: f64, y: f64) -> OracleSample {
        let mut acc = [0.0f64; 8];
        for c in &self.components {
            let e = c.amp * Complex64::from_polar(1.0, c.kx * x + c.ky * y);
            let k = c.kx.hypot(c.ky);
            let l = self.lambda / k;
            // Real parts of: h, i l kx h, i l ky h, i kx h, i ky h, -l kx^2 h, -l ky^2 h, -l kx ky h.
            acc[0] += e.re;
            acc[1] -= l * c.kx * e.im;
            acc[2] -= l * c.ky * e.im;
            acc[3] -= c.kx * e.im;
            acc[4] -= c.ky * e.im;
            acc[5] -= l * c.kx * c.kx * e.re;
            acc[6] -= l * c.ky * c.ky * e.re;
            acc[7] -= l * c.kx * c.ky * e.re;
        }
        OracleSample {
            displacement: [acc[1], acc[2], acc[0]],
            slope: [acc[3], acc[4]],
            derivatives: [acc[5], acc[6], acc[7]],
        }
    }

    /// The water height under `(x, y)` by Newton's method on the exact sum, to 1e-9 m.
    pub fn height_at(&self, x: f64, y: f64) -> HeightQuery {
        height::height_at(self, x, y, HeightMethod::Newton { max_iterations: 40, tolerance_m: 1e-9 })
    }
}

impl DisplacedSurface for DirectSum {
    fn displacement_and_jacobian(&self, x: f64, y: f64) -> ([f64; 3], [f64; 4]) {
        let s = self.sample(x, y);
        let [jxx, jyy, jxy] = s.derivatives;
        (s.displacement, [jxx, jxy, jxy, jyy])
    }
}

impl crate::surface::WaterSurface for DirectSum {
    fn water_height(&self, x: f64, y: f64) -> f64 {
        self.height_at(x, y).height_m
    }
}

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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sea::cascade::tests::test_world;
    use crate::sea::height::QueryStatus;

    /// The oracle against itself: its variance is the mean square height over a band's
    /// grid (the modes are that grid's Fourier modes), its slopes and displacement
    /// derivatives are central differences of its heights and displacements, its fields are
    /// in the documented order, and a height query lands where it was asked.
    #[test]
    fn the_direct_sum_is_consistent_with_itself() {
        let mut world = test_world();
        world.bands.n = crate::sea::bands::BandSizes::All(32);
        let t = WorldTime::from_secs_f64(123.5).unwrap();
        let spec = world.layout().unwrap()[1];
        let sum = DirectSum::with_bands(&world, t, Some(&[spec.index])).unwrap();
        assert!(!sum.is_empty() && sum.len() < 32 * 32 && sum.len() > 10, "{} components", sum.len());
        let (n, dx) = (spec.n, spec.dx());
        let mut mean_square = 0.0;
        for j in 0..n {
            for i in 0..n {
                mean_square += sum.sample(i as f64 * dx, j as f64 * dx).displacement[2].powi(2);
            }
        }
        mean_square /= (n * n) as f64;
        assert!((sum.variance() - mean_square).abs() < 1e-12 * mean_square, "{} {mean_square}", sum.variance());

        let (x, y, e) = (3.7 * dx, -1.3 * dx, 1e-4 * dx);
        let s = sum.sample(x, y);
        let d = |x: f64, y: f64| sum.sample(x, y).displacement;
        let (ddx, ddy) = (
            [0, 1, 2].map(|k| (d(x + e, y)[k] - d(x - e, y)[k]) / (2.0 * e)),
            [0, 1, 2].map(|k| (d(x, y + e)[k] - d(x, y - e)[k]) / (2.0 * e)),
        );
        let scale = s.slope[0].abs().max(s.slope[1].abs());
        assert!(scale > 1e-4, "a sea with slopes: {s:?}");
        let want = [ddx[2], ddy[2], ddx[0], ddy[1], ddy[0]];
        let got = [s.slope[0], s.slope[1], s.derivatives[0], s.derivatives[1], s.derivatives[2]];
        for k in 0..5 {
            assert!((got[k] - want[k]).abs() < 1e-6 * scale, "{k}: {got:?} against {want:?}");
        }
        // dDx/dy = dDy/dx: the displacement is a gradient.
        assert!((ddx[1] - ddy[0]).abs() < 1e-6 * scale);
        assert!(s.displacement[0].abs() > 1e-4 && s.displacement[1].abs() > 1e-4, "{s:?}");
        let [dx_, dy_, h] = s.displacement;
        assert_eq!(s.fields(), [dx_, dy_, h, s.slope[0], s.slope[1], got[2], got[3], got[4]]);
        let (disp, jac) = sum.displacement_and_jacobian(x, y);
        assert_eq!((disp, jac), (s.displacement, [got[2], got[4], got[4], got[3]]));

        // Asked at the displaced point of (x, y): the height there, from (x, y).
        let q = sum.height_at(x + dx_, y + dy_);
        assert_eq!(q.status, QueryStatus::Converged);
        assert!((q.height_m - h).abs() < 1e-8 && (q.source[0] - x).abs() < 1e-6 && (q.source[1] - y).abs() < 1e-6);
        assert_eq!(crate::surface::WaterSurface::water_height(&sum, x + dx_, y + dy_), q.height_m);
        // The whole world's sum holds every band's components.
        let all = DirectSum::new(&world, t).unwrap();
        let bands: usize = (0..world.layout().unwrap().len())
            .map(|b| DirectSum::with_bands(&world, t, Some(&[b])).unwrap().len())
            .sum();
        assert_eq!(all.len(), bands);
    }

    /// Every lattice mode with energy at `k` or at `-k` is a component, also where only one
    /// of the pair has any: a swell of cos-2s exponent 2,000 has none against its direction
    /// (`cos(theta/2)^4000` underflows), so each of its components has one side zero. A calm
    /// world has no component, and its sum is empty.
    #[test]
    fn every_mode_with_energy_on_either_side_is_a_component() {
        let mut world = test_world();
        world.bands.n = crate::sea::bands::BandSizes::All(32);
        world.spectra[0].spreading = crate::sea::spreading::Spreading::Cos2s { s: 2000.0, swell: 0.0 };
        let t = WorldTime::from_secs_f64(40.0).unwrap();
        let mut one_sided = 0;
        for spec in world.layout().unwrap() {
            let energies = ModeEnergies::new(&world, &spec);
            let h = (spec.n / 2) as i32;
            let (mut want, mut pairs) = (0, 0);
            for n in -h..h {
                for m in -h..h {
                    let (e, en) = (energies.energy(m, n), energies.energy(-m, -n));
                    want += usize::from(e > 0.0 || en > 0.0);
                    pairs += usize::from(e > 0.0 && en > 0.0);
                }
            }
            one_sided += want - pairs;
            let sum = DirectSum::with_bands(&world, t, Some(&[spec.index])).unwrap();
            assert_eq!(sum.len(), want, "band {}: {} components, {want} modes with energy", spec.index, sum.len());
            assert_eq!(sum.is_empty(), want == 0);
        }
        assert!(one_sided > 10, "only {one_sided} modes with energy on one side");
        world.spectra.clear();
        let calm = DirectSum::new(&world, t).unwrap();
        assert_eq!((calm.is_empty(), calm.len(), calm.variance()), (true, 0, 0.0));
    }
}

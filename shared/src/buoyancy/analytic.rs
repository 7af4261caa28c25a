//! Analytic water surfaces for tests, benches and reports.

use super::hull::GRAVITY;
use crate::surface::WaterSurface;

/// A calm sea: height 0 everywhere.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct FlatSea;

impl WaterSurface for FlatSea {
    fn water_height(&self, _x: f64, _y: f64) -> f64 {
        0.0
    }
}

/// One long-crested cosine wave `A cos(k (x cos d + y sin d) - phase)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Swell {
    /// Amplitude A (m).
    pub amplitude: f64,
    /// Wavelength (m); `k = 2 pi / wavelength`.
    pub wavelength: f64,
    /// Direction of travel d (rad from +x, counter-clockwise).
    pub direction: f64,
    /// Phase (rad).
    pub phase: f64,
}

impl Swell {
    /// A deep-water wave at world time `t`: phase `omega t` with `omega = sqrt(g k)`.
    pub fn deep_water(amplitude: f64, wavelength: f64, direction: f64, t: f64) -> Swell {
        let k = std::f64::consts::TAU / wavelength;
        Swell { amplitude, wavelength, direction, phase: (GRAVITY * k).sqrt() * t }
    }

    /// Wavenumber k (rad/m).
    pub fn wavenumber(&self) -> f64 {
        std::f64::consts::TAU / self.wavelength
    }

    /// Gradient `(dh/dx, dh/dy)` at `(x, y)`.
    pub fn slope(&self, x: f64, y: f64) -> [f64; 2] {
        let k = self.wavenumber();
        let (s, c) = self.direction.sin_cos();
        let g = -self.amplitude * k * (k * (x * c + y * s) - self.phase).sin();
        [g * c, g * s]
    }
}

impl WaterSurface for Swell {
    fn water_height(&self, x: f64, y: f64) -> f64 {
        let (s, c) = self.direction.sin_cos();
        self.amplitude * (self.wavenumber() * (x * c + y * s) - self.phase).cos()
    }
}

/// A sum of cosine waves.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct WaveSum {
    /// The component waves.
    pub waves: Vec<Swell>,
}

impl WaterSurface for WaveSum {
    fn water_height(&self, x: f64, y: f64) -> f64 {
        self.waves.iter().map(|w| w.water_height(x, y)).sum()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A wave travelling at 30 degrees: its heights, its crests one wavelength apart along
    /// its direction and constant across it, its slope the derivative of its height, its
    /// deep-water phase `sqrt(g k) t`, and a sum the sum of its waves.
    #[test]
    fn a_swell_is_its_cosine_and_its_slope_the_derivative() {
        let d = 30f64.to_radians();
        let w = Swell { amplitude: 1.5, wavelength: 80.0, direction: d, phase: 0.4 };
        let k = std::f64::consts::TAU / 80.0;
        assert_eq!(w.wavenumber(), k);
        let (x, y) = (13.0, -7.0);
        let want = 1.5 * (k * (x * d.cos() + y * d.sin()) - 0.4).cos();
        assert!((w.water_height(x, y) - want).abs() < 1e-12);
        let (along, across) = ([d.cos(), d.sin()], [-d.sin(), d.cos()]);
        let at = |s: f64, [u, v]: [f64; 2]| w.water_height(x + s * u, y + s * v);
        assert!((at(80.0, along) - at(0.0, along)).abs() < 1e-12, "a wavelength on");
        assert!((at(40.0, along) - at(0.0, along)).abs() > 0.1, "half a wavelength on");
        assert!((at(55.0, across) - at(0.0, across)).abs() < 1e-12, "along the crest");
        let e = 1e-5;
        let fd = [
            (w.water_height(x + e, y) - w.water_height(x - e, y)) / (2.0 * e),
            (w.water_height(x, y + e) - w.water_height(x, y - e)) / (2.0 * e),
        ];
        let slope = w.slope(x, y);
        assert!(slope[0].abs() > 0.01 && slope[1].abs() > 0.01, "{slope:?}");
        for i in 0..2 {
            assert!((slope[i] - fd[i]).abs() < 1e-8, "slope {slope:?}, by differences {fd:?}");
        }
        let deep = Swell::deep_water(1.5, 80.0, d, 12.0);
        assert_eq!((deep.amplitude, deep.wavelength, deep.direction), (1.5, 80.0, d));
        assert!((deep.phase - (GRAVITY * k).sqrt() * 12.0).abs() < 1e-12);
        let other = Swell { amplitude: 0.3, wavelength: 21.0, direction: -1.0, phase: 2.0 };
        let sum = WaveSum { waves: vec![w, other] };
        let both = w.water_height(x, y) + other.water_height(x, y);
        assert!((sum.water_height(x, y) - both).abs() < 1e-15);
        assert!(other.water_height(x, y).abs() > 0.01);
        assert_eq!(WaveSum::default().water_height(x, y), 0.0);
        assert_eq!(FlatSea.water_height(x, y), 0.0);
    }
}

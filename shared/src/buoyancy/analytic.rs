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

//! Reference scenarios for the report command.

use super::measure::{centroid_radius, row_wavelength, wake_half_angle};
use super::{DampingConfig, EwaveConfig, EwaveSolver, Explosion, HullSource, GRAVITY};
use std::f64::consts::PI;

/// One measured figure of a scenario.
#[derive(Debug, Clone, PartialEq)]
pub struct Metric {
    /// Short name, e.g. `"half_angle"`.
    pub name: &'static str,
    /// Measured value.
    pub value: f64,
    /// Theoretical value, where there is one.
    pub expected: Option<f64>,
    /// Unit of both values.
    pub unit: &'static str,
}

/// Outcome of a scenario.
#[derive(Debug, Clone, PartialEq)]
pub struct ScenarioResult {
    /// Scenario name.
    pub name: &'static str,
    /// Cells per side.
    pub n: usize,
    /// Cell size, m.
    pub dx: f64,
    /// World cell coordinate of cell (0, 0).
    pub origin: [i64; 2],
    /// Final height field, `n x n` row-major, m.
    pub height: Vec<f32>,
    /// Steps run (timing-free cost figure).
    pub steps_run: u64,
    /// Measured figures.
    pub metrics: Vec<Metric>,
}

impl ScenarioResult {
    /// Measured value of the metric called `name`.
    pub fn metric(&self, name: &str) -> Option<&Metric> {
        self.metrics.iter().find(|m| m.name == name)
    }
}

fn to_f32(h: &[f64]) -> Vec<f32> {
    h.iter().map(|&v| v as f32).collect()
}

/// A small hull crossing deep water at `U = 4 m/s` (transverse wavelength
/// `2 pi U^2 / g = 10.25 m`); the domain is 64 transverse wavelengths wide
/// for any `n` (`n >= 512` recommended: 8 cells per wavelength). The hull is a
/// Gaussian of sigma `U^2 / g` (`k0 sigma = 1`), ramped up over 8 s, and runs
/// 50 wavelengths in 4 s steps (exact: the step size does not matter).
/// Metrics: `half_angle` (deg, vs 19.47) from the ridge of peak amplitude
/// 10..30 wavelengths behind, `transverse_wavelength` (m) from zero crossings
/// on the track 4..20 wavelengths behind.
pub fn kelvin_scenario(n: usize) -> ScenarioResult {
    let u = 4.0;
    let k0 = GRAVITY / (u * u);
    let lambda = 2.0 * PI / k0;
    let dx = 64.0 * lambda / n as f64;
    let mut cfg = EwaveConfig::new(n, dx);
    cfg.damping = DampingConfig { width_cells: n / 32, sigma_max: 0.5 };
    let mut s = EwaveSolver::new(cfg, [0, 0]).expect("valid kelvin config");
    let y0 = (n / 2) as f64 * dx;
    let x0 = 6.0 * lambda;
    let (ramp, strength) = (8.0, 0.01);
    let mut hull = HullSource::new([x0, y0], [u, 0.0], 4.0 / k0, 4.0 / k0, 0.0);
    hull.strength_rate = strength / ramp;
    s.add_hull(hull).expect("valid hull");
    let dt: f64 = 4.0;
    let total = 50.0 * lambda / u;
    while s.time() + 1e-9 < total {
        let step = dt.min(total - s.time());
        if s.time() + 1e-9 >= ramp {
            let hl = &mut s.hulls_mut()[0];
            hl.strength = strength;
            hl.strength_rate = 0.0;
        }
        s.step(step).expect("finite step");
    }
    let src = s.hulls()[0].position;
    let (angle, _) = wake_half_angle(s.height(), n, dx, src, lambda, [10.0 * lambda, 30.0 * lambda]);
    let i_to = ((src[0] - 4.0 * lambda) / dx) as usize;
    let i_from = ((src[0] - 20.0 * lambda) / dx) as usize;
    let wl = row_wavelength(s.height(), n, dx, n / 2, i_from, i_to);
    ScenarioResult {
        name: "kelvin",
        n,
        dx,
        origin: s.origin(),
        height: to_f32(s.height()),
        steps_run: s.steps_run(),
        metrics: vec![
            Metric {
                name: "half_angle",
                value: angle,
                expected: Some((1.0f64 / 3.0).asin().to_degrees()),
                unit: "deg",
            },
            Metric { name: "transverse_wavelength", value: wl, expected: Some(lambda), unit: "m" },
        ],
    }
}

/// An explosion of 1 MJ, radius 8 m, in deep water at the centre of an
/// `n x n` grid of 1 m cells, run until its energy ring has a radius of about
/// a quarter of the domain (10 steps). Metrics: `ring_radius` (energy-weighted
/// mean distance at the end, m) vs `<c_g> T`; `ring_speed` (m/s) from the
/// radii at T/2 and T vs the energy-weighted group velocity `<c_g>` of the
/// injected spectrum; `max_height` (m).
pub fn explosion_scenario(n: usize) -> ScenarioResult {
    let dx = 1.0;
    let mut cfg = EwaveConfig::new(n, dx);
    cfg.damping = DampingConfig::off();
    let mut s = EwaveSolver::new(cfg, [0, 0]).expect("valid explosion config");
    let centre = [(n / 2) as f64 * dx, (n / 2) as f64 * dx];
    let radius = 8.0;
    let e = Explosion { position: centre, time: 0.0, radius, energy: 1.0e6 };
    s.add_explosion(e).expect("valid explosion");
    let cg = mean_group_velocity(n, dx, radius / 2.0);
    let total = 0.25 * n as f64 * dx / cg;
    let steps = 10;
    let mut r_half = 0.0;
    for k in 0..steps {
        s.step(total / steps as f64).expect("finite step");
        if k + 1 == steps / 2 {
            r_half = centroid_radius(&s.energy_density(), n, dx, centre);
        }
    }
    let r_end = centroid_radius(&s.energy_density(), n, dx, centre);
    let speed = (r_end - r_half) / (0.5 * total);
    let max_h = s.height().iter().fold(0.0f64, |m, v| m.max(v.abs()));
    ScenarioResult {
        name: "explosion",
        n,
        dx,
        origin: s.origin(),
        height: to_f32(s.height()),
        steps_run: s.steps_run(),
        metrics: vec![
            Metric { name: "ring_radius", value: r_end, expected: Some(cg * total), unit: "m" },
            Metric { name: "ring_speed", value: speed, expected: Some(cg), unit: "m/s" },
            Metric { name: "max_height", value: max_h, expected: None, unit: "m" },
        ],
    }
}

/// Energy-weighted deep-water group velocity `sum c_g E / sum E` of the
/// crater spectrum `E ~ exp(-k^2 sigma^2)` over the grid's bins.
fn mean_group_velocity(n: usize, dx: f64, sigma: f64) -> f64 {
    let (mut se, mut sc) = (0.0, 0.0);
    for j in 0..n {
        for i in 0..n {
            if i == n / 2 || j == n / 2 || (i == 0 && j == 0) {
                continue;
            }
            let kx = super::fft::wavenumber(i, n, dx);
            let ky = super::fft::wavenumber(j, n, dx);
            let k = kx.hypot(ky);
            let e = (-k * k * sigma * sigma).exp();
            se += e;
            sc += e * 0.5 * (GRAVITY / k).sqrt();
        }
    }
    sc / se
}

//! Absorbing border for the periodic domain.
//!
//! Within `width_cells` of an edge the decay rate is
//! `sigma(d) = sigma_max ((W - d) / W)^2`, where `d` is the distance in cells
//! from the cell centre to the nearest edge (`d = min(i, n - 1 - i) + 1/2`)
//! and `W = width_cells`; rates along x and y add. Each step multiplies `h`
//! and `phi` by the exact decay factor `exp(-(sigma_x + sigma_y) dt)` in the
//! spatial domain before the wave operator is applied (a Lie split: exact
//! for the decay alone, first order in `dt` where it meets the wave operator,
//! and the identity away from the border).

/// Configuration of the absorbing border.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DampingConfig {
    /// Width of the border, cells; 0 disables damping.
    pub width_cells: usize,
    /// Peak decay rate at the outermost cell, 1/s.
    pub sigma_max: f64,
}

impl Default for DampingConfig {
    fn default() -> Self {
        Self { width_cells: 16, sigma_max: 1.0 }
    }
}

impl DampingConfig {
    /// No damping.
    pub fn off() -> Self {
        Self { width_cells: 0, sigma_max: 0.0 }
    }

    /// Decay rate profile along one axis of `n` cells, 1/s.
    pub fn profile(&self, n: usize) -> Vec<f64> {
        let w = self.width_cells as f64;
        (0..n)
            .map(|i| {
                let d = i.min(n - 1 - i) as f64 + 0.5;
                if self.width_cells == 0 || d >= w {
                    0.0
                } else {
                    self.sigma_max * ((w - d) / w).powi(2)
                }
            })
            .collect()
    }

    /// Multiplies the fields by `exp(-sigma dt)` given the axis `profile`.
    pub(crate) fn apply(profile: &[f64], dt: f64, fields: &mut [&mut [f64]]) {
        if profile.iter().all(|&s| s == 0.0) {
            return;
        }
        let n = profile.len();
        let f: Vec<f64> = profile.iter().map(|s| (-s * dt).exp()).collect();
        for field in fields.iter_mut() {
            for j in 0..n {
                for i in 0..n {
                    field[j * n + i] *= f[i] * f[j];
                }
            }
        }
    }
}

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

#[cfg(test)]
mod tests {
    use super::*;

    /// The profile is the module docs' `sigma_max ((W - d) / W)^2`, with `d` the distance in
    /// cells from a cell's centre to the nearest edge, written out here: symmetric, largest at
    /// the edges, zero from `W` cells in, and zero everywhere when the width is 0.
    #[test]
    fn the_profile_is_the_documented_ramp() {
        let (n, w) = (64, 16);
        let c = DampingConfig { width_cells: w, sigma_max: 2.5 };
        let p = c.profile(n);
        assert_eq!(p.len(), n);
        for (i, &s) in p.iter().enumerate() {
            let d = i.min(n - 1 - i) as f64 + 0.5;
            let want = if d < w as f64 { 2.5 * ((w as f64 - d) / w as f64).powi(2) } else { 0.0 };
            assert!((s - want).abs() <= 1e-15 * want, "cell {i}: {s} against {want}");
            assert_eq!(s, p[n - 1 - i], "cell {i}: not symmetric");
        }
        assert!(p[0] > p[1] && p[15] > 0.0 && p[16] == 0.0 && p[47] == 0.0 && p[48] > 0.0);
        assert!(DampingConfig::off().profile(n).iter().all(|&s| s == 0.0));
        assert!(DampingConfig { width_cells: 0, sigma_max: 3.0 }.profile(n).iter().all(|&s| s == 0.0));
    }

    /// `apply` multiplies each cell by `exp(-(sigma_x + sigma_y) dt)` (rates along x and y
    /// add), in every field given, and leaves the interior and an undamped grid as they were.
    #[test]
    fn apply_decays_each_cell_by_its_two_rates() {
        let n = 32;
        let p = DampingConfig { width_cells: 8, sigma_max: 1.5 }.profile(n);
        let dt = 0.05;
        let start: Vec<f64> = (0..n * n).map(|c| 1.0 + (c % 7) as f64).collect();
        let (mut a, mut b) = (start.clone(), start.iter().map(|v| -v).collect::<Vec<_>>());
        DampingConfig::apply(&p, dt, &mut [&mut a, &mut b]);
        for j in 0..n {
            for i in 0..n {
                let c = j * n + i;
                let want = start[c] * (-(p[i] + p[j]) * dt).exp();
                assert!((a[c] - want).abs() <= 1e-14 * want.abs(), "cell ({i}, {j}): {} against {want}", a[c]);
                assert_eq!(b[c], -a[c], "cell ({i}, {j}): the second field");
            }
        }
        assert_eq!(a[16 * n + 16], start[16 * n + 16], "the interior moved");
        assert!(a[0] < start[0], "the corner did not decay");
        let mut c = start.clone();
        DampingConfig::apply(&DampingConfig::off().profile(n), dt, &mut [&mut c]);
        assert_eq!(c, start);
        // A border as wide as half the grid has no undamped cell, and still damps them all.
        let all = DampingConfig { width_cells: n / 2, sigma_max: 1.5 }.profile(n);
        assert!(all.iter().all(|&s| s > 0.0));
        let mut d = start.clone();
        DampingConfig::apply(&all, dt, &mut [&mut d]);
        assert!(d.iter().zip(&start).all(|(v, s)| v < s), "a cell of a grid that is all border kept its value");
    }
}

//! Measurements on fields used by the scenarios and tests.

/// Wake half-angle from the ridge of peak amplitude.
///
/// The source sits at grid-relative `(xs, ys)` and moves along +x. For each
/// cross-section `X` behind it (`x_from..=x_to` metres, every cell), the
/// envelope `E(y) = max |h|` over a window of one transverse wavelength
/// `lambda` centred on `xs - X` is formed, and on each side of the track the
/// `y` of its maximum (parabolic refinement) is recorded. The half-angle is
/// `atan` of the least-squares slope of `|y|` against `X` (the slope is less
/// biased by the Airy offset of the cusp caustic, which grows like
/// `X^{1/3}`, than the ratio `y / X`). Returns `(degrees, sample count)`.
pub(crate) fn wake_half_angle(
    h: &[f64],
    n: usize,
    dx: f64,
    src: [f64; 2],
    lambda: f64,
    x_range: [f64; 2],
) -> (f64, usize) {
    let half_w = ((0.5 * lambda) / dx).round() as i64;
    let ys = src[1] / dx;
    let jc = ys.round() as i64;
    let mut pts = Vec::new();
    let i_from = ((src[0] - x_range[1]) / dx).round() as i64;
    let i_to = ((src[0] - x_range[0]) / dx).round() as i64;
    for ic in i_from..=i_to {
        let big_x = src[0] - ic as f64 * dx;
        let env = |j: i64| -> f64 {
            let jj = j.rem_euclid(n as i64) as usize;
            (ic - half_w..=ic + half_w).map(|i| h[jj * n + i.rem_euclid(n as i64) as usize].abs()).fold(0.0, f64::max)
        };
        let max_off = (n as i64 / 2) - 2;
        for side in [1i64, -1] {
            let mut best = (0i64, -1.0);
            for off in 1..max_off {
                let e = env(jc + side * off);
                if e > best.1 {
                    best = (off, e);
                }
            }
            let o = best.0;
            let (em, e0, ep) = (env(jc + side * (o - 1)), best.1, env(jc + side * (o + 1)));
            let denom = em - 2.0 * e0 + ep;
            let frac = if denom < 0.0 { 0.5 * (em - ep) / denom } else { 0.0 };
            let y = ((jc + side * o) as f64 + side as f64 * frac - ys).abs() * dx;
            pts.push((big_x, y));
        }
    }
    let m = pts.len() as f64;
    let (sx, sy) = pts.iter().fold((0.0, 0.0), |a, p| (a.0 + p.0, a.1 + p.1));
    let (mx, my) = (sx / m, sy / m);
    let (mut sxy, mut sxx) = (0.0, 0.0);
    for p in &pts {
        sxy += (p.0 - mx) * (p.1 - my);
        sxx += (p.0 - mx) * (p.0 - mx);
    }
    ((sxy / sxx).atan().to_degrees(), pts.len())
}

/// Wavelength of `h` along row `j` between columns `i_from..i_to`, from the
/// spacing of linearly interpolated zero crossings (first to last).
pub(crate) fn row_wavelength(h: &[f64], n: usize, dx: f64, j: usize, i_from: usize, i_to: usize) -> f64 {
    let row = &h[j * n..(j + 1) * n];
    let mut crossings = Vec::new();
    for i in i_from..i_to {
        let (a, b) = (row[i], row[i + 1]);
        if (a <= 0.0 && b > 0.0) || (a >= 0.0 && b < 0.0) {
            crossings.push((i as f64 + a / (a - b)) * dx);
        }
    }
    if crossings.len() < 3 {
        return f64::NAN;
    }
    let span = crossings[crossings.len() - 1] - crossings[0];
    2.0 * span / (crossings.len() - 1) as f64
}

/// Weighted mean minimum-image distance from `centre` (grid-relative, m).
pub(crate) fn centroid_radius(w: &[f64], n: usize, dx: f64, centre: [f64; 2]) -> f64 {
    let l = n as f64 * dx;
    let wrap = |d: f64| d - l * (d / l).round();
    let (mut sw, mut swr) = (0.0, 0.0);
    for j in 0..n {
        let dy = wrap(j as f64 * dx - centre[1]);
        for i in 0..n {
            let dxx = wrap(i as f64 * dx - centre[0]);
            let v = w[j * n + i];
            sw += v;
            swr += v * dxx.hypot(dy);
        }
    }
    swr / sw
}

/// Weighted mean x of columns (no wrapping), m.
#[cfg(test)]
pub(crate) fn centroid_x(w: &[f64], n: usize, dx: f64) -> f64 {
    let (mut sw, mut swx) = (0.0, 0.0);
    for j in 0..n {
        for i in 0..n {
            let v = w[j * n + i];
            sw += v;
            swx += v * i as f64 * dx;
        }
    }
    swx / sw
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The weighted mean distance takes the shorter way round the periodic grid, and the
    /// weights weigh.
    #[test]
    fn the_centroid_radius_is_the_minimum_image_mean() {
        let (n, dx) = (16, 2.0);
        let mut w = vec![0.0; n * n];
        w[3 * n + 5] = 1.0; // (10, 6): 6 m east
        w[3 * n + 14] = 3.0; // (28, 6): 24 m east or 8 m west, round the 32 m grid
        w[7 * n + 2] = 2.0; // (4, 14): 8 m north
        let r = centroid_radius(&w, n, dx, [4.0, 6.0]);
        assert!((r - (6.0 + 3.0 * 8.0 + 2.0 * 8.0) / 6.0).abs() < 1e-12, "{r}");
        // Diagonal, across both edges: (30, 30) from (2, 2) is (-4, -4).
        let mut d = vec![0.0; n * n];
        d[15 * n + 15] = 1.0;
        let r = centroid_radius(&d, n, dx, [2.0, 2.0]);
        assert!((r - 32f64.sqrt()).abs() < 1e-12, "{r}");
    }

    /// Zero crossings interpolated between samples give the carrier's wavelength, up and
    /// down crossings alike; fewer than three crossings give no wavelength.
    #[test]
    fn the_rows_wavelength_is_the_spacing_of_its_zero_crossings() {
        let (n, dx) = (64, 0.5);
        let lambda = 7.3;
        let mut h = vec![0.0; n * n];
        for (i, v) in h[5 * n..6 * n].iter_mut().enumerate() {
            *v = (std::f64::consts::TAU * (i as f64 * dx) / lambda + 0.3).sin();
        }
        let wl = row_wavelength(&h, n, dx, 5, 0, n - 1);
        // Linear interpolation of a sine sampled 14.6 times a wavelength: well under 1%.
        assert!((wl / lambda - 1.0).abs() < 2e-3, "{wl}");
        assert!(row_wavelength(&h, n, dx, 5, 0, 9).is_nan(), "one crossing in 4.5 m");
        // Crossings at 3.30, 6.95 and 10.60 m: two up to 7 m give none, three up to 11 m do.
        assert!(row_wavelength(&h, n, dx, 5, 0, 14).is_nan(), "two crossings in 7 m");
        let three = row_wavelength(&h, n, dx, 5, 0, 22);
        assert!((three / lambda - 1.0).abs() < 2e-3, "three crossings in 11 m: {three}");
        assert!(row_wavelength(&h, n, dx, 4, 0, n - 1).is_nan(), "a flat row");
        // A square wave, crossings exactly at the samples' midpoints.
        let sq: Vec<f64> = (0..n * n).map(|i| if (i % n) / 4 % 2 == 0 { 1.0 } else { -1.0 }).collect();
        let wl = row_wavelength(&sq, n, dx, 0, 0, n - 1);
        assert!((wl - 8.0 * dx).abs() < 1e-12, "{wl}");
        // Zeros on the samples themselves (0, 1, 0, -1, ...): each is one crossing, counted
        // once, whichever way the row goes through it.
        let tri: Vec<f64> = (0..n * n).map(|i| [0.0, 1.0, 0.0, -1.0][i % 4]).collect();
        let wl = row_wavelength(&tri, n, dx, 0, 0, n - 1);
        assert!((wl - 4.0 * dx).abs() < 1e-12, "{wl}");
    }
}

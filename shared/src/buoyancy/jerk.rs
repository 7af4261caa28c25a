//! Smoothness metric for the "jerk" figure: RMS angular jerk of pitch and roll.

/// Root-mean-square angular jerk (rad/s^3) of `(t, pitch, roll)` samples.
///
/// Each window of four consecutive samples gives one jerk estimate per angle, the
/// third difference `(f3 - 3 f2 + 3 f1 - f0) / h^3` for uniform steps `h` (computed
/// as `6 x` the third divided difference, which equals it for uniform steps and
/// stays correct for slightly uneven ones). The result is
/// `sqrt(mean(j_pitch^2 + j_roll^2))` over the windows. Windows with a non-finite
/// value or non-increasing times are skipped; with no valid window it is 0.
pub fn rms_angular_jerk(samples: &[(f64, f64, f64)]) -> f64 {
    let (mut sum, mut count) = (0.0, 0usize);
    for w in samples.windows(4) {
        let t = [w[0].0, w[1].0, w[2].0, w[3].0];
        if !(t.iter().all(|x| x.is_finite()) && t.windows(2).all(|p| p[1] > p[0])) {
            continue;
        }
        let pitch = third_derivative(t, [w[0].1, w[1].1, w[2].1, w[3].1]);
        let roll = third_derivative(t, [w[0].2, w[1].2, w[2].2, w[3].2]);
        if let (Some(jp), Some(jr)) = (pitch, roll) {
            sum += jp * jp + jr * jr;
            count += 1;
        }
    }
    if count == 0 {
        0.0
    } else {
        (sum / count as f64).sqrt()
    }
}

/// `6 f[t0, t1, t2, t3]` for increasing `t`, or `None` if it is not finite.
fn third_derivative(t: [f64; 4], f: [f64; 4]) -> Option<f64> {
    let d1 = [0, 1, 2].map(|i| (f[i + 1] - f[i]) / (t[i + 1] - t[i]));
    let d2 = [0, 1].map(|i| (d1[i + 1] - d1[i]) / (t[i + 2] - t[i]));
    let j = 6.0 * (d2[1] - d2[0]) / (t[3] - t[0]);
    j.is_finite().then_some(j)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::TAU;

    /// `pitch = sin t`, `roll = 0.5 sin 2t`, 1000 steps per period over 10 periods
    /// (10000 windows). The third difference of `sin` is exactly
    /// `-(2 sin(h/2))^3 cos(t_mid)`, so with `sinc(x) = sin x / x` the RMS is
    /// `sqrt(sinc(h/2)^6 / 2 + 8 sinc(h)^6)` (8 = mean of (4 cos 2t)^2), to 1e-9;
    /// the continuous value `sqrt(8.5)` is within `3 h^2` relative.
    #[test]
    fn rms_jerk_of_sines() {
        let h = TAU / 1000.0;
        let samples: Vec<_> = (0..10_003).map(|i| i as f64 * h).map(|t| (t, t.sin(), 0.5 * (2.0 * t).sin())).collect();
        let got = rms_angular_jerk(&samples);
        let sinc = |x: f64| x.sin() / x;
        let want = (sinc(h / 2.0).powi(6) / 2.0 + 8.0 * sinc(h).powi(6)).sqrt();
        assert!(
            (got - want).abs() < 1e-9 * want,
            "rms jerk {got}, want {want}, diff {:e}, allowed 1e-9 rel",
            (got - want).abs()
        );
        let cont = 8.5f64.sqrt();
        assert!((got - cont).abs() < 3.0 * h * h * cont, "vs continuous {cont}: diff {:e}", (got - cont).abs());
    }

    #[test]
    fn cubic_has_constant_jerk_even_with_uneven_steps() {
        let ts = [0.0, 0.1, 0.25, 0.3, 0.5, 0.55, 0.9];
        let samples: Vec<_> = ts.iter().map(|&t| (t, 2.0 * t * t * t - t, 0.0)).collect();
        let got = rms_angular_jerk(&samples);
        assert!((got - 12.0).abs() < 1e-9, "jerk of 2t^3 is 12, got {got}, allowed 1e-9");
    }

    /// Windows with a value that is not a number, or times that do not increase, are left
    /// out of the mean, and the others count pitch and roll together.
    #[test]
    fn bad_windows_are_left_out_of_the_mean() {
        // Pitch 2 t^3 (jerk 12), roll -t^3 (jerk -6): every valid window gives 144 + 36.
        let sample = |t: f64| (t, 2.0 * t * t * t, -t * t * t);
        let mut samples: Vec<_> = (0..12).map(|i| sample(f64::from(i) * 0.1)).collect();
        samples[4].1 = f64::NAN; // four windows hold it
        samples[9].0 = samples[8].0; // three windows have a repeated time
        let got = rms_angular_jerk(&samples);
        assert!((got - 180f64.sqrt()).abs() < 1e-6, "{got}, want {}", 180f64.sqrt());
        // One window left, the rest bad: its jerk alone.
        let mut one: Vec<_> = (0..4).map(|i| sample(f64::from(i) * 0.2)).collect();
        one.push((0.1, 0.0, 0.0));
        assert!((rms_angular_jerk(&one) - 180f64.sqrt()).abs() < 1e-6);
        // A roll of infinity in the only window: nothing valid.
        let mut inf: Vec<_> = (0..4).map(|i| sample(f64::from(i) * 0.2)).collect();
        inf[2].2 = f64::INFINITY;
        assert_eq!(rms_angular_jerk(&inf), 0.0);
        // A time that is not finite: its window (whose third difference would be 0) is left
        // out, not counted as still.
        let mut t_inf: Vec<_> = (0..5).map(|i| sample(f64::from(i) * 0.2)).collect();
        t_inf[4].0 = f64::INFINITY;
        assert!((rms_angular_jerk(&t_inf) - 180f64.sqrt()).abs() < 1e-6, "{}", rms_angular_jerk(&t_inf));
    }

    #[test]
    fn degenerate_input_gives_zero_not_nan() {
        assert_eq!(rms_angular_jerk(&[]), 0.0);
        assert_eq!(rms_angular_jerk(&[(0.0, 1.0, 1.0); 10]), 0.0, "repeated times");
        let nan: Vec<_> = (0..6).map(|i| (i as f64, f64::NAN, 0.0)).collect();
        assert_eq!(rms_angular_jerk(&nan), 0.0);
    }
}

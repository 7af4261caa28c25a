//! Fitting for [`super::clock::ClockSync`]: the drift line and the offset
//! envelope (see the `clock` module docs for the method).

use std::collections::VecDeque;

use super::clock::{
    ClockSample, DELAY_SLACK_US, LOCK_SAMPLES, MAX_DRIFT_PPM, MIN_DRIFT_POINTS, MIN_DRIFT_SPAN_US, STALE_BUDGET_US,
    UNFITTED_DRIFT_PPM,
};

/// A fitted drift line.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct DriftFit {
    /// d(offset)/d(local), dimensionless.
    pub slope: f64,
    /// Standard error of `slope`.
    pub stderr: f64,
}

/// Least-squares line of offset against local time through `history`;
/// `None` until it has enough points over a long enough span.
pub(super) fn fit_drift(history: &VecDeque<ClockSample>) -> Option<DriftFit> {
    let first = history.front()?.local_us;
    let span = history.back()?.local_us - first;
    if history.len() < MIN_DRIFT_POINTS || span < MIN_DRIFT_SPAN_US {
        return None;
    }
    let n = history.len() as f64;
    let x = |s: &ClockSample| (s.local_us - first) as f64;
    let mean_x = history.iter().map(x).sum::<f64>() / n;
    let mean_y = history.iter().map(|s| s.offset_us).sum::<f64>() / n;
    let sxx: f64 = history.iter().map(|s| (x(s) - mean_x).powi(2)).sum();
    let sxy: f64 = history.iter().map(|s| (x(s) - mean_x) * (s.offset_us - mean_y)).sum();
    if sxx <= 0.0 {
        return None;
    }
    let slope = sxy / sxx;
    let ssr: f64 = history.iter().map(|s| (s.offset_us - mean_y - slope * (x(s) - mean_x)).powi(2)).sum();
    let limit = MAX_DRIFT_PPM * 1e-6;
    Some(DriftFit { slope: slope.clamp(-limit, limit), stderr: (ssr / (n - 2.0) / sxx).sqrt() })
}

/// The drift to apply: the fit combined with a zero-mean prior of standard
/// deviation [`UNFITTED_DRIFT_PPM`] / 3 (precision-weighted), so a short,
/// noisy fit is shrunk toward 0. Returns (drift, standard deviation).
pub(super) fn posterior_drift(fit: Option<DriftFit>) -> (f64, f64) {
    let prior_var = (UNFITTED_DRIFT_PPM * 1e-6 / 3.0).powi(2);
    let Some(f) = fit else {
        return (0.0, prior_var.sqrt());
    };
    let fit_var = f.stderr.powi(2).max(1e-24);
    let var = prior_var * fit_var / (prior_var + fit_var);
    (f.slope * var / fit_var, var.sqrt())
}

/// Age (us) beyond which a sample is not used for the offset: the age at
/// which 3 standard deviations of drift could have moved it by
/// [`STALE_BUDGET_US`].
pub(super) fn horizon_us(drift_sd: f64) -> f64 {
    STALE_BUDGET_US / (3.0 * drift_sd).max(1e-12)
}

/// The offset estimate from the leg envelope.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Envelope {
    /// Offset at the reference time (us).
    pub offset_us: f64,
    /// Half the range of the lowest-delay quartile's offsets (us).
    pub spread_us: f64,
}

/// Usable samples of `window` (see the `clock` module docs), newest first.
fn usable(window: &VecDeque<ClockSample>, ref_local_us: i64, horizon_us: f64) -> Vec<ClockSample> {
    let min_delay = window.iter().map(|s| s.delay_us).min().unwrap_or(0);
    let max_delay = min_delay.saturating_mul(2).saturating_add(DELAY_SLACK_US);
    window
        .iter()
        .rev()
        .enumerate()
        .filter(|(i, s)| *i < LOCK_SAMPLES || ((ref_local_us - s.local_us) as f64) <= horizon_us)
        .map(|(_, s)| *s)
        .filter(|s| s.delay_us <= max_delay)
        .collect()
}

/// Midpoint of the tightest up-leg and down-leg bounds, detrended to
/// `ref_local_us`; `None` for no samples.
fn leg_midpoint(samples: &[ClockSample], ref_local_us: i64, drift: f64) -> Option<f64> {
    let at_ref = |s: &ClockSample| s.offset_us + drift * (ref_local_us - s.local_us) as f64;
    let half = |s: &ClockSample| s.delay_us as f64 / 2.0;
    let up_min = samples.iter().map(|s| at_ref(s) + half(s)).reduce(f64::min)?;
    let down_max = samples.iter().map(|s| at_ref(s) - half(s)).reduce(f64::max)?;
    Some((up_min + down_max) / 2.0)
}

/// The offset estimate at `ref_local_us` from the usable samples.
pub(super) fn envelope(window: &VecDeque<ClockSample>, ref_local_us: i64, drift: f64, horizon_us: f64) -> Envelope {
    let mut samples = usable(window, ref_local_us, horizon_us);
    let offset_us = leg_midpoint(&samples, ref_local_us, drift).unwrap_or(0.0);
    samples.sort_by_key(|s| s.delay_us);
    let quartile = &samples[..(samples.len() / 4).max(1).min(samples.len())];
    let at_ref = quartile.iter().map(|s| s.offset_us + drift * (ref_local_us - s.local_us) as f64);
    let (lo, hi) = at_ref.fold((f64::MAX, f64::MIN), |(lo, hi), x| (lo.min(x), hi.max(x)));
    Envelope { offset_us, spread_us: if hi >= lo { (hi - lo) / 2.0 } else { 0.0 } }
}

/// One drift-history point from a block: the leg midpoint over the block
/// (far less noisy than any single sample) at the block's mean local time;
/// `delay_us` is the block's minimum delay.
pub(super) fn block_point(block: &[ClockSample]) -> Option<ClockSample> {
    let first = block.first()?;
    let mean_age = block.iter().map(|s| (s.local_us - first.local_us) as f64).sum::<f64>() / block.len() as f64;
    let local_us = first.local_us + mean_age as i64;
    Some(ClockSample {
        client_send_us: first.client_send_us,
        local_us,
        offset_us: leg_midpoint(block, local_us, 0.0)?,
        delay_us: block.iter().map(|s| s.delay_us).min()?,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn s(local_us: i64, offset_us: f64, delay_us: i64) -> ClockSample {
        ClockSample { client_send_us: local_us - delay_us / 2, local_us, offset_us, delay_us }
    }

    /// The points' spacing, us: odd, so that times near 2^54 us are not all exact as f64.
    const T: i64 = 4_000_001;

    /// Six points `T` apart (the fewest, over the shortest span the fit takes, 20 s) on a
    /// line, plus residuals of +-1 us that sum to zero and are orthogonal to time: the slope
    /// is the line's, and its standard error is sqrt(ssr / (n - 2) / sxx) =
    /// sqrt(4 / 4 / (17.5 T^2)), worked by hand.
    fn line(origin: i64, slope: f64) -> VecDeque<ClockSample> {
        let e = [1.0, -1.0, 0.0, 0.0, -1.0, 1.0];
        (0..6).map(|i| s(origin + i * T, 250.0 + slope * (i * T) as f64 + e[i as usize], 900)).collect()
    }

    #[test]
    fn the_drift_fit_recovers_a_line_and_its_standard_error() {
        let fit = fit_drift(&line(1_000, 1e-5)).expect("six points over 20 s are fitted");
        assert!((fit.slope - 1e-5).abs() < 1e-15, "{}", fit.slope);
        let want = 1.0 / (T as f64 * 17.5f64.sqrt());
        assert!((fit.stderr / want - 1.0).abs() < 1e-9, "{} against {want}", fit.stderr);
        // The same at a local clock far from zero: times are counted from the first point,
        // since 2^53 us and more are not exact as f64.
        let far = fit_drift(&line(1 << 53, 1e-5)).unwrap();
        assert!((far.slope - 1e-5).abs() < 1e-15, "{}", far.slope);
    }

    #[test]
    fn the_drift_fit_waits_for_its_points_and_span_and_is_clamped() {
        let mut h = line(0, 1e-5);
        h.back_mut().unwrap().local_us = MIN_DRIFT_SPAN_US;
        assert!(fit_drift(&h).is_some(), "{MIN_DRIFT_POINTS} points over {MIN_DRIFT_SPAN_US} us");
        assert_eq!((MIN_DRIFT_POINTS, MIN_DRIFT_SPAN_US), (6, 20_000_000));
        h.pop_front();
        assert_eq!(fit_drift(&h), None, "five points");
        for origin in [0, 1 << 40, -(1 << 40)] {
            let mut short = line(origin, 1e-5);
            short.back_mut().unwrap().local_us -= 5 * T - MIN_DRIFT_SPAN_US + 1;
            assert_eq!(fit_drift(&short), None, "a span 1 us short, from {origin} us");
        }
        let mut more = line(0, 1e-5);
        more.push_back(s(20_000_000, 250.0 + 200.0, 900));
        assert!(fit_drift(&more).is_some(), "seven points");
        assert_eq!(fit_drift(&VecDeque::new()), None);
        for (slope, want) in [(1e-3, 4e-4), (-1e-3, -4e-4), (3.99e-4, 3.99e-4)] {
            let fit = fit_drift(&line(0, slope)).unwrap();
            assert!((fit.slope - want).abs() < 1e-12, "{slope}: {}", fit.slope);
        }
    }

    #[test]
    fn the_posterior_weighs_the_fit_against_the_prior_by_precision() {
        let prior_sd = 100e-6 / 3.0;
        let (d, sd) = posterior_drift(None);
        assert!(d == 0.0 && (sd - prior_sd).abs() < 1e-18, "{d} {sd}");
        // A fit as uncertain as the prior: halfway, with half the variance.
        let (d, sd) = posterior_drift(Some(DriftFit { slope: 2e-5, stderr: prior_sd }));
        assert!((d - 1e-5).abs() < 1e-18, "{d}");
        assert!((sd - prior_sd / 2f64.sqrt()).abs() < 1e-18, "{sd}");
        // A fit three times as certain: weight 9 / 10.
        let (d, sd) = posterior_drift(Some(DriftFit { slope: 2e-5, stderr: prior_sd / 3.0 }));
        assert!((d - 1.8e-5).abs() < 1e-18, "{d}");
        assert!((sd - prior_sd / 10f64.sqrt()).abs() < 1e-18, "{sd}");
        // An exact fit is taken as it is (its variance floored, not divided by zero).
        let (d, sd) = posterior_drift(Some(DriftFit { slope: 2e-5, stderr: 0.0 }));
        assert!((d - 2e-5).abs() < 1e-15 && sd <= 1e-12, "{d} {sd}");
    }

    #[test]
    fn the_horizon_is_the_age_at_which_three_sigma_of_drift_spends_the_budget() {
        assert!((horizon_us(1e-6) - 2_000.0 / 3e-6).abs() < 1e-3);
        assert!((horizon_us(4e-5) - 2_000.0 / 1.2e-4).abs() < 1e-6);
        assert_eq!(horizon_us(0.0), 2_000.0 / 1e-12, "no drift uncertainty: a horizon, not infinity");
    }

    /// Three samples whose tightest legs come from different samples: the up leg's least is
    /// the first's, 100 + 20 / 2, the down leg's most the second's, 110 - 30 / 2.
    fn legs() -> [ClockSample; 3] {
        [s(0, 100.0, 20), s(10, 110.0, 30), s(20, 130.0, 100)]
    }

    /// The offset is the midpoint of the tightest legs, (110 + 95) / 2.
    #[test]
    fn the_offset_is_the_midpoint_of_the_tightest_legs() {
        let w: VecDeque<ClockSample> = legs().into();
        let e = envelope(&w, 20, 0.0, 1e12);
        assert_eq!(e.offset_us, (110.0 + 95.0) / 2.0);
        // With a drift each sample is first carried to the reference time: 1 us per 10 us
        // of local time moves the first by 2 and the second by 1.
        let e = envelope(&w, 20, 0.1, 1e12);
        assert!((e.offset_us - (112.0 + 96.0) / 2.0).abs() < 1e-9, "{}", e.offset_us);
        assert_eq!(envelope(&VecDeque::new(), 0, 0.0, 1e12).offset_us, 0.0, "no samples");
    }

    /// A usable sample has a delay of at most twice the least plus 10 ms, and is within the
    /// horizon unless it is one of the newest eight.
    #[test]
    fn usable_samples_are_the_timely_and_the_newest_eight() {
        let mut w: VecDeque<ClockSample> = (0..8).map(|i| s(1_000 + i, 0.0, 1_000)).collect();
        // The oldest of nine, 1,007 us before the newest.
        w.push_front(s(0, 500.0, 1_000));
        assert_eq!(usable(&w, 1_007, 100.0).len(), 8, "the ninth newest, 1,007 us old, is past a 100 us horizon");
        assert_eq!(usable(&w, 1_007, 1_007.0).len(), 9, "at the horizon it counts");
        w.pop_back();
        assert_eq!(usable(&w, 1_007, 1.0).len(), 8, "the newest eight count at any age");
        // The delay bound: 2 x 1,000 + 10,000 us.
        let mut d = w.clone();
        d.push_back(s(1_010, 0.0, 12_000));
        d.push_back(s(1_011, 0.0, 12_001));
        let u = usable(&d, 1_011, 1e12);
        assert!(u.iter().any(|x| x.delay_us == 12_000) && !u.iter().any(|x| x.delay_us == 12_001), "{u:?}");
        assert_eq!(u[0].local_us, 1_010, "newest first");
    }

    /// The spread is half the range of the lowest-delay quarter's offsets (at least one).
    #[test]
    fn the_spread_is_half_the_range_of_the_lowest_delay_quarter() {
        let w: VecDeque<ClockSample> =
            [s(0, 10.0, 100), s(1, 14.0, 110), s(2, 90.0, 500), s(3, -70.0, 600), s(4, 0.0, 700), s(5, 0.0, 800)]
                .into_iter()
                .chain((6..8).map(|i| s(i, 0.0, 900)))
                .collect();
        // Eight samples: the quarter is the two of delays 100 and 110.
        assert_eq!(envelope(&w, 7, 0.0, 1e12).spread_us, 2.0);
        let one: VecDeque<ClockSample> = [s(0, 10.0, 100)].into();
        assert_eq!(envelope(&one, 0, 0.0, 1e12).spread_us, 0.0, "one sample spreads nothing");
        // Detrended: a drift of 1 us per us brings the two to 10 + 7 and 14 + 6.
        assert_eq!(envelope(&w, 7, 1.0, 1e12).spread_us, 1.5);
    }

    /// A block's point: its leg midpoint (drift 0) at its mean local time, and its least delay.
    #[test]
    fn a_block_point_is_the_legs_midpoint_at_the_mean_time() {
        let mut b = legs();
        for (x, at) in b.iter_mut().zip([1_000, 1_010, 1_031]) {
            x.local_us = at;
        }
        let p = block_point(&b).unwrap();
        assert_eq!(p.local_us, 1_000 + 41 / 3, "the mean age, 13.67 us, truncated");
        assert_eq!(p.offset_us, (110.0 + 95.0) / 2.0);
        assert_eq!(p.delay_us, 20);
        assert_eq!(p.client_send_us, b[0].client_send_us);
        assert_eq!(block_point(&[]), None);
    }
}

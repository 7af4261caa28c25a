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

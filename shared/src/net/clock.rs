//! NTP-style clock synchronisation (pure math; times are `i64` us).
//!
//! One ping/pong exchange gives t0 (client send), t1 (server receive),
//! t2 (server send), t3 (client receive) and so a [`ClockSample`]:
//! `offset = ((t1 - t0) + (t2 - t3)) / 2` (server minus client) and
//! `delay = (t3 - t0) - (t2 - t1)` (round trip on the wire).
//!
//! [`ClockSync`] estimator:
//! - **offset**: each sample splits into two legs, `t1 - t0 = offset + up`
//!   and `t2 - t3 = offset - down`, so *every* sample bounds the offset from
//!   both sides (up to the unknown minimum latencies). The estimate is the
//!   midpoint of the tightest bounds, `(min(t1 - t0) + max(t2 - t3)) / 2`,
//!   over the usable samples of the last [`WINDOW`], each first brought to a
//!   common local time with the drift estimate. It is exact when the minimum
//!   one-way latencies are equal (the usual NTP assumption); an asymmetry
//!   `a` biases it by `a / 2`, which the uncertainty covers. Usable: no
//!   older than the drift horizon, [`STALE_BUDGET_US`] / (3 x drift standard
//!   deviation) (the newest [`LOCK_SAMPLES`] always count), and with delay
//!   at most twice the minimum plus [`DELAY_SLACK_US`] (drops reordered,
//!   queued or inconsistent samples).
//! - **drift**: every [`BLOCK`] samples, the same leg midpoint over that
//!   block goes into a long history (last [`HISTORY`] blocks); a
//!   least-squares line through those points against local time gives the
//!   drift once the history spans [`MIN_DRIFT_SPAN_US`] with
//!   [`MIN_DRIFT_POINTS`] points. The fit is combined with a zero-mean prior
//!   (standard deviation [`UNFITTED_DRIFT_PPM`] / 3) weighted by precision,
//!   so a short noisy fit is shrunk toward 0; clamped to ±[`MAX_DRIFT_PPM`].
//!   A point more than [`STEP_THRESHOLD_US`] off the previous one
//!   (extrapolated) restarts the history: an offset step (route change) must
//!   not be fitted as drift.
//! - **uncertainty** (a bound, not a standard deviation): half the minimum
//!   window delay (the most any path asymmetry can bias the estimate) + half
//!   the range of the detrended offsets of the lowest-delay quartile of the
//!   usable samples + the current gap between the applied (slewed) offset
//!   and the estimate.
//! - **locking**: locked after [`LOCK_SAMPLES`] samples. Before that,
//!   [`ClockSync::server_time`] steps straight to the estimate (and may go
//!   backwards). Once locked, the applied offset is slewed toward the
//!   estimate by at most [`MAX_SLEW_PPM`] us per second of local time, so the
//!   served server time never decreases as local time increases.

use std::collections::VecDeque;

use super::clock_fit::{block_point, envelope, fit_drift, horizon_us, posterior_drift};
use super::protocol::ClockPong;

/// Samples kept for the offset estimate.
pub const WINDOW: usize = 64;
/// Samples per drift block (one drift-history point per block).
pub const BLOCK: usize = 8;
/// Block minima kept for the drift fit.
pub const HISTORY: usize = 128;
/// Samples needed before the estimator locks.
pub const LOCK_SAMPLES: usize = 8;
/// Largest slew of the applied offset, us per second of local time (ppm).
pub const MAX_SLEW_PPM: f64 = 500.0;
/// Largest drift estimate accepted (ppm); must stay below [`MAX_SLEW_PPM`].
pub const MAX_DRIFT_PPM: f64 = 400.0;
/// Shortest drift-history span before the drift fit is used (us).
pub const MIN_DRIFT_SPAN_US: i64 = 20_000_000;
/// Fewest drift-history points before the drift fit is used.
pub const MIN_DRIFT_POINTS: usize = 6;
/// A block minimum this far (us) off the drift history's last point
/// (extrapolated with the drift) is an offset step (e.g.
/// a route change): the drift history restarts, so the step is not fitted
/// as drift. Smaller steps are absorbed by the fit.
pub const STEP_THRESHOLD_US: f64 = 15_000.0;
/// Offset error (us) that drift uncertainty may add to a sample before it
/// is too old to use.
pub const STALE_BUDGET_US: f64 = 2_000.0;
/// Three standard deviations of the zero-mean drift prior (ppm): the
/// drift assumed possible before a fit exists.
pub const UNFITTED_DRIFT_PPM: f64 = 100.0;
/// Extra delay (us) beyond twice the minimum that a usable sample may have.
pub const DELAY_SLACK_US: i64 = 10_000;
/// Largest accepted round-trip delay or server processing time (us).
pub const MAX_DELAY_US: i64 = 10_000_000;
/// Largest accepted |offset| (us), about 142 years.
pub const MAX_ABS_OFFSET_US: i64 = 1 << 52;

/// Why a sample was rejected.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum ClockError {
    /// The round trip came out negative (clock jump or forged times).
    #[error("negative delay {delay_us} us")]
    NegativeDelay {
        /// The computed delay.
        delay_us: i64,
    },
    /// Delay or server processing time above [`MAX_DELAY_US`].
    #[error("delay or processing time too large")]
    DelayTooLarge,
    /// The server claims to have sent before it received.
    #[error("server send time precedes receive time")]
    ServerTimeReversed,
    /// |offset| above [`MAX_ABS_OFFSET_US`].
    #[error("offset too large")]
    OffsetTooLarge,
    /// A sample with the same client send time is already in the window.
    #[error("duplicate sample")]
    Duplicate,
}

/// One offset/delay measurement.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ClockSample {
    /// Client local send time t0 (us); identifies the exchange.
    pub client_send_us: i64,
    /// Local time the sample refers to: midpoint of t0 and t3 (us).
    pub local_us: i64,
    /// Estimated server time minus client time (us).
    pub offset_us: f64,
    /// Round-trip wire delay (us), >= 0.
    pub delay_us: i64,
}

impl ClockSample {
    /// Builds a sample from one exchange, rejecting impossible ones.
    pub fn from_exchange(t0: i64, t1: i64, t2: i64, t3: i64) -> Result<Self, ClockError> {
        let (a, b, c, d) = (t0 as i128, t1 as i128, t2 as i128, t3 as i128);
        let processing = c - b;
        if processing < 0 {
            return Err(ClockError::ServerTimeReversed);
        }
        let delay = (d - a) - processing;
        if delay < 0 {
            let delay_us = delay.clamp(i64::MIN as i128, 0) as i64;
            return Err(ClockError::NegativeDelay { delay_us });
        }
        if delay > MAX_DELAY_US as i128 || processing > MAX_DELAY_US as i128 {
            return Err(ClockError::DelayTooLarge);
        }
        let twice_offset = (b - a) + (c - d);
        if twice_offset.abs() > 2 * MAX_ABS_OFFSET_US as i128 {
            return Err(ClockError::OffsetTooLarge);
        }
        Ok(Self {
            client_send_us: t0,
            // d >= a here, so the midpoint lies between two i64 values.
            local_us: (a + (d - a) / 2) as i64,
            offset_us: twice_offset as f64 / 2.0,
            delay_us: delay as i64,
        })
    }
}

/// The current estimate, referred to local time `ref_local_us`.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Estimate {
    ref_local_us: i64,
    offset_us: f64,
    /// d(offset)/d(local), dimensionless.
    drift: f64,
    min_delay_us: i64,
    spread_us: f64,
}

impl Estimate {
    fn offset_at(&self, local_us: i64) -> f64 {
        self.offset_us + self.drift * span_us(self.ref_local_us, local_us)
    }
}

/// The terms of [`ClockSync::uncertainty_us`] (us; see module docs).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct UncertaintyParts {
    /// Half the minimum window delay: the most a path asymmetry can bias the estimate.
    pub asymmetry_us: f64,
    /// Half the range of the detrended offsets of the lowest-delay quartile; it grows with
    /// that quartile's delays, so with load on either end.
    pub spread_us: f64,
    /// The gap between the applied (slewed) offset and the estimate.
    pub slew_gap_us: f64,
}

impl UncertaintyParts {
    /// The bound: the three terms summed.
    pub fn total_us(&self) -> f64 {
        self.asymmetry_us + self.spread_us + self.slew_gap_us
    }
}

/// The offset actually served, and when it was last advanced.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Applied {
    local_us: i64,
    offset_us: f64,
    served_us: i64,
}

/// Clock-offset estimator with drift and slewing (see module docs).
#[derive(Debug, Clone, Default)]
pub struct ClockSync {
    window: VecDeque<ClockSample>,
    block: Vec<ClockSample>,
    history: VecDeque<ClockSample>,
    estimate: Option<Estimate>,
    applied: Option<Applied>,
    locked: bool,
}

impl ClockSync {
    /// An estimator with no samples.
    pub fn new() -> Self {
        Self::default()
    }

    /// Feeds a pong received at local time `local_recv_us`.
    pub fn on_pong(&mut self, pong: &ClockPong, local_recv_us: i64) -> Result<(), ClockError> {
        let (t0, t1, t2) = (pong.client_send_us, pong.server_recv_us, pong.server_send_us);
        self.add_sample(ClockSample::from_exchange(t0, t1, t2, local_recv_us)?)
    }

    /// Adds a sample (duplicates of a windowed exchange are rejected).
    pub fn add_sample(&mut self, sample: ClockSample) -> Result<(), ClockError> {
        if self.window.iter().any(|s| s.client_send_us == sample.client_send_us) {
            return Err(ClockError::Duplicate);
        }
        push_bounded(&mut self.window, sample, WINDOW);
        self.block.push(sample);
        if self.block.len() >= BLOCK {
            self.close_block();
        }
        self.estimate = Some(self.compute_estimate());
        self.locked |= self.window.len() >= LOCK_SAMPLES;
        Ok(())
    }

    /// Whether enough samples arrived for slewed, monotonic serving.
    pub fn locked(&self) -> bool {
        self.locked
    }

    /// Estimated server time minus client time at `local_us` (us), with
    /// drift; `None` before the first sample.
    pub fn offset_us(&self, local_us: i64) -> Option<f64> {
        self.estimate.map(|e| e.offset_at(local_us))
    }

    /// Estimated drift: d(offset)/d(local time) in ppm; positive means the
    /// server clock runs faster than the local one. 0 until fitted.
    pub fn drift_ppm(&self) -> f64 {
        self.estimate.map_or(0.0, |e| e.drift * 1e6)
    }

    /// Error bound of the served time (us; see module docs), `None` before
    /// the first sample: the sum of [`ClockSync::uncertainty_parts`].
    pub fn uncertainty_us(&self) -> Option<f64> {
        self.uncertainty_parts().map(|p| p.total_us())
    }

    /// The three terms of the uncertainty, `None` before the first sample.
    pub fn uncertainty_parts(&self) -> Option<UncertaintyParts> {
        let e = self.estimate?;
        let slew_gap_us = match (self.locked, self.applied) {
            (true, Some(a)) => (e.offset_at(a.local_us) - a.offset_us).abs(),
            _ => 0.0,
        };
        Some(UncertaintyParts { asymmetry_us: e.min_delay_us as f64 / 2.0, spread_us: e.spread_us, slew_gap_us })
    }

    /// Server time (us) at local time `local_us`; `None` before the first
    /// sample. Once locked, non-decreasing across calls.
    pub fn server_time(&mut self, local_us: i64) -> Option<i64> {
        let target = self.offset_us(local_us)?;
        if !self.locked {
            return Some(local_us.saturating_add(target.round() as i64));
        }
        let applied = match self.applied {
            None => Applied { local_us, offset_us: target, served_us: i64::MIN },
            Some(a) => slew(a, local_us, target),
        };
        let served = local_us.saturating_add(applied.offset_us.round() as i64);
        let served = served.max(applied.served_us);
        self.applied = Some(Applied { served_us: served, ..applied });
        Some(served)
    }

    /// Moves the block's envelope point into the drift history, first
    /// clearing the history if it shows an offset step (route change).
    fn close_block(&mut self) {
        let Some(best) = block_point(&self.block) else {
            return;
        };
        self.block.clear();
        if let Some(last) = self.history.back() {
            let drift = self.estimate.map_or(0.0, |e| e.drift);
            let predicted = last.offset_us + drift * span_us(last.local_us, best.local_us);
            if (best.offset_us - predicted).abs() > STEP_THRESHOLD_US {
                self.history.clear();
            }
        }
        push_bounded(&mut self.history, best, HISTORY);
    }

    fn compute_estimate(&self) -> Estimate {
        let (drift, drift_sd) = posterior_drift(fit_drift(&self.history));
        let ref_local_us = self.window.iter().map(|s| s.local_us).max().unwrap_or(0);
        let env = envelope(&self.window, ref_local_us, drift, horizon_us(drift_sd));
        Estimate {
            ref_local_us,
            offset_us: env.offset_us,
            drift,
            min_delay_us: self.window.iter().map(|s| s.delay_us).min().unwrap_or(0),
            spread_us: env.spread_us,
        }
    }
}

fn push_bounded(queue: &mut VecDeque<ClockSample>, sample: ClockSample, cap: usize) {
    if queue.len() >= cap {
        queue.pop_front();
    }
    queue.push_back(sample);
}

/// `to - from` (us), exact for any two local times (an i64 difference can overflow: fuzz
/// finding, issue #14).
fn span_us(from: i64, to: i64) -> f64 {
    (i128::from(to) - i128::from(from)) as f64
}

/// Moves the applied offset toward `target` by at most the slew budget.
fn slew(a: Applied, local_us: i64, target: f64) -> Applied {
    if local_us <= a.local_us {
        return a;
    }
    let budget = span_us(a.local_us, local_us) * MAX_SLEW_PPM * 1e-6;
    Applied { local_us, offset_us: a.offset_us + (target - a.offset_us).clamp(-budget, budget), served_us: a.served_us }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Fuzz finding (`server_message`): a local time far from the samples' overflowed the
    /// i64 difference (a panic with overflow checks, a wrapped offset without).
    #[test]
    fn local_times_far_from_the_samples_do_not_overflow() {
        let mut sync = ClockSync::new();
        let pong = ClockPong { seq: 0, client_send_us: 1_000, server_recv_us: 2_000, server_send_us: 2_010 };
        sync.on_pong(&pong, 1_100).unwrap();
        for local in [i64::MIN, i64::MAX, 0] {
            assert!(sync.offset_us(local).is_some_and(f64::is_finite), "{local}");
            assert!(sync.server_time(local).is_some());
        }
        assert_eq!(span_us(i64::MIN, i64::MAX), 2f64.powi(64));
    }

    #[test]
    fn exchange_math() {
        // Server 1 s ahead, 40 ms up, 60 ms down, 5 ms processing.
        let s = ClockSample::from_exchange(0, 1_040_000, 1_045_000, 105_000).unwrap();
        assert_eq!(s.delay_us, 100_000);
        assert_eq!(s.offset_us, 990_000.0); // biased by (up - down) / 2
        assert_eq!(s.local_us, 52_500);
    }

    #[test]
    fn impossible_exchanges_rejected() {
        let neg = ClockSample::from_exchange(0, 10, 20, 5);
        assert_eq!(neg, Err(ClockError::NegativeDelay { delay_us: -5 }));
        assert_eq!(ClockSample::from_exchange(0, 20, 10, 50), Err(ClockError::ServerTimeReversed));
        let slow = ClockSample::from_exchange(0, 0, 0, MAX_DELAY_US + 1);
        assert_eq!(slow, Err(ClockError::DelayTooLarge));
        let far = ClockSample::from_exchange(0, i64::MAX - 1, i64::MAX, 10);
        assert!(far.is_err());
        let extreme = ClockSample::from_exchange(i64::MIN, i64::MAX, i64::MAX, i64::MAX);
        assert!(extreme.is_err());
    }

    /// Each check of an exchange takes its limit and refuses one microsecond past it: no
    /// processing and no delay, a delay or a processing time of 10 s, an offset of 2^52 us
    /// either way.
    #[test]
    fn an_exchange_at_each_limit_is_taken_and_one_past_it_refused() {
        let ok = |t: [i64; 4]| ClockSample::from_exchange(t[0], t[1], t[2], t[3]);
        assert_eq!(ok([0, 7, 7, 0]).map(|s| (s.delay_us, s.offset_us)), Ok((0, 7.0)), "no delay, no processing");
        assert_eq!(ok([0, 7, 6, 0]), Err(ClockError::ServerTimeReversed));
        assert_eq!(ok([0, 7, 8, 0]), Err(ClockError::NegativeDelay { delay_us: -1 }));
        assert_eq!(ok([0, 0, 0, 10_000_000]).map(|s| s.delay_us), Ok(10_000_000));
        assert_eq!(ok([0, 0, 0, 10_000_001]), Err(ClockError::DelayTooLarge));
        assert_eq!(ok([0, 0, 10_000_000, 10_000_000]).map(|s| s.delay_us), Ok(0), "10 s of processing");
        assert_eq!(ok([0, 0, 10_000_001, 10_000_001]), Err(ClockError::DelayTooLarge));
        let far = 1i64 << 52;
        assert_eq!(ok([0, far, far, 0]).map(|s| s.offset_us), Ok(far as f64));
        assert_eq!(ok([0, -far, -far, 0]).map(|s| s.offset_us), Ok(-far as f64));
        assert_eq!(ok([0, far + 1, far + 1, 0]), Err(ClockError::OffsetTooLarge));
        assert_eq!(ok([0, -far - 1, -far, 1]), Err(ClockError::OffsetTooLarge));
        // The local time is the midpoint of send and receive, rounded toward the send, and
        // exact at the top of the clock.
        assert_eq!(ok([0, 0, 0, 101]).map(|s| s.local_us), Ok(50));
        let top = i64::MAX - 100;
        assert_eq!(ok([top, top, top, i64::MAX]).map(|s| (s.local_us, s.offset_us)), Ok((i64::MAX - 50, -50.0)));
    }

    /// The slew moves the applied offset by 500 us a second of local time at most, never
    /// past its target, and not at all when local time does not advance.
    #[test]
    fn the_slew_is_500_ppm_and_stops_at_its_target() {
        let a = Applied { local_us: 1_000_000, offset_us: 0.0, served_us: 7 };
        assert_eq!(slew(a, 2_000_000, 1_000.0).offset_us, 500.0);
        assert_eq!(slew(a, 2_000_000, -1_000.0).offset_us, -500.0);
        assert_eq!(slew(a, 2_000_000, 120.0).offset_us, 120.0, "within the budget: the target");
        assert_eq!(slew(a, 5_000_000, 1_000.0).offset_us, 1_000.0, "four seconds: all of it");
        for back in [1_000_000, 0, i64::MIN] {
            assert_eq!(slew(a, back, 1_000.0), a, "local time {back}");
        }
        let b = slew(a, 2_000_000, 1_000.0);
        assert_eq!((b.local_us, b.served_us), (2_000_000, 7));
    }

    /// Once locked the served time slews: an estimate that moves by 10 ms is served 500 us
    /// a second closer, and the served time never goes back.
    #[test]
    fn a_locked_clock_slews_toward_a_new_estimate_and_never_goes_back() {
        let mut sync = ClockSync::new();
        // Eight exchanges of 1 ms each way against a server 5 ms ahead.
        for i in 0..8i64 {
            let t0 = i * 100_000;
            sync.add_sample(ClockSample::from_exchange(t0, t0 + 6_000, t0 + 6_000, t0 + 2_000).unwrap()).unwrap();
            assert_eq!(sync.locked(), i == 7, "after {} samples", i + 1);
        }
        assert_eq!(sync.server_time(1_000_000), Some(1_005_000));
        let parts = sync.uncertainty_parts().unwrap();
        assert_eq!((parts.asymmetry_us, parts.spread_us, parts.slew_gap_us), (1_000.0, 0.0, 0.0));
        // The server's clock steps 10 ms back (less than an offset step, 15 ms): once a
        // window of samples says so, so does the estimate.
        for i in 8..72i64 {
            let t0 = i * 100_000;
            sync.add_sample(ClockSample::from_exchange(t0, t0 - 4_000, t0 - 4_000, t0 + 2_000).unwrap()).unwrap();
        }
        assert_eq!(sync.offset_us(7_300_000), Some(-5_000.0), "the estimate follows a window of new samples");
        // 6.3 s after the last serving the served offset is 6.3 x 500 us lower, and the
        // rest of the way is in the bound.
        let served = sync.server_time(7_300_000).unwrap();
        assert_eq!(served, 7_300_000 + 5_000 - 3_150);
        assert_eq!(sync.uncertainty_parts().unwrap().slew_gap_us, 6_850.0);
        let mut last = served;
        for local in (7_300_000..7_400_000).step_by(1_000) {
            let t = sync.server_time(local).unwrap();
            assert!(t >= last, "served {t} after {last}");
            last = t;
        }
        assert!(sync.server_time(1_000_000).unwrap() >= last, "an earlier local time is not served earlier");
    }

    /// A server clock 50 ppm fast, 40 s of pings 100 ms apart with legs of 1 to 1.5 ms
    /// (jittered, so the low-delay samples disagree a little): the drift is fitted, the
    /// offset is carried along it, and the bound is its three parts summed, each of them
    /// non-zero here.
    #[test]
    fn a_drifting_clock_is_fitted_and_its_bound_is_the_sum_of_its_parts() {
        let server = |local: i64| local + 1_000_000 + local / 20_000; // 50 ppm
        let mut sync = ClockSync::new();
        let mut served_early = None;
        for i in 0..400i64 {
            let t0 = i * 100_000;
            let (up, down) = (1_000 + (i * 37) % 500, 1_000 + (i * 91) % 500);
            let t1 = server(t0 + up);
            sync.add_sample(ClockSample::from_exchange(t0, t1, t1, t0 + up + down).unwrap()).unwrap();
            if i == 50 {
                served_early = sync.server_time(t0 + up + down);
            }
        }
        assert!(served_early.is_some());
        assert!((sync.drift_ppm() - 50.0).abs() < 1.0, "drift {} ppm", sync.drift_ppm());
        let (now, later) = (40_000_000, 50_000_000);
        let gained = sync.offset_us(later).unwrap() - sync.offset_us(now).unwrap();
        assert!((gained - 500.0).abs() < 10.0, "10 s at 50 ppm gained {gained} us");
        assert!((sync.offset_us(now).unwrap() - (server(now) - now) as f64).abs() < 300.0);
        let p = sync.uncertainty_parts().unwrap();
        assert!(p.asymmetry_us >= 1_000.0 && p.spread_us > 0.0 && p.slew_gap_us > 0.0, "{p:?}");
        assert_eq!(p.total_us(), p.asymmetry_us + p.spread_us + p.slew_gap_us);
        assert_eq!(sync.uncertainty_us(), Some(p.total_us()));
    }

    /// A steady drift is not an offset step, and a step is. A server clock 375 ppm fast,
    /// pinged every second and then every 6 s, moves 18 ms between the later blocks (48 s
    /// apart), past the step threshold of 15 ms, and none along the drift fitted from the
    /// earlier ones: the history grows to its bound and the drift stays fitted. Then the
    /// server's clock steps 20 ms, and the next block starts the history again.
    #[test]
    fn a_steady_drift_is_not_taken_for_a_step_and_a_step_is() {
        let step = std::cell::Cell::new(0);
        let server = |local: i64| local + 1_000_000 + local * 375 / 1_000_000 + step.get();
        let mut sync = ClockSync::new();
        let mut t0 = 0;
        let mut ping = |sync: &mut ClockSync, every: i64| {
            t0 += every;
            let t1 = server(t0 + 1_000);
            sync.add_sample(ClockSample::from_exchange(t0, t1, t1, t0 + 2_000).unwrap()).unwrap();
        };
        for _ in 0..100 * BLOCK {
            ping(&mut sync, 1_000_000);
        }
        for _ in 0..40 * BLOCK {
            ping(&mut sync, 6_000_000);
        }
        assert_eq!(sync.history.len(), HISTORY, "the history was cleared");
        assert!((sync.drift_ppm() - 375.0).abs() < 1.0, "drift {} ppm", sync.drift_ppm());
        step.set(20_000);
        for _ in 0..BLOCK {
            ping(&mut sync, 1_000_000);
        }
        assert_eq!(sync.history.len(), 1, "a step of 20 ms was fitted as drift");
    }

    #[test]
    fn no_time_before_first_sample_and_duplicates_rejected() {
        let mut sync = ClockSync::new();
        assert_eq!(sync.server_time(0), None);
        assert_eq!(sync.uncertainty_us(), None);
        let s = ClockSample::from_exchange(0, 500, 600, 1_100).unwrap();
        sync.add_sample(s).unwrap();
        assert_eq!(sync.add_sample(s), Err(ClockError::Duplicate));
        assert!(!sync.locked());
        assert_eq!(sync.server_time(2_000), Some(2_000));
    }
}

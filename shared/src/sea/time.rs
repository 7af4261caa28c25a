//! World time and phase reduction.
//!
//! # Time
//!
//! World time is an absolute count of **microseconds** from the world's epoch, carried as an
//! `i64` ([`WorldTime`]). It is never stored as a float: an `f32` holding `1e9` seconds has a
//! resolution of 64 s, and even an `f64` loses the microseconds past about 285 years.
//!
//! # Phases
//!
//! A wave of angular frequency `omega` has phase `omega * t`. At `t = 1e9` s that product is
//! about `1e9` radians and a naive `f64` product carries an absolute error of about `1e-7`
//! rad (an `f32` one is useless). Swell carries phases **in 64-bit fixed point, in units of
//! `2^-64` turns**, where wrapping integer arithmetic is reduction modulo one turn. With
//! `f = omega / (2 pi)` in cycles per second and `t = s` whole seconds plus `us`
//! microseconds (`0 <= us < 10^6`):
//!
//! ```text
//! W     = frac(f) 2^64                    exact (an f64 fraction above 2^-12 has no bits below 2^-64)
//! M     = round(f 2^64 / 10^6)            the rate per microsecond, within 0.52 units
//! phase = W s + M us   (mod 2^64)         two wrapping products and a sum
//! ```
//!
//! The integer part of `f` times `s` is a whole number of turns and drops out, so `W s` is
//! the exact phase of the whole seconds whatever `s` is; only `M` is rounded, by at most half
//! a unit and so by less than `2.7e-14` turns over the `10^6` microseconds of one second.
//! The phase is therefore within `3e-14` turns of the exact `frac(f t)` at any time (tested
//! against 128-bit rational arithmetic at `t = 1e9` s), and the same integers give the same
//! phase on every machine. The cascade ([`crate::sea::cascade`]) runs this in SIMD lanes over
//! every mode and takes the sine and cosine of the phase itself; [`turns`] gives it as an
//! `f64` fraction of a turn. The GPU (`shaders/sea_cascade.wgsl`) keeps the same `W` in two
//! `u32` words and adds `f u` in `f32`.
//!
//! `frac(f)` below `2^-12` turns per second (a frequency within 2.4e-4 Hz of a whole number
//! of hertz) is truncated to a multiple of `2^-64`: a frequency change below `5.5e-20` Hz,
//! `5e-11` turns after `1e9` s.

use serde::{Deserialize, Serialize};

/// Microseconds per second.
pub const MICROS_PER_SEC: i64 = 1_000_000;

/// An absolute world time: microseconds since the world's epoch.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Default, Serialize, Deserialize)]
pub struct WorldTime(pub i64);

impl WorldTime {
    /// The epoch itself.
    pub const ZERO: WorldTime = WorldTime(0);

    /// A time from whole microseconds.
    pub const fn from_micros(micros: i64) -> Self {
        WorldTime(micros)
    }

    /// A time from seconds, rounded to the nearest microsecond. Non-finite input gives
    /// `None`; values beyond the `i64` range saturate.
    pub fn from_secs_f64(secs: f64) -> Option<Self> {
        if !secs.is_finite() {
            return None;
        }
        // `as` saturates for out-of-range floats.
        Some(WorldTime((secs * MICROS_PER_SEC as f64).round() as i64))
    }

    /// Whole microseconds since the epoch.
    pub const fn as_micros(self) -> i64 {
        self.0
    }

    /// Seconds since the epoch, as an `f64` (for display and for slow paths only: phases
    /// must go through [`turns`]).
    pub fn as_secs_f64(self) -> f64 {
        let (s, u) = self.split();
        s as f64 + u
    }

    /// `(whole seconds, fraction of a second in [0, 1))`, flooring towards minus infinity.
    pub fn split(self) -> (i64, f64) {
        let s = self.0.div_euclid(MICROS_PER_SEC);
        let us = self.0.rem_euclid(MICROS_PER_SEC);
        (s, us as f64 / MICROS_PER_SEC as f64)
    }

    /// This time plus a number of seconds (rounded to the microsecond, saturating).
    pub fn add_secs(self, secs: f64) -> Self {
        let d = WorldTime::from_secs_f64(secs).unwrap_or(WorldTime::ZERO);
        WorldTime(self.0.saturating_add(d.0))
    }
}

/// `2^64` as an `f64`.
const TWO_64: f64 = 18_446_744_073_709_551_616.0;

/// A frequency's phase rate in fixed point (see the module docs).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct PhaseRate {
    /// `frac(f) 2^64`: turns per whole second, modulo one turn.
    pub per_second: u64,
    /// `round(f 2^64 / 10^6)`: turns per microsecond (the whole frequency).
    pub per_micro: u64,
}

impl PhaseRate {
    /// The rate of `freq_hz` (cycles per second). Zero, negative or non-finite frequencies
    /// give the zero rate; so do frequencies of a million hertz and more (no wave is that
    /// fast).
    pub fn new(freq_hz: f64) -> Self {
        if !(freq_hz.is_finite() && freq_hz > 0.0 && freq_hz < 1e6) {
            return PhaseRate::default();
        }
        let frac = freq_hz - freq_hz.floor(); // exact
                                              // Scaling by 2^64 is exact; `as` truncates the (rare) bits below 2^-64.
        let per_second = (frac * TWO_64) as u64;
        let per_micro = (freq_hz * (TWO_64 / 1e6)).round() as u64;
        PhaseRate { per_second, per_micro }
    }

    /// The phase at `t` in units of `2^-64` turns.
    #[inline(always)]
    pub fn phase(self, t: SplitTime) -> u64 {
        self.per_second.wrapping_mul(t.seconds).wrapping_add(self.per_micro.wrapping_mul(u64::from(t.micros)))
    }
}

/// A time split for [`PhaseRate::phase`]: whole seconds (two's complement, so negative times
/// wrap correctly) and the microseconds into the second.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SplitTime {
    /// Whole seconds, floored, as a wrapping `u64`.
    pub seconds: u64,
    /// Microseconds into the second, `0..10^6` (32 bits, so a phase takes one 32 x 64-bit
    /// product for them where a full 64-bit product takes three 32-bit ones).
    pub micros: u32,
}

impl WorldTime {
    /// The split of this time that phases take.
    pub fn for_phases(self) -> SplitTime {
        SplitTime {
            seconds: self.0.div_euclid(MICROS_PER_SEC) as u64,
            micros: self.0.rem_euclid(MICROS_PER_SEC) as u32,
        }
    }
}

/// The fractional part of `freq_hz * t`, in turns in `[0, 1)`, within `3e-14` turns of exact
/// for any representable time (see the module docs).
pub fn turns(freq_hz: f64, t: WorldTime) -> f64 {
    // The top 53 bits, exactly representable.
    (PhaseRate::new(freq_hz).phase(t.for_phases()) >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The exact fractional part of `f * t_us / 1e6`, from the binary expansion of `f`,
    /// in 128-bit integers (valid for `0 < f < 2^10` and `0 <= t_us < 2^50`).
    fn exact_turns(f: f64, t_us: i64) -> f64 {
        let bits = f.to_bits();
        let exp = ((bits >> 52) & 0x7ff) as i64 - 1075;
        let mant = ((bits & ((1u64 << 52) - 1)) | (1u64 << 52)) as i128;
        assert!(exp < 0 && exp > -70, "exponent out of the test's range");
        let num = mant * t_us as i128;
        let den = 1_000_000i128 << (-exp) as u32;
        (num.rem_euclid(den)) as f64 / den as f64
    }

    fn circular(a: f64, b: f64) -> f64 {
        let d = (a - b).rem_euclid(1.0);
        d.min(1.0 - d)
    }

    #[test]
    fn phase_error_at_1e9_seconds_is_at_rounding_level() {
        let mut worst = 0.0f64;
        for sub in [0, 1, 123_457, 999_999] {
            let t_us = 1_000_000_000i64 * MICROS_PER_SEC + sub;
            let t = WorldTime(t_us);
            for &omega in &[0.05, 0.31, 1.0, 2.71, 9.87, 31.4, 120.0] {
                let f = omega / std::f64::consts::TAU;
                let err = circular(turns(f, t), exact_turns(f, t_us));
                worst = worst.max(err);
            }
        }
        assert!(worst < 3e-14, "phase error {worst:e} turns exceeds 3e-14");
    }

    #[test]
    fn naive_phase_is_wrong_at_1e9_seconds() {
        // The failure the reduction exists to avoid: f32 time loses whole seconds.
        let t_us = 1_000_000_000i64 * MICROS_PER_SEC + 500_000;
        let f = 1.0 / std::f64::consts::TAU;
        let naive = (f as f32 * (t_us as f32 / 1e6)).fract() as f64;
        let err = circular(naive, exact_turns(f, t_us));
        assert!(err > 1e-3, "expected the f32 phase to be visibly wrong, got {err:e}");
    }

    #[test]
    fn negative_times_floor() {
        let t = WorldTime(-1);
        let (s, u) = t.split();
        assert_eq!(s, -1);
        assert!((u - 0.999_999).abs() < 1e-12);
        let ph = turns(0.5, WorldTime(-2 * MICROS_PER_SEC));
        assert!(ph.abs() < 1e-15 || (1.0 - ph).abs() < 1e-15);
    }

    /// The conversions: microseconds both ways, seconds as `f64` either side of the epoch,
    /// and adding seconds rounded to the microsecond, saturating, with non-finite seconds
    /// adding nothing.
    #[test]
    fn the_conversions_and_adding_seconds() {
        assert_eq!(WorldTime::from_micros(-7).as_micros(), -7);
        assert_eq!(WorldTime::from_micros(i64::MAX).as_micros(), i64::MAX);
        assert_eq!(WorldTime(2_250_000).as_secs_f64(), 2.25);
        assert_eq!(WorldTime(-2_250_000).as_secs_f64(), -2.25);
        assert!((WorldTime(-1).as_secs_f64() + 1e-6).abs() < 1e-15, "{}", WorldTime(-1).as_secs_f64());
        assert!((WorldTime(1_000_000_000_123_456).as_secs_f64() - 1_000_000_000.123_456).abs() < 2e-7);
        let t = WorldTime(5_000_000);
        assert_eq!(t.add_secs(1.25), WorldTime(6_250_000));
        assert_eq!(t.add_secs(-6.0), WorldTime(-1_000_000));
        assert_eq!(t.add_secs(0.000_000_4), t, "rounded to the microsecond");
        assert_eq!(t.add_secs(0.000_000_6), WorldTime(5_000_001));
        assert_eq!(t.add_secs(f64::NAN), t);
        assert_eq!(t.add_secs(1e300), WorldTime(i64::MAX));
        assert_eq!(WorldTime(-5).add_secs(-1e300), WorldTime(i64::MIN));
    }

    #[test]
    fn from_secs_rejects_nan_and_saturates() {
        assert!(WorldTime::from_secs_f64(f64::NAN).is_none());
        assert_eq!(WorldTime::from_secs_f64(1e30).unwrap().0, i64::MAX);
        assert_eq!(WorldTime::from_secs_f64(1.5).unwrap().0, 1_500_000);
    }
}

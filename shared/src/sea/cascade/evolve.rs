//! The evolution of one band's modes to a time, in lanes, and the spectrum values it writes.
//!
//! Each `{k, -k}` pair's complex height is
//!
//! ```text
//! h(k, t) = h0(k) e^{-i w t} + conj(h0(-k)) e^{+i w t}
//!         = (P cos + Q sin) + i (R cos + S sin),   angle = 2 pi frac(f t)
//! P = Re h0 + Re h0n*,  Q = Im h0 - Im h0n*,  R = Im h0 + Im h0n*,  S = Re h0n* - Re h0
//! ```
//!
//! with `h0n* = conj(h0(-k))`, `f = w / 2 pi` and `h(-k) = conj(h(k))`. The phase is exact
//! fixed-point integer arithmetic ([`crate::sea::time::PhaseRate`]); its nearest quarter turn
//! is taken off in the integers too, and only the remainder, within an eighth of a turn, goes
//! to `f32`, where a polynomial gives its sine and cosine. Every step is plain arithmetic on
//! arrays (no table, no branch, no call), so the compiler runs it in SIMD lanes, and the
//! result is a pure function of the absolute time: no recurrence, nothing that could drift
//! or depend on the times evaluated before. The phases run in one loop (64-bit lanes) and
//! their sines and cosines in a second (32-bit lanes, twice as many to a register).
//!
//! The packing multipliers (module docs of [`super`]) are formed from `(kx, ky)` and
//! `l kx`, `l ky` (`l = lambda / |k|`) as the values are written, for `k` and `-k` together.

use crate::sea::time::{PhaseRate, SplitTime};

/// `(sin, cos)` of the angle `phase * 2 pi / 2^64` (a phase in units of `2^-64` turns).
///
/// The nearest quarter turn `q` comes off in the integers (exactly), the remainder goes to
/// `f32` through 31 of its bits, and Taylor series to degree 9 (sine) and 10 (cosine), whose
/// truncation within `pi / 4` is below `2e-9`, give the rest. Error below `2e-7` (tested).
#[inline(always)]
pub fn sincos_phase(phase: u64) -> (f32, f32) {
    let (turn, quarter) = split_phase(phase);
    sincos_split(turn, quarter)
}

/// A phase split as [`sincos_phase`] reads it: the remainder from its nearest quarter turn
/// in units of `2^-34` turns (an `i32`'s bits), and the quarter turn mod 4.
#[inline(always)]
fn split_phase(phase: u64) -> (u32, u32) {
    // The remainder `phase - q 2^62`, in [-2^61, 2^61), is bits 0 to 61 of the phase read as
    // a signed number (taking `q 2^62` off changes only the two bits above): its top 32 bits
    // as an `i32` are the remainder in units of 2^-34 turns.
    ((phase >> 30) as u32, (phase.wrapping_add(1 << 61) >> 62) as u32)
}

/// [`sincos_phase`] of a phase split by [`split_phase`]: 32-bit lanes only, so the compiler
/// runs four to a 128-bit register where the 64-bit phases run two.
#[inline(always)]
fn sincos_split(turn: u32, q: u32) -> (f32, f32) {
    let a = (turn as i32) as f32 * (std::f32::consts::TAU / 17_179_869_184.0); // 2^34
    let t = a * a;
    let s = a * (1.0 + t * (-1.0 / 6.0 + t * (1.0 / 120.0 + t * (-1.0 / 5040.0 + t * (1.0 / 362_880.0)))));
    let c = 1.0 + t * (-0.5 + t * (1.0 / 24.0 + t * (-1.0 / 720.0 + t * (1.0 / 40_320.0 + t * (-1.0 / 3_628_800.0)))));
    // Rotate by q quarter turns: (s, c) -> (c, -s) -> (-s, -c) -> (-c, s), branch-free.
    let swap = 0u32.wrapping_sub(q & 1);
    let (sb, cb) = (s.to_bits(), c.to_bits());
    let sin = (cb & swap) | (sb & !swap);
    let cos = (sb & swap) | (cb & !swap);
    let sin_sign = (q & 2) << 30;
    let cos_sign = (q.wrapping_add(1) & 2) << 30;
    (f32::from_bits(sin ^ sin_sign), f32::from_bits(cos ^ cos_sign))
}

/// Pairs per chunk of the lane loop (its temporaries live on the stack).
pub(super) const CHUNK: usize = 64;

/// The pairs of one band in structure-of-arrays form, in block order.
#[derive(Debug, Clone, Default)]
pub(super) struct Lanes {
    per_second: Vec<u64>,
    per_micro: Vec<u64>,
    p: Vec<f32>,
    q: Vec<f32>,
    r: Vec<f32>,
    s: Vec<f32>,
    kx: Vec<f32>,
    ky: Vec<f32>,
    lkx: Vec<f32>,
    lky: Vec<f32>,
    /// Offsets of `k` and `-k` in their block's buffer (one transform's plane).
    pub(super) at: Vec<u32>,
    pub(super) at_neg: Vec<u32>,
}

/// One pair as [`Lanes::push`] takes it.
#[derive(Debug, Clone, Copy)]
pub(super) struct PairInit {
    pub freq_hz: f64,
    pub h0: [f64; 2],
    pub h0_neg_conj: [f64; 2],
    pub k: [f64; 2],
    pub lambda_over_k: f64,
    pub at: u32,
    pub at_neg: u32,
}

/// The values of up to [`CHUNK`] pairs for transform `j` at `k` and `-k`.
pub(super) type ChunkValues = [[[f32; 2]; CHUNK]; 2];

impl Lanes {
    pub(super) fn push(&mut self, p: PairInit) {
        let ([a, b], [al, be]) = (p.h0, p.h0_neg_conj);
        let rate = PhaseRate::new(p.freq_hz);
        self.per_second.push(rate.per_second);
        self.per_micro.push(rate.per_micro);
        self.p.push((a + al) as f32);
        self.q.push((b - be) as f32);
        self.r.push((b + be) as f32);
        self.s.push((al - a) as f32);
        self.kx.push(p.k[0] as f32);
        self.ky.push(p.k[1] as f32);
        self.lkx.push((p.lambda_over_k * p.k[0]) as f32);
        self.lky.push((p.lambda_over_k * p.k[1]) as f32);
        self.at.push(p.at);
        self.at_neg.push(p.at_neg);
    }

    /// Number of pairs.
    pub(super) fn len(&self) -> usize {
        self.kx.len()
    }

    /// `h(k, t)` of pairs `start..start + h.len()` (at most [`CHUNK`]) into `h`.
    #[inline(always)]
    pub(super) fn heights(&self, t: SplitTime, start: usize, h: &mut [[f32; 2]]) {
        let len = h.len();
        assert!(len <= CHUNK, "a chunk of {len} pairs");
        let range = start..start + len;
        let (ws, wm) = (&self.per_second[range.clone()], &self.per_micro[range.clone()]);
        let (p, q, r, s) = (&self.p[range.clone()], &self.q[range.clone()], &self.r[range.clone()], &self.s[range]);
        // The phases in 64-bit lanes (two to a 128-bit register), then their sines and
        // cosines in 32-bit lanes (four): in one loop the polynomial would run two wide.
        let (mut turn, mut quarter) = ([0u32; CHUNK], [0u32; CHUNK]);
        for i in 0..len {
            let rate = PhaseRate { per_second: ws[i], per_micro: wm[i] };
            (turn[i], quarter[i]) = split_phase(rate.phase(t));
        }
        for i in 0..len {
            let (sin, cos) = sincos_split(turn[i], quarter[i]);
            h[i] = [p[i] * cos + q[i] * sin, r[i] * cos + s[i] * sin];
        }
    }

    /// The values of transform `j` at `k` and `-k` for pairs `start..start + h.len()` (at most
    /// [`CHUNK`]) with heights `h` (see the module docs of [`super`] for the multipliers).
    #[inline(always)]
    pub(super) fn values(&self, j: usize, start: usize, h: &[[f32; 2]], out: &mut ChunkValues) {
        let len = h.len();
        let range = start..start + len;
        let (kx, ky) = (&self.kx[range.clone()], &self.ky[range.clone()]);
        let (lkx, lky) = (&self.lkx[range.clone()], &self.lky[range]);
        let [pos, neg] = out;
        // h(-k) = conj(h) = a - ib.
        match j {
            0 => {
                // (1 - kx) h and (1 + kx) conj(h)
                for i in 0..len {
                    let [a, b] = h[i];
                    pos[i] = [a * (1.0 - kx[i]), b * (1.0 - kx[i])];
                    neg[i] = [a * (1.0 + kx[i]), -b * (1.0 + kx[i])];
                }
            }
            1 => {
                // h (-l ky + i l kx) and conj(h) (l ky - i l kx)
                for i in 0..len {
                    let ([a, b], p, q) = (h[i], lkx[i], lky[i]);
                    pos[i] = [-a * q - b * p, a * p - b * q];
                    neg[i] = [a * q - b * p, -a * p - b * q];
                }
            }
            2 => {
                // h i (ky - l kx^2) and conj(h) i (-ky - l kx^2)
                for i in 0..len {
                    let [a, b] = h[i];
                    let (c, d) = (ky[i] - lkx[i] * kx[i], -ky[i] - lkx[i] * kx[i]);
                    pos[i] = [-b * c, a * c];
                    neg[i] = [b * d, a * d];
                }
            }
            _ => {
                // h (-l ky^2 - i l kx ky) and conj(h) times the same
                for i in 0..len {
                    let [a, b] = h[i];
                    let (u, w) = (-lky[i] * ky[i], -lkx[i] * ky[i]);
                    pos[i] = [a * u - b * w, a * w + b * u];
                    neg[i] = [a * u + b * w, a * w - b * u];
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sea::time::WorldTime;

    fn phase_of(turns: f64) -> u64 {
        (turns.rem_euclid(1.0) * 18_446_744_073_709_551_616.0) as u64
    }

    #[test]
    fn sincos_matches_f64_everywhere_in_the_turn() {
        let mut worst = 0.0f64;
        for i in 0..200_000 {
            let x = i as f64 / 200_000.0; // every octant edge included
            let (s, c) = sincos_phase(phase_of(x));
            let (ws, wc) = (std::f64::consts::TAU * x).sin_cos();
            worst = worst.max((s as f64 - ws).abs()).max((c as f64 - wc).abs());
        }
        for ph in [0, 1, u64::MAX, 1 << 61, (1 << 61) - 1, 1 << 62, 3 << 62, (1 << 63) + (1 << 61)] {
            let (s, c) = sincos_phase(ph);
            let x = ph as f64 / 18_446_744_073_709_551_616.0;
            let (ws, wc) = (std::f64::consts::TAU * x).sin_cos();
            worst = worst.max((s as f64 - ws).abs()).max((c as f64 - wc).abs());
        }
        assert!(worst < 2e-7, "sincos_phase differs from f64 by {worst:e} (allowed 2e-7)");
    }

    #[test]
    fn lanes_equal_the_absolute_time_phase() {
        // The lane evolution is the absolute-time formula, mode by mode: against turns() and
        // an f64 rotation, at times from -5.5 s to 1e9 s, in any order.
        let mut lanes = Lanes::default();
        let freqs: Vec<f64> = (1..200).map(|i| 0.031 + 0.0373 * i as f64).collect();
        let amp = |i: usize| 0.01 * (i % 7) as f64;
        for (i, &f) in freqs.iter().enumerate() {
            let a = amp(i);
            lanes.push(PairInit {
                freq_hz: f,
                h0: [a, -0.5 * a],
                h0_neg_conj: [0.3 * a, 0.02],
                k: [0.1, 0.2],
                lambda_over_k: 1.0,
                at: 0,
                at_neg: 0,
            });
        }
        let mut worst = 0.0f64;
        let mut h = [[0.0f32; 2]; CHUNK];
        for t_s in [1e9 + 0.123_457, 0.0, 3.3, 1e4, -5.5] {
            let t = WorldTime::from_secs_f64(t_s).unwrap();
            for start in (0..freqs.len()).step_by(CHUNK) {
                let len = CHUNK.min(freqs.len() - start);
                lanes.heights(t.for_phases(), start, &mut h[..len]);
                for i in 0..len {
                    let (f, a) = (freqs[start + i], amp(start + i));
                    let ph = std::f64::consts::TAU * crate::sea::time::turns(f, t);
                    let (s, c) = ph.sin_cos();
                    let (h0, h0n) = ((a, -0.5 * a), (0.3 * a, 0.02));
                    let re = h0.0 * c + h0.1 * s + h0n.0 * c - h0n.1 * s;
                    let im = h0.1 * c - h0.0 * s + h0n.1 * c + h0n.0 * s;
                    worst = worst.max((h[i][0] as f64 - re).abs()).max((h[i][1] as f64 - im).abs());
                }
            }
        }
        assert!(worst < 1e-7, "lane evolution differs from the absolute-time phase by {worst:e} (allowed 1e-7)");
    }
}

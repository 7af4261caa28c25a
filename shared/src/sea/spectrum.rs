//! Wave spectra: fetch-limited JONSWAP (summed, wind sea + swell) and Pierson–Moskowitz.
//!
//! # Forms (Hasselmann et al. 1973, with the fetch laws as used by Tessendorf's and the
//! talk's lineage; `g` = [`GRAVITY`])
//!
//! ```text
//! chi     = g F / U10^2                              (dimensionless fetch)
//! alpha   = 0.076 chi^-0.22
//! omega_p = 22 (g^2 / (U10 F))^(1/3)
//! S(w)    = alpha g^2 w^-5 exp(-5/4 (omega_p / w)^4) gamma^r
//! r       = exp(-(w - omega_p)^2 / (2 sigma^2 omega_p^2)),  sigma = 0.07 (w <= omega_p), 0.09
//! ```
//!
//! The fetch laws describe a *growing* sea. Past full development they would keep growing
//! without bound, so the dimensionless fetch is capped at [`CHI_FULLY_DEVELOPED`], where the
//! JONSWAP peak meets the Pierson–Moskowitz peak `omega_p = 0.855 g / U10`. Below the cap the
//! forms above hold exactly; [`Jonswap::effective_fetch`] reports the fetch actually used.
//!
//! # From frequency to wavenumber
//!
//! The directional wavenumber spectrum used by the cascades is
//!
//! ```text
//! S(kx, ky) = a^2 S(w) TMA(k, d) D(theta, w) (dw/dk) / k * L(k)
//! ```
//!
//! with `w = w(k, d)` from [`crate::sea::dispersion`], the TMA depth factor, the spreading `D`,
//! the amplitude override `a` (a factor on wave height, so on variance `a^2`), and the
//! low-pass filter `L(k) = exp(-(k / k_lp)^2)` (1 when no `lowpass_k` is set). `S(kx, ky)`
//! has units m^4 (m^2 per (rad/m)^2) and integrates over the plane to the height variance.

use serde::{Deserialize, Serialize};

use crate::sea::dispersion::{self, GRAVITY};
use crate::sea::spreading::Spreading;

/// Dimensionless fetch at which the JONSWAP peak frequency equals the fully developed
/// (Pierson–Moskowitz) one, `22 chi^(-1/3) = 0.855`.
pub const CHI_FULLY_DEVELOPED: f64 = (22.0 / 0.855) * (22.0 / 0.855) * (22.0 / 0.855);

/// One fetch-limited JONSWAP component with its artistic controls.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Jonswap {
    /// A label for humans ("wind sea", "swell").
    #[serde(default)]
    pub label: String,
    /// Wind speed at 10 m, m/s.
    pub wind_speed_mps: f64,
    /// Direction the wind blows towards, radians from +x (east), counter-clockwise.
    pub wind_dir_rad: f64,
    /// Fetch: the distance over which the wind has blown, m.
    pub fetch_m: f64,
    /// Peak enhancement factor (3.3 is the JONSWAP mean; 1 is Pierson–Moskowitz-like).
    #[serde(default = "default_gamma")]
    pub gamma: f64,
    /// Amplitude override: a factor on wave height (on variance squared).
    #[serde(default = "one")]
    pub amplitude: f64,
    /// Low-pass filter wavenumber, rad/m: `S *= exp(-(k / lowpass_k)^2)`. None: no filter.
    #[serde(default)]
    pub lowpass_k: Option<f64>,
    /// Directional spreading.
    #[serde(default)]
    pub spreading: Spreading,
}

fn default_gamma() -> f64 {
    3.3
}
fn one() -> f64 {
    1.0
}

impl Jonswap {
    /// True when the component cannot raise any wave (no wind, no fetch or zero amplitude).
    pub fn is_flat(&self) -> bool {
        self.wind_speed_mps <= 0.0 || self.fetch_m <= 0.0 || self.amplitude == 0.0
    }

    /// Dimensionless fetch `g F / U^2`, before the full-development cap.
    pub fn chi(&self) -> f64 {
        GRAVITY * self.fetch_m / (self.wind_speed_mps * self.wind_speed_mps)
    }

    /// The fetch actually used: `fetch_m`, capped at full development.
    pub fn effective_fetch(&self) -> f64 {
        let u2 = self.wind_speed_mps * self.wind_speed_mps;
        self.fetch_m.min(CHI_FULLY_DEVELOPED * u2 / GRAVITY)
    }

    /// The Phillips constant `alpha = 0.076 chi^-0.22` (0 for a flat component).
    pub fn alpha(&self) -> f64 {
        if self.is_flat() {
            return 0.0;
        }
        let chi = self.chi().min(CHI_FULLY_DEVELOPED);
        0.076 * libm::pow(chi, -0.22)
    }

    /// The peak angular frequency `omega_p = 22 (g^2 / (U F))^(1/3)`, rad/s
    /// (infinite for a flat component).
    pub fn omega_peak(&self) -> f64 {
        if self.is_flat() {
            return f64::INFINITY;
        }
        let f = self.effective_fetch();
        22.0 * libm::cbrt(GRAVITY * GRAVITY / (self.wind_speed_mps * f))
    }

    /// The frequency spectrum `S(w)` (m^2 s), deep water, without the amplitude override,
    /// depth factor or low-pass filter.
    pub fn s_omega(&self, w: f64) -> f64 {
        self.prepared(f64::INFINITY).s_omega(w)
    }

    /// `a^2 TMA(k) L(k) S(w(k))`: the frequency spectrum with every non-directional factor.
    pub fn s_omega_at_k(&self, k: f64, depth: f64) -> f64 {
        self.prepared(depth).s_omega_at_k(k)
    }

    /// The directional wavenumber spectrum `S(kx, ky)` (m^4), see the module docs.
    pub fn s_k(&self, kx: f64, ky: f64, depth: f64) -> f64 {
        self.prepared(depth).s_k(kx, ky)
    }

    /// The component at `depth` with its constants (`alpha`, `omega_p`) computed once: what
    /// every evaluation above goes through, for loops that evaluate it many times.
    pub fn prepared(&self, depth: f64) -> PreparedJonswap<'_> {
        let flat = self.is_flat();
        PreparedJonswap {
            j: self,
            depth,
            flat,
            alpha_g2: if flat { 0.0 } else { self.alpha() * GRAVITY * GRAVITY },
            wp: self.omega_peak(),
            ln_gamma: libm::log(self.gamma),
        }
    }

    /// The wavenumbers (rad/m) at which [`Jonswap::s_k`] is not smooth along `|k|`: the peak,
    /// where `sigma` changes and Hasselmann's spreading exponent jumps, and Donelan–Banner's
    /// fit boundaries (`w / wp` = 0.56, 0.95, 1.6). The cells' quadrature splits there
    /// ([`crate::sea::cells`]). Empty for a flat component.
    pub fn breaks(&self, depth: f64) -> Vec<f64> {
        if self.is_flat() {
            return Vec::new();
        }
        let ratios: &[f64] = match self.spreading {
            Spreading::DonelanBanner => &[0.56, 0.95, 1.0, 1.6],
            _ => &[1.0],
        };
        let wp = self.omega_peak();
        ratios.iter().map(|r| dispersion::wavenumber(r * wp, depth)).filter(|k| k.is_finite() && *k > 0.0).collect()
    }
}

/// A [`Jonswap`] at one depth with its constants computed ([`Jonswap::prepared`]).
#[derive(Debug, Clone, Copy)]
pub struct PreparedJonswap<'a> {
    j: &'a Jonswap,
    depth: f64,
    flat: bool,
    alpha_g2: f64,
    wp: f64,
    ln_gamma: f64,
}

impl PreparedJonswap<'_> {
    /// [`Jonswap::s_omega`].
    pub fn s_omega(&self, w: f64) -> f64 {
        if self.flat || w <= 0.0 {
            return 0.0;
        }
        let wp = self.wp;
        let sigma = if w <= wp { 0.07 } else { 0.09 };
        let d = (w - wp) / (sigma * wp);
        let r = libm::exp(-0.5 * d * d);
        let q = wp / w;
        let q4 = q * q * q * q;
        let w2 = w * w;
        self.alpha_g2 / (w2 * w2 * w) * libm::exp(-1.25 * q4 + r * self.ln_gamma)
    }

    /// [`Jonswap::s_omega_at_k`].
    pub fn s_omega_at_k(&self, k: f64) -> f64 {
        let w = dispersion::omega(k, self.depth);
        self.s_omega_at(k, w)
    }

    fn s_omega_at(&self, k: f64, w: f64) -> f64 {
        let a = self.j.amplitude;
        let mut s = a * a * self.s_omega(w) * dispersion::tma_factor(k, self.depth);
        if let Some(klp) = self.j.lowpass_k {
            let q = k / klp;
            s *= libm::exp(-q * q);
        }
        s
    }

    /// [`Jonswap::s_k`].
    pub fn s_k(&self, kx: f64, ky: f64) -> f64 {
        let k = libm::hypot(kx, ky);
        if k <= 0.0 || self.flat {
            return 0.0;
        }
        let w = dispersion::omega(k, self.depth);
        let theta = libm::atan2(ky, kx) - self.j.wind_dir_rad;
        let d = self.j.spreading.density(wrap_angle(theta), w, self.wp, self.j.wind_speed_mps);
        self.s_omega_at(k, w) * d * dispersion::group_speed(k, self.depth) / k
    }
}

/// Wraps an angle into `[-pi, pi)`.
pub fn wrap_angle(a: f64) -> f64 {
    use std::f64::consts::{PI, TAU};
    let r = (a + PI).rem_euclid(TAU) - PI;
    if r >= PI {
        r - TAU
    } else {
        r
    }
}

/// The Pierson–Moskowitz spectrum of a fully developed sea (Pierson and Moskowitz 1964):
/// `S(w) = 0.0081 g^2 w^-5 exp(-0.74 (g / (U w))^4)` with `U` the wind speed at 19.5 m.
/// Its significant wave height is `0.21 U^2 / g` (a check on the spectral integrals).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PiersonMoskowitz {
    /// Wind speed at 19.5 m above the sea, m/s.
    pub wind_speed_mps: f64,
}

impl PiersonMoskowitz {
    /// `S(w)`, m^2 s.
    pub fn s_omega(&self, w: f64) -> f64 {
        if w <= 0.0 || self.wind_speed_mps <= 0.0 {
            return 0.0;
        }
        let q = GRAVITY / (self.wind_speed_mps * w);
        0.0081 * GRAVITY * GRAVITY * libm::pow(w, -5.0) * libm::exp(-0.74 * q * q * q * q)
    }
}

/// `integral of f(w) dw` over `(0, inf)` for a spectrum-like `f`, by Simpson's rule in
/// `ln w` over `[w_lo, w_hi]` (which must bracket essentially all of the energy).
pub fn integrate_log(f: impl Fn(f64) -> f64, w_lo: f64, w_hi: f64, n: usize) -> f64 {
    let n = n + n % 2;
    let (a, b) = (w_lo.ln(), w_hi.ln());
    let h = (b - a) / n as f64;
    let g = |u: f64| {
        let w = u.exp();
        f(w) * w
    };
    let mut sum = g(a) + g(b);
    for i in 1..n {
        sum += if i % 2 == 1 { 4.0 } else { 2.0 } * g(a + i as f64 * h);
    }
    sum * h / 3.0
}

/// The angular frequency (rad/s) at which `f` peaks, by a log-spaced scan refined with a
/// golden-section search. Returns None when `f` is zero everywhere in `[w_lo, w_hi]`.
pub fn peak_frequency(f: impl Fn(f64) -> f64, w_lo: f64, w_hi: f64) -> Option<f64> {
    let n = 2000;
    let (a, b) = (w_lo.ln(), w_hi.ln());
    let at = |i: usize| (a + (b - a) * i as f64 / n as f64).exp();
    let (mut best, mut best_v) = (0, 0.0);
    for i in 0..=n {
        let v = f(at(i));
        if v > best_v {
            best = i;
            best_v = v;
        }
    }
    if best_v <= 0.0 {
        return None;
    }
    let (mut lo, mut hi) = (at(best.saturating_sub(1)), at((best + 1).min(n)));
    let phi = 0.5 * (5f64.sqrt() - 1.0);
    for _ in 0..80 {
        let x1 = hi - phi * (hi - lo);
        let x2 = lo + phi * (hi - lo);
        if f(x1) > f(x2) {
            hi = x2;
        } else {
            lo = x1;
        }
    }
    Some(0.5 * (lo + hi))
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    fn jonswap(u: f64, fetch: f64, gamma: f64) -> Jonswap {
        Jonswap {
            label: String::new(),
            wind_speed_mps: u,
            wind_dir_rad: 0.3,
            fetch_m: fetch,
            gamma,
            amplitude: 1.0,
            lowpass_k: None,
            spreading: Spreading::Cos2s { s: 8.0, swell: 0.0 },
        }
    }

    #[test]
    fn pierson_moskowitz_hs_is_0_21_u2_over_g() {
        for &u in &[5.0, 10.0, 20.0, 40.0] {
            let pm = PiersonMoskowitz { wind_speed_mps: u };
            let m0 = integrate_log(|w| pm.s_omega(w), 1e-3, 1e3, 4000);
            let hs = 4.0 * m0.sqrt();
            let want = 0.21 * u * u / GRAVITY;
            assert!((hs / want - 1.0).abs() < 0.02, "U {u}: Hs {hs} vs {want}");
        }
    }

    #[test]
    fn published_jonswap_numbers() {
        // U = 10 m/s, F = 100 km: chi = 9810, alpha = 0.076 * 9810^-0.22.
        let j = jonswap(10.0, 1e5, 3.3);
        assert!((j.alpha() - 0.076 * 9810f64.powf(-0.22)).abs() < 1e-15);
        let wp = 22.0 * (GRAVITY * GRAVITY / (10.0 * 1e5)).cbrt();
        assert!((j.omega_peak() - wp).abs() < 1e-12);
        // At the peak, r = 1 and S = alpha g^2 wp^-5 e^-1.25 gamma.
        let at_peak = j.alpha() * GRAVITY * GRAVITY * wp.powi(-5) * (-1.25f64).exp() * 3.3;
        assert!((j.s_omega(wp) / at_peak - 1.0).abs() < 1e-12);
        // The spectrum's own peak is at omega_p.
        let found = peak_frequency(|w| j.s_omega(w), 0.01, 100.0).unwrap();
        assert!((found / wp - 1.0).abs() < 1e-6, "peak {found} vs {wp}");
    }

    #[test]
    fn fetch_is_capped_at_full_development() {
        let j = jonswap(10.0, 1e7, 3.3);
        let wp = j.omega_peak();
        assert!((wp * 10.0 / GRAVITY - 0.855).abs() < 1e-9, "fully developed peak {wp}");
        assert!(j.effective_fetch() < 1e7);
        // Below the cap nothing changes.
        let short = jonswap(10.0, 1e4, 3.3);
        assert_eq!(short.effective_fetch(), 1e4);
    }

    #[test]
    fn directional_spectrum_integrates_to_the_frequency_spectrum() {
        // integral of S(kx, ky) dkx dky = integral of S(w) dw (deep and shallow).
        for &depth in &[f64::INFINITY, 8.0] {
            let j = jonswap(12.0, 5e4, 3.3);
            let m0_w = integrate_log(|w| j.s_omega_at_k(dispersion::wavenumber(w, depth), depth), 0.05, 50.0, 4000);
            // Polar quadrature over k in log space and theta uniform.
            let nth = 720;
            let m0_k = integrate_log(
                |k| {
                    let mut s = 0.0;
                    for i in 0..nth {
                        let th = -PI + (i as f64 + 0.5) * 2.0 * PI / nth as f64;
                        s += j.s_k(k * th.cos(), k * th.sin(), depth);
                    }
                    s * 2.0 * PI / nth as f64 * k
                },
                dispersion::wavenumber(0.05, depth),
                dispersion::wavenumber(50.0, depth),
                4000,
            );
            assert!((m0_k / m0_w - 1.0).abs() < 1e-4, "depth {depth}: {m0_k} vs {m0_w}");
        }
    }

    #[test]
    fn flat_and_extreme_components_are_finite() {
        for j in [jonswap(0.0, 1e5, 3.3), jonswap(75.0, 1.0, 1.0), jonswap(75.0, 1e7, 20.0), jonswap(10.0, 1.0, 10.0)] {
            for &k in &[1e-4, 0.01, 0.3, 10.0, 1e3] {
                for &d in &[0.3, f64::INFINITY] {
                    let s = j.s_k(k, 0.5 * k, d);
                    assert!(s.is_finite() && s >= 0.0, "{j:?} k {k} d {d}: {s}");
                }
            }
        }
        assert_eq!(jonswap(0.0, 1e5, 3.3).s_k(0.1, 0.0, f64::INFINITY), 0.0);
    }

    /// A component that names only its wind and fetch takes JONSWAP's mean peak enhancement,
    /// 3.3, an amplitude of 1, no low-pass filter and the default spreading.
    #[test]
    fn a_component_given_only_its_wind_and_fetch_takes_the_defaults() {
        let j: Jonswap = serde_json::from_str(r#"{"wind_speed_mps": 10, "wind_dir_rad": 0.3, "fetch_m": 1e5}"#)
            .expect("a component with its three required fields");
        assert_eq!(j.gamma, 3.3);
        assert_eq!(j.amplitude, 1.0);
        assert_eq!(j.lowpass_k, None);
        assert_eq!(j.spreading, Spreading::default());
    }

    /// No wind, no fetch or no amplitude each alone makes a component flat, with no energy
    /// and no breaks; a component with all three is not flat.
    #[test]
    fn each_of_no_wind_no_fetch_or_no_amplitude_alone_is_flat() {
        let live = jonswap(10.0, 1e5, 3.3);
        assert!(!live.is_flat());
        assert!(live.s_k(0.05, 0.01, f64::INFINITY) > 0.0);
        for (what, j) in [
            ("no wind", jonswap(0.0, 1e5, 3.3)),
            ("no fetch", jonswap(10.0, 0.0, 3.3)),
            ("no amplitude", Jonswap { amplitude: 0.0, ..live.clone() }),
        ] {
            assert!(j.is_flat(), "{what}: {j:?}");
            assert_eq!(j.alpha(), 0.0, "{what}");
            assert_eq!(j.omega_peak(), f64::INFINITY, "{what}");
            assert_eq!(j.s_k(0.05, 0.01, f64::INFINITY), 0.0, "{what}");
            assert!(j.breaks(f64::INFINITY).is_empty(), "{what}");
        }
    }

    /// The breaks are the wavenumbers whose frequency (by the dispersion relation, the other
    /// way) is the peak's times each ratio: Donelan–Banner's fit boundaries and the peak, or
    /// the peak alone, in deep and shallow water; an extreme component whose peak overflows
    /// (a fetch of 1e-310 m) or underflows (a wind of 1e300 m/s) has none, since a break must
    /// be finite and positive.
    #[test]
    fn the_breaks_are_at_the_peak_and_the_spreadings_boundaries() {
        for depth in [f64::INFINITY, 8.0] {
            for (spreading, ratios) in [
                (Spreading::DonelanBanner, &[0.56, 0.95, 1.0, 1.6][..]),
                (Spreading::Hasselmann { swell: 0.0 }, &[1.0][..]),
                (Spreading::Cos2s { s: 8.0, swell: 0.0 }, &[1.0][..]),
            ] {
                let j = Jonswap { spreading, ..jonswap(12.0, 5e4, 3.3) };
                let wp = j.omega_peak();
                let breaks = j.breaks(depth);
                assert_eq!(breaks.len(), ratios.len(), "{spreading:?} at depth {depth}: {breaks:?}");
                for (k, r) in breaks.iter().zip(ratios) {
                    let w = dispersion::omega(*k, depth);
                    assert!((w / wp - r).abs() < 1e-9, "{spreading:?} at depth {depth}: w / wp = {} for {r}", w / wp);
                }
            }
        }
        for j in [jonswap(10.0, 1e-310, 3.3), jonswap(1e300, 1e300, 3.3)] {
            assert!(!j.is_flat());
            let wp = j.omega_peak();
            assert!(wp == f64::INFINITY || wp == 0.0, "{j:?}: the peak {wp} does not overflow or underflow");
            assert_eq!(j.breaks(f64::INFINITY), Vec::<f64>::new(), "{j:?}");
        }
    }

    /// Off the peak, `S(w)` is the published form with the peak's width `sigma` = 0.07 below
    /// `omega_p` and 0.09 above, written out here with `powf` (at the peak itself both give
    /// `r = 1`, so `published_jonswap_numbers` cannot tell them apart).
    #[test]
    fn the_peak_is_0_07_wide_below_and_0_09_above() {
        let j = jonswap(10.0, 1e5, 3.3);
        let (alpha, wp) = (j.alpha(), j.omega_peak());
        let form = |w: f64, sigma: f64| {
            let r = (-(w - wp).powi(2) / (2.0 * sigma * sigma * wp * wp)).exp();
            alpha * GRAVITY * GRAVITY * w.powf(-5.0) * (-1.25 * (wp / w).powf(4.0)).exp() * 3.3f64.powf(r)
        };
        for x in [0.8, 0.9, 0.97, 0.999, 1.001, 1.03, 1.1, 1.3] {
            let w = x * wp;
            let want = form(w, if x < 1.0 { 0.07 } else { 0.09 });
            let other = form(w, if x < 1.0 { 0.09 } else { 0.07 });
            let got = j.s_omega(w);
            assert!((got / want - 1.0).abs() < 1e-12, "w = {x} wp: {got} against {want}");
            assert!((other / want - 1.0).abs() > 1e-9, "w = {x} wp: the test cannot tell the widths apart");
        }
    }

    /// `a^2 TMA(k) L(k) S(w(k))`, each factor alone: an amplitude of 2 is four times the
    /// variance, the depth factor multiplies (a shallow 4 m), and the low-pass filter is
    /// `exp(-(k / k_lp)^2)` at wavenumbers below, at and above `k_lp`.
    #[test]
    fn the_wavenumber_spectrum_applies_amplitude_depth_and_low_pass_each() {
        let base = jonswap(10.0, 1e5, 3.3);
        let loud = Jonswap { amplitude: 2.0, ..base.clone() };
        let k_lp = 0.3;
        let filtered = Jonswap { lowpass_k: Some(k_lp), ..base.clone() };
        let depth = 4.0;
        for k in [0.15, 0.2, 0.3, 0.5, 0.75] {
            let w = dispersion::omega(k, depth);
            let plain = base.s_omega(w) * dispersion::tma_factor(k, depth);
            assert!(plain > 0.0 && dispersion::tma_factor(k, depth) < 0.999, "k {k}: not a shallow-water case");
            assert!((base.s_omega_at_k(k, depth) / plain - 1.0).abs() < 1e-12, "k {k}: the depth factor");
            assert!((loud.s_omega_at_k(k, depth) / plain - 4.0).abs() < 1e-12, "k {k}: the amplitude");
            let want = plain * (-(k / k_lp) * (k / k_lp)).exp();
            assert!((filtered.s_omega_at_k(k, depth) / want - 1.0).abs() < 1e-12, "k {k}: the low-pass");
        }
    }

    /// `S(w)` is zero at zero and negative frequencies (its form divides by `w^5`).
    #[test]
    fn no_energy_at_zero_or_negative_frequency() {
        let j = jonswap(10.0, 1e5, 3.3);
        for w in [0.0, -1e-9, -0.5, -100.0, f64::NEG_INFINITY] {
            assert_eq!(j.s_omega(w), 0.0, "S({w})");
        }
        assert!(j.s_omega(j.omega_peak()) > 0.0);
        // Nor at k = 0 (the mean level), in deep and shallow water.
        assert_eq!(j.s_k(0.0, 0.0, f64::INFINITY), 0.0);
        assert_eq!(j.s_k(0.0, 0.0, 4.0), 0.0);
        // Pierson–Moskowitz likewise, and with no wind at all.
        let pm = PiersonMoskowitz { wind_speed_mps: 10.0 };
        for w in [0.0, -0.5, f64::NEG_INFINITY] {
            assert_eq!(pm.s_omega(w), 0.0, "PM S({w})");
        }
        assert!(pm.s_omega(0.855 * GRAVITY / 10.0) > 0.0);
        for u in [0.0, -3.0] {
            assert_eq!(PiersonMoskowitz { wind_speed_mps: u }.s_omega(0.8), 0.0, "PM at a wind of {u}");
        }
    }

    /// Simpson's rule in `ln w` is exact for an integrand that is a cubic in `u = ln w`
    /// (`f(w) w = u^3 - 2 u + 1`), for any count of intervals, an odd one rounded up to the
    /// next even (so 1 interval takes 3 points and 5 take 7).
    #[test]
    fn the_log_integral_is_simpsons_rule_in_ln_w() {
        use std::cell::Cell;
        let (w_lo, w_hi) = (0.05, 20.0);
        let (a, b) = (f64::ln(w_lo), f64::ln(w_hi));
        let exact = |u: f64| u.powi(4) / 4.0 - u * u + u;
        let want = exact(b) - exact(a);
        for (n, points) in [(1, 3), (2, 3), (5, 7), (6, 7), (40, 41)] {
            let calls = Cell::new(0);
            let got = integrate_log(
                |w: f64| {
                    calls.set(calls.get() + 1);
                    let u = w.ln();
                    (u * u * u - 2.0 * u + 1.0) / w
                },
                w_lo,
                w_hi,
                n,
            );
            assert!((got - want).abs() < 1e-12 * want.abs().max(1.0), "n {n}: {got} against {want}");
            assert_eq!(calls.get(), points, "n {n}: the points evaluated");
        }
    }

    /// The peak of a smooth bump is found to 1e-9 wherever it lies between two samples of the
    /// scan (a third and two thirds of a step past one, on either side of the best sample),
    /// and a function that is zero everywhere has none.
    #[test]
    fn the_peak_is_found_between_the_scans_samples() {
        let (w_lo, w_hi) = (0.01, 100.0);
        let step = (f64::ln(w_hi) - f64::ln(w_lo)) / 2000.0;
        for i in [3, 700, 1000, 1996] {
            for frac in [0.33, 0.67] {
                let w0 = (f64::ln(w_lo) + (i as f64 + frac) * step).exp();
                let bump = |w: f64| (-(w.ln() - w0.ln()).powi(2) / (2.0 * 0.05 * 0.05)).exp();
                let found = peak_frequency(bump, w_lo, w_hi).expect("a peak");
                assert!((found / w0 - 1.0).abs() < 1e-9, "sample {i} + {frac}: {found} against {w0}");
            }
        }
        assert_eq!(peak_frequency(|_| 0.0, w_lo, w_hi), None);
    }

    #[test]
    fn wrap_angle_range() {
        // Just below -pi, `a + pi` is a tiny negative number whose `rem_euclid(TAU)` rounds to
        // TAU itself, which the last step brings back to -pi.
        let below = f64::from_bits((-PI).to_bits() + 1);
        assert!((below + PI).rem_euclid(2.0 * PI) - PI >= PI, "the rounding case is not reached");
        assert_eq!(wrap_angle(below), -PI);
        for &a in &[-10.0, -PI, below, 0.0, PI, 3.0 * PI, 1e6, -1e6] {
            let w = wrap_angle(a);
            assert!((-PI..PI).contains(&w), "{a} -> {w}");
            assert!(((a - w) / (2.0 * PI)).fract().abs() < 1e-9 || ((a - w) / (2.0 * PI)).fract().abs() > 1.0 - 1e-9);
        }
    }
}

//! Directional spreading functions `D(theta)`, each normalised so that
//! `integral over [-pi, pi) of D(theta) d theta = 1` (tested by quadrature).
//!
//! `theta` is the angle between a wave's direction of travel and the wind's direction (the
//! direction the wind blows towards), in radians.
//!
//! - [`Spreading::Cos2s`]: `D = N(s) |cos(theta / 2)|^(2 s)` with the exact normalisation
//!   `N(s) = Gamma(s + 1) / (2 sqrt(pi) Gamma(s + 1/2))` (Longuet-Higgins et al. 1963).
//! - [`Spreading::Hasselmann`]: the same shape with `s` a function of frequency
//!   (Hasselmann, Dunckel and Ewing 1980): `s = 6.97 (w/wp)^4.06` below the peak and
//!   `s = 9.77 (w/wp)^mu`, `mu = -2.33 - 1.45 (U10/cp - 1.17)`, at and above it
//!   (`cp = g / wp`, the deep-water phase speed at the peak).
//! - [`Spreading::DonelanBanner`]: `D = beta / (2 tanh(beta pi)) sech^2(beta theta)`
//!   (Donelan, Hamilton and Hui 1985, with Banner's 1990 high-frequency extension).
//!
//! The cos-2s family takes a `swell` sharpening parameter in `[0, 1]`: it adds
//! `16 tanh(wp / w) swell^2` to `s`, narrowing the long waves most, the way a distant storm's
//! swell arrives nearly unidirectional. The normalisation above stays exact for any `s`.

use serde::{Deserialize, Serialize};

/// A directional spreading model.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "model", rename_all = "kebab-case", deny_unknown_fields)]
pub enum Spreading {
    /// `|cos(theta/2)|^(2s)` with a constant exponent `s`.
    Cos2s {
        /// The exponent (0 = isotropic; about 10 for a wind sea, 50+ for swell).
        s: f64,
        /// Swell sharpening in `[0, 1]`.
        #[serde(default)]
        swell: f64,
    },
    /// Cos-2s with Hasselmann's frequency-dependent exponent.
    Hasselmann {
        /// Swell sharpening in `[0, 1]`.
        #[serde(default)]
        swell: f64,
    },
    /// Donelan–Banner sech-squared spreading.
    DonelanBanner,
}

impl Default for Spreading {
    fn default() -> Self {
        Spreading::Hasselmann { swell: 0.0 }
    }
}

/// `ln(Gamma(s+1) / Gamma(s+1/2))`, stable for large `s`.
fn ln_gamma_ratio(s: f64) -> f64 {
    libm::lgamma(s + 1.0) - libm::lgamma(s + 0.5)
}

/// The normalised cos-2s density.
pub fn cos2s(theta: f64, s: f64) -> f64 {
    let norm = libm::exp(ln_gamma_ratio(s)) / (2.0 * std::f64::consts::PI.sqrt());
    let c = libm::cos(0.5 * theta).abs();
    if c == 0.0 {
        return if s == 0.0 { norm } else { 0.0 };
    }
    norm * libm::exp(2.0 * s * libm::log(c))
}

impl Spreading {
    /// The model's name as written in scene files.
    pub fn name(&self) -> &'static str {
        match self {
            Spreading::Cos2s { .. } => "cos2s",
            Spreading::Hasselmann { .. } => "hasselmann",
            Spreading::DonelanBanner => "donelan-banner",
        }
    }

    /// The swell sharpening parameter (0 for models without one).
    pub fn swell(&self) -> f64 {
        match *self {
            Spreading::Cos2s { swell, .. } | Spreading::Hasselmann { swell } => swell,
            Spreading::DonelanBanner => 0.0,
        }
    }

    /// The cos-2s exponent at frequency `w` (None for Donelan–Banner).
    pub fn exponent(&self, w: f64, wp: f64, wind_speed: f64) -> Option<f64> {
        let ratio = w / wp;
        let sharpen = |swell: f64| 16.0 * libm::tanh(1.0 / ratio) * swell * swell;
        match *self {
            Spreading::Cos2s { s, swell } => Some(s + sharpen(swell)),
            Spreading::Hasselmann { swell } => {
                let s = if ratio < 1.0 {
                    6.97 * libm::pow(ratio, 4.06)
                } else {
                    let cp = crate::sea::dispersion::GRAVITY / wp;
                    let mu = -2.33 - 1.45 * (wind_speed / cp - 1.17);
                    9.77 * libm::pow(ratio, mu)
                };
                Some(s + sharpen(swell))
            }
            Spreading::DonelanBanner => None,
        }
    }

    /// `D(theta)` at frequency `w` for a spectrum peaking at `wp` under wind `wind_speed`.
    pub fn density(&self, theta: f64, w: f64, wp: f64, wind_speed: f64) -> f64 {
        match self.exponent(w, wp, wind_speed) {
            Some(s) => cos2s(theta, s),
            None => {
                let beta = donelan_banner_beta(w / wp);
                let sech = 1.0 / libm::cosh(beta * theta);
                beta / (2.0 * libm::tanh(beta * std::f64::consts::PI)) * sech * sech
            }
        }
    }

    /// Checks the parameters; `Err` names the offending parameter and value.
    pub fn validate(&self) -> Result<(), (&'static str, f64)> {
        let check_swell = |swell: f64| {
            if swell.is_finite() && (0.0..=1.0).contains(&swell) {
                Ok(())
            } else {
                Err(("swell", swell))
            }
        };
        match *self {
            Spreading::Cos2s { s, swell } => {
                if !(s.is_finite() && (0.0..=1e4).contains(&s)) {
                    return Err(("s", s));
                }
                check_swell(swell)
            }
            Spreading::Hasselmann { swell } => check_swell(swell),
            Spreading::DonelanBanner => Ok(()),
        }
    }
}

/// Donelan–Banner's `beta` as a function of `w / wp`.
fn donelan_banner_beta(r: f64) -> f64 {
    if r < 0.95 {
        // Donelan et al. fitted 0.56 < r < 0.95; below, hold the fit's value at 0.56.
        2.61 * libm::pow(r.max(0.56), 1.3)
    } else if r < 1.6 {
        2.28 * libm::pow(r, -0.65)
    } else {
        let e = -0.4 + 0.8393 * libm::exp(-0.567 * libm::log(r * r));
        libm::pow(10.0, e)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    /// `integral over [-pi, pi]` of an even `f`, as `2 integral_0^1 f(pi (1 - v^3)) 3 pi v^2 dv`
    /// by Simpson's rule: the substitution smooths the `|cos(theta/2)|^(2s)` endpoint
    /// singularity of small exponents.
    fn integrate(f: impl Fn(f64) -> f64) -> f64 {
        let n = 20_000;
        let h = 1.0 / n as f64;
        let g = |v: f64| f(PI * (1.0 - v * v * v)) * 3.0 * PI * v * v;
        let mut sum = g(0.0) + g(1.0);
        for i in 1..n {
            sum += if i % 2 == 1 { 4.0 } else { 2.0 } * g(i as f64 * h);
        }
        2.0 * sum * h / 3.0
    }

    #[test]
    fn every_model_integrates_to_one() {
        let models = [
            Spreading::Cos2s { s: 0.0, swell: 0.0 },
            Spreading::Cos2s { s: 1.0, swell: 0.0 },
            Spreading::Cos2s { s: 10.0, swell: 0.5 },
            Spreading::Cos2s { s: 300.0, swell: 1.0 },
            Spreading::Hasselmann { swell: 0.0 },
            Spreading::Hasselmann { swell: 1.0 },
            Spreading::DonelanBanner,
        ];
        for m in models {
            for &r in &[0.3, 0.8, 1.0, 1.3, 2.5, 8.0] {
                let total = integrate(|th| m.density(th, r, 1.0, 10.0));
                assert!((total - 1.0).abs() < 1e-6, "{m:?} at w/wp = {r}: integral {total}");
            }
        }
    }

    #[test]
    fn cos2s_normalisation_matches_the_gamma_formula() {
        // s = 1: N = Gamma(2) / (2 sqrt(pi) Gamma(1.5)) = 1 / (2 sqrt(pi) * sqrt(pi)/2) = 1/pi.
        assert!((cos2s(0.0, 1.0) - 1.0 / PI).abs() < 1e-14);
        // s = 0 is isotropic.
        assert!((cos2s(2.0, 0.0) - 1.0 / (2.0 * PI)).abs() < 1e-14);
    }

    #[test]
    fn swell_sharpens() {
        let plain = Spreading::Cos2s { s: 5.0, swell: 0.0 };
        let sharp = Spreading::Cos2s { s: 5.0, swell: 1.0 };
        assert!(sharp.density(0.0, 1.0, 1.0, 10.0) > plain.density(0.0, 1.0, 1.0, 10.0));
        assert!(sharp.validate().is_ok());
        assert_eq!(Spreading::Cos2s { s: 5.0, swell: 2.0 }.validate(), Err(("swell", 2.0)));
    }

    fn close(got: f64, want: f64) -> bool {
        (got - want).abs() <= 1e-6 * want.abs()
    }

    /// The exponents are the published ones: Hasselmann et al. (1980) below the peak,
    /// `6.97 (w/wp)^4.06`, and at and above it `9.77 (w/wp)^mu` with
    /// `mu = -2.33 - 1.45 (U10/cp - 1.17)`; the swell term `16 tanh(wp/w) swell^2`. The
    /// values were worked from the formulas apart from this code (Python, doubles), for
    /// wp = 1 rad/s and U10 = 10 m/s (cp = 9.81 m/s, so mu = -2.11158).
    #[test]
    fn the_exponents_are_the_published_ones() {
        let h = Spreading::Hasselmann { swell: 0.0 };
        let s = |m: Spreading, r: f64| m.exponent(r, 1.0, 10.0).unwrap();
        assert!(close(s(h, 0.5), 0.417_879_4), "{}", s(h, 0.5));
        assert!(close(s(h, 2.0), 2.260_708_5), "{}", s(h, 2.0));
        assert_eq!(s(h, 1.0), 9.77, "the peak takes the upper branch");
        // A stronger wind (U10 / cp = 2) spreads the short waves wider: mu = -2.33 - 1.45 x 0.83.
        assert!(close(h.exponent(2.0, 1.0, 19.62).unwrap(), 9.77 * 2f64.powf(-2.33 - 1.45 * 0.83)));
        assert!(close(s(Spreading::Cos2s { s: 5.0, swell: 0.5 }, 2.0), 6.848_468_6));
        assert!(close(s(Spreading::Hasselmann { swell: 1.0 }, 0.5), 0.417_879_4 + 16.0 * 2f64.tanh()));
        // A peak at 0.5 rad/s: the ratios are w / wp, and cp = g / wp = 19.62 m/s, so mu =
        // -1.37254 (worked as above).
        assert!(close(h.exponent(1.0, 0.5, 10.0).unwrap(), 3.773_273_7), "{:?}", h.exponent(1.0, 0.5, 10.0));
        assert!(close(h.exponent(0.25, 0.5, 10.0).unwrap(), 0.417_879_4));
        assert_eq!(Spreading::DonelanBanner.exponent(1.0, 1.0, 10.0), None);
    }

    /// Donelan, Hamilton and Hui's `beta` in its three ranges (the fit held at its lowest
    /// ratio, 0.56, below it), worked as above; at `theta = 0` the density is
    /// `beta / (2 tanh(beta pi))`.
    #[test]
    fn donelan_banner_is_the_published_fit() {
        for (r, want) in [
            (0.3, 1.228_244_8),
            (0.56, 1.228_244_8),
            (0.8, 1.952_798_8),
            (0.95, 2.357_298_1),
            (1.2, 2.025_195_9),
            (1.6, 1.237_497_0),
            (3.0, 0.694_175_3),
        ] {
            assert!(close(donelan_banner_beta(r), want), "beta({r}) = {}", donelan_banner_beta(r));
            let d = Spreading::DonelanBanner.density(0.0, r, 1.0, 10.0);
            assert!(close(d, want / (2.0 * (want * PI).tanh())), "D(0) at {r}: {d}");
        }
        // The ratio is w / wp: a peak at 2 rad/s and a wave at 2.4 are the ratio 1.2.
        let at = |w, wp| Spreading::DonelanBanner.density(0.3, w, wp, 10.0);
        assert!(close(at(2.4, 2.0), at(1.2, 1.0)), "{} {}", at(2.4, 2.0), at(1.2, 1.0));
        // Half the peak's density at the angle where sech^2 is a half.
        let b = donelan_banner_beta(1.2);
        let d = |th| Spreading::DonelanBanner.density(th, 1.2, 1.0, 10.0);
        assert!(close(d(2f64.sqrt().acosh() / b), 0.5 * d(0.0)));
    }

    /// At `theta = pi` the cos-2s shape is 0 (to 1e-90: `cos(pi / 2)` is 6e-17 in doubles)
    /// unless it is isotropic; its names and swell are what scene files say.
    #[test]
    fn cos2s_at_the_back_and_the_names() {
        assert!(cos2s(PI, 3.0) < 1e-90, "{}", cos2s(PI, 3.0));
        assert_eq!(cos2s(PI, 0.0), 1.0 / (2.0 * PI));
        assert!(close(cos2s(PI / 2.0, 1.0), 0.5 / PI), "cos^2(pi/4) / pi");
        let models = [
            (Spreading::Cos2s { s: 1.0, swell: 0.25 }, "cos2s", 0.25),
            (Spreading::Hasselmann { swell: 0.5 }, "hasselmann", 0.5),
            (Spreading::DonelanBanner, "donelan-banner", 0.0),
        ];
        for (m, name, swell) in models {
            assert_eq!((m.name(), m.swell()), (name, swell));
        }
    }

    /// The exponent from 0 to 1e4 and the swell from 0 to 1, named when refused.
    #[test]
    fn the_parameters_are_checked_at_their_ends() {
        let c = |s, swell| Spreading::Cos2s { s, swell }.validate();
        assert_eq!((c(0.0, 0.0), c(1e4, 1.0)), (Ok(()), Ok(())));
        assert_eq!(c(-1e-9, 0.0), Err(("s", -1e-9)));
        assert_eq!(c(1e4 + 1e-9, 0.0), Err(("s", 1e4 + 1e-9)));
        assert!(matches!(c(f64::NAN, 0.0), Err(("s", _))));
        assert_eq!(c(1.0, -1e-9), Err(("swell", -1e-9)));
        assert_eq!(c(1.0, f64::INFINITY), Err(("swell", f64::INFINITY)));
        let h = |swell| Spreading::Hasselmann { swell }.validate();
        assert_eq!((h(0.0), h(1.0), h(1.0 + 1e-9)), (Ok(()), Ok(()), Err(("swell", 1.0 + 1e-9))));
        assert!(matches!(h(f64::NAN), Err(("swell", _))));
        assert_eq!(Spreading::DonelanBanner.validate(), Ok(()));
    }
}

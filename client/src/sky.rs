//! The analytic sky: Preetham, Shirley and Smits (1999), "A practical analytic model for
//! daylight" (SIGGRAPH 99), evaluated on the GPU from the constants computed here, and the
//! sun's irradiance after its air mass.
//!
//! - Sky radiance: Perez et al.'s distribution `F(theta, gamma) = (1 + A e^{B / cos theta})
//!   (1 + C e^{D gamma} + E cos^2 gamma)` for the luminance `Y` and the chromaticities `x`, `y`,
//!   scaled so the zenith takes the paper's zenith values (its appendix A.2: coefficients
//!   linear in the turbidity `T`; zenith luminance `Yz = (4.0453 T - 4.9710) tan chi -
//!   0.2155 T + 2.4192` kcd/m^2 with `chi = (4/9 - T/120)(pi - 2 theta_s)`; zenith chromaticity
//!   cubic in the sun's zenith angle).
//! - The sun: an extraterrestrial illuminance of 127 klux through the air mass of Kasten and
//!   Young (1989), `m = 1 / (cos z + 0.50572 (96.07995 - z)^-1.6364)`, with Rayleigh optical
//!   depth `0.008735 lambda^-4.08` and Angstrom's aerosol depth `beta lambda^-1.3`,
//!   `beta = 0.04608 T - 0.04586` (the paper's appendix A.3), at 680, 550 and 440 nm for R, G,
//!   B: white at noon, yellow, then red toward the horizon.
//! - The air near the sea, for the aerial perspective: Rayleigh extinction at sea level
//!   (5.8, 13.5, 33.1) 1e-6 /m plus aerosols `2e-5 (T - 1)` /m (a visibility of about 50 km at
//!   `T = 2.5`).
//!
//! - Cloud: a gale's sky is overcast. A cloud cover `c` (from the wind) blends the clear sky
//!   toward the CIE standard overcast sky (Moon and Spencer 1942, CIE 1955), grey with
//!   luminance `Lz (1 + 2 cos theta) / 3`, and dims the direct sun by `1 - c`. The overcast
//!   deck lets through [`OVERCAST_TRANSMITTANCE`] of the clear sky's global horizontal
//!   illuminance (sun and sky, integrated here), and the distribution's horizontal
//!   illuminance is `7 pi / 9 Lz`, which fixes `Lz`.
//!
//! The model is fitted for the sun above the horizon; below 0.5 degrees its elevation is held
//! there and the sky fades over civil twilight (to -6 degrees) to a night floor, so dawn and
//! dusk stay continuous. Units: kcd/m^2 (luminance) and klux (illuminance) times
//! [`SKY_UNITS`], the renderer's scale.

/// Renderer units per kcd/m^2 of luminance (and per klux of illuminance): a clear noon zenith
/// (about 8 kcd/m^2) is about 0.4, the noon sun about 5.
pub const SKY_UNITS: f64 = 0.05;

/// Cosine of the sun disk's angular radius (0.267 degrees, drawn at 1.5 times).
const SUN_DISK_COS: f64 = 0.999_976;

/// Fraction of the clear sky's global horizontal illuminance that a full overcast lets
/// through as diffuse light: a thick deck of low cloud (this project's choice; measured cloud
/// modification factors of overcast skies lie between about 0.2 and 0.4).
pub const OVERCAST_TRANSMITTANCE: f64 = 0.3;

/// The sky uniform (`Sky` in `shaders/common/frame.wgsl`).
#[repr(C)]
#[derive(Debug, Clone, Copy, bytemuck::Pod, bytemuck::Zeroable)]
pub struct SkyUniform {
    /// Perez A..E: (for Y, x, y, unused).
    pub perez: [[f32; 4]; 5],
    /// Zenith Y (renderer units), x, y; F(0, theta_s) of Y.
    pub zenith: [f32; 4],
    /// F(0, theta_s) of x and y; the twilight fade; the cloud cover (0 clear, 1 overcast).
    pub norm: [f32; 4],
    /// Sun irradiance (rgb, renderer units); cos of the disk's radius.
    pub sun: [f32; 4],
    /// Extinction of the air at sea level (rgb, 1/m); the overcast sky's zenith luminance
    /// (renderer units).
    pub extinction: [f32; 4],
}

/// The Perez coefficients A..E of Y, x and y at turbidity `t`.
fn perez(t: f64) -> [[f64; 3]; 5] {
    [
        [0.1787 * t - 1.4630, -0.0193 * t - 0.2592, -0.0167 * t - 0.2608],
        [-0.3554 * t + 0.4275, -0.0665 * t + 0.0008, -0.0950 * t + 0.0092],
        [-0.0227 * t + 5.3251, -0.0004 * t + 0.2125, -0.0079 * t + 0.2102],
        [0.1206 * t - 2.5771, -0.0641 * t - 0.8989, -0.0441 * t - 1.6537],
        [-0.0670 * t + 0.3703, -0.0033 * t + 0.0452, -0.0109 * t + 0.0529],
    ]
}

/// Perez's F(theta, gamma) for coefficients `c` (one channel).
pub fn perez_f(c: [f64; 5], cos_theta: f64, gamma: f64) -> f64 {
    (1.0 + c[0] * (c[1] / cos_theta.max(0.01)).exp()) * (1.0 + c[2] * (c[3] * gamma).exp() + c[4] * gamma.cos().powi(2))
}

/// Zenith luminance (kcd/m^2) and chromaticity at turbidity `t`, sun zenith angle `theta_s`.
pub fn zenith(t: f64, theta_s: f64) -> [f64; 3] {
    let chi = (4.0 / 9.0 - t / 120.0) * (std::f64::consts::PI - 2.0 * theta_s);
    let y = (4.0453 * t - 4.9710) * chi.tan() - 0.2155 * t + 2.4192;
    let th = [theta_s.powi(3), theta_s.powi(2), theta_s, 1.0];
    let row = |m: [[f64; 4]; 3]| {
        let tt = [t * t, t, 1.0];
        (0..3).map(|i| tt[i] * (0..4).map(|j| m[i][j] * th[j]).sum::<f64>()).sum::<f64>()
    };
    let x = row([
        [0.00166, -0.00375, 0.00209, 0.0],
        [-0.02903, 0.06377, -0.03202, 0.00394],
        [0.11693, -0.21196, 0.06052, 0.25886],
    ]);
    let yc = row([
        [0.00275, -0.00610, 0.00317, 0.0],
        [-0.04214, 0.08970, -0.04153, 0.00516],
        [0.15346, -0.26756, 0.06670, 0.26688],
    ]);
    [y, x, yc]
}

/// Transmittance of the atmosphere toward a sun `elevation` rad above the horizon, at
/// turbidity `t`, for R, G, B (680, 550, 440 nm).
pub fn sun_transmittance(t: f64, elevation: f64) -> [f64; 3] {
    let z = 90.0 - elevation.to_degrees().clamp(-2.0, 90.0);
    let m = 1.0 / (z.to_radians().cos().max(0.0) + 0.50572 * (96.07995 - z).powf(-1.6364));
    let beta = (0.04608 * t - 0.04586).max(0.0);
    [0.680f64, 0.550, 0.440].map(|l| (-m * (0.008735 * l.powf(-4.08) + beta * l.powf(-1.3))).exp())
}

/// Turbidity of the air over a sea of wind speed `wind_mps`: 2.5 (clear) in light air, rising
/// with the spray and haze of a gale to 7 at 25 m/s and above.
pub fn turbidity_for_wind(wind_mps: f64) -> f64 {
    if !wind_mps.is_finite() {
        return 2.5;
    }
    2.5 + 4.5 * ((wind_mps - 10.0) / 15.0).clamp(0.0, 1.0)
}

/// Cloud cover over a sea of wind speed `wind_mps`: clear up to 15 m/s, then rising smoothly
/// to 0.85 at 25 m/s and above (a gale's overcast, broken where the sun shows through).
pub fn cloud_cover_for_wind(wind_mps: f64) -> f64 {
    if !wind_mps.is_finite() {
        return 0.0;
    }
    let s = ((wind_mps - 15.0) / 10.0).clamp(0.0, 1.0);
    0.85 * s * s * (3.0 - 2.0 * s)
}

/// Global horizontal illuminance (klux) of the clear sky of Perez coefficients `p` (luminance
/// channel) and zenith luminance `yz` (kcd/m^2) for a sun at zenith angle `theta_s`, plus the
/// direct sun's `sun_klux` on its disk's normal: the sky's part by the midpoint rule over the
/// hemisphere (16 x 32 cells: within 0.11% of 64 x 128 for a gale's sky, at 38 us rather than
/// 555 us in a release build; the renderer builds the uniform again only when the sun or the
/// weather changes, which the panel's sun controls do every frame while they are held).
fn clear_horizontal_illuminance(p: [f64; 5], yz: f64, theta_s: f64, sun_klux: f64) -> f64 {
    let (nt, np) = (16, 32);
    let (dt, dp) = (std::f64::consts::FRAC_PI_2 / nt as f64, std::f64::consts::TAU / np as f64);
    let norm = perez_f(p, 1.0, theta_s);
    let sun = [theta_s.sin(), 0.0, theta_s.cos()];
    let mut sky = 0.0;
    for i in 0..nt {
        let theta = (i as f64 + 0.5) * dt;
        let (st, ct) = theta.sin_cos();
        for j in 0..np {
            let phi = (j as f64 + 0.5) * dp;
            let cos_gamma = (st * phi.cos() * sun[0] + ct * sun[2]).clamp(-1.0, 1.0);
            sky += yz * perez_f(p, ct, cos_gamma.acos()) / norm * ct * st * dt * dp;
        }
    }
    sky + sun_klux * theta_s.cos().max(0.0)
}

/// The sky uniform for a sun `elevation` rad above the horizon at turbidity `t` (clamped to
/// the model's range, 1.7 to 10) under a cloud cover `cloud` (0 clear to 1 overcast).
pub fn sky_uniform(elevation: f64, t: f64, cloud: f64) -> SkyUniform {
    let cloud = if cloud.is_finite() { cloud.clamp(0.0, 1.0) } else { 0.0 };
    let t = if t.is_finite() { t.clamp(1.7, 10.0) } else { 2.5 };
    let elevation = if elevation.is_finite() { elevation } else { 0.5 };
    let held = elevation.max(0.5f64.to_radians());
    let theta_s = std::f64::consts::FRAC_PI_2 - held;
    let p = perez(t);
    let z = zenith(t, theta_s);
    let channel = |i: usize| [p[0][i], p[1][i], p[2][i], p[3][i], p[4][i]];
    let norm = |i: usize| perez_f(channel(i), 1.0, theta_s);
    let deg = elevation.to_degrees();
    // Civil twilight: from 1 degree above the horizon to 6 below, to a night floor.
    let s = ((deg + 6.0) / 7.0).clamp(0.0, 1.0);
    let fade = 0.01 + 0.99 * s * s * (3.0 - 2.0 * s);
    let tr = sun_transmittance(t, elevation);
    let up = if deg > -0.27 { ((deg + 0.27) / 0.54).clamp(0.0, 1.0) } else { 0.0 };
    let sun = tr.map(|x| (127.0 * x * up * (1.0 - cloud) * SKY_UNITS) as f32);
    // The overcast's zenith luminance: a fraction of the clear sky's light (the green channel's
    // sun for the luminance), spread as the CIE overcast distribution, whose horizontal
    // illuminance is 7 pi / 9 of its zenith luminance; dimmed over twilight like the clear sky.
    // A clear sky (most scenes) does not need it.
    let overcast_zenith = if cloud > 0.0 {
        let clear = clear_horizontal_illuminance(channel(0), z[0].max(0.0), theta_s, 127.0 * tr[1] * up);
        OVERCAST_TRANSMITTANCE * clear * 9.0 / (7.0 * std::f64::consts::PI)
    } else {
        0.0
    };
    let rayleigh = [5.8e-6, 13.5e-6, 33.1e-6];
    let aerosol = 2e-5 * (t - 1.0);
    let mut perez4 = [[0.0f32; 4]; 5];
    for (k, row) in perez4.iter_mut().enumerate() {
        *row = [p[k][0] as f32, p[k][1] as f32, p[k][2] as f32, 0.0];
    }
    SkyUniform {
        perez: perez4,
        zenith: [(z[0].max(0.0) * SKY_UNITS) as f32, z[1] as f32, z[2] as f32, norm(0) as f32],
        norm: [norm(1) as f32, norm(2) as f32, fade as f32, cloud as f32],
        sun: [sun[0], sun[1], sun[2], SUN_DISK_COS as f32],
        extinction: [
            (rayleigh[0] + aerosol) as f32,
            (rayleigh[1] + aerosol) as f32,
            (rayleigh[2] + aerosol) as f32,
            (overcast_zenith * SKY_UNITS) as f32,
        ],
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The paper's zenith values at T = 2.5 against numbers worked by hand from its formulas
    /// (sun 30 degrees up: chi = 0.4436, Yz = 4.324 kcd/m^2; chromaticity a clear blue, 0.2 to
    /// 0.32), and the sun reddens toward the horizon: blue falls faster than red.
    #[test]
    fn zenith_and_sun_follow_the_papers_formulas() {
        let theta = 60f64.to_radians();
        let [y, x, yc] = zenith(2.5, theta);
        let chi = (4.0 / 9.0 - 2.5 / 120.0) * (std::f64::consts::PI - 2.0 * theta);
        let want = (4.0453 * 2.5 - 4.9710) * chi.tan() - 0.2155 * 2.5 + 2.4192;
        assert!((y - want).abs() < 1e-12 && (y - 4.324).abs() < 0.01, "Yz {y}");
        assert!((0.2..0.35).contains(&x) && (0.2..0.35).contains(&yc), "xz {x} yz {yc}");
        let noon = sun_transmittance(2.5, 80f64.to_radians());
        let dusk = sun_transmittance(2.5, 3f64.to_radians());
        assert!(noon.iter().all(|t| (0.6..0.95).contains(t)), "{noon:?}");
        assert!(dusk[2] / dusk[0] < 0.5 * noon[2] / noon[0], "dusk {dusk:?} noon {noon:?}");
        // Below the horizon: no sun, a faint sky; NaN input does not leak.
        let night = sky_uniform(-10f64.to_radians(), 2.5, 0.0);
        assert_eq!(night.sun[..3], [0.0; 3]);
        assert!(night.norm[2] < 0.02);
        let bad = sky_uniform(f64::NAN, f64::NAN, f64::NAN);
        assert!(bytemuck::cast_slice::<_, f32>(&[bad]).iter().all(|v| v.is_finite()));
    }

    /// The overcast lets through its share of the clear sky's light, as grey sky and no sun:
    /// both skies integrated over the hemisphere here from the uniform, as the shader reads it
    /// (a Fibonacci lattice of 20,000 directions, not the module's quadrature), at three sun
    /// elevations; and the cover follows the wind.
    #[test]
    fn the_overcast_lets_through_its_share_of_the_clear_sky() {
        let n = 20_000;
        let golden = std::f64::consts::PI * (3.0 - 5f64.sqrt());
        for deg in [10.0f64, 30.0, 60.0] {
            let e = deg.to_radians();
            let (clear, overcast) = (sky_uniform(e, 2.5, 0.0), sky_uniform(e, 2.5, 1.0));
            let sun = [e.cos(), 0.0, e.sin()];
            let perez = |k: usize| std::array::from_fn(|i| f64::from(clear.perez[i][k]));
            let (yz, norm) = (f64::from(clear.zenith[0]), f64::from(clear.zenith[3]));
            let (mut e_clear, mut e_overcast) = (0.0, 0.0);
            for i in 0..n {
                // Equal-area cells of the upper hemisphere: cos theta uniform in (0, 1].
                let ct = 1.0 - (i as f64 + 0.5) / n as f64;
                let st = (1.0 - ct * ct).sqrt();
                let phi = golden * i as f64;
                let cos_gamma = (st * phi.cos() * sun[0] + st * phi.sin() * sun[1] + ct * sun[2]).clamp(-1.0, 1.0);
                let d_omega = std::f64::consts::TAU / n as f64;
                e_clear += yz * perez_f(perez(0), ct, cos_gamma.acos()) / norm * ct * d_omega;
                e_overcast += f64::from(overcast.extinction[3]) * (1.0 + 2.0 * ct) / 3.0 * ct * d_omega;
            }
            e_clear += f64::from(clear.sun[1]) * e.sin();
            let share = e_overcast / e_clear;
            assert!(
                (share - OVERCAST_TRANSMITTANCE).abs() < 0.005,
                "{deg} degrees: overcast {e_overcast} of clear {e_clear}: {share}"
            );
            assert_eq!(overcast.sun[..3], [0.0; 3], "no direct sun under a full overcast");
            assert_eq!((clear.norm[3], overcast.norm[3]), (0.0, 1.0));
            let half = sky_uniform(e, 2.5, 0.5);
            for c in 0..3 {
                assert!((half.sun[c] - 0.5 * clear.sun[c]).abs() <= 1e-6 * clear.sun[c], "half cover halves the sun");
            }
        }
        assert_eq!(cloud_cover_for_wind(10.0), 0.0);
        assert_eq!(cloud_cover_for_wind(15.0), 0.0);
        assert!((cloud_cover_for_wind(20.0) - 0.425).abs() < 1e-12);
        assert_eq!(cloud_cover_for_wind(25.0), 0.85);
        assert_eq!(cloud_cover_for_wind(40.0), 0.85);
        assert_eq!(cloud_cover_for_wind(f64::NAN), 0.0);
        assert!(bytemuck::cast_slice::<_, f32>(&[sky_uniform(0.3, 2.5, f64::INFINITY)]).iter().all(|v| v.is_finite()));
    }
}

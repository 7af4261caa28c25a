//! Dispersion, Kelvin wake, explosion ring and foam.

use crate::ewave::measure::centroid_x;
use crate::ewave::{explosion_scenario, kelvin_scenario, DampingConfig, EwaveConfig, EwaveSolver, GRAVITY};
use std::f64::consts::PI;

/// A deep-water packet (carrier 20 dx, Gaussian envelope sigma = 2 carrier
/// wavelengths, i.e. about 8 wavelengths across +-2 sigma), uniform in y,
/// set up as a right-running wave. The centroid of the envelope
/// `h^2 + (w0 phi / g)^2` (exactly `A^2 env^2` for a travelling carrier) is
/// fitted against time over 60 s; its speed must be the group velocity
/// `0.5 sqrt(g / k0)` within 2%.
#[test]
fn packet_travels_at_group_velocity() {
    let (n, dx) = (512, 1.0);
    let mut cfg = EwaveConfig::new(n, dx);
    cfg.damping = DampingConfig::off();
    let mut s = EwaveSolver::new(cfg, [0, 0]).unwrap();
    let k0 = 2.0 * PI / (20.0 * dx);
    let w0 = (GRAVITY * k0).sqrt();
    let (sigma, x0) = (40.0, 140.0);
    let mut h = vec![0.0; n * n];
    let mut phi = vec![0.0; n * n];
    for j in 0..n {
        for i in 0..n {
            let x = i as f64 * dx;
            let env = (-(x - x0).powi(2) / (2.0 * sigma * sigma)).exp();
            h[j * n + i] = env * (k0 * x).cos();
            phi[j * n + i] = env * (GRAVITY / w0) * (k0 * x).sin();
        }
    }
    s.set_state(&h, &phi).unwrap();
    let envelope = |s: &EwaveSolver| -> Vec<f64> {
        s.height().iter().zip(s.potential()).map(|(h, p)| h * h + (w0 * p / GRAVITY).powi(2)).collect()
    };
    let mut samples = vec![(0.0, centroid_x(&envelope(&s), n, dx))];
    for _ in 0..4 {
        s.step(15.0).unwrap();
        samples.push((s.time(), centroid_x(&envelope(&s), n, dx)));
    }
    let m = samples.len() as f64;
    let (mt, mx) = samples.iter().fold((0.0, 0.0), |a, p| (a.0 + p.0 / m, a.1 + p.1 / m));
    let num: f64 = samples.iter().map(|p| (p.0 - mt) * (p.1 - mx)).sum();
    let den: f64 = samples.iter().map(|p| (p.0 - mt).powi(2)).sum();
    let speed = num / den;
    let cg = 0.5 * (GRAVITY / k0).sqrt();
    let rel = (speed - cg).abs() / cg;
    println!("packet speed {speed:.4} m/s, group velocity {cg:.4} m/s, rel err {rel:.4}");
    assert!(rel < 0.02, "allowed 2%, got {:.3}% ({speed} vs {cg})", 100.0 * rel);
}

/// Kelvin wake of a hull at U = 4 m/s in deep water (see `kelvin_scenario`):
/// Gaussian pressure of sigma = U^2/g (Froude number U/sqrt(g L) = 0.5 with
/// L = 4 sigma, small enough for the Kelvin regime), 1024^2 grid, 8 s ramp,
/// 50 transverse wavelengths run. Method: for every cross-section 10..30
/// wavelengths behind the hull, the envelope max|h| over one wavelength
/// along the track gives the lateral position of peak amplitude on each
/// side; the half-angle is atan of the fitted slope of that ridge. The
/// transverse wavelength comes from zero crossings on the track 4..20
/// wavelengths behind. Tolerances: 1.5 degrees on 19.47, 5% on 2 pi U^2/g.
#[test]
fn kelvin_wake_angle_and_wavelength() {
    let r = kelvin_scenario(1024);
    let a = r.metric("half_angle").unwrap();
    let w = r.metric("transverse_wavelength").unwrap();
    let (ea, ew) = (a.expected.unwrap(), w.expected.unwrap());
    println!(
        "half-angle {:.3} deg (expected {ea:.3}); wavelength {:.4} m (expected {ew:.4}); {} steps",
        a.value, w.value, r.steps_run
    );
    assert!((a.value - ea).abs() < 1.5, "half-angle allowed {ea:.2}+-1.5, got {:.3}", a.value);
    let rel = (w.value - ew).abs() / ew;
    assert!(rel < 0.05, "wavelength allowed 5% of {ew:.3}, got {:.3} ({:.2}%)", w.value, 100.0 * rel);
}

/// The explosion ring's energy-weighted radius grows at the energy-weighted
/// group velocity of the injected spectrum, within 3%.
#[test]
fn explosion_ring_moves_at_group_velocity() {
    let r = explosion_scenario(256);
    let sp = r.metric("ring_speed").unwrap();
    let rr = r.metric("ring_radius").unwrap();
    let e = sp.expected.unwrap();
    let rel = (sp.value - e).abs() / e;
    println!(
        "ring speed {:.4} vs {e:.4} m/s ({:.2}%), radius {:.2} vs {:.2} m, max h {:.4} m",
        sp.value,
        100.0 * rel,
        rr.value,
        rr.expected.unwrap(),
        r.metric("max_height").unwrap().value
    );
    assert!(rel < 0.03, "allowed 3%, got {:.2}%", 100.0 * rel);
    assert_eq!(r.height.len(), 256 * 256, "height field size");
}

/// Foam appears on steep choppy crests and then decays as exp(-dt/tau).
#[test]
fn foam_injects_on_crests_and_decays() {
    let n = 64;
    let mut cfg = EwaveConfig::new(n, 1.0);
    cfg.damping = DampingConfig::off();
    cfg.choppiness = 1.0;
    cfg.foam.diffusion = 0.0;
    let mut s = EwaveSolver::new(cfg, [0, 0]).unwrap();
    let k = 2.0 * PI / 16.0;
    let amp = 0.8 / k; // lambda k A = 0.8 -> J = 0.2 at the crest
    let h: Vec<f64> = (0..n * n).map(|idx| amp * (k * (idx % n) as f64).cos()).collect();
    s.set_state(&h, &vec![0.0; n * n]).unwrap();
    s.step(0.05).unwrap();
    let max_foam = s.foam().iter().fold(0.0f64, |m, v| m.max(*v));
    assert!(max_foam > 0.0, "steep crest must make foam, got {max_foam}");
    // Flat sea: only decay remains.
    s.set_state(&vec![0.0; n * n], &vec![0.0; n * n]).unwrap();
    let before = s.foam().to_vec();
    s.step(0.5).unwrap();
    let factor = (-0.5 / f64::from(s.config().foam.decay_s)).exp();
    let err = before.iter().zip(s.foam()).fold(0.0f64, |m, (b, a)| m.max((b * factor - a).abs()));
    assert!(err < 1e-12, "decay allowed 1e-12, got {err:e}");
}

/// Sign convention: for `h = A cos(k x)` the displacement is
/// `Dx = -lambda A sin(k x)` (points converge on crests), `Dy = 0`; 1e-12.
#[test]
fn choppy_displacement_sharpens_crests() {
    let n = 64;
    let mut cfg = EwaveConfig::new(n, 1.0);
    cfg.choppiness = 0.7;
    let mut s = EwaveSolver::new(cfg, [0, 0]).unwrap();
    let k = 2.0 * PI / 16.0;
    let h: Vec<f64> = (0..n * n).map(|idx| 0.3 * (k * (idx % n) as f64).cos()).collect();
    s.set_state(&h, &vec![0.0; n * n]).unwrap();
    let mut err = 0.0f64;
    for idx in 0..n * n {
        let x = (idx % n) as f64;
        err = err.max((s.displacement_x()[idx] + 0.7 * 0.3 * (k * x).sin()).abs());
        err = err.max(s.displacement_y()[idx].abs());
    }
    assert!(err < 1e-12, "allowed 1e-12, got {err:e}");
}

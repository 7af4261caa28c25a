//! Dispersion, Kelvin wake, explosion ring and foam.

use crate::ewave::measure::{centroid_x, row_wavelength, wake_half_angle};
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
/// L = 4 sigma, small enough for the Kelvin regime), 8 s ramp, 50 transverse
/// wavelengths run, on the 512^2 grid (8 cells a wavelength) that README
/// "eWave" quotes. Method: for every cross-section 10..30 wavelengths behind
/// the hull, the envelope max|h| over one wavelength along the track gives the
/// lateral position of peak amplitude on each side; the half-angle is atan of
/// the fitted slope of that ridge (the measure itself is tried on wedges of
/// known angle below). The transverse wavelength comes from zero crossings on
/// the track 4..20 wavelengths behind.
///
/// README "eWave" says the half-angle measures 19.12 degrees (theory 19.47) and
/// the wavelength 10.240 m (theory 10.248 m). Measured (deterministic): 19.117
/// degrees, 0.354 below theory; 10.24002 m, 0.076% short. The bounds are about
/// twice those errors: 0.7 degrees and 0.16%. (At 1024^2 the figures are 19.257
/// degrees and 10.2405 m; 1024 took 13.5 s in the test profile, 512 about 3 s.)
#[test]
fn kelvin_wake_angle_and_wavelength() {
    let r = kelvin_scenario(512);
    let a = r.metric("half_angle").unwrap();
    let w = r.metric("transverse_wavelength").unwrap();
    let (ea, ew) = (a.expected.unwrap(), w.expected.unwrap());
    println!(
        "half-angle {:.3} deg (expected {ea:.3}); wavelength {:.4} m (expected {ew:.4}); {} steps",
        a.value, w.value, r.steps_run
    );
    assert!((a.value - ea).abs() < 0.7, "half-angle allowed {ea:.2}+-0.7, got {:.3}", a.value);
    let rel = (w.value - ew).abs() / ew;
    assert!(rel < 0.0016, "wavelength allowed 0.16% of {ew:.4}, got {:.4} ({:.3}%)", w.value, 100.0 * rel);
    // 50 wavelengths at 4 m/s in 4 s steps.
    assert_eq!(r.steps_run, (50.0 * ew / 4.0 / 4.0).ceil() as u64, "steps run");
    // The figures README "eWave" quotes, to the digits it gives. The run is deterministic,
    // so a change to the solver or the measures that moves them must change the docs too:
    // the measure with a one-column window in place of one wavelength reads 19.36 degrees,
    // one of 1.75 wavelengths 18.89, and both pass the bounds against theory above.
    assert!((a.value - 19.12).abs() < 0.005, "README quotes a half-angle of 19.12 degrees, measured {:.4}", a.value);
    assert!((w.value - 10.240).abs() < 0.0005, "README quotes a wavelength of 10.240 m, measured {:.5}", w.value);
}

/// A synthetic wake with a wedge of known half-angle, on the Kelvin scenario's
/// 512^2 grid: behind the source (distance `X`), the carrier `cos(2 pi X /
/// carrier + phase)` of the transverse waves under an envelope that peaks on the
/// ridge `|y| = X tan(angle)` (a Gaussian whose width grows as `X^(1/3)`, like
/// the Airy caustic, scaled by the scenario's `lambda`), with a plateau of 0.3
/// inside the wedge for the transverse waves and an amplitude decaying as
/// `X^(-1/3)`.
fn synthetic_wedge(n: usize, dx: f64, src: [f64; 2], lambda: f64, carrier: [f64; 2], half_angle_deg: f64) -> Vec<f64> {
    synthetic_wedge_sides(n, dx, src, lambda, carrier, [half_angle_deg; 2])
}

/// [`synthetic_wedge`] with its own half-angle on each side: `[north, south]` of the
/// track, north being `+y`.
fn synthetic_wedge_sides(
    n: usize,
    dx: f64,
    src: [f64; 2],
    lambda: f64,
    carrier: [f64; 2],
    half_angle_deg: [f64; 2],
) -> Vec<f64> {
    let k0 = 2.0 * PI / carrier[0];
    let slope = half_angle_deg.map(|a| a.to_radians().tan());
    let mut h = vec![0.0; n * n];
    for j in 0..n {
        for i in 0..n {
            let big_x = src[0] - i as f64 * dx;
            if big_x <= 0.0 {
                continue;
            }
            let y_track = j as f64 * dx - src[1];
            let t = if y_track >= 0.0 { slope[0] } else { slope[1] };
            let y = y_track.abs();
            let width = 0.5 * lambda * (big_x / lambda).cbrt();
            let ridge = (-(y - big_x * t).powi(2) / (2.0 * width * width)).exp();
            let inside = if y < big_x * t { 0.3 } else { 0.0 };
            h[j * n + i] = (big_x / lambda).powf(-1.0 / 3.0) * ridge.max(inside) * (k0 * big_x + carrier[1]).cos();
        }
    }
    h
}

/// The Kelvin scenario's layout: grid size, cell, transverse wavelength (U = 4
/// m/s) and the hull's final position (56 wavelengths along, middle row).
fn kelvin_layout() -> (usize, f64, f64, [f64; 2]) {
    let n = 512;
    let lambda = 2.0 * PI * 16.0 / GRAVITY;
    let dx = 64.0 * lambda / n as f64;
    (n, dx, lambda, [56.0 * lambda, (n / 2) as f64 * dx])
}

/// The half-angle measure finds wedges of 15, 19.47, 25 and 35 degrees on synthetic
/// fields laid out as the Kelvin scenario's (ridge 10..30 wavelengths behind),
/// whatever the carrier's phase against the grid. The 35-degree ridge lies 168
/// cells off the track at its far end, past a quarter of the grid: the search
/// runs to the grid's half. Measured: within 0.0062 degrees at phases 0, 1.3
/// and 2.9 (allowed 0.01); a sweep of phases (0 to pi in steps of pi/32, and
/// 0.36 to 0.44 in steps of 0.002) found the worst at 0.40 rad, where two
/// samples of the one-wavelength window tie and the chosen cross-section flips:
/// 0.072, 0.092 and 0.122 degrees for 15, 19.47 and 25 degrees (0.18 for 35).
/// Allowed 0.25 degrees, about twice that for the Kelvin wedge, and still below
/// the 0.35 degrees by which the real wake's measure falls short of theory.
#[test]
fn wake_angle_measure_finds_synthetic_wedges() {
    let (n, dx, lambda, src) = kelvin_layout();
    let mut worst = 0.0f64;
    for angle in [15.0, (1.0f64 / 3.0).asin().to_degrees(), 25.0, 35.0] {
        for phase in [0.0, 0.4, 1.3, 2.9] {
            let h = synthetic_wedge(n, dx, src, lambda, [lambda, phase], angle);
            let (got, samples) = wake_half_angle(&h, n, dx, src, lambda, [10.0 * lambda, 30.0 * lambda]);
            println!("wedge {angle:.3} deg, phase {phase}: measured {got:.4} deg from {samples} ridge points");
            assert_eq!(samples, 2 * 161, "one ridge point a side per cross-section");
            let allowed = if phase == 0.4 { 0.25 } else { 0.01 };
            assert!((got - angle).abs() < allowed, "wedge of {angle:.3} degrees (phase {phase}) measured {got:.4}");
            worst = worst.max((got - angle).abs());
        }
    }
    println!("worst error {worst:.4} deg");
    // A calm sea has no ridge: each side's first row off the track is its maximum (a tie
    // with no curvature to refine), so the measure reads 0 degrees (to rounding), not NaN.
    let calm = wake_half_angle(&vec![0.0; n * n], n, dx, src, lambda, [10.0 * lambda, 30.0 * lambda]);
    assert!(calm.0.abs() < 1e-12 && calm.1 == 2 * 161, "a calm sea: {calm:?}");
}

/// The half-angle measure reads both sides of the track: a wedge of 15 degrees to the north
/// and 25 to the south has one least-squares slope, the mean of the two sides' tangents
/// (20.16 degrees). Measured: within 0.005 degrees at phases 0, 1.3 and 2.9 and 0.099 at
/// 0.4, the phase of the tie; allowed 0.2 degrees at 0.4 and 0.01 elsewhere. Read from
/// one side only, it would find 15 or 25 degrees.
#[test]
fn wake_angle_measure_reads_both_sides_of_the_track() {
    let (n, dx, lambda, src) = kelvin_layout();
    let sides = [15.0f64, 25.0];
    let want = (0.5 * (sides[0].to_radians().tan() + sides[1].to_radians().tan())).atan().to_degrees();
    for (phase, allowed) in [(0.0, 0.01), (0.4, 0.2), (1.3, 0.01), (2.9, 0.01)] {
        let h = synthetic_wedge_sides(n, dx, src, lambda, [lambda, phase], sides);
        let (got, samples) = wake_half_angle(&h, n, dx, src, lambda, [10.0 * lambda, 30.0 * lambda]);
        println!("wedge 15 and 25 deg, phase {phase}: measured {got:.4} deg (want {want:.4})");
        assert_eq!(samples, 2 * 161, "one ridge point a side per cross-section");
        assert!(
            (got - want).abs() < allowed,
            "wedge of 15 and 25 degrees (phase {phase}) measured {got:.4}, want {want:.4}"
        );
    }
}

/// The wavelength measure finds carriers off the grid's 8 cells a wavelength,
/// whose zero crossings fall between samples (the wake's wavelength is read on
/// the track 4..20 wavelengths behind). Measured relative errors 9.8e-5,
/// -1.6e-5, -1.3e-4 and -7.8e-5; allowed 3e-4, about twice the worst and below
/// the 7.6e-4 the measure reports on the real wake.
#[test]
fn wake_wavelength_measure_finds_synthetic_carriers() {
    let (n, dx, lambda, src) = kelvin_layout();
    let i_to = ((src[0] - 4.0 * lambda) / dx) as usize;
    let i_from = ((src[0] - 20.0 * lambda) / dx) as usize;
    for (carrier, phase) in [(0.97 * lambda, 0.0), (lambda, 0.4), (1.03 * lambda, 1.3), (1.1 * lambda, 2.9)] {
        let h = synthetic_wedge(n, dx, src, lambda, [carrier, phase], 19.47);
        let wl = row_wavelength(&h, n, dx, n / 2, i_from, i_to);
        let rel = wl / carrier - 1.0;
        println!("carrier {carrier:.5} m, phase {phase}: measured {wl:.5} m ({rel:.2e})");
        assert!(rel.abs() < 3e-4, "carrier {carrier} m measured {wl} m ({rel:e})");
    }
}

/// The explosion ring's energy-weighted radius grows at the energy-weighted
/// group velocity of the injected spectrum, within 3% (measured 1.56%), and the
/// run ends where the scenario's doc says.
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
    // Run until the ring's radius is a quarter of the 256 m domain (the scenario's doc), and
    // the figures README "eWave" quotes, to its digits (the run is deterministic).
    assert!((rr.expected.unwrap() - 64.0).abs() < 1e-9, "ran to a predicted radius of {} m", rr.expected.unwrap());
    assert!((sp.value - 3.73).abs() < 0.005, "README quotes a ring speed of 3.73 m/s, measured {:.4}", sp.value);
    assert!((e - 3.79).abs() < 0.005, "README quotes a group-velocity prediction of 3.79 m/s, computed {e:.4}");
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

/// A solver placed anywhere in the world computes the same waves: a grid whose cell (0, 0)
/// is world cell (5, -3), given the same hull, an explosion now and one to come, each
/// moved by (5, -3) cells, holds the same fields cell for cell as the grid at the origin.
/// The explosion to come waits until the step that reaches its time, and that step takes it.
/// The sources sit off-centre and the cells are 0.5 m, so that a position taken against the
/// wrong origin (or the origin in cells as metres) moves a source.
#[test]
fn a_grid_anywhere_computes_the_same_waves() {
    use crate::ewave::{Explosion, HullSource};
    let (n, dx) = (64, 0.5);
    let run = |origin: [i64; 2]| {
        let shift = |p: [f64; 2]| [p[0] + origin[0] as f64 * dx, p[1] + origin[1] as f64 * dx];
        let mut s = EwaveSolver::new(EwaveConfig::new(n, dx), origin).unwrap();
        let hull = HullSource::new(shift([9.0, 13.0]), [1.5, 0.5], 4.0, 1.2, 0.6);
        assert_eq!(s.add_hull(hull), Ok(0));
        assert_eq!(s.add_hull(HullSource::new(shift([22.0, 7.5]), [0.0, -1.0], 3.0, 1.0, 0.3)), Ok(1));
        let now = Explosion { position: shift([20.0, 22.0]), time: 0.0, radius: 1.5, energy: 2e4 };
        // Due at the end of the third step of 0.125 s, exactly (the sums are exact in binary).
        let later = Explosion { position: shift([11.0, 24.0]), time: 0.375, radius: 1.0, energy: 1e4 };
        s.add_explosion(now).unwrap();
        s.add_explosion(later).unwrap();
        let waiting = [later];
        for step in 1..=5 {
            let expected: &[Explosion] = if step <= 3 { &waiting } else { &[] };
            assert_eq!(s.pending_explosions(), expected, "before step {step}");
            s.step(0.125).unwrap();
        }
        assert!(s.time() == 0.625 && s.steps_run() == 5, "time {} after 5 steps", s.time());
        s
    };
    let (home, away) = (run([0, 0]), run([5, -3]));
    assert!(home.height().iter().any(|h| h.abs() > 1e-4), "the sources raised nothing");
    for (what, a, b) in [
        ("height", home.height(), away.height()),
        ("potential", home.potential(), away.potential()),
        ("foam", home.foam(), away.foam()),
    ] {
        let scale = a.iter().fold(1e-30f64, |m, v| m.max(v.abs()));
        let err = a.iter().zip(b).fold(0.0f64, |m, (x, y)| m.max((x - y).abs()));
        assert!(err <= 1e-9 * scale, "{what}: the grid at (5, -3) differs by {err:e} of {scale:e}");
    }
}

/// The lateral displacement of an oblique plane wave `h = A cos(k . x)` is
/// `-lambda A (k / |k|) sin(k . x)`, along the wave's direction in both components.
#[test]
fn an_oblique_wave_displaces_along_its_direction() {
    let (n, dx) = (64, 1.0);
    let mut cfg = EwaveConfig::new(n, dx);
    cfg.choppiness = 0.8;
    let mut s = EwaveSolver::new(cfg, [0, 0]).unwrap();
    let (amp, l) = (0.4, n as f64 * dx);
    let k = [2.0 * PI * 3.0 / l, 2.0 * PI * -2.0 / l];
    let km = k[0].hypot(k[1]);
    let theta = |c: usize| k[0] * (c % n) as f64 * dx + k[1] * (c / n) as f64 * dx;
    let h: Vec<f64> = (0..n * n).map(|c| amp * theta(c).cos()).collect();
    s.set_state(&h, &vec![0.0; n * n]).unwrap();
    for c in 0..n * n {
        let along = -0.8 * amp * theta(c).sin() / km;
        let (ex, ey) = (along * k[0], along * k[1]);
        let (gx, gy) = (s.displacement_x()[c], s.displacement_y()[c]);
        assert!((gx - ex).abs() < 1e-12 && (gy - ey).abs() < 1e-12, "cell {c}: ({gx}, {gy}) against ({ex}, {ey})");
    }
}

/// A hull held still settles into a depression of depth `strength` (the doc of
/// `HullSource`): the hydrostatic answer, `h = -strength` times the pressure's Gaussian, less
/// the domain's mean of it (the `k = 0` mode is not evolved), once its strength is ramped up
/// over 60 s (the slowest mode's period is 6.4 s) and held, on a 64 m grid of 0.5 m cells
/// with a 16 m absorbing border for what the ramp radiates. Measured: the centre within
/// 0.0058 m of it in the 20 s after the ramp, and within 0.0004 m in the last 5 s, one
/// sigma along the length and across the beam within 0.00016 m at the end (of a 0.5 m head);
/// allowed about twice those.
#[test]
fn a_hull_held_still_settles_into_its_depression() {
    let (n, dx) = (128, 0.5);
    let mut cfg = EwaveConfig::new(n, dx);
    cfg.damping = DampingConfig { width_cells: 32, sigma_max: 1.0 };
    let mut s = EwaveSolver::new(cfg, [0, 0]).unwrap();
    let (strength, ramp) = (0.5, 60.0);
    let mut hull = crate::ewave::HullSource::new([32.0, 32.0], [0.0, 0.0], 16.0, 8.0, 0.0);
    hull.strength_rate = strength / ramp;
    s.add_hull(hull).unwrap();
    while s.time() < ramp - 1e-9 {
        s.step(2.0).unwrap();
    }
    let hl = &mut s.hulls_mut()[0];
    (hl.strength, hl.strength_rate) = (strength, 0.0);
    // sigma 4 m along the length, 2 m across the beam; the shape's mean over the 64 m domain.
    let mean = strength * 2.0 * PI * 4.0 * 2.0 / (n as f64 * dx).powi(2);
    let want = |shape: f64| -strength * shape + mean;
    for k in 1..=20 {
        s.step(1.0).unwrap();
        let err = (s.height()[64 * n + 64] - want(1.0)).abs();
        let allowed = if k > 15 { 0.001 } else { 0.012 };
        assert!(err < allowed, "{} s: the centre {err:.5} m off the hydrostatic depression", s.time());
    }
    let (along, across) = (s.height()[64 * n + 72], s.height()[68 * n + 64]);
    for (h, name) in [(along, "one sigma along"), (across, "one sigma across")] {
        let err = (h - want((-0.5f64).exp())).abs();
        assert!(err < 0.0003, "{name}: {h:.5} m, {err:.5} off");
    }
}

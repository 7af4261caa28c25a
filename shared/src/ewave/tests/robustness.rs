//! Stiff and invalid inputs, grid following and the npy writer.

use super::{SplitMix64, TEST_SEED};
use crate::ewave::npy::npy_header;
use crate::ewave::{write_npy_f32, EwaveConfig, EwaveError, EwaveSolver, Explosion, HullSource};

fn all_finite(s: &EwaveSolver) -> bool {
    [s.height(), s.potential(), s.displacement_x(), s.displacement_y(), s.foam()]
        .iter()
        .all(|f| f.iter().all(|v| v.is_finite()))
}

fn max_abs(f: &[f64]) -> f64 {
    f.iter().fold(0.0f64, |m, v| m.max(v.abs()))
}

/// dt = 0 is a bit-exact no-op, also with sources present.
#[test]
fn zero_step_is_noop() {
    let mut s = EwaveSolver::new(EwaveConfig::new(64, 1.0), [0, 0]).unwrap();
    s.add_hull(HullSource::new([10.0, 10.0], [1.0, 0.0], 4.0, 2.0, 0.5)).unwrap();
    s.step(0.3).unwrap();
    let before: Vec<u64> = s.height().iter().map(|v| v.to_bits()).collect();
    let t = s.time();
    s.step(0.0).unwrap();
    let after: Vec<u64> = s.height().iter().map(|v| v.to_bits()).collect();
    assert!(before == after && s.time() == t, "dt = 0 changed the state");
}

/// dt = 10 s, a 1e15 J explosion and a hull at 1000 m/s (far faster than any
/// wave on the grid): all fields finite, and the height bounded by the energy
/// bound max|h| <= sqrt(2 E / (rho g dx^2)) (E conserved without damping).
#[test]
fn stiff_cases_stay_finite_and_bounded() {
    let mut cfg = EwaveConfig::new(64, 2.0);
    cfg.damping = crate::ewave::DampingConfig::off();
    let mut s = EwaveSolver::new(cfg, [0, 0]).unwrap();
    let energy = 1e15;
    s.add_explosion(Explosion { position: [64.0, 64.0], time: 0.0, radius: 10.0, energy }).unwrap();
    let e0 = s.spectral_energy();
    assert!((e0 - energy).abs() / energy < 1e-9, "injected energy {e0:e} vs {energy:e}");
    for _ in 0..5 {
        s.step(10.0).unwrap();
    }
    let bound = (2.0 * energy / (1025.0 * 9.81 * 4.0)).sqrt();
    let hmax = max_abs(s.height());
    println!("1e15 J: max |h| {hmax:.1} m, bound {bound:.1} m");
    assert!(all_finite(&s) && hmax <= bound, "max |h| {hmax} must be finite and <= {bound}");
    let mut f = EwaveSolver::new(EwaveConfig::new(64, 1.0), [0, 0]).unwrap();
    f.add_hull(HullSource::new([5.0, 30.0], [1000.0, 300.0], 3.0, 1.0, 1.0)).unwrap();
    for _ in 0..4 {
        f.step(10.0).unwrap();
        f.step(0.001).unwrap();
    }
    let hf = max_abs(f.height());
    println!("fast hull: max |h| {hf:e} m");
    assert!(all_finite(&f) && hf < 10.0, "fast hull: max |h| {hf} must be finite and < 10");
}

/// NaN and infinity are rejected (step, hulls, explosions, state) or ignored
/// (a hull corrupted through `hulls_mut`), never propagated.
#[test]
fn non_finite_inputs_are_rejected_or_ignored() {
    let mut s = EwaveSolver::new(EwaveConfig::new(64, 1.0), [0, 0]).unwrap();
    for dt in [f64::NAN, f64::INFINITY, -1.0] {
        assert!(matches!(s.step(dt), Err(EwaveError::InvalidTimeStep(_))), "dt {dt} accepted");
    }
    let bad_hull = HullSource::new([f64::NAN, 0.0], [1.0, 0.0], 3.0, 1.0, 1.0);
    assert!(s.add_hull(bad_hull).is_err(), "NaN hull accepted");
    let bad_boom = Explosion { position: [1.0, 1.0], time: 0.0, radius: 2.0, energy: f64::INFINITY };
    assert!(s.add_explosion(bad_boom).is_err(), "infinite explosion accepted");
    let mut h = vec![0.0; 64 * 64];
    h[5] = f64::NAN;
    assert!(s.set_state(&h, &vec![0.0; 64 * 64]).is_err(), "NaN state accepted");
    assert!(s.set_state(&h[..10], &h[..10]).is_err(), "short state accepted");
    s.add_hull(HullSource::new([10.0, 10.0], [1.0, 0.0], 3.0, 1.0, 0.5)).unwrap();
    s.hulls_mut()[0].velocity[0] = f64::INFINITY;
    s.step(0.1).unwrap();
    assert!(all_finite(&s), "corrupted hull propagated");
    let mut cfg = EwaveConfig::new(64, 1.0);
    cfg.depth = f64::NAN;
    assert!(EwaveSolver::new(cfg, [0, 0]).is_err(), "NaN depth accepted");
    assert!(EwaveSolver::new(EwaveConfig::new(100, 1.0), [0, 0]).is_err(), "n = 100 accepted");
}

/// Every field of the configuration is checked alone, at its edge: the last value allowed
/// passes, the first one past it fails with the message that names the field.
#[test]
fn every_config_field_is_checked_at_its_edge() {
    type Edit = fn(&mut EwaveConfig);
    let base = EwaveConfig::new(64, 1.0);
    let cases: [(&str, Edit, bool); 28] = [
        ("n", |c| c.n = 1024, true),
        ("n", |c| c.n = 32, false),
        ("n", |c| c.n = 2048, false),
        ("n", |c| c.n = 96, false),
        ("dx", |c| c.dx = 1e-6, true),
        ("dx", |c| c.dx = 0.0, false),
        ("dx", |c| c.dx = f64::INFINITY, false),
        ("depth", |c| c.depth = 0.01, true),
        ("depth", |c| c.depth = 0.0, false),
        ("depth", |c| c.depth = -1.0, false),
        ("gravity", |c| c.gravity = 0.0, false),
        ("gravity", |c| c.gravity = f64::INFINITY, false),
        ("density", |c| c.density = 0.0, false),
        ("density", |c| c.density = f64::NAN, false),
        ("density", |c| c.density = f64::INFINITY, false),
        ("choppiness", |c| c.choppiness = -2.0, true),
        ("choppiness", |c| c.choppiness = f64::INFINITY, false),
        ("damping", |c| (c.damping.sigma_max, c.damping.width_cells) = (0.0, 32), true),
        ("damping", |c| c.damping.sigma_max = -1e-9, false),
        ("damping", |c| c.damping.sigma_max = f64::NAN, false),
        ("damping", |c| c.damping.width_cells = 33, false),
        ("foam", |c| (c.foam.gain, c.foam.diffusion, c.foam.threshold) = (0.0, 0.0, -5.0), true),
        ("foam", |c| c.foam.gain = -1e-3, false),
        ("foam", |c| c.foam.decay_s = 0.0, false),
        ("foam", |c| c.foam.decay_s = 1e-6, true),
        ("foam", |c| c.foam.diffusion = -1e-3, false),
        ("foam", |c| c.foam.threshold = f32::NAN, false),
        ("foam", |c| c.foam.gain = f32::INFINITY, false),
    ];
    assert_eq!(base.validate(), Ok(()));
    for (field, edit, ok) in cases {
        let mut c = base;
        edit(&mut c);
        match c.validate() {
            Ok(()) => assert!(ok, "{c:?} passed"),
            Err(EwaveError::InvalidConfig(why)) => {
                assert!(!ok, "{c:?} failed: {why}");
                assert!(why.starts_with(field), "{c:?}: {why} does not name {field}");
            }
            Err(e) => panic!("{c:?}: {e}"),
        }
    }
    let cfg = EwaveConfig { dx: 0.75, ..EwaveConfig::new(128, 1.0) };
    let s = EwaveSolver::new(cfg, [3, -4]).expect("a valid config");
    assert_eq!((s.n(), s.dx(), *s.config(), s.origin()), (128, 0.75, cfg, [3, -4]));
    // Cell (i, j) is world cell origin + (i, j), of 0.75 m.
    assert_eq!(s.cell_position(0, 0), [2.25, -3.0]);
    assert_eq!(s.cell_position(2, 5), [3.75, 0.75]);
    assert_eq!(s.cell_position(127, 1), [97.5, -2.25]);
}

/// `recentre` moves by whole cells: new cell (i, j) holds old (i + sx, j + sy),
/// the exposed strip is zero, the origin follows, extreme shifts clear all.
#[test]
fn recentre_shifts_whole_cells() {
    let n = 64;
    let mut s = EwaveSolver::new(EwaveConfig::new(n, 1.0), [10, 20]).unwrap();
    let mut rng = SplitMix64::new(TEST_SEED);
    let h: Vec<f64> = (0..n * n).map(|_| rng.symmetric()).collect();
    s.set_state(&h, &h).unwrap();
    s.recentre(13, 18);
    assert_eq!(s.origin(), [13, 20 - 2], "origin");
    for j in 0..n {
        for i in 0..n {
            let (oi, oj) = (i as i64 + 3, j as i64 - 2);
            let expect = if (0..n as i64).contains(&oi) && (0..n as i64).contains(&oj) {
                h[oj as usize * n + oi as usize]
            } else {
                0.0
            };
            assert_eq!(s.height()[j * n + i], expect, "cell ({i}, {j})");
        }
    }
    s.recentre(i64::MAX, i64::MIN);
    assert!(max_abs(s.height()) == 0.0, "huge shift must clear the grid");
}

/// The npy file has a 64-byte-aligned v1.0 header describing '<f4', C order,
/// shape (rows, cols), followed by rows * cols * 4 bytes of little-endian data.
#[test]
fn npy_round_trip_header() {
    let (rows, cols) = (3, 5);
    let data: Vec<f32> = (0..rows * cols).map(|v| v as f32 * 0.5).collect();
    let path = std::env::temp_dir().join(format!("ewave_npy_test_{}.npy", std::process::id()));
    write_npy_f32(&path, &data, rows, cols).unwrap();
    let bytes = std::fs::read(&path).unwrap();
    std::fs::remove_file(&path).ok();
    assert_eq!(&bytes[..8], b"\x93NUMPY\x01\x00", "magic/version");
    let hlen = u16::from_le_bytes([bytes[8], bytes[9]]) as usize;
    assert_eq!((10 + hlen) % 64, 0, "header alignment");
    let header = std::str::from_utf8(&bytes[10..10 + hlen]).unwrap();
    assert!(header.contains("'descr': '<f4'") && header.contains("'fortran_order': False"), "{header}");
    assert!(header.contains("'shape': (3, 5)") && header.ends_with('\n'), "{header}");
    // Padded to the next multiple of 64 and no further: fewer than 64 spaces.
    let spaces = header.trim_end_matches('\n').len() - header.trim_end().len();
    assert!(header.trim_end().ends_with('}') && spaces < 64, "{spaces} spaces of padding");
    assert_eq!(bytes.len(), 10 + hlen + rows * cols * 4, "file size");
    let v = f32::from_le_bytes(bytes[10 + hlen + 4 * 7..10 + hlen + 4 * 8].try_into().unwrap());
    assert_eq!(v, 3.5, "element 7");
    assert_eq!(npy_header(rows, cols).len(), 10 + hlen, "header builder");
    assert!(write_npy_f32(&path, &data, 4, 4).is_err(), "wrong shape accepted");
}

//! The FFT cascades and the height queries against the direct-sum oracle, on the shipped
//! scenes.

use swell_shared::scene;
use swell_shared::sea::oracle::DirectSum;
use swell_shared::{Filter, HeightMethod, SeaState, WorldParams, WorldTime};

fn scene_world(name: &str) -> WorldParams {
    let path = format!("{}/../scenes/{name}.toml", env!("CARGO_MANIFEST_DIR"));
    scene::load(&path).unwrap_or_else(|e| panic!("{e}")).world
}

/// A deterministic stream of uniform numbers in [0, 1) (SplitMix64), seeded by name.
struct Draws(u64);
impl Draws {
    fn new(seed: u64) -> Self {
        Draws(seed)
    }
    fn next(&mut self) -> f64 {
        self.0 = swell_shared::hash::mix64(self.0);
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }
}

const SEED: u64 = 0x0cea_0001;

#[test]
fn fft_fields_equal_the_direct_sum_at_grid_points() {
    let world = scene_world("open_ocean");
    let layout = world.layout().unwrap();
    for &t_s in &[0.0, 1e4, 1e9] {
        let t = WorldTime::from_secs_f64(t_s).unwrap();
        let sea = SeaState::at(world.clone(), t).unwrap();
        for spec in &layout {
            let b = spec.index;
            let oracle = DirectSum::with_bands(&world, t, Some(&[b])).unwrap();
            let fields = &sea.bands()[b];
            let n = spec.n;
            // RMS of each of the eight fields over the whole grid: the scale of "relative".
            let mut rms = [0.0f64; 8];
            for i in 0..n * n {
                for (r, v) in rms.iter_mut().zip(fields.fields(i)) {
                    *r += (v as f64).powi(2) / (n * n) as f64;
                }
            }
            let mut draws = Draws::new(SEED ^ b as u64);
            let mut worst = 0.0f64;
            for _ in 0..48 {
                let (ix, iy) = ((draws.next() * n as f64) as usize, (draws.next() * n as f64) as usize);
                let (x, y) = (ix as f64 * spec.dx(), iy as f64 * spec.dx());
                let want = oracle.sample(x, y).fields();
                for (f, (got, want)) in fields.fields(iy * n + ix).iter().zip(want).enumerate() {
                    let rel = (*got as f64 - want).abs() / rms[f].sqrt().max(1e-30);
                    worst = worst.max(rel);
                    assert!(rel < 1e-4, "t {t_s} band {b} field {f} at ({ix}, {iy}): fft {got} oracle {want}, error {rel:e} of RMS (allowed 1e-4)");
                }
            }
            eprintln!("t = {t_s:e} s, band {b}: worst relative error {worst:.2e}");
        }
    }
}

/// RMS and max of |fast - oracle| height over `points`, and the fraction not converged.
fn query_errors(sea: &SeaState, oracle: &DirectSum, points: &[[f64; 2]], method: HeightMethod) -> (f64, f64, f64) {
    let (mut sum2, mut max, mut failed) = (0.0f64, 0.0f64, 0usize);
    for p in points {
        let want = oracle.height_at(p[0], p[1]);
        assert!(want.converged(), "the oracle did not converge at {p:?}: {want:?}");
        let got = sea.height_at(p[0], p[1], method);
        assert!(got.height_m.is_finite() && got.residual_m.is_finite());
        if !got.converged() {
            failed += 1;
        }
        let e = (got.height_m - want.height_m).abs();
        sum2 += e * e;
        max = max.max(e);
    }
    ((sum2 / points.len() as f64).sqrt(), max, failed as f64 / points.len() as f64)
}

#[test]
fn height_queries_against_an_f64_newton_solve_of_the_direct_sum() {
    let world = scene_world("open_ocean");
    let t = WorldTime::from_secs_f64(1e4).unwrap();
    let mut sea = SeaState::at(world.clone(), t).unwrap();
    let oracle = DirectSum::new(&world, t).unwrap();
    let mut draws = Draws::new(SEED ^ 0xbeef);
    let points: Vec<[f64; 2]> =
        (0..150).map(|_| [draws.next() * 3000.0 - 1500.0, draws.next() * 3000.0 - 1500.0]).collect();
    let hs = 4.0 * oracle.variance().sqrt();
    let mut results = Vec::new();
    for filter in [Filter::Bilinear, Filter::Bicubic] {
        sea.set_filter(filter);
        for (label, method) in [
            ("fixed point x1", HeightMethod::fixed_point(1)),
            ("fixed point x2", HeightMethod::fixed_point(2)),
            ("fixed point x4", HeightMethod::fixed_point(4)),
            ("fixed point x8", HeightMethod::fixed_point(8)),
            ("newton", HeightMethod::robust()),
        ] {
            let (rms, max, failed) = query_errors(&sea, &oracle, &points, method);
            eprintln!("{filter:?} {label}: rms {rms:.2e} m, max {max:.2e} m, not converged {failed:.3} (Hs {hs:.2} m)");
            results.push((filter, label, rms, max, failed));
        }
    }
    for r in results.chunks(5) {
        // One iteration is far off; eight reach the same interpolation floor as Newton.
        assert!(r[0].2 > 2.0 * r[2].2, "fixed point: 4 iterations should beat 1: {r:?}");
        assert!((r[3].2 - r[4].2).abs() < 0.01 * r[4].2, "fixed point x8 should match Newton: {r:?}");
        // README "Height query error": 4 fixed-point iterations reach the same floor but miss
        // the 1 mm residual tolerance at about 30% of points. Measured (deterministic: fixed
        // points and time) 30.0% bilinear, 32.0% bicubic; both sides bounded, since a
        // tolerance that is never checked (0%) or a step that no longer contracts (100%)
        // would each pass an upper bound alone.
        let (label, rms, failed) = (r[2].1, r[2].2, r[2].4);
        assert_eq!(label, "fixed point x4");
        assert!((0.2..=0.4).contains(&failed), "{:?} {label}: not converged at {failed} (allowed 0.2..0.4)", r[2].0);
        assert!((rms - r[4].2).abs() < 0.02 * r[4].2, "{:?} {label}: rms {rms} off Newton's floor {}", r[2].0, r[4].2);
        // One iteration never meets the tolerance (measured 100%), two almost never (measured
        // 100% bicubic, 99.3% bilinear: one point of 150); eight always do.
        assert!(r[0].4 == 1.0 && r[1].4 >= 0.98, "fixed point x1 converged somewhere, or x2 at over 2%: {r:?}");
        assert_eq!(r[3].4, 0.0, "fixed point x8 missed the tolerance: {r:?}");
    }
    for (filter, label, rms, max, failed) in results.iter().filter(|r| r.1 == "newton") {
        // Bounds measured on this scene with a margin of about 2x: a regression in the FFT
        // path, the sampling or the inversion shows here.
        let (rms_max, max_max) =
            if *filter == Filter::Bicubic { (RMS_BICUBIC, MAX_BICUBIC) } else { (RMS_BILINEAR, MAX_BILINEAR) };
        assert!(
            *rms < rms_max && *max < max_max,
            "{filter:?} {label}: rms {rms:e} (allowed {rms_max:e}), max {max:e} (allowed {max_max:e})"
        );
        // And a floor: the reconstruction error cannot vanish at these grid spacings, so an
        // RMS under half the measured one means the query no longer reads the FFT sea (or
        // the oracle reads it too).
        assert!(*rms > 0.25 * rms_max, "{filter:?} {label}: rms {rms:e} below the floor {:e}", 0.25 * rms_max);
        assert!(*failed < 0.02, "{filter:?} {label}: {failed} did not converge");
    }
}

// Measured (open ocean, Hs 3.4 m, t = 1e4 s, 150 points): bilinear rms 3.8 cm, max 14.5 cm;
// bicubic rms 5.6 mm, max 1.8 cm. The inversion itself converges to 1e-4 m; what remains
// is the reconstruction of band 0's shortest waves (5 samples a wavelength at its ring's
// outer edge).
const RMS_BILINEAR: f64 = 0.08;
const MAX_BILINEAR: f64 = 0.3;
const RMS_BICUBIC: f64 = 0.012;
const MAX_BICUBIC: f64 = 0.04;

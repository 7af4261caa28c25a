//! Water height under a world point: inverting the horizontal displacement.
//!
//! The sea moves the surface point that started at `s` to `s + D_xy(s)` and lifts it by
//! `h(s)`. The height under a world point `P` is therefore `h(s)` for the `s` that solves
//! `F(s) = s + D_xy(s) - P = 0`. Two solvers, both returning their residual `|F(s)|`:
//!
//! - [`HeightMethod::FixedPoint`]: the talk's `GetWaterHeightAtPoint`, `s <- P - D_xy(s)`
//!   from `D = 0`, a fixed number of times (the last evaluation also reads the derivatives,
//!   to tell a fold). It contracts only where the displacement's
//!   derivatives are small (`|dD/ds| < 1`), so it slows down, then stops converging, as the
//!   sea approaches folding.
//! - [`HeightMethod::Newton`]: Newton's method with the Jacobian `I + dD/ds` of the map,
//!   started at `s = P` (its first step is the fixed point's, corrected by the Jacobian),
//!   safeguarded by a backtracking line search on `|F|`; where the Jacobian is near
//!   singular (the crest of a sea at the edge of folding) the step keeps Newton's direction,
//!   cut to at most 64 residuals long, and on or past a fold it is the fixed point's
//!   direction, shortened by the same search. It converges near folds where the fixed
//!   point does not. (Until 2026-12-24 every near-singular step was the fixed point's,
//!   which barely contracts there: at `lambda a k = 0.9995` a query starting on a crest
//!   was still 0.2 mm off after 60 iterations; it now converges in at most 6, tested.)
//!
//! The FFT sea gives the Jacobian of its own reconstruction ([`crate::sea::sample`]), the
//! exact derivative of the function being inverted, so a sea that computes only the
//! displacement fields inverts exactly as one that computes all eight. The oracle gives its
//! exact analytic derivatives.
//!
//! Past folding (`det(I + dD/ds) <= 0`, an overhanging surface) the height is not a function
//! of `P`: a root found there is reported as [`QueryStatus::Folded`], never as converged.

/// A displaced surface: horizontal and vertical displacement and its derivatives at an
/// undisplaced point. Implemented by the FFT sea and by the direct-sum oracle.
pub trait DisplacedSurface {
    /// `(Dx, Dy, h)` at the undisplaced point `(x, y)`, and the Jacobian of the horizontal
    /// displacement `[dDx/dx, dDx/dy, dDy/dx, dDy/dy]`.
    fn displacement_and_jacobian(&self, x: f64, y: f64) -> ([f64; 3], [f64; 4]);

    /// `(Dx, Dy, h)` alone (may be cheaper).
    fn displacement(&self, x: f64, y: f64) -> [f64; 3] {
        self.displacement_and_jacobian(x, y).0
    }

    /// [`Self::displacement_and_jacobian`] of [`LANES`] points at once, each answer bit for bit
    /// the one a single call gives: what the batched Newton ([`newton_batch`]) evaluates.
    /// The default calls the single-point method for each; the FFT sea's sampler interleaves
    /// the points so that their independent chains overlap.
    fn displacement_and_jacobian_lanes(&self, s: &[[f64; 2]; LANES], out: &mut [([f64; 3], [f64; 4]); LANES]) {
        for (o, p) in out.iter_mut().zip(s) {
            *o = self.displacement_and_jacobian(p[0], p[1]);
        }
    }
}

/// Points a batched query evaluates together ([`DisplacedSurface::displacement_and_jacobian_lanes`]).
pub const LANES: usize = 8;

/// How to invert the displacement.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum HeightMethod {
    /// The talk's fixed-point iteration.
    FixedPoint {
        /// Iterations (at least 1).
        iterations: u32,
        /// Residual below which the answer counts as converged, m.
        tolerance_m: f64,
    },
    /// Safeguarded Newton.
    Newton {
        /// Iteration limit.
        max_iterations: u32,
        /// Residual at which to stop, m.
        tolerance_m: f64,
    },
}

impl HeightMethod {
    /// The talk's fixed point with `iterations` steps and a 1 mm tolerance.
    pub fn fixed_point(iterations: u32) -> Self {
        HeightMethod::FixedPoint { iterations, tolerance_m: 1e-3 }
    }

    /// Newton to 0.1 mm within 12 iterations.
    pub fn robust() -> Self {
        HeightMethod::Newton { max_iterations: 12, tolerance_m: 1e-4 }
    }
}

/// Outcome of a height query.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum QueryStatus {
    /// Residual within tolerance on an unfolded surface.
    Converged,
    /// Residual still above tolerance.
    NotConverged,
    /// A root was found where the surface folds over (`det(I + dD/ds) <= 0`).
    Folded,
}

/// A height query's answer.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HeightQuery {
    /// Water height under the point, m (finite whenever the inputs are).
    pub height_m: f64,
    /// `|s + D_xy(s) - P|`, m.
    pub residual_m: f64,
    /// The undisplaced point `s`.
    pub source: [f64; 2],
    /// Iterations taken.
    pub iterations: u32,
    /// Displacement evaluations made (the cost).
    pub evaluations: u32,
    /// Whether to trust it.
    pub status: QueryStatus,
}

impl HeightQuery {
    /// True when the status is [`QueryStatus::Converged`].
    pub fn converged(&self) -> bool {
        self.status == QueryStatus::Converged
    }
}

/// `F(s) = s + D_xy(s) - P` and `|F|^2` (the search compares squares: no `hypot` call,
/// and `|F|` itself is taken once, for the answer).
#[inline(always)]
fn residual(s: [f64; 2], d: [f64; 3], p: [f64; 2]) -> ([f64; 2], f64) {
    let f = [s[0] + d[0] - p[0], s[1] + d[1] - p[1]];
    (f, f[0] * f[0] + f[1] * f[1])
}

/// The water height under `(x, y)` on `surface`.
pub fn height_at(surface: &impl DisplacedSurface, x: f64, y: f64, method: HeightMethod) -> HeightQuery {
    match method {
        HeightMethod::FixedPoint { iterations, tolerance_m } => {
            fixed_point(surface, [x, y], iterations.max(1), tolerance_m)
        }
        HeightMethod::Newton { max_iterations, tolerance_m } => newton(surface, [x, y], max_iterations, tolerance_m),
    }
}

fn fixed_point(surface: &impl DisplacedSurface, p: [f64; 2], iterations: u32, tol: f64) -> HeightQuery {
    let mut d = [0.0; 3];
    for _ in 1..iterations {
        d = surface.displacement(p[0] - d[0], p[1] - d[1]);
    }
    // The last step also reads the derivatives, so a root on a fold is not called converged.
    let s = [p[0] - d[0], p[1] - d[1]];
    let (d, jac) = surface.displacement_and_jacobian(s[0], s[1]);
    let (_, r2) = residual(s, d, p);
    let status = status(r2, tol * tol, jac);
    HeightQuery { height_m: d[2], residual_m: r2.sqrt(), source: s, iterations, evaluations: iterations, status }
}

/// The Newton step `(I + J) step = -F`, `J = [[a - 1, b], [c, e - 1]]`. Near a fold
/// (`0 < det <= 1e-3`, a crest at the edge of folding) the step is as long as `1 / det`
/// makes it, so it keeps its direction (still downhill for `|F|^2`) and is cut to at most
/// [`NEAR_FOLD_STEP`] times `|F|`, which the line search shortens. On or past a fold
/// (`det <= 0`, where Newton's direction may go uphill) it is the fixed point's `-F`.
#[inline(always)]
fn newton_step(jac: [f64; 4], f: [f64; 2]) -> [f64; 2] {
    let (a, b, c, e) = (1.0 + jac[0], jac[1], jac[2], 1.0 + jac[3]);
    let det = a * e - b * c;
    if det > 0.0 {
        let step = [-(e * f[0] - b * f[1]) / det, -(a * f[1] - c * f[0]) / det];
        if det > 1e-3 {
            return step;
        }
        let (len2, cap2) =
            (step[0] * step[0] + step[1] * step[1], NEAR_FOLD_STEP * NEAR_FOLD_STEP * (f[0] * f[0] + f[1] * f[1]));
        if len2 <= cap2 {
            return step;
        }
        let scale = (cap2 / len2).sqrt();
        if scale.is_finite() {
            return [step[0] * scale, step[1] * scale];
        }
    }
    [-f[0], -f[1]]
}

/// The longest near-fold Newton step, in multiples of the residual `|F|`: the line search
/// then tries steps from this down to `MIN_ALPHA` of it, one residual long (the fixed
/// point's step).
const NEAR_FOLD_STEP: f64 = 64.0;

/// The shortest step the backtracking line search tries, as a fraction of the full one.
const MIN_ALPHA: f64 = 1.0 / 64.0;

fn newton(surface: &impl DisplacedSurface, p: [f64; 2], max_iterations: u32, tol: f64) -> HeightQuery {
    let tol2 = tol * tol;
    let mut s = p;
    let (mut d, mut jac) = surface.displacement_and_jacobian(s[0], s[1]);
    let (mut f, mut r2) = residual(s, d, p);
    let mut evaluations = 1;
    let mut iterations = 0;
    while r2 > tol2 && iterations < max_iterations {
        iterations += 1;
        let step = newton_step(jac, f);
        let mut alpha = 1.0;
        let mut accepted = false;
        while alpha >= MIN_ALPHA {
            let t = [s[0] + alpha * step[0], s[1] + alpha * step[1]];
            let (dt, jt) = surface.displacement_and_jacobian(t[0], t[1]);
            evaluations += 1;
            let (ft, rt2) = residual(t, dt, p);
            if rt2 < r2 {
                (s, d, jac, f, r2) = (t, dt, jt, ft, rt2);
                accepted = true;
                break;
            }
            alpha *= 0.5;
        }
        if !accepted {
            break;
        }
    }
    let status = status(r2, tol2, jac);
    HeightQuery { height_m: d[2], residual_m: r2.sqrt(), source: s, iterations, evaluations, status }
}

/// The safeguarded Newton query of every point `(xs[i], ys[i])`, into `out[i]`: each answer
/// bit for bit the one [`height_at`] gives with [`HeightMethod::Newton`], whatever the batch
/// or the point's place in it.
///
/// [`LANES`] points are in flight at once, each with its own state (the iterate, the step, the
/// line search's fraction); every round evaluates the surface at each lane's next trial point
/// in one call ([`DisplacedSurface::displacement_and_jacobian_lanes`]), and a lane whose query
/// is done takes the next point of the batch, so lanes never wait for the slowest query of a
/// group. The arithmetic of each query is the single-point method's, in the same order.
///
/// # Panics
///
/// If the slices differ in length.
pub fn newton_batch(
    surface: &impl DisplacedSurface,
    xs: &[f64],
    ys: &[f64],
    max_iterations: u32,
    tol: f64,
    out: &mut [HeightQuery],
) {
    assert!(xs.len() == ys.len() && ys.len() == out.len(), "newton_batch: slices of different lengths");
    #[derive(Clone, Copy)]
    struct Lane {
        /// The point's index; `usize::MAX` for an idle lane.
        index: usize,
        p: [f64; 2],
        s: [f64; 2],
        d: [f64; 3],
        jac: [f64; 4],
        f: [f64; 2],
        r2: f64,
        step: [f64; 2],
        alpha: f64,
        iterations: u32,
        evaluations: u32,
        /// False until the start point's evaluation is in.
        started: bool,
    }
    const IDLE: usize = usize::MAX;
    let idle = Lane {
        index: IDLE,
        p: [0.0; 2],
        s: [0.0; 2],
        d: [0.0; 3],
        jac: [0.0; 4],
        f: [0.0; 2],
        r2: 0.0,
        step: [0.0; 2],
        alpha: 1.0,
        iterations: 0,
        evaluations: 0,
        started: false,
    };
    let tol2 = tol * tol;
    let mut lanes = [idle; LANES];
    let mut trial = [[0.0f64; 2]; LANES];
    let mut values = [([0.0f64; 3], [0.0f64; 4]); LANES];
    let mut next = 0;
    let mut busy = 0;
    // A lane that takes point `i` evaluates it first (the start `s = P`).
    let take = |lane: &mut Lane, trial: &mut [f64; 2], next: &mut usize| -> bool {
        if *next == xs.len() {
            *lane = idle;
            return false;
        }
        let p = [xs[*next], ys[*next]];
        *lane = Lane { index: *next, p, s: p, ..idle };
        *trial = p;
        *next += 1;
        true
    };
    for (lane, t) in lanes.iter_mut().zip(trial.iter_mut()) {
        busy += usize::from(take(lane, t, &mut next));
    }
    let finish = |l: &Lane| HeightQuery {
        height_m: l.d[2],
        residual_m: l.r2.sqrt(),
        source: l.s,
        iterations: l.iterations,
        evaluations: l.evaluations,
        status: status(l.r2, tol2, l.jac),
    };
    while busy > 0 {
        surface.displacement_and_jacobian_lanes(&trial, &mut values);
        for ((lane, t), &(dt, jt)) in lanes.iter_mut().zip(trial.iter_mut()).zip(&values) {
            if lane.index == IDLE {
                continue;
            }
            lane.evaluations += 1;
            let (ft, rt2) = residual(*t, dt, lane.p);
            // Where the scalar method would go next: a new Newton step, a shorter trial of
            // the same step, or the end.
            let search = if !lane.started {
                (lane.started, lane.d, lane.jac, lane.f, lane.r2) = (true, dt, jt, ft, rt2);
                false
            } else if rt2 < lane.r2 {
                (lane.s, lane.d, lane.jac, lane.f, lane.r2) = (*t, dt, jt, ft, rt2);
                false
            } else {
                lane.alpha *= 0.5;
                true
            };
            let more = if search {
                lane.alpha >= MIN_ALPHA
            } else if lane.r2 > tol2 && lane.iterations < max_iterations {
                lane.iterations += 1;
                lane.step = newton_step(lane.jac, lane.f);
                lane.alpha = 1.0;
                true
            } else {
                false
            };
            if more {
                *t = [lane.s[0] + lane.alpha * lane.step[0], lane.s[1] + lane.alpha * lane.step[1]];
            } else {
                out[lane.index] = finish(lane);
                if !take(lane, t, &mut next) {
                    busy -= 1;
                }
            }
        }
    }
}

/// `det(I + J)` of a Jacobian `[dDx/dx, dDx/dy, dDy/dx, dDy/dy]`: negative or zero where the
/// surface folds.
pub fn fold_determinant(jac: [f64; 4]) -> f64 {
    (1.0 + jac[0]) * (1.0 + jac[3]) - jac[1] * jac[2]
}

/// The status of a query with squared residual `r2` against the squared tolerance `tol2`.
fn status(r2: f64, tol2: f64, jac: [f64; 4]) -> QueryStatus {
    if r2 > tol2 || !r2.is_finite() {
        QueryStatus::NotConverged
    } else if fold_determinant(jac) <= 0.0 {
        QueryStatus::Folded
    } else {
        QueryStatus::Converged
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A Gerstner-like analytic surface: h = A cos(k x), Dx = -lambda A sin(k x).
    struct Trochoid {
        a: f64,
        k: f64,
        lambda: f64,
    }

    impl DisplacedSurface for Trochoid {
        fn displacement_and_jacobian(&self, x: f64, _y: f64) -> ([f64; 3], [f64; 4]) {
            let (s, c) = (self.k * x).sin_cos();
            let dx = -self.lambda * self.a * s;
            ([dx, 0.0, self.a * c], [-self.lambda * self.a * self.k * c, 0.0, 0.0, 0.0])
        }
    }

    /// An oblique Gerstner wave travelling along `(cos dir, sin dir)`: both displacement
    /// components, both slopes and the Jacobian's cross terms are non-zero.
    struct Oblique {
        a: f64,
        k: f64,
        lambda: f64,
        dir: f64,
    }

    impl DisplacedSurface for Oblique {
        fn displacement_and_jacobian(&self, x: f64, y: f64) -> ([f64; 3], [f64; 4]) {
            let (uy, ux) = self.dir.sin_cos();
            let (s, c) = (self.k * (ux * x + uy * y)).sin_cos();
            let d = -self.lambda * self.a * s;
            let j = -self.lambda * self.a * self.k * c;
            ([d * ux, d * uy, self.a * c], [j * ux * ux, j * ux * uy, j * uy * ux, j * uy * uy])
        }
    }

    /// The oblique wave's exact inverse at `(x, y)`, worked apart from the code: along the
    /// wave the map is `u + D(u)` in one variable, increasing while `lambda a k < 1`, solved
    /// by bisection, and across it nothing moves. The source and the height.
    fn oblique_inverse(w: &Oblique, x: f64, y: f64) -> ([f64; 2], f64) {
        let (uy, ux) = w.dir.sin_cos();
        let u = ux * x + uy * y;
        let (mut lo, mut hi) = (u - 2.0 * w.a, u + 2.0 * w.a);
        for _ in 0..200 {
            let mid = 0.5 * (lo + hi);
            if mid - w.lambda * w.a * (w.k * mid).sin() < u {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        let us = 0.5 * (lo + hi);
        let push = w.lambda * w.a * (w.k * us).sin();
        ([x + push * ux, y + push * uy], w.a * (w.k * us).cos())
    }

    /// Against the oblique wave's exact inverse, worked apart from the code: along the wave
    /// the map is `u + D(u)` in one variable, solved by bisection, and across it nothing
    /// moves. Every converged answer is within its tolerance, and every answer within it
    /// (off a fold) is called converged, for the fixed point at 1 to 4 iterations too.
    #[test]
    fn both_methods_invert_an_oblique_wave_in_two_dimensions() {
        let w = Oblique { a: 1.2, k: 0.25, lambda: 1.0, dir: 0.6 }; // lambda a k = 0.3
        let exact = |x: f64, y: f64| oblique_inverse(&w, x, y);
        let (mut within, mut outside) = (0, 0);
        for i in 0..15 {
            for j in 0..15 {
                let (x, y) = (i as f64 * 2.31 - 17.0, j as f64 * 1.93 - 11.0);
                let (source, height) = exact(x, y);
                let nw = height_at(&w, x, y, HeightMethod::Newton { max_iterations: 30, tolerance_m: 1e-9 });
                // Newton's quadratic convergence: a step off the true Jacobian still gets
                // there through the line search, but in more iterations.
                assert!(nw.converged() && nw.iterations <= 5, "({x}, {y}): {nw:?}");
                assert!((nw.height_m - height).abs() < 1e-6, "({x}, {y}): {} against {height}", nw.height_m);
                for a in 0..2 {
                    assert!(
                        (nw.source[a] - source[a]).abs() < 1e-6,
                        "({x}, {y}): source {:?} against {source:?}",
                        nw.source
                    );
                }
                let tol = 1e-3;
                for iterations in 1..=4 {
                    let fp = height_at(&w, x, y, HeightMethod::FixedPoint { iterations, tolerance_m: tol });
                    let d = w.displacement(fp.source[0], fp.source[1]);
                    let r = (fp.source[0] + d[0] - x).hypot(fp.source[1] + d[1] - y);
                    assert!((fp.residual_m - r).abs() < 1e-12, "({x}, {y}): residual {} against {r}", fp.residual_m);
                    assert_eq!(fp.converged(), r <= tol, "({x}, {y}), {iterations} iterations: {fp:?}");
                    if r <= tol {
                        within += 1;
                    } else if r < 0.04 {
                        outside += 1; // between the tolerance and sqrt(2 tolerance)
                    }
                }
            }
        }
        // Both sides of the tolerance are tried (71 and 370 of the 900 answers when written).
        assert!(within > 40 && outside > 200, "{within} fixed-point answers within 1 mm, {outside} within 4 cm");
    }

    /// The step, branch by branch: Newton's exactly where `det(I + J) > 1e-3`; Newton's
    /// direction cut to 64 residuals where `0 < det <= 1e-3` and the step is longer (uncut
    /// where it is not); the fixed point's `-F` where `det <= 0`, exactly zero included.
    #[test]
    fn the_newton_step_by_determinant() {
        let f = [0.5, -0.25];
        let norm = |v: [f64; 2]| v[0].hypot(v[1]);
        // J = [[-0.5, 0.25], [0.125, -0.75]]: I + J = [[0.5, 0.25], [0.125, 0.25]], det 3/32.
        let s = newton_step([-0.5, 0.25, 0.125, -0.75], f);
        let back = [0.5 * s[0] + 0.25 * s[1], 0.125 * s[0] + 0.25 * s[1]];
        assert!((back[0] + f[0]).abs() < 1e-15 && (back[1] + f[1]).abs() < 1e-15, "{s:?}");
        // I + J = diag(2^-12, 1): det 2^-12, Newton's step 4096 F_x long along x, cut.
        let tiny = 1.0 / 4096.0;
        let s = newton_step([tiny - 1.0, 0.0, 0.0, 0.0], f);
        assert!((norm(s) - 64.0 * norm(f)).abs() < 1e-12, "{s:?}");
        assert!(s[0] < 0.0 && s[1] > 0.0 && s[0].abs() > 100.0 * s[1].abs(), "not Newton's direction: {s:?}");
        // The same determinant, a residual almost all along y: Newton's step is short, uncut.
        let g = [1e-6, -0.25];
        let s = newton_step([tiny - 1.0, 0.0, 0.0, 0.0], g);
        assert_eq!(s, [-1e-6 * 4096.0, 0.25]);
        // det exactly 0 (I + J = diag(0, 1)) and negative: the fixed point's step.
        assert_eq!(newton_step([-1.0, 0.0, 0.0, 0.0], f), [-0.5, 0.25]);
        assert_eq!(newton_step([-1.5, 0.0, 0.0, 0.0], f), [-0.5, 0.25]);
    }

    /// At the edge of folding (an oblique wave with `lambda a k = 0.9995`, so `det(I + J)`
    /// falls to 5e-4 on its crests): where a query starts on a crest the Newton step gives
    /// way to the fixed point's direction, full steps overshoot and the line search
    /// shortens them, and every query still reaches the exact inverse.
    #[test]
    fn newton_inverts_an_oblique_wave_at_the_edge_of_folding() {
        let w = Oblique { a: 1.0, k: 0.9995, lambda: 1.0, dir: 0.6 };
        let (uy, ux) = w.dir.sin_cos();
        let crest = std::f64::consts::TAU / w.k;
        let (mut on_crest, mut backtracked, mut most) = (0, 0, 0);
        for i in 0..120 {
            // Along the wave: on and near the crest lines (`u` a whole number of wavelengths,
            // give or take up to 4 cm), and between them; across it, anywhere.
            let u =
                if i % 2 == 0 { (i / 2 % 5) as f64 * crest + (i as f64 * 0.37).sin() * 0.04 } else { i as f64 * 0.173 };
            let v = i as f64 * 0.61 - 30.0;
            let (x, y) = (u * ux - v * uy, u * uy + v * ux);
            let (_, jac) = w.displacement_and_jacobian(x, y);
            on_crest += usize::from(fold_determinant(jac) <= 1e-3);
            let q = height_at(&w, x, y, HeightMethod::Newton { max_iterations: 60, tolerance_m: 1e-9 });
            assert!(q.converged(), "({x}, {y}): {q:?}");
            let (source, height) = oblique_inverse(&w, x, y);
            assert!((q.height_m - height).abs() < 1e-6, "({x}, {y}): {} against {height}", q.height_m);
            for a in 0..2 {
                assert!((q.source[a] - source[a]).abs() < 1e-5, "({x}, {y}): {:?} against {source:?}", q.source);
            }
            backtracked += usize::from(q.evaluations > q.iterations + 1);
            most = most.max(q.iterations);
        }
        assert!(on_crest >= 20, "{on_crest} starts on a crest");
        assert!(backtracked >= 20, "{backtracked} queries backtracked");
        assert!(most <= 8, "a query took {most} iterations");
        println!("{on_crest} starts on a crest, {backtracked} backtracked, at most {most} iterations");
    }

    #[test]
    fn both_methods_invert_a_mild_trochoid() {
        let t = Trochoid { a: 1.0, k: 0.1, lambda: 1.0 }; // ak = 0.1
        for i in 0..50 {
            let x = i as f64 * 1.37;
            let fp = height_at(&t, x, 0.0, HeightMethod::FixedPoint { iterations: 8, tolerance_m: 1e-6 });
            let nw = height_at(&t, x, 0.0, HeightMethod::robust());
            assert!(fp.converged() && nw.converged(), "{fp:?} {nw:?}");
            // Check by forward mapping: s + Dx(s) = x.
            let d = t.displacement(nw.source[0], 0.0);
            assert!((nw.source[0] + d[0] - x).abs() < 1e-4);
            assert!((fp.height_m - nw.height_m).abs() < 1e-5);
        }
    }

    #[test]
    fn newton_converges_near_folds_where_fixed_point_does_not() {
        let t = Trochoid { a: 1.0, k: 0.95, lambda: 1.0 }; // lambda a k = 0.95: close to folding
        let (mut fp_ok, mut nw_ok) = (0, 0);
        for i in 0..100 {
            let x = i as f64 * 0.0661;
            fp_ok +=
                height_at(&t, x, 0.0, HeightMethod::FixedPoint { iterations: 8, tolerance_m: 1e-4 }).converged() as u32;
            nw_ok += height_at(&t, x, 0.0, HeightMethod::robust()).converged() as u32;
        }
        assert_eq!(nw_ok, 100, "Newton converged at {nw_ok} of 100 points");
        assert!(fp_ok < 90, "fixed point converged at {fp_ok} of 100 points near a fold");
    }

    #[test]
    fn past_folding_nothing_is_reported_converged_on_the_overhang() {
        let t = Trochoid { a: 1.0, k: 1.5, lambda: 1.0 }; // lambda a k = 1.5: folded crests
        for i in 0..200 {
            let x = i as f64 * 0.0211;
            for m in [HeightMethod::robust(), HeightMethod::fixed_point(8)] {
                let q = height_at(&t, x, 0.0, m);
                assert!(q.height_m.is_finite() && q.residual_m.is_finite());
                if q.converged() {
                    let jx = 1.0 - 1.5 * (t.k * q.source[0]).cos();
                    assert!(jx > 0.0, "{m:?} reported a converged root on the overhang: {q:?}");
                }
            }
        }
    }

    #[test]
    fn the_batch_answers_each_point_as_the_single_query_does() {
        // Mild, near a fold and past folding, with points the search must backtrack at;
        // odd batch lengths leave lanes idle at the tail; NaN and infinite points are
        // answered (not converged) without disturbing their neighbours.
        type Key = (u64, u64, [u64; 2], u32, u32, QueryStatus);
        let key = |q: &HeightQuery| -> Key {
            (
                q.height_m.to_bits(),
                q.residual_m.to_bits(),
                q.source.map(f64::to_bits),
                q.iterations,
                q.evaluations,
                q.status,
            )
        };
        fn check<S: DisplacedSurface>(t: &S, k: f64, key: impl Fn(&HeightQuery) -> Key) {
            let mut xs: Vec<f64> = (0..61).map(|i| i as f64 * 0.0913 - 1.0).collect();
            xs.extend([f64::NAN, f64::INFINITY, 1e300, -0.0]);
            let ys: Vec<f64> = xs.iter().map(|x| 0.3 * x).collect();
            for len in [0, 1, 7, 8, 9, xs.len()] {
                for (iters, tol) in [(12, 1e-4), (3, 1e-9), (0, 1e-4)] {
                    let blank = height_at(t, 0.0, 0.0, HeightMethod::robust());
                    let mut out = vec![blank; len];
                    newton_batch(t, &xs[..len], &ys[..len], iters, tol, &mut out);
                    let mut statuses = std::collections::BTreeSet::new();
                    for i in 0..len {
                        let m = HeightMethod::Newton { max_iterations: iters, tolerance_m: tol };
                        let want = height_at(t, xs[i], ys[i], m);
                        assert_eq!(key(&out[i]), key(&want), "k {k}, point {i} of {len}: {:?} vs {want:?}", out[i]);
                        statuses.insert(format!("{:?}", want.status));
                    }
                    if len == xs.len() && iters == 12 && k == 1.5 {
                        assert_eq!(statuses.len(), 3, "past folding every outcome occurs: {statuses:?}");
                    }
                }
            }
        }
        for k in [0.1, 0.95, 1.5] {
            check(&Trochoid { a: 1.0, k, lambda: 1.0 }, k, key);
            // Oblique, so both components and the cross terms of every lane's step count;
            // at 0.9995 the near-fold step is taken.
            check(&Oblique { a: 1.0, k, lambda: 1.0, dir: 0.6 }, k, key);
        }
        check(&Oblique { a: 1.0, k: 0.9995, lambda: 1.0, dir: 0.6 }, 0.9995, key);
    }
}

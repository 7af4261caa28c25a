//! Eigen-decomposition of a real symmetric 3x3 matrix.
//!
//! The method is the iterative one (as in Eberly's "A Robust Eigensolver for 3x3
//! Symmetric Matrices"), written here from the textbook math (Golub & Van Loan,
//! section 8.3): scale the matrix by its largest entry, reduce it to tridiagonal
//! form with one Householder reflection, then run implicit-shift QR steps (a
//! Wilkinson shift, a Givens rotation and one bulge-chasing rotation) until an
//! off-diagonal entry is negligible; the remaining 2x2 block is diagonalised
//! exactly by one Jacobi rotation. Every transform is orthogonal and accumulated,
//! so the eigenvectors are orthonormal to rounding even for repeated eigenvalues.

/// Eigenvalues in ascending order and the matching unit eigenvectors.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SymmetricEigen3 {
    /// Eigenvalues, `values[0] <= values[1] <= values[2]`.
    pub values: [f64; 3],
    /// `vectors[i]` is the unit eigenvector of `values[i]`; together a right-handed
    /// orthonormal basis.
    pub vectors: [[f64; 3]; 3],
}

type M3 = [[f64; 3]; 3];

const IDENTITY: M3 = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
/// Safety stop; Wilkinson-shift QR converges in a handful of steps.
const MAX_QR_STEPS: usize = 64;
/// The rounding noise of an entry, relative to the matrix's Frobenius norm (which the
/// rotations keep). The rotations update the whole matrix, each entry as a sum of products
/// of entries, so an off-diagonal entry that has converged stays at about `EPSILON` times
/// the norm instead of falling to zero: 1.2 `EPSILON` times it in the slowest of
/// `tests::the_shifted_qr_deflates_in_a_handful_of_steps`' matrices, where the textbook test
/// relative to its diagonal neighbours (one of them 2.6e-5) never passed, and the QR steps,
/// shifted towards the eigenvalue already found, took 55 steps to deflate the other entry.
/// Setting such an entry to zero perturbs the matrix by its own rounding: the backward
/// error the method has anyway. (It subsumes the neighbours' test: `EPSILON (|t_ii| +
/// |t_jj|)` is at most `sqrt(2) EPSILON` times the norm.)
const NOISE: f64 = 4.0 * f64::EPSILON;

/// Eigen-decomposition of the symmetric matrix `a` (only the upper triangle is
/// read). Returns `None` if an entry is not finite.
pub fn symmetric_eigen3(a: &M3) -> Option<SymmetricEigen3> {
    let (mut t, scale) = scaled(a)?;
    if scale == 0.0 {
        return Some(SymmetricEigen3 { values: [0.0; 3], vectors: IDENTITY });
    }
    let mut v = householder(&mut t);
    diagonalize_tridiagonal(&mut t, &mut v);
    Some(sorted([t[0][0] * scale, t[1][1] * scale, t[2][2] * scale], &v))
}

/// The symmetric matrix of `a`'s upper triangle divided by its largest entry, and that
/// entry's magnitude (0 for the zero matrix, which is returned as it is); `None` if an entry
/// is not finite.
fn scaled(a: &M3) -> Option<(M3, f64)> {
    let upper = [a[0][0], a[0][1], a[0][2], a[1][1], a[1][2], a[2][2]];
    if upper.iter().any(|x| !x.is_finite()) {
        return None;
    }
    let scale = upper.iter().fold(0.0_f64, |m, x| m.max(x.abs()));
    if scale == 0.0 {
        return Some((*a, 0.0));
    }
    let s = |x: f64| x / scale;
    let t = [
        [s(a[0][0]), s(a[0][1]), s(a[0][2])],
        [s(a[0][1]), s(a[1][1]), s(a[1][2])],
        [s(a[0][2]), s(a[1][2]), s(a[2][2])],
    ];
    Some((t, scale))
}

/// Replaces `t` by `H t H` (tridiagonal) and returns `H`, a reflection in the (1, 2)
/// plane that zeroes entry (0, 2).
fn householder(t: &mut M3) -> M3 {
    let (b, c) = (t[0][1], t[0][2]);
    if c == 0.0 {
        return IDENTITY;
    }
    let len = b.hypot(c);
    let (cs, sn) = (b / len, c / len);
    let h = [[1.0, 0.0, 0.0], [0.0, cs, sn], [0.0, sn, -cs]];
    *t = mul(&mul(&h, t), &h);
    t[0][2] = 0.0;
    t[2][0] = 0.0;
    h
}

/// Diagonalises the tridiagonal `t`, accumulating the rotations into `v`; returns the QR
/// steps it took.
fn diagonalize_tridiagonal(t: &mut M3, v: &mut M3) -> usize {
    let floor = NOISE * t.iter().flatten().map(|x| x * x).sum::<f64>().sqrt();
    for steps in 0..MAX_QR_STEPS {
        let top = negligible(t, 0, 1, floor);
        let bottom = negligible(t, 1, 2, floor);
        match (top, bottom) {
            (true, true) => return steps,
            (true, false) => {
                jacobi(t, v, 1, 2);
                return steps;
            }
            (false, true) => {
                jacobi(t, v, 0, 1);
                return steps;
            }
            (false, false) => qr_step(t, v),
        }
    }
    MAX_QR_STEPS
}

/// Whether the off-diagonal entry (i, j) is at most `floor`, the matrix's rounding noise
/// ([`NOISE`] times its norm); it is then set to exactly zero.
fn negligible(t: &mut M3, i: usize, j: usize, floor: f64) -> bool {
    let small = t[i][j].abs() <= floor;
    if small {
        t[i][j] = 0.0;
        t[j][i] = 0.0;
    }
    small
}

/// One implicit symmetric QR step with a Wilkinson shift on the tridiagonal `t`.
fn qr_step(t: &mut M3, v: &mut M3) {
    let mu = wilkinson_shift(t[1][1], t[1][2], t[2][2]);
    let (cs, sn) = givens(t[0][0] - mu, t[0][1]);
    rotate(t, v, 0, 1, cs, sn);
    let (cs, sn) = givens(t[1][0], t[2][0]);
    rotate(t, v, 1, 2, cs, sn);
    t[0][2] = 0.0;
    t[2][0] = 0.0;
}

/// The Wilkinson shift of the trailing block `[a b; b c]`: its eigenvalue nearer `c` (the
/// form without cancellation, as in Golub & Van Loan). `b` is not zero (the block would have
/// been deflated).
fn wilkinson_shift(a: f64, b: f64, c: f64) -> f64 {
    let d = 0.5 * (a - c);
    c - b * b / (d + d.signum() * d.hypot(b))
}

/// `(c, s)` with `[c -s; s c] [x; z] = [r; 0]`.
fn givens(x: f64, z: f64) -> (f64, f64) {
    let r = x.hypot(z);
    if r == 0.0 {
        (1.0, 0.0)
    } else {
        (x / r, -z / r)
    }
}

/// Exact diagonalisation of the 2x2 block in rows/columns `i`, `j`.
fn jacobi(t: &mut M3, v: &mut M3, i: usize, j: usize) {
    let (p, q, r) = (t[i][i], t[i][j], t[j][j]);
    let theta = (r - p) / (2.0 * q);
    let tan = theta.signum() / (theta.abs() + theta.hypot(1.0));
    let cs = 1.0 / tan.hypot(1.0);
    rotate(t, v, i, j, cs, tan * cs);
    t[i][j] = 0.0;
    t[j][i] = 0.0;
}

/// `t <- G^T t G`, `v <- v G` for the rotation `G` with `G[i][i] = G[j][j] = c`,
/// `G[i][j] = s`, `G[j][i] = -s`.
fn rotate(t: &mut M3, v: &mut M3, i: usize, j: usize, c: f64, s: f64) {
    for row in t.iter_mut().chain(v.iter_mut()) {
        let (x, y) = (row[i], row[j]);
        row[i] = c * x - s * y;
        row[j] = s * x + c * y;
    }
    let (ri, rj) = (t[i], t[j]);
    t[i] = [0, 1, 2].map(|k| c * ri[k] - s * rj[k]);
    t[j] = [0, 1, 2].map(|k| s * ri[k] + c * rj[k]);
}

fn mul(a: &M3, b: &M3) -> M3 {
    let mut m = [[0.0; 3]; 3];
    for (i, row) in m.iter_mut().enumerate() {
        for (j, x) in row.iter_mut().enumerate() {
            *x = (0..3).map(|k| a[i][k] * b[k][j]).sum();
        }
    }
    m
}

/// Sorts ascending, takes the columns of `v` as vectors and makes the basis right-handed.
fn sorted(values: [f64; 3], v: &M3) -> SymmetricEigen3 {
    let mut order = [0, 1, 2];
    order.sort_by(|&a, &b| values[a].total_cmp(&values[b]));
    let col = |k: usize| [v[0][k], v[1][k], v[2][k]];
    let mut vectors = order.map(col);
    let c = super::rotation::cross(vectors[0], vectors[1]);
    if super::rotation::dot(c, vectors[2]) < 0.0 {
        vectors[2] = vectors[2].map(|x| -x);
    }
    SymmetricEigen3 { values: order.map(|k| values[k]), vectors }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::buoyancy::rotation::{cross, dot, Quat};
    use crate::buoyancy::test_util::SplitMix64;

    /// Fixed seed for the random matrices.
    const SEED: u64 = 0x5EED_E16E;

    fn frobenius(a: &M3) -> f64 {
        a.iter().flatten().map(|x| x * x).sum::<f64>().sqrt()
    }

    /// Checks `A v = lambda v` to `tol * |A|` and orthonormality to 1e-14.
    fn check(a: &M3, tol: f64) {
        let e = symmetric_eigen3(a).expect("finite matrix");
        let scale = frobenius(a).max(f64::MIN_POSITIVE);
        for (lambda, v) in e.values.iter().zip(&e.vectors) {
            let av = [0, 1, 2].map(|i| dot(a[i], *v));
            let res = (0..3).map(|i| (av[i] - lambda * v[i]).powi(2)).sum::<f64>().sqrt() / scale;
            assert!(res <= tol, "|Av - lv|/|A| = {res:e}, allowed {tol:e}, A = {a:?}");
        }
        for i in 0..3 {
            for j in 0..3 {
                let want = if i == j { 1.0 } else { 0.0 };
                let err = (dot(e.vectors[i], e.vectors[j]) - want).abs();
                assert!(err <= 1e-14, "v{i}.v{j} off by {err:e}, allowed 1e-14");
            }
        }
        assert!(e.values[0] <= e.values[1] && e.values[1] <= e.values[2], "not sorted: {:?}", e.values);
        // A right-handed basis: v0 x v1 = v2 (not -v2).
        let handed = dot(cross(e.vectors[0], e.vectors[1]), e.vectors[2]);
        assert!((handed - 1.0).abs() <= 1e-14, "(v0 x v1).v2 = {handed}, want 1: a left-handed basis");
    }

    /// `R diag(d) R^T` for the rotation `q`.
    fn rotated_diag(d: [f64; 3], q: Quat) -> M3 {
        let cols = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]].map(|e| q.rotate(e));
        let mut a = [[0.0; 3]; 3];
        for (i, row) in a.iter_mut().enumerate() {
            for (j, x) in row.iter_mut().enumerate() {
                *x = (0..3).map(|k| cols[k][i] * d[k] * cols[k][j]).sum();
            }
        }
        a
    }

    #[test]
    fn random_symmetric_matrices() {
        let mut rng = SplitMix64(SEED);
        for _ in 0..2000 {
            let u = [0; 6].map(|_| rng.signed() * 10f64.powf(3.0 * rng.signed()));
            let a = [[u[0], u[1], u[2]], [u[1], u[3], u[4]], [u[2], u[4], u[5]]];
            check(&a, 1e-12);
        }
    }

    #[test]
    fn nearly_repeated_eigenvalues() {
        let q = Quat::from_axis_angle([0.6, 0.0, 0.8], 0.7);
        for d in [[1.0, 1.0 + 1e-12, 2.0], [1.0, 1.0, 1.0 + 1e-15], [-3.0, 5.0, 5.0 + 1e-13]] {
            let a = rotated_diag(d, q);
            check(&a, 1e-12);
            let e = symmetric_eigen3(&a).expect("finite");
            let err = (0..3).map(|i| (e.values[i] - d[i]).abs()).fold(0.0, f64::max);
            assert!(err < 1e-14 * 5.0, "eigenvalues off by {err:e}, allowed 5e-14");
        }
    }

    /// The module's claim: Wilkinson-shift QR deflates in a handful of steps (its convergence
    /// is cubic). Over 2,000 random matrices of graded entries and 2,000 of even ones, scaled
    /// as `symmetric_eigen3` scales them, the most steps taken is 5 in each (means 2.56 and
    /// 3.56); the bound is twice the most. Before [`NOISE`] the graded ones took up to 55
    /// (mean 2.85): an entry converged to rounding noise was never called negligible. A floor
    /// of `NOISE` divided by the norm instead of times it passes the graded ones (their norm
    /// is near 1) and takes 54 steps on the even ones. A wrong shift, or an entry never
    /// deflated, still gives the right answer within the 64-step cap, so only the count shows
    /// it.
    #[test]
    fn the_shifted_qr_deflates_in_a_handful_of_steps() {
        let mut rng = SplitMix64(SEED);
        // Graded entries (magnitudes over six decades) and even ones (all in [-1, 1]).
        for (grade, name) in [(3.0, "graded"), (0.0, "even")] {
            let (mut most, mut total) = (0, 0);
            for _ in 0..2000 {
                let u = [0; 6].map(|_| rng.signed() * 10f64.powf(grade * rng.signed()));
                let a = [[u[0], u[1], u[2]], [u[1], u[3], u[4]], [u[2], u[4], u[5]]];
                let (mut t, _) = scaled(&a).expect("finite");
                let mut v = householder(&mut t);
                let steps = diagonalize_tridiagonal(&mut t, &mut v);
                assert!(t[0][1] == 0.0 || t[1][2] == 0.0, "not deflated: {t:?}");
                most = most.max(steps);
                total += steps;
            }
            println!("QR steps, {name}: most {most}, mean {:.2}", total as f64 / 2000.0);
            assert!(most <= 10, "{name}: the shifted QR took {most} steps (the most measured is 5)");
        }
    }

    /// The shift is the trailing block's eigenvalue nearer its corner: a root of the block's
    /// characteristic polynomial `(a - mu)(c - mu) - b^2`, and no farther from `c` than the
    /// other root. (A shift that is not the eigenvalue still converges, only more slowly, so
    /// the step count above cannot tell most wrong shifts apart.)
    #[test]
    fn the_shift_is_the_trailing_blocks_eigenvalue_nearer_its_corner() {
        let mut rng = SplitMix64(SEED ^ 0xB10C);
        let mut blocks: Vec<[f64; 3]> = (0..2000).map(|_| [rng.signed(), rng.signed(), rng.signed()]).collect();
        blocks.extend([[0.5, 1.0, 0.5], [0.0, 2.0, 0.0], [1.0, 1e-9, -1.0], [-1.0, 1e-9, 1.0], [0.3, -0.7, 0.3]]);
        for [a, b, c] in blocks {
            let mu = wilkinson_shift(a, b, c);
            // The block's eigenvalues, by the mean and the half gap.
            let (mean, half) = (0.5 * (a + c), (0.25 * (a - c) * (a - c) + b * b).sqrt());
            let (lo, hi) = (mean - half, mean + half);
            let nearer = if (lo - c).abs() < (hi - c).abs() { lo } else { hi };
            let tie = ((lo - c).abs() - (hi - c).abs()).abs() <= 1e-12;
            let err = if tie { (mu - lo).abs().min((mu - hi).abs()) } else { (mu - nearer).abs() };
            assert!(err <= 1e-12, "block [{a} {b}; {b} {c}]: shift {mu}, eigenvalues {lo} and {hi}");
        }
    }

    #[test]
    fn zero_and_diagonal_and_non_finite() {
        let z = symmetric_eigen3(&[[0.0; 3]; 3]).expect("zero is fine");
        assert_eq!(z.values, [0.0; 3]);
        check(&[[0.0; 3]; 3], 0.0);
        let d = symmetric_eigen3(&[[3.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, 2.0]]).expect("diag");
        assert_eq!(d.values, [-1.0, 2.0, 3.0]);
        assert_eq!(d.vectors[0].map(f64::abs), [0.0, 1.0, 0.0]);
        assert!(symmetric_eigen3(&[[f64::NAN, 0.0, 0.0], [0.0; 3], [0.0; 3]]).is_none(), "NaN accepted");
        check(&[[1e-300, 1e-300, 0.0], [1e-300, 0.0, 1e-300], [0.0, 1e-300, 2e-300]], 1e-12);
    }
}

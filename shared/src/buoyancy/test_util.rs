//! Test-only helpers: a seeded SplitMix64 generator and a one-sided Jacobi SVD.

/// SplitMix64 (Steele, Lea and Flood 2014): tiny, seeded, deterministic.
pub(crate) struct SplitMix64(pub(crate) u64);

impl SplitMix64 {
    /// Next raw 64-bit output.
    pub(crate) fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in [0, 1).
    pub(crate) fn unit(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }

    /// Uniform in [-1, 1).
    pub(crate) fn signed(&mut self) -> f64 {
        2.0 * self.unit() - 1.0
    }
}

/// Right singular vector of the smallest singular value of the n x 3 matrix `rows`,
/// by one-sided (Hestenes) Jacobi: rotate column pairs until they are orthogonal.
pub(crate) fn smallest_right_singular_vector(rows: &[[f64; 3]]) -> [f64; 3] {
    let mut a = rows.to_vec();
    let mut v = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
    for _sweep in 0..60 {
        let mut rotated = false;
        for (p, q) in [(0, 1), (0, 2), (1, 2)] {
            let (mut al, mut be, mut ga) = (0.0, 0.0, 0.0);
            for r in &a {
                al += r[p] * r[p];
                be += r[q] * r[q];
                ga += r[p] * r[q];
            }
            if ga.abs() <= 1e-17 * (al * be).sqrt() || ga == 0.0 {
                continue;
            }
            rotated = true;
            let zeta = (be - al) / (2.0 * ga);
            let t = zeta.signum() / (zeta.abs() + zeta.hypot(1.0));
            let c = 1.0 / t.hypot(1.0);
            let s = c * t;
            for r in a.iter_mut().chain(v.iter_mut()) {
                let (x, y) = (r[p], r[q]);
                r[p] = c * x - s * y;
                r[q] = s * x + c * y;
            }
        }
        if !rotated {
            break;
        }
    }
    let norms = [0, 1, 2].map(|k| a.iter().map(|r| r[k] * r[k]).sum::<f64>());
    let k = (0..3).min_by(|&i, &j| norms[i].total_cmp(&norms[j])).unwrap_or(0);
    [v[0][k], v[1][k], v[2][k]]
}

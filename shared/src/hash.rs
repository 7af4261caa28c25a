//! Counter-based randomness: a Gaussian pair from a hash of (world seed, band, kx, ky).
//!
//! There is no random number generator state anywhere in Swell's sea: the draw for a wave
//! mode is a pure function of its key, so a field is identical whatever order, thread count
//! or machine generates it. The hash is the 64-bit finaliser of SplitMix64 (Steele, Lea and
//! Flood 2014) applied to the key's words in turn; the Gaussians come from Box–Muller
//! evaluated with the `libm` crate (a pure-Rust libm), so no platform maths library can
//! change a bit.

/// The SplitMix64 finaliser: a bijective avalanche mix of 64 bits.
#[inline]
pub fn mix64(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9e37_79b9_7f4a_7c15);
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

/// The hash of a wave mode's key; `stream` tells independent draws for one mode apart.
pub fn mode_hash(seed: u64, band: u32, m: i32, n: i32, stream: u32) -> u64 {
    let mut h = mix64(seed);
    h = mix64(h ^ ((band as u64) << 32 | stream as u64));
    h = mix64(h ^ ((m as u32 as u64) << 32 | n as u32 as u64));
    h
}

/// A uniform draw in `(0, 1]` from 64 random bits (53 of them used).
#[inline]
fn unit_open(bits: u64) -> f64 {
    ((bits >> 11) as f64 + 1.0) * (1.0 / (1u64 << 53) as f64)
}

/// Two independent standard normal draws for the mode `(m, n)` of `band`.
pub fn gaussian_pair(seed: u64, band: u32, m: i32, n: i32) -> (f64, f64) {
    let h = mode_hash(seed, band, m, n, 0);
    let u1 = unit_open(mix64(h ^ 0x5851_f42d_4c95_7f2d));
    let u2 = unit_open(mix64(h ^ 0x1405_7b7e_f767_814f));
    let r = libm::sqrt(-2.0 * libm::log(u1));
    let (s, c) = libm::sincos(std::f64::consts::TAU * u2);
    (r * c, r * s)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn draws_are_standard_normal() {
        let (mut sum, mut sum2, mut n) = (0.0, 0.0, 0.0);
        for m in -64..64 {
            for k in -64..64 {
                let (a, b) = gaussian_pair(7, 1, m, k);
                sum += a + b;
                sum2 += a * a + b * b;
                n += 2.0;
            }
        }
        let mean = sum / n;
        let var = sum2 / n - mean * mean;
        // 32768 draws: the standard error of the mean is 0.0055, of the variance 0.0078.
        assert!(mean.abs() < 0.03, "mean {mean}");
        assert!((var - 1.0).abs() < 0.04, "variance {var}");
    }

    #[test]
    fn keys_are_independent() {
        assert_ne!(gaussian_pair(1, 0, 3, 4), gaussian_pair(1, 0, 4, 3));
        assert_ne!(gaussian_pair(1, 0, 3, 4), gaussian_pair(1, 1, 3, 4));
        assert_ne!(gaussian_pair(1, 0, 3, 4), gaussian_pair(2, 0, 3, 4));
        assert_ne!(gaussian_pair(1, 0, -3, 4), gaussian_pair(1, 0, 3, 4));
        assert_eq!(gaussian_pair(9, 2, -5, 6), gaussian_pair(9, 2, -5, 6));
    }
}

/// A multiplicative hash of a ship id, for maps keyed by ids a server hands out itself
/// (never a peer's choice), so a keyed hash buys nothing there and costs a third of a
/// client's interest choice and its packed encode.
#[derive(Debug, Default, Clone, Copy)]
pub struct IdHasher(u64);

impl std::hash::Hasher for IdHasher {
    fn finish(&self) -> u64 {
        self.0
    }
    fn write(&mut self, bytes: &[u8]) {
        for &b in bytes {
            self.0 = (self.0 ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3);
        }
    }
    fn write_u32(&mut self, v: u32) {
        self.0 = (u64::from(v) ^ 0x9e37_79b9).wrapping_mul(0x9e37_79b9_7f4a_7c15);
    }
}

/// A map keyed by server-assigned ship ids, hashed with [`IdHasher`].
pub type IdMap<V> = std::collections::HashMap<u32, V, std::hash::BuildHasherDefault<IdHasher>>;

/// A set of server-assigned ship ids, hashed with [`IdHasher`].
pub type IdSet = std::collections::HashSet<u32, std::hash::BuildHasherDefault<IdHasher>>;

//! The four frequency bands: patch sizes and the wavenumber rings that split the spectrum.
//!
//! Band `b` is a periodic patch of side `L_b = L_0 / r^b` sampled on an `N_b x N_b` grid, so
//! its wavenumber lattice has spacing `dk_b = 2 pi / L_b`. The default ratio `r = 5.23` is
//! not an integer, so the four tile periods never line up (their least common multiple is
//! astronomically long) and no tiling pattern is visible.
//!
//! # The ring split
//!
//! Each band owns one ring `k_min_b <= |k| < k_max_b` of the wavenumber plane, and the rings
//! tile `[0, k_max_last)` with no gap and no overlap, so no mode is counted twice and none
//! between bands is lost:
//!
//! ```text
//! top_b      = (N_b / 2 - 1) dk_b        largest radius inside band b's non-Nyquist square
//! low_b      = 2 dk_b                    smallest radius band b resolves as a ring
//! k_max_b    = k_min_(b+1) = sqrt(top_b * low_(b+1))    (geometric mean)
//! k_min_0    = 0,  k_max_last = top_last
//! ```
//!
//! With N = 128 and r = 5.23 each boundary sits at 26 `dk` of the coarser band and 5 `dk` of
//! the finer one. A valid layout needs `top_b > low_(b+1)`, that is `N_b / 2 - 1 > 2 r`
//! (N >= 32 at the default ratio); [`BandConfig::layout`] checks it. Because every ring lies
//! strictly inside `|m|, |n| < N/2`, the Nyquist row and column never carry energy: their
//! mode `-N/2` would be its own mirror and could not be given a Hermitian partner, so it is
//! left at zero explicitly.

use serde::{Deserialize, Serialize};
use std::f64::consts::TAU;

/// FFT sizes per band: one for all, or one each.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum BandSizes {
    /// The same N for every band.
    All(usize),
    /// N for each band, finest last.
    Each(Vec<usize>),
}

/// How the spectrum is split into bands (the `[bands]` table of a scene).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BandConfig {
    /// Number of bands, 1 to 4.
    #[serde(default = "default_count")]
    pub count: usize,
    /// Side of the largest patch (band 0), m.
    #[serde(default = "default_patch")]
    pub largest_patch_m: f64,
    /// Ratio between successive patch sizes (not an integer).
    #[serde(default = "default_ratio")]
    pub ratio: f64,
    /// FFT size per band (powers of two, 16 to 1024).
    #[serde(default = "default_sizes")]
    pub n: BandSizes,
    /// Place the bands around the spectral peak: when set, [`crate::WorldParams::layout`]
    /// chooses `largest_patch_m` (the nearest to the one written) so that the peak lies inside
    /// a band with at least this many lattice cells across its half-width
    /// ([`crate::sea::placement`]). None: the patches as written.
    #[serde(default)]
    pub peak_cells: Option<f64>,
}

fn default_count() -> usize {
    4
}
fn default_patch() -> f64 {
    1024.0
}
fn default_ratio() -> f64 {
    5.23
}
fn default_sizes() -> BandSizes {
    BandSizes::All(128)
}

impl Default for BandConfig {
    fn default() -> Self {
        BandConfig {
            count: default_count(),
            largest_patch_m: default_patch(),
            ratio: default_ratio(),
            n: default_sizes(),
            peak_cells: None,
        }
    }
}

/// One band of a resolved layout.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct BandSpec {
    /// Band index, 0 = largest patch.
    pub index: usize,
    /// Patch side, m.
    pub patch_m: f64,
    /// FFT size (grid is n x n).
    pub n: usize,
    /// Inner ring radius, rad/m (inclusive).
    pub k_min: f64,
    /// Outer ring radius, rad/m (exclusive).
    pub k_max: f64,
}

impl BandSpec {
    /// Lattice spacing `2 pi / L`, rad/m.
    pub fn dk(&self) -> f64 {
        TAU / self.patch_m
    }

    /// Grid spacing `L / N`, m.
    pub fn dx(&self) -> f64 {
        self.patch_m / self.n as f64
    }

    /// Whether the lattice mode `(m, n)` (integer wavenumbers) belongs to this band: whether
    /// its cell `[m - 1/2, m + 1/2] x [n - 1/2, n + 1/2] dk` shares some area with the ring
    /// (a cell a ring boundary cuts belongs to both bands, each with its part:
    /// [`crate::sea::cells`]). The DC mode and the Nyquist row and column never do.
    pub fn contains(&self, m: i32, n: i32) -> bool {
        let half = (self.n / 2) as i32;
        if (m == 0 && n == 0) || m.abs() >= half || n.abs() >= half {
            return false;
        }
        let near = |i: i32| (f64::from(i.abs()) - 0.5).max(0.0);
        let far = |i: i32| f64::from(i.abs()) + 0.5;
        let dk = self.dk();
        near(m).hypot(near(n)) * dk < self.k_max && far(m).hypot(far(n)) * dk > self.k_min
    }

    /// The signed integer wavenumber of FFT index `i` (0..N/2 then -N/2..0).
    pub fn freq_index(&self, i: usize) -> i32 {
        if i < self.n / 2 {
            i as i32
        } else {
            i as i32 - self.n as i32
        }
    }
}

/// A layout could not be built; the message names the field and its value.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("bands.{field} = {value}: {reason}")]
pub struct BandError {
    /// The offending field.
    pub field: &'static str,
    /// Its value, as written.
    pub value: String,
    /// What is wrong with it.
    pub reason: String,
}

impl BandConfig {
    /// The FFT size of band `b`.
    pub fn size(&self, b: usize) -> usize {
        match &self.n {
            BandSizes::All(n) => *n,
            BandSizes::Each(v) => v.get(b).copied().unwrap_or(0),
        }
    }

    /// Resolves patch sizes and rings as written, checking every parameter
    /// (`peak_cells` needs the spectrum: [`crate::WorldParams::layout`] applies it).
    pub fn layout(&self) -> Result<Vec<BandSpec>, BandError> {
        let err = |field, value: String, reason: &str| Err(BandError { field, value, reason: reason.into() });
        if !(1..=4).contains(&self.count) {
            return err("count", self.count.to_string(), "must be 1 to 4");
        }
        if !(self.largest_patch_m.is_finite() && self.largest_patch_m > 0.0 && self.largest_patch_m <= 1e6) {
            return err(
                "largest_patch_m",
                self.largest_patch_m.to_string(),
                "must be a positive finite length up to 1e6 m",
            );
        }
        if !(self.ratio.is_finite() && self.ratio > 1.5 && self.ratio < 20.0) {
            return err("ratio", self.ratio.to_string(), "must be between 1.5 and 20");
        }
        if self.ratio.fract() == 0.0 {
            return err("ratio", self.ratio.to_string(), "must not be an integer (the tiles would line up)");
        }
        if let BandSizes::Each(v) = &self.n {
            if v.len() != self.count {
                return err("n", format!("{v:?}"), &format!("must list one size per band ({})", self.count));
            }
        }
        for b in 0..self.count {
            let n = self.size(b);
            if !(n.is_power_of_two() && (16..=1024).contains(&n)) {
                return err("n", n.to_string(), "must be a power of two from 16 to 1024");
            }
        }
        let patch = |b: usize| self.largest_patch_m / self.ratio.powi(b as i32);
        let top = |b: usize| ((self.size(b) / 2) as f64 - 1.0) * TAU / patch(b);
        let low = |b: usize| 2.0 * TAU / patch(b);
        let mut specs = Vec::with_capacity(self.count);
        let mut k_min = 0.0;
        for b in 0..self.count {
            let k_max = if b + 1 < self.count {
                if top(b) <= low(b + 1) {
                    return err(
                        "n",
                        self.size(b).to_string(),
                        "is too small for the ratio: band rings would leave a gap (need N/2 - 1 > 2 ratio)",
                    );
                }
                (top(b) * low(b + 1)).sqrt()
            } else {
                top(b)
            };
            specs.push(BandSpec { index: b, patch_m: patch(b), n: self.size(b), k_min, k_max });
            k_min = k_max;
        }
        Ok(specs)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rings_tile_the_covered_range() {
        let specs = BandConfig::default().layout().unwrap();
        assert_eq!(specs.len(), 4);
        assert_eq!(specs[0].k_min, 0.0);
        for w in specs.windows(2) {
            assert_eq!(w[0].k_max, w[1].k_min, "gap or overlap between rings");
            assert!(w[1].k_min >= 2.0 * w[1].dk() - 1e-12);
        }
        // Every lattice mode of every band is in at most one ring when mapped to a
        // continuous k; and the rings are inside the non-Nyquist square.
        for s in &specs {
            assert!(s.k_max <= (s.n as f64 / 2.0 - 1.0) * s.dk() + 1e-9);
        }
        // The finest band reaches its lattice's top (the last ring below Nyquist), one band
        // alone too.
        let one = BandConfig { count: 1, ..BandConfig::default() }.layout().unwrap();
        for last in [specs.last().unwrap(), &one[0]] {
            assert_eq!(last.k_max, ((last.n / 2) as f64 - 1.0) * TAU / last.patch_m, "{last:?}");
        }
    }

    #[test]
    fn no_mode_is_counted_twice_and_none_is_lost() {
        // For any continuous |k| in the covered range exactly one ring claims it.
        let specs = BandConfig::default().layout().unwrap();
        let top = specs.last().unwrap().k_max;
        for i in 1..10_000 {
            let k = top * i as f64 / 10_000.0;
            let owners = specs.iter().filter(|s| k >= s.k_min && k < s.k_max).count();
            assert_eq!(owners, 1, "k = {k} has {owners} owners");
        }
    }

    /// A lattice mode belongs to a ring where its cell shares area with it, worked on a
    /// band built by hand (N = 32, dk = 1 rad/m): a cell that straddles the outer radius
    /// or the inner one belongs, its neighbour wholly outside does not, and a cell that only
    /// touches a radius (no area) does not. The DC mode and the Nyquist row and column never
    /// belong, even to a ring that covers them.
    #[test]
    fn a_mode_belongs_where_its_cell_meets_the_ring() {
        let band = |k_min: f64, k_max: f64| BandSpec { index: 0, patch_m: TAU, n: 32, k_min, k_max };
        assert_eq!(band(0.0, 1.0).dk(), 1.0);
        // Cell of (m, 0): |k| from m - 1/2 to m + 1/2 along the axis.
        let ring = band(6.0, 10.0);
        for (m, inside) in [(5, false), (6, true), (9, true), (10, true), (11, false)] {
            assert_eq!(ring.contains(m, 0), inside, "({m}, 0) in [6, 10)");
            assert_eq!(ring.contains(0, -m), inside, "(0, {}) in [6, 10)", -m);
        }
        // The same at dk = 2 rad/m (a patch of pi m): radii in rad/m, cells in lattice steps.
        let coarse = |k_min: f64, k_max: f64| BandSpec { patch_m: std::f64::consts::PI, ..band(k_min, k_max) };
        for (m, inside) in [(5, false), (6, true), (10, true), (11, false)] {
            assert_eq!(coarse(12.0, 20.0).contains(m, 0), inside, "({m}, 0) in [12, 20) rad/m at dk = 2");
        }
        // Diagonal cells: (4, 4)'s nearest corner is 3.5 sqrt 2 = 4.95 from the origin, its
        // farthest 4.5 sqrt 2 = 6.36.
        assert!(band(6.0, 10.0).contains(4, 4) && band(0.0, 5.0).contains(-4, 4));
        assert!(!band(6.4, 10.0).contains(4, -4) && !band(0.0, 4.9).contains(-4, -4));
        // Touching is not sharing: the outer radius at a cell's nearest corner, the inner at
        // its farthest.
        let near = 3.5f64.hypot(2.5);
        let far = 4.5f64.hypot(3.5);
        assert!(!band(0.0, near).contains(4, 3) && band(0.0, near + 1e-9).contains(4, 3));
        assert!(!band(far, 20.0).contains(4, 3) && band(far - 1e-9, 20.0).contains(4, 3));
        // DC and Nyquist (|m| or |n| = N/2 = 16) are out of a ring that covers everything.
        let all = band(0.0, f64::INFINITY);
        assert!(!all.contains(0, 0) && all.contains(1, 0) && all.contains(0, 1) && all.contains(15, -15));
        for j in -16..=16 {
            for (m, n) in [(16, j), (-16, j), (j, 16), (j, -16)] {
                assert!(!all.contains(m, n), "({m}, {n}) is on the Nyquist row or column");
            }
        }
    }

    /// FFT index to signed wavenumber: 0 to N/2 - 1, then -N/2 to -1; and the grid spacing.
    #[test]
    fn fft_indices_and_spacings() {
        let s = BandSpec { index: 1, patch_m: 200.0, n: 64, k_min: 0.0, k_max: 1.0 };
        let f: Vec<i32> = (0..64).map(|i| s.freq_index(i)).collect();
        let want: Vec<i32> = (0..32).chain(-32..0).collect();
        assert_eq!(f, want);
        assert_eq!(s.dx(), 200.0 / 64.0);
        assert!((s.dk() * s.dx() * 64.0 - TAU).abs() < 1e-12);
    }

    #[test]
    fn nyquist_and_dc_are_never_in_a_ring() {
        let s = BandConfig::default().layout().unwrap()[2];
        let h = (s.n / 2) as i32;
        assert!(!s.contains(0, 0));
        for j in -h..h {
            assert!(!s.contains(-h, j) && !s.contains(j, -h));
        }
    }

    #[test]
    fn bad_layouts_name_the_field() {
        let mut c = BandConfig { ratio: 5.0, ..Default::default() };
        assert_eq!(c.layout().unwrap_err().field, "ratio");
        c.ratio = 5.23;
        c.n = BandSizes::All(100);
        let e = c.layout().unwrap_err();
        assert_eq!(e.to_string(), "bands.n = 100: must be a power of two from 16 to 1024");
        c.n = BandSizes::All(16);
        assert!(c.layout().unwrap_err().reason.contains("gap"));
        c.n = BandSizes::Each(vec![128, 64]);
        assert_eq!(c.layout().unwrap_err().field, "n");
        c.largest_patch_m = f64::NAN;
        assert_eq!(c.layout().unwrap_err().field, "largest_patch_m");
        // Each bound of each field on its own, every other field valid: the patch (finite,
        // positive, at most 1e6 m), the ratio (over 1.5 and under 20), one size per band.
        let ok = BandConfig::default();
        assert!(ok.layout().is_ok());
        for bad in [f64::INFINITY, 0.0, -100.0, 1.000_001e6] {
            let e = BandConfig { largest_patch_m: bad, ..ok.clone() }.layout().unwrap_err();
            assert_eq!(e.field, "largest_patch_m", "{bad}");
        }
        assert!(BandConfig { largest_patch_m: 1e6, ..ok.clone() }.layout().is_ok());
        for bad in [1.5, 20.0, f64::NAN, 1.2] {
            let e = BandConfig { ratio: bad, ..ok.clone() }.layout().unwrap_err();
            assert_eq!(e.field, "ratio", "{bad}");
        }
        assert!(BandConfig { ratio: 1.53, n: BandSizes::All(256), ..ok.clone() }.layout().is_ok());
        let each = |v: Vec<usize>| BandConfig { n: BandSizes::Each(v), ..ok.clone() }.layout();
        assert!(each(vec![256, 128, 128, 64]).is_ok());
        assert_eq!(each(vec![256, 128, 128]).unwrap_err().field, "n");
    }
}

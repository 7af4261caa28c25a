//! Reconstructing band fields at world points: bilinear and bicubic (Catmull-Rom), with the
//! derivative of the reconstruction.
//!
//! A world point `(x, y)` maps to grid coordinates `u = x N / L`, `v = y N / L` of each band
//! (sample `(ix, iy)` sits at world `(ix L / N, iy L / N)`, see [`crate::sea::cascade`]),
//! wrapped by masking with `N - 1` (`N` is a power of two). One tap reads the four lanes
//! `(Dx, Dy, h, dh/dx)` of a grid point (two 8-byte loads from the packed fields,
//! [`BandFields`]), so a reconstruction of every field a query reads is a handful of
//! four-lane `f32` expressions, which the compiler keeps in SIMD registers; the derivatives along `x` and `y` of the same reconstruction come from
//! the same taps (bilinear: the differences of the corners; bicubic: the derivative
//! weights of the Catmull-Rom basis). Lanes are summed over bands in `f32`.
//!
//! The derivative of the reconstruction is what Newton's method needs: it is the exact
//! Jacobian of the function the height query inverts, whatever fields the sea computed.

use rustfft::num_complex::Complex32;

use crate::sea::cascade::BandFields;
use crate::sea::height::{DisplacedSurface, LANES};

/// Reconstruction filter.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Filter {
    /// Bilinear: 4 taps, C0.
    #[default]
    Bilinear,
    /// Catmull-Rom bicubic: 16 taps, C1, interpolating.
    Bicubic,
}

/// Four `f32` lanes.
pub type Lanes = [f32; 4];

#[inline(always)]
fn add(a: Lanes, b: Lanes) -> Lanes {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2], a[3] + b[3]]
}

#[inline(always)]
fn sub(a: Lanes, b: Lanes) -> Lanes {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2], a[3] - b[3]]
}

#[inline(always)]
fn scale(a: Lanes, s: f32) -> Lanes {
    [a[0] * s, a[1] * s, a[2] * s, a[3] * s]
}

/// `a + s b`.
#[inline(always)]
fn axpy(a: Lanes, s: f32, b: Lanes) -> Lanes {
    [a[0] + s * b[0], a[1] + s * b[1], a[2] + s * b[2], a[3] + s * b[3]]
}

/// A reconstruction and its derivatives along world `x` and `y`, lane by lane.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Taps {
    /// The reconstructed lanes.
    pub value: Lanes,
    /// Their derivative along `x`, per metre.
    pub ddx: Lanes,
    /// Their derivative along `y`, per metre.
    pub ddy: Lanes,
}

impl Taps {
    #[inline(always)]
    fn add(self, o: Taps) -> Taps {
        Taps { value: add(self.value, o.value), ddx: add(self.ddx, o.ddx), ddy: add(self.ddy, o.ddy) }
    }
}

/// One band's grid as the sampler reads it: two packed fields whose lanes
/// `(a.re, a.im, b.re, b.im)` it reconstructs.
#[derive(Debug, Clone, Copy)]
pub struct Grid<'a> {
    a: &'a [Complex32],
    b: &'a [Complex32],
    n: usize,
    /// `N / L`, grid cells per metre.
    scale: f64,
}

/// Integer cell and fraction of a grid coordinate, without a floor call: truncation, then
/// one step down for negative non-integers.
#[inline(always)]
fn split(u: f64) -> (i64, f32) {
    let mut i = u as i64;
    if (i as f64) > u {
        i -= 1;
    }
    (i, (u - i as f64) as f32)
}

/// Catmull-Rom weights at `t` in `[0, 1]` and their derivatives in `t`.
#[inline(always)]
fn catmull_rom(t: f32) -> ([f32; 4], [f32; 4]) {
    let t2 = t * t;
    let t3 = t2 * t;
    let w = [
        0.5 * (-t3 + 2.0 * t2 - t),
        0.5 * (3.0 * t3 - 5.0 * t2 + 2.0),
        0.5 * (-3.0 * t3 + 4.0 * t2 + t),
        0.5 * (t3 - t2),
    ];
    let d = [
        0.5 * (-3.0 * t2 + 4.0 * t - 1.0),
        0.5 * (9.0 * t2 - 10.0 * t),
        0.5 * (-9.0 * t2 + 8.0 * t + 1.0),
        0.5 * (3.0 * t2 - 2.0 * t),
    ];
    (w, d)
}

impl<'a> Grid<'a> {
    /// The lanes `(Dx, Dy, h, dh/dx)` of a band.
    pub fn primary(f: &'a BandFields) -> Grid<'a> {
        Grid { a: f.packed(1), b: f.packed(0), n: f.spec.n, scale: f.spec.n as f64 / f.spec.patch_m }
    }

    #[inline(always)]
    fn cell(&self, i: usize) -> Lanes {
        let (a, b) = (self.a[i], self.b[i]);
        [a.re, a.im, b.re, b.im]
    }

    /// The reconstruction at world `(x, y)` and its derivatives.
    #[inline(always)]
    pub fn taps(&self, x: f64, y: f64, filter: Filter) -> Taps {
        match filter {
            Filter::Bilinear => self.bilinear(x, y),
            Filter::Bicubic => self.bicubic(x, y),
        }
    }

    /// The reconstruction at world `(x, y)` without derivatives.
    #[inline(always)]
    pub fn value(&self, x: f64, y: f64, filter: Filter) -> Lanes {
        self.taps(x, y, filter).value
    }

    #[inline(always)]
    fn bilinear(&self, x: f64, y: f64) -> Taps {
        let mask = self.n - 1;
        let (i, fx) = split(x * self.scale);
        let (j, fy) = split(y * self.scale);
        let (x0, y0) = (i as usize & mask, j as usize & mask);
        let (x1, y1) = ((x0 + 1) & mask, (y0 + 1) & mask);
        let (r0, r1) = (y0 * self.n, y1 * self.n);
        let (v00, v10) = (self.cell(r0 + x0), self.cell(r0 + x1));
        let (v01, v11) = (self.cell(r1 + x0), self.cell(r1 + x1));
        let d0 = sub(v10, v00);
        let d1 = sub(v11, v01);
        let a = axpy(v00, fx, d0);
        let b = axpy(v01, fx, d1);
        let dy = sub(b, a);
        let s = self.scale as f32;
        Taps { value: axpy(a, fy, dy), ddx: scale(axpy(d0, fy, sub(d1, d0)), s), ddy: scale(dy, s) }
    }

    #[inline(always)]
    fn bicubic(&self, x: f64, y: f64) -> Taps {
        let mask = self.n - 1;
        let (i, fx) = split(x * self.scale);
        let (j, fy) = split(y * self.scale);
        let (wx, dwx) = catmull_rom(fx);
        let (wy, dwy) = catmull_rom(fy);
        let xs = [-1i64, 0, 1, 2].map(|o| i.wrapping_add(o) as usize & mask);
        let mut t = Taps::default();
        for (k, oy) in [-1i64, 0, 1, 2].into_iter().enumerate() {
            let row = (j.wrapping_add(oy) as usize & mask) * self.n;
            let (mut r, mut rd) = ([0.0f32; 4], [0.0f32; 4]);
            for (c, &xi) in xs.iter().enumerate() {
                let v = self.cell(row + xi);
                r = axpy(r, wx[c], v);
                rd = axpy(rd, dwx[c], v);
            }
            t.value = axpy(t.value, wy[k], r);
            t.ddx = axpy(t.ddx, wy[k], rd);
            t.ddy = axpy(t.ddy, dwy[k], r);
        }
        let s = self.scale as f32;
        Taps { value: t.value, ddx: scale(t.ddx, s), ddy: scale(t.ddy, s) }
    }
}

/// Most bands a sea has (a layout has one to four).
pub const MAX_BANDS: usize = 4;

/// Every band of a sea, ready for queries: the sum of the bands' reconstructions. Built on
/// the stack for each query or batch (it allocates nothing).
#[derive(Debug, Clone, Copy)]
pub struct Sampler<'a> {
    grids: [Grid<'a>; MAX_BANDS],
    len: usize,
    filter: Filter,
}

impl<'a> Sampler<'a> {
    /// The primary lanes of `bands`, reconstructed with `filter`.
    ///
    /// # Panics
    ///
    /// With more than [`MAX_BANDS`] bands (a validated layout has at most four).
    pub fn new(bands: &'a [BandFields], filter: Filter) -> Sampler<'a> {
        assert!(bands.len() <= MAX_BANDS, "{} bands: a sea has at most {MAX_BANDS}", bands.len());
        let mut grids = [Grid { a: &[], b: &[], n: 1, scale: 0.0 }; MAX_BANDS];
        for (g, b) in grids.iter_mut().zip(bands) {
            *g = Grid::primary(b);
        }
        Sampler { grids, len: bands.len(), filter }
    }

    /// The filter.
    pub fn filter(&self) -> Filter {
        self.filter
    }

    /// `(Dx, Dy, h, dh/dx)` summed over bands, with derivatives.
    #[inline]
    pub fn taps(&self, x: f64, y: f64) -> Taps {
        let mut t = Taps::default();
        for g in &self.grids[..self.len] {
            t = t.add(g.taps(x, y, self.filter));
        }
        t
    }

    /// `(Dx, Dy, h)` and the Jacobian `[dDx/dx, dDx/dy, dDy/dx, dDy/dy]` of the
    /// reconstructed horizontal displacement.
    #[inline]
    pub fn displacement_and_jacobian(&self, x: f64, y: f64) -> ([f64; 3], [f64; 4]) {
        let t = self.taps(x, y);
        let v = t.value.map(f64::from);
        ([v[0], v[1], v[2]], [t.ddx[0] as f64, t.ddy[0] as f64, t.ddx[1] as f64, t.ddy[1] as f64])
    }

    /// `(Dx, Dy, h)` summed over bands.
    #[inline]
    pub fn displacement(&self, x: f64, y: f64) -> [f64; 3] {
        let mut v = [0.0f32; 4];
        for g in &self.grids[..self.len] {
            v = add(v, g.value(x, y, self.filter));
        }
        [v[0] as f64, v[1] as f64, v[2] as f64]
    }
}

impl DisplacedSurface for Sampler<'_> {
    #[inline]
    fn displacement_and_jacobian(&self, x: f64, y: f64) -> ([f64; 3], [f64; 4]) {
        Sampler::displacement_and_jacobian(self, x, y)
    }

    /// Band by band, every lane's taps: the lanes' chains are independent, so the core
    /// overlaps their loads and arithmetic, and one band's grid serves all of them before the
    /// next band's is read. Each lane sums its bands in the order the single-point method
    /// does, so its answer is that method's bit for bit.
    #[inline]
    fn displacement_and_jacobian_lanes(&self, s: &[[f64; 2]; LANES], out: &mut [([f64; 3], [f64; 4]); LANES]) {
        let mut t = [Taps::default(); LANES];
        for g in &self.grids[..self.len] {
            for (t, p) in t.iter_mut().zip(s) {
                *t = t.add(g.taps(p[0], p[1], self.filter));
            }
        }
        for (o, t) in out.iter_mut().zip(&t) {
            let v = t.value.map(f64::from);
            *o = ([v[0], v[1], v[2]], [t.ddx[0] as f64, t.ddy[0] as f64, t.ddx[1] as f64, t.ddy[1] as f64]);
        }
    }

    #[inline]
    fn displacement(&self, x: f64, y: f64) -> [f64; 3] {
        Sampler::displacement(self, x, y)
    }
}

/// Indices and weights of one reconstruction, for the queries that combine values of
/// several grid points before summing them (slope moments, the analytic Jacobian): the
/// slow path beside [`Grid::taps`].
#[derive(Debug, Clone, Copy)]
pub struct Stencil {
    idx: [u32; 16],
    w: [f64; 16],
    len: usize,
}

impl Stencil {
    /// The stencil of world point `(x, y)` on an `n x n` grid of side `patch_m`.
    pub fn new(n: usize, patch_m: f64, x: f64, y: f64, filter: Filter) -> Stencil {
        let (mask, scale) = (n - 1, n as f64 / patch_m);
        let (i, fx) = split(x * scale);
        let (j, fy) = split(y * scale);
        let mut s = Stencil { idx: [0; 16], w: [0.0; 16], len: 0 };
        let (wx, wy, offsets): ([f32; 4], [f32; 4], &[i64]) = match filter {
            Filter::Bilinear => ([1.0 - fx, fx, 0.0, 0.0], [1.0 - fy, fy, 0.0, 0.0], &[0, 1]),
            Filter::Bicubic => (catmull_rom(fx).0, catmull_rom(fy).0, &[-1, 0, 1, 2]),
        };
        for (b, oy) in offsets.iter().enumerate() {
            for (a, ox) in offsets.iter().enumerate() {
                let idx = (j.wrapping_add(*oy) as usize & mask) * n + (i.wrapping_add(*ox) as usize & mask);
                s.idx[s.len] = idx as u32;
                s.w[s.len] = f64::from(wx[a]) * f64::from(wy[b]);
                s.len += 1;
            }
        }
        s
    }

    /// The weighted sum of `f` over the stencil.
    #[inline]
    pub fn apply<const K: usize>(&self, f: impl Fn(usize) -> [f32; K]) -> [f64; K] {
        let mut acc = [0.0; K];
        for j in 0..self.len {
            let v = f(self.idx[j] as usize);
            for k in 0..K {
                acc[k] += self.w[j] * v[k] as f64;
            }
        }
        acc
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sea::bands::BandSpec;
    use crate::sea::cascade::FieldSet;

    fn band(field: impl Fn(usize, usize) -> f32) -> BandFields {
        let spec = BandSpec { index: 0, patch_m: 10.0, n: 8, k_min: 0.0, k_max: 1.0 };
        let mut f = BandFields::zeroed(spec, FieldSet::Displacement);
        for i in 0..64 {
            let v = field(i % 8, i / 8);
            f.packed_mut(1)[i] = Complex32::new(v, -v);
            f.packed_mut(0)[i] = Complex32::new(2.0 * v, 0.5);
        }
        f
    }

    /// A band of side `patch_m` whose four lanes hold four unrelated rough fields.
    fn rough_band(n: usize, patch_m: f64, seed: usize) -> BandFields {
        let spec = BandSpec { index: 0, patch_m, n, k_min: 0.0, k_max: 1.0 };
        let mut f = BandFields::zeroed(spec, FieldSet::Displacement);
        let v = |i: usize, lane: usize| ((i * (7 + 2 * lane) + 3 * lane + seed) % 19) as f32 * 0.25 - 2.0 - lane as f32;
        for i in 0..n * n {
            f.packed_mut(1)[i] = Complex32::new(v(i, 0), v(i, 1));
            f.packed_mut(0)[i] = Complex32::new(v(i, 2), v(i, 3));
        }
        f
    }

    /// The reconstruction and its derivatives written out from the grid, in `f64`: bilinear
    /// as the corners' weights `(1 - f)` and `f`, bicubic as Catmull-Rom's polynomial in
    /// `t` of four points, `(2 p1 + (p2 - p0) t + (2 p0 - 5 p1 + 4 p2 - p3) t^2 + (3 p1 -
    /// p0 - 3 p2 + p3) t^3) / 2`, applied along x and then along y.
    fn written_out(f: &BandFields, x: f64, y: f64, filter: Filter) -> [[f64; 4]; 3] {
        let (n, scale) = (f.spec.n as i64, f.spec.n as f64 / f.spec.patch_m);
        let (u, v) = (x * scale, y * scale);
        let (i, j) = (u.floor() as i64, v.floor() as i64);
        let (fx, fy) = (u - i as f64, v - j as f64);
        let at = |a: i64, b: i64, lane: usize| {
            let k = (b.rem_euclid(n) * n + a.rem_euclid(n)) as usize;
            let (p, q) = (f.packed(1)[k], f.packed(0)[k]);
            f64::from([p.re, p.im, q.re, q.im][lane])
        };
        // A 1-D reconstruction of `p` at `t` and its derivative in `t`.
        let one = |p: &[f64], t: f64| -> (f64, f64) {
            match filter {
                Filter::Bilinear => (p[0] + t * (p[1] - p[0]), p[1] - p[0]),
                Filter::Bicubic => {
                    let (c1, c2, c3) = (
                        p[2] - p[0],
                        2.0 * p[0] - 5.0 * p[1] + 4.0 * p[2] - p[3],
                        3.0 * p[1] - p[0] - 3.0 * p[2] + p[3],
                    );
                    (
                        0.5 * (2.0 * p[1] + c1 * t + c2 * t * t + c3 * t * t * t),
                        0.5 * (c1 + 2.0 * c2 * t + 3.0 * c3 * t * t),
                    )
                }
            }
        };
        let offsets: &[i64] = if filter == Filter::Bilinear { &[0, 1] } else { &[-1, 0, 1, 2] };
        let lane = |lane: usize| {
            let (mut rows, mut drows) = (vec![], vec![]);
            for &oy in offsets {
                let p: Vec<f64> = offsets.iter().map(|&ox| at(i + ox, j + oy, lane)).collect();
                let (r, d) = one(&p, fx);
                rows.push(r);
                drows.push(d);
            }
            let (value, ddy) = one(&rows, fy);
            let (ddx, _) = one(&drows, fy);
            [value, ddx * scale, ddy * scale]
        };
        let lanes = [lane(0), lane(1), lane(2), lane(3)];
        [0, 1, 2].map(|r| lanes.map(|l| l[r]))
    }

    /// Points inside cells, far out, and (the last eight) on grid lines and grid points of the
    /// 10 m band of 8 cells, negative ones among them: there the cell is the one whose lower
    /// corner the coordinate is (a floor, so bilinear's derivative is the right cell's).
    fn points() -> impl Iterator<Item = (f64, f64)> {
        let inside =
            (0..56).map(|k| (-41.3 + 1.917 * k as f64, 23.9 - 1.373 * k as f64 + if k % 5 == 0 { 1e4 } else { 0.0 }));
        let on_lines = [
            (2.5, 3.75),
            (-3.75, -1.25),
            (-11.25, 0.3),
            (0.7, -6.25),
            (0.0, 0.0),
            (-1.25, 7.0),
            (12.5, -12.5),
            (-0.1, 1.25),
        ];
        inside.chain(on_lines)
    }

    /// Bounds at about twice the `f32` rounding measured against the `f64` formulas: 8.8e-7
    /// (taps), 2.5e-7 (the stencil's sum), 3.4e-6 (three bands summed), relative to `1 + |v|`.
    #[test]
    fn both_filters_are_their_written_out_formulas_in_every_lane() {
        let f = rough_band(8, 10.0, 5);
        let g = Grid::primary(&f);
        for filter in [Filter::Bilinear, Filter::Bicubic] {
            for (x, y) in points() {
                let want = written_out(&f, x, y, filter);
                let t = g.taps(x, y, filter);
                for (name, got, want) in
                    [("value", t.value, want[0]), ("d/dx", t.ddx, want[1]), ("d/dy", t.ddy, want[2])]
                {
                    for lane in 0..4 {
                        let tol = 2e-6 * (1.0 + want[lane].abs());
                        assert!(
                            (f64::from(got[lane]) - want[lane]).abs() < tol,
                            "{filter:?} {name} lane {lane} at ({x}, {y}): {} vs {}",
                            got[lane],
                            want[lane]
                        );
                    }
                }
                assert_eq!(g.value(x, y, filter), t.value);
                // The stencil's weighted sum is the same reconstruction.
                let st = Stencil::new(8, 10.0, x, y, filter).apply(|i| g.cell(i));
                for lane in 0..4 {
                    assert!(
                        (st[lane] - want[0][lane]).abs() < 5e-7 * (1.0 + want[0][lane].abs()),
                        "{filter:?} stencil lane {lane} at ({x}, {y}): {st:?} vs {:?}",
                        want[0]
                    );
                }
            }
        }
    }

    /// A sampler sums its bands' reconstructions lane by lane, and its accessors pick the
    /// lanes they name; its batch is its single query bit for bit.
    #[test]
    fn a_sampler_is_the_sum_of_its_bands() {
        let bands = [rough_band(8, 10.0, 1), rough_band(16, 3.7, 2), rough_band(8, 1.3, 3), rough_band(32, 0.9, 4)];
        for filter in [Filter::Bilinear, Filter::Bicubic] {
            let s = Sampler::new(&bands[..3], filter);
            assert_eq!(s.filter(), filter);
            let mut lanes_in = [[0.0; 2]; LANES];
            for (k, (x, y)) in points().enumerate() {
                let mut want = [[0.0f64; 4]; 3];
                for b in &bands[..3] {
                    let w = written_out(b, x, y, filter);
                    for r in 0..3 {
                        for lane in 0..4 {
                            want[r][lane] += w[r][lane];
                        }
                    }
                }
                let t = s.taps(x, y);
                for (r, got) in [t.value, t.ddx, t.ddy].iter().enumerate() {
                    for lane in 0..4 {
                        assert!(
                            (f64::from(got[lane]) - want[r][lane]).abs() < 7e-6 * (1.0 + want[r][lane].abs()),
                            "{filter:?} row {r} lane {lane} at ({x}, {y}): {got:?} vs {:?}",
                            want[r]
                        );
                    }
                }
                let (d, j) = s.displacement_and_jacobian(x, y);
                assert_eq!(d, [t.value[0], t.value[1], t.value[2]].map(f64::from));
                assert_eq!(j, [t.ddx[0], t.ddy[0], t.ddx[1], t.ddy[1]].map(f64::from));
                // The same sums in the same order.
                let single = s.displacement(x, y);
                assert_eq!(single, d);
                assert_eq!(DisplacedSurface::displacement(&s, x, y), single);
                lanes_in[k % LANES] = [x, y];
                if k % LANES == LANES - 1 {
                    let mut out = [([0.0; 3], [0.0; 4]); LANES];
                    s.displacement_and_jacobian_lanes(&lanes_in, &mut out);
                    for (p, o) in lanes_in.iter().zip(&out) {
                        assert_eq!(*o, s.displacement_and_jacobian(p[0], p[1]), "{filter:?} lanes at {p:?}");
                    }
                }
            }
            // Four bands are allowed; no bands is a flat sea.
            let four = Sampler::new(&bands, filter);
            assert_ne!(four.displacement(1.0, 2.0), s.displacement(1.0, 2.0));
            assert_eq!(Sampler::new(&[], filter).displacement_and_jacobian(1.0, 2.0), ([0.0; 3], [0.0; 4]));
        }
    }

    #[test]
    #[should_panic(expected = "at most 4")]
    fn a_sampler_of_five_bands_is_refused() {
        let b = rough_band(8, 10.0, 0);
        let five = [b.clone(), b.clone(), b.clone(), b.clone(), b];
        Sampler::new(&five, Filter::Bilinear);
    }

    #[test]
    fn interpolates_grid_points_and_wraps() {
        let f = band(|x, y| ((y * 8 + x) * 7 % 13) as f32);
        let g = Grid::primary(&f);
        for filter in [Filter::Bilinear, Filter::Bicubic] {
            for i in 0..64 {
                let (ix, iy) = (i % 8, i / 8);
                let (x, y) = (ix as f64 * 1.25, iy as f64 * 1.25);
                for shift in [0.0, 10.0, -30.0, 1e5, -1e5] {
                    let v = g.value(x + shift, y - shift, filter);
                    let want = g.cell(i);
                    for k in 0..4 {
                        assert!((v[k] - want[k]).abs() < 1e-4, "{filter:?} at {i} shift {shift}: {v:?} vs {want:?}");
                    }
                }
            }
        }
    }

    #[test]
    fn reproduces_linear_data_and_its_derivative_inside_a_period() {
        // A field linear in x (away from the wrap) is reproduced exactly by both filters,
        // and its derivative is the slope, 1 per cell = 0.8 per metre.
        let f = band(|x, _| x as f32);
        let g = Grid::primary(&f);
        for filter in [Filter::Bilinear, Filter::Bicubic] {
            for (x, y) in [(3.3 * 1.25, 2.0), (2.01 * 1.25, 7.3), (4.99 * 1.25, -3.1)] {
                let t = g.taps(x, y, filter);
                assert!((t.value[0] - (x / 1.25) as f32).abs() < 1e-5, "{filter:?}: {:?}", t.value);
                assert!((t.ddx[0] - 0.8).abs() < 1e-5 && t.ddy[0].abs() < 1e-5, "{filter:?}: {t:?}");
                assert!((t.ddx[2] - 1.6).abs() < 1e-5, "{filter:?}: {t:?}");
            }
        }
    }

    #[test]
    fn derivatives_are_those_of_the_reconstruction() {
        // Central differences of the reconstruction itself, on a rough field, at points
        // inside cells (bilinear is not differentiable on cell edges).
        let f = band(|x, y| (((x * 5 + y * 3) * 11) % 17) as f32 * 0.1);
        let g = Grid::primary(&f);
        for filter in [Filter::Bilinear, Filter::Bicubic] {
            for k in 0..40 {
                let (x, y) = (0.31 + 0.613 * k as f64, 0.77 + 0.471 * k as f64);
                let h = 1e-3;
                let t = g.taps(x, y, filter);
                let (xp, xm) = (g.value(x + h, y, filter), g.value(x - h, y, filter));
                let (yp, ym) = (g.value(x, y + h, filter), g.value(x, y - h, filter));
                for l in 0..3 {
                    let (fdx, fdy) = ((xp[l] - xm[l]) as f64 / (2.0 * h), (yp[l] - ym[l]) as f64 / (2.0 * h));
                    assert!((t.ddx[l] as f64 - fdx).abs() < 2e-3, "{filter:?} d/dx lane {l}: {} vs {fdx}", t.ddx[l]);
                    assert!((t.ddy[l] as f64 - fdy).abs() < 2e-3, "{filter:?} d/dy lane {l}: {} vs {fdy}", t.ddy[l]);
                }
            }
        }
    }
}

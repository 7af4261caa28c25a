//! One band's cascade: initial amplitudes `h0`, evolution to a time, and inverse FFTs into
//! the real fields the queries and the renderer use.
//!
//! # Conventions
//!
//! - **Grid.** Band `b` covers a periodic patch of side `L`; sample `(ix, iy)` sits at world
//!   `(ix L / N, iy L / N)` (plus any multiple of `L`), stored row-major at `iy * N + ix`.
//! - **Frequency order.** FFT index `i` holds the integer wavenumber `m = i` for `i < N/2`
//!   and `m = i - N` otherwise (RustFFT's order); `kx = 2 pi m / L`, likewise `ky` from `n`.
//! - **Transform.** Fields are *unscaled inverse* DFTs with the `+i` sign:
//!   `f(x) = sum_k F(k) exp(+i k.x)` (RustFFT's inverse, no `1/N^2`), so `F(k)` is directly
//!   the complex amplitude of the mode `exp(i k.x)`.
//! - **Amplitudes** (Tessendorf 2001, eq. 42-43 with the `exp(-i w t)` sign so waves travel
//!   along `+k`, that is downwind):
//!   `h0(k) = (xi_r + i xi_i) sqrt(e(k) / 2) / sqrt(2)`,
//!   `h(k, t) = h0(k) exp(-i w t) + conj(h0(-k)) exp(+i w t)`, where `e(k)` is the spectrum
//!   integrated over the mode's lattice cell and the band's ring ([`crate::sea::cells`]).
//!   `E|h0|^2 = e / 2` and `h(-k) = conj(h(k))`, so the field is real and its expected
//!   variance is exactly `sum over modes of e(k)` (Parseval); the tests check it.
//! - **Fields** (the derivative terms include the choppiness `lambda`):
//!   height `h`; displacement `D = i lambda (k / |k|) h` (positive `lambda` pulls points
//!   towards crests, so crests sharpen); slopes `dh/dx = i kx h`, `dh/dy = i ky h`; and the
//!   displacement's derivatives `Jxx = dDx/dx = -lambda kx^2/|k| h`,
//!   `Jyy = -lambda ky^2/|k| h`, `Jxy = dDx/dy = -lambda kx ky/|k| h`, from which
//!   `J = (1 + Jxx)(1 + Jyy) - Jxy^2` (J < 0 where the surface folds).
//! - **Packing.** All eight fields are real, so they go through four complex transforms in
//!   pairs: `ifft(A + i B) = a + i b` when `A` and `B` are Hermitian. The pairs are
//!   `(h, dh/dx)`, `(Dx, Dy)`, `(dh/dy, Jxx)`, `(Jyy, Jxy)`: real part first. A
//!   [`FieldSet::Displacement`] cascade runs the first two only.
//! - **Phases** are reduced exactly in fixed point ([`crate::sea::time`]) and rotated in
//!   `f32` lanes (`evolve`); `h0` is drawn in `f64`; the transforms and the fields are
//!   `f32`.
//!
//! # One step
//!
//! [`Cascade::evaluate`] allocates nothing. It evolves every pair once, in lanes (`evolve`),
//! then, one packed transform at a time (so that its intermediate and its output share the
//! cache), runs the two passes of the 2D transform, the first fused with the work around it:
//!
//! 1. **Along `ky`**, for blocks of up to [`BLOCK`] consecutive spectrum rows (one `kx`
//!    each) that hold modes of the ring: the block is cleared and its modes written (the
//!    packing multipliers applied on the way), and each row transformed out of place into
//!    its column of a *compact* intermediate (one column per spectrum row that holds modes,
//!    stored column-major, so each transformed row is one contiguous store). Rows with no
//!    mode are never written nor transformed.
//! 2. **Along `kx`**, [`BLOCK`] output rows at a time: the block's values of every compact
//!    column are gathered, two columns at a time, into a small buffer that stays in L1
//!    (whose columns of rows without modes are cleared once a step: the transform leaves
//!    its input untouched), and transformed straight into the output rows.
//!
//! The scratch buffers live in a [`Workspace`] shared by all the bands of a sea, so they
//! stay in cache from band to band. The step is compiled twice, for the baseline
//! instruction set and for AVX2 (through `pulp`'s runtime dispatch, which keeps the
//! `unsafe` of calling a function with more target features in that crate), and runs the
//! best the machine has; the two give the same bits ([`Cascade::evaluate`]).
//!
//! Against the bare transforms (the same count of `N`-point row transforms on dense
//! buffers, in place), what remains is the evolution, the mode writes and the gather of
//! pass 2; `cargo bench -p swell-shared --bench cascade` and `swell-report bench` measure
//! the ratio.

use std::sync::Arc;

use rustfft::num_complex::{Complex32, Complex64};
use rustfft::{Fft, FftPlanner};

use crate::sea::bands::BandSpec;
use crate::sea::cells::ModeEnergies;
use crate::sea::dispersion;
use crate::sea::time::WorldTime;
use crate::world::WorldParams;

mod evolve;
mod fields;

pub use evolve::sincos_phase;
pub use fields::{BandFields, FieldSet};

/// Rows of `|kx|` per block of the first pass (each with its mirror row): eight complex
/// `f32` are one 64-byte cache line of the transposed write.
pub const BLOCK: usize = 8;

/// A run of consecutive `|kx|` rows of the spectrum and its mirror, written and
/// transformed together so that each pair writes `k` and `-k` at once: storage rows
/// `m0..m0 + rows` and `N - m0 - rows + 1..=N - m0` (or row 0 alone).
#[derive(Debug, Clone, Copy)]
struct Block {
    m0: usize,
    rows: usize,
    mirrored: bool,
    /// Its pairs: `lanes[p0..p1]`.
    p0: usize,
    p1: usize,
    /// The compact columns of its rows and of its mirror rows (see [`Cascade`]).
    col: usize,
    col_mirror: usize,
}

impl Block {
    /// Rows of the block's buffer (per transform).
    fn local_rows(&self) -> usize {
        self.rows * (1 + usize::from(self.mirrored))
    }

    /// The row of the block's buffer that holds storage row `r` of an `n`-point band.
    fn local_row(&self, r: usize, n: usize) -> usize {
        if (self.m0..self.m0 + self.rows).contains(&r) {
            r - self.m0
        } else {
            self.rows + (r + self.m0 + self.rows - 1 - n)
        }
    }
}

/// The cascade of one band: its active modes and the transform plan.
pub struct Cascade {
    spec: BandSpec,
    set: FieldSet,
    lanes: evolve::Lanes,
    blocks: Vec<Block>,
    variance_expected: f64,
    fft: Arc<dyn Fft<f32>>,
    /// Spectrum rows that hold modes: the columns of the compact transposed result of pass 1.
    width: usize,
    /// `(first storage row, rows, first compact column)` of each run of rows with modes.
    runs: Vec<(usize, usize, usize)>,
    /// Column ranges of the output that no spectrum row fills (rows without modes).
    empty_columns: Vec<(usize, usize)>,
}

impl std::fmt::Debug for Cascade {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Cascade")
            .field("spec", &self.spec)
            .field("fields", &self.set)
            .field("active_pairs", &self.lanes.len())
            .field("variance_expected", &self.variance_expected)
            .finish()
    }
}

impl Cascade {
    /// Builds the cascade of `spec` for `world` computing every field: draws `h0` for every
    /// mode of the ring.
    pub fn new(world: &WorldParams, spec: BandSpec) -> Self {
        Self::with_fields(world, spec, FieldSet::All)
    }

    /// Builds the cascade of `spec` for `world` computing the fields of `set`.
    ///
    /// # Panics
    ///
    /// If `spec.n` is not a power of two of at least 16 (a validated layout's always is).
    pub fn with_fields(world: &WorldParams, spec: BandSpec, set: FieldSet) -> Self {
        let n = spec.n;
        assert!(n.is_power_of_two() && n >= 16, "band {}: N = {n} is not a power of two >= 16", spec.index);
        let half = (n / 2) as i32;
        let dk = spec.dk();
        let depth = world.depth();
        let wrap = |m: i32| m.rem_euclid(n as i32) as usize;
        // The pairs with energy: one representative of each {k, -k}, n > 0 or n == 0 < m.
        struct Pair {
            m: i32,
            kn: i32,
            h0: Complex64,
            h0_neg: Complex64,
        }
        let energies = ModeEnergies::new(world, &spec);
        let mut pairs = Vec::new();
        let mut variance_expected = 0.0;
        for m in -half + 1..half {
            for kn in 0..half {
                if (kn == 0 && m <= 0) || !spec.contains(m, kn) {
                    continue;
                }
                let (h0, h0_neg) = (energies.h0(m, kn), energies.h0(-m, -kn));
                if h0 == Complex64::new(0.0, 0.0) && h0_neg == Complex64::new(0.0, 0.0) {
                    continue;
                }
                variance_expected += energies.energy(m, kn) + energies.energy(-m, -kn);
                pairs.push(Pair { m, kn, h0, h0_neg });
            }
        }
        // Blocks of consecutive |m| (row 0 alone), and the pairs in block order.
        let mut rows_used = vec![false; half as usize];
        for p in &pairs {
            rows_used[p.m.unsigned_abs() as usize] = true;
        }
        let mut blocks: Vec<Block> = Vec::new();
        for r in (0..half as usize).filter(|&r| rows_used[r]) {
            match blocks.last_mut() {
                Some(b) if r > 0 && b.mirrored && b.m0 + b.rows == r && b.rows < BLOCK => b.rows += 1,
                _ => blocks.push(Block { m0: r, rows: 1, mirrored: r > 0, p0: 0, p1: 0, col: 0, col_mirror: 0 }),
            }
        }
        let mut block_index = vec![0; half as usize];
        for (i, b) in blocks.iter().enumerate() {
            block_index[b.m0..b.m0 + b.rows].fill(i);
        }
        let block_of = |m: i32| block_index[m.unsigned_abs() as usize];
        pairs.sort_by_key(|p| (block_of(p.m), wrap(p.m), p.kn));
        let mut lanes = evolve::Lanes::default();
        for (i, p) in pairs.iter().enumerate() {
            let bi = block_of(p.m);
            if i == 0 || block_of(pairs[i - 1].m) != bi {
                blocks[bi].p0 = i;
            }
            blocks[bi].p1 = i + 1;
            let b = blocks[bi];
            let at = |m: i32, kn: i32| (b.local_row(wrap(m), n) * n + wrap(kn)) as u32;
            let (kx, ky) = (p.m as f64 * dk, p.kn as f64 * dk);
            let k = (kx * kx + ky * ky).sqrt();
            let c = p.h0_neg.conj();
            lanes.push(evolve::PairInit {
                freq_hz: dispersion::omega(k, depth) / std::f64::consts::TAU,
                h0: [p.h0.re, p.h0.im],
                h0_neg_conj: [c.re, c.im],
                k: [kx, ky],
                lambda_over_k: world.choppiness / k,
                at: at(p.m, p.kn),
                at_neg: at(-p.m, -p.kn),
            });
        }
        let mut filled = vec![false; n];
        for b in &blocks {
            for r in b.m0..b.m0 + b.rows {
                filled[r] = true;
                filled[(n - r) % n] = true;
            }
        }
        let mut empty_columns: Vec<(usize, usize)> = Vec::new();
        for r in (0..n).filter(|&r| !filled[r]) {
            match empty_columns.last_mut() {
                Some(c) if c.1 == r => c.1 += 1,
                _ => empty_columns.push((r, r + 1)),
            }
        }
        let mut runs: Vec<(usize, usize, usize)> = Vec::new();
        let mut width = 0;
        for r in (0..n).filter(|&r| filled[r]) {
            match runs.last_mut() {
                Some(run) if run.0 + run.1 == r => run.1 += 1,
                _ => runs.push((r, 1, width)),
            }
            width += 1;
        }
        let compact =
            |r: usize| runs.iter().find(|run| (run.0..run.0 + run.1).contains(&r)).map_or(0, |run| run.2 + r - run.0);
        for b in blocks.iter_mut() {
            b.col = compact(b.m0);
            b.col_mirror = if b.mirrored { compact(n - b.m0 - b.rows + 1) } else { 0 };
        }
        let fft = FftPlanner::<f32>::new().plan_fft_inverse(n);
        Cascade { spec, set, lanes, blocks, variance_expected, fft, width, runs, empty_columns }
    }

    /// The band.
    pub fn spec(&self) -> &BandSpec {
        &self.spec
    }

    /// The fields this cascade computes.
    pub fn field_set(&self) -> FieldSet {
        self.set
    }

    /// Packed 2D inverse transforms per evaluation.
    pub fn transforms(&self) -> usize {
        self.set.transforms()
    }

    /// Number of active `{k, -k}` pairs.
    pub fn active_pairs(&self) -> usize {
        self.lanes.len()
    }

    /// The expected height variance of this band, the sum of its modes' variances, m^2.
    pub fn variance_expected(&self) -> f64 {
        self.variance_expected
    }

    /// Fresh (zero) fields shaped for this band.
    pub fn new_fields(&self) -> BandFields {
        BandFields::zeroed(self.spec, self.set)
    }

    /// Evolves to `t` and transforms into `out` (which must come from [`Self::new_fields`]),
    /// with the scratch buffers of `ws` (from [`Workspace::new`] for this cascade or any set
    /// of cascades that holds it). Allocates nothing. Runs the step compiled for the best
    /// instruction set the machine has (AVX2, or the baseline), which give the same bits.
    ///
    /// # Panics
    ///
    /// If `out` has another size or field set, or `ws` is too small for this cascade.
    pub fn evaluate(&mut self, t: WorldTime, out: &mut BandFields, ws: &mut Workspace) {
        self.evaluate_on(pulp::Arch::new(), t, out, ws);
    }

    /// [`Self::evaluate`] with the instruction set `arch`: the step is compiled once for the
    /// baseline (SSE2 on x86-64) and once for AVX2, and [`Self::evaluate`] takes the best
    /// the machine has. Both give the same bits: the step is plain IEEE arithmetic (no fused
    /// multiply-add, which the compiler never forms on its own), integer arithmetic and
    /// moves, whatever the width of the registers (`tests::every_instruction_set_gives_the_same_bits`).
    pub(crate) fn evaluate_on(&mut self, arch: pulp::Arch, t: WorldTime, out: &mut BandFields, ws: &mut Workspace) {
        struct Step<'a> {
            cascade: &'a Cascade,
            t: WorldTime,
            out: &'a mut BandFields,
            ws: &'a mut Workspace,
        }
        impl pulp::WithSimd for Step<'_> {
            type Output = ();
            #[inline(always)]
            fn with_simd<S: pulp::Simd>(self, _: S) {
                self.cascade.step(self.t, self.out, self.ws);
            }
        }
        arch.dispatch(Step { cascade: self, t, out, ws });
    }

    /// The body of [`Self::evaluate`], inlined into each instruction set's copy.
    #[inline(always)]
    fn step(&self, t: WorldTime, out: &mut BandFields, ws: &mut Workspace) {
        assert!(out.spec.n == self.spec.n && out.set() == self.set, "fields of another band size or field set");
        let n = self.spec.n;
        let w = self.width;
        assert!(ws.fits(self), "a workspace too small for band {}", self.spec.index);
        let time = t.for_phases();
        let outs = out.all_packed_mut();
        if w == 0 {
            // No mode with energy (a calm sea): the fields are zero.
            outs.iter_mut().for_each(|o| o.fill(Complex32::new(0.0, 0.0)));
            return;
        }
        let Workspace { block, rows: tmp, inter, heights, scratch } = ws;
        // Every pair's height, once for all the transforms.
        let heights = &mut heights[..self.lanes.len()];
        for (i, h) in heights.chunks_mut(evolve::CHUNK).enumerate() {
            self.lanes.heights(time, i * evolve::CHUNK, h);
        }
        // Pass 2's input rows: the columns of spectrum rows without modes are cleared once,
        // as the transforms leave their input untouched and the gather fills the others.
        let tmp = &mut tmp[..BLOCK * n];
        for row in tmp.chunks_exact_mut(n) {
            for &(c0, c1) in &self.empty_columns {
                row[c0..c1].fill(Complex32::new(0.0, 0.0));
            }
        }
        let inter = &mut inter[..w * n];
        let mut values = [[[0.0f32; 2]; evolve::CHUNK]; 2];
        // One transform at a time, so that its intermediate and output share the cache.
        for (j, out) in outs.iter_mut().enumerate() {
            // Pass 1: along ky, block by block; stored transposed into the compact columns.
            for b in &self.blocks {
                let buf = &mut block[..b.local_rows() * n];
                buf.fill(Complex32::new(0.0, 0.0));
                for start in (b.p0..b.p1).step_by(evolve::CHUNK) {
                    let len = evolve::CHUNK.min(b.p1 - start);
                    self.lanes.values(j, start, &heights[start..start + len], &mut values);
                    let (at, at_neg) = (&self.lanes.at[start..start + len], &self.lanes.at_neg[start..start + len]);
                    for i in 0..len {
                        let ([pr, pi], [nr, ni]) = (values[0][i], values[1][i]);
                        buf[at[i] as usize] = Complex32::new(pr, pi);
                        buf[at_neg[i] as usize] = Complex32::new(nr, ni);
                    }
                }
                let (pos, mirror) = buf.split_at_mut(b.rows * n);
                self.fft.process_outofplace_with_scratch(pos, &mut inter[b.col * n..(b.col + b.rows) * n], scratch);
                if b.mirrored {
                    let rows = b.col_mirror * n..(b.col_mirror + b.rows) * n;
                    self.fft.process_outofplace_with_scratch(mirror, &mut inter[rows], scratch);
                }
            }
            // Pass 2: along kx, eight output rows at a time.
            for (y0, rows) in out.chunks_exact_mut(BLOCK * n).enumerate().map(|(i, r)| (i * BLOCK, r)) {
                // Two columns at a time: their eight values each (one cache line of the
                // intermediate) go to the block's eight rows, one 16-byte store a row.
                for &(r0, len, c0) in &self.runs {
                    let cols = &inter[c0 * n..(c0 + len) * n];
                    let mut two = cols.chunks_exact(2 * n);
                    for (k, pair) in two.by_ref().enumerate().map(|(i, p)| (r0 + 2 * i, p)) {
                        let (a, b) = pair.split_at(n);
                        let a: &[Complex32; BLOCK] = a[y0..y0 + BLOCK].try_into().expect("a block");
                        let b: &[Complex32; BLOCK] = b[y0..y0 + BLOCK].try_into().expect("a block");
                        for ((line, u), v) in tmp.chunks_exact_mut(n).zip(a).zip(b) {
                            line[k..k + 2].copy_from_slice(&[*u, *v]);
                        }
                    }
                    let col = two.remainder();
                    if !col.is_empty() {
                        let src: &[Complex32; BLOCK] = col[y0..y0 + BLOCK].try_into().expect("a block");
                        for (line, v) in tmp.chunks_exact_mut(n).zip(src) {
                            line[r0 + len - 1] = *v;
                        }
                    }
                }
                self.fft.process_immutable_with_scratch(tmp, rows, scratch);
            }
        }
    }
}

/// The scratch buffers of cascade steps, shared by every band of a sea so that they stay in
/// cache from band to band and step to step.
#[derive(Debug, Clone, Default)]
pub struct Workspace {
    /// `2 * BLOCK` rows of `N`: one block of pass 1 (its rows and their mirrors).
    block: Vec<Complex32>,
    /// `BLOCK` rows of `N`: pass 2's input.
    rows: Vec<Complex32>,
    /// The transposed result of pass 1, compact: `N` rows of one column per spectrum row
    /// that holds modes.
    inter: Vec<Complex32>,
    /// `h(k, t)` of every pair.
    heights: Vec<[f32; 2]>,
    /// The transforms' own scratch.
    scratch: Vec<Complex32>,
}

impl Workspace {
    /// Buffers large enough for every cascade of `cascades`.
    pub fn new<'a>(cascades: impl IntoIterator<Item = &'a Cascade>) -> Workspace {
        let mut ws = Workspace::default();
        for c in cascades {
            let [block, rows, inter, heights, scratch] = Self::lengths(c);
            let zero = Complex32::new(0.0, 0.0);
            for (v, len) in
                [(&mut ws.block, block), (&mut ws.rows, rows), (&mut ws.inter, inter), (&mut ws.scratch, scratch)]
            {
                if v.len() < len {
                    v.resize(len, zero);
                }
            }
            if ws.heights.len() < heights {
                ws.heights.resize(heights, [0.0; 2]);
            }
        }
        ws
    }

    /// The lengths of the buffers `c`'s step takes, in the order of the fields.
    fn lengths(c: &Cascade) -> [usize; 5] {
        let n = c.spec.n;
        let scratch = c
            .fft
            .get_inplace_scratch_len()
            .max(c.fft.get_outofplace_scratch_len())
            .max(c.fft.get_immutable_scratch_len());
        [2 * BLOCK * n, BLOCK * n, c.width * n, c.lanes.len(), scratch]
    }

    fn fits(&self, c: &Cascade) -> bool {
        let have = [self.block.len(), self.rows.len(), self.inter.len(), self.heights.len(), self.scratch.len()];
        have.iter().zip(Self::lengths(c)).all(|(&have, need)| have >= need)
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::sea::bands::BandConfig;
    use crate::sea::spectrum::Jonswap;
    use crate::sea::spreading::Spreading;

    /// The bits of transform `j`'s buffer.
    fn bits(f: &BandFields, j: usize) -> Vec<u32> {
        f.packed(j).iter().flat_map(|c| [c.re.to_bits(), c.im.to_bits()]).collect()
    }

    pub(crate) fn test_world() -> WorldParams {
        WorldParams {
            seed: 0x5eed,
            depth_m: None,
            choppiness: 0.8,
            spectra: vec![Jonswap {
                label: "wind sea".into(),
                wind_speed_mps: 12.0,
                wind_dir_rad: 0.4,
                fetch_m: 80_000.0,
                gamma: 3.3,
                amplitude: 1.0,
                lowpass_k: None,
                spreading: Spreading::Cos2s { s: 6.0, swell: 0.0 },
            }],
            bands: BandConfig { n: crate::sea::bands::BandSizes::All(64), ..Default::default() },
        }
    }

    #[test]
    fn h0_is_independent_of_generation_order_and_threads() {
        let world = test_world();
        let spec = world.layout().unwrap()[1];
        let h = (spec.n / 2) as i32;
        let keys: Vec<(i32, i32)> = (-h..h).flat_map(|m| (-h..h).map(move |n| (m, n))).collect();
        let energies = ModeEnergies::new(&world, &spec);
        let forward: Vec<_> = keys.iter().map(|&(m, n)| energies.h0(m, n)).collect();
        // Reverse order, then two threads each taking every other key (each integrating the
        // cells itself).
        let mut reverse: Vec<_> = keys.iter().rev().map(|&(m, n)| energies.h0(m, n)).collect();
        reverse.reverse();
        let threaded: Vec<Complex64> = std::thread::scope(|s| {
            let parts: Vec<_> = (0..2)
                .map(|p| {
                    let (world, keys) = (&world, &keys);
                    s.spawn(move || {
                        let energies = ModeEnergies::new(world, &spec);
                        keys.iter()
                            .enumerate()
                            .filter(|(i, _)| i % 2 == p)
                            .map(|(i, &(m, n))| (i, energies.h0(m, n)))
                            .collect::<Vec<_>>()
                    })
                })
                .collect();
            let mut out = vec![Complex64::new(0.0, 0.0); keys.len()];
            for part in parts {
                for (i, v) in part.join().unwrap() {
                    out[i] = v;
                }
            }
            out
        });
        for ((a, b), c) in forward.iter().zip(&reverse).zip(&threaded) {
            assert_eq!(a.re.to_bits(), b.re.to_bits());
            assert_eq!(a.im.to_bits(), b.im.to_bits());
            assert_eq!(a.re.to_bits(), c.re.to_bits());
            assert_eq!(a.im.to_bits(), c.im.to_bits());
        }
        // And the cascades built twice give bit-identical fields.
        let mut c1 = Cascade::new(&world, spec);
        let mut c2 = Cascade::new(&world, spec);
        let (mut f1, mut f2) = (c1.new_fields(), c2.new_fields());
        let mut ws = Workspace::new([&c1]);
        c1.evaluate(WorldTime(12_345_678), &mut f1, &mut ws);
        c2.evaluate(WorldTime(12_345_678), &mut f2, &mut Workspace::new([&c2]));
        for j in 0..4 {
            assert_eq!(bits(&f1, j), bits(&f2, j));
        }
    }

    #[test]
    fn realized_variance_matches_expected_over_seeds() {
        // E[realized variance] = the sum of the cells' energies; average over 24 seeds and 3
        // times.
        let mut world = test_world();
        let spec = world.layout().unwrap()[0];
        let (mut realized, mut expected) = (0.0, 0.0);
        let count = 24;
        for seed in 0..count {
            world.seed = 1000 + seed;
            let mut c = Cascade::new(&world, spec);
            let mut f = c.new_fields();
            for &t in &[0i64, 7_000_000, 3_600_000_000] {
                c.evaluate(WorldTime(t), &mut f, &mut Workspace::new([&c]));
                realized += f.height_variance();
                expected += c.variance_expected();
            }
        }
        let ratio = realized / expected;
        // A factor-of-8 (or of 2) normalisation bug is far outside this; the sampling error
        // of 72 fields of ~2000 effective modes each is about 2%.
        assert!((ratio - 1.0).abs() < 0.08, "realized / expected variance = {ratio}");
    }

    #[test]
    fn waves_travel_downwind() {
        // The most energetic mode must move along +k (downwind): its complex amplitude,
        // measured by projecting the height field on exp(i k.x), turns by -w dt.
        let mut world = test_world();
        world.spectra[0].spreading = Spreading::Cos2s { s: 40.0, swell: 0.0 };
        let spec = world.layout().unwrap()[1];
        let n = spec.n;
        let h = (n / 2) as i32;
        let energies = ModeEnergies::new(&world, &spec);
        let (m, k) = (-h + 1..h)
            .flat_map(|m| (-h + 1..h).map(move |k| (m, k)))
            .max_by(|a, b| energies.h0(a.0, a.1).norm().total_cmp(&energies.h0(b.0, b.1).norm()))
            .unwrap();
        let mut c = Cascade::new(&world, spec);
        let mut f = c.new_fields();
        let project = |f: &BandFields| {
            let mut acc = Complex64::new(0.0, 0.0);
            for iy in 0..n {
                for ix in 0..n {
                    let th = -std::f64::consts::TAU * (m as f64 * ix as f64 + k as f64 * iy as f64) / n as f64;
                    acc += Complex64::from_polar(f.height(iy * n + ix) as f64, th);
                }
            }
            acc
        };
        let dt = 0.1;
        let mut ws = Workspace::new([&c]);
        c.evaluate(WorldTime(0), &mut f, &mut ws);
        let a0 = project(&f);
        c.evaluate(WorldTime::from_secs_f64(dt).unwrap(), &mut f, &mut ws);
        let a1 = project(&f);
        let kv = spec.dk() * ((m * m + k * k) as f64).sqrt();
        let want = -dispersion::omega(kv, f64::INFINITY) * dt;
        let dphi = (a1 / a0).arg();
        assert!((dphi - want).abs() < 1e-3, "phase change {dphi}, expected {want} (downwind)");
        // And that mode points downwind.
        let dir = (k as f64).atan2(m as f64);
        assert!(crate::sea::spectrum::wrap_angle(dir - world.spectra[0].wind_dir_rad).abs() < 0.5);
    }

    /// Every field of every band equals the direct `f64` sum of the band's own modes at every
    /// grid point (the oracle, `crate::sea::oracle`, with no packing, no transposes and no
    /// `f32`), on a small lattice where each band's ring is cut by the lattice's edges; the
    /// accessors read the fields they name; the displacement set's buffers are bit for bit the
    /// first two of every field's; and a calm band's step gives zero fields.
    #[test]
    fn every_field_is_the_direct_sum_of_its_modes() {
        let mut world = test_world();
        world.bands.n = crate::sea::bands::BandSizes::All(32);
        let t = WorldTime::from_secs_f64(777.25).unwrap();
        let mut worst = [0.0f64; 8];
        for spec in world.layout().unwrap() {
            let n = spec.n;
            let oracle = crate::sea::oracle::DirectSum::with_bands(&world, t, Some(&[spec.index])).unwrap();
            let mut all = Cascade::with_fields(&world, spec, FieldSet::All);
            let mut disp = Cascade::with_fields(&world, spec, FieldSet::Displacement);
            assert_eq!((all.transforms(), disp.transforms(), disp.field_set()), (4, 2, FieldSet::Displacement));
            assert!(FieldSet::All.has_detail() && !FieldSet::Displacement.has_detail());
            let (mut fa, mut fd) = (all.new_fields(), disp.new_fields());
            assert_eq!((fa.set(), fd.set()), (FieldSet::All, FieldSet::Displacement));
            let mut ws = Workspace::new([&all, &disp]);
            all.evaluate(t, &mut fa, &mut ws);
            disp.evaluate(t, &mut fd, &mut ws);
            let (mut rms, mut err) = ([0.0f64; 8], [0.0f64; 8]);
            for iy in 0..n {
                for ix in 0..n {
                    let want = oracle.sample(ix as f64 * spec.dx(), iy as f64 * spec.dx()).fields();
                    let i = iy * n + ix;
                    for f in 0..8 {
                        rms[f] += want[f] * want[f];
                        err[f] = err[f].max((f64::from(fa.fields(i)[f]) - want[f]).abs());
                    }
                    assert_eq!(fa.height(i), fa.displacement(i)[2]);
                    let [jxx, jyy, jxy] = fa.derivatives(i);
                    assert_eq!(fa.jacobian(i), (1.0 + jxx) * (1.0 + jyy) - jxy * jxy);
                }
            }
            for f in 0..8 {
                let rms = (rms[f] / (n * n) as f64).sqrt();
                assert!(rms > 1e-6, "band {} field {f} has no waves (RMS {rms})", spec.index);
                worst[f] = worst[f].max(err[f] / rms);
            }
            for j in 0..2 {
                assert_eq!(bits(&fa, j), bits(&fd, j), "band {}: transform {j} of the two sets", spec.index);
            }
            let mean = (0..n * n).map(|i| f64::from(fa.height(i))).sum::<f64>() / (n * n) as f64;
            let var = (0..n * n).map(|i| (f64::from(fa.height(i)) - mean).powi(2)).sum::<f64>() / (n * n) as f64;
            assert!(
                (fa.height_variance() - var).abs() <= 1e-9 * var,
                "band {}: variance {} against {var}",
                spec.index,
                fa.height_variance()
            );
            assert!(fa.all_finite() && !fa.all_zero());
        }
        let shown = worst.map(|w| format!("{w:.2e}"));
        eprintln!("worst error of each field over the bands, of its RMS: {shown:?}");
        // Measured: 3.6e-6 (dh/dx), 1e-6 or less for the other seven; allowed twice the worst.
        assert!(
            worst.iter().all(|&w| w < 8e-6),
            "worst error of each field over the bands, of its RMS: {shown:?} (allowed 8e-6)"
        );
        // No wind: no mode, zero fields, and a field with a NaN is not finite.
        let mut calm = world.clone();
        calm.spectra[0].wind_speed_mps = 0.0;
        let spec = calm.layout().unwrap()[0];
        let mut c = Cascade::new(&calm, spec);
        let mut f = c.new_fields();
        f.packed_mut(0)[3] = Complex32::new(1.0, 0.0);
        c.evaluate(t, &mut f, &mut Workspace::new([&c]));
        assert!(f.all_zero() && f.all_finite() && c.active_pairs() == 0);
        f.packed_mut(1)[5] = Complex32::new(f32::NAN, 0.0);
        assert!(!f.all_finite() && !f.all_zero());
        // A height field with a mean (which no sea has): the variance is about the mean.
        for (i, v) in f.packed_mut(0).iter_mut().enumerate() {
            *v = Complex32::new(2.0 + (i % 2) as f32, 7.0);
        }
        assert_eq!(f.height_variance(), 0.25);
    }

    /// A cascade holds every mode of its ring with energy once, as pairs `{k, -k}`: against a
    /// count over the whole lattice, its pairs are half the modes with energy (each pair
    /// counted at `k` and at `-k`), its expected variance their energies' sum, and its `Debug`
    /// says so. In the second world a cos-2s spreading of `s = 1000` leaves the modes against
    /// the wind with no energy at all (`cos^2000` underflows), so many pairs have one side only.
    #[test]
    fn the_pairs_are_every_mode_of_the_ring_once() {
        let mut narrow = test_world();
        narrow.spectra[0].spreading = Spreading::Cos2s { s: 1000.0, swell: 0.0 };
        let mut one_sided = 0;
        for (world, spec) in
            [test_world(), narrow].iter().flat_map(|w| w.layout().unwrap().into_iter().map(move |s| (w, s)))
        {
            let c = Cascade::new(world, spec);
            let energies = ModeEnergies::new(world, &spec);
            let h = (spec.n / 2) as i32;
            let (mut modes, mut sum) = (0, 0.0);
            for m in -h..h {
                for kn in -h..h {
                    let (e, e_neg) = (energies.energy(m, kn), energies.energy(-m, -kn));
                    if spec.contains(m, kn) && (e > 0.0 || e_neg > 0.0) {
                        modes += 1;
                        sum += e;
                        one_sided += usize::from(e == 0.0);
                    }
                }
            }
            assert!(modes > 100, "band {}: {modes} modes", spec.index);
            assert_eq!(2 * c.active_pairs(), modes, "band {}", spec.index);
            let v = c.variance_expected();
            assert!((v - sum).abs() <= 1e-12 * sum, "band {}: variance {v} against the lattice's {sum}", spec.index);
            let shown = format!("{c:?}");
            assert!(
                shown.starts_with("Cascade") && shown.contains(&format!("active_pairs: {}", c.active_pairs())),
                "{shown}"
            );
        }
        assert!(one_sided > 100, "{one_sided} modes with energy on the other side only");
    }

    /// A step's result depends on nothing but the cascade and the time: not on what its
    /// workspace held before (every buffer filled with NaN first), at sizes whose transforms
    /// use their input as scratch (RustFFT's contract), where the second pass must clear the
    /// columns of rows without modes itself; checked at 64 grid points of a 1024 band against
    /// the oracle, every field.
    #[test]
    fn a_step_is_independent_of_its_workspaces_contents() {
        let mut world = test_world();
        world.bands.n = crate::sea::bands::BandSizes::All(1024);
        let spec = world.layout().unwrap()[1];
        let n = spec.n;
        let t = WorldTime::from_secs_f64(31.5).unwrap();
        let oracle = crate::sea::oracle::DirectSum::with_bands(&world, t, Some(&[spec.index])).unwrap();
        for set in [FieldSet::All, FieldSet::Displacement] {
            let mut c = Cascade::with_fields(&world, spec, set);
            let (mut clean, mut dirty) = (c.new_fields(), c.new_fields());
            c.evaluate(t, &mut clean, &mut Workspace::new([&c]));
            let mut ws = Workspace::new([&c]);
            let nan = Complex32::new(f32::NAN, f32::NAN);
            for _ in 0..2 {
                for buf in [&mut ws.block, &mut ws.rows, &mut ws.inter, &mut ws.scratch] {
                    buf.fill(nan);
                }
                ws.heights.fill([f32::NAN; 2]);
                c.evaluate(t, &mut dirty, &mut ws);
            }
            for j in 0..set.transforms() {
                assert!(
                    bits(&clean, j) == bits(&dirty, j),
                    "{set:?}: transform {j} depends on the workspace's contents"
                );
            }
            let rms = clean.height_variance().sqrt();
            let mut state = 0x9e37_79b9_7f4a_7c15u64;
            for _ in 0..64 {
                state = crate::hash::mix64(state);
                let (ix, iy) = ((state % n as u64) as usize, ((state >> 32) % n as u64) as usize);
                let o = oracle.sample(ix as f64 * spec.dx(), iy as f64 * spec.dx());
                let d = clean.displacement(iy * n + ix);
                for (got, want) in d.iter().zip(o.displacement) {
                    assert!(
                        (f64::from(*got) - want).abs() < 1e-4 * rms,
                        "{set:?} at ({ix}, {iy}): {got} against {want}"
                    );
                }
                if set == FieldSet::All {
                    let s = clean.slope(iy * n + ix);
                    let j = clean.derivatives(iy * n + ix);
                    for (got, want) in s.iter().chain(&j).zip(o.slope.iter().chain(&o.derivatives)) {
                        assert!(
                            (f64::from(*got) - want).abs() < 1e-4 * want.abs().max(1e-3),
                            "at ({ix}, {iy}): {got} against {want}"
                        );
                    }
                }
            }
        }
    }

    /// The step compiled for AVX2 and for the baseline gives the same bits, for both field
    /// sets, at sizes whose transforms RustFFT plans differently, and at times whose phases
    /// fill every quarter turn.
    #[test]
    fn every_instruction_set_gives_the_same_bits() {
        let best = pulp::Arch::new();
        #[cfg(target_arch = "x86_64")]
        {
            use std::arch::is_x86_feature_detected as has;
            let v3 = has!("avx2") && has!("fma") && has!("bmi1") && has!("bmi2") && has!("lzcnt");
            // On a machine with AVX2 the comparison below is between two compilations.
            assert_eq!(v3, !matches!(best, pulp::Arch::Scalar), "detected {best:?}");
        }
        eprintln!("instruction set detected: {best:?}");
        let mut world = test_world();
        let mut compared = 0;
        for n in [32usize, 64, 128, 256] {
            world.bands.n = crate::sea::bands::BandSizes::All(n);
            for spec in world.layout().unwrap() {
                for set in [FieldSet::All, FieldSet::Displacement] {
                    let mut c = Cascade::with_fields(&world, spec, set);
                    let mut ws = Workspace::new([&c]);
                    let (mut a, mut b) = (c.new_fields(), c.new_fields());
                    for t in [0, 1, 12_345_678, -7_654_321, 1_000_000_000_000_000] {
                        c.evaluate_on(best, WorldTime(t), &mut a, &mut ws);
                        c.evaluate_on(pulp::Arch::Scalar, WorldTime(t), &mut b, &mut ws);
                        for j in 0..set.transforms() {
                            assert!(
                                bits(&a, j) == bits(&b, j),
                                "N = {n}, band {}, {set:?}, t = {t} us, transform {j}",
                                spec.index
                            );
                        }
                        compared += 1;
                    }
                }
            }
        }
        assert_eq!(compared, 4 * 4 * 2 * 5);
    }

    /// A workspace made for a smaller band is refused before the step touches it.
    #[test]
    #[should_panic(expected = "a workspace too small for band")]
    fn a_workspace_too_small_is_refused() {
        let mut world = test_world();
        world.bands.n = crate::sea::bands::BandSizes::All(32);
        let small = Cascade::new(&world, world.layout().unwrap()[0]);
        world.bands.n = crate::sea::bands::BandSizes::All(64);
        let mut big = Cascade::new(&world, world.layout().unwrap()[0]);
        let mut f = big.new_fields();
        big.evaluate(WorldTime(0), &mut f, &mut Workspace::new([&small]));
    }

    /// A workspace fits a cascade when each of its five buffers is as long as the step
    /// needs, and not when any one is an element short; at 1024 the transforms need scratch.
    #[test]
    fn a_workspace_fits_by_each_of_its_buffers() {
        let mut large = test_world();
        large.bands.n = crate::sea::bands::BandSizes::All(1024);
        let mut scratched = false;
        // Every band of the small lattice, the first of the large one.
        let large_first = large.layout().unwrap()[0];
        let small = test_world();
        let cases = small.layout().unwrap().into_iter().map(|s| (&small, s)).chain([(&large, large_first)]);
        for (world, spec) in cases {
            for set in [FieldSet::All, FieldSet::Displacement] {
                let c = Cascade::with_fields(world, spec, set);
                let ws = Workspace::new([&c]);
                scratched |= !ws.scratch.is_empty();
                assert!(ws.fits(&c));
                for which in 0..5 {
                    let mut short = ws.clone();
                    let popped = match which {
                        0 => short.block.pop().is_some(),
                        1 => short.rows.pop().is_some(),
                        2 => short.inter.pop().is_some(),
                        3 => short.heights.pop().is_some(),
                        _ => short.scratch.pop().is_some(),
                    };
                    // (A size whose transforms need no scratch has none to shorten.)
                    if popped {
                        assert!(
                            !short.fits(&c),
                            "band {} {set:?}: buffer {which} an element short still fits",
                            spec.index
                        );
                    }
                }
            }
        }
        assert!(scratched, "no transform needed scratch: the scratch buffer was never checked");
    }
}

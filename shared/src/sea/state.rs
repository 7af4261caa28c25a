//! [`SeaState`]: the four cascades evaluated at one time, and every query on them.
//!
//! Bands are summed at query time: displacement, slopes and displacement derivatives add;
//! second slope moments combine by the talk's rule
//! `E[x^2] = E1[x^2] + E2[x^2] + 2 E1[x] E2[x]` (and `E[xy] = E1[xy] + E2[xy] + E1[x] E2[y] +
//! E1[y] E2[x]`), which keeps them linear under filtering.

use serde::{Deserialize, Serialize};

use crate::sea::bands::{BandError, BandSpec};
use crate::sea::cascade::{BandFields, Cascade, FieldSet, Workspace};
use crate::sea::height::{self, DisplacedSurface, HeightMethod, HeightQuery};
use crate::sea::sample::{Filter, Sampler, Stencil};
use crate::sea::time::WorldTime;
use crate::surface::WaterSurface;
use crate::world::WorldParams;

/// First and second slope moments at a point (summed over bands).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SlopeMoments {
    /// `(E[sx], E[sy])`.
    pub first: [f64; 2],
    /// `(E[sx^2], E[sy^2], E[sx sy])`.
    pub second: [f64; 3],
}

impl SlopeMoments {
    /// The slope covariance `(var_x, var_y, cov_xy)` (the LEADR roughness).
    pub fn covariance(&self) -> [f64; 3] {
        let [mx, my] = self.first;
        [self.second[0] - mx * mx, self.second[1] - my * my, self.second[2] - mx * my]
    }
}

/// Counters of the work a sea has done (for plans and reports).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct SeaCounters {
    /// Band evaluations (one evolution and two or four packed 2D transforms each).
    pub band_updates: u64,
    /// 2D inverse transforms run.
    pub transforms: u64,
}

/// One band a sea computes, and the FFT size it computes it at.
///
/// The band keeps its scene ring (`k_min..k_max` of the scene's layout) whatever `n` is, and
/// every mode keeps its `h0` (the hash is keyed by band and integer wavenumber, not by `n`):
/// a smaller `n` samples the same waves on a coarser grid, less the ring's modes that fall
/// outside its `|m|, |n| < n/2` square. So two processes that compute a band at different
/// sizes still compute the same sea up to interpolation and those truncated modes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct BandChoice {
    /// Band index in the scene's layout.
    pub index: usize,
    /// FFT size (a power of two, 16 to 1024).
    pub n: usize,
}

/// The specs of a subset of `world`'s bands at the chosen sizes: each band's ring is the
/// scene's, its grid `choice.n`. Choices must name distinct bands in ascending order.
pub fn band_specs(world: &WorldParams, choices: &[BandChoice]) -> Result<Vec<BandSpec>, BandError> {
    let layout = world.layout()?;
    let err = |field, value: String, reason: String| Err(BandError { field, value, reason });
    let mut specs = Vec::with_capacity(choices.len());
    for (i, c) in choices.iter().enumerate() {
        let Some(spec) = layout.get(c.index) else {
            return err("index", c.index.to_string(), format!("names no band (the scene has {})", layout.len()));
        };
        if i > 0 && choices[i - 1].index >= c.index {
            return err("index", c.index.to_string(), "bands must be distinct and in ascending order".into());
        }
        if !(c.n.is_power_of_two() && (16..=1024).contains(&c.n)) {
            return err("n", c.n.to_string(), "must be a power of two from 16 to 1024".into());
        }
        specs.push(BandSpec { n: c.n, ..*spec });
    }
    Ok(specs)
}

/// The sea at one world time.
#[derive(Debug)]
pub struct SeaState {
    world: WorldParams,
    cascades: Vec<Cascade>,
    fields: Vec<BandFields>,
    time: Option<WorldTime>,
    filter: Filter,
    counters: SeaCounters,
    set: FieldSet,
    workspace: Workspace,
}

impl SeaState {
    /// Builds the cascades of `world` (drawing every `h0`). Not yet evaluated.
    pub fn new(world: WorldParams) -> Result<Self, BandError> {
        let specs = world.layout()?;
        Ok(Self::from_specs(world, &specs, FieldSet::All))
    }

    /// Builds the cascades of a subset of `world`'s bands at the given sizes (see
    /// [`BandChoice`]); what a planned server or client computes. An empty subset is a flat
    /// sea that costs nothing to update.
    pub fn with_bands(world: WorldParams, choices: &[BandChoice]) -> Result<Self, BandError> {
        Self::with_fields(world, choices, FieldSet::All)
    }

    /// Builds the cascades of a subset of `world`'s bands at the given sizes, computing only
    /// the fields of `set` (a server computes [`FieldSet::Displacement`]: half the
    /// transforms, and every query a server makes answers the same).
    pub fn with_fields(world: WorldParams, choices: &[BandChoice], set: FieldSet) -> Result<Self, BandError> {
        let specs = band_specs(&world, choices)?;
        Ok(Self::from_specs(world, &specs, set))
    }

    fn from_specs(world: WorldParams, specs: &[BandSpec], set: FieldSet) -> Self {
        let cascades: Vec<Cascade> = specs.iter().map(|s| Cascade::with_fields(&world, *s, set)).collect();
        let fields = cascades.iter().map(Cascade::new_fields).collect();
        let (counters, workspace) = (SeaCounters::default(), Workspace::new(&cascades));
        SeaState { world, cascades, fields, time: None, filter: Filter::Bilinear, counters, set, workspace }
    }

    /// The fields this sea computes.
    pub fn field_set(&self) -> FieldSet {
        self.set
    }

    /// The bands this sea computes, with their sizes.
    pub fn band_choices(&self) -> Vec<BandChoice> {
        self.cascades.iter().map(|c| BandChoice { index: c.spec().index, n: c.spec().n }).collect()
    }

    /// Builds and evaluates at `t`.
    pub fn at(world: WorldParams, t: WorldTime) -> Result<Self, BandError> {
        let mut s = SeaState::new(world)?;
        s.update(t);
        Ok(s)
    }

    /// Evaluates every band at `t` (a no-op if already there).
    pub fn update(&mut self, t: WorldTime) {
        if self.time == Some(t) {
            return;
        }
        for (c, f) in self.cascades.iter_mut().zip(self.fields.iter_mut()) {
            c.evaluate(t, f, &mut self.workspace);
        }
        self.counters.band_updates += self.cascades.len() as u64;
        self.counters.transforms += (self.set.transforms() * self.cascades.len()) as u64;
        self.time = Some(t);
    }

    /// The time the fields hold (None before the first update).
    pub fn time(&self) -> Option<WorldTime> {
        self.time
    }

    /// The world parameters.
    pub fn world(&self) -> &WorldParams {
        &self.world
    }

    /// The cascades.
    pub fn cascades(&self) -> &[Cascade] {
        &self.cascades
    }

    /// The evaluated fields, one per band.
    pub fn bands(&self) -> &[BandFields] {
        &self.fields
    }

    /// Work counters.
    pub fn counters(&self) -> SeaCounters {
        self.counters
    }

    /// The reconstruction filter used by [`DisplacedSurface`] and [`WaterSurface`].
    pub fn filter(&self) -> Filter {
        self.filter
    }

    /// Sets the reconstruction filter of the trait queries.
    pub fn set_filter(&mut self, filter: Filter) {
        self.filter = filter;
    }

    /// The sampler of every band with `filter` (no allocation): what every query reads.
    pub fn sampler(&self, filter: Filter) -> Sampler<'_> {
        Sampler::new(&self.fields, filter)
    }

    /// Displacement `(Dx, Dy, h)` of the surface point that started at `(x, y)`, m.
    pub fn displacement(&self, x: f64, y: f64, filter: Filter) -> [f64; 3] {
        self.sampler(filter).displacement(x, y)
    }

    /// Displacement and the Jacobian of the reconstructed horizontal displacement,
    /// `[dDx/dx, dDx/dy, dDy/dx, dDy/dy]` (what the height queries invert).
    pub fn displacement_and_jacobian_with(&self, x: f64, y: f64, filter: Filter) -> ([f64; 3], [f64; 4]) {
        self.sampler(filter).displacement_and_jacobian(x, y)
    }

    /// Slope `(dh/dx, dh/dy)` of the height field at the undisplaced point.
    pub fn slope(&self, x: f64, y: f64, filter: Filter) -> [f64; 2] {
        self.slope_moments(x, y, filter).first
    }

    /// Slope moments, each band's filtered, combined by the talk's rule. A sea with all
    /// fields reads the analytic slopes; a [`FieldSet::Displacement`] sea takes each band's
    /// slope from the derivative of its height reconstruction (first moments exact for that
    /// reconstruction, second moments the square of the band's interpolated slope).
    pub fn slope_moments(&self, x: f64, y: f64, filter: Filter) -> SlopeMoments {
        let mut m = SlopeMoments { first: [0.0; 2], second: [0.0; 3] };
        for f in &self.fields {
            let v = if f.set().has_detail() {
                Stencil::new(f.spec.n, f.spec.patch_m, x, y, filter).apply(|i| {
                    let [sx, sy] = f.slope(i);
                    [sx, sy, sx * sx, sy * sy, sx * sy]
                })
            } else {
                let t = crate::sea::sample::Grid::primary(f).taps(x, y, filter);
                let (sx, sy) = (t.ddx[2] as f64, t.ddy[2] as f64);
                [sx, sy, sx * sx, sy * sy, sx * sy]
            };
            let [mx, my] = m.first;
            m.second[0] += v[2] + 2.0 * mx * v[0];
            m.second[1] += v[3] + 2.0 * my * v[1];
            m.second[2] += v[4] + mx * v[1] + my * v[0];
            m.first = [mx + v[0], my + v[1]];
        }
        m
    }

    /// The Jacobian determinant of the summed horizontal displacement (`< 0`: folded): from
    /// the analytic derivative fields when the sea has them, else from the derivative of the
    /// reconstruction.
    pub fn jacobian(&self, x: f64, y: f64, filter: Filter) -> f64 {
        if self.set.has_detail() {
            let mut j = [0.0; 3];
            for f in &self.fields {
                let v = Stencil::new(f.spec.n, f.spec.patch_m, x, y, filter).apply(|i| f.derivatives(i));
                for k in 0..3 {
                    j[k] += v[k];
                }
            }
            (1.0 + j[0]) * (1.0 + j[1]) - j[2] * j[2]
        } else {
            height::fold_determinant(self.displacement_and_jacobian_with(x, y, filter).1)
        }
    }

    /// The water height under the world point `(x, y)` at the current time.
    pub fn height_at(&self, x: f64, y: f64, method: HeightMethod) -> HeightQuery {
        height::height_at(&self.sampler(self.filter), x, y, method)
    }

    /// The water height under each world point `(xs[i], ys[i])`, with the sea's filter and
    /// `method`: one pass over a batch (structure of arrays), each answer bit for bit the one
    /// [`Self::height_at`] gives. Newton's queries run [`height::LANES`] at a time
    /// ([`height::newton_batch`]); the talk's fixed point one by one.
    ///
    /// # Panics
    ///
    /// If the slices differ in length.
    pub fn height_queries(&self, xs: &[f64], ys: &[f64], method: HeightMethod, out: &mut [HeightQuery]) {
        assert!(xs.len() == ys.len() && ys.len() == out.len(), "height_queries: slices of different lengths");
        let sampler = self.sampler(self.filter);
        match method {
            HeightMethod::Newton { max_iterations, tolerance_m } => {
                height::newton_batch(&sampler, xs, ys, max_iterations, tolerance_m, out)
            }
            HeightMethod::FixedPoint { .. } => {
                for ((o, &x), &y) in out.iter_mut().zip(xs).zip(ys) {
                    *o = height::height_at(&sampler, x, y, method);
                }
            }
        }
    }

    /// The robust query's height under each `(xs[i], ys[i])` ([`WaterSurface::water_height`]
    /// for a batch, bit for bit): what buoyancy samples. Runs in slices of [`WATER_BATCH`]
    /// points with the stack as scratch (no allocation).
    ///
    /// # Panics
    ///
    /// If the slices differ in length.
    pub fn water_heights(&self, xs: &[f64], ys: &[f64], out: &mut [f64]) {
        assert!(xs.len() == ys.len() && ys.len() == out.len(), "water_heights: slices of different lengths");
        let sampler = self.sampler(self.filter);
        let HeightMethod::Newton { max_iterations, tolerance_m } = HeightMethod::robust() else {
            unreachable!("the robust query is Newton's")
        };
        let blank = HeightQuery {
            height_m: 0.0,
            residual_m: 0.0,
            source: [0.0; 2],
            iterations: 0,
            evaluations: 0,
            status: height::QueryStatus::NotConverged,
        };
        let mut q = [blank; WATER_BATCH];
        for ((x, y), o) in xs.chunks(WATER_BATCH).zip(ys.chunks(WATER_BATCH)).zip(out.chunks_mut(WATER_BATCH)) {
            let q = &mut q[..x.len()];
            height::newton_batch(&sampler, x, y, max_iterations, tolerance_m, q);
            for (o, q) in o.iter_mut().zip(q.iter()) {
                *o = q.height_m;
            }
        }
    }
}

/// Points of one slice of [`SeaState::water_heights`] (its answers on the stack).
pub const WATER_BATCH: usize = 256;

impl DisplacedSurface for SeaState {
    fn displacement_and_jacobian(&self, x: f64, y: f64) -> ([f64; 3], [f64; 4]) {
        self.displacement_and_jacobian_with(x, y, self.filter)
    }

    fn displacement(&self, x: f64, y: f64) -> [f64; 3] {
        SeaState::displacement(self, x, y, self.filter)
    }
}

impl WaterSurface for SeaState {
    /// The robust query's height (finite always; unconverged answers are still the best
    /// estimate found).
    fn water_height(&self, x: f64, y: f64) -> f64 {
        self.height_at(x, y, HeightMethod::robust()).height_m
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sea::cascade::tests::test_world;
    use crate::sea::height::QueryStatus;
    use crate::sea::oracle::DirectSum;

    fn t() -> WorldTime {
        WorldTime::from_secs_f64(1_234.5).unwrap()
    }

    /// Points spread over several of the coarsest patches, none on a grid line by design.
    fn points(count: usize) -> Vec<[f64; 2]> {
        (0..count).map(|k| [-700.0 + 13.37 * k as f64, 411.0 - 9.73 * k as f64 + (k % 7) as f64 * 0.31]).collect()
    }

    /// Each band alone, evaluated at `t()`.
    fn single_bands(world: &WorldParams, set: FieldSet) -> Vec<SeaState> {
        let layout = world.layout().unwrap();
        layout
            .iter()
            .map(|s| {
                let mut one =
                    SeaState::with_fields(world.clone(), &[BandChoice { index: s.index, n: s.n }], set).unwrap();
                one.update(t());
                one
            })
            .collect()
    }

    fn close(a: f64, b: f64, scale: f64) -> bool {
        (a - b).abs() <= 1e-9 * scale.max(1e-12)
    }

    /// Within the rounding of an `f32` product (the moments square the fields in `f32`).
    fn close_f32(a: f64, b: f64, scale: f64) -> bool {
        (a - b).abs() <= 1e-6 * scale.max(1e-12)
    }

    #[test]
    fn a_covariance_is_the_second_moments_less_the_squared_means() {
        let m = SlopeMoments { first: [1.0, 2.0], second: [5.0, 8.0, 3.0] };
        assert_eq!(m.covariance(), [4.0, 4.0, 1.0]);
    }

    /// The talk's combination rule makes the bands' slope covariances add (their slopes are
    /// independent), and first moments add: checked against each band computed alone, for both
    /// field sets and filters. One band's moments are checked against its grid written out: at
    /// a grid point the bilinear moments are the point's slope and its squares, and at a cell's
    /// centre the means of the four corners'.
    #[test]
    fn bands_add_their_slope_means_and_covariances() {
        let world = test_world();
        assert!(world.layout().unwrap().len() >= 3, "the rule needs several bands to be tried");
        for set in [FieldSet::All, FieldSet::Displacement] {
            let mut sea =
                SeaState::with_fields(world.clone(), &SeaState::new(world.clone()).unwrap().band_choices(), set)
                    .unwrap();
            sea.update(t());
            let singles = single_bands(&world, set);
            for filter in [Filter::Bilinear, Filter::Bicubic] {
                for p in points(40) {
                    let m = sea.slope_moments(p[0], p[1], filter);
                    let (mut first, mut cov) = ([0.0; 2], [0.0; 3]);
                    for s in &singles {
                        let b = s.slope_moments(p[0], p[1], filter);
                        let c = b.covariance();
                        if set == FieldSet::Displacement {
                            // One band's second moments are the squares of its slope.
                            let f = b.first;
                            let want = [f[0] * f[0], f[1] * f[1], f[0] * f[1]];
                            for k in 0..3 {
                                assert!(close_f32(b.second[k], want[k], want[0] + want[1]), "{filter:?} {p:?}: {b:?}");
                            }
                        }
                        for (f, b) in first.iter_mut().zip(b.first) {
                            *f += b;
                        }
                        for (v, c) in cov.iter_mut().zip(c) {
                            *v += c;
                        }
                    }
                    let scale = m.second[0].abs() + m.second[1].abs();
                    let got = m.covariance();
                    for k in 0..2 {
                        assert!(
                            close(m.first[k], first[k], scale.sqrt()),
                            "{set:?} {filter:?} {p:?}: mean {k} {m:?} vs {first:?}"
                        );
                    }
                    for k in 0..3 {
                        assert!(
                            close(got[k], cov[k], scale),
                            "{set:?} {filter:?} {p:?}: covariance {k} {got:?} vs {cov:?}"
                        );
                    }
                    assert_eq!(sea.slope(p[0], p[1], filter), m.first);
                    if filter == Filter::Bilinear && set == FieldSet::All {
                        // Non-negative weights: a covariance matrix.
                        assert!(
                            got[0] >= -1e-12 && got[1] >= -1e-12 && got[2] * got[2] <= got[0] * got[1] + 1e-12,
                            "{got:?}"
                        );
                    }
                }
            }
        }
        // One band with all fields, written out from its grid.
        let singles = single_bands(&world, FieldSet::All);
        let one = &singles[1];
        let f = &one.bands()[0];
        let (n, dx) = (f.spec.n, f.spec.dx());
        let slope = |ix: usize, iy: usize| f.slope((iy % n) * n + ix % n).map(f64::from);
        for (ix, iy) in [(0usize, 0usize), (5, 9), (n - 1, 3)] {
            let (x, y) = (ix as f64 * dx, iy as f64 * dx);
            let m = one.slope_moments(x, y, Filter::Bilinear);
            let s = slope(ix, iy);
            for k in 0..2 {
                assert!(
                    close_f32(m.first[k], s[k], s[0].abs() + s[1].abs()),
                    "grid point ({ix}, {iy}): {m:?} vs {s:?}"
                );
            }
            let want = [s[0] * s[0], s[1] * s[1], s[0] * s[1]];
            for k in 0..3 {
                assert!(close_f32(m.second[k], want[k], want[0] + want[1]), "grid point ({ix}, {iy}): {m:?}");
            }
            let m = one.slope_moments(x + 0.5 * dx, y + 0.5 * dx, Filter::Bilinear);
            let c = [slope(ix, iy), slope(ix + 1, iy), slope(ix, iy + 1), slope(ix + 1, iy + 1)];
            let mean = |g: &dyn Fn([f64; 2]) -> f64| c.iter().map(|&s| g(s)).sum::<f64>() / 4.0;
            let want = [
                mean(&|s| s[0]),
                mean(&|s| s[1]),
                mean(&|s| s[0] * s[0]),
                mean(&|s| s[1] * s[1]),
                mean(&|s| s[0] * s[1]),
            ];
            let got = [m.first[0], m.first[1], m.second[0], m.second[1], m.second[2]];
            for k in 0..5 {
                assert!(
                    close_f32(got[k], want[k], want[2] + want[3]),
                    "centre of cell ({ix}, {iy}): {got:?} vs {want:?}"
                );
            }
        }
    }

    /// At the origin every band's grid has a point, so the bilinear moments, displacement and
    /// Jacobian there are the sums of the bands' samples: the direct sum of every mode, within
    /// the fields' `f32` rounding. A sea of the displacement fields alone takes its slope and
    /// Jacobian from the derivative of its reconstruction instead: checked by central
    /// differences of the (C1) bicubic reconstruction itself. Bounds at about twice the
    /// figures measured (`cargo test -p swell-shared --lib -- sea::state --nocapture` prints
    /// them): at the origin 4.6e-8 m, 2.3e-8 and 2.0e-8 off the direct sum (the fields'
    /// `f32` rounding); the reconstruction's Jacobian and slope 4.6e-5 and 6.7e-5 off central
    /// differences of step 1 mm; the two sets' Jacobians 0.037 apart.
    #[test]
    fn the_queries_at_a_common_grid_point_are_the_direct_sum() {
        let world = test_world();
        let sea = SeaState::at(world.clone(), t()).unwrap();
        let oracle = DirectSum::new(&world, t()).unwrap();
        let (o, rms) = (oracle.sample(0.0, 0.0), oracle.variance().sqrt());
        let d = sea.displacement(0.0, 0.0, Filter::Bilinear);
        for k in 0..3 {
            assert!((d[k] - o.displacement[k]).abs() < 1e-7, "displacement {k}: {d:?} vs {:?}", o.displacement);
        }
        let s = sea.slope(0.0, 0.0, Filter::Bilinear);
        for k in 0..2 {
            assert!((s[k] - o.slope[k]).abs() < 5e-8, "slope {k}: {s:?} vs {:?}", o.slope);
        }
        let [a, b, c] = o.derivatives;
        let want = (1.0 + a) * (1.0 + b) - c * c;
        let got = sea.jacobian(0.0, 0.0, Filter::Bilinear);
        let de = (0..3).map(|k| (d[k] - o.displacement[k]).abs()).fold(0.0, f64::max);
        let se = (0..2).map(|k| (s[k] - o.slope[k]).abs()).fold(0.0, f64::max);
        eprintln!(
            "at the origin: displacement {de:.2e} m (rms {rms:.3} m), slope {se:.2e}, jacobian {:.2e}",
            (got - want).abs()
        );
        assert!((got - want).abs() < 5e-8, "jacobian {got} vs {want}");
        assert!((got - 1.0).abs() > 1e-3, "the test needs a sea that is not flat at the origin: J = {got}");

        let mut thin = SeaState::with_fields(world.clone(), &sea.band_choices(), FieldSet::Displacement).unwrap();
        thin.update(t());
        assert_eq!(thin.field_set(), FieldSet::Displacement);
        let h = 1e-3;
        let mut worst = [0.0f64; 3];
        for p in points(24) {
            let (x, y) = (p[0], p[1]);
            let at = |x: f64, y: f64| thin.displacement(x, y, Filter::Bicubic);
            let (xp, xm, yp, ym) = (at(x + h, y), at(x - h, y), at(x, y + h), at(x, y - h));
            let dd = |a: [f64; 3], b: [f64; 3], k: usize| (a[k] - b[k]) / (2.0 * h);
            let jac = (1.0 + dd(xp, xm, 0)) * (1.0 + dd(yp, ym, 1)) - dd(yp, ym, 0) * dd(xp, xm, 1);
            let got = thin.jacobian(x, y, Filter::Bicubic);
            worst[0] = worst[0].max((got - jac).abs());
            assert!((got - jac).abs() < 1e-4, "{p:?}: jacobian {got} vs differences {jac}");
            let s = thin.slope(x, y, Filter::Bicubic);
            let (sx, sy) = (dd(xp, xm, 2), dd(yp, ym, 2));
            worst[1] = worst[1].max((s[0] - sx).abs().max((s[1] - sy).abs()));
            let analytic = sea.jacobian(x, y, Filter::Bicubic);
            worst[2] = worst[2].max((got - analytic).abs());
            assert!((s[0] - sx).abs() < 1.5e-4 && (s[1] - sy).abs() < 1.5e-4, "{p:?}: slope {s:?} vs ({sx}, {sy})");
            // And the two sets agree up to their reconstructions' error.
            assert!((got - analytic).abs() < 0.08, "{p:?}: jacobian {got} vs the analytic {analytic}");
        }
        eprintln!("displacement fields alone: jacobian {:.2e}, slope {:.2e} off central differences; jacobian {:.2e} off the analytic", worst[0], worst[1], worst[2]);
    }

    /// The batched queries are the single query, bit for bit, across several of
    /// `water_heights`' slices and a partial one, for both methods and filters.
    #[test]
    fn batches_answer_as_single_queries() {
        let mut sea = SeaState::at(test_world(), t()).unwrap();
        let ps = points(2 * WATER_BATCH + 37);
        let (xs, ys): (Vec<f64>, Vec<f64>) = ps.iter().map(|p| (p[0], p[1])).unzip();
        for filter in [Filter::Bilinear, Filter::Bicubic] {
            sea.set_filter(filter);
            assert_eq!(sea.filter(), filter);
            let mut out = vec![f64::NAN; ps.len()];
            sea.water_heights(&xs, &ys, &mut out);
            for (p, h) in ps.iter().zip(&out) {
                assert_eq!(h.to_bits(), sea.water_height(p[0], p[1]).to_bits(), "{filter:?} {p:?}");
            }
            for method in [HeightMethod::robust(), HeightMethod::fixed_point(3)] {
                let blank = sea.height_at(0.0, 0.0, HeightMethod::fixed_point(0));
                let mut q = vec![blank; ps.len()];
                sea.height_queries(&xs, &ys, method, &mut q);
                for (p, q) in ps.iter().zip(&q) {
                    assert_eq!(*q, sea.height_at(p[0], p[1], method), "{filter:?} {method:?} {p:?}");
                }
            }
        }
        // The filter the trait queries read is the one set.
        sea.set_filter(Filter::Bilinear);
        let bilinear = sea.water_height(3.3, 4.4);
        sea.set_filter(Filter::Bicubic);
        assert_ne!(bilinear, sea.water_height(3.3, 4.4));
        assert_eq!(DisplacedSurface::displacement(&sea, 3.3, 4.4), sea.displacement(3.3, 4.4, Filter::Bicubic));
        assert_eq!(
            DisplacedSurface::displacement_and_jacobian(&sea, 3.3, 4.4),
            sea.displacement_and_jacobian_with(3.3, 4.4, Filter::Bicubic)
        );
        assert_ne!(sea.displacement(3.3, 4.4, Filter::Bilinear), sea.displacement(3.3, 4.4, Filter::Bicubic));
        let q = sea.height_at(3.3, 4.4, HeightMethod::robust());
        assert_eq!(q.status, QueryStatus::Converged);
        assert!(q.height_m.abs() > 1e-3, "the test needs a sea with waves: {q:?}");
        for mismatched in [(3, 4, 4), (4, 3, 4), (4, 4, 3)] {
            let (xs, ys, mut out) = (vec![0.0; mismatched.0], vec![0.0; mismatched.1], vec![0.0; mismatched.2]);
            let r = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| sea.water_heights(&xs, &ys, &mut out)));
            assert!(r.is_err(), "water_heights took slices of {mismatched:?}");
            let mut q = vec![q; mismatched.2];
            let r = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
                sea.height_queries(&xs, &ys, HeightMethod::robust(), &mut q)
            }));
            assert!(r.is_err(), "height_queries took slices of {mismatched:?}");
        }
    }

    /// An update counts one evaluation and the set's transforms per band, once per time.
    #[test]
    fn updates_are_counted_once_per_time() {
        let world = test_world();
        let bands = world.layout().unwrap().len() as u64;
        for set in [FieldSet::All, FieldSet::Displacement] {
            let choices = SeaState::new(world.clone()).unwrap().band_choices();
            let mut sea = SeaState::with_fields(world.clone(), &choices, set).unwrap();
            assert_eq!(sea.time(), None);
            assert_eq!(sea.counters(), SeaCounters::default());
            assert_eq!(sea.band_choices(), choices);
            assert_eq!(sea.cascades().len() as u64, bands);
            sea.update(t());
            sea.update(t());
            let per = set.transforms() as u64;
            assert_eq!(sea.counters(), SeaCounters { band_updates: bands, transforms: per * bands }, "{set:?}");
            assert_eq!(sea.time(), Some(t()));
            let fields = sea.bands().to_vec();
            sea.update(WorldTime(t().0 + 1));
            assert_eq!(sea.counters(), SeaCounters { band_updates: 2 * bands, transforms: 2 * per * bands });
            assert_ne!(sea.bands()[0].packed(0), fields[0].packed(0), "a new time changes the fields");
        }
        // No bands: a flat sea that costs nothing.
        let mut flat = SeaState::with_bands(world.clone(), &[]).unwrap();
        flat.update(t());
        assert_eq!(flat.counters(), SeaCounters { band_updates: 0, transforms: 0 });
        assert_eq!(flat.water_height(12.0, -5.0), 0.0);
        assert_eq!(flat.jacobian(12.0, -5.0, Filter::Bicubic), 1.0);
        assert_eq!(flat.world(), &world);
        let at = SeaState::at(world.clone(), t()).unwrap();
        assert_eq!(at.time(), Some(t()));
        assert_eq!(at.field_set(), FieldSet::All);
    }

    #[test]
    fn band_choices_name_the_field_and_value_they_break() {
        let world = test_world();
        let layout = world.layout().unwrap();
        let last = layout.len() - 1;
        let specs = band_specs(&world, &[BandChoice { index: 0, n: 16 }, BandChoice { index: last, n: 1024 }]).unwrap();
        assert_eq!(specs, vec![BandSpec { n: 16, ..layout[0] }, BandSpec { n: 1024, ..layout[last] }]);
        assert_eq!(band_specs(&world, &[]).unwrap(), vec![]);
        let cases: [(&[BandChoice], &str, String); 6] = [
            (&[BandChoice { index: last + 1, n: 64 }], "index", (last + 1).to_string()),
            (&[BandChoice { index: 1, n: 64 }, BandChoice { index: 1, n: 64 }], "index", "1".into()),
            (&[BandChoice { index: 1, n: 64 }, BandChoice { index: 0, n: 64 }], "index", "0".into()),
            (&[BandChoice { index: 0, n: 8 }], "n", "8".into()),
            (&[BandChoice { index: 0, n: 2048 }], "n", "2048".into()),
            (&[BandChoice { index: 0, n: 96 }], "n", "96".into()),
        ];
        for (choices, field, value) in cases {
            let e = band_specs(&world, choices).unwrap_err();
            assert_eq!((e.field, e.value.as_str()), (field, value.as_str()), "{choices:?}: {e:?}");
            assert!(SeaState::with_bands(world.clone(), choices).is_err());
        }
    }
}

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

//! One band's fields at one time, and the field sets a role can ask for.
//!
//! The eight real fields of a band come out of the packed transforms in pairs (see
//! [`super`]) and are stored as the transforms leave them, one complex `f32` buffer per
//! transform, row-major (`i = iy * N + ix`, sample `(ix, iy)` at world `(ix L / N, iy L / N)`):
//!
//! ```text
//! packed[0][i] = h + i dh/dx        packed[1][i] = Dx + i Dy
//! packed[2][i] = dh/dy + i Jxx      packed[3][i] = Jyy + i Jxy
//! ```
//!
//! The sampler reads a grid point's `(Dx, Dy)` and `(h, dh/dx)` as two 8-byte loads and
//! works on the four lanes together ([`crate::sea::sample`]). A height query and a hull's
//! plane fit read only the displacement `(Dx, Dy, h)`; Newton's method takes its Jacobian
//! from the derivative of the reconstructed displacement, which the same taps give. So a
//! server computes [`FieldSet::Displacement`] (the first two transforms) and a client, whose
//! renderer and foam read slopes and the analytic Jacobian, [`FieldSet::All`] (four).

use serde::{Deserialize, Serialize};

use rustfft::num_complex::Complex32;

use crate::sea::bands::BandSpec;

/// Which of a band's fields a sea computes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FieldSet {
    /// `(Dx, Dy, h, dh/dx)`: two packed transforms a band. Everything a height query, a
    /// plane fit or a snapshot's sea height reads (the server's set). Slopes along `y` and
    /// the Jacobian come from the derivative of the reconstructed fields.
    Displacement,
    /// All eight fields: four packed transforms a band (a client's set: the renderer, foam
    /// and spray read the slopes and the analytic Jacobian).
    #[default]
    All,
}

impl FieldSet {
    /// Packed 2D inverse transforms per band and step.
    pub fn transforms(self) -> usize {
        match self {
            FieldSet::Displacement => 2,
            FieldSet::All => 4,
        }
    }

    /// Whether the analytic slope and Jacobian fields (`detail`) are computed.
    pub fn has_detail(self) -> bool {
        self == FieldSet::All
    }
}

/// The fields of one band at one time.
#[derive(Debug, Clone)]
pub struct BandFields {
    /// The band these fields belong to.
    pub spec: BandSpec,
    set: FieldSet,
    packed: Vec<Vec<Complex32>>,
}

impl BandFields {
    /// Zero fields of `spec` for `set`.
    pub fn zeroed(spec: BandSpec, set: FieldSet) -> Self {
        let nn = spec.n * spec.n;
        BandFields { spec, set, packed: vec![vec![Complex32::new(0.0, 0.0); nn]; set.transforms()] }
    }

    /// The field set these fields hold.
    pub fn set(&self) -> FieldSet {
        self.set
    }

    /// Packed transform `j` (see the module docs).
    ///
    /// # Panics
    ///
    /// If the field set does not compute transform `j`.
    pub fn packed(&self, j: usize) -> &[Complex32] {
        &self.packed[j]
    }

    /// Packed transform `j`, to write (the cascade's output; tests and references that build
    /// fields by hand).
    ///
    /// # Panics
    ///
    /// If the field set does not compute transform `j`.
    pub fn packed_mut(&mut self, j: usize) -> &mut [Complex32] {
        &mut self.packed[j]
    }

    pub(super) fn all_packed_mut(&mut self) -> &mut [Vec<Complex32>] {
        &mut self.packed
    }

    /// Height at grid sample `i`, m.
    #[inline]
    pub fn height(&self, i: usize) -> f32 {
        self.packed[0][i].re
    }

    /// Displacement `(Dx, Dy, h)` at sample `i`, m.
    #[inline]
    pub fn displacement(&self, i: usize) -> [f32; 3] {
        let d = self.packed[1][i];
        [d.re, d.im, self.packed[0][i].re]
    }

    /// Slope `(dh/dx, dh/dy)` at sample `i`.
    ///
    /// # Panics
    ///
    /// For [`FieldSet::Displacement`] fields, which hold no `dh/dy` (the sea's queries then
    /// differentiate the reconstruction instead).
    #[inline]
    pub fn slope(&self, i: usize) -> [f32; 2] {
        [self.packed[0][i].im, self.detail(2)[i].re]
    }

    /// Displacement derivatives `(Jxx, Jyy, Jxy)` at sample `i`.
    ///
    /// # Panics
    ///
    /// For [`FieldSet::Displacement`] fields.
    #[inline]
    pub fn derivatives(&self, i: usize) -> [f32; 3] {
        let (a, b) = (self.detail(2)[i], self.detail(3)[i]);
        [a.im, b.re, b.im]
    }

    /// The eight fields at sample `i`, `Dx, Dy, h, dh/dx, dh/dy, dDx/dx, dDy/dy, dDx/dy` (the
    /// order of [`crate::sea::oracle::OracleSample::fields`]): what the tests hold to the oracle.
    ///
    /// # Panics
    ///
    /// For [`FieldSet::Displacement`] fields.
    pub fn fields(&self, i: usize) -> [f32; 8] {
        let ([dx, dy, h], [sx, sy], [jxx, jyy, jxy]) = (self.displacement(i), self.slope(i), self.derivatives(i));
        [dx, dy, h, sx, sy, jxx, jyy, jxy]
    }

    /// This band's own Jacobian at sample `i` (the foam input of the talk).
    ///
    /// # Panics
    ///
    /// For [`FieldSet::Displacement`] fields.
    pub fn jacobian(&self, i: usize) -> f32 {
        let [a, b, c] = self.derivatives(i);
        (1.0 + a) * (1.0 + b) - c * c
    }

    #[inline]
    fn detail(&self, j: usize) -> &[Complex32] {
        match self.packed.get(j) {
            Some(p) => p,
            None => {
                panic!("band {}: the slope and Jacobian fields were not computed ({:?})", self.spec.index, self.set)
            }
        }
    }

    /// Spatial variance of the height field, m^2.
    pub fn height_variance(&self) -> f64 {
        let h = &self.packed[0];
        let n = h.len() as f64;
        let mean = h.iter().map(|c| c.re as f64).sum::<f64>() / n;
        h.iter().map(|c| (c.re as f64 - mean).powi(2)).sum::<f64>() / n
    }

    /// True when every stored value is finite.
    pub fn all_finite(&self) -> bool {
        self.packed.iter().flatten().all(|c| c.re.is_finite() && c.im.is_finite())
    }

    /// True when every stored value is zero (a flat band).
    pub fn all_zero(&self) -> bool {
        self.packed.iter().flatten().all(|c| c.re == 0.0 && c.im == 0.0)
    }
}

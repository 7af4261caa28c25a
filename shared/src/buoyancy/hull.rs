//! Ship classes: hull dimensions, mass and the layout of the water-height samples.
//!
//! The hull is a box of `length_m` x `beam_m` whose waterplane is the rectangle
//! `[-L/2, L/2] x [-B/2, B/2]` in the body frame (x forward, y to port, z up,
//! origin at the keel under the waterplane centre). For Archimedes the hull is a
//! prism whose horizontal section has the area `Cb * L * B` at every depth, where
//! `Cb` is the block coefficient (default 1.0, a true box). The keel-to-deck depth
//! is taken as twice the design draft ([`ShipClass::hull_depth`]).

use serde::{Deserialize, Serialize};

/// Gravitational acceleration (m/s^2).
pub use crate::sea::dispersion::GRAVITY;
/// Sea water density (kg/m^3).
pub const SEA_WATER_DENSITY: f64 = 1025.0;

/// Largest accepted hull length (m); anything longer is taken as a units mistake.
const MAX_LENGTH_M: f64 = 500.0;
/// Largest accepted design draft (m).
const MAX_DRAFT_M: f64 = 50.0;
/// Largest accepted mass (kg): one million tonnes.
const MAX_MASS_KG: f64 = 1.0e9;
/// Largest accepted number of water-height samples per ship.
const MAX_SAMPLES: usize = 4096;

/// Where on the waterplane the water height is sampled.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum SampleLayout {
    /// `along` x `across` cell centres of a regular grid over the rectangular waterplane.
    Grid {
        /// Number of sample columns along the keel (x).
        along: usize,
        /// Number of sample rows across the beam (y).
        across: usize,
    },
    /// Two rows of `n` cell-centred samples each: one along the keel (y = 0) over the
    /// length, one across the beam (x = 0) over the beam. For odd `n` both rows hold
    /// the centre point, which then counts twice in the plane fit.
    KeelAndBeam {
        /// Samples per row.
        n: usize,
    },
}

/// A ship class as read from the server's configuration.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ShipClass {
    /// Display name of the class.
    pub name: String,
    /// Waterline length (m).
    pub length_m: f64,
    /// Waterline beam (m).
    pub beam_m: f64,
    /// Design draft (m); the hull depth is twice this.
    pub draft_m: f64,
    /// Displacement mass (kg).
    pub mass_kg: f64,
    /// Block coefficient in (0, 1]: displaced volume / (L * B * draft). Defaults to 1.
    #[serde(default = "default_block_coefficient")]
    pub block_coefficient: f64,
    /// Where the water height is sampled.
    pub layout: SampleLayout,
}

fn default_block_coefficient() -> f64 {
    1.0
}

/// Why a [`ShipClass`] was rejected; the message names the field and the value.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum HullError {
    /// A numeric field is non-finite, non-positive or out of range.
    #[error("ship.{field} = {value}: {reason}")]
    BadValue {
        /// The field's name in the configuration.
        field: &'static str,
        /// The offending value.
        value: f64,
        /// What the value must be.
        reason: &'static str,
    },
    /// A sample-layout count is out of range.
    #[error("ship.layout.{field} = {value}: {reason}")]
    BadLayout {
        /// The field's name inside `layout`.
        field: &'static str,
        /// The offending count.
        value: usize,
        /// What the count must be.
        reason: &'static str,
    },
    /// The name is empty or only white space.
    #[error("ship.name = {0:?}: must not be empty")]
    EmptyName(String),
    /// The hull cannot float its mass: it would settle deeper than the hull is deep.
    #[error(
        "ship.mass_kg = {mass_kg}: the ship cannot float; it would settle at a draft of {equilibrium_draft_m} m, \
         deeper than its hull ({hull_depth_m} m = 2 * draft_m): lower mass_kg or raise length_m, beam_m or \
         block_coefficient"
    )]
    Sinks {
        /// The displacement mass (kg).
        mass_kg: f64,
        /// `mass / (rho * Cb * L * B)` (m).
        equilibrium_draft_m: f64,
        /// Keel to deck (m).
        hull_depth_m: f64,
    },
}

const POSITIVE: &str = "must be a positive finite number";

fn positive(field: &'static str, value: f64, max: f64, too_big: &'static str) -> Result<(), HullError> {
    if !(value.is_finite() && value > 0.0) {
        return Err(HullError::BadValue { field, value, reason: POSITIVE });
    }
    if value > max {
        return Err(HullError::BadValue { field, value, reason: too_big });
    }
    Ok(())
}

fn count(field: &'static str, value: usize, (min, max): (usize, usize), reason: &'static str) -> Result<(), HullError> {
    if value < min || value > max {
        return Err(HullError::BadLayout { field, value, reason });
    }
    Ok(())
}

impl ShipClass {
    /// Checks every field; the error names the first bad field and its value.
    pub fn validate(&self) -> Result<(), HullError> {
        if self.name.trim().is_empty() {
            return Err(HullError::EmptyName(self.name.clone()));
        }
        positive("length_m", self.length_m, MAX_LENGTH_M, "must be at most 500 m")?;
        positive("beam_m", self.beam_m, self.length_m, "must not exceed length_m")?;
        positive("draft_m", self.draft_m, MAX_DRAFT_M, "must be at most 50 m")?;
        positive("mass_kg", self.mass_kg, MAX_MASS_KG, "must be at most 1e9 kg")?;
        let cb = self.block_coefficient;
        positive("block_coefficient", cb, 1.0, "must be in (0, 1]")?;
        // A class that sinks has no pose at rest: its target pose would be far below the sea,
        // past what the wire carries (a tiny block coefficient reaches 1e23 m).
        let (equilibrium_draft_m, hull_depth_m) = (self.equilibrium_draft(), self.hull_depth());
        if equilibrium_draft_m.is_nan() || equilibrium_draft_m > hull_depth_m {
            return Err(HullError::Sinks { mass_kg: self.mass_kg, equilibrium_draft_m, hull_depth_m });
        }
        match self.layout {
            SampleLayout::Grid { along, across } => {
                count("along", along, (2, MAX_SAMPLES), "must be between 2 and 4096")?;
                count("across", across, (2, MAX_SAMPLES), "must be between 2 and 4096")?;
                count("along * across", along.saturating_mul(across), (4, MAX_SAMPLES), "at most 4096 samples")
            }
            SampleLayout::KeelAndBeam { n } => count("n", n, (2, MAX_SAMPLES / 2), "must be between 2 and 2048"),
        }
    }

    /// Number of water-height samples the layout gives.
    pub fn sample_count(&self) -> usize {
        match self.layout {
            SampleLayout::Grid { along, across } => along * across,
            SampleLayout::KeelAndBeam { n } => 2 * n,
        }
    }

    /// Body-frame sample `i` of [`Self::sample_points`] (no allocation).
    ///
    /// # Panics
    ///
    /// If `i >= self.sample_count()`.
    #[inline]
    pub fn sample_point(&self, i: usize) -> [f64; 2] {
        assert!(i < self.sample_count(), "sample {i} of {}", self.sample_count());
        let (l, b) = (self.length_m, self.beam_m);
        match self.layout {
            SampleLayout::Grid { along, across } => [cell(i / across, along, l), cell(i % across, across, b)],
            SampleLayout::KeelAndBeam { n } if i < n => [cell(i, n, l), 0.0],
            SampleLayout::KeelAndBeam { n } => [0.0, cell(i - n, n, b)],
        }
    }

    /// Body-frame (x forward, y to port) sample positions over the rectangular waterplane.
    pub fn sample_points(&self) -> Vec<[f64; 2]> {
        let (l, b) = (self.length_m, self.beam_m);
        match self.layout {
            SampleLayout::Grid { along, across } => {
                (0..along).flat_map(|i| (0..across).map(move |j| [cell(i, along, l), cell(j, across, b)])).collect()
            }
            SampleLayout::KeelAndBeam { n } => {
                let keel = (0..n).map(|i| [cell(i, n, l), 0.0]);
                keel.chain((0..n).map(|j| [0.0, cell(j, n, b)])).collect()
            }
        }
    }

    /// Effective waterplane area `Cb * L * B` (m^2).
    pub fn waterplane_area(&self) -> f64 {
        self.block_coefficient * self.length_m * self.beam_m
    }

    /// The waterplane area each sample stands for (m^2): an equal split of
    /// [`Self::waterplane_area`] over [`Self::sample_count`] samples.
    pub fn sample_area(&self) -> f64 {
        self.waterplane_area() / self.sample_count().max(1) as f64
    }

    /// Draft at which the displaced water weighs what the ship weighs (m):
    /// `mass / (rho * Cb * L * B)`.
    pub fn equilibrium_draft(&self) -> f64 {
        self.mass_kg / (SEA_WATER_DENSITY * self.waterplane_area())
    }

    /// Keel-to-deck depth of the box hull (m): twice the design draft.
    pub fn hull_depth(&self) -> f64 {
        2.0 * self.draft_m
    }

    /// Principal moments of inertia (kg m^2) about the body x, y, z axes of a
    /// uniform box of `L x B x hull_depth` with the ship's mass.
    pub fn inertia(&self) -> [f64; 3] {
        let (l2, b2, d2) = (self.length_m.powi(2), self.beam_m.powi(2), self.hull_depth().powi(2));
        let m = self.mass_kg / 12.0;
        [m * (b2 + d2), m * (l2 + d2), m * (l2 + b2)]
    }
}

/// Centre of cell `i` of `n` equal cells spanning `[-span/2, span/2]`.
fn cell(i: usize, n: usize, span: f64) -> f64 {
    span * ((i as f64 + 0.5) / n as f64 - 0.5)
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// A 40 m x 10 m sloop of 1025 t in a 5 x 3 grid: equilibrium draft 2.5 m.
    pub(crate) fn test_class() -> ShipClass {
        ShipClass {
            name: "sloop".into(),
            length_m: 40.0,
            beam_m: 10.0,
            draft_m: 3.0,
            mass_kg: 1_025_000.0,
            block_coefficient: 1.0,
            layout: SampleLayout::Grid { along: 5, across: 3 },
        }
    }

    #[test]
    fn equilibrium_draft_is_archimedes() {
        let c = test_class();
        let d = c.equilibrium_draft();
        assert!((d - 2.5).abs() < 1e-12, "allowed 1e-12, got diff {}", (d - 2.5).abs());
        let half = ShipClass { block_coefficient: 0.5, ..c };
        assert!((half.equilibrium_draft() - 5.0).abs() < 1e-12, "Cb 0.5 doubles the draft");
    }

    #[test]
    fn bad_values_name_field_and_value() {
        let c = ShipClass { beam_m: -3.0, ..test_class() };
        let msg = c.validate().unwrap_err().to_string();
        assert_eq!(msg, "ship.beam_m = -3: must be a positive finite number");
        let c = ShipClass { mass_kg: f64::NAN, ..test_class() };
        assert_eq!(c.validate().unwrap_err().to_string(), "ship.mass_kg = NaN: must be a positive finite number");
        let c = ShipClass { length_m: 5000.0, ..test_class() };
        assert!(c.validate().unwrap_err().to_string().starts_with("ship.length_m = 5000"));
        let c = ShipClass { layout: SampleLayout::KeelAndBeam { n: 1 }, ..test_class() };
        assert_eq!(c.validate().unwrap_err().to_string(), "ship.layout.n = 1: must be between 2 and 2048");
        let c = ShipClass { name: " ".into(), ..test_class() };
        assert!(c.validate().is_err(), "blank name accepted");
        assert_eq!(test_class().validate(), Ok(()));
    }

    /// Fuzz finding (`store_row`): a block coefficient of 8e-25 passed, and the ship's rest
    /// pose was 1e23 m below the sea, which no snapshot carries. A class that sinks is refused.
    #[test]
    fn a_hull_that_cannot_float_its_mass_is_refused() {
        let c = ShipClass { block_coefficient: 8.271806125530277e-25, ..test_class() };
        let msg = c.validate().unwrap_err().to_string();
        assert!(msg.starts_with("ship.mass_kg = 1025000: the ship cannot float"), "{msg}");
        assert!(msg.contains("deeper than its hull (6 m = 2 * draft_m)"), "{msg}");
        // Exactly at the hull depth floats (deck awash); a gram more sinks.
        let awash = ShipClass { mass_kg: 1025.0 * 400.0 * 6.0, ..test_class() };
        assert_eq!(awash.validate(), Ok(()));
        let over = ShipClass { mass_kg: awash.mass_kg * (1.0 + 1e-9), ..awash };
        assert!(matches!(over.validate(), Err(HullError::Sinks { .. })));
    }

    /// The field a class's validation names, or `None` if it passes.
    fn refused(c: &ShipClass) -> Option<&'static str> {
        match c.validate() {
            Ok(()) => None,
            Err(HullError::BadValue { field, .. } | HullError::BadLayout { field, .. }) => Some(field),
            Err(HullError::EmptyName(_)) => Some("name"),
            Err(HullError::Sinks { .. }) => Some("sinks"),
        }
    }

    /// Every bound of `validate` at its edge: the limit itself passes and the next value past
    /// it is refused with its field named; zero is not positive (REPORT.md "Mutation testing",
    /// the row of `hull.rs`: no test had tried a limit itself).
    #[test]
    fn every_bound_holds_at_its_edge() {
        let c = test_class;
        // The largest hull of all: 500 m x 500 m x 50 m of draft floats 1e9 kg at 3.9 m.
        let big = ShipClass { length_m: 500.0, beam_m: 500.0, draft_m: 50.0, mass_kg: 1e9, ..c() };
        assert_eq!(refused(&big), None);
        let past = |v: f64| v * (1.0 + 1e-12);
        let cases: [(&str, ShipClass, ShipClass); 5] = [
            ("length_m", ShipClass { length_m: 500.0, ..c() }, ShipClass { length_m: past(500.0), ..c() }),
            ("beam_m", ShipClass { beam_m: 40.0, ..c() }, ShipClass { beam_m: past(40.0), ..c() }),
            ("draft_m", ShipClass { draft_m: 50.0, ..c() }, ShipClass { draft_m: past(50.0), ..c() }),
            ("mass_kg", big.clone(), ShipClass { mass_kg: past(1e9), ..big.clone() }),
            (
                "block_coefficient",
                ShipClass { block_coefficient: 1.0, ..c() },
                ShipClass { block_coefficient: past(1.0), ..c() },
            ),
        ];
        for (field, at, over) in cases {
            assert_eq!(refused(&at), None, "{field} at its limit: {at:?}");
            assert_eq!(refused(&over), Some(field), "{field} past its limit: {over:?}");
        }
        for (field, zero) in [
            ("length_m", ShipClass { length_m: 0.0, ..c() }),
            ("beam_m", ShipClass { beam_m: 0.0, ..c() }),
            ("draft_m", ShipClass { draft_m: 0.0, ..c() }),
            ("mass_kg", ShipClass { mass_kg: 0.0, ..c() }),
            ("block_coefficient", ShipClass { block_coefficient: 0.0, ..c() }),
        ] {
            let msg = zero.validate().unwrap_err().to_string();
            assert_eq!(msg, format!("ship.{field} = 0: must be a positive finite number"));
        }
        let grid = |along, across| ShipClass { layout: SampleLayout::Grid { along, across }, ..c() };
        let keel = |n| ShipClass { layout: SampleLayout::KeelAndBeam { n }, ..c() };
        for (layout, field) in [
            (grid(2, 2), None),
            (grid(1, 4), Some("along")),
            (grid(4, 1), Some("across")),
            (grid(2048, 2), None),
            (grid(2, 2048), None),
            (grid(2049, 2), Some("along * across")),
            (grid(4096, 1), Some("across")),
            (grid(4097, 2), Some("along")),
            (grid(2, 4097), Some("across")),
            (keel(2), None),
            (keel(1), Some("n")),
            (keel(2048), None),
            (keel(2049), Some("n")),
        ] {
            assert_eq!(refused(&layout), field, "{:?}", layout.layout);
        }
    }

    /// `sample_count` and `sample_point` agree with `sample_points` in every layout, including
    /// grids that are not square and an odd keel-and-beam (whose centre counts twice).
    #[test]
    fn each_sample_is_the_one_the_list_gives() {
        for layout in [
            SampleLayout::Grid { along: 5, across: 3 },
            SampleLayout::Grid { along: 2, across: 7 },
            SampleLayout::KeelAndBeam { n: 4 },
            SampleLayout::KeelAndBeam { n: 5 },
        ] {
            let c = ShipClass { layout, ..test_class() };
            let pts = c.sample_points();
            assert_eq!(c.sample_count(), pts.len(), "{layout:?}");
            for (i, p) in pts.iter().enumerate() {
                assert_eq!(c.sample_point(i), *p, "{layout:?} sample {i}");
            }
        }
        let kb = ShipClass { layout: SampleLayout::KeelAndBeam { n: 5 }, ..test_class() };
        assert_eq!(kb.sample_count(), 10);
        assert_eq!(kb.sample_points()[2], [0.0, 0.0]);
        assert_eq!(kb.sample_points()[7], [0.0, 0.0]);
        assert_eq!(kb.sample_point(5), [0.0, -4.0]);
        assert_eq!(kb.sample_point(9), [0.0, 4.0]);
    }

    /// The box's principal moments against a sum over a lattice of equal point masses filling
    /// it (the midpoint rule: each moment is low by a factor `1 - 1/n^2` per axis, 2.4e-4 at
    /// n = 64), for a hull whose three sides differ, so that no two axes can be mistaken.
    #[test]
    fn the_moments_of_inertia_are_the_boxs() {
        let c = test_class(); // 40 m x 10 m x 6 m deep
        let n = 64;
        let dm = c.mass_kg / (n * n * n) as f64;
        let at = |i: usize, side: f64| side * ((i as f64 + 0.5) / n as f64 - 0.5);
        let mut sum = [0.0f64; 3];
        for i in 0..n {
            for j in 0..n {
                for k in 0..n {
                    let (x, y, z) = (at(i, c.length_m), at(j, c.beam_m), at(k, c.hull_depth()));
                    sum[0] += dm * (y * y + z * z);
                    sum[1] += dm * (x * x + z * z);
                    sum[2] += dm * (x * x + y * y);
                }
            }
        }
        let inertia = c.inertia();
        for axis in 0..3 {
            let rel = (inertia[axis] - sum[axis]).abs() / sum[axis];
            assert!(
                rel < 1e-3,
                "axis {axis}: {} against the lattice's {} (relative {rel:e}, allowed 1e-3)",
                inertia[axis],
                sum[axis]
            );
        }
    }

    #[test]
    #[should_panic(expected = "sample 15 of 15")]
    fn a_sample_past_the_last_panics() {
        test_class().sample_point(15);
    }

    #[test]
    fn samples_cover_waterplane_symmetrically() {
        let c = test_class();
        let pts = c.sample_points();
        assert_eq!(pts.len(), 15);
        let (sx, sy) = pts.iter().fold((0.0, 0.0), |(a, b), p| (a + p[0], b + p[1]));
        assert!(sx.abs() < 1e-12 && sy.abs() < 1e-12, "centroid off by ({sx}, {sy})");
        assert!(pts.iter().all(|p| p[0].abs() < 20.0 && p[1].abs() < 5.0), "sample outside hull");
        let total = c.sample_area() * pts.len() as f64;
        assert!((total - 400.0).abs() < 1e-9, "areas sum to {total}, allowed 1e-9 from 400");
        let kb = ShipClass { layout: SampleLayout::KeelAndBeam { n: 4 }, ..c };
        let pts = kb.sample_points();
        assert_eq!(pts.len(), 8);
        assert_eq!(pts[0], [-15.0, 0.0]);
        assert_eq!(pts[7], [0.0, 3.75]);
    }

    #[test]
    fn deserializes_with_tagged_layout_and_rejects_unknown_fields() {
        let json = r#"{"name":"brig","length_m":30,"beam_m":8,"draft_m":3,"mass_kg":4e5,
            "layout":{"kind":"keel_and_beam","n":6}}"#;
        let c: ShipClass = serde_json::from_str(json).expect("valid class");
        assert_eq!(c.layout, SampleLayout::KeelAndBeam { n: 6 });
        assert_eq!(c.block_coefficient, 1.0);
        let bad = json.replace("\"n\":6}", "\"n\":6},\"sails\":3");
        assert!(serde_json::from_str::<ShipClass>(&bad).is_err(), "unknown field accepted");
    }
}

//! A ship's whole dynamic state as one record: what a store keeps, what a neighbour is
//! offered, and what a restart continues from. Encoded only through
//! [`swell_shared::net::codec`]; a record may come from a damaged file or a neighbour, so
//! [`ShipRecord::entity`] validates every number before it becomes a ship.

use serde::{Deserialize, Serialize};
use swell_shared::buoyancy::{
    Pose, PoseSpring, SailParams, SailState, SampleLayout, Ship, ShipClass, ShipInput, SpringParams,
};

use crate::sim::ShipEntity;

/// Everything about one ship that a restart or a neighbour needs to continue it exactly.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ShipRecord {
    /// Ship id (unique in the grid).
    pub id: u32,
    /// Ownership epoch: 0 at spawn, one more at every transfer.
    pub epoch: u64,
    /// World time (us) of this state.
    pub time_us: i64,
    /// The ship class.
    pub class: ClassRecord,
    /// Sailing performance.
    pub sail_params: SailParams,
    /// Spring tuning.
    pub spring_params: SpringParams,
    /// Sailing state: x, y, heading, speed.
    pub sail: [f64; 4],
    /// Spring position (m).
    pub spring_position: [f64; 3],
    /// Spring velocity (m/s).
    pub spring_velocity: [f64; 3],
    /// Spring orientation quaternion: w, x, y, z.
    pub spring_orientation: [f64; 4],
    /// Spring angular rate (rad/s).
    pub spring_angular_velocity: [f64; 3],
    /// The pose after the last step.
    pub pose: Pose,
    /// Helm and sail in force.
    pub input: [f64; 2],
    /// Water height under the ship at the last step (m).
    pub sea_height_m: f64,
    /// The resume token of the player who steers it, if any.
    pub token: Option<u64>,
}

impl ShipRecord {
    /// The record of a simulated ship.
    pub fn of(e: &ShipEntity, epoch: u64, token: Option<u64>) -> ShipRecord {
        let s = &e.ship;
        let q = s.spring.orientation;
        ShipRecord {
            id: e.id,
            epoch,
            time_us: e.time_us,
            class: ClassRecord::of(&s.class),
            sail_params: s.sail_params,
            spring_params: s.spring_params,
            sail: [s.sail.x, s.sail.y, s.sail.heading, s.sail.speed],
            spring_position: s.spring.position,
            spring_velocity: s.spring.velocity,
            spring_orientation: [q.w, q.v[0], q.v[1], q.v[2]],
            spring_angular_velocity: s.spring.angular_velocity,
            pose: s.pose,
            input: [e.input.helm, e.input.sail],
            sea_height_m: e.sea_height_m,
            token,
        }
    }

    /// Checks that every number is finite and the class is valid (a record may come from a
    /// neighbour or from a damaged file).
    pub fn validate(&self) -> Result<(), String> {
        let p = &self.pose;
        let angles = [p.heading, p.pitch, p.roll, self.sea_height_m];
        let numbers = self
            .sail
            .iter()
            .chain(&self.spring_position)
            .chain(&self.spring_velocity)
            .chain(&self.spring_orientation)
            .chain(&self.spring_angular_velocity)
            .chain(&p.position)
            .chain(&angles)
            .chain(&self.input);
        if let Some(x) = numbers.into_iter().find(|x| !x.is_finite()) {
            return Err(format!("ship {}: non-finite state value {x}", self.id));
        }
        if self.sail.iter().take(2).chain(&p.position).chain(&self.spring_position).any(|x| x.abs() > 1e9) {
            return Err(format!("ship {}: position beyond 1e9 m", self.id));
        }
        // A ship lives near the sea's surface; a heave of 1e9 m is a damaged value.
        if let Some(z) = [self.spring_position[2], p.position[2]].into_iter().find(|z| z.abs() > 1e4) {
            return Err(format!("ship {}: height {z} m beyond 1e4 m of the sea", self.id));
        }
        // The spring's state drives the next pose: a wild one (a neighbour's bug, a damaged
        // row) sends the ship 1e245 m deep in one step (fuzz finding, issue #14).
        let rates = self.spring_velocity.iter().chain(&self.spring_angular_velocity).chain(&self.sail[3..]);
        if let Some(x) = rates.into_iter().find(|x| x.abs() > 1e4) {
            return Err(format!("ship {}: speed or turn rate {x} beyond 1e4 (m/s, rad/s)", self.id));
        }
        let norm = self.spring_orientation.iter().map(|x| x * x).sum::<f64>().sqrt();
        if (norm - 1.0).abs() > 1e-6 {
            return Err(format!("ship {}: spring_orientation has norm {norm}, not 1", self.id));
        }
        self.spring_params.validate().map_err(|e| format!("ship {}: {e}", self.id))?;
        self.sail_params.validate().map_err(|e| format!("ship {}: {e}", self.id))?;
        self.class.class().validate().map_err(|e| format!("ship {}: {e}", self.id))
    }

    /// The simulated ship this record describes.
    pub fn entity(&self) -> Result<ShipEntity, String> {
        self.validate()?;
        let [x, y, heading, speed] = self.sail;
        let mut ship = Ship::new(self.class.class(), x, y, heading).map_err(|e| e.to_string())?;
        ship.sail_params = self.sail_params;
        ship.spring_params = self.spring_params;
        ship.sail = SailState { x, y, heading, speed };
        let [w, qx, qy, qz] = self.spring_orientation;
        ship.spring = PoseSpring {
            position: self.spring_position,
            velocity: self.spring_velocity,
            orientation: swell_shared::buoyancy::rotation::Quat { w, v: [qx, qy, qz] },
            angular_velocity: self.spring_angular_velocity,
        };
        ship.pose = self.pose;
        ship.time = self.time_us as f64 * 1e-6;
        Ok(ShipEntity {
            id: self.id,
            ship,
            input: ShipInput { helm: self.input[0], sail: self.input[1] },
            sea_height_m: self.sea_height_m,
            time_us: self.time_us,
        })
    }
}

/// A ship class in a form the binary codec can carry (the scene file's class is an
/// internally tagged enum, which only self-describing formats decode).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ClassRecord {
    /// Display name.
    pub name: String,
    /// Waterline length, beam and design draft (m).
    pub dimensions_m: [f64; 3],
    /// Displacement mass (kg).
    pub mass_kg: f64,
    /// Block coefficient.
    pub block_coefficient: f64,
    /// Sample layout: `(0, along, across)` for a grid, `(1, n, 0)` for keel and beam.
    pub layout: (u8, u32, u32),
}

impl ClassRecord {
    /// The record of a class.
    pub fn of(c: &ShipClass) -> ClassRecord {
        let layout = match c.layout {
            SampleLayout::Grid { along, across } => (0, along as u32, across as u32),
            SampleLayout::KeelAndBeam { n } => (1, n as u32, 0),
        };
        ClassRecord {
            name: c.name.clone(),
            dimensions_m: [c.length_m, c.beam_m, c.draft_m],
            mass_kg: c.mass_kg,
            block_coefficient: c.block_coefficient,
            layout,
        }
    }

    /// The class (to be validated by the caller).
    pub fn class(&self) -> ShipClass {
        let layout = match self.layout {
            (0, along, across) => SampleLayout::Grid { along: along as usize, across: across as usize },
            (_, n, _) => SampleLayout::KeelAndBeam { n: n as usize },
        };
        let [length_m, beam_m, draft_m] = self.dimensions_m;
        ShipClass {
            name: self.name.clone(),
            length_m,
            beam_m,
            draft_m,
            mass_kg: self.mass_kg,
            block_coefficient: self.block_coefficient,
            layout,
        }
    }
}

#[cfg(test)]
pub(super) mod tests {
    use swell_shared::buoyancy::{SampleLayout, Ship, ShipClass, ShipInput};

    use super::*;

    fn galleon() -> ShipClass {
        ShipClass {
            name: "galleon".into(),
            length_m: 48.0,
            beam_m: 13.0,
            draft_m: 5.0,
            mass_kg: 1.1e6,
            block_coefficient: 0.55,
            layout: SampleLayout::KeelAndBeam { n: 8 },
        }
    }

    /// A sailing galleon with every part of its state away from zero (its spring turned
    /// by the heading, so no quaternion component is trivially 0 or 1).
    pub(crate) fn record() -> ShipRecord {
        let mut ship = Ship::new(galleon(), 120.0, -40.0, 0.7).unwrap();
        ship.sail.speed = 4.5;
        ship.spring.velocity = [0.1, -0.2, 0.3];
        ship.spring.angular_velocity = [0.01, 0.02, -0.03];
        let q = ship.spring.orientation;
        assert!(q.w != 1.0 && q.v.iter().any(|&c| c != 0.0), "an orientation with a turn: {q:?}");
        let e = ShipEntity {
            id: 7,
            ship,
            input: ShipInput { helm: -0.25, sail: 0.5 },
            sea_height_m: 0.4,
            time_us: 2_500_000,
        };
        let r = ShipRecord::of(&e, 3, Some(0xBEEF));
        assert!(r.validate().is_ok(), "{:?}", r.validate());
        r
    }

    /// A record keeps the epoch and token it was made with, its class (a keel-and-beam layout
    /// as well as a grid) and its clock: the ship it rebuilds runs at the record's time.
    #[test]
    fn a_record_rebuilds_its_class_and_its_clock() {
        let r = record();
        assert_eq!((r.id, r.epoch, r.token, r.time_us), (7, 3, Some(0xBEEF), 2_500_000));
        assert_eq!(r.class.layout, (1, 8, 0));
        let e = r.entity().unwrap();
        assert_eq!(e.ship.class, galleon());
        assert_eq!(e.ship.time, 2.5, "the ship's clock is the record's time in seconds");
        assert_eq!(e.sea_height_m, 0.4);
        assert_eq!(ShipRecord::of(&e, 3, Some(0xBEEF)), r);
        let grid = ShipClass { layout: SampleLayout::Grid { along: 6, across: 3 }, ..galleon() };
        let c = ClassRecord::of(&grid);
        assert_eq!(c.layout, (0, 6, 3));
        assert_eq!(c.class(), grid);
    }

    /// Every damaged value is refused with the ship and the value named, and each bound
    /// holds up to its edge: a position of 1e9 m, a height of 1e4 m, a rate of 1e4 and an
    /// orientation within 1e-6 of unit norm pass; just beyond each does not.
    #[test]
    fn validation_refuses_each_damaged_value_and_passes_each_edge() {
        let refused = |f: &dyn Fn(&mut ShipRecord), want: &str| {
            let mut r = record();
            f(&mut r);
            let err = r.validate().expect_err(want);
            assert!(err.starts_with("ship 7: ") && err.contains(want), "{err:?}, want {want:?}");
            assert_eq!(r.entity().err(), Some(err), "entity() refuses what validate() refuses");
        };
        let passed = |f: &dyn Fn(&mut ShipRecord)| {
            let mut r = record();
            f(&mut r);
            r.validate().unwrap_or_else(|e| panic!("an edge value refused: {e}"));
        };
        // Non-finite values, wherever they are.
        refused(&|r| r.sail[2] = f64::NAN, "non-finite state value NaN");
        refused(&|r| r.spring_orientation[3] = f64::INFINITY, "non-finite state value inf");
        refused(&|r| r.pose.roll = f64::NEG_INFINITY, "non-finite state value -inf");
        refused(&|r| r.sea_height_m = f64::NAN, "non-finite");
        refused(&|r| r.input[1] = f64::NAN, "non-finite");
        // Positions: the sailing state's, the pose's and the spring's.
        passed(&|r| r.sail[0] = -1e9);
        refused(&|r| r.sail[1] = 1.000_001e9, "position beyond 1e9 m");
        refused(&|r| r.pose.position[0] = -1.000_001e9, "position beyond 1e9 m");
        refused(&|r| r.spring_position[1] = 1.000_001e9, "position beyond 1e9 m");
        // Heights.
        passed(&|r| {
            r.spring_position[2] = -1e4;
            r.pose.position[2] = 1e4;
        });
        refused(&|r| r.spring_position[2] = 10_000.5, "height 10000.5 m beyond 1e4 m");
        refused(&|r| r.pose.position[2] = -10_000.5, "height -10000.5 m beyond 1e4 m");
        // Rates: the spring's and the sailing speed.
        passed(&|r| {
            r.spring_velocity[0] = 1e4;
            r.spring_angular_velocity[2] = -1e4;
            r.sail[3] = 1e4;
        });
        refused(&|r| r.spring_velocity[2] = -10_001.0, "speed or turn rate -10001 beyond 1e4");
        refused(&|r| r.spring_angular_velocity[0] = 10_001.0, "speed or turn rate 10001 beyond 1e4");
        refused(&|r| r.sail[3] = 10_001.0, "speed or turn rate 10001 beyond 1e4");
        // The orientation's norm.
        let scale = |s: f64| move |r: &mut ShipRecord| r.spring_orientation.iter_mut().for_each(|q| *q *= s);
        passed(&scale(1.0 + 0.9e-6));
        passed(&scale(1.0 - 0.9e-6));
        refused(&scale(1.0 + 2e-6), "spring_orientation has norm 1.00000");
        refused(&scale(0.5), "spring_orientation has norm 0.");
        // The tuning and the class.
        refused(&|r| r.spring_params.half_life_s = -1.0, "spring.half_life_s = -1");
        refused(&|r| r.sail_params.max_speed_mps = 101.0, "sail_params.max_speed_mps = 101");
        refused(&|r| r.class.dimensions_m[1] = 60.0, "beam_m");
        refused(&|r| r.class.layout = (1, 1, 0), "ship.layout.n = 1");
    }
}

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

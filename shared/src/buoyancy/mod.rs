//! Buoyancy for Swell ships: sample the sea under the hull, fit a plane, spring the
//! pose toward it; plus a force-based method for comparison and the sailing model.
//!
//! [`Ship::step`] is the server's per-ship tick: sail, sample the sea, fit the
//! plane, take the target pose, spring toward it.

pub mod analytic;
pub mod eigen;
pub mod floating;
pub mod forces;
pub mod hull;
pub mod jerk;
pub mod plane_fit;
pub mod pose;
pub mod replica;
pub mod rotation;
pub mod sailing;
pub mod spring;
#[cfg(test)]
pub(crate) mod test_util;

pub use hull::{HullError, SampleLayout, ShipClass, GRAVITY, SEA_WATER_DENSITY};
pub use jerk::rms_angular_jerk;
pub use pose::{target_pose, Pose, TargetPose};
pub use sailing::{SailParams, SailState, ShipInput};
pub use spring::{PoseSpring, SpringParams};

use crate::surface::WaterSurface;

/// The true wind.
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Deserialize)]
pub struct Wind {
    /// Wind speed (m/s).
    pub speed: f64,
    /// Direction the wind blows towards (rad from +x, counter-clockwise), the
    /// convention of every scene and spectrum. (The sail model inside [`sailing`] works
    /// with the direction it blows from, `dir + pi`.)
    pub dir: f64,
}

impl Wind {
    /// The wind ships sail in on `world`: its first spectrum's (the wind sea), calm if it
    /// has none. Server and clients take it from here, so they sail alike.
    pub fn of_world(world: &crate::WorldParams) -> Wind {
        world.spectra.first().map_or(Wind::default(), |w| Wind { speed: w.wind_speed_mps, dir: w.wind_dir_rad })
    }
}

/// One ship as the server simulates it.
#[derive(Debug, Clone, PartialEq)]
pub struct Ship {
    /// The ship class (validated).
    pub class: ShipClass,
    /// Sailing performance.
    pub sail_params: SailParams,
    /// Spring tuning.
    pub spring_params: SpringParams,
    /// Authoritative position, heading and speed.
    pub sail: SailState,
    /// The sprung pose state.
    pub spring: PoseSpring,
    /// The pose after the last step.
    pub pose: Pose,
    /// The target pose of the last step.
    pub target: Option<TargetPose>,
    /// World time (s) of the last step.
    pub time: f64,
}

impl Ship {
    /// A ship of a validated `class` at rest, level at its equilibrium draft, at
    /// `(x, y)` facing `heading`, with default sailing and spring parameters.
    pub fn new(class: ShipClass, x: f64, y: f64, heading: f64) -> Result<Ship, HullError> {
        class.validate()?;
        let pose = Pose::level([x, y, -class.equilibrium_draft()], pose::wrap_angle(heading));
        Ok(Ship {
            class,
            sail_params: SailParams::default(),
            spring_params: SpringParams::default(),
            sail: SailState { x, y, heading: pose.heading, speed: 0.0 },
            spring: PoseSpring::at_rest(&pose),
            pose,
            target: None,
            time: 0.0,
        })
    }

    /// One tick of `dt` (s) ending at world time `t`, the instant `surface` is
    /// frozen at: sail, sample the sea, fit the plane, target pose, spring. A `dt`
    /// that is zero, negative or not finite changes nothing.
    ///
    /// The same as [`Self::sail`], then [`Self::sample_positions`], the water heights there
    /// and [`Self::settle`]: what a server runs for every ship at once, with the heights of
    /// all ships in one batch.
    pub fn step(
        &mut self,
        dt: f64,
        input: ShipInput,
        wind: Wind,
        surface: &(impl WaterSurface + ?Sized),
        t: f64,
    ) -> &Pose {
        if !self.sail(dt, input, wind) {
            return &self.pose;
        }
        let n = self.class.sample_count();
        let (mut xs, mut ys) = (vec![0.0; n], vec![0.0; n]);
        self.sample_positions(&mut xs, &mut ys);
        let hs: Vec<f64> = xs.iter().zip(&ys).map(|(&x, &y)| surface.water_height(x, y)).collect();
        self.settle(&xs, &ys, &hs, dt, t)
    }

    /// The first phase of a step: sail for `dt` (s). False, and nothing changes, for a `dt`
    /// that is zero, negative or not finite (the step then stops here).
    pub fn sail(&mut self, dt: f64, input: ShipInput, wind: Wind) -> bool {
        if !(dt.is_finite() && dt > 0.0) {
            return false;
        }
        sailing::step(&mut self.sail, &self.sail_params, input, wind.speed, wind.dir + std::f64::consts::PI, dt);
        true
    }

    /// The second phase: the world `(x, y)` of the hull's samples where the ship now is
    /// (each slice [`ShipClass::sample_count`] long), whose water heights [`Self::settle`]
    /// takes.
    pub fn sample_positions(&self, xs: &mut [f64], ys: &mut [f64]) {
        pose::sample_positions(&self.class, self.sail.x, self.sail.y, self.sail.heading, xs, ys);
    }

    /// The last phase of a step of `dt` (s) ending at world time `t`: the plane through the
    /// samples `(xs[i], ys[i], heights[i])`, the target pose and the spring.
    pub fn settle(&mut self, xs: &[f64], ys: &[f64], heights: &[f64], dt: f64, t: f64) -> &Pose {
        let points: Vec<rotation::Vec3> = xs.iter().zip(ys).zip(heights).map(|((&x, &y), &h)| [x, y, h]).collect();
        let s = &self.sail;
        let target = pose::target_pose_from_points(&self.class, s.x, s.y, s.heading, &points, Some(&self.pose));
        self.pose = self.spring.step(&target.pose, &self.spring_params, dt);
        self.target = Some(target);
        self.time = t;
        &self.pose
    }
}

#[cfg(test)]
mod tests {
    use super::analytic::{FlatSea, Swell, WaveSum};
    use super::hull::tests::test_class;
    use super::*;

    const CALM: Wind = Wind { speed: 0.0, dir: 0.0 };

    #[test]
    fn settles_level_at_equilibrium_draft_on_a_flat_sea() {
        let mut ship = Ship::new(test_class(), 50.0, -20.0, 1.0).expect("valid class");
        ship.pose = Pose { position: [50.0, -20.0, 0.0], heading: 1.0, pitch: 0.1, roll: -0.08 };
        ship.spring = PoseSpring::at_rest(&ship.pose);
        for i in 1..=300 {
            ship.step(0.1, ShipInput::default(), CALM, &FlatSea, i as f64 * 0.1);
        }
        let heave = ship.pose.position[2] + ship.class.equilibrium_draft();
        assert!(heave.abs() < 1e-9, "heave + d_eq = {heave:e}, allowed 1e-9");
        assert!(ship.pose.pitch.abs() < 1e-9 && ship.pose.roll.abs() < 1e-9, "not level: {:?}", ship.pose);
        assert!((ship.time - 30.0).abs() < 1e-12, "time not recorded: {}", ship.time);
    }

    #[test]
    fn ship_step_is_size_independent_for_a_constant_target() {
        for hz in [30.0, 10.0, 1.0, 0.5] {
            let dt = 1.0 / hz;
            let run = |n: usize, h: f64| {
                let mut ship = Ship::new(test_class(), 0.0, 0.0, 0.0).expect("valid");
                ship.spring =
                    PoseSpring::at_rest(&Pose { position: [0.0, 0.0, 1.0], heading: 0.0, pitch: 0.2, roll: 0.1 });
                (0..n).for_each(|_| _ = ship.step(h, ShipInput::default(), CALM, &FlatSea, 0.0));
                ship.pose
            };
            let (a, b) = (run(20, dt), run(2, 10.0 * dt));
            let err = (a.position[2] - b.position[2]).abs().max((a.pitch - b.pitch).abs()).max((a.roll - b.roll).abs());
            assert!(err < 1e-9, "{hz} Hz: 20 x dt vs 2 x 10 dt differ by {err:e}, allowed 1e-9");
        }
    }

    #[test]
    fn sails_through_a_wavy_sea_without_nan() {
        let mut ship = Ship::new(test_class(), 0.0, 0.0, 0.0).expect("valid");
        let wind = Wind { speed: 10.0, dir: 2.4 - std::f64::consts::PI };
        for i in 1..=600 {
            let t = i as f64 * 0.5;
            let sea =
                WaveSum { waves: vec![Swell::deep_water(1.0, 90.0, 0.3, t), Swell::deep_water(0.4, 35.0, -0.8, t)] };
            let p = ship.step(0.5, ShipInput { helm: 0.2, sail: 1.0 }, wind, &sea, t);
            assert!(p.position.iter().chain(&[p.pitch, p.roll, p.heading]).all(|x| x.is_finite()), "NaN at {t}");
            assert!(p.pitch.abs() < 0.3 && p.roll.abs() < 0.3, "implausible tilt {p:?} at {t}");
        }
        assert!(ship.sail.x.hypot(ship.sail.y) > 100.0, "never got under way: {:?}", ship.sail);
        assert!(Ship::new(ShipClass { beam_m: -3.0, ..test_class() }, 0.0, 0.0, 0.0).is_err(), "bad class accepted");
    }

    /// Ships sail in the wind of the world's first spectrum (the wind sea), not the swell's,
    /// and in a calm where the world has no spectrum.
    #[test]
    fn the_wind_is_the_first_spectrums() {
        let mut world = crate::sea::cascade::tests::test_world();
        let mut swell = world.spectra[0].clone();
        (world.spectra[0].wind_speed_mps, world.spectra[0].wind_dir_rad) = (9.0, 0.7);
        (swell.wind_speed_mps, swell.wind_dir_rad) = (14.0, -2.0);
        world.spectra.push(swell);
        assert_eq!(Wind::of_world(&world), Wind { speed: 9.0, dir: 0.7 });
        world.spectra.clear();
        assert_eq!(Wind::of_world(&world), Wind { speed: 0.0, dir: 0.0 });
    }

    /// `Ship::sail` is `sailing::step` in the wind as the sail model takes it, the direction
    /// it blows from (`dir + pi`): a ship running before the wind at dir 0 gathers way that
    /// one heading into it would not. A `dt` that is zero, negative or not finite is refused
    /// and changes nothing.
    #[test]
    fn sailing_takes_the_wind_from_where_it_blows_and_refuses_a_bad_dt() {
        let input = ShipInput { helm: 0.1, sail: 1.0 };
        for dir in [0.0, 0.3, 2.0, -2.5] {
            for heading in [0.0, 0.3, 1.5, -2.0, 3.1] {
                let wind = Wind { speed: 11.0, dir };
                let mut ship = Ship::new(test_class(), 3.0, -4.0, heading).expect("valid class");
                let mut want = ship.sail;
                for _ in 0..20 {
                    assert!(ship.sail(0.5, input, wind), "a dt of 0.5 s refused");
                    sailing::step(&mut want, &ship.sail_params, input, 11.0, dir + std::f64::consts::PI, 0.5);
                }
                let s = ship.sail;
                let err = (s.x - want.x).abs().max((s.y - want.y).abs()).max((s.speed - want.speed).abs());
                assert!(err < 1e-9, "wind {dir} heading {heading}: {s:?} against {want:?}");
            }
        }
        let [downwind, upwind] = [0.0, std::f64::consts::PI].map(|heading| {
            let mut ship = Ship::new(test_class(), 0.0, 0.0, heading).expect("valid class");
            (0..20)
                .for_each(|_| _ = ship.sail(0.5, ShipInput { helm: 0.0, sail: 1.0 }, Wind { speed: 11.0, dir: 0.0 }));
            ship.sail.speed
        });
        assert!(downwind > 1.0 && downwind > upwind + 1.0, "running {downwind} m/s, head to wind {upwind} m/s");
        let mut ship = Ship::new(test_class(), 3.0, -4.0, 0.5).expect("valid class");
        let before = ship.clone();
        for dt in [0.0, -0.5, f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
            assert!(!ship.sail(dt, input, Wind { speed: 11.0, dir: 0.5 }), "dt {dt} accepted");
            assert_eq!(ship, before, "dt {dt} changed the ship");
        }
    }
}

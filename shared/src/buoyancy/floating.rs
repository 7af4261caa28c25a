//! One `step(dt, surface)` shape for both buoyancy methods, so a report can run
//! them side by side at any tick rate.

use super::forces::ForceBody;
use super::hull::ShipClass;
use super::pose::{target_pose, Pose, TargetPose};
use super::spring::{PoseSpring, SpringParams};
use crate::surface::WaterSurface;

/// A body that floats on a water surface, stepped by `dt` seconds at a time.
pub trait FloatingBody {
    /// Advances by `dt` (s) on `surface` (frozen at the end of the step); a `dt`
    /// that is zero, negative or not finite is a no-op. Returns the new pose.
    fn step<S: WaterSurface + ?Sized>(&mut self, dt: f64, surface: &S) -> Pose;
    /// The current pose.
    fn pose(&self) -> Pose;
}

impl FloatingBody for ForceBody {
    fn step<S: WaterSurface + ?Sized>(&mut self, dt: f64, surface: &S) -> Pose {
        ForceBody::step(self, dt, surface)
    }
    fn pose(&self) -> Pose {
        ForceBody::pose(self)
    }
}

/// The plane-fit + spring method for a ship held at `(x, y, heading)`.
#[derive(Debug, Clone, PartialEq)]
pub struct SpringBody {
    /// The ship class.
    pub class: ShipClass,
    /// World x of the waterplane centre (m).
    pub x: f64,
    /// World y of the waterplane centre (m).
    pub y: f64,
    /// Heading (rad).
    pub heading: f64,
    /// Spring tuning.
    pub params: SpringParams,
    /// The sprung pose.
    pub spring: PoseSpring,
    /// The last target, if any step was taken.
    pub target: Option<TargetPose>,
}

impl SpringBody {
    /// A body at rest in `pose` (its x, y and heading are kept).
    pub fn new(class: ShipClass, pose: &Pose, params: SpringParams) -> SpringBody {
        let [x, y, _] = pose.position;
        SpringBody { class, x, y, heading: pose.heading, params, spring: PoseSpring::at_rest(pose), target: None }
    }
}

impl FloatingBody for SpringBody {
    fn step<S: WaterSurface + ?Sized>(&mut self, dt: f64, surface: &S) -> Pose {
        if !(dt.is_finite() && dt > 0.0) {
            return self.spring.pose();
        }
        let current = self.spring.pose();
        let target = target_pose(&self.class, self.x, self.y, self.heading, surface, Some(&current));
        self.target = Some(target);
        self.spring.step(&target.pose, &self.params, dt)
    }
    fn pose(&self) -> Pose {
        self.spring.pose()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::buoyancy::analytic::Swell;
    use crate::buoyancy::hull::tests::test_class;

    /// Max |pitch - atan(slope at the centre)| over 60..120 s on a 120 m, 1.5 m
    /// deep-water swell (period 8.8 s) running along the keel.
    fn max_pitch_error(body: &mut impl FloatingBody, hz: f64) -> f64 {
        let mut worst = 0.0_f64;
        for i in 1..=(120.0 * hz) as usize {
            let t = i as f64 / hz;
            let sea = Swell::deep_water(1.5, 120.0, 0.0, t);
            let p = body.step(1.0 / hz, &sea);
            if t > 60.0 {
                worst = worst.max((p.pitch - sea.slope(0.0, 0.0)[0].atan()).abs());
            }
        }
        worst
    }

    /// A spring body keeps its x, y and heading, starts at rest with no target, and a step
    /// that is not a positive finite time changes nothing; a step takes the plane fit's
    /// target and springs towards it.
    #[test]
    fn a_spring_body_steps_only_forward() {
        let c = test_class();
        let start = Pose { position: [7.0, -4.0, -2.0], heading: 0.6, pitch: 0.05, roll: -0.02 };
        let mut body = SpringBody::new(c.clone(), &start, SpringParams::default());
        assert_eq!((body.x, body.y, body.heading, body.target), (7.0, -4.0, 0.6, None));
        // The spring keeps its pose as a quaternion: the start to the last bit or so.
        let start = PoseSpring::at_rest(&start).pose();
        assert_eq!(FloatingBody::pose(&body), start);
        let sea = Swell::deep_water(1.5, 120.0, 0.3, 4.0);
        for dt in [0.0, -1.0, f64::NAN, f64::INFINITY] {
            assert_eq!(FloatingBody::step(&mut body, dt, &sea), start, "dt {dt}");
            assert_eq!(body.target, None, "dt {dt}");
        }
        let mut spring = body.spring;
        let want = target_pose(&c, 7.0, -4.0, 0.6, &sea, Some(&start));
        let got = FloatingBody::step(&mut body, 0.1, &sea);
        assert_eq!(body.target, Some(want));
        assert_eq!(got, spring.step(&want.pose, &SpringParams::default(), 0.1));
        assert_ne!(got, start);
        let mut force = ForceBody::new(c, &start);
        let same = force.clone().step(0.1, &sea);
        assert_eq!(FloatingBody::step(&mut force, 0.1, &sea), same, "the force body's own step");
        assert_eq!(FloatingBody::pose(&force), force.pose());
    }

    /// Measured (this test class): force 0.008 rad at 30 Hz, 0.049 at 1 Hz, 1.3
    /// (tumbling) at 0.5 Hz; spring 0.017 at 30 Hz (lag of the 0.25 s half-life plus
    /// the 11 % slope underestimate of a 40 m fit over a 120 m wave), 0.008 at 1 Hz.
    #[test]
    fn spring_beats_forces_at_low_tick_rates_on_a_swell() {
        let c = test_class();
        let start = Pose::level([0.0, 0.0, -c.equilibrium_draft()], 0.0);
        for hz in [1.0, 0.5] {
            let force = max_pitch_error(&mut ForceBody::new(c.clone(), &start), hz);
            let spring = max_pitch_error(&mut SpringBody::new(c.clone(), &start, SpringParams::default()), hz);
            assert!(spring < 0.02, "{hz} Hz: spring pitch error {spring}, allowed 0.02 rad");
            assert!(force > 2.0 * spring, "{hz} Hz: force error {force} not > 2 x spring {spring}");
        }
    }
}

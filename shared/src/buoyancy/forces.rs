//! The force-based method, for comparison: per-sample buoyancy forces on a rigid
//! body, integrated with semi-implicit (symplectic) Euler as a game engine would.
//!
//! For each sample at body point `(x_b, y_b, 0)` (on the keel plane), the water
//! height `h` under its world point gives the immersion `clamp(h - z, 0, depth)`
//! and an upward force `rho g A_sample * immersion` at that world point; gravity
//! acts at the centre of mass, which is taken at the body origin (the keel centre,
//! so the comparison is about integration, not hydrostatic stability). The inertia
//! is that of the uniform box hull. Damping uses the Box2D form
//! `v <- v / (1 + c dt)`. Non-finite water heights are skipped.
//!
//! At rest on a calm sea the heave natural frequency is `sqrt(g / d_eq)`; explicit
//! integration is unstable without damping once `w dt > 2`, and rings well before.

use super::hull::{ShipClass, GRAVITY, SEA_WATER_DENSITY};
use super::pose::Pose;
use super::rotation::{add_scaled, cross, Quat, Vec3};
use crate::surface::WaterSurface;

/// Default linear damping (1/s).
pub const DEFAULT_LINEAR_DAMPING: f64 = 0.5;
/// Default angular damping (1/s).
pub const DEFAULT_ANGULAR_DAMPING: f64 = 0.5;

/// A rigid box hull floating on per-sample buoyancy forces.
#[derive(Debug, Clone, PartialEq)]
pub struct ForceBody {
    /// The ship class (mass, inertia, samples).
    pub class: ShipClass,
    /// World position of the body origin (keel centre, also the centre of mass).
    pub position: Vec3,
    /// Linear velocity (m/s).
    pub velocity: Vec3,
    /// Body-to-world rotation.
    pub orientation: Quat,
    /// Angular velocity (rad/s, world axes).
    pub angular_velocity: Vec3,
    /// Linear damping c (1/s).
    pub linear_damping: f64,
    /// Angular damping c (1/s).
    pub angular_damping: f64,
    samples: Vec<[f64; 2]>,
}

impl ForceBody {
    /// A body at rest in `pose` with the default damping.
    pub fn new(class: ShipClass, pose: &Pose) -> ForceBody {
        let samples = class.sample_points();
        ForceBody {
            class,
            position: pose.position,
            velocity: [0.0; 3],
            orientation: pose.orientation(),
            angular_velocity: [0.0; 3],
            linear_damping: DEFAULT_LINEAR_DAMPING,
            angular_damping: DEFAULT_ANGULAR_DAMPING,
            samples,
        }
    }

    /// The current pose.
    pub fn pose(&self) -> Pose {
        Pose::from_orientation(self.position, self.orientation)
    }

    /// Net force (N) and torque about the centre of mass (N m), world axes.
    pub fn force_and_torque(&self, surface: &(impl WaterSurface + ?Sized)) -> (Vec3, Vec3) {
        let k = SEA_WATER_DENSITY * GRAVITY * self.class.sample_area();
        let depth = self.class.hull_depth();
        let mut force = [0.0, 0.0, -self.class.mass_kg * GRAVITY];
        let mut torque = [0.0; 3];
        for &[bx, by] in &self.samples {
            let r = self.orientation.rotate([bx, by, 0.0]);
            let p = add_scaled(self.position, 1.0, r);
            let h = surface.water_height(p[0], p[1]);
            if !h.is_finite() {
                continue;
            }
            let f = [0.0, 0.0, k * (h - p[2]).clamp(0.0, depth)];
            force = add_scaled(force, 1.0, f);
            torque = add_scaled(torque, 1.0, cross(r, f));
        }
        (force, torque)
    }

    /// One semi-implicit Euler step of `dt` (s): velocities from forces first, then
    /// positions from the new velocities. Zero, negative or non-finite `dt` is a no-op.
    pub fn step(&mut self, dt: f64, surface: &(impl WaterSurface + ?Sized)) -> Pose {
        if !(dt.is_finite() && dt > 0.0) {
            return self.pose();
        }
        let (force, torque) = self.force_and_torque(surface);
        let lin = 1.0 / (1.0 + self.linear_damping * dt);
        let ang = 1.0 / (1.0 + self.angular_damping * dt);
        self.velocity = add_scaled(self.velocity, dt / self.class.mass_kg, force).map(|v| v * lin);
        self.position = add_scaled(self.position, dt, self.velocity);
        let alpha = self.world_inverse_inertia(torque);
        self.angular_velocity = add_scaled(self.angular_velocity, dt, alpha).map(|w| w * ang);
        let turn = Quat::exp(self.angular_velocity.map(|w| w * dt));
        self.orientation = turn.compose(self.orientation).normalized();
        self.pose()
    }

    /// `I_world^-1 t = R I_body^-1 R^T t`.
    fn world_inverse_inertia(&self, t: Vec3) -> Vec3 {
        let body = self.orientation.conjugate().rotate(t);
        let i = self.class.inertia();
        self.orientation.rotate([body[0] / i[0], body[1] / i[1], body[2] / i[2]])
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::buoyancy::analytic::FlatSea;
    use crate::buoyancy::hull::tests::test_class;

    /// Runs `seconds` at `hz` from a pose 1 m high, pitched 0.1 rad and rolled
    /// 0.05 rad; returns the final pose and the largest |pitch| over the last half.
    fn drop_test(hz: f64, seconds: f64) -> (Pose, f64) {
        let class = test_class();
        let start =
            Pose { position: [0.0, 0.0, 1.0 - class.equilibrium_draft()], heading: 0.3, pitch: 0.1, roll: 0.05 };
        let mut body = ForceBody::new(class, &start);
        let n = (seconds * hz).round() as usize;
        let mut late_max = 0.0_f64;
        for i in 0..n {
            let p = body.step(1.0 / hz, &FlatSea);
            if i >= n / 2 {
                late_max = late_max.max(p.pitch.abs());
            }
        }
        (body.pose(), late_max)
    }

    #[test]
    fn equilibrium_is_at_rest() {
        let class = test_class();
        let body = ForceBody::new(class.clone(), &Pose::level([0.0, 0.0, -class.equilibrium_draft()], 0.0));
        let (f, t) = body.force_and_torque(&FlatSea);
        let scale = class.mass_kg * GRAVITY;
        assert!(f.iter().chain(&t).all(|x| x.abs() < 1e-9 * scale), "net force {f:?}, torque {t:?} at equilibrium");
    }

    #[test]
    fn settles_at_30_hz_on_a_flat_sea() {
        let class = test_class();
        let (p, _) = drop_test(30.0, 120.0);
        let heave_err = (p.position[2] + class.equilibrium_draft()).abs();
        assert!(heave_err < 1e-3, "30 Hz heave error {heave_err:e} after 120 s, allowed 1e-3");
        assert!(p.pitch.abs() < 1e-3 && p.roll.abs() < 1e-3, "30 Hz not level after 120 s: {p:?}");
    }

    /// A surface at one height everywhere, or not a number west of `x = 0`.
    struct Level(f64);
    impl WaterSurface for Level {
        fn water_height(&self, x: f64, _y: f64) -> f64 {
            if self.0.is_nan() && x >= 0.0 {
                0.0
            } else {
                self.0
            }
        }
    }

    /// The forces as the module's doc states them: each sample's immersion clamped to the
    /// hull's depth times `rho g A`, its torque `r x f`, gravity at the origin, and a sample
    /// under a height that is not a number left out.
    #[test]
    fn the_forces_are_the_clamped_immersions_and_their_moments() {
        let class = test_class();
        let k = SEA_WATER_DENSITY * GRAVITY * class.sample_area();
        let weight = class.mass_kg * GRAVITY;
        // Level, keel 1 m down: every sample 1 m immersed, no torque.
        let body = ForceBody::new(class.clone(), &Pose::level([5.0, -3.0, -1.0], 0.7));
        let (f, t) = body.force_and_torque(&FlatSea);
        assert!((f[2] - (15.0 * k - weight)).abs() < 1e-6 * weight, "{f:?}");
        assert!(f[0] == 0.0 && f[1] == 0.0 && t.iter().all(|x| x.abs() < 1e-6 * weight), "{f:?} {t:?}");
        // Ten metres down: the immersion is the hull's depth (6 m), not 10.
        let deep = ForceBody::new(class.clone(), &Pose::level([0.0, 0.0, -10.0], 0.0));
        assert!((deep.force_and_torque(&FlatSea).0[2] - (15.0 * 6.0 * k - weight)).abs() < 1e-6 * weight);
        // Out of the water: gravity alone.
        let high = ForceBody::new(class.clone(), &Pose::level([0.0, 0.0, 4.0], 0.0));
        assert_eq!(high.force_and_torque(&FlatSea), ([0.0, 0.0, -weight], [0.0; 3]));
        // Heading 0, the stern's samples (x < 0) under NaN: the bow's two rows and the
        // middle row's samples at x = 0 (which see 0) lift, and the lift pitches the bow up.
        let nan = ForceBody::new(class.clone(), &Pose::level([0.0, 0.0, -1.0], 0.0));
        let (f, t) = nan.force_and_torque(&Level(f64::NAN));
        assert!((f[2] - (9.0 * k - weight)).abs() < 1e-6 * weight, "{f:?}");
        // Samples at x = 8 and 16 m (three each) lift k each: torque about y is -(8 + 16) 3 k.
        assert!((t[1] + 72.0 * k).abs() < 1e-6 * k && t[0].abs() < 1e-6 * k && t[2].abs() < 1e-6 * k, "{t:?}");
    }

    /// One step is semi-implicit Euler with the Box2D damping: the velocity from the forces
    /// then damped, the position from the new velocity, the turn from the new angular
    /// velocity; a step that is not a positive finite time changes nothing.
    #[test]
    fn one_step_is_semi_implicit_euler_with_damping() {
        let class = test_class();
        let start = Pose::level([0.0, 0.0, -class.equilibrium_draft()], 0.2);
        let mut body = ForceBody::new(class.clone(), &start);
        body.velocity = [1.0, -2.0, 0.0];
        body.angular_velocity = [0.0, 0.0, 0.3];
        body.linear_damping = 0.5;
        body.angular_damping = 2.0;
        for dt in [0.0, -0.1, f64::NAN, f64::INFINITY] {
            let before = body.clone();
            assert_eq!(body.step(dt, &FlatSea), before.pose(), "dt {dt}");
            assert_eq!(body, before, "dt {dt}");
        }
        // At equilibrium the forces are nil: damping alone.
        let dt = 0.1;
        let pose = body.step(dt, &FlatSea);
        let (lin, ang) = (1.0 / (1.0 + 0.5 * dt), 1.0 / (1.0 + 2.0 * dt));
        let v = [lin, -2.0 * lin, 0.0];
        assert!((0..3).all(|i| (body.velocity[i] - v[i]).abs() < 1e-9), "{:?}", body.velocity);
        let p = [dt * v[0], dt * v[1], -class.equilibrium_draft()];
        assert!((0..3).all(|i| (pose.position[i] - p[i]).abs() < 1e-9), "{:?}", pose.position);
        assert!((body.angular_velocity[2] - 0.3 * ang).abs() < 1e-9, "{:?}", body.angular_velocity);
        assert!((pose.heading - (0.2 + 0.3 * ang * dt)).abs() < 1e-9, "{}", pose.heading);
        // Out of the water, a free fall: g dt of speed, damped, in the first step.
        let mut falling = ForceBody::new(class, &Pose::level([0.0, 0.0, 10.0], 0.0));
        falling.step(dt, &FlatSea);
        assert!((falling.velocity[2] + GRAVITY * dt * lin).abs() < 1e-12, "{:?}", falling.velocity);
        assert!((falling.position[2] - (10.0 - GRAVITY * dt * lin * dt)).abs() < 1e-12);
    }

    /// The world's inverse inertia is the body's rotated: yawed a quarter turn, a torque
    /// about world x turns the ship about its own y axis (its pitch inertia), and one about
    /// world y about its x axis (its roll inertia).
    #[test]
    fn the_inverse_inertia_follows_the_orientation() {
        let class = test_class();
        let i = class.inertia();
        assert!(i[0] < i[1] && i[1] < i[2], "{i:?}");
        let level = ForceBody::new(class.clone(), &Pose::level([0.0; 3], 0.0));
        let a = level.world_inverse_inertia([1.0, 2.0, 3.0]);
        let want = [1.0 / i[0], 2.0 / i[1], 3.0 / i[2]];
        assert!((0..3).all(|k| (a[k] - want[k]).abs() < 1e-12 * want[k].abs()), "{a:?} {want:?}");
        let yawed = ForceBody::new(class, &Pose::level([0.0; 3], std::f64::consts::FRAC_PI_2));
        let a = yawed.world_inverse_inertia([1.0, 2.0, 3.0]);
        let want = [1.0 / i[1], 2.0 / i[0], 3.0 / i[2]];
        assert!((0..3).all(|k| (a[k] - want[k]).abs() < 1e-9 * want[k].abs()), "{a:?} {want:?}");
    }

    /// Heave `w = sqrt(g / d_eq) = 1.98 rad/s` for the test class: 1 Hz is just inside
    /// the explicit limit `w dt < 2` and rings, 0.5 Hz (`w dt = 3.96`) is unstable and
    /// only the immersion clamp keeps it bounded (it leaps out of the water).
    #[test]
    fn low_tick_rates_are_measurably_worse() {
        let (_, late30) = drop_test(30.0, 60.0);
        let (_, late1) = drop_test(1.0, 60.0);
        let (p05, late05) = drop_test(0.5, 60.0);
        assert!(late1 > 3.0 * late30, "max |pitch| over 30..60 s: 1 Hz {late1:e} vs 30 Hz {late30:e}, want > 3x");
        assert!(late05 > 0.1, "0.5 Hz max |pitch| over 30..60 s {late05:e}, want > 0.1 rad (unstable)");
        assert!(p05.position.iter().all(|x| x.is_finite()), "0.5 Hz went non-finite");
    }
}

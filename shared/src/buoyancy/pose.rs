//! Ship poses and the target pose a ship would take on the water plane under it.
//!
//! Conventions: `position` is the world position of the body origin, the keel
//! point under the waterplane centre. The orientation is `Rz(heading) Ry(-pitch)
//! Rx(roll)` (intrinsic yaw, then pitch, then roll): heading from +x
//! counter-clockwise; pitch positive bow up; roll positive starboard down (a
//! right-handed rotation about the forward axis). The bow's horizontal direction is
//! always `heading`.

use super::hull::ShipClass;
use super::plane_fit::{fit_plane, Degeneracy, PlaneFit, MIN_NORMAL_Z};
use super::rotation::{Quat, Vec3};
use crate::surface::WaterSurface;
use serde::{Deserialize, Serialize};

/// Where a ship is and how it lies in the water.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Pose {
    /// World position (m) of the keel point under the waterplane centre.
    pub position: Vec3,
    /// Yaw (rad from +x, counter-clockwise), in (-pi, pi] when produced here.
    pub heading: f64,
    /// Pitch (rad), positive bow up.
    pub pitch: f64,
    /// Roll (rad), positive starboard down.
    pub roll: f64,
}

impl Pose {
    /// A level pose at `position` facing `heading`.
    pub fn level(position: Vec3, heading: f64) -> Pose {
        Pose { position, heading, pitch: 0.0, roll: 0.0 }
    }

    /// The body-to-world rotation as a unit quaternion.
    pub fn orientation(&self) -> Quat {
        let yaw = Quat::from_axis_angle([0.0, 0.0, 1.0], self.heading);
        let pitch = Quat::from_axis_angle([0.0, 1.0, 0.0], -self.pitch);
        let roll = Quat::from_axis_angle([1.0, 0.0, 0.0], self.roll);
        yaw.compose(pitch).compose(roll)
    }

    /// The pose with this position and body-to-world rotation `q`.
    pub fn from_orientation(position: Vec3, q: Quat) -> Pose {
        let f = q.rotate([1.0, 0.0, 0.0]);
        let l = q.rotate([0.0, 1.0, 0.0]);
        let u = q.rotate([0.0, 0.0, 1.0]);
        let heading = f[1].atan2(f[0]);
        Pose { position, heading, pitch: f[2].clamp(-1.0, 1.0).asin(), roll: l[2].atan2(u[2]) }
    }

    /// The deck normal (body +z) in the world.
    pub fn up(&self) -> Vec3 {
        self.orientation().rotate([0.0, 0.0, 1.0])
    }
}

/// The pose a ship would take on the plane fitted to the sea under it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TargetPose {
    /// The target pose.
    pub pose: Pose,
    /// The plane fit, `None` when no sample height was finite (the pose is then the
    /// previous one moved to `(x, y, heading)`, or level at the equilibrium draft).
    pub fit: Option<PlaneFit>,
}

impl TargetPose {
    /// Why the plane was not fully determined, if it was not.
    pub fn degeneracy(&self) -> Option<Degeneracy> {
        self.fit.and_then(|f| f.degeneracy)
    }
}

/// World `(x, y)` of the class's samples for a ship at `(x, y)` facing `heading`, into
/// `xs` and `ys` (each [`ShipClass::sample_count`] long): the points whose water heights a
/// pose needs.
///
/// # Panics
///
/// If a slice is not [`ShipClass::sample_count`] long.
pub fn sample_positions(class: &ShipClass, x: f64, y: f64, heading: f64, xs: &mut [f64], ys: &mut [f64]) {
    let n = class.sample_count();
    assert!(xs.len() == n && ys.len() == n, "sample_positions: {} and {} slots for {n} samples", xs.len(), ys.len());
    let (s, c) = heading.sin_cos();
    for (i, (wx, wy)) in xs.iter_mut().zip(ys.iter_mut()).enumerate() {
        let [bx, by] = class.sample_point(i);
        (*wx, *wy) = (x + c * bx - s * by, y + s * bx + c * by);
    }
}

/// World points `(x, y, water height)` of the class's samples for a ship at `(x, y)`
/// facing `heading`.
pub fn sample_sea(
    class: &ShipClass,
    x: f64,
    y: f64,
    heading: f64,
    surface: &(impl WaterSurface + ?Sized),
) -> Vec<Vec3> {
    let n = class.sample_count();
    let (mut xs, mut ys) = (vec![0.0; n], vec![0.0; n]);
    sample_positions(class, x, y, heading, &mut xs, &mut ys);
    xs.iter().zip(&ys).map(|(&wx, &wy)| [wx, wy, surface.water_height(wx, wy)]).collect()
}

/// The target pose of a ship of `class` at `(x, y)` facing `heading`: heave is the
/// fitted plane's height above `(x, y)` minus the equilibrium draft (in world z);
/// pitch and roll put the deck parallel to the plane; yaw is `heading`. `previous`
/// decides the orientation about axes the samples leave undetermined.
pub fn target_pose(
    class: &ShipClass,
    x: f64,
    y: f64,
    heading: f64,
    surface: &(impl WaterSurface + ?Sized),
    previous: Option<&Pose>,
) -> TargetPose {
    let points = sample_sea(class, x, y, heading, surface);
    target_pose_from_points(class, x, y, heading, &points, previous)
}

/// [`target_pose`] from the sampled world points `(x, y, water height)` (from
/// [`sample_positions`] and a batch of height queries).
pub fn target_pose_from_points(
    class: &ShipClass,
    x: f64,
    y: f64,
    heading: f64,
    points: &[Vec3],
    previous: Option<&Pose>,
) -> TargetPose {
    let prev_up = previous.map(Pose::up);
    let draft = class.equilibrium_draft();
    let Ok(fit) = fit_plane(points, prev_up) else {
        let fallback = previous.map_or(Pose::level([x, y, -draft], heading), |p| Pose {
            position: [x, y, p.position[2]],
            heading,
            ..*p
        });
        return TargetPose { pose: fallback, fit: None };
    };
    let mut normal = fit.normal;
    if normal[2] < MIN_NORMAL_Z {
        normal = prev_up.filter(|n| n[2] >= MIN_NORMAL_Z).unwrap_or([0.0, 0.0, 1.0]);
    }
    let (pitch, roll) = pitch_roll(normal, heading);
    let height = PlaneFit { normal, ..fit }.height_at(x, y).unwrap_or(fit.centroid[2]);
    let pose = Pose { position: [x, y, height - draft], heading: wrap_angle(heading), pitch, roll };
    TargetPose { pose, fit: Some(fit) }
}

/// Pitch and roll that make the deck normal equal the unit `normal` (z > 0) for a
/// ship facing `heading`. In the heading frame the deck normal of a pose is
/// `(-cos(roll) sin(pitch), -sin(roll), cos(roll) cos(pitch))`.
pub fn pitch_roll(normal: Vec3, heading: f64) -> (f64, f64) {
    let (s, c) = heading.sin_cos();
    let fwd = c * normal[0] + s * normal[1];
    let left = -s * normal[0] + c * normal[1];
    ((-fwd).atan2(normal[2]), (-left).clamp(-1.0, 1.0).asin())
}

/// `a` wrapped into (-pi, pi].
pub fn wrap_angle(a: f64) -> f64 {
    use std::f64::consts::{PI, TAU};
    let w = a.rem_euclid(TAU);
    if w > PI {
        w - TAU
    } else {
        w
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::buoyancy::analytic::{FlatSea, Swell};
    use crate::buoyancy::hull::{tests::test_class, SampleLayout};

    #[test]
    fn euler_quaternion_round_trip_and_sign_conventions() {
        let p = Pose { position: [1.0, 2.0, 3.0], heading: 2.5, pitch: 0.2, roll: -0.3 };
        let back = Pose::from_orientation(p.position, p.orientation());
        for (a, b, n) in
            [(back.heading, p.heading, "heading"), (back.pitch, p.pitch, "pitch"), (back.roll, p.roll, "roll")]
        {
            assert!((a - b).abs() < 1e-14, "{n}: got {a}, want {b}, allowed 1e-14");
        }
        let bow = Pose { pitch: 0.1, ..Pose::level([0.0; 3], 0.0) }.orientation().rotate([1.0, 0.0, 0.0]);
        assert!(bow[2] > 0.0, "positive pitch must raise the bow: {bow:?}");
        let stbd = Pose { roll: 0.1, ..Pose::level([0.0; 3], 0.0) }.orientation().rotate([0.0, -1.0, 0.0]);
        assert!(stbd[2] < 0.0, "positive roll must lower starboard: {stbd:?}");
        let up = p.up();
        let (pitch, roll) = pitch_roll(up, p.heading);
        assert!((pitch - 0.2).abs() < 1e-14 && (roll + 0.3).abs() < 1e-14, "pitch_roll({up:?}) = {pitch}, {roll}");
    }

    #[test]
    fn flat_sea_gives_level_pose_at_equilibrium_draft() {
        let c = test_class();
        let t = target_pose(&c, 1e5, -2e4, 0.7, &FlatSea, None);
        let z = t.pose.position[2] + c.equilibrium_draft();
        assert!(z.abs() < 1e-12, "heave + draft = {z:e}, allowed 1e-12");
        assert!(t.pose.pitch.abs() < 1e-12 && t.pose.roll.abs() < 1e-12, "not level: {:?}", t.pose);
        assert_eq!(t.degeneracy(), None);
    }

    /// Pitch on a long swell: a least-squares line over a length L of `A cos(k x)`
    /// has the slope `h'(x0) F(a)` with `F(a) = 3 (sin a - a cos a) / a^3`, a = kL/2
    /// (continuous samples; `F ~ 1 - a^2 / 10`). For cell-centred discrete samples
    /// the factor is `F_d = sum u sin(k u) / (k sum u^2)`. The orthogonal fit differs
    /// from that vertical one by about `|s| var(residual) / var(u)`; the residual of a
    /// line to the cosine is at most its curvature term `r = A k^2 (L/2)^2 / 2`.
    /// Allowed: `(1 - F_d) |s| + 1e-6` against `atan(s)`, and
    /// `|s| r^2 / var(u) + 1e-12` against `atan(F_d s)` (measured up to 4.2e-7).
    #[test]
    fn pitch_follows_a_long_swell() {
        let c = ShipClass { layout: SampleLayout::Grid { along: 8, across: 3 }, ..test_class() };
        let xs: Vec<f64> = c.sample_points().iter().map(|p| p[0]).collect();
        for wavelength in [400.0, 1000.0] {
            let swell = Swell { amplitude: 4.0, wavelength, direction: 0.0, phase: 0.0 };
            let k = swell.wavenumber();
            let f_d = xs.iter().map(|u| u * (k * u).sin()).sum::<f64>() / (k * xs.iter().map(|u| u * u).sum::<f64>());
            let f_c = |a: f64| 3.0 * (a.sin() - a * a.cos()) / a.powi(3);
            assert!((f_d - f_c(k * c.length_m / 2.0)).abs() < 0.01, "discrete factor {f_d} far from continuous");
            for x0 in [0.0, 60.0, wavelength / 4.0, 333.0] {
                let s = swell.slope(x0, 0.0)[0];
                let t = target_pose(&c, x0, 0.0, 0.0, &swell, None);
                let exact = (t.pose.pitch - s.atan()).abs();
                let allowed = (1.0 - f_d) * s.abs() + 1e-6;
                assert!(exact <= allowed, "L/lambda {}: pitch err {exact:e}, allowed {allowed:e}", 40.0 / wavelength);
                let fitted = (t.pose.pitch - (f_d * s).atan()).abs();
                let r = swell.amplitude * k * k * (c.length_m / 2.0).powi(2) / 2.0;
                let var_u = xs.iter().map(|u| u * u).sum::<f64>() / xs.len() as f64;
                let tls = s.abs() * r * r / var_u + 1e-12;
                assert!(fitted <= tls, "pitch vs atan(F_d s) differ by {fitted:e}, allowed {tls:e}");
                assert!(t.pose.roll.abs() < 1e-12, "roll {} on a swell along x", t.pose.roll);
            }
        }
    }

    #[test]
    fn heading_rotates_the_samples() {
        let c = test_class();
        let swell = Swell { amplitude: 2.0, wavelength: 500.0, direction: 0.0, phase: 0.0 };
        let x0 = 125.0; // steepest point
        let a = target_pose(&c, x0, 0.0, 0.0, &swell, None).pose;
        let b = target_pose(&c, x0, 0.0, std::f64::consts::FRAC_PI_2, &swell, None).pose;
        assert!((a.pitch + b.roll).abs() < 1e-3, "beam-on swell should roll as head-on pitches: {a:?} {b:?}");
        assert!(b.pitch.abs() < 1e-12, "pitch {} with the swell on the beam", b.pitch);
    }

    struct NanSea;
    impl WaterSurface for NanSea {
        fn water_height(&self, _x: f64, _y: f64) -> f64 {
            f64::NAN
        }
    }

    #[test]
    fn no_finite_sample_keeps_previous_pose() {
        let c = test_class();
        let prev = Pose { position: [0.0, 0.0, -2.0], heading: 0.0, pitch: 0.05, roll: 0.02 };
        let t = target_pose(&c, 5.0, 6.0, 1.0, &NanSea, Some(&prev));
        assert_eq!(t.fit, None);
        assert_eq!(t.pose, Pose { position: [5.0, 6.0, -2.0], heading: 1.0, ..prev });
        let none = target_pose(&c, 0.0, 0.0, 0.0, &NanSea, None).pose;
        assert_eq!(none, Pose::level([0.0, 0.0, -c.equilibrium_draft()], 0.0));
    }

    #[test]
    fn a_degenerate_fit_says_why() {
        let c = test_class();
        let t = target_pose_from_points(&c, 0.0, 0.0, 0.0, &[[1.0, 2.0, -0.5]; 4], None);
        assert_eq!(t.degeneracy(), Some(Degeneracy::Coincident { count: 4 }));
        let line = [[-10.0, 0.0, 0.1], [0.0, 0.0, 0.0], [10.0, 0.0, -0.1]];
        let t = target_pose_from_points(&c, 0.0, 0.0, 0.0, &line, None);
        assert!(matches!(t.degeneracy(), Some(Degeneracy::Collinear { count: 3, .. })), "{:?}", t.degeneracy());
    }

    /// Heights of a billion times x: the fitted plane stands on end (its normal's z is about
    /// 1e-9, under [`MIN_NORMAL_Z`]). The deck then takes the previous pose's tilt, and the
    /// height that tilt's plane through the samples' centroid has under the ship; with no
    /// previous pose (or a previous one on end) it stays level at the centroid's height.
    #[test]
    fn a_plane_on_end_keeps_the_previous_tilt_or_stays_level() {
        let c = test_class();
        let draft = c.equilibrium_draft();
        // The centroid is (0, 0.6, 0); the ship stands off it.
        let points: Vec<Vec3> =
            [[-10.0, -3.0], [10.0, -3.0], [-10.0, 3.0], [10.0, 3.0], [0.0, 6.0]].map(|[x, y]| [x, y, 1e9 * x]).to_vec();
        let (x, y, heading) = (2.0, -1.0, 0.3);
        let level = target_pose_from_points(&c, x, y, heading, &points, None);
        let fit = level.fit.expect("five points in general position fit");
        assert!(fit.normal[2].abs() < MIN_NORMAL_Z, "not on end: {:?}", fit.normal);
        assert!(level.pose.pitch.abs() < 1e-12 && level.pose.roll.abs() < 1e-12, "{:?}", level.pose);
        assert!((level.pose.position[2] + draft).abs() < 1e-3, "height {}", level.pose.position[2]);

        let previous = Pose { position: [x, y, -draft], heading, pitch: 0.1, roll: -0.05 };
        let t = target_pose_from_points(&c, x, y, heading, &points, Some(&previous));
        assert!((t.pose.pitch - 0.1).abs() < 1e-12 && (t.pose.roll + 0.05).abs() < 1e-12, "{:?}", t.pose);
        let n = previous.up();
        let want = fit.centroid[2] - (n[0] * (x - fit.centroid[0]) + n[1] * (y - fit.centroid[1])) / n[2] - draft;
        assert!((t.pose.position[2] - want).abs() < 1e-9, "height {}, want {want}", t.pose.position[2]);
        assert!((want + draft).abs() > 0.05, "the test needs the ship off the centroid: {want}");

        let on_end = Pose { pitch: 0.5 * std::f64::consts::PI, ..previous };
        let t = target_pose_from_points(&c, x, y, heading, &points, Some(&on_end));
        assert!(t.pose.pitch.abs() < 1e-12 && t.pose.roll.abs() < 1e-12, "{:?}", t.pose);
    }

    #[test]
    fn wrap_angle_range() {
        use std::f64::consts::PI;
        for (a, w) in [(3.0 * PI, PI), (-PI, PI), (0.5, 0.5), (-7.0, -7.0 + 2.0 * PI)] {
            assert!((wrap_angle(a) - w).abs() < 1e-12, "wrap({a}) = {}, want {w}", wrap_angle(a));
        }
    }
}

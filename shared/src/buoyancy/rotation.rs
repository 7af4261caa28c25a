//! Small 3-vector and unit-quaternion helpers (f64), enough for poses and springs.

/// A 3-vector as a plain array.
pub type Vec3 = [f64; 3];

/// Dot product.
pub fn dot(a: Vec3, b: Vec3) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

/// Cross product `a x b`.
pub fn cross(a: Vec3, b: Vec3) -> Vec3 {
    [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
}

/// `a + s * b`.
pub fn add_scaled(a: Vec3, s: f64, b: Vec3) -> Vec3 {
    [a[0] + s * b[0], a[1] + s * b[1], a[2] + s * b[2]]
}

/// Euclidean norm.
pub fn norm(a: Vec3) -> f64 {
    dot(a, a).sqrt()
}

/// `a / |a|`, or `None` when `|a|` is zero or not finite.
pub fn normalized(a: Vec3) -> Option<Vec3> {
    let n = norm(a);
    (n > 0.0 && n.is_finite()).then(|| [a[0] / n, a[1] / n, a[2] / n])
}

/// A unit quaternion `w + x i + y j + z k` rotating body vectors into the world.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Quat {
    /// Scalar part.
    pub w: f64,
    /// Vector part.
    pub v: Vec3,
}

impl Quat {
    /// The identity rotation.
    pub const IDENTITY: Quat = Quat { w: 1.0, v: [0.0; 3] };

    /// Rotation by `angle` (rad, right-handed) about the unit `axis`.
    pub fn from_axis_angle(axis: Vec3, angle: f64) -> Quat {
        let (s, c) = (0.5 * angle).sin_cos();
        Quat { w: c, v: [axis[0] * s, axis[1] * s, axis[2] * s] }
    }

    /// Hamilton product `self * other` (apply `other` first).
    pub fn compose(self, o: Quat) -> Quat {
        let c = cross(self.v, o.v);
        let w = self.w * o.w - dot(self.v, o.v);
        let v = [0, 1, 2].map(|i| self.w * o.v[i] + o.w * self.v[i] + c[i]);
        Quat { w, v }
    }

    /// The inverse rotation (conjugate; the quaternion is kept unit).
    pub fn conjugate(self) -> Quat {
        Quat { w: self.w, v: self.v.map(|c| -c) }
    }

    /// The same rotation rescaled to unit length (identity if degenerate).
    pub fn normalized(self) -> Quat {
        let n = (self.w * self.w + dot(self.v, self.v)).sqrt();
        if n > 0.0 && n.is_finite() {
            Quat { w: self.w / n, v: self.v.map(|c| c / n) }
        } else {
            Quat::IDENTITY
        }
    }

    /// Rotates a vector: `q v q*`.
    pub fn rotate(self, p: Vec3) -> Vec3 {
        let t = cross(self.v, p).map(|c| 2.0 * c);
        add_scaled(add_scaled(p, self.w, t), 1.0, cross(self.v, t))
    }

    /// Exponential map: the rotation by `|r|` about `r / |r|`.
    pub fn exp(r: Vec3) -> Quat {
        let a = norm(r);
        // sin(a/2)/a, with its series below 1e-4 where the division loses digits.
        let s = if a < 1e-4 { 0.5 - a * a / 48.0 } else { (0.5 * a).sin() / a };
        Quat { w: (0.5 * a).cos(), v: r.map(|c| c * s) }
    }

    /// Logarithm map: the rotation vector (axis * angle, angle in [0, pi]) of the
    /// shortest rotation equal to `self`.
    pub fn log(self) -> Vec3 {
        let q = if self.w < 0.0 { Quat { w: -self.w, v: self.v.map(|c| -c) } } else { self };
        let s = norm(q.v);
        let angle = 2.0 * s.atan2(q.w);
        let k = if s < 1e-12 { 2.0 / q.w.max(f64::MIN_POSITIVE) } else { angle / s };
        q.v.map(|c| c * k)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn exp_log_round_trip_and_rotation() {
        for r in [[0.3, -0.2, 1.1], [1e-9, 0.0, -2e-9], [0.0, 3.0, 0.0]] {
            let back = Quat::exp(r).log();
            let err = norm(add_scaled(back, -1.0, r));
            assert!(err < 1e-12, "log(exp(r)) off by {err}, allowed 1e-12");
        }
        let q = Quat::from_axis_angle([0.0, 0.0, 1.0], std::f64::consts::FRAC_PI_2);
        let p = q.rotate([1.0, 0.0, 0.0]);
        let err = norm(add_scaled(p, -1.0, [0.0, 1.0, 0.0]));
        assert!(err < 1e-15, "90 deg yaw maps x to y, off by {err}");
        let id = q.compose(q.conjugate());
        assert!((id.w - 1.0).abs() < 1e-15, "q q* = 1, w off by {}", (id.w - 1.0).abs());
    }

    fn close(a: Vec3, b: Vec3, tol: f64) -> bool {
        (0..3).all(|i| (a[i] - b[i]).abs() <= tol)
    }

    /// The vector helpers on components that are all different, so that a swapped index or
    /// sign shows.
    #[test]
    fn the_vector_helpers_are_their_formulas() {
        let (a, b) = ([2.0, -3.0, 5.0], [7.0, 11.0, -13.0]);
        assert_eq!(dot(a, b), 14.0 - 33.0 - 65.0);
        assert_eq!(cross(a, b), [-3.0 * -13.0 - 5.0 * 11.0, 5.0 * 7.0 - 2.0 * -13.0, 2.0 * 11.0 - -3.0 * 7.0]);
        assert_eq!(cross([1.0, 0.0, 0.0], [0.0, 1.0, 0.0]), [0.0, 0.0, 1.0], "right-handed");
        assert_eq!(add_scaled(a, 0.5, b), [5.5, 2.5, -1.5]);
        assert_eq!(norm([3.0, -4.0, 12.0]), 13.0);
        assert_eq!(normalized([0.0, -3.0, 4.0]), Some([0.0, -0.6, 0.8]));
        for bad in [[0.0; 3], [f64::INFINITY, 0.0, 0.0], [f64::NAN, 1.0, 0.0], [1e300, 1e300, 0.0]] {
            assert_eq!(normalized(bad), None, "{bad:?}");
        }
    }

    /// Composing is applying one rotation after the other (`other` first), the conjugate
    /// undoes a rotation, and `rotate` is the rotation matrix of the quaternion.
    #[test]
    fn compose_rotate_and_conjugate_agree_with_the_rotation_matrix() {
        let q1 = Quat::from_axis_angle(normalized([1.0, 2.0, -2.0]).unwrap(), 0.7);
        let q2 = Quat::from_axis_angle(normalized([-3.0, 0.5, 1.0]).unwrap(), -1.9);
        let p = [0.3, -1.7, 2.2];
        let matrix = |q: Quat| {
            let (w, [x, y, z]) = (q.w, q.v);
            [
                [1.0 - 2.0 * (y * y + z * z), 2.0 * (x * y - w * z), 2.0 * (x * z + w * y)],
                [2.0 * (x * y + w * z), 1.0 - 2.0 * (x * x + z * z), 2.0 * (y * z - w * x)],
                [2.0 * (x * z - w * y), 2.0 * (y * z + w * x), 1.0 - 2.0 * (x * x + y * y)],
            ]
        };
        for q in [q1, q2, q1.compose(q2), q2.compose(q1)] {
            let m = matrix(q);
            let want = [0, 1, 2].map(|r| dot(m[r], p));
            assert!(close(q.rotate(p), want, 1e-14), "{q:?}: {:?} against {want:?}", q.rotate(p));
            assert!(close(q.conjugate().rotate(q.rotate(p)), p, 1e-14), "{q:?}");
        }
        assert!(close(q1.compose(q2).rotate(p), q1.rotate(q2.rotate(p)), 1e-14), "q2 first");
        assert!(!close(q1.compose(q2).rotate(p), q2.compose(q1).rotate(p), 1e-3), "the order matters");
        let c = q1.compose(q2);
        assert!((c.w * c.w + dot(c.v, c.v) - 1.0).abs() < 1e-15, "a product of unit quaternions is unit");
        assert_eq!(q1.conjugate(), Quat { w: q1.w, v: q1.v.map(|c| -c) });
        // About z by a quarter turn: x to y, y to -x.
        let yaw = Quat::from_axis_angle([0.0, 0.0, 1.0], std::f64::consts::FRAC_PI_2);
        assert!(close(yaw.rotate([0.0, 1.0, 0.0]), [-1.0, 0.0, 0.0], 1e-15));
        assert!((yaw.w - std::f64::consts::FRAC_1_SQRT_2).abs() < 1e-16);
    }

    /// Rescaling keeps the rotation; a quaternion of no length or not finite is the identity.
    #[test]
    fn a_quaternion_is_normalized_or_is_the_identity() {
        let q = Quat::from_axis_angle(normalized([1.0, -1.0, 0.5]).unwrap(), 1.2);
        let scaled = Quat { w: 3.0 * q.w, v: q.v.map(|c| 3.0 * c) };
        let n = scaled.normalized();
        assert!((n.w - q.w).abs() < 1e-15 && close(n.v, q.v, 1e-15), "{n:?} against {q:?}");
        for bad in [
            Quat { w: 0.0, v: [0.0; 3] },
            Quat { w: f64::INFINITY, v: [0.0; 3] },
            Quat { w: f64::NAN, v: [1.0, 0.0, 0.0] },
            Quat { w: 1e200, v: [1e200, 0.0, 0.0] },
        ] {
            assert_eq!(bad.normalized(), Quat::IDENTITY, "{bad:?}");
        }
    }

    /// The exponential's series (rotations under 1e-4 rad) is the closed form to the last
    /// digits, and no rotation is the identity exactly; the logarithm takes the short way
    /// (angle at most pi) for either sign of the quaternion, and its limit for a vector part
    /// of no length holds for any scale.
    #[test]
    fn exp_and_log_at_their_small_angle_branches_and_either_sign() {
        assert_eq!(Quat::exp([0.0; 3]), Quat::IDENTITY);
        for a in [9e-5, 5e-5, 1e-6] {
            let r = [0.6 * a, 0.0, -0.8 * a];
            let q = Quat::exp(r);
            let s = (0.5 * a).sin() / a;
            assert!(close(q.v, r.map(|c| c * s), 1e-19), "{a}: {:?}", q.v);
            assert!((q.w - (0.5 * a).cos()).abs() < 1e-16);
        }
        let r = [0.4, -0.3, 1.2];
        let q = Quat::exp(r);
        let minus = Quat { w: -q.w, v: q.v.map(|c| -c) };
        assert!(close(minus.log(), r, 1e-14), "the same rotation: {:?}", minus.log());
        // Beyond a half turn the logarithm gives the shorter rotation the other way.
        let long = [0.0, 0.0, 4.0];
        let short = Quat::exp(long).log();
        assert!(close(short, [0.0, 0.0, 4.0 - std::f64::consts::TAU], 1e-14), "{short:?}");
        // A vector part under 1e-12: the limit of angle / |v| is 2 / w.
        for w in [1.0, 2.0, 0.5] {
            let q = Quat { w, v: [1e-13, 0.0, -2e-13] };
            let want = q.v.map(|c| c * 2.0 * (norm(q.v).atan2(w)) / norm(q.v));
            assert!(close(q.log(), want, 1e-25), "w {w}: {:?} against {want:?}", q.log());
        }
    }
}

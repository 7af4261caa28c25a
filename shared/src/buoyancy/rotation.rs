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
}

//! Server-authoritative sailing: inputs and wind to speed, heading and position.
//!
//! Speed approaches the polar target speed exponentially with time constant `tau`,
//! solved in closed form over the step with the target held at its value for the
//! heading at the start of the step. Yaw rate at helm `h` and speed `v` is
//! `h * max(v / R(v), min_turn_rate)` with the full-helm turning radius
//! `R(v) = min_turn_radius_m + turn_radius_per_speed_s * v`, so at constant speed
//! and helm the ship runs a circle of radius `R(v) / |h|` (while
//! `v / R(v) >= min_turn_rate`). Helm > 0 turns to port (heading increases). The
//! step moves along the circular arc exactly for the step's mean speed, so straight
//! runs are exact for any `dt` and turns at steady speed are exact circles.

use super::pose::wrap_angle;
use serde::Deserialize;
use std::f64::consts::{FRAC_PI_2, PI};

/// Helm and sail commands from a player.
#[derive(Debug, Clone, Copy, PartialEq, Default, Deserialize)]
pub struct ShipInput {
    /// Rudder, -1 (full starboard) .. 1 (full port).
    pub helm: f64,
    /// Sail setting, 0 (furled) .. 1 (full).
    pub sail: f64,
}

impl ShipInput {
    /// The input clamped to its valid ranges; NaN becomes 0.
    pub fn clamped(self) -> ShipInput {
        let fix = |x: f64, lo: f64| if x.is_nan() { 0.0 } else { x.clamp(lo, 1.0) };
        ShipInput { helm: fix(self.helm, -1.0), sail: fix(self.sail, 0.0) }
    }
}

/// The polar diagram: boat speed / wind speed at full sail against the true wind angle.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields)]
pub struct Polar {
    /// Below this angle off the wind (rad) the ship is in irons: speed ratio 0.
    pub no_go_rad: f64,
    /// Angle of the best speed ratio (rad), a broad reach.
    pub best_rad: f64,
    /// Speed ratio at `best_rad`.
    pub best_ratio: f64,
    /// Speed ratio dead downwind (pi).
    pub run_ratio: f64,
}

impl Default for Polar {
    /// In irons below 40 degrees, best 0.6 at 135 degrees, 0.45 on a dead run.
    fn default() -> Self {
        Polar { no_go_rad: 40f64.to_radians(), best_rad: 135f64.to_radians(), best_ratio: 0.6, run_ratio: 0.45 }
    }
}

impl Polar {
    /// Speed ratio at the true wind angle `twa` (rad, either side; 0 = head to wind):
    /// 0 in irons, a quarter sine up to the best angle, then a sine-squared fall to
    /// the run ratio at pi.
    pub fn ratio(&self, twa: f64) -> f64 {
        let a = wrap_angle(twa).abs();
        if a <= self.no_go_rad {
            0.0
        } else if a <= self.best_rad {
            self.best_ratio * (FRAC_PI_2 * (a - self.no_go_rad) / (self.best_rad - self.no_go_rad)).sin()
        } else {
            let f = (FRAC_PI_2 * (a - self.best_rad) / (PI - self.best_rad)).sin();
            self.best_ratio - (self.best_ratio - self.run_ratio) * f * f
        }
    }
}

/// Sailing performance of a ship class. All fields positive and finite.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields)]
pub struct SailParams {
    /// Speed cap (m/s).
    pub max_speed_mps: f64,
    /// Time constant of the approach to the target speed (s).
    pub speed_time_constant_s: f64,
    /// Full-helm turning radius in the limit of zero speed (m).
    pub min_turn_radius_m: f64,
    /// Growth of the full-helm turning radius with speed (m per m/s).
    pub turn_radius_per_speed_s: f64,
    /// Full-helm yaw rate at (near) zero speed (rad/s): steerage way.
    pub min_turn_rate: f64,
    /// The polar diagram.
    pub polar: Polar,
}

impl SailParams {
    /// Checks every field against the range a ship can sail with; the error names the
    /// field and its value. (A speed cap of -8e183 m/s sailed a ship 5e181 m in a tick, and a
    /// turning radius of zero at rest is an infinite yaw rate: fuzz findings, issue #14.)
    pub fn validate(&self) -> Result<(), String> {
        let (sp, po) = (self, &self.polar);
        let pi = PI;
        let sailing = [
            ("max_speed_mps", sp.max_speed_mps, 0.0, 100.0),
            ("speed_time_constant_s", sp.speed_time_constant_s, 1e-3, 1e4),
            ("min_turn_radius_m", sp.min_turn_radius_m, 1.0, 1e4),
            ("turn_radius_per_speed_s", sp.turn_radius_per_speed_s, 0.0, 1e3),
            ("min_turn_rate", sp.min_turn_rate, 0.0, 10.0),
            ("polar.no_go_rad", po.no_go_rad, 0.0, pi),
            ("polar.best_rad", po.best_rad, 0.0, pi),
            ("polar.best_ratio", po.best_ratio, 0.0, 2.0),
            ("polar.run_ratio", po.run_ratio, 0.0, 2.0),
        ];
        match sailing.into_iter().find(|&(_, x, lo, hi)| !(lo..=hi).contains(&x)) {
            Some((name, x, lo, hi)) => Err(format!("sail_params.{name} = {x}: must be between {lo} and {hi}")),
            None => Ok(()),
        }
    }
}

impl Default for SailParams {
    /// A 40 m sloop: 8 m/s cap, 20 s time constant, `R(v) = 60 m + 10 s * v`,
    /// 0.02 rad/s steerage.
    fn default() -> Self {
        SailParams {
            max_speed_mps: 8.0,
            speed_time_constant_s: 20.0,
            min_turn_radius_m: 60.0,
            turn_radius_per_speed_s: 10.0,
            min_turn_rate: 0.02,
            polar: Polar::default(),
        }
    }
}

impl SailParams {
    /// Full-helm turning radius `R(v)` (m) at speed `v`.
    pub fn turn_radius(&self, speed: f64) -> f64 {
        self.min_turn_radius_m + self.turn_radius_per_speed_s * speed.abs()
    }

    /// Yaw rate (rad/s) at helm `helm` (clamped) and speed `speed`.
    pub fn turn_rate(&self, speed: f64, helm: f64) -> f64 {
        let helm = ShipInput { helm, sail: 0.0 }.clamped().helm;
        helm * (speed.abs() / self.turn_radius(speed)).max(self.min_turn_rate)
    }

    /// Target speed (m/s) for the sail setting, the true wind and the heading.
    /// `wind_from` is the direction the wind blows from (rad from +x, CCW).
    pub fn target_speed(&self, sail: f64, wind_speed: f64, wind_from: f64, heading: f64) -> f64 {
        let (speed, from) = sanitize_wind(wind_speed, wind_from);
        let v = sail * speed * self.polar.ratio(from - heading);
        v.min(self.max_speed_mps)
    }
}

/// Wind speed 0 for a negative or non-finite speed or a non-finite direction.
fn sanitize_wind(speed: f64, from: f64) -> (f64, f64) {
    if speed.is_finite() && speed > 0.0 && from.is_finite() {
        (speed, from)
    } else {
        (0.0, 0.0)
    }
}

/// Where a ship is and how fast it goes.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SailState {
    /// World x (m).
    pub x: f64,
    /// World y (m).
    pub y: f64,
    /// Heading (rad from +x, CCW), kept in (-pi, pi].
    pub heading: f64,
    /// Speed through the water (m/s), >= 0.
    pub speed: f64,
}

/// Advances `state` by `dt` (s); a `dt` that is zero, negative or not finite is a
/// no-op. `wind_from` is where the wind blows from (rad from +x, CCW).
pub fn step(state: &mut SailState, params: &SailParams, input: ShipInput, wind_speed: f64, wind_from: f64, dt: f64) {
    if !(dt.is_finite() && dt > 0.0) {
        return;
    }
    let input = input.clamped();
    let target = params.target_speed(input.sail, wind_speed, wind_from, state.heading);
    let tau = params.speed_time_constant_s;
    let decayed = -(-dt / tau).exp_m1(); // 1 - exp(-dt / tau), accurate for small dt
    let distance = target * dt + (state.speed - target) * tau * decayed;
    state.speed += (target - state.speed) * decayed;
    let turn = params.turn_rate(distance / dt, input.helm) * dt;
    let (x, y, heading) = arc(state.x, state.y, state.heading, distance, turn);
    (state.x, state.y, state.heading) = (x, y, wrap_angle(heading));
}

/// End of a circular arc of length `distance` from `(x, y)` facing `heading`
/// that turns by `turn` (rad): the chord `distance * sinc(turn / 2)` along
/// `heading + turn / 2`.
pub fn arc(x: f64, y: f64, heading: f64, distance: f64, turn: f64) -> (f64, f64, f64) {
    let half = 0.5 * turn;
    let sinc = if half.abs() < 1e-4 { 1.0 - half * half / 6.0 } else { half.sin() / half };
    let (s, c) = (heading + half).sin_cos();
    let chord = distance * sinc;
    (x + chord * c, y + chord * s, heading + turn)
}

#[cfg(test)]
mod tests {
    use super::*;

    const DEG: f64 = PI / 180.0;

    #[test]
    fn inputs_are_clamped() {
        let i = ShipInput { helm: 5.0, sail: f64::NAN }.clamped();
        assert_eq!((i.helm, i.sail), (1.0, 0.0));
        let i = ShipInput { helm: f64::NAN, sail: -2.0 }.clamped();
        assert_eq!((i.helm, i.sail), (0.0, 0.0));
        let i = ShipInput { helm: -0.3, sail: 7.0 }.clamped();
        assert_eq!((i.helm, i.sail), (-0.3, 1.0));
    }

    #[test]
    fn polar_zero_in_irons_and_best_on_a_broad_reach() {
        let p = Polar::default();
        for a in [0.0, 20.0, -39.0, 40.0] {
            assert_eq!(p.ratio(a * DEG), 0.0, "speed in irons at {a} deg");
        }
        let best = (0..=180).map(|d| (d, p.ratio(d as f64 * DEG))).fold((0, 0.0), |m, x| if x.1 > m.1 { x } else { m });
        assert_eq!(best.0, 135, "best angle {} deg, want 135", best.0);
        assert!((p.ratio(PI) - 0.45).abs() < 1e-12, "run ratio {}", p.ratio(PI));
        let params = SailParams::default();
        let mut s = SailState { heading: 1.0, ..SailState::default() };
        for _ in 0..100 {
            step(&mut s, &params, ShipInput { helm: 0.0, sail: 1.0 }, 10.0, 1.0 + 10.0 * DEG, 1.0);
        }
        assert_eq!((s.speed, s.x, s.y), (0.0, 0.0, 0.0), "moved in irons");
    }

    /// The polar's two curves at points worked by hand (the default: in irons to 40 deg,
    /// 0.6 at 135, 0.45 at 180): a third of the way up the quarter sine is 0.6 sin(30 deg)
    /// = 0.3, half the way down the fall is 0.6 - 0.15 sin^2(45 deg) = 0.525; either side
    /// of the wind and across the wrap alike.
    #[test]
    fn the_polar_at_points_worked_by_hand() {
        let p = Polar::default();
        let third = (40.0 + 95.0 / 3.0) * DEG;
        for a in [third, -third, 2.0 * PI - third] {
            assert!((p.ratio(a) - 0.3).abs() < 1e-12, "{} at {a}", p.ratio(a));
        }
        let half = (135.0 + 22.5) * DEG;
        for a in [half, -half, half + 4.0 * PI] {
            assert!((p.ratio(a) - 0.525).abs() < 1e-12, "{} at {a}", p.ratio(a));
        }
        assert!((p.ratio(135.0 * DEG) - 0.6).abs() < 1e-12);
        // Another polar: in irons to 30 deg, 1.2 at 100, 0.2 on a run. (With the default's
        // 135 deg, an angle measured from the wrong end of the fall is off by three half
        // turns, which the square hides; here it is off by 1.25 half turns.)
        let q = Polar { no_go_rad: 30.0 * DEG, best_rad: 100.0 * DEG, best_ratio: 1.2, run_ratio: 0.2 };
        assert!((q.ratio(50.0 * DEG) - 1.2 * (PI / 7.0).sin()).abs() < 1e-12, "{}", q.ratio(50.0 * DEG));
        assert!((q.ratio(140.0 * DEG) - (1.2 - 1.0 * 0.5)).abs() < 1e-12, "{}", q.ratio(140.0 * DEG));
    }

    /// Every parameter is taken at both ends of its range and refused just past either (or
    /// NaN), with an error that names it and its value.
    #[test]
    fn the_parameters_are_checked_at_their_ends_by_name() {
        type Set = fn(&mut SailParams, f64);
        let fields: [(&str, f64, f64, Set); 9] = [
            ("max_speed_mps", 0.0, 100.0, |p, x| p.max_speed_mps = x),
            ("speed_time_constant_s", 1e-3, 1e4, |p, x| p.speed_time_constant_s = x),
            ("min_turn_radius_m", 1.0, 1e4, |p, x| p.min_turn_radius_m = x),
            ("turn_radius_per_speed_s", 0.0, 1e3, |p, x| p.turn_radius_per_speed_s = x),
            ("min_turn_rate", 0.0, 10.0, |p, x| p.min_turn_rate = x),
            ("polar.no_go_rad", 0.0, PI, |p, x| p.polar.no_go_rad = x),
            ("polar.best_rad", 0.0, PI, |p, x| p.polar.best_rad = x),
            ("polar.best_ratio", 0.0, 2.0, |p, x| p.polar.best_ratio = x),
            ("polar.run_ratio", 0.0, 2.0, |p, x| p.polar.run_ratio = x),
        ];
        assert_eq!(SailParams::default().validate(), Ok(()));
        for (name, lo, hi, set) in fields {
            let with = |x: f64| {
                let mut p = SailParams::default();
                set(&mut p, x);
                p.validate()
            };
            assert_eq!((with(lo), with(hi)), (Ok(()), Ok(())), "{name} at {lo} and {hi}");
            for bad in [f64::next_down(lo), f64::next_up(hi), f64::NAN] {
                let e = with(bad).expect_err(name);
                assert!(e.starts_with(&format!("sail_params.{name} = {bad}: ")), "{e}");
            }
        }
    }

    /// The default sloop's turning, worked by hand: `R(v) = 60 m + 10 s * |v|`, and a yaw
    /// rate of `helm * max(v / R(v), 0.02 rad/s)`.
    #[test]
    fn the_turning_radius_and_rate_worked_by_hand() {
        let p = SailParams::default();
        assert_eq!((p.turn_radius(0.0), p.turn_radius(4.0), p.turn_radius(-4.0)), (60.0, 100.0, 100.0));
        assert_eq!(p.turn_rate(4.0, 0.5), 0.5 * 4.0 / 100.0);
        assert_eq!(p.turn_rate(8.0, -1.0), -8.0 / 140.0);
        assert_eq!(p.turn_rate(0.5, 0.5), 0.5 * 0.02, "steerage way below 1.5 m/s");
        assert_eq!(p.turn_rate(4.0, 3.0), 4.0 / 100.0, "the helm is clamped");
    }

    /// From rest on a broad reach (135 deg off a 10 m/s wind: a target of 6 m/s), one step
    /// of one time constant (20 s) goes the closed form's way: speed `6 (1 - 1/e)` and
    /// distance `6 x 20 / e`, along the heading. A zero step changes nothing; a wind that
    /// is negative, infinite or from no direction drives nothing.
    #[test]
    fn one_step_is_the_closed_form_and_bad_wind_drives_nothing() {
        let p = SailParams::default();
        let heading = -135.0 * DEG;
        let mut s = SailState { x: 10.0, y: -5.0, heading, speed: 0.0 };
        step(&mut s, &p, ShipInput { helm: 0.0, sail: 1.0 }, 10.0, 0.0, 20.0);
        let e = (-1f64).exp();
        assert!((s.speed - 6.0 * (1.0 - e)).abs() < 1e-12, "speed {}", s.speed);
        let d = 6.0 * 20.0 * e;
        assert!(
            (s.x - (10.0 + d * heading.cos())).abs() < 1e-9 && (s.y - (-5.0 + d * heading.sin())).abs() < 1e-9,
            "{s:?}"
        );
        assert!((s.heading - heading).abs() < 1e-15);
        let before = s;
        step(&mut s, &p, ShipInput { helm: 1.0, sail: 1.0 }, 10.0, 0.0, 0.0);
        assert_eq!(s, before, "a zero step moved the ship");
        for (speed, from) in [(-10.0, 0.0), (f64::INFINITY, 0.0), (f64::NAN, 0.0), (10.0, f64::NAN)] {
            assert_eq!(p.target_speed(1.0, speed, from, heading), 0.0, "wind {speed} from {from}");
        }
    }

    /// Below a half turn of 1e-4 rad the chord's `sin(h) / h` is its series `1 - h^2 / 6`,
    /// to the last bits: the chord of a slight turn, as `sin` gives it at those angles, is
    /// the arc's, within 4e-16 of its length.
    #[test]
    fn a_slight_turns_chord_is_sin_h_over_h_to_the_last_bits() {
        for turn in [1.9e-4, -1.2e-4, 5e-5, 1e-9] {
            let h: f64 = 0.5 * turn;
            let (x, y, heading) = arc(0.0, 0.0, 0.0, 1.0, turn);
            let chord = h.sin() / h;
            assert!((x.hypot(y) - chord).abs() < 4e-16, "turn {turn}: {} against {chord}", x.hypot(y));
            assert!((y.atan2(x) - h).abs() < 1e-15 && heading == turn, "turn {turn}");
        }
    }

    #[test]
    fn straight_run_is_step_size_independent() {
        let params = SailParams::default();
        for hz in [30.0, 10.0, 1.0, 0.5] {
            let dt = 1.0 / hz;
            let run = |n: usize, h: f64| {
                let mut s = SailState { x: 100.0, y: -50.0, heading: 0.3, speed: 1.0 };
                (0..n).for_each(|_| step(&mut s, &params, ShipInput { helm: 0.0, sail: 0.8 }, 9.0, 0.3 + PI * 0.7, h));
                s
            };
            let (a, b) = (run(20, dt), run(2, 10.0 * dt));
            let err = (a.x - b.x).abs().max((a.y - b.y).abs()).max((a.speed - b.speed).abs());
            assert!(err < 1e-9, "{hz} Hz: 20 x dt vs 2 x 10 dt differ by {err:e}, allowed 1e-9");
            assert!(a.speed > 1.0, "{hz} Hz: did not accelerate");
        }
    }

    #[test]
    fn constant_helm_traces_the_stated_circle() {
        // Speed held (tau = 1e12 s), so the radius must be R(v) / |helm|.
        let params = SailParams { speed_time_constant_s: 1e12, ..SailParams::default() };
        for (helm, v, dt) in [(0.5_f64, 4.0, 0.1), (-1.0, 6.0, 2.0), (0.25, 2.0, 1.0 / 30.0)] {
            let radius = params.turn_radius(v) / helm.abs();
            let mut s = SailState { x: 10.0, y: 20.0, heading: 0.4, speed: v };
            let side = helm.signum();
            let centre = (s.x - side * radius * s.heading.sin(), s.y + side * radius * s.heading.cos());
            for _ in 0..2000 {
                step(&mut s, &params, ShipInput { helm, sail: 0.0 }, 0.0, 0.0, dt);
                let r = (s.x - centre.0).hypot(s.y - centre.1);
                assert!((r - radius).abs() < 1e-6 * radius, "helm {helm}: radius {r}, want {radius} +- 1e-6 rel");
            }
        }
        let slow = SailParams::default().turn_rate(0.0, 1.0);
        assert_eq!(slow, 0.02, "steerage yaw rate at zero speed");
    }

    #[test]
    fn huge_and_invalid_steps_stay_bounded() {
        let params = SailParams::default();
        let mut s = SailState::default();
        step(&mut s, &params, ShipInput { helm: 1.0, sail: 1.0 }, 30.0, PI, 1e6);
        assert!(s.speed <= params.max_speed_mps + 1e-12 && s.x.is_finite() && s.y.is_finite(), "{s:?}");
        let before = s;
        for dt in [0.0, -1.0, f64::NAN] {
            step(&mut s, &params, ShipInput { helm: 1.0, sail: 1.0 }, 10.0, 0.0, dt);
            assert_eq!(s, before, "dt {dt} moved the ship");
        }
        step(&mut s, &params, ShipInput { helm: 0.0, sail: 1.0 }, f64::NAN, 0.0, 1.0);
        assert!(s.speed < before.speed, "NaN wind must count as calm");
    }
}

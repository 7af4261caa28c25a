//! Snapshot interpolation buffer (client side).
//!
//! Snapshots are kept ordered by server time. A ship is rendered at
//! `render_time = newest server time - delay`: between the two nearest
//! snapshots that contain it, position, velocity and sea height are linear
//! and heading/pitch/roll take the shortest arc. Past the last snapshot that
//! contains the ship it is extrapolated along its velocity for at most one
//! tick (angles held) and then held; before the first it is held.

use std::collections::VecDeque;
use std::f64::consts::{PI, TAU};

use super::protocol::{ShipState, Snapshot};

/// Snapshots kept (older ones are dropped).
pub const INTERP_CAPACITY: usize = 64;

/// Ordered buffer of recent snapshots.
#[derive(Debug, Clone)]
pub struct InterpBuffer {
    tick_us: i64,
    snapshots: VecDeque<Snapshot>,
}

impl InterpBuffer {
    /// An empty buffer for a server ticking every `tick_us` (at least 1).
    pub fn new(tick_us: i64) -> Self {
        Self { tick_us: tick_us.max(1), snapshots: VecDeque::new() }
    }

    /// Whether a snapshot at world time `t_us` is buffered.
    pub fn holds(&self, t_us: i64) -> bool {
        self.snapshots.iter().any(|s| s.server_time_us == t_us)
    }

    /// Number of buffered snapshots.
    pub fn len(&self) -> usize {
        self.snapshots.len()
    }

    /// Whether no snapshot is buffered.
    pub fn is_empty(&self) -> bool {
        self.snapshots.is_empty()
    }

    /// Inserts `snap` in time order; returns false (and drops it) for a
    /// duplicate world time or one older than everything in a full buffer.
    ///
    /// Snapshots are keyed by world time, not by tick: tick numbers are per server, and a
    /// client handed from one server of a grid to the next keeps its buffer, so two
    /// servers' snapshots with the same tick number but different times both belong in it.
    pub fn push(&mut self, snap: Snapshot) -> bool {
        if self.snapshots.iter().any(|s| s.server_time_us == snap.server_time_us) {
            return false;
        }
        let at = self.snapshots.partition_point(|s| s.server_time_us <= snap.server_time_us);
        if at == 0 && self.snapshots.len() >= INTERP_CAPACITY {
            return false;
        }
        self.snapshots.insert(at, snap);
        if self.snapshots.len() > INTERP_CAPACITY {
            self.snapshots.pop_front();
        }
        true
    }

    /// Server time (us) of the newest snapshot.
    pub fn newest_time_us(&self) -> Option<i64> {
        self.snapshots.back().map(|s| s.server_time_us)
    }

    /// `newest_time_us() - delay_us`.
    pub fn render_time_us(&self, delay_us: i64) -> Option<i64> {
        self.newest_time_us().map(|t| t.saturating_sub(delay_us))
    }

    /// Ship `id` at `render_time_us`, or `None` if no snapshot has it.
    pub fn sample(&self, id: u32, render_time_us: i64) -> Option<ShipState> {
        let find = |s: &Snapshot| s.ships.iter().find(|ship| ship.id == id).map(|ship| (s.server_time_us, *ship));
        let split = self.snapshots.partition_point(|s| s.server_time_us <= render_time_us);
        let before = self.snapshots.range(..split).rev().find_map(find);
        let after = self.snapshots.range(split..).find_map(find);
        match (before, after) {
            (Some((ta, a)), Some((tb, b))) => {
                let alpha = render_time_us.saturating_sub(ta) as f64 / tb.saturating_sub(ta) as f64;
                Some(lerp(&a, &b, alpha))
            }
            (Some((ta, a)), None) => Some(extrapolate(&a, render_time_us.saturating_sub(ta).min(self.tick_us))),
            (None, Some((_, b))) => Some(b),
            (None, None) => None,
        }
    }
}

/// `x` wrapped into [-pi, pi).
fn wrap_pi(x: f64) -> f64 {
    (x + PI).rem_euclid(TAU) - PI
}

fn lerp_angle(a: f32, b: f32, t: f64) -> f32 {
    let (a, b) = (f64::from(a), f64::from(b));
    wrap_pi(a + wrap_pi(b - a) * t) as f32
}

fn lerp_state(a: &ShipState, b: &ShipState, t: f64) -> ShipState {
    let l64 = |x: f64, y: f64| x + (y - x) * t;
    let l32 = |x: f32, y: f32| (f64::from(x) + f64::from(y - x) * t) as f32;
    ShipState {
        id: a.id,
        position: std::array::from_fn(|i| l64(a.position[i], b.position[i])),
        velocity: std::array::from_fn(|i| l32(a.velocity[i], b.velocity[i])),
        heading: lerp_angle(a.heading, b.heading, t),
        pitch: lerp_angle(a.pitch, b.pitch, t),
        roll: lerp_angle(a.roll, b.roll, t),
        sea_height_m: l64(a.sea_height_m, b.sea_height_m),
    }
}

/// Interpolates `a` (t = 0) toward `b` (t = 1).
pub fn lerp(a: &ShipState, b: &ShipState, t: f64) -> ShipState {
    lerp_state(a, b, t.clamp(0.0, 1.0))
}

/// `a` moved along its velocity for `dt_us` (angles held).
fn extrapolate(a: &ShipState, dt_us: i64) -> ShipState {
    let dt = dt_us.max(0) as f64 * 1e-6;
    ShipState { position: std::array::from_fn(|i| a.position[i] + f64::from(a.velocity[i]) * dt), ..*a }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::net::test_util::ship;

    const TICK: i64 = 50_000;

    fn snap(tick: u64, ships: Vec<ShipState>) -> Snapshot {
        Snapshot { tick, server_time_us: tick as i64 * TICK, ships }
    }

    fn moving(tick: u64) -> ShipState {
        let mut s = ship(1, 0.0);
        s.position = [tick as f64 * 10.0, 0.0, 0.0];
        s.velocity = [200.0, 0.0, 0.0]; // 10 m per 50 ms tick
        s.heading = 0.1 * tick as f32;
        s
    }

    fn buffer(ticks: &[u64]) -> InterpBuffer {
        let mut buf = InterpBuffer::new(TICK);
        for &t in ticks {
            assert!(buf.push(snap(t, vec![moving(t)])));
        }
        buf
    }

    #[test]
    fn interpolates_linearly_between_snapshots() {
        let buf = buffer(&[0, 1, 2]);
        let s = buf.sample(1, 75_000).unwrap(); // tick 1.5
        assert!((s.position[0] - 15.0).abs() < 1e-9);
        assert!((s.heading - 0.15).abs() < 1e-6);
        assert_eq!(buf.render_time_us(100_000), Some(0));
        assert_eq!(buf.render_time_us(30_000), Some(70_000), "the newest time less the delay");
        assert_eq!(buf.render_time_us(i64::MAX), Some(100_000 - i64::MAX), "a huge delay goes back past the epoch");
        assert_eq!(buf.render_time_us(i64::MIN), Some(i64::MAX), "a hostile delay saturates");
        assert_eq!(InterpBuffer::new(TICK).render_time_us(0), None, "an empty buffer has no render time");
    }

    #[test]
    fn angles_take_the_shortest_arc() {
        let (mut a, mut b) = (ship(1, 0.0), ship(1, 0.0));
        (a.heading, b.heading) = (3.0, -3.0);
        let mid = lerp(&a, &b, 0.5).heading;
        assert!((mid.abs() - std::f32::consts::PI).abs() < 1e-5, "{mid}");
        let quarter = lerp(&a, &b, 0.25).heading;
        assert!((quarter - (3.0 + 0.25 * (TAU as f32 - 6.0))).abs() < 1e-5, "{quarter}");
    }

    #[test]
    fn lost_snapshots_are_bridged() {
        let buf = buffer(&[0, 1, 4, 5]); // 2 and 3 lost
        let s = buf.sample(1, 2 * TICK + TICK / 2).unwrap();
        assert!((s.position[0] - 25.0).abs() < 1e-9);
    }

    #[test]
    fn extrapolates_at_most_one_tick() {
        let buf = buffer(&[0, 1, 2]);
        let half = buf.sample(1, 2 * TICK + TICK / 2).unwrap();
        assert!((half.position[0] - 25.0).abs() < 1e-6);
        let far = buf.sample(1, 2 * TICK + 3 * TICK).unwrap();
        assert!((far.position[0] - 30.0).abs() < 1e-6, "{}", far.position[0]);
        assert_eq!(far.heading, moving(2).heading);
        let early = buf.sample(1, -TICK).unwrap();
        assert_eq!(early.position, moving(0).position);
    }

    #[test]
    fn ship_missing_from_a_snapshot_uses_neighbours() {
        let mut buf = buffer(&[0]);
        buf.push(snap(1, vec![ship(9, 0.0)])); // ship 1 dropped from tick 1
        buf.push(snap(2, vec![moving(2)]));
        let s = buf.sample(1, TICK).unwrap();
        assert!((s.position[0] - 10.0).abs() < 1e-9);
        assert!(buf.sample(42, TICK).is_none());
    }

    #[test]
    fn two_servers_ticks_do_not_collide() {
        // After a handoff the next server's tick 3 is at another world time than the last
        // server's tick 3: both are kept; the same world time twice is a duplicate.
        let mut buf = buffer(&[2, 3]);
        let next_server = Snapshot { tick: 3, server_time_us: 4 * TICK, ships: vec![moving(4)] };
        assert!(buf.push(next_server.clone()));
        assert!(!buf.push(Snapshot { tick: 900, ..next_server }));
        assert_eq!(buf.len(), 3);
        assert!((buf.sample(1, 3 * TICK + TICK / 2).unwrap().position[0] - 35.0).abs() < 1e-9);
    }

    /// Every field between two states a quarter of the way, and the ends held outside
    /// [0, 1]: position, velocity and sea height linear, the three angles along the short arc.
    #[test]
    fn every_field_is_interpolated_and_the_ends_are_held() {
        let a = ShipState {
            id: 7,
            position: [1.0, -2.0, 0.5],
            velocity: [4.0, -8.0, 0.25],
            heading: 0.5,
            pitch: -0.04,
            roll: 0.1,
            sea_height_m: 0.3,
        };
        let b = ShipState {
            id: 7,
            position: [5.0, 2.0, -0.5],
            velocity: [0.0, 8.0, -0.75],
            heading: 1.5,
            pitch: 0.08,
            roll: -0.1,
            sea_height_m: -0.5,
        };
        let q = lerp(&a, &b, 0.25);
        let near = |x: f64, want: f64, what: &str| assert!((x - want).abs() < 1e-6, "{what}: {x}, want {want}");
        for (i, want) in [2.0, -1.0, 0.25].into_iter().enumerate() {
            near(q.position[i], want, "position");
        }
        for (i, want) in [3.0, -4.0, 0.0].into_iter().enumerate() {
            near(f64::from(q.velocity[i]), want, "velocity");
        }
        near(f64::from(q.heading), 0.75, "heading");
        near(f64::from(q.pitch), -0.01, "pitch");
        near(f64::from(q.roll), 0.05, "roll");
        near(q.sea_height_m, 0.1, "sea height");
        assert_eq!(q.id, 7);
        assert_eq!(lerp(&a, &b, -3.0), a);
        assert_eq!(lerp(&a, &b, 7.0), b);
        // Extrapolated a half tick along every axis of the velocity.
        let mut buf = InterpBuffer::new(TICK);
        assert!(buf.is_empty() && !buf.holds(0));
        assert!(buf.push(Snapshot { tick: 0, server_time_us: 0, ships: vec![a] }));
        assert!(!buf.is_empty() && buf.holds(0) && !buf.holds(TICK));
        let x = buf.sample(7, TICK / 2).unwrap();
        for (i, want) in [1.1, -2.2, 0.50625].into_iter().enumerate() {
            near(x.position[i], want, "extrapolated position");
        }
    }

    #[test]
    fn out_of_order_duplicate_and_capacity() {
        let mut buf = buffer(&[2, 0, 1]);
        assert!(!buf.push(snap(1, vec![moving(1)])));
        assert!((buf.sample(1, TICK / 2).unwrap().position[0] - 5.0).abs() < 1e-9);
        for t in 3..200 {
            buf.push(snap(t, vec![moving(t)]));
        }
        assert_eq!(buf.len(), INTERP_CAPACITY);
        assert!(!buf.push(snap(0, vec![moving(0)])));
        assert_eq!(buf.newest_time_us(), Some(199 * TICK));
    }
}

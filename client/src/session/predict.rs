//! The player's own ship, predicted: the newest sailing state the server sent of it, sailed
//! on to the present with the shared sailing model under the orders the player gave since,
//! each from when it reached the server (sent, plus half the round trip). Every newer state
//! from the server starts the prediction again from the server's word (reconciliation), so
//! an error never accumulates; the helm answers at once instead of after the round trip and
//! the interpolation delay.

use std::collections::VecDeque;
use std::f64::consts::PI;

use swell_shared::buoyancy::sailing;
use swell_shared::buoyancy::{SailParams, SailState, ShipInput, Wind};
use swell_shared::net::packed::SailCode;

/// Orders remembered (a player who steers every frame for longer is predicted on the
/// newest ones).
const MAX_STEERS: usize = 256;
/// The longest a prediction sails past the server's state, us: beyond it the link is down
/// and a guess is worse than the last word.
pub const MAX_PREDICTION_US: i64 = 2_000_000;

/// See the module docs.
#[derive(Debug, Default)]
pub(super) struct Prediction {
    /// The newest state of the own ship from the server, and its world time.
    base: Option<(i64, SailCode)>,
    /// Orders sent: the world time they reach the server, and the orders, oldest first.
    steers: VecDeque<(i64, ShipInput)>,
}

impl Prediction {
    /// A state of the own ship at `t_us` from the server (kept if it is the newest).
    pub(super) fn on_state(&mut self, t_us: i64, code: SailCode) {
        if self.base.is_none_or(|(t, _)| t_us > t) {
            self.base = Some((t_us, code));
            // Orders that reached the server well before this state are in it.
            while self.steers.len() > 1 && self.steers[1].0 <= t_us {
                self.steers.pop_front();
            }
        }
    }

    /// Orders sent now, reaching the server at world time `arrives_us`.
    pub(super) fn on_steer(&mut self, arrives_us: i64, orders: ShipInput) {
        if self.steers.len() >= MAX_STEERS {
            self.steers.pop_front();
        }
        let at = self.steers.back().map_or(arrives_us, |&(t, _)| arrives_us.max(t));
        self.steers.push_back((at, orders.clamped()));
    }

    /// The own ship's sailing state at world time `t_us`, sailed in steps of at most `step_us`.
    pub(super) fn at(&self, t_us: i64, step_us: i64, params: &SailParams, wind: Wind) -> Option<SailState> {
        let (t0, code) = self.base?;
        let end = t_us.clamp(t0, t0.saturating_add(MAX_PREDICTION_US));
        let mut s = code.state();
        let mut orders = code.input();
        let mut t = t0;
        let step_us = step_us.max(1_000);
        let sail_to = |s: &mut SailState, t: &mut i64, to: i64, orders: ShipInput| {
            while *t < to {
                let dt = (to - *t).min(step_us);
                sailing::step(s, params, orders, wind.speed, wind.dir + PI, dt as f64 * 1e-6);
                *t += dt;
            }
        };
        for &(at, o) in &self.steers {
            if at <= t0 {
                // Reached the server before its state: the state's own orders say what held.
                continue;
            }
            if at >= end {
                break;
            }
            sail_to(&mut s, &mut t, at, orders);
            orders = o;
        }
        sail_to(&mut s, &mut t, end, orders);
        Some(s)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn code(s: &SailState, o: ShipInput) -> SailCode {
        SailCode::quantise(s, o).unwrap()
    }

    const WIND: Wind = Wind { speed: 8.0, dir: 0.3 };

    /// A server sails the ship in 100 ms ticks on the orders that reached it by each tick and
    /// sends its state once a second; the prediction from the newest state agrees with
    /// where the server is a tick later, through a turn, and a prediction that ignored the
    /// order would not.
    #[test]
    fn the_prediction_is_where_the_server_will_be() {
        let p = SailParams::default();
        let (straight, turn) = (ShipInput { helm: 0.0, sail: 1.0 }, ShipInput { helm: 1.0, sail: 1.0 });
        let arrives = 3_050_000; // between two ticks
        let mut server = SailState { x: 10.0, y: -5.0, heading: 1.0, speed: 4.0 };
        let (mut pred, mut blind) = (Prediction::default(), Prediction::default());
        pred.on_steer(0, straight);
        pred.on_steer(arrives, turn);
        let (mut worst, mut blind_worst) = (0.0f64, 0.0f64);
        for k in 0..60i64 {
            let t = k * 100_000;
            let orders = if t >= arrives { turn } else { straight };
            if k % 10 == 0 {
                // The state carries the orders the server sails the next tick on.
                pred.on_state(t, code(&server, orders));
                blind.on_state(t, code(&server, orders));
            }
            sailing::step(&mut server, &p, orders, WIND.speed, WIND.dir + PI, 0.1);
            // Position and heading off (a heading error at 10 m a radian).
            let off = |q: &Prediction| {
                let got = q.at(t + 100_000, 100_000, &p, WIND).unwrap();
                let dh = (got.heading - server.heading + PI).rem_euclid(std::f64::consts::TAU) - PI;
                (got.x - server.x).hypot(got.y - server.y) + 10.0 * dh.abs()
            };
            worst = worst.max(off(&pred));
            blind_worst = blind_worst.max(off(&blind));
        }
        eprintln!("predicted {worst:.4} m from the server at most, {blind_worst:.4} m without the order");
        // Quantisation (4 mm, 5e-5 rad), and the order taken 50 ms before the tick that
        // applied it.
        assert!(worst < 0.1, "the prediction is {worst:.3} m from the server");
        assert!(blind_worst > 3.0 * worst, "without the order {blind_worst:.3} m, with it {worst:.3} m");
    }

    /// The helm answers at once: orders sent now turn the predicted ship before any state
    /// from the server shows them.
    #[test]
    fn the_helm_answers_before_the_server_does() {
        let p = SailParams::default();
        let s = SailState { x: 0.0, y: 0.0, heading: 0.0, speed: 5.0 };
        let mut pred = Prediction::default();
        pred.on_state(0, code(&s, ShipInput { helm: 0.0, sail: 1.0 }));
        let straight = pred.at(500_000, 100_000, &p, WIND).unwrap();
        pred.on_steer(50_000, ShipInput { helm: 1.0, sail: 1.0 });
        let turned = pred.at(500_000, 100_000, &p, WIND).unwrap();
        assert!(straight.heading.abs() < 1e-3, "{straight:?}");
        assert!(turned.heading.abs() > 0.01, "the helm did not answer: {turned:?}");
        // A newer state from the server that already holds the order replaces the guess.
        let mut later = turned;
        later.x += 0.3;
        pred.on_state(500_000, code(&later, ShipInput { helm: 1.0, sail: 1.0 }));
        let now = pred.at(500_000, 100_000, &p, WIND).unwrap();
        assert!((now.x - later.x).abs() < 0.01, "not reconciled: {now:?} against {later:?}");
        // Never more than the cap past the server's word.
        let far = pred.at(60_000_000, 100_000, &p, WIND).unwrap();
        let capped = pred.at(500_000 + MAX_PREDICTION_US, 100_000, &p, WIND).unwrap();
        assert_eq!(far, capped);
    }
}

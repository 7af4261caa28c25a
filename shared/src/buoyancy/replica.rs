//! A ship as a client replicates it: the sailing state from the server's updates (the
//! packed states of `net::packed`), advanced between them by the shared sailing model under
//! the last orders, and heave, pitch and roll from the client's own sea with the same plane
//! fit and spring as the server. Nothing vertical crosses the wire.
//!
//! A ship that comes into view starts with its spring at rest on its target pose; the
//! server's spring carries the ship's history, so the two differ at first and agree once the
//! spring has forgotten it (its half-life is 0.25 s by default). The test below measures the
//! agreement and the time to reach it.

use std::f64::consts::PI;

use super::pose::{target_pose, Pose};
use super::sailing::{self, SailState, ShipInput};
use super::spring::PoseSpring;
use super::{HullError, Ship, ShipClass, Wind};
use crate::surface::WaterSurface;

/// A client's copy of a ship.
#[derive(Debug, Clone)]
pub struct Replica {
    /// The ship as the client poses it.
    pub ship: Ship,
    /// The orders it sails on until the next update.
    pub orders: ShipInput,
    /// World time of its state, µs.
    pub time_us: i64,
}

impl Replica {
    /// A ship of `class` that came into view in state `state` under `orders` at `time_us`,
    /// posed on `sea` (frozen at that time) with the spring at rest on its target pose.
    pub fn new(
        class: ShipClass,
        state: SailState,
        orders: ShipInput,
        time_us: i64,
        sea: &(impl WaterSurface + ?Sized),
    ) -> Result<Replica, HullError> {
        let mut ship = Ship::new(class, state.x, state.y, state.heading)?;
        ship.sail = state;
        let target = target_pose(&ship.class, state.x, state.y, state.heading, sea, None);
        ship.pose = target.pose;
        ship.spring = PoseSpring::at_rest(&ship.pose);
        ship.target = Some(target);
        ship.time = time_us as f64 * 1e-6;
        Ok(Replica { ship, orders: orders.clamped(), time_us })
    }

    /// Advances to `t_us` (a no-op unless later): the sailing state is the server's `update`
    /// for `t_us` if one came (with its orders), else the last one sailed on by the shared
    /// model; then the plane fit on `sea` (frozen at `t_us`) and the spring, as the server
    /// poses it.
    pub fn advance(
        &mut self,
        t_us: i64,
        update: Option<(SailState, ShipInput)>,
        wind: Wind,
        sea: &(impl WaterSurface + ?Sized),
    ) {
        // Saturating: a time of i64::MIN is earlier, not (wrapped) far later.
        let dt = t_us.saturating_sub(self.time_us) as f64 * 1e-6;
        if dt <= 0.0 {
            return;
        }
        let sail = match update {
            Some((state, orders)) => {
                self.orders = orders.clamped();
                state
            }
            None => {
                let mut s = self.ship.sail;
                sailing::step(&mut s, &self.ship.sail_params, self.orders, wind.speed, wind.dir + PI, dt);
                s
            }
        };
        let ship = &mut self.ship;
        let target = target_pose(&ship.class, sail.x, sail.y, sail.heading, sea, Some(&ship.pose));
        ship.pose = ship.spring.step(&target.pose, &ship.spring_params, dt);
        ship.sail = sail;
        ship.target = Some(target);
        ship.time = t_us as f64 * 1e-6;
        self.time_us = t_us;
    }

    /// The pose.
    pub fn pose(&self) -> &Pose {
        &self.ship.pose
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::net::packed::{Model, Receiver, SailCode, Sender};
    use crate::scene;
    use crate::sea::SeaState;
    use crate::WorldTime;

    /// Between updates a replica sails on its last orders by the shared model (the wind
    /// turned to where it blows from), at an update it takes the server's state and orders
    /// (clamped), its pose is the spring stepped towards the plane fit at its new place, and
    /// a time that is not later changes nothing.
    #[test]
    fn a_replica_sails_on_its_orders_between_updates_and_never_goes_back() {
        use crate::buoyancy::analytic::Swell;
        use crate::buoyancy::hull::tests::test_class;
        let sea = Swell::deep_water(1.0, 90.0, 0.4, 3.0);
        let state = SailState { x: 10.0, y: -20.0, heading: 0.5, speed: 3.0 };
        let orders = ShipInput { helm: 7.0, sail: 0.8 };
        // Blowing towards 0.3 rad: from 0.3 + pi, 2.8 rad off the heading (a wind from 0.3 pi
        // would be 0.44 rad off; one from 1 + pi and one from pi are mirror images, alike).
        let wind = Wind { speed: 12.0, dir: 0.3 };
        let t0 = 5_000_000;
        let mut r = Replica::new(test_class(), state, orders, t0, &sea).unwrap();
        assert_eq!(r.orders, ShipInput { helm: 1.0, sail: 0.8 }, "clamped");
        assert_eq!((r.ship.sail, r.ship.time, r.time_us), (state, 5.0, t0));
        let at_rest = target_pose(&r.ship.class, 10.0, -20.0, 0.5, &sea, None).pose;
        assert_eq!(*r.pose(), at_rest, "at rest on its target");

        let mut want = state;
        sailing::step(&mut want, &r.ship.sail_params, r.orders, 12.0, 0.3 + PI, 0.25);
        let mut spring = r.ship.spring;
        r.advance(t0 + 250_000, None, wind, &sea);
        assert_eq!(r.ship.sail, want);
        assert!(want.speed != 3.0 && want.heading != 0.5, "the orders sailed it: {want:?}");
        assert_eq!((r.time_us, r.ship.time), (t0 + 250_000, 5.25));
        let target = target_pose(&r.ship.class, want.x, want.y, want.heading, &sea, Some(&at_rest));
        assert_eq!(*r.pose(), spring.step(&target.pose, &r.ship.spring_params, 0.25));
        assert_eq!(r.ship.target, Some(target));

        let before = (r.ship.sail, *r.pose(), r.orders, r.time_us, r.ship.time);
        let other = SailState { x: 0.0, y: 0.0, heading: -1.0, speed: 9.0 };
        for t in [t0 + 250_000, t0, i64::MIN] {
            r.advance(t, Some((other, ShipInput::default())), wind, &sea);
            assert_eq!((r.ship.sail, *r.pose(), r.orders, r.time_us, r.ship.time), before, "to {t}");
        }

        r.advance(t0 + 350_000, Some((other, ShipInput { helm: -3.0, sail: f64::NAN })), wind, &sea);
        assert_eq!(r.ship.sail, other, "the server's state as it came");
        assert_eq!(r.orders, ShipInput { helm: -1.0, sail: 0.0 });
        assert_eq!(r.time_us, t0 + 350_000);
    }

    /// The agreement the issue asks for at 10 Hz.
    const HEAVE_M: f64 = 0.01;
    const ANGLE_RAD: f64 = 0.002;
    const HORIZONTAL_M: f64 = 0.05;
    /// How long after a ship comes into view its pose agrees, s (stated in ARCHITECTURE.md).
    const CONVERGED_S: f64 = 1.5;

    /// The server sails and poses ships on its sea; the client decodes packed states that
    /// come each tick with 10% lost, ships coming into view at different times, and poses them
    /// on its own sea (another instance of the same world and bands). From `CONVERGED_S`
    /// after a ship comes into view, its pose agrees within the bounds.
    #[test]
    fn a_replica_posed_on_the_clients_sea_agrees_with_the_server() {
        let text = include_str!("../../../scenes/open_ocean.toml").replacen("n = 128", "n = 64", 1);
        let scene = scene::parse(&text, "open_ocean").unwrap();
        let mut server_sea = SeaState::new(scene.world.clone()).unwrap();
        let mut client_sea = SeaState::with_bands(scene.world.clone(), &server_sea.band_choices()).unwrap();
        let w = &scene.world.spectra[0];
        let wind = Wind { speed: w.wind_speed_mps, dir: w.wind_dir_rad };
        let model = Model { params: Default::default(), wind };
        let n = 12;
        let mut ships: Vec<(Ship, ShipInput)> = (0..n)
            .map(|i| {
                let class = scene.ship_classes[i % scene.ship_classes.len()].clone();
                let a = i as f64 * 0.7;
                let ship = Ship::new(class, 300.0 * a.cos(), 300.0 * a.sin(), a * 2.0).unwrap();
                (ship, ShipInput { helm: [0.0, 0.3, -0.6][i % 3], sail: [1.0, 0.6, 0.3][i % 3] })
            })
            .collect();
        let (mut tx, mut rx) = (Sender::new(), Receiver::new());
        let mut replicas: Vec<Option<Replica>> = vec![None; n];
        let mut seen_from = vec![0i64; n];
        let mut rng = 0x1234_5678_9abc_def1u64;
        let mut unit = || {
            rng ^= rng << 13;
            rng ^= rng >> 7;
            rng ^= rng << 17;
            (rng >> 11) as f64 / (1u64 << 53) as f64
        };
        let t0 = 1_000_000_000i64;
        let tick_us = 100_000;
        let (mut heave, mut angle, mut horizontal) = (0.0f64, 0.0f64, 0.0f64);
        let mut converged_s = 0.0f64;
        let mut checks = 0;
        for k in 1..=300i64 {
            let t_us = t0 + k * tick_us;
            server_sea.update(WorldTime::from_micros(t_us));
            client_sea.update(WorldTime::from_micros(t_us));
            if k == 150 {
                for (i, (_, input)) in ships.iter_mut().enumerate() {
                    *input = ShipInput { helm: [0.5, -0.2, 0.0][i % 3], sail: [0.4, 1.0, 0.8][i % 3] };
                }
            }
            let mut codes = Vec::new();
            for (i, (ship, input)) in ships.iter_mut().enumerate() {
                // The server applies the orders as the wire carries them.
                let q = SailCode::quantise(&ship.sail, *input).unwrap().input();
                ship.step(0.1, q, wind, &server_sea, t_us as f64 * 1e-6);
                // Ship i comes into view at tick 8 i.
                if k >= 8 * i as i64 {
                    codes.push((i as u32, SailCode::quantise(&ship.sail, q).unwrap()));
                }
            }
            let packet = tx.encode(k as u64, t_us, &codes, &model);
            let decoded = if unit() < 0.1 { Vec::new() } else { rx.decode(k as u64, t_us, &packet, &model).unwrap() };
            if let Some(a) = rx.ack() {
                tx.ack(a);
            }
            for (i, replica) in replicas.iter_mut().enumerate() {
                let update = decoded.iter().find(|c| c.0 == i as u32).map(|c| (c.1.state(), c.1.input()));
                match (replica.as_mut(), update) {
                    (Some(r), u) => r.advance(t_us, u, wind, &client_sea),
                    (None, Some((state, orders))) => {
                        let class = ships[i].0.class.clone();
                        *replica = Some(Replica::new(class, state, orders, t_us, &client_sea).unwrap());
                        seen_from[i] = k;
                    }
                    (None, None) => {}
                }
                let Some(r) = replica.as_ref() else { continue };
                let (a, b) = (&ships[i].0.pose, r.pose());
                let errs = (
                    (a.position[2] - b.position[2]).abs(),
                    (a.pitch - b.pitch).abs().max((a.roll - b.roll).abs()),
                    (a.position[0] - b.position[0]).hypot(a.position[1] - b.position[1]),
                );
                let since_s = (k - seen_from[i]) as f64 * 0.1;
                if errs.0 > HEAVE_M || errs.1 > ANGLE_RAD || errs.2 > HORIZONTAL_M {
                    converged_s = converged_s.max(since_s + 0.1);
                }
                if since_s >= CONVERGED_S {
                    (heave, angle, horizontal) = (heave.max(errs.0), angle.max(errs.1), horizontal.max(errs.2));
                    checks += 1;
                }
            }
        }
        eprintln!(
            "converged {converged_s:.1} s after coming into view; then heave {heave:.2e} m, pitch/roll {angle:.2e} rad, \
             horizontal {horizontal:.2e} m over {checks} checks"
        );
        assert!(checks > 2_000, "{checks} checks");
        assert!(heave <= HEAVE_M && angle <= ANGLE_RAD && horizontal <= HORIZONTAL_M);
        assert!(converged_s <= CONVERGED_S, "converged only {converged_s} s after coming into view");
        assert!(converged_s > 0.0, "agreed from the first tick: the spring's start is not being measured");
    }
}

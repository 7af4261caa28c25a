//! `swell-report replication`: what replication costs at MMO scale, on the server's own
//! simulation of a fleet (no network): the packed, delta-coded sailing states
//! ([`swell_shared::net::packed`]) for every ship in one client's view at every tick, through
//! loss of snapshots and acks; and the interest choice ([`swell_server::core::interest`])
//! for many clients: ships in view, microseconds per client per tick, staleness against its
//! bound; and the client's poses of the ships it decodes, on its own sea
//! ([`swell_shared::buoyancy::replica`]), against the server's.

use std::collections::VecDeque;
use std::path::PathBuf;
use std::time::Instant;

use anyhow::Context;
use serde_json::json;
use swell_server::core::interest::{self, Frame, Interest, Replication};
use swell_server::sim::Simulation;
use swell_shared::buoyancy::replica::Replica;
use swell_shared::buoyancy::{ShipInput, Wind};
use swell_shared::net::codec;
use swell_shared::net::packed::{Ack, Model, Receiver, SailCode, Sender};
use swell_shared::scene;
use swell_shared::sea::SeaState;
use swell_shared::WorldTime;

/// How the replication report runs.
#[derive(clap::Args, Debug, Clone)]
pub struct ReplicationArgs {
    /// The scene whose sea, wind, classes and `[server]` settings are used (its ships are
    /// replaced by `--ships` ships spread over the view).
    #[arg(long, default_value = "scenes/fleet.toml")]
    pub scene: PathBuf,
    /// Ships, all within one client's view.
    #[arg(long, default_value_t = 1_000)]
    pub ships: usize,
    /// Clients whose interest choice is timed (each centred on a ship).
    #[arg(long, default_value_t = 100)]
    pub clients: usize,
    /// Seconds sailed.
    #[arg(long, default_value_t = 20.0)]
    pub seconds: f64,
    /// Tick rate, Hz.
    #[arg(long, default_value_t = 10.0)]
    pub tick_hz: f64,
    /// Fraction of snapshots lost, and of acks.
    #[arg(long, default_value_t = 0.05)]
    pub loss: f64,
    /// Ticks an ack takes to reach the server.
    #[arg(long, default_value_t = 2)]
    pub ack_delay_ticks: u64,
    /// The datagram size the budget is capped at, bytes.
    #[arg(long, default_value_t = 1_200)]
    pub max_datagram: usize,
    /// Seconds after a ship comes into view from which its pose is compared.
    #[arg(long, default_value_t = 1.5)]
    pub converged_s: f64,
}

struct Rng(u64);

impl Rng {
    fn unit(&mut self) -> f64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }
}

/// Orders on the wire's grid (helm in 1/127, sail in 1/255), as a server that applies what
/// the wire carries would hold them.
fn orders(rng: &mut Rng) -> ShipInput {
    let helm = ((rng.unit() * 0.6 - 0.3) * 127.0).round() / 127.0;
    let sail = ((0.3 + 0.7 * rng.unit()) * 255.0).round() / 255.0;
    ShipInput { helm, sail }
}

/// Runs the report; its figures as JSON.
pub fn run(a: &ReplicationArgs) -> anyhow::Result<serde_json::Value> {
    anyhow::ensure!(a.ships >= 1 && a.ships <= 100_000, "--ships {}: from 1 to 100000", a.ships);
    anyhow::ensure!(a.tick_hz.is_finite() && (1.0..=120.0).contains(&a.tick_hz), "--tick-hz {}: 1 to 120", a.tick_hz);
    anyhow::ensure!(a.seconds.is_finite() && a.seconds >= 2.0, "--seconds {}: at least 2", a.seconds);
    anyhow::ensure!((0.0..0.9).contains(&a.loss), "--loss {}: from 0 to 0.9", a.loss);
    let mut scene = scene::load(&a.scene).with_context(|| format!("--scene {}", a.scene.display()))?;
    anyhow::ensure!(!scene.ship_classes.is_empty(), "--scene {}: no ship classes", a.scene.display());
    let rules = Replication::of(&scene.server);
    let r = rules.view_radius_m;
    scene.ships.clear();
    let tick_us = (1e6 / a.tick_hz).round() as i64;
    let t0 = WorldTime::from_micros(1_000_000_000);
    let mut sim = Simulation::new(&scene, t0)?;
    let mut rng = Rng(0x5eed_cafe_f00d_d00d);
    // Spread over a disc of 0.9 r: every ship in the view of a client at the centre.
    for i in 0..a.ships {
        let class = scene.ship_classes[i % scene.ship_classes.len()].clone();
        let (rho, phi) = (0.9 * r * rng.unit().sqrt(), std::f64::consts::TAU * rng.unit());
        let id = sim.spawn(class, rho * phi.cos(), rho * phi.sin(), std::f64::consts::TAU * rng.unit())?;
        sim.set_input(id, orders(&mut rng));
    }
    let w = &scene.world.spectra[0];
    let model = Model {
        params: swell_shared::buoyancy::SailParams::default(),
        wind: Wind { speed: w.wind_speed_mps, dir: w.wind_dir_rad },
    };
    let budget = rules.tick_budget(tick_us, a.max_datagram);
    let bits = interest::ship_bits_budget(budget);
    let full_bits = swell_shared::net::packed::full_bits_max(a.ships as u32, 1e5);
    let ticks = (a.seconds * a.tick_hz).round() as i64;
    let warmup = ticks / 5;

    let (mut tx, mut rx) = (Sender::new(), Receiver::new());
    // The client's own sea: the same world on the bands the server's Welcome names.
    let mut client_sea = SeaState::with_bands(scene.world.clone(), &sim.sea_bands())?;
    let mut replicas: Vec<Option<(Replica, i64)>> = (0..a.ships).map(|_| None).collect();
    let (mut heave_err, mut angle_err, mut pose_h_err, mut pose_checks) = (0.0f64, 0.0f64, 0.0f64, 0u64);
    let mut client_pose_s = 0.0;
    let mut acks: VecDeque<(i64, Ack)> = VecDeque::new();
    let (mut bytes, mut updates, mut packets, mut lost, mut decode_errors) = (0usize, 0usize, Vec::new(), 0u64, 0u64);
    let (mut horizontal_err, mut heading_err) = (0.0f64, 0.0f64);
    let mut interests: Vec<Interest> = (0..a.clients).map(|_| Interest::default()).collect();
    let (mut choose_s, mut index_s, mut in_view_sum, mut choices) = (0.0, 0.0, 0usize, 0usize);
    let mut in_view_max = 0;
    let mut sim_s = 0.0;
    for k in 1..=ticks {
        // 2% of the ships take new orders each second.
        let ids: Vec<u32> = sim.ships().iter().map(|e| e.id).collect();
        for id in ids {
            if rng.unit() < 0.02 / a.tick_hz {
                sim.set_input(id, orders(&mut rng));
            }
        }
        let t = WorldTime::from_micros(t0.as_micros() + k * tick_us);
        let start = Instant::now();
        sim.advance_to(t);
        sim_s += start.elapsed().as_secs_f64();
        let mut ships: Vec<(u32, SailCode)> = sim
            .ships()
            .iter()
            .map(|e| Ok((e.id, SailCode::quantise(&e.ship.sail, e.input).context("a ship out of the coded range")?)))
            .collect::<anyhow::Result<_>>()?;
        ships.sort_unstable_by_key(|s| s.0);
        for (e, (id, c)) in sim.ships().iter().zip(&ships) {
            anyhow::ensure!(e.id == *id, "ships spawned out of id order");
            let s = c.state();
            horizontal_err = horizontal_err.max((s.x - e.ship.sail.x).hypot(s.y - e.ship.sail.y));
            let dh = (s.heading - e.ship.sail.heading + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU)
                - std::f64::consts::PI;
            heading_err = heading_err.max(dh.abs());
        }
        // The codec: every ship in view, every tick.
        let time_us = t.as_micros();
        let packet = tx.encode(k as u64, time_us, &ships, &model);
        if k > warmup {
            (bytes, updates) = (bytes + packet.len(), updates + ships.len());
            packets.push(packet.len());
        }
        let mut decoded: Vec<(u32, SailCode)> = Vec::new();
        if rng.unit() < a.loss {
            lost += 1;
        } else {
            match rx.decode(k as u64, time_us, &packet, &model) {
                Ok(got) if got == ships => decoded = got,
                Ok(_) => anyhow::bail!("tick {k}: the receiver decoded other states than were sent"),
                Err(_) => decode_errors += 1,
            }
            if rng.unit() >= a.loss {
                acks.push_back((k + a.ack_delay_ticks as i64, rx.ack().context("an ack after a decode")?));
            }
        }
        while acks.front().is_some_and(|x| x.0 <= k) {
            tx.ack(acks.pop_front().expect("checked").1);
        }
        // The client poses every ship on its own sea: the decoded state, or the last one
        // sailed on; a ship seen for the first time starts with its spring at rest.
        let start = Instant::now();
        client_sea.update(t);
        let mut next = decoded.iter().peekable();
        for (i, e) in sim.ships().iter().enumerate() {
            let update = next.next_if(|c| c.0 == e.id).map(|c| (c.1.state(), c.1.input()));
            match (&mut replicas[i], update) {
                (Some((r, _)), u) => r.advance(time_us, u, model.wind, &client_sea),
                (slot @ None, Some((state, orders))) => {
                    *slot = Some((Replica::new(e.ship.class.clone(), state, orders, time_us, &client_sea)?, k));
                }
                (None, None) => {}
            }
        }
        client_pose_s += start.elapsed().as_secs_f64();
        for (e, slot) in sim.ships().iter().zip(&replicas) {
            let Some((r, since)) = slot else { continue };
            if ((k - since) as f64) < a.converged_s * a.tick_hz {
                continue;
            }
            let (p, q) = (&e.ship.pose, r.pose());
            heave_err = heave_err.max((p.position[2] - q.position[2]).abs());
            angle_err = angle_err.max((p.pitch - q.pitch).abs().max((p.roll - q.roll).abs()));
            pose_h_err = pose_h_err.max((p.position[0] - q.position[0]).hypot(p.position[1] - q.position[1]));
            pose_checks += 1;
        }
        // Interest: every client's choice over the tick's index.
        let snapshot = sim.snapshot();
        let start = Instant::now();
        let frame = Frame::new(k, snapshot.tick, snapshot.server_time_us, &snapshot.ships, r);
        index_s += start.elapsed().as_secs_f64();
        let start = Instant::now();
        for (c, interest) in interests.iter_mut().enumerate() {
            let own = &snapshot.ships[(c * snapshot.ships.len()) / a.clients.max(1)];
            // Every ship at the whole state's bound: the choice's cost with no client's acks.
            let chosen = interest.choose(&frame, Some(own.id), [0.0; 2], r, bits, full_bits, |ships, out| {
                out.extend(ships.iter().map(|_| full_bits))
            });
            std::hint::black_box(chosen);
            if k > warmup {
                in_view_sum += interest.in_view;
                in_view_max = in_view_max.max(interest.in_view);
                choices += 1;
            }
        }
        if k > warmup {
            choose_s += start.elapsed().as_secs_f64();
        }
    }
    packets.sort_unstable();
    let one = sim.snapshot().ships[0];
    let old_bytes = codec::encode(&one)?.len();
    let per_update = bytes as f64 / updates.max(1) as f64;
    let staleness_max = interests.iter().map(|i| i.staleness_max_ticks).max().unwrap_or(0);
    let counted = (ticks - warmup) as f64;
    Ok(json!({
        "command": format!(
            "swell-report replication --scene {} --ships {} --clients {} --seconds {} --tick-hz {} --loss {} --ack-delay-ticks {} --max-datagram {} --converged-s {}",
            a.scene.display(), a.ships, a.clients, a.seconds, a.tick_hz, a.loss, a.ack_delay_ticks, a.max_datagram, a.converged_s
        ),
        "ships": a.ships,
        "tick_hz": a.tick_hz,
        "view_radius_m": r,
        "codec": {
            "bytes_per_ship_update_mean": per_update,
            "bits_per_ship_update_mean": per_update * 8.0,
            "packet_bytes_median": packets.get(packets.len() / 2),
            "packet_bytes_max": packets.last(),
            "snapshots_lost": lost,
            "decode_errors": decode_errors,
            "counts": tx.counts,
            "horizontal_quantisation_err_max_m": horizontal_err,
            "heading_quantisation_err_max_rad": heading_err,
            "today_bytes_per_ship": old_bytes,
        },
        "interest": {
            "clients": a.clients,
            "tick_budget_bytes": budget,
            "in_view_mean": in_view_sum as f64 / choices.max(1) as f64,
            "in_view_max": in_view_max,
            "index_build_us_per_tick": index_s / ticks as f64 * 1e6,
            "choose_us_per_client_per_tick": choose_s / (counted * a.clients.max(1) as f64) * 1e6,
            "staleness_max_ticks": staleness_max,
            "staleness_bound_ticks": interest::staleness_bound_ticks(in_view_max, bits, full_bits),
            "full_state_bits_max": full_bits,
        },
        "pose": {
            "converged_s": a.converged_s,
            "checks": pose_checks,
            "heave_err_max_m": heave_err,
            "pitch_roll_err_max_rad": angle_err,
            "horizontal_err_max_m": pose_h_err,
            "client_ms_per_tick": client_pose_s / ticks as f64 * 1e3,
        },
        "sim_ms_per_tick": sim_s / ticks as f64 * 1e3,
    }))
}

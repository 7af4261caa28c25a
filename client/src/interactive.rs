//! The interactive-wave layer of the renderer: eWave ([`GpuEwave`]) on a grid that follows the
//! player's ship (or the camera) by whole cells, fed by the ships' tracks and the server's
//! explosions, and sampled by `shaders/sea_render.wgsl` on top of the wind-wave sea.
//!
//! Determinism: the layer steps at a fixed [`InteractiveWaves::DT`] on world-time multiples
//! (step `k` covers `[k DT, (k + 1) DT]`), the hulls of step `k` are the tracks evaluated at
//! `k DT`, and explosions carry their own world time (a late one is injected with its age),
//! so clients that see the same tracks and events, and centre their grids on the same point,
//! compute the same field whatever their frame rate. A client that falls more than
//! [`InteractiveWaves::MAX_CATCH_UP`] steps behind (a stall) starts the layer again at rest.

use std::collections::HashSet;

use swell_shared::buoyancy::ShipClass;
use swell_shared::ewave::{DampingConfig, EwaveConfig, Explosion, HullSource};
use swell_shared::net::protocol::Event;
use swell_shared::WorldTime;

use crate::ewave_gpu::GpuEwave;
use crate::gpu::Gpu;

/// A ship as the interactive waves see it at one instant: where it is, how it moves, how big.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ShipTrack {
    /// Horizontal position of the hull's centre, m.
    pub position: [f64; 2],
    /// Horizontal velocity, m/s.
    pub velocity: [f64; 2],
    /// Heading of the hull's long axis, rad from +x.
    pub heading: f64,
    /// Hull length and beam, m.
    pub size: [f64; 2],
    /// Pressure head of the hull, m ([`ShipTrack::head_for`]).
    pub head_m: f64,
}

impl ShipTrack {
    /// Pressure head for a ship of `class`: half its equilibrium draft. (A Gaussian head
    /// holding the hull's displaced volume would be about 2.5 Cb drafts deep, far outside the
    /// linear waves eWave models; half a draft keeps the wake's slopes moderate and visible.)
    pub fn head_for(class: &ShipClass) -> f64 {
        0.5 * class.equilibrium_draft()
    }

    /// The hull source of this track over a step of `dt` whose head goes linearly from
    /// `ramp[0]` to `ramp[1]` of its full value.
    fn hull(&self, ramp: [f64; 2], dt: f64) -> HullSource {
        HullSource {
            position: self.position,
            velocity: self.velocity,
            heading: self.heading,
            length: self.size[0],
            beam: self.size[1],
            strength: self.head_m * ramp[0],
            strength_rate: self.head_m * (ramp[1] - ramp[0]) / dt,
        }
    }
}

/// The interactive waves around one point of the world (see the module docs).
pub struct InteractiveWaves {
    ewave: GpuEwave,
    /// World step (of `DT`) at solver time 0.
    epoch_step: i64,
    /// World step the next `step` starts at, or none before the first `advance`.
    next: Option<i64>,
    seen: HashSet<u64>,
    /// Explosions received, world time (kept a minute for a restart).
    recent: Vec<Explosion>,
    enabled: bool,
    /// Steps run (a counter for plans and tests).
    steps: u64,
}

impl std::fmt::Debug for InteractiveWaves {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("InteractiveWaves").field("ewave", &self.ewave).field("next", &self.next).finish()
    }
}

impl InteractiveWaves {
    /// Step, s: world-time multiples of this are the layer's step boundaries.
    pub const DT: f64 = 0.1;
    /// Cells per side.
    pub const N: usize = 128;
    /// Cell size, m (a 128 m footprint).
    pub const DX: f64 = 1.0;
    /// Most steps one `advance` runs (or a jump back in time) before the layer restarts instead.
    pub const MAX_CATCH_UP: i64 = 600;
    /// Time over which hull heads ramp up after the layer (re)starts, s.
    pub const RAMP_S: f64 = 2.0;
    /// Width of the absorbing border and of the renderer's fade, cells.
    pub const BORDER_CELLS: usize = 12;

    /// A layer at rest on `gpu`'s device.
    pub fn new(gpu: &Gpu) -> anyhow::Result<Self> {
        let mut config = EwaveConfig::new(Self::N, Self::DX);
        config.damping = DampingConfig { width_cells: Self::BORDER_CELLS, sigma_max: 2.0 };
        let ewave = GpuEwave::new(gpu, config, [-(Self::N as i64) / 2; 2])?;
        Ok(InteractiveWaves {
            ewave,
            epoch_step: 0,
            next: None,
            seen: HashSet::new(),
            recent: Vec::new(),
            enabled: false,
            steps: 0,
        })
    }

    /// The solver.
    pub fn ewave(&self) -> &GpuEwave {
        &self.ewave
    }

    /// Steps run since the layer was made.
    pub fn steps(&self) -> u64 {
        self.steps
    }

    /// Whether `advance` has run (the renderer draws nothing of the layer before).
    pub fn enabled(&self) -> bool {
        self.enabled
    }

    /// World position of cell (0, 0), m.
    pub fn origin_m(&self) -> [f64; 2] {
        let o = self.ewave.origin();
        [o[0] as f64 * Self::DX, o[1] as f64 * Self::DX]
    }

    /// Adds the explosion of a server event (other events are ignored; an id seen before is
    /// ignored, so a resent event is not injected twice). Invalid values are an error that
    /// names them. The window calls this for each `Event::Explosion` the server sends.
    pub fn add_event(&mut self, event: &Event) -> anyhow::Result<()> {
        if let Event::Explosion { id, time_us, position, radius_m, energy_j } = *event {
            let e = Explosion {
                position,
                time: time_us as f64 * 1e-6,
                radius: f64::from(radius_m),
                energy: f64::from(energy_j),
            };
            self.add_explosion(id, e)?;
        }
        Ok(())
    }

    /// Adds explosion `id` (`e.time` is world time, s); a repeated id is ignored.
    pub fn add_explosion(&mut self, id: u64, e: Explosion) -> anyhow::Result<()> {
        anyhow::ensure!(e.is_valid(), "explosion {id}: non-finite value, radius <= 0 or energy < 0: {e:?}");
        if !self.seen.insert(id) {
            return Ok(());
        }
        self.recent.push(e);
        if self.next.is_none() {
            return Ok(()); // injected by the first `advance`
        }
        self.ewave.add_explosion(Explosion { time: e.time - self.epoch(), ..e })
    }

    /// Steps the layer to the last step boundary at or before `t`: for each step `k`, the grid
    /// recentres (by whole cells, when `centre(k DT)` has left the middle half of the grid) and
    /// the hulls are `tracks(k DT)` (world time, s). Tracks that are not finite are skipped.
    /// A `t` a little before the last boundary (a clock correction) steps nothing. Heads ramp
    /// up over [`InteractiveWaves::RAMP_S`] after a (re)start; a ship that joins later starts
    /// at full head (its start-up ring is the one artefact of that).
    pub fn advance(
        &mut self,
        t: WorldTime,
        centre: impl Fn(f64) -> [f64; 2],
        tracks: impl Fn(f64) -> Vec<ShipTrack>,
    ) -> anyhow::Result<()> {
        let target = t.as_micros().div_euclid((Self::DT * 1e6) as i64);
        let next = match self.next {
            Some(k) if (target - k).abs() <= Self::MAX_CATCH_UP => k,
            _ => self.restart(target, centre(target as f64 * Self::DT))?,
        };
        self.enabled = true;
        for k in next..target {
            let time = k as f64 * Self::DT;
            self.recentre(centre(time));
            // Heads ramp up over RAMP_S after a (re)start: no start-up ring.
            let since = (k - self.epoch_step) as f64 * Self::DT;
            let ramp = [since / Self::RAMP_S, (since + Self::DT) / Self::RAMP_S].map(|r| r.clamp(0.0, 1.0));
            let hulls = self.ewave.hulls_mut();
            hulls.clear();
            hulls.extend(tracks(time).iter().map(|s| s.hull(ramp, Self::DT)).filter(HullSource::is_valid));
            self.ewave.step(Self::DT)?;
            self.steps += 1;
        }
        self.next = Some(target.max(next));
        Ok(())
    }

    /// Starts at rest at step `k` centred on `p`, re-adding the explosions of the last minute.
    fn restart(&mut self, k: i64, p: [f64; 2]) -> anyhow::Result<i64> {
        self.epoch_step = k;
        self.ewave.reset(0.0);
        self.recentre(p);
        let epoch = self.epoch();
        self.recent.retain(|e| e.time > epoch - 60.0);
        for e in self.recent.clone() {
            self.ewave.add_explosion(Explosion { time: e.time - epoch, ..e })?;
        }
        Ok(k)
    }

    /// World time of solver time 0, s.
    fn epoch(&self) -> f64 {
        self.epoch_step as f64 * Self::DT
    }

    /// Recentres on `p` when it is more than a quarter of the grid from its middle.
    fn recentre(&mut self, p: [f64; 2]) {
        if !(p[0].is_finite() && p[1].is_finite()) {
            return;
        }
        let n = Self::N as i64;
        let cell = [(p[0] / Self::DX).floor() as i64, (p[1] / Self::DX).floor() as i64];
        let o = self.ewave.origin();
        let off = [cell[0] - (o[0] + n / 2), cell[1] - (o[1] + n / 2)];
        if off[0].abs() > n / 4 || off[1].abs() > n / 4 {
            self.ewave.recentre(cell[0] - n / 2, cell[1] - n / 2);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn max_abs(a: &[f32]) -> f32 {
        a.iter().fold(0.0, |m, &v| m.max(v.abs()))
    }

    fn max_diff(a: &[f32], b: &[f32]) -> f32 {
        a.iter().zip(b).fold(0.0, |d, (&x, &y)| d.max((x - y).abs()))
    }

    /// Two clients with different frame rates (60 Hz and an irregular 2.7 Hz) that hear of an
    /// explosion at different moments before it goes off, one of them twice: the same steps on
    /// world-time multiples, the same recentring, so bitwise the same field. (Late injection
    /// is exact for the free waves, tested against the CPU by `client/tests/ewave_gpu.rs`;
    /// the damped border and recentring act on the field before the event is heard, so a
    /// late hearer differs there.) Needs an adapter (lavapipe in CI); with none it fails.
    #[test]
    fn clients_at_different_frame_rates_compute_the_same_field() {
        let gpu = Gpu::new().expect("a GPU adapter (install mesa-vulkan-drivers for lavapipe)");
        let (mut a, mut b) = (InteractiveWaves::new(&gpu).unwrap(), InteractiveWaves::new(&gpu).unwrap());
        let t0 = 1000.0;
        let ship = |time: f64| ShipTrack {
            position: [10.0 * (time - t0), 3.0],
            velocity: [10.0, 0.0],
            heading: 0.0,
            size: [20.0, 6.0],
            head_m: 0.5,
        };
        let centre = |time: f64| ship(time).position;
        let tracks = |time: f64| vec![ship(time)];
        let boom = Explosion { position: [20.0, -15.0], time: t0 + 1.23, radius: 5.0, energy: 1e6 };
        let at = |s: f64| WorldTime::from_secs_f64(s).unwrap();
        let mut s = t0;
        while s < t0 + 4.0 {
            a.advance(at(s), centre, tracks).unwrap();
            if s >= t0 + 0.5 && a.ewave.pending_explosions().is_empty() && !a.seen.contains(&7) {
                a.add_explosion(7, boom).unwrap(); // heard early: queued, injected in its step
            }
            s += 1.0 / 60.0;
        }
        let mut s = t0;
        while s < t0 + 4.0 {
            b.advance(at(s), centre, tracks).unwrap();
            if s >= t0 + 0.7 {
                b.add_explosion(7, boom).unwrap(); // heard later, and again every frame after:
            } // a resent event changes nothing
            s += 0.37;
        }
        a.advance(at(t0 + 4.0), centre, tracks).unwrap();
        b.advance(at(t0 + 4.0), centre, tracks).unwrap();
        assert_eq!(a.ewave.time(), b.ewave.time());
        assert_eq!(a.ewave.steps_run(), 40);
        assert_eq!(a.ewave.origin(), b.ewave.origin());
        assert_ne!(a.ewave.origin(), [-64, -64], "the grid followed the ship");
        let (fa, fb) = (a.ewave.read().unwrap(), b.ewave.read().unwrap());
        assert!(max_abs(&fa.h) > 0.05, "no waves to compare");
        assert!(fa == fb, "the two clients' fields differ: max |h_a - h_b| = {:e}", max_diff(&fa.h, &fb.h));
        // A NaN event is refused with its values named, and the layer is untouched.
        let bad = Explosion { energy: f64::NAN, ..boom };
        let e = b.add_explosion(8, bad).unwrap_err().to_string();
        assert!(e.contains("explosion 8") && e.contains("NaN"), "{e}");
    }
}

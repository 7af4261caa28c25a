//! The headless client's test knobs as a script of commands in time (from the Welcome on):
//! the helm and sail, a square-wave helm, a shot a second, one world edit after a second,
//! and hostile datagrams beside every ping.

use swell_shared::net::codec;
use swell_shared::net::protocol::{ClientMessage, ClockPing, Input};

use crate::session::Command;

/// What the script does.
#[derive(Debug, Clone, Default)]
pub struct Script {
    /// Helm to send, -1 to 1.
    pub helm: f32,
    /// Sail to send, 0 to 1.
    pub sail: f32,
    /// A square wave of this period (s) between `+helm` and `-helm`, starting at `+helm`
    /// for a quarter period, so the heading swings symmetrically about the start heading.
    pub helm_period_s: Option<f64>,
    /// Fire at this point once a second from the first second on.
    pub fire_at: Option<[f64; 2]>,
    /// Send this world (TOML) as an edit one second after the Welcome.
    pub edit_world: Option<String>,
    /// Hostile datagrams to send beside each ping (random bytes, truncated messages, NaN
    /// inputs), to prove the server shrugs them off.
    pub hostile: u32,
}

/// Where a running script is.
#[derive(Debug)]
pub struct Running {
    script: Script,
    /// Helm flips done (the square wave's edges).
    flips: u64,
    /// Shots fired.
    shots: u64,
    edited: bool,
}

/// When the script's first shot and its world edit go, after the Welcome, us.
const FIRST_REQUEST_US: i64 = 1_000_000;

impl Running {
    /// The script, not started.
    pub fn new(script: Script) -> Self {
        Running { script, flips: 0, shots: 0, edited: false }
    }

    /// The command to give before anything else: the helm and sail.
    pub fn start(&self) -> Command {
        Command::Steer { helm: self.script.helm, sail: self.script.sail }
    }

    /// Hostile datagrams per ping.
    pub fn hostile(&self) -> u32 {
        self.script.hostile
    }

    /// Time of the `k`-th (from 1) helm flip, us after the Welcome: the wave's phase
    /// `t / p + 1/4` crosses a half.
    fn flip_us(&self, k: u64) -> Option<i64> {
        self.script.helm_period_s.map(|p| ((k as f64 / 2.0 - 0.25) * p * 1e6).round() as i64)
    }

    /// When the next command is due, us after the Welcome.
    pub fn next_due_us(&self) -> Option<i64> {
        let fire = self.script.fire_at.map(|_| FIRST_REQUEST_US * (self.shots as i64 + 1));
        let edit = self.script.edit_world.as_ref().filter(|_| !self.edited).map(|_| FIRST_REQUEST_US);
        [self.flip_us(self.flips + 1), fire, edit].into_iter().flatten().min()
    }

    /// The commands due at `t_us` after the Welcome (the edit before a shot due with it).
    pub fn due(&mut self, t_us: i64) -> Vec<Command> {
        let mut out = Vec::new();
        if let Some(world_toml) = self.script.edit_world.clone().filter(|_| !self.edited && t_us >= FIRST_REQUEST_US) {
            self.edited = true;
            out.push(Command::EditWorld { world_toml });
        }
        while self.flip_us(self.flips + 1).is_some_and(|f| f <= t_us) {
            self.flips += 1;
            let helm = if self.flips % 2 == 1 { -self.script.helm } else { self.script.helm };
            out.push(Command::Steer { helm, sail: self.script.sail });
        }
        if let Some(target) = self.script.fire_at {
            if FIRST_REQUEST_US * (self.shots as i64 + 1) <= t_us {
                // One shot even if several seconds were missed: the server takes one a second.
                self.shots = (t_us / FIRST_REQUEST_US) as u64;
                out.push(Command::Fire { target });
            }
        }
        out
    }
}

/// A hostile datagram: an input with NaN or huge values, a truncated message, or noise.
pub fn hostile_datagram(seq: u32, i: u32) -> anyhow::Result<Vec<u8>> {
    let h = swell_shared::hash::mix64(((seq as u64) << 32) | i as u64);
    Ok(match h % 4 {
        0 => codec::encode(&ClientMessage::Input(Input {
            seq: seq + 1_000_000,
            helm: f32::NAN,
            sail: f32::INFINITY,
            ack: None,
        }))?,
        1 => codec::encode(&ClientMessage::Input(Input { seq: seq + 1_000_000, helm: 1e30, sail: -5.0, ack: None }))?,
        2 => {
            let mut b = codec::encode(&ClientMessage::Ping(ClockPing { client_send_us: i64::MAX, seq }))?;
            b.truncate(b.len() / 2);
            b
        }
        _ => (0..(h % 200) as usize).map(|k| swell_shared::hash::mix64(h ^ k as u64) as u8).collect(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn steer(c: &Command) -> Option<f32> {
        match c {
            Command::Steer { helm, .. } => Some(*helm),
            _ => None,
        }
    }

    #[test]
    fn the_helm_wave_flips_at_quarter_and_three_quarter_periods() {
        let mut s = Running::new(Script { helm: 0.5, sail: 1.0, helm_period_s: Some(4.0), ..Default::default() });
        assert_eq!(steer(&s.start()), Some(0.5));
        assert_eq!(s.next_due_us(), Some(1_000_000));
        assert!(s.due(999_999).is_empty());
        assert_eq!(s.due(1_000_000).iter().filter_map(steer).collect::<Vec<_>>(), [-0.5]);
        assert_eq!(s.next_due_us(), Some(3_000_000));
        // Late by two edges: both are taken, in order, ending on the right sign.
        assert_eq!(s.due(5_500_000).iter().filter_map(steer).collect::<Vec<_>>(), [0.5, -0.5]);
        assert_eq!(s.next_due_us(), Some(7_000_000));
    }

    #[test]
    fn the_edit_goes_once_then_a_shot_a_second() {
        let script = Script { fire_at: Some([1.0, 2.0]), edit_world: Some("w".into()), ..Default::default() };
        let mut s = Running::new(script);
        assert_eq!(s.next_due_us(), Some(1_000_000));
        let first = s.due(1_000_000);
        assert!(matches!(&first[..], [Command::EditWorld { .. }, Command::Fire { target: [1.0, 2.0] }]), "{first:?}");
        assert_eq!(s.next_due_us(), Some(2_000_000));
        assert!(s.due(1_999_999).is_empty());
        assert_eq!(s.due(4_200_000).len(), 1, "missed seconds give one shot");
        assert_eq!(s.next_due_us(), Some(5_000_000));
    }
}

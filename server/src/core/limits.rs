//! What the core allows a peer: connection caps and admission, token buckets on every kind
//! of request, an abuse score that ends a connection, and a gate that keeps a flood of bad
//! input from becoming a flood of log lines.

use std::collections::BTreeMap;

use swell_shared::WorldTime;

/// The caps a server enforces (`swell-server --max-clients`, `--max-clients-per-ip`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Limits {
    /// Connections at once, handshakes included.
    pub max_clients: usize,
    /// Connections at once from one IP address.
    pub max_clients_per_address: usize,
    /// Handshakes in progress at once; beyond, a new one is refused.
    pub max_handshakes: usize,
    /// Handshakes in progress beyond which an address must prove itself with a Retry.
    pub retry_above: usize,
    /// How long a client may leave its stream unread before it is closed, µs.
    pub stall_us: i64,
}

impl Default for Limits {
    fn default() -> Self {
        Limits {
            max_clients: 1024,
            max_clients_per_address: 16,
            max_handshakes: 64,
            retry_above: 8,
            stall_us: 5_000_000,
        }
    }
}

/// What the core says to a new connection attempt.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Admission {
    /// Go on with the handshake as this client.
    Accept(super::ClientId),
    /// Ask the address to prove itself (QUIC Retry) first.
    Retry,
    /// Refuse it, for this reason.
    Refuse(&'static str),
}

/// Requests per second a connection may make, and the burst it may save up (whole tokens,
/// so that the bucket counts in integers and never loses a token to rounding).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Rate {
    /// Sustained rate, tokens per second.
    pub per_s: u32,
    /// Burst, tokens.
    pub burst: u32,
}

/// Inputs: a client sends 10 a second.
pub const INPUT_RATE: Rate = Rate { per_s: 40, burst: 80 };
/// Clock pings: a client sends 10 a second.
pub const PING_RATE: Rate = Rate { per_s: 40, burst: 80 };
/// Shots (the game allows one a second per ship; the rest are refused by the rules).
pub const SHOT_RATE: Rate = Rate { per_s: 4, burst: 8 };
/// World edits.
pub const EDIT_RATE: Rate = Rate { per_s: 2, burst: 6 };
/// Dropped or malformed messages a connection may send before it is closed: the score
/// rises by one per offence and falls by [`ABUSE_FORGIVEN_PER_S`].
pub const ABUSE_LIMIT: f64 = 400.0;
/// How fast the abuse score falls, per second.
pub const ABUSE_FORGIVEN_PER_S: f64 = 40.0;

/// A token bucket, counted in millionths of a token: a microsecond at `per_s` tokens a
/// second adds exactly `per_s` of them.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Bucket {
    rate: Rate,
    level: i64,
    last: WorldTime,
}

const TOKEN: i64 = 1_000_000;

impl Bucket {
    /// A full bucket.
    pub fn new(rate: Rate, now: WorldTime) -> Bucket {
        Bucket { rate, level: rate.burst as i64 * TOKEN, last: now }
    }

    fn refill(&mut self, now: WorldTime) {
        let dt = (now.as_micros().saturating_sub(self.last.as_micros())).clamp(0, 3_600_000_000);
        self.level = (self.level + dt * self.rate.per_s as i64).min(self.rate.burst as i64 * TOKEN);
        self.last = self.last.max(now);
    }

    /// Takes one token if there is one.
    pub fn take(&mut self, now: WorldTime) -> bool {
        self.refill(now);
        if self.level >= TOKEN {
            self.level -= TOKEN;
            true
        } else {
            false
        }
    }
}

/// A score that rises with every offence and falls with time.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Abuse {
    score: f64,
    last: WorldTime,
}

impl Abuse {
    pub fn new(now: WorldTime) -> Abuse {
        Abuse { score: 0.0, last: now }
    }

    /// One offence; true once the connection has offended past [`ABUSE_LIMIT`].
    pub fn offend(&mut self, now: WorldTime) -> bool {
        let dt = (now.as_micros() - self.last.as_micros()).max(0) as f64 * 1e-6;
        self.score = (self.score - dt * ABUSE_FORGIVEN_PER_S).max(0.0) + 1.0;
        self.last = self.last.max(now);
        self.score > ABUSE_LIMIT
    }
}

/// Lines a kind of log message may print per window.
pub const LOG_LINES_PER_WINDOW: u32 = 10;
/// The log window, µs.
pub const LOG_WINDOW_US: i64 = 10_000_000;

/// Lets through at most [`LOG_LINES_PER_WINDOW`] lines of each kind per window, and says how
/// many were held back.
#[derive(Debug, Default)]
pub struct LogGate {
    kinds: BTreeMap<&'static str, (WorldTime, u32, u64)>,
}

impl LogGate {
    /// Whether a line of `kind` may print now, and how many of its kind were held back since
    /// the last that did.
    pub fn allow(&mut self, kind: &'static str, now: WorldTime) -> Option<u64> {
        let (start, printed, held) = self.kinds.entry(kind).or_insert((now, 0, 0));
        if now.as_micros() - start.as_micros() >= LOG_WINDOW_US {
            (*start, *printed) = (now, 0);
        }
        if *printed < LOG_LINES_PER_WINDOW {
            *printed += 1;
            Some(std::mem::take(held))
        } else {
            *held += 1;
            None
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn t(ms: i64) -> WorldTime {
        WorldTime::from_micros(ms * 1000)
    }

    #[test]
    fn a_bucket_allows_its_burst_then_its_rate() {
        let mut b = Bucket::new(Rate { per_s: 10, burst: 5 }, t(0));
        assert_eq!((0..20).filter(|_| b.take(t(0))).count(), 5, "the burst");
        assert!(!b.take(t(50)), "half a token");
        assert!(b.take(t(100)));
        let taken = (1..=1000).filter(|k| b.take(t(100 + k))).count(); // one a millisecond for 1 s
        assert!((9..=11).contains(&taken), "{taken} in 1 s at 10/s");
    }

    #[test]
    fn abuse_past_the_limit_ends_a_connection_and_time_forgives() {
        let mut a = Abuse::new(t(0));
        let n = (0..10_000).take_while(|_| !a.offend(t(0))).count();
        assert_eq!(n, ABUSE_LIMIT as usize, "offences before the close");
        let mut slow = Abuse::new(t(0));
        // One offence every 100 ms (10 a second) is forgiven faster than it adds up.
        assert!((0..10_000).all(|k| !slow.offend(t(100 * k))));
        // Exactly what quiet forgives: 390 offences, 2 s of quiet (80 forgiven), then 85 more
        // is a score of 395, under the limit; 6 more pass it. (Each of the mutants cargo-mutants
        // found alive, forgiveness as `dt / rate`, `dt + rate` or `+ dt * rate`, fails here.)
        let mut a = Abuse::new(t(0));
        assert!((0..390).all(|_| !a.offend(t(0))));
        assert!((0..85).all(|_| !a.offend(t(2_000))), "2 s of quiet forgive 80");
        assert_eq!((0..10).take_while(|_| !a.offend(t(2_000))).count(), 5, "the sixth more passes 400");
    }

    #[test]
    fn the_log_gate_holds_back_a_flood_and_counts_it() {
        let mut g = LogGate::default();
        let shown = (0..1000).filter(|_| g.allow("x", t(0)).is_some()).count();
        assert_eq!(shown, LOG_LINES_PER_WINDOW as usize);
        assert_eq!(g.allow("y", t(0)), Some(0), "kinds are gated apart");
        assert_eq!(g.allow("x", t(10_000)), Some(990), "the next window says how many were held back");
        // Late in a world's time the window is still 10 s from its start.
        let mut g = LogGate::default();
        let late = 1_000_000_000; // 1e6 s
        assert_eq!((0..11).filter(|k| g.allow("x", t(late + k * 900)).is_some()).count(), 10);
        assert_eq!(g.allow("x", t(late + 9_999)), None, "the eleventh within 10 s is held back");
        assert_eq!(g.allow("x", t(late + 10_000)), Some(2), "then the window opens again");
    }
}

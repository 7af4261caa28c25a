//! [`ClockSync`] against a simulated link in virtual time (in the manner of
//! quinn-proto's test `Pair`): the server clock is the true time, the client
//! clock is `true * (1 + drift) + offset`; each direction has latency +
//! uniform jitter + loss from a seeded SplitMix64; the client pings at a
//! fixed interval and the server answers after a fixed processing time.

use super::clock::{ClockSync, MAX_SLEW_PPM};
use super::protocol::{ClockPing, ClockPong};
use super::test_util::{SplitMix64, TEST_SEED};

/// One direction of the link.
#[derive(Debug, Clone, Copy)]
struct Path {
    latency_us: i64,
    jitter_us: i64,
    loss: f64,
}

const PATH: Path = Path { latency_us: 100_000, jitter_us: 20_000, loss: 0.05 };
const STEP_US: i64 = 1_000;

#[derive(Debug)]
struct SimLink {
    now_us: i64,
    client_offset_us: i64,
    drift_ppm: f64,
    up: Path,
    down: Path,
    /// Probability that a pong is held back 1-3 s (reordering).
    reorder: f64,
    /// Probability that a pong is delivered twice.
    duplicate: f64,
    ping_interval_us: i64,
    next_ping_us: i64,
    seq: u32,
    in_flight: Vec<(i64, ClockPong)>,
    rng: SplitMix64,
    sync: ClockSync,
}

impl SimLink {
    fn new(client_offset_us: i64, drift_ppm: f64, seed: u64) -> Self {
        Self {
            now_us: 1_000_000_000,
            client_offset_us,
            drift_ppm,
            up: PATH,
            down: PATH,
            reorder: 0.0,
            duplicate: 0.0,
            ping_interval_us: 500_000,
            next_ping_us: 0,
            seq: 0,
            in_flight: Vec::new(),
            rng: SplitMix64::new(seed),
            sync: ClockSync::new(),
        }
    }

    /// Client clock reading at true time `t`.
    fn local(&self, t: i64) -> i64 {
        t + self.client_offset_us + (t as f64 * self.drift_ppm * 1e-6).round() as i64
    }

    /// Transit time over `path`, or `None` if lost.
    fn transit(&mut self, path: Path) -> Option<i64> {
        if self.rng.unit() < path.loss {
            return None;
        }
        Some(path.latency_us + (self.rng.unit() * path.jitter_us as f64) as i64)
    }

    fn send_ping(&mut self) {
        let ping = ClockPing { client_send_us: self.local(self.now_us), seq: self.seq };
        self.seq += 1;
        let Some(up) = self.transit(self.up) else {
            return;
        };
        let recv = self.now_us + up;
        let pong = ClockPong::reply(&ping, recv, recv + 200);
        let Some(down) = self.transit(self.down) else {
            return;
        };
        let mut arrive = recv + 200 + down;
        if self.rng.unit() < self.reorder {
            arrive += 1_000_000 + self.rng.below(2_000_000) as i64;
        }
        self.in_flight.push((arrive, pong));
        if self.rng.unit() < self.duplicate {
            self.in_flight.push((arrive + self.rng.below(50_000) as i64, pong));
        }
    }

    fn deliver(&mut self) {
        let now = self.now_us;
        let (due, rest): (Vec<_>, Vec<_>) = self.in_flight.drain(..).partition(|(t, _)| *t <= now);
        self.in_flight = rest;
        for (t, pong) in due {
            // Rejections (duplicates, forged samples) are expected; ignore.
            let _ = self.sync.on_pong(&pong, self.local(t));
        }
    }

    /// Advances one step: ping if due, deliver arrived pongs.
    fn step(&mut self) {
        self.now_us += STEP_US;
        if self.now_us >= self.next_ping_us {
            self.send_ping();
            self.next_ping_us = self.now_us + self.ping_interval_us;
        }
        self.deliver();
    }

    fn run(&mut self, duration_us: i64) {
        for _ in 0..duration_us / STEP_US {
            self.step();
        }
    }

    /// Served server time minus true server time (us), now.
    fn error_us(&mut self) -> f64 {
        let local = self.local(self.now_us);
        (self.sync.server_time(local).expect("has samples") - self.now_us) as f64
    }

    /// Runs `duration_us`, calling `check` every 100 ms.
    fn run_checked(&mut self, duration_us: i64, mut check: impl FnMut(&mut Self)) {
        for _ in 0..duration_us / 100_000 {
            self.run(100_000);
            check(self);
        }
    }
}

#[test]
fn large_offsets_recovered_within_2ms() {
    for (i, offset) in [3_700_000, -5_000_000, 86_400_000_000].into_iter().enumerate() {
        let mut link = SimLink::new(offset, 0.0, TEST_SEED + i as u64);
        link.run(30_000_000);
        assert!(link.sync.locked());
        let mut worst: f64 = 0.0;
        link.run_checked(120_000_000, |l| worst = worst.max(l.error_us().abs()));
        eprintln!("offset {offset}: worst error {worst:.0} us");
        assert!(worst < 2_000.0, "offset {offset}: worst error {worst} us");
    }
}

#[test]
fn drift_estimated_and_tracked_over_10_minutes() {
    for (i, drift) in [50.0, -50.0].into_iter().enumerate() {
        let mut link = SimLink::new(1_200_000, drift, TEST_SEED + 10 + i as u64);
        link.run(30_000_000);
        let mut worst: f64 = 0.0;
        link.run_checked(570_000_000, |l| worst = worst.max(l.error_us().abs()));
        // d(offset)/d(local) = -drift / (1 + drift).
        let truth = -drift / (1.0 + drift * 1e-6);
        let est = link.sync.drift_ppm();
        eprintln!("drift {drift}: estimate {est:.2} ppm, worst error {worst:.0} us");
        assert!((est - truth).abs() < 10.0, "drift {drift}: estimate {est}");
        assert!(worst < 2_000.0, "drift {drift}: worst error {worst} us");
    }
}

/// Served time over 1 ms steps: never decreasing, rate within the slew.
fn assert_monotonic_slewing(link: &mut SimLink, duration_us: i64) {
    let (mut last_local, mut last_served) = (link.local(link.now_us), link.error_us() as i64 + link.now_us);
    for _ in 0..duration_us / STEP_US {
        link.step();
        let local = link.local(link.now_us);
        let served = link.sync.server_time(local).unwrap();
        let (dl, ds) = ((local - last_local) as f64, (served - last_served) as f64);
        assert!(ds >= 0.0, "served time went back by {ds} us");
        let slack = dl * MAX_SLEW_PPM * 1e-6 + 1.0;
        assert!((ds - dl).abs() <= slack, "rate: local {dl} us, served {ds} us");
        (last_local, last_served) = (local, served);
    }
}

#[test]
fn served_time_monotonic_through_slewing() {
    let mut link = SimLink::new(-2_000_000, 0.0, TEST_SEED + 20);
    link.down.latency_us = 20_000; // estimate biased +40 ms by asymmetry
    link.run(40_000_000);
    assert!((link.error_us() - 40_000.0).abs() < 3_000.0);
    link.down.latency_us = 100_000; // route change: estimate drops 40 ms
    assert_monotonic_slewing(&mut link, 30_000_000);
    let mid = link.error_us();
    assert!(mid > 20_000.0, "slewed too fast: {mid}"); // 30 s * 500 us/s = 15 ms
    link.run(100_000_000);
    assert!(link.error_us().abs() < 2_000.0, "converged: {}", link.error_us());
    link.down.latency_us = 20_000; // and forward again
    assert_monotonic_slewing(&mut link, 120_000_000);
    assert!((link.error_us() - 40_000.0).abs() < 3_000.0);
}

#[test]
fn true_error_within_reported_uncertainty() {
    let fast = Path { latency_us: 5_000, jitter_us: 2_000, loss: 0.05 };
    let scenarios: [(Path, Path, f64); 4] = [
        (PATH, PATH, 0.0),
        (Path { latency_us: 150_000, ..PATH }, Path { latency_us: 50_000, ..PATH }, 0.0),
        (fast, fast, 50.0),
        (fast, Path { latency_us: 1_000, ..fast }, -30.0),
    ];
    for (i, (up, down, drift)) in scenarios.into_iter().enumerate() {
        let mut link = SimLink::new(700_000, drift, TEST_SEED + 30 + i as u64);
        (link.up, link.down) = (up, down);
        link.run(10_000_000);
        let (mut inside, mut total) = (0, 0);
        link.run_checked(300_000_000, |l| {
            let err = l.error_us().abs();
            let bound = l.sync.uncertainty_us().unwrap();
            inside += usize::from(err <= bound);
            total += 1;
        });
        let frac = inside as f64 / total as f64;
        let u = link.sync.uncertainty_us().unwrap();
        eprintln!("scenario {i}: {frac} inside, final uncertainty {u:.0} us");
        assert!(frac >= 0.95, "scenario {i}: {frac} inside");
        if up.latency_us < 10_000 {
            let u = link.sync.uncertainty_us().unwrap();
            assert!(u < 10_000.0, "scenario {i}: uncertainty {u} us is uninformative");
        }
    }
}

#[test]
fn reordered_duplicated_and_forged_pongs_tolerated() {
    let mut link = SimLink::new(3_000_000, 20.0, TEST_SEED + 40);
    (link.reorder, link.duplicate) = (0.1, 0.2);
    link.run(30_000_000);
    let mut worst: f64 = 0.0;
    let mut rng = SplitMix64::new(TEST_SEED + 41);
    link.run_checked(120_000_000, |l| {
        worst = worst.max(l.error_us().abs());
        if rng.unit() < 0.2 {
            forge(l, &mut rng);
        }
    });
    eprintln!("pathological: worst error {worst:.0} us");
    assert!(worst < 2_000.0, "worst error {worst} us");
}

/// Feeds one forged or garbage pong straight into the estimator.
fn forge(link: &mut SimLink, rng: &mut SplitMix64) {
    let (t, now) = (link.local(link.now_us), link.now_us);
    let pong = |t0, t1, t2| ClockPong { seq: 0, client_send_us: t0, server_recv_us: t1, server_send_us: t2 };
    let mut r = || rng.next_u64() as i64;
    let forged = [
        pong(t, 0, -5),                          // server time reversed
        pong(t + 9_000_000, now, now),           // negative delay
        pong(t - 9_000_000, i64::MAX, i64::MAX), // absurd offset
        pong(t - 3_000_000, now, now),           // plausible, 3 s delay
        pong(r(), r(), r()),                     // garbage
    ];
    let pick = forged[(rng.next_u64() % 5) as usize];
    let _ = link.sync.on_pong(&pick, t);
}

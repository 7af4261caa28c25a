//! Study 7, clock sync: the served server time's error against link jitter and loss, on a
//! simulated link in virtual time.
//!
//! The link is the report's own small simulation (shared's `net::clock_sim` is test-only):
//! the server clock is true time, the client's is true time plus an offset (3.7 s); each
//! direction has a fixed latency (50 ms), uniform jitter in `[0, J)` and independent loss;
//! the client pings at 10 Hz as the real client does, and feeds each pong to the real
//! [`ClockSync`]. Time advances in 1 ms steps. The oracle is exact: the simulation knows
//! true time, so the error of `server_time(local)` is known at every instant.

use swell_shared::net::clock::ClockSync;
use swell_shared::net::protocol::{ClockPing, ClockPong};

use crate::study::{num, rms_max, Draws, Plot, Series, Size, Study, Table};

const OFFSET_US: i64 = 3_700_000;
const LATENCY_US: i64 = 50_000;
const PING_US: i64 = 100_000;
const STEP_US: i64 = 1_000;

/// The served time's error over the second half of a `seconds` run: RMS and max (us), the
/// last reported uncertainty (us), and the fraction of pongs that arrived.
pub fn simulate(jitter_us: i64, loss: f64, seconds: f64, seed: u64) -> (f64, f64, f64, f64) {
    let mut rng = Draws::new(seed);
    let mut sync = ClockSync::new();
    let mut in_flight: Vec<(i64, ClockPong)> = Vec::new();
    let (mut now, mut next_ping, mut seq) = (1_000_000_000i64, 0i64, 0u32);
    let end = now + (seconds * 1e6) as i64;
    let half = now + (seconds * 0.5e6) as i64;
    let (mut sent, mut arrived) = (0usize, 0usize);
    let mut errors = Vec::new();
    let transit =
        |rng: &mut Draws| (rng.next_unit() >= loss).then(|| LATENCY_US + (rng.next_unit() * jitter_us as f64) as i64);
    while now < end {
        now += STEP_US;
        if now >= next_ping {
            next_ping = now + PING_US;
            let ping = ClockPing { client_send_us: now + OFFSET_US, seq };
            seq += 1;
            sent += 1;
            if let Some(up) = transit(&mut rng) {
                let recv = now + up;
                let pong = ClockPong::reply(&ping, recv, recv + 200);
                if let Some(down) = transit(&mut rng) {
                    in_flight.push((recv + 200 + down, pong));
                }
            }
        }
        let mut i = 0;
        while i < in_flight.len() {
            if in_flight[i].0 <= now {
                let (at, pong) = in_flight.swap_remove(i);
                arrived += 1;
                // Stamped at its arrival instant, as a socket's receive time would be.
                let _ = sync.on_pong(&pong, at + OFFSET_US); // duplicates and bad samples are refused
            } else {
                i += 1;
            }
        }
        if now >= half && now % 100_000 == 0 {
            if let Some(served) = sync.server_time(now + OFFSET_US) {
                errors.push((served - now) as f64);
            }
        }
    }
    let (rms, max) = rms_max(errors);
    let unc = sync.uncertainty_us().unwrap_or(f64::NAN);
    (rms, max, unc, arrived as f64 / sent.max(1) as f64)
}

/// Runs the study.
pub fn run(size: Size) -> anyhow::Result<Study> {
    let seconds = size.pick(10.0, 30.0, 60.0);
    let jitters_ms: Vec<f64> = size.pick(
        vec![0.0, 20.0],
        vec![0.0, 5.0, 20.0, 50.0, 100.0],
        vec![0.0, 1.0, 5.0, 10.0, 20.0, 50.0, 100.0, 200.0],
    );
    let losses: Vec<f64> = size.pick(vec![0.0, 0.2], vec![0.0, 0.05, 0.2, 0.5], vec![0.0, 0.05, 0.2, 0.5, 0.8]);
    let seeds: u64 = size.pick(1, 2, 4);
    let mut study = Study::new(
        "study7_clock",
        "Clock sync: offset error against link jitter and loss",
        "the simulation's true time: error = served server time - true server time, every 100 ms over the second half",
    );
    let mut table = Table::new(
        &format!(
            "Served-time error, {seconds} s runs, 10 Hz pings, {} ms latency each way, {} seed(s) pooled",
            LATENCY_US / 1000,
            seeds
        ),
        &["jitter ms", "loss each way", "pongs arrived", "RMS error ms", "max error ms", "reported uncertainty ms"],
    );
    let mut series = Vec::new();
    for &loss in &losses {
        let mut line = Series { name: format!("loss {:.0}% each way (max error)", loss * 100.0), points: vec![] };
        for &j in &jitters_ms {
            let runs: Vec<_> = (0..seeds).map(|s| simulate((j * 1e3) as i64, loss, seconds, 0xc10c_0007 + s)).collect();
            let k = runs.len() as f64;
            let rms = (runs.iter().map(|r| r.0 * r.0).sum::<f64>() / k).sqrt();
            let max = runs.iter().map(|r| r.1).fold(0.0f64, f64::max);
            let unc = runs.iter().map(|r| r.2).fold(0.0f64, f64::max);
            let arrived = runs.iter().map(|r| r.3).sum::<f64>() / k;
            table.push(vec![num(j), num(loss), num(arrived), num(rms / 1e3), num(max / 1e3), num(unc / 1e3)]);
            // Zero jitter is drawn at 0.1 ms on the log axis.
            line.points.push((j.max(0.1), (max / 1e3).max(1e-4)));
        }
        series.push(line);
    }
    study.notes.push(
        "The estimator takes the offset from the best bounds of its recent samples, so jitter costs only as much as \
         the least-delayed samples in the window still carry; loss only thins the samples. The uncertainty is the \
         estimator's own bound at the end of the run (half the smallest round-trip delay in the window plus the spread of its best samples). Zero \
         jitter is drawn at 0.1 ms and zero error at 1e-4 ms on the log axes."
            .into(),
    );
    study.tables.push(table);
    study.plots.push(Plot {
        title: "Clock sync: worst served-time error against jitter".into(),
        x_label: "one-way jitter (uniform width), ms".into(),
        y_label: "max |served - true|, ms".into(),
        log_x: true,
        log_y: true,
        series,
    });
    Ok(study)
}

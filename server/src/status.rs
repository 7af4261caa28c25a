//! The server's status report: one JSON object (or one log line) a second, from the core's
//! state and the driver's own measurements of the tick.

use crate::core::Server;

/// The tick's duration over one reporting window, as the driver measured it.
#[derive(Debug, Default)]
pub struct TickStats {
    count: u32,
    sum_ms: f64,
    /// The ticking thread's CPU time over the same ticks (rayon's pool not counted): what
    /// the tick computed, apart from the time it waited for a core.
    cpu_sum_ms: f64,
    max_ms: f64,
    /// Every tick's wall time in the window, ms, in order (ten a second at 10 Hz): a
    /// report over many windows takes its percentiles from these, not from the maxima.
    ms: Vec<f64>,
    /// The same ticks' CPU time on the ticking thread, ms.
    cpu_ms: Vec<f64>,
    late_max_us: i64,
    /// Ticks run and skipped, and the latest lateness, at the start of the window.
    core_at_start: crate::core::TickTiming,
}

impl TickStats {
    /// Starts a window.
    pub fn new(core: &Server) -> TickStats {
        TickStats { core_at_start: core.timing(), ..TickStats::default() }
    }

    /// One tick took `ms` of wall time and `cpu_ms` of its thread's CPU time, and started
    /// `late_us` after its world time.
    pub fn add(&mut self, ms: f64, cpu_ms: f64, late_us: i64) {
        self.late_max_us = self.late_max_us.max(late_us);
        self.count += 1;
        self.sum_ms += ms;
        self.cpu_sum_ms += cpu_ms;
        self.max_ms = self.max_ms.max(ms);
        // A window of a stalled second could hold many: the list keeps the first 1,000.
        if self.ms.len() < MAX_LISTED_TICKS {
            self.ms.push(ms);
            self.cpu_ms.push(cpu_ms);
        }
    }
}

/// The most ticks a window lists (a second holds ten at 10 Hz).
const MAX_LISTED_TICKS: usize = 1_000;

/// Durations rounded to the microsecond, for a status line.
fn listed(ms: &[f64]) -> Vec<f64> {
    ms.iter().map(|&ms| (ms * 1e3).round() / 1e3).collect()
}

/// The store's latest and longest commit, ms.
pub type CommitMs = (f64, f64);

/// Prints the status of the window that ends now.
pub fn report(core: &Server, w: &TickStats, commit_ms: Option<CommitMs>, json: bool) {
    let sim = core.sim();
    let mean = if w.count > 0 { w.sum_ms / w.count as f64 } else { 0.0 };
    let cpu_mean = if w.count > 0 { w.cpu_sum_ms / w.count as f64 } else { 0.0 };
    let timing = core.timing();
    let skipped = timing.skipped - w.core_at_start.skipped;
    let late_ms = w.late_max_us as f64 / 1e3;
    if json {
        let ships: Vec<_> = sim
            .ships()
            .iter()
            .map(|s| {
                let p = &s.ship.pose;
                serde_json::json!({
                    "id": s.id, "position_m": p.position, "heading_rad": p.heading, "pitch_rad": p.pitch,
                    "roll_rad": p.roll, "speed_mps": s.ship.sail.speed, "sea_height_m": s.sea_height_m,
                })
            })
            .collect();
        println!(
            "{}",
            serde_json::json!({
                "tick": sim.tick_number(), "world_time_us": sim.time().as_micros(), "tick_mean_ms": mean,
                "tick_cpu_mean_ms": cpu_mean, "tick_max_ms": w.max_ms,
                "tick_ms": listed(&w.ms), "tick_cpu_ms": listed(&w.cpu_ms), "tick_late_ms": late_ms, "ticks_skipped": skipped,
                "clients": core.client_count(), "counters": sim.counters(), "requests": core.request_counts(),
                "ships": ships,
                "grid": core.cell_id().map(|c| serde_json::json!({
                    "cell": c.to_string(), "transfers_in_flight": core.transfers_in_flight(),
                    "store_commit_ms": commit_ms.map(|c| c.0), "store_commit_max_ms": commit_ms.map(|c| c.1),
                })),
            })
        );
    } else {
        tracing::info!(
            tick = sim.tick_number(),
            t_s = sim.time().as_secs_f64(),
            ticks = w.count,
            mean_ms = format!("{mean:.2}"),
            cpu_mean_ms = format!("{cpu_mean:.2}"),
            max_ms = format!("{:.2}", w.max_ms),
            late_ms = format!("{late_ms:.2}"),
            skipped,
            clients = core.client_count(),
            ships = sim.ships().len(),
            "tick"
        );
    }
}

/// The calling thread's CPU time, ms.
pub fn thread_cpu_ms() -> f64 {
    let t = rustix::time::clock_gettime(rustix::time::ClockId::ThreadCPUTime);
    t.tv_sec as f64 * 1e3 + t.tv_nsec as f64 * 1e-6
}

//! A bounded load test: a real `swell-server` on `scenes/fleet.toml` (400 ships) and one
//! `swell-client swarm` process of [`CLIENTS`] full protocol clients for [`SECONDS`] s on
//! loopback. The tick must keep its rate while they are connected and no connection may
//! starve. About 25 s of wall time on the 2-core CI machine (dev profile), most of it the
//! swarm's run.

mod util;

use std::time::Instant;

use swell_server::core::interest;

use swell_tests::scale;

/// Swarm clients.
const CLIENTS: usize = 50;
/// Seconds each client stays.
const SECONDS: f64 = 10.0;
/// Ticks the server may skip over the whole run (the swarm and the server share two cores
/// with the test harness; a skip is a tick whose start came a whole tick late).
const SKIPPED_MAX: f64 = 3.0;
/// Latest start of a tick after its world time, ms (a whole tick at 10 Hz).
const LATE_MAX_MS: f64 = 100.0;

#[test]
fn fifty_swarm_clients_on_the_fleet_keep_the_tick_and_none_starves() {
    let started = Instant::now();
    let dir = util::temp_dir("load");
    let max = (CLIENTS + 16).to_string();
    let server = util::server::start(&dir, "fleet", &["--max-clients", &max, "--max-clients-per-ip", &max]);
    let s = scale::swarm(&util::bin("swell-client"), &server, CLIENTS, SECONDS, 20.0).expect("the swarm");
    let lines = server.lines();
    // Seconds with every client on, the first one skipped (the last joins still settling).
    let t = scale::tick_figures(&lines, Some(CLIENTS as u64), 1);
    let ctx = format!("swarm {s}\ntick {t}");
    assert_eq!(s["clients_joined"], CLIENTS, "{ctx}");
    assert_eq!(s["clients_without_snapshots"], 0, "{ctx}");
    assert!(t["seconds"].as_u64().unwrap() >= 5, "too few seconds with every client on: {ctx}");
    assert!(t["ticks_skipped"].as_f64().unwrap() <= SKIPPED_MAX, "{ctx}");
    assert!(t["tick_late_max_ms"].as_f64().unwrap() <= LATE_MAX_MS, "{ctx}");
    // Every client got snapshots all along: none of its gaps between two snapshots is over
    // a second (ten ticks), and it saw its ships again within the server's staleness bound
    // (the round robin's with every ship whole: the fleet's 400 and the players' in view, ids
    // under 512 within 2,048 m, a 1,200-byte datagram: 12 ticks; the bound asserted is twice
    // that, for the ticks a loaded machine runs late). One run: 1.0 s at most, 0.4 s per
    // client's median, 1.3 bytes a ship update, 332 ships a snapshot.
    let full = swell_shared::net::packed::full_bits_max(511, 2_048.0);
    let bits = interest::ship_bits_budget(1_200);
    let bound = interest::staleness_bound_ticks(400 + CLIENTS, bits, full).expect("a bound") as f64;
    assert!(s["snapshot_gap_max_ms"]["max"].as_f64().unwrap() <= 1_000.0, "{ctx}");
    assert!(s["staleness_max_ms"].as_f64().unwrap() <= 2.0 * bound * 100.0, "bound {bound} ticks: {ctx}");
    assert!(s["ships_in_view_mean"].as_f64().unwrap() >= 100.0, "{ctx}");
    // The target: at most 4 bytes a ship update on average.
    assert!(s["bytes_per_ship_update"].as_f64().unwrap() <= 4.0, "{ctx}");
    assert_eq!(s["malformed"], 0, "{ctx}");
    eprintln!("load test: {:.1} s wall\n{ctx}", started.elapsed().as_secs_f64());
}

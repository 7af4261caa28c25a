//! Attacks on a real `swell-server` process by an independent QUIC client
//! (`swell-report attack`), each beside an honest headless client, with the pass
//! criteria: what the server's memory and tick did, and what the honest client saw. The
//! tests run one at a time (their figures are timings on a shared 2-core machine).

mod util;

use std::process::{Child, Command, Stdio};
use std::sync::Mutex;
use std::time::{Duration, Instant};

use serde_json::Value;
use util::server::{self, Server};

static ONE_AT_A_TIME: Mutex<()> = Mutex::new(());

fn serial() -> std::sync::MutexGuard<'static, ()> {
    ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner())
}

/// The attacker stands for hosts elsewhere on the network: it runs at the lowest CPU priority,
/// so that on a 2-core machine the figures are the server's, not the attacker's share of the
/// cores (the server's own work for the attack, its handshakes included, still counts).
fn attacker(server: &Server, kind: &str, extra: &[&str]) -> Child {
    Command::new("nice")
        .args(["-n", "19"])
        .arg(util::bin("swell-report"))
        .args(["attack", "--kind", kind, "--connect", &server.addr.to_string()])
        .arg("--cert")
        .arg(&server.cert)
        .args(extra)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("start the attacker")
}

fn honest(server: &Server, extra: &[&str]) -> Child {
    Command::new(util::bin("swell-client"))
        .args(["--headless", "--json", "--connect", &server.addr.to_string()])
        .arg("--cert")
        .arg(&server.cert)
        .args(extra)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("start the honest client")
}

/// The last JSON line a process printed.
fn result(child: Child) -> Value {
    let out = child.wait_with_output().expect("output");
    let text = String::from_utf8_lossy(&out.stdout).into_owned();
    assert!(out.status.success(), "failed: {}\n{text}", String::from_utf8_lossy(&out.stderr));
    let last =
        text.lines().last().unwrap_or_else(|| panic!("printed nothing: {}", String::from_utf8_lossy(&out.stderr)));
    serde_json::from_str(last).expect("JSON")
}

/// `swell-report ARGS --server <the workspace's> --scene <the open ocean>`: its last JSON line.
fn report_on_open_ocean(args: &[&str]) -> Value {
    result(
        Command::new(util::bin("swell-report"))
            .args(args)
            .arg("--server")
            .arg(util::bin("swell-server"))
            .arg("--scene")
            .arg(util::scene("open_ocean"))
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .expect("start swell-report"),
    )
}

fn f(v: &Value, k: &str) -> f64 {
    v[k].as_f64().unwrap_or_else(|| panic!("{k} missing in {v}"))
}

/// The share of its snapshots an honest client received.
fn delivered(summary: &Value) -> f64 {
    let s = &summary["summary"];
    let (got, lost) = (f(s, "snapshots_received"), f(s, "snapshots_lost"));
    got / (got + lost).max(1.0)
}

/// Time to a Welcome for a new client, s (an attacker process of one polite connection).
fn join_time_s(server: &Server) -> f64 {
    let r = result(attacker(server, "connection-flood", &["--count", "1", "--seconds", "0.1"]));
    assert_eq!(r["welcomed"], 1, "a new client was not welcomed: {r}");
    f(&r, "seconds")
}

#[test]
fn a_stream_sink_is_refused_and_costs_little_memory() {
    let _one = serial();
    let dir = util::temp_dir("stream_sink");
    let server = server::start(&dir, "open_ocean", &[]);
    let client = honest(&server, &["--duration", "10"]);
    std::thread::sleep(Duration::from_secs(2));
    let before = server.rss_kb().expect("the server runs");
    let attack = attacker(&server, "stream-sink", &["--seconds", "8"]);
    let mut peak = before;
    let start = Instant::now();
    while start.elapsed() < Duration::from_secs(8) {
        peak = peak.max(server.rss_kb().expect("the server runs"));
        std::thread::sleep(Duration::from_millis(200));
    }
    let a = result(attack);
    let h = result(client);
    let grew_mb = (peak as f64 - before as f64) / 1024.0;
    println!(
        "stream sink: {a}\nRSS {before} KiB -> peak {peak} KiB (+{grew_mb:.2} MB); honest delivered {:.3}",
        delivered(&h)
    );
    assert_eq!(a["streams_opened"], 0, "the transport let it open streams: {a}");
    assert_eq!(a["closed_by_server"], true, "a flood of garbage on its stream did not end it: {a}");
    assert!(grew_mb <= 5.0, "resident memory grew {grew_mb:.2} MB");
    assert!(delivered(&h) >= 0.95, "honest client: {h}");
}

/// 2,000 cycles of connect, Hello and vanish (8 at once) against a server on the open ocean,
/// by `swell-report ghosts` (one run): the world's ships return to the scene's, a new client
/// is welcomed within 1 s, and the tick mean (the median of the per-second windows) during
/// the flood stays within 20% and 0.2 ms of the calm one. The 0.2 ms: the during windows
/// pose up to 8 more ships (the ghosts' own, while they last) and join and drop ~30
/// connections a tick, on a tick of a third of a millisecond. The bound, 20% and no
/// floor, is the fleet's figure over several runs, a report (`swell-report ghosts --scene
/// scenes/fleet.toml --runs 8`; REPORT.md "Attacks" quotes it).
#[test]
fn ghosts_leave_the_world_as_it_was() {
    let _one = serial();
    let r = report_on_open_ocean(&["ghosts", "--runs", "1"]);
    let run = &r["runs"][0];
    println!("ghosts: {run}");
    assert_eq!(f(&run["attack"], "cycles"), 2000.0, "{run}");
    assert_eq!(run["ships_after"], run["scene_ships"], "ghost ships: {run}");
    assert_eq!(run["clients_after"], 0, "{run}");
    assert_eq!(run["welcomed_after"], 1, "a new client was not welcomed: {run}");
    assert!(f(run, "join_s") < 1.0, "a new client waited for its Welcome: {run}");
    let (calm_ms, during_ms) = (f(run, "tick_mean_calm_ms"), f(run, "tick_mean_during_ms"));
    assert!(during_ms <= calm_ms * 1.2 + 0.2, "tick mean {calm_ms:.2} ms before, {during_ms:.2} ms during");
}

#[test]
fn a_client_that_does_not_read_is_dropped_while_others_play() {
    let _one = serial();
    let dir = util::temp_dir("non_reader");
    let server = server::start(&dir, "open_ocean", &[]);
    let attack = attacker(&server, "non-reader", &["--seconds", "15"]);
    std::thread::sleep(Duration::from_secs(1));
    let client = honest(&server, &["--duration", "8", "--fire-at", "60,0"]);
    let a = result(attack);
    let h = result(client);
    println!("non-reader: {a}\nhonest: {}", h["summary"]);
    assert_eq!(a["closed_by_server"], true, "{a}");
    assert!(f(&a, "closed_after_s") <= 10.0, "{a}");
    assert!(delivered(&h) >= 0.95, "{h}");
    assert!(f(&h["summary"], "requests_sent") >= 1.0, "the honest client did not fire: {h}");
}

#[test]
fn a_connection_flood_gets_only_the_cap_and_honest_players_still_join() {
    let _one = serial();
    let dir = util::temp_dir("connection_flood");
    let server = server::start(&dir, "open_ocean", &["--max-clients-per-ip", "16"]);
    // From a second loopback address, so that the cap per address is the flood's alone.
    let attack = attacker(&server, "connection-flood", &["--count", "1000", "--from", "127.0.0.2", "--seconds", "6"]);
    std::thread::sleep(Duration::from_secs(2));
    let join = join_time_s(&server);
    let a = result(attack);
    println!("connection flood: {a}; honest join {join:.3} s");
    assert!(f(&a, "welcomed") <= 16.0, "more than the cap: {a}");
    assert!(f(&a, "welcomed") >= 1.0, "nobody from the address was admitted: {a}");
    assert!(join < 2.0, "an honest client waited {join} s");
}

#[test]
fn a_request_flood_is_dropped_and_the_tick_keeps_time() {
    let _one = serial();
    let dir = util::temp_dir("request_flood");
    let server = server::start(&dir, "open_ocean", &[]);
    let from = server.lines().len();
    let client = honest(&server, &["--duration", "10"]);
    std::thread::sleep(Duration::from_millis(500));
    let a = result(attacker(&server, "request-flood", &["--seconds", "8"]));
    let h = result(client);
    let mut late: Vec<f64> = server.lines().iter().skip(from + 1).filter_map(|l| l["tick_late_ms"].as_f64()).collect();
    late.sort_by(f64::total_cmp);
    let p99 = late[((late.len() - 1) as f64 * 0.99).round() as usize];
    println!("request flood: {a}\nhonest delivered {:.3}; tick lateness p99 {p99:.1} ms (windows' max)", delivered(&h));
    // The abuse score closes a connection that floods after a few hundred excess messages,
    // so the attacker keeps reconnecting; the flood still reaches the server at volume.
    assert!(f(&a, "inputs_sent") >= 50_000.0 && f(&a, "shots_sent") >= 5_000.0, "the flood was too weak to test: {a}");
    assert!(f(&a, "closed_by_server") >= 10.0, "the flooding connections were not closed: {a}");
    assert!(delivered(&h) >= 0.95, "{h}");
    assert!(p99 < 100.0, "tick lateness p99 {p99} ms: {late:?}");
}

#[test]
fn paired_hellos_with_one_token_resume_once_each_round() {
    let _one = serial();
    let dir = util::temp_dir("resume_race");
    let server = server::start(&dir, "open_ocean", &[]);
    let a = result(attacker(&server, "resume-race", &["--count", "100"]));
    println!("resume race: {a}");
    assert_eq!(a["exactly_one"], 100, "{a}");
    assert_eq!(a["other_ship"], 0, "{a}");
}

#[test]
fn a_short_soak_conserves_ships() {
    let _one = serial();
    let r = report_on_open_ocean(&["soak", "--minutes", "0.5", "--players", "8"]);
    println!("soak: {r}");
    assert_eq!(r["ships_conserved"], true, "{r}");
    assert!(f(&r, "joined") >= 16.0, "{r}");
    assert!(f(&r["rss_mb"], "peak") - f(&r["rss_mb"], "after_warm_up") < 20.0, "{r}");
}

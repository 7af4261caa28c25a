//! One server and several headless clients as separate processes on 127.0.0.1.

mod util;

use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use serde_json::Value;
use util::relay::{Link, Relay};

/// A running `swell-server` on a free port, killed on drop.
struct Server {
    child: Child,
    addr: std::net::SocketAddr,
    cert: std::path::PathBuf,
}

impl Server {
    fn start(dir: &Path, scene: &str, seconds: u32) -> Server {
        Server::start_with(dir, scene, seconds, &[])
    }

    fn start_with(dir: &Path, scene: &str, seconds: u32, extra: &[&str]) -> Server {
        let (port_file, cert) = (dir.join("port"), dir.join("cert.der"));
        let child = Command::new(util::bin("swell-server"))
            .args([
                "--scene",
                util::scene(scene).to_str().unwrap(),
                "--bind",
                "127.0.0.1:0",
                "--duration",
                &seconds.to_string(),
            ])
            .arg("--port-file")
            .arg(&port_file)
            .arg("--cert-out")
            .arg(&cert)
            .args(extra)
            .stdout(Stdio::null())
            .stderr(Stdio::from(std::fs::File::create(dir.join("server.log")).unwrap()))
            .spawn()
            .expect("start server");
        let start = Instant::now();
        while !(port_file.exists() && cert.exists()) {
            assert!(start.elapsed() < Duration::from_secs(20), "server did not start");
            std::thread::sleep(Duration::from_millis(50));
        }
        std::thread::sleep(Duration::from_millis(100));
        let addr = std::fs::read_to_string(&port_file).unwrap().trim().parse().unwrap();
        Server { child, addr, cert }
    }
}

impl Drop for Server {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

fn client(addr: std::net::SocketAddr, cert: &Path, extra: &[&str]) -> Child {
    Command::new(util::bin("swell-client"))
        .args(["--headless", "--json", "--connect", &addr.to_string()])
        .arg("--cert")
        .arg(cert)
        .args(extra)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("start client")
}

fn summary(child: Child) -> Value {
    let out = child.wait_with_output().expect("client output");
    assert!(out.status.success(), "client failed: {}", String::from_utf8_lossy(&out.stderr));
    let text = String::from_utf8_lossy(&out.stdout).into_owned();
    let last = text.lines().last().expect("client printed nothing");
    serde_json::from_str::<Value>(last).expect("summary JSON")["summary"].clone()
}

fn f(v: &Value, k: &str) -> f64 {
    v[k].as_f64().unwrap_or_else(|| panic!("{k} missing in {v}"))
}

fn digests(path: &Path) -> std::collections::HashMap<u64, String> {
    std::fs::read_to_string(path)
        .unwrap()
        .lines()
        .map(|l| {
            let (t, d) = l.split_once(' ').unwrap();
            (t.parse().unwrap(), d.to_string())
        })
        .collect()
}

#[test]
fn two_clients_agree_with_the_server_and_each_other() {
    let dir = util::temp_dir("two_clients");
    let server = Server::start(&dir, "open_ocean", 40);
    let (log1, log2) = (dir.join("s1.log"), dir.join("s2.log"));
    let c1 = client(
        server.addr,
        &server.cert,
        &["--duration", "6", "--clock-skew-ms", "3700", "--snapshot-log", log1.to_str().unwrap()],
    );
    let c2 = client(
        server.addr,
        &server.cert,
        &["--duration", "6", "--clock-skew-ms", "-5250", "--snapshot-log", log2.to_str().unwrap()],
    );
    let (s1, s2) = (summary(c1), summary(c2));
    for s in [&s1, &s2] {
        assert!(f(s, "sea_height_checks") > 50.0, "{s}");
        assert!(f(s, "sea_height_disagreement_m") < 1e-4, "sea disagreement {s}");
        let err = (f(s, "clock_offset_est_ms") - f(s, "clock_offset_true_ms")).abs();
        assert!(err < 2.0, "clock offset error {err} ms: {s}");
        assert!(f(s, "clock_uncertainty_ms") < 2.0, "{s}");
        assert!(f(s, "snapshots_received") >= 40.0, "{s}");
    }
    assert_ne!(s1["ship_id"], s2["ship_id"], "two clients got one ship");
    // The same tick decodes to the same bytes in both clients.
    let (d1, d2) = (digests(&log1), digests(&log2));
    let common: Vec<_> = d1.keys().filter(|t| d2.contains_key(t)).collect();
    assert!(common.len() >= 30, "only {} common ticks", common.len());
    for t in common {
        assert_eq!(d1[t], d2[t], "tick {t} decoded differently");
    }
    // A client that comes back with its token gets its ship back; a stranger does not.
    let token = s1["resume_token"].as_u64().unwrap().to_string();
    let back = summary(client(server.addr, &server.cert, &["--duration", "1.5", "--resume", &token]));
    assert_eq!(back["ship_id"], s1["ship_id"], "reconnect did not return the ship");
    let stranger = summary(client(server.addr, &server.cert, &["--duration", "1.5", "--resume", "12345"]));
    assert_ne!(stranger["ship_id"], s1["ship_id"]);
}

#[test]
fn sync_and_interpolation_survive_a_bad_link() {
    let dir = util::temp_dir("bad_link");
    let server = Server::start(&dir, "open_ocean", 60);
    let link =
        Link { latency: Duration::from_millis(100), jitter: Duration::from_millis(20), loss: 0.05, seed: 0x5eed_11ce };
    let relay = Relay::start(server.addr, link, Duration::from_secs(50));
    let s = summary(client(
        relay.addr,
        &server.cert,
        &["--duration", "12", "--clock-skew-ms", "-4100", "--interp-delay-ms", "250"],
    ));
    drop(relay);
    eprintln!("bad link summary: {s}");
    let err = (f(&s, "clock_offset_est_ms") - f(&s, "clock_offset_true_ms")).abs();
    // 100 ms each way with +-20 ms uniform jitter: the low-delay samples bound the
    // asymmetry to a few ms.
    assert!(err < 5.0, "clock offset error {err} ms over the bad link");
    assert!(err <= f(&s, "clock_uncertainty_ms") + 0.5, "error {err} ms beyond the reported uncertainty: {s}");
    assert!(f(&s, "rtt_ms") > 150.0 && f(&s, "rtt_ms") < 260.0, "{s}");
    assert!(f(&s, "snapshots_lost") > 0.0, "5% loss lost nothing: {s}");
    assert!(f(&s, "sea_height_disagreement_m") < 1e-4, "{s}");
    // A lost snapshot is bridged by its neighbours: ships move < 10 m/s, 0.2 s apart.
    assert!(f(&s, "interp_pose_err_m") < 0.15, "interpolation error {s}");
}

#[test]
fn hostile_datagrams_and_sigterm() {
    let dir = util::temp_dir("hostile");
    let mut server = Server::start(&dir, "harbor_battle", 60);
    let hostile =
        client(server.addr, &server.cert, &["--duration", "4", "--hostile", "20", "--helm", "1", "--sail", "1"]);
    let honest = client(server.addr, &server.cert, &["--duration", "30", "--clock-skew-ms", "1500"]);
    let h = summary(hostile);
    assert!(f(&h, "snapshots_received") > 20.0, "{h}");
    // The server is still serving, then is told to stop: the honest client hears why.
    std::thread::sleep(Duration::from_secs(2));
    assert!(server.child.try_wait().unwrap().is_none(), "the server died");
    let status = Command::new("kill").args(["-TERM", &server.child.id().to_string()]).status().unwrap();
    assert!(status.success());
    let s = summary(honest);
    assert_eq!(s["server_shutdown"], "SIGTERM", "{s}");
    assert!(f(&s, "sea_height_disagreement_m") < 1e-4, "{s}");
    let code = server.child.wait().unwrap();
    assert!(code.success(), "server exit {code:?}");
    let log = std::fs::read_to_string(dir.join("server.log")).unwrap();
    assert!(log.contains("malformed datagram dropped"), "no malformed datagram was logged:\n{log}");
    assert!(!log.contains("panicked"), "{log}");
    // The hostile client's ship never took a non-finite input: every pose stayed finite.
    if let Some(line) = log.lines().find(|l| l.contains("NaN")) {
        panic!("NaN in the server log: {line}");
    }
}

/// The open ocean with another wind sea (same seed): a world edit the server can take.
fn edited_scene(dir: &Path) -> std::path::PathBuf {
    let text = std::fs::read_to_string(util::scene("open_ocean")).unwrap();
    let edited = text.replacen("wind_speed_mps = 10.0", "wind_speed_mps = 13.0", 1);
    assert_ne!(edited, text, "open_ocean.toml's wind sea is no longer 10 m/s: update this test");
    let path = dir.join("edited.toml");
    std::fs::write(&path, edited).unwrap();
    path
}

#[test]
fn world_edits_reach_every_client_and_shots_become_explosions() {
    let dir = util::temp_dir("world_edits");
    let server = Server::start_with(&dir, "open_ocean", 12, &["--allow-world-edits"]);
    let edited = edited_scene(&dir);
    let a = client(
        server.addr,
        &server.cert,
        &["--duration", "5", "--edit-world", edited.to_str().unwrap(), "--fire-at", "120,-40"],
    );
    let b = client(server.addr, &server.cert, &["--duration", "5"]);
    let (a, b) = (summary(a), summary(b));
    for (name, s) in [("editor", &a), ("watcher", &b)] {
        assert_eq!(s["world_changes_received"], 1, "{name}: {s}");
        // Every client checks each snapshot's sea height against its own sea, the edited one
        // from the edit's time on: a client that missed the edit would be off by decimetres.
        assert!(f(s, "sea_height_disagreement_m") < 1e-3, "{name}: {s}");
        assert!(f(s, "sea_height_checks") > 20.0, "{name}: {s}");
        // Shots a second apart from the second second on, all within range.
        assert!(f(s, "explosions_received") >= 2.0, "{name}: {s}");
    }
    drop(server);
    let log = std::fs::read_to_string(dir.join("server.log")).unwrap();
    assert!(log.contains("world edited"), "{log}");
    assert!(log.contains("shot fired"), "{log}");
}

#[test]
fn a_dedicated_server_refuses_world_edits_and_shots_out_of_range() {
    let dir = util::temp_dir("world_edits_refused");
    let server = Server::start(&dir, "open_ocean", 10);
    let edited = edited_scene(&dir);
    let a = client(
        server.addr,
        &server.cert,
        &["--duration", "4", "--edit-world", edited.to_str().unwrap(), "--fire-at", "90000,0"],
    );
    let b = client(server.addr, &server.cert, &["--duration", "4"]);
    let (a, b) = (summary(a), summary(b));
    for s in [&a, &b] {
        assert_eq!(s["world_changes_received"], 0, "{s}");
        assert_eq!(s["explosions_received"], 0, "{s}");
        assert!(f(s, "sea_height_disagreement_m") < 1e-3, "{s}");
    }
    drop(server);
    let log = std::fs::read_to_string(dir.join("server.log")).unwrap();
    assert!(log.contains("world edit refused"), "{log}");
    assert!(!log.contains("shot fired"), "{log}");
}

//! A grid of servers as real processes on 127.0.0.1: a smoke test of the real stack (ships
//! handed across a boundary and back, the health endpoint, a neighbour with the wrong secret,
//! a SIGTERM drain) and a SIGKILL restore. Every fault of the transfer protocol (crashes at
//! each step, cut links, dead neighbours) is tested in process, in virtual time, by the
//! server's `tests/core.rs`.

mod util;

use std::collections::{BTreeMap, BTreeSet};
use std::net::{SocketAddr, UdpSocket};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::time::{Duration, Instant};

use serde_json::Value;

/// A steady 12 m/s breeze blowing east over shallow water; small bands so ticks are cheap.
const SCENE: &str = r#"
name = "Grid test"
description = "A steady breeze over a lake, for the grid tests."

[world]
seed = 7
depth_m = 8.0
choppiness = 0.5

[[world.spectra]]
label = "breeze"
wind_speed_mps = 12.0
wind_dir_rad = 0.0
fetch_m = 2000.0
gamma = 3.3
amplitude = 1.0
spreading = { model = "donelan-banner" }

[world.bands]
count = 2
largest_patch_m = 256.0
ratio = 5.23
n = 64
"#;

const SECRET: &str = "grid-test-secret-0123456789";
const HYSTERESIS_M: f64 = 1.0;

fn free_port() -> u16 {
    UdpSocket::bind("127.0.0.1:0").expect("bind").local_addr().expect("addr").port()
}

/// A 2 x 1 grid, boundary at x = 0. `heading` is where new players on cell (0, 0) face
/// (they start 0.5 m west of the boundary).
struct GridSetup {
    dir: util::TempDir,
    grid: PathBuf,
    scene: PathBuf,
    secret: PathBuf,
    addrs: [SocketAddr; 2],
    links: [SocketAddr; 2],
}

impl GridSetup {
    fn new(test: &str, heading: f64) -> GridSetup {
        let dir = util::temp_dir(test);
        let addrs = [0, 1].map(|_| SocketAddr::from(([127, 0, 0, 1], free_port())));
        let links = [0, 1].map(|_| SocketAddr::from(([127, 0, 0, 1], free_port())));
        let epoch = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).unwrap().as_secs();
        let mut text = format!(
            "[grid]\ncols = 2\nrows = 1\ncell_size_m = 1000.0\norigin_m = [-1000.0, -500.0]\n\
             hysteresis_m = {HYSTERESIS_M}\nepoch_unix_s = {epoch}.0\n"
        );
        for x in 0..2 {
            let spawn_x = if x == 0 { -0.5 } else { 0.5 };
            text += &format!(
                "[[cell]]\nx = {x}\ny = 0\naddr = \"{}\"\nlink = \"{}\"\nspawn = [{spawn_x}, 0.0, {heading}]\n",
                addrs[x], links[x]
            );
        }
        let (grid, scene, secret) = (dir.join("grid.toml"), dir.join("scene.toml"), dir.join("secret"));
        std::fs::write(&grid, text).unwrap();
        std::fs::write(&scene, SCENE).unwrap();
        std::fs::write(&secret, SECRET).unwrap();
        GridSetup { dir, grid, scene, secret, addrs, links }
    }

    fn cell(&self, x: u32) -> Cell {
        Cell {
            x,
            dir: self.dir.to_path_buf(),
            grid: self.grid.clone(),
            scene: self.scene.clone(),
            secret: self.secret.clone(),
            link_bind: self.links[x as usize],
            child: None,
            starts: 0,
            extra: Vec::new(),
        }
    }
}

/// One cell's server process; restartable; killed on drop.
struct Cell {
    x: u32,
    dir: PathBuf,
    grid: PathBuf,
    scene: PathBuf,
    secret: PathBuf,
    link_bind: SocketAddr,
    child: Option<Child>,
    starts: u32,
    extra: Vec<String>,
}

impl Cell {
    fn store(&self) -> PathBuf {
        self.dir.join(format!("cell{}.redb", self.x))
    }

    fn cert(&self) -> PathBuf {
        self.dir.join(format!("cert{}.der", self.x))
    }

    fn log_path(&self, n: u32) -> PathBuf {
        self.dir.join(format!("cell{}-{n}.log", self.x))
    }

    fn start(&mut self) {
        let _ = std::fs::remove_file(self.cert());
        let log = self.log_path(self.starts);
        let mut cmd = Command::new(util::bin("swell-server"));
        cmd.arg("--scene")
            .arg(&self.scene)
            .arg("--grid")
            .arg(&self.grid)
            .args(["--cell", &format!("{},0", self.x), "--tick-hz", "20", "--json"])
            .arg("--grid-secret-file")
            .arg(&self.secret)
            .arg("--store")
            .arg(self.store())
            .arg("--cert-out")
            .arg(self.cert())
            .args(["--link-bind", &self.link_bind.to_string()])
            .args(&self.extra)
            .env("RUST_LOG", "info")
            .stdout(Stdio::from(
                std::fs::File::create(self.dir.join(format!("json{}-{}.txt", self.x, self.starts))).unwrap(),
            ))
            .stderr(Stdio::from(std::fs::File::create(&log).unwrap()));
        self.child = Some(cmd.spawn().expect("start swell-server"));
        self.starts += 1;
        let t0 = Instant::now();
        while !(self.cert().exists()
            && std::fs::read_to_string(&log).unwrap_or_default().contains("grid link listening"))
        {
            assert!(t0.elapsed() < Duration::from_secs(30), "cell {} did not start:\n{}", self.x, self.logs());
            std::thread::sleep(Duration::from_millis(50));
        }
    }

    /// Every start's log, in order.
    fn logs(&self) -> String {
        (0..self.starts).map(|n| std::fs::read_to_string(self.log_path(n)).unwrap_or_default()).collect()
    }

    fn wait_log(&self, needle: &str, within: Duration) {
        let t0 = Instant::now();
        while !self.logs().contains(needle) {
            assert!(t0.elapsed() < within, "cell {}: no {needle:?} within {within:?}:\n{}", self.x, self.logs());
            std::thread::sleep(Duration::from_millis(50));
        }
    }

    fn kill9(&mut self) {
        let mut c = self.child.take().expect("running");
        c.kill().unwrap(); // SIGKILL
        c.wait().unwrap();
    }

    fn term(&mut self) -> ExitStatus {
        let mut c = self.child.take().expect("running");
        let ok = Command::new("kill").args(["-TERM", &c.id().to_string()]).status().unwrap();
        assert!(ok.success());
        c.wait().unwrap()
    }

    /// The store as `swell-server store` prints it (the cell must be stopped).
    fn dump(&self) -> Value {
        let out = util::run("swell-server", &["store", self.store().to_str().unwrap()]);
        assert!(out.status.success(), "store dump failed: {}", util::stderr(&out));
        serde_json::from_str(&util::stdout(&out)).expect("store JSON")
    }

    /// The JSON status lines of start `n`.
    fn status_lines(&self, n: u32) -> Vec<Value> {
        std::fs::read_to_string(self.dir.join(format!("json{}-{n}.txt", self.x)))
            .unwrap_or_default()
            .lines()
            .filter_map(|l| serde_json::from_str(l).ok())
            .collect()
    }
}

impl Drop for Cell {
    fn drop(&mut self) {
        if let Some(mut c) = self.child.take() {
            let _ = c.kill();
            let _ = c.wait();
        }
    }
}

fn client(addr: SocketAddr, cert: &Path, extra: &[&str]) -> Child {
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

/// `key=value` of a log line.
fn field<'a>(line: &'a str, key: &str) -> Option<&'a str> {
    let at = line.find(&format!(" {key}="))? + key.len() + 2;
    line[at..].split_whitespace().next()
}

/// (transfer, ship, epoch) of every log line with `what`.
fn transfers(log: &str, what: &str) -> BTreeSet<(String, String, String)> {
    log.lines()
        .filter(|l| l.contains(what))
        .map(|l| {
            let f = |k| field(l, k).unwrap_or_else(|| panic!("no {k} in {l}")).to_string();
            (f("transfer"), f("ship"), f("epoch"))
        })
        .collect()
}

/// Every ship in the two stores: id -> (cell, status, epoch). Panics on a ship in both.
fn owners(dumps: &[Value]) -> BTreeMap<u64, (usize, String, u64)> {
    let mut out = BTreeMap::new();
    for (cell, d) in dumps.iter().enumerate() {
        for s in d["ships"].as_array().unwrap() {
            let id = s["id"].as_u64().unwrap();
            let entry = (cell, s["status"].as_str().unwrap().to_string(), s["epoch"].as_u64().unwrap());
            if let Some(other) = out.insert(id, entry.clone()) {
                panic!("ship {id} has two owners: {other:?} and {entry:?}\n{dumps:?}");
            }
        }
    }
    out
}

/// The real stack end to end: two cells, three players zig-zagging across the boundary,
/// the health endpoint, a neighbour with the wrong secret refused, a bad grid file refused,
/// then a SIGTERM drain.
#[test]
fn smoke_ships_cross_and_back_health_secret_and_drain() {
    use std::io::{Read, Write};
    let g = GridSetup::new("grid_smoke", std::f64::consts::FRAC_PI_2);
    let (mut a, mut b) = (g.cell(0), g.cell(1));
    let port = std::net::TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port();
    a.extra = ["--health-port", &port.to_string(), "--grace-s", "3"].map(String::from).to_vec();
    a.start();
    b.start();
    let get = || {
        let mut s = std::net::TcpStream::connect(("127.0.0.1", port)).ok()?;
        s.write_all(b"GET /healthz HTTP/1.1\r\nHost: x\r\n\r\n").ok()?;
        let mut out = String::new();
        s.read_to_string(&mut out).ok()?;
        Some(out)
    };
    let t0 = Instant::now();
    while !get().is_some_and(|r| r.starts_with("HTTP/1.1 200")) {
        assert!(t0.elapsed() < Duration::from_secs(10), "no 200 from /healthz: {:?}", get());
        std::thread::sleep(Duration::from_millis(50));
    }
    // Three players zig-zag north along the boundary (x = 0) on a square-wave helm, each
    // with its own period, so each crosses the hysteresis band several times.
    let clients: Vec<Child> = ["30", "26", "34"]
        .iter()
        .map(|p| {
            client(g.addrs[0], &a.cert(), &["--duration", "40", "--helm", "1", "--sail", "1", "--helm-period-s", p])
        })
        .collect();
    // Meanwhile: a neighbour without the secret is refused, and so is a bad grid file.
    let check = |secret: &Path| {
        Command::new(util::bin("swell-server"))
            .arg("link-check")
            .arg("--scene")
            .arg(&g.scene)
            .arg("--grid")
            .arg(&g.grid)
            .args(["--cell", "0,0", "--to", "1,0"])
            .arg("--grid-secret-file")
            .arg(secret)
            .output()
            .unwrap()
    };
    let ok = check(&g.secret);
    assert!(ok.status.success() && util::stdout(&ok).contains("authenticated"), "{}", util::stderr(&ok));
    let wrong = g.dir.join("wrong");
    std::fs::write(&wrong, "not-the-grid-secret-at-all").unwrap();
    let bad = check(&wrong);
    assert!(!bad.status.success(), "a wrong secret was accepted");
    assert!(util::stderr(&bad).contains("authentication failed"), "{}", util::stderr(&bad));
    b.wait_log("grid link authentication failed", Duration::from_secs(5));
    let bad_grid = g.dir.join("bad.toml");
    std::fs::write(
        &bad_grid,
        std::fs::read_to_string(&g.grid).unwrap().replace("hysteresis_m = 1", "hysteresis_m = -1"),
    )
    .unwrap();
    let out = util::run(
        "swell-server",
        &["--grid", bad_grid.to_str().unwrap(), "--cell", "0,0", "--grid-secret-file", g.secret.to_str().unwrap()],
    );
    assert_eq!(out.status.code(), Some(2));
    assert!(util::stderr(&out).contains("grid.hysteresis_m = -1"), "{}", util::stderr(&out));

    let summaries: Vec<Value> = clients.into_iter().map(summary).collect();
    let mut handoffs = 0;
    for s in &summaries {
        eprintln!("client: migrations {} handoffs {} summary {s}", s["migrations"], s["handoffs"]);
        assert_eq!(s["sea_height_disagreement_m"].as_f64().unwrap(), 0.0, "{s}");
        for h in s["handoffs"].as_array().unwrap() {
            let jump = h["jump_m"].as_f64().unwrap();
            assert!(jump < 0.01, "pose discontinuity {jump} m at a handoff: {s}");
            handoffs += 1;
        }
        assert!(s["handoffs"].as_array().unwrap().len() <= s["migrations"].as_array().unwrap().len(), "{s}");
    }
    assert!(handoffs >= 3, "only {handoffs} handoffs seen by the clients");
    // SIGTERM drains within the grace period and saves every ship.
    let t0 = Instant::now();
    assert!(a.term().success(), "SIGTERM did not end cell 0 cleanly");
    let drain = t0.elapsed();
    assert!(drain < Duration::from_millis(3500), "drain took {drain:?}, grace 3 s");
    assert!(b.term().success(), "SIGTERM did not end cell 1 cleanly");
    let last = a.status_lines(0).last().cloned().expect("status");
    assert!(last["grid"]["store_commit_ms"].as_f64().is_some(), "{last}");
    eprintln!(
        "drain {drain:?}; store commit {} ms (max {} ms)",
        last["grid"]["store_commit_ms"], last["grid"]["store_commit_max_ms"]
    );
    let (la, lb) = (a.logs(), b.logs());
    assert!(la.contains("ships saved") && lb.contains("ships saved"), "{la}\n{lb}");
    // Both logs agree on each transfer: every commit on one side is an acceptance on the other.
    let committed: BTreeSet<_> =
        transfers(&la, "transfer committed").union(&transfers(&lb, "transfer committed")).cloned().collect();
    let accepted: BTreeSet<_> =
        transfers(&la, "transfer accepted").union(&transfers(&lb, "transfer accepted")).cloned().collect();
    assert_eq!(committed, accepted, "the logs disagree");
    assert!(committed.len() >= handoffs, "{} transfers for {handoffs} client handoffs", committed.len());
    for log in [&la, &lb] {
        assert!(!log.contains("panicked") && !log.contains("refused") && !log.contains("unanswered"), "{log}");
    }
    // Every ship is in exactly one store, owned, with one epoch per transfer it went through.
    let dumps = [a.dump(), b.dump()];
    let owners = owners(&dumps);
    let ids: Vec<u64> = summaries.iter().map(|s| s["ship_id"].as_u64().unwrap()).collect();
    for id in &ids {
        let (_, status, epoch) = owners.get(id).unwrap_or_else(|| panic!("ship {id} was lost: {dumps:?}"));
        assert_eq!(status, "owned");
        let n = committed.iter().filter(|(_, s, _)| s == &id.to_string()).count() as u64;
        assert_eq!(*epoch, n, "ship {id}: epoch {epoch} after {n} transfers");
    }
    assert_eq!(owners.len(), ids.len(), "{owners:?}");
}

#[test]
fn a_cell_killed_with_sigkill_restores_its_ships() {
    let g = GridSetup::new("grid_sigkill", std::f64::consts::FRAC_PI_2);
    let mut a = g.cell(0);
    a.start();
    let s = summary(client(g.addrs[0], &a.cert(), &["--duration", "6", "--helm", "0.3", "--sail", "1"]));
    let (ship, token) = (s["ship_id"].as_u64().unwrap(), s["resume_token"].as_u64().unwrap());
    std::thread::sleep(Duration::from_millis(1500));
    let last = a.status_lines(0).last().cloned().expect("status lines");
    let epoch_us = {
        let text = std::fs::read_to_string(&g.grid).unwrap();
        let line = text.lines().find(|l| l.starts_with("epoch_unix_s")).unwrap();
        (line.split('=').nth(1).unwrap().trim().parse::<f64>().unwrap() * 1e6) as i64
    };
    a.kill9();
    let killed_at =
        std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).unwrap().as_micros() as i64 - epoch_us;
    let dump = a.dump();
    let stored = dump["ships"].as_array().unwrap().iter().find(|x| x["id"].as_u64() == Some(ship)).cloned();
    let stored = stored.unwrap_or_else(|| panic!("ship {ship} not in the store: {dump}"));
    let lost_s = (killed_at - stored["time_us"].as_i64().unwrap()) as f64 / 1e6;
    eprintln!("SIGKILL lost {lost_s:.3} s of motion");
    assert!(lost_s < 1.0, "the store was {lost_s} s behind at SIGKILL");
    assert!(
        stored["time_us"].as_i64().unwrap() >= last["world_time_us"].as_i64().unwrap(),
        "{stored} older than {last}"
    );
    // Restart: the ship is back, and its player gets it with its token.
    a.start();
    let back = summary(client(g.addrs[0], &a.cert(), &["--duration", "2", "--resume", &token.to_string()]));
    assert_eq!(back["ship_id"].as_u64(), Some(ship), "{back}");
    assert!(a.logs().contains("restored=1"), "{}", a.logs());
    // A second SIGKILL right after a new player's spawn: its id is never issued again.
    let fresh = summary(client(g.addrs[0], &a.cert(), &["--duration", "1"]));
    a.kill9();
    a.start();
    let after = summary(client(g.addrs[0], &a.cert(), &["--duration", "1"]));
    let (f, n) = (fresh["ship_id"].as_u64().unwrap(), after["ship_id"].as_u64().unwrap());
    assert!(n > f && f > ship, "ids {ship}, {f}, {n} after two SIGKILLs");
    assert!(a.term().success());
}

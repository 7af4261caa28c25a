//! `--pose-log`: a real server and a real headless client each write their poses of the
//! harbour's ships; the files parse, their ticks and ships overlap, and where both have a
//! ship at a tick the client's pose, which it computed itself on its own sea from the
//! packed sailing states (protocol 4: nothing vertical is sent), agrees with the server's
//! within the agreement the replication documents (5 cm horizontally, 1 cm of heave,
//! 0.002 rad of heading, pitch and roll) once the ship's spring has had
//! [`CONVERGED_S`] to forget its start at rest. About 7 s of wall time.

mod util;

use std::collections::{BTreeSet, HashMap};
use std::path::Path;
use std::process::Command;

/// `(time_us, id) -> [x, y, z, heading, pitch, roll]`, every line checked.
fn parse(path: &Path) -> HashMap<(i64, u32), [f64; 6]> {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut out = HashMap::new();
    for (n, line) in text.lines().enumerate() {
        let f: Vec<&str> = line.split(' ').collect();
        assert_eq!(f.len(), 8, "{}:{}: {line:?}", path.display(), n + 1);
        let t: i64 = f[0].parse().unwrap_or_else(|e| panic!("{}:{}: time {e}", path.display(), n + 1));
        let id: u32 = f[1].parse().unwrap_or_else(|e| panic!("{}:{}: id {e}", path.display(), n + 1));
        let mut v = [0.0f64; 6];
        for (k, x) in f[2..].iter().enumerate() {
            v[k] = x.parse().unwrap_or_else(|e| panic!("{}:{}: field {}: {e}", path.display(), n + 1, k + 3));
            assert!(v[k].is_finite(), "{}:{}: {line:?}", path.display(), n + 1);
        }
        assert!(out.insert((t, id), v).is_none(), "{}:{}: ship {id} twice at {t}", path.display(), n + 1);
    }
    out
}

/// From this long after a ship first appears in the client's log on, its pose must agree:
/// the replica's spring starts at rest on its target, the server's carries its history
/// (half-life 0.25 s; `buoyancy::replica`'s test measures agreement from 0.9 s).
const CONVERGED_S: f64 = 1.5;

fn wrap(a: f64) -> f64 {
    (a + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU) - std::f64::consts::PI
}

#[test]
fn server_and_client_pose_logs_parse_overlap_and_agree() {
    let dir = util::temp_dir("pose-log");
    let (server_log, client_log) = (dir.join("server.poses"), dir.join("client.poses"));
    let server_log_arg = server_log.to_str().unwrap().to_string();
    let server = util::server::start(&dir, "harbor_battle", &["--pose-log", &server_log_arg, "--duration", "9"]);
    let out = Command::new(util::bin("swell-client"))
        .args(["headless", "--connect", &server.addr.to_string(), "--cert"])
        .arg(&server.cert)
        .args(["--duration", "4", "--json", "--pose-log"])
        .arg(&client_log)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", util::stderr(&out));
    drop(server); // killed: what the buffered writer flushed once a second is on disk
    let (s, c) = (parse(&server_log), parse(&client_log));
    let ids = |m: &HashMap<(i64, u32), [f64; 6]>| m.keys().map(|k| k.1).collect::<BTreeSet<_>>();
    let times = |m: &HashMap<(i64, u32), [f64; 6]>| m.keys().map(|k| k.0).collect::<BTreeSet<_>>();
    assert!(ids(&s).len() >= 5, "the harbour's 4 ships and the client's: {:?}", ids(&s));
    assert!(ids(&c).is_subset(&ids(&s)), "client {:?} server {:?}", ids(&c), ids(&s));
    assert!(ids(&c).len() >= 5, "{:?}", ids(&c));
    let common = times(&c).intersection(&times(&s)).count();
    assert!(common >= 30, "{common} ticks in both logs (4 s at 10 Hz)");
    let mut first: HashMap<u32, i64> = HashMap::new();
    for &(t, id) in c.keys() {
        let e = first.entry(id).or_insert(t);
        *e = (*e).min(t);
    }
    let (mut matched, mut checked, mut worst) = (0, 0, [0.0f64; 3]);
    for (k, cv) in &c {
        let Some(sv) = s.get(k) else { continue };
        matched += 1;
        if ((k.0 - first[&k.1]) as f64) < CONVERGED_S * 1e6 {
            continue;
        }
        checked += 1;
        let horiz = (cv[0] - sv[0]).hypot(cv[1] - sv[1]);
        let heave = (cv[2] - sv[2]).abs();
        let angle = (3..6).map(|a| wrap(cv[a] - sv[a]).abs()).fold(0.0, f64::max);
        worst = [worst[0].max(horiz), worst[1].max(heave), worst[2].max(angle)];
        assert!(horiz <= 0.05, "{k:?}: {horiz} m horizontally");
        assert!(heave <= 0.01, "{k:?}: heave {} against {}", cv[2], sv[2]);
        assert!(angle <= 0.002, "{k:?}: angles {:?} against {:?}", &cv[3..], &sv[3..]);
    }
    eprintln!(
        "{checked} poses compared from {CONVERGED_S} s after each ship's first: horizontal {:.4} m, heave {:.5} m, \
         heading/pitch/roll {:.5} rad at most",
        worst[0], worst[1], worst[2]
    );
    assert!(matched * 10 >= c.len() * 9, "{matched} of {} client poses have a server pose at their tick", c.len());
    assert!(checked >= 5 * 15, "only {checked} converged poses compared");
}

//! A `swell-server --json` process on a free loopback port, killed on drop, with its status
//! lines collected as they come and its resident memory read from `/proc`: what the soak and
//! the attack tests watch.

use std::io::{BufRead, BufReader};
use std::net::SocketAddr;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use anyhow::Context;
use serde_json::Value;

/// A running server.
#[derive(Debug)]
pub struct ServerProc {
    /// The process.
    pub child: Child,
    /// Where it listens.
    pub addr: SocketAddr,
    /// Its certificate (DER).
    pub cert: PathBuf,
    lines: Arc<Mutex<Vec<Value>>>,
}

impl ServerProc {
    /// Starts `bin --scene SCENE --bind 127.0.0.1:0 --json EXTRA...`, its log in
    /// `dir/server.log`, and waits until it listens.
    pub fn start(bin: &Path, scene: &Path, dir: &Path, extra: &[&str]) -> anyhow::Result<ServerProc> {
        let (port_file, cert) = (dir.join("port"), dir.join("cert.der"));
        let mut child = Command::new(bin)
            .arg("--scene")
            .arg(scene)
            .args(["--bind", "127.0.0.1:0", "--json"])
            .arg("--port-file")
            .arg(&port_file)
            .arg("--cert-out")
            .arg(&cert)
            .args(extra)
            .stdout(Stdio::piped())
            .stderr(Stdio::from(std::fs::File::create(dir.join("server.log"))?))
            .spawn()
            .with_context(|| format!("starting {}", bin.display()))?;
        let stdout = child.stdout.take().context("server stdout")?;
        let lines = Arc::new(Mutex::new(Vec::new()));
        let sink = lines.clone();
        std::thread::spawn(move || {
            for line in BufReader::new(stdout).lines().map_while(Result::ok) {
                if let Ok(v) = serde_json::from_str::<Value>(&line) {
                    sink.lock().expect("lines").push(v);
                }
            }
        });
        let start = Instant::now();
        while !(port_file.exists() && cert.exists()) {
            anyhow::ensure!(start.elapsed() < Duration::from_secs(30), "the server did not start");
            std::thread::sleep(Duration::from_millis(50));
        }
        std::thread::sleep(Duration::from_millis(100));
        let addr = std::fs::read_to_string(&port_file)?.trim().parse()?;
        Ok(ServerProc { child, addr, cert, lines })
    }

    /// The status lines so far.
    pub fn lines(&self) -> Vec<Value> {
        self.lines.lock().expect("lines").clone()
    }

    /// The newest status line, waiting up to 3 s for one.
    pub fn last(&self) -> Option<Value> {
        let start = Instant::now();
        loop {
            if let Some(l) = self.lines.lock().expect("lines").last() {
                return Some(l.clone());
            }
            if start.elapsed() > Duration::from_secs(3) {
                return None;
            }
            std::thread::sleep(Duration::from_millis(50));
        }
    }

    /// Resident memory, KiB (None once the process is gone).
    pub fn rss_kb(&self) -> Option<u64> {
        rss_kb(self.child.id())
    }
}

/// A binary beside the running one (cargo puts a workspace's binaries together), or an
/// error that says to build it or pass its path.
pub fn beside(name: &str) -> anyhow::Result<PathBuf> {
    let exe = std::env::current_exe()?;
    let path = exe.parent().context("no folder")?.join(format!("{name}{}", std::env::consts::EXE_SUFFIX));
    anyhow::ensure!(path.exists(), "{} not found (build it, or pass its path)", path.display());
    Ok(path)
}

/// Resident memory of process `pid`, KiB.
pub fn rss_kb(pid: u32) -> Option<u64> {
    let s = std::fs::read_to_string(format!("/proc/{pid}/status")).ok()?;
    s.lines().find(|l| l.starts_with("VmRSS:"))?.split_whitespace().nth(1)?.parse().ok()
}

impl Drop for ServerProc {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

//! `--pose-log FILE`: after each tick, one line per ship, `time_us id x y z heading pitch
//! roll` (world time of the tick, us; the ship's id; its position, m; its heading, pitch
//! and roll, rad), through a buffered writer. A client's reconstructed poses go to files
//! of the same format (`swell-client headless --pose-log`), so anyone can compare them.

use std::io::Write;
use std::path::Path;

use anyhow::Context;

/// A pose log being written.
#[derive(Debug)]
pub struct PoseLog {
    out: std::io::BufWriter<std::fs::File>,
    path: std::path::PathBuf,
    failed: bool,
}

impl PoseLog {
    /// Creates (or truncates) `path`; a path that cannot be written is an error now, not
    /// at the first tick.
    pub fn create(path: &Path) -> anyhow::Result<PoseLog> {
        let file =
            std::fs::File::create(path).with_context(|| format!("--pose-log {}: cannot create it", path.display()))?;
        Ok(PoseLog { out: std::io::BufWriter::with_capacity(1 << 16, file), path: path.to_path_buf(), failed: false })
    }

    /// One pose. A write that fails (disk full) is reported once and the log stops: the
    /// server goes on serving.
    pub fn pose(&mut self, time_us: i64, id: u32, position: [f64; 3], heading: f64, pitch: f64, roll: f64) {
        if self.failed {
            return;
        }
        let [x, y, z] = position;
        if let Err(e) = writeln!(self.out, "{time_us} {id} {x:.4} {y:.4} {z:.4} {heading:.6} {pitch:.6} {roll:.6}") {
            self.fail(&e);
        }
    }

    /// Hands what is buffered to the file.
    pub fn flush(&mut self) {
        if !self.failed {
            if let Err(e) = self.out.flush() {
                self.fail(&e);
            }
        }
    }

    fn fail(&mut self, e: &std::io::Error) {
        self.failed = true;
        tracing::warn!(path = %self.path.display(), "pose log stopped: {e}");
    }
}

impl Drop for PoseLog {
    fn drop(&mut self) {
        self.flush();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lines_have_eight_fields_and_a_bad_path_is_named() {
        let dir = std::env::temp_dir().join(format!("swell-pose-log-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("poses.txt");
        let mut log = PoseLog::create(&path).unwrap();
        log.pose(100_000, 7, [1.0, -2.5, 0.25], 0.5, -0.01, 0.02);
        log.pose(200_000, 7, [1.5, -2.5, 0.2], 0.5, -0.01, 0.02);
        drop(log);
        let text = std::fs::read_to_string(&path).unwrap();
        let lines: Vec<Vec<&str>> = text.lines().map(|l| l.split(' ').collect()).collect();
        assert_eq!(lines.len(), 2);
        assert_eq!(lines[0], ["100000", "7", "1.0000", "-2.5000", "0.2500", "0.500000", "-0.010000", "0.020000"]);
        let e = PoseLog::create(&dir.join("no/such/folder/p.txt")).unwrap_err().to_string();
        assert!(e.contains("--pose-log") && e.contains("no/such/folder"), "{e}");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}

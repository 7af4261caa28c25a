// Each test binary uses a different part of this module.
#![allow(dead_code)]

//! Finding and running the workspace's binaries (in the manner of ripgrep's test util).

use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::sync::OnceLock;

/// The target folder and profile of this test binary (`target/<profile>/deps/test-xxxx`).
fn profile_dir() -> PathBuf {
    let exe = std::env::current_exe().expect("test exe path");
    exe.parent().and_then(|deps| deps.parent()).expect("target/<profile>").to_path_buf()
}

/// The path of workspace binary `name`, built first with the same profile if needed
/// (`cargo test` builds only the binaries of the package under test).
pub fn bin(name: &str) -> PathBuf {
    static BUILT: OnceLock<()> = OnceLock::new();
    let dir = profile_dir();
    BUILT.get_or_init(|| {
        let mut cmd = Command::new(env!("CARGO"));
        cmd.args(["build", "--bins", "--workspace"]).current_dir(workspace_root());
        // Not this test's package variables: ring's build script reruns when they change
        // (`rerun-if-env-changed`), and with it rustls, quinn and both binaries, 60 to 80 s
        // each time a test's build and a plain one alternate.
        for (k, _) in std::env::vars_os() {
            let k = k.to_string_lossy();
            let own = ["CARGO_PKG_", "CARGO_MANIFEST_", "CARGO_CRATE_", "CARGO_BIN_", "CARGO_PRIMARY_PACKAGE"]
                .iter()
                .any(|p| k.starts_with(p));
            if own || k == "CARGO_TARGET_TMPDIR" {
                cmd.env_remove(&*k);
            }
        }
        if dir.file_name().is_some_and(|p| p == "release") {
            cmd.arg("--release");
        }
        let status = cmd.status().expect("run cargo build");
        assert!(status.success(), "cargo build of the workspace binaries failed");
    });
    let path = dir.join(format!("{name}{}", std::env::consts::EXE_SUFFIX));
    assert!(path.exists(), "{} was not built", path.display());
    path
}

/// The workspace root.
pub fn workspace_root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).parent().expect("workspace root").to_path_buf()
}

/// A shipped scene's path.
pub fn scene(name: &str) -> PathBuf {
    workspace_root().join("scenes").join(format!("{name}.toml"))
}

/// A test's temporary folder: removed when the test passes, kept (with the servers' logs in
/// it) when it fails, so that a failure can be read afterwards.
///
/// Declare it before the processes that write into it: locals drop in reverse order, so they
/// are killed before the folder goes.
pub struct TempDir(PathBuf);

impl std::ops::Deref for TempDir {
    type Target = Path;
    fn deref(&self) -> &Path {
        &self.0
    }
}

impl AsRef<Path> for TempDir {
    fn as_ref(&self) -> &Path {
        &self.0
    }
}

impl Drop for TempDir {
    fn drop(&mut self) {
        if std::thread::panicking() {
            eprintln!("kept {} for the failure's logs", self.0.display());
        } else {
            let _ = std::fs::remove_dir_all(&self.0);
        }
    }
}

/// A fresh temporary folder for one test.
pub fn temp_dir(test: &str) -> TempDir {
    let dir = std::env::temp_dir().join(format!("swell-test-{}-{test}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("create temp dir");
    TempDir(dir)
}

/// Runs `bin` with `args`, returning its output.
pub fn run(bin_name: &str, args: &[&str]) -> Output {
    Command::new(bin(bin_name)).args(args).output().expect("spawn binary")
}

/// Stdout as text.
pub fn stdout(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

/// Stderr as text.
pub fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}
pub mod relay;
pub mod server;

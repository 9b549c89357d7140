//! Running the `gestus` binary from integration tests. Include with
//! `#[path = "support/cli.rs"] mod cli;`; each test file uses only some of these.
#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};

/// Runs `gestus` with `args` and returns what it did, success or not.
pub fn gestus(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_gestus"))
        .args(args)
        .output()
        .expect("runs")
}

/// Runs `gestus` with `args` and fails the test, showing its stderr, unless it succeeded.
pub fn gestus_ok(args: &[&str]) -> Output {
    let out = gestus(args);
    assert!(out.status.success(), "gestus {args:?}: {}", stderr(&out));
    out
}

/// Runs `gestus` with `input` (text or bytes) on its stdin.
pub fn gestus_stdin(args: &[&str], input: impl AsRef<[u8]>) -> Output {
    let mut child = Command::new(env!("CARGO_BIN_EXE_gestus"))
        .args(args)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("runs");
    std::io::Write::write_all(child.stdin.as_mut().unwrap(), input.as_ref()).unwrap();
    child.wait_with_output().unwrap()
}

/// A fresh, empty directory for one test (unique per test name and process).
/// A fresh folder for one test's files, removed with everything in it when dropped.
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
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

pub fn temp_dir(name: &str) -> TempDir {
    let dir = std::env::temp_dir().join(format!("gestus-test-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    TempDir(dir)
}

pub fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

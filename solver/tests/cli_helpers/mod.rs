//! What the tests that drive the built `armsim` binary share: running it, and a
//! fresh folder per test. Each test file uses a part of it.
#![allow(dead_code)]

use std::path::PathBuf;
use std::process::{Command, Output};

/// `armsim ARGS…` (the release binary cargo built for this test run), its status
/// and both streams.
pub fn armsim(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_armsim"))
        .args(args)
        .output()
        .expect("armsim runs")
}

/// An empty folder `armsim-<suite>-<tag>-<pid>` in the system's temporary folder,
/// emptied if an earlier run left it: the pid keeps concurrent runs apart, the tag
/// a file's tests.
pub fn tmp(suite: &str, tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("armsim-{suite}-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

//! Helpers shared by the end-to-end tests of `bench-planners`.
// Each test binary compiles this module and uses what it needs of it.
#![allow(dead_code)]

use std::path::PathBuf;
use std::process::{Command, Output};

/// The `bench-planners` binary of this build.
pub const BIN: &str = env!("CARGO_BIN_EXE_bench-planners");

/// A fresh, empty path under the temporary directory, named after the test binary, the
/// process and `name`.
pub fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!(
        "{}-{}-{name}",
        env!("CARGO_CRATE_NAME"),
        std::process::id()
    ));
    let _ = std::fs::remove_dir_all(&d);
    d
}

/// Runs `bench-planners` with `args` and waits for it.
pub fn run(args: &[&str]) -> Output {
    Command::new(BIN)
        .args(args)
        .output()
        .expect("run bench-planners")
}

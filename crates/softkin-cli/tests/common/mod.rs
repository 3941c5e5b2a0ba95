//! What the CLI tests share: running the real binary in a folder and reading its output.

#![allow(dead_code)] // each test crate uses its own part of it

use std::path::Path;
use std::process::{Command, Output};

/// The `softkin` binary run with `args` in `dir` (no backtraces: a panic shows as one).
pub fn softkin(args: &[&str], dir: &Path) -> Output {
    Command::new(env!("CARGO_BIN_EXE_softkin"))
        .args(args)
        .current_dir(dir)
        .env("RUST_BACKTRACE", "0")
        .output()
        .expect("run softkin")
}

/// stdout and stderr as text.
pub fn text(o: &Output) -> (String, String) {
    (
        String::from_utf8_lossy(&o.stdout).into_owned(),
        String::from_utf8_lossy(&o.stderr).into_owned(),
    )
}

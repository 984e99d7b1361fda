//! Helpers shared by the integration tests (each test file includes this module).
#![allow(dead_code, reason = "each test binary uses its own subset")]

use std::path::Path;
use std::process::Command;

/// Runs the `zoo` binary with `args` from the package root: (exit code, stdout, stderr).
pub fn zoo(args: &[&str]) -> (i32, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_zoo"))
        .args(args)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .expect("zoo runs");
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

/// A path as `&str` (test paths are UTF-8).
pub fn s(p: &Path) -> &str {
    p.to_str().expect("utf-8 path")
}

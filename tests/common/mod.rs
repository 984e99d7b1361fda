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

/// Trains `ppo` on `cartpole` for 1024 env steps into `run` (quietly), with `--set` for each of
/// `sets`, and asserts that it succeeded: the small trained run several tests start from.
pub fn train_cartpole(run: &Path, sets: &[&str]) {
    let mut args = vec![
        "train", "--algo", "ppo", "--env", "cartpole", "--steps", "1024", "--quiet", "--out",
    ];
    args.push(s(run));
    for set in sets {
        args.extend(["--set", set]);
    }
    let (code, _, err) = zoo(&args);
    assert_eq!(code, 0, "{err}");
}

/// The iteration numbers of `run`'s metrics.csv rows, in file order (none while the file is
/// missing).
pub fn metric_iterations(run: &Path) -> Vec<u64> {
    std::fs::read_to_string(run.join("metrics.csv"))
        .unwrap_or_default()
        .lines()
        .skip(1)
        .map(|l| l.split(',').next().unwrap().parse().unwrap())
        .collect()
}

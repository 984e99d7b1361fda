//! One writer per run directory (issue 12), through the `zoo` binary: a second `zoo train`,
//! PBT member, `zoo pbt` or `zoo compare` on a directory in use exits with code 2 naming the
//! directory and the holder's pid, and a lock never outlives its process (`kill -9` frees it).
//! Run in release: `cargo test --release --workspace --test lock`.

use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};
use zoo_core::lock::{DirLock, LOCK_FILE};

mod common;
use common::{metric_iterations, s, zoo};

/// A child process killed (SIGKILL) when the test ends, whatever happens.
struct Killed(Child);

impl Drop for Killed {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

fn wait_until(what: &str, child: &mut Child, mut done: impl FnMut() -> bool) {
    let t0 = Instant::now();
    while !done() {
        assert!(
            child.try_wait().unwrap().is_none(),
            "the child exited before {what}"
        );
        assert!(t0.elapsed() < Duration::from_secs(120), "timed out: {what}");
        std::thread::sleep(Duration::from_millis(20));
    }
}

fn assert_refused(code: i32, err: &str, dir: &Path, pid: u32) {
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains(&dir.display().to_string())
            && err.contains(&format!("pid {pid}"))
            && err.contains("in use"),
        "{err}"
    );
}

#[test]
fn a_second_train_is_refused_naming_the_holder_and_kill_9_frees_the_lock() {
    let tmp = tempfile::tempdir().unwrap();
    let run = tmp.path().join("run");
    let first = Command::new(env!("CARGO_BIN_EXE_zoo"))
        .args([
            "train",
            "--algo",
            "ppo",
            "--env",
            "cartpole",
            "--steps",
            "100000000",
            "--set",
            "train.checkpoint_every=1",
            "--set",
            "train.threads=1",
            "--out",
            s(&run),
            "--quiet",
        ])
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let pid = first.id();
    let mut first = Killed(first);
    wait_until("its first checkpoint", &mut first.0, || {
        run.join("checkpoints/latest").exists()
            && std::fs::read_to_string(run.join(LOCK_FILE))
                .is_ok_and(|t| t.trim() == pid.to_string())
    });
    let rows = |run: &Path| {
        std::fs::read_to_string(run.join("metrics.csv"))
            .unwrap()
            .lines()
            .count()
    };
    let (code, _, err) = zoo(&["train", "--resume", s(&run), "--quiet"]);
    assert_refused(code, &err, &run, pid);
    let (code, _, err) = zoo(&[
        "train",
        "--algo",
        "ppo",
        "--env",
        "cartpole",
        "--out",
        s(&run),
        "--quiet",
    ]);
    assert_refused(code, &err, &run, pid);
    // The holder kept writing meanwhile: it was not disturbed.
    let before = rows(&run);
    wait_until("another metrics row", &mut first.0, || rows(&run) > before);
    first.0.kill().unwrap(); // SIGKILL: no destructor runs
    assert!(!first.0.wait().unwrap().success());
    let (code, out, err) = zoo(&["train", "--resume", s(&run), "--steps", "1", "--quiet"]);
    assert_eq!(code, 0, "after kill -9 the run resumes: {err}");
    assert!(out.contains("run directory"), "{out}");
    // metrics.csv: each iteration once, in order (no second writer ever appended to it).
    let iters = metric_iterations(&run);
    assert_eq!(iters, (1..=iters.len() as u64).collect::<Vec<_>>());
}

#[test]
fn a_pbt_member_a_pbt_supervisor_and_a_compare_refuse_a_locked_directory() {
    let tmp = tempfile::tempdir().unwrap();
    let me = std::process::id();
    // A PBT member: its run directory `WS/0/run`.
    let ws = tmp.path().join("ws");
    let member_run = zoo_core::pbt::member_run_dir(&ws, 0);
    let member = [
        "train",
        "--algo",
        "ppo",
        "--env",
        "cartpole",
        "--steps",
        "512",
        "--quiet",
        "--pbt-workspace",
        s(&ws),
        "--pbt-member",
        "0",
        "--set",
        "pbt.population=1",
    ];
    let lock = DirLock::acquire(&member_run).unwrap();
    let (code, _, err) = zoo(&member);
    assert_refused(code, &err, &member_run, me);
    drop(lock);
    let (code, _, err) = zoo(&member);
    assert_eq!(code, 0, "released: the member trains: {err}");
    // The `zoo pbt` supervisor: the workspace.
    let ws2 = tmp.path().join("ws2");
    let lock = DirLock::acquire(&ws2).unwrap();
    let (code, _, err) = zoo(&[
        "pbt",
        "--algo",
        "ppo",
        "--env",
        "cartpole",
        "--population",
        "2",
        "--steps",
        "512",
        "--workspace",
        s(&ws2),
        "--quiet",
    ]);
    assert_refused(code, &err, &ws2, me);
    assert!(
        !ws2.join("0").exists(),
        "no member was started: {:?}",
        std::fs::read_dir(&ws2).unwrap().count()
    );
    drop(lock);
    // `zoo compare`: its output folder.
    let out = tmp.path().join("cmp");
    let _lock = DirLock::acquire(&out).unwrap();
    let (code, _, err) = zoo(&[
        "compare",
        "--spec",
        "assets/experiments/smoke.toml",
        "--out",
        s(&out),
        "--quiet",
    ]);
    assert_refused(code, &err, &out, me);
    assert!(!out.join("spec.toml").exists(), "nothing written");
}

#[test]
fn a_run_directory_that_is_a_file_is_bad_input() {
    let tmp = tempfile::tempdir().unwrap();
    let file = tmp.path().join("f");
    std::fs::write(&file, "x").unwrap();
    let (code, _, err) = zoo(&[
        "train",
        "--algo",
        "ppo",
        "--env",
        "cartpole",
        "--steps",
        "256",
        "--out",
        s(&file),
        "--quiet",
    ]);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("not a directory") && err.contains(s(&file)),
        "{err}"
    );
}

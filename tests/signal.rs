//! SIGTERM / SIGINT during `zoo train`, through the binary: the run finishes its iteration, writes
//! a checkpoint, exits with 128 + the signal number, and resuming continues it as after any
//! checkpoint; a second signal ends it at once. Run in release: `cargo test --release --test signal`.

use std::os::unix::process::ExitStatusExt;
use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};
use zoo_core::pbt::{all_records, member_run_dir};

mod common;
use common::{metric_iterations, s};

fn send(child: &Child, signal: &str) {
    let ok = Command::new("kill")
        .args([&format!("-{signal}"), &child.id().to_string()])
        .status()
        .expect("kill runs");
    assert!(ok.success(), "kill -{signal} {}", child.id());
}

/// Starts `zoo ARGS --quiet` with stdout discarded and stderr piped (read on failure).
fn spawn_quiet<S: AsRef<std::ffi::OsStr>>(args: &[S]) -> Child {
    Command::new(env!("CARGO_BIN_EXE_zoo"))
        .args(args)
        .arg("--quiet")
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap()
}

/// The arguments of a run with long iterations (512 envs x 64 steps), so that a second signal
/// lands while one is still under way.
fn long_iteration_args(run: &Path) -> Vec<String> {
    let mut args = train_args(run, 10 * 32768, 512);
    args.extend(["--set".to_string(), "ppo.horizon=64".to_string()]);
    args
}

/// Waits until `run`'s metrics.csv has at least `rows` rows (the child still running).
fn wait_for_rows(child: &mut Child, run: &Path, rows: usize) {
    let t0 = Instant::now();
    while metric_iterations(run).len() < rows {
        assert!(
            child.try_wait().unwrap().is_none(),
            "the run ended before it could be signalled"
        );
        assert!(
            t0.elapsed() < Duration::from_secs(120),
            "no {rows} iterations in 120 s"
        );
        std::thread::sleep(Duration::from_millis(10));
    }
}

fn latest_checkpoint(run: &Path) -> u64 {
    let name = std::fs::read_to_string(run.join("checkpoints/latest")).unwrap();
    name.trim().trim_start_matches("iter-").parse().unwrap()
}

/// CartPole with `envs` x 32 env steps an iteration and no periodic checkpoint: the only
/// checkpoints are the one a signal makes and the final one.
fn train_args(out: &Path, steps: u64, envs: usize) -> Vec<String> {
    [
        "train",
        "--algo",
        "ppo",
        "--env",
        "cartpole",
        "--steps",
        &steps.to_string(),
        "--seed",
        "4",
        "--out",
        s(out),
        "--set",
        "train.threads=1",
        "--set",
        &format!("train.num_envs={envs}"),
        "--set",
        "train.eval_episodes=3",
        "--set",
        "train.checkpoint_every=100000",
    ]
    .iter()
    .map(ToString::to_string)
    .collect()
}

/// SIGTERM after a few iterations: the iteration under way finishes, its checkpoint is the latest,
/// the exit code is 143 with a line saying so; `--resume` then reaches the budget with each
/// metrics.csv row once, in order.
#[test]
fn sigterm_checkpoints_exits_143_and_resume_continues() {
    let dir = tempfile::tempdir().unwrap();
    let run = dir.path().join("run");
    // 64 envs: 2048 env steps an iteration, long enough that the signal lands in a known one.
    const STEPS: u64 = 30 * 2048;
    let mut child = spawn_quiet(&train_args(&run, STEPS, 64));
    wait_for_rows(&mut child, &run, 3);
    send(&child, "TERM");
    let at_signal = metric_iterations(&run).len() as u64;
    let out = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(143), "{err}");
    assert!(err.contains("SIGTERM received"), "{err}");
    assert!(err.contains("stopped at the end of iteration"), "{err}");
    assert!(!err.contains("error:"), "{err}");
    assert!(!run.join("summary.json").exists(), "stopped before the end");
    let rows = metric_iterations(&run);
    let last = *rows.last().unwrap();
    assert_eq!(rows, (1..=last).collect::<Vec<_>>());
    // The iteration under way when the signal came (at most one more) is the checkpoint.
    assert!(
        last == at_signal || last == at_signal + 1,
        "{at_signal} rows at the signal, {last} after"
    );
    assert!(last * 2048 < STEPS, "stopped early, not at the budget");
    assert_eq!(
        latest_checkpoint(&run),
        last,
        "the checkpoint is the stop's"
    );
    assert!(err.contains(&format!("iteration {last} ")), "{err}");

    let out = Command::new(env!("CARGO_BIN_EXE_zoo"))
        .args(["train", "--resume", s(&run)])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    let summary: serde_json::Value =
        serde_json::from_slice(&std::fs::read(run.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["env_steps"], STEPS);
    assert_eq!(
        metric_iterations(&run),
        (1..=STEPS / 2048).collect::<Vec<_>>()
    );
}

/// A second signal ends the run at once (killed by that signal), without writing another
/// checkpoint; a long iteration (512 envs x 64 steps) makes sure it is still under way.
#[test]
fn a_second_signal_stops_at_once() {
    let dir = tempfile::tempdir().unwrap();
    let run = dir.path().join("run");
    let mut child = spawn_quiet(&long_iteration_args(&run));
    wait_for_rows(&mut child, &run, 1);
    send(&child, "INT");
    std::thread::sleep(Duration::from_millis(50));
    send(&child, "INT");
    let out = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.signal(), Some(2), "killed by SIGINT: {err}");
    assert!(err.contains("SIGINT received again"), "{err}");
    assert!(
        !run.join("checkpoints/latest").exists(),
        "no checkpoint was written"
    );
}

/// A PBT member stopped by SIGINT exits with 130 after a checkpoint; its same command line
/// resumes it, and its records and metrics continue in sequence.
#[test]
fn sigint_stops_a_pbt_member_and_its_command_line_resumes_it() {
    let dir = tempfile::tempdir().unwrap();
    let ws = dir.path().join("ws");
    let args: Vec<String> = [
        "train",
        "--algo",
        "ppo",
        "--env",
        "cartpole",
        "--steps",
        "20480",
        "--seed",
        "6",
        "--pbt-workspace",
        s(&ws),
        "--pbt-member",
        "0",
        "--set",
        "train.threads=1",
        "--set",
        "train.eval_episodes=3",
        "--set",
        "pbt.population=1",
        "--set",
        "pbt.interval_steps=2048",
        "--set",
        "pbt.min_episodes=1",
    ]
    .iter()
    .map(ToString::to_string)
    .collect();
    let mut child = spawn_quiet(&args);
    let run = member_run_dir(&ws, 0);
    // After its first PBT record (2048 env steps = iteration 8), a few iterations more.
    wait_for_rows(&mut child, &run, 11);
    send(&child, "INT");
    let out = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(130), "{err}");
    let stopped_at = latest_checkpoint(&run);
    assert_eq!(metric_iterations(&run).last(), Some(&stopped_at));
    assert!(stopped_at * 256 < 20480);

    let out = Command::new(env!("CARGO_BIN_EXE_zoo"))
        .args(&args)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    assert!(err.contains("resumed at PBT iteration"), "{err}");
    assert_eq!(
        metric_iterations(&run),
        (1..=20480 / 256).collect::<Vec<_>>()
    );
    let mut warnings = Vec::new();
    let its: Vec<u64> = all_records(&ws, 0, &mut warnings)
        .iter()
        .map(|r| r.iteration)
        .collect();
    assert!(warnings.is_empty(), "{warnings:?}");
    assert_eq!(its, (1..=10).collect::<Vec<_>>());
}

/// SIGTERM to the `zoo pbt` supervisor alone reaches its members: each stops after a checkpoint
/// and is not restarted, none is left running, and the supervisor exits 143. Before that, it logs
/// each member's progress (`--progress-s 1`).
#[test]
fn sigterm_to_the_pbt_supervisor_stops_its_members() {
    let dir = tempfile::tempdir().unwrap();
    let ws = dir.path().join("ws");
    let mut sup = spawn_quiet(&[
        "pbt",
        "--algo",
        "ppo",
        "--env",
        "cartpole",
        "--population",
        "2",
        "--workspace",
        s(&ws),
        "--steps",
        "100000000",
        "--set",
        "train.threads=1",
        "--set",
        "pbt.interval_steps=2048",
        "--progress-s",
        "1",
    ]);
    for k in 0..2 {
        wait_for_rows(&mut sup, &member_run_dir(&ws, k), 2);
    }
    // Progress lines for both members in pbt.log: `member K: N/100000000 env steps (0 %), R env
    // steps/s, ETA ...`.
    let progressed = |k: usize| {
        std::fs::read_to_string(ws.join("pbt.log")).is_ok_and(|log| {
            log.lines().any(|l| {
                l.split_once(&format!("member {k}: "))
                    .is_some_and(|(_, r)| {
                        r.contains("/100000000 env steps (") && r.contains("ETA ")
                    })
            })
        })
    };
    let t0 = Instant::now();
    while !progressed(0) || !progressed(1) {
        assert!(
            sup.try_wait().unwrap().is_none(),
            "the supervisor ended early"
        );
        assert!(
            t0.elapsed() < Duration::from_secs(120),
            "no progress lines in 120 s: {:?}",
            std::fs::read_to_string(ws.join("pbt.log"))
        );
        std::thread::sleep(Duration::from_millis(100));
    }
    send(&sup, "TERM");
    let t0 = Instant::now();
    let status = loop {
        if let Some(st) = sup.try_wait().unwrap() {
            break st;
        }
        assert!(
            t0.elapsed() < Duration::from_secs(120),
            "the supervisor did not stop after SIGTERM"
        );
        std::thread::sleep(Duration::from_millis(20));
    };
    let log = std::fs::read_to_string(ws.join("pbt.log")).unwrap();
    assert_eq!(status.code(), Some(143), "{log}");
    for k in 0..2 {
        assert!(
            log.contains(&format!("member {k}: stop request passed on")),
            "{log}"
        );
        assert!(
            log.contains(&format!("member {k}: stopped by a signal")),
            "{log}"
        );
        let run = member_run_dir(&ws, k);
        assert_eq!(
            metric_iterations(&run).last(),
            Some(&latest_checkpoint(&run))
        );
        let pid = log
            .lines()
            .find_map(|l| {
                l.split_once(&format!("member {k}: stop request passed on (pid "))
                    .and_then(|(_, r)| r.split(')').next())
            })
            .unwrap_or_else(|| panic!("{log}"));
        assert!(
            !Path::new(&format!("/proc/{pid}")).exists(),
            "member {k} (pid {pid}) still running"
        );
    }
    assert!(!log.contains("restart 1 of"), "{log}");
}

/// A supervisor's stop request (SIGUSR1, what zoo compare and zoo pbt pass on) never escalates:
/// a run that got SIGTERM itself and then the request, or the request and then SIGTERM, still
/// stops once, after a checkpoint, with exit code 143.
#[test]
fn a_passed_on_stop_request_does_not_escalate() {
    for order in [["TERM", "USR1"], ["USR1", "TERM"]] {
        let dir = tempfile::tempdir().unwrap();
        let run = dir.path().join("run");
        let mut child = spawn_quiet(&long_iteration_args(&run));
        wait_for_rows(&mut child, &run, 1);
        send(&child, order[0]);
        std::thread::sleep(Duration::from_millis(50));
        send(&child, order[1]);
        let out = child.wait_with_output().unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(143), "{order:?}: {err}");
        assert!(!err.contains("received again"), "{order:?}: {err}");
        assert!(
            err.contains("stopped at the end of iteration"),
            "{order:?}: {err}"
        );
        assert_eq!(
            metric_iterations(&run).last(),
            Some(&latest_checkpoint(&run)),
            "{order:?}"
        );
    }
}

//! Population-based training through the `zoo` binary: a population that rescues a crippled
//! member, a member killed with SIGKILL and restarted, bad input, and corrupt records.
//! Run in release: `cargo test --release --test pbt`.

use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};
use zoo_core::checkpoint::read_arrays;
use zoo_core::pbt::{Record, all_records, member_run_dir, read_history};

mod common;
use common::{metric_iterations, s, zoo};

/// Small CartPole members: the preset's network and 8 envs x 32 steps, one thread.
const SMALL: &[&str] = &[
    "--set",
    "train.threads=1",
    "--set",
    "train.eval_episodes=5",
    "--set",
    "pbt.interval_steps=2048",
    "--set",
    "pbt.start_after_steps=2048",
    "--set",
    "pbt.initial_delay_steps=4096",
    "--set",
    "pbt.min_episodes=5",
    "--set",
    "pbt.objective_episodes=20",
    "--set",
    "pbt.bottom_fraction=0.25",
    "--set",
    "pbt.mutate.epochs.max=32",
];

/// Every file under `dir` that is not a temporary (`.name.tmp.PID`, `.tmp-*` folders) parses:
/// JSON files, JSON-lines files, TOML files and zoo array files.
fn check_all_files_parse(dir: &Path) -> usize {
    let mut n = 0;
    for e in std::fs::read_dir(dir).unwrap() {
        let e = e.unwrap();
        let p = e.path();
        let name = e.file_name().to_string_lossy().into_owned();
        if name.starts_with('.') {
            continue; // a temporary that a kill left behind: never read as a record
        }
        if p.is_dir() {
            n += check_all_files_parse(&p);
            continue;
        }
        let bytes = std::fs::read(&p).unwrap();
        match p.extension().and_then(|x| x.to_str()) {
            Some("json") => {
                serde_json::from_slice::<serde_json::Value>(&bytes)
                    .unwrap_or_else(|e| panic!("{}: {e}", p.display()));
            }
            Some("jsonl") => {
                for l in String::from_utf8(bytes).unwrap().lines() {
                    serde_json::from_str::<serde_json::Value>(l)
                        .unwrap_or_else(|e| panic!("{}: {e}", p.display()));
                }
            }
            Some("toml") => {
                String::from_utf8(bytes)
                    .unwrap()
                    .parse::<toml::Table>()
                    .unwrap_or_else(|e| panic!("{}: {e}", p.display()));
            }
            Some("bin") if name == "weights.bin" => {
                read_arrays(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
            }
            _ => {}
        }
        n += 1;
    }
    n
}

fn records(ws: &Path, k: usize) -> Vec<Record> {
    let mut w = Vec::new();
    let r = all_records(ws, k, &mut w);
    assert!(w.is_empty(), "{w:?}");
    r
}

/// Four CartPole members, member 3 crippled with lr 0: it is replaced by a leader's weights and
/// its objective recovers; the report lists the population.
#[test]
fn crippled_member_is_rescued_by_a_leader() {
    let dir = tempfile::tempdir().unwrap();
    let ws = dir.path().join("ws");
    let mut args = vec![
        "pbt",
        "--algo",
        "ppo",
        "--env",
        "cartpole",
        "--population",
        "4",
        "--workers",
        "4",
        "--steps",
        "24576",
        "--seed",
        "3",
        "--workspace",
        s(&ws),
        "--member-set",
        "3:ppo.lr=0",
        "--member-set",
        "3:ppo.lr_schedule=\"constant\"",
        "--set",
        "pbt.mutate_at_start=false",
    ];
    args.extend_from_slice(SMALL);
    let t0 = Instant::now();
    let (code, out, err) = zoo(&args);
    assert_eq!(code, 0, "{out}\n{err}");
    eprintln!("population ran in {:.1} s", t0.elapsed().as_secs_f64());
    let crippled = records(&ws, 3);
    assert!(crippled.len() >= 5, "{crippled:?}");
    let history = read_history(&ws, 3).unwrap();
    let first = history
        .iter()
        .find(|e| e.kind == "replaced")
        .unwrap_or_else(|| panic!("member 3 was never replaced: {history:?}"));
    let source = first.source.unwrap();
    assert!(source < 3, "{first:?}");
    // Before its first replacement the crippled member never learned: its lr was 0.
    let before: Vec<&Record> = crippled
        .iter()
        .filter(|r| r.iteration <= first.iteration)
        .collect();
    assert!(
        before.iter().all(|r| r.hyperparams["lr"] == 0.0),
        "{before:?}"
    );
    let stuck = before.iter().map(|r| r.objective).fold(f64::MIN, f64::max);
    let last = crippled.last().unwrap();
    assert!(
        last.objective > 2.0 * stuck && last.objective > 60.0,
        "did not recover: stuck at {stuck:.1}, last {:.1} ({crippled:?})",
        last.objective
    );
    assert!(last.replacements >= 1);
    // While crippled it was never anyone's leader (once rescued it may be), and every member
    // finished its budget.
    for k in 0..4 {
        let h = read_history(&ws, k).unwrap();
        assert!(
            h.iter()
                .all(|e| e.source != Some(3) || e.env_steps > first.env_steps),
            "{k}: {h:?}"
        );
        assert!(member_run_dir(&ws, k).join("summary.json").exists());
    }
    assert!(check_all_files_parse(&ws) > 20);
    let (code, out, err) = zoo(&["pbt", "--report", s(&ws)]);
    assert_eq!(code, 0, "{err}");
    let lines: Vec<&str> = out.lines().collect();
    assert!(
        lines[0].contains("member") && lines[0].contains("objective"),
        "{out}"
    );
    assert!(
        lines
            .iter()
            .filter(|l| l.starts_with(char::is_numeric))
            .count()
            == 4,
        "{out}"
    );
    let csv = std::fs::read_to_string(ws.join("report.csv")).unwrap();
    assert_eq!(csv.lines().count(), 5, "{csv}");
    assert!(csv.lines().next().unwrap().contains("lr"), "{csv}");
    let series = std::fs::read_to_string(ws.join("objectives.csv")).unwrap();
    assert!(series.lines().count() > 4 * 5, "{series}");
    for ext in ["png", "svg"] {
        let plot = ws.join(format!("objectives.{ext}"));
        assert!(
            std::fs::metadata(&plot).unwrap().len() > 1000,
            "{}",
            plot.display()
        );
    }
    let (best, run) = zoo::pbt::best_member(&ws).unwrap();
    assert!(best < 4 && run.ends_with("run"), "{best} {}", run.display());
}

/// A member killed with SIGKILL after its first record resumes from its checkpoint when started
/// again with the same command line, and no file of the workspace is ever half-written.
#[test]
fn killed_member_resumes_from_its_checkpoint() {
    let dir = tempfile::tempdir().unwrap();
    let ws = dir.path().join("ws");
    let mut args: Vec<String> = [
        "train",
        "--algo",
        "ppo",
        "--env",
        "cartpole",
        "--steps",
        "40960",
        "--seed",
        "5",
        "--quiet",
        "--pbt-workspace",
        s(&ws),
        "--pbt-member",
        "0",
        "--set",
        "pbt.population=1",
    ]
    .iter()
    .map(ToString::to_string)
    .collect();
    args.extend(SMALL.iter().map(ToString::to_string));
    let mut child = Command::new(env!("CARGO_BIN_EXE_zoo"))
        .args(&args)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let run = member_run_dir(&ws, 0);
    let t0 = Instant::now();
    // Wait for its second record (the first one forces a run checkpoint too), then kill -9.
    loop {
        if ws.join("0/records/000002.json").exists() {
            break;
        }
        assert!(
            child.try_wait().unwrap().is_none(),
            "the member finished before it could be killed"
        );
        assert!(t0.elapsed() < Duration::from_secs(120), "no record written");
        std::thread::sleep(Duration::from_millis(20));
    }
    child.kill().unwrap(); // SIGKILL
    let status = child.wait().unwrap();
    assert!(!status.success());
    assert!(!run.join("summary.json").exists(), "killed before the end");
    check_all_files_parse(&ws);
    let before = records(&ws, 0);
    let latest = std::fs::read_to_string(run.join("checkpoints/latest")).unwrap();
    // The same command line resumes it.
    let out = Command::new(env!("CARGO_BIN_EXE_zoo"))
        .args(args.iter().filter(|a| *a != "--quiet"))
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    assert!(err.contains("resuming"), "{err}");
    assert!(err.contains("resumed at PBT iteration"), "{err}");
    let summary: serde_json::Value =
        serde_json::from_slice(&std::fs::read(run.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["env_steps"], 40960);
    // metrics.csv continues from the checkpoint: each iteration once, in order.
    let iters = metric_iterations(&run);
    assert_eq!(iters, (1..=iters.len() as u64).collect::<Vec<_>>());
    assert_eq!(iters.len(), 40960 / 256);
    let after = records(&ws, 0);
    assert!(after.len() > before.len());
    let its: Vec<u64> = after.iter().map(|r| r.iteration).collect();
    assert_eq!(its, (1..=its.len() as u64).collect::<Vec<_>>(), "{its:?}");
    let resumed_at: u64 = latest.trim().trim_start_matches("iter-").parse().unwrap();
    assert!(
        resumed_at >= 8,
        "the first PBT iteration forced a checkpoint: {latest}"
    );
    check_all_files_parse(&ws);
}

/// `zoo pbt` notices a member killed with SIGKILL mid-run, restarts it from its last checkpoint,
/// and the population still finishes every budget.
#[test]
fn supervisor_restarts_a_member_killed_mid_run() {
    let dir = tempfile::tempdir().unwrap();
    let ws = dir.path().join("ws");
    let mut args: Vec<String> = [
        "pbt",
        "--algo",
        "ppo",
        "--env",
        "cartpole",
        "--population",
        "2",
        "--workers",
        "2",
        "--steps",
        "40960",
        "--seed",
        "7",
        "--quiet",
        "--workspace",
        s(&ws),
    ]
    .iter()
    .map(ToString::to_string)
    .collect();
    args.extend(SMALL.iter().map(ToString::to_string));
    let mut sup = Command::new(env!("CARGO_BIN_EXE_zoo"))
        .args(&args)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let t0 = Instant::now();
    // Member 1's pid from the supervisor's log, once it has written its second record.
    let pid = loop {
        assert!(
            t0.elapsed() < Duration::from_secs(120),
            "member 1 never got going"
        );
        assert!(
            sup.try_wait().unwrap().is_none(),
            "finished before the kill"
        );
        let log = std::fs::read_to_string(ws.join("pbt.log")).unwrap_or_default();
        let pid = log
            .lines()
            .find_map(|l| l.split("member 1: started (pid ").nth(1))
            .and_then(|rest| rest.split(',').next())
            .map(str::to_string);
        if let Some(pid) = pid
            && ws.join("1/records/000002.json").exists()
        {
            break pid;
        }
        std::thread::sleep(Duration::from_millis(20));
    };
    let killed = Command::new("kill").args(["-9", &pid]).status().unwrap();
    assert!(killed.success());
    let out = sup.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    let log = std::fs::read_to_string(ws.join("pbt.log")).unwrap();
    assert!(
        log.contains("member 1: exited abnormally") && log.contains("restart 1 of 3"),
        "{log}"
    );
    assert!(log.contains("resuming its last checkpoint"), "{log}");
    for k in 0..2 {
        let run = member_run_dir(&ws, k);
        let summary: serde_json::Value =
            serde_json::from_slice(&std::fs::read(run.join("summary.json")).unwrap()).unwrap();
        assert_eq!(summary["env_steps"], 40960, "member {k}");
        let iters = metric_iterations(&run);
        assert_eq!(iters, (1..=40960 / 256).collect::<Vec<u64>>(), "member {k}");
    }
    check_all_files_parse(&ws);
}

/// Bad `[pbt]` keys, unknown mutable hyperparameters, bad objectives and a bad `--progress-s` exit
/// with code 2 naming the key, before anything runs.
#[test]
fn bad_pbt_input_exits_with_code_2() {
    let dir = tempfile::tempdir().unwrap();
    let ws = dir.path().join("ws");
    let base = [
        "pbt",
        "--algo",
        "ppo",
        "--env",
        "cartpole",
        "--population",
        "2",
        "--workspace",
        s(&ws),
    ];
    for (set, want) in [
        ("pbt.intervall=5", "pbt.intervall"),
        ("pbt.mutate.momentum.rule=\"scale\"", "momentum"),
        ("pbt.objective=\"info:success\"", "pbt.objective"),
        ("pbt.top_fraction=2.0", "pbt.top_fraction"),
    ] {
        let mut a = base.to_vec();
        a.extend(["--set", set]);
        let (code, _, err) = zoo(&a);
        assert_eq!(code, 2, "{set}: {err}");
        assert!(err.contains(want), "{set}: {err}");
    }
    let mut a = base.to_vec();
    a.extend(["--member-set", "5:ppo.lr=0"]);
    let (code, _, err) = zoo(&a);
    assert_eq!(code, 2, "{err}");
    for p in ["-1", "nan", "1e300"] {
        let mut a = base.to_vec();
        a.extend(["--progress-s", p]);
        let (code, _, err) = zoo(&a);
        assert_eq!(code, 2, "{p}: {err}");
        assert!(err.contains("--progress-s"), "{p}: {err}");
    }
    assert!(!ws.join("0").exists(), "nothing started");
    // `zoo train` without --pbt-workspace knows no [pbt] section.
    let (code, _, err) = zoo(&[
        "train",
        "--algo",
        "ppo",
        "--env",
        "cartpole",
        "--set",
        "pbt.interval_steps=5",
        "--out",
        s(&dir.path().join("r")),
    ]);
    assert_eq!(code, 2, "{err}");
    // A report of a folder that is not there is an input error too.
    let (code, _, _) = zoo(&["pbt", "--report", s(&dir.path().join("nope"))]);
    assert_eq!(code, 2);
}

/// A member whose population has corrupt and missing records warns and keeps training.
#[test]
fn corrupt_records_of_others_are_skipped_with_a_warning() {
    let dir = tempfile::tempdir().unwrap();
    let ws = dir.path().join("ws");
    // Member 1: a corrupt record; members 2 and 3: records whose checkpoints do not exist and that
    // beat member 0 (so it would take one of them); member 4: nothing at all.
    std::fs::create_dir_all(ws.join("1/records")).unwrap();
    std::fs::write(ws.join("1/records/000001.json"), b"{\"member\": 1, \"itera").unwrap();
    let ghost = Record {
        member: 2,
        iteration: 1,
        env_steps: 2048,
        objective: 1e6,
        hyperparams: [("lr".to_string(), 1e-3)].into_iter().collect(),
        checkpoint: "2/checkpoints/iter-000001".into(),
        replacements: 0,
        time_s: 0.0,
    };
    for it in 1..=20 {
        for (member, objective) in [(2, 1e6), (3, 1e5)] {
            zoo_core::pbt::write_record(
                &ws,
                &Record {
                    member,
                    iteration: it,
                    objective,
                    checkpoint: format!("{member}/checkpoints/iter-{it:06}"),
                    ..ghost.clone()
                },
            )
            .unwrap();
        }
    }
    let out = Command::new(env!("CARGO_BIN_EXE_zoo"))
        .args([
            "train",
            "--algo",
            "ppo",
            "--env",
            "cartpole",
            "--steps",
            "12288",
            "--seed",
            "2",
            "--pbt-workspace",
            s(&ws),
            "--pbt-member",
            "0",
        ])
        // The shared small settings first, so this test's own [pbt] values win.
        .args(SMALL)
        .args([
            "--set",
            "pbt.population=5",
            "--set",
            "pbt.bottom_fraction=1.0",
            "--set",
            "pbt.std_threshold=0",
            "--set",
            "pbt.relative_threshold=0",
        ])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    assert!(
        err.contains("warning") && err.contains("000001.json"),
        "the corrupt record is named: {err}"
    );
    assert!(
        err.contains("not replaced by member"),
        "the vanished checkpoint is skipped: {err}"
    );
    let h = read_history(&ws, 0).unwrap();
    assert!(h.iter().all(|e| e.kind != "replaced"), "{h:?}");
    assert!(member_run_dir(&ws, 0).join("summary.json").exists());
}

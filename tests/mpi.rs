//! One training run over MPI (DD-PPO, cargo feature `mpi`): `mpirun --oversubscribe -np 2 zoo
//! train ...` on Debian's OpenMPI (`scripts/setup.sh --mpi`). Without the feature this file
//! compiles to nothing. Run: `cargo test --release --features mpi --test mpi`.
#![cfg(feature = "mpi")]

use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

mod common;
use common::{metric_iterations, s};

/// `mpirun --oversubscribe -np N zoo ARGS` (allowed as root, as CI runs).
fn mpirun(n: usize, args: &[&str]) -> Command {
    let mut c = Command::new("mpirun");
    c.args([
        "--oversubscribe",
        "-np",
        &n.to_string(),
        env!("CARGO_BIN_EXE_zoo"),
    ])
    .args(args)
    .env("OMPI_ALLOW_RUN_AS_ROOT", "1")
    .env("OMPI_ALLOW_RUN_AS_ROOT_CONFIRM", "1")
    .current_dir(env!("CARGO_MANIFEST_DIR"));
    c
}

fn text(o: &Output) -> String {
    format!(
        "{}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    )
}

/// The `rank R of N: parameters fnv1a64 H` lines: (R, H), sorted by rank.
fn fingerprints(out: &str) -> Vec<(usize, String)> {
    let mut v: Vec<(usize, String)> = out
        .lines()
        .filter_map(|l| {
            let rest = l.strip_prefix("rank ")?;
            let (r, rest) = rest.split_once(" of ")?;
            let h = rest.split_once(": parameters fnv1a64 ")?.1;
            Some((r.parse().ok()?, h.trim().to_string()))
        })
        .collect();
    v.sort();
    v
}

/// Asserts that every one of `n` ranks printed the same parameter fingerprint.
fn assert_identical(out: &str, n: usize) {
    let f = fingerprints(out);
    assert_eq!(
        f.iter().map(|x| x.0).collect::<Vec<_>>(),
        (0..n).collect::<Vec<_>>(),
        "{out}"
    );
    assert!(f.iter().all(|x| x.1 == f[0].1), "{f:?}\n{out}");
}

const SMALL: [&str; 9] = [
    "train",
    "--algo",
    "ppo",
    "--env",
    "cartpole",
    "--set",
    "train.deterministic=true",
    "--set",
    "train.checkpoint_every=2",
];

/// Two ranks train one run: the same parameters on both, bit for bit (the run checks it and each
/// rank prints its fingerprint); rank 0 alone writes, with both ranks' env states in every
/// checkpoint; the env steps count both ranks'. A resume with another world size is refused
/// (exit 2); with the same it goes on, identical again.
#[test]
fn two_ranks_train_one_run_with_identical_parameters() {
    let dir = tempfile::tempdir().unwrap();
    let run = dir.path().join("run");
    let mut args = SMALL.to_vec();
    args.extend(["--steps", "4096", "--quiet", "--out", s(&run)]);
    let o = mpirun(2, &args).output().unwrap();
    let out = text(&o);
    assert!(o.status.success(), "{out}");
    assert_identical(&out, 2);
    // CartPole's preset: 8 envs x 32 steps per rank and iteration, 512 over both.
    let summary: serde_json::Value =
        serde_json::from_slice(&std::fs::read(run.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["env_steps"], 4096, "{summary}");
    assert_eq!(metric_iterations(&run), (1..=8).collect::<Vec<u64>>());
    let ckpt = run.join("checkpoints/iter-00000008");
    for f in [
        "envs.bin",
        "envs-rank1.bin",
        "trainer.json",
        "algo/weights.bin",
    ] {
        assert!(ckpt.join(f).exists(), "{f}");
    }
    assert_ne!(
        std::fs::read(ckpt.join("envs.bin")).unwrap(),
        std::fs::read(ckpt.join("envs-rank1.bin")).unwrap(),
        "the ranks stepped the same envs"
    );
    let trainer: serde_json::Value =
        serde_json::from_slice(&std::fs::read(ckpt.join("trainer.json")).unwrap()).unwrap();
    assert_eq!(trainer["world_size"], 2);

    let resume = [
        "train",
        "--resume",
        s(&run),
        "--set",
        "train.steps=6144",
        "--quiet",
    ];
    let o = Command::new(env!("CARGO_BIN_EXE_zoo"))
        .args(resume)
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(
        text(&o).contains("written by a run over 2 process(es)") && text(&o).contains("not 1"),
        "{}",
        text(&o)
    );
    let o = mpirun(3, &resume).output().unwrap();
    assert!(!o.status.success(), "{}", text(&o));
    assert!(text(&o).contains("not 3"), "{}", text(&o));
    let o = mpirun(2, &resume).output().unwrap();
    assert!(o.status.success(), "{}", text(&o));
    assert_identical(&text(&o), 2);
    assert_eq!(metric_iterations(&run), (1..=12).collect::<Vec<u64>>());
}

/// HAPPO and MAPPO over two ranks: the same parameters on both (actors, critic, optimiser
/// states, normalisers), HAPPO's agent order agreeing across the ranks.
#[test]
fn happo_and_mappo_over_two_ranks_end_identical() {
    let dir = tempfile::tempdir().unwrap();
    for algo in ["happo", "mappo"] {
        let run = dir.path().join(algo);
        let (h, m, hid) = (
            format!("{algo}.horizon=16"),
            format!("{algo}.minibatch_size=32"),
            format!("{algo}.hidden=[32, 32]"),
        );
        let args = [
            "train",
            "--algo",
            algo,
            "--env",
            "bimanual-catch",
            "--steps",
            "512",
            "--set",
            "train.num_envs=4",
            "--set",
            "train.eval_episodes=2",
            "--set",
            &h,
            "--set",
            &m,
            "--set",
            &hid,
            "--quiet",
            "--out",
            s(&run),
        ];
        let o = mpirun(2, &args).output().unwrap();
        assert!(o.status.success(), "{algo}: {}", text(&o));
        assert_identical(&text(&o), 2);
    }
}

/// The pid of rank `rank`'s zoo process training into `run`.
fn rank_pid(run: &Path, rank: usize) -> Option<u32> {
    let needle = format!("OMPI_COMM_WORLD_RANK={rank}\0");
    std::fs::read_dir("/proc").ok()?.find_map(|e| {
        let pid: u32 = e.ok()?.file_name().to_str()?.parse().ok()?;
        let cmd = std::fs::read(format!("/proc/{pid}/cmdline")).ok()?;
        let env = std::fs::read(format!("/proc/{pid}/environ")).ok()?;
        let has = |hay: &[u8], n: &[u8]| hay.windows(n.len()).any(|w| w == n);
        (has(&cmd, s(run).as_bytes()) && has(&env, needle.as_bytes())).then_some(pid)
    })
}

/// A rank killed with SIGKILL ends the whole job with an error that names it; the last
/// checkpoint (written by rank 0 with both ranks' state) resumes on two ranks.
#[test]
fn a_killed_rank_ends_the_job_and_its_last_checkpoint_resumes() {
    let dir = tempfile::tempdir().unwrap();
    let run = dir.path().join("run");
    let mut args = SMALL.to_vec();
    args.extend(["--steps", "100000000", "--quiet", "--out", s(&run)]);
    let job = mpirun(2, &args)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let t0 = Instant::now();
    let latest = run.join("checkpoints/latest");
    let pid = loop {
        assert!(t0.elapsed() < Duration::from_secs(60), "no checkpoint");
        if latest.exists()
            && let Some(p) = rank_pid(&run, 1)
        {
            break p;
        }
        std::thread::sleep(Duration::from_millis(100));
    };
    let killed = Command::new("kill").args(["-9", &pid.to_string()]).status();
    assert!(killed.unwrap().success());
    let o = job.wait_with_output().unwrap();
    let out = text(&o);
    eprintln!("mpirun after rank 1 was killed: {}\n{out}", o.status);
    assert!(!o.status.success(), "{out}");
    assert!(
        out.contains("rank 1") && out.contains("signal 9"),
        "mpirun's error does not name the killed rank: {out}"
    );
    let at: PathBuf = std::fs::read_link(&latest)
        .or_else(|_| std::fs::read_to_string(&latest).map(|t| PathBuf::from(t.trim())))
        .unwrap();
    let trainer: serde_json::Value = serde_json::from_slice(
        &std::fs::read(run.join("checkpoints").join(&at).join("trainer.json")).unwrap(),
    )
    .unwrap();
    let steps = trainer["env_steps"].as_u64().unwrap();
    let more = format!("train.steps={}", steps + 1024);
    let o = mpirun(
        2,
        &["train", "--resume", s(&run), "--set", &more, "--quiet"],
    )
    .output()
    .unwrap();
    assert!(o.status.success(), "{}", text(&o));
    assert_identical(&text(&o), 2);
}

/// A run over two ranks stopped and resumed ends with the parameters of the same run made in one
/// go, bit for bit: every rank's env state and its own action-sampling stream
/// (`algo-rank1.bin`) are in the checkpoint it resumes from. (A constant learning rate, so that
/// the shorter first budget does not change the schedule.)
#[test]
fn a_resumed_run_over_two_ranks_equals_a_straight_one() {
    let dir = tempfile::tempdir().unwrap();
    let (straight, resumed) = (dir.path().join("straight"), dir.path().join("resumed"));
    let mut args = SMALL.to_vec();
    args.extend(["--set", "ppo.lr_schedule=constant", "--quiet"]);
    let run = |extra: &[&str]| {
        let mut a = args.clone();
        a.extend(extra);
        let o = mpirun(2, &a).output().unwrap();
        assert!(o.status.success(), "{}", text(&o));
        assert_identical(&text(&o), 2);
        fingerprints(&text(&o))[0].1.clone()
    };
    let whole = run(&["--steps", "6144", "--out", s(&straight)]);
    run(&["--steps", "4096", "--out", s(&resumed)]);
    let ckpt = resumed.join("checkpoints/iter-00000008");
    assert!(ckpt.join("algo-rank1.bin").exists());
    let o = mpirun(
        2,
        &[
            "train",
            "--resume",
            s(&resumed),
            "--set",
            "train.steps=6144",
            "--quiet",
        ],
    )
    .output()
    .unwrap();
    assert!(o.status.success(), "{}", text(&o));
    assert_identical(&text(&o), 2);
    assert_eq!(
        fingerprints(&text(&o))[0].1,
        whole,
        "the resumed run's parameters differ from the straight run's"
    );
    assert_eq!(metric_iterations(&resumed), (1..=12).collect::<Vec<u64>>());
}

/// A PBT member can be an MPI job: member 0 of a population of three trains over two ranks
/// (`mpirun -np 2 zoo train --pbt-workspace W --pbt-member 0`) beside members 1 and 2, each in
/// one process (PBT decides once it has records of more than two members). Member 0 is crippled
/// (learning rate 0), so PBT replaces it with another member's weights and hyperparameters. Its PBT hook runs on rank 0; the replacement (and its start mutation) reach
/// rank 1, so both ranks end with the same parameters, which differ from what they started with.
#[test]
fn a_pbt_member_over_two_ranks_keeps_its_ranks_identical() {
    let dir = tempfile::tempdir().unwrap();
    let ws = dir.path().join("ws");
    let member = |k: usize| -> Vec<String> {
        [
            "train",
            "--algo",
            "ppo",
            "--env",
            "cartpole",
            "--steps",
            "12288",
            "--seed",
            &(7 + k).to_string(),
            "--quiet",
            "--pbt-workspace",
            s(&ws),
            "--pbt-member",
            &k.to_string(),
            "--set",
            "pbt.population=3",
            "--set",
            "train.threads=1",
            "--set",
            "train.eval_episodes=2",
            "--set",
            "pbt.interval_steps=2048",
            "--set",
            "pbt.start_after_steps=2048",
            "--set",
            "pbt.initial_delay_steps=2048",
            "--set",
            "pbt.min_episodes=2",
            "--set",
            "pbt.bottom_fraction=0.25",
        ]
        .iter()
        .map(ToString::to_string)
        .collect()
    };
    let mut args0 = member(0);
    args0.extend(
        ["--set", "ppo.lr=0", "--set", "ppo.lr_schedule=\"constant\""]
            .iter()
            .map(ToString::to_string),
    );
    let job = mpirun(2, &args0.iter().map(String::as_str).collect::<Vec<_>>())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let others: Vec<_> = (1..=2)
        .map(|k| {
            Command::new(env!("CARGO_BIN_EXE_zoo"))
                .args(member(k))
                .stdout(Stdio::piped())
                .stderr(Stdio::piped())
                .spawn()
                .unwrap()
        })
        .collect();
    for (k, c) in others.into_iter().enumerate() {
        let o = c.wait_with_output().unwrap();
        assert!(o.status.success(), "member {}: {}", k + 1, text(&o));
    }
    let o = job.wait_with_output().unwrap();
    let out = text(&o);
    assert!(o.status.success(), "member 0 over two ranks: {out}");
    assert_identical(&out, 2);
    let history = zoo_core::pbt::read_history(&ws, 0).unwrap();
    assert!(
        history
            .iter()
            .any(|e| e.kind == "replaced" && matches!(e.source, Some(1 | 2))),
        "member 0 was never replaced: {history:?}"
    );
}

/// 2 ranks x 8 envs (minibatch 128 each) learn CartPole like 1 process x 16 envs (minibatch
/// 256): the same samples per update, the gradients averaged over the ranks. PPO's CartPole
/// preset (rl-baselines3-zoo's settings, 100k env steps), seeds 1-5 each; every run's final
/// deterministic evaluation (20 episodes) must reach at least 475. Ten CartPole runs take about
/// 2.5 minutes on two cores; CI runs them with the rest of this file.
#[test]
fn two_ranks_learn_cartpole_like_one_process_with_twice_the_envs() {
    let dir = tempfile::tempdir().unwrap();
    let mut failures = Vec::new();
    for seed in 1..=5 {
        for (np, envs, minibatch) in [(1, 16, 256), (2, 8, 128)] {
            let run = dir.path().join(format!("np{np}-s{seed}"));
            let (e, m, sd) = (
                format!("train.num_envs={envs}"),
                format!("ppo.minibatch_size={minibatch}"),
                seed.to_string(),
            );
            let args = [
                "train",
                "--algo",
                "ppo",
                "--env",
                "cartpole",
                "--seed",
                &sd,
                "--set",
                &e,
                "--set",
                &m,
                "--set",
                "train.threads=1",
                "--set",
                "train.eval_episodes=20",
                "--quiet",
                "--out",
                s(&run),
            ];
            let o = if np == 1 {
                Command::new(env!("CARGO_BIN_EXE_zoo"))
                    .args(args)
                    .output()
                    .unwrap()
            } else {
                mpirun(np, &args).output().unwrap()
            };
            assert!(o.status.success(), "{}", text(&o));
            let summary: serde_json::Value =
                serde_json::from_slice(&std::fs::read(run.join("summary.json")).unwrap()).unwrap();
            let ret = summary["eval_return_mean"].as_f64().unwrap();
            eprintln!("{np} process(es) x {envs} envs, seed {seed}: eval return {ret:.1}");
            if ret < 475.0 {
                failures.push(format!("np {np} seed {seed}: {ret:.1}"));
            }
        }
    }
    assert!(failures.is_empty(), "below 475: {failures:?}");
}

/// Kills the busy loop it holds when dropped.
struct Hog(std::process::Child);
impl Drop for Hog {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

/// DD-PPO's preemption of stragglers (`sync_frac`), for PPO, HAPPO and MAPPO: rank 0 has core 0
/// to itself, rank 1 shares core 1 with a busy loop and steps its catch envs at about half rank
/// 0's pace. With `sync_frac = 0.5`, rank 1 ends its rollouts once rank 0 has finished its own
/// (the logged mean rollout fraction falls below 1), both ranks still take the same number of
/// gradient steps on batches of different sizes (HAPPO in the same agent order), and they end
/// with the same parameters; the run's env steps count what the ranks really took.
#[test]
fn a_straggling_rank_is_preempted_and_the_ranks_stay_identical() {
    if std::thread::available_parallelism().map_or(1, usize::from) < 2 {
        eprintln!("skipped: needs two cores to pin the ranks apart");
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let _hog = Hog(Command::new("taskset")
        .args(["-c", "1", "sh", "-c", "while :; do :; done"])
        .spawn()
        .unwrap());
    for (algo, env) in [
        ("ppo", "bimanual-catch-sa"),
        ("happo", "bimanual-catch"),
        ("mappo", "bimanual-catch"),
    ] {
        let run = dir.path().join(algo);
        let (hidden, mb, frac) = (
            format!("{algo}.hidden=[32, 32]"),
            format!("{algo}.minibatch_size=32"),
            format!("{algo}.sync_frac=0.5"),
        );
        let args = [
            "train",
            "--algo",
            algo,
            "--env",
            env,
            "--steps",
            "4096",
            "--quiet",
            "--set",
            "train.num_envs=4",
            "--set",
            "train.threads=1",
            "--set",
            "train.eval_episodes=0",
            "--set",
            &hidden,
            "--set",
            &mb,
            "--set",
            &frac,
            "--out",
            s(&run),
        ];
        let zoo = env!("CARGO_BIN_EXE_zoo");
        let mut c = Command::new("mpirun");
        c.args(["--oversubscribe", "-np", "1", "taskset", "-c", "0", zoo])
            .args(args)
            .args([":", "-np", "1", "taskset", "-c", "1", zoo])
            .args(args)
            .env("OMPI_ALLOW_RUN_AS_ROOT", "1")
            .env("OMPI_ALLOW_RUN_AS_ROOT_CONFIRM", "1");
        let o = c.output().unwrap();
        let out = text(&o);
        assert!(o.status.success(), "{algo}: {out}");
        assert_identical(&out, 2);
        let metrics = std::fs::read_to_string(run.join("metrics.csv")).unwrap();
        let header: Vec<&str> = metrics.lines().next().unwrap().split(',').collect();
        let col = header
            .iter()
            .position(|h| *h == "dist/rollout_fraction")
            .unwrap_or_else(|| panic!("{algo}: no dist/rollout_fraction column: {header:?}"));
        let fractions: Vec<f64> = metrics
            .lines()
            .skip(1)
            .map(|l| l.split(',').nth(col).unwrap().parse().unwrap())
            .collect();
        eprintln!("{algo}: mean rollout fraction per iteration: {fractions:?}");
        assert!(
            fractions.iter().all(|f| (0.625..=1.0).contains(f)),
            "{algo}: a rank stopped before a quarter of its steps: {fractions:?}"
        );
        assert!(
            fractions.iter().any(|f| *f < 1.0),
            "{algo}: the straggling rank was never preempted: {fractions:?}"
        );
        let summary: serde_json::Value =
            serde_json::from_slice(&std::fs::read(run.join("summary.json")).unwrap()).unwrap();
        let steps = summary["env_steps"].as_u64().unwrap();
        assert!(
            (4096..4096 + 256).contains(&steps),
            "{algo}: env steps {steps}: not the ranks' real steps"
        );
    }
}

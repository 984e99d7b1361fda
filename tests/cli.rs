//! Integration tests through the `zoo` binary and its library entry point.
//! Run in release: `cargo test --release --workspace`.

use clap::Parser;
use std::path::{Path, PathBuf};
use std::process::Command;
use zoo::cli::{Cli, run_cli};
use zoo_core::checkpoint::read_arrays;
use zoo_core::env::Done;
use zoo_core::{AgentSpec, EnvOut, EnvPlugin, EnvSpec, MultiAgentEnv, Registry, Space, ZooError};

mod common;
use common::{s, train_cartpole, zoo};

fn in_process(args: &[&str]) -> Result<(), ZooError> {
    let mut full = vec!["zoo"];
    full.extend_from_slice(args);
    run_cli(Cli::try_parse_from(full).expect("valid arguments"))
}

fn tmp() -> tempfile::TempDir {
    tempfile::tempdir().expect("temp dir")
}

fn latest_weights(run: &Path) -> PathBuf {
    let name = std::fs::read_to_string(run.join("checkpoints/latest")).unwrap();
    run.join("checkpoints")
        .join(name.trim())
        .join("algo/weights.bin")
}

/// The envs and algorithms this workspace ships (built-in and plugin crates). Every one must be
/// registered; a user's own plugin may add more without breaking a test.
const EXPECTED_ENVS: [&str; 6] = [
    "bimanual-catch",
    "bimanual-catch-sa",
    "cartpole",
    "mpe-spread",
    "pendulum",
    "point-goal",
];
const EXPECTED_ALGOS: [&str; 4] = ["happo", "ippo", "mappo", "ppo"];

/// `names` hold every `expected` name, sorted and without duplicates; other names may be there.
fn assert_superset_sorted_unique(what: &str, names: &[&str], expected: &[&str]) {
    for e in expected {
        assert!(
            names.contains(e),
            "{what}: `{e}` is not registered: {names:?}"
        );
    }
    assert!(
        names.windows(2).all(|w| w[0] < w[1]),
        "{what}: sorted by name, no duplicates: {names:?}"
    );
}

#[test]
fn every_expected_plugin_is_registered() {
    let r = Registry::collect().unwrap();
    let envs: Vec<&str> = r.envs().iter().map(|p| p.name).collect();
    let algos: Vec<&str> = r.algos().iter().map(|p| p.name).collect();
    assert_superset_sorted_unique("envs", &envs, &EXPECTED_ENVS);
    assert_superset_sorted_unique("algorithms", &algos, &EXPECTED_ALGOS);
    // The checker itself: a missing, an unsorted and a repeated name are each caught.
    for bad in [&["cartpole"][..], &["b", "a"][..], &["a", "a"][..]] {
        let caught = std::panic::catch_unwind(|| assert_superset_sorted_unique("t", bad, &["a"]));
        assert!(caught.is_err(), "{bad:?} passes");
    }
}

#[test]
fn list_and_info() {
    let (code, out, _) = zoo(&["list"]);
    assert_eq!(code, 0);
    assert!(
        out.contains("cartpole") && out.contains("pendulum") && out.contains("ppo"),
        "{out}"
    );
    let (code, out, _) = zoo(&["info", "--env", "cartpole"]);
    assert_eq!(code, 0);
    assert!(
        out.contains("obs    4") && out.contains("Discrete(2)") && out.contains("500 steps"),
        "{out}"
    );
    // Per-dimension bounds (cos, sin in [-1, 1], the angular velocity in [-8, 8]) and the
    // type plugin reward terms are written over.
    let (code, out, _) = zoo(&["info", "--env", "pendulum"]);
    assert_eq!(code, 0);
    assert!(
        out.contains("obs bounds: [0..2) in [-1, 1], [2] in [-8, 8]")
            && out.contains("act bounds: [0] in [-2, 2]"),
        "{out}"
    );
    assert!(
        out.contains("plugin terms are `RewardTerm<zoo_envs::classic::pendulum::PendulumCtx>`"),
        "{out}"
    );
    let (code, out, _) = zoo(&["info", "--env", "bimanual-catch"]);
    assert_eq!(code, 0);
    assert!(
        out.contains("RewardTerm<zoo_envs::bimanual_catch::reward::CatchCtx>`; registered: object_spin_penalty"),
        "{out}"
    );
    let (code, out, _) = zoo(&["info", "--env", "mpe-spread"]);
    assert_eq!(code, 0);
    assert!(
        out.contains("agent_2") && out.contains("obs   18") && out.contains("Discrete(5)"),
        "{out}"
    );
    assert!(
        out.contains("global state: 54")
            && out.contains("25 steps")
            && out.contains("local_ratio = 0.5"),
        "{out}"
    );
}

#[test]
fn short_cartpole_training_writes_a_complete_run_directory() {
    let dir = tmp();
    let run = dir.path().join("run");
    let (code, out, err) = zoo(&[
        "train",
        "--algo",
        "ppo",
        "--env",
        "cartpole",
        "--steps",
        "2048",
        "--seed",
        "3",
        "--out",
        s(&run),
        "--quiet",
    ]);
    assert_eq!(code, 0, "{out}\n{err}");
    let config = std::fs::read_to_string(run.join("config.toml")).unwrap();
    assert!(
        config.contains("steps = 2048")
            && config.contains("[ppo]")
            && config.contains("horizon = 32"),
        "{config}"
    );
    let csv = std::fs::read_to_string(run.join("metrics.csv")).unwrap();
    let mut lines = csv.lines();
    let header = lines.next().unwrap();
    for col in [
        "iteration",
        "env_steps",
        "wall_s",
        "return_mean",
        "losses/policy_loss",
        "losses/value_loss",
        "losses/approx_kl",
        "charts/learning_rate",
        "env/reward/alive",
    ] {
        assert!(
            header.split(',').any(|c| c == col),
            "missing column {col} in {header}"
        );
    }
    assert_eq!(
        lines.count(),
        8,
        "2048 steps = 8 iterations of 8 envs x 32 steps"
    );
    let units = std::fs::read_to_string(run.join("metrics_units.csv")).unwrap();
    assert!(
        units.contains("wall_s,s") && units.contains("charts/SPS,steps/s"),
        "{units}"
    );
    let tb: Vec<_> = std::fs::read_dir(run.join("tensorboard"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    assert_eq!(tb.len(), 1);
    assert!(
        tb[0]
            .file_name()
            .unwrap()
            .to_str()
            .unwrap()
            .starts_with("events.out.tfevents.")
    );
    let scalars = zoo_core::tensorboard::read_scalars(&tb[0]).unwrap();
    assert!(
        scalars
            .iter()
            .any(|(step, tag, _)| *step == 2048 && tag == "losses/policy_loss")
    );
    assert!(latest_weights(&run).exists());
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(run.join("summary.json")).unwrap()).unwrap();
    for key in [
        "env_steps",
        "wall_s",
        "eval_return_mean",
        "eval_return_std",
        "eval_episodes",
    ] {
        assert!(summary.get(key).is_some(), "summary lacks {key}: {summary}");
    }
    assert_eq!(summary["env_steps"], 2048);
    assert_eq!(summary["eval_episodes"], 20);
    // Eval of the finished run.
    let (code, out, err) = zoo(&["eval", "--run", s(&run), "--episodes", "5"]);
    assert_eq!(code, 0, "{err}");
    assert!(
        out.contains("return_mean") && run.join("eval.json").exists(),
        "{out}"
    );
}

#[test]
fn bad_input_exits_2_with_a_clear_message() {
    let dir = tmp();
    let run = dir.path().join("r");
    let (code, _, err) = zoo(&["train", "--algo", "ppo", "--env", "nope", "--out", s(&run)]);
    assert_eq!(code, 2);
    assert!(err.contains("unknown env `nope`"), "{err}");
    // Every registered env is listed (a user's plugin may add names between them).
    let listed: Vec<&str> = err
        .split("registered envs: ")
        .nth(1)
        .unwrap_or_default()
        .trim()
        .split(", ")
        .collect();
    assert_superset_sorted_unique("the error's list", &listed, &EXPECTED_ENVS);
    let (code, _, err) = zoo(&[
        "train",
        "--algo",
        "nope",
        "--env",
        "cartpole",
        "--out",
        s(&run),
    ]);
    assert_eq!(code, 2);
    assert!(
        err.contains("unknown algorithm `nope`") && err.contains("ppo"),
        "{err}"
    );
    let (code, _, err) = zoo(&[
        "train",
        "--algo",
        "ppo",
        "--env",
        "cartpole",
        "--set",
        "ppo.lr=abc",
        "--out",
        s(&run),
    ]);
    assert_eq!(code, 2);
    assert!(
        err.contains("`ppo.lr`") && err.contains("expected a float") && err.contains("abc"),
        "{err}"
    );
    let (code, _, err) = zoo(&[
        "train",
        "--algo",
        "ppo",
        "--env",
        "cartpole",
        "--set",
        "ppo.lrr=1",
        "--out",
        s(&run),
    ]);
    assert_eq!(code, 2);
    assert!(
        err.contains("ppo.lrr") && err.contains("valid keys"),
        "{err}"
    );
    let bad = dir.path().join("bad.toml");
    std::fs::write(&bad, "[ppo]\nlr = ").unwrap();
    let (code, _, err) = zoo(&[
        "train",
        "--algo",
        "ppo",
        "--env",
        "cartpole",
        "--config",
        s(&bad),
        "--out",
        s(&run),
    ]);
    assert_eq!(code, 2);
    assert!(err.contains("bad.toml"), "{err}");
    assert!(!run.exists(), "nothing is written for bad input");
    let (code, _, err) = zoo(&["train", "--resume", s(&dir.path().join("missing"))]);
    assert_eq!(code, 2);
    assert!(err.contains("config.toml"), "{err}");
}

/// Issue 37: `zoo eval --episodes 0` wrote an eval.json of -0.0 means; it is refused (exit 2,
/// naming the option), with or without `--noise-scales`, and writes nothing.
#[test]
fn eval_of_zero_episodes_is_refused() {
    let dir = tmp();
    let run = dir.path().join("run");
    train_cartpole(&run, &[]);
    for extra in [&[][..], &["--noise-scales", "1.0"][..]] {
        let mut args = vec!["eval", "--run", s(&run), "--episodes", "0"];
        args.extend_from_slice(extra);
        let (code, _, err) = zoo(&args);
        assert_eq!(code, 2, "{args:?}: {err}");
        assert!(
            err.contains("--episodes") && err.contains("at least 1"),
            "{args:?}: {err}"
        );
    }
    assert!(!run.join("eval.json").exists(), "nothing written");
    assert!(!run.join("eval").exists(), "nothing written");
}

#[test]
fn corrupt_checkpoint_and_existing_run_are_refused_and_left_as_they_were() {
    let dir = tmp();
    let run = dir.path().join("run");
    let (code, _, err) = zoo(&[
        "train",
        "--algo",
        "ppo",
        "--env",
        "cartpole",
        "--steps",
        "512",
        "--out",
        s(&run),
        "--quiet",
    ]);
    assert_eq!(code, 0, "{err}");
    let before = std::fs::read_to_string(run.join("metrics.csv")).unwrap();
    let (code, _, err) = zoo(&[
        "train",
        "--algo",
        "ppo",
        "--env",
        "cartpole",
        "--steps",
        "512",
        "--out",
        s(&run),
        "--quiet",
    ]);
    assert_eq!(code, 2);
    assert!(
        err.contains("already holds a run") && err.contains("--resume"),
        "{err}"
    );
    assert_eq!(
        std::fs::read_to_string(run.join("metrics.csv")).unwrap(),
        before
    );
    let w = latest_weights(&run);
    let mut bytes = std::fs::read(&w).unwrap();
    let mid = bytes.len() / 2;
    bytes[mid] ^= 0xff;
    std::fs::write(&w, &bytes).unwrap();
    let (code, _, err) = zoo(&["train", "--resume", s(&run), "--steps", "1024", "--quiet"]);
    assert_eq!(code, 2);
    assert!(
        err.contains("weights.bin") && err.contains("checksum"),
        "{err}"
    );
    assert_eq!(
        std::fs::read(&w).unwrap(),
        bytes,
        "the corrupt file is left as it was"
    );
    assert_eq!(
        std::fs::read_to_string(run.join("metrics.csv")).unwrap(),
        before
    );
}

/// Trains `algo` on `env` for `steps` env steps straight, and for half of them then a resume to
/// `steps`, with the same `sets`; the weights must be equal bit for bit.
fn assert_resume_is_exact(algo: &str, env: &str, steps: u64, sets: &[&str]) {
    let dir = tmp();
    let (a, b) = (dir.path().join("straight"), dir.path().join("resumed"));
    let mut common = vec!["--algo", algo, "--env", env, "--seed", "7", "--quiet"];
    for set in sets {
        common.extend(["--set", set]);
    }
    let run = |out: &Path, steps: &str| {
        let mut args = vec!["train", "--steps", steps, "--out", s(out)];
        args.extend_from_slice(&common);
        let (code, _, err) = zoo(&args);
        assert_eq!(code, 0, "{err}");
    };
    let (full, half) = (steps.to_string(), (steps / 2).to_string());
    run(&a, &full);
    run(&b, &half);
    // Mark the checkpoint: its trainer state's wall clock moved to 10^6 s. Only a process that
    // starts from it continues that clock; a rerun from step 0 (which would give the same
    // weights, the run being deterministic) starts from 0 s.
    let trainer = latest_weights(&b)
        .parent()
        .unwrap()
        .parent()
        .unwrap()
        .join("trainer.json");
    let mut state: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&trainer).unwrap()).unwrap();
    let checkpoint_iteration = state["iteration"].as_u64().unwrap() as usize;
    state["wall_s"] = serde_json::json!(1.0e6);
    std::fs::write(&trainer, state.to_string()).unwrap();
    let (code, _, err) = zoo(&["train", "--resume", s(&b), "--steps", &full, "--quiet"]);
    assert_eq!(code, 0, "{err}");
    // The first half's rows are the first process's (its own clock), the rest the resumed
    // process's: it ran only the iterations after the checkpoint, from the checkpoint's state.
    let text = std::fs::read_to_string(b.join("metrics.csv")).unwrap();
    let mut lines = text.lines();
    let wall = lines
        .next()
        .unwrap()
        .split(',')
        .position(|c| c == "wall_s")
        .unwrap();
    let walls: Vec<f64> = lines
        .map(|l| l.split(',').nth(wall).unwrap().parse().unwrap())
        .collect();
    assert!(checkpoint_iteration > 0 && checkpoint_iteration < walls.len());
    assert!(
        walls[..checkpoint_iteration].iter().all(|w| *w < 1.0e6)
            && walls[checkpoint_iteration..].iter().all(|w| *w >= 1.0e6),
        "{algo} on {env}: rows up to iteration {checkpoint_iteration} from the first process, \
         the rest from the resumed one's checkpoint clock: {walls:?}"
    );
    let (wa, wb) = (
        read_arrays(&latest_weights(&a)).unwrap(),
        read_arrays(&latest_weights(&b)).unwrap(),
    );
    assert!(!wa.is_empty());
    assert_eq!(wa.len(), wb.len());
    for ((name, a), (_, b)) in wa.iter().zip(&wb) {
        assert!(
            a == b,
            "{algo} on {env}: array {name} differs: {half} + resume + {half} steps must equal \
             {full} straight, bit for bit"
        );
    }
    let rows = |p: &Path| {
        std::fs::read_to_string(p.join("metrics.csv"))
            .unwrap()
            .lines()
            .count()
    };
    assert_eq!(rows(&a), rows(&b));
}

#[test]
fn resume_gives_the_same_weights_as_a_straight_run() {
    assert_resume_is_exact(
        "ppo",
        "pendulum",
        4096,
        &[
            "train.deterministic=true",
            "ppo.horizon=64",
            "train.checkpoint_every=1000",
            "ppo.lr_schedule=\"adaptive\"",
        ],
    );
}

/// The catch with the CPU recipe's slot encoder (present pooling, whose normaliser statistics
/// are many f64s that must come back from the checkpoint bit for bit).
#[test]
fn resume_of_the_catch_recipe_is_exact() {
    assert_resume_is_exact(
        "ppo",
        "bimanual-catch-sa",
        512,
        &[
            "train.deterministic=true",
            "train.num_envs=4",
            "train.threads=1",
            "train.checkpoint_every=1000",
            "train.eval_episodes=1",
            "ppo.horizon=32",
            "ppo.minibatch_size=64",
            "ppo.hidden=[32, 16]",
            "ppo.init=orthogonal",
            "ppo.slot_encoder=[8, 4]",
            "ppo.slot_pool=present",
        ],
    );
}

// ---- A fault-injection env, registered only in this test binary. ----

/// Emits a NaN observation (or reward) after `after` steps of its life.
struct NanEnv {
    spec: EnvSpec,
    steps: usize,
    after: usize,
    in_reward: bool,
}

impl MultiAgentEnv for NanEnv {
    fn spec(&self) -> &EnvSpec {
        &self.spec
    }
    fn reset(&mut self, _seed: Option<u64>, out: EnvOut<'_>) {
        out.obs.fill(0.1);
        out.state.fill(0.1);
        out.rewards.fill(0.0);
    }
    fn step(&mut self, actions: &[f32], out: EnvOut<'_>) -> Done {
        self.steps += 1;
        let bad = self.steps > self.after;
        out.obs.fill(if bad && !self.in_reward {
            f32::NAN
        } else {
            actions[0].clamp(-1.0, 1.0)
        });
        out.state.copy_from_slice(out.obs);
        out.rewards[0] = if bad && self.in_reward {
            f32::NAN
        } else {
            -actions[0].abs()
        };
        Done {
            terminated: false,
            truncated: self.steps.is_multiple_of(20),
        }
    }
}

fn nan_defaults(_: &Registry) -> toml::Table {
    "after = 200\nin_reward = false".parse().unwrap()
}

fn nan_build(t: &toml::Table, _: &Registry) -> zoo_core::error::Result<Box<dyn MultiAgentEnv>> {
    Ok(Box::new(NanEnv {
        spec: EnvSpec {
            name: "nan-probe".into(),
            agents: vec![AgentSpec {
                name: "agent".into(),
                observation: Space::unbounded(2),
                action: Space::uniform_box(1, -1.0, 1.0),
                slots: None,
            }],
            state: Space::unbounded(2),
            max_episode_steps: 20,
            info: vec![],
            state_slots: None,
        },
        steps: 0,
        after: t["after"].as_integer().unwrap() as usize,
        in_reward: t["in_reward"].as_bool().unwrap(),
    }))
}

inventory::submit! {
    EnvPlugin { name: "nan-probe", about: "test env: NaN after `after` steps", default_config: nan_defaults, build: nan_build, reward_context: None }
}

#[test]
fn nan_stops_the_run_naming_the_quantity_and_keeps_the_last_checkpoint() {
    for (in_reward, quantity) in [(false, "observation"), (true, "reward")] {
        let dir = tmp();
        let run = dir.path().join("run");
        let set_reward = format!("env.in_reward={in_reward}");
        let err = in_process(&[
            "train",
            "--algo",
            "ppo",
            "--env",
            "nan-probe",
            "--out",
            s(&run),
            "--quiet",
            "--steps",
            "100000",
            "--set",
            "ppo.horizon=16",
            "--set",
            "ppo.hidden=[8]",
            "--set",
            "train.num_envs=2",
            "--set",
            "train.checkpoint_every=1",
            "--set",
            "train.deterministic=true",
            "--set",
            &set_reward,
        ])
        .unwrap_err();
        match &err {
            ZooError::NonFinite {
                quantity: q,
                iteration,
            } => {
                assert!(q.contains(quantity), "{err}");
                assert_eq!(
                    *iteration, 13,
                    "each env's step 201 falls in the 13th 16-step rollout"
                );
            }
            other => panic!("expected NonFinite, got {other}"),
        }
        assert!(err.to_string().contains("iteration 13"));
        // The last good checkpoint (after iteration 12) is intact and loads.
        assert!(
            latest_weights(&run).ends_with("iter-00000012/algo/weights.bin"),
            "{}",
            latest_weights(&run).display()
        );
        in_process(&["eval", "--run", s(&run), "--episodes", "2"])
            .expect("last good checkpoint loads");
    }
}

/// Issue 12: bad input exits with code 2 from every subcommand, whichever file or value it is in
/// (a spec, a config file, a run directory's files, a `--set` value), and writes nothing.
#[test]
fn malformed_input_exits_2_from_every_subcommand() {
    let dir = tmp();
    let latin1 = dir.path().join("latin1.toml");
    std::fs::write(&latin1, b"[compare]\ntitle = \"caf\xe9\"\n").unwrap();
    let missing = dir.path().join("missing.toml");
    let run = dir.path().join("run");
    std::fs::create_dir_all(&run).unwrap();
    std::fs::write(run.join("config.toml"), b"[train]\nalgo = \"pp\xf6\"\n").unwrap();
    let out = dir.path().join("out");
    let (gif, ws) = (dir.path().join("e.gif"), dir.path().join("ws"));
    let cases: Vec<(Vec<&str>, String)> = vec![
        (
            vec!["compare", "--spec", s(&latin1), "--out", s(&out)],
            s(&latin1).into(),
        ),
        (
            vec!["compare", "--spec", s(&missing), "--out", s(&out)],
            s(&missing).into(),
        ),
        (
            vec![
                "train",
                "--algo",
                "ppo",
                "--env",
                "cartpole",
                "--config",
                s(&latin1),
                "--out",
                s(&out),
            ],
            s(&latin1).into(),
        ),
        (vec!["train", "--resume", s(&run)], "config.toml".into()),
        (vec!["eval", "--run", s(&run)], "config.toml".into()),
        (
            vec!["eval", "--run", s(&run), "--noise-scales", "1.0"],
            "config.toml".into(),
        ),
        (
            vec!["replay", "--run", s(&run), "--out", s(&gif)],
            "config.toml".into(),
        ),
        (
            vec![
                "pbt",
                "--algo",
                "ppo",
                "--env",
                "cartpole",
                "--population",
                "2",
                "--workspace",
                s(&ws),
                "--config",
                s(&latin1),
            ],
            s(&latin1).into(),
        ),
        (vec!["pbt", "--report", s(&missing)], s(&missing).into()),
        (vec!["info", "--env", "nope"], "unknown env".into()),
        (vec!["bench", "--env", "nope"], "unknown env".into()),
    ];
    for (args, named) in &cases {
        let (code, _, err) = zoo(args);
        assert_eq!(code, 2, "{args:?}: {err}");
        assert!(
            err.contains(named.as_str()),
            "{args:?} names {named}: {err}"
        );
    }
    // A `--set` value that is not UTF-8, straight from the command line.
    use std::os::unix::ffi::OsStrExt;
    let status = Command::new(env!("CARGO_BIN_EXE_zoo"))
        .args(["train", "--algo", "ppo", "--env", "cartpole", "--set"])
        .arg(std::ffi::OsStr::from_bytes(b"ppo.lr=\xff"))
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    assert_eq!(status.status.code(), Some(2));
    assert!(
        !out.exists() && !ws.exists() && !gif.exists(),
        "nothing written"
    );
}

/// Issue 12: `--set train.num_envs=<huge>` was killed by the kernel (exit 137) part-way through
/// building envs; it is refused before anything is allocated, naming the key, what the run would
/// take and what the machine has.
#[test]
fn a_run_that_cannot_fit_in_memory_is_refused_naming_the_key_and_the_sizes() {
    if zoo::memory::available().is_none() {
        eprintln!("skipped: this machine does not say how much memory it has");
        return;
    }
    let dir = tmp();
    let run = dir.path().join("run");
    let t0 = std::time::Instant::now();
    let (code, _, err) = zoo(&[
        "train",
        "--algo",
        "ppo",
        "--env",
        "cartpole",
        "--set",
        "train.num_envs=1000000000",
        "--out",
        s(&run),
    ]);
    assert_eq!(code, 2, "{err}");
    for part in [
        "train.num_envs",
        "1000000000 envs would need at least",
        "TiB",
        "ppo.horizon = 32",
        "available (",
        "envs fit",
    ] {
        assert!(err.contains(part), "{part:?} missing: {err}");
    }
    assert!(t0.elapsed().as_secs() < 30, "refused at once");
    assert!(!run.exists(), "nothing written");
    let (code, _, err) = zoo(&["bench", "--env", "cartpole", "--num-envs", "1000000000"]);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("--num-envs") && err.contains("available"),
        "{err}"
    );
    // What fits still trains.
    let (code, _, err) = zoo(&[
        "train",
        "--algo",
        "ppo",
        "--env",
        "cartpole",
        "--set",
        "train.num_envs=4",
        "--steps",
        "256",
        "--out",
        s(&run),
        "--quiet",
    ]);
    assert_eq!(code, 0, "{err}");
}

/// Issue 37: a run whose metrics.csv was truncated (its header cut, later rows wider than it)
/// resumed silently under the broken header. The resume now says so and repairs it from what it
/// trusts (the columns in metrics_units.csv, the rows up to the checkpoint), keeping the file as
/// it was beside it; with nothing to trust (no metrics_units.csv either) it refuses, exit 2, and
/// leaves the file as it was.
#[test]
fn a_resume_repairs_a_truncated_metrics_csv_or_refuses_it() {
    let dir = tmp();
    let run = dir.path().join("run");
    train_cartpole(&run, &[]);
    let csv = run.join("metrics.csv");
    let good = std::fs::read_to_string(&csv).unwrap();
    let (header, rows) = good.split_once('\n').unwrap();
    let width = header.split(',').count();
    let broken = format!("{}\n{rows}", &header[..30]);
    std::fs::write(&csv, &broken).unwrap();
    let (code, _, err) = zoo(&["train", "--resume", s(&run), "--steps", "2048", "--quiet"]);
    assert_eq!(code, 0, "{err}");
    for part in [
        "warning:",
        "disagrees with the checkpoint of iteration 4",
        "header has",
        "repaired",
    ] {
        assert!(err.contains(part), "{part:?} missing: {err}");
    }
    let backup = run.join("metrics.csv.broken");
    assert_eq!(
        std::fs::read_to_string(&backup).unwrap(),
        broken,
        "the original is kept"
    );
    let text = std::fs::read_to_string(&csv).unwrap();
    let mut lines = text.lines();
    assert_eq!(lines.next(), Some(header), "the run's own columns");
    let iterations: Vec<u64> = lines
        .map(|l| {
            assert_eq!(l.split(',').count(), width, "{l}");
            l.split(',').next().unwrap().parse().unwrap()
        })
        .collect();
    assert_eq!(
        iterations,
        (1..=8).collect::<Vec<_>>(),
        "the old rows, then the new"
    );
    assert!(
        text.starts_with(&format!("{header}\n{rows}")),
        "the old rows unchanged"
    );

    // Nothing to trust: the header cut and metrics_units.csv gone.
    std::fs::remove_file(run.join("metrics_units.csv")).unwrap();
    std::fs::write(&csv, &broken[..20]).unwrap();
    let (code, _, err) = zoo(&["train", "--resume", s(&run), "--steps", "4096", "--quiet"]);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("metrics.csv") && err.contains("metrics_units.csv") && err.contains("aside"),
        "{err}"
    );
    assert_eq!(
        std::fs::read_to_string(&csv).unwrap(),
        &broken[..20],
        "left as it was"
    );
    assert!(!run.join("metrics.csv.broken.1").exists());
}

/// Issue 37: `--set 'ppo.hidden=[100000000, 100000000]'` was killed by the kernel (exit 137)
/// while the networks were allocated; networks that cannot fit are refused first, for PPO and for
/// HAPPO/MAPPO, naming the key, what they would take and what the machine has. The refusal
/// comes at once: nothing of the size asked for is allocated (this test binary would be killed
/// or abort if it were).
#[test]
fn networks_that_cannot_fit_in_memory_are_refused_before_they_are_built() {
    if zoo::memory::available().is_none() {
        eprintln!("skipped: this machine does not say how much memory it has");
        return;
    }
    let dir = tmp();
    let run = dir.path().join("run");
    for (algo, env, set) in [
        ("ppo", "cartpole", "ppo.hidden=[100000000, 100000000]"),
        ("happo", "mpe-spread", "happo.hidden=[100000000, 100000000]"),
        ("mappo", "mpe-spread", "mappo.hidden=[100000000, 100000000]"),
        (
            "ppo",
            "bimanual-catch-sa",
            "ppo.slot_encoder=[100000000, 100000000, 4]",
        ),
    ] {
        let t0 = std::time::Instant::now();
        let (code, _, err) = zoo(&[
            "train",
            "--algo",
            algo,
            "--env",
            env,
            "--set",
            set,
            "--out",
            s(&run),
        ]);
        assert_eq!(code, 2, "{set}: {err}");
        let key = set.split('=').next().unwrap();
        for part in [
            key,
            "networks and optimiser state would need at least",
            "PiB",
            "available (",
        ] {
            assert!(err.contains(part), "{set}: {part:?} missing: {err}");
        }
        assert!(t0.elapsed().as_secs() < 30, "{set}: refused at once");
        assert!(!run.exists(), "{set}: nothing written");
    }
}

/// The networks' memory an algorithm plugin counts before building them is the parameter count
/// of what it then builds (its checkpoint's `param*` arrays), exactly, for each network layout.
#[test]
fn the_counted_network_parameters_are_those_built() {
    use zoo_core::run::{algo_context, build_algo, build_envs, default_config};
    let registry = Registry::collect().unwrap();
    let device = zoo_core::burn::tensor::Device::default().autodiff();
    let dir = tmp();
    for (algo, env, sets) in [
        ("ppo", "cartpole", &["ppo.hidden=[7, 5]"][..]),
        (
            "ppo",
            "pendulum",
            &["ppo.hidden=[6]", "ppo.network=\"separate\""][..],
        ),
        (
            "ppo",
            "bimanual-catch-sa",
            &["ppo.hidden=[8]", "ppo.slot_encoder=[5, 3]"][..],
        ),
        (
            "happo",
            "mpe-spread",
            &["happo.hidden=[9, 4]", "happo.d2rl=true"][..],
        ),
        (
            "mappo",
            "mpe-spread",
            &["mappo.hidden=[9]", "mappo.share_params=true"][..],
        ),
        (
            "happo",
            "bimanual-catch",
            &["happo.hidden=[6]", "happo.slot_encoder=[4, 2]"][..],
        ),
    ] {
        let mut config = default_config(&registry, algo, env).unwrap();
        config.set("train.num_envs=2").unwrap();
        for set in sets {
            config.set(set).unwrap();
        }
        let envs = build_envs(&registry, &config, 2, false).unwrap();
        let (plugin, ctx) = algo_context(&registry, &config, &device, &envs).unwrap();
        let counted = (plugin.network_memory.expect("counted"))(&ctx).unwrap();
        let built = build_algo(&registry, &config, &device, &envs).unwrap();
        let out = dir.path().join(format!("{algo}-{env}"));
        built.save(&out).unwrap();
        let held: usize = read_arrays(&out.join("weights.bin"))
            .unwrap()
            .iter()
            .filter(|(name, _)| name.rsplit('/').next().unwrap().starts_with("param"))
            .map(|(_, a)| a.len())
            .sum();
        assert_eq!(counted.params, held as u64, "{algo} on {env} {sets:?}");
        assert!(counted.activations > 0 && counted.bytes() > 16 * counted.params);
    }
}

/// `zoo bench --train`: the env-only rate, the training rate with its env share, and their ratio;
/// algorithm keys reach the training run only (a bad one is refused), and without `--train` only
/// `env.` keys are accepted.
#[test]
fn bench_train_prints_both_rates_and_their_ratio() {
    let (code, out, err) = zoo(&[
        "bench",
        "--env",
        "cartpole",
        "--num-envs",
        "4",
        "--steps",
        "512",
        "--train",
        "ppo",
        "--set",
        "ppo.horizon=64",
        "--set",
        "train.threads=1",
    ]);
    assert_eq!(code, 0, "{err}");
    let lines: Vec<&str> = out.lines().collect();
    assert_eq!(lines.len(), 3, "{out}");
    assert!(
        lines[0].starts_with("cartpole: 4 envs x 512 steps: "),
        "{out}"
    );
    // 512 steps / 64 per iteration = 8 iterations, 7 measured.
    assert!(
        lines[1].starts_with("ppo on cartpole: 4 envs, 7 iterations after the first: "),
        "{out}"
    );
    let pct: f64 = lines[1]
        .split(", ")
        .last()
        .and_then(|t| t.split(' ').next())
        .and_then(|v| v.parse().ok())
        .expect("env share");
    assert!((0.0..=100.0).contains(&pct), "{out}");
    let ratio: f64 = lines[2]
        .strip_prefix("training / env-only = ")
        .and_then(|v| v.strip_suffix('x'))
        .and_then(|v| v.parse().ok())
        .expect("ratio");
    assert!(ratio > 0.0 && ratio.is_finite(), "{out}");

    let (code, _, err) = zoo(&[
        "bench",
        "--env",
        "cartpole",
        "--num-envs",
        "4",
        "--steps",
        "64",
        "--train",
        "ppo",
        "--set",
        "ppo.nope=1",
    ]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("ppo.nope"), "{err}");
    let (code, _, err) = zoo(&[
        "bench", "--env", "cartpole", "--steps", "64", "--set", "ppo.lr=1",
    ]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("without --train"), "{err}");
    // `train.threads` sets the env-only measurement's threads too, so it is accepted alone.
    let (code, out, err) = zoo(&[
        "bench",
        "--env",
        "cartpole",
        "--num-envs",
        "4",
        "--steps",
        "64",
        "--set",
        "train.threads=1",
    ]);
    assert_eq!(code, 0, "{err}");
    assert!(out.starts_with("cartpole: 4 envs x 64 steps: "), "{out}");
}

/// `zoo bench --policy RUN`: the run's own policy steps the envs and the env stepping is timed;
/// a run of another env is refused (exit 2). With `--train` the run is resumed in a scratch copy
/// (the run itself is left as it was); another algorithm or env count is refused (exit 2).
#[test]
fn bench_policy_steps_the_envs_with_a_trained_policy() {
    let dir = tmp();
    let run = dir.path().join("run");
    train_cartpole(&run, &[]);
    let (code, out, err) = zoo(&[
        "bench",
        "--env",
        "cartpole",
        "--num-envs",
        "2",
        "--steps",
        "300",
        "--policy",
        s(&run),
    ]);
    assert_eq!(code, 0, "{err}");
    let prefix = format!(
        "cartpole: policy of {}, 2 envs x 300 steps: ",
        run.display()
    );
    let rest = out
        .trim()
        .strip_prefix(&prefix)
        .unwrap_or_else(|| panic!("{out}"));
    let rate: f64 = rest
        .split(' ')
        .next()
        .and_then(|v| v.parse().ok())
        .unwrap_or_else(|| panic!("{out}"));
    assert!(rate > 0.0 && rate.is_finite(), "{out}");
    // 600 steps of cartpole with a policy trained for 1024 steps: some episodes end.
    let episodes: usize = rest
        .strip_suffix(" episodes")
        .and_then(|t| t.rsplit(' ').next())
        .and_then(|v| v.parse().ok())
        .unwrap_or_else(|| panic!("{out}"));
    assert!(episodes >= 1, "{out}");

    let (code, _, err) = zoo(&["bench", "--env", "pendulum", "--policy", s(&run)]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("trained on `cartpole`"), "{err}");
    let (code, _, err) = zoo(&[
        "bench",
        "--env",
        "cartpole",
        "--policy",
        s(&run),
        "--train",
        "ppo",
    ]);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("--num-envs") && err.contains("keeps its envs"),
        "{err}"
    );

    // The run's own env count: the training measurement resumes it.
    let config = std::fs::read_to_string(run.join("config.toml")).expect("config");
    let num_envs = config
        .lines()
        .find_map(|l| l.trim().strip_prefix("num_envs = "))
        .expect("train.num_envs in config.toml")
        .to_string();
    let (code, _, err) = zoo(&[
        "bench",
        "--env",
        "cartpole",
        "--num-envs",
        &num_envs,
        "--policy",
        s(&run),
        "--train",
        "happo",
    ]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("trained with `ppo`"), "{err}");
    let metrics = std::fs::read_to_string(run.join("metrics.csv")).expect("metrics");
    let (code, out, err) = zoo(&[
        "bench",
        "--env",
        "cartpole",
        "--num-envs",
        &num_envs,
        "--steps",
        "96",
        "--policy",
        s(&run),
        "--train",
        "ppo",
    ]);
    assert_eq!(code, 0, "{err}");
    let resumed = format!("ppo resumed from {}: {num_envs} envs, ", run.display());
    assert!(out.contains(&resumed), "{out}");
    // 96 steps per env are 3 iterations of 32 steps after the checkpoint: the rate is read from
    // the rows after it (not from the run's earlier rows, which the copy keeps), and the copy's
    // resume finds its metrics as a resume of the run itself would (no warning).
    assert!(
        out.contains(&format!("{resumed}2 iterations after the first")),
        "{out}"
    );
    assert!(!err.contains("metrics.csv"), "{err}");
    let ratio: f64 = out
        .lines()
        .find_map(|l| l.strip_prefix("training / env-only = "))
        .and_then(|v| v.trim_end_matches('x').parse().ok())
        .unwrap_or_else(|| panic!("{out}"));
    assert!(ratio > 0.0 && ratio.is_finite(), "{out}");
    assert_eq!(
        std::fs::read_to_string(run.join("metrics.csv")).expect("metrics"),
        metrics,
        "the measured run was changed"
    );
}

/// `zoo plot`: one PNG and one SVG per metric over the runs given; a missing column is refused
/// (exit 2) naming it.
#[test]
fn plot_writes_one_figure_per_metric() {
    let dir = tmp();
    let run = dir.path().join("run");
    train_cartpole(&run, &[]);
    let figs = dir.path().join("figs");
    let label = format!("mine={}", s(&run));
    let (code, out, err) = zoo(&[
        "plot",
        "--run",
        &label,
        "--run",
        s(&run),
        "--metric",
        "return_mean",
        "--metric",
        "charts/SPS",
        "--out",
        s(&figs),
    ]);
    assert_eq!(code, 0, "{err}");
    for f in [
        "return_mean.png",
        "return_mean.svg",
        "charts_SPS.png",
        "charts_SPS.svg",
    ] {
        let p = figs.join(f);
        assert!(p.metadata().is_ok_and(|m| m.len() > 0), "{f}: {out}");
    }
    let svg = std::fs::read_to_string(figs.join("return_mean.svg")).expect("svg");
    assert!(
        ["mine", "run"]
            .iter()
            .all(|n| svg.lines().any(|l| l.trim() == *n)),
        "legend names both runs"
    );
    let (code, _, err) = zoo(&[
        "plot",
        "--run",
        s(&run),
        "--metric",
        "nope",
        "--out",
        s(&figs),
    ]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("nope"), "{err}");
}

/// `zoo train --resume DIR --set ppo.epochs=N`: the checkpoint restores the algorithm's mutable
/// hyperparameters (population-based training keeps its mutations there), but one that the resume
/// changes applies, and the checkpoints written afterwards carry it; a resume without the change
/// keeps the checkpoint's value.
#[test]
fn a_hyperparameter_set_on_resume_applies() {
    let dir = tmp();
    let run = dir.path().join("run");
    let epochs_of_latest = |run: &std::path::Path| -> f64 {
        let latest = std::fs::read_to_string(run.join("checkpoints/latest")).expect("latest");
        let state = std::fs::read_to_string(
            run.join("checkpoints")
                .join(latest.trim())
                .join("algo/state.json"),
        )
        .expect("state.json");
        let v: serde_json::Value = serde_json::from_str(&state).expect("json");
        v["hyper"]["epochs"].as_f64().expect("hyper.epochs")
    };
    train_cartpole(&run, &["ppo.epochs=4"]);
    assert_eq!(epochs_of_latest(&run), 4.0);
    let (code, _, err) = zoo(&["train", "--resume", s(&run), "--steps", "2048", "--quiet"]);
    assert_eq!(code, 0, "{err}");
    assert_eq!(
        epochs_of_latest(&run),
        4.0,
        "a plain resume keeps the value"
    );
    let (code, _, err) = zoo(&[
        "train",
        "--resume",
        s(&run),
        "--steps",
        "3072",
        "--quiet",
        "--set",
        "ppo.epochs=2",
    ]);
    assert_eq!(code, 0, "{err}");
    assert_eq!(epochs_of_latest(&run), 2.0, "the resume's --set applies");
    let config = std::fs::read_to_string(run.join("config.toml")).expect("config");
    assert!(config.contains("epochs = 2"), "{config}");
}

/// `train.snapshots`: at the first iteration reaching each budget the run keeps its checkpoint as
/// a run directory of its own under `snapshots/BUDGET/`, which `zoo eval --run` evaluates; a
/// budget past `train.steps` is refused before anything is written.
#[test]
fn snapshots_keep_the_checkpoint_at_each_budget() {
    let dir = tmp();
    let run = dir.path().join("run");
    train_cartpole(&run, &["train.snapshots=[300, 700]"]);
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(run.join("summary.json")).unwrap()).unwrap();
    let per_iteration =
        summary["env_steps"].as_u64().unwrap() / summary["iterations"].as_u64().unwrap();
    for budget in [300u64, 700] {
        let snap = run.join("snapshots").join(budget.to_string());
        let info: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(snap.join("snapshot.json")).unwrap())
                .unwrap();
        let steps = info["env_steps"].as_u64().unwrap();
        assert!(
            steps >= budget && steps < budget + per_iteration,
            "snapshot {budget}: taken at {steps} env steps ({per_iteration} per iteration)"
        );
        assert!(snap.join("config.toml").is_file());
        let latest = std::fs::read_to_string(snap.join("checkpoints/latest")).unwrap();
        assert_eq!(
            latest.trim(),
            format!("iter-{:08}", info["iteration"].as_u64().unwrap())
        );
        let (code, _, err) = zoo(&["eval", "--run", s(&snap), "--episodes", "2"]);
        assert_eq!(code, 0, "eval of snapshot {budget}: {err}");
        assert!(snap.join("eval.json").is_file());
    }
    let bad = dir.path().join("bad");
    let (code, _, err) = zoo(&[
        "train",
        "--algo",
        "ppo",
        "--env",
        "cartpole",
        "--steps",
        "1024",
        "--quiet",
        "--out",
        s(&bad),
        "--set",
        "train.snapshots=[5000]",
    ]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("train.snapshots"), "{err}");
    assert!(!bad.exists(), "nothing written for a refused config");
}

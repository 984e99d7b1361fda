//! `zoo bench --train ALGO`: the training rate beside the env-only rate of the same envs, measured
//! in one process, so that the cost of learning (inference, advantages, the update, logging) is a
//! ratio rather than a guess; from reset (a fresh run), or with `--policy RUN` in a trained run's
//! states (the run resumed).

use crate::run::{TrainRequest, train};
use std::path::{Path, PathBuf};
use zoo_core::burn::tensor::Device;
use zoo_core::{Registry, ZooError};

/// Training throughput of one `zoo bench --train` measurement.
#[derive(Clone, Debug, PartialEq)]
pub struct TrainThroughput {
    /// Iterations measured (the first, warm-up iteration is left out).
    pub iterations: usize,
    /// Env steps of the measured iterations.
    pub env_steps: f64,
    /// Wall seconds of the measured iterations.
    pub seconds: f64,
    /// Seconds of those spent stepping the envs (`time/env_s`).
    pub env_seconds: f64,
}

impl TrainThroughput {
    /// Env steps per wall second with learning.
    #[must_use]
    pub fn steps_per_sec(&self) -> f64 {
        self.env_steps / self.seconds.max(1e-12)
    }

    /// Fraction of the wall time spent stepping envs.
    #[must_use]
    pub fn env_fraction(&self) -> f64 {
        self.env_seconds / self.seconds.max(1e-12)
    }
}

/// Trains `algo` on `num_envs` envs `env` for `steps` steps per env (seed 1, the config's
/// defaults and preset, then `sets`) in a scratch run directory, which is removed afterwards, and
/// returns the steady-state rate read back from the run's `metrics.csv`.
///
/// # Errors
/// Bad names or keys (as `zoo train` reports them), a failed run, or a run too short to measure
/// (fewer than two iterations).
pub fn train_throughput(
    registry: &Registry,
    device: &Device,
    env: &str,
    algo: &str,
    num_envs: usize,
    steps: u64,
    sets: &[String],
) -> Result<TrainThroughput, ZooError> {
    let out = scratch_dir();
    let req = TrainRequest {
        algo: Some(algo.into()),
        env: Some(env.into()),
        sets: measurement_sets(&format!("train.num_envs={num_envs}"), sets),
        seed: Some(1),
        steps: Some(steps * num_envs as u64),
        out: Some(out.clone()),
        quiet: true,
        ..TrainRequest::default()
    };
    measure_in(registry, device, &req, &out, 0)
}

/// The overrides of a measured scratch run: no checkpoint inside the measured iterations, a token
/// final evaluation, then `first`, then the user's `sets`.
fn measurement_sets(first: &str, sets: &[String]) -> Vec<String> {
    let mut all = vec![
        format!("train.checkpoint_every={}", u32::MAX),
        "train.eval_episodes=1".to_string(),
        first.to_string(),
    ];
    all.extend(sets.iter().cloned());
    all
}

/// Runs `req`, whose run directory is the scratch directory `out`, reads back the rate of the
/// iterations after `after` (a resumed run's checkpoint) and removes `out` whatever happened.
fn measure_in(
    registry: &Registry,
    device: &Device,
    req: &TrainRequest,
    out: &Path,
    after: u64,
) -> Result<TrainThroughput, ZooError> {
    let result = train(registry, device, req, &crate::backend::ranks()?)
        .and_then(|_| read_throughput(out, after));
    let _ = std::fs::remove_dir_all(out);
    result
}

/// Checks that `zoo bench --policy RUN --train ALGO --num-envs N` can resume `run`: its algorithm
/// is `algo` and its env count `num_envs`; returns its `[train]` settings.
///
/// # Errors
/// An unreadable run config, another algorithm or another env count.
pub fn check_resumable(
    run: &Path,
    algo: &str,
    num_envs: usize,
) -> Result<zoo_core::run::TrainSettings, ZooError> {
    let stored = crate::run::read_run_config(run)?;
    let settings = stored.typed::<zoo_core::run::TrainSettings>("train")?;
    if settings.num_envs != num_envs {
        return Err(ZooError::Config(zoo_core::ConfigError::Invalid {
            key: "--num-envs".into(),
            reason: format!(
                "is {num_envs}, but {} trains {} envs (with --policy, --train resumes the run, which keeps its envs)",
                run.display(),
                settings.num_envs
            ),
        }));
    }
    if settings.algo != algo {
        return Err(ZooError::Config(zoo_core::ConfigError::Invalid {
            key: "--train".into(),
            reason: format!(
                "{} was trained with `{}`, not with `{algo}` (with --policy, --train resumes the run)",
                run.display(),
                settings.algo
            ),
        }));
    }
    Ok(settings)
}

/// Resumes a scratch copy of the run in `run` (its `config.toml`, metrics and latest checkpoint)
/// for `steps` more steps per env, then `sets`, and returns the rate of the resumed iterations but
/// the first, read back from the rows the copy's `metrics.csv` gained after the checkpoint; the
/// copy is removed afterwards. The run keeps its own envs and its algorithm, so `num_envs` must be
/// its `train.num_envs` and `algo` its algorithm (checked before anything runs).
///
/// This is the training rate in the states a trained policy visits, with the run's optimiser state
/// and normalisers: the regime of a long run, where contacts make the env steps slower than from
/// reset.
///
/// # Errors
/// An unreadable run or checkpoint, a run of another algorithm or env count, bad keys, a failed
/// run, or a run too short to measure.
pub fn resumed_train_throughput(
    registry: &Registry,
    device: &Device,
    run: &Path,
    (algo, num_envs): (&str, usize),
    steps: u64,
    sets: &[String],
) -> Result<TrainThroughput, ZooError> {
    let settings = check_resumable(run, algo, num_envs)?;
    let latest = zoo_core::checkpoint::CheckpointDir::of_run(run).latest()?;
    let trainer = latest.join("trainer.json");
    let (done, iteration) = std::fs::read_to_string(&trainer)
        .map_err(|e| e.to_string())
        .and_then(|t| serde_json::from_str::<serde_json::Value>(&t).map_err(|e| e.to_string()))
        .and_then(|v| {
            let count = |key: &str| {
                v.get(key)
                    .and_then(serde_json::Value::as_u64)
                    .ok_or_else(|| format!("no `{key}`"))
            };
            Ok((count("env_steps")?, count("iteration")?))
        })
        .map_err(|reason| ZooError::Checkpoint {
            path: trainer.clone(),
            reason,
        })?;
    let out = scratch_dir();
    let copy = || -> std::io::Result<()> {
        let ckpt = out.join("checkpoints");
        std::fs::create_dir_all(&ckpt)?;
        std::fs::copy(run.join("config.toml"), out.join("config.toml"))?;
        // The run's metrics too, so that the resume continues them as any resume does (the rate
        // is read from the rows after the checkpoint).
        for file in ["metrics.csv", "metrics_units.csv"] {
            if run.join(file).is_file() {
                std::fs::copy(run.join(file), out.join(file))?;
            }
        }
        std::fs::copy(run.join("checkpoints/latest"), ckpt.join("latest"))?;
        let name = latest.file_name().unwrap_or_default();
        zoo_core::checkpoint::copy_dir(&latest, &ckpt.join(name))
    };
    if let Err(e) = copy() {
        let _ = std::fs::remove_dir_all(&out);
        return Err(ZooError::io(&out, e));
    }
    let req = TrainRequest {
        // The bench's thread count (one per core unless `--set train.threads=N`), not the run's.
        sets: measurement_sets("train.threads=0", sets),
        steps: Some(done + steps * settings.num_envs as u64),
        resume: Some(out.clone()),
        quiet: true,
        ..TrainRequest::default()
    };
    measure_in(registry, device, &req, &out, iteration)
}

fn scratch_dir() -> PathBuf {
    let stamp = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_nanos());
    std::env::temp_dir().join(format!("zoo-bench-{}-{stamp}", std::process::id()))
}

/// Env steps, wall seconds and env seconds of a run's `metrics.csv` summed over its iterations after
/// `after` but the first of them (from its `charts/SPS`, `time/env_s` and `time/other_s` columns).
fn read_throughput(run: &Path, after: u64) -> Result<TrainThroughput, ZooError> {
    let path = run.join("metrics.csv");
    let bad = |reason: String| ZooError::Checkpoint {
        path: path.clone(),
        reason,
    };
    let text = std::fs::read_to_string(&path).map_err(|e| bad(e.to_string()))?;
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap_or_default().split(',').collect();
    let col = |n: &str| {
        header
            .iter()
            .position(|h| *h == n)
            .ok_or_else(|| bad(format!("no `{n}` column")))
    };
    let (sps, env_s, other_s) = (col("charts/SPS")?, col("time/env_s")?, col("time/other_s")?);
    let mut t = TrainThroughput {
        iterations: 0,
        env_steps: 0.0,
        seconds: 0.0,
        env_seconds: 0.0,
    };
    let iteration = col("iteration")?;
    let measured = lines.filter(|l| {
        l.split(',')
            .nth(iteration)
            .and_then(|v| v.parse::<u64>().ok())
            .is_some_and(|i| i > after)
    });
    for line in measured.skip(1) {
        let f: Vec<f64> = line
            .split(',')
            .map(|v| v.parse().unwrap_or(f64::NAN))
            .collect();
        let (rate, e, o) = (f[sps], f[env_s], f[other_s]);
        let dt = e + o;
        t.iterations += 1;
        t.env_steps += rate * dt;
        t.seconds += dt;
        t.env_seconds += e;
    }
    if t.iterations == 0 || !t.seconds.is_finite() {
        return Err(bad(
            "fewer than two iterations: raise --steps to measure training".into(),
        ));
    }
    Ok(t)
}

/// Env stepping rate of one `zoo bench --policy RUN` measurement.
#[derive(Clone, Debug, PartialEq)]
pub struct PolicyRollout {
    /// Env steps taken (all envs together).
    pub env_steps: u64,
    /// Seconds spent inside the envs' steps (inference excluded).
    pub env_seconds: f64,
    /// Episodes that ended during the measurement.
    pub episodes: usize,
}

impl PolicyRollout {
    /// Env steps per second of env stepping.
    #[must_use]
    pub fn steps_per_sec(&self) -> f64 {
        self.env_steps as f64 / self.env_seconds.max(1e-12)
    }
}

/// Steps `num_envs` envs of the run in `run`, which must have been trained on `env` (its own
/// config, then the `env.` keys of `env_sets`)
/// `steps` times each with the run's latest policy acting deterministically, and times the env
/// steps alone.
///
/// The states a trained policy visits are not those of random actions from reset: once a policy
/// reaches for the object its hands touch the object, each other and the table, and contacts cost
/// far more than free flight. This is the benchmark of those states; inference is left out of the
/// figure, so it compares physics with physics.
///
/// # Errors
/// An unreadable run or checkpoint, a run of another env (`--policy`), or a bad override key.
#[allow(clippy::too_many_arguments)]
pub fn policy_rollout(
    registry: &Registry,
    device: &Device,
    run: &Path,
    env: &str,
    env_sets: &[String],
    num_envs: usize,
    steps: u64,
    seed: u64,
) -> Result<PolicyRollout, ZooError> {
    // The run's env section laid over today's defaults of its env, so that a key newer than the
    // run (an option added since) can be set; the run's own values all stay.
    let stored = crate::run::read_run_config(run)?;
    let env_name = stored.typed::<zoo_core::run::TrainSettings>("train")?.env;
    if env_name != env {
        return Err(ZooError::Config(zoo_core::ConfigError::Invalid {
            key: "--policy".into(),
            reason: format!(
                "{} was trained on `{env_name}`, not on `{env}`",
                run.display()
            ),
        }));
    }
    let mut env_table = (registry.env(&env_name)?.default_config)(registry);
    zoo_core::config::merge_checked(&mut env_table, stored.section("env")?.clone(), "env")?;
    let mut doc: toml::Table = stored
        .to_toml_string()
        .parse()
        .map_err(|e: toml::de::Error| ZooError::Checkpoint {
            path: run.join("config.toml"),
            reason: format!("malformed: {e}"),
        })?;
    doc.insert("env".into(), toml::Value::Table(env_table));
    let mut config = zoo_core::Config::new(doc);
    for s in env_sets {
        config.set(s)?;
    }
    let mut algo = crate::run::load_policy(registry, device, run, &config)?;
    let n = num_envs.max(1);
    let mut envs = zoo_core::run::build_envs(registry, &config, n, n > 1)?;
    envs.reset(seed);
    let mut actions: Vec<Vec<f32>> = envs
        .spec()
        .agents
        .iter()
        .map(|a| vec![0.0; n * a.action.flat_dim()])
        .collect();
    let mut episodes = 0;
    for _ in 0..steps {
        for (a, buf) in actions.iter_mut().enumerate() {
            algo.act(a, envs.obs(a), true, buf);
        }
        let refs: Vec<&[f32]> = actions.iter().map(Vec::as_slice).collect();
        envs.step(&refs);
        episodes += envs.drain_finished().len();
    }
    Ok(PolicyRollout {
        env_steps: steps * n as u64,
        env_seconds: envs.step_seconds(),
        episodes,
    })
}

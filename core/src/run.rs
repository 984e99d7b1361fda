//! Runs: a resolved config plus a seed, trained into a run directory, resumable, evaluated.
//!
//! A run directory holds `config.toml` (fully resolved), `metrics.csv` (+ `metrics_units.csv`),
//! `tensorboard/` event files, `checkpoints/` (whole training state, written atomically) and
//! `summary.json` (the final deterministic evaluation).

use crate::algo::{AlgoContext, Algorithm, Scalar};
use crate::checkpoint::{CheckpointDir, read_bytes, read_json, write_atomic, write_json};
use crate::config::{Config, table_of};
use crate::dist::{Collective, Ranks};
use crate::error::{Result, ZooError};
use crate::metrics::MetricsWriter;
use crate::registry::{AlgoPlugin, Registry};
use crate::rng::derive_seed;
use crate::vec_env::{EpisodeStats, VecEnv};
use burn::tensor::Device;
use serde::{Deserialize, Serialize};
use std::collections::VecDeque;
use std::path::Path;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;
use toml::Table;

/// Set once by [`request_stop`]; the training loop reads it at every iteration boundary.
static STOP: AtomicBool = AtomicBool::new(false);

/// Asks every training loop of this process to stop at the end of its current iteration: it writes
/// a checkpoint and returns [`ZooError::Stopped`], and resuming continues as after any checkpoint.
/// `zoo train` calls it on SIGTERM / SIGINT. Any thread may call it; it cannot be undone.
pub fn request_stop() {
    STOP.store(true, Ordering::SeqCst);
}

/// Whether [`request_stop`] was called in this process.
#[must_use]
pub fn stop_requested() -> bool {
    STOP.load(Ordering::SeqCst)
}

/// The `[train]` section: the run itself.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrainSettings {
    /// Algorithm plugin name.
    pub algo: String,
    /// Env plugin name.
    pub env: String,
    /// Root seed: every random stream of the run derives from it.
    pub seed: u64,
    /// Env-step budget (summed over envs); training stops at the first iteration boundary past it.
    pub steps: u64,
    /// Number of parallel envs.
    pub num_envs: usize,
    /// Worker threads for envs and tensor kernels (0 = every core).
    pub threads: usize,
    /// Single-threaded, bit-reproducible mode: envs stepped in order, one kernel thread.
    pub deterministic: bool,
    /// Write a checkpoint every this many iterations (and always at the end).
    pub checkpoint_every: u64,
    /// Number of checkpoints kept.
    pub keep_checkpoints: usize,
    /// Episodes of the final deterministic evaluation written to `summary.json`.
    pub eval_episodes: usize,
    /// Env-step budgets at which the run also keeps a snapshot: at the first iteration that
    /// reaches each, its checkpoint is copied to `snapshots/STEPS/`, a run directory of its own
    /// (`config.toml`, that checkpoint, `snapshot.json`) that `zoo eval --run` reads, so that one
    /// run is evaluated at several budgets. Empty by default (and in runs made before the key).
    #[serde(default)]
    pub snapshots: Vec<u64>,
}

impl TrainSettings {
    /// The snapshot budgets ([`TrainSettings::snapshots`]) an iteration from `before` to `after`
    /// env steps reached.
    #[must_use]
    pub fn snapshots_between(&self, before: u64, after: u64) -> Vec<u64> {
        self.snapshots
            .iter()
            .copied()
            .filter(|&b| before < b && b <= after)
            .collect()
    }

    /// Defaults for training `algo` on `env`.
    #[must_use]
    pub fn defaults(algo: &str, env: &str) -> Self {
        Self {
            algo: algo.into(),
            env: env.into(),
            seed: 1,
            steps: 100_000,
            num_envs: 8,
            threads: 0,
            deterministic: false,
            checkpoint_every: 10,
            keep_checkpoints: 3,
            eval_episodes: 20,
            snapshots: Vec::new(),
        }
    }
}

/// What a snapshot holds beside its checkpoint (`snapshots/STEPS/snapshot.json`).
#[derive(Debug, Serialize, Deserialize)]
struct SnapshotInfo {
    /// The budget asked for (`train.snapshots`), env steps.
    budget: u64,
    /// The env steps of the checkpoint (the first iteration boundary at or past the budget).
    env_steps: u64,
    /// Its iteration.
    iteration: u64,
}

/// Copies checkpoint `checkpoint` of the run in `run_dir` to `run_dir/snapshots/BUDGET/` as a run
/// directory of its own (its `config.toml`, the checkpoint as its latest, a `snapshot.json`),
/// written under a temporary name and renamed, so a snapshot is whole or absent.
fn write_snapshot(
    run_dir: &Path,
    checkpoint: &Path,
    budget: u64,
    state: &TrainerState,
) -> Result<()> {
    let root = run_dir.join("snapshots");
    let target = root.join(budget.to_string());
    let tmp = root.join(format!(".tmp-{budget}-{}", std::process::id()));
    let io = |p: &Path, e: std::io::Error| ZooError::io(p, e);
    if tmp.exists() {
        std::fs::remove_dir_all(&tmp).map_err(|e| io(&tmp, e))?;
    }
    let name = checkpoint
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    // The snapshot's own checkpoints folder, written as every checkpoint is (folder + `latest`).
    CheckpointDir::of_run(&tmp).commit(&name, 1, |dir| {
        crate::checkpoint::copy_dir(checkpoint, dir).map_err(|e| io(checkpoint, e))
    })?;
    std::fs::copy(run_dir.join("config.toml"), tmp.join("config.toml"))
        .map_err(|e| io(&run_dir.join("config.toml"), e))?;
    write_json(
        &tmp.join("snapshot.json"),
        &SnapshotInfo {
            budget,
            env_steps: state.env_steps,
            iteration: state.iteration,
        },
    )?;
    if target.exists() {
        std::fs::remove_dir_all(&target).map_err(|e| io(&target, e))?;
    }
    std::fs::rename(&tmp, &target).map_err(|e| io(&target, e))
}

/// The default document for `algo` on `env`: `[train]`, `[env]` and `[<algo>]`.
pub fn default_config(registry: &Registry, algo: &str, env: &str) -> Result<Config> {
    let ep = registry.env(env)?;
    let ap = registry.algo(algo)?;
    let mut t = Table::new();
    t.insert(
        "train".into(),
        toml::Value::Table(table_of(&TrainSettings::defaults(algo, env))),
    );
    t.insert(
        "env".into(),
        toml::Value::Table((ep.default_config)(registry)),
    );
    t.insert(ap.name.into(), toml::Value::Table((ap.default_config)()));
    Ok(Config::new(t))
}

/// Live progress of a training run, for progress bars.
#[derive(Clone, Debug)]
pub struct Progress {
    /// Iterations done.
    pub iteration: u64,
    /// Env steps done.
    pub env_steps: u64,
    /// Env-step budget.
    pub total_steps: u64,
    /// Throughput of the last iteration, env steps per second.
    pub steps_per_s: f64,
    /// Mean return of the last 100 finished episodes (NaN before the first).
    pub return_mean: f64,
    /// Wall time so far, seconds (including earlier sessions of a resumed run).
    pub wall_s: f64,
}

#[derive(Clone, Debug, Serialize, Deserialize)]
struct TrainerState {
    format: u32,
    iteration: u64,
    env_steps: u64,
    wall_s: f64,
    recent_returns: Vec<f32>,
    /// Processes of the run that wrote it ([`crate::dist`]); a resume needs as many.
    #[serde(default = "one_rank")]
    world_size: usize,
}

fn one_rank() -> usize {
    1
}

/// Builds `n` envs of the configured env plugin.
pub fn build_envs(
    registry: &Registry,
    config: &Config,
    n: usize,
    parallel: bool,
) -> Result<VecEnv> {
    let settings: TrainSettings = config.typed("train")?;
    let plugin = registry.env(&settings.env)?;
    let env_cfg = config.section("env")?;
    let envs = (0..n.max(1))
        .map(|_| (plugin.build)(env_cfg, registry))
        .collect::<Result<Vec<_>>>()?;
    Ok(VecEnv::new(envs, parallel))
}

/// Builds the configured algorithm for `envs`.
pub fn build_algo(
    registry: &Registry,
    config: &Config,
    device: &Device,
    envs: &VecEnv,
) -> Result<Box<dyn Algorithm>> {
    let (plugin, ctx) = algo_context(registry, config, device, envs)?;
    (plugin.build)(ctx)
}

/// The configured algorithm's plugin and the context it is built in for `envs`.
pub fn algo_context(
    registry: &Registry,
    config: &Config,
    device: &Device,
    envs: &VecEnv,
) -> Result<(&'static AlgoPlugin, AlgoContext)> {
    let settings: TrainSettings = config.typed("train")?;
    let plugin = registry.algo(&settings.algo)?;
    let ctx = AlgoContext {
        spec: envs.spec().clone(),
        config: config.section(plugin.name)?.clone(),
        device: device.clone(),
        seed: settings.seed,
        num_envs: envs.len(),
        total_steps: settings.steps,
    };
    Ok((plugin, ctx))
}

/// Checks that `config` is coherent (names registered, sizes positive) before anything is written.
pub fn validate(registry: &Registry, config: &Config) -> Result<TrainSettings> {
    let s: TrainSettings = config.typed("train")?;
    registry.env(&s.env)?;
    registry.algo(&s.algo)?;
    let positive = |key: &str, v: u64| {
        if v == 0 {
            Err(ZooError::Config(crate::ConfigError::Invalid {
                key: format!("train.{key}"),
                reason: "must be at least 1".into(),
            }))
        } else {
            Ok(())
        }
    };
    positive("num_envs", s.num_envs as u64)?;
    positive("checkpoint_every", s.checkpoint_every)?;
    positive("keep_checkpoints", s.keep_checkpoints as u64)?;
    if let Some(&b) = s.snapshots.iter().find(|&&b| b == 0 || b > s.steps) {
        return Err(ZooError::Config(crate::ConfigError::Invalid {
            key: "train.snapshots".into(),
            reason: format!(
                "{b} env steps: each snapshot must lie in 1..=train.steps ({})",
                s.steps
            ),
        }));
    }
    Ok(s)
}

/// Whether `dir` already holds a run (so a fresh `train` must not overwrite it).
#[must_use]
pub fn holds_run(dir: &Path) -> bool {
    dir.join("config.toml").exists() || dir.join("checkpoints").exists()
}

/// What a [`TrainHook`] sees at an iteration boundary.
pub struct HookContext<'a> {
    /// Iterations done (1-based number of the iteration just finished).
    pub iteration: u64,
    /// Env steps done.
    pub env_steps: u64,
    /// Episodes finished in this iteration.
    pub episodes: &'a [EpisodeStats],
    /// The env's specification (agents, info scalars).
    pub spec: &'a crate::env::EnvSpec,
    /// The algorithm, which the hook may change (load other weights, set hyperparameters).
    pub algo: &'a mut dyn Algorithm,
}

/// Code run inside the training loop of [`train`] (population-based training is one).
///
/// Its state travels with the run's checkpoints: [`TrainHook::save`] writes it into every
/// checkpoint folder, and [`TrainHook::start`] gets the folder a run resumes from.
pub trait TrainHook {
    /// Called once before the first iteration of this session, after the algorithm is built (and
    /// loaded from `resumed_from`, the checkpoint folder, when the run resumes).
    fn start(
        &mut self,
        algo: &mut dyn Algorithm,
        spec: &crate::env::EnvSpec,
        resumed_from: Option<&Path>,
    ) -> Result<()>;

    /// Called after every iteration (after its metrics row is written). Returns whether a
    /// checkpoint must be written now (e.g. because the hook changed the algorithm's state).
    fn after_iteration(&mut self, ctx: HookContext<'_>) -> Result<bool>;

    /// Writes the hook's state into checkpoint folder `dir` (being committed).
    fn save(&self, dir: &Path) -> Result<()>;
}

/// On resume an algorithm restores its mutable hyperparameters ([`Algorithm::hyperparams`]) from
/// its checkpoint, where population-based training keeps its mutations. One whose value in this
/// resume's `config` differs from the run's stored `config.toml` was changed for this resume
/// (`zoo train --resume DIR --set ppo.epochs=5`): that value applies from now on, as the
/// `config.toml` rewritten below records. (For a learning rate, the current rate is set.)
fn apply_changed_hyperparams(
    algo: &mut dyn Algorithm,
    section: &str,
    config: &Config,
    run_dir: &Path,
) -> Result<()> {
    let path = run_dir.join("config.toml");
    let Ok(text) = std::fs::read_to_string(&path) else {
        return Ok(());
    };
    let stored: Table = text
        .parse()
        .map_err(|e: toml::de::Error| ZooError::Checkpoint {
            path: path.clone(),
            reason: format!("malformed: {e}"),
        })?;
    let (Some(old), Ok(new)) = (
        stored.get(section).and_then(toml::Value::as_table),
        config.section(section),
    ) else {
        return Ok(());
    };
    let number = |v: &toml::Value| v.as_float().or_else(|| v.as_integer().map(|i| i as f64));
    for (name, _) in algo.hyperparams() {
        if let (Some(a), Some(b)) = (
            old.get(&name).and_then(number),
            new.get(&name).and_then(number),
        ) && a != b
        {
            algo.set_hyperparam(&name, b)?;
        }
    }
    Ok(())
}

/// The checkpoint file of rank `rank`'s env state (rank 0: `envs.bin`, as in one process).
fn env_state_file(rank: usize) -> String {
    if rank == 0 {
        "envs.bin".into()
    } else {
        format!("envs-rank{rank}.bin")
    }
}

/// The mean of every scalar over the ranks, NaNs (nothing measured on a rank) left out; the
/// ranks log the same scalars in the same order.
fn mean_scalars(ranks: &dyn Collective, scalars: &mut [Scalar]) {
    if ranks.size() == 1 {
        return;
    }
    let mut packed: Vec<f64> = Vec::with_capacity(2 * scalars.len());
    for s in scalars.iter() {
        let ok = s.value.is_finite();
        packed.push(if ok { s.value } else { 0.0 });
        packed.push(f64::from(u8::from(ok)));
    }
    ranks.sum_f64(&mut packed);
    for (s, p) in scalars.iter_mut().zip(packed.chunks_exact(2)) {
        s.value = if p[1] > 0.0 { p[0] / p[1] } else { f64::NAN };
    }
}

/// FNV-1a (64 bits) of `bytes`: a fingerprint of the parameters, compared across the ranks.
fn fnv1a64(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf2_9ce4_8422_2325, |h, b| {
        (h ^ u64::from(*b)).wrapping_mul(0x0100_0000_01b3)
    })
}

/// Checks at the end of a distributed run that every rank holds the same parameters, optimiser
/// state and normaliser statistics (the algorithm's checkpoint files but its RNG state, which
/// differs by rank), and says so on stderr; an error names the ranks that differ.
fn check_same_parameters(algo: &dyn Algorithm, ranks: &dyn Collective) -> Result<()> {
    let dir = std::env::temp_dir().join(format!(
        "zoo-rank{}-{}-params",
        ranks.rank(),
        std::process::id()
    ));
    algo.save(&dir)?;
    let mut files: Vec<_> = std::fs::read_dir(&dir)
        .map_err(|e| ZooError::io(&dir, e))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.file_name().is_some_and(|n| n != "state.json"))
        .collect();
    files.sort();
    let mut bytes = Vec::new();
    for f in &files {
        bytes.extend(std::fs::read(f).map_err(|e| ZooError::io(f, e))?);
    }
    let _ = std::fs::remove_dir_all(&dir);
    let h = fnv1a64(&bytes);
    // Two exact halves: an f64 holds any u32.
    let all = ranks.all_gather_f64(&[(h >> 32) as f64, (h & 0xffff_ffff) as f64]);
    let hashes: Vec<u64> = all
        .chunks_exact(2)
        .map(|p| ((p[0] as u64) << 32) | p[1] as u64)
        .collect();
    // One write(2) per line, so the ranks' lines do not interleave on a shared pipe.
    let line = format!(
        "rank {} of {}: parameters fnv1a64 {h:016x}\n",
        ranks.rank(),
        ranks.size()
    );
    let _ = std::io::Write::write_all(&mut std::io::stderr().lock(), line.as_bytes());
    if hashes.iter().any(|x| *x != h) {
        return Err(ZooError::Other(format!(
            "the ranks' parameters differ after training: {hashes:016x?}"
        )));
    }
    Ok(())
}

/// Trains the configured run into `run_dir`, resuming from its latest checkpoint if `resume`,
/// with a [`TrainHook`] called at every iteration boundary if `hook` is given (a PBT member),
/// over the processes `ranks`: one process is `Arc::new(`[`Alone`](crate::dist::Alone)`)`.
///
/// Over several processes (DD-PPO, see [`crate::dist`]) every rank steps its
/// own envs (rank `r > 0` seeded from `derive_seed(seed, "rank", r)`), the algorithm averages its
/// gradients and merges its normaliser statistics over the ranks, the env steps are counted over
/// every rank (`train.steps` is the run's whole budget), the logged scalars are the ranks' means,
/// and rank 0 alone writes the run directory (config, metrics, checkpoints holding every rank's
/// env state and per-rank algorithm state, summary). A stop request to any rank stops them all
/// after the same checkpoint. A checkpoint resumes only with the world size that wrote it.
///
/// A [`TrainHook`] (a PBT member) is given on rank 0 alone (`None` on the others): it sees rank
/// 0's episodes, and whenever it changes the algorithm (at its start, or an iteration after which
/// it asks for a checkpoint) the other ranks take rank 0's state from the folder rank 0 wrote,
/// keeping their own [`Algorithm::rank_state`].
#[allow(
    clippy::too_many_arguments,
    reason = "train's arguments, the hook and the ranks"
)]
pub fn train(
    registry: &Registry,
    device: &Device,
    config: &Config,
    run_dir: &Path,
    resume: bool,
    progress: &mut dyn FnMut(&Progress),
    mut hook: Option<&mut dyn TrainHook>,
    ranks: &Ranks,
) -> Result<Summary> {
    let (rank, world) = (ranks.rank(), ranks.size());
    if rank > 0 && hook.is_some() {
        return Err(ZooError::Incompatible(
            "a training hook (PBT) runs on rank 0 alone; give the other ranks none".into(),
        ));
    }
    let settings = validate(registry, config)?;
    let ckpts = CheckpointDir::of_run(run_dir);
    let resume_from = resume_point(&ckpts, resume, run_dir, ranks.as_ref())?;
    let mut envs = build_envs(registry, config, settings.num_envs, !settings.deterministic)?;
    let mut algo = build_algo(registry, config, device, &envs)?;
    let mut at = restore(
        algo.as_mut(),
        &mut envs,
        resume_from.as_ref(),
        &settings,
        config,
        run_dir,
        ranks,
    )?;
    let mut metrics = if rank == 0 {
        Some(open_run_dir(run_dir, config, resume_from.as_ref())?)
    } else {
        None
    };
    start_hook(
        hook.as_deref_mut(),
        algo.as_mut(),
        &envs,
        resume_from.as_ref(),
        run_dir,
        ranks.as_ref(),
    )?;
    let start = Instant::now();
    let mut last = Instant::now();
    let info_names: Vec<String> = envs.spec().info.iter().map(|i| i.name.clone()).collect();
    while at.env_steps < settings.steps {
        envs.set_training_iteration(at.iteration);
        let env_s_before = envs.step_seconds();
        let steps_before = at.env_steps;
        let mut stats = algo.iterate(&mut envs, at.iteration + 1)?;
        let env_s = envs.step_seconds() - env_s_before;
        at.iteration += 1;
        if world > 1 {
            let mut n = [stats.env_steps as f64];
            ranks.sum_f64(&mut n);
            stats.env_steps = n[0] as u64;
        }
        at.env_steps += stats.env_steps;
        let dt = last.elapsed().as_secs_f64();
        last = Instant::now();
        let wall = at.wall_before + start.elapsed().as_secs_f64();
        for ep in &stats.episodes {
            at.recent.push_back(mean(&ep.returns) as f32);
            if at.recent.len() > 100 {
                at.recent.pop_front();
            }
        }
        let mut scalars = iteration_scalars(&at, wall, dt, env_s, &envs, &info_names, &mut stats);
        // The ranks' means (the env steps, and so `charts/SPS`, count every rank's already).
        mean_scalars(ranks.as_ref(), &mut scalars[2..]);
        if let Some(m) = metrics.as_mut() {
            m.write(at.iteration, at.env_steps, &scalars)?;
        }
        progress(&Progress {
            iteration: at.iteration,
            env_steps: at.env_steps,
            total_steps: settings.steps,
            steps_per_s: stats.env_steps as f64 / dt.max(1e-9),
            return_mean: at.return_mean(),
            wall_s: wall,
        });
        let forced = match hook.as_deref_mut() {
            Some(h) => {
                let spec = envs.spec().clone();
                h.after_iteration(HookContext {
                    iteration: at.iteration,
                    env_steps: at.env_steps,
                    episodes: &stats.episodes,
                    spec: &spec,
                    algo: algo.as_mut(),
                })?
            }
            None => false,
        };
        let (stop, forced) = stop_or_forced(ranks.as_ref(), forced, at.env_steps < settings.steps);
        let snapshots = settings.snapshots_between(steps_before, at.env_steps);
        if stop
            || forced
            || !snapshots.is_empty()
            || at.iteration % settings.checkpoint_every == 0
            || at.env_steps >= settings.steps
        {
            let state = at.trainer_state(wall, world);
            let dir = write_checkpoint(
                &ckpts,
                &settings,
                algo.as_ref(),
                &envs,
                hook.as_deref(),
                &state,
                ranks.as_ref(),
            )?;
            if forced && world > 1 {
                adopt_rank0_state(algo.as_mut(), ranks.as_ref(), &dir.join("algo"))?;
            }
            if rank == 0 {
                for &budget in &snapshots {
                    write_snapshot(run_dir, &dir, budget, &state)?;
                }
            }
            if stop {
                return Err(ZooError::Stopped {
                    iteration: at.iteration,
                    env_steps: at.env_steps,
                    checkpoint: dir,
                    run_dir: run_dir.into(),
                });
            }
        }
    }
    let wall_s = at.wall_before + start.elapsed().as_secs_f64();
    finish(
        registry,
        config,
        &settings,
        algo.as_mut(),
        run_dir,
        &at,
        wall_s,
        ranks.as_ref(),
    )
}

/// After an iteration: whether the run stops here (a stop request to any rank, unless its budget
/// is reached: `budget_left`) and whether a hook's change (`forced`, on rank 0) makes every rank
/// checkpoint and take rank 0's state. One collective over the ranks.
fn stop_or_forced(ranks: &dyn Collective, forced: bool, budget_left: bool) -> (bool, bool) {
    let mut asked = [
        f64::from(u8::from(stop_requested())),
        f64::from(u8::from(forced)),
    ];
    ranks.sum_f64(&mut asked);
    (asked[0] > 0.0 && budget_left, asked[1] > 0.0)
}

/// Rank 0's start in the run directory: `config.toml` written, `metrics.csv` opened (continued
/// from a resume's iteration, repaired where it disagrees with the checkpoint).
fn open_run_dir(
    run_dir: &Path,
    config: &Config,
    resume_from: Option<&(std::path::PathBuf, TrainerState)>,
) -> Result<MetricsWriter> {
    std::fs::create_dir_all(run_dir).map_err(|e| ZooError::io(run_dir, e))?;
    write_atomic(
        &run_dir.join("config.toml"),
        config.to_toml_string().as_bytes(),
    )?;
    let m = MetricsWriter::open(run_dir, resume_from.map(|(_, s)| s.iteration))?;
    if let Some(note) = m.repaired() {
        eprintln!("warning: {note}");
    }
    Ok(m)
}

/// Starts the hook (rank 0's, if any) on the built (and restored) algorithm; in a run over
/// several processes, when a hook ran, the other ranks then take rank 0's algorithm (a PBT start
/// mutation changed it) through a folder rank 0 writes and removes.
fn start_hook<'h>(
    hook: Option<&mut (dyn TrainHook + 'h)>,
    algo: &mut dyn Algorithm,
    envs: &VecEnv,
    resume_from: Option<&(std::path::PathBuf, TrainerState)>,
    run_dir: &Path,
    ranks: &dyn Collective,
) -> Result<()> {
    let hooked = hook.is_some();
    if let Some(h) = hook {
        let spec = envs.spec().clone();
        h.start(algo, &spec, resume_from.map(|(d, _)| d.as_path()))?;
    }
    if ranks.size() == 1 {
        return Ok(());
    }
    let mut any = [f64::from(u8::from(hooked))];
    ranks.sum_f64(&mut any);
    if any[0] > 0.0 {
        let sync = run_dir.join("checkpoints").join(".rank0-start");
        if ranks.rank() == 0 {
            let _ = std::fs::remove_dir_all(&sync);
            algo.save(&sync)?;
        }
        adopt_rank0_state(algo, ranks, &sync)?;
        if ranks.rank() == 0 {
            let _ = std::fs::remove_dir_all(&sync);
        }
    }
    Ok(())
}

/// Where a run stands: counters restored from a checkpoint (or zero) and advanced by the loop.
struct Standing {
    iteration: u64,
    env_steps: u64,
    /// Wall time of the earlier sessions of a resumed run, seconds.
    wall_before: f64,
    /// Returns of the last 100 finished episodes.
    recent: VecDeque<f32>,
}

impl Standing {
    /// The trainer's part of a checkpoint, at wall time `wall_s`, of a run over `world_size`
    /// processes.
    fn trainer_state(&self, wall_s: f64, world_size: usize) -> TrainerState {
        TrainerState {
            format: 1,
            iteration: self.iteration,
            env_steps: self.env_steps,
            wall_s,
            recent_returns: self.recent.iter().copied().collect(),
            world_size,
        }
    }

    /// Mean return of the last 100 finished episodes (NaN before the first).
    fn return_mean(&self) -> f64 {
        if self.recent.is_empty() {
            f64::NAN
        } else {
            self.recent.iter().map(|v| f64::from(*v)).sum::<f64>() / self.recent.len() as f64
        }
    }
}

/// The checkpoint a resume starts from, with its trainer state (`None` for a fresh run, whose
/// folder rank 0 checks holds no run). A checkpoint resumes only with its world size.
fn resume_point(
    ckpts: &CheckpointDir,
    resume: bool,
    run_dir: &Path,
    ranks: &dyn Collective,
) -> Result<Option<(std::path::PathBuf, TrainerState)>> {
    let world = ranks.size();
    if resume {
        let dir = ckpts.latest()?;
        let state: TrainerState = read_json(&dir.join("trainer.json"))?;
        if state.world_size != world {
            return Err(ZooError::Config(crate::config::ConfigError::Invalid {
                key: "world size".into(),
                reason: format!(
                    "{} was written by a run over {} process(es); resume it with as many \
                     (e.g. mpirun -np {}), not {world}",
                    dir.display(),
                    state.world_size,
                    state.world_size
                ),
            }));
        }
        return Ok(Some((dir, state)));
    }
    // Rank 0 checks (and then writes) the run directory.
    if ranks.rank() == 0 && holds_run(run_dir) {
        return Err(ZooError::Checkpoint {
            path: run_dir.into(),
            reason: "already holds a run; pass `--resume` to continue it, or choose another --out"
                .into(),
        });
    }
    Ok(None)
}

/// Restores the algorithm and this rank's envs from `resume_from` (or resets the envs for a fresh
/// run), then makes the algorithm one of `ranks` and restores its per-rank state; returns where
/// the run stands.
fn restore(
    algo: &mut dyn Algorithm,
    envs: &mut VecEnv,
    resume_from: Option<&(std::path::PathBuf, TrainerState)>,
    settings: &TrainSettings,
    config: &Config,
    run_dir: &Path,
    ranks: &Ranks,
) -> Result<Standing> {
    let rank = ranks.rank();
    // Rank r > 0 steps envs of its own seeds (rank 0 those of a run in one process).
    let env_seed = |seed: u64| {
        if rank == 0 {
            seed
        } else {
            derive_seed(seed, "rank", rank as u64)
        }
    };
    let standing = match resume_from {
        Some((dir, st)) => {
            algo.load(&dir.join("algo"))?;
            apply_changed_hyperparams(algo, &settings.algo, config, run_dir)?;
            let env_file = dir.join(env_state_file(rank));
            if env_file.exists() {
                let bytes = read_bytes(&env_file)?;
                envs.load_state(&bytes)
                    .map_err(|reason| ZooError::Checkpoint {
                        path: env_file.clone(),
                        reason,
                    })?;
            } else {
                envs.reset(env_seed(derive_seed(settings.seed, "resume", st.iteration)));
            }
            Standing {
                iteration: st.iteration,
                env_steps: st.env_steps,
                wall_before: st.wall_s,
                recent: st.recent_returns.iter().copied().collect(),
            }
        }
        None => {
            envs.reset(env_seed(settings.seed));
            Standing {
                iteration: 0,
                env_steps: 0,
                wall_before: 0.0,
                recent: VecDeque::new(),
            }
        }
    };
    if ranks.size() > 1 {
        // After the load: the ranks start from rank 0's parameters, and each samples its own
        // actions; a resumed rank r > 0 goes on with the stream its checkpoint kept.
        algo.distribute(ranks.clone())?;
        if let Some((dir, _)) = resume_from {
            let file = dir.join(algo_rank_state_file(rank));
            if file.exists() {
                let bytes = read_bytes(&file)?;
                algo.load_rank_state(&bytes)?;
            }
        }
    }
    Ok(standing)
}

/// The checkpoint file of rank `rank`'s own algorithm state ([`Algorithm::rank_state`]), beside
/// rank 0's whole state in `algo/`.
fn algo_rank_state_file(rank: usize) -> String {
    format!("algo-rank{rank}.bin")
}

/// After rank 0 wrote its algorithm's state into `dir` (a folder every rank sees), every other
/// rank loads it and keeps its own [`Algorithm::rank_state`]; every rank waits for that.
fn adopt_rank0_state(algo: &mut dyn Algorithm, ranks: &dyn Collective, dir: &Path) -> Result<()> {
    let barrier = || ranks.sum_f64(&mut [0.0]);
    barrier();
    if ranks.rank() > 0 {
        let mine = algo.rank_state();
        algo.load(dir)?;
        if let Some(bytes) = mine {
            algo.load_rank_state(&bytes)?;
        }
    }
    barrier();
    Ok(())
}

/// The scalars of one iteration's `metrics.csv` row, in order: env steps, wall time, the
/// episodes', throughput and timing, then the algorithm's (`stats.scalars`, moved out).
fn iteration_scalars(
    at: &Standing,
    wall: f64,
    dt: f64,
    env_s: f64,
    envs: &VecEnv,
    info_names: &[String],
    stats: &mut crate::algo::IterStats,
) -> Vec<Scalar> {
    let mut scalars = vec![
        Scalar::new("env_steps", "steps", at.env_steps as f64),
        Scalar::new("wall_s", "s", wall),
    ];
    scalars.extend(episode_scalars(
        &stats.episodes,
        envs.spec().num_agents(),
        info_names,
    ));
    scalars.push(Scalar::new(
        "charts/SPS",
        "steps/s",
        stats.env_steps as f64 / dt.max(1e-9),
    ));
    // Where the iteration's wall time went: stepping the envs, and everything else
    // (inference, advantages, the update, logging).
    scalars.push(Scalar::new("time/env_s", "s", env_s));
    scalars.push(Scalar::new("time/other_s", "s", (dt - env_s).max(0.0)));
    scalars.append(&mut stats.scalars);
    scalars
}

/// Writes checkpoint `iter-N` (rank 0; every rank takes part, sending its env state and its
/// per-rank algorithm state) and returns its folder.
fn write_checkpoint(
    ckpts: &CheckpointDir,
    settings: &TrainSettings,
    algo: &dyn Algorithm,
    envs: &VecEnv,
    hook: Option<&dyn TrainHook>,
    state: &TrainerState,
    ranks: &dyn Collective,
) -> Result<std::path::PathBuf> {
    let world = ranks.size();
    let env_state = envs.save_state();
    // Every rank's env state and per-rank algorithm state, at rank 0 (`None` where none is kept).
    let gather = |mine: Option<Vec<u8>>| -> Vec<Option<Vec<u8>>> {
        if world == 1 {
            return vec![mine];
        }
        let mut all = ranks.gather_bytes(mine.as_deref().unwrap_or_default());
        let others = all.split_off(all.len().min(1));
        std::iter::once(mine)
            .chain(others.into_iter().map(|b| (!b.is_empty()).then_some(b)))
            .collect()
    };
    let env_states = gather(env_state);
    let algo_states = if world > 1 {
        gather(algo.rank_state())
    } else {
        Vec::new()
    };
    let name = format!("iter-{:08}", state.iteration);
    if ranks.rank() > 0 {
        return Ok(ckpts.root.join(&name));
    }
    ckpts.commit(&name, settings.keep_checkpoints, |dir| {
        algo.save(&dir.join("algo"))?;
        for (r, bytes) in env_states.iter().enumerate() {
            if let Some(bytes) = bytes {
                write_atomic(&dir.join(env_state_file(r)), bytes)?;
            }
        }
        for (r, bytes) in algo_states.iter().enumerate() {
            if let Some(bytes) = bytes {
                write_atomic(&dir.join(algo_rank_state_file(r)), bytes)?;
            }
        }
        if let Some(h) = hook {
            h.save(dir)?;
        }
        write_json(&dir.join("trainer.json"), state)
    })
}

/// The end of a run: the ranks' parameters checked identical, then (rank 0) the final
/// evaluation and `summary.json`.
#[allow(
    clippy::too_many_arguments,
    reason = "the run's pieces, each needed once"
)]
fn finish(
    registry: &Registry,
    config: &Config,
    settings: &TrainSettings,
    algo: &mut dyn Algorithm,
    run_dir: &Path,
    at: &Standing,
    wall_s: f64,
    ranks: &dyn Collective,
) -> Result<Summary> {
    let summary = |report: EvalReport| Summary {
        algo: settings.algo.clone(),
        env: settings.env.clone(),
        seed: settings.seed,
        iterations: at.iteration,
        env_steps: at.env_steps,
        wall_s,
        eval_return_mean: report.return_mean,
        eval_return_std: report.return_std,
        eval_episodes: report.episodes,
        eval: report,
    };
    if ranks.size() > 1 {
        check_same_parameters(algo, ranks)?;
        if ranks.rank() > 0 {
            return Ok(Summary {
                eval_return_mean: f64::NAN,
                eval_return_std: f64::NAN,
                ..summary(EvalReport::default())
            });
        }
    }
    let report = evaluate(
        registry,
        config,
        algo,
        settings.eval_episodes,
        derive_seed(settings.seed, "eval", 0),
    )?;
    let summary = summary(report);
    write_json(&run_dir.join("summary.json"), &summary)?;
    Ok(summary)
}

fn mean(v: &[f32]) -> f64 {
    if v.is_empty() {
        f64::NAN
    } else {
        v.iter().map(|x| f64::from(*x)).sum::<f64>() / v.len() as f64
    }
}

fn episode_scalars(episodes: &[EpisodeStats], n_agents: usize, info: &[String]) -> Vec<Scalar> {
    let avg = |f: &dyn Fn(&EpisodeStats) -> f64| {
        if episodes.is_empty() {
            f64::NAN
        } else {
            episodes.iter().map(f).sum::<f64>() / episodes.len() as f64
        }
    };
    let mut out = vec![
        Scalar::new("return_mean", "reward", avg(&|e| mean(&e.returns))),
        Scalar::new("episode_length", "steps", avg(&|e| e.length as f64)),
        Scalar::new("episodes", "episodes", episodes.len() as f64),
    ];
    if n_agents > 1 {
        for a in 0..n_agents {
            out.push(Scalar::new(
                format!("return_mean/agent{a}"),
                "reward",
                avg(&|e| f64::from(e.returns[a])),
            ));
        }
    }
    for (i, name) in info.iter().enumerate() {
        out.push(Scalar::new(
            format!("env/{name}"),
            "1",
            avg(&|e| f64::from(e.info[i])),
        ));
    }
    out
}

/// The final (or a standalone) deterministic evaluation.
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct EvalReport {
    /// Episodes run.
    pub episodes: usize,
    /// Mean over episodes of the episode return (averaged over agents).
    pub return_mean: f64,
    /// Standard deviation of the same.
    pub return_std: f64,
    /// Mean return per agent.
    pub agent_return_mean: Vec<f64>,
    /// Mean episode length, steps.
    pub length_mean: f64,
    /// Per-episode mean of each info scalar, by name.
    pub info_mean: std::collections::BTreeMap<String, f64>,
    /// Every episode's return (averaged over agents), in order.
    pub returns: Vec<f64>,
    /// Seed of the evaluation envs.
    pub seed: u64,
}

/// What `summary.json` holds.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Summary {
    /// Algorithm.
    pub algo: String,
    /// Env.
    pub env: String,
    /// Root seed.
    pub seed: u64,
    /// Training iterations.
    pub iterations: u64,
    /// Env steps trained.
    pub env_steps: u64,
    /// Wall time of training, seconds.
    pub wall_s: f64,
    /// Mean return of the final deterministic evaluation.
    pub eval_return_mean: f64,
    /// Its standard deviation.
    pub eval_return_std: f64,
    /// Its number of episodes.
    pub eval_episodes: usize,
    /// The whole evaluation.
    pub eval: EvalReport,
}

/// Runs `episodes` deterministic episodes of `algo` on fresh envs seeded from `seed`.
///
/// Episodes are split evenly over up to 16 envs (env `i` runs its own quota), so the result does
/// not favour short episodes.
pub fn evaluate(
    registry: &Registry,
    config: &Config,
    algo: &mut dyn Algorithm,
    episodes: usize,
    seed: u64,
) -> Result<EvalReport> {
    let settings: TrainSettings = config.typed("train")?;
    let n = episodes.clamp(1, 16);
    let mut envs = build_envs(registry, config, n, !settings.deterministic)?;
    envs.reset(seed);
    let quota: Vec<usize> = (0..n)
        .map(|i| episodes / n + usize::from(i < episodes % n))
        .collect();
    let mut done = vec![0usize; n];
    let spec = envs.spec().clone();
    let mut actions: Vec<Vec<f32>> = spec
        .agents
        .iter()
        .map(|a| vec![0.0; n * a.action.flat_dim()])
        .collect();
    let mut finished: Vec<EpisodeStats> = Vec::new();
    while done.iter().zip(&quota).any(|(d, q)| d < q) {
        for (a, buf) in actions.iter_mut().enumerate() {
            let obs = envs.obs(a).to_vec();
            algo.act(a, &obs, true, buf);
        }
        let refs: Vec<&[f32]> = actions.iter().map(Vec::as_slice).collect();
        envs.step(&refs);
        for ep in envs.drain_finished() {
            if done[ep.env] < quota[ep.env] {
                done[ep.env] += 1;
                finished.push(ep);
            }
        }
    }
    let returns: Vec<f64> = finished.iter().map(|e| mean(&e.returns)).collect();
    let m = returns.iter().sum::<f64>() / returns.len().max(1) as f64;
    let var = returns.iter().map(|r| (r - m).powi(2)).sum::<f64>() / returns.len().max(1) as f64;
    let k = finished.len().max(1) as f64;
    Ok(EvalReport {
        episodes: finished.len(),
        return_mean: m,
        return_std: var.sqrt(),
        agent_return_mean: (0..spec.num_agents())
            .map(|a| {
                finished
                    .iter()
                    .map(|e| f64::from(e.returns[a]))
                    .sum::<f64>()
                    / k
            })
            .collect(),
        length_mean: finished.iter().map(|e| e.length as f64).sum::<f64>() / k,
        info_mean: spec
            .info
            .iter()
            .enumerate()
            .map(|(i, s)| {
                (
                    s.name.clone(),
                    finished.iter().map(|e| f64::from(e.info[i])).sum::<f64>() / k,
                )
            })
            .collect(),
        returns,
        seed,
    })
}

/// Loads a run directory's config and latest checkpoint and evaluates it.
pub fn evaluate_run(
    registry: &Registry,
    device: &Device,
    run_dir: &Path,
    episodes: usize,
    seed: u64,
) -> Result<EvalReport> {
    let cfg_path = run_dir.join("config.toml");
    let text = std::fs::read_to_string(&cfg_path).map_err(|e| ZooError::Checkpoint {
        path: cfg_path.clone(),
        reason: format!("not a run directory ({e})"),
    })?;
    let table: Table = text
        .parse()
        .map_err(|e: toml::de::Error| ZooError::Checkpoint {
            path: cfg_path.clone(),
            reason: e.to_string(),
        })?;
    let config = Config::new(table);
    validate(registry, &config)?;
    let envs = build_envs(registry, &config, 1, false)?;
    let mut algo = build_algo(registry, &config, device, &envs)?;
    algo.load(&CheckpointDir::of_run(run_dir).latest()?.join("algo"))?;
    evaluate(registry, &config, algo.as_mut(), episodes, seed)
}

//! `zoo compare`: trains the arms of a spec (resuming unfinished runs), evaluates every run with
//! the paper's protocol ([`super::eval`]), and writes a report (tables and figures).
//!
//! Layout of the output folder:
//!
//! ```text
//! OUT/spec.toml                         the spec as run
//! OUT/runs/<arm>/seed<S>/               ordinary run directories (+ eval/ns{X}.csv, eval.json)
//! OUT/reference/{still,random}/         the two untrained reference policies' evaluations
//! OUT/report/report.md                  tables (recomputable from the CSVs) and figure links
//! OUT/report/summary.csv                one row per arm and noise scale
//! OUT/report/figures/*.png|svg          box plots, alpha sweep, noise scales, objects, curves
//! ```

use super::eval::{self, Deterministic, EpisodeRecord, NoiseEval, Policy, Still, Uniform};
use super::report;
use crate::run::{
    ProgressReporter, RunProgress, last_env_steps, progress_line, read_run_config,
    resolve_train_config,
};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use std::time::Instant;
use zoo_core::checkpoint::{CheckpointDir, read_json, write_atomic};
use zoo_core::config::table_of;
use zoo_core::lock::DirLock;
use zoo_core::run::{Summary, TrainSettings, holds_run, train};
use zoo_core::{Config, ConfigError, Registry, ZooError};

/// A comparison spec (`assets/experiments/*.toml`).
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Spec {
    /// Settings shared by every arm.
    pub compare: Settings,
    /// Which arms each figure shows.
    #[serde(default)]
    pub figures: Figures,
    /// The trained arms (`[[arm]]` tables), in report order.
    #[serde(rename = "arm")]
    pub arms: Vec<Arm>,
}

/// The `[compare]` table.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Settings {
    /// Report title.
    pub title: String,
    /// Free text printed under the title (e.g. how the preset was scaled and why).
    #[serde(default)]
    pub description: String,
    /// Training seeds of every arm (an arm may override).
    pub seeds: Vec<u64>,
    /// Env-step budget of every run (an arm may override).
    pub steps: u64,
    /// Evaluation episodes per run and noise scale (MISSION §12: 1000).
    pub episodes: usize,
    /// Noise scales of the uniform evaluation throws (MISSION §12: 1.0, 1.2, 1.5).
    pub noise_scales: Vec<f64>,
    /// Seed of the evaluation envs: every policy meets the same throws.
    #[serde(default = "default_eval_seed")]
    pub eval_seed: u64,
    /// Parallel envs of the evaluation.
    #[serde(default = "default_eval_envs")]
    pub eval_envs: usize,
    /// `KEY=VALUE` overrides applied to every arm before its own (as `zoo train --set`).
    #[serde(default)]
    pub set: Vec<String>,
    /// The arm the others are compared with; `still` and `random` run in its env and config.
    #[serde(default = "default_baseline")]
    pub baseline: String,
    /// Runs trained at the same time (1: one after the other in this process). With more, each
    /// run is a `zoo train` child process (log: `OUT/logs/<arm>-seed<S>.log`), restarted from its
    /// last checkpoint up to 3 times if it dies, and is evaluated as soon as it is trained by a
    /// `zoo eval` child process in the same worker slot, on the same threads; give each a share
    /// of the cores with `train.threads` in `set` (e.g. 2 workers x `train.threads=1` on 2
    /// cores).
    #[serde(default = "default_compare_workers")]
    pub workers: usize,
    /// Seconds between the progress lines (env steps, rate, ETA) of the runs trained in child
    /// processes (`workers` > 1).
    #[serde(default = "default_progress_s")]
    pub progress_s: f64,
}

fn default_progress_s() -> f64 {
    300.0
}

fn default_compare_workers() -> usize {
    1
}

fn default_eval_seed() -> u64 {
    12_345
}
fn default_eval_envs() -> usize {
    64
}
fn default_baseline() -> String {
    "SA".into()
}

/// The `[figures]` table: arm names per figure (empty = every trained arm).
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Figures {
    /// Fig. 5: catcher-reward box plots of single-agent vs adversarial-cooperative arms (the
    /// `still` and `random` references are added).
    #[serde(default)]
    pub sa_vs_ha: Vec<String>,
    /// Fig. 6: the alpha sweep.
    #[serde(default)]
    pub alpha_sweep: Vec<String>,
    /// Fig. 7: arms compared at every noise scale.
    #[serde(default)]
    pub noise: Vec<String>,
    /// Fig. 8: per-object mean catcher reward.
    #[serde(default)]
    pub objects: Vec<String>,
}

/// One `[[arm]]`.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Arm {
    /// Name in tables and figures (also its folder name: letters, digits, `-`, `_`, `.`).
    pub name: String,
    /// Algorithm plugin.
    pub algo: String,
    /// Env plugin.
    pub env: String,
    /// `KEY=VALUE` overrides of this arm (after the shared ones).
    #[serde(default)]
    pub set: Vec<String>,
    /// Seeds (default: `[compare] seeds`).
    #[serde(default)]
    pub seeds: Option<Vec<u64>>,
    /// Budget in env steps (default: `[compare] steps`); per member for a PBT arm.
    #[serde(default)]
    pub steps: Option<u64>,
    /// Train each seed as a PBT population (`zoo pbt`) instead of one run; the member with the
    /// best objective is evaluated. `pbt.*` keys go in `set`.
    #[serde(default)]
    pub pbt: Option<PbtArm>,
}

/// `pbt = { population = N, workers = W }` of an arm.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PbtArm {
    /// Members of each seed's population.
    pub population: usize,
    /// Members training at the same time.
    #[serde(default = "default_workers")]
    pub workers: usize,
}

fn default_workers() -> usize {
    2
}

/// The two untrained reference policies, always evaluated.
pub const REFERENCES: [&str; 2] = ["still", "random"];

impl Spec {
    /// Reads and checks a spec file.
    pub fn load(path: &Path) -> Result<Self, ZooError> {
        Self::parse(&read_spec(path)?, &path.display().to_string())
    }

    /// Parses and checks a spec; `source` names it in errors.
    pub fn parse(text: &str, source: &str) -> Result<Self, ZooError> {
        let spec: Spec = toml::from_str(text).map_err(|e| ConfigError::File {
            path: source.into(),
            message: e.to_string(),
        })?;
        let invalid = |key: &str, reason: String| {
            ZooError::Config(ConfigError::Invalid {
                key: format!("{source}: {key}"),
                reason,
            })
        };
        if spec.arms.is_empty() {
            return Err(invalid("arm", "declare at least one [[arm]]".into()));
        }
        if spec.compare.noise_scales.is_empty() || spec.compare.episodes == 0 {
            return Err(invalid(
                "compare",
                "needs at least one noise scale and one episode".into(),
            ));
        }
        let p = spec.compare.progress_s;
        if !(p.is_finite() && p > 0.0 && p < 1e9) {
            return Err(invalid(
                "compare.progress_s",
                format!("{p}: give a number of seconds, more than 0"),
            ));
        }
        let mut names: Vec<&str> = REFERENCES.to_vec();
        for arm in &spec.arms {
            if arm.name.is_empty()
                || !arm
                    .name
                    .chars()
                    .all(|c| c.is_ascii_alphanumeric() || "-_.".contains(c))
            {
                return Err(invalid(
                    "arm.name",
                    format!("`{}`: use letters, digits, `-`, `_` and `.` only", arm.name),
                ));
            }
            if names.contains(&arm.name.as_str()) {
                return Err(invalid(
                    "arm.name",
                    format!("`{}` is used twice (or is a reference arm)", arm.name),
                ));
            }
            names.push(&arm.name);
            if spec.compare.workers == 0 {
                return Err(invalid("compare.workers", "must be at least 1".into()));
            }
            if arm
                .pbt
                .as_ref()
                .is_some_and(|p| p.population < 2 || p.workers == 0)
            {
                return Err(invalid(
                    &format!("arm `{}` pbt", arm.name),
                    "a population needs at least 2 members and 1 worker".into(),
                ));
            }
            if arm.seeds.as_ref().unwrap_or(&spec.compare.seeds).is_empty() {
                return Err(invalid(
                    &format!("arm `{}` seeds", arm.name),
                    "needs at least one seed".into(),
                ));
            }
        }
        let f = &spec.figures;
        for (fig, list) in [
            ("sa_vs_ha", &f.sa_vs_ha),
            ("alpha_sweep", &f.alpha_sweep),
            ("noise", &f.noise),
            ("objects", &f.objects),
        ] {
            for n in list {
                if !names.contains(&n.as_str()) {
                    return Err(invalid(
                        &format!("figures.{fig}"),
                        format!("no arm named `{n}`; arms: {}", names.join(", ")),
                    ));
                }
            }
        }
        Ok(spec)
    }

    /// The baseline arm (the named one, else the first).
    #[must_use]
    pub fn baseline(&self) -> &Arm {
        self.arms
            .iter()
            .find(|a| a.name == self.compare.baseline)
            .unwrap_or(&self.arms[0])
    }

    /// The seeds of `arm`.
    #[must_use]
    pub fn seeds<'a>(&'a self, arm: &'a Arm) -> &'a [u64] {
        arm.seeds.as_deref().unwrap_or(&self.compare.seeds)
    }

    /// The `KEY=VALUE` overrides of one run of `arm` (shared, the arm's, seed and budget).
    #[must_use]
    pub fn run_sets(&self, arm: &Arm, seed: u64) -> Vec<String> {
        let mut sets = self.compare.set.clone();
        sets.extend(arm.set.iter().cloned());
        sets.push(format!("train.seed={seed}"));
        sets.push(format!(
            "train.steps={}",
            arm.steps.unwrap_or(self.compare.steps)
        ));
        sets
    }
}

/// The text of a spec file; a missing, unreadable or non-UTF-8 file is bad input (exit code 2).
fn read_spec(path: &Path) -> Result<String, ZooError> {
    std::fs::read_to_string(path).map_err(|e| {
        ZooError::Config(ConfigError::File {
            path: path.display().to_string(),
            message: e.to_string(),
        })
    })
}

/// Where one run of an arm lives.
#[must_use]
pub fn run_dir(out: &Path, arm: &str, seed: u64) -> PathBuf {
    out.join("runs").join(arm).join(format!("seed{seed}"))
}

/// Where a reference policy's evaluation lives.
#[must_use]
pub fn reference_dir(out: &Path, name: &str) -> PathBuf {
    out.join("reference").join(name)
}

/// The `zoo train` (or, for a PBT arm, `zoo pbt`) command line equivalent to one run.
#[must_use]
pub fn train_command(spec: &Spec, arm: &Arm, seed: u64, dir: &Path) -> String {
    let (mut s, sets) = match &arm.pbt {
        None => (
            format!("zoo train --algo {} --env {}", arm.algo, arm.env),
            spec.run_sets(arm, seed),
        ),
        Some(p) => (
            format!(
                "zoo pbt --algo {} --env {} --population {} --workers {} --seed {seed} --steps {}",
                arm.algo,
                arm.env,
                p.population,
                p.workers,
                arm.steps.unwrap_or(spec.compare.steps)
            ),
            member_sets(spec, arm),
        ),
    };
    for set in sets {
        s.push_str(&format!(" --set '{set}'"));
    }
    match &arm.pbt {
        None => s.push_str(&format!(" --out {}", dir.display())),
        Some(_) => s.push_str(&format!(" --workspace {}", dir.display())),
    }
    s
}

/// The `KEY=VALUE` overrides of a PBT arm's members (shared and the arm's; `zoo pbt` adds each
/// member's seed and the budget).
fn member_sets(spec: &Spec, arm: &Arm) -> Vec<String> {
    let mut sets = spec.compare.set.clone();
    sets.extend(arm.set.iter().cloned());
    sets
}

/// The run directory whose policy represents one seed of `arm`: the run itself, or the best
/// member of a PBT population.
pub fn policy_run(out: &Path, arm: &Arm, seed: u64) -> Result<PathBuf, ZooError> {
    let dir = run_dir(out, &arm.name, seed);
    match arm.pbt {
        None => Ok(dir),
        Some(_) => crate::pbt::best_member(&dir).map(|(_, run)| run),
    }
}

/// Whether every member of the population in `ws` finished its budget.
fn population_finished(ws: &Path, p: &PbtArm) -> bool {
    (0..p.population).all(|k| {
        zoo_core::pbt::member_run_dir(ws, k)
            .join("summary.json")
            .exists()
    })
}

/// One run that `zoo compare` trains and evaluates in child processes (`[compare] workers` > 1).
struct ChildRun {
    /// `[k/n] ARM seed S`.
    tag: String,
    /// Its run directory.
    dir: PathBuf,
    /// `zoo train` arguments; `None`: trained already, only its evaluation is left.
    args: Option<Vec<String>>,
    /// `zoo eval` arguments: the spec's evaluation protocol, on the run's share of the cores.
    eval_args: Vec<String>,
    /// Where its output goes.
    log: PathBuf,
    /// Its budget in env steps (`train.steps`), for the progress lines.
    steps: u64,
}

/// `: catcher reward at ns 1.0 25.45 ± 39.07, success 4.2 %; ns 1.2 ...`, read from the run's
/// `eval.json` (empty if it cannot be read).
fn eval_summary(dir: &Path) -> String {
    let Ok(e) = read_json::<NoiseEval>(&dir.join("eval.json")) else {
        return String::new();
    };
    let parts: Vec<String> = e
        .noise_scales
        .iter()
        .map(|r| {
            format!(
                "ns {:?} {:.2} ± {:.2}, success {:.1} %",
                r.noise_scale,
                r.catch_reward.mean,
                r.catch_reward.std,
                100.0 * r.success_rate
            )
        })
        .collect();
    format!(": catcher reward at {}", parts.join("; "))
}

/// What a worker slot of [`train_children`] does for a run.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Job {
    /// Train it (after `restarts` restarts from its last checkpoint).
    Train { restarts: u32 },
    /// Evaluate it with the spec's protocol (`zoo eval --noise-scales`).
    Eval,
}

/// `zoo eval` arguments of the spec's protocol for the run in `dir`, on `threads` threads.
fn eval_args(c: &Settings, dir: &Path, threads: usize) -> Vec<String> {
    let scales: Vec<String> = c.noise_scales.iter().map(|ns| format!("{ns:?}")).collect();
    vec![
        "eval".into(),
        "--run".into(),
        dir.display().to_string(),
        "--episodes".into(),
        c.episodes.to_string(),
        "--noise-scales".into(),
        scales.join(","),
        "--seed".into(),
        c.eval_seed.to_string(),
        "--num-envs".into(),
        c.eval_envs.to_string(),
        "--threads".into(),
        threads.to_string(),
    ]
}

/// The `zoo train` arguments of one run: a resume of its directory, or the equivalent command of
/// [`train_command`] (the same sets, so the same config, which `check_same_config` checks again
/// on the next invocation).
fn child_args(spec: &Spec, arm: &Arm, seed: u64, dir: &Path, resume: bool) -> Vec<String> {
    if resume {
        return resume_args(dir);
    }
    let d = dir.display().to_string();
    let mut args = vec![
        "train".into(),
        "--algo".into(),
        arm.algo.clone(),
        "--env".into(),
        arm.env.clone(),
    ];
    for s in spec.run_sets(arm, seed) {
        args.push("--set".into());
        args.push(s);
    }
    args.extend(["--out".into(), d, "--quiet".into()]);
    args
}

/// `zoo train --resume DIR --quiet`.
fn resume_args(dir: &Path) -> Vec<String> {
    vec![
        "train".into(),
        "--resume".into(),
        dir.display().to_string(),
        "--quiet".into(),
    ]
}

/// A child process of [`train_children`] and what it is doing.
struct Running {
    /// Index into the runs.
    run: usize,
    /// Training or evaluating.
    job: Job,
    /// The `zoo train` or `zoo eval` process.
    child: std::process::Child,
    /// When it started.
    started: Instant,
    /// Its env steps and rate, read from its `metrics.csv`.
    progress: RunProgress,
}

/// Trains `runs` as `zoo train` child processes and evaluates each as soon as it is trained, as a
/// `zoo eval` child process, at most `workers` children at a time. A training child that dies
/// (not exit code 2, bad input, nor 130/143, stopped by a signal) is restarted from its last
/// checkpoint up to 3 times; an evaluation that fails is left to the evaluation pass after this
/// one. Returns an error naming the runs that failed or were stopped, after the others finished.
/// A SIGTERM / SIGINT to this process (once [`crate::signals`] handles them) is passed on to the
/// running children (training ones stop after a checkpoint); no new child starts. Every
/// `progress` it prints each training child's env steps, rate and ETA (the children themselves run
/// `--quiet`: their logs hold only what goes wrong, and the evaluations' tables).
fn train_children(
    runs: &[ChildRun],
    workers: usize,
    progress: std::time::Duration,
    say: &dyn Fn(String),
) -> Result<(), ZooError> {
    if runs.is_empty() {
        return Ok(());
    }
    let exe = std::env::current_exe().map_err(|e| ZooError::io("current executable", e))?;
    let mut queue: std::collections::VecDeque<(usize, Job)> = runs
        .iter()
        .enumerate()
        .map(|(i, r)| {
            let job = match r.args {
                Some(_) => Job::Train { restarts: 0 },
                None => Job::Eval,
            };
            (i, job)
        })
        .collect();
    let mut running: Vec<Running> = Vec::new();
    let mut last_progress = Instant::now();
    let mut failed: Vec<String> = Vec::new();
    let mut relay = crate::signals::StopRelay::default();
    loop {
        // SIGTERM / SIGINT to zoo compare: no new child, the running ones are asked to stop
        // (each after a checkpoint), and their runs resume on the next invocation.
        let children = running.iter().map(|c| (c.run, c.child.id()));
        if relay.check(children, |i, pid| {
            say(format!(
                "{}: stop request passed on to its child process (pid {pid})",
                runs[i].tag
            ));
        }) {
            for (i, _) in queue.drain(..) {
                failed.push(format!(
                    "{} (not started: stopped by a signal)",
                    runs[i].tag
                ));
            }
        }
        while running.len() < workers {
            let Some((i, job)) = queue.pop_front() else {
                break;
            };
            let r = &runs[i];
            if let Some(parent) = r.log.parent() {
                std::fs::create_dir_all(parent).map_err(|e| ZooError::io(parent, e))?;
            }
            let log = std::fs::OpenOptions::new()
                .create(true)
                .append(true)
                .open(&r.log)
                .map_err(|e| ZooError::io(&r.log, e))?;
            let err = log.try_clone().map_err(|e| ZooError::io(&r.log, e))?;
            let args = match (job, &r.args) {
                // A restart resumes the checkpoint the dead child left.
                (Job::Train { restarts }, _)
                    if restarts > 0 && CheckpointDir::of_run(&r.dir).latest().is_ok() =>
                {
                    resume_args(&r.dir)
                }
                (Job::Train { .. }, Some(args)) => args.clone(),
                _ => r.eval_args.clone(),
            };
            let child = std::process::Command::new(&exe)
                .args(&args)
                .stdin(std::process::Stdio::null())
                .stdout(log)
                .stderr(err)
                .spawn()
                .map_err(|e| ZooError::io(&exe, e))?;
            let doing = match job {
                Job::Train { .. } => "training",
                Job::Eval => "evaluating",
            };
            say(format!(
                "{}: {doing} in a child process (pid {}, log {})",
                r.tag,
                child.id(),
                r.log.display()
            ));
            running.push(Running {
                run: i,
                job,
                child,
                started: Instant::now(),
                progress: RunProgress::new(&r.dir),
            });
        }
        if running.is_empty() {
            break;
        }
        std::thread::sleep(std::time::Duration::from_millis(200));
        if last_progress.elapsed() >= progress {
            last_progress = Instant::now();
            for c in running.iter_mut().filter(|c| c.job != Job::Eval) {
                let r = &runs[c.run];
                if let Some(line) = c.progress.line(&r.tag, r.steps) {
                    say(line);
                }
            }
        }
        let mut k = 0;
        while k < running.len() {
            let Some(status) = running[k]
                .child
                .try_wait()
                .map_err(|e| ZooError::io(&exe, e))?
            else {
                k += 1;
                continue;
            };
            let Running {
                run: i,
                job,
                started: t0,
                ..
            } = running.swap_remove(k);
            let r = &runs[i];
            let took = t0.elapsed().as_secs_f64();
            let Job::Train { restarts } = job else {
                if status.success() {
                    say(format!(
                        "{}: evaluated in {took:.0} s{}",
                        r.tag,
                        eval_summary(&r.dir)
                    ));
                } else if zoo_core::run::stop_requested() {
                    say(format!("{}: evaluation stopped by a signal", r.tag));
                    failed.push(format!("{} (evaluation stopped by a signal)", r.tag));
                } else {
                    say(format!(
                        "{}: evaluation failed ({status}; see {}); it is evaluated again after \
                         the training",
                        r.tag,
                        r.log.display()
                    ));
                }
                continue;
            };
            if status.success() {
                say(format!("{}: trained in {took:.0} s", r.tag));
                // Its evaluation next, before any other run's training: results as they come.
                queue.push_front((i, Job::Eval));
            } else if matches!(status.code(), Some(130 | 143)) {
                // Stopped by SIGINT / SIGTERM after a checkpoint: a person or a scheduler asked.
                say(format!(
                    "{}: stopped by a signal after a checkpoint; rerun zoo compare to resume it",
                    r.tag
                ));
                failed.push(format!("{} (stopped by a signal)", r.tag));
            } else if status.code() != Some(2) && restarts < 3 {
                say(format!(
                    "{}: exited abnormally ({status}); restart {} of 3 from its last checkpoint",
                    r.tag,
                    restarts + 1
                ));
                queue.push_front((
                    i,
                    Job::Train {
                        restarts: restarts + 1,
                    },
                ));
            } else {
                say(format!(
                    "{}: failed ({status}); see {}",
                    r.tag,
                    r.log.display()
                ));
                failed.push(format!("{} (log {})", r.tag, r.log.display()));
            }
        }
    }
    if failed.is_empty() {
        Ok(())
    } else {
        Err(ZooError::Other(format!(
            "compare: runs failed: {}",
            failed.join(", ")
        )))
    }
}

/// Where the comparison of `spec_path` in `out` stands, read from its files only (no lock is
/// taken, so it can be asked while a `zoo compare` runs): a line per run (trained, training at N
/// of M env steps and how long ago its last row was written, or not started; its protocol numbers
/// once evaluated), the references, and whether the report is written.
pub fn status(spec_path: &Path, out: &Path) -> Result<String, ZooError> {
    let spec = Spec::load(spec_path)?;
    let c = &spec.compare;
    let mut lines = vec![format!("{} ({})", c.title, out.display())];
    let (mut total, mut trained, mut evaluated_runs) = (0, 0, 0);
    for arm in &spec.arms {
        for &seed in spec.seeds(arm) {
            total += 1;
            let dir = run_dir(out, &arm.name, seed);
            let steps = arm.steps.unwrap_or(c.steps);
            let done = match &arm.pbt {
                Some(p) => population_finished(&dir, p),
                None => dir.join("summary.json").exists(),
            };
            let state = match (&arm.pbt, done) {
                (Some(p), true) => format!("trained (population of {})", p.population),
                (Some(p), false) if dir.exists() => {
                    format!("population of {} in progress", p.population)
                }
                (None, true) => "trained".into(),
                (None, false) if let Some(at) = last_env_steps(&dir) => {
                    let ago = std::fs::metadata(dir.join("metrics.csv"))
                        .and_then(|m| m.modified())
                        .ok()
                        .and_then(|t| t.elapsed().ok())
                        .map_or(String::new(), |d| {
                            format!(", last row {:.0} s ago", d.as_secs_f64())
                        });
                    format!("{}{ago}", progress_line("training", at, steps, None))
                }
                _ => "not started".into(),
            };
            trained += usize::from(done);
            let eval = if evaluated(&dir, c)? {
                evaluated_runs += 1;
                format!("; evaluated{}", eval_summary(&dir))
            } else {
                String::new()
            };
            lines.push(format!("{} seed {seed}: {state}{eval}", arm.name));
        }
    }
    for name in REFERENCES {
        let dir = reference_dir(out, name);
        let state = if evaluated(&dir, c)? {
            format!("evaluated{}", eval_summary(&dir))
        } else {
            "not evaluated".into()
        };
        lines.push(format!("reference `{name}`: {state}"));
    }
    let report = out.join("report").join("report.md");
    lines.push(format!(
        "{trained} of {total} runs trained, {evaluated_runs} evaluated; report: {}",
        if report.exists() {
            report.display().to_string()
        } else {
            "not written yet".into()
        }
    ));
    Ok(lines.join("\n"))
}

/// Runs the whole comparison: train what is missing, evaluate what is not evaluated, report.
pub fn compare(
    registry: &Registry,
    device: &burn::tensor::Device,
    spec_path: &Path,
    out: &Path,
    quiet: bool,
) -> Result<PathBuf, ZooError> {
    let started = Instant::now();
    let text = read_spec(spec_path)?;
    let spec = Spec::parse(&text, &spec_path.display().to_string())?;
    // Resolve every run's config before training anything, so a bad key fails at once.
    let mut runs: Vec<(usize, u64, Config, PathBuf)> = Vec::new();
    for (i, arm) in spec.arms.iter().enumerate() {
        for &seed in spec.seeds(arm) {
            let mut sets = spec.run_sets(arm, seed);
            // A PBT arm's `pbt.*` keys are checked by its members (the section is built there).
            sets.retain(|s| arm.pbt.is_none() || !s.trim_start().starts_with("pbt."));
            let config = resolve_train_config(registry, &arm.algo, &arm.env, None, &sets, true)?;
            let settings = zoo_core::run::validate(registry, &config)?;
            // Refuse what cannot fit in memory now, not hours later (a PBT arm's members check
            // their own runs).
            if arm.pbt.is_none()
                && let Some((available, source)) = crate::memory::available()
            {
                let mut e = crate::memory::estimate(registry, device, &config, settings.num_envs)?;
                let key = format!("arm `{}`: train.num_envs", arm.name);
                e.check(&key, available, &source)?;
                (e.num_envs, e.horizon) = (spec.compare.eval_envs, 0);
                e.check("compare.eval_envs", available, &source)?;
            }
            runs.push((i, seed, config, run_dir(out, &arm.name, seed)));
        }
    }
    // One `zoo compare` per output folder; each run directory is locked while it trains too.
    let _out_lock = DirLock::acquire(out)?;
    write_atomic(&out.join("spec.toml"), text.as_bytes())?;
    let say = |s: String| {
        if !quiet {
            eprintln!("{s}");
        }
    };
    let total = runs.len();
    let mut children: Vec<ChildRun> = Vec::new();
    for (k, (i, seed, config, dir)) in runs.iter().enumerate() {
        let arm = &spec.arms[*i];
        let tag = format!("[{}/{total}] {} seed {seed}", k + 1, arm.name);
        if let Some(p) = &arm.pbt {
            if population_finished(dir, p) {
                say(format!("{tag}: trained (population of {})", p.population));
                continue;
            }
            say(format!(
                "{tag}: population of {} ({} at a time) in {}",
                p.population,
                p.workers,
                dir.display()
            ));
            let settings: TrainSettings = config.typed("train")?;
            crate::pbt::run_population(&crate::pbt::PopulationSpec {
                algo: arm.algo.clone(),
                env: arm.env.clone(),
                population: p.population,
                workers: p.workers,
                workspace: dir.clone(),
                steps: Some(settings.steps),
                config: None,
                sets: member_sets(&spec, arm),
                member_sets: Default::default(),
                seed: *seed,
                max_restarts: 3,
                exe: None,
                quiet,
                progress: Some(std::time::Duration::from_secs_f64(spec.compare.progress_s)),
            })?;
            continue;
        }
        let settings: TrainSettings = config.typed("train")?;
        let child = |args: Option<Vec<String>>| ChildRun {
            tag: tag.clone(),
            dir: dir.clone(),
            args,
            eval_args: eval_args(&spec.compare, dir, settings.threads),
            log: out
                .join("logs")
                .join(format!("{}-seed{seed}.log", arm.name)),
            steps: settings.steps,
        };
        if dir.join("summary.json").exists() {
            check_same_config(dir, config)?;
            say(format!("{tag}: trained"));
            if spec.compare.workers > 1 && !evaluated(dir, &spec.compare)? {
                children.push(child(None));
            }
            continue;
        }
        let run_lock = DirLock::acquire(dir)?;
        let resume = CheckpointDir::of_run(dir).latest().is_ok();
        if resume {
            check_same_config(dir, config)?;
        } else if holds_run(dir) {
            // Started but never checkpointed: nothing to keep.
            run_lock.clear()?;
        }
        if spec.compare.workers > 1 {
            drop(run_lock);
            children.push(child(Some(child_args(&spec, arm, *seed, dir, resume))));
            continue;
        }
        if resume {
            say(format!("{tag}: resuming {}", dir.display()));
        } else {
            say(format!("{tag}: training into {}", dir.display()));
        }
        let mut bar = ProgressReporter::new(settings.steps, quiet);
        let s = train(registry, device, config, dir, resume, &mut |p| {
            bar.update(p)
        })?;
        bar.finish();
        drop(run_lock);
        say(format!(
            "{tag}: {} env steps in {:.0} s",
            s.env_steps, s.wall_s
        ));
    }
    let progress = std::time::Duration::from_secs_f64(spec.compare.progress_s);
    train_children(&children, spec.compare.workers, progress, &say)?;
    let c = &spec.compare;
    let eval_bar = |label: &str, ns: f64, done: usize| {
        if !quiet && (done == c.episodes || done.is_multiple_of(100)) {
            eprintln!("  eval {label} ns {ns:?}: {done}/{} episodes", c.episodes);
        }
    };
    for (i, seed, config, dir) in &runs {
        let arm = &spec.arms[*i];
        if evaluated(dir, c)? {
            continue;
        }
        let policy_dir = policy_run(out, arm, *seed)?;
        say(format!(
            "evaluating {} seed {seed} ({})",
            arm.name,
            policy_dir.display()
        ));
        // A PBT member's own config (its seed; mutated values live in its checkpoint).
        let config = &if arm.pbt.is_some() {
            read_run_config(&policy_dir)?
        } else {
            config.clone()
        };
        let mut algo = crate::run::load_policy(registry, device, &policy_dir, config)?;
        let label = format!("{} seed {seed}", arm.name);
        eval::evaluate_noise_scales(
            registry,
            config,
            &mut Deterministic(algo.as_mut()),
            c.episodes,
            &c.noise_scales,
            c.eval_seed,
            c.eval_envs,
            dir,
            &mut |ns, d, _| eval_bar(&label, ns, d),
        )?;
    }
    let base = spec.baseline();
    let base_config = &runs
        .iter()
        .find(|r| spec.arms[r.0].name == base.name)
        .expect("the baseline arm has a run")
        .2;
    let ref_config = reference_config(registry, base_config)?;
    for name in REFERENCES {
        let dir = reference_dir(out, name);
        if evaluated(&dir, c)? {
            continue;
        }
        say(format!("evaluating reference `{name}` on {}", base.env));
        let mut still = Still;
        let mut random = Uniform::for_config(registry, &ref_config, c.eval_seed)?;
        let policy: &mut dyn Policy = if name == "still" {
            &mut still
        } else {
            &mut random
        };
        eval::evaluate_noise_scales(
            registry,
            &ref_config,
            policy,
            c.episodes,
            &c.noise_scales,
            c.eval_seed,
            c.eval_envs,
            &dir,
            &mut |ns, d, _| eval_bar(name, ns, d),
        )?;
    }
    let report_dir = out.join("report");
    report::write(
        &spec,
        spec_path,
        out,
        &report_dir,
        started.elapsed().as_secs_f64(),
    )?;
    say(format!(
        "report: {}",
        report_dir.join("report.md").display()
    ));
    Ok(report_dir)
}

/// The config `still` and `random` run in: the baseline run's `[train]` and `[env]`.
fn reference_config(registry: &Registry, base: &Config) -> Result<Config, ZooError> {
    let mut t = toml::Table::new();
    let train: TrainSettings = base.typed("train")?;
    registry.env(&train.env)?;
    t.insert("train".into(), toml::Value::Table(table_of(&train)));
    t.insert(
        "env".into(),
        toml::Value::Table(base.section("env")?.clone()),
    );
    Ok(Config::new(t))
}

/// Whether `dir` holds an evaluation with this spec's episodes, seed and noise scales.
fn evaluated(dir: &Path, c: &Settings) -> Result<bool, ZooError> {
    let path = dir.join("eval.json");
    if !path.exists() {
        return Ok(false);
    }
    let Ok(e) = read_json::<NoiseEval>(&path) else {
        return Ok(false);
    };
    let same = e.episodes == c.episodes
        && e.seed == c.eval_seed
        && e.noise_scales.len() == c.noise_scales.len()
        && e.noise_scales
            .iter()
            .zip(&c.noise_scales)
            .all(|(r, ns)| r.noise_scale == *ns && dir.join(&r.csv).exists());
    Ok(same)
}

/// Refuses to continue a run whose stored config differs from what the spec now resolves to.
fn check_same_config(dir: &Path, config: &Config) -> Result<(), ZooError> {
    let stored = read_run_config(dir)?;
    if stored.to_toml_string() != config.to_toml_string() {
        return Err(ZooError::Checkpoint {
            path: dir.into(),
            reason: "this run was made with a different config than the spec now gives; \
                     restore the spec, or move the run away to train it afresh"
                .into(),
        });
    }
    Ok(())
}

/// The pooled evaluation episodes of one arm (every seed, or the reference) at `ns`.
pub fn arm_records(
    spec: &Spec,
    out: &Path,
    arm: &str,
    ns: f64,
) -> Result<Vec<Vec<EpisodeRecord>>, ZooError> {
    let dirs: Vec<PathBuf> = if REFERENCES.contains(&arm) {
        vec![reference_dir(out, arm)]
    } else {
        let a = spec
            .arms
            .iter()
            .find(|a| a.name == arm)
            .expect("arm names are checked");
        spec.seeds(a)
            .iter()
            .map(|s| run_dir(out, arm, *s))
            .collect()
    };
    dirs.iter()
        .map(|d| eval::read_csv(&d.join("eval").join(eval::csv_name(ns))))
        .collect()
}

/// The training summaries of one arm's runs (every member of a PBT arm's populations).
pub fn arm_summaries(spec: &Spec, out: &Path, arm: &Arm) -> Result<Vec<Summary>, ZooError> {
    let mut dirs = Vec::new();
    for s in spec.seeds(arm) {
        let dir = run_dir(out, &arm.name, *s);
        match &arm.pbt {
            None => dirs.push(dir),
            Some(p) => {
                dirs.extend((0..p.population).map(|k| zoo_core::pbt::member_run_dir(&dir, k)));
            }
        }
    }
    dirs.iter()
        .map(|d| read_json(&d.join("summary.json")))
        .collect()
}

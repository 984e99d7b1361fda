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
//! OUT/slurm/                            with the Slurm launcher: job.sh, jobs.json, logs/
//! ```
//!
//! The spec's tables and where each run lives are in [`super::spec`]; submitting the runs as Slurm
//! jobs instead of training them here is [`super::slurm`].

use super::eval::{self, Deterministic, NoiseEval, Policy, Still, Uniform};
use super::report;
use super::spec::{
    Arm, Launcher, REFERENCES, Settings, Spec, evaluated, member_sets, policy_run,
    population_finished, read_spec, reference_dir, run_dir,
};
use crate::run::{
    ProgressReporter, RunProgress, last_env_steps, progress_line, read_run_config,
    resolve_train_config,
};
use std::path::{Path, PathBuf};
use std::time::Instant;
use zoo_core::checkpoint::{CheckpointDir, read_json, write_atomic};
use zoo_core::config::table_of;
use zoo_core::dist::{Alone, Ranks};
use zoo_core::lock::DirLock;
use zoo_core::run::{TrainSettings, holds_run, train};
use zoo_core::{Config, Registry, ZooError};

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
    let mut children = Children::new(runs, say)?;
    let mut last_progress = Instant::now();
    let mut relay = crate::signals::StopRelay::default();
    loop {
        children.pass_on_stop(&mut relay);
        children.start(workers)?;
        if children.running.is_empty() {
            break;
        }
        std::thread::sleep(std::time::Duration::from_millis(200));
        if last_progress.elapsed() >= progress {
            last_progress = Instant::now();
            children.say_progress();
        }
        children.reap()?;
    }
    children.outcome()
}

/// What [`train_children`] keeps track of: the jobs waiting, the children running, the runs
/// that failed.
struct Children<'a> {
    /// The runs.
    runs: &'a [ChildRun],
    /// This executable (`zoo`), what the children run.
    exe: PathBuf,
    /// Where the messages go.
    say: &'a dyn Fn(String),
    /// The jobs not started yet, next first.
    queue: std::collections::VecDeque<(usize, Job)>,
    /// The children running.
    running: Vec<Running>,
    /// `TAG (why)` of each run that failed or was stopped.
    failed: Vec<String>,
}

impl<'a> Children<'a> {
    /// Every run queued: its training, or its evaluation if it is trained.
    fn new(runs: &'a [ChildRun], say: &'a dyn Fn(String)) -> Result<Self, ZooError> {
        let exe = std::env::current_exe().map_err(|e| ZooError::io("current executable", e))?;
        let queue = runs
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
        Ok(Self {
            runs,
            exe,
            say,
            queue,
            running: Vec::new(),
            failed: Vec::new(),
        })
    }

    /// After a SIGTERM / SIGINT to zoo compare: no new child, the running ones are asked to stop
    /// (each after a checkpoint), and their runs resume on the next invocation.
    fn pass_on_stop(&mut self, relay: &mut crate::signals::StopRelay) {
        let children = self.running.iter().map(|c| (c.run, c.child.id()));
        if relay.check(children, |i, pid| {
            (self.say)(format!(
                "{}: stop request passed on to its child process (pid {pid})",
                self.runs[i].tag
            ));
        }) {
            for (i, _) in self.queue.drain(..) {
                self.failed.push(format!(
                    "{} (not started: stopped by a signal)",
                    self.runs[i].tag
                ));
            }
        }
    }

    /// Starts queued jobs until `workers` children run or none is left.
    fn start(&mut self, workers: usize) -> Result<(), ZooError> {
        while self.running.len() < workers {
            let Some((i, job)) = self.queue.pop_front() else {
                break;
            };
            let child = self.spawn(i, job)?;
            self.running.push(child);
        }
        Ok(())
    }

    /// Starts `job` for run `i` as a child process writing to the run's log.
    fn spawn(&self, i: usize, job: Job) -> Result<Running, ZooError> {
        let r = &self.runs[i];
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
        let child = std::process::Command::new(&self.exe)
            .args(&args)
            .stdin(std::process::Stdio::null())
            .stdout(log)
            .stderr(err)
            .spawn()
            .map_err(|e| ZooError::io(&self.exe, e))?;
        let doing = match job {
            Job::Train { .. } => "training",
            Job::Eval => "evaluating",
        };
        (self.say)(format!(
            "{}: {doing} in a child process (pid {}, log {})",
            r.tag,
            child.id(),
            r.log.display()
        ));
        Ok(Running {
            run: i,
            job,
            child,
            started: Instant::now(),
            progress: RunProgress::new(&r.dir),
        })
    }

    /// Each training child's env steps, rate and ETA.
    fn say_progress(&mut self) {
        for c in self.running.iter_mut().filter(|c| c.job != Job::Eval) {
            let r = &self.runs[c.run];
            if let Some(line) = c.progress.line(&r.tag, r.steps) {
                (self.say)(line);
            }
        }
    }

    /// Handles every child that has exited since the last call.
    fn reap(&mut self) -> Result<(), ZooError> {
        let mut k = 0;
        while k < self.running.len() {
            let Some(status) = self.running[k]
                .child
                .try_wait()
                .map_err(|e| ZooError::io(&self.exe, e))?
            else {
                k += 1;
                continue;
            };
            let Running {
                run: i,
                job,
                started: t0,
                ..
            } = self.running.swap_remove(k);
            let took = t0.elapsed().as_secs_f64();
            match job {
                Job::Train { restarts } => self.trained(i, restarts, status, took),
                Job::Eval => self.evaluated(i, status, took),
            }
        }
        Ok(())
    }

    /// Run `i`'s evaluation child exited with `status` after `took` seconds.
    fn evaluated(&mut self, i: usize, status: std::process::ExitStatus, took: f64) {
        let r = &self.runs[i];
        if status.success() {
            (self.say)(format!(
                "{}: evaluated in {took:.0} s{}",
                r.tag,
                eval_summary(&r.dir)
            ));
        } else if zoo_core::run::stop_requested() {
            (self.say)(format!("{}: evaluation stopped by a signal", r.tag));
            self.failed
                .push(format!("{} (evaluation stopped by a signal)", r.tag));
        } else {
            (self.say)(format!(
                "{}: evaluation failed ({status}; see {}); it is evaluated again after \
                 the training",
                r.tag,
                r.log.display()
            ));
        }
    }

    /// Run `i`'s training child (after `restarts` restarts) exited with `status` after `took`
    /// seconds: its evaluation next, a restart, or a failure.
    fn trained(&mut self, i: usize, restarts: u32, status: std::process::ExitStatus, took: f64) {
        let r = &self.runs[i];
        if status.success() {
            (self.say)(format!("{}: trained in {took:.0} s", r.tag));
            // Its evaluation next, before any other run's training: results as they come.
            self.queue.push_front((i, Job::Eval));
        } else if matches!(status.code(), Some(130 | 143)) {
            // Stopped by SIGINT / SIGTERM after a checkpoint: a person or a scheduler asked.
            (self.say)(format!(
                "{}: stopped by a signal after a checkpoint; rerun zoo compare to resume it",
                r.tag
            ));
            self.failed.push(format!("{} (stopped by a signal)", r.tag));
        } else if status.code() != Some(2) && restarts < 3 {
            (self.say)(format!(
                "{}: exited abnormally ({status}); restart {} of 3 from its last checkpoint",
                r.tag,
                restarts + 1
            ));
            self.queue.push_front((
                i,
                Job::Train {
                    restarts: restarts + 1,
                },
            ));
        } else {
            (self.say)(format!(
                "{}: failed ({status}); see {}",
                r.tag,
                r.log.display()
            ));
            self.failed
                .push(format!("{} (log {})", r.tag, r.log.display()));
        }
    }

    /// An error naming the runs that failed or were stopped, if any.
    fn outcome(self) -> Result<(), ZooError> {
        if self.failed.is_empty() {
            Ok(())
        } else {
            Err(ZooError::Other(format!(
                "compare: runs failed: {}",
                self.failed.join(", ")
            )))
        }
    }
}

/// Where the comparison of `spec_path` in `out` stands, read from its files only (no lock is
/// taken, so it can be asked while a `zoo compare` runs): a line per run (trained, training at N
/// of M env steps and how long ago its last row was written, or not started; its protocol numbers
/// once evaluated), the references, whether the report is written, and, after a Slurm
/// submission, each job with its state.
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
    lines.extend(super::slurm::status_lines(out)?);
    Ok(lines.join("\n"))
}

/// One (arm, seed) run of a spec, its config resolved.
#[derive(Clone, Debug)]
pub struct PlannedRun {
    /// Index of its arm in the spec.
    pub arm: usize,
    /// Its training seed.
    pub seed: u64,
    /// Its resolved config (a PBT arm: the population's, without its `pbt.*` keys).
    pub config: Config,
    /// Its run directory (a PBT arm: the population's workspace).
    pub dir: PathBuf,
}

/// How `zoo compare` is asked to run (the command line's part).
#[derive(Clone, Debug, Default)]
pub struct Options {
    /// Only the report and errors.
    pub quiet: bool,
    /// Submit to Slurm whatever the spec's `launcher` says (`--slurm`).
    pub slurm: bool,
    /// More `sbatch` options, after the spec's `[compare.slurm] sbatch_args` (`--sbatch-arg`).
    pub sbatch_args: Vec<String>,
}

/// What an invocation of [`compare`] did.
#[derive(Clone, Debug)]
pub enum Outcome {
    /// Everything ran here: the report folder.
    Report(PathBuf),
    /// The unfinished work was submitted to Slurm: what was submitted and kept, one line each.
    Submitted(String),
}

/// Resolves every run's config before training anything, so a bad key fails at once, and refuses
/// what cannot fit in memory now rather than hours later.
pub fn plan(
    registry: &Registry,
    device: &burn::tensor::Device,
    spec: &Spec,
    out: &Path,
) -> Result<Vec<PlannedRun>, ZooError> {
    let mut runs = Vec::new();
    for (i, arm) in spec.arms.iter().enumerate() {
        for &seed in spec.seeds(arm) {
            let mut sets = spec.run_sets(arm, seed);
            // A PBT arm's `pbt.*` keys are checked by its members (the section is built there).
            sets.retain(|s| arm.pbt.is_none() || !s.trim_start().starts_with("pbt."));
            let config = resolve_train_config(registry, &arm.algo, &arm.env, None, &sets, true)?;
            let settings = zoo_core::run::validate(registry, &config)?;
            // A PBT arm's members check their own runs.
            if arm.pbt.is_none()
                && let Some((available, source)) = crate::memory::available()
            {
                let mut e = crate::memory::estimate(registry, device, &config, settings.num_envs)?;
                let key = format!("arm `{}`: train.num_envs", arm.name);
                e.check(&key, available, &source)?;
                (e.num_envs, e.horizon) = (spec.compare.eval_envs, 0);
                e.check("compare.eval_envs", available, &source)?;
            }
            runs.push(PlannedRun {
                arm: i,
                seed,
                config,
                dir: run_dir(out, &arm.name, seed),
            });
        }
    }
    Ok(runs)
}

/// Prints `s` on stderr unless quiet.
fn sayer(quiet: bool) -> impl Fn(String) {
    move |s: String| {
        if !quiet {
            eprintln!("{s}");
        }
    }
}

/// Runs the whole comparison: train what is missing, evaluate what is not evaluated, report; or,
/// with the Slurm launcher, submit what is unfinished as jobs ([`super::slurm`]).
pub fn compare(
    registry: &Registry,
    device: &burn::tensor::Device,
    spec_path: &Path,
    out: &Path,
    opts: &Options,
) -> Result<Outcome, ZooError> {
    let started = Instant::now();
    let text = read_spec(spec_path)?;
    let spec = Spec::parse(&text, &spec_path.display().to_string())?;
    let runs = plan(registry, device, &spec, out)?;
    let slurm = opts.slurm || spec.compare.launcher == Launcher::Slurm;
    if slurm {
        super::slurm::check_tools()?;
    }
    // One `zoo compare` per output folder; each run directory is locked while it trains too.
    let _out_lock = DirLock::acquire(out)?;
    write_atomic(&out.join("spec.toml"), text.as_bytes())?;
    let say = sayer(opts.quiet);
    if slurm {
        let mut sbatch_args = spec.compare.slurm.sbatch_args.clone();
        sbatch_args.extend(opts.sbatch_args.iter().cloned());
        let submitted = super::slurm::submit(&spec, &runs, out, &sbatch_args)?;
        return Ok(Outcome::Submitted(submitted));
    }
    train_all(registry, device, &spec, &runs, out, opts.quiet, &say)?;
    for run in &runs {
        evaluate_run(registry, device, &spec, out, run, opts.quiet, &say)?;
    }
    finish(
        registry, &spec, spec_path, &runs, out, started, opts.quiet, &say,
    )
    .map(Outcome::Report)
}

/// Trains every run that is not trained: one after the other in this process, or as child
/// processes (`[compare] workers` > 1, evaluated there too); a PBT arm's seed as a population.
fn train_all(
    registry: &Registry,
    device: &burn::tensor::Device,
    spec: &Spec,
    runs: &[PlannedRun],
    out: &Path,
    quiet: bool,
    say: &dyn Fn(String),
) -> Result<(), ZooError> {
    let total = runs.len();
    let mut children: Vec<ChildRun> = Vec::new();
    for (k, run) in runs.iter().enumerate() {
        let arm = &spec.arms[run.arm];
        let (seed, dir) = (run.seed, &run.dir);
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
            crate::pbt::run_population(&population_spec(spec, run, quiet)?)?;
            continue;
        }
        let settings: TrainSettings = run.config.typed("train")?;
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
            check_same_config(dir, &run.config)?;
            say(format!("{tag}: trained"));
            if spec.compare.workers > 1 && !evaluated(dir, &spec.compare)? {
                children.push(child(None));
            }
            continue;
        }
        if spec.compare.workers > 1 {
            let (run_lock, resume) = prepare_run_dir(run)?;
            drop(run_lock);
            children.push(child(Some(child_args(spec, arm, seed, dir, resume))));
            continue;
        }
        train_one(registry, device, run, &tag, quiet, say)?;
    }
    let progress = std::time::Duration::from_secs_f64(spec.compare.progress_s);
    train_children(&children, spec.compare.workers, progress, say)
}

/// Locks the run directory of `run` and says whether its training resumes: it holds a checkpoint
/// (made with the same config), or it is cleared (started but never checkpointed: nothing to
/// keep).
fn prepare_run_dir(run: &PlannedRun) -> Result<(DirLock, bool), ZooError> {
    let run_lock = DirLock::acquire(&run.dir)?;
    let resume = CheckpointDir::of_run(&run.dir).latest().is_ok();
    if resume {
        check_same_config(&run.dir, &run.config)?;
    } else if holds_run(&run.dir) {
        run_lock.clear()?;
    }
    Ok((run_lock, resume))
}

/// Trains one (non-PBT) run in this process, resuming its last checkpoint; a run trained already
/// is only checked against the spec.
pub fn train_one(
    registry: &Registry,
    device: &burn::tensor::Device,
    run: &PlannedRun,
    tag: &str,
    quiet: bool,
    say: &dyn Fn(String),
) -> Result<(), ZooError> {
    if run.dir.join("summary.json").exists() {
        check_same_config(&run.dir, &run.config)?;
        say(format!("{tag}: trained"));
        return Ok(());
    }
    let (run_lock, resume) = prepare_run_dir(run)?;
    if resume {
        say(format!("{tag}: resuming {}", run.dir.display()));
    } else {
        say(format!("{tag}: training into {}", run.dir.display()));
    }
    let settings: TrainSettings = run.config.typed("train")?;
    let mut bar = ProgressReporter::new(settings.steps, quiet);
    let one_process: Ranks = std::sync::Arc::new(Alone);
    let mut progress = |p: &zoo_core::run::Progress| bar.update(p);
    let s = train(
        registry,
        device,
        &run.config,
        &run.dir,
        resume,
        &mut progress,
        None,
        &one_process,
    )?;
    bar.finish();
    drop(run_lock);
    say(format!(
        "{tag}: {} env steps in {:.0} s",
        s.env_steps, s.wall_s
    ));
    Ok(())
}

/// The `zoo pbt` population that trains one seed of a PBT arm (members restarted up to 3 times).
pub fn population_spec(
    spec: &Spec,
    run: &PlannedRun,
    quiet: bool,
) -> Result<crate::pbt::PopulationSpec, ZooError> {
    let arm = &spec.arms[run.arm];
    let p = arm
        .pbt
        .as_ref()
        .ok_or_else(|| ZooError::Other(format!("arm `{}` is not a PBT arm", arm.name)))?;
    let settings: TrainSettings = run.config.typed("train")?;
    Ok(crate::pbt::PopulationSpec {
        algo: arm.algo.clone(),
        env: arm.env.clone(),
        population: p.population,
        workers: p.workers,
        workspace: run.dir.clone(),
        steps: Some(settings.steps),
        config: None,
        sets: member_sets(spec, arm),
        member_sets: Default::default(),
        seed: run.seed,
        max_restarts: 3,
        exe: None,
        quiet,
        progress: Some(std::time::Duration::from_secs_f64(spec.compare.progress_s)),
    })
}

/// Evaluates one run (a PBT arm's seed: its best member) with the spec's protocol, unless it is
/// evaluated already.
pub fn evaluate_run(
    registry: &Registry,
    device: &burn::tensor::Device,
    spec: &Spec,
    out: &Path,
    run: &PlannedRun,
    quiet: bool,
    say: &dyn Fn(String),
) -> Result<(), ZooError> {
    let c = &spec.compare;
    let (arm, seed) = (&spec.arms[run.arm], run.seed);
    if evaluated(&run.dir, c)? {
        return Ok(());
    }
    let policy_dir = policy_run(out, arm, seed)?;
    say(format!(
        "evaluating {} seed {seed} ({})",
        arm.name,
        policy_dir.display()
    ));
    // A PBT member's own config (its seed; mutated values live in its checkpoint).
    let config = &if arm.pbt.is_some() {
        read_run_config(&policy_dir)?
    } else {
        run.config.clone()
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
        &run.dir,
        &mut |ns, d, _| eval_progress(quiet, c, &label, ns, d),
    )?;
    Ok(())
}

/// Every 100 evaluation episodes (and the last), a progress line.
fn eval_progress(quiet: bool, c: &Settings, label: &str, ns: f64, done: usize) {
    if !quiet && (done == c.episodes || done.is_multiple_of(100)) {
        eprintln!("  eval {label} ns {ns:?}: {done}/{} episodes", c.episodes);
    }
}

/// The last steps, once every run is evaluated: the two reference policies' evaluations (unless
/// done) and the report. Returns the report folder.
#[allow(clippy::too_many_arguments, reason = "the steps' shared state, named")]
pub fn finish(
    registry: &Registry,
    spec: &Spec,
    spec_path: &Path,
    runs: &[PlannedRun],
    out: &Path,
    started: Instant,
    quiet: bool,
    say: &dyn Fn(String),
) -> Result<PathBuf, ZooError> {
    let c = &spec.compare;
    let base = spec.baseline();
    let base_config = &runs
        .iter()
        .find(|r| spec.arms[r.arm].name == base.name)
        .expect("the baseline arm has a run")
        .config;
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
            &mut |ns, d, _| eval_progress(quiet, c, name, ns, d),
        )?;
    }
    let report_dir = out.join("report");
    report::write(
        spec,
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

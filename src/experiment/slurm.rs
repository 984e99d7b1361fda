//! `zoo compare` on Slurm (`zoo compare --slurm`, or `[compare] launcher = "slurm"`): every
//! unfinished piece of a comparison becomes a Slurm job, and Slurm's dependencies order them.
//!
//! - Each (arm, seed) run is a task of one job array (`zoo-train`); each PBT arm's seed is a job
//!   array of its own whose tasks are the population's members (at most `pbt.workers` at a time).
//! - Each run's evaluation is a job (`zoo-eval`) with `--dependency=afterok:` its training task(s).
//! - The report (with the two reference policies' evaluations) is a last job (`zoo-report`) that
//!   depends on every evaluation submitted or still queued.
//!
//! Every job runs `OUT/slurm/job.sh` (from `scripts/compare/slurm-job.sh`) with a
//! `zoo compare --job ...` command line, with `--requeue`: a preempted, requeued or time-limited
//! training resumes its last checkpoint. `--kill-on-invalid-dep=yes` ends the jobs whose training
//! was cancelled or failed. The job ids go to `OUT/slurm/jobs.json`; submitting the same spec
//! again submits only what is neither finished (read from the files, as a local `zoo compare`
//! does) nor queued or running under a recorded id (read from `squeue`), and a job left waiting
//! on a training submitted again is cancelled and submitted again after it. The jobs' output goes
//! to `OUT/slurm/logs/`. No scheduler of zoo's own runs: Slurm does the queueing, the placement
//! and the restarts.

use super::compare::{self, PlannedRun};
use super::spec::{Spec, evaluated, population_finished};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;
use zoo_core::checkpoint::{read_json, write_atomic, write_json};
use zoo_core::{ConfigError, Registry, ZooError};

/// The batch script every job runs (written to `OUT/slurm/job.sh`).
pub const JOB_SCRIPT: &str = include_str!("../../scripts/compare/slurm-job.sh");

/// Key of the report job in `jobs.json`.
const REPORT: &str = "report";

/// One training job: a (non-PBT) run, or one member of a PBT arm's population.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Unit {
    /// The run with this index in the plan.
    Run(usize),
    /// Member `k` of the population of the run with this index.
    Member(usize, usize),
}

impl Unit {
    /// Its run's index in the plan.
    #[must_use]
    pub fn run(self) -> usize {
        match self {
            Unit::Run(r) | Unit::Member(r, _) => r,
        }
    }
}

/// The training jobs of a plan, in order: a job array task's id is its index here.
#[must_use]
pub fn units(spec: &Spec, runs: &[PlannedRun]) -> Vec<Unit> {
    let mut u = Vec::new();
    for (r, run) in runs.iter().enumerate() {
        match &spec.arms[run.arm].pbt {
            None => u.push(Unit::Run(r)),
            Some(p) => u.extend((0..p.population).map(|k| Unit::Member(r, k))),
        }
    }
    u
}

/// `SA seed 1` / `SA-PBT seed 1`.
fn run_name(spec: &Spec, run: &PlannedRun) -> String {
    format!("{} seed {}", spec.arms[run.arm].name, run.seed)
}

/// The key of a training job in `jobs.json`: `train SA seed 1`, `train SA-PBT seed 1 member 0`.
fn train_key(spec: &Spec, runs: &[PlannedRun], u: Unit) -> String {
    let name = run_name(spec, &runs[u.run()]);
    match u {
        Unit::Run(_) => format!("train {name}"),
        Unit::Member(_, k) => format!("train {name} member {k}"),
    }
}

/// The key of an evaluation job in `jobs.json`: `eval SA seed 1`.
fn eval_key(spec: &Spec, run: &PlannedRun) -> String {
    format!("eval {}", run_name(spec, run))
}

/// Whether a training job's work is done: its `summary.json` is written.
fn trained(u: Unit, runs: &[PlannedRun]) -> bool {
    let dir = &runs[u.run()].dir;
    match u {
        Unit::Run(_) => dir.join("summary.json").exists(),
        Unit::Member(_, k) => zoo_core::pbt::member_run_dir(dir, k)
            .join("summary.json")
            .exists(),
    }
}

/// `OUT/slurm/jobs.json`: the job id of every piece submitted (`123_4` for an array task).
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct Jobs {
    /// Piece (`train SA seed 1`, `eval SA seed 1`, `report`) -> job id.
    pub jobs: BTreeMap<String, String>,
}

fn jobs_path(out: &Path) -> PathBuf {
    out.join("slurm").join("jobs.json")
}

/// The job ids recorded in `out` (none if nothing was submitted from there).
pub fn recorded(out: &Path) -> Result<Jobs, ZooError> {
    let path = jobs_path(out);
    if path.exists() {
        read_json(&path)
    } else {
        Ok(Jobs::default())
    }
}

/// `name` on PATH, or an error saying the Slurm launcher needs it.
fn tool(name: &str) -> Result<PathBuf, ZooError> {
    let path = std::env::var_os("PATH").unwrap_or_default();
    std::env::split_paths(&path)
        .map(|d| d.join(name))
        .find(|p| p.is_file())
        .ok_or_else(|| {
            ZooError::Other(format!(
                "`{name}` is not on PATH: the Slurm launcher of zoo compare needs Slurm's \
                 client commands (sbatch, squeue, scancel)"
            ))
        })
}

/// An error unless Slurm's client commands that [`submit`] runs are on PATH.
pub fn check_tools() -> Result<(), ZooError> {
    for t in ["sbatch", "squeue", "scancel"] {
        tool(t)?;
    }
    Ok(())
}

/// Runs a Slurm client command and returns its stdout; a failure names the command and its
/// stderr.
fn slurm(name: &str, args: &[String]) -> Result<String, ZooError> {
    let out = Command::new(tool(name)?)
        .args(args)
        .output()
        .map_err(|e| ZooError::io(name, e))?;
    if !out.status.success() {
        return Err(ZooError::Other(format!(
            "{name} {}: {}",
            args.join(" "),
            String::from_utf8_lossy(&out.stderr).trim()
        )));
    }
    Ok(String::from_utf8_lossy(&out.stdout).into_owned())
}

/// The states of the jobs `ids` (`123_4` or `125`) as `squeue` shows them; a job Slurm no longer
/// lists is absent.
pub fn squeue_states(ids: &[&str]) -> Result<BTreeMap<String, String>, ZooError> {
    let mut base: Vec<&str> = ids
        .iter()
        .map(|id| id.split('_').next().unwrap_or(id))
        .collect();
    base.sort_unstable();
    base.dedup();
    let mut states = BTreeMap::new();
    if base.is_empty() {
        return Ok(states);
    }
    let query = |ids: &str| {
        let args: Vec<String> = ["-h", "-r", "-t", "all", "-o", "%i %T", "-j", ids]
            .iter()
            .map(|s| (*s).to_string())
            .collect();
        slurm("squeue", &args)
    };
    // All at once; squeue refuses a whole list when one id in it is no longer known: then one id
    // at a time.
    let texts: Vec<String> = match query(&base.join(",")) {
        Ok(t) => vec![t],
        Err(_) => base.iter().filter_map(|b| query(b).ok()).collect(),
    };
    for text in texts {
        for line in text.lines() {
            let mut w = line.split_whitespace();
            if let (Some(id), Some(state)) = (w.next(), w.next()) {
                states.insert(id.to_string(), state.to_string());
            }
        }
    }
    Ok(states)
}

/// The final states `sacct` knows of the jobs `ids` (empty where there is no accounting).
fn sacct_states(ids: &[&str]) -> BTreeMap<String, String> {
    let mut states = BTreeMap::new();
    if ids.is_empty() || tool("sacct").is_err() {
        return states;
    }
    let args = vec![
        "-n".into(),
        "-X".into(),
        "-P".into(),
        "-o".into(),
        "JobID,State".into(),
        "-j".into(),
        ids.join(","),
    ];
    if let Ok(text) = slurm("sacct", &args) {
        for line in text.lines() {
            if let Some((id, state)) = line.split_once('|') {
                states.insert(id.to_string(), state.to_string());
            }
        }
    }
    states
}

/// Whether a job in this state will still run (or is running): not ended for good.
#[must_use]
pub fn is_active(state: &str) -> bool {
    matches!(
        state,
        "PENDING"
            | "RUNNING"
            | "REQUEUED"
            | "REQUEUE_FED"
            | "REQUEUE_HOLD"
            | "CONFIGURING"
            | "COMPLETING"
            | "SUSPENDED"
            | "RESIZING"
            | "SIGNALING"
            | "STAGE_OUT"
            | "SPECIAL_EXIT"
            | "RESV_DEL_HOLD"
    )
}

/// `sbatch --parsable ARGS`, returning the job id.
fn sbatch(args: &[String]) -> Result<String, ZooError> {
    let mut a = vec!["--parsable".to_string()];
    a.extend(args.iter().cloned());
    let out = slurm("sbatch", &a)?;
    // `--parsable` prints `ID` or `ID;CLUSTER`.
    let id = out.trim().split(';').next().unwrap_or_default().to_string();
    if id.is_empty() || !id.chars().all(|c| c.is_ascii_digit()) {
        return Err(ZooError::Other(format!(
            "sbatch printed `{}`, not a job id",
            out.trim()
        )));
    }
    Ok(id)
}

/// What one submission knows and builds: the folders, the common sbatch options, the recorded
/// jobs and their states, and what it submitted or kept.
struct Submission<'a> {
    spec: &'a Spec,
    runs: &'a [PlannedRun],
    out: PathBuf,
    /// `job.sh ZOO compare --spec OUT/spec.toml --out OUT --job`.
    command: Vec<String>,
    /// The user's sbatch options (they come last, so they override zoo's).
    user_args: Vec<String>,
    jobs: Jobs,
    states: BTreeMap<String, String>,
    /// The pieces submitted by this invocation.
    submitted: Vec<String>,
    /// One line per piece submitted or kept.
    lines: Vec<String>,
}

impl Submission<'_> {
    /// The recorded job of `key` if it is queued or running.
    fn active(&self, key: &str) -> Option<String> {
        let id = self.jobs.jobs.get(key)?;
        self.states
            .get(id)
            .is_some_and(|s| is_active(s))
            .then(|| id.clone())
    }

    /// Keeps the recorded job of `key` if it is queued or running and nothing it waits for was
    /// submitted again now; a job waiting on a resubmitted piece is cancelled (its dependency is
    /// on a job that ended). Returns the kept job id.
    fn keep(&mut self, key: &str, upstream_resubmitted: bool) -> Result<Option<String>, ZooError> {
        let Some(id) = self.active(key) else {
            return Ok(None);
        };
        if upstream_resubmitted {
            slurm("scancel", std::slice::from_ref(&id))?;
            self.lines.push(format!(
                "{key}: job {id} cancelled: it waited on a job submitted again"
            ));
            return Ok(None);
        }
        self.lines
            .push(format!("{key}: job {id} kept ({})", self.states[&id]));
        Ok(Some(id))
    }

    /// Submits one job (`kind`: train, eval, report) running `job_arg`, after `deps`.
    fn submit(
        &mut self,
        kind: &str,
        opts: &[String],
        deps: &[String],
        job_arg: &str,
    ) -> Result<String, ZooError> {
        let logs = self.out.join("slurm").join("logs");
        let mut args = vec![
            format!("--job-name=zoo-{kind}"),
            "--requeue".into(),
            "--open-mode=append".into(),
            "--signal=B:USR1@300".into(),
            format!("--chdir={}", self.out.display()),
        ];
        if !opts.iter().any(|o| o.starts_with("--output")) {
            args.push(format!("--output={}/{kind}-%j.out", logs.display()));
        }
        args.extend(opts.iter().cloned());
        if !deps.is_empty() {
            args.push(format!("--dependency=afterok:{}", deps.join(":")));
            args.push("--kill-on-invalid-dep=yes".into());
        }
        args.extend(self.user_args.iter().cloned());
        args.extend(self.command.iter().cloned());
        args.push(job_arg.into());
        sbatch(&args)
    }

    /// The training jobs: one array of the unfinished runs, one per unfinished population.
    /// Returns each unit's job (kept or submitted; `None`: trained).
    fn train(&mut self) -> Result<Vec<Option<String>>, ZooError> {
        let units = units(self.spec, self.runs);
        let mut ids: Vec<Option<String>> = vec![None; units.len()];
        // Arrays to submit: (PBT population's run index or None, its unit indices).
        let mut arrays: BTreeMap<Option<usize>, Vec<usize>> = BTreeMap::new();
        for (i, &u) in units.iter().enumerate() {
            if trained(u, self.runs) {
                continue;
            }
            let key = train_key(self.spec, self.runs, u);
            if let Some(id) = self.keep(&key, false)? {
                ids[i] = Some(id);
                continue;
            }
            let group = matches!(u, Unit::Member(..)).then_some(u.run());
            arrays.entry(group).or_default().push(i);
        }
        for (group, tasks) in arrays {
            let list: Vec<String> = tasks.iter().map(usize::to_string).collect();
            let mut array = format!("--array={}", list.join(","));
            let threads = tasks
                .iter()
                .map(|&i| {
                    let c = &self.runs[units[i].run()].config;
                    c.typed::<zoo_core::run::TrainSettings>("train")
                        .map(|s| s.threads)
                })
                .collect::<Result<Vec<_>, _>>()?;
            if let Some(r) = group
                && let Some(p) = &self.spec.arms[self.runs[r].arm].pbt
            {
                array.push_str(&format!("%{}", p.workers));
            }
            let logs = self.out.join("slurm").join("logs");
            let mut opts = vec![
                array,
                format!("--output={}/train-%A_%a.out", logs.display()),
            ];
            if let Some(&t) = threads.iter().max()
                && t > 0
            {
                opts.push(format!("--cpus-per-task={t}"));
            }
            let job = self.submit("train", &opts, &[], "train")?;
            for &i in &tasks {
                let id = format!("{job}_{i}");
                let key = train_key(self.spec, self.runs, units[i]);
                self.lines.push(format!("{key}: submitted as job {id}"));
                self.jobs.jobs.insert(key.clone(), id.clone());
                self.submitted.push(key);
                ids[i] = Some(id);
            }
        }
        Ok(ids)
    }

    /// The evaluation jobs of the runs not evaluated, each after its training. Returns the job
    /// ids the report waits for.
    fn evals(&mut self, train_ids: &[Option<String>]) -> Result<Vec<String>, ZooError> {
        let units = units(self.spec, self.runs);
        let mut waits = Vec::new();
        for (r, run) in self.runs.iter().enumerate() {
            if evaluated(&run.dir, &self.spec.compare)? {
                continue;
            }
            let mine: Vec<usize> = (0..units.len()).filter(|&i| units[i].run() == r).collect();
            let deps: Vec<String> = mine.iter().filter_map(|&i| train_ids[i].clone()).collect();
            let resubmitted = mine.iter().any(|&i| {
                let key = train_key(self.spec, self.runs, units[i]);
                self.submitted.contains(&key)
            });
            let key = eval_key(self.spec, run);
            if let Some(id) = self.keep(&key, resubmitted)? {
                waits.push(id);
                continue;
            }
            let threads = run
                .config
                .typed::<zoo_core::run::TrainSettings>("train")?
                .threads;
            let mut opts = Vec::new();
            if threads > 0 {
                opts.push(format!("--cpus-per-task={threads}"));
            }
            let id = self.submit("eval", &opts, &deps, &format!("eval:{r}"))?;
            let after = if deps.is_empty() {
                String::new()
            } else {
                format!(" after {}", deps.join(", "))
            };
            self.lines
                .push(format!("{key}: submitted as job {id}{after}"));
            self.jobs.jobs.insert(key.clone(), id.clone());
            self.submitted.push(key);
            waits.push(id);
        }
        Ok(waits)
    }

    /// The report job, after every evaluation still to come; none if the report is written and
    /// nothing is left to evaluate.
    fn report(&mut self, waits: &[String]) -> Result<(), ZooError> {
        let written = self.out.join("report").join("report.md").exists();
        if waits.is_empty() && written {
            self.lines
                .push("report: written; nothing left to submit".into());
            return Ok(());
        }
        let resubmitted = self.submitted.iter().any(|k| k.starts_with("eval "));
        if self.keep(REPORT, resubmitted)?.is_some() {
            return Ok(());
        }
        let id = self.submit(REPORT, &[], waits, REPORT)?;
        self.lines.push(format!(
            "report: submitted as job {id}{}",
            if waits.is_empty() {
                String::new()
            } else {
                format!(" after {}", waits.join(", "))
            }
        ));
        self.jobs.jobs.insert(REPORT.into(), id);
        Ok(())
    }
}

/// Submits the unfinished pieces of the comparison in `out` (see the module documentation) with
/// the user's `sbatch_args`, records their job ids, and returns a line per piece submitted or
/// kept. The caller holds `out`'s lock and has written `out/spec.toml`.
pub fn submit(
    spec: &Spec,
    runs: &[PlannedRun],
    out: &Path,
    sbatch_args: &[String],
) -> Result<String, ZooError> {
    check_tools()?;
    let out = std::path::absolute(out).map_err(|e| ZooError::io(out, e))?;
    let slurm_dir = out.join("slurm");
    std::fs::create_dir_all(slurm_dir.join("logs")).map_err(|e| ZooError::io(&slurm_dir, e))?;
    let script = slurm_dir.join("job.sh");
    write_atomic(&script, JOB_SCRIPT.as_bytes())?;
    let exe = match &spec.compare.slurm.zoo {
        Some(z) => z.clone(),
        None => std::env::current_exe().map_err(|e| ZooError::io("current executable", e))?,
    };
    let jobs = recorded(&out)?;
    let ids: Vec<&str> = jobs.jobs.values().map(String::as_str).collect();
    let states = squeue_states(&ids)?;
    let mut s = Submission {
        spec,
        runs,
        command: vec![
            script.display().to_string(),
            exe.display().to_string(),
            "compare".into(),
            "--spec".into(),
            out.join("spec.toml").display().to_string(),
            "--out".into(),
            out.display().to_string(),
            "--job".into(),
        ],
        out,
        user_args: sbatch_args.to_vec(),
        jobs,
        states,
        submitted: Vec::new(),
        lines: Vec::new(),
    };
    let train_ids = s.train()?;
    // Record the training jobs before the rest: a failure below must not forget them.
    write_json(&jobs_path(&s.out), &s.jobs)?;
    let waits = s.evals(&train_ids)?;
    s.report(&waits)?;
    write_json(&jobs_path(&s.out), &s.jobs)?;
    Ok(s.lines.join("\n"))
}

/// The job lines of `zoo compare --status`: each recorded job with its state from `squeue`
/// (`sacct` for those it no longer lists, where accounting is on); empty if nothing was submitted.
pub fn status_lines(out: &Path) -> Result<Vec<String>, ZooError> {
    let jobs = recorded(out)?;
    if jobs.jobs.is_empty() {
        return Ok(Vec::new());
    }
    let ids: Vec<&str> = jobs.jobs.values().map(String::as_str).collect();
    let (mut states, mut lines) = (BTreeMap::new(), vec!["Slurm jobs:".to_string()]);
    if tool("squeue").is_ok() {
        states = squeue_states(&ids)?;
        let gone: Vec<&str> = ids
            .iter()
            .copied()
            .filter(|i| !states.contains_key(*i))
            .collect();
        states.extend(sacct_states(&gone));
    } else {
        lines.push("  (squeue is not on PATH: the jobs' states are unknown)".into());
    }
    for (key, id) in &jobs.jobs {
        let state = states
            .get(id)
            .map_or("no longer listed by squeue or sacct", String::as_str);
        lines.push(format!("  {key}: job {id} {state}"));
    }
    Ok(lines)
}

/// One piece of a Slurm submission, as `zoo compare --job` names it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Job {
    /// Training unit `K` of [`units`] (`train:K`, or `train` in an array task: its task id).
    Train(usize),
    /// The evaluation of run `R` of the plan (`eval:R`).
    Eval(usize),
    /// The references' evaluations and the report (`report`).
    Report,
}

impl Job {
    /// Parses `--job`; `train` alone takes its index from `SLURM_ARRAY_TASK_ID`.
    pub fn parse(s: &str) -> Result<Self, ZooError> {
        let bad = |reason: String| {
            ZooError::Config(ConfigError::Invalid {
                key: "--job".into(),
                reason,
            })
        };
        let index = |v: &str| {
            v.parse::<usize>()
                .map_err(|_| bad(format!("`{s}`: `{v}` is not an index")))
        };
        match s.split_once(':') {
            None if s == "report" => Ok(Job::Report),
            None if s == "train" => {
                let task = std::env::var("SLURM_ARRAY_TASK_ID").map_err(|_| {
                    bad("`train` without an index runs in a Slurm array task only \
                         (SLURM_ARRAY_TASK_ID is not set); give `train:K`"
                        .into())
                })?;
                index(&task).map(Job::Train)
            }
            Some(("train", k)) => index(k).map(Job::Train),
            Some(("eval", r)) => index(r).map(Job::Eval),
            _ => Err(bad(format!("`{s}`: expected train[:K], eval:R or report"))),
        }
    }
}

/// Runs one piece of a Slurm submission in this process (`zoo compare --job`, what the jobs
/// run): a training unit (a PBT member replaces this process by its `zoo train`), an evaluation
/// (its training must be finished), or the references and the report (every run must be
/// evaluated). Returns the report folder for [`Job::Report`].
pub fn run_job(
    registry: &Registry,
    device: &burn::tensor::Device,
    spec_path: &Path,
    out: &Path,
    job: Job,
    quiet: bool,
) -> Result<Option<PathBuf>, ZooError> {
    let started = std::time::Instant::now();
    let spec = Spec::load(spec_path)?;
    let runs = compare::plan(registry, device, &spec, out)?;
    let say = |s: String| {
        if !quiet {
            eprintln!("{s}");
        }
    };
    let units = units(&spec, &runs);
    let out_of_range = |what: &str, i: usize, n: usize| {
        ZooError::Config(ConfigError::Invalid {
            key: "--job".into(),
            reason: format!("{what} {i} does not exist: the spec has {n}"),
        })
    };
    match job {
        Job::Train(i) => match *units
            .get(i)
            .ok_or_else(|| out_of_range("training unit", i, units.len()))?
        {
            Unit::Run(r) => {
                let tag = run_name(&spec, &runs[r]);
                compare::train_one(registry, device, &runs[r], &tag, quiet, &say)?;
                Ok(None)
            }
            Unit::Member(r, k) => Err(exec_member(&spec, &runs[r], k, quiet)),
        },
        Job::Eval(r) => {
            let run = runs
                .get(r)
                .ok_or_else(|| out_of_range("run", r, runs.len()))?;
            check_trained(&spec, run)?;
            compare::evaluate_run(registry, device, &spec, out, run, quiet, &say)?;
            Ok(None)
        }
        Job::Report => {
            for run in &runs {
                check_trained(&spec, run)?;
                if !evaluated(&run.dir, &spec.compare)? {
                    return Err(ZooError::Other(format!(
                        "{} is not evaluated: its evaluation job did not finish",
                        run_name(&spec, run)
                    )));
                }
            }
            compare::finish(registry, &spec, spec_path, &runs, out, started, quiet, &say).map(Some)
        }
    }
}

/// An error unless `run` finished its training (every member, for a PBT arm).
fn check_trained(spec: &Spec, run: &PlannedRun) -> Result<(), ZooError> {
    let done = match &spec.arms[run.arm].pbt {
        Some(p) => population_finished(&run.dir, p),
        None => run.dir.join("summary.json").exists(),
    };
    if done {
        return Ok(());
    }
    Err(ZooError::Other(format!(
        "{} is not trained (no summary.json in {}): its training job did not finish",
        run_name(spec, run),
        run.dir.display()
    )))
}

/// Replaces this process by member `k`'s `zoo train` (the same command line a local `zoo compare`
/// gives it: a fresh start or a resume of its checkpoint), so Slurm's signals reach it directly.
/// Returns only if that fails.
fn exec_member(spec: &Spec, run: &PlannedRun, k: usize, quiet: bool) -> ZooError {
    let pop = match compare::population_spec(spec, run, quiet) {
        Ok(p) => p,
        Err(e) => return e,
    };
    let exe = match std::env::current_exe() {
        Ok(e) => e,
        Err(e) => return ZooError::io("current executable", e),
    };
    let mut cmd = Command::new(&exe);
    cmd.args(crate::pbt::member_args(&pop, k));
    #[cfg(unix)]
    let err = std::os::unix::process::CommandExt::exec(&mut cmd);
    #[cfg(not(unix))]
    let err = match cmd.status() {
        Ok(s) => std::process::exit(s.code().unwrap_or(1)),
        Err(e) => e,
    };
    ZooError::io(&exe, err)
}

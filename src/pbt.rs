//! `zoo pbt`: launches and supervises a population of member processes on one machine, and
//! reports on a population's workspace.
//!
//! A member is an ordinary `zoo train ... --pbt-workspace DIR --pbt-member K` process; the rule
//! itself lives in [`zoo_core::pbt`] and needs no coordinator, so the same members run unchanged
//! as a Slurm job array or a Kubernetes Indexed Job (README, `scripts/pbt/`). This supervisor
//! only starts at most `workers` members at a time and restarts a member that exits abnormally;
//! the restarted member resumes from its run's last checkpoint.

use std::collections::{BTreeMap, VecDeque};
use std::ffi::OsString;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};
use zoo_core::checkpoint::{CheckpointDir, read_json, write_atomic};
use zoo_core::pbt::{Record, all_records, member_dir, member_run_dir, members_in, read_history};
use zoo_core::rng::derive_seed;
use zoo_core::run::{Summary, TrainSettings};
use zoo_core::{ConfigError, ZooError};

/// What to launch: the population's algorithm, env, size, budget and overrides.
#[derive(Clone, Debug)]
pub struct PopulationSpec {
    /// Algorithm.
    pub algo: String,
    /// Env.
    pub env: String,
    /// Number of members.
    pub population: usize,
    /// Members running at the same time.
    pub workers: usize,
    /// The shared workspace folder.
    pub workspace: PathBuf,
    /// Env-step budget per member (`--steps`), if not the config's.
    pub steps: Option<u64>,
    /// A TOML file layered over the defaults (`--config`).
    pub config: Option<PathBuf>,
    /// `--set` overrides for every member (`pbt.*` keys included).
    pub sets: Vec<String>,
    /// Extra `--set` overrides per member.
    pub member_sets: BTreeMap<usize, Vec<String>>,
    /// Population seed; member `K` trains with [`member_seed`]`(seed, K)`.
    pub seed: u64,
    /// Restarts allowed per member after abnormal exits.
    pub max_restarts: u32,
    /// The `zoo` binary to run (default: the current executable).
    pub exe: Option<PathBuf>,
    /// Print nothing but errors.
    pub quiet: bool,
    /// How often the supervisor logs each running member's env steps, rate and ETA (`None`:
    /// never).
    pub progress: Option<Duration>,
}

/// How one member ended.
#[derive(Clone, Debug, PartialEq)]
pub struct MemberOutcome {
    /// Member number.
    pub member: usize,
    /// Whether it finished its budget.
    pub finished: bool,
    /// Restarts it needed.
    pub restarts: u32,
    /// Its run directory.
    pub run_dir: PathBuf,
}

/// The seed of member `k` of a population seeded with `population_seed`.
#[must_use]
pub fn member_seed(population_seed: u64, k: usize) -> u64 {
    // Kept below 2^53 so it survives any JSON or TOML round trip exactly.
    derive_seed(population_seed, "pbt-member", k as u64) >> 11
}

/// The `zoo` arguments that run member `k` (a fresh start or, when its run directory holds a
/// checkpoint, a resume: `zoo train` decides).
#[must_use]
pub fn member_args(spec: &PopulationSpec, k: usize) -> Vec<OsString> {
    let mut a: Vec<OsString> = vec![
        "train".into(),
        "--algo".into(),
        spec.algo.clone().into(),
        "--env".into(),
        spec.env.clone().into(),
        "--seed".into(),
        member_seed(spec.seed, k).to_string().into(),
    ];
    if let Some(s) = spec.steps {
        a.extend(["--steps".into(), s.to_string().into()]);
    }
    if let Some(c) = &spec.config {
        a.extend(["--config".into(), c.clone().into_os_string()]);
    }
    let mut sets = spec.sets.clone();
    if !sets
        .iter()
        .any(|s| s.trim_start().starts_with("train.threads"))
    {
        let cores = std::thread::available_parallelism().map_or(1, usize::from);
        sets.push(format!(
            "train.threads={}",
            (cores / spec.workers.clamp(1, spec.population.max(1))).max(1)
        ));
    }
    if !sets
        .iter()
        .any(|s| s.trim_start().starts_with("pbt.population"))
    {
        sets.push(format!("pbt.population={}", spec.population));
    }
    sets.extend(spec.member_sets.get(&k).cloned().unwrap_or_default());
    for s in sets {
        a.extend(["--set".into(), s.into()]);
    }
    a.extend([
        "--pbt-workspace".into(),
        spec.workspace.clone().into_os_string(),
        "--pbt-member".into(),
        k.to_string().into(),
    ]);
    a
}

/// Parses `K:key=value` (`--member-set`).
pub fn parse_member_set(arg: &str) -> Result<(usize, String), ZooError> {
    let bad = || {
        ZooError::Config(ConfigError::Invalid {
            key: "--member-set".into(),
            reason: format!("`{arg}` is not K:KEY=VALUE (e.g. 3:ppo.lr=0)"),
        })
    };
    let (k, set) = arg.split_once(':').ok_or_else(bad)?;
    let k: usize = k.trim().parse().map_err(|_| bad())?;
    if !set.contains('=') {
        return Err(bad());
    }
    Ok((k, set.to_string()))
}

/// A member process the supervisor is waiting on.
struct Member {
    /// Member number.
    k: usize,
    /// Its `zoo train` process.
    child: Child,
    /// When it started.
    started: Instant,
    /// Its env steps and rate, read from its run's `metrics.csv`.
    progress: crate::run::RunProgress,
    /// Its env-step budget, once known (`--steps`, or its run's `config.toml`).
    budget: Option<u64>,
}

impl Member {
    /// The member's progress line since the last one, or `None` before its first metrics row.
    fn line(&mut self, spec: &PopulationSpec) -> Option<String> {
        if self.budget.is_none() {
            self.budget = spec.steps.or_else(|| {
                let run = member_run_dir(&spec.workspace, self.k);
                let config = crate::run::read_run_config(&run).ok()?;
                config.typed::<TrainSettings>("train").ok().map(|t| t.steps)
            });
        }
        let budget = self.budget?;
        self.progress.line(&format!("member {}", self.k), budget)
    }
}

struct Supervisor<'a> {
    spec: &'a PopulationSpec,
    log: std::fs::File,
}

impl Supervisor<'_> {
    fn log(&mut self, msg: &str) {
        let line = format!(
            "[{:.0}] {msg}\n",
            std::time::SystemTime::now()
                .duration_since(std::time::UNIX_EPOCH)
                .map_or(0.0, |d| d.as_secs_f64())
        );
        let _ = self.log.write_all(line.as_bytes());
        let _ = self.log.flush();
        if !self.spec.quiet {
            eprintln!("pbt: {msg}");
        }
    }

    fn spawn(&mut self, exe: &Path, k: usize) -> Result<Child, ZooError> {
        let dir = member_dir(&self.spec.workspace, k);
        std::fs::create_dir_all(&dir).map_err(|e| ZooError::io(&dir, e))?;
        let log_path = dir.join("member.log");
        let out = std::fs::OpenOptions::new()
            .create(true)
            .append(true)
            .open(&log_path)
            .map_err(|e| ZooError::io(&log_path, e))?;
        let err = out.try_clone().map_err(|e| ZooError::io(&log_path, e))?;
        let resumes = CheckpointDir::of_run(&member_run_dir(&self.spec.workspace, k))
            .latest()
            .is_ok();
        let child = Command::new(exe)
            .args(member_args(self.spec, k))
            .stdin(Stdio::null())
            .stdout(out)
            .stderr(err)
            .spawn()
            .map_err(|e| ZooError::io(exe, e))?;
        self.log(&format!(
            "member {k}: started (pid {}, {}), log {}",
            child.id(),
            if resumes {
                "resuming its last checkpoint"
            } else {
                "fresh"
            },
            log_path.display()
        ));
        Ok(child)
    }
}

/// Runs the population: every member to its budget, at most `workers` at a time, restarting a
/// member that exits abnormally (crash, signal) up to `max_restarts` times from its last
/// checkpoint. A member that exits with code 2 (bad input) is not restarted. Writes
/// `DIR/pbt.log`, with every running member's env steps, rate and ETA each `progress`; members'
/// output goes to `DIR/K/member.log`. Returns every member's outcome, or an error naming the
/// members that failed for good.
pub fn run_population(spec: &PopulationSpec) -> Result<Vec<MemberOutcome>, ZooError> {
    if spec.population == 0 {
        return Err(ZooError::Config(ConfigError::Invalid {
            key: "--population".into(),
            reason: "must be at least 1".into(),
        }));
    }
    if let Some(k) = spec.member_sets.keys().find(|k| **k >= spec.population) {
        return Err(ZooError::Config(ConfigError::Invalid {
            key: "--member-set".into(),
            reason: format!(
                "member {k} does not exist in a population of {}",
                spec.population
            ),
        }));
    }
    let exe = match &spec.exe {
        Some(e) => e.clone(),
        None => std::env::current_exe().map_err(|e| ZooError::io("current executable", e))?,
    };
    // One supervisor per workspace (members lock their own run directories).
    let _lock = zoo_core::lock::DirLock::acquire(&spec.workspace)?;
    let log_path = spec.workspace.join("pbt.log");
    let log = std::fs::OpenOptions::new()
        .create(true)
        .append(true)
        .open(&log_path)
        .map_err(|e| ZooError::io(&log_path, e))?;
    let mut sup = Supervisor { spec, log };
    sup.log(&format!(
        "population of {} `{}` on `{}`, {} at a time, workspace {}",
        spec.population,
        spec.algo,
        spec.env,
        spec.workers.max(1),
        spec.workspace.display()
    ));
    let mut queue: VecDeque<usize> = (0..spec.population).collect();
    let mut running: Vec<Member> = Vec::new();
    let mut last_progress = Instant::now();
    let mut restarts = vec![0u32; spec.population];
    let mut finished = vec![false; spec.population];
    let mut failed: Vec<usize> = Vec::new();
    let mut stopped: Vec<usize> = Vec::new();
    let mut relay = crate::signals::StopRelay::default();
    loop {
        // SIGTERM / SIGINT to the supervisor: no new member starts, the running ones are asked to
        // stop (each after a checkpoint, resumable by its own command line) and are not restarted.
        let members = running.iter().map(|m| (m.k, m.child.id()));
        if relay.check(members, |k, pid| {
            sup.log(&format!("member {k}: stop request passed on (pid {pid})"));
        }) {
            stopped.extend(queue.drain(..));
        }
        while running.len() < spec.workers.max(1) {
            let Some(k) = queue.pop_front() else { break };
            let child = sup.spawn(&exe, k)?;
            running.push(Member {
                k,
                child,
                started: Instant::now(),
                progress: crate::run::RunProgress::new(&member_run_dir(&spec.workspace, k)),
                budget: None,
            });
        }
        if running.is_empty() {
            break;
        }
        std::thread::sleep(Duration::from_millis(200));
        if let Some(every) = spec.progress
            && last_progress.elapsed() >= every
        {
            last_progress = Instant::now();
            for m in &mut running {
                if let Some(line) = m.line(spec) {
                    sup.log(&line);
                }
            }
        }
        let mut i = 0;
        while i < running.len() {
            let status = running[i]
                .child
                .try_wait()
                .map_err(|e| ZooError::io(&exe, e))?;
            let Some(status) = status else {
                i += 1;
                continue;
            };
            let Member { k, started, .. } = running.swap_remove(i);
            let took = started.elapsed().as_secs_f64();
            if status.success() {
                finished[k] = true;
                sup.log(&format!("member {k}: finished ({took:.1} s)"));
            } else if zoo_core::run::stop_requested() {
                sup.log(&format!(
                    "member {k}: stopped by a signal ({status}) after {took:.1} s; not restarted"
                ));
                stopped.push(k);
            } else if status.code() == Some(2) {
                sup.log(&format!(
                    "member {k}: bad input (exit code 2), not restarted; see {}",
                    member_dir(&spec.workspace, k).join("member.log").display()
                ));
                failed.push(k);
            } else if restarts[k] < spec.max_restarts {
                restarts[k] += 1;
                sup.log(&format!(
                    "member {k}: exited abnormally ({status}) after {took:.1} s; restart {} of {} from its last checkpoint",
                    restarts[k], spec.max_restarts
                ));
                queue.push_front(k);
            } else {
                sup.log(&format!(
                    "member {k}: exited abnormally ({status}); no restarts left ({} used)",
                    restarts[k]
                ));
                failed.push(k);
            }
        }
    }
    if !stopped.is_empty() {
        stopped.sort_unstable();
        sup.log(&format!(
            "stopped by a signal: members {stopped:?}; the same zoo pbt command resumes them"
        ));
        return Err(ZooError::Other(format!(
            "pbt: stopped by a signal (members {stopped:?}); run the same command to resume (see {})",
            log_path.display()
        )));
    }
    if !failed.is_empty() {
        failed.sort_unstable();
        sup.log(&format!("failed for good: members {failed:?}"));
        return Err(ZooError::Other(format!(
            "pbt: members {failed:?} failed for good (see {})",
            log_path.display()
        )));
    }
    sup.log("all members finished");
    Ok((0..spec.population)
        .map(|k| MemberOutcome {
            member: k,
            finished: finished[k],
            restarts: restarts[k],
            run_dir: member_run_dir(&spec.workspace, k),
        })
        .collect())
}

/// One member's line of the population table.
#[derive(Clone, Debug)]
pub struct MemberRow {
    /// Member number.
    pub member: usize,
    /// Its newest record, if any.
    pub latest: Option<Record>,
    /// All its records, oldest first (the objective over time).
    pub records: Vec<Record>,
    /// Replacements by another member's weights.
    pub replacements: usize,
    /// Hyperparameter mutations.
    pub mutations: usize,
    /// Its final evaluation, if it finished.
    pub summary: Option<Summary>,
    /// Its run directory.
    pub run_dir: PathBuf,
}

/// Reads the population table of `workspace`; unreadable records or histories add warnings
/// (printed to stderr), never errors.
pub fn population(workspace: &Path) -> Result<Vec<MemberRow>, ZooError> {
    if !workspace.is_dir() {
        return Err(ZooError::Checkpoint {
            path: workspace.into(),
            reason: "not a PBT workspace (no such folder)".into(),
        });
    }
    let mut warnings = Vec::new();
    let rows: Vec<MemberRow> = members_in(workspace)
        .into_iter()
        .map(|k| {
            let records = all_records(workspace, k, &mut warnings);
            let history = read_history(workspace, k).unwrap_or_else(|e| {
                warnings.push(e.to_string());
                Vec::new()
            });
            let run_dir = member_run_dir(workspace, k);
            MemberRow {
                member: k,
                latest: records.last().cloned(),
                replacements: history.iter().filter(|e| e.kind == "replaced").count(),
                mutations: history.iter().map(|e| e.mutations.len()).sum(),
                records,
                summary: read_json(&run_dir.join("summary.json")).ok(),
                run_dir,
            }
        })
        .collect();
    for w in warnings {
        eprintln!("warning: {w}");
    }
    Ok(rows)
}

/// The member with the best objective in its newest record (ties: the lowest number), and its
/// run directory; members without records count only if none has one, by their final
/// evaluation's mean return.
pub fn best_member(workspace: &Path) -> Result<(usize, PathBuf), ZooError> {
    let rows = population(workspace)?;
    let by_record = rows
        .iter()
        .filter_map(|r| r.latest.as_ref().map(|l| (r, l.objective)))
        .filter(|(_, o)| !o.is_nan())
        .max_by(|a, b| a.1.total_cmp(&b.1).then(b.0.member.cmp(&a.0.member)));
    let best = by_record.map(|(r, _)| r).or_else(|| {
        rows.iter()
            .filter_map(|r| r.summary.as_ref().map(|s| (r, s.eval_return_mean)))
            .max_by(|a, b| a.1.total_cmp(&b.1).then(b.0.member.cmp(&a.0.member)))
            .map(|(r, _)| r)
    });
    best.map(|r| (r.member, r.run_dir.clone()))
        .ok_or_else(|| ZooError::Checkpoint {
            path: workspace.into(),
            reason: "no member has a record or a finished run".into(),
        })
}

/// The population table as text, with `DIR/report.csv` (one row per member),
/// `DIR/objectives.csv` (member, iteration, env steps, objective: the objective over time) and
/// its plot `DIR/objectives.png` / `.svg` written beside it. Returns the table and the files written.
pub fn report(workspace: &Path) -> Result<(String, Vec<PathBuf>), ZooError> {
    let rows = population(workspace)?;
    let keys: Vec<String> = rows
        .iter()
        .filter_map(|r| r.latest.as_ref())
        .flat_map(|l| l.hyperparams.keys().cloned())
        .collect::<std::collections::BTreeSet<_>>()
        .into_iter()
        .collect();
    let mut table = format!(
        "{:<7} {:>12} {:>10} {:>5} {:>8} {:>9} {:>12}  hyperparameters\n",
        "member", "objective", "env_steps", "iter", "replaced", "mutations", "eval_return"
    );
    let mut csv = format!(
        "member,iteration,env_steps,objective,replacements,mutations,eval_return_mean{}\n",
        keys.iter().map(|k| format!(",{k}")).collect::<String>()
    );
    for r in &rows {
        let (obj, steps, it) = r.latest.as_ref().map_or((f64::NAN, 0, 0), |l| {
            (l.objective, l.env_steps, l.iteration)
        });
        let eval = r.summary.as_ref().map_or(f64::NAN, |s| s.eval_return_mean);
        let hp = r
            .latest
            .as_ref()
            .map(|l| {
                l.hyperparams
                    .iter()
                    .map(|(k, v)| format!("{k}={v:.4e}"))
                    .collect::<Vec<_>>()
                    .join(" ")
            })
            .unwrap_or_default();
        table.push_str(&format!(
            "{:<7} {obj:>12.4} {steps:>10} {it:>5} {:>8} {:>9} {eval:>12.2}  {hp}\n",
            r.member, r.replacements, r.mutations
        ));
        csv.push_str(&format!(
            "{},{it},{steps},{obj},{},{},{eval}{}\n",
            r.member,
            r.replacements,
            r.mutations,
            keys.iter()
                .map(|k| format!(
                    ",{}",
                    r.latest
                        .as_ref()
                        .and_then(|l| l.hyperparams.get(k))
                        .map_or(String::new(), ToString::to_string)
                ))
                .collect::<String>()
        ));
    }
    let mut series = String::from("member,iteration,env_steps,objective\n");
    for r in &rows {
        for rec in &r.records {
            series.push_str(&format!(
                "{},{},{},{}\n",
                r.member, rec.iteration, rec.env_steps, rec.objective
            ));
        }
    }
    let (p_csv, p_series) = (
        workspace.join("report.csv"),
        workspace.join("objectives.csv"),
    );
    write_atomic(&p_csv, csv.as_bytes())?;
    write_atomic(&p_series, series.as_bytes())?;
    let mut files = vec![p_csv, p_series];
    let chart = crate::plot::LineChart {
        title: "PBT: objective of each member".into(),
        x_label: "env steps".into(),
        y_label: "objective".into(),
        series: rows
            .iter()
            .filter(|r| !r.records.is_empty())
            .map(|r| crate::plot::Series {
                name: format!("member {}", r.member),
                x: r.records.iter().map(|x| x.env_steps as f64).collect(),
                y: r.records.iter().map(|x| x.objective).collect(),
                band: None,
            })
            .collect(),
    };
    if !chart.series.is_empty() {
        files.extend(crate::plot::line_chart(
            &workspace.join("objectives"),
            &chart,
        )?);
    }
    Ok((table, files))
}

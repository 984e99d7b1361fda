//! The run helpers the subcommands share: resolving a `zoo train` request into a config and a run
//! directory, training it, reading a run directory's config and policy, and reporting progress.
//!
//! [`crate::cli`] only parses and dispatches to these; `zoo compare` ([`crate::experiment`]) and
//! `zoo replay` ([`crate::replay`]) use them too.

use crate::backend::set_threads;
use crate::presets::preset;
use indicatif::{ProgressBar, ProgressStyle};
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};
use zoo_core::burn::tensor::Device;
use zoo_core::checkpoint::CheckpointDir;
use zoo_core::lock::DirLock;
use zoo_core::run::{Progress, Summary, TrainSettings, default_config, holds_run};
use zoo_core::{Algorithm, Config, ConfigError, Registry, ZooError};

/// Reads a run directory's resolved `config.toml`.
pub fn read_run_config(dir: &Path) -> Result<Config, ZooError> {
    let path = dir.join("config.toml");
    let text = std::fs::read_to_string(&path).map_err(|e| ZooError::Checkpoint {
        path: path.clone(),
        reason: format!("cannot resume: {e}"),
    })?;
    let table = text
        .parse()
        .map_err(|e: toml::de::Error| ZooError::Checkpoint {
            path: path.clone(),
            reason: format!("malformed: {e}"),
        })?;
    Ok(Config::new(table))
}

/// The algorithm of the run in `dir` (whose config is `config`), loaded from its latest checkpoint.
pub fn load_policy(
    registry: &Registry,
    device: &Device,
    dir: &Path,
    config: &Config,
) -> Result<Box<dyn Algorithm>, ZooError> {
    zoo_core::run::validate(registry, config)?;
    let envs = zoo_core::run::build_envs(registry, config, 1, false)?;
    let mut algo = zoo_core::run::build_algo(registry, config, device, &envs)?;
    algo.load(&CheckpointDir::of_run(dir).latest()?.join("algo"))?;
    Ok(algo)
}

fn default_out(algo: &str, env: &str, seed: u64) -> PathBuf {
    let base = PathBuf::from("runs").join(format!("{algo}-{env}-seed{seed}"));
    if !holds_run(&base) {
        return base;
    }
    (2..)
        .map(|k| PathBuf::from(format!("{}-{k}", base.display())))
        .find(|p| !holds_run(p))
        .expect("some free name")
}

/// The config of a fresh `zoo train`: the plugins' defaults, the built-in preset of `algo` on
/// `env` (if any), the `file`, then each `KEY=VALUE` of `sets`, in that order.
pub fn resolve_train_config(
    registry: &Registry,
    algo: &str,
    env: &str,
    file: Option<&Path>,
    sets: &[String],
    quiet: bool,
) -> Result<Config, ZooError> {
    let mut c = default_config(registry, algo, env)?;
    if let Some((path, text)) = preset(algo, env) {
        let table = text
            .parse()
            .map_err(|e: toml::de::Error| ConfigError::File {
                path: path.into(),
                message: e.to_string(),
            })?;
        c.overlay(table, path)?;
        if !quiet {
            eprintln!("preset: {path}");
        }
    }
    if let Some(f) = file {
        c.overlay_file(f)?;
    }
    for s in sets {
        c.set(s)?;
    }
    Ok(c)
}

/// What `zoo train` was asked to do (its command line, parsed).
#[derive(Clone, Debug, Default)]
pub struct TrainRequest {
    /// `--algo` (required unless resuming).
    pub algo: Option<String>,
    /// `--env` (required unless resuming).
    pub env: Option<String>,
    /// `--config FILE`.
    pub config: Option<PathBuf>,
    /// `--set KEY=VALUE`, in order.
    pub sets: Vec<String>,
    /// `--seed`.
    pub seed: Option<u64>,
    /// `--steps`.
    pub steps: Option<u64>,
    /// `--out`.
    pub out: Option<PathBuf>,
    /// `--resume DIR`.
    pub resume: Option<PathBuf>,
    /// `--quiet`.
    pub quiet: bool,
    /// `--pbt-workspace DIR --pbt-member K`.
    pub pbt_member: Option<(PathBuf, usize)>,
}

/// A resolved `zoo train` command line: the config, the run directory, and whether it resumes.
pub struct ResolvedTrain {
    /// The whole config.
    pub config: Config,
    /// Its `[train]` section.
    pub settings: TrainSettings,
    /// The run directory.
    pub out: PathBuf,
    /// Whether the run continues from its latest checkpoint.
    pub resume: bool,
}

/// Resolves a `zoo train` request into a config and run directory, checking everything (names,
/// keys, types, the `[pbt]` section for a member) before anything is written.
pub fn resolve_train(
    registry: &Registry,
    device: &Device,
    req: &TrainRequest,
) -> Result<ResolvedTrain, ZooError> {
    let member = req.pbt_member.clone();
    let mut resume_dir = req.resume.clone();
    if let Some((ws, k)) = &member
        && resume_dir.is_none()
    {
        let run = zoo_core::pbt::member_run_dir(ws, *k);
        if CheckpointDir::of_run(&run).latest().is_ok() {
            if !req.quiet {
                eprintln!(
                    "pbt member {k}: {} holds a checkpoint: resuming it (its config.toml applies; --config is ignored)",
                    run.display()
                );
            }
            resume_dir = Some(run);
        }
    }
    let (mut config, resume_dir) = match &resume_dir {
        Some(dir) => (read_run_config(dir)?, Some(dir.clone())),
        None => {
            let (algo, env) = (
                req.algo.as_deref().unwrap_or_default(),
                req.env.as_deref().unwrap_or_default(),
            );
            let plain_file = req.config.as_deref().filter(|_| member.is_none());
            let mut c = resolve_train_config(registry, algo, env, plain_file, &[], req.quiet)?;
            if let (Some(f), Some(_)) = (&req.config, &member) {
                // A member's file may hold a [pbt] section: layer it after adding the defaults.
                let text = std::fs::read_to_string(f).map_err(|e| ConfigError::File {
                    path: f.display().to_string(),
                    message: e.to_string(),
                })?;
                let mut table: toml::Table =
                    text.parse()
                        .map_err(|e: toml::de::Error| ConfigError::File {
                            path: f.display().to_string(),
                            message: e.to_string(),
                        })?;
                let pbt = table.remove("pbt");
                c.overlay(table, &f.display().to_string())?;
                if let Some(p) = pbt {
                    zoo_core::pbt::add_default_section(registry, device, &mut c)?;
                    let mut t = toml::Table::new();
                    t.insert("pbt".into(), p);
                    c.overlay(t, &f.display().to_string())?;
                }
            }
            (c, None)
        }
    };
    let (pbt_sets, sets): (Vec<&String>, Vec<&String>) = req
        .sets
        .iter()
        .partition(|s| s.trim_start().starts_with("pbt."));
    for s in &sets {
        config.set(s)?;
    }
    if let Some(seed) = req.seed {
        config.set(&format!("train.seed={seed}"))?;
    }
    if let Some(steps) = req.steps {
        config.set(&format!("train.steps={steps}"))?;
    }
    if member.is_some() {
        zoo_core::pbt::add_default_section(registry, device, &mut config)?;
    }
    for s in &pbt_sets {
        config.set(s)?;
    }
    let settings: TrainSettings = config.typed("train")?;
    for (flag, given, resolved) in [
        ("--algo", &req.algo, &settings.algo),
        ("--env", &req.env, &settings.env),
    ] {
        if let Some(g) = given
            && g != resolved
        {
            return Err(ZooError::Config(ConfigError::Invalid {
                key: format!("train.{}", &flag[2..]),
                reason: format!("is `{resolved}`, but {flag} asked for `{g}`"),
            }));
        }
    }
    zoo_core::run::validate(registry, &config)?;
    if member.is_some() {
        // Check the [pbt] section against the algorithm now (exit code 2), not at its first use.
        let envs = zoo_core::run::build_envs(registry, &config, 1, false)?;
        let algo = zoo_core::run::build_algo(registry, &config, device, &envs)?;
        let pbt: zoo_core::pbt::PbtConfig = config.typed("pbt")?;
        pbt.validate(&settings.algo, &algo.hyperparams())?;
        zoo_core::pbt::Objective::parse(&pbt.objective)
            .and_then(|o| o.resolve(envs.spec()))
            .map_err(|reason| ConfigError::Invalid {
                key: "pbt.objective".into(),
                reason,
            })?;
    }
    let out = match (&resume_dir, &req.out, &member) {
        (Some(d), _, _) => d.clone(),
        (None, _, Some((ws, k))) => zoo_core::pbt::member_run_dir(ws, *k),
        (None, Some(o), None) => o.clone(),
        (None, None, None) => default_out(&settings.algo, &settings.env, settings.seed),
    };
    Ok(ResolvedTrain {
        config,
        settings,
        out,
        resume: resume_dir.is_some(),
    })
}

/// Runs `zoo train`: resolves the request, refuses a run that cannot fit in memory
/// ([`crate::memory`]), locks the run directory ([`DirLock`]: a second writer is refused), trains (as a PBT member when asked) with a progress report, and returns the
/// summary and the run directory.
///
/// Over several processes (`ranks`, DD-PPO: [`zoo_core::dist`]) every rank runs this; rank 0
/// alone locks and writes the run directory and reports progress.
pub fn train(
    registry: &Registry,
    device: &Device,
    req: &TrainRequest,
    ranks: &zoo_core::dist::Ranks,
) -> Result<(Summary, PathBuf), ZooError> {
    let ResolvedTrain {
        config,
        settings,
        out,
        resume,
    } = resolve_train(registry, device, req)?;
    crate::memory::check(
        registry,
        device,
        &config,
        settings.num_envs,
        "train.num_envs",
        crate::memory::Purpose::Training,
    )?;
    set_threads(if settings.deterministic {
        1
    } else {
        settings.threads
    });
    // One writer per run directory, for the life of this process (README, "Run directory"); in
    // a run over several processes, rank 0.
    let lock = if ranks.rank() == 0 {
        Some(DirLock::acquire(&out)?)
    } else {
        None
    };
    // A PBT member's hook runs on rank 0 alone; the trainer gives its changes to the other ranks.
    let mut member = match &req.pbt_member {
        Some((ws, k)) if ranks.rank() == 0 => {
            if !resume && holds_run(&out) {
                // A member that died before its first checkpoint left nothing worth keeping.
                if !req.quiet {
                    eprintln!(
                        "pbt member {k}: {} holds no checkpoint: starting it afresh",
                        out.display()
                    );
                }
                if let Some(l) = &lock {
                    l.clear()?;
                }
            }
            Some(zoo_core::pbt::PbtMember::new(&config, ws, *k, req.quiet)?)
        }
        _ => None,
    };
    let mut bar = ProgressReporter::new(settings.steps, req.quiet || ranks.rank() > 0);
    let summary = zoo_core::run::train(
        registry,
        device,
        &config,
        &out,
        resume,
        &mut |p| bar.update(p),
        member
            .as_mut()
            .map(|m| m as &mut dyn zoo_core::run::TrainHook),
        ranks,
    )?;
    bar.finish();
    drop(lock);
    Ok((summary, out))
}

/// Training progress: a bar on a terminal, a plain line every 10 s otherwise.
pub struct ProgressReporter {
    bar: Option<ProgressBar>,
    quiet: bool,
    last_line: Instant,
}

impl ProgressReporter {
    /// A reporter for a budget of `total` env steps (silent if `quiet`).
    #[must_use]
    pub fn new(total: u64, quiet: bool) -> Self {
        let bar = (!quiet && std::io::stderr().is_terminal()).then(|| {
            let b = ProgressBar::new(total);
            b.set_style(
                ProgressStyle::with_template("{bar:30} {pos}/{len} env steps | {msg} | ETA {eta}")
                    .expect("valid template"),
            );
            b
        });
        Self {
            bar,
            quiet,
            last_line: Instant::now() - Duration::from_secs(60),
        }
    }

    /// Shows `p`.
    pub fn update(&mut self, p: &Progress) {
        let msg = format!(
            "{:.0} steps/s | {} | iter {}",
            p.steps_per_s,
            return_text(p.return_mean),
            p.iteration
        );
        if let Some(b) = &self.bar {
            b.set_position(p.env_steps.min(p.total_steps));
            b.set_message(msg);
        } else if !self.quiet
            && (self.last_line.elapsed() > Duration::from_secs(10) || p.env_steps >= p.total_steps)
        {
            self.last_line = Instant::now();
            eprintln!(
                "{}/{} env steps | {msg} | {:.0} s",
                p.env_steps, p.total_steps, p.wall_s
            );
        }
    }

    /// Clears the bar.
    pub fn finish(&self) {
        if let Some(b) = &self.bar {
            b.finish_and_clear();
        }
    }
}

/// The return part of a progress line: `return 12.34`, or, before the first episode has
/// finished (the mean is NaN then), `return n/a (no episode finished)`.
fn return_text(mean: f64) -> String {
    if mean.is_nan() {
        "return n/a (no episode finished)".into()
    } else {
        format!("return {mean:.2}")
    }
}

/// The `env_steps` of the last complete row of `dir/metrics.csv`, read from the file's end; `None`
/// before the first row (or when the file cannot be read). This is how `zoo compare` and `zoo pbt`
/// follow the runs of their child processes.
pub fn last_env_steps(dir: &Path) -> Option<u64> {
    use std::io::{BufRead, Read, Seek, SeekFrom};
    let mut f = std::fs::File::open(dir.join("metrics.csv")).ok()?;
    let mut header = String::new();
    std::io::BufReader::new(&f).read_line(&mut header).ok()?;
    let col = header
        .trim_end()
        .split(',')
        .position(|c| c == "env_steps")?;
    let len = f.metadata().ok()?.len();
    let from = len.saturating_sub(64 * 1024).max(header.len() as u64);
    f.seek(SeekFrom::Start(from)).ok()?;
    let mut tail = Vec::new();
    f.read_to_end(&mut tail).ok()?;
    let tail = String::from_utf8_lossy(&tail);
    // A row being appended has no newline yet: only rows that end in one count.
    let complete = &tail[..tail.rfind('\n')?];
    let last = complete.rsplit('\n').next()?;
    last.split(',').nth(col)?.parse().ok()
}

/// One progress line of a run in another process: `TAG: 1234567/4000000 env steps (31 %), 1,050
/// env steps/s, ETA 0 h 44 min`, the rate measured since the previous line (`since`: when, and at
/// how many env steps).
pub fn progress_line(tag: &str, steps: u64, total: u64, since: Option<(f64, u64)>) -> String {
    let pct = 100.0 * steps as f64 / total.max(1) as f64;
    let mut line = format!("{tag}: {steps}/{total} env steps ({pct:.0} %)");
    if let Some((secs, before)) = since
        && secs > 0.0
        && steps > before
    {
        let rate = (steps - before) as f64 / secs;
        let eta = (total.saturating_sub(steps) as f64 / rate / 60.0).round() as u64;
        line.push_str(&format!(
            ", {rate:.0} env steps/s, ETA {} h {:02} min",
            eta / 60,
            eta % 60
        ));
    }
    line
}

/// Follows a run that another process trains in `dir`: each [`line`](Self::line) gives its env
/// steps and the rate since the previous line (or since [`new`](Self::new)).
pub struct RunProgress {
    dir: PathBuf,
    /// When, and at how many env steps, the last sample was taken.
    sample: (Instant, u64),
}

impl RunProgress {
    /// Starts following `dir` (from the env steps it already holds, if it is resumed).
    #[must_use]
    pub fn new(dir: &Path) -> Self {
        Self {
            dir: dir.to_path_buf(),
            sample: (Instant::now(), last_env_steps(dir).unwrap_or(0)),
        }
    }

    /// The [`progress_line`] of the run now, out of `total` env steps; `None` before its first
    /// metrics row.
    pub fn line(&mut self, tag: &str, total: u64) -> Option<String> {
        let steps = last_env_steps(&self.dir)?;
        let since = (self.sample.0.elapsed().as_secs_f64(), self.sample.1);
        self.sample = (Instant::now(), steps);
        Some(progress_line(tag, steps, total, Some(since)))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn last_env_steps_reads_the_last_complete_row() {
        let dir = tempfile::tempdir().unwrap();
        assert_eq!(last_env_steps(dir.path()), None, "no metrics.csv yet");
        let csv = dir.path().join("metrics.csv");
        std::fs::write(&csv, "iteration,env_steps,wall_s\n").unwrap();
        assert_eq!(last_env_steps(dir.path()), None, "header only");
        std::fs::write(&csv, "iteration,env_steps,wall_s\n1,2048,1.5\n2,4096,3.0\n").unwrap();
        assert_eq!(last_env_steps(dir.path()), Some(4096));
        // A row being written (no newline yet) is not read.
        std::fs::write(&csv, "iteration,env_steps,wall_s\n1,2048,1.5\n2,40").unwrap();
        assert_eq!(last_env_steps(dir.path()), Some(2048));
        // Far more than the 64 KiB read from the end.
        let mut text = String::from("iteration,env_steps,wall_s\n");
        for it in 1..=10_000u64 {
            text.push_str(&format!("{it},{},0.5\n", it * 2048));
        }
        std::fs::write(&csv, text).unwrap();
        assert_eq!(last_env_steps(dir.path()), Some(10_000 * 2048));
        std::fs::write(&csv, "iteration,wall_s\n1,1.5\n").unwrap();
        assert_eq!(last_env_steps(dir.path()), None, "no env_steps column");
    }

    #[test]
    fn the_return_before_the_first_episode_reads_n_a() {
        assert_eq!(return_text(f64::NAN), "return n/a (no episode finished)");
        assert_eq!(return_text(-12.5), "return -12.50");
    }

    #[test]
    fn progress_line_gives_share_rate_and_eta() {
        assert_eq!(
            progress_line("[1/2] SA seed 1", 1_000_000, 4_000_000, None),
            "[1/2] SA seed 1: 1000000/4000000 env steps (25 %)"
        );
        // 300 s for 300k env steps: 1000/s, 3M left: 50 min.
        assert_eq!(
            progress_line(
                "[1/2] SA seed 1",
                1_000_000,
                4_000_000,
                Some((300.0, 700_000))
            ),
            "[1/2] SA seed 1: 1000000/4000000 env steps (25 %), 1000 env steps/s, ETA 0 h 50 min"
        );
        // No steps since the last line (a child starting up): no rate.
        assert_eq!(
            progress_line("t", 5, 10, Some((300.0, 5))),
            "t: 5/10 env steps (50 %)"
        );
        assert!(
            progress_line("t", 100, 100_000_000, Some((1.0, 99))).ends_with("ETA 27777 h 45 min")
        );
    }
}

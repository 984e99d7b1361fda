//! The command line: `zoo list | info | train | pbt | replay | bench | eval | plot | compare`.
//!
//! Thin by design: parse, choose the backend, call the library ([`crate::run`] and the rest),
//! print. Errors are printed as one chain; bad input exits with code 2, other failures with 1.

use crate::backend::{Backend, set_threads};
use crate::replay::ReplayArgs;
use crate::run::TrainRequest;
use clap::{Parser, Subcommand};
use indicatif::{ProgressBar, ProgressStyle};
use std::ffi::OsString;
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use zoo_core::checkpoint::write_json;
use zoo_core::run::evaluate_run;
use zoo_core::{ConfigError, Registry, ZooError};

/// zoo: multi-agent reinforcement learning in Rust.
#[derive(Parser, Debug)]
#[command(name = "zoo", version, about, long_about = None)]
pub struct Cli {
    /// Tensor backend for the networks.
    #[arg(long, value_enum, default_value_t = Backend::Ndarray, global = true)]
    pub backend: Backend,
    /// What to do.
    #[command(subcommand)]
    pub command: Command,
}

/// The subcommands.
#[derive(Subcommand, Debug)]
pub enum Command {
    /// List registered envs, algorithms and reward terms, one line each.
    List,
    /// Show an env's agents, spaces, limits and default config.
    Info {
        /// Env name (see `zoo list`).
        #[arg(long)]
        env: String,
    },
    /// Train an algorithm on an env into a run directory.
    Train(TrainArgs),
    /// Population-based training (DexPBT rule): launch and supervise N member processes sharing a
    /// workspace, or `--report DIR` on one.
    Pbt(PbtArgs),
    /// Replay bimanual-catch episodes (random actions, or a run's policy): a GIF or one PNG frame
    /// from zoo's rasteriser, a self-contained 3D web page (.html), or glTF 2.0 binary (.glb).
    Replay(ReplayArgs),
    /// Measure an env's throughput (env steps per second, and per CPU second).
    Bench(BenchArgs),
    /// Evaluate a run's latest checkpoint with deterministic actions; writes `eval.json`.
    ///
    /// With `--noise-scales` (bimanual-catch runs): the paper's protocol — uniform throws at each
    /// noise scale, alpha ignored, each episode scored by its sum of r_catch — writing
    /// `eval/ns{X}.csv` (one row per episode) and `eval.json` (statistics, per-object means).
    Eval(EvalArgs),
    /// Plot training curves of runs side by side: one figure (PNG and SVG) per metric, each a
    /// column of the runs' `metrics.csv` against env steps, smoothed by a rolling mean.
    Plot(PlotArgs),
    /// Train, evaluate and report the arms of a comparison spec (e.g. assets/experiments/cpu.toml).
    ///
    /// Runs that exist are resumed or reused, evaluations that exist are reused; the report
    /// (report.md, summary.csv, figures/*.png|svg) goes to `OUT/report/`.
    Compare(CompareArgs),
}

/// Arguments of `zoo bench`.
#[derive(clap::Args, Debug)]
pub struct BenchArgs {
    /// Env name.
    #[arg(long)]
    pub env: String,
    /// Parallel envs (1 = one env stepped directly).
    #[arg(long, default_value_t = 1)]
    pub num_envs: usize,
    /// Env steps per env.
    #[arg(long, default_value_t = 3000)]
    pub steps: u64,
    /// Config override `KEY=VALUE` (repeatable), e.g.
    /// `--set env.physics.dense_multibody_dynamics=true`: `env.` keys apply to both
    /// measurements, other keys (`ppo.hidden=[256, 128]`, `train.threads=1`) only to the
    /// training one.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// Then train ALGO on the same number of envs for the same steps per env (a scratch run,
    /// removed afterwards) and print its rate with learning, the share of its time spent
    /// stepping envs, and the ratio to the env-only rate.
    #[arg(long, value_name = "ALGO")]
    pub train: Option<String>,
    /// Instead of random actions, step the envs with the latest policy of the run in this
    /// directory (deterministic actions, its own config; `--env` must name its env) and time
    /// the env steps alone: the contact-rich states a trained policy visits. With `--train`
    /// (the run's algorithm), the training measurement resumes a scratch copy of the run for
    /// the same steps per env, in those states (`--num-envs` must be the run's).
    #[arg(long, value_name = "RUN")]
    pub policy: Option<PathBuf>,
}

/// Arguments of `zoo eval`.
#[derive(clap::Args, Debug)]
pub struct EvalArgs {
    /// Run directory.
    #[arg(long)]
    pub run: PathBuf,
    /// Episodes (per noise scale), at least 1.
    #[arg(long, default_value_t = 20, value_parser = at_least_one)]
    pub episodes: usize,
    /// Seed of the evaluation envs.
    #[arg(long, default_value_t = 12345)]
    pub seed: u64,
    /// Noise scales of uniform throws, e.g. `1.0,1.2,1.5` (bimanual-catch envs).
    #[arg(long, value_delimiter = ',')]
    pub noise_scales: Vec<f64>,
    /// Parallel envs of the noise-scale evaluation.
    #[arg(long, default_value_t = 64)]
    pub num_envs: usize,
    /// Worker threads stepping the envs (0 = every core). The numbers do not depend on it.
    #[arg(long, default_value_t = 0)]
    pub threads: usize,
    /// With `--noise-scales`: sample the actions from the policy instead of taking its mean, and
    /// write `stochastic/eval.json` and `stochastic/eval/` instead. A diagnostic (how much of a
    /// policy's training return its mean action keeps); the paper's protocol is deterministic.
    #[arg(long, requires = "noise_scales")]
    pub stochastic: bool,
    /// With `--noise-scales`: evaluate a reference policy instead of the run's, in the run's
    /// env config (`still`: zero actions; `random`: uniform actions), and write
    /// `reference/NAME/eval.json` and `reference/NAME/eval/`: what the protocol gives without
    /// learning, for an env config no comparison has references for (e.g. a subset of
    /// objects). Needs only the run's `config.toml`.
    #[arg(long, requires = "noise_scales", conflicts_with = "stochastic", value_parser = ["still", "random"])]
    pub reference: Option<String>,
}

/// Arguments of `zoo plot`.
#[derive(clap::Args, Debug)]
pub struct PlotArgs {
    /// A run directory, or `LABEL=DIR` (repeatable; the legend shows LABEL or the folder name).
    #[arg(long = "run", value_name = "[LABEL=]DIR", required = true)]
    pub runs: Vec<String>,
    /// A metrics column, e.g. `env/success` or `return_mean` (repeatable).
    #[arg(long = "metric", value_name = "COLUMN", required = true)]
    pub metrics: Vec<String>,
    /// Output folder; each figure is named after its metric (`/` becomes `_`).
    #[arg(long)]
    pub out: PathBuf,
    /// Rolling-mean window in iterations.
    #[arg(long, default_value_t = 10)]
    pub smooth: usize,
}

/// Arguments of `zoo compare`.
#[derive(clap::Args, Debug)]
pub struct CompareArgs {
    /// The spec file.
    #[arg(long)]
    pub spec: PathBuf,
    /// Output folder (default: `runs/compare-<spec file stem>`).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Only the report and errors.
    #[arg(long)]
    pub quiet: bool,
    /// Print where the comparison stands (each run trained, training at N of M env steps, or
    /// not started; its numbers once evaluated) and change nothing; safe beside a running
    /// `zoo compare`.
    #[arg(long, conflicts_with = "quiet")]
    pub status: bool,
    /// Submit the unfinished runs, evaluations and the report as Slurm jobs and return
    /// (as `[compare] launcher = "slurm"`); submitting again submits only what is neither
    /// finished nor queued (docs: distributed.md).
    #[arg(long, conflicts_with = "status")]
    pub slurm: bool,
    /// An `sbatch` option for every job, e.g. `--sbatch-arg=--partition=cpu` (repeatable;
    /// after the spec's `[compare.slurm] sbatch_args`).
    #[arg(long = "sbatch-arg", value_name = "OPTION", allow_hyphen_values = true)]
    pub sbatch_args: Vec<String>,
    /// One piece of a Slurm submission, as its job runs it: `train[:K]`, `eval:R`, `report`.
    #[arg(long, hide = true, conflicts_with_all = ["status", "slurm"])]
    pub job: Option<String>,
}

/// Arguments of `zoo train`.
#[derive(clap::Args, Debug)]
pub struct TrainArgs {
    /// Algorithm (see `zoo list`).
    #[arg(long, required_unless_present = "resume")]
    pub algo: Option<String>,
    /// Env (see `zoo list`).
    #[arg(long, required_unless_present = "resume")]
    pub env: Option<String>,
    /// A TOML file layered over the defaults and the built-in preset.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Override one config value, e.g. `--set ppo.lr=3e-4` (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub sets: Vec<String>,
    /// Root seed (same as `--set train.seed=N`).
    #[arg(long)]
    pub seed: Option<u64>,
    /// Env-step budget (same as `--set train.steps=N`).
    #[arg(long)]
    pub steps: Option<u64>,
    /// Run directory (default: `runs/<algo>-<env>-seed<seed>`, numbered if taken).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Continue the run in this directory from its latest checkpoint.
    #[arg(long, conflicts_with_all = ["config", "out"])]
    pub resume: Option<PathBuf>,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
    /// Train as a member of the population-based training population in this shared workspace
    /// (see `zoo pbt`): the run directory is `DIR/K/run`, resumed automatically when it holds a
    /// checkpoint (so a restarted cluster job continues), and the `[pbt]` section applies.
    #[arg(
        long,
        value_name = "DIR",
        requires = "pbt_member",
        conflicts_with = "out"
    )]
    pub pbt_workspace: Option<PathBuf>,
    /// This member's number K (0-based) in the population (with `--pbt-workspace`).
    #[arg(long, value_name = "K", requires = "pbt_workspace")]
    pub pbt_member: Option<usize>,
}

impl TrainArgs {
    /// The request these arguments make.
    #[must_use]
    pub fn request(&self) -> TrainRequest {
        TrainRequest {
            algo: self.algo.clone(),
            env: self.env.clone(),
            config: self.config.clone(),
            sets: self.sets.clone(),
            seed: self.seed,
            steps: self.steps,
            out: self.out.clone(),
            resume: self.resume.clone(),
            quiet: self.quiet,
            pbt_member: self.pbt_workspace.clone().zip(self.pbt_member),
        }
    }
}

/// Arguments of `zoo pbt`.
#[derive(clap::Args, Debug)]
pub struct PbtArgs {
    /// Algorithm of every member.
    #[arg(long, required_unless_present = "report")]
    pub algo: Option<String>,
    /// Env of every member.
    #[arg(long, required_unless_present = "report")]
    pub env: Option<String>,
    /// Number of members.
    #[arg(long, required_unless_present = "report")]
    pub population: Option<usize>,
    /// Members running at the same time (default: all).
    #[arg(long)]
    pub workers: Option<usize>,
    /// The shared workspace folder.
    #[arg(long, value_name = "DIR", required_unless_present = "report")]
    pub workspace: Option<PathBuf>,
    /// Env-step budget per member.
    #[arg(long)]
    pub steps: Option<u64>,
    /// A TOML file layered over the defaults for every member.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Override one config value for every member, e.g. `--set pbt.interval_steps=20000`.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub sets: Vec<String>,
    /// Override one config value for member K only, e.g. `--member-set 3:ppo.lr=0`.
    #[arg(long = "member-set", value_name = "K:KEY=VALUE")]
    pub member_sets: Vec<String>,
    /// Population seed (member K's seed derives from it and K).
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Restarts allowed per member after abnormal exits.
    #[arg(long, default_value_t = 3)]
    pub max_restarts: u32,
    /// Print the population table of this workspace, write `report.csv`, `objectives.csv` and a
    /// plot of the objectives over env steps, and exit.
    #[arg(long, value_name = "DIR", conflicts_with_all = ["algo", "env", "population", "workspace"])]
    pub report: Option<PathBuf>,
    /// Supervisor messages only on errors.
    #[arg(long)]
    pub quiet: bool,
    /// Seconds between the supervisor's progress lines (each running member's env steps, rate
    /// and ETA, also in `pbt.log`); 0 turns them off.
    #[arg(
        long,
        value_name = "SECONDS",
        default_value_t = 300.0,
        allow_negative_numbers = true
    )]
    pub progress_s: f64,
}

/// A count of at least 1 (`zoo eval --episodes`: 0 episodes have no statistics to report, and
/// were written as means of -0.0).
fn at_least_one(s: &str) -> Result<usize, String> {
    match s.parse::<usize>() {
        Ok(0) => Err("must be at least 1 (0 episodes have no return to average)".into()),
        Ok(n) => Ok(n),
        Err(e) => Err(e.to_string()),
    }
}

/// Runs the CLI on `args` and returns the exit code.
pub fn main_with<I, T>(args: I) -> ExitCode
where
    I: IntoIterator<Item = T>,
    T: Into<OsString> + Clone,
{
    let cli = match Cli::try_parse_from(args) {
        Ok(c) => c,
        Err(e) => {
            let _ = e.print();
            return ExitCode::from(if e.use_stderr() { 2 } else { 0 });
        }
    };
    match run_cli(cli) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e)
            if matches!(e, ZooError::Stopped { .. })
                || (zoo_core::run::stop_requested() && !e.is_input_error()) =>
        {
            // Not a failure: the run (or zoo compare's / zoo pbt's runs) stopped on request after
            // a checkpoint and is resumable (see `signals`).
            eprintln!("zoo: {e}");
            ExitCode::from(crate::signals::exit_code())
        }
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::from(if e.is_input_error() { 2 } else { 1 })
        }
    }
}

/// Runs a parsed command line; errors are returned, not printed.
pub fn run_cli(cli: Cli) -> Result<(), ZooError> {
    let registry = Registry::collect()?;
    let backend = cli.backend;
    match cli.command {
        Command::List => {
            list(&registry);
            Ok(())
        }
        Command::Info { env } => info(&registry, &env),
        Command::Train(args) => train_cmd(&registry, backend, args),
        Command::Pbt(args) => pbt_cmd(&registry, backend, args),
        Command::Replay(args) => replay_cmd(&registry, backend, args),
        Command::Bench(args) => bench_cmd(&registry, backend, args),
        Command::Plot(args) => plot_cmd(args),
        Command::Compare(args) => compare_cmd(&registry, backend, args),
        Command::Eval(args) => eval_cmd(&registry, backend, args),
    }
}

/// `zoo replay`.
fn replay_cmd(registry: &Registry, backend: Backend, args: ReplayArgs) -> Result<(), ZooError> {
    crate::replay::check_args(&args)?;
    set_threads(0);
    crate::replay::replay(registry, &backend.device(), &args)
}

/// `zoo bench`: the env-only rate (random actions, or a run's policy with `--policy`), then with
/// `--train` the rate with learning.
fn bench_cmd(registry: &Registry, backend: Backend, args: BenchArgs) -> Result<(), ZooError> {
    crate::memory::check_envs(registry, &args.env, args.num_envs, "--num-envs")?;
    let (env_sets, train_sets): (Vec<String>, Vec<String>) = args
        .set
        .iter()
        .cloned()
        .partition(|s| s.trim_start().starts_with("env."));
    set_threads(bench_threads(&train_sets)?);
    if args.train.is_none()
        && let Some(s) = train_sets
            .iter()
            .find(|s| !s.trim_start().starts_with("train.threads="))
    {
        return Err(ZooError::Config(ConfigError::Invalid {
            key: "--set".into(),
            reason: format!("`{s}`: without --train only env.KEY=VALUE applies"),
        }));
    }
    match &args.policy {
        Some(run) => bench_policy(registry, backend, &args, run, &env_sets),
        None => bench_random(registry, backend, &args, &env_sets),
    }
}

/// The thread count of both `zoo bench` measurements: the last `train.threads=N` of the
/// non-`env.` sets (the pool is built once per process), else 0 (every core).
fn bench_threads(train_sets: &[String]) -> Result<usize, ZooError> {
    let threads = train_sets
        .iter()
        .filter_map(|s| s.trim().strip_prefix("train.threads="))
        .next_back()
        .map(|v| {
            v.trim().parse::<usize>().map_err(|_| {
                ZooError::Config(ConfigError::Invalid {
                    key: "train.threads".into(),
                    reason: format!("`{v}` is not a thread count"),
                })
            })
        })
        .transpose()?;
    Ok(threads.unwrap_or(0))
}

/// `zoo bench --policy RUN`: the env steps of the run's policy, then with `--train` a resumed
/// scratch copy of the run.
fn bench_policy(
    registry: &Registry,
    backend: Backend,
    args: &BenchArgs,
    run: &Path,
    env_sets: &[String],
) -> Result<(), ZooError> {
    let (env, num_envs, steps) = (&args.env, args.num_envs, args.steps);
    if let Some(algo) = &args.train {
        crate::bench::check_resumable(run, algo, num_envs)?;
    }
    let r = crate::bench::policy_rollout(
        registry,
        &backend.device(),
        run,
        env,
        env_sets,
        num_envs,
        steps,
        1,
    )?;
    println!(
        "{env}: policy of {}, {num_envs} envs x {steps} steps: {:.0} env steps/s of env stepping (inference excluded), {} episodes",
        run.display(),
        r.steps_per_sec(),
        r.episodes
    );
    if let Some(algo) = &args.train {
        let t = crate::bench::resumed_train_throughput(
            registry,
            &backend.device(),
            run,
            (algo, num_envs),
            steps,
            &args.set,
        )?;
        print_train_rate(
            &format!("{algo} resumed from {}", run.display()),
            num_envs,
            &t,
            r.steps_per_sec(),
        );
    }
    Ok(())
}

/// `zoo bench` without `--policy`: random actions in the env (its `env.` sets applied), then with
/// `--train` a scratch training run.
fn bench_random(
    registry: &Registry,
    backend: Backend,
    args: &BenchArgs,
    env_sets: &[String],
) -> Result<(), ZooError> {
    let (env, num_envs, steps) = (&args.env, args.num_envs, args.steps);
    let table = bench_env_table(registry, env, env_sets)?;
    let r = zoo_envs::bench::bench_env(registry, env, table.as_ref(), num_envs, steps, 1)?;
    let per_cpu = r
        .steps_per_cpu_sec()
        .map_or_else(|| "n/a".to_string(), |v| format!("{v:.0}"));
    println!(
        "{env}: {} envs x {steps} steps: {:.0} env steps/s wall, {per_cpu} env steps per CPU second, {} episodes",
        num_envs,
        r.steps_per_sec(),
        r.episodes
    );
    if let Some(algo) = &args.train {
        let t = crate::bench::train_throughput(
            registry,
            &backend.device(),
            env,
            algo,
            num_envs,
            steps,
            &args.set,
        )?;
        print_train_rate(&format!("{algo} on {env}"), num_envs, &t, r.steps_per_sec());
    }
    Ok(())
}

/// The `[env]` table of `zoo bench`: the env's defaults with the `env.` sets applied; `None`
/// without sets (the env's own defaults).
fn bench_env_table(
    registry: &Registry,
    env: &str,
    env_sets: &[String],
) -> Result<Option<toml::Table>, ZooError> {
    if env_sets.is_empty() {
        return Ok(None);
    }
    let plugin = registry.env(env)?;
    let mut doc = toml::Table::new();
    doc.insert(
        "env".into(),
        toml::Value::Table((plugin.default_config)(registry)),
    );
    let mut config = zoo_core::Config::new(doc);
    for s in env_sets {
        config.set(s)?;
    }
    Ok(Some(config.section("env")?.clone()))
}

/// `zoo plot`: a figure per metric, a line per run.
fn plot_cmd(args: PlotArgs) -> Result<(), ZooError> {
    let PlotArgs {
        runs,
        metrics,
        out,
        smooth,
    } = args;
    let runs = labelled_runs(&runs);
    std::fs::create_dir_all(&out).map_err(|e| ZooError::io(&out, e))?;
    for metric in &metrics {
        let mut series = Vec::new();
        for (label, dir) in &runs {
            let curve = crate::experiment::report::metric_curve(dir, &[metric.as_str()])?;
            let curve = crate::experiment::report::rolling_mean(&curve, smooth);
            series.push(crate::plot::Series {
                name: label.clone(),
                x: curve.iter().map(|p| p.0).collect(),
                y: curve.iter().map(|p| p.1).collect(),
                band: None,
            });
        }
        let stem = out.join(metric.replace('/', "_"));
        let files = crate::plot::line_chart(
            &stem,
            &crate::plot::LineChart {
                title: format!("{metric} (rolling mean over {smooth} iterations)"),
                x_label: "env steps".into(),
                y_label: metric.clone(),
                series,
            },
        )?;
        for f in files {
            println!("wrote {}", f.display());
        }
    }
    Ok(())
}

/// `zoo plot --run [LABEL=]DIR`s as `(label, dir)`: the label given, else the folder's name.
fn labelled_runs(runs: &[String]) -> Vec<(String, PathBuf)> {
    runs.iter()
        .map(|r| match r.split_once('=') {
            Some((label, dir)) => (label.to_string(), PathBuf::from(dir)),
            None => {
                let dir = PathBuf::from(r);
                let label = dir
                    .file_name()
                    .map_or_else(|| r.clone(), |n| n.to_string_lossy().into_owned());
                (label, dir)
            }
        })
        .collect()
}

/// `zoo compare`: `--status`, one Slurm job (`--job`), or the comparison (here or submitted).
fn compare_cmd(registry: &Registry, backend: Backend, args: CompareArgs) -> Result<(), ZooError> {
    let CompareArgs {
        spec,
        out,
        quiet,
        status,
        slurm,
        sbatch_args,
        job,
    } = args;
    let out = out.unwrap_or_else(|| {
        let stem = spec
            .file_stem()
            .map_or_else(|| "spec".into(), |s| s.to_string_lossy().to_string());
        PathBuf::from("runs").join(format!("compare-{stem}"))
    });
    if status {
        println!("{}", crate::experiment::compare::status(&spec, &out)?);
        return Ok(());
    }
    if !sbatch_args.is_empty() && job.is_some() {
        return Err(ZooError::Config(ConfigError::Invalid {
            key: "--sbatch-arg".into(),
            reason: "is for submitting (`--slurm`), not for a job".into(),
        }));
    }
    set_threads(0);
    // In-process runs stop after a checkpoint; child runs get the signal passed on.
    crate::signals::stop_training_on_signals()?;
    let device = backend.device();
    if let Some(job) = job {
        let job = crate::experiment::slurm::Job::parse(&job)?;
        let report = crate::experiment::slurm::run_job(registry, &device, &spec, &out, job, quiet)?;
        if let Some(dir) = report {
            println!("wrote {}", dir.join("report.md").display());
        }
        return Ok(());
    }
    let opts = crate::experiment::compare::Options {
        quiet,
        slurm,
        sbatch_args,
    };
    match crate::experiment::compare::compare(registry, &device, &spec, &out, &opts)? {
        crate::experiment::compare::Outcome::Report(dir) => {
            println!("wrote {}", dir.join("report.md").display());
        }
        crate::experiment::compare::Outcome::Submitted(lines) => {
            println!("{lines}");
            println!(
                "submitted to Slurm; `zoo compare --spec {} --out {} --status` shows \
                 the jobs; the report will be {}",
                spec.display(),
                out.display(),
                out.join("report").join("report.md").display()
            );
        }
    }
    Ok(())
}

/// `zoo eval`: the paper's protocol with `--noise-scales`, else the run's own evaluation
/// (`eval.json`).
fn eval_cmd(registry: &Registry, backend: Backend, args: EvalArgs) -> Result<(), ZooError> {
    let EvalArgs {
        run,
        episodes,
        seed,
        noise_scales,
        num_envs,
        threads,
        stochastic,
        reference,
    } = args;
    set_threads(threads);
    if !noise_scales.is_empty() {
        return eval_noise_scales(
            registry,
            &backend.device(),
            &run,
            NoiseScaleEval {
                episodes,
                seed,
                noise_scales: &noise_scales,
                num_envs,
                stochastic,
                reference,
            },
        );
    }
    let report = evaluate_run(registry, &backend.device(), &run, episodes, seed)?;
    println!("{}", eval_table(&report));
    write_json(&run.join("eval.json"), &report)?;
    println!("wrote {}", run.join("eval.json").display());
    Ok(())
}

/// What `zoo eval --noise-scales` evaluates.
struct NoiseScaleEval<'a> {
    episodes: usize,
    seed: u64,
    noise_scales: &'a [f64],
    num_envs: usize,
    /// Sampled instead of mean actions, written under `RUN/stochastic/`.
    stochastic: bool,
    /// A reference policy (`still` or `random`) instead of the run's, written under
    /// `RUN/reference/NAME/`.
    reference: Option<String>,
}

fn eval_noise_scales(
    registry: &Registry,
    device: &burn::tensor::Device,
    run: &Path,
    args: NoiseScaleEval<'_>,
) -> Result<(), ZooError> {
    use crate::experiment::eval;
    let NoiseScaleEval {
        episodes,
        seed,
        noise_scales,
        num_envs,
        stochastic,
        reference,
    } = args;
    let config = crate::run::read_run_config(run)?;
    zoo_core::run::validate(registry, &config)?;
    for &ns in noise_scales {
        eval::uniform_throws(&config, ns)?;
    }
    let eval = crate::memory::Purpose::Evaluation;
    crate::memory::check(registry, device, &config, num_envs, "--num-envs", eval)?;
    // A reference policy needs no checkpoint.
    let mut algo = match reference {
        Some(_) => None,
        None => Some(crate::run::load_policy(registry, device, run, &config)?),
    };
    let bar = std::io::stderr().is_terminal().then(|| {
        let b = ProgressBar::new((episodes * noise_scales.len()) as u64);
        b.set_style(
            ProgressStyle::with_template("{bar:30} {pos}/{len} episodes | {msg} | ETA {eta}")
                .expect("valid template"),
        );
        b
    });
    let mut last = (f64::NAN, 0usize);
    let out_dir = match (&reference, stochastic) {
        (Some(name), _) => run.join("reference").join(name),
        (None, true) => run.join("stochastic"),
        (None, false) => run.to_path_buf(),
    };
    let (mut mean, mut sampled, mut still, mut random);
    let policy: &mut dyn eval::Policy = match (reference.as_deref(), algo.as_mut()) {
        (Some("still"), _) => {
            still = eval::Still;
            &mut still
        }
        (Some(_), _) => {
            random = eval::Uniform::for_config(registry, &config, seed)?;
            &mut random
        }
        (None, Some(algo)) if stochastic => {
            sampled = eval::Sampled(algo.as_mut());
            &mut sampled
        }
        (None, Some(algo)) => {
            mean = eval::Deterministic(algo.as_mut());
            &mut mean
        }
        (None, None) => unreachable!("a policy is loaded when there is no reference"),
    };
    let report = eval::evaluate_noise_scales(
        registry,
        &config,
        policy,
        episodes,
        noise_scales,
        seed,
        num_envs,
        &out_dir,
        &mut |ns, done, total| {
            let k = noise_scales.iter().position(|x| *x == ns).unwrap_or(0);
            if let Some(b) = &bar {
                b.set_position((k * total + done) as u64);
                b.set_message(format!("ns {ns:?}"));
            } else if last.0 != ns || done == total || done >= last.1 + 200 {
                last = (ns, done);
                eprintln!("ns {ns:?}: {done}/{total} episodes");
            }
        },
    )?;
    if let Some(b) = &bar {
        b.finish_and_clear();
    }
    println!(
        "{:<8} {:>9} {:>10} {:>9} {:>9} {:>9} {:>9} {:>9}",
        "ns", "episodes", "mean", "std", "median", "q1", "q3", "success"
    );
    for r in &report.noise_scales {
        let d = &r.catch_reward;
        println!(
            "{:<8} {:>9} {:>10.2} {:>9.2} {:>9.2} {:>9.2} {:>9.2} {:>9.3}",
            format!("{:?}", r.noise_scale),
            d.n,
            d.mean,
            d.std,
            d.median,
            d.q1,
            d.q3,
            r.success_rate
        );
    }
    println!(
        "score: {}; wrote {} and {}",
        report.metric,
        out_dir.join("eval").display(),
        out_dir.join("eval.json").display()
    );
    Ok(())
}

fn list(registry: &Registry) {
    println!("envs:");
    for p in registry.envs() {
        println!("  {:<20} {}", p.name, p.about);
    }
    println!("algorithms:");
    for p in registry.algos() {
        println!("  {:<20} {}", p.name, p.about);
    }
    println!("reward terms (plugins):");
    if registry.reward_term_plugins().is_empty() {
        println!("  (none)");
    }
    for p in registry.reward_term_plugins() {
        println!("  {:<20} {:<16} {}", p.name, p.env, p.about);
    }
}

fn info(registry: &Registry, env: &str) -> Result<(), ZooError> {
    let plugin = registry.env(env)?;
    let defaults = (plugin.default_config)(registry);
    let e = (plugin.build)(&defaults, registry)?;
    let spec = e.spec();
    println!("env {}: {}", spec.name, plugin.about);
    println!("agents:");
    for a in &spec.agents {
        println!(
            "  {:<10} obs {:>4} {:<12} act {:>3} {}",
            a.name,
            a.observation.flat_dim(),
            space_name(&a.observation),
            a.action.flat_dim(),
            space_name(&a.action)
        );
        println!("    obs bounds: {}", bounds(&a.observation));
        println!("    act bounds: {}", bounds(&a.action));
    }
    println!(
        "global state: {} ({}), bounds: {}",
        spec.state.flat_dim(),
        space_name(&spec.state),
        bounds(&spec.state)
    );
    match plugin.reward_context {
        Some(ctx) => {
            let terms: Vec<&str> = registry
                .reward_term_plugins()
                .iter()
                .filter(|p| p.env == plugin.name)
                .map(|p| p.name)
                .collect();
            println!(
                "reward terms: plugin terms are `RewardTerm<{}>`; registered: {}",
                ctx(),
                if terms.is_empty() {
                    "none".to_string()
                } else {
                    terms.join(", ")
                }
            );
        }
        None => println!("reward terms: this env takes no plugin reward terms"),
    }
    println!("episode limit: {} steps", spec.max_episode_steps);
    println!(
        "info scalars: {}",
        spec.info
            .iter()
            .map(|i| i.name.as_str())
            .collect::<Vec<_>>()
            .join(", ")
    );
    println!(
        "\ndefault [env] config:\n{}",
        toml::to_string_pretty(&defaults).unwrap_or_default()
    );
    Ok(())
}

/// A space's name and size: `Box(3)`, `Discrete(2)`.
fn space_name(space: &zoo_core::Space) -> String {
    match space {
        zoo_core::Space::Box { low, .. } => format!("Box({})", low.len()),
        zoo_core::Space::Discrete(n) => format!("Discrete({n})"),
    }
}

/// A bound for people: `-1`, `0.41887903`, `3.4028235e38` (f32::MAX, Gymnasium's "unbounded"
/// CartPole velocities), `inf`.
fn number(v: f32) -> String {
    if v.is_finite() && v != 0.0 && !(1e-4..1e6).contains(&v.abs()) {
        format!("{v:e}")
    } else {
        format!("{v}")
    }
}

/// A space's per-dimension bounds, runs of equal bounds grouped: `[0..2) in [-1, 1], [2] in
/// [-8, 8]` for a box, `{0, ..., n-1}` for a discrete space.
fn bounds(space: &zoo_core::Space) -> String {
    let (low, high) = match space {
        zoo_core::Space::Box { low, high } => (low, high),
        zoo_core::Space::Discrete(n) => return format!("{{0, ..., {}}}", n.saturating_sub(1)),
    };
    if low.is_empty() {
        return "none (0 dimensions)".into();
    }
    let mut runs = Vec::new();
    let mut start = 0;
    for i in 1..=low.len() {
        if i == low.len() || (low[i], high[i]) != (low[start], high[start]) {
            let dims = if i - start == 1 {
                format!("[{start}]")
            } else {
                format!("[{start}..{i})")
            };
            runs.push(format!(
                "{dims} in [{}, {}]",
                number(low[start]),
                number(high[start])
            ));
            start = i;
        }
    }
    runs.join(", ")
}

/// The training lines of `zoo bench --train`: `label`'s rate with learning and its env share, then
/// its ratio to the env-only rate `env_rate`.
fn print_train_rate(
    label: &str,
    num_envs: usize,
    t: &crate::bench::TrainThroughput,
    env_rate: f64,
) {
    println!(
        "{label}: {num_envs} envs, {} iterations after the first: {:.0} env steps/s wall with learning, {:.0} % of it stepping envs",
        t.iterations,
        t.steps_per_sec(),
        100.0 * t.env_fraction()
    );
    println!("training / env-only = {:.2}x", t.steps_per_sec() / env_rate);
}

fn train_cmd(registry: &Registry, backend: Backend, args: TrainArgs) -> Result<(), ZooError> {
    crate::signals::stop_training_on_signals()?;
    let ranks = crate::backend::ranks()?;
    let (summary, out) = crate::run::train(registry, &backend.device(), &args.request(), &ranks)?;
    if ranks.rank() > 0 {
        return Ok(());
    }
    println!(
        "trained {} on {} (seed {}): {} env steps in {:.1} s; eval over {} episodes: return {:.2} ± {:.2}",
        summary.algo,
        summary.env,
        summary.seed,
        summary.env_steps,
        summary.wall_s,
        summary.eval_episodes,
        summary.eval_return_mean,
        summary.eval_return_std
    );
    println!("run directory: {}", out.display());
    Ok(())
}

fn pbt_cmd(registry: &Registry, backend: Backend, args: PbtArgs) -> Result<(), ZooError> {
    if let Some(dir) = &args.report {
        let (table, files) = crate::pbt::report(dir)?;
        print!("{table}");
        for f in files {
            println!("wrote {}", f.display());
        }
        return Ok(());
    }
    let population = args.population.unwrap_or_default();
    let mut member_sets: std::collections::BTreeMap<usize, Vec<String>> = Default::default();
    for m in &args.member_sets {
        let (k, set) = crate::pbt::parse_member_set(m)?;
        member_sets.entry(k).or_default().push(set);
    }
    let spec = crate::pbt::PopulationSpec {
        algo: args.algo.clone().unwrap_or_default(),
        env: args.env.clone().unwrap_or_default(),
        population,
        workers: args.workers.unwrap_or(population).max(1),
        workspace: args.workspace.clone().unwrap_or_default(),
        steps: args.steps,
        config: args.config.clone(),
        sets: args.sets.clone(),
        member_sets,
        seed: args.seed,
        max_restarts: args.max_restarts,
        exe: None,
        quiet: args.quiet,
        progress: progress_every(args.progress_s)?,
    };
    // Check every member's command line here (bad keys exit with code 2 before anything starts).
    let device = backend.device();
    for k in 0..population {
        let argv = std::iter::once(OsString::from("zoo"))
            .chain(crate::pbt::member_args(&spec, k))
            .chain([OsString::from("--quiet")]);
        let cli = Cli::try_parse_from(argv).map_err(|e| {
            ZooError::Config(ConfigError::Invalid {
                key: format!("member {k}"),
                reason: e.to_string(),
            })
        })?;
        if let Command::Train(t) = cli.command {
            let r = crate::run::resolve_train(registry, &device, &t.request())?;
            let key = format!("member {k}: train.num_envs");
            let (envs, purpose) = (r.settings.num_envs, crate::memory::Purpose::Training);
            crate::memory::check(registry, &device, &r.config, envs, &key, purpose)?;
        }
    }
    // Members stop after a checkpoint on SIGTERM / SIGINT to the supervisor (passed on to them).
    crate::signals::stop_training_on_signals()?;
    let outcome = crate::pbt::run_population(&spec)?;
    let (table, _) = crate::pbt::report(&spec.workspace)?;
    print!("{table}");
    let restarts: u32 = outcome.iter().map(|o| o.restarts).sum();
    println!(
        "population of {population} finished ({restarts} restarts); workspace {}",
        spec.workspace.display()
    );
    Ok(())
}

/// `zoo pbt --progress-s`: a period, or `None` for 0 (no progress lines).
fn progress_every(secs: f64) -> Result<Option<std::time::Duration>, ZooError> {
    if secs == 0.0 {
        Ok(None)
    } else if secs > 0.0 && secs < 1e9 {
        Ok(Some(std::time::Duration::from_secs_f64(secs)))
    } else {
        Err(ZooError::Config(ConfigError::Invalid {
            key: "--progress-s".into(),
            reason: format!("{secs}: give a number of seconds, 0 (no progress lines) or more"),
        }))
    }
}

fn eval_table(r: &zoo_core::run::EvalReport) -> String {
    let min = r.returns.iter().cloned().fold(f64::INFINITY, f64::min);
    let max = r.returns.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
    let mut s = format!(
        "{:<22} {:>12}\n{:<22} {:>12}\n{:<22} {:>12.3}\n{:<22} {:>12.3}\n{:<22} {:>12.3}\n{:<22} {:>12.3}\n{:<22} {:>12.1}\n",
        "metric",
        "value",
        "episodes",
        r.episodes,
        "return_mean",
        r.return_mean,
        "return_std",
        r.return_std,
        "return_min",
        min,
        "return_max",
        max,
        "length_mean (steps)",
        r.length_mean
    );
    for (k, v) in &r.info_mean {
        s.push_str(&format!("{k:<22} {v:>12.3}\n"));
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;
    use zoo_core::Space;

    #[test]
    fn bounds_group_equal_runs_of_dimensions() {
        let b = Space::Box {
            low: vec![-1.0, -1.0, -8.0, 0.0, 0.0, 0.0],
            high: vec![1.0, 1.0, 8.0, 1.5, 1.5, 2.0],
        };
        assert_eq!(
            bounds(&b),
            "[0..2) in [-1, 1], [2] in [-8, 8], [3..5) in [0, 1.5], [5] in [0, 2]"
        );
        assert_eq!(bounds(&Space::unbounded(4)), "[0..4) in [-inf, inf]");
        let wide = Space::uniform_box(1, f32::MIN, f32::MAX);
        assert_eq!(bounds(&wide), "[0] in [-3.4028235e38, 3.4028235e38]");
        assert_eq!(bounds(&Space::Discrete(5)), "{0, ..., 4}");
        assert_eq!(bounds(&Space::unbounded(0)), "none (0 dimensions)");
    }
}

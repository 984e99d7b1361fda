//! A comparison spec (`assets/experiments/*.toml`): its tables, where each of its runs lives, and
//! whether a run is trained and evaluated (read from the files). Shared by `zoo compare`
//! ([`super::compare`]), its Slurm launcher ([`super::slurm`]) and the report ([`super::report`]).

use super::eval::{self, EpisodeRecord, NoiseEval};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use zoo_core::checkpoint::read_json;
use zoo_core::run::Summary;
use zoo_core::{ConfigError, ZooError};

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
    /// Where the runs and evaluations run: `local` (this process and its children, see
    /// `workers`) or `slurm` (submitted as Slurm jobs, see [`SlurmSettings`]; `zoo compare
    /// --slurm` chooses it too).
    #[serde(default)]
    pub launcher: Launcher,
    /// The `[compare.slurm]` table: how the jobs are submitted when the launcher is `slurm`.
    #[serde(default)]
    pub slurm: SlurmSettings,
}

/// `[compare] launcher`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Launcher {
    /// Train and evaluate here (`[compare] workers` at a time).
    #[default]
    Local,
    /// Submit every run, evaluation and the report as Slurm jobs ([`super::slurm`]).
    Slurm,
}

/// The `[compare.slurm]` table.
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SlurmSettings {
    /// `sbatch` options given to every job, e.g. `["--partition=cpu", "--time=24:00:00",
    /// "--mem=8G"]`; they come after zoo's own (`--requeue`, `--signal`, `--cpus-per-task`, ...)
    /// and so override them. `zoo compare --sbatch-arg=...` adds more after these.
    #[serde(default)]
    pub sbatch_args: Vec<String>,
    /// The `zoo` binary the jobs run, at a path every node sees (default: the binary that
    /// submits).
    #[serde(default)]
    pub zoo: Option<PathBuf>,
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
pub(crate) fn read_spec(path: &Path) -> Result<String, ZooError> {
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
pub(crate) fn member_sets(spec: &Spec, arm: &Arm) -> Vec<String> {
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
pub(crate) fn population_finished(ws: &Path, p: &PbtArm) -> bool {
    (0..p.population).all(|k| {
        zoo_core::pbt::member_run_dir(ws, k)
            .join("summary.json")
            .exists()
    })
}
/// Whether `dir` holds an evaluation with this spec's episodes, seed and noise scales.
pub(crate) fn evaluated(dir: &Path, c: &Settings) -> Result<bool, ZooError> {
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

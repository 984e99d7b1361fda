//! Population-based training with DexPBT's decentralised rule (Petrenko et al., 2023; MISSION.md
//! §11): no coordinator, only a shared workspace folder.
//!
//! Every member is an ordinary training run (`zoo train --pbt-workspace DIR --pbt-member K`).
//! Every `interval_steps` env steps it writes a [`Record`] (objective, hyperparameters, env steps,
//! a checkpoint) into `DIR/K/`, reads the other members' latest records at the same or a lower PBT
//! iteration, and applies [`decide`] then [`mutate`] to itself. Everything written is atomic
//! (temporary name + rename), so any member may be killed at any moment, and a record that is
//! missing, unreadable or points at a vanished checkpoint is skipped with a warning.
//!
//! Workspace layout (`K` = member number):
//!
//! ```text
//! DIR/K/run/                  the member's run directory (config, metrics, checkpoints; restart = resume)
//! DIR/K/records/NNNNNN.json   one Record per PBT iteration NNNNNN (= env steps / interval_steps)
//! DIR/K/checkpoints/iter-NNNNNN/algo/   the algorithm state each record points at (newest few kept)
//! DIR/K/history.jsonl         one line per replacement or mutation (rewritten atomically)
//! DIR/K/incoming/             a private copy of a leader's checkpoint while it is being loaded
//! ```
//!
//! The pure rule ([`decide`], [`mutate`], [`mutate_value`]) is separate from the file handling
//! ([`PbtMember`], the [`TrainHook`] the trainer calls), and unit-tested on synthetic populations.

use crate::algo::Algorithm;
use crate::checkpoint::{CheckpointDir, read_json, write_atomic, write_json};
use crate::config::{Config, ConfigError, table_of};
use crate::env::EnvSpec;
use crate::error::{Result, ZooError};
use crate::registry::Registry;
use crate::rng::{Rng, rng_for};
use crate::run::{HookContext, TrainHook};
use rand::Rng as _;
use serde::{Deserialize, Serialize};
use std::collections::{BTreeMap, VecDeque};
use std::path::{Path, PathBuf};

/// How one hyperparameter mutates.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Rule {
    /// Multiply or divide (probability 1/2 each) by `U(change_min, change_max)`.
    Scale,
    /// The same on `1 - x` with `U(discount_change_min, discount_change_max)` (for gamma, lambda).
    Discount,
    /// Add or subtract 1 (probability 1/2 each); for integers such as mini-epochs.
    Step,
    /// Never mutated.
    Off,
}

/// The rule and bounds of one mutable hyperparameter (`[pbt.mutate.<name>]`).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MutationRule {
    /// How it mutates (`scale`, `discount`, `step` or `off`).
    pub rule: Rule,
    /// Lower bound, applied after mutating.
    pub min: f64,
    /// Upper bound, applied after mutating.
    pub max: f64,
}

impl MutationRule {
    /// The default rule for a hyperparameter name: `gamma` and `gae_lambda` by the discount rule
    /// in [0, 1]; `clip` scaled within [0.01, 0.3]; `epochs` and `critic_epochs` stepped within
    /// [1, 8]; anything else scaled, kept >= 0.
    #[must_use]
    pub fn default_for(name: &str) -> Self {
        let (rule, min, max) = match name {
            "gamma" | "gae_lambda" => (Rule::Discount, 0.0, 1.0),
            "clip" => (Rule::Scale, 0.01, 0.3),
            "epochs" | "critic_epochs" => (Rule::Step, 1.0, 8.0),
            _ => (Rule::Scale, 0.0, 1e30),
        };
        Self { rule, min, max }
    }
}

/// The `[pbt]` section. Defaults: DexPBT's (`pbt_default.yaml`) and MISSION.md §11.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PbtConfig {
    /// Number of members (0: the number of member folders found in the workspace).
    pub population: usize,
    /// Env steps between PBT iterations (a member's PBT iteration is `env_steps / interval_steps`).
    pub interval_steps: u64,
    /// A member is touched only after this many env steps since its start or its last
    /// replacement/mutation (DexPBT `start_after`: time to show what its new settings do).
    pub start_after_steps: u64,
    /// No member is touched before it has trained this many env steps in all (DexPBT `initial_delay`).
    pub initial_delay_steps: u64,
    /// Fraction of the population (rounded up) that may be replaced: the worst-ranked members.
    pub bottom_fraction: f64,
    /// Fraction of the population (rounded up) that replacements are drawn from: the best-ranked.
    pub top_fraction: f64,
    /// Replace only if the leader beats the member by more than this many standard deviations of
    /// the population's objectives ...
    pub std_threshold: f64,
    /// ... and by more than this fraction of the leader's objective (absolute value).
    pub relative_threshold: f64,
    /// Fraction of the worst objectives (rounded down) left out of the standard deviation, so a
    /// crashed member or two do not inflate it (DexPBT: 0.2).
    pub std_outlier_fraction: f64,
    /// Probability that a replaced member takes the leader's hyperparameters (else keeps its own);
    /// they are mutated after that either way.
    pub inherit_probability: f64,
    /// Probability that each mutable hyperparameter mutates.
    pub mutation_probability: f64,
    /// Lower end of the `scale` factor.
    pub change_min: f64,
    /// Upper end of the `scale` factor.
    pub change_max: f64,
    /// Lower end of the `discount` factor (on `1 - x`).
    pub discount_change_min: f64,
    /// Upper end of the `discount` factor.
    pub discount_change_max: f64,
    /// What is maximised: `auto` (the `success` info scalar if the env has one, as bimanual-catch,
    /// else the mean episode return), `return`, or `info:<name>` (an info scalar of the env).
    /// Mutating reward weights or alpha makes the return a moving target: use a true objective.
    pub objective: String,
    /// The objective is the mean over this member's last this-many finished episodes.
    pub objective_episodes: usize,
    /// A member takes part only once it has at least this many episodes since its last change.
    pub min_episodes: usize,
    /// Mutate each member's hyperparameters once at its very start (DexPBT does), for diversity.
    pub mutate_at_start: bool,
    /// PBT checkpoints kept per member (others may be reading older ones: keep a few).
    pub keep_checkpoints: usize,
    /// The mutable hyperparameters: name -> rule and bounds. The defaults list every
    /// hyperparameter the algorithm exposes ([`Algorithm::hyperparams`]) with
    /// [`MutationRule::default_for`]; `rule = "off"` freezes one.
    pub mutate: BTreeMap<String, MutationRule>,
}

impl Default for PbtConfig {
    fn default() -> Self {
        Self {
            population: 0,
            interval_steps: 10_000_000,
            start_after_steps: 10_000_000,
            initial_delay_steps: 20_000_000,
            bottom_fraction: 0.125,
            top_fraction: 0.3,
            std_threshold: 0.5,
            relative_threshold: 0.05,
            std_outlier_fraction: 0.2,
            inherit_probability: 0.5,
            mutation_probability: 0.15,
            change_min: 1.1,
            change_max: 1.5,
            discount_change_min: 1.1,
            discount_change_max: 1.2,
            objective: "auto".into(),
            objective_episodes: 100,
            min_episodes: 10,
            mutate_at_start: true,
            keep_checkpoints: 5,
            mutate: BTreeMap::new(),
        }
    }
}

impl PbtConfig {
    /// The defaults with a mutation rule for each of `names` (an algorithm's hyperparameters).
    #[must_use]
    pub fn for_hyperparams<'a>(names: impl IntoIterator<Item = &'a str>) -> Self {
        Self {
            mutate: names
                .into_iter()
                .map(|n| (n.to_string(), MutationRule::default_for(n)))
                .collect(),
            ..Self::default()
        }
    }

    /// Checks ranges and that every mutable key is one of `known` (the algorithm's
    /// hyperparameters), naming the key at fault.
    pub fn validate(&self, algo: &str, known: &[(String, f64)]) -> Result<(), ConfigError> {
        let bad = |key: &str, reason: String| {
            Err(ConfigError::Invalid {
                key: format!("pbt.{key}"),
                reason,
            })
        };
        for (key, v) in [
            ("bottom_fraction", self.bottom_fraction),
            ("top_fraction", self.top_fraction),
            ("std_outlier_fraction", self.std_outlier_fraction),
            ("inherit_probability", self.inherit_probability),
            ("mutation_probability", self.mutation_probability),
        ] {
            if !(0.0..=1.0).contains(&v) {
                return bad(key, format!("{v} must lie in [0, 1]"));
            }
        }
        if self.interval_steps == 0 {
            return bad("interval_steps", "must be at least 1".into());
        }
        if self.keep_checkpoints == 0 {
            return bad("keep_checkpoints", "must be at least 1".into());
        }
        for (key, lo, hi) in [
            ("change_min", self.change_min, self.change_max),
            (
                "discount_change_min",
                self.discount_change_min,
                self.discount_change_max,
            ),
        ] {
            if !(lo >= 1.0 && hi >= lo && hi.is_finite()) {
                return bad(key, format!("needs 1 <= min <= max < inf (got {lo}, {hi})"));
            }
        }
        Objective::parse(&self.objective).map_err(|reason| ConfigError::Invalid {
            key: "pbt.objective".into(),
            reason,
        })?;
        for (name, r) in &self.mutate {
            if r.rule == Rule::Off {
                continue;
            }
            if !known.iter().any(|(k, _)| k == name) {
                return bad(
                    &format!("mutate.{name}"),
                    format!(
                        "`{algo}` has no hyperparameter `{name}`; its hyperparameters: {}",
                        known
                            .iter()
                            .map(|(k, _)| k.as_str())
                            .collect::<Vec<_>>()
                            .join(", ")
                    ),
                );
            }
            if r.min.is_nan() || r.max.is_nan() || r.min > r.max {
                return bad(
                    &format!("mutate.{name}"),
                    format!("min {} must be <= max {}", r.min, r.max),
                );
            }
        }
        Ok(())
    }
}

/// What a member maximises (see [`PbtConfig::objective`]).
#[derive(Clone, Debug, PartialEq)]
pub enum Objective {
    /// The env's `success` info scalar if it has one, else the return.
    Auto,
    /// Mean episode return (averaged over agents).
    Return,
    /// An info scalar by name.
    Info(String),
}

impl Objective {
    /// Parses `auto`, `return` or `info:<name>`.
    pub fn parse(s: &str) -> std::result::Result<Self, String> {
        match s {
            "auto" => Ok(Self::Auto),
            "return" => Ok(Self::Return),
            _ => match s.strip_prefix("info:") {
                Some(name) if !name.is_empty() => Ok(Self::Info(name.to_string())),
                _ => Err(format!(
                    "`{s}` is not an objective: use \"auto\", \"return\" or \"info:<name>\""
                )),
            },
        }
    }

    /// The index of the info scalar to read for `spec` (`None`: the return).
    pub fn resolve(&self, spec: &EnvSpec) -> std::result::Result<Option<usize>, String> {
        let find = |n: &str| spec.info.iter().position(|i| i.name == n);
        match self {
            Self::Return => Ok(None),
            Self::Auto => Ok(find("success")),
            Self::Info(n) => find(n).map(Some).ok_or_else(|| {
                format!(
                    "env `{}` has no info scalar `{n}`; its info scalars: {}",
                    spec.name,
                    spec.info
                        .iter()
                        .map(|i| i.name.as_str())
                        .collect::<Vec<_>>()
                        .join(", ")
                )
            }),
        }
    }
}

/// What a member publishes every PBT iteration (`DIR/K/records/NNNNNN.json`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Record {
    /// Member number.
    pub member: usize,
    /// PBT iteration (`env_steps / interval_steps`).
    pub iteration: u64,
    /// Env steps the member had trained.
    pub env_steps: u64,
    /// Its objective (mean over its recent episodes).
    pub objective: f64,
    /// Its hyperparameters (all that the algorithm exposes).
    pub hyperparams: BTreeMap<String, f64>,
    /// Its checkpoint folder, relative to the workspace (holds `algo/`).
    pub checkpoint: String,
    /// Replacements by another member's weights so far.
    pub replacements: u32,
    /// Wall-clock time of writing, seconds since the Unix epoch.
    pub time_s: f64,
}

/// The deciding member's own view of itself.
#[derive(Clone, Debug, PartialEq)]
pub struct Me {
    /// Member number.
    pub member: usize,
    /// Its current objective (the one in its record).
    pub objective: f64,
    /// Its best objective since the previous PBT iteration (DexPBT: a member whose best of the
    /// interval reaches the top members' objectives keeps training).
    pub best_objective: f64,
    /// Env steps trained.
    pub env_steps: u64,
    /// Env steps at its start or its last replacement/mutation.
    pub steps_at_change: u64,
}

/// What [`decide`] tells a member to do.
#[derive(Clone, Debug, PartialEq)]
pub enum Decision {
    /// Keep training as it is (the reason, for the log).
    Continue(String),
    /// Take `source`'s weights (`None`: keep its own), the source's hyperparameters if
    /// `inherit` (else its own), then mutate them.
    Evolve {
        /// Member whose checkpoint to load.
        source: Option<usize>,
        /// Whether to take the source's hyperparameters.
        inherit: bool,
        /// Why, for the log.
        reason: String,
    },
}

fn population_std(objectives: &[f64], outlier_fraction: f64) -> f64 {
    let mut v: Vec<f64> = objectives.to_vec();
    v.sort_by(f64::total_cmp);
    let outliers = (outlier_fraction * v.len() as f64).floor() as usize;
    let kept = if v.len() > outliers {
        &v[outliers..]
    } else {
        &v[..]
    };
    let n = kept.len().max(1) as f64;
    let m = kept.iter().sum::<f64>() / n;
    (kept.iter().map(|x| (x - m).powi(2)).sum::<f64>() / n).sqrt()
}

/// DexPBT's exploit decision for member `me` given everyone's latest records (`population[j]`:
/// member `j`'s record at the same or a lower PBT iteration, `None` if missing; `me`'s own
/// record is `population[me.member]`).
///
/// In order: a member with too little experience (fewer than `initial_delay_steps` env steps,
/// or fewer than `start_after_steps` since its last change) continues; members are ranked by
/// objective (missing records last); a member outside the bottom `ceil(bottom_fraction * N)`
/// continues, and so does one whose best objective of the interval reaches the worst of the top
/// `ceil(top_fraction * N)`; with records from at most `max(2, N / 2)` members nothing happens.
/// Otherwise a random top member is drawn: if it beats `me` by more than both
/// `std_threshold x std` (of the objectives without the worst `std_outlier_fraction`) and
/// `relative_threshold x |its objective|`, `me` takes its weights; else `me` keeps its own. Either
/// way it then takes the source's hyperparameters with probability `inherit_probability` and
/// mutates them ([`Decision::Evolve`]).
pub fn decide(me: &Me, population: &[Option<Record>], cfg: &PbtConfig, rng: &mut Rng) -> Decision {
    if me.env_steps < cfg.initial_delay_steps {
        return Decision::Continue(format!(
            "{} env steps trained, fewer than initial_delay_steps {}",
            me.env_steps, cfg.initial_delay_steps
        ));
    }
    let since = me.env_steps.saturating_sub(me.steps_at_change);
    if since < cfg.start_after_steps {
        return Decision::Continue(format!(
            "{since} env steps since its last change, fewer than start_after_steps {}",
            cfg.start_after_steps
        ));
    }
    let n = population.len().max(me.member + 1);
    let objective_of = |j: usize| -> f64 {
        population
            .get(j)
            .and_then(Option::as_ref)
            .map_or(f64::NEG_INFINITY, |r| {
                if r.objective.is_nan() {
                    f64::NEG_INFINITY
                } else {
                    r.objective
                }
            })
    };
    let mut ranked: Vec<usize> = (0..n).collect();
    ranked.sort_by(|&a, &b| objective_of(b).total_cmp(&objective_of(a)).then(a.cmp(&b)));
    let n_top = ((cfg.top_fraction * n as f64).ceil() as usize).clamp(1, n);
    let n_bottom = ((cfg.bottom_fraction * n as f64).ceil() as usize).min(n);
    let top = &ranked[..n_top];
    if !ranked[n - n_bottom..].contains(&me.member) {
        return Decision::Continue(format!(
            "not in the bottom {n_bottom} of {n} (ranking {ranked:?})"
        ));
    }
    let worst_top = top
        .iter()
        .map(|&j| objective_of(j))
        .fold(f64::INFINITY, f64::min);
    if me.best_objective >= worst_top {
        return Decision::Continue(format!(
            "its best objective of the interval {:.4} reaches the top members' {worst_top:.4}",
            me.best_objective
        ));
    }
    let present: Vec<f64> = (0..n).map(objective_of).filter(|o| o.is_finite()).collect();
    if present.len() <= 2.max(n / 2) {
        return Decision::Continue(format!(
            "records from only {} of {n} members",
            present.len()
        ));
    }
    let candidates: Vec<usize> = top
        .iter()
        .copied()
        .filter(|&j| objective_of(j).is_finite())
        .collect();
    let cand = candidates[rng.random_range(0..candidates.len())];
    let cand_obj = objective_of(cand);
    let delta = cand_obj - me.objective;
    let std = population_std(&present, cfg.std_outlier_fraction);
    let (t_std, t_rel) = (
        cfg.std_threshold * std,
        cfg.relative_threshold * cand_obj.abs(),
    );
    let inherit = rng.random::<f64>() < cfg.inherit_probability;
    if cand != me.member && delta > t_std && delta > t_rel {
        Decision::Evolve {
            source: Some(cand),
            inherit,
            reason: format!(
                "member {cand} ({cand_obj:.4}) beats it ({:.4}) by {delta:.4} > {t_std:.4} (std) and > {t_rel:.4} (relative)",
                me.objective
            ),
        }
    } else {
        Decision::Evolve {
            source: None,
            inherit,
            reason: format!(
                "in the bottom, but member {cand} ({cand_obj:.4}) leads by only {delta:.4} (thresholds {t_std:.4}, {t_rel:.4}): keeps its weights, mutates"
            ),
        }
    }
}

/// One hyperparameter change.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Mutation {
    /// Hyperparameter name.
    pub key: String,
    /// Value before.
    pub from: f64,
    /// Value after.
    pub to: f64,
}

/// Mutates one value by `rule` (see [`Rule`]), then clamps it to the rule's bounds.
pub fn mutate_value(x: f64, rule: &MutationRule, cfg: &PbtConfig, rng: &mut Rng) -> f64 {
    let scale = |x: f64, lo: f64, hi: f64, rng: &mut Rng| {
        let f = if hi > lo {
            rng.random_range(lo..hi)
        } else {
            lo
        };
        if rng.random::<f64>() < 0.5 {
            x / f
        } else {
            x * f
        }
    };
    let v = match rule.rule {
        Rule::Off => return x,
        Rule::Scale => scale(x, cfg.change_min, cfg.change_max, rng),
        Rule::Discount => {
            1.0 - scale(
                1.0 - x,
                cfg.discount_change_min,
                cfg.discount_change_max,
                rng,
            )
        }
        Rule::Step => {
            if rng.random::<f64>() < 0.5 {
                x.round() + 1.0
            } else {
                x.round() - 1.0
            }
        }
    };
    v.clamp(rule.min, rule.max)
}

/// Mutates each hyperparameter of `hyperparams` that has a rule in `cfg.mutate` with probability
/// `cfg.mutation_probability` (in key order, so the result is reproducible from the generator).
/// Returns the new values and the changes made (a draw that leaves a value as it was, such as
/// scaling 0 or pushing a value against its bound, is not listed).
pub fn mutate(
    hyperparams: &BTreeMap<String, f64>,
    cfg: &PbtConfig,
    rng: &mut Rng,
) -> (BTreeMap<String, f64>, Vec<Mutation>) {
    let mut out = hyperparams.clone();
    let mut changes = Vec::new();
    for (key, &x) in hyperparams {
        let Some(rule) = cfg.mutate.get(key).filter(|r| r.rule != Rule::Off) else {
            continue;
        };
        if rng.random::<f64>() >= cfg.mutation_probability {
            continue;
        }
        let to = mutate_value(x, rule, cfg, rng);
        if to == x {
            continue; // e.g. 0 scaled, or a value clamped at its bound: nothing changed
        }
        out.insert(key.clone(), to);
        changes.push(Mutation {
            key: key.clone(),
            from: x,
            to,
        });
    }
    (out, changes)
}

// ---------------------------------------------------------------------------------------------
// The workspace.

/// Folder of member `k` in `workspace`.
#[must_use]
pub fn member_dir(workspace: &Path, k: usize) -> PathBuf {
    workspace.join(k.to_string())
}

/// The run directory of member `k` (`DIR/K/run`).
#[must_use]
pub fn member_run_dir(workspace: &Path, k: usize) -> PathBuf {
    member_dir(workspace, k).join("run")
}

fn records_dir(workspace: &Path, k: usize) -> PathBuf {
    member_dir(workspace, k).join("records")
}

/// Member numbers with a folder in `workspace`, sorted.
#[must_use]
pub fn members_in(workspace: &Path) -> Vec<usize> {
    let mut v: Vec<usize> = std::fs::read_dir(workspace)
        .map(|rd| {
            rd.filter_map(|e| e.ok())
                .filter(|e| e.path().is_dir())
                .filter_map(|e| e.file_name().to_str()?.parse().ok())
                .collect()
        })
        .unwrap_or_default();
    v.sort_unstable();
    v
}

/// The PBT iterations member `k` has record files for, newest first (temporary files ignored).
fn record_iterations(workspace: &Path, k: usize) -> Vec<u64> {
    let mut v: Vec<u64> = std::fs::read_dir(records_dir(workspace, k))
        .map(|rd| {
            rd.filter_map(|e| e.ok())
                .filter_map(|e| {
                    let name = e.file_name().to_str()?.to_string();
                    name.strip_suffix(".json")?.parse().ok()
                })
                .collect()
        })
        .unwrap_or_default();
    v.sort_unstable_by(|a, b| b.cmp(a));
    v
}

fn record_path(workspace: &Path, k: usize, iteration: u64) -> PathBuf {
    records_dir(workspace, k).join(format!("{iteration:06}.json"))
}

/// Writes `record` atomically as `DIR/K/records/NNNNNN.json`.
pub fn write_record(workspace: &Path, record: &Record) -> Result<()> {
    write_json(
        &record_path(workspace, record.member, record.iteration),
        record,
    )
}

/// Reads one record file, checking it belongs where it lies.
fn read_record(workspace: &Path, k: usize, iteration: u64) -> std::result::Result<Record, String> {
    let path = record_path(workspace, k, iteration);
    let r: Record = read_json(&path).map_err(|e| e.to_string())?;
    if r.member != k || r.iteration != iteration {
        return Err(format!(
            "{}: says member {} iteration {}, but lies at member {k} iteration {iteration}",
            path.display(),
            r.member,
            r.iteration
        ));
    }
    Ok(r)
}

/// Member `k`'s newest readable record at PBT iteration `<= max_iteration`. Unreadable record
/// files are skipped; each one skipped adds a line to `warnings`.
pub fn latest_record(
    workspace: &Path,
    k: usize,
    max_iteration: u64,
    warnings: &mut Vec<String>,
) -> Option<Record> {
    for it in record_iterations(workspace, k) {
        if it > max_iteration {
            continue;
        }
        match read_record(workspace, k, it) {
            Ok(r) => return Some(r),
            Err(e) => warnings.push(format!("skipping a record of member {k}: {e}")),
        }
    }
    None
}

/// All readable records of member `k`, oldest first (for reports); unreadable ones add warnings.
pub fn all_records(workspace: &Path, k: usize, warnings: &mut Vec<String>) -> Vec<Record> {
    let mut its = record_iterations(workspace, k);
    its.reverse();
    its.into_iter()
        .filter_map(|it| match read_record(workspace, k, it) {
            Ok(r) => Some(r),
            Err(e) => {
                warnings.push(format!("skipping a record of member {k}: {e}"));
                None
            }
        })
        .collect()
}

/// One line of `DIR/K/history.jsonl`: a replacement or a mutation.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Event {
    /// PBT iteration.
    pub iteration: u64,
    /// Env steps of the member.
    pub env_steps: u64,
    /// `start` (initial mutation), `replaced` (took another member's weights) or `mutated`.
    pub kind: String,
    /// The member whose weights it took.
    pub source: Option<usize>,
    /// Its objective before (none for the start mutation).
    pub objective: Option<f64>,
    /// The source's objective.
    pub source_objective: Option<f64>,
    /// Whether it took the source's hyperparameters.
    pub inherited: bool,
    /// The hyperparameter changes.
    pub mutations: Vec<Mutation>,
}

/// Reads member `k`'s history (replacements and mutations), oldest first.
pub fn read_history(workspace: &Path, k: usize) -> Result<Vec<Event>> {
    let path = member_dir(workspace, k).join("history.jsonl");
    if !path.exists() {
        return Ok(Vec::new());
    }
    let text = std::fs::read_to_string(&path).map_err(|e| ZooError::Checkpoint {
        path: path.clone(),
        reason: e.to_string(),
    })?;
    text.lines()
        .filter(|l| !l.trim().is_empty())
        .map(|l| {
            serde_json::from_str(l).map_err(|e| ZooError::Checkpoint {
                path: path.clone(),
                reason: format!("malformed line: {e}"),
            })
        })
        .collect()
}

/// Adds the default `[pbt]` section for the configured algorithm to `config` (if it has none):
/// builds the algorithm once to list its hyperparameters, each with
/// [`MutationRule::default_for`].
pub fn add_default_section(
    registry: &Registry,
    device: &burn::tensor::Device,
    config: &mut Config,
) -> Result<()> {
    if config.table.contains_key("pbt") {
        return Ok(());
    }
    let envs = crate::run::build_envs(registry, config, 1, false)?;
    let algo = crate::run::build_algo(registry, config, device, &envs)?;
    let hp = algo.hyperparams();
    let cfg = PbtConfig::for_hyperparams(hp.iter().map(|(k, _)| k.as_str()));
    config
        .table
        .insert("pbt".into(), toml::Value::Table(table_of(&cfg)));
    Ok(())
}

// ---------------------------------------------------------------------------------------------
// The member hook.

/// The member's PBT state, saved in every run checkpoint (`pbt.json`) so a restart continues it.
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
struct MemberState {
    /// Last PBT iteration done (0: none).
    last_iteration: u64,
    /// Env steps at the start or the last change.
    steps_at_change: u64,
    /// Objective values of the recent episodes since the last change.
    window: VecDeque<f64>,
    /// Best windowed objective since the last PBT iteration.
    best: Option<f64>,
    /// Replacements so far.
    replacements: u32,
    /// Replacements and mutations.
    history: Vec<Event>,
    /// Whether the start mutation was done.
    started: bool,
}

/// The [`TrainHook`] that makes a run a PBT member (`zoo train --pbt-workspace DIR --pbt-member K`).
pub struct PbtMember {
    cfg: PbtConfig,
    workspace: PathBuf,
    member: usize,
    seed: u64,
    algo_name: String,
    info: Option<usize>,
    state: MemberState,
    quiet: bool,
}

impl PbtMember {
    /// Member `member` of the population in `workspace`, with `config`'s `[pbt]` section; `seed`
    /// is the run's seed (the member's decisions derive from it).
    pub fn new(config: &Config, workspace: &Path, member: usize, quiet: bool) -> Result<Self> {
        let cfg: PbtConfig = config.typed("pbt")?;
        let train: crate::run::TrainSettings = config.typed("train")?;
        Ok(Self {
            cfg,
            workspace: workspace.to_path_buf(),
            member,
            seed: train.seed,
            algo_name: train.algo,
            info: None,
            state: MemberState::default(),
            quiet,
        })
    }

    fn log(&self, msg: &str) {
        if !self.quiet {
            eprintln!("pbt member {}: {msg}", self.member);
        }
    }

    fn warn(&self, msg: &str) {
        eprintln!("warning: pbt member {}: {msg}", self.member);
    }

    fn population_size(&self) -> usize {
        if self.cfg.population > 0 {
            self.cfg.population
        } else {
            members_in(&self.workspace)
                .last()
                .map_or(0, |m| m + 1)
                .max(self.member + 1)
        }
    }

    fn hyper_map(algo: &dyn Algorithm) -> BTreeMap<String, f64> {
        algo.hyperparams().into_iter().collect()
    }

    fn apply(&self, algo: &mut dyn Algorithm, hp: &BTreeMap<String, f64>) -> Result<()> {
        for (k, v) in hp {
            algo.set_hyperparam(k, *v).map_err(|e| {
                ZooError::Other(format!(
                    "pbt member {}: setting `{k}` of `{}` to {v}: {e}",
                    self.member, self.algo_name
                ))
            })?;
        }
        Ok(())
    }

    fn write_history(&self) -> Result<()> {
        let mut text = String::new();
        for e in &self.state.history {
            text.push_str(&serde_json::to_string(e).map_err(|e| ZooError::Other(e.to_string()))?);
            text.push('\n');
        }
        write_atomic(
            &member_dir(&self.workspace, self.member).join("history.jsonl"),
            text.as_bytes(),
        )
    }

    /// Copies `source`'s checkpoint into this member's `incoming/` and loads it; on any failure
    /// the algorithm is restored from `own` and the failure returned.
    fn load_from(&self, algo: &mut dyn Algorithm, source: &Record, own: &Path) -> Result<()> {
        let src = self.workspace.join(&source.checkpoint).join("algo");
        let dst = member_dir(&self.workspace, self.member).join("incoming");
        if dst.exists() {
            std::fs::remove_dir_all(&dst).map_err(|e| ZooError::io(&dst, e))?;
        }
        crate::checkpoint::copy_dir(&src, &dst.join("algo")).map_err(|e| ZooError::Checkpoint {
            path: src.clone(),
            reason: format!("cannot copy the checkpoint (vanished?): {e}"),
        })?;
        if let Err(e) = algo.load(&dst.join("algo")) {
            algo.load(own)?;
            return Err(e);
        }
        Ok(())
    }

    fn pbt_step(&mut self, algo: &mut dyn Algorithm, iteration: u64, env_steps: u64) -> Result<()> {
        let objective = mean(&self.state.window);
        let best = self.state.best.unwrap_or(objective).max(objective);
        let hp = Self::hyper_map(algo);
        let ckpts = CheckpointDir {
            root: member_dir(&self.workspace, self.member).join("checkpoints"),
        };
        let name = format!("iter-{iteration:06}");
        let own = ckpts.commit(&name, self.cfg.keep_checkpoints, |d| {
            algo.save(&d.join("algo"))
        })?;
        let record = Record {
            member: self.member,
            iteration,
            env_steps,
            objective,
            hyperparams: hp.clone(),
            checkpoint: format!("{}/checkpoints/{name}", self.member),
            replacements: self.state.replacements,
            time_s: std::time::SystemTime::now()
                .duration_since(std::time::UNIX_EPOCH)
                .map_or(0.0, |d| d.as_secs_f64()),
        };
        write_record(&self.workspace, &record)?;
        let n = self.population_size();
        let mut warnings = Vec::new();
        let population: Vec<Option<Record>> = (0..n)
            .map(|j| {
                if j == self.member {
                    Some(record.clone())
                } else {
                    latest_record(&self.workspace, j, iteration, &mut warnings)
                }
            })
            .collect();
        for w in &warnings {
            self.warn(w);
        }
        let me = Me {
            member: self.member,
            objective,
            best_objective: best,
            env_steps,
            steps_at_change: self.state.steps_at_change,
        };
        let mut rng = rng_for(self.seed, "pbt", iteration);
        let decision = decide(&me, &population, &self.cfg, &mut rng);
        let (source, inherit, reason) = match decision {
            Decision::Continue(reason) => {
                self.log(&format!(
                    "iteration {iteration} ({env_steps} steps, objective {objective:.4}): continues: {reason}"
                ));
                return Ok(());
            }
            Decision::Evolve {
                source,
                inherit,
                reason,
            } => (source, inherit, reason),
        };
        let src_record = source.and_then(|j| population[j].clone());
        let mut base = hp.clone();
        if let Some(src) = &src_record {
            if let Err(e) = self.load_from(algo, src, &own.join("algo")) {
                self.warn(&format!(
                    "not replaced by member {}: {e}; continues unchanged",
                    src.member
                ));
                return Ok(());
            }
            if inherit {
                for (k, v) in &src.hyperparams {
                    if base.contains_key(k) {
                        base.insert(k.clone(), *v);
                    }
                }
            }
        }
        let (new, mutations) = mutate(&base, &self.cfg, &mut rng);
        self.apply(algo, &new)?;
        let kind = if src_record.is_some() {
            self.state.replacements += 1;
            "replaced"
        } else {
            "mutated"
        };
        self.log(&format!(
            "iteration {iteration} ({env_steps} steps, objective {objective:.4}): {kind}: {reason}; hyperparameters {} ({}), mutations {mutations:?}",
            if inherit && src_record.is_some() { "inherited" } else { "kept" },
            fmt_map(&new)
        ));
        self.state.history.push(Event {
            iteration,
            env_steps,
            kind: kind.into(),
            source: src_record.as_ref().map(|r| r.member),
            objective: Some(objective),
            source_objective: src_record.as_ref().map(|r| r.objective),
            inherited: inherit && src_record.is_some(),
            mutations,
        });
        self.state.steps_at_change = env_steps;
        self.state.window.clear();
        self.write_history()
    }
}

fn fmt_map(m: &BTreeMap<String, f64>) -> String {
    m.iter()
        .map(|(k, v)| format!("{k}={v:.4e}"))
        .collect::<Vec<_>>()
        .join(", ")
}

fn mean(v: &VecDeque<f64>) -> f64 {
    if v.is_empty() {
        f64::NAN
    } else {
        v.iter().sum::<f64>() / v.len() as f64
    }
}

impl TrainHook for PbtMember {
    fn start(
        &mut self,
        algo: &mut dyn Algorithm,
        spec: &EnvSpec,
        resumed_from: Option<&Path>,
    ) -> Result<()> {
        let known = algo.hyperparams();
        self.cfg.validate(&self.algo_name, &known)?;
        let objective = Objective::parse(&self.cfg.objective).map_err(|reason| {
            ZooError::Config(ConfigError::Invalid {
                key: "pbt.objective".into(),
                reason,
            })
        })?;
        self.info = objective.resolve(spec).map_err(|reason| {
            ZooError::Config(ConfigError::Invalid {
                key: "pbt.objective".into(),
                reason,
            })
        })?;
        std::fs::create_dir_all(records_dir(&self.workspace, self.member))
            .map_err(|e| ZooError::io(&self.workspace, e))?;
        if let Some(dir) = resumed_from {
            let p = dir.join("pbt.json");
            if p.exists() {
                self.state = read_json(&p)?;
                self.log(&format!(
                    "resumed at PBT iteration {} ({} events in its history)",
                    self.state.last_iteration,
                    self.state.history.len()
                ));
                return self.write_history();
            }
        }
        if self.cfg.mutate_at_start && !self.state.started {
            let mut rng = rng_for(self.seed, "pbt-start", 0);
            let (new, mutations) = mutate(&Self::hyper_map(algo), &self.cfg, &mut rng);
            self.apply(algo, &new)?;
            if !mutations.is_empty() {
                self.log(&format!("start mutation: {mutations:?}"));
                self.state.history.push(Event {
                    iteration: 0,
                    env_steps: 0,
                    kind: "start".into(),
                    source: None,
                    objective: None,
                    source_objective: None,
                    inherited: false,
                    mutations,
                });
            }
        }
        self.state.started = true;
        self.write_history()
    }

    fn after_iteration(&mut self, ctx: HookContext<'_>) -> Result<bool> {
        for ep in ctx.episodes {
            let v = match self.info {
                Some(i) => f64::from(ep.info[i]),
                None => {
                    ep.returns.iter().map(|r| f64::from(*r)).sum::<f64>()
                        / ep.returns.len().max(1) as f64
                }
            };
            self.state.window.push_back(v);
            if self.state.window.len() > self.cfg.objective_episodes.max(1) {
                self.state.window.pop_front();
            }
        }
        let known = self.state.window.len() >= self.cfg.min_episodes.max(1);
        if known {
            let m = mean(&self.state.window);
            self.state.best = Some(self.state.best.map_or(m, |b| b.max(m)));
        }
        let iteration = ctx.env_steps / self.cfg.interval_steps;
        if iteration <= self.state.last_iteration {
            return Ok(false);
        }
        if !known {
            self.log(&format!(
                "PBT iteration {iteration} waits: {} of {} episodes since its last change",
                self.state.window.len(),
                self.cfg.min_episodes
            ));
            return Ok(false);
        }
        self.state.last_iteration = iteration;
        self.pbt_step(ctx.algo, iteration, ctx.env_steps)?;
        self.state.best = None;
        Ok(true)
    }

    fn save(&self, dir: &Path) -> Result<()> {
        write_json(&dir.join("pbt.json"), &self.state)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    fn rec(member: usize, objective: f64) -> Option<Record> {
        Some(Record {
            member,
            iteration: 3,
            env_steps: 3000,
            objective,
            hyperparams: [("lr".to_string(), 1e-3 * (member + 1) as f64)]
                .into_iter()
                .collect(),
            checkpoint: format!("{member}/checkpoints/iter-000003"),
            replacements: 0,
            time_s: 0.0,
        })
    }

    fn cfg() -> PbtConfig {
        PbtConfig {
            start_after_steps: 0,
            initial_delay_steps: 0,
            bottom_fraction: 0.25,
            ..PbtConfig::for_hyperparams(["lr", "gamma", "clip", "epochs"])
        }
    }

    fn me(member: usize, objective: f64) -> Me {
        Me {
            member,
            objective,
            best_objective: objective,
            env_steps: 3000,
            steps_at_change: 0,
        }
    }

    fn rng(seed: u64) -> Rng {
        Rng::seed_from_u64(seed)
    }

    #[test]
    fn crippled_member_is_replaced_by_a_leader() {
        let pop = vec![rec(0, 500.0), rec(1, 480.0), rec(2, 300.0), rec(3, 20.0)];
        for seed in 0..50 {
            match decide(&me(3, 20.0), &pop, &cfg(), &mut rng(seed)) {
                // top ceil(0.3 * 4) = 2: members 0 and 1.
                Decision::Evolve {
                    source: Some(s), ..
                } => assert!(s == 0 || s == 1, "{s}"),
                d => panic!("{d:?}"),
            }
        }
        // Members outside the bottom continue.
        for (m, r) in pop.iter().enumerate().take(3) {
            let o = r.as_ref().unwrap().objective;
            assert!(matches!(
                decide(&me(m, o), &pop, &cfg(), &mut rng(1)),
                Decision::Continue(_)
            ));
        }
    }

    #[test]
    fn std_threshold_blocks_small_gaps() {
        // Bottom 2 of {100, 100, 0, 90}: members 2 and 3. Member 3 trails the leaders by 10; the
        // std of the objectives (no outlier left out: floor(0.2 * 4) = 0) is about 42, so
        // 0.5 std = 21 > 10: it keeps its weights and only mutates.
        let pop = vec![rec(0, 100.0), rec(1, 100.0), rec(2, 0.0), rec(3, 90.0)];
        let c = PbtConfig {
            relative_threshold: 0.0,
            bottom_fraction: 0.5,
            ..cfg()
        };
        let d = decide(&me(3, 90.0), &pop, &c, &mut rng(0));
        assert!(
            matches!(d, Decision::Evolve { source: None, .. }),
            "std blocks: {d:?}"
        );
        // With the std threshold at 0 the same gap replaces it.
        let c = PbtConfig {
            std_threshold: 0.0,
            ..c
        };
        let d = decide(&me(3, 90.0), &pop, &c, &mut rng(0));
        assert!(
            matches!(
                d,
                Decision::Evolve {
                    source: Some(_),
                    ..
                }
            ),
            "{d:?}"
        );
    }

    #[test]
    fn relative_threshold_blocks_small_gaps() {
        // Objectives 1000, 1000, 1000, 960: std ~17, 0.5 std ~ 8.7 < 40 = the gap, but 5% of
        // 1000 = 50 > 40: no replacement.
        let pop = vec![
            rec(0, 1000.0),
            rec(1, 1000.0),
            rec(2, 1000.0),
            rec(3, 960.0),
        ];
        let d = decide(&me(3, 960.0), &pop, &cfg(), &mut rng(0));
        assert!(matches!(d, Decision::Evolve { source: None, .. }), "{d:?}");
        let loose = PbtConfig {
            relative_threshold: 0.03,
            ..cfg()
        };
        let d = decide(&me(3, 960.0), &pop, &loose, &mut rng(0));
        assert!(
            matches!(
                d,
                Decision::Evolve {
                    source: Some(_),
                    ..
                }
            ),
            "{d:?}"
        );
    }

    #[test]
    fn experience_rules() {
        let pop = vec![rec(0, 500.0), rec(1, 480.0), rec(2, 300.0), rec(3, 20.0)];
        let c = PbtConfig {
            start_after_steps: 2000,
            initial_delay_steps: 2500,
            ..cfg()
        };
        let mut m = me(3, 20.0);
        m.env_steps = 2400;
        assert!(
            matches!(decide(&m, &pop, &c, &mut rng(0)), Decision::Continue(r) if r.contains("initial_delay"))
        );
        m.env_steps = 3000;
        m.steps_at_change = 1500; // 1500 since its last change < 2000
        assert!(
            matches!(decide(&m, &pop, &c, &mut rng(0)), Decision::Continue(r) if r.contains("start_after"))
        );
        m.steps_at_change = 1000;
        assert!(matches!(
            decide(&m, &pop, &c, &mut rng(0)),
            Decision::Evolve {
                source: Some(_),
                ..
            }
        ));
        // A member whose best objective of the interval reached the top keeps training.
        m.best_objective = 480.0;
        assert!(matches!(
            decide(&m, &pop, &c, &mut rng(0)),
            Decision::Continue(_)
        ));
    }

    #[test]
    fn missing_records_rank_last_and_too_few_records_do_nothing() {
        // Members 1 and 2 have no record: they are the bottom, so member 3 is not.
        let pop = vec![rec(0, 500.0), None, None, rec(3, 20.0)];
        assert!(matches!(
            decide(&me(3, 20.0), &pop, &cfg(), &mut rng(0)),
            Decision::Continue(_)
        ));
        // 8 members, 4 records (<= max(2, 8 / 2)): nothing happens even to the worst.
        let c = PbtConfig {
            bottom_fraction: 0.6,
            ..cfg()
        };
        let mut pop8 = vec![rec(0, 500.0), rec(1, 490.0), rec(2, 480.0), rec(3, 10.0)];
        pop8.extend([None, None, None, None]);
        assert!(
            matches!(decide(&me(3, 10.0), &pop8, &c, &mut rng(0)), Decision::Continue(r) if r.contains("records"))
        );
        pop8[4] = rec(4, 470.0);
        assert!(matches!(
            decide(&me(3, 10.0), &pop8, &c, &mut rng(0)),
            Decision::Evolve {
                source: Some(_),
                ..
            }
        ));
    }

    #[test]
    fn outliers_are_left_out_of_the_std() {
        // Five members: one crashed at -1e6. With it in, the std is huge and nothing is replaced;
        // DexPBT leaves floor(0.2 * 5) = 1 worst out.
        let pop = vec![
            rec(0, 500.0),
            rec(1, 490.0),
            rec(2, 480.0),
            rec(3, 100.0),
            rec(4, -1e6),
        ];
        let c = PbtConfig {
            bottom_fraction: 0.4, // bottom 2: members 3 and 4
            ..cfg()
        };
        let d = decide(&me(3, 100.0), &pop, &c, &mut rng(0));
        assert!(
            matches!(
                d,
                Decision::Evolve {
                    source: Some(_),
                    ..
                }
            ),
            "{d:?}"
        );
        let c = PbtConfig {
            std_outlier_fraction: 0.0,
            ..c
        };
        let d = decide(&me(3, 100.0), &pop, &c, &mut rng(0));
        assert!(matches!(d, Decision::Evolve { source: None, .. }), "{d:?}");
    }

    #[test]
    fn inheritance_probability_is_one_half() {
        let pop = vec![rec(0, 500.0), rec(1, 480.0), rec(2, 300.0), rec(3, 20.0)];
        let n = 4000;
        let inherited = (0..n)
            .filter(|&s| {
                matches!(
                    decide(&me(3, 20.0), &pop, &cfg(), &mut rng(s)),
                    Decision::Evolve { inherit: true, .. }
                )
            })
            .count();
        // Binomial(4000, 0.5): std 32; 5 std either way.
        assert!((inherited as i64 - 2000).abs() < 160, "{inherited}");
        let never = PbtConfig {
            inherit_probability: 0.0,
            ..cfg()
        };
        assert!((0..200).all(|s| !matches!(
            decide(&me(3, 20.0), &pop, &never, &mut rng(s)),
            Decision::Evolve { inherit: true, .. }
        )));
    }

    #[test]
    fn decisions_are_reproducible_from_the_seed() {
        let pop = vec![rec(0, 500.0), rec(1, 480.0), rec(2, 300.0), rec(3, 20.0)];
        let a = decide(&me(3, 20.0), &pop, &cfg(), &mut rng_for(7, "pbt", 3));
        let b = decide(&me(3, 20.0), &pop, &cfg(), &mut rng_for(7, "pbt", 3));
        assert_eq!(a, b);
    }

    #[test]
    fn scale_rule_multiplies_or_divides_within_the_range() {
        let c = cfg();
        let r = MutationRule::default_for("lr");
        let (mut up, mut down) = (0, 0);
        for s in 0..2000 {
            let v = mutate_value(1.0, &r, &c, &mut rng(s));
            if v > 1.0 {
                assert!((1.1..=1.5).contains(&v), "{v}");
                up += 1;
            } else {
                assert!((1.0 / 1.5..=1.0 / 1.1).contains(&v), "{v}");
                down += 1;
            }
        }
        assert!(up > 850 && down > 850, "{up} {down}");
        // Bounds clamp.
        let tight = MutationRule {
            rule: Rule::Scale,
            min: 0.95,
            max: 1.05,
        };
        for s in 0..200 {
            let v = mutate_value(1.0, &tight, &c, &mut rng(s));
            assert!(v == 0.95 || v == 1.05, "{v}");
        }
    }

    #[test]
    fn discount_rule_scales_one_minus_gamma() {
        let c = cfg();
        let r = MutationRule::default_for("gamma");
        assert_eq!(r.rule, Rule::Discount);
        for s in 0..2000 {
            let g = mutate_value(0.99, &r, &c, &mut rng(s));
            let f = (1.0 - g) / 0.01;
            assert!(
                (1.1 - 1e-9..=1.2 + 1e-9).contains(&f)
                    || (1.0 / 1.2 - 1e-9..=1.0 / 1.1 + 1e-9).contains(&f),
                "gamma {g}: factor {f}"
            );
            assert!(g < 1.0);
        }
        assert_eq!(MutationRule::default_for("gae_lambda").rule, Rule::Discount);
    }

    #[test]
    fn clip_is_clamped_to_its_range() {
        let c = cfg();
        let r = MutationRule::default_for("clip");
        assert_eq!((r.min, r.max), (0.01, 0.3));
        for s in 0..500 {
            let hi = mutate_value(0.28, &r, &c, &mut rng(s));
            let lo = mutate_value(0.011, &r, &c, &mut rng(s));
            assert!((0.01..=0.3).contains(&hi) && (0.01..=0.3).contains(&lo));
        }
        assert!((0..200).any(|s| mutate_value(0.28, &r, &c, &mut rng(s)) == 0.3));
        assert!((0..200).any(|s| mutate_value(0.011, &r, &c, &mut rng(s)) == 0.01));
    }

    #[test]
    fn epochs_step_by_one_within_1_and_8() {
        let c = cfg();
        let r = MutationRule::default_for("epochs");
        assert_eq!(r.rule, Rule::Step);
        let seen: std::collections::BTreeSet<i64> = (0..200)
            .map(|s| mutate_value(5.0, &r, &c, &mut rng(s)) as i64)
            .collect();
        assert_eq!(seen, [4, 6].into_iter().collect());
        assert!((0..200).all(|s| {
            let lo = mutate_value(1.0, &r, &c, &mut rng(s));
            let hi = mutate_value(8.0, &r, &c, &mut rng(s));
            (lo == 1.0 || lo == 2.0) && (hi == 7.0 || hi == 8.0)
        }));
    }

    #[test]
    fn each_key_mutates_with_probability_0_15_and_off_keys_never() {
        let mut c = cfg();
        c.mutate.get_mut("clip").unwrap().rule = Rule::Off;
        let hp: BTreeMap<String, f64> = [
            ("lr", 1e-3),
            ("gamma", 0.99),
            ("clip", 0.2),
            ("epochs", 5.0),
        ]
        .into_iter()
        .map(|(k, v)| (k.to_string(), v))
        .collect();
        let n = 4000;
        let mut count: BTreeMap<String, usize> = BTreeMap::new();
        for s in 0..n {
            let (new, changes) = mutate(&hp, &c, &mut rng(s));
            for ch in &changes {
                *count.entry(ch.key.clone()).or_default() += 1;
                assert_eq!(new[&ch.key], ch.to);
                assert_eq!(hp[&ch.key], ch.from);
            }
            for (k, v) in &new {
                if !changes.iter().any(|ch| &ch.key == k) {
                    assert_eq!(hp[k], *v, "{k} changed without a record");
                }
            }
        }
        assert!(!count.contains_key("clip"), "an off key mutated");
        for k in ["lr", "gamma", "epochs"] {
            let c = count[k] as f64 / n as f64;
            assert!((c - 0.15).abs() < 0.03, "{k}: {c}");
        }
    }

    #[test]
    fn config_validation_names_the_key() {
        let known = vec![("lr".to_string(), 1e-3), ("gamma".to_string(), 0.99)];
        let c = PbtConfig::for_hyperparams(["lr", "gamma"]);
        c.validate("ppo", &known).unwrap();
        let mut bad = c.clone();
        bad.mutate
            .insert("momentum".into(), MutationRule::default_for("momentum"));
        let e = bad.validate("ppo", &known).unwrap_err().to_string();
        assert!(
            e.contains("pbt.mutate.momentum") && e.contains("lr, gamma"),
            "{e}"
        );
        let mut bad = c.clone();
        bad.top_fraction = 1.5;
        assert!(
            bad.validate("ppo", &known)
                .unwrap_err()
                .to_string()
                .contains("pbt.top_fraction")
        );
        let mut bad = c;
        bad.objective = "reward".into();
        assert!(
            bad.validate("ppo", &known)
                .unwrap_err()
                .to_string()
                .contains("pbt.objective")
        );
    }

    #[test]
    fn config_survives_toml() {
        let c = PbtConfig::for_hyperparams(["lr", "gamma", "clip", "epochs"]);
        let t = table_of(&c);
        let text = toml::to_string_pretty(&t).unwrap();
        let back: toml::Table = text.parse().unwrap();
        let c2: PbtConfig = crate::config::from_table(&back, "pbt").unwrap();
        assert_eq!(c, c2);
    }

    #[test]
    fn corrupt_and_missing_records_are_skipped_with_a_warning() {
        let dir = tempfile::tempdir().unwrap();
        let ws = dir.path();
        let mut r = rec(1, 42.0).unwrap();
        r.iteration = 2;
        write_record(ws, &r).unwrap();
        r.iteration = 3;
        write_record(ws, &r).unwrap();
        // Iteration 4 is newer than what member 0 may read at its iteration 3.
        r.iteration = 4;
        write_record(ws, &r).unwrap();
        // Corrupt the iteration-3 record; leave a temporary file around.
        std::fs::write(record_path(ws, 1, 3), b"{\"member\": 1, \"iter").unwrap();
        std::fs::write(records_dir(ws, 1).join(".000005.json.tmp.1"), b"{").unwrap();
        let mut w = Vec::new();
        let got = latest_record(ws, 1, 3, &mut w).unwrap();
        assert_eq!(got.iteration, 2);
        assert_eq!(w.len(), 1, "{w:?}");
        assert!(w[0].contains("000003.json"), "{w:?}");
        assert_eq!(
            latest_record(ws, 1, 9, &mut Vec::new()).unwrap().iteration,
            4
        );
        // A member with no folder at all: no record, no panic.
        assert!(latest_record(ws, 7, 9, &mut w).is_none());
    }
}

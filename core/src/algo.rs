//! The algorithm trait the trainer drives, and what it reports; [`scaffold`]: the pieces every
//! on-policy algorithm repeats around its update.

pub mod scaffold;

use crate::env::EnvSpec;
use crate::error::Result;
use crate::vec_env::VecEnv;
use burn::tensor::Device;
use std::path::Path;
use toml::Table;

/// Everything an algorithm plugin gets to build itself.
#[derive(Clone, Debug)]
pub struct AlgoContext {
    /// The env it will drive.
    pub spec: EnvSpec,
    /// Its own resolved config section (e.g. `[ppo]`).
    pub config: Table,
    /// The training device (autodiff enabled), chosen by the binary.
    pub device: Device,
    /// The run's root seed.
    pub seed: u64,
    /// Number of parallel envs.
    pub num_envs: usize,
    /// Total env-step budget of the run (for schedules).
    pub total_steps: u64,
}

/// A named scalar with its unit, as it appears in `metrics.csv` and TensorBoard.
#[derive(Clone, Debug, PartialEq)]
pub struct Scalar {
    /// Tag, e.g. `losses/policy` (CleanRL / SB3 tag names where one exists).
    pub name: String,
    /// Unit, e.g. `1`, `nats`, `steps/s`.
    pub unit: &'static str,
    /// Value (NaN where nothing was measured this iteration, written as an empty cell).
    pub value: f64,
}

impl Scalar {
    /// A scalar.
    pub fn new(name: impl Into<String>, unit: &'static str, value: f64) -> Self {
        Self {
            name: name.into(),
            unit,
            value,
        }
    }
}

/// What one training iteration did.
#[derive(Clone, Debug, Default)]
pub struct IterStats {
    /// Env steps taken this iteration (summed over envs).
    pub env_steps: u64,
    /// Every scalar worth logging, in a stable order.
    pub scalars: Vec<Scalar>,
    /// Episodes finished this iteration.
    pub episodes: Vec<crate::vec_env::EpisodeStats>,
}

/// The number of observations in `obs`, a batch of `obs_dim`-sized rows (as
/// [`Algorithm::act`] receives them). Panics, naming both sizes, when `obs` is not a whole number
/// of rows: a caller mixed up agents or envs.
pub fn batch_size(obs: &[f32], obs_dim: usize) -> usize {
    assert!(
        obs_dim > 0 && obs.len().is_multiple_of(obs_dim),
        "{} observation values are not a batch of {obs_dim}-dimensional observations",
        obs.len()
    );
    obs.len() / obs_dim
}

/// A training algorithm: collects experience from a [`VecEnv`] and updates its policies.
pub trait Algorithm: Send {
    /// Runs one iteration (a rollout and an update); `iteration` is its 1-based number, as in
    /// `metrics.csv` and checkpoint names. Must return [`crate::ZooError::NonFinite`] instead of
    /// applying an update with a NaN or infinity in it.
    fn iterate(&mut self, envs: &mut VecEnv, iteration: u64) -> Result<IterStats>;

    /// Acts for agent `agent` on a batch of observations (`[n][obs_dim]`, raw as the env wrote
    /// them; `n` is `obs.len() / obs_dim`, see [`batch_size`]), writing `[n][act_dim]` actions.
    /// Used for evaluation and replay.
    fn act(&mut self, agent: usize, obs: &[f32], deterministic: bool, actions: &mut [f32]);

    /// Writes the whole training state (weights, optimiser, normalisers, RNG, counters) into `dir`.
    fn save(&self, dir: &Path) -> Result<()>;

    /// Restores a state written by [`Algorithm::save`].
    fn load(&mut self, dir: &Path) -> Result<()>;

    /// The hyperparameters that may change during training (population-based training mutates
    /// them), by name, with their current values: e.g. `lr`, `gamma`, `gae_lambda`, `clip`,
    /// `epochs`, `entropy_coef`. Integer-valued ones (`epochs`) are reported as floats. The
    /// default exposes none.
    fn hyperparams(&self) -> Vec<(String, f64)> {
        Vec::new()
    }

    /// Sets hyperparameter `name` (one of [`Algorithm::hyperparams`]) to `value`, effective from
    /// the next iteration and kept by [`Algorithm::save`] / [`Algorithm::load`]. Integer-valued
    /// ones are rounded. An unknown name or an out-of-range value is a config error naming it.
    fn set_hyperparam(&mut self, name: &str, value: f64) -> Result<()> {
        let _ = value;
        Err(crate::ZooError::Config(crate::ConfigError::Invalid {
            key: name.to_string(),
            reason: "this algorithm exposes no mutable hyperparameters (it does not implement `Algorithm::hyperparams` / `set_hyperparam`)".into(),
        }))
    }

    /// Makes this algorithm one rank of a run over several processes ([`crate::dist`], DD-PPO):
    /// from now on it averages its gradients over `ranks` before each optimiser step, merges its
    /// normaliser statistics and averages what its learning-rate schedule reads (the KL), takes
    /// rank 0's parameters, and samples its actions from a stream of its rank's own. Called once,
    /// after a resume's [`Algorithm::load`], on every rank. The default refuses: an algorithm
    /// runs over several processes only once it does all that.
    fn distribute(&mut self, ranks: crate::dist::Ranks) -> Result<()> {
        let _ = ranks;
        Err(crate::ZooError::Incompatible(
            "this algorithm does not run over several processes (MPI) yet".into(),
        ))
    }

    /// In a run over several processes, the part of this rank's training state that differs from
    /// rank 0's (e.g. an action-sampling RNG stream of its own), as bytes that the trainer keeps
    /// in every checkpoint beside rank 0's [`Algorithm::save`]; `None` (the default) where every
    /// rank's state equals rank 0's. Called on every rank at every checkpoint, after
    /// [`Algorithm::distribute`].
    fn rank_state(&self) -> Option<Vec<u8>> {
        None
    }

    /// Restores bytes written by [`Algorithm::rank_state`] on the same rank, after
    /// [`Algorithm::distribute`] on a resume. The default refuses: an algorithm that keeps a
    /// rank state must read it back.
    fn load_rank_state(&mut self, bytes: &[u8]) -> Result<()> {
        let _ = bytes;
        Err(crate::ZooError::Incompatible(
            "this algorithm keeps no per-rank state, but the checkpoint holds one".into(),
        ))
    }
}

/// The error for a hyperparameter name an algorithm does not have, listing the ones it has.
#[must_use]
pub fn unknown_hyperparam(algo: &str, name: &str, known: &[(String, f64)]) -> crate::ZooError {
    crate::ZooError::Config(crate::ConfigError::Invalid {
        key: name.to_string(),
        reason: format!(
            "`{algo}` has no hyperparameter of that name; its hyperparameters: {}",
            known
                .iter()
                .map(|(k, _)| k.as_str())
                .collect::<Vec<_>>()
                .join(", ")
        ),
    })
}

/// Checks `value` against the range of a PPO-family hyperparameter `name` (learning rates and
/// `entropy_coef` >= 0, `gamma`/`gae_lambda` in [0, 1], `clip`/`kl_threshold` > 0, epoch counts
/// integers >= 1); names outside that family pass unchecked.
pub fn check_hyperparam(algo: &str, name: &str, value: f64) -> Result<()> {
    let (ok, range) = match name {
        "lr" | "critic_lr" | "entropy_coef" => {
            (value.is_finite() && value >= 0.0, "a finite number >= 0")
        }
        "gamma" | "gae_lambda" => ((0.0..=1.0).contains(&value), "in [0, 1]"),
        "clip" | "kl_threshold" => (value.is_finite() && value > 0.0, "> 0"),
        "epochs" | "critic_epochs" => {
            (value.is_finite() && value.round() >= 1.0, "an integer >= 1")
        }
        _ => (true, ""),
    };
    if ok {
        Ok(())
    } else {
        Err(bad_hyperparam(algo, name, value, range))
    }
}

/// The error for a hyperparameter value out of its range.
#[must_use]
pub fn bad_hyperparam(algo: &str, name: &str, value: f64, range: &str) -> crate::ZooError {
    crate::ZooError::Config(crate::ConfigError::Invalid {
        key: format!("{algo}.{name}"),
        reason: format!("{value} is out of range: must be {range}"),
    })
}

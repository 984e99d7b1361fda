//! The multi-agent environment trait and its specification.
//!
//! The shape follows PettingZoo's `ParallelEnv`: a fixed roster of agents, each with its own
//! observation and action space, all acting every step, plus a global `state` for centralised
//! critics. A single-agent environment is a multi-agent environment with one agent.
//!
//! `terminated` and `truncated` keep Gymnasium's meanings: *terminated* is a terminal state of the
//! MDP (no bootstrap), *truncated* is a cut by a time limit or similar (bootstrap from the value of
//! the final observation).

use crate::space::Space;
use serde::{Deserialize, Serialize};

/// One agent of an environment: its name and spaces.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct AgentSpec {
    /// Agent name, unique within the env (e.g. `catcher`).
    pub name: String,
    /// Observation space.
    pub observation: Space,
    /// Action space.
    pub action: Space,
}

/// How a per-step info scalar is summarised over an episode.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum Reduce {
    /// Sum over the episode's steps (reward terms).
    Sum,
    /// Mean over the episode's steps.
    Mean,
    /// Value at the episode's last step (e.g. `success`).
    Last,
}

/// A named scalar an env reports every step besides its rewards.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct InfoSpec {
    /// Name, e.g. `reward/hand_dist` or `success`.
    pub name: String,
    /// How it is summarised per episode in the logs.
    pub reduce: Reduce,
    /// Unit of the value (e.g. `1` for dimensionless, `m`).
    pub unit: String,
}

impl InfoSpec {
    /// An info scalar with the given name, reduction and unit.
    #[must_use]
    pub fn new(name: impl Into<String>, reduce: Reduce, unit: impl Into<String>) -> Self {
        Self {
            name: name.into(),
            reduce,
            unit: unit.into(),
        }
    }
}

/// Everything a trainer needs to know about an env before running it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct EnvSpec {
    /// Registered env name.
    pub name: String,
    /// The fixed roster of agents, in the order their buffers are laid out.
    pub agents: Vec<AgentSpec>,
    /// The global state for centralised critics.
    pub state: Space,
    /// Episode limit in steps (the env truncates there).
    pub max_episode_steps: usize,
    /// Per-step info scalars, in the order of [`EnvOut::info`].
    pub info: Vec<InfoSpec>,
}

impl EnvSpec {
    /// Offsets of each agent's observation inside a per-env concatenated observation, plus the total.
    #[must_use]
    pub fn obs_offsets(&self) -> Vec<usize> {
        offsets(self.agents.iter().map(|a| a.observation.flat_dim()))
    }

    /// Offsets of each agent's action inside a per-env concatenated action, plus the total.
    #[must_use]
    pub fn act_offsets(&self) -> Vec<usize> {
        offsets(self.agents.iter().map(|a| a.action.flat_dim()))
    }

    /// Sum of all agents' observation dimensions.
    #[must_use]
    pub fn total_obs_dim(&self) -> usize {
        self.agents.iter().map(|a| a.observation.flat_dim()).sum()
    }

    /// Sum of all agents' action dimensions.
    #[must_use]
    pub fn total_act_dim(&self) -> usize {
        self.agents.iter().map(|a| a.action.flat_dim()).sum()
    }

    /// Number of agents.
    #[must_use]
    pub fn num_agents(&self) -> usize {
        self.agents.len()
    }
}

fn offsets(dims: impl Iterator<Item = usize>) -> Vec<usize> {
    let mut out = vec![0];
    for d in dims {
        out.push(out.last().copied().unwrap_or(0) + d);
    }
    out
}

/// Buffers an env writes one step (or reset) into; owned by the caller, never allocated per step.
#[derive(Debug)]
pub struct EnvOut<'a> {
    /// All agents' observations concatenated in roster order (see [`EnvSpec::obs_offsets`]).
    pub obs: &'a mut [f32],
    /// The global state.
    pub state: &'a mut [f32],
    /// One reward per agent (a reset writes zeros).
    pub rewards: &'a mut [f32],
    /// One value per [`EnvSpec::info`] entry.
    pub info: &'a mut [f32],
}

/// How a step ended.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Done {
    /// The episode reached a terminal state (no bootstrap).
    pub terminated: bool,
    /// The episode was cut (time limit): bootstrap from the final observation.
    pub truncated: bool,
}

impl Done {
    /// Whether the episode ended either way.
    #[must_use]
    pub fn any(self) -> bool {
        self.terminated || self.truncated
    }
}

/// An 8-bit RGB picture of an env's current state (Gymnasium's `rgb_array` render mode).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct RgbImage {
    /// Width (pixels).
    pub width: u32,
    /// Height (pixels).
    pub height: u32,
    /// `width * height` pixels as `[r, g, b]` triples, row-major from the top-left.
    pub rgb: Vec<u8>,
}

/// A multi-agent environment with simultaneous actions.
pub trait MultiAgentEnv: Send {
    /// The env's agents, spaces and limits.
    fn spec(&self) -> &EnvSpec;

    /// Starts a new episode. `Some(seed)` reseeds the env's random generator (as Gymnasium's
    /// `reset(seed=...)`); `None` continues the current generator.
    fn reset(&mut self, seed: Option<u64>, out: EnvOut<'_>);

    /// Advances one step. `actions` holds all agents' actions concatenated in roster order
    /// (see [`EnvSpec::act_offsets`]); discrete actions are indices stored as `f32`.
    fn step(&mut self, actions: &[f32], out: EnvOut<'_>) -> Done;

    /// Tells the env the current training iteration (for schedules such as a decaying alpha).
    fn set_training_iteration(&mut self, _iteration: u64) {}

    /// A picture of the current state, if the env can draw itself (Gymnasium's `render()` in
    /// `rgb_array` mode); `None` by default.
    fn render_rgb(&self) -> Option<RgbImage> {
        None
    }

    /// The env's whole state (physics and random generator) for exact resume, if it supports it.
    fn save_state(&self) -> Option<Vec<u8>> {
        None
    }

    /// Restores a state written by [`MultiAgentEnv::save_state`].
    fn load_state(&mut self, _bytes: &[u8]) -> Result<(), String> {
        Err("this env does not support saving its state".into())
    }
}

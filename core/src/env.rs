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
    /// The repeated entities inside the observation, if the env declares them (networks such as
    /// PPO's slot encoder read them; a plain MLP ignores them).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub slots: Option<ObsSlots>,
}

impl AgentSpec {
    /// An agent without declared observation slots.
    #[must_use]
    pub fn new(name: impl Into<String>, observation: Space, action: Space) -> Self {
        Self {
            name: name.into(),
            observation,
            action,
            slots: None,
        }
    }
}

/// `count` entities of the same kind inside an observation (the objects of a scene, say), each
/// described by the same channels. Their channels may be spread over several blocks: block `b`
/// holds every entity's `blocks[b].width` channels one entity after the other, so entity `k`'s
/// channels of block `b` start at `blocks[b].offset + k * blocks[b].width`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ObsSlots {
    /// Number of entities.
    pub count: usize,
    /// The blocks, in the order an entity's channels are read.
    pub blocks: Vec<SlotBlock>,
    /// How the observation shows that an entity is absent from the scene, if it can (the catch
    /// task's parked objects, say); `None` when every entity is always present.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub absent: Option<SlotAbsence>,
}

/// How an observation shows an absent entity of [`ObsSlots`]: entity `k` is absent when its
/// channels of block `block` hold exactly `values[k * w..(k + 1) * w]` (`w` that block's width),
/// e.g. the fixed pose an env parks an unused object at.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SlotAbsence {
    /// Index into [`ObsSlots::blocks`] of the block that shows it.
    pub block: usize,
    /// The block's values of each absent entity, `count × width`.
    pub values: Vec<f32>,
}

/// One block of [`ObsSlots`]: `count` runs of `width` channels from `offset`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct SlotBlock {
    /// First channel of entity 0's run.
    pub offset: usize,
    /// Channels per entity.
    pub width: usize,
}

impl ObsSlots {
    /// Channels per entity (the blocks' widths summed).
    #[must_use]
    pub fn width(&self) -> usize {
        self.blocks.iter().map(|b| b.width).sum()
    }

    /// Observation channels of entity `k`, in reading order.
    pub fn channels(&self, k: usize) -> impl Iterator<Item = usize> + '_ {
        self.blocks
            .iter()
            .flat_map(move |b| (0..b.width).map(move |c| b.offset + k * b.width + c))
    }

    /// Checks that the slots fit an observation of `dim` channels without overlapping, naming
    /// what is wrong.
    pub fn check(&self, dim: usize) -> Result<(), String> {
        if self.count == 0 || self.width() == 0 {
            return Err("observation slots need at least one entity and one channel".into());
        }
        let mut used = vec![false; dim];
        for k in 0..self.count {
            for c in self.channels(k) {
                if c >= dim {
                    return Err(format!(
                        "slot {k} reads channel {c}, beyond the observation's {dim}"
                    ));
                }
                if std::mem::replace(&mut used[c], true) {
                    return Err(format!("channel {c} belongs to two slots or blocks"));
                }
            }
        }
        if let Some(a) = &self.absent {
            let Some(b) = self.blocks.get(a.block) else {
                return Err(format!(
                    "the absence rule reads block {}, and the slots have {} blocks",
                    a.block,
                    self.blocks.len()
                ));
            };
            if a.values.len() != self.count * b.width {
                return Err(format!(
                    "the absence rule holds {} values, and {} entities of block {} need {}",
                    a.values.len(),
                    self.count,
                    a.block,
                    self.count * b.width
                ));
            }
        }
        Ok(())
    }

    /// Whether entity `k` is present in the observation `obs` (always, without an absence rule).
    #[must_use]
    pub fn present(&self, obs: &[f32], k: usize) -> bool {
        let Some(a) = &self.absent else {
            return true;
        };
        let b = self.blocks[a.block];
        let at = b.offset + k * b.width;
        obs[at..at + b.width] != a.values[k * b.width..(k + 1) * b.width]
    }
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
    /// The repeated entities inside the global state, if the env declares them (see
    /// [`AgentSpec::slots`]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub state_slots: Option<ObsSlots>,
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

/// Owned buffers sized for one env's [`EnvSpec`], lent to `reset`/`step` as an [`EnvOut`] by
/// [`EnvBuffers::out`]; read the values back from the fields.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct EnvBuffers {
    /// [`EnvOut::obs`]: [`EnvSpec::total_obs_dim`] values.
    pub obs: Vec<f32>,
    /// [`EnvOut::state`]: the state space's flat size.
    pub state: Vec<f32>,
    /// [`EnvOut::rewards`]: one per agent.
    pub rewards: Vec<f32>,
    /// [`EnvOut::info`]: one per [`EnvSpec::info`] entry.
    pub info: Vec<f32>,
}

impl EnvBuffers {
    /// Zeroed buffers of the sizes `spec` gives.
    #[must_use]
    pub fn new(spec: &EnvSpec) -> Self {
        Self {
            obs: vec![0.0; spec.total_obs_dim()],
            state: vec![0.0; spec.state.flat_dim()],
            rewards: vec![0.0; spec.num_agents()],
            info: vec![0.0; spec.info.len()],
        }
    }

    /// All four buffers, for one `reset` or `step`.
    pub fn out(&mut self) -> EnvOut<'_> {
        EnvOut {
            obs: &mut self.obs,
            state: &mut self.state,
            rewards: &mut self.rewards,
            info: &mut self.info,
        }
    }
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

//! zoo core: the pieces every environment and algorithm of zoo is built from.
//!
//! - [`space`]: observation and action spaces.
//! - [`env`]: the multi-agent environment trait and its specification.
//! - [`vec_env`]: many environments stepped in parallel with automatic reset.
//! - [`reward`]: named, weighted reward terms.
//! - [`registry`]: plugin registration (envs, algorithms, reward terms) through `inventory`.
//! - [`config`]: TOML configuration with typed defaults and `--set` overrides.
//! - [`buffer`]: rollout storage and generalised advantage estimation.
//! - [`nn`]: networks on burn (MLP with D2RL, policy heads, normalisers).
//! - [`algo`]: the algorithm trait the trainer drives; [`losses`]: the PPO-family loss pieces.
//! - [`metrics`], [`tensorboard`], [`checkpoint`], [`run`]: logging, run directories and resumable training;
//!   [`lock`]: one writer per run directory.
//! - [`pbt`]: population-based training (DexPBT's decentralised rule over a shared workspace).

pub mod algo;
pub mod buffer;
pub mod checkpoint;
pub mod config;
pub mod dist;
pub mod env;
pub mod error;
pub mod lock;
pub mod losses;
pub mod metrics;
pub mod nn;
pub mod pbt;
pub mod registry;
pub mod reward;
pub mod rng;
pub mod run;
pub mod space;
pub mod tensorboard;
pub mod vec_env;

pub use burn;
pub use inventory;
pub use toml;

pub use algo::{AlgoContext, Algorithm, IterStats};
pub use config::{Config, ConfigError};
pub use env::{
    AgentSpec, EnvBuffers, EnvOut, EnvSpec, InfoSpec, MultiAgentEnv, ObsSlots, Reduce, RgbImage,
    SlotAbsence, SlotBlock,
};
pub use error::ZooError;
pub use registry::{AlgoPlugin, EnvConfig, EnvPlugin, Registry, RewardTermPlugin};
pub use reward::{RewardSet, RewardTerm};
pub use space::Space;
pub use vec_env::{Autoreset, VecEnv};

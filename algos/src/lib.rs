//! zoo's algorithms, each registered as a plugin:
//!
//! - [`ppo`]: single-agent PPO with rl_games' refinements.
//! - [`ma`]: HAPPO and MAPPO for heterogeneous agents with a centralised critic.
//! - [`pieces`]: the PPO pieces every on-policy algorithm here shares (clipped surrogate, clipped
//!   value loss, bounds loss, KL-adaptive learning rate).
//! - `scaffold`: what PPO, HAPPO and MAPPO share around their updates (normalisers, advantages,
//!   the mutable hyperparameters, checkpoint arrays, config checks).

pub mod ma;
mod memory;
pub mod ppo;
mod scaffold;

/// The shared PPO pieces live in `zoo_core::losses` so that plugin algorithms can use them too.
pub use zoo_core::losses as pieces;

//! zoo's environments, each registered as a plugin:
//!
//! - [`classic`]: `cartpole` (CartPole-v1) and `pendulum` (Pendulum-v1), faithful to Gymnasium.
//! - [`mpe`]: `mpe-spread` (PettingZoo / MPE2 `simple_spread_v3`), cooperative navigation for N agents.

pub mod classic;
pub mod mpe;

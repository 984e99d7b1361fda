//! zoo's environments, each registered as a plugin:
//!
//! - [`classic`]: `cartpole` (CartPole-v1) and `pendulum` (Pendulum-v1), faithful to Gymnasium.

pub mod classic;

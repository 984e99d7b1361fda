//! zoo's environments, each registered as a plugin:
//!
//! - [`classic`]: `cartpole` (CartPole-v1) and `pendulum` (Pendulum-v1), faithful to Gymnasium.
//! - [`mpe`]: `mpe-spread` (PettingZoo / MPE2 `simple_spread_v3`), cooperative navigation for N agents.
//! - [`bimanual_catch`]: `bimanual-catch` (catcher + thrower) and `bimanual-catch-sa` (catcher alone).
//!
//! Support: [`physics`] (URDF -> rapier multibody), [`render`] (scene primitives), [`bench`](mod@bench)
//! (throughput helpers).

pub mod bench;
pub mod bimanual_catch;
pub mod classic;
pub mod mpe;
pub mod physics;
pub mod render;

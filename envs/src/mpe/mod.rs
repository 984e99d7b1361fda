//! Multi-agent particle environments (MPE), faithful to Farama's MPE2 (formerly `pettingzoo.mpe`).
//!
//! - [`spread`]: `mpe-spread`, PettingZoo's `simple_spread_v3`: N agents must cover N landmarks
//!   without colliding. Its module documentation states the physics, the observation layout and the
//!   reward convention (per-agent PettingZoo rewards versus HARL's reported team return).

pub mod spread;

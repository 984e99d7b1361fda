//! Classic control envs with Gymnasium's dynamics, bounds, rewards and limits.

pub mod cartpole;
pub mod pendulum;

use zoo_core::ZooError;
use zoo_core::rng::Rng;

/// Serialises a classic env's small state (physics, RNG, step counter) as JSON bytes.
pub(crate) fn save<T: serde::Serialize>(state: &T) -> Option<Vec<u8>> {
    serde_json::to_vec(state).ok()
}

/// Reads bytes written by [`save`].
pub(crate) fn load<T: serde::de::DeserializeOwned>(bytes: &[u8]) -> Result<T, String> {
    serde_json::from_slice(bytes).map_err(|e| e.to_string())
}

/// A fresh generator for `seed` (Gymnasium's `reset(seed=...)`).
pub(crate) fn seeded(seed: u64) -> Rng {
    use rand::SeedableRng;
    Rng::seed_from_u64(seed)
}

/// Wraps a config error for an env build.
pub(crate) fn config_err(e: zoo_core::ConfigError) -> ZooError {
    ZooError::Config(e)
}

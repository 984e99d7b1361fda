//! A reward-term plugin for the bimanual catch, written only against zoo's public API.
//!
//! `object_spin_penalty` = −|ω| of the active object (rad/s): a penalty, so a positive weight
//! penalises spin. Registered for `bimanual-catch` (the catcher's `[env.rewards]`; the
//! single-agent `bimanual-catch-sa` picks it up too) with weight 0 by default; enable it with e.g.
//! `--set env.rewards.object_spin_penalty=0.1`.

use zoo_core::RewardTermPlugin;
use zoo_core::reward::{FnTerm, RewardTerm};
use zoo_envs::bimanual_catch::CatchCtx;

/// The term's name (its weight key in `[env.rewards]`).
pub const NAME: &str = "object_spin_penalty";

/// Minus the active object's angular speed, −|ω|, rad/s.
#[must_use]
pub fn object_spin_penalty(c: &CatchCtx) -> f32 {
    -c.object_angvel.iter().map(|w| w * w).sum::<f32>().sqrt()
}

fn build() -> Box<dyn std::any::Any + Send> {
    let term: Box<dyn RewardTerm<CatchCtx>> = Box::new(FnTerm::new(NAME, object_spin_penalty));
    Box::new(term)
}

inventory::submit! {
    RewardTermPlugin {
        env: zoo_envs::bimanual_catch::NAME,
        name: NAME,
        about: "minus the angular speed |w| of the caught object (rad/s): a positive weight penalises spin",
        build,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use zoo_core::Registry;
    use zoo_core::config::merge_checked;
    use zoo_core::env::EnvOut;

    #[test]
    fn registers_and_is_enabled_from_config() {
        let registry = Registry::collect().unwrap();
        assert!(
            registry
                .reward_term_plugins()
                .iter()
                .any(|p| p.name == NAME && p.env == "bimanual-catch")
        );
        let plugin = registry.env("bimanual-catch-sa").unwrap();
        let mut table = (plugin.default_config)(&registry);
        assert_eq!(
            table["rewards"][NAME].as_float(),
            Some(0.0),
            "weight 0 by default"
        );
        let overlay: zoo_core::toml::Table =
            "rewards = { object_spin_penalty = 0.1 }".parse().unwrap();
        merge_checked(&mut table, overlay, "env").unwrap();
        let mut env = (plugin.build)(&table, &registry).unwrap();
        let spec = env.spec().clone();
        let i = spec
            .info
            .iter()
            .position(|s| s.name == format!("reward/{NAME}"))
            .expect("logged by name");
        let (mut o, mut s) = (
            vec![0.0; spec.total_obs_dim()],
            vec![0.0; spec.state.flat_dim()],
        );
        let (mut r, mut info) = (vec![0.0; 1], vec![0.0; spec.info.len()]);
        env.reset(
            Some(1),
            EnvOut {
                obs: &mut o,
                state: &mut s,
                rewards: &mut r,
                info: &mut info,
            },
        );
        env.step(
            &[0.0; 44],
            EnvOut {
                obs: &mut o,
                state: &mut s,
                rewards: &mut r,
                info: &mut info,
            },
        );
        assert!(
            info[i] < 0.0,
            "a thrown object spins, so the weighted term is negative: {}",
            info[i]
        );
    }
}

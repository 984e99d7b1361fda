//! The bimanual catch (MISSION §2-§10): two UR3 arms with Allegro hands catch a thrown object.
//!
//! Registered twice over one implementation:
//! - `bimanual-catch`: agents `catcher` (253 -> 44) and `thrower` (254 -> 6), adversarial throws,
//!   both agents rewarded `alpha·r_catch + (1 − alpha)·r_throw`;
//! - `bimanual-catch-sa`: the catcher alone, uniform throws, reward r_catch.
//!
//! Choices where MISSION leaves room (all documented where they are made):
//! - Actuation: arm torque = action x effort; finger torque = action clamped to ±0.7 N·m (the
//!   URDF effort). Each joint is a torque-bounded velocity constraint (rapier joint motor, target
//!   sign(τ)·v_max, max force |τ|), which applies τ below the velocity limit and holds the limit
//!   inside every substep; velocities are hard-clamped and position limits projected after each
//!   1/120 s world step ([`crate::physics::robot`], [`sim`]).
//! - Contacts: a link touches when a contact point is within 1 mm ([`sim::TOUCH_DISTANCE`]),
//!   from the narrow phase of the last substep; friction 1.0 everywhere, no restitution.
//! - The throw's velocity is set as the leapfrog half-step velocity (v − g·h/2), so free flight
//!   lies on the exact ballistic path; reported object velocities are those half-step values.
//! - The first episode after construction or `reset(Some(seed))` of `bimanual-catch` throws
//!   uniformly (MISSION §7's "first multi-agent reset"); the thrower's action counts on the first
//!   step of an episode (the throwing step) only.
//! - Masses of the object parts follow their volumes; parked objects sit at
//!   [`sim::staging_position`] with identity orientation and zero velocity.
//! - The global state is the thrower's observation (catcher's + flag); the height termination
//!   (> 3 m above the table) applies to the two-agent env only.
//! - Robots' fixed-joint links are merged into their parents for speed (same dynamics).
//!
//! Modules: [`config`] (the `[env]` section), [`objects`] (`objects.toml`), [`throw`], [`obs`],
//! [`reward`] (terms over the public [`CatchCtx`]), [`sim`] (all the physics: nothing else here
//! names rapier) and [`env`](mod@env) (episodes).

pub mod config;
pub mod env;
pub mod objects;
pub mod obs;
pub mod reward;
pub mod sim;
pub mod throw;

#[cfg(test)]
mod physics_tests;
#[cfg(test)]
mod tests;
#[cfg(test)]
mod throw_reward_tests;
#[cfg(test)]
mod tunnelling_tests;

pub use config::CatchConfig;
pub use env::{BimanualCatch, GOAL, NAME, NAME_SA};
pub use reward::CatchCtx;
pub use sim::{CatchSim, PartKind, PhysicsConfig, STEP_DT, ScenePart, SceneState};

use toml::Table;
use zoo_core::config::{from_table, table_of};
use zoo_core::{EnvPlugin, MultiAgentEnv, Registry, ZooError};

fn with_plugin_terms(mut cfg: CatchConfig, registry: &Registry, sa: bool) -> CatchConfig {
    registry.add_plugin_term_weights(NAME, &mut cfg.rewards);
    if sa {
        registry.add_plugin_term_weights(NAME_SA, &mut cfg.rewards);
    }
    cfg
}

fn default_config(registry: &Registry) -> Table {
    table_of(&with_plugin_terms(CatchConfig::default(), registry, false))
}

fn default_config_sa(registry: &Registry) -> Table {
    let mut t = table_of(&with_plugin_terms(
        CatchConfig::single_agent(),
        registry,
        true,
    ));
    for k in config::MULTI_AGENT_KEYS {
        t.remove(k);
    }
    t
}

fn build(table: &Table, registry: &Registry) -> Result<Box<dyn MultiAgentEnv>, ZooError> {
    let cfg: CatchConfig = from_table(table, "env")?;
    Ok(Box::new(BimanualCatch::new(&cfg, true, registry)?))
}

fn build_sa(table: &Table, registry: &Registry) -> Result<Box<dyn MultiAgentEnv>, ZooError> {
    for k in config::MULTI_AGENT_KEYS {
        if table.contains_key(k) {
            return Err(zoo_core::ConfigError::Invalid {
                key: format!("env.{k}"),
                reason: format!("`{k}` belongs to the two-agent `{NAME}` env, not `{NAME_SA}`"),
            }
            .into());
        }
    }
    let mut cfg: CatchConfig = from_table(table, "env")?;
    if cfg.throw != "uniform" {
        return Err(zoo_core::ConfigError::Invalid {
            key: "env.throw".into(),
            reason: format!(
                "`{NAME_SA}` has no thrower: its throws are \"uniform\", got \"{}\"",
                cfg.throw
            ),
        }
        .into());
    }
    cfg.thrower_rewards.clear();
    Ok(Box::new(BimanualCatch::new(&cfg, false, registry)?))
}

inventory::submit! {
    EnvPlugin {
        name: NAME,
        about: "bimanual catch (paper setup): catcher (two UR3 + Allegro, 253 -> 44) and thrower (254 -> 6), adversarial throws, alpha-mixed reward",
        default_config,
        build,
        reward_context: Some(std::any::type_name::<CatchCtx>),
    }
}

inventory::submit! {
    EnvPlugin {
        name: NAME_SA,
        about: "bimanual catch, single-agent baseline: the catcher alone (253 -> 44), uniform throws, reward r_catch",
        default_config: default_config_sa,
        build: build_sa,
        reward_context: Some(std::any::type_name::<CatchCtx>),
    }
}

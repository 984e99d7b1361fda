//! The bimanual catch (MISSION §2-§10): two UR3 arms with Allegro hands catch a thrown object.
//!
//! Registered twice over one implementation:
//! - `bimanual-catch`: agents `catcher` (253 -> 44) and `thrower` (254 -> 6), adversarial throws,
//!   both agents rewarded `alpha·r_catch + (1 − alpha)·r_throw`;
//! - `bimanual-catch-sa`: the catcher alone, uniform throws, reward r_catch.
//!
//! Modules: [`config`] (the `[env]` section), [`objects`] (`objects.toml`), [`throw`], [`obs`],
//! [`reward`] (terms over the public [`CatchCtx`]), [`sim`] (all the physics: nothing else here
//! names rapier) and [`env`] (episodes).

pub mod config;
pub mod env;
pub mod objects;
pub mod obs;
pub mod reward;
pub mod sim;
pub mod throw;

#[cfg(test)]
mod tests;

pub use config::CatchConfig;
pub use env::{BimanualCatch, GOAL, NAME, NAME_SA};
pub use reward::CatchCtx;
pub use sim::{CatchSim, PhysicsConfig, SceneState};

use toml::Table;
use zoo_core::config::{from_table, table_of};
use zoo_core::{EnvPlugin, MultiAgentEnv, Registry, ZooError};

fn with_plugin_terms(mut cfg: CatchConfig, registry: &Registry, sa: bool) -> CatchConfig {
    for p in registry.reward_term_plugins() {
        if p.env == NAME || (sa && p.env == NAME_SA) {
            cfg.rewards.entry(p.name.to_string()).or_insert(0.0);
        }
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
    cfg.thrower_rewards.clear();
    Ok(Box::new(BimanualCatch::new(&cfg, false, registry)?))
}

inventory::submit! {
    EnvPlugin {
        name: NAME,
        about: "bimanual catch (paper setup): catcher (two UR3 + Allegro, 253 -> 44) and thrower (254 -> 6), adversarial throws, alpha-mixed reward",
        default_config,
        build,
    }
}

inventory::submit! {
    EnvPlugin {
        name: NAME_SA,
        about: "bimanual catch, single-agent baseline: the catcher alone (253 -> 44), uniform throws, reward r_catch",
        default_config: default_config_sa,
        build: build_sa,
    }
}

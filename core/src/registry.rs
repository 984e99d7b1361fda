//! The plugin registry: envs, algorithms and reward terms register themselves with `inventory`.
//!
//! A plugin crate submits a value (`inventory::submit! { EnvPlugin { .. } }`); the binary links the
//! crate (`use my_plugin as _;`) and [`Registry::collect`] gathers every submission, sorted by name.
//! Core never names a plugin. Two plugins of one kind with the same name are an error, not a panic.

use crate::algo::{AlgoContext, Algorithm};
use crate::env::MultiAgentEnv;
use crate::error::{Result, ZooError};
use crate::nn::fused::NetworkMemory;
use std::any::Any;
use toml::Table;

/// An environment plugin.
pub struct EnvPlugin {
    /// Registered name, used on the command line (`--env NAME`).
    pub name: &'static str,
    /// One line describing the env.
    pub about: &'static str,
    /// The env's default `[env]` section (every valid key).
    pub default_config: fn(&Registry) -> Table,
    /// Builds one env instance from its resolved `[env]` section.
    pub build: fn(&Table, &Registry) -> Result<Box<dyn MultiAgentEnv>>,
    /// The type of the per-step context its reward terms read, for an env that takes plugin
    /// reward terms ([`RewardTermPlugin`], built through [`Registry::reward_terms`] over that
    /// type): `Some(std::any::type_name::<MyCtx>)`. `None`: the env takes no plugin terms.
    pub reward_context: Option<fn() -> &'static str>,
}

/// An algorithm plugin.
pub struct AlgoPlugin {
    /// Registered name (`--algo NAME`); also the name of its config section.
    pub name: &'static str,
    /// One line describing the algorithm.
    pub about: &'static str,
    /// The algorithm's default config section.
    pub default_config: fn() -> Table,
    /// Builds the algorithm for an env.
    pub build: fn(AlgoContext) -> Result<Box<dyn Algorithm>>,
    /// A lower bound on the memory `build` allocates for the networks and optimiser state of
    /// this context, counted without allocating them: the memory check refuses a run whose
    /// networks cannot fit before `build` runs (`None`: they are only measured once built).
    pub network_memory: Option<fn(&AlgoContext) -> Result<NetworkMemory>>,
}

/// A reward-term plugin for an existing env.
///
/// `build` returns a `Box<dyn RewardTerm<C>>` boxed once more as `Box<dyn Any>`, where `C` is the
/// env's reward context type; the env downcasts it (see [`Registry::reward_terms`]).
pub struct RewardTermPlugin {
    /// Name of the env the term is for.
    pub env: &'static str,
    /// Term name (its weight key in `[env.rewards]`).
    pub name: &'static str,
    /// One line describing the term.
    pub about: &'static str,
    /// Builds the term.
    pub build: fn() -> Box<dyn Any + Send>,
}

inventory::collect!(EnvPlugin);
inventory::collect!(AlgoPlugin);
inventory::collect!(RewardTermPlugin);

/// Every registered plugin, sorted by name.
pub struct Registry {
    envs: Vec<&'static EnvPlugin>,
    algos: Vec<&'static AlgoPlugin>,
    reward_terms: Vec<&'static RewardTermPlugin>,
}

fn check_unique(kind: &'static str, mut names: Vec<String>) -> Result<()> {
    names.sort();
    for w in names.windows(2) {
        if w[0] == w[1] {
            return Err(ZooError::DuplicatePlugin {
                kind,
                name: w[0].clone(),
            });
        }
    }
    Ok(())
}

impl Registry {
    /// Gathers every plugin linked into the program.
    pub fn collect() -> Result<Self> {
        Self::from_parts(
            inventory::iter::<EnvPlugin>.into_iter().collect(),
            inventory::iter::<AlgoPlugin>.into_iter().collect(),
            inventory::iter::<RewardTermPlugin>.into_iter().collect(),
        )
    }

    /// A registry of the given plugins (checked for duplicates and sorted).
    pub fn from_parts(
        mut envs: Vec<&'static EnvPlugin>,
        mut algos: Vec<&'static AlgoPlugin>,
        mut reward_terms: Vec<&'static RewardTermPlugin>,
    ) -> Result<Self> {
        check_unique("env", envs.iter().map(|p| p.name.to_string()).collect())?;
        check_unique(
            "algorithm",
            algos.iter().map(|p| p.name.to_string()).collect(),
        )?;
        check_unique(
            "reward term",
            reward_terms
                .iter()
                .map(|p| format!("{}/{}", p.env, p.name))
                .collect(),
        )?;
        envs.sort_by_key(|p| p.name);
        algos.sort_by_key(|p| p.name);
        reward_terms.sort_by_key(|p| (p.env, p.name));
        Ok(Self {
            envs,
            algos,
            reward_terms,
        })
    }

    /// All env plugins, by name.
    #[must_use]
    pub fn envs(&self) -> &[&'static EnvPlugin] {
        &self.envs
    }

    /// All algorithm plugins, by name.
    #[must_use]
    pub fn algos(&self) -> &[&'static AlgoPlugin] {
        &self.algos
    }

    /// All reward-term plugins, by env then name.
    #[must_use]
    pub fn reward_term_plugins(&self) -> &[&'static RewardTermPlugin] {
        &self.reward_terms
    }

    /// Adds a weight of 0 for every plugin reward term registered for env `env` to `weights`
    /// (keeping weights already there), so an env's default `[env.rewards]` lists them all.
    pub fn add_plugin_term_weights(
        &self,
        env: &str,
        weights: &mut std::collections::BTreeMap<String, f64>,
    ) {
        for p in self.reward_terms.iter().filter(|p| p.env == env) {
            weights.entry(p.name.to_string()).or_insert(0.0);
        }
    }

    /// The env plugin called `name`, or an error listing the registered ones.
    pub fn env(&self, name: &str) -> Result<&'static EnvPlugin> {
        self.envs
            .iter()
            .copied()
            .find(|p| p.name == name)
            .ok_or_else(|| ZooError::UnknownEnv {
                name: name.to_string(),
                known: self.envs.iter().map(|p| p.name.to_string()).collect(),
            })
    }

    /// The algorithm plugin called `name`, or an error listing the registered ones.
    pub fn algo(&self, name: &str) -> Result<&'static AlgoPlugin> {
        self.algos
            .iter()
            .copied()
            .find(|p| p.name == name)
            .ok_or_else(|| ZooError::UnknownAlgo {
                name: name.to_string(),
                known: self.algos.iter().map(|p| p.name.to_string()).collect(),
            })
    }

    /// The plugin reward terms registered for env `env`, as terms over context `C`.
    ///
    /// A plugin whose term is not over `C` is an error naming it, and so is a registered env
    /// whose [`EnvPlugin::reward_context`] is not `C` (what `zoo info` shows must be what the env
    /// builds its terms over).
    pub fn reward_terms<C: ?Sized + 'static>(
        &self,
        env: &str,
    ) -> Result<Vec<Box<dyn crate::reward::RewardTerm<C>>>> {
        let asked = std::any::type_name::<C>();
        if let Some(p) = self.envs.iter().find(|p| p.name == env) {
            let declared = p.reward_context.map(|f| f());
            if declared != Some(asked) {
                return Err(ZooError::Env(format!(
                    "env `{env}` builds its reward terms over `{asked}` but its plugin declares {}: set `reward_context: Some(std::any::type_name::<{}>)` in its EnvPlugin",
                    declared.map_or_else(|| "no reward context".to_string(), |d| format!("`{d}`")),
                    asked.rsplit("::").next().unwrap_or(asked)
                )));
            }
        }
        self.reward_terms
            .iter()
            .filter(|p| p.env == env)
            .map(|p| {
                (p.build)().downcast::<Box<dyn crate::reward::RewardTerm<C>>>().map(|b| *b).map_err(|_| {
                    ZooError::Env(format!(
                        "reward-term plugin `{}` for env `{env}` is not a term over this env's reward context",
                        p.name
                    ))
                })
            })
            .collect()
    }
}

/// A serde `[env]` config type that builds its env: implementing it gives an env plugin its
/// [`EnvPlugin::default_config`] and [`EnvPlugin::build`] as [`default_env_config::<C>`] and
/// [`build_env::<C>`].
pub trait EnvConfig: Default + serde::Serialize + serde::de::DeserializeOwned {
    /// The env's registered name, under which plugin reward terms are looked up.
    const NAME: &'static str;
    /// The reward-term weights (`[env.rewards]`).
    fn reward_weights_mut(&mut self) -> &mut std::collections::BTreeMap<String, f64>;
    /// Builds one env instance from this config.
    fn build(&self, registry: &Registry) -> Result<Box<dyn MultiAgentEnv>>;
}

/// The default `[env]` section of `C`: `C::default()` with a weight of 0 added for every plugin
/// reward term registered for `C::NAME` (see [`Registry::add_plugin_term_weights`]).
pub fn default_env_config<C: EnvConfig>(registry: &Registry) -> Table {
    let mut cfg = C::default();
    registry.add_plugin_term_weights(C::NAME, cfg.reward_weights_mut());
    crate::config::table_of(&cfg)
}

/// Reads a resolved `[env]` section as `C` and builds its env ([`EnvConfig::build`]).
pub fn build_env<C: EnvConfig>(
    table: &Table,
    registry: &Registry,
) -> Result<Box<dyn MultiAgentEnv>> {
    let cfg: C = crate::config::from_table(table, "env")?;
    cfg.build(registry)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cfg(_: &Registry) -> Table {
        Table::new()
    }

    fn build(_: &Table, _: &Registry) -> Result<Box<dyn MultiAgentEnv>> {
        Err(ZooError::Env("not built in this test".into()))
    }

    static B: EnvPlugin = EnvPlugin {
        name: "b",
        about: "",
        default_config: cfg,
        build,
        reward_context: None,
    };
    static A: EnvPlugin = EnvPlugin {
        name: "a",
        about: "",
        default_config: cfg,
        build,
        reward_context: None,
    };
    static A2: EnvPlugin = EnvPlugin {
        name: "a",
        about: "",
        default_config: cfg,
        build,
        reward_context: None,
    };

    struct Ctx;
    static WITH_CTX: EnvPlugin = EnvPlugin {
        name: "with-ctx",
        about: "",
        default_config: cfg,
        build,
        reward_context: Some(std::any::type_name::<Ctx>),
    };

    /// Terms are built over the context the env declares; asking over another type, or for an
    /// env that declares none, is an error naming both.
    #[test]
    fn reward_terms_are_over_the_declared_context() {
        let r = Registry::from_parts(vec![&WITH_CTX, &A], vec![], vec![]).unwrap();
        assert!(r.reward_terms::<Ctx>("with-ctx").unwrap().is_empty());
        let e = r.reward_terms::<u8>("with-ctx").err().unwrap().to_string();
        assert!(
            e.contains("`u8`") && e.contains("registry::tests::Ctx`"),
            "{e}"
        );
        let e = r.reward_terms::<Ctx>("a").err().unwrap().to_string();
        assert!(e.contains("declares no reward context"), "{e}");
    }

    #[test]
    fn sorted_and_duplicates_are_an_error() {
        let r = Registry::from_parts(vec![&B, &A], vec![], vec![]).unwrap();
        assert_eq!(
            r.envs().iter().map(|p| p.name).collect::<Vec<_>>(),
            vec!["a", "b"]
        );
        let e = Registry::from_parts(vec![&A, &B, &A2], vec![], vec![])
            .err()
            .unwrap();
        assert!(
            matches!(e, ZooError::DuplicatePlugin { kind: "env", .. }),
            "{e}"
        );
        let e = r.env("c").err().unwrap().to_string();
        assert!(e.contains("unknown env `c`") && e.contains("a, b"), "{e}");
    }
}

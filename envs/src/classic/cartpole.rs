//! CartPole-v1, as Gymnasium defines it (`gymnasium/envs/classic_control/cartpole.py`).
//!
//! Dynamics of Barto, Sutton & Anderson (1983) with Euler integration at tau = 0.02 s; force ±10 N;
//! terminated when |x| > 2.4 m or |theta| > 12°; reward +1 every step (the terminating step
//! included); truncated at 500 steps; initial state U(-0.05, 0.05)^4. Observation
//! `[x, x_dot, theta, theta_dot]`, action `Discrete(2)` (0 pushes left, 1 right).

use super::{config_err, load, save, seeded};
use rand::Rng as _;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use zoo_core::env::Done;
use zoo_core::registry::{build_env, default_env_config};
use zoo_core::reward::FnTerm;
use zoo_core::rng::Rng;
use zoo_core::{
    EnvConfig, EnvOut, EnvPlugin, EnvSpec, InfoSpec, MultiAgentEnv, Reduce, Registry, RewardSet,
    RewardTerm, Space, ZooError,
};

const GRAVITY: f64 = 9.8;
const MASS_CART: f64 = 1.0;
const MASS_POLE: f64 = 0.1;
const TOTAL_MASS: f64 = MASS_CART + MASS_POLE;
const HALF_LENGTH: f64 = 0.5;
const POLE_MASS_LENGTH: f64 = MASS_POLE * HALF_LENGTH;
const FORCE_MAG: f64 = 10.0;
const TAU: f64 = 0.02;
const THETA_THRESHOLD: f64 = 12.0 * 2.0 * std::f64::consts::PI / 360.0;
const X_THRESHOLD: f64 = 2.4;
const NAME: &str = "cartpole";

/// The `[env]` section of `cartpole`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CartPoleConfig {
    /// Truncation limit (Gymnasium's `max_episode_steps` for v1: 500).
    pub max_episode_steps: usize,
    /// Reward-term weights (`alive` = 1.0 is Gymnasium's reward).
    pub rewards: BTreeMap<String, f64>,
}

impl Default for CartPoleConfig {
    fn default() -> Self {
        Self {
            max_episode_steps: 500,
            rewards: BTreeMap::from([("alive".to_string(), 1.0)]),
        }
    }
}

/// What CartPole's reward terms see after a step.
pub struct CartPoleCtx {
    /// State after the step.
    pub state: [f64; 4],
    /// Whether the step terminated the episode.
    pub terminated: bool,
}

fn terms(registry: &Registry) -> Result<Vec<Box<dyn RewardTerm<CartPoleCtx>>>, ZooError> {
    let mut t: Vec<Box<dyn RewardTerm<CartPoleCtx>>> =
        vec![Box::new(FnTerm::new("alive", |_: &CartPoleCtx| 1.0))];
    t.extend(registry.reward_terms::<CartPoleCtx>(NAME)?);
    Ok(t)
}

/// The CartPole-v1 env.
pub struct CartPole {
    spec: EnvSpec,
    state: [f64; 4],
    steps: usize,
    rng: Rng,
    rewards: RewardSet<CartPoleCtx>,
}

#[derive(Serialize, Deserialize)]
struct Saved {
    state: [f64; 4],
    steps: usize,
    rng: Rng,
}

impl CartPole {
    /// Builds the env from its config.
    pub fn new(cfg: &CartPoleConfig, registry: &Registry) -> Result<Self, ZooError> {
        let rewards = RewardSet::from_weights(terms(registry)?, &cfg.rewards, "env.rewards")
            .map_err(config_err)?;
        let high = [
            X_THRESHOLD * 2.0,
            f64::from(f32::MAX),
            THETA_THRESHOLD * 2.0,
            f64::from(f32::MAX),
        ];
        let mut info: Vec<InfoSpec> = rewards
            .names()
            .map(|n| InfoSpec::new(format!("reward/{n}"), Reduce::Sum, "reward"))
            .collect();
        info.shrink_to_fit();
        let spec = EnvSpec {
            name: NAME.into(),
            agents: vec![zoo_core::AgentSpec {
                name: "agent".into(),
                observation: Space::Box {
                    low: high.iter().map(|h| -*h as f32).collect(),
                    high: high.iter().map(|h| *h as f32).collect(),
                },
                action: Space::Discrete(2),
                slots: None,
            }],
            state: Space::Box {
                low: high.iter().map(|h| -*h as f32).collect(),
                high: high.iter().map(|h| *h as f32).collect(),
            },
            max_episode_steps: cfg.max_episode_steps,
            info,
            state_slots: None,
        };
        Ok(Self {
            spec,
            state: [0.0; 4],
            steps: 0,
            rng: seeded(0),
            rewards,
        })
    }

    fn write_obs(&self, out: &mut EnvOut<'_>) {
        for i in 0..4 {
            out.obs[i] = self.state[i] as f32;
            out.state[i] = self.state[i] as f32;
        }
    }
}

impl MultiAgentEnv for CartPole {
    fn spec(&self) -> &EnvSpec {
        &self.spec
    }

    fn reset(&mut self, seed: Option<u64>, mut out: EnvOut<'_>) {
        if let Some(s) = seed {
            self.rng = seeded(s);
        }
        for v in &mut self.state {
            *v = self.rng.random_range(-0.05..0.05);
        }
        self.steps = 0;
        self.write_obs(&mut out);
        out.rewards.fill(0.0);
        out.info.fill(0.0);
    }

    fn step(&mut self, actions: &[f32], mut out: EnvOut<'_>) -> Done {
        let [x, x_dot, theta, theta_dot] = self.state;
        let force = if actions[0] >= 0.5 {
            FORCE_MAG
        } else {
            -FORCE_MAG
        };
        let (sin, cos) = theta.sin_cos();
        let temp = (force + POLE_MASS_LENGTH * theta_dot * theta_dot * sin) / TOTAL_MASS;
        let theta_acc = (GRAVITY * sin - cos * temp)
            / (HALF_LENGTH * (4.0 / 3.0 - MASS_POLE * cos * cos / TOTAL_MASS));
        let x_acc = temp - POLE_MASS_LENGTH * theta_acc * cos / TOTAL_MASS;
        // Gymnasium's "euler" integrator: positions from the old velocities.
        self.state = [
            x + TAU * x_dot,
            x_dot + TAU * x_acc,
            theta + TAU * theta_dot,
            theta_dot + TAU * theta_acc,
        ];
        self.steps += 1;
        let [x, _, theta, _] = self.state;
        let terminated = !(-X_THRESHOLD..=X_THRESHOLD).contains(&x)
            || !(-THETA_THRESHOLD..=THETA_THRESHOLD).contains(&theta);
        let truncated = !terminated && self.steps >= self.spec.max_episode_steps;
        out.rewards[0] = self.rewards.evaluate(&CartPoleCtx {
            state: self.state,
            terminated,
        });
        out.info.copy_from_slice(self.rewards.values());
        self.write_obs(&mut out);
        Done {
            terminated,
            truncated,
        }
    }

    fn save_state(&self) -> Option<Vec<u8>> {
        save(&Saved {
            state: self.state,
            steps: self.steps,
            rng: self.rng.clone(),
        })
    }

    fn load_state(&mut self, bytes: &[u8]) -> Result<(), String> {
        let s: Saved = load(bytes)?;
        self.state = s.state;
        self.steps = s.steps;
        self.rng = s.rng;
        Ok(())
    }
}

impl EnvConfig for CartPoleConfig {
    const NAME: &'static str = NAME;
    fn reward_weights_mut(&mut self) -> &mut BTreeMap<String, f64> {
        &mut self.rewards
    }
    fn build(&self, registry: &Registry) -> Result<Box<dyn MultiAgentEnv>, ZooError> {
        Ok(Box::new(CartPole::new(self, registry)?))
    }
}

inventory::submit! {
    EnvPlugin { name: NAME, about: "CartPole-v1 (Gymnasium): balance a pole on a cart; Discrete(2), 500-step episodes", default_config: default_env_config::<CartPoleConfig>, build: build_env::<CartPoleConfig>, reward_context: Some(std::any::type_name::<CartPoleCtx>) }
}

#[cfg(test)]
mod tests {
    use super::*;
    use zoo_core::EnvBuffers;

    fn env() -> CartPole {
        CartPole::new(
            &CartPoleConfig::default(),
            &Registry::from_parts(vec![], vec![], vec![]).unwrap(),
        )
        .unwrap()
    }

    #[test]
    fn one_step_matches_hand_computed_dynamics() {
        let mut e = env();
        e.state = [0.01, 0.02, 0.03, 0.04];
        let mut b = EnvBuffers::new(e.spec());
        let d = e.step(&[1.0], b.out());
        // Hand-computed from Gymnasium's equations for this state and force +10.
        let (sin, cos) = 0.03f64.sin_cos();
        let temp = (10.0 + 0.05 * 0.04 * 0.04 * sin) / 1.1;
        let tacc = (9.8 * sin - cos * temp) / (0.5 * (4.0 / 3.0 - 0.1 * cos * cos / 1.1));
        let xacc = temp - 0.05 * tacc * cos / 1.1;
        let want = [
            0.01 + 0.02 * 0.02,
            0.02 + 0.02 * xacc,
            0.03 + 0.02 * 0.04,
            0.04 + 0.02 * tacc,
        ];
        assert_eq!(b.obs.len(), want.len());
        for (got, want) in b.obs.iter().zip(want) {
            assert!((f64::from(*got) - want).abs() < 1e-6);
        }
        assert_eq!(b.rewards[0], 1.0);
        assert!(!d.terminated && !d.truncated);
    }

    #[test]
    fn terminates_past_the_angle_and_truncates_at_500() {
        let mut e = env();
        let mut b = EnvBuffers::new(e.spec());
        e.reset(Some(3), b.out());
        assert!(b.obs.iter().all(|v| v.abs() <= 0.05));
        e.state = [0.0, 0.0, 0.25, 0.0];
        let d = e.step(&[0.0], b.out());
        assert!(d.terminated && b.rewards[0] == 1.0);
        e.state = [0.0; 4];
        e.steps = 499;
        let d = e.step(&[0.0], b.out());
        assert!(d.truncated && !d.terminated);
    }
}

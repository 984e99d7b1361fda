//! `point-goal`: a point mass in the plane pushed towards a random goal — an env plugin written
//! only against zoo-core's public API, the worked example of "Extending zoo" in the README.
//!
//! Observation `[x, y, vx, vy, gx, gy]`, action `Box(2)` force in [-1, 1] N on a 1 kg mass, dt 0.1 s,
//! velocity damped by 10 % per step; reward terms `distance` (−|p − g|, weight 1) and `effort`
//! (−|a|², weight 0.01); terminated when within 0.05 m of the goal; truncated at 100 steps.

use rand::{Rng as _, SeedableRng};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use zoo_core::env::Done;
use zoo_core::registry::{build_env, default_env_config};
use zoo_core::reward::FnTerm;
use zoo_core::rng::Rng;
use zoo_core::{
    AgentSpec, EnvConfig, EnvOut, EnvPlugin, EnvSpec, InfoSpec, MultiAgentEnv, Reduce, Registry,
    RewardSet, RewardTerm, Space, ZooError,
};

const NAME: &str = "point-goal";

/// The `[env]` section of `point-goal`.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PointGoalConfig {
    /// Truncation limit, steps.
    pub max_episode_steps: usize,
    /// Reward-term weights.
    pub rewards: BTreeMap<String, f64>,
}

impl Default for PointGoalConfig {
    fn default() -> Self {
        Self {
            max_episode_steps: 100,
            rewards: BTreeMap::from([("distance".into(), 1.0), ("effort".into(), 0.01)]),
        }
    }
}

/// What the reward terms see after a step.
pub struct PointGoalCtx {
    /// Distance to the goal, m.
    pub distance: f32,
    /// The applied force, N.
    pub force: [f32; 2],
}

/// The env.
pub struct PointGoal {
    spec: EnvSpec,
    state: [f32; 6],
    steps: usize,
    rng: Rng,
    rewards: RewardSet<PointGoalCtx>,
}

#[derive(Serialize, Deserialize)]
struct Saved {
    state: [f32; 6],
    steps: usize,
    rng: Rng,
}

impl MultiAgentEnv for PointGoal {
    fn spec(&self) -> &EnvSpec {
        &self.spec
    }

    fn reset(&mut self, seed: Option<u64>, out: EnvOut<'_>) {
        if let Some(s) = seed {
            self.rng = Rng::seed_from_u64(s);
        }
        let mut u = || self.rng.random_range(-1.0f32..1.0);
        self.state = [u(), u(), 0.0, 0.0, u(), u()];
        self.steps = 0;
        out.obs.copy_from_slice(&self.state);
        out.state.copy_from_slice(&self.state);
        out.rewards.fill(0.0);
        out.info.fill(0.0);
    }

    fn step(&mut self, actions: &[f32], out: EnvOut<'_>) -> Done {
        let force = [actions[0].clamp(-1.0, 1.0), actions[1].clamp(-1.0, 1.0)];
        let [x, y, vx, vy, gx, gy] = self.state;
        let (vx, vy) = (0.9 * vx + 0.1 * force[0], 0.9 * vy + 0.1 * force[1]);
        self.state = [x + 0.1 * vx, y + 0.1 * vy, vx, vy, gx, gy];
        self.steps += 1;
        let distance = ((self.state[0] - gx).powi(2) + (self.state[1] - gy).powi(2)).sqrt();
        out.rewards[0] = self.rewards.evaluate(&PointGoalCtx { distance, force });
        out.info.copy_from_slice(self.rewards.values());
        out.obs.copy_from_slice(&self.state);
        out.state.copy_from_slice(&self.state);
        let terminated = distance < 0.05;
        Done {
            terminated,
            truncated: !terminated && self.steps >= self.spec.max_episode_steps,
        }
    }

    fn save_state(&self) -> Option<Vec<u8>> {
        serde_json::to_vec(&Saved {
            state: self.state,
            steps: self.steps,
            rng: self.rng.clone(),
        })
        .ok()
    }

    fn load_state(&mut self, bytes: &[u8]) -> Result<(), String> {
        let s: Saved = serde_json::from_slice(bytes).map_err(|e| e.to_string())?;
        (self.state, self.steps, self.rng) = (s.state, s.steps, s.rng);
        Ok(())
    }
}

impl EnvConfig for PointGoalConfig {
    const NAME: &'static str = NAME;
    fn reward_weights_mut(&mut self) -> &mut BTreeMap<String, f64> {
        &mut self.rewards
    }
    fn build(&self, registry: &Registry) -> Result<Box<dyn MultiAgentEnv>, ZooError> {
        build(self, registry)
    }
}

fn build(cfg: &PointGoalConfig, registry: &Registry) -> Result<Box<dyn MultiAgentEnv>, ZooError> {
    let mut terms: Vec<Box<dyn RewardTerm<PointGoalCtx>>> = vec![
        Box::new(FnTerm::new("distance", |c: &PointGoalCtx| -c.distance)),
        Box::new(FnTerm::new("effort", |c: &PointGoalCtx| {
            -(c.force[0].powi(2) + c.force[1].powi(2))
        })),
    ];
    terms.extend(registry.reward_terms::<PointGoalCtx>(NAME)?);
    let rewards = RewardSet::from_weights(terms, &cfg.rewards, "env.rewards")?;
    let spec = EnvSpec {
        name: NAME.into(),
        agents: vec![AgentSpec {
            name: "agent".into(),
            observation: Space::unbounded(6),
            action: Space::uniform_box(2, -1.0, 1.0),
            slots: None,
        }],
        state: Space::unbounded(6),
        max_episode_steps: cfg.max_episode_steps,
        info: rewards
            .names()
            .map(|n| InfoSpec::new(format!("reward/{n}"), Reduce::Sum, "reward"))
            .collect(),
        state_slots: None,
    };
    Ok(Box::new(PointGoal {
        spec,
        state: [0.0; 6],
        steps: 0,
        rng: Rng::seed_from_u64(0),
        rewards,
    }))
}

inventory::submit! {
    EnvPlugin { name: NAME, about: "point mass reaching a goal (env plugin example); Box(2) force, 100-step episodes", default_config: default_env_config::<PointGoalConfig>, build: build_env::<PointGoalConfig>, reward_context: Some(std::any::type_name::<PointGoalCtx>) }
}

//! Pendulum-v1, as Gymnasium defines it (`gymnasium/envs/classic_control/pendulum.py`).
//!
//! theta_ddot = 3g/(2l)·sin(theta) + 3/(m l²)·u with g = 10, m = l = 1, dt = 0.05 s (semi-implicit
//! Euler: velocity first, clipped to ±8 rad/s, then angle); torque clipped to ±2 N·m; reward
//! `-(angle² + 0.1·theta_dot² + 0.001·u²)` on the pre-step state, with the angle normalised to
//! [-π, π); never terminates, truncated at 200 steps; initial theta ~ U(-π, π), theta_dot ~ U(-1, 1).
//! Observation `[cos theta, sin theta, theta_dot]`, action `Box(1)` in [-2, 2].

use super::{config_err, load, save, seeded};
use rand::Rng as _;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::f64::consts::PI;
use zoo_core::env::Done;
use zoo_core::registry::{build_env, default_env_config};
use zoo_core::reward::FnTerm;
use zoo_core::rng::Rng;
use zoo_core::{
    AgentSpec, EnvConfig, EnvOut, EnvPlugin, EnvSpec, InfoSpec, MultiAgentEnv, Reduce, Registry,
    RewardSet, RewardTerm, Space, ZooError,
};

const MAX_SPEED: f64 = 8.0;
const MAX_TORQUE: f64 = 2.0;
const DT: f64 = 0.05;
const MASS: f64 = 1.0;
const LENGTH: f64 = 1.0;
const NAME: &str = "pendulum";

/// The `[env]` section of `pendulum`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PendulumConfig {
    /// Truncation limit (200 in Pendulum-v1).
    pub max_episode_steps: usize,
    /// Gravity, m/s² (Gymnasium's `g`, default 10).
    pub g: f64,
    /// Reward-term weights; Gymnasium's cost is `angle + 0.1 velocity + 0.001 torque`.
    pub rewards: BTreeMap<String, f64>,
}

impl Default for PendulumConfig {
    fn default() -> Self {
        Self {
            max_episode_steps: 200,
            g: 10.0,
            rewards: BTreeMap::from([
                ("angle".to_string(), -1.0),
                ("velocity".to_string(), -0.1),
                ("torque".to_string(), -0.001),
            ]),
        }
    }
}

/// What Pendulum's reward terms see: the state before the step and the applied torque.
pub struct PendulumCtx {
    /// Angle before the step, rad (0 = upright).
    pub theta: f64,
    /// Angular velocity before the step, rad/s.
    pub theta_dot: f64,
    /// Clipped torque, N·m.
    pub torque: f64,
}

/// Wraps an angle into [-π, π).
#[must_use]
pub fn angle_normalize(x: f64) -> f64 {
    (x + PI).rem_euclid(2.0 * PI) - PI
}

fn terms(registry: &Registry) -> Result<Vec<Box<dyn RewardTerm<PendulumCtx>>>, ZooError> {
    let mut t: Vec<Box<dyn RewardTerm<PendulumCtx>>> = vec![
        Box::new(FnTerm::new("angle", |c: &PendulumCtx| {
            angle_normalize(c.theta).powi(2) as f32
        })),
        Box::new(FnTerm::new("velocity", |c: &PendulumCtx| {
            (c.theta_dot * c.theta_dot) as f32
        })),
        Box::new(FnTerm::new("torque", |c: &PendulumCtx| {
            (c.torque * c.torque) as f32
        })),
    ];
    t.extend(registry.reward_terms::<PendulumCtx>(NAME)?);
    Ok(t)
}

/// The Pendulum-v1 env.
pub struct Pendulum {
    spec: EnvSpec,
    g: f64,
    theta: f64,
    theta_dot: f64,
    steps: usize,
    rng: Rng,
    rewards: RewardSet<PendulumCtx>,
}

#[derive(Serialize, Deserialize)]
struct Saved {
    theta: f64,
    theta_dot: f64,
    steps: usize,
    rng: Rng,
}

impl Pendulum {
    /// Builds the env from its config.
    pub fn new(cfg: &PendulumConfig, registry: &Registry) -> Result<Self, ZooError> {
        let rewards = RewardSet::from_weights(terms(registry)?, &cfg.rewards, "env.rewards")
            .map_err(config_err)?;
        let obs = Space::Box {
            low: vec![-1.0, -1.0, -MAX_SPEED as f32],
            high: vec![1.0, 1.0, MAX_SPEED as f32],
        };
        let spec = EnvSpec {
            name: NAME.into(),
            agents: vec![AgentSpec {
                name: "agent".into(),
                observation: obs.clone(),
                action: Space::uniform_box(1, -MAX_TORQUE as f32, MAX_TORQUE as f32),
                slots: None,
            }],
            state: obs,
            max_episode_steps: cfg.max_episode_steps,
            info: rewards
                .names()
                .map(|n| InfoSpec::new(format!("reward/{n}"), Reduce::Sum, "reward"))
                .collect(),
            state_slots: None,
        };
        Ok(Self {
            spec,
            g: cfg.g,
            theta: 0.0,
            theta_dot: 0.0,
            steps: 0,
            rng: seeded(0),
            rewards,
        })
    }

    fn write_obs(&self, out: &mut EnvOut<'_>) {
        let o = [
            self.theta.cos() as f32,
            self.theta.sin() as f32,
            self.theta_dot as f32,
        ];
        out.obs.copy_from_slice(&o);
        out.state.copy_from_slice(&o);
    }
}

impl MultiAgentEnv for Pendulum {
    fn spec(&self) -> &EnvSpec {
        &self.spec
    }

    fn reset(&mut self, seed: Option<u64>, mut out: EnvOut<'_>) {
        if let Some(s) = seed {
            self.rng = seeded(s);
        }
        self.theta = self.rng.random_range(-PI..PI);
        self.theta_dot = self.rng.random_range(-1.0..1.0);
        self.steps = 0;
        self.write_obs(&mut out);
        out.rewards.fill(0.0);
        out.info.fill(0.0);
    }

    fn step(&mut self, actions: &[f32], mut out: EnvOut<'_>) -> Done {
        let u = f64::from(actions[0]).clamp(-MAX_TORQUE, MAX_TORQUE);
        let u = if u.is_nan() { 0.0 } else { u };
        out.rewards[0] = self.rewards.evaluate(&PendulumCtx {
            theta: self.theta,
            theta_dot: self.theta_dot,
            torque: u,
        });
        out.info.copy_from_slice(self.rewards.values());
        let acc =
            3.0 * self.g / (2.0 * LENGTH) * self.theta.sin() + 3.0 / (MASS * LENGTH * LENGTH) * u;
        self.theta_dot = (self.theta_dot + acc * DT).clamp(-MAX_SPEED, MAX_SPEED);
        self.theta += self.theta_dot * DT;
        self.steps += 1;
        self.write_obs(&mut out);
        Done {
            terminated: false,
            truncated: self.steps >= self.spec.max_episode_steps,
        }
    }

    fn save_state(&self) -> Option<Vec<u8>> {
        save(&Saved {
            theta: self.theta,
            theta_dot: self.theta_dot,
            steps: self.steps,
            rng: self.rng.clone(),
        })
    }

    fn load_state(&mut self, bytes: &[u8]) -> Result<(), String> {
        let s: Saved = load(bytes)?;
        (self.theta, self.theta_dot, self.steps, self.rng) = (s.theta, s.theta_dot, s.steps, s.rng);
        Ok(())
    }
}

impl EnvConfig for PendulumConfig {
    const NAME: &'static str = NAME;
    fn reward_weights_mut(&mut self) -> &mut BTreeMap<String, f64> {
        &mut self.rewards
    }
    fn build(&self, registry: &Registry) -> Result<Box<dyn MultiAgentEnv>, ZooError> {
        Ok(Box::new(Pendulum::new(self, registry)?))
    }
}

inventory::submit! {
    EnvPlugin { name: NAME, about: "Pendulum-v1 (Gymnasium): swing up and hold a pendulum; Box(1) torque, 200-step episodes", default_config: default_env_config::<PendulumConfig>, build: build_env::<PendulumConfig>, reward_context: Some(std::any::type_name::<PendulumCtx>) }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn step_matches_gymnasium_equations_and_reward() {
        let mut e = Pendulum::new(
            &PendulumConfig::default(),
            &Registry::from_parts(vec![], vec![], vec![]).unwrap(),
        )
        .unwrap();
        e.theta = 1.0;
        e.theta_dot = 0.5;
        let (mut o, mut s, mut r, mut i) = ([0.0; 3], [0.0; 3], [0.0; 1], [0.0; 3]);
        let d = e.step(
            &[5.0],
            EnvOut {
                obs: &mut o,
                state: &mut s,
                rewards: &mut r,
                info: &mut i,
            },
        );
        let want_r = -(1.0f64 + 0.1 * 0.25 + 0.001 * 4.0);
        assert!((f64::from(r[0]) - want_r).abs() < 1e-5, "{}", r[0]);
        let thdot = 0.5 + (15.0 * 1.0f64.sin() + 3.0 * 2.0) * 0.05;
        let th = 1.0 + thdot * 0.05;
        assert!(
            (f64::from(o[0]) - th.cos()).abs() < 1e-6 && (f64::from(o[2]) - thdot).abs() < 1e-6
        );
        assert!(!d.terminated && !d.truncated);
        assert!((angle_normalize(3.0 * PI) + PI).abs() < 1e-12);
    }
}

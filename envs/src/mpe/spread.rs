//! `mpe-spread`: PettingZoo's `simple_spread_v3` (cooperative navigation), now maintained in Farama's
//! MPE2 package. Reimplemented from the published sources: `mpe2/simple_spread/simple_spread.py`
//! (scenario), `mpe2/_mpe_utils/core.py` (world physics) and `mpe2/_mpe_utils/simple_env.py`
//! (actions, rewards, limits); PettingZoo's `pettingzoo/mpe/...` held the same files before MPE
//! moved out to MPE2.
//! MPE2's `simple_spread_v4` differs from v3 only when `terminate_on_success=True` (off by default),
//! so with the defaults below this env is v3 and v4 alike.
//!
//! # Reward convention
//!
//! `out.rewards[i]` is agent *i*'s PettingZoo reward for the step,
//! `r_i = (1 - local_ratio) · G + local_ratio · L_i`, where the global part
//! `G = -Σ_landmarks min_agents ‖p_agent - p_landmark‖` is shared by every agent and the local part
//! `L_i = -#{j ≠ i : ‖p_i - p_j‖ < 0.3}` is −1 per other agent that agent *i* overlaps.
//!
//! - *Per-agent episode return* (what PettingZoo hands each agent; zoo's `return_mean/agentK`):
//!   `R_i = Σ_{t=1..25} r_{i,t}`. zoo's `return_mean` is the mean of `R_i` over the agents.
//! - *Team episode return* as HARL reports it: HARL's MPE wrapper
//!   (`harl/envs/pettingzoo_mpe/pettingzoo_mpe_env.py`) gives every agent the step reward
//!   `total_reward = Σ_i r_{i,t}`, and its logger (`harl/common/base_logger.py`) averages that over
//!   agents (identical values) and sums it over the episode, so HARL's "episode reward" is
//!   `Σ_t Σ_i r_{i,t} = Σ_i R_i` — the **sum over agents** of the per-agent returns, i.e.
//!   `N × return_mean` here (3× for the default N = 3), not the per-agent return. With N = 3 and
//!   `local_ratio` 0.5 the step's team reward is `1.5·G − (colliding pairs)`, since each colliding
//!   pair costs both of its agents.
//! - HARL's shipped config (`harl/configs/envs_cfgs/pettingzoo_mpe.yaml`) names `simple_spread_v2`
//!   with `continuous_actions: True`; v2 predates the v3 dynamics fix below and the 1.24.3
//!   continuous-action fix, so HARL's numbers are on slightly different dynamics. HARL builds the env
//!   with `max_cycles + 1` and truncates after `max_cycles` (25) steps itself, so episodes are 25
//!   steps there too.
//!
//! The info scalars `reward/global` and `reward/collisions` are the *mean over agents* of each
//! weighted term, so they add up to the mean per-agent reward (multiply by N for HARL's team reward).
//!
//! # Facts taken from the source
//!
//! - World (`core.py` `World`): 2-D positions, `dt = 0.1`, `damping = 0.25`,
//!   `contact_force = 1e2`, `contact_margin = 1e-3`; entity mass 1.0, `max_speed = None`,
//!   `accel = None`, `u_noise = None`.
//! - Scenario (`simple_spread.py` `make_world`): N agents (`agent_0`…) and N landmarks, `dim_c = 2`;
//!   agents `collide = True`, `silent = True`, `size = 0.15`; landmarks `collide = False`,
//!   `movable = False` (default size 0.05, which enters nothing here: landmarks never collide).
//! - Reset (`reset_world`): every agent's position ~ U(-1, 1)², then every landmark's; velocities 0.
//! - Actions (`simple_env.py` `_set_action`): discrete `Discrete(5)` = [no-op, left, right, down, up]
//!   giving u = (0,0), (−1,0), (+1,0), (0,−1), (0,+1); continuous `Box(0, 1, (5,))` (clipped by
//!   `ClipOutOfBoundsWrapper`) giving `u = (a[2] − a[1], a[4] − a[3])`, `a[0]` unused. That is the
//!   mapping since PettingZoo 1.24.3 (PR #1144, "continuous actions move in the same direction as
//!   the discrete case") and in MPE2; before it the signs were reversed (`a[1] − a[2]`). Then
//!   `u *= sensitivity` with `sensitivity = 5.0` since `accel` is `None`.
//! - Step (`World.step`): force = u; plus, for every pair a < b of colliding entities (here agent
//!   pairs only), with `δ = p_a − p_b`, `d = ‖δ‖`, `d_min = size_a + size_b = 0.3`, `k = 1e-3`:
//!   `pen = k · logaddexp(0, −(d − d_min)/k)` (softplus penetration), `F = 1e2 · δ / d · pen`, added
//!   to a and subtracted from b — computed on the positions *before* the step. Then
//!   (`integrate_state`, v3 order) `p += v·dt`, `v = v·(1 − damping) + F/m·dt`: the position moves
//!   with the *previous* velocity. That order is the fix asked for in PettingZoo issue #962
//!   (PR #965, released with the v3 versions of the MPE envs); the v2-era `core.py` updated the
//!   velocity first and moved with the new one.
//! - Rewards (`reward`, `global_reward`, `_execute_world_step`): on the positions after the step,
//!   `r_i = G·(1 − local_ratio) + L_i·local_ratio` as above; collision test `d < 0.3` (strict).
//! - Observation (`observation`), per agent, 6N floats (18 for N = 3):
//!   `[v_self(2), p_self(2), p_landmark − p_self (2N), p_other − p_self (2(N−1), roster order
//!   skipping self), comm of the others (2(N−1), always 0: agents are silent)]`, cast to f32.
//!   Unbounded `Box`.
//! - Global state (`state()`): the concatenation of all agents' observations in roster order
//!   (54 floats for N = 3); zoo's [`EnvSpec::state`] is the same, for centralised critics.
//! - Limits: `max_cycles = 25` steps, then truncated; never terminated. Defaults `N = 3`,
//!   `local_ratio = 0.5` (asserted to lie in [0, 1]), `continuous_actions = False`.
//!
//! # Deviations
//!
//! - The initial positions come from zoo's own generator ([`Rng`], reseeded by `reset(Some(seed))`),
//!   not from NumPy's, so a seed does not give PettingZoo's layout; the distribution is the same.
//! - Physics runs in f64 as NumPy does; rewards are written as f32.
//! - A discrete action is rounded to the nearest integer; one outside 0..5 (or NaN) acts as a
//!   no-op where PettingZoo's `AssertOutOfBoundsWrapper` raises; a NaN continuous component counts
//!   as 0 where NumPy's clip would keep the NaN.
//! - Two agents at exactly the same position get no contact force between them (PettingZoo divides
//!   by the zero distance and produces NaN).

use crate::classic::{config_err, load, save, seeded};
use rand::Rng as _;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use zoo_core::config::ConfigError;
use zoo_core::env::Done;
use zoo_core::registry::{build_env, default_env_config};
use zoo_core::reward::FnTerm;
use zoo_core::rng::Rng;
use zoo_core::{
    AgentSpec, EnvConfig, EnvOut, EnvPlugin, EnvSpec, InfoSpec, MultiAgentEnv, Reduce, Registry,
    RewardSet, RewardTerm, Space, ZooError,
};

/// Simulation time step (`World.dt`).
pub const DT: f64 = 0.1;
/// Velocity damping per step (`World.damping`).
pub const DAMPING: f64 = 0.25;
/// Contact stiffness (`World.contact_force`).
pub const CONTACT_FORCE: f64 = 1e2;
/// Softplus width of the contact penetration (`World.contact_margin`).
pub const CONTACT_MARGIN: f64 = 1e-3;
/// Agent radius (`agent.size` in `make_world`).
pub const AGENT_SIZE: f64 = 0.15;
/// Entity mass (`Entity.initial_mass`).
pub const MASS: f64 = 1.0;
/// Control gain applied to `u` when `accel` is `None` (`sensitivity` in `_set_action`).
pub const SENSITIVITY: f64 = 5.0;
/// Distance under which an agent counts as covering a landmark (`benchmark_data`'s 0.1).
pub const COVER_RADIUS: f64 = 0.1;
/// Discrete actions: no-op, left, right, down, up.
pub const NUM_ACTIONS: usize = 5;
const NAME: &str = "mpe-spread";
/// Names of the two built-in reward terms, weighted by `1 - local_ratio` and `local_ratio`.
const BUILTIN_TERMS: [&str; 2] = ["global", "collisions"];

/// The `[env]` section of `mpe-spread`; the defaults are `simple_spread_v3`'s.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SpreadConfig {
    /// Number of agents, and of landmarks (PettingZoo's `N`, default 3).
    pub n_agents: usize,
    /// Weight of the local (collision) reward; the global reward gets `1 - local_ratio` (0.5).
    pub local_ratio: f64,
    /// Episode length in steps, then truncated (25).
    pub max_cycles: usize,
    /// `false`: `Discrete(5)` actions; `true`: `Box(5)` in [0, 1] (values outside are clipped).
    pub continuous_actions: bool,
    /// Weights of plugin reward terms registered for `mpe-spread`. The built-in `global` and
    /// `collisions` terms are weighted by `local_ratio` alone and cannot be set here.
    pub rewards: BTreeMap<String, f64>,
}

impl Default for SpreadConfig {
    fn default() -> Self {
        Self {
            n_agents: 3,
            local_ratio: 0.5,
            max_cycles: 25,
            continuous_actions: false,
            rewards: BTreeMap::new(),
        }
    }
}

/// What `mpe-spread`'s reward terms see after a step, for one agent at a time.
#[derive(Clone, Debug, Default)]
pub struct SpreadCtx {
    /// The agent whose reward is being evaluated.
    pub agent: usize,
    /// PettingZoo's global reward: minus the sum over landmarks of the distance to the nearest agent.
    pub global: f64,
    /// Per agent, the number of other agents it overlaps (distance < 0.3).
    pub collisions: Vec<u32>,
    /// Agent positions after the step.
    pub agent_pos: Vec<[f64; 2]>,
    /// Agent velocities after the step.
    pub agent_vel: Vec<[f64; 2]>,
    /// Landmark positions.
    pub landmark_pos: Vec<[f64; 2]>,
}

fn terms(registry: &Registry) -> Result<Vec<Box<dyn RewardTerm<SpreadCtx>>>, ZooError> {
    let mut t: Vec<Box<dyn RewardTerm<SpreadCtx>>> = vec![
        Box::new(FnTerm::new(BUILTIN_TERMS[0], |c: &SpreadCtx| {
            c.global as f32
        })),
        Box::new(FnTerm::new(BUILTIN_TERMS[1], |c: &SpreadCtx| {
            -(c.collisions[c.agent] as f32)
        })),
    ];
    t.extend(registry.reward_terms::<SpreadCtx>(NAME)?);
    Ok(t)
}

fn invalid(key: &str, reason: impl Into<String>) -> ZooError {
    config_err(ConfigError::Invalid {
        key: key.into(),
        reason: reason.into(),
    })
}

fn dist(a: [f64; 2], b: [f64; 2]) -> f64 {
    let (dx, dy) = (a[0] - b[0], a[1] - b[1]);
    (dx * dx + dy * dy).sqrt()
}

/// `log(exp(0) + exp(z))`, evaluated as NumPy's `logaddexp(0, z)` does.
fn logaddexp0(z: f64) -> f64 {
    if z == 0.0 {
        std::f64::consts::LN_2
    } else if z > 0.0 {
        z + (-z).exp().ln_1p()
    } else {
        z.exp().ln_1p()
    }
}

/// The contact force on agent `a` from agent `b` (`World.get_collision_force`); `b` gets its negative.
#[must_use]
pub fn contact_force(pa: [f64; 2], pb: [f64; 2]) -> [f64; 2] {
    let delta = [pa[0] - pb[0], pa[1] - pb[1]];
    let d = (delta[0] * delta[0] + delta[1] * delta[1]).sqrt();
    if d == 0.0 {
        return [0.0; 2];
    }
    let d_min = 2.0 * AGENT_SIZE;
    let pen = logaddexp0(-(d - d_min) / CONTACT_MARGIN) * CONTACT_MARGIN;
    [
        CONTACT_FORCE * delta[0] / d * pen,
        CONTACT_FORCE * delta[1] / d * pen,
    ]
}

/// The control `u` (before the ×5 sensitivity) of one discrete action.
#[must_use]
pub fn discrete_u(action: f32) -> [f64; 2] {
    // NaN casts to 0 (no-op); anything outside 0..5 is a no-op too.
    match action.round() as i64 {
        1 => [-1.0, 0.0],
        2 => [1.0, 0.0],
        3 => [0.0, -1.0],
        4 => [0.0, 1.0],
        _ => [0.0, 0.0],
    }
}

/// The control `u` (before the ×5 sensitivity) of one continuous action `[_, left, right, down, up]`.
#[must_use]
pub fn continuous_u(action: &[f32]) -> [f64; 2] {
    let c = |x: f32| if x.is_nan() { 0.0 } else { x.clamp(0.0, 1.0) };
    // The difference is taken in f32, as NumPy does on the float32 action array.
    [
        f64::from(c(action[2]) - c(action[1])),
        f64::from(c(action[4]) - c(action[3])),
    ]
}

/// The `mpe-spread` env.
pub struct MpeSpread {
    spec: EnvSpec,
    n: usize,
    continuous: bool,
    local_ratio: f64,
    agent_pos: Vec<[f64; 2]>,
    agent_vel: Vec<[f64; 2]>,
    landmark_pos: Vec<[f64; 2]>,
    force: Vec<[f64; 2]>,
    steps: usize,
    rng: Rng,
    rewards: RewardSet<SpreadCtx>,
    ctx: SpreadCtx,
    term_sums: Vec<f32>,
}

/// f64 values stored as their bit patterns, so a save/load round trip is exact.
#[derive(Serialize, Deserialize)]
struct Saved {
    agent_pos: Vec<[u64; 2]>,
    agent_vel: Vec<[u64; 2]>,
    landmark_pos: Vec<[u64; 2]>,
    steps: usize,
    rng: Rng,
}

fn to_bits(v: &[[f64; 2]]) -> Vec<[u64; 2]> {
    v.iter().map(|p| [p[0].to_bits(), p[1].to_bits()]).collect()
}

fn from_bits(v: &[[u64; 2]], n: usize, what: &str) -> Result<Vec<[f64; 2]>, String> {
    if v.len() != n {
        return Err(format!(
            "saved state has {} {what}, this env has {n}",
            v.len()
        ));
    }
    Ok(v.iter()
        .map(|p| [f64::from_bits(p[0]), f64::from_bits(p[1])])
        .collect())
}

impl MpeSpread {
    /// Builds the env from its config.
    pub fn new(cfg: &SpreadConfig, registry: &Registry) -> Result<Self, ZooError> {
        let n = cfg.n_agents;
        if n == 0 {
            return Err(invalid("env.n_agents", "needs at least one agent"));
        }
        if !(0.0..=1.0).contains(&cfg.local_ratio) {
            return Err(invalid(
                "env.local_ratio",
                format!(
                    "a proportion in [0, 1] (PettingZoo asserts it), got {}",
                    cfg.local_ratio
                ),
            ));
        }
        if cfg.max_cycles == 0 {
            return Err(invalid("env.max_cycles", "must be at least 1"));
        }
        let mut weights = cfg.rewards.clone();
        for (name, w) in BUILTIN_TERMS
            .iter()
            .zip([1.0 - cfg.local_ratio, cfg.local_ratio])
        {
            if weights.insert((*name).to_string(), w).is_some() {
                return Err(invalid(
                    &format!("env.rewards.{name}"),
                    "the built-in terms are weighted by env.local_ratio; set that instead",
                ));
            }
        }
        let rewards = RewardSet::from_weights(terms(registry)?, &weights, "env.rewards")
            .map_err(config_err)?;
        let obs_dim = 6 * n;
        let action = if cfg.continuous_actions {
            Space::uniform_box(NUM_ACTIONS, 0.0, 1.0)
        } else {
            Space::Discrete(NUM_ACTIONS)
        };
        let mut info: Vec<InfoSpec> = rewards
            .names()
            .map(|t| InfoSpec::new(format!("reward/{t}"), Reduce::Sum, "reward"))
            .collect();
        info.push(InfoSpec::new("collisions", Reduce::Sum, "1"));
        info.push(InfoSpec::new("landmarks_covered", Reduce::Last, "1"));
        info.push(InfoSpec::new("landmark_dist", Reduce::Last, "1"));
        let spec = EnvSpec {
            name: NAME.into(),
            agents: (0..n)
                .map(|i| AgentSpec {
                    name: format!("agent_{i}"),
                    observation: Space::unbounded(obs_dim),
                    action: action.clone(),
                    slots: None,
                })
                .collect(),
            state: Space::unbounded(obs_dim * n),
            max_episode_steps: cfg.max_cycles,
            info,
            state_slots: None,
        };
        let n_terms = rewards.len();
        Ok(Self {
            spec,
            n,
            continuous: cfg.continuous_actions,
            local_ratio: cfg.local_ratio,
            agent_pos: vec![[0.0; 2]; n],
            agent_vel: vec![[0.0; 2]; n],
            landmark_pos: vec![[0.0; 2]; n],
            force: vec![[0.0; 2]; n],
            steps: 0,
            rng: seeded(0),
            rewards,
            ctx: SpreadCtx {
                collisions: vec![0; n],
                agent_pos: vec![[0.0; 2]; n],
                agent_vel: vec![[0.0; 2]; n],
                landmark_pos: vec![[0.0; 2]; n],
                ..SpreadCtx::default()
            },
            term_sums: vec![0.0; n_terms],
        })
    }

    /// The weight of the local (collision) reward.
    #[must_use]
    pub fn local_ratio(&self) -> f64 {
        self.local_ratio
    }

    /// Agent positions.
    #[must_use]
    pub fn agent_pos(&self) -> &[[f64; 2]] {
        &self.agent_pos
    }

    /// Agent velocities.
    #[must_use]
    pub fn agent_vel(&self) -> &[[f64; 2]] {
        &self.agent_vel
    }

    /// Landmark positions.
    #[must_use]
    pub fn landmark_pos(&self) -> &[[f64; 2]] {
        &self.landmark_pos
    }

    /// Sets the world state (positions and velocities), e.g. to replay a known configuration.
    ///
    /// # Panics
    /// If a slice's length is not the number of agents.
    pub fn set_state(
        &mut self,
        agent_pos: &[[f64; 2]],
        agent_vel: &[[f64; 2]],
        landmark_pos: &[[f64; 2]],
    ) {
        self.agent_pos.copy_from_slice(agent_pos);
        self.agent_vel.copy_from_slice(agent_vel);
        self.landmark_pos.copy_from_slice(landmark_pos);
    }

    /// One step of `World.step`: action and contact forces on the old positions, then integration.
    fn physics(&mut self, actions: &[f32]) {
        let n = self.n;
        for i in 0..n {
            let u = if self.continuous {
                continuous_u(&actions[i * NUM_ACTIONS..(i + 1) * NUM_ACTIONS])
            } else {
                discrete_u(actions[i])
            };
            self.force[i] = [u[0] * SENSITIVITY, u[1] * SENSITIVITY];
        }
        for a in 0..n {
            for b in a + 1..n {
                let f = contact_force(self.agent_pos[a], self.agent_pos[b]);
                for (k, fk) in f.iter().enumerate() {
                    self.force[a][k] += fk;
                    self.force[b][k] -= fk;
                }
            }
        }
        for i in 0..n {
            let (p, v, f) = (
                &mut self.agent_pos[i],
                &mut self.agent_vel[i],
                self.force[i],
            );
            for k in 0..2 {
                p[k] += v[k] * DT;
                v[k] *= 1.0 - DAMPING;
                v[k] += f[k] / MASS * DT;
            }
        }
    }

    /// Rewards and info for the current (post-step) state.
    fn score(&mut self, out: &mut EnvOut<'_>) {
        let n = self.n;
        let mut global = 0.0;
        let (mut covered, mut dist_sum) = (0usize, 0.0);
        for lm in &self.landmark_pos {
            let d = self
                .agent_pos
                .iter()
                .map(|p| dist(*p, *lm))
                .fold(f64::INFINITY, f64::min);
            global -= d;
            dist_sum += d;
            covered += usize::from(d < COVER_RADIUS);
        }
        let mut pairs = 0u32;
        self.ctx.collisions.fill(0);
        for a in 0..n {
            for b in a + 1..n {
                if dist(self.agent_pos[a], self.agent_pos[b]) < 2.0 * AGENT_SIZE {
                    self.ctx.collisions[a] += 1;
                    self.ctx.collisions[b] += 1;
                    pairs += 1;
                }
            }
        }
        self.ctx.global = global;
        self.ctx.agent_pos.copy_from_slice(&self.agent_pos);
        self.ctx.agent_vel.copy_from_slice(&self.agent_vel);
        self.ctx.landmark_pos.copy_from_slice(&self.landmark_pos);
        self.term_sums.fill(0.0);
        for i in 0..n {
            self.ctx.agent = i;
            out.rewards[i] = self.rewards.evaluate(&self.ctx);
            for (s, v) in self.term_sums.iter_mut().zip(self.rewards.values()) {
                *s += v;
            }
        }
        let t = self.term_sums.len();
        for (dst, s) in out.info[..t].iter_mut().zip(&self.term_sums) {
            *dst = s / n as f32;
        }
        out.info[t] = pairs as f32;
        out.info[t + 1] = covered as f32;
        out.info[t + 2] = (dist_sum / n as f64) as f32;
    }

    fn write_obs(&self, out: &mut EnvOut<'_>) {
        let n = self.n;
        let dim = 6 * n;
        for i in 0..n {
            let o = &mut out.obs[i * dim..(i + 1) * dim];
            let (p, v) = (self.agent_pos[i], self.agent_vel[i]);
            o[0] = v[0] as f32;
            o[1] = v[1] as f32;
            o[2] = p[0] as f32;
            o[3] = p[1] as f32;
            let mut k = 4;
            for lm in &self.landmark_pos {
                o[k] = (lm[0] - p[0]) as f32;
                o[k + 1] = (lm[1] - p[1]) as f32;
                k += 2;
            }
            for (j, q) in self.agent_pos.iter().enumerate() {
                if j != i {
                    o[k] = (q[0] - p[0]) as f32;
                    o[k + 1] = (q[1] - p[1]) as f32;
                    k += 2;
                }
            }
            // Communication of the other agents: silent, so always zero.
            o[k..].fill(0.0);
        }
        out.state.copy_from_slice(out.obs);
    }
}

impl MultiAgentEnv for MpeSpread {
    fn spec(&self) -> &EnvSpec {
        &self.spec
    }

    fn reset(&mut self, seed: Option<u64>, mut out: EnvOut<'_>) {
        if let Some(s) = seed {
            self.rng = seeded(s);
        }
        // `reset_world`: agents first, then landmarks; x then y; velocities zero.
        for i in 0..self.n {
            self.agent_pos[i] = [
                self.rng.random_range(-1.0..1.0),
                self.rng.random_range(-1.0..1.0),
            ];
            self.agent_vel[i] = [0.0; 2];
        }
        for i in 0..self.n {
            self.landmark_pos[i] = [
                self.rng.random_range(-1.0..1.0),
                self.rng.random_range(-1.0..1.0),
            ];
        }
        self.steps = 0;
        self.write_obs(&mut out);
        out.rewards.fill(0.0);
        out.info.fill(0.0);
    }

    fn step(&mut self, actions: &[f32], mut out: EnvOut<'_>) -> Done {
        self.physics(actions);
        self.steps += 1;
        self.score(&mut out);
        self.write_obs(&mut out);
        Done {
            terminated: false,
            truncated: self.steps >= self.spec.max_episode_steps,
        }
    }

    fn save_state(&self) -> Option<Vec<u8>> {
        save(&Saved {
            agent_pos: to_bits(&self.agent_pos),
            agent_vel: to_bits(&self.agent_vel),
            landmark_pos: to_bits(&self.landmark_pos),
            steps: self.steps,
            rng: self.rng.clone(),
        })
    }

    fn load_state(&mut self, bytes: &[u8]) -> Result<(), String> {
        let s: Saved = load(bytes)?;
        let agent_pos = from_bits(&s.agent_pos, self.n, "agent positions")?;
        let agent_vel = from_bits(&s.agent_vel, self.n, "agent velocities")?;
        let landmark_pos = from_bits(&s.landmark_pos, self.n, "landmarks")?;
        (self.agent_pos, self.agent_vel, self.landmark_pos) = (agent_pos, agent_vel, landmark_pos);
        self.steps = s.steps;
        self.rng = s.rng;
        Ok(())
    }
}

impl EnvConfig for SpreadConfig {
    const NAME: &'static str = NAME;
    fn reward_weights_mut(&mut self) -> &mut BTreeMap<String, f64> {
        &mut self.rewards
    }
    fn build(&self, registry: &Registry) -> Result<Box<dyn MultiAgentEnv>, ZooError> {
        Ok(Box::new(MpeSpread::new(self, registry)?))
    }
}

inventory::submit! {
    EnvPlugin { name: NAME, about: "MPE simple_spread_v3 (PettingZoo/MPE2): N agents cover N landmarks without colliding; Discrete(5) or Box(5), 25-step episodes", default_config: default_env_config::<SpreadConfig>, build: build_env::<SpreadConfig>, reward_context: Some(std::any::type_name::<SpreadCtx>) }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use zoo_core::EnvBuffers;

    fn registry() -> Registry {
        Registry::from_parts(vec![], vec![], vec![]).unwrap()
    }

    fn env_with(cfg: SpreadConfig) -> MpeSpread {
        MpeSpread::new(&cfg, &registry()).unwrap()
    }

    fn env() -> MpeSpread {
        env_with(SpreadConfig::default())
    }

    fn continuous() -> MpeSpread {
        env_with(SpreadConfig {
            continuous_actions: true,
            ..SpreadConfig::default()
        })
    }

    fn info(e: &MpeSpread, b: &EnvBuffers, name: &str) -> f32 {
        let i = e.spec().info.iter().position(|s| s.name == name).unwrap();
        b.info[i]
    }

    // A state of mpe2's `simple_spread_v4` (v3 dynamics) with agents 0 and 1 overlapping.
    const POS: [[f64; 2]; 3] = [[0.1, 0.2], [0.3, 0.1], [-0.5, 0.6]];
    const VEL: [[f64; 2]; 3] = [[0.2, -0.1], [0.0, 0.3], [-0.4, 0.05]];
    const LM: [[f64; 2]; 3] = [[0.5, 0.5], [-0.7, -0.2], [0.0, -0.9]];

    // Observations (agents concatenated) and rewards after each step from that state, printed by
    // mpe2 1.2.0 (`simple_spread_v4.parallel_env(N=3, local_ratio=0.5, max_cycles=25)` with the
    // world state overwritten after `reset`; `scripts/mpe_spread_reference.py` reprints them).
    // Discrete actions per step: [2,3,0], [1,4,2], [0,0,3]; continuous ones: see
    // `mpe_matches_mpe2_reference_continuous`. This implementation reproduced every f32
    // observation bit for bit when these were recorded; the tests allow 1e-6.
    #[rustfmt::skip]
    const DISCRETE_OBS: [[f32; 54]; 3] = [
        [-0.033281572, 0.26664078, 0.12, 0.19, 0.38, 0.31, -0.82, -0.39, -0.12, -1.09, 0.18, -0.06, -0.66, 0.415, 0.0, 0.0, 0.0, 0.0, 0.6832816, -0.6166408, 0.3, 0.13, 0.2, 0.37, -1.0, -0.33, -0.3, -1.03, -0.18, 0.06, -0.84, 0.475, 0.0, 0.0, 0.0, 0.0, -0.3, 0.0375, -0.54, 0.605, 1.04, -0.105, -0.16, -0.805, 0.54, -1.505, 0.66, -0.415, 0.84, -0.475, 0.0, 0.0, 0.0, 0.0],
        [-1.5710111, 0.5486639, 0.116671845, 0.21666408, 0.38332817, 0.28333592, -0.81667185, -0.41666406, -0.116671845, -1.116664, 0.25165632, -0.14832816, -0.68667185, 0.3920859, 0.0, 0.0, 0.0, 0.0, 1.558511, -0.3111639, 0.36832815, 0.06833592, 0.13167185, 0.43166408, -1.0683281, -0.2683359, -0.36832815, -0.9683359, -0.25165632, 0.14832816, -0.93832815, 0.5404141, 0.0, 0.0, 0.0, 0.0, 0.275, 0.028125, -0.57, 0.60875, 1.07, -0.10875, -0.13, -0.80875, 0.57, -1.50875, 0.68667185, -0.3920859, 0.93832815, -0.5404141, 0.0, 0.0, 0.0, 0.0],
        [-1.2461759, 0.4515291, -0.040429264, 0.27153048, 0.5404293, 0.22846954, -0.65957075, -0.47153047, 0.040429264, -1.1715305, 0.5646085, -0.23431094, -0.5020707, 0.34003204, 0.0, 0.0, 0.0, 0.0, 1.2368009, -0.2734041, 0.5241793, 0.03721953, -0.024179265, 0.46278048, -1.2241793, -0.23721953, -0.5241793, -0.93721956, -0.5646085, 0.23431094, -1.0666792, 0.57434297, 0.0, 0.0, 0.0, 0.0, 0.20625, -0.47890624, -0.5425, 0.6115625, 1.0425, -0.1115625, -0.1575, -0.8115625, 0.5425, -1.5115625, 0.5020707, -0.34003204, 1.0666792, -0.57434297, 0.0, 0.0, 0.0, 0.0],
    ];
    #[rustfmt::skip]
    const DISCRETE_REW: [[f64; 3]; 3] = [
        [-1.6570707513957894, -1.6570707513957894, -1.1570707513957894],
        [-1.6532262463140994, -1.6532262463140994, -1.1532262463140994],
        [-1.1740218271035423, -1.1740218271035423, -1.1740218271035423],
    ];
    #[rustfmt::skip]
    const CONTINUOUS_OBS: [[f32; 54]; 2] = [
        [-0.18328159, 0.4166408, 0.12, 0.19, 0.38, 0.31, -0.82, -0.39, -0.12, -1.09, 0.18, -0.06, -0.66, 0.415, 0.0, 0.0, 0.0, 0.0, 0.18328157, -0.116640784, 0.3, 0.13, 0.2, 0.37, -1.0, -0.33, -0.3, -1.03, -0.18, 0.06, -0.84, 0.475, 0.0, 0.0, 0.0, 0.0, -0.3, -0.2125, -0.54, 0.605, 1.04, -0.105, -0.16, -0.805, 0.54, -1.505, 0.66, -0.415, 0.84, -0.475, 0.0, 0.0, 0.0, 0.0],
        [-1.1835111, 1.1611639, 0.101671845, 0.23166408, 0.39832816, 0.2683359, -0.80167186, -0.43166408, -0.101671845, -1.131664, 0.21665631, -0.11332816, -0.67167187, 0.35208592, 0.0, 0.0, 0.0, 0.0, 0.9335111, -0.8861639, 0.31832817, 0.118335925, 0.18167184, 0.38166407, -1.0183282, -0.31833592, -0.31832817, -1.0183359, -0.21665631, 0.11332816, -0.88832814, 0.46541408, 0.0, 0.0, 0.0, 0.0, -0.225, -0.159375, -0.57, 0.58375, 1.07, -0.08375, -0.13, -0.78375, 0.57, -1.48375, 0.67167187, -0.35208592, 0.88832814, -0.46541408, 0.0, 0.0, 0.0, 0.0],
    ];
    #[rustfmt::skip]
    const CONTINUOUS_REW: [[f64; 3]; 2] = [
        [-1.6570707513957894, -1.6570707513957894, -1.1570707513957894],
        [-1.6420425926155935, -1.6420425926155935, -1.1420425926155935],
    ];

    fn replay(
        e: &mut MpeSpread,
        actions: &[Vec<f32>],
        want_obs: &[[f32; 54]],
        want_rew: &[[f64; 3]],
    ) {
        let mut b = EnvBuffers::new(e.spec());
        e.set_state(&POS, &VEL, &LM);
        for (t, a) in actions.iter().enumerate() {
            let d = e.step(a, b.out());
            assert!(!d.any(), "step {t}");
            for (k, (got, want)) in b.obs.iter().zip(&want_obs[t]).enumerate() {
                assert!(
                    (got - want).abs() <= 1e-6,
                    "step {t} obs[{k}]: {got} vs mpe2 {want}"
                );
            }
            for (i, want) in want_rew[t].iter().enumerate() {
                let got = f64::from(b.rewards[i]);
                assert!((got - want).abs() <= 1e-6, "step {t} reward {i}: {got}");
            }
            assert_eq!(b.state, b.obs);
        }
    }

    #[test]
    fn mpe_matches_mpe2_reference_discrete() {
        let acts = [
            vec![2.0, 3.0, 0.0],
            vec![1.0, 4.0, 2.0],
            vec![0.0, 0.0, 3.0],
        ];
        replay(&mut env(), &acts, &DISCRETE_OBS, &DISCRETE_REW);
    }

    #[test]
    fn mpe_matches_mpe2_reference_continuous() {
        let acts = [
            vec![
                0.0, 0.2, 0.9, 0.1, 0.4, 0.5, 1.0, 0.0, 0.3, 0.3, 0.0, 0.0, 0.0, 0.7, 0.2,
            ],
            vec![
                1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.6, 0.1, 0.9, 0.0, 0.3, 0.3, 0.3, 0.3, 0.3,
            ],
        ];
        replay(&mut continuous(), &acts, &CONTINUOUS_OBS, &CONTINUOUS_REW);
    }

    #[test]
    fn mpe_one_step_matches_hand_computed_dynamics() {
        let mut e = env();
        let mut b = EnvBuffers::new(e.spec());
        // Agents 0 and 1 overlap by 0.1 (distance 0.2 < 0.3); agent 2 is far away.
        e.set_state(
            &[[0.0, 0.0], [0.2, 0.0], [5.0, 5.0]],
            &[[0.1, 0.0], [0.0, 0.0], [0.0, -0.2]],
            &[[1.0, 1.0], [-1.0, 1.0], [0.0, -1.0]],
        );
        e.step(&[4.0, 1.0, 0.0], b.out()); // up, left, no-op
        // Softplus penetration k·ln(1 + e^{-(d - d_min)/k}) with k = 1e-3, d = 0.2, d_min = 0.3.
        let pen = 1e-3 * (1.0 + (100.0f64).exp()).ln();
        let f = 1e2 * pen; // |F|, pushing agent 0 to -x and agent 1 to +x.
        // p' = p + v·dt; v' = 0.75·v + (5·u + F)·dt.
        let want_pos = [[0.01, 0.0], [0.2, 0.0], [5.0, 4.98]];
        let want_vel = [
            [0.075 - f * 0.1, 5.0 * 0.1],
            [(-5.0 + f) * 0.1, 0.0],
            [0.0, -0.15],
        ];
        for i in 0..3 {
            for k in 0..2 {
                assert!(
                    (e.agent_pos()[i][k] - want_pos[i][k]).abs() < 1e-12,
                    "pos {i}{k}"
                );
                assert!(
                    (e.agent_vel()[i][k] - want_vel[i][k]).abs() < 1e-12,
                    "vel {i}{k}"
                );
            }
        }
        assert!((f - 10.0).abs() < 1e-9, "deep contact: force ≈ 1e2 · 0.1");
        // Far apart, the contact force vanishes; exactly at contact it is 1e2·k·ln 2.
        assert!(contact_force([0.0, 0.0], [1.0, 0.0])[0].abs() < 1e-300);
        let at = contact_force([0.0, 0.0], [0.0, 0.3]);
        assert!((at[1] + 1e2 * 1e-3 * std::f64::consts::LN_2).abs() < 1e-9 && at[0] == 0.0);
        assert_eq!(contact_force([0.5, 0.5], [0.5, 0.5]), [0.0, 0.0]);
    }

    #[test]
    fn mpe_observation_layout() {
        let mut e = env();
        let mut b = EnvBuffers::new(e.spec());
        assert_eq!(e.spec().agents[0].observation.flat_dim(), 18);
        assert_eq!(e.spec().state.flat_dim(), 54);
        e.set_state(
            &[[0.1, 0.2], [0.3, -0.4], [-0.5, 0.6]],
            &[[1.0, 2.0], [3.0, 4.0], [5.0, 6.0]],
            &[[0.0, 0.0], [1.0, 1.0], [-1.0, 0.5]],
        );
        e.write_obs(&mut b.out());
        let f = |x: f64| x as f32;
        let agent1: Vec<f32> = [
            3.0,
            4.0,
            0.3,
            -0.4, // own velocity, own position
            -0.3,
            0.4,
            0.7,
            1.4,
            -1.3,
            0.9, // landmarks - self
            0.1 - 0.3,
            0.2 + 0.4,
            -0.5 - 0.3,
            0.6 + 0.4, // agents 0 and 2 - self
            0.0,
            0.0,
            0.0,
            0.0, // communication (silent)
        ]
        .iter()
        .map(|v| f(*v))
        .collect();
        for (k, want) in agent1.iter().enumerate() {
            assert!(
                (b.obs[18 + k] - want).abs() < 1e-6,
                "obs[{k}] {} vs {want}",
                b.obs[18 + k]
            );
        }
        assert_eq!(&b.obs[0..4], &[1.0, 2.0, 0.1, 0.2]);
        assert_eq!(
            &b.obs[36 + 10..36 + 14],
            &[f(0.1 + 0.5), f(0.2 - 0.6), f(0.3 + 0.5), f(-0.4 - 0.6)]
        );
        assert_eq!(b.state, b.obs);
        let big = env_with(SpreadConfig {
            n_agents: 4,
            ..SpreadConfig::default()
        });
        assert_eq!(big.spec().agents[3].observation.flat_dim(), 24);
        assert_eq!(big.spec().state.flat_dim(), 96);
        assert_eq!(big.spec().agents[3].name, "agent_3");
    }

    #[test]
    fn mpe_reward_for_a_known_configuration() {
        for lr in [0.5, 0.2] {
            let mut e = env_with(SpreadConfig {
                local_ratio: lr,
                ..SpreadConfig::default()
            });
            let mut b = EnvBuffers::new(e.spec());
            // Agents 0 and 1 overlap; zero velocities so no-ops leave the positions unchanged.
            e.set_state(
                &[[0.0, 0.0], [0.2, 0.0], [1.0, 1.0]],
                &[[0.0; 2]; 3],
                &[[0.0, 0.05], [1.0, 1.0], [-1.0, -1.0]],
            );
            e.step(&[0.0; 3], b.out());
            assert_eq!(e.agent_pos()[2], [1.0, 1.0]);
            let g = -(0.05 + 0.0 + 2f64.sqrt());
            let want = [(1.0 - lr) * g - lr, (1.0 - lr) * g - lr, (1.0 - lr) * g];
            for (i, w) in want.iter().enumerate() {
                assert!(
                    (f64::from(b.rewards[i]) - w).abs() < 1e-6,
                    "lr {lr} agent {i}"
                );
            }
            assert!((f64::from(info(&e, &b, "reward/global")) - (1.0 - lr) * g).abs() < 1e-6);
            assert!((f64::from(info(&e, &b, "reward/collisions")) + lr * 2.0 / 3.0).abs() < 1e-6);
            assert_eq!(info(&e, &b, "collisions"), 1.0);
            assert_eq!(info(&e, &b, "landmarks_covered"), 2.0);
            assert!((f64::from(info(&e, &b, "landmark_dist")) + g / 3.0).abs() < 1e-6);
            let mean = b.rewards.iter().sum::<f32>() / 3.0;
            let terms = info(&e, &b, "reward/global") + info(&e, &b, "reward/collisions");
            assert!(
                (mean - terms).abs() < 1e-6,
                "logged terms add up to the mean reward"
            );
        }
    }

    #[test]
    fn mpe_truncates_at_25_steps_and_never_terminates() {
        let mut e = env();
        let mut b = EnvBuffers::new(e.spec());
        e.reset(Some(1), b.out());
        assert!(b.obs[..4].iter().all(|v| v.abs() <= 1.0) && b.obs[0] == 0.0 && b.obs[1] == 0.0);
        assert!(b.rewards.iter().chain(&b.info).all(|v| *v == 0.0));
        for t in 1..=25 {
            let d = e.step(&[(t % 5) as f32, 1.0, 2.0], b.out());
            assert!(!d.terminated);
            assert_eq!(d.truncated, t == 25, "step {t}");
        }
        assert_eq!(e.spec().max_episode_steps, 25);
    }

    fn rollout(e: &mut MpeSpread, seed: Option<u64>, steps: usize, act_seed: u64) -> Vec<f32> {
        let mut b = EnvBuffers::new(e.spec());
        let mut r = Rng::seed_from_u64(act_seed);
        let dim = e.spec().total_act_dim();
        e.reset(seed, b.out());
        let mut trace = b.obs.clone();
        for _ in 0..steps {
            let a: Vec<f32> = (0..dim)
                .map(|_| {
                    if e.continuous {
                        r.random_range(0.0..1.0)
                    } else {
                        r.random_range(0..5) as f32
                    }
                })
                .collect();
            e.step(&a, b.out());
            trace.extend_from_slice(&b.obs);
            trace.extend_from_slice(&b.rewards);
            trace.extend_from_slice(&b.info);
        }
        trace
    }

    #[test]
    fn mpe_same_seed_gives_the_same_trajectory() {
        let (mut a, mut b) = (env(), env());
        let ta = rollout(&mut a, Some(7), 25, 1);
        assert_eq!(ta, rollout(&mut b, Some(7), 25, 1));
        assert_ne!(ta, rollout(&mut b, Some(8), 25, 1));
        // `None` continues the generator: the next episode starts elsewhere.
        let next = rollout(&mut a, None, 25, 1);
        assert_ne!(ta[..18], next[..18]);
        let mut c = env();
        rollout(&mut c, Some(7), 25, 1);
        assert_eq!(next, rollout(&mut c, None, 25, 1));
    }

    #[test]
    fn mpe_save_load_round_trip_is_exact() {
        for cont in [false, true] {
            let make = || if cont { continuous() } else { env() };
            let mut a = make();
            rollout(&mut a, Some(3), 10, 5);
            let saved = a.save_state().unwrap();
            let cont_a = rollout(&mut a, None, 25, 6);
            let mut b = make();
            b.load_state(&saved).unwrap();
            assert_eq!(b.steps, 10);
            assert_eq!(cont_a, rollout(&mut b, None, 25, 6));
            // Mid-episode: same steps after loading.
            let mut c = make();
            let mut bufs = EnvBuffers::new(c.spec());
            c.reset(Some(4), bufs.out());
            c.step(&vec![0.5; c.spec().total_act_dim()], bufs.out());
            let mid = c.save_state().unwrap();
            let mut d = make();
            d.load_state(&mid).unwrap();
            assert_eq!(
                (c.agent_pos(), c.agent_vel(), c.landmark_pos()),
                (d.agent_pos(), d.agent_vel(), d.landmark_pos())
            );
            assert!(
                env_with(SpreadConfig {
                    n_agents: 2,
                    ..SpreadConfig::default()
                })
                .load_state(&mid)
                .is_err()
            );
            assert!(d.load_state(b"not json").is_err());
        }
    }

    #[test]
    fn mpe_discrete_and_continuous_actions_map_alike() {
        assert_eq!(discrete_u(0.0), [0.0, 0.0]);
        assert_eq!(discrete_u(1.0), [-1.0, 0.0]); // left
        assert_eq!(discrete_u(2.0), [1.0, 0.0]); // right
        assert_eq!(discrete_u(3.0), [0.0, -1.0]); // down
        assert_eq!(discrete_u(4.0), [0.0, 1.0]); // up
        assert_eq!(discrete_u(7.0), [0.0, 0.0]);
        assert_eq!(discrete_u(f32::NAN), [0.0, 0.0]);
        assert_eq!(continuous_u(&[0.3, 0.0, 1.0, 0.0, 0.0]), [1.0, 0.0]); // a[0] is unused
        assert_eq!(continuous_u(&[0.0, -3.0, 7.0, 0.5, f32::NAN]), [1.0, -0.5]); // clipped to [0, 1]
        assert_eq!(continuous_u(&[0.0, 0.25, 0.0, 0.0, 0.75]), [-0.25, 0.75]);
        // A one-hot continuous action drives exactly like the discrete one.
        let (mut d, mut c) = (env(), continuous());
        let (mut bd, mut bc) = (EnvBuffers::new(d.spec()), EnvBuffers::new(c.spec()));
        d.reset(Some(11), bd.out());
        c.reset(Some(11), bc.out());
        assert_eq!(bd.obs, bc.obs);
        let mut r = Rng::seed_from_u64(2);
        for _ in 0..25 {
            let ks: Vec<usize> = (0..3).map(|_| r.random_range(0..5)).collect();
            let da: Vec<f32> = ks.iter().map(|k| *k as f32).collect();
            let mut ca = vec![0.0f32; 15];
            for (i, k) in ks.iter().enumerate() {
                ca[i * 5 + k] = 1.0;
            }
            d.step(&da, bd.out());
            c.step(&ca, bc.out());
            assert_eq!(bd.obs, bc.obs);
            assert_eq!(bd.rewards, bc.rewards);
        }
        assert_eq!(d.spec().agents[0].action, Space::Discrete(5));
        assert_eq!(c.spec().agents[0].action, Space::uniform_box(5, 0.0, 1.0));
    }

    #[test]
    fn mpe_config_defaults_and_errors() {
        let reg = registry();
        let table = default_env_config::<SpreadConfig>(&reg);
        let e = build_env::<SpreadConfig>(&table, &reg).unwrap();
        let s = e.spec();
        assert_eq!(s.name, "mpe-spread");
        let names: Vec<&str> = s.agents.iter().map(|a| a.name.as_str()).collect();
        assert_eq!(names, ["agent_0", "agent_1", "agent_2"]);
        let info: Vec<&str> = s.info.iter().map(|i| i.name.as_str()).collect();
        assert_eq!(
            info,
            [
                "reward/global",
                "reward/collisions",
                "collisions",
                "landmarks_covered",
                "landmark_dist"
            ]
        );
        let cfg: SpreadConfig = zoo_core::config::from_table(&table, "env").unwrap();
        assert_eq!(cfg, SpreadConfig::default());
        let mut bad = table.clone();
        bad.insert("reward_scale".into(), toml::Value::Float(2.0));
        assert!(build_env::<SpreadConfig>(&bad, &reg).is_err());
        let err = MpeSpread::new(
            &SpreadConfig {
                local_ratio: 1.5,
                ..SpreadConfig::default()
            },
            &reg,
        )
        .err()
        .unwrap()
        .to_string();
        assert!(err.contains("env.local_ratio"), "{err}");
        let mut cfg = SpreadConfig::default();
        cfg.rewards.insert("global".into(), 1.0);
        let err = MpeSpread::new(&cfg, &reg).err().unwrap().to_string();
        assert!(
            err.contains("env.rewards.global") && err.contains("local_ratio"),
            "{err}"
        );
        let mut cfg = SpreadConfig::default();
        cfg.rewards.insert("nope".into(), 1.0);
        assert!(MpeSpread::new(&cfg, &reg).is_err());
        assert!(
            MpeSpread::new(
                &SpreadConfig {
                    n_agents: 0,
                    ..SpreadConfig::default()
                },
                &reg
            )
            .is_err()
        );
    }
}

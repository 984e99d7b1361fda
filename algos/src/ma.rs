//! HAPPO and MAPPO: PPO for several agents with heterogeneous spaces and one centralised critic.
//!
//! Both share the rollout, the centralised critic `V(s)` on the env's global state (value
//! normalisation, clipped value loss, trained once per iteration after the actors) and GAE with
//! truncation bootstrap; each agent has its own actor, optimiser, observation normaliser and
//! KL-adaptive learning rate. They differ only in the actor update ([`MultiAgentPpo::iterate`],
//! "Actors"):
//!
//! - **HAPPO** (Kuba et al., 2022; HARL's `on_policy_ha_runner`): each iteration a fresh random
//!   agent order; agent `i_m`'s clipped surrogate is weighted per sample by
//!   `M = Π_{j < m} π_new^{i_j}(a | o) / π_old^{i_j}(a | o)` over the agents already updated this
//!   iteration (detached, unclipped); after its epochs, `M` absorbs its own ratio. The first agent
//!   gets `M = 1`.
//! - **MAPPO** (Yu et al., 2022; HARL's `on_policy_ma_runner`): all agents updated against the same
//!   old joint policy, no factor; optional parameter sharing, refused when agents' spaces differ.
//!
//! The team reward the critic learns is the mean of the agents' rewards (equal to each agent's
//! reward when they share one, as in the bimanual catch). Gradients use zoo's fused MLP kernels.
//! The config lives in `ma/config.rs`; what HAPPO and MAPPO share with PPO in `scaffold.rs`.

mod checkpoint;
mod config;
mod nets;
#[cfg(test)]
mod tests;

pub use config::MaConfig;

use nets::Net;

use crate::pieces::{
    KlEstimator, LrSchedule, PolicyLoss, PolicySamples, adaptive_lr, approx_kl, clip_fraction,
    log_probs, policy_kl, policy_loss_grads, value_loss_grads,
};
use crate::scaffold::{
    Advantages, Trajectory, broadcast_net, invalid, linear_frac, minibatch_count, minibatch_ranges,
};
use rand::seq::SliceRandom;
use std::path::Path;
use std::time::Instant;
use zoo_core::algo::scaffold::{Means, gather, non_finite};
use zoo_core::algo::{
    AlgoContext, Algorithm, IterStats, Scalar, check_hyperparam, unknown_hyperparam,
};
use zoo_core::buffer::all_finite;
use zoo_core::config::from_table;
use zoo_core::dist::{GradSync, Preemption, Ranks, mean_f64};
use zoo_core::nn::{Adam, FlatParams, RunningMeanStd, sample_actions};
use zoo_core::rng::{Rng, rng_for};
use zoo_core::{EnvSpec, VecEnv, ZooError};

/// Which multi-agent update.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Variant {
    /// Sequential updates with the factor `M`.
    Happo,
    /// Simultaneous updates.
    Mappo,
}

impl Variant {
    /// Its config section and plugin name: `happo` or `mappo`.
    #[must_use]
    pub fn section(self) -> &'static str {
        match self {
            Variant::Happo => "happo",
            Variant::Mappo => "mappo",
        }
    }
}

/// HAPPO's running factor `M` over one batch.
#[derive(Clone, Debug, PartialEq)]
pub struct Factor {
    /// `M` per sample.
    pub m: Vec<f32>,
}

impl Factor {
    /// `M = 1` for a batch of `n` samples (what the first agent in the order sees).
    #[must_use]
    pub fn new(n: usize) -> Self {
        Self { m: vec![1.0; n] }
    }

    /// Multiplies in an updated agent's joint-action ratio `exp(new - old)` per sample.
    pub fn absorb(&mut self, new_log_probs: &[f32], old_log_probs: &[f32]) {
        for ((m, n), o) in self.m.iter_mut().zip(new_log_probs).zip(old_log_probs) {
            *m *= (n - o).exp();
        }
    }

    /// Mean and standard deviation of `M`.
    #[must_use]
    pub fn stats(&self) -> (f64, f64) {
        let n = self.m.len().max(1) as f64;
        let mean = self.m.iter().map(|v| f64::from(*v)).sum::<f64>() / n;
        let var = self
            .m
            .iter()
            .map(|v| (f64::from(*v) - mean).powi(2))
            .sum::<f64>()
            / n;
        (mean, var.sqrt())
    }
}

/// Per-agent rollout buffers, `[t][env]` (times `dim`).
#[derive(Clone, Debug, Default)]
pub(crate) struct AgentBuf {
    /// Normalised observations.
    pub(crate) obs: Vec<f32>,
    raw_obs: Vec<f32>,
    /// Actions taken.
    pub(crate) actions: Vec<f32>,
    /// Their log-probabilities under the rollout policy.
    pub(crate) log_probs: Vec<f32>,
    /// The rollout policy's outputs (Gaussian means or logits), for the analytic KL.
    pub(crate) outputs: Vec<f32>,
    /// The rollout policy's log-std (empty for a categorical policy).
    pub(crate) log_std: Vec<f32>,
}

impl AgentBuf {
    /// Empty buffers with room for `batch` samples of an agent with observation size `od`, action
    /// size `ad` and `p` policy outputs, so the rollout does not reallocate.
    fn with_capacity(batch: usize, od: usize, ad: usize, p: usize) -> Self {
        Self {
            obs: Vec::with_capacity(batch * od),
            raw_obs: Vec::with_capacity(batch * od),
            actions: Vec::with_capacity(batch * ad),
            log_probs: Vec::with_capacity(batch),
            outputs: Vec::with_capacity(batch * p),
            log_std: Vec::new(),
        }
    }
}

/// The samples of one actor update (`[sample][dim]` each).
pub(crate) struct ActorBatch<'a> {
    /// Normalised observations.
    pub(crate) obs: &'a [f32],
    /// Actions taken.
    pub(crate) actions: &'a [f32],
    /// Their log-probabilities under the rollout policy.
    pub(crate) old_log_probs: &'a [f32],
    /// The rollout policy's outputs.
    pub(crate) old_outputs: &'a [f32],
    /// The rollout policy's log-std (empty for a categorical policy).
    pub(crate) old_log_std: &'a [f32],
    /// Advantages.
    pub(crate) advantages: &'a [f32],
    /// HAPPO's factor `M` per sample (`None`: 1).
    pub(crate) weights: Option<&'a [f32]>,
}

/// HAPPO or MAPPO.
pub struct MultiAgentPpo {
    variant: Variant,
    cfg: MaConfig,
    spec: EnvSpec,
    /// One actor per agent, or one shared actor.
    actors: Vec<Net>,
    /// Index into `actors` for each agent.
    actor_of: Vec<usize>,
    critic: Net,
    value_rms: RunningMeanStd,
    adam: Adam,
    rng: Rng,
    env_steps: u64,
    total_steps: u64,
    /// The processes of the run ([`Algorithm::distribute`]; one by default).
    ranks: Ranks,
    /// DD-PPO's preemption of stragglers ([`MaConfig::sync_frac`]).
    preemption: Preemption,
    /// Under preemption, this rank's own stream for action samples and minibatch shuffles
    /// (`rng` then draws HAPPO's agent order alone, the same on every rank).
    own_rng: Option<Rng>,
    /// Steps per env of the last rollout (`horizon`, or fewer when preempted).
    rollout_steps: usize,
}

/// One rollout's buffers, `[t][env]` (times the size of a sample).
struct Rollout {
    /// Each agent's observations, actions and the rollout policy's outputs.
    bufs: Vec<AgentBuf>,
    /// The normalised global states.
    state: Vec<f32>,
    /// The raw global states, for the critic's input statistics.
    raw_state: Vec<f32>,
    /// The critic's values, team rewards, episode ends.
    traj: Trajectory,
}

/// Refuses parameter sharing where it cannot work: with HAPPO, or agents of different spaces.
fn check_sharing(variant: Variant, cfg: &MaConfig, spec: &EnvSpec) -> Result<(), ZooError> {
    if !cfg.share_params {
        return Ok(());
    }
    let bad = |reason: String| ZooError::Config(invalid(variant.section(), "share_params", reason));
    if variant == Variant::Happo {
        return Err(bad(
            "HAPPO updates agents one after another and cannot share one actor; use mappo".into(),
        ));
    }
    let a0 = &spec.agents[0];
    if let Some(other) = spec
        .agents
        .iter()
        .find(|a| a.observation != a0.observation || a.action != a0.action)
    {
        return Err(bad(format!(
            "agents `{}` (obs {}, act {}) and `{}` (obs {}, act {}) have different spaces, so they cannot share parameters",
            a0.name,
            a0.observation.describe(),
            a0.action.describe(),
            other.name,
            other.observation.describe(),
            other.action.describe()
        )));
    }
    Ok(())
}

impl MultiAgentPpo {
    /// Builds the algorithm for `ctx.spec` (section `[happo]` or `[mappo]`).
    pub fn new(variant: Variant, ctx: AlgoContext) -> Result<Self, ZooError> {
        let section = variant.section();
        let cfg: MaConfig = from_table(&ctx.config, section)?;
        cfg.validate(section)?;
        check_sharing(variant, &cfg, &ctx.spec)?;
        let mut init_rng = rng_for(ctx.seed, "init", 0);
        let n_actors = if cfg.share_params {
            1
        } else {
            ctx.spec.num_agents()
        };
        let actors: Vec<Net> = (0..n_actors)
            .map(|a| Net::actor(&cfg, section, &ctx, a, &mut init_rng))
            .collect::<Result<_, ZooError>>()?;
        let critic = Net::critic(&cfg, section, &ctx, &mut init_rng)?;
        Ok(Self {
            variant,
            actor_of: (0..ctx.spec.num_agents())
                .map(|a| if cfg.share_params { 0 } else { a })
                .collect(),
            actors,
            critic,
            value_rms: RunningMeanStd::new(1),
            adam: Adam {
                eps: cfg.adam_eps as f32,
                max_grad_norm: cfg.max_grad_norm as f32,
                ..Adam::default()
            },
            rng: rng_for(ctx.seed, "policy", 0),
            preemption: Preemption {
                sync_frac: cfg.sync_frac,
            },
            own_rng: None,
            rollout_steps: cfg.horizon,
            env_steps: 0,
            total_steps: ctx.total_steps,
            ranks: std::sync::Arc::new(zoo_core::dist::Alone),
            spec: ctx.spec,
            cfg,
        })
    }

    /// The flat parameters of agent `agent`'s actor (MLP tensors, then the log-std if Gaussian).
    #[must_use]
    pub fn actor_params(&self, agent: usize) -> &FlatParams {
        &self.actors[self.actor_of[agent]].f.params
    }

    /// The flat parameters of the critic.
    #[must_use]
    pub fn critic_params(&self) -> &FlatParams {
        &self.critic.f.params
    }

    /// `raw` normalised for `net` (with absent entities zeroed for a `present` slot encoder).
    fn normalize(&self, net: &Net, raw: &[f32]) -> Vec<f32> {
        let clip = self.cfg.normalize_obs.then_some(self.cfg.obs_clip as f32);
        net.input.normalize(raw, clip, net.f.encoder.as_ref())
    }

    fn values(&mut self, raw_state: &[f32], n: usize) -> Vec<f32> {
        let x = self.normalize(&self.critic, raw_state);
        self.critic.forward(&x, n).to_vec()
    }
}

/// The steps of an iteration, in the order [`MultiAgentPpo::iterate`] takes them: the rollout,
/// then (after the advantages) the actors, HAPPO's or MAPPO's way, then the critic.
impl MultiAgentPpo {
    /// The rollout: `horizon` steps of every env, each agent acting with its actor on its own
    /// observation, the critic valuing the global state (and the states truncated episodes were
    /// cut on, which they bootstrap from), the team reward the agents' mean.
    fn collect_rollout(
        &mut self,
        envs: &mut VecEnv,
        iteration: u64,
    ) -> zoo_core::error::Result<Rollout> {
        let (n, t_len, na) = (envs.len(), self.cfg.horizon, self.spec.num_agents());
        let batch = n * t_len;
        let sd = self.spec.state.flat_dim();
        let mut r = Rollout {
            bufs: (0..na).map(|a| self.agent_buf(a, batch)).collect(),
            state: Vec::with_capacity(batch * sd),
            raw_state: Vec::with_capacity(batch * sd),
            traj: Trajectory::new(n, t_len),
        };
        let mut acts: Vec<Vec<f32>> = self
            .spec
            .agents
            .iter()
            .map(|a| vec![0.0; n * a.action.flat_dim()])
            .collect();
        let mut lp = vec![0.0f32; n];
        // DD-PPO's preemption: at least enough steps for one sample per minibatch.
        let min_steps = minibatch_count(batch, self.cfg.minibatch_size).div_ceil(n);
        self.rollout_steps = t_len;
        for t in 0..t_len {
            if self
                .preemption
                .stop(self.ranks.as_ref(), iteration, t, t_len, min_steps)
            {
                r.traj.truncate(t);
                self.rollout_steps = t;
                break;
            }
            for (a, (act, b)) in acts.iter_mut().zip(&mut r.bufs).enumerate() {
                let raw = envs.obs(a);
                if !all_finite(raw) {
                    return Err(non_finite(
                        format!("observation of agent {a} (`{}`)", self.spec.agents[a].name),
                        iteration,
                    ));
                }
                let net = self.actor_of[a];
                let x = self.normalize(&self.actors[net], raw);
                let actor = &mut self.actors[net];
                let p = actor.f.mlp.d_output;
                actor.f.forward(&x, n);
                let log_std = actor.f.log_std();
                let out = &actor.f.ws.out[..n * p];
                let rng = self.own_rng.as_mut().unwrap_or(&mut self.rng);
                sample_actions(out, log_std, n, false, rng, act, &mut lp);
                b.raw_obs.extend_from_slice(raw);
                b.obs.extend_from_slice(&x);
                b.actions.extend_from_slice(act);
                b.log_probs.extend_from_slice(&lp);
                b.outputs.extend_from_slice(out);
            }
            let s = envs.state().to_vec();
            if !all_finite(&s) {
                return Err(non_finite("global state", iteration));
            }
            // The state normalised once: the critic values it and the update reads it back.
            let x = self.normalize(&self.critic, &s);
            let v = self.critic.forward(&x, n);
            r.traj.values[t * n..(t + 1) * n].copy_from_slice(v);
            r.state.extend_from_slice(&x);
            r.raw_state.extend_from_slice(&s);
            let refs: Vec<&[f32]> = acts.iter().map(Vec::as_slice).collect();
            envs.step(&refs);
            for e in 0..n {
                let rew: f32 = (0..na).map(|a| envs.rewards(a)[e]).sum::<f32>() / na as f32;
                if !rew.is_finite() {
                    return Err(non_finite("reward", iteration));
                }
                r.traj.rewards[t * n + e] = rew;
            }
            let cut = Trajectory::cut(envs);
            if !cut.is_empty() {
                let fs = gather(envs.final_state(), sd, &cut);
                if !all_finite(&fs) {
                    return Err(non_finite("final global state", iteration));
                }
                let fv = self.values(&fs, cut.len());
                r.traj.set_final_values(t, &cut, &fv);
            }
            r.traj.end_step(t, envs);
        }
        if self.preemption.active(self.ranks.as_ref()) {
            self.ranks.announce_finished(iteration);
        }
        r.traj.last_values = self.values(envs.state(), n);
        Ok(r)
    }

    /// The minibatches' index ranges over `len` samples of the last rollout: cut at
    /// `minibatch_size`, or under DD-PPO's preemption into as many nearly equal parts as a full
    /// rollout's samples make, so that every rank takes the same gradient steps.
    fn minibatch_ranges(&self, len: usize) -> Vec<std::ops::Range<usize>> {
        minibatch_ranges(
            len,
            (self.rollout_steps, self.cfg.horizon),
            self.cfg.minibatch_size,
            self.preemption.active(self.ranks.as_ref()),
        )
    }

    /// Empty rollout buffers of agent `a` for `batch` samples, with its actor's log-std now.
    fn agent_buf(&self, a: usize, batch: usize) -> AgentBuf {
        let net = &self.actors[self.actor_of[a]];
        let agent = &self.spec.agents[a];
        let mut b = AgentBuf::with_capacity(
            batch,
            agent.observation.flat_dim(),
            agent.action.flat_dim(),
            net.f.mlp.d_output,
        );
        b.log_std = net.log_std().map_or_else(Vec::new, <[f32]>::to_vec);
        b
    }

    /// Epochs of minibatch updates of actor `net` on its agents' samples `s`, weighted by
    /// `s.weights`. Returns the means of (policy loss, entropy, the schedule's KL, k3 KL, clip
    /// fraction, grad norm).
    fn update_actor(
        &mut self,
        net: usize,
        s: &ActorBatch<'_>,
        iteration: u64,
    ) -> zoo_core::error::Result<[f64; 6]> {
        let cfg = self.cfg.clone();
        let n = s.old_log_probs.len();
        let od = s.obs.len() / n;
        let ad = s.actions.len() / n;
        let p = self.actors[net].f.mlp.d_output;
        let loss = PolicyLoss {
            clip: cfg.clip as f32,
            entropy_coef: cfg.entropy_coef as f32,
            bounds_coef: cfg.bounds_loss_coef as f32,
            bound: cfg.bound as f32,
        };
        let parts = self.minibatch_ranges(n);
        let mut idx: Vec<usize> = (0..n).collect();
        let mut means = Means::<6>::default();
        for _ in 0..cfg.epochs {
            idx.shuffle(self.own_rng.as_mut().unwrap_or(&mut self.rng));
            let (mut kl_e, mut nb) = (0.0, 0usize);
            for chunk in parts.iter().map(|p| &idx[p.clone()]) {
                let x = gather(s.obs, od, chunk);
                let a = gather(s.actions, ad, chunk);
                let olp = gather(s.old_log_probs, 1, chunk);
                let oout = gather(s.old_outputs, p, chunk);
                let ad_ = gather(s.advantages, 1, chunk);
                let w = s.weights.map(|w| gather(w, 1, chunk));
                let actor = &mut self.actors[net];
                let out = actor.forward(&x, chunk.len()).to_vec();
                let g = policy_loss_grads(
                    &out,
                    actor.log_std(),
                    p,
                    &PolicySamples {
                        actions: &a,
                        old_log_probs: &olp,
                        advantages: &ad_,
                        weights: w.as_deref(),
                    },
                    &loss,
                );
                if !g.policy_loss.is_finite() {
                    return Err(non_finite(format!("loss/policy of actor {net}"), iteration));
                }
                let k3 = approx_kl(&g.log_ratios);
                let kl = match cfg.kl_estimator {
                    KlEstimator::Analytic => {
                        let log_std = actor.log_std();
                        policy_kl(&out, log_std, &oout, log_std.map(|_| s.old_log_std), p)
                    }
                    KlEstimator::K3 => k3,
                };
                let d_log_std = actor.log_std().is_some().then_some(g.d_log_std.as_slice());
                let lr = actor.lr as f32;
                let gn = actor
                    .f
                    .step(&self.adam, &x, chunk.len(), &g.d_out, d_log_std, lr)
                    .ok_or_else(|| non_finite(format!("gradient of actor {net}"), iteration))?;
                kl_e += kl;
                nb += 1;
                means.add([
                    g.policy_loss,
                    g.entropy,
                    kl,
                    k3,
                    clip_fraction(&g.log_ratios, loss.clip),
                    f64::from(gn),
                ]);
            }
            if cfg.lr_schedule == LrSchedule::Adaptive {
                let a = &mut self.actors[net];
                a.lr = adaptive_lr(
                    a.lr,
                    // The ranks' mean KL: the same rate on every rank.
                    mean_f64(self.ranks.as_ref(), kl_e / nb.max(1) as f64),
                    cfg.kl_threshold,
                    cfg.lr_min,
                    cfg.lr_max,
                );
            }
        }
        Ok(means.means())
    }

    /// HAPPO's actor phase: a fresh random agent order (the roster's with `fixed_order`); each
    /// agent's epochs weight its surrogate per sample by the factor `M` of the agents updated
    /// before it this iteration, then `M` absorbs the agent's own new/old ratio. Returns the order
    /// with the `M` each agent was updated with.
    pub(crate) fn happo_actors(
        &mut self,
        bufs: &[AgentBuf],
        adv: &[f32],
        iteration: u64,
        scalars: &mut Vec<Scalar>,
    ) -> zoo_core::error::Result<Vec<(usize, Factor)>> {
        let batch = adv.len();
        let mut order: Vec<usize> = (0..bufs.len()).collect();
        if !self.cfg.fixed_order {
            order.shuffle(&mut self.rng);
        }
        let mut factor = Factor::new(batch);
        let mut used = Vec::with_capacity(order.len());
        for (m, &a) in order.iter().enumerate() {
            let (fm, fs) = factor.stats();
            let name = self.spec.agents[a].name.clone();
            scalars.push(Scalar::new(format!("happo/factor_mean/{name}"), "1", fm));
            scalars.push(Scalar::new(format!("happo/factor_std/{name}"), "1", fs));
            scalars.push(Scalar::new(
                format!("happo/order/{name}"),
                "position",
                m as f64,
            ));
            let b = &bufs[a];
            let samples = ActorBatch {
                obs: &b.obs,
                actions: &b.actions,
                old_log_probs: &b.log_probs,
                old_outputs: &b.outputs,
                old_log_std: &b.log_std,
                advantages: adv,
                weights: Some(&factor.m),
            };
            let stats = self.update_actor(a, &samples, iteration)?;
            push_actor_scalars(scalars, &name, stats, self.actors[a].lr);
            used.push((a, factor.clone()));
            let new_lp = self.current_log_probs(a, &b.obs, &b.actions, batch);
            factor.absorb(&new_lp, &b.log_probs);
        }
        let (fm, fs) = factor.stats();
        scalars.push(Scalar::new("happo/factor_mean/final", "1", fm));
        scalars.push(Scalar::new("happo/factor_std/final", "1", fs));
        Ok(used)
    }

    /// Log-probabilities of `actions` under actor `net` now, over a whole batch.
    fn current_log_probs(
        &mut self,
        net: usize,
        obs: &[f32],
        actions: &[f32],
        n: usize,
    ) -> Vec<f32> {
        let actor = &mut self.actors[net];
        let p = actor.f.mlp.d_output;
        let out = actor.forward(obs, n).to_vec();
        log_probs(&out, actor.log_std(), p, actions)
    }

    /// MAPPO's actor phase: every actor updated against the same old joint policy, on the
    /// samples of the agents it acts for, with no factor.
    fn mappo_actors(
        &mut self,
        bufs: &[AgentBuf],
        adv: &[f32],
        iteration: u64,
        scalars: &mut Vec<Scalar>,
    ) -> zoo_core::error::Result<()> {
        let na = bufs.len();
        for net in 0..self.actors.len() {
            let agents: Vec<usize> = (0..na).filter(|&a| self.actor_of[a] == net).collect();
            let cat = |f: &dyn Fn(&AgentBuf) -> &Vec<f32>| {
                agents
                    .iter()
                    .flat_map(|&a| f(&bufs[a]).iter().copied())
                    .collect::<Vec<f32>>()
            };
            let (obs, actions, old_lp, old_out) = (
                cat(&|b| &b.obs),
                cat(&|b| &b.actions),
                cat(&|b| &b.log_probs),
                cat(&|b| &b.outputs),
            );
            let adv_all: Vec<f32> = agents.iter().flat_map(|_| adv.iter().copied()).collect();
            let samples = ActorBatch {
                obs: &obs,
                actions: &actions,
                old_log_probs: &old_lp,
                old_outputs: &old_out,
                old_log_std: &bufs[agents[0]].log_std,
                advantages: &adv_all,
                weights: None,
            };
            let stats = self.update_actor(net, &samples, iteration)?;
            let name = if self.cfg.share_params {
                "shared".to_string()
            } else {
                self.spec.agents[net].name.clone()
            };
            push_actor_scalars(scalars, &name, stats, self.actors[net].lr);
        }
        Ok(())
    }

    /// The critic's epochs on the normalised states `state`, once per iteration after the
    /// actors. Returns the means of (value loss, grad norm).
    fn update_critic(
        &mut self,
        state: &[f32],
        adv: &Advantages,
        iteration: u64,
    ) -> zoo_core::error::Result<[f64; 2]> {
        let cfg = self.cfg.clone();
        let sd = self.spec.state.flat_dim();
        let batch = adv.returns.len();
        let parts = self.minibatch_ranges(batch);
        let mut idx: Vec<usize> = (0..batch).collect();
        let mut means = Means::<2>::default();
        for _ in 0..cfg.critic_epochs {
            idx.shuffle(self.own_rng.as_mut().unwrap_or(&mut self.rng));
            for chunk in parts.iter().map(|p| &idx[p.clone()]) {
                let x = gather(state, sd, chunk);
                let v = self.critic.forward(&x, chunk.len()).to_vec();
                let (d_v, loss) = value_loss_grads(
                    &v,
                    &gather(&adv.old_values, 1, chunk),
                    &gather(&adv.returns, 1, chunk),
                    cfg.clip_value.then_some(cfg.clip as f32),
                    cfg.value_loss_weight as f32,
                );
                if !loss.is_finite() {
                    return Err(non_finite("loss/value", iteration));
                }
                let lr = self.critic.lr as f32;
                let gn = self
                    .critic
                    .f
                    .step(&self.adam, &x, chunk.len(), &d_v, None, lr)
                    .ok_or_else(|| non_finite("gradient of the critic", iteration))?;
                means.add([loss, f64::from(gn)]);
            }
        }
        Ok(means.means())
    }
}

impl Algorithm for MultiAgentPpo {
    fn iterate(&mut self, envs: &mut VecEnv, iteration: u64) -> zoo_core::error::Result<IterStats> {
        // ---- Rollout. ----
        let mut r = self.collect_rollout(envs, iteration)?;
        let batch = r.traj.rewards.len();

        // ---- Advantages: GAE on the team reward with the centralised critic. ----
        let update_start = Instant::now();
        let adv = r.traj.advantages(
            self.cfg.advantage(),
            &mut self.value_rms,
            self.ranks.as_ref(),
        );
        if self.cfg.normalize_obs {
            for (a, buf) in r.bufs.iter().enumerate() {
                let net = self.actor_of[a];
                self.actors[net].update_stats(&buf.raw_obs, self.ranks.as_ref());
            }
            self.critic.update_stats(&r.raw_state, self.ranks.as_ref());
        }

        // ---- Actors. ----
        let mut scalars = Vec::new();
        match self.variant {
            Variant::Happo => {
                self.happo_actors(&r.bufs, &adv.advantages, iteration, &mut scalars)?;
            }
            Variant::Mappo => {
                self.mappo_actors(&r.bufs, &adv.advantages, iteration, &mut scalars)?;
            }
        }

        // ---- Critic: once per iteration, after the actors. ----
        let [value_loss, grad_norm] = self.update_critic(&r.state, &adv, iteration)?;
        self.env_steps += self.preemption.steps_over_ranks(self.ranks.as_ref(), batch);
        if self.preemption.active(self.ranks.as_ref()) {
            scalars.push(Scalar::new(
                "dist/rollout_fraction",
                "1",
                self.rollout_steps as f64 / self.cfg.horizon as f64,
            ));
        }
        if self.cfg.lr_schedule == LrSchedule::Linear {
            let frac = linear_frac(self.env_steps, self.total_steps);
            let (lr, critic_lr) = (self.cfg.lr, self.cfg.critic_lr);
            self.actors.iter_mut().for_each(|a| a.lr = lr * frac);
            self.critic.lr = critic_lr * frac;
        }
        scalars.extend([
            Scalar::new("losses/value_loss", "1", value_loss),
            Scalar::new("losses/critic_grad_norm", "1", grad_norm),
            Scalar::new("losses/explained_variance", "1", adv.explained_variance),
            Scalar::new("charts/critic_learning_rate", "1", self.critic.lr),
            Scalar::new("time/update_s", "s", update_start.elapsed().as_secs_f64()),
        ]);
        Ok(IterStats {
            env_steps: batch as u64,
            scalars,
            episodes: r.traj.episodes,
        })
    }

    fn act(&mut self, agent: usize, obs: &[f32], deterministic: bool, actions: &mut [f32]) {
        let n = zoo_core::algo::batch_size(obs, self.spec.agents[agent].observation.flat_dim());
        let net = self.actor_of[agent];
        let x = self.normalize(&self.actors[net], obs);
        let actor = &mut self.actors[net];
        let p = actor.f.mlp.d_output;
        actor.f.forward(&x, n);
        let mut lp = vec![0.0; n];
        sample_actions(
            &actor.f.ws.out[..n * p],
            actor.f.log_std(),
            n,
            deterministic,
            &mut self.rng,
            actions,
            &mut lp,
        );
    }

    fn save(&self, dir: &Path) -> zoo_core::error::Result<()> {
        self.write_checkpoint(dir)
    }

    fn load(&mut self, dir: &Path) -> zoo_core::error::Result<()> {
        self.read_checkpoint(dir)
    }

    /// `lr` is the actors' learning rate: one value for all actors (setting it sets every
    /// actor's); reading it gives the mean over actors, which differ only when the adaptive-KL
    /// schedule has moved them apart.
    fn hyperparams(&self) -> Vec<(String, f64)> {
        let lr = self.actors.iter().map(|a| a.lr).sum::<f64>() / self.actors.len().max(1) as f64;
        self.cfg.hyper().list(lr, Some(self.critic.lr))
    }

    /// Every rank keeps the same RNG stream (unlike PPO): HAPPO's agent order and the minibatch
    /// order must agree across the ranks, whose gradients are averaged net by net.
    fn distribute(&mut self, ranks: Ranks) -> zoo_core::error::Result<()> {
        for net in self
            .actors
            .iter_mut()
            .chain(std::iter::once(&mut self.critic))
        {
            broadcast_net(ranks.as_ref(), &mut net.f.params, &mut net.f.adam);
        }
        if self.preemption.active(ranks.as_ref()) {
            // Drawn on every rank alike, so the shared stream stays the same everywhere.
            let seed = rand::Rng::random::<u64>(&mut self.rng);
            self.own_rng = Some(rng_for(seed, "rank", ranks.rank() as u64));
        }
        self.adam.sync = GradSync::over(ranks.clone());
        self.ranks = ranks;
        Ok(())
    }

    /// Under preemption, a rank's own action-sampling and shuffling stream.
    fn rank_state(&self) -> Option<Vec<u8>> {
        self.own_rng
            .as_ref()
            .map(|r| serde_json::to_vec(r).expect("an RNG serialises"))
    }

    fn load_rank_state(&mut self, bytes: &[u8]) -> zoo_core::error::Result<()> {
        self.own_rng = Some(serde_json::from_slice(bytes).map_err(|e| {
            ZooError::Other(format!(
                "a rank's {} state (its RNG stream) is malformed: {e}",
                self.variant.section()
            ))
        })?);
        Ok(())
    }

    fn set_hyperparam(&mut self, name: &str, value: f64) -> zoo_core::error::Result<()> {
        let algo = self.variant.section();
        check_hyperparam(algo, name, value)?;
        let mut h = self.cfg.hyper();
        let (schedule, steps, total) = (self.cfg.lr_schedule, self.env_steps, self.total_steps);
        if !h.set(name, value, schedule, steps, total) {
            return Err(unknown_hyperparam(algo, name, &self.hyperparams()));
        }
        self.cfg.set_hyper(&h);
        match name {
            "lr" => self.actors.iter_mut().for_each(|a| a.lr = value),
            "critic_lr" => self.critic.lr = value,
            _ => {}
        }
        Ok(())
    }
}

fn push_actor_scalars(out: &mut Vec<Scalar>, name: &str, s: [f64; 6], lr: f64) {
    out.push(Scalar::new(format!("losses/policy_loss/{name}"), "1", s[0]));
    out.push(Scalar::new(format!("losses/entropy/{name}"), "nats", s[1]));
    out.push(Scalar::new(format!("losses/kl/{name}"), "nats", s[2]));
    out.push(Scalar::new(
        format!("losses/approx_kl/{name}"),
        "nats",
        s[3],
    ));
    out.push(Scalar::new(format!("losses/clipfrac/{name}"), "1", s[4]));
    out.push(Scalar::new(format!("losses/grad_norm/{name}"), "1", s[5]));
    out.push(Scalar::new(format!("charts/learning_rate/{name}"), "1", lr));
}

/// Default config table of both plugins.
pub(crate) fn default_config() -> toml::Table {
    zoo_core::config::table_of(&MaConfig::default())
}

fn build_happo(ctx: AlgoContext) -> zoo_core::error::Result<Box<dyn Algorithm>> {
    Ok(Box::new(MultiAgentPpo::new(Variant::Happo, ctx)?))
}

fn build_mappo(ctx: AlgoContext) -> zoo_core::error::Result<Box<dyn Algorithm>> {
    Ok(Box::new(MultiAgentPpo::new(Variant::Mappo, ctx)?))
}

inventory::submit! {
    zoo_core::AlgoPlugin { name: "happo", about: "HAPPO (HARL semantics): sequential per-agent PPO updates weighted by the factor M, centralised critic", default_config, build: build_happo, network_memory: Some(crate::memory::happo) }
}

inventory::submit! {
    zoo_core::AlgoPlugin { name: "mappo", about: "MAPPO: simultaneous per-agent PPO updates, centralised critic, optional parameter sharing", default_config, build: build_mappo, network_memory: Some(crate::memory::mappo) }
}

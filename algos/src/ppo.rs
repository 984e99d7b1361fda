//! Proximal Policy Optimization (Schulman et al., 2017) for one agent, with rl_games' refinements:
//! clipped value loss, value and observation normalisation, bounds loss on the Gaussian mean,
//! global gradient-norm clipping, advantage normalisation, time-limit bootstrapping, and the
//! adaptive-KL learning rate. The whole update reads top to bottom in [`Ppo::iterate`]:
//! rollout -> GAE -> minibatch epochs -> schedule.
//!
//! Defaults are the reference settings of the catch task (MISSION.md §11, from the reference
//! code's rl_games config): they are the paper's numbers, not tuned for small problems; presets in
//! `assets/presets/` adapt them per env (e.g. CartPole takes rl-baselines3-zoo's settings). The
//! config lives in `ppo/config.rs`, the networks in `ppo/nets.rs`; what PPO shares with HAPPO and
//! MAPPO in `scaffold.rs`.

mod autodiff;
mod checkpoint;
mod config;
mod nets;
#[cfg(test)]
mod tests;

pub use config::{Kernel, Network, PpoConfig};
pub use nets::{PpoModel, SeparateNets};

use crate::pieces::{
    KlEstimator, LrSchedule, PolicyLoss, PolicySamples, adaptive_lr, approx_kl, clip_fraction,
    policy_kl, policy_loss_grads, value_loss_grads,
};
use crate::scaffold::{
    Advantages, InputNorm, Trajectory, broadcast_net, host1, host2, linear_frac, minibatch_count,
    minibatch_ranges, slot_encoder, tensor2,
};
use burn::module::Module;
use burn::tensor::Device;
use nets::{FusedNets, StepBuffers};
use rand::seq::SliceRandom;
use std::path::Path;
use std::time::Instant;
use toml::Table;
use zoo_core::algo::scaffold::{Means, gather, non_finite};
use zoo_core::algo::{
    AlgoContext, Algorithm, IterStats, Scalar, check_hyperparam, unknown_hyperparam,
};
use zoo_core::buffer::all_finite;
use zoo_core::config::{from_table, table_of};
use zoo_core::dist::{Alone, GradSync, Preemption, Ranks, mean_f64};
use zoo_core::nn::fused::Workspace;
use zoo_core::nn::{
    Adam, AdamState, FlatParams, RunningMeanStd, load_params, params_of, sample_actions,
};
use zoo_core::nn::{SlotEncoder, SlotWorkspace};
use zoo_core::rng::{Rng, rng_for};
use zoo_core::{AgentSpec, AlgoPlugin, Space, VecEnv, ZooError, burn};

/// Single-agent PPO.
pub struct Ppo {
    cfg: PpoConfig,
    device: Device,
    model: PpoModel,
    infer: PpoModel,
    /// Master copy of the model's parameters, in [`params_of`] order.
    params: FlatParams,
    fused: FusedNets,
    /// The update's optimiser: one Adam with one gradient-norm clip over every parameter.
    adam: Adam,
    adam_state: AdamState,
    lr: f64,
    rng: Rng,
    /// The observation statistics, with the slot encoder's channel groups pooled (see
    /// [`PpoConfig::slot_encoder`]).
    obs: InputNorm,
    value_rms: RunningMeanStd,
    env_steps: u64,
    total_steps: u64,
    obs_dim: usize,
    act_dim: usize,
    discrete: bool,
    /// The processes of the run ([`Algorithm::distribute`]; one by default).
    ranks: Ranks,
    /// DD-PPO's preemption of stragglers ([`PpoConfig::sync_frac`]).
    preemption: Preemption,
}

/// One rollout's buffers, `[t][env]` (times the size of a sample).
struct Rollout {
    /// Normalised observations.
    obs: Vec<f32>,
    /// The raw observations, for the observation statistics.
    raw_obs: Vec<f32>,
    actions: Vec<f32>,
    log_probs: Vec<f32>,
    /// The rollout policy's outputs and log-std, for the analytic KL of the schedule.
    outputs: Vec<f32>,
    old_log_std: Vec<f32>,
    /// Values, rewards, episode ends.
    traj: Trajectory,
    /// Steps taken per env (`horizon`, or fewer when a straggler preemption ended it early).
    steps: usize,
}

impl Rollout {
    /// Keeps the first `steps` steps of each of `n` envs (observations of `od`, actions of `ad`,
    /// policy outputs of `p` numbers).
    fn truncate(&mut self, steps: usize, n: usize, (od, ad, p): (usize, usize, usize)) {
        let len = steps * n;
        self.obs.truncate(len * od);
        self.raw_obs.truncate(len * od);
        self.actions.truncate(len * ad);
        self.log_probs.truncate(len);
        self.outputs.truncate(len * p);
        self.traj.truncate(steps);
        self.steps = steps;
    }
}

impl Ppo {
    /// Builds PPO for the single agent of `ctx.spec`.
    pub fn new(ctx: AlgoContext) -> Result<Self, ZooError> {
        let cfg: PpoConfig = from_table(&ctx.config, "ppo")?;
        cfg.validate()?;
        if ctx.spec.num_agents() != 1 {
            let names: Vec<&str> = ctx.spec.agents.iter().map(|a| a.name.as_str()).collect();
            return Err(ZooError::Incompatible(format!(
                "ppo trains a single agent, but env `{}` has {} agents ({}); use a multi-agent algorithm, or the single-agent variant of the env (`{}-sa`) if it is registered (see `zoo list`)",
                ctx.spec.name,
                names.len(),
                names.join(", "),
                ctx.spec.name
            )));
        }
        let agent = &ctx.spec.agents[0];
        let obs_dim = agent.observation.flat_dim();
        let encoder = Self::encoder(&cfg, &ctx.spec.name, agent)?;
        let mut init_rng = rng_for(ctx.seed, "init", 0);
        let (model, mut params, fused) =
            Self::networks(&cfg, agent, encoder, &ctx.device, &mut init_rng);
        if let Some(enc) = &fused.encoder {
            params.extend(enc.init_params(cfg.init, &mut init_rng));
        }
        Ok(Self {
            params,
            obs: InputNorm::new(obs_dim, fused.encoder.as_ref()),
            fused,
            infer: model.valid(),
            model,
            adam: Adam {
                eps: cfg.adam_eps as f32,
                max_grad_norm: cfg.max_grad_norm as f32,
                ..Adam::default()
            },
            adam_state: AdamState::default(),
            ranks: std::sync::Arc::new(Alone),
            preemption: Preemption {
                sync_frac: cfg.sync_frac,
            },
            lr: cfg.lr,
            rng: rng_for(ctx.seed, "policy", 0),
            value_rms: RunningMeanStd::new(1),
            env_steps: 0,
            total_steps: ctx.total_steps,
            obs_dim,
            act_dim: agent.action.flat_dim(),
            discrete: matches!(agent.action, Space::Discrete(_)),
            device: ctx.device,
            cfg,
        })
    }

    /// The slot encoder `ppo.slot_encoder` asks for over `agent`'s observation (none for `[]`).
    fn encoder(
        cfg: &PpoConfig,
        env: &str,
        agent: &AgentSpec,
    ) -> Result<Option<SlotEncoder>, ZooError> {
        slot_encoder(
            &cfg.slot_encoder,
            agent.slots.as_ref(),
            agent.observation.flat_dim(),
            cfg.activation,
            cfg.slot_pool,
            || {
                format!(
                    "`ppo.slot_encoder` reads the entities an env declares in its observation, and env `{env}` declares none for agent `{}`; leave `ppo.slot_encoder = []`",
                    agent.name
                )
            },
            |reason| format!("`ppo.slot_encoder` on env `{env}`: {reason}"),
        )
    }

    /// The burn model drawn from `rng`, its parameters (the master copy, without the encoder's)
    /// and the fused kernels' state, behind `encoder`.
    fn networks(
        cfg: &PpoConfig,
        agent: &AgentSpec,
        encoder: Option<SlotEncoder>,
        device: &Device,
        rng: &mut Rng,
    ) -> (PpoModel, FlatParams, FusedNets) {
        // What the policy and value MLPs read: the encoder's output, or the observation.
        let net_dim = encoder
            .as_ref()
            .map_or(agent.observation.flat_dim(), SlotEncoder::d_output);
        let shape = cfg.shape();
        let actor_cfg = shape.actor(net_dim, &agent.action, cfg.log_std_init as f32);
        let model = match cfg.network {
            Network::Shared => PpoModel::Shared(actor_cfg.init_shared(device, rng)),
            Network::Separate => PpoModel::Separate(SeparateNets {
                actor: actor_cfg.init(device, rng),
                critic: shape.critic(net_dim).init(device, rng),
            }),
        };
        let param_dim = agent.action.param_dim();
        let actor = match cfg.network {
            Network::Shared => shape.fused(net_dim, param_dim + 1),
            Network::Separate => shape.fused(net_dim, param_dim),
        };
        let params = params_of(&model);
        let fused = FusedNets {
            n_actor: actor.num_tensors(),
            actor,
            critic: (cfg.network == Network::Separate).then(|| shape.fused(net_dim, 1)),
            encoder,
            n_model: params.len(),
            ws_enc: SlotWorkspace::default(),
            ws_actor: Workspace::default(),
            ws_critic: Workspace::default(),
            step: StepBuffers::default(),
            param_dim,
        };
        (model, params, fused)
    }

    fn norm_obs(&self, raw: &[f32]) -> Vec<f32> {
        let clip = self.cfg.normalize_obs.then_some(self.cfg.obs_clip as f32);
        self.obs.normalize(raw, clip, self.fused.encoder.as_ref())
    }

    /// Updates the observation statistics with the raw observations `raw` and recomputes the
    /// normalising ones.
    fn update_obs_stats(&mut self, raw: &[f32]) {
        self.obs
            .update(raw, self.fused.encoder.as_ref(), self.ranks.as_ref());
    }

    /// The policy's outputs on normalised observations (Gaussian means or logits,
    /// `[n][param_dim]`), written to `out`, and, when `values` is given, the normalised-scale
    /// values (one trunk pass for both when shared).
    fn forward_host(&mut self, x: &[f32], n: usize, out: &mut [f32], values: Option<&mut [f32]>) {
        if self.cfg.kernel == Kernel::Autodiff {
            let xt = tensor2(x.to_vec(), self.obs_dim, &self.infer.device());
            let (o, v) = self.infer.outputs_values(xt);
            out.copy_from_slice(&host2(o));
            if let Some(values) = values {
                values.copy_from_slice(&host1(v));
            }
            return;
        }
        let gaussian = !self.discrete;
        self.fused
            .forward(&self.params, gaussian, x, n, out, values);
    }

    /// The Gaussian policy's log-std (`None` for a categorical policy).
    fn log_std(&self) -> Option<&[f32]> {
        (!self.discrete).then(|| self.params[self.fused.n_actor].as_slice())
    }

    /// Acts on normalised observations with the current policy, writing actions, their
    /// log-probabilities, the policy's outputs (`[n][param_dim]`) and, when `values` is given,
    /// the values.
    #[allow(clippy::too_many_arguments, reason = "one policy step's outputs")]
    fn act_norm(
        &mut self,
        x: &[f32],
        n: usize,
        deterministic: bool,
        actions: &mut [f32],
        log_probs: &mut [f32],
        out: &mut [f32],
        values: Option<&mut [f32]>,
    ) {
        self.forward_host(x, n, out, values);
        let log_std = (!self.discrete).then(|| self.params[self.fused.n_actor].as_slice());
        sample_actions(
            out,
            log_std,
            n,
            deterministic,
            &mut self.rng,
            actions,
            log_probs,
        );
    }

    /// Normalised-scale values of normalised observations.
    fn values_norm(&mut self, x: &[f32], n: usize, out: &mut [f32]) {
        let mut policy = vec![0.0; n * self.fused.param_dim];
        self.forward_host(x, n, &mut policy, Some(out));
    }

    /// Rebuilds the burn modules from the master parameters.
    fn sync_model(&mut self) -> Result<(), ZooError> {
        let model = std::mem::replace(&mut self.model, self.infer.clone());
        self.model =
            load_params(model, &self.params[..self.fused.n_model]).map_err(ZooError::Other)?;
        self.infer = self.model.valid();
        Ok(())
    }

    /// The master parameters, in [`params_of`] order.
    #[must_use]
    pub fn flat_params(&self) -> &FlatParams {
        &self.params
    }

    /// Acts with the rollout policy on a host batch of normalised observations (what a rollout
    /// step costs), writing actions and log-probabilities.
    /// `outputs` receives the policy's outputs (`[n][param_dim]`: Gaussian means or logits).
    pub fn act_batch(
        &mut self,
        obs: &[f32],
        n: usize,
        actions: &mut [f32],
        log_probs: &mut [f32],
        outputs: &mut [f32],
    ) {
        self.act_norm(obs, n, false, actions, log_probs, outputs, None);
    }
}

/// One minibatch of a PPO update, host buffers `[sample][dim]`.
#[derive(Clone, Debug, Default)]
pub struct Minibatch {
    /// Normalised observations.
    pub obs: Vec<f32>,
    /// Actions taken (indices for discrete spaces).
    pub actions: Vec<f32>,
    /// Log-probabilities of the actions under the rollout policy.
    pub old_log_probs: Vec<f32>,
    /// Advantages (normalised if configured).
    pub advantages: Vec<f32>,
    /// Value targets (normalised if configured).
    pub returns: Vec<f32>,
    /// Values predicted at rollout time (same scale as `returns`).
    pub old_values: Vec<f32>,
    /// The rollout policy's outputs on `obs`, `[sample][param_dim]` (Gaussian means or logits),
    /// for the analytic KL.
    pub old_outputs: Vec<f32>,
    /// The rollout policy's log-std (empty for a categorical policy).
    pub old_log_std: Vec<f32>,
}

impl Minibatch {
    /// KL between the rollout policy and the current one (outputs `out`, log-std `log_std`) on
    /// this minibatch, as `estimator` says; `log_ratios` are `log(π_current / π_rollout)`.
    fn kl(
        &self,
        estimator: KlEstimator,
        out: &[f32],
        log_std: Option<&[f32]>,
        log_ratios: &[f32],
    ) -> f64 {
        match estimator {
            KlEstimator::Analytic => policy_kl(
                out,
                log_std,
                &self.old_outputs,
                log_std.map(|_| self.old_log_std.as_slice()),
                out.len() / self.old_log_probs.len().max(1),
            ),
            KlEstimator::K3 => approx_kl(log_ratios),
        }
    }
}

/// What one minibatch step measured.
#[derive(Clone, Copy, Debug, Default)]
pub struct MinibatchStats {
    /// Clipped surrogate loss.
    pub policy_loss: f64,
    /// Value loss.
    pub value_loss: f64,
    /// Mean entropy, nats.
    pub entropy: f64,
    /// Bounds loss.
    pub bounds_loss: f64,
    /// KL between the rollout and the current policy as `kl_estimator` says (what the adaptive
    /// schedule steps on), nats.
    pub kl: f64,
    /// k3 estimate of KL(rollout || current), nats (logged whatever the schedule uses).
    pub approx_kl: f64,
    /// Fraction of clipped ratios.
    pub clip_fraction: f64,
    /// Global gradient norm before clipping.
    pub grad_norm: f64,
}

/// The steps of an iteration, in the order [`Ppo::iterate`] takes them: the rollout, then (after
/// the advantages) the epochs of minibatch steps, then the scalars.
impl Ppo {
    /// The rollout: `horizon` steps of every env with the current policy, with the values of the
    /// observations (and of those truncated episodes were cut on, which they bootstrap from).
    fn collect_rollout(
        &mut self,
        envs: &mut VecEnv,
        iteration: u64,
    ) -> zoo_core::error::Result<Rollout> {
        let (n, t_len, od, ad) = (envs.len(), self.cfg.horizon, self.obs_dim, self.act_dim);
        let p = self.fused.param_dim;
        let batch = n * t_len;
        let mut r = Rollout {
            obs: vec![0.0; batch * od],
            raw_obs: vec![0.0; batch * od],
            actions: vec![0.0; batch * ad],
            log_probs: vec![0.0; batch],
            outputs: vec![0.0; batch * p],
            old_log_std: self.log_std().map_or_else(Vec::new, <[f32]>::to_vec),
            traj: Trajectory::new(n, t_len),
            steps: t_len,
        };
        // DD-PPO's preemption: at least enough steps for one sample per minibatch.
        let min_steps = minibatch_count(batch, self.cfg.minibatch_size).div_ceil(n);
        for t in 0..t_len {
            if self
                .preemption
                .stop(self.ranks.as_ref(), iteration, t, t_len, min_steps)
            {
                r.truncate(t, n, (od, ad, p));
                break;
            }
            let raw = envs.obs(0);
            if !all_finite(raw) {
                return Err(non_finite("observation of agent 0", iteration));
            }
            r.raw_obs[t * n * od..(t + 1) * n * od].copy_from_slice(raw);
            let x = self.norm_obs(raw);
            self.act_norm(
                &x,
                n,
                false,
                &mut r.actions[t * n * ad..(t + 1) * n * ad],
                &mut r.log_probs[t * n..(t + 1) * n],
                &mut r.outputs[t * n * p..(t + 1) * n * p],
                Some(&mut r.traj.values[t * n..(t + 1) * n]),
            );
            r.obs[t * n * od..(t + 1) * n * od].copy_from_slice(&x);
            envs.step(&[&r.actions[t * n * ad..(t + 1) * n * ad]]);
            let rew = envs.rewards(0);
            if !all_finite(rew) {
                return Err(non_finite("reward of agent 0", iteration));
            }
            r.traj.rewards[t * n..(t + 1) * n].copy_from_slice(rew);
            // Truncated episodes bootstrap from the value of the observation they were cut on.
            let cut = Trajectory::cut(envs);
            if !cut.is_empty() {
                let fo = gather(envs.final_obs(0), od, &cut);
                if !all_finite(&fo) {
                    return Err(non_finite("final observation of agent 0", iteration));
                }
                let fo = self.norm_obs(&fo);
                let mut v = vec![0.0; cut.len()];
                self.values_norm(&fo, cut.len(), &mut v);
                r.traj.set_final_values(t, &cut, &v);
            }
            r.traj.end_step(t, envs);
        }
        if self.preemption.active(self.ranks.as_ref()) {
            self.ranks.announce_finished(iteration);
        }
        let x = self.norm_obs(envs.obs(0));
        self.values_norm(&x, n, &mut r.traj.last_values);
        Ok(r)
    }

    /// The update: epochs of shuffled minibatches, each epoch ending with the adaptive schedule's
    /// step. Returns the means over the steps of (policy loss, value loss, entropy, bounds loss,
    /// the schedule's KL, k3 KL, clip fraction, grad norm) and the last epoch's KL.
    fn update_epochs(
        &mut self,
        r: &Rollout,
        adv: &Advantages,
        iteration: u64,
    ) -> zoo_core::error::Result<([f64; 8], f64)> {
        let cfg = self.cfg.clone();
        let (od, ad, p) = (self.obs_dim, self.act_dim, self.fused.param_dim);
        let batch = r.log_probs.len();
        let parts = minibatch_ranges(
            batch,
            (r.steps, cfg.horizon),
            cfg.minibatch_size,
            self.preemption.active(self.ranks.as_ref()),
        );
        let mut idx: Vec<usize> = (0..batch).collect();
        let mut means = Means::<8>::default();
        let mut kl_epoch = 0.0;
        for _epoch in 0..cfg.epochs {
            idx.shuffle(&mut self.rng);
            let (mut kl_e, mut nb) = (0.0, 0usize);
            for chunk in parts.iter().map(|p| &idx[p.clone()]) {
                let batch = Minibatch {
                    obs: gather(&r.obs, od, chunk),
                    actions: gather(&r.actions, ad, chunk),
                    old_log_probs: gather(&r.log_probs, 1, chunk),
                    advantages: gather(&adv.advantages, 1, chunk),
                    returns: gather(&adv.returns, 1, chunk),
                    old_values: gather(&adv.old_values, 1, chunk),
                    old_outputs: gather(&r.outputs, p, chunk),
                    old_log_std: r.old_log_std.clone(),
                };
                let st = self.update_minibatch(&batch, iteration)?;
                kl_e += st.kl;
                nb += 1;
                means.add([
                    st.policy_loss,
                    st.value_loss,
                    st.entropy,
                    st.bounds_loss,
                    st.kl,
                    st.approx_kl,
                    st.clip_fraction,
                    st.grad_norm,
                ]);
            }
            // Every rank adapts its learning rate to the ranks' mean KL: the same rate on each.
            kl_epoch = mean_f64(self.ranks.as_ref(), kl_e / nb.max(1) as f64);
            if cfg.lr_schedule == LrSchedule::Adaptive {
                self.lr = adaptive_lr(self.lr, kl_epoch, cfg.kl_threshold, cfg.lr_min, cfg.lr_max);
            }
        }
        Ok((means.means(), kl_epoch))
    }

    /// One gradient step on `batch`: forward, PPO loss, backward, Adam on the master parameters.
    /// With the `fused` kernel the burn modules are rebuilt from them at the end of the iteration.
    pub fn update_minibatch(
        &mut self,
        batch: &Minibatch,
        iteration: u64,
    ) -> zoo_core::error::Result<MinibatchStats> {
        match self.cfg.kernel {
            Kernel::Fused => self.update_minibatch_fused(batch, iteration),
            Kernel::Autodiff => self.update_minibatch_autodiff(batch, iteration),
        }
    }

    /// The fused kernel's minibatch step: the same loss as the autodiff path, differentiated by
    /// hand (per-sample gradients with respect to the policy outputs, log-std and values, then the
    /// networks' backward passes, [`FusedNets::backward`]).
    fn update_minibatch_fused(
        &mut self,
        batch: &Minibatch,
        iteration: u64,
    ) -> zoo_core::error::Result<MinibatchStats> {
        let cfg = &self.cfg;
        let b = batch.old_log_probs.len();
        let clip = cfg.clip as f32;
        let mut f = self.fused.take_buffers();
        let (n_actor, p) = (f.n_actor, f.param_dim);
        let gaussian = !self.discrete;
        let mut sb = std::mem::take(&mut f.step);
        sb.out.resize(b * p, 0.0);
        sb.values.resize(b, 0.0);
        f.forward(
            &self.params,
            gaussian,
            &batch.obs,
            b,
            &mut sb.out,
            Some(&mut sb.values),
        );
        let (out, values) = (sb.out.as_slice(), sb.values.as_slice());
        let log_std = gaussian.then(|| self.params[n_actor].as_slice());
        let samples = PolicySamples {
            actions: &batch.actions,
            old_log_probs: &batch.old_log_probs,
            advantages: &batch.advantages,
            weights: None,
        };
        let loss_cfg = PolicyLoss {
            clip,
            entropy_coef: cfg.entropy_coef as f32,
            bounds_coef: cfg.bounds_loss_coef as f32,
            bound: cfg.bound as f32,
        };
        let pol = policy_loss_grads(out, log_std, p, &samples, &loss_cfg);
        let kl = batch.kl(cfg.kl_estimator, out, log_std, &pol.log_ratios);
        let vc = cfg.value_loss_weight as f32;
        let (d_values, vl) = value_loss_grads(
            values,
            &batch.old_values,
            &batch.returns,
            cfg.clip_value.then_some(clip),
            vc,
        );
        let total = pol.policy_loss + f64::from(vc) * vl - cfg.entropy_coef * pol.entropy
            + cfg.bounds_loss_coef * pol.bounds_loss;
        if !total.is_finite() {
            f.step = sb;
            self.fused = f;
            return Err(non_finite("loss/total", iteration));
        }
        let mut grads = std::mem::take(&mut sb.grads);
        f.step = sb;
        f.backward(
            &self.params,
            gaussian,
            &batch.obs,
            b,
            &pol.d_out,
            &pol.d_log_std,
            &d_values,
            &mut grads,
        );
        let finite = grads.iter().all(|g| all_finite(g));
        let grad_norm = finite.then(|| {
            self.adam.step(
                &mut self.adam_state,
                &mut self.params,
                &grads,
                self.lr as f32,
            )
        });
        f.step.grads = grads;
        self.fused = f;
        let Some(grad_norm) = grad_norm else {
            return Err(non_finite("gradient", iteration));
        };
        Ok(MinibatchStats {
            policy_loss: pol.policy_loss,
            value_loss: vl,
            entropy: pol.entropy,
            bounds_loss: pol.bounds_loss,
            kl,
            approx_kl: approx_kl(&pol.log_ratios),
            clip_fraction: clip_fraction(&pol.log_ratios, clip),
            grad_norm: f64::from(grad_norm),
        })
    }

    /// The iteration's scalars, from the update's means ([`Ppo::update_epochs`]).
    fn log_scalars(
        &self,
        (means, kl_epoch): ([f64; 8], f64),
        explained_var: f64,
        update_start: Instant,
    ) -> Vec<Scalar> {
        let [pg, v, ent, b, kl, k3, cf, gn] = means;
        let mut scalars = vec![
            Scalar::new("losses/policy_loss", "1", pg),
            Scalar::new("losses/value_loss", "1", v),
            Scalar::new("losses/entropy", "nats", ent),
            Scalar::new("losses/bounds_loss", "1", b),
            Scalar::new("losses/kl", "nats", kl),
            Scalar::new("losses/kl_last_epoch", "nats", kl_epoch),
            Scalar::new("losses/approx_kl", "nats", k3),
            Scalar::new("losses/clipfrac", "1", cf),
            Scalar::new("losses/explained_variance", "1", explained_var),
            Scalar::new("losses/grad_norm", "1", gn),
            Scalar::new("charts/learning_rate", "1", self.lr),
            Scalar::new("time/update_s", "s", update_start.elapsed().as_secs_f64()),
        ];
        if let Some(v) = self.log_std() {
            scalars.push(Scalar::new(
                "charts/action_std",
                "1",
                v.iter().map(|x| f64::from(x.exp())).sum::<f64>() / v.len() as f64,
            ));
        }
        scalars
    }
}

impl Algorithm for Ppo {
    fn iterate(&mut self, envs: &mut VecEnv, iteration: u64) -> zoo_core::error::Result<IterStats> {
        // ---- Rollout: act with the current policy, [t][env] buffers. ----
        let mut rollout = self.collect_rollout(envs, iteration)?;
        let batch = rollout.log_probs.len();

        // ---- Advantages: GAE on denormalised values. ----
        let update_start = Instant::now();
        let adv = rollout.traj.advantages(
            self.cfg.advantage(),
            &mut self.value_rms,
            self.ranks.as_ref(),
        );
        if self.cfg.normalize_obs {
            self.update_obs_stats(&rollout.raw_obs);
        }

        // ---- Update: epochs of shuffled minibatches. ----
        let stats = self.update_epochs(&rollout, &adv, iteration)?;
        // Every rank's steps (the schedule's budget is the whole run's; preempted ranks took
        // fewer).
        self.env_steps += self.preemption.steps_over_ranks(self.ranks.as_ref(), batch);
        if self.cfg.lr_schedule == LrSchedule::Linear {
            self.lr = self.cfg.lr * linear_frac(self.env_steps, self.total_steps);
        }
        self.sync_model()?;
        let mut scalars = self.log_scalars(stats, adv.explained_variance, update_start);
        if self.preemption.active(self.ranks.as_ref()) {
            // The ranks' mean (the trainer averages every scalar over them).
            scalars.push(Scalar::new(
                "dist/rollout_fraction",
                "1",
                rollout.steps as f64 / self.cfg.horizon as f64,
            ));
        }
        Ok(IterStats {
            env_steps: batch as u64,
            scalars,
            episodes: rollout.traj.episodes,
        })
    }

    fn act(&mut self, agent: usize, obs: &[f32], deterministic: bool, actions: &mut [f32]) {
        debug_assert_eq!(agent, 0);
        let n = zoo_core::algo::batch_size(obs, self.obs_dim);
        let x = self.norm_obs(obs);
        let mut lp = vec![0.0; n];
        let mut out = vec![0.0; n * self.fused.param_dim];
        self.act_norm(&x, n, deterministic, actions, &mut lp, &mut out, None);
    }

    fn save(&self, dir: &Path) -> zoo_core::error::Result<()> {
        self.write_checkpoint(dir)
    }

    fn load(&mut self, dir: &Path) -> zoo_core::error::Result<()> {
        self.read_checkpoint(dir)
    }

    fn hyperparams(&self) -> Vec<(String, f64)> {
        self.cfg.hyper().list(self.lr, None)
    }

    fn distribute(&mut self, ranks: Ranks) -> zoo_core::error::Result<()> {
        // Rank 0's parameters and optimiser state on every rank (a resume loaded the same ones
        // everywhere already; a fresh start may have drawn them from another seed).
        broadcast_net(ranks.as_ref(), &mut self.params, &mut self.adam_state);
        if ranks.rank() > 0 {
            // Its own action-sampling stream (the minibatch order may match: it shuffles its own
            // data).
            let seed = rand::Rng::random::<u64>(&mut self.rng);
            self.rng = rng_for(seed, "rank", ranks.rank() as u64);
        }
        self.adam.sync = GradSync::over(ranks.clone());
        self.ranks = ranks;
        self.sync_model()
    }

    /// A rank's own action-sampling stream (rank 0's is in [`Algorithm::save`]'s `state.json`).
    fn rank_state(&self) -> Option<Vec<u8>> {
        (self.ranks.size() > 1).then(|| serde_json::to_vec(&self.rng).expect("an RNG serialises"))
    }

    fn load_rank_state(&mut self, bytes: &[u8]) -> zoo_core::error::Result<()> {
        self.rng = serde_json::from_slice(bytes).map_err(|e| {
            ZooError::Other(format!(
                "a rank's PPO state (its RNG stream) is malformed: {e}"
            ))
        })?;
        Ok(())
    }

    fn set_hyperparam(&mut self, name: &str, value: f64) -> zoo_core::error::Result<()> {
        check_hyperparam("ppo", name, value)?;
        let mut h = self.cfg.hyper();
        let (schedule, steps, total) = (self.cfg.lr_schedule, self.env_steps, self.total_steps);
        if !h.set(name, value, schedule, steps, total) {
            return Err(unknown_hyperparam("ppo", name, &self.hyperparams()));
        }
        self.cfg.set_hyper(&h);
        if name == "lr" {
            self.lr = value;
        }
        Ok(())
    }
}

fn default_config() -> Table {
    table_of(&PpoConfig::default())
}

fn build(ctx: AlgoContext) -> zoo_core::error::Result<Box<dyn Algorithm>> {
    Ok(Box::new(Ppo::new(ctx)?))
}

inventory::submit! {
    AlgoPlugin { name: "ppo", about: "PPO (rl_games-style: value clip, KL-adaptive lr, bounds loss, normalisers) for single-agent envs", default_config, build, network_memory: Some(crate::memory::ppo) }
}

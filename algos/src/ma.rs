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

use crate::pieces::{
    KlEstimator, LrSchedule, PolicyLoss, PolicySamples, adaptive_lr, approx_kl, clip_fraction,
    explained_variance, log_probs, policy_kl, policy_loss_grads, value_loss_grads,
};
use rand::seq::SliceRandom;
use serde::{Deserialize, Serialize};
use std::path::Path;
use zoo_core::algo::{
    AlgoContext, Algorithm, IterStats, Scalar, check_hyperparam, unknown_hyperparam,
};
use zoo_core::buffer::{all_finite, gae, normalize_in_place};
use zoo_core::checkpoint::{read_arrays, read_json, write_arrays, write_json};
use zoo_core::config::{ConfigError, from_table};
use zoo_core::dist::{Collective, GradSync, Ranks, mean_f64};
use zoo_core::nn::fused::{FusedMlp, FusedNet};
use zoo_core::nn::{
    Activation, ActorConfig, Adam, AdamState, CriticConfig, FlatParams, Init, MlpConfig,
    RunningMeanStd, params_of, sample_actions,
};
use zoo_core::nn::{SlotEncoder, SlotPool};
use zoo_core::rng::{Rng, rng_for};
use zoo_core::{ObsSlots, VecEnv, ZooError};

/// Which multi-agent update.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Variant {
    /// Sequential updates with the factor `M`.
    Happo,
    /// Simultaneous updates.
    Mappo,
}

/// Hyperparameters of HAPPO (`[happo]`) and MAPPO (`[mappo]`). Defaults: the reference settings of
/// the catch task (MISSION.md §11), as for PPO; `assets/presets/` adapts them per env.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MaConfig {
    /// Rollout length per env per iteration (32).
    pub horizon: usize,
    /// Minibatch size in samples per agent (16384; capped at the batch size).
    pub minibatch_size: usize,
    /// Passes over the batch for each actor (5).
    pub epochs: usize,
    /// Passes over the batch for the critic (5).
    pub critic_epochs: usize,
    /// Initial actor learning rate (5e-4).
    pub lr: f64,
    /// Critic learning rate (5e-4).
    pub critic_lr: f64,
    /// `adaptive` (rl_games KL rule, per agent), `linear` or `constant`.
    pub lr_schedule: LrSchedule,
    /// KL target of the adaptive schedule (0.008).
    pub kl_threshold: f64,
    /// The KL the adaptive schedule steps on: `analytic`, the exact KL(current || rollout) of an
    /// actor's two policies from their stored outputs (rl_games), or `k3`, the sample estimator.
    pub kl_estimator: KlEstimator,
    /// Lower clamp of the adaptive schedule (1e-6).
    pub lr_min: f64,
    /// Upper clamp of the adaptive schedule (1e-2).
    pub lr_max: f64,
    /// Discount (0.99).
    pub gamma: f64,
    /// GAE lambda (0.95).
    pub gae_lambda: f64,
    /// Ratio clip epsilon (0.2), also the value clip.
    pub clip: f64,
    /// Clip the value update (true).
    pub clip_value: bool,
    /// Weight of the critic's value loss `(v - R)²` (batch mean) (1.0). The critic is its own
    /// network with its own Adam, so the weight acts only through `max_grad_norm` and Adam's eps.
    pub value_loss_weight: f64,
    /// Entropy bonus weight (0).
    pub entropy_coef: f64,
    /// Bounds-loss weight on Gaussian means beyond ±`bound` (1e-4).
    pub bounds_loss_coef: f64,
    /// Bound of the bounds loss (1.1).
    pub bound: f64,
    /// Gradient-norm clip per network (1.0; 0 disables).
    pub max_grad_norm: f64,
    /// Adam epsilon (1e-8).
    pub adam_eps: f64,
    /// Normalise observations and the state with running statistics (true).
    pub normalize_obs: bool,
    /// Clamp of normalised inputs (±5).
    pub obs_clip: f64,
    /// Normalise values (true).
    pub normalize_value: bool,
    /// Normalise advantages over the batch (true).
    pub normalize_advantage: bool,
    /// Hidden sizes of actors and critic ([1024, 512, 256]).
    pub hidden: Vec<usize>,
    /// Layer sizes of a slot encoder in front of every actor and the critic, hidden sizes then the
    /// embedding (`[]`, none, the default): as PPO's `slot_encoder`, one per network, over the
    /// entities the env declares in each agent's observation and in the state.
    #[serde(default)]
    pub slot_encoder: Vec<usize>,
    /// What the slot encoders average over (`mean`, every slot): as PPO's `slot_pool`;
    /// `present` also in the critic's encoder of the state.
    #[serde(default)]
    pub slot_pool: SlotPool,
    /// Hidden activation (`elu`).
    pub activation: Activation,
    /// D2RL inputs (true).
    pub d2rl: bool,
    /// Weight initialisation (`torch_default`).
    pub init: Init,
    /// Initial log-std of Gaussian policies (0).
    pub log_std_init: f64,
    /// HAPPO: keep the roster order instead of a fresh random order each iteration (false).
    pub fixed_order: bool,
    /// MAPPO: one actor shared by all agents (false; refused when agents' spaces differ).
    pub share_params: bool,
}

impl Default for MaConfig {
    fn default() -> Self {
        Self {
            horizon: 32,
            minibatch_size: 16384,
            epochs: 5,
            critic_epochs: 5,
            lr: 5e-4,
            critic_lr: 5e-4,
            lr_schedule: LrSchedule::Adaptive,
            kl_threshold: 0.008,
            kl_estimator: KlEstimator::Analytic,
            lr_min: 1e-6,
            lr_max: 1e-2,
            gamma: 0.99,
            gae_lambda: 0.95,
            clip: 0.2,
            clip_value: true,
            value_loss_weight: 1.0,
            entropy_coef: 0.0,
            bounds_loss_coef: 1e-4,
            bound: 1.1,
            max_grad_norm: 1.0,
            adam_eps: 1e-8,
            normalize_obs: true,
            obs_clip: 5.0,
            normalize_value: true,
            normalize_advantage: true,
            hidden: vec![1024, 512, 256],
            slot_encoder: Vec::new(),
            slot_pool: SlotPool::Mean,
            activation: Activation::Elu,
            d2rl: true,
            init: Init::TorchDefault,
            log_std_init: 0.0,
            fixed_order: false,
            share_params: false,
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

/// A network with its learning rate and input normaliser.
#[derive(Clone, Debug)]
struct Net {
    /// Shape, flat parameters (MLP tensors, then the log-std for a Gaussian actor), Adam, buffers.
    f: FusedNet,
    lr: f64,
    input_rms: RunningMeanStd,
    /// What inputs are normalised with: `input_rms`, with the slot encoder's channel groups
    /// pooled (see [`SlotEncoder::channel_groups`]).
    norm: RunningMeanStd,
    groups: Vec<Vec<usize>>,
    /// With `slot_pool = "present"`: the statistics of the present entities' slot channels,
    /// which the groups are normalised with.
    slot_rms: Option<RunningMeanStd>,
}

impl Net {
    /// A network reading `d_raw` channels: `mlp` with `params`, behind `encoder` if given (its
    /// parameters drawn from `rng`).
    fn new(
        mlp: FusedMlp,
        params: FlatParams,
        encoder: Option<SlotEncoder>,
        init: Init,
        rng: &mut Rng,
        lr: f64,
        d_raw: usize,
    ) -> Self {
        let groups = encoder
            .as_ref()
            .map_or_else(Vec::new, SlotEncoder::channel_groups);
        let slot_rms = encoder
            .as_ref()
            .filter(|e| e.pool == SlotPool::Present)
            .map(|e| RunningMeanStd::new(e.slots.width()));
        let mut f = FusedNet::new(mlp, params);
        if let Some(enc) = encoder {
            let p = enc.init_params(init, rng);
            f = f.with_encoder(enc, p);
        }
        Self {
            f,
            lr,
            input_rms: RunningMeanStd::new(d_raw),
            norm: RunningMeanStd::new(d_raw),
            groups,
            slot_rms,
        }
    }

    /// Updates the input statistics with the raw inputs `raw` (every rank's, in a distributed
    /// run) and recomputes `norm`.
    fn update_stats(&mut self, raw: &[f32], ranks: &dyn Collective) {
        self.input_rms.update_across(raw, ranks);
        if let (Some(rms), Some(enc)) = (&mut self.slot_rms, &self.f.encoder) {
            rms.update_across(&enc.present_rows(raw), ranks);
        }
        self.refresh_norm();
    }

    /// Recomputes `norm` from `input_rms` (and `slot_rms`) after they changed.
    fn refresh_norm(&mut self) {
        self.norm = if self.groups.is_empty() {
            self.input_rms.clone()
        } else {
            self.input_rms.pooled(&self.groups)
        };
        if let Some(rms) = &self.slot_rms {
            self.norm.set_groups_from(&self.groups, rms);
        }
    }

    fn forward(&mut self, x: &[f32], n: usize) -> &[f32] {
        self.f.forward(x, n)
    }

    fn log_std(&self) -> Option<&[f32]> {
        self.f.log_std()
    }

    /// Backward and one Adam step at this net's learning rate (see [`FusedNet::step`]).
    fn step(
        &mut self,
        adam: &Adam,
        x: &[f32],
        n: usize,
        d_out: &[f32],
        d_log_std: Option<&[f32]>,
    ) -> Option<f32> {
        self.f.step(adam, x, n, d_out, d_log_std, self.lr as f32)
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
    spec: zoo_core::EnvSpec,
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
}

#[derive(Serialize, Deserialize)]
struct SavedState {
    format: u32,
    actor_lrs: Vec<f64>,
    critic_lr: f64,
    actor_steps: Vec<u64>,
    critic_step: u64,
    env_steps: u64,
    rng: Rng,
    actor_rms: Vec<RunningMeanStd>,
    state_rms: RunningMeanStd,
    value_rms: RunningMeanStd,
    /// With `slot_pool = "present"`, each actor's and the critic's present-entity statistics
    /// (absent in checkpoints of mean pooling).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    slot_rms: Option<(Vec<Option<RunningMeanStd>>, Option<RunningMeanStd>)>,
    /// The mutable hyperparameters (absent in checkpoints written before PBT existed).
    #[serde(default)]
    hyper: Option<MaHyper>,
}

/// The hyperparameters PBT may change, as saved in a checkpoint (the live learning rates are in
/// `SavedState::actor_lrs` / `critic_lr`; these are the schedules' bases).
#[derive(Clone, Debug, Serialize, Deserialize)]
struct MaHyper {
    lr_base: f64,
    critic_lr_base: f64,
    gamma: f64,
    gae_lambda: f64,
    clip: f64,
    epochs: usize,
    critic_epochs: usize,
    entropy_coef: f64,
    kl_threshold: f64,
}

fn non_finite(quantity: String, iteration: u64) -> ZooError {
    ZooError::NonFinite {
        quantity,
        iteration,
    }
}

fn gather(src: &[f32], d: usize, idx: &[usize]) -> Vec<f32> {
    let mut out = Vec::with_capacity(idx.len() * d);
    for &i in idx {
        out.extend_from_slice(&src[i * d..(i + 1) * d]);
    }
    out
}

impl MultiAgentPpo {
    /// Builds the algorithm for `ctx.spec` (section `[happo]` or `[mappo]`).
    pub fn new(variant: Variant, ctx: AlgoContext) -> Result<Self, ZooError> {
        let section = match variant {
            Variant::Happo => "happo",
            Variant::Mappo => "mappo",
        };
        let cfg: MaConfig = from_table(&ctx.config, section)?;
        let bad = |key: &str, reason: String| {
            ZooError::Config(ConfigError::Invalid {
                key: format!("{section}.{key}"),
                reason,
            })
        };
        for (key, v) in [
            ("horizon", cfg.horizon),
            ("minibatch_size", cfg.minibatch_size),
            ("epochs", cfg.epochs),
            ("critic_epochs", cfg.critic_epochs),
        ] {
            if v == 0 {
                return Err(bad(key, "must be at least 1".into()));
            }
        }
        if cfg.hidden.contains(&0) {
            return Err(bad("hidden", "layer sizes must be at least 1".into()));
        }
        if cfg.slot_pool != SlotPool::Mean && cfg.slot_encoder.is_empty() {
            return Err(bad(
                "slot_pool",
                format!(
                    "pools a slot encoder's entities, and `{section}.slot_encoder` is `[]` (none)"
                ),
            ));
        }
        if !(cfg.value_loss_weight.is_finite() && cfg.value_loss_weight >= 0.0) {
            return Err(bad(
                "value_loss_weight",
                "must be a finite number >= 0".into(),
            ));
        }
        if cfg.share_params {
            if variant == Variant::Happo {
                return Err(bad(
                    "share_params",
                    "HAPPO updates agents one after another and cannot share one actor; use mappo"
                        .into(),
                ));
            }
            let a0 = &ctx.spec.agents[0];
            if let Some(other) = ctx
                .spec
                .agents
                .iter()
                .find(|a| a.observation != a0.observation || a.action != a0.action)
            {
                return Err(bad(
                    "share_params",
                    format!(
                        "agents `{}` (obs {}, act {}) and `{}` (obs {}, act {}) have different spaces, so they cannot share parameters",
                        a0.name,
                        a0.observation.describe(),
                        a0.action.describe(),
                        other.name,
                        other.observation.describe(),
                        other.action.describe()
                    ),
                ));
            }
        }
        let mut init_rng = rng_for(ctx.seed, "init", 0);
        let n_actors = if cfg.share_params {
            1
        } else {
            ctx.spec.num_agents()
        };
        let encoder = |what: &str, slots: Option<&ObsSlots>, dim: usize| {
            let Some((&embed, hidden)) = cfg.slot_encoder.split_last() else {
                return Ok(None);
            };
            let Some(slots) = slots else {
                return Err(ZooError::Incompatible(format!(
                    "`{section}.slot_encoder` reads the entities an env declares, and env `{}` declares none in {what}; leave `{section}.slot_encoder = []`",
                    ctx.spec.name
                )));
            };
            SlotEncoder::new(
                slots.clone(),
                dim,
                hidden.to_vec(),
                embed,
                cfg.activation,
                cfg.slot_pool,
            )
            .map(Some)
            .map_err(|reason| {
                ZooError::Incompatible(format!(
                    "`{section}.slot_encoder` on env `{}`, {what}: {reason}",
                    ctx.spec.name
                ))
            })
        };
        let actors: Vec<Net> = (0..n_actors)
            .map(|a| {
                let agent = &ctx.spec.agents[a];
                let od = agent.observation.flat_dim();
                let enc = encoder(
                    &format!("agent `{}`'s observation", agent.name),
                    agent.slots.as_ref(),
                    od,
                )?;
                let d_in = enc.as_ref().map_or(od, SlotEncoder::d_output);
                let actor = ActorConfig {
                    obs_dim: d_in,
                    action: agent.action.clone(),
                    hidden: cfg.hidden.clone(),
                    activation: cfg.activation,
                    d2rl: cfg.d2rl,
                    init: cfg.init,
                    log_std_init: cfg.log_std_init as f32,
                }
                .init(&ctx.device, &mut init_rng);
                Ok(Net::new(
                    mlp_of(&cfg, d_in, agent.action.param_dim()),
                    params_of(&actor),
                    enc,
                    cfg.init,
                    &mut init_rng,
                    cfg.lr,
                    od,
                ))
            })
            .collect::<Result<_, ZooError>>()?;
        let sd = ctx.spec.state.flat_dim();
        let enc = encoder("the state", ctx.spec.state_slots.as_ref(), sd)?;
        let d_in = enc.as_ref().map_or(sd, SlotEncoder::d_output);
        let critic_module = CriticConfig {
            input_dim: d_in,
            hidden: cfg.hidden.clone(),
            activation: cfg.activation,
            d2rl: cfg.d2rl,
            init: cfg.init,
        }
        .init(&ctx.device, &mut init_rng);
        let critic = Net::new(
            mlp_of(&cfg, d_in, 1),
            params_of(&critic_module),
            enc,
            cfg.init,
            &mut init_rng,
            cfg.critic_lr,
            sd,
        );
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
            env_steps: 0,
            total_steps: ctx.total_steps,
            ranks: std::sync::Arc::new(zoo_core::dist::Alone),
            spec: ctx.spec,
            cfg,
        })
    }

    /// `raw` normalised for `net` (with absent entities zeroed for a `present` slot encoder).
    fn normalize(&self, net: &Net, raw: &[f32]) -> Vec<f32> {
        let mut x = raw.to_vec();
        if self.cfg.normalize_obs {
            net.norm.normalize(&mut x, self.cfg.obs_clip as f32);
        }
        if let Some(enc) = &net.f.encoder {
            enc.zero_absent(raw, &mut x);
        }
        x
    }

    fn values(&mut self, raw_state: &[f32], n: usize) -> Vec<f32> {
        let x = self.normalize(&self.critic, raw_state);
        self.critic.forward(&x, n).to_vec()
    }

    fn denorm(&self, v: &mut [f32]) {
        if self.cfg.normalize_value {
            v.iter_mut()
                .for_each(|x| *x = self.value_rms.denormalize_scalar(*x));
        }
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
        let mb = cfg.minibatch_size.min(n);
        let mut idx: Vec<usize> = (0..n).collect();
        let mut sums = [0.0f64; 6];
        let mut count = 0usize;
        for _ in 0..cfg.epochs {
            idx.shuffle(&mut self.rng);
            let (mut kl_e, mut nb) = (0.0, 0usize);
            for chunk in idx.chunks(mb) {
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
                let has_std = actor.log_std().is_some();
                let gn = actor
                    .step(
                        &self.adam,
                        &x,
                        chunk.len(),
                        &g.d_out,
                        has_std.then_some(g.d_log_std.as_slice()),
                    )
                    .ok_or_else(|| non_finite(format!("gradient of actor {net}"), iteration))?;
                kl_e += kl;
                nb += 1;
                for (sum, v) in sums.iter_mut().zip([
                    g.policy_loss,
                    g.entropy,
                    kl,
                    k3,
                    clip_fraction(&g.log_ratios, loss.clip),
                    f64::from(gn),
                ]) {
                    *sum += v;
                }
                count += 1;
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
        Ok(sums.map(|s| s / count.max(1) as f64))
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
}

fn mlp_of(cfg: &MaConfig, d_input: usize, d_output: usize) -> FusedMlp {
    FusedMlp::of(&MlpConfig {
        d_input,
        hidden: cfg.hidden.clone(),
        d_output,
        activation: cfg.activation,
        d2rl: cfg.d2rl,
        init: cfg.init,
        output_gain: 1.0,
    })
}

impl Algorithm for MultiAgentPpo {
    #[allow(
        clippy::too_many_lines,
        reason = "rollout, advantages, actors, critic: top to bottom"
    )]
    fn iterate(&mut self, envs: &mut VecEnv, iteration: u64) -> zoo_core::error::Result<IterStats> {
        let cfg = self.cfg.clone();
        let (n, t_len, na) = (envs.len(), cfg.horizon, self.spec.num_agents());
        let batch = n * t_len;
        let sd = self.spec.state.flat_dim();

        // ---- Rollout. ----
        let mut bufs: Vec<AgentBuf> = (0..na)
            .map(|a| {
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
            })
            .collect();
        let mut state_buf = Vec::with_capacity(batch * sd);
        let mut raw_state = Vec::with_capacity(batch * sd);
        let mut val = vec![0.0f32; batch];
        let mut rew = vec![0.0f32; batch];
        let mut term = vec![false; batch];
        let mut trunc = vec![false; batch];
        let mut final_val = vec![0.0f32; batch];
        let mut episodes = Vec::new();
        let mut acts: Vec<Vec<f32>> = self
            .spec
            .agents
            .iter()
            .map(|a| vec![0.0; n * a.action.flat_dim()])
            .collect();
        let mut lp = vec![0.0f32; n];
        for t in 0..t_len {
            for a in 0..na {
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
                sample_actions(
                    &actor.f.ws.out[..n * p],
                    log_std,
                    n,
                    false,
                    &mut self.rng,
                    &mut acts[a],
                    &mut lp,
                );
                bufs[a].raw_obs.extend_from_slice(raw);
                bufs[a].obs.extend_from_slice(&x);
                bufs[a].actions.extend_from_slice(&acts[a]);
                bufs[a].log_probs.extend_from_slice(&lp);
                bufs[a].outputs.extend_from_slice(&actor.f.ws.out[..n * p]);
            }
            let s = envs.state().to_vec();
            if !all_finite(&s) {
                return Err(non_finite("global state".into(), iteration));
            }
            let v = self.values(&s, n);
            val[t * n..(t + 1) * n].copy_from_slice(&v);
            state_buf.extend_from_slice(&self.normalize(&self.critic, &s));
            raw_state.extend_from_slice(&s);
            let refs: Vec<&[f32]> = acts.iter().map(Vec::as_slice).collect();
            envs.step(&refs);
            for e in 0..n {
                let r: f32 = (0..na).map(|a| envs.rewards(a)[e]).sum::<f32>() / na as f32;
                if !r.is_finite() {
                    return Err(non_finite("reward".into(), iteration));
                }
                rew[t * n + e] = r;
            }
            term[t * n..(t + 1) * n].copy_from_slice(envs.terminated());
            trunc[t * n..(t + 1) * n].copy_from_slice(envs.truncated());
            let cut: Vec<usize> = (0..n).filter(|&e| envs.truncated()[e]).collect();
            if !cut.is_empty() {
                let fs = gather(envs.final_state(), sd, &cut);
                if !all_finite(&fs) {
                    return Err(non_finite("final global state".into(), iteration));
                }
                let fv = self.values(&fs, cut.len());
                for (k, &e) in cut.iter().enumerate() {
                    final_val[t * n + e] = fv[k];
                }
            }
            episodes.extend(envs.drain_finished());
        }
        let mut last_val = self.values(envs.state(), n);

        // ---- Advantages: GAE on the team reward with the centralised critic. ----
        let update_start = std::time::Instant::now();
        self.denorm(&mut val);
        self.denorm(&mut final_val);
        self.denorm(&mut last_val);
        let mut adv = vec![0.0f32; batch];
        let mut ret = vec![0.0f32; batch];
        gae(
            n,
            &rew,
            &val,
            &term,
            &trunc,
            &final_val,
            &last_val,
            cfg.gamma as f32,
            cfg.gae_lambda as f32,
            &mut adv,
            &mut ret,
        );
        let explained_var = explained_variance(&val, &ret);
        if cfg.normalize_value {
            self.value_rms.update_across(&ret, self.ranks.as_ref());
            ret.iter_mut()
                .for_each(|r| *r = self.value_rms.normalize_scalar(*r));
        }
        // The rollout-time values for value clipping, on the same (updated) scale as the returns
        // (as rl_games normalises both with the new statistics).
        let old_values_norm: Vec<f32> = if cfg.normalize_value {
            val.iter()
                .map(|x| self.value_rms.normalize_scalar(*x))
                .collect()
        } else {
            val.clone()
        };
        if cfg.normalize_advantage {
            normalize_in_place(&mut adv);
        }
        if cfg.normalize_obs {
            for (a, buf) in bufs.iter().enumerate() {
                let net = self.actor_of[a];
                self.actors[net].update_stats(&buf.raw_obs, self.ranks.as_ref());
            }
            self.critic.update_stats(&raw_state, self.ranks.as_ref());
        }

        // ---- Actors. ----
        let mut scalars = Vec::new();
        match self.variant {
            Variant::Happo => {
                self.happo_actors(&bufs, &adv, iteration, &mut scalars)?;
            }
            Variant::Mappo => {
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
                    let adv_all: Vec<f32> =
                        agents.iter().flat_map(|_| adv.iter().copied()).collect();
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
                    push_actor_scalars(&mut scalars, &name, stats, self.actors[net].lr);
                }
            }
        }

        // ---- Critic: once per iteration, after the actors. ----
        let mb = cfg.minibatch_size.min(batch);
        let mut idx: Vec<usize> = (0..batch).collect();
        let (mut v_sum, mut gn_sum, mut count) = (0.0, 0.0, 0usize);
        for _ in 0..cfg.critic_epochs {
            idx.shuffle(&mut self.rng);
            for chunk in idx.chunks(mb) {
                let x = gather(&state_buf, sd, chunk);
                let v = self.critic.forward(&x, chunk.len()).to_vec();
                let (d_v, loss) = value_loss_grads(
                    &v,
                    &gather(&old_values_norm, 1, chunk),
                    &gather(&ret, 1, chunk),
                    cfg.clip_value.then_some(cfg.clip as f32),
                    cfg.value_loss_weight as f32,
                );
                if !loss.is_finite() {
                    return Err(non_finite("loss/value".into(), iteration));
                }
                let gn = self
                    .critic
                    .step(&self.adam, &x, chunk.len(), &d_v, None)
                    .ok_or_else(|| non_finite("gradient of the critic".into(), iteration))?;
                v_sum += loss;
                gn_sum += f64::from(gn);
                count += 1;
            }
        }
        self.env_steps += (batch * self.ranks.size()) as u64;
        if cfg.lr_schedule == LrSchedule::Linear {
            let frac = 1.0 - (self.env_steps as f64 / self.total_steps.max(1) as f64).min(1.0);
            self.actors.iter_mut().for_each(|a| a.lr = cfg.lr * frac);
            self.critic.lr = cfg.critic_lr * frac;
        }
        scalars.push(Scalar::new(
            "losses/value_loss",
            "1",
            v_sum / count.max(1) as f64,
        ));
        scalars.push(Scalar::new(
            "losses/critic_grad_norm",
            "1",
            gn_sum / count.max(1) as f64,
        ));
        scalars.push(Scalar::new("losses/explained_variance", "1", explained_var));
        scalars.push(Scalar::new(
            "charts/critic_learning_rate",
            "1",
            self.critic.lr,
        ));
        scalars.push(Scalar::new(
            "time/update_s",
            "s",
            update_start.elapsed().as_secs_f64(),
        ));
        Ok(IterStats {
            env_steps: batch as u64,
            scalars,
            episodes,
        })
    }

    fn act(
        &mut self,
        agent: usize,
        obs: &[f32],
        n: usize,
        deterministic: bool,
        actions: &mut [f32],
    ) {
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
        std::fs::create_dir_all(dir).map_err(|e| ZooError::io(dir, e))?;
        let mut arrays: Vec<(String, &[f32])> = Vec::new();
        for (name, net) in self
            .actors
            .iter()
            .enumerate()
            .map(|(i, a)| (format!("actor{i}"), a))
            .chain([("critic".to_string(), &self.critic)])
        {
            for (i, p) in net.f.params.iter().enumerate() {
                arrays.push((format!("{name}/param{i}"), p));
            }
            for (i, m) in net.f.adam.m.iter().enumerate() {
                arrays.push((format!("{name}/adam_m{i}"), m));
            }
            for (i, v) in net.f.adam.v.iter().enumerate() {
                arrays.push((format!("{name}/adam_v{i}"), v));
            }
        }
        write_arrays(&dir.join("weights.bin"), &arrays)?;
        write_json(
            &dir.join("state.json"),
            &SavedState {
                format: 1,
                actor_lrs: self.actors.iter().map(|a| a.lr).collect(),
                critic_lr: self.critic.lr,
                actor_steps: self.actors.iter().map(|a| a.f.adam.step).collect(),
                critic_step: self.critic.f.adam.step,
                env_steps: self.env_steps,
                rng: self.rng.clone(),
                actor_rms: self.actors.iter().map(|a| a.input_rms.clone()).collect(),
                state_rms: self.critic.input_rms.clone(),
                value_rms: self.value_rms.clone(),
                slot_rms: (self.cfg.slot_pool == SlotPool::Present).then(|| {
                    (
                        self.actors.iter().map(|a| a.slot_rms.clone()).collect(),
                        self.critic.slot_rms.clone(),
                    )
                }),
                hyper: Some(MaHyper {
                    lr_base: self.cfg.lr,
                    critic_lr_base: self.cfg.critic_lr,
                    gamma: self.cfg.gamma,
                    gae_lambda: self.cfg.gae_lambda,
                    clip: self.cfg.clip,
                    epochs: self.cfg.epochs,
                    critic_epochs: self.cfg.critic_epochs,
                    entropy_coef: self.cfg.entropy_coef,
                    kl_threshold: self.cfg.kl_threshold,
                }),
            },
        )
    }

    fn load(&mut self, dir: &Path) -> zoo_core::error::Result<()> {
        let wpath = dir.join("weights.bin");
        let arrays = read_arrays(&wpath)?;
        let take = |prefix: &str| -> Vec<Vec<f32>> {
            let mut v: Vec<(usize, Vec<f32>)> = arrays
                .iter()
                .filter_map(|(name, a)| {
                    name.strip_prefix(prefix)
                        .and_then(|i| i.parse().ok())
                        .map(|i: usize| (i, a.clone()))
                })
                .collect();
            v.sort_by_key(|(i, _)| *i);
            v.into_iter().map(|(_, a)| a).collect()
        };
        let state: SavedState = read_json(&dir.join("state.json"))?;
        if state.actor_lrs.len() != self.actors.len() {
            return Err(ZooError::Checkpoint {
                path: dir.join("state.json"),
                reason: format!(
                    "holds {} actors, this run has {}",
                    state.actor_lrs.len(),
                    self.actors.len()
                ),
            });
        }
        let names: Vec<String> = (0..self.actors.len())
            .map(|i| format!("actor{i}"))
            .chain(["critic".to_string()])
            .collect();
        for (k, name) in names.iter().enumerate() {
            let params = take(&format!("{name}/param"));
            let net = if k < self.actors.len() {
                &self.actors[k]
            } else {
                &self.critic
            };
            if params.len() != net.f.params.len()
                || params
                    .iter()
                    .zip(&net.f.params)
                    .any(|(a, b)| a.len() != b.len())
            {
                return Err(ZooError::Checkpoint {
                    path: wpath,
                    reason: format!(
                        "`{name}` has other shapes than this run's network (different [{}] config?)",
                        if self.variant == Variant::Happo {
                            "happo"
                        } else {
                            "mappo"
                        }
                    ),
                });
            }
            let (m, v) = (
                take(&format!("{name}/adam_m")),
                take(&format!("{name}/adam_v")),
            );
            let net = if k < self.actors.len() {
                &mut self.actors[k]
            } else {
                &mut self.critic
            };
            net.f.params = params;
            net.f.adam = AdamState { m, v, step: 0 };
        }
        let (actor_slot_rms, critic_slot_rms) = match state.slot_rms {
            Some((a, c)) if a.len() == self.actors.len() => (a, c),
            _ => (vec![None; self.actors.len()], None),
        };
        let mismatch = |net: &Net, saved: &Option<RunningMeanStd>| {
            net.slot_rms.as_ref().map(RunningMeanStd::dim)
                != saved.as_ref().map(RunningMeanStd::dim)
        };
        if self
            .actors
            .iter()
            .zip(&actor_slot_rms)
            .any(|(a, s)| mismatch(a, s))
            || mismatch(&self.critic, &critic_slot_rms)
        {
            return Err(ZooError::Checkpoint {
                path: dir.join("state.json"),
                reason: format!(
                    "its present-entity slot statistics do not match this network's (`slot_pool` is `{}` here: a checkpoint of the other pooling?)",
                    self.cfg.slot_pool.name()
                ),
            });
        }
        for (i, a) in self.actors.iter_mut().enumerate() {
            a.lr = state.actor_lrs[i];
            a.f.adam.step = state.actor_steps[i];
            a.input_rms = state.actor_rms[i].clone();
            a.slot_rms.clone_from(&actor_slot_rms[i]);
            a.refresh_norm();
        }
        self.critic.lr = state.critic_lr;
        self.critic.f.adam.step = state.critic_step;
        self.critic.input_rms = state.state_rms;
        self.critic.slot_rms = critic_slot_rms;
        self.critic.refresh_norm();
        self.value_rms = state.value_rms;
        self.env_steps = state.env_steps;
        self.rng = state.rng;
        if let Some(h) = state.hyper {
            self.cfg.lr = h.lr_base;
            self.cfg.critic_lr = h.critic_lr_base;
            self.cfg.gamma = h.gamma;
            self.cfg.gae_lambda = h.gae_lambda;
            self.cfg.clip = h.clip;
            self.cfg.epochs = h.epochs;
            self.cfg.critic_epochs = h.critic_epochs;
            self.cfg.entropy_coef = h.entropy_coef;
            self.cfg.kl_threshold = h.kl_threshold;
        }
        Ok(())
    }

    /// `lr` is the actors' learning rate: one value for all actors (setting it sets every
    /// actor's); reading it gives the mean over actors, which differ only when the adaptive-KL
    /// schedule has moved them apart.
    fn hyperparams(&self) -> Vec<(String, f64)> {
        let lr = self.actors.iter().map(|a| a.lr).sum::<f64>() / self.actors.len().max(1) as f64;
        [
            ("lr", lr),
            ("critic_lr", self.critic.lr),
            ("gamma", self.cfg.gamma),
            ("gae_lambda", self.cfg.gae_lambda),
            ("clip", self.cfg.clip),
            ("epochs", self.cfg.epochs as f64),
            ("critic_epochs", self.cfg.critic_epochs as f64),
            ("entropy_coef", self.cfg.entropy_coef),
            ("kl_threshold", self.cfg.kl_threshold),
        ]
        .into_iter()
        .map(|(k, v)| (k.to_string(), v))
        .collect()
    }

    /// Every rank keeps the same RNG stream (unlike PPO): HAPPO's agent order and the minibatch
    /// order must agree across the ranks, whose gradients are averaged net by net.
    fn distribute(&mut self, ranks: Ranks) -> zoo_core::error::Result<()> {
        for net in self
            .actors
            .iter_mut()
            .chain(std::iter::once(&mut self.critic))
        {
            let f = &mut net.f;
            for p in f
                .params
                .iter_mut()
                .chain(&mut f.adam.m)
                .chain(&mut f.adam.v)
            {
                ranks.broadcast_f32(p);
            }
        }
        self.adam.sync = GradSync::over(ranks.clone());
        self.ranks = ranks;
        Ok(())
    }

    fn set_hyperparam(&mut self, name: &str, value: f64) -> zoo_core::error::Result<()> {
        let algo = match self.variant {
            Variant::Happo => "happo",
            Variant::Mappo => "mappo",
        };
        check_hyperparam(algo, name, value)?;
        // The schedule's base moves with a learning rate, so the next iteration continues from it.
        let base = |v: f64| {
            self.cfg
                .lr_schedule
                .base_for(v, self.env_steps, self.total_steps)
        };
        match name {
            "lr" => {
                self.cfg.lr = base(value);
                self.actors.iter_mut().for_each(|a| a.lr = value);
            }
            "critic_lr" => {
                self.cfg.critic_lr = base(value);
                self.critic.lr = value;
            }
            "gamma" => self.cfg.gamma = value,
            "gae_lambda" => self.cfg.gae_lambda = value,
            "clip" => self.cfg.clip = value,
            "kl_threshold" => self.cfg.kl_threshold = value,
            "epochs" => self.cfg.epochs = value.round() as usize,
            "critic_epochs" => self.cfg.critic_epochs = value.round() as usize,
            "entropy_coef" => self.cfg.entropy_coef = value,
            _ => return Err(unknown_hyperparam(algo, name, &self.hyperparams())),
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

#[cfg(test)]
mod tests {
    use super::*;

    /// Three agents, two samples, order [2, 0, 1]: agent 2 sees M = 1, agent 0 sees agent 2's
    /// ratio, agent 1 sees the product of agents 2 and 0's ratios.
    #[test]
    fn factor_by_hand() {
        let old = [[0.0f32, 0.0]; 3];
        let new = [[0.1f32, -0.2], [0.5, 0.3], [-0.4, 0.2]];
        let mut f = Factor::new(2);
        assert_eq!(
            f.m,
            vec![1.0, 1.0],
            "the first agent in the order gets M = 1"
        );
        f.absorb(&new[2], &old[2]);
        let want0 = [(-0.4f32).exp(), 0.2f32.exp()];
        for (a, b) in f.m.iter().zip(want0) {
            assert!((a - b).abs() < 1e-6);
        }
        f.absorb(&new[0], &old[0]);
        let want1 = [(-0.4f32 + 0.1).exp(), (0.2f32 - 0.2).exp()];
        for (a, b) in f.m.iter().zip(want1) {
            assert!((a - b).abs() < 1e-6, "{:?}", f.m);
        }
        let (mean, std) = f.stats();
        assert!((mean - f64::from(want1[0] + want1[1]) / 2.0).abs() < 1e-6 && std > 0.0);
    }

    use rand::{Rng as _, SeedableRng};
    use zoo_core::burn::tensor::{Device, Tensor, TensorData};
    use zoo_core::config::table_of;
    use zoo_core::nn::load_params;
    use zoo_core::{AgentSpec, EnvSpec, Space};

    /// Two heterogeneous agents: `mover` (obs 3, Box(2)) and `chooser` (obs 2, Discrete(3)).
    fn two_agents() -> EnvSpec {
        EnvSpec {
            name: "two".into(),
            agents: vec![
                AgentSpec {
                    name: "mover".into(),
                    observation: Space::unbounded(3),
                    action: Space::uniform_box(2, -1.0, 1.0),
                    slots: None,
                },
                AgentSpec {
                    name: "chooser".into(),
                    observation: Space::unbounded(2),
                    action: Space::Discrete(3),
                    slots: None,
                },
            ],
            state: Space::unbounded(4),
            max_episode_steps: 10,
            info: vec![],
            state_slots: None,
        }
    }

    fn happo(spec: EnvSpec, seed: u64) -> MultiAgentPpo {
        let cfg = MaConfig {
            hidden: vec![8],
            minibatch_size: 16,
            epochs: 3,
            lr: 1e-2,
            ..MaConfig::default()
        };
        MultiAgentPpo::new(
            Variant::Happo,
            AlgoContext {
                spec,
                config: table_of(&cfg),
                device: Device::default().autodiff(),
                seed,
                num_envs: 1,
                total_steps: 1000,
            },
        )
        .unwrap()
    }

    /// A rollout buffer made by hand: random normalised observations, actions sampled from the
    /// agent's current actor, with their log-probabilities and the actor's outputs.
    fn hand_buffer(h: &mut MultiAgentPpo, agent: usize, n: usize, rng: &mut Rng) -> AgentBuf {
        let od = h.spec.agents[agent].observation.flat_dim();
        let ad = h.spec.agents[agent].action.flat_dim();
        let obs: Vec<f32> = (0..n * od).map(|_| rng.random_range(-1.5..1.5)).collect();
        let actor = &mut h.actors[agent];
        let out = actor.forward(&obs, n).to_vec();
        let log_std = actor.log_std().map(<[f32]>::to_vec);
        let (mut actions, mut log_probs) = (vec![0.0; n * ad], vec![0.0; n]);
        sample_actions(
            &out,
            log_std.as_deref(),
            n,
            false,
            rng,
            &mut actions,
            &mut log_probs,
        );
        AgentBuf {
            obs,
            actions,
            log_probs,
            outputs: out,
            log_std: log_std.unwrap_or_default(),
            ..AgentBuf::default()
        }
    }

    /// Log-probabilities of `b`'s actions under `agent`'s actor now, through burn's `Actor` (not
    /// the fused kernel or the loss code HAPPO itself uses).
    fn burn_log_probs(h: &MultiAgentPpo, agent: usize, b: &AgentBuf) -> Vec<f32> {
        let device = Device::default();
        let spec = &h.spec.agents[agent];
        let actor = ActorConfig {
            obs_dim: spec.observation.flat_dim(),
            action: spec.action.clone(),
            hidden: h.cfg.hidden.clone(),
            activation: h.cfg.activation,
            d2rl: h.cfg.d2rl,
            init: h.cfg.init,
            log_std_init: 0.0,
        }
        .init(&device, &mut Rng::seed_from_u64(0));
        let actor = load_params(actor, h.actor_params(agent)).unwrap();
        let n = b.log_probs.len();
        let (od, ad) = (b.obs.len() / n, b.actions.len() / n);
        let dist = actor.dist(Tensor::from_data(
            TensorData::new(b.obs.clone(), [n, od]),
            &device,
        ));
        dist.log_prob(Tensor::from_data(
            TensorData::new(b.actions.clone(), [n, ad]),
            &device,
        ))
        .into_data()
        .try_to_vec::<f32>()
        .unwrap()
    }

    /// Inside HAPPO's actor phase with two agents: the first agent in the order is updated with
    /// M = 1, the second with M = the first agent's new/old probability ratio per sample, the
    /// new probabilities computed here from the first agent's updated parameters.
    #[test]
    fn second_agent_is_weighted_by_the_first_agents_ratio() {
        for seed in [1, 2] {
            let mut h = happo(two_agents(), seed);
            let n = 48;
            let mut rng = Rng::seed_from_u64(seed + 10);
            let bufs: Vec<AgentBuf> = (0..2)
                .map(|a| hand_buffer(&mut h, a, n, &mut rng))
                .collect();
            let adv: Vec<f32> = (0..n).map(|_| rng.random_range(-1.0..1.0)).collect();
            let used = h.happo_actors(&bufs, &adv, 1, &mut Vec::new()).unwrap();
            let [(first, m1), (second, m2)] = used.as_slice() else {
                panic!("two agents updated, got {}", used.len());
            };
            assert_ne!(first, second);
            assert!(m1.m.iter().all(|&m| m == 1.0), "the first agent sees M = 1");
            let new_lp = burn_log_probs(&h, *first, &bufs[*first]);
            let mut moved = 0.0f32;
            for (i, (m, (new, old))) in
                m2.m.iter()
                    .zip(new_lp.iter().zip(&bufs[*first].log_probs))
                    .enumerate()
            {
                let ratio = (new - old).exp();
                assert!(
                    (m - ratio).abs() < 1e-4 * ratio,
                    "seed {seed}, sample {i}: M {m} vs ratio {ratio}"
                );
                moved = moved.max((ratio - 1.0).abs());
            }
            assert!(moved > 1e-3, "the first agent's update changed its policy");
        }
    }

    /// The weighted surrogate's value and gradient are M × the unweighted ones, sample by sample,
    /// on a hand-made batch of a 2-D Gaussian policy (entropy and bounds terms off; samples 1 and
    /// 3 have ratios past the clip in the direction that flattens the loss).
    #[test]
    #[allow(
        clippy::needless_range_loop,
        reason = "samples and dims indexed together, as in the formulas"
    )]
    fn weighted_surrogate_is_m_times_the_unweighted() {
        let out = [0.1f32, -0.2, 0.5, 0.3, -0.4, 0.0, 0.2, 0.2];
        let log_std = [-0.3f32, 0.1];
        let actions = [0.3f32, -0.1, 0.2, 0.9, -0.6, 0.4, 0.0, -0.3];
        let lp = log_probs(&out, Some(&log_std), 2, &actions);
        // log-ratios 0.05, 0.4 (A > 0: clipped), -0.1, -0.5 (A < 0: clipped).
        let old: Vec<f32> = lp
            .iter()
            .zip([0.05f32, 0.4, -0.1, -0.5])
            .map(|(l, r)| l - r)
            .collect();
        let adv = [1.0f32, 0.7, -0.8, -1.2];
        let m = [1.3f32, 0.6, 2.0, 0.9];
        let cfg = PolicyLoss {
            clip: 0.2,
            entropy_coef: 0.0,
            bounds_coef: 0.0,
            bound: 1.1,
        };
        let grads = |weights: Option<&[f32]>, idx: &[usize]| {
            let pick = |v: &[f32], d: usize| gather(v, d, idx);
            let (o, a, ol, ad) = (
                pick(&out, 2),
                pick(&actions, 2),
                pick(&old, 1),
                pick(&adv, 1),
            );
            let w = weights.map(|w| pick(w, 1));
            policy_loss_grads(
                &o,
                Some(&log_std),
                2,
                &PolicySamples {
                    actions: &a,
                    old_log_probs: &ol,
                    advantages: &ad,
                    weights: w.as_deref(),
                },
                &cfg,
            )
        };
        let all = [0, 1, 2, 3];
        let (plain, weighted) = (grads(None, &all), grads(Some(&m), &all));
        for i in 0..4 {
            for j in 0..2 {
                let (w, u) = (weighted.d_out[i * 2 + j], plain.d_out[i * 2 + j]);
                assert!(
                    (w - m[i] * u).abs() < 1e-6,
                    "sample {i} dim {j}: {w} vs {}",
                    m[i] * u
                );
            }
        }
        for i in [1, 3] {
            assert_eq!(
                plain.d_out[i * 2..i * 2 + 2],
                [0.0, 0.0],
                "sample {i} is clipped"
            );
        }
        // Loss and log-std gradient: the batch mean of M_i × each sample's own (1-sample batches).
        let (mut loss, mut d_ls) = (0.0f64, [0.0f32; 2]);
        for i in 0..4 {
            let one = grads(None, &[i]);
            loss += f64::from(m[i]) * one.policy_loss / 4.0;
            for j in 0..2 {
                d_ls[j] += m[i] * one.d_log_std[j] / 4.0;
            }
        }
        assert!(
            (weighted.policy_loss - loss).abs() < 1e-6,
            "{} vs {loss}",
            weighted.policy_loss
        );
        for j in 0..2 {
            assert!(
                (weighted.d_log_std[j] - d_ls[j]).abs() < 1e-6,
                "log-std {j}: {} vs {}",
                weighted.d_log_std[j],
                d_ls[j]
            );
        }
        assert!(
            plain
                .d_log_std
                .iter()
                .zip(&d_ls)
                .any(|(a, b)| (a - b).abs() > 1e-3)
        );
    }
}

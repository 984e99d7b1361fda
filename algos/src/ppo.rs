//! Proximal Policy Optimization (Schulman et al., 2017) for one agent, with rl_games' refinements:
//! clipped value loss, value and observation normalisation, bounds loss on the Gaussian mean,
//! global gradient-norm clipping, advantage normalisation, time-limit bootstrapping, and the
//! adaptive-KL learning rate. The whole update reads top to bottom in [`Ppo::iterate`]:
//! rollout -> GAE -> minibatch epochs -> schedule.
//!
//! Defaults are the reference settings of the catch task (MISSION.md §11, from the reference
//! code's rl_games config): they are the paper's numbers, not tuned for small problems; presets in
//! `assets/presets/` adapt them per env (e.g. CartPole takes rl-baselines3-zoo's settings).

use crate::pieces::{
    KlEstimator, LrSchedule, PolicyLoss, PolicySamples, adaptive_lr, approx_kl, bounds_loss,
    clip_fraction, clipped_surrogate, explained_variance, policy_kl, policy_loss_grads, value_loss,
    value_loss_grads,
};
use burn::module::Module;
use burn::tensor::{Device, Tensor, TensorData};
use rand::seq::SliceRandom;
use serde::{Deserialize, Serialize};
use std::path::Path;
use toml::Table;
use zoo_core::algo::{
    AlgoContext, Algorithm, IterStats, Scalar, check_hyperparam, unknown_hyperparam,
};
use zoo_core::buffer::{all_finite, gae, normalize_in_place};
use zoo_core::checkpoint::{read_arrays, read_json, write_arrays, write_json};
use zoo_core::config::{from_table, table_of};
use zoo_core::dist::{Alone, GradSync, Ranks, mean_f64};
use zoo_core::nn::fused::{FusedMlp, Workspace};
use zoo_core::nn::{
    ActionDist, Activation, Actor, ActorConfig, ActorCritic, Adam, AdamState, Critic, CriticConfig,
    FlatParams, Init, MlpConfig, RunningMeanStd, grads_of, load_params, params_of, sample_actions,
};
use zoo_core::nn::{SlotEncoder, SlotPool, SlotWorkspace};
use zoo_core::rng::{Rng, rng_for};
use zoo_core::{AlgoPlugin, ConfigError, Space, VecEnv, ZooError, burn};

/// PPO hyperparameters (the `[ppo]` section). Defaults: MISSION.md §11 (rl_games, catch task).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PpoConfig {
    /// Rollout length per env per iteration (rl_games `horizon_length` 32).
    pub horizon: usize,
    /// Minibatch size in samples (rl_games `minibatch_size` 16384; capped at the batch size).
    pub minibatch_size: usize,
    /// Passes over each batch (rl_games `mini_epochs` 5).
    pub epochs: usize,
    /// Initial learning rate (5e-4).
    pub lr: f64,
    /// `adaptive` (rl_games KL rule), `linear` (to 0 over the budget) or `constant`.
    pub lr_schedule: LrSchedule,
    /// KL target of the adaptive schedule (0.008).
    pub kl_threshold: f64,
    /// The KL the adaptive schedule steps on: `analytic`, the exact KL(current || rollout) of the
    /// two policies from their stored outputs (rl_games), or `k3`, CleanRL's sample estimator.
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
    /// Clip the value update like the ratio (rl_games `clip_value`: true).
    pub clip_value: bool,
    /// Weight of the value loss `(v - R)²` (batch mean, clipped as `clip_value` says) in the
    /// total loss (2.0: rl_games writes `0.5 · critic_coef · c_loss` with `critic_coef` 4, MISSION
    /// §11). SB3's `vf_coef` multiplies the same squared error, so it carries over as is.
    pub value_loss_weight: f64,
    /// Entropy bonus weight (0).
    pub entropy_coef: f64,
    /// Bounds-loss weight on the Gaussian mean beyond ±`bound` (1e-4).
    pub bounds_loss_coef: f64,
    /// Bound of the bounds loss (1.1).
    pub bound: f64,
    /// Global gradient-norm clip (1.0; 0 disables).
    pub max_grad_norm: f64,
    /// Adam epsilon (PyTorch's 1e-8).
    pub adam_eps: f64,
    /// Running mean/std normalisation of observations (true).
    pub normalize_obs: bool,
    /// Clamp of normalised observations (±5).
    pub obs_clip: f64,
    /// Running mean/std normalisation of values (true).
    pub normalize_value: bool,
    /// Normalise advantages over the batch (true).
    pub normalize_advantage: bool,
    /// `shared`: one MLP trunk for the policy and the value function, with a linear head each
    /// (rl_games `separate: False`, the reference's network, ≈1.1 M parameters on the catch task;
    /// the value and policy gradients both reach the trunk); `separate`: an actor MLP and a critic
    /// MLP of the same shape (SB3's and CleanRL's choice).
    pub network: Network,
    /// Hidden sizes of the trunk, or of the actor and of the critic ([1024, 512, 256]).
    pub hidden: Vec<usize>,
    /// Layer sizes of a slot encoder in front of the network, hidden sizes then the embedding
    /// (`[]`, none, the default): one MLP shared by the entities the env declares in its
    /// observation (`AgentSpec::slots`, e.g. the catch task's 15 objects), averaged over them,
    /// with the other channels passed beside (Deep Sets; [`zoo_core::nn::slots`]). The slots'
    /// channels are then normalised with statistics shared over the slots. The observation is
    /// unchanged. With `network = "separate"` one encoder feeds both MLPs and takes both losses'
    /// gradients. Needs the `fused` kernel.
    #[serde(default)]
    pub slot_encoder: Vec<usize>,
    /// What the slot encoder averages over: `mean`, every slot (the default); `present`, the
    /// entities the observation shows present ([`zoo_core::ObsSlots::absent`]: the catch task's
    /// thrown object, its 14 parked ones left out), with the slots' channels normalised by the
    /// statistics of the present entities alone ([`zoo_core::nn::slots`]).
    #[serde(default)]
    pub slot_pool: SlotPool,
    /// Hidden activation (`elu`).
    pub activation: Activation,
    /// D2RL input concatenation (true).
    pub d2rl: bool,
    /// Weight initialisation (`torch_default`, as rl_games).
    pub init: Init,
    /// Initial log-std of the Gaussian policy (0).
    pub log_std_init: f64,
    /// How gradients are computed: `fused` (zoo's hand-derived MLP backward on BLAS, the fast
    /// default) or `autodiff` (burn's autodiff on the chosen backend, the reference). Both give the
    /// same update (tested).
    pub kernel: Kernel,
}

/// PPO's network layout (see [`PpoConfig::network`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Network {
    /// One trunk, a policy head and a value head.
    Shared,
    /// An actor MLP and a critic MLP.
    Separate,
}

/// The gradient kernel of PPO's update (see [`PpoConfig::kernel`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Kernel {
    /// Fused host MLP passes on BLAS.
    Fused,
    /// burn autodiff.
    Autodiff,
}

impl Default for PpoConfig {
    fn default() -> Self {
        Self {
            horizon: 32,
            minibatch_size: 16384,
            epochs: 5,
            lr: 5e-4,
            lr_schedule: LrSchedule::Adaptive,
            kl_threshold: 0.008,
            kl_estimator: KlEstimator::Analytic,
            lr_min: 1e-6,
            lr_max: 1e-2,
            gamma: 0.99,
            gae_lambda: 0.95,
            clip: 0.2,
            clip_value: true,
            value_loss_weight: 2.0,
            entropy_coef: 0.0,
            bounds_loss_coef: 1e-4,
            bound: 1.1,
            max_grad_norm: 1.0,
            adam_eps: 1e-8,
            normalize_obs: true,
            obs_clip: 5.0,
            normalize_value: true,
            normalize_advantage: true,
            network: Network::Shared,
            hidden: vec![1024, 512, 256],
            slot_encoder: Vec::new(),
            slot_pool: SlotPool::Mean,
            activation: Activation::Elu,
            d2rl: true,
            init: Init::TorchDefault,
            log_std_init: 0.0,
            kernel: Kernel::Fused,
        }
    }
}

impl PpoConfig {
    /// Checks ranges, naming the key at fault.
    pub fn validate(&self) -> Result<(), ConfigError> {
        let bad = |key: &str, reason: &str| {
            Err(ConfigError::Invalid {
                key: format!("ppo.{key}"),
                reason: reason.into(),
            })
        };
        if self.horizon == 0 {
            return bad("horizon", "must be at least 1");
        }
        if self.minibatch_size == 0 {
            return bad("minibatch_size", "must be at least 1");
        }
        if self.epochs == 0 {
            return bad("epochs", "must be at least 1");
        }
        if !(self.lr.is_finite() && self.lr >= 0.0) {
            return bad("lr", "must be a finite number >= 0");
        }
        if !(0.0..=1.0).contains(&self.gamma) {
            return bad("gamma", "must lie in [0, 1]");
        }
        if !(0.0..=1.0).contains(&self.gae_lambda) {
            return bad("gae_lambda", "must lie in [0, 1]");
        }
        if self.clip.is_nan() || self.clip <= 0.0 {
            return bad("clip", "must be > 0");
        }
        if self.hidden.contains(&0) {
            return bad("hidden", "layer sizes must be at least 1");
        }
        if self.slot_encoder.contains(&0) {
            return bad("slot_encoder", "layer sizes must be at least 1");
        }
        if !self.slot_encoder.is_empty() && self.kernel != Kernel::Fused {
            return bad(
                "slot_encoder",
                "needs `ppo.kernel = \"fused\"` (the autodiff kernel has no slot encoder)",
            );
        }
        if self.slot_pool != SlotPool::Mean && self.slot_encoder.is_empty() {
            return bad(
                "slot_pool",
                "pools a slot encoder's entities, and `ppo.slot_encoder` is `[]` (none)",
            );
        }
        if !(self.value_loss_weight.is_finite() && self.value_loss_weight >= 0.0) {
            return bad("value_loss_weight", "must be a finite number >= 0");
        }
        Ok(())
    }
}

/// The trained networks, as burn modules (the autodiff reference path; see [`Network`]).
#[derive(Module, Debug)]
pub enum PpoModel {
    /// A policy and a value network on the observation.
    Separate(SeparateNets),
    /// One trunk with a policy head and a value head.
    Shared(ActorCritic),
}

/// A policy and a separate value network.
#[derive(Module, Debug)]
pub struct SeparateNets {
    /// Policy.
    pub actor: Actor,
    /// Value function on the observation.
    pub critic: Critic,
}

impl PpoModel {
    /// The policy's outputs (Gaussian means or logits, `[batch, param_dim]`) and the values
    /// `[batch]` on `obs`.
    fn outputs_values(&self, obs: Tensor<2>) -> (Tensor<2>, Tensor<1>) {
        match self {
            PpoModel::Separate(m) => (m.actor.net.forward(obs.clone()), m.critic.forward(obs)),
            PpoModel::Shared(m) => {
                let y = m.net.forward(obs);
                let [b, w] = y.dims();
                (
                    y.clone().slice([0..b, 0..w - 1]),
                    y.slice([0..b, w - 1..w]).squeeze_dim::<1>(1),
                )
            }
        }
    }

    /// The action distribution and the values on `obs`, for the loss.
    fn dist_values(&self, obs: Tensor<2>) -> (ActionDist, Tensor<1>) {
        match self {
            PpoModel::Separate(m) => (m.actor.dist(obs.clone()), m.critic.forward(obs)),
            PpoModel::Shared(m) => m.forward(obs),
        }
    }

    /// The device the parameters live on.
    fn device(&self) -> Device {
        match self {
            PpoModel::Separate(m) => m.actor.net.head.weight.val().device(),
            PpoModel::Shared(m) => m.net.head.weight.val().device(),
        }
    }
}

#[derive(Serialize, Deserialize)]
struct PpoState {
    format: u32,
    lr: f64,
    env_steps: u64,
    adam_step: u64,
    rng: Rng,
    obs_count: f64,
    value_count: f64,
    /// The mutable hyperparameters (absent in checkpoints written before PBT existed).
    #[serde(default)]
    hyper: Option<PpoHyper>,
}

/// The hyperparameters PBT may change, as saved in a checkpoint (the live learning rate is
/// `PpoState::lr`; `lr_base` is the schedule's base).
#[derive(Clone, Debug, Serialize, Deserialize)]
struct PpoHyper {
    lr_base: f64,
    gamma: f64,
    gae_lambda: f64,
    clip: f64,
    epochs: usize,
    entropy_coef: f64,
    kl_threshold: f64,
}

/// Host state of the fused kernels: the networks' shapes and their buffers. Parameters, in
/// [`params_of`] order: the actor MLP (or the shared trunk with both heads, whose last output is
/// the value), then the log-std when Gaussian, then the critic MLP when separate.
#[derive(Clone, Debug)]
struct FusedNets {
    /// The actor MLP, or the whole shared network (outputs: the policy's, then the value).
    actor: FusedMlp,
    /// The critic MLP (`None` with a shared trunk).
    critic: Option<FusedMlp>,
    /// The slot encoder in front of both (`ppo.slot_encoder`); its parameters are the last
    /// tensors, from `n_model`.
    encoder: Option<SlotEncoder>,
    /// Number of tensors of the burn model (all but the encoder's).
    n_model: usize,
    ws_enc: SlotWorkspace,
    ws_actor: Workspace,
    ws_critic: Workspace,
    /// A minibatch step's buffers, reused: outputs, values, output gradients, parameter gradients.
    step: StepBuffers,
    /// Number of actor-MLP tensors; `params[n_actor]` is the log-std when Gaussian.
    n_actor: usize,
    /// The policy's outputs per sample (Gaussian means or logits).
    param_dim: usize,
}

/// The buffers of one fused minibatch step, kept between steps so that a step allocates nothing.
#[derive(Clone, Debug, Default)]
struct StepBuffers {
    out: Vec<f32>,
    values: Vec<f32>,
    d_out: Vec<f32>,
    grads: FlatParams,
    /// The loss gradient with respect to the encoder's output, from the actor and the critic.
    d_enc: Vec<f32>,
    d_enc_critic: Vec<f32>,
}

impl FusedNets {
    /// Moves the buffers out (leaving empty ones) so a step can borrow them beside the parameters.
    fn take_buffers(&mut self) -> FusedNets {
        FusedNets {
            actor: self.actor.clone(),
            critic: self.critic.clone(),
            encoder: self.encoder.clone(),
            n_model: self.n_model,
            ws_enc: std::mem::take(&mut self.ws_enc),
            ws_actor: std::mem::take(&mut self.ws_actor),
            ws_critic: std::mem::take(&mut self.ws_critic),
            step: std::mem::take(&mut self.step),
            n_actor: self.n_actor,
            param_dim: self.param_dim,
        }
    }

    /// Forward pass of the policy (and, when `values` is given, the value function) of `n` rows
    /// of `x`: one trunk pass when shared. Writes the policy's outputs `[n][param_dim]` to `out`.
    fn forward(
        &mut self,
        params: &FlatParams,
        gaussian: bool,
        x: &[f32],
        n: usize,
        out: &mut [f32],
        values: Option<&mut [f32]>,
    ) {
        let p = self.param_dim;
        let x = match &self.encoder {
            Some(enc) => {
                enc.forward(&params[self.n_model..], x, n, &mut self.ws_enc);
                &self.ws_enc.y[..n * enc.d_output()]
            }
            None => x,
        };
        self.actor
            .forward(&params[..self.n_actor], x, n, &mut self.ws_actor);
        match &self.critic {
            None => {
                let y = &self.ws_actor.out[..n * (p + 1)];
                split_columns(y, p, out, values);
            }
            Some(critic) => {
                out.copy_from_slice(&self.ws_actor.out[..n * p]);
                if let Some(v) = values {
                    let c0 = self.n_actor + usize::from(gaussian);
                    critic.forward(&params[c0..self.n_model], x, n, &mut self.ws_critic);
                    v.copy_from_slice(&self.ws_critic.out[..n]);
                }
            }
        }
    }
}

/// `buf` resized to `len`, as a slice, when `len` is given.
fn sized(buf: &mut Vec<f32>, len: Option<usize>) -> Option<&mut [f32]> {
    len.map(|n| {
        buf.resize(n, 0.0);
        buf.as_mut_slice()
    })
}

/// Splits rows of `p + 1` columns into the first `p` (to `out`) and the last (to `values`).
fn split_columns(y: &[f32], p: usize, out: &mut [f32], values: Option<&mut [f32]>) {
    for (row, o) in y.chunks_exact(p + 1).zip(out.chunks_exact_mut(p.max(1))) {
        o[..p].copy_from_slice(&row[..p]);
    }
    if let Some(v) = values {
        for (row, v) in y.chunks_exact(p + 1).zip(v.iter_mut()) {
            *v = row[p];
        }
    }
}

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
    obs_rms: RunningMeanStd,
    /// The statistics observations are normalised with: `obs_rms`, with the slot encoder's
    /// channel groups pooled (see [`PpoConfig::slot_encoder`]).
    obs_norm: RunningMeanStd,
    /// The slot encoder's channel groups (empty without one).
    obs_groups: Vec<Vec<usize>>,
    /// With `slot_pool = "present"`: the statistics of the present entities' slot channels
    /// (`slots.width()` channels), which the groups are normalised with.
    slot_rms: Option<RunningMeanStd>,
    value_rms: RunningMeanStd,
    env_steps: u64,
    total_steps: u64,
    obs_dim: usize,
    act_dim: usize,
    discrete: bool,
    /// The processes of the run ([`Algorithm::distribute`]; one by default).
    ranks: Ranks,
}

fn non_finite(quantity: &str, iteration: u64) -> ZooError {
    ZooError::NonFinite {
        quantity: quantity.into(),
        iteration,
    }
}

fn tensor1(v: Vec<f32>, device: &Device) -> Tensor<1> {
    let n = v.len();
    Tensor::from_data(TensorData::new(v, [n]), device)
}

fn tensor2(v: Vec<f32>, cols: usize, device: &Device) -> Tensor<2> {
    let rows = v.len() / cols.max(1);
    Tensor::from_data(TensorData::new(v, [rows, cols]), device)
}

fn host1(t: Tensor<1>) -> Vec<f32> {
    t.into_data().try_to_vec::<f32>().expect("f32 tensor")
}

fn host2(t: Tensor<2>) -> Vec<f32> {
    t.into_data().try_to_vec::<f32>().expect("f32 tensor")
}

fn scalar(t: Tensor<1>) -> f64 {
    f64::from(host1(t)[0])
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
        let encoder = match (cfg.slot_encoder.split_last(), &agent.slots) {
            (None, _) => None,
            (Some(_), None) => {
                return Err(ZooError::Incompatible(format!(
                    "`ppo.slot_encoder` reads the entities an env declares in its observation, and env `{}` declares none for agent `{}`; leave `ppo.slot_encoder = []`",
                    ctx.spec.name, agent.name
                )));
            }
            (Some((&embed, hidden)), Some(slots)) => Some(
                SlotEncoder::new(
                    slots.clone(),
                    obs_dim,
                    hidden.to_vec(),
                    embed,
                    cfg.activation,
                    cfg.slot_pool,
                )
                .map_err(|reason| {
                    ZooError::Incompatible(format!(
                        "`ppo.slot_encoder` on env `{}`: {reason}",
                        ctx.spec.name
                    ))
                })?,
            ),
        };
        // What the policy and value MLPs read: the encoder's output, or the observation.
        let net_dim = encoder.as_ref().map_or(obs_dim, SlotEncoder::d_output);
        let mut init_rng = rng_for(ctx.seed, "init", 0);
        let actor_cfg = ActorConfig {
            obs_dim: net_dim,
            action: agent.action.clone(),
            hidden: cfg.hidden.clone(),
            activation: cfg.activation,
            d2rl: cfg.d2rl,
            init: cfg.init,
            log_std_init: cfg.log_std_init as f32,
        };
        let model = match cfg.network {
            Network::Shared => PpoModel::Shared(actor_cfg.init_shared(&ctx.device, &mut init_rng)),
            Network::Separate => PpoModel::Separate(SeparateNets {
                actor: actor_cfg.init(&ctx.device, &mut init_rng),
                critic: CriticConfig {
                    input_dim: net_dim,
                    hidden: cfg.hidden.clone(),
                    activation: cfg.activation,
                    d2rl: cfg.d2rl,
                    init: cfg.init,
                }
                .init(&ctx.device, &mut init_rng),
            }),
        };
        let adam = Adam {
            eps: cfg.adam_eps as f32,
            max_grad_norm: cfg.max_grad_norm as f32,
            ..Adam::default()
        };
        let mlp = |d_input: usize, d_output: usize| {
            FusedMlp::of(&MlpConfig {
                d_input,
                hidden: cfg.hidden.clone(),
                d_output,
                activation: cfg.activation,
                d2rl: cfg.d2rl,
                init: cfg.init,
                output_gain: 1.0,
            })
        };
        let param_dim = agent.action.param_dim();
        let actor = match cfg.network {
            Network::Shared => mlp(net_dim, param_dim + 1),
            Network::Separate => mlp(net_dim, param_dim),
        };
        let mut params = params_of(&model);
        let n_model = params.len();
        if let Some(enc) = &encoder {
            params.extend(enc.init_params(cfg.init, &mut init_rng));
        }
        let obs_groups = encoder
            .as_ref()
            .map_or_else(Vec::new, SlotEncoder::channel_groups);
        let slot_rms = encoder
            .as_ref()
            .filter(|e| e.pool == SlotPool::Present)
            .map(|e| RunningMeanStd::new(e.slots.width()));
        let fused = FusedNets {
            n_actor: actor.num_tensors(),
            actor,
            critic: (cfg.network == Network::Separate).then(|| mlp(net_dim, 1)),
            encoder,
            n_model,
            ws_enc: SlotWorkspace::default(),
            ws_actor: Workspace::default(),
            ws_critic: Workspace::default(),
            step: StepBuffers::default(),
            param_dim,
        };
        Ok(Self {
            params,
            fused,
            infer: model.valid(),
            model,
            adam,
            adam_state: AdamState::default(),
            ranks: std::sync::Arc::new(Alone),
            lr: cfg.lr,
            rng: rng_for(ctx.seed, "policy", 0),
            obs_rms: RunningMeanStd::new(obs_dim),
            obs_norm: RunningMeanStd::new(obs_dim),
            obs_groups,
            slot_rms,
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

    fn norm_obs(&self, raw: &[f32]) -> Vec<f32> {
        let mut x = raw.to_vec();
        if self.cfg.normalize_obs {
            self.obs_norm.normalize(&mut x, self.cfg.obs_clip as f32);
        }
        if let Some(enc) = &self.fused.encoder {
            enc.zero_absent(raw, &mut x);
        }
        x
    }

    /// Updates the observation statistics with the raw observations `raw` and recomputes the
    /// normalising ones.
    fn update_obs_stats(&mut self, raw: &[f32]) {
        self.obs_rms.update_across(raw, self.ranks.as_ref());
        if let (Some(rms), Some(enc)) = (&mut self.slot_rms, &self.fused.encoder) {
            rms.update_across(&enc.present_rows(raw), self.ranks.as_ref());
        }
        self.refresh_obs_norm();
    }

    /// Recomputes the normalising statistics from `obs_rms` (and `slot_rms`) after they changed.
    fn refresh_obs_norm(&mut self) {
        self.obs_norm = if self.obs_groups.is_empty() {
            self.obs_rms.clone()
        } else {
            self.obs_rms.pooled(&self.obs_groups)
        };
        if let Some(rms) = &self.slot_rms {
            self.obs_norm.set_groups_from(&self.obs_groups, rms);
        }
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

    fn denorm_values(&self, v: &mut [f32]) {
        if self.cfg.normalize_value {
            v.iter_mut()
                .for_each(|x| *x = self.value_rms.denormalize_scalar(*x));
        }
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

impl Ppo {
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

    fn update_minibatch_autodiff(
        &mut self,
        batch: &Minibatch,
        iteration: u64,
    ) -> zoo_core::error::Result<MinibatchStats> {
        let cfg = &self.cfg;
        let clip = cfg.clip as f32;
        let dev = &self.device;
        let obs = tensor2(batch.obs.clone(), self.obs_dim, dev);
        let acts = tensor2(batch.actions.clone(), self.act_dim, dev);
        let old_logp = tensor1(batch.old_log_probs.clone(), dev);
        let advantages = tensor1(batch.advantages.clone(), dev);
        let returns = tensor1(batch.returns.clone(), dev);
        let old_v = tensor1(batch.old_values.clone(), dev);

        // One trunk pass for both when shared: both losses' gradients then reach the trunk.
        let (dist, values) = self.model.dist_values(obs);
        let logp = dist.log_prob(acts);
        let log_ratio = logp - old_logp;
        let ratio = log_ratio.clone().exp();
        let pg_loss = clipped_surrogate(ratio, advantages, clip).mean();
        let v_loss = value_loss(values, old_v, returns, cfg.clip_value.then_some(clip)).mean();
        let entropy = dist.entropy().mean();
        let b_loss = match (dist.mean(), self.discrete) {
            (Some(m), false) if cfg.bounds_loss_coef != 0.0 => {
                bounds_loss(m.clone(), cfg.bound as f32).mean()
            }
            _ => Tensor::<1>::zeros([1], dev),
        };
        let loss = pg_loss.clone() + v_loss.clone().mul_scalar(cfg.value_loss_weight)
            - entropy.clone().mul_scalar(cfg.entropy_coef)
            + b_loss.clone().mul_scalar(cfg.bounds_loss_coef);
        if !scalar(loss.clone().detach()).is_finite() {
            return Err(non_finite("loss/total", iteration));
        }
        let out_host = host2(
            match &dist {
                ActionDist::Gaussian { mean, .. } => mean.clone(),
                ActionDist::Categorical { log_probs } => log_probs.clone(),
            }
            .detach()
            .inner(),
        );
        let kl = batch.kl(
            cfg.kl_estimator,
            &out_host,
            (!self.discrete).then(|| self.params[self.fused.n_actor].as_slice()),
            &host1(log_ratio.clone().detach().inner()),
        );
        let grads = loss.backward();
        let g = grads_of(&self.model, &grads);
        if !g.iter().all(|v| all_finite(v)) {
            return Err(non_finite("gradient", iteration));
        }
        let grad_norm = self
            .adam
            .step(&mut self.adam_state, &mut self.params, &g, self.lr as f32);
        let model = std::mem::replace(&mut self.model, self.infer.clone());
        self.model = load_params(model, &self.params).map_err(ZooError::Other)?;
        let lr_host = host1(log_ratio.detach().inner());
        Ok(MinibatchStats {
            policy_loss: scalar(pg_loss.detach()),
            value_loss: scalar(v_loss.detach()),
            entropy: scalar(entropy.detach()),
            bounds_loss: scalar(b_loss.detach()),
            kl,
            approx_kl: approx_kl(&lr_host),
            clip_fraction: clip_fraction(&lr_host, clip),
            grad_norm: f64::from(grad_norm),
        })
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

    /// The fused kernel's minibatch step: the same loss as the autodiff path, differentiated by
    /// hand (per-sample gradients with respect to the policy outputs, log-std and values, then the
    /// two MLPs' backward passes).
    #[allow(
        clippy::too_many_lines,
        reason = "the loss and its gradient read top to bottom"
    )]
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
        let c0 = n_actor + usize::from(gaussian);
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
        // Every tensor's gradient is overwritten below (the MLPs' by their backward passes, the
        // log-std's by its copy), so the reused buffers need sizing, not clearing.
        let mut grads = std::mem::take(&mut sb.grads);
        grads.resize(self.params.len(), Vec::new());
        for (g, v) in grads.iter_mut().zip(&self.params) {
            g.resize(v.len(), 0.0);
        }
        {
            let n_model = f.n_model;
            let (g_model, g_enc) = grads.split_at_mut(n_model);
            let (g_actor, rest) = g_model.split_at_mut(n_actor);
            if gaussian {
                rest[0].copy_from_slice(&pol.d_log_std);
            }
            // The MLPs read the encoder's output when there is one; they then also return the
            // loss gradient with respect to it.
            let d_net = f.encoder.as_ref().map(SlotEncoder::d_output);
            let x_net: &[f32] = match d_net {
                Some(d) => &f.ws_enc.y[..b * d],
                None => &batch.obs,
            };
            let d_x_actor = sized(&mut sb.d_enc, d_net.map(|d| b * d));
            let d_x_critic = sized(
                &mut sb.d_enc_critic,
                d_net.filter(|_| f.critic.is_some()).map(|d| b * d),
            );
            match &f.critic {
                // Shared trunk: the policy's and the value's output gradients side by side, one
                // backward pass, so both reach the trunk.
                None => {
                    let d_out = &mut sb.d_out;
                    d_out.resize(b * (p + 1), 0.0);
                    for ((row, d_pol), d_v) in d_out[..b * (p + 1)]
                        .chunks_exact_mut(p + 1)
                        .zip(pol.d_out.chunks_exact(p))
                        .zip(&d_values)
                    {
                        row[..p].copy_from_slice(d_pol);
                        row[p] = *d_v;
                    }
                    f.actor.backward_input(
                        &self.params[..n_actor],
                        x_net,
                        b,
                        &mut f.ws_actor,
                        &d_out[..b * (p + 1)],
                        g_actor,
                        d_x_actor,
                    );
                }
                Some(critic) => {
                    f.actor.backward_input(
                        &self.params[..n_actor],
                        x_net,
                        b,
                        &mut f.ws_actor,
                        &pol.d_out,
                        g_actor,
                        d_x_actor,
                    );
                    let has_critic_dx = d_x_critic.is_some();
                    critic.backward_input(
                        &self.params[c0..n_model],
                        x_net,
                        b,
                        &mut f.ws_critic,
                        &d_values,
                        &mut rest[usize::from(gaussian)..],
                        d_x_critic,
                    );
                    if has_critic_dx {
                        for (a, c) in sb.d_enc.iter_mut().zip(&sb.d_enc_critic) {
                            *a += c;
                        }
                    }
                }
            }
            if let Some(enc) = &f.encoder {
                enc.backward(&self.params[n_model..], b, &mut f.ws_enc, &sb.d_enc, g_enc);
            }
        }
        let finite = grads.iter().all(|g| all_finite(g));
        let grad_norm = finite.then(|| {
            self.adam.step(
                &mut self.adam_state,
                &mut self.params,
                &grads,
                self.lr as f32,
            )
        });
        sb.grads = grads;
        f.step = sb;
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
}

impl Algorithm for Ppo {
    #[allow(
        clippy::too_many_lines,
        reason = "the whole update reads top to bottom, as in CleanRL"
    )]
    fn iterate(&mut self, envs: &mut VecEnv, iteration: u64) -> zoo_core::error::Result<IterStats> {
        let cfg = self.cfg.clone();
        let (n, t_len, od, ad) = (envs.len(), cfg.horizon, self.obs_dim, self.act_dim);
        let p = self.fused.param_dim;
        let batch = n * t_len;

        // ---- Rollout: act with the current policy, [t][env] buffers. ----
        let mut obs_buf = vec![0.0f32; batch * od];
        let mut raw_obs = vec![0.0f32; batch * od];
        let mut act_buf = vec![0.0f32; batch * ad];
        let mut logp_buf = vec![0.0f32; batch];
        // The rollout policy's outputs and log-std, for the analytic KL of the schedule.
        let mut out_buf = vec![0.0f32; batch * p];
        let old_log_std = self.log_std().map_or_else(Vec::new, <[f32]>::to_vec);
        let mut val_buf = vec![0.0f32; batch];
        let mut rew_buf = vec![0.0f32; batch];
        let mut term_buf = vec![false; batch];
        let mut trunc_buf = vec![false; batch];
        let mut final_val = vec![0.0f32; batch];
        let mut episodes = Vec::new();
        for t in 0..t_len {
            let raw = envs.obs(0);
            if !all_finite(raw) {
                return Err(non_finite("observation of agent 0", iteration));
            }
            raw_obs[t * n * od..(t + 1) * n * od].copy_from_slice(raw);
            let x = self.norm_obs(raw);
            let acts = &mut act_buf[t * n * ad..(t + 1) * n * ad];
            self.act_norm(
                &x,
                n,
                false,
                acts,
                &mut logp_buf[t * n..(t + 1) * n],
                &mut out_buf[t * n * p..(t + 1) * n * p],
                Some(&mut val_buf[t * n..(t + 1) * n]),
            );
            obs_buf[t * n * od..(t + 1) * n * od].copy_from_slice(&x);
            envs.step(&[&act_buf[t * n * ad..(t + 1) * n * ad]]);
            let r = envs.rewards(0);
            if !all_finite(r) {
                return Err(non_finite("reward of agent 0", iteration));
            }
            rew_buf[t * n..(t + 1) * n].copy_from_slice(r);
            term_buf[t * n..(t + 1) * n].copy_from_slice(envs.terminated());
            trunc_buf[t * n..(t + 1) * n].copy_from_slice(envs.truncated());
            // Truncated episodes bootstrap from the value of the observation they were cut on.
            let cut: Vec<usize> = (0..n).filter(|&e| envs.truncated()[e]).collect();
            if !cut.is_empty() {
                let mut fo = Vec::with_capacity(cut.len() * od);
                for &e in &cut {
                    fo.extend_from_slice(&envs.final_obs(0)[e * od..(e + 1) * od]);
                }
                if !all_finite(&fo) {
                    return Err(non_finite("final observation of agent 0", iteration));
                }
                let fo = self.norm_obs(&fo);
                let mut v = vec![0.0; cut.len()];
                self.values_norm(&fo, cut.len(), &mut v);
                for (k, &e) in cut.iter().enumerate() {
                    final_val[t * n + e] = v[k];
                }
            }
            episodes.extend(envs.drain_finished());
        }
        let mut last_val = vec![0.0f32; n];
        let x = self.norm_obs(envs.obs(0));
        self.values_norm(&x, n, &mut last_val);

        // ---- Advantages: GAE on denormalised values. ----
        let update_start = std::time::Instant::now();
        self.denorm_values(&mut val_buf);
        self.denorm_values(&mut final_val);
        self.denorm_values(&mut last_val);
        let mut adv = vec![0.0f32; batch];
        let mut ret = vec![0.0f32; batch];
        gae(
            n,
            &rew_buf,
            &val_buf,
            &term_buf,
            &trunc_buf,
            &final_val,
            &last_val,
            cfg.gamma as f32,
            cfg.gae_lambda as f32,
            &mut adv,
            &mut ret,
        );
        let explained_var = explained_variance(&val_buf, &ret);
        if cfg.normalize_value {
            self.value_rms.update_across(&ret, self.ranks.as_ref());
            ret.iter_mut()
                .for_each(|r| *r = self.value_rms.normalize_scalar(*r));
        }
        // The rollout-time values for value clipping, on the same (updated) scale as the returns
        // (as rl_games normalises both with the new statistics).
        let old_values_norm: Vec<f32> = if cfg.normalize_value {
            val_buf
                .iter()
                .map(|x| self.value_rms.normalize_scalar(*x))
                .collect()
        } else {
            val_buf.clone()
        };
        if cfg.normalize_advantage {
            normalize_in_place(&mut adv);
        }
        if cfg.normalize_obs {
            self.update_obs_stats(&raw_obs);
        }

        // ---- Update: epochs of shuffled minibatches. ----
        let mb = cfg.minibatch_size.min(batch);
        let mut idx: Vec<usize> = (0..batch).collect();
        let (mut pg_sum, mut v_sum, mut ent_sum, mut b_sum, mut cf_sum, mut gn_sum) =
            (0.0, 0.0, 0.0, 0.0, 0.0, 0.0);
        let (mut kl_sum, mut k3_sum) = (0.0, 0.0);
        let mut updates = 0usize;

        let mut kl_epoch = 0.0;
        for _epoch in 0..cfg.epochs {
            idx.shuffle(&mut self.rng);
            let (mut kl_e, mut nb) = (0.0, 0usize);
            for chunk in idx.chunks(mb) {
                let gather = |src: &[f32], d: usize| -> Vec<f32> {
                    let mut out = Vec::with_capacity(chunk.len() * d);
                    for &i in chunk {
                        out.extend_from_slice(&src[i * d..(i + 1) * d]);
                    }
                    out
                };
                let batch = Minibatch {
                    obs: gather(&obs_buf, od),
                    actions: gather(&act_buf, ad),
                    old_log_probs: gather(&logp_buf, 1),
                    advantages: gather(&adv, 1),
                    returns: gather(&ret, 1),
                    old_values: gather(&old_values_norm, 1),
                    old_outputs: gather(&out_buf, p),
                    old_log_std: old_log_std.clone(),
                };
                let st = self.update_minibatch(&batch, iteration)?;
                kl_e += st.kl;
                nb += 1;
                pg_sum += st.policy_loss;
                v_sum += st.value_loss;
                ent_sum += st.entropy;
                b_sum += st.bounds_loss;
                kl_sum += st.kl;
                k3_sum += st.approx_kl;
                cf_sum += st.clip_fraction;
                gn_sum += st.grad_norm;
                updates += 1;
            }
            // Every rank adapts its learning rate to the ranks' mean KL: the same rate on each.
            kl_epoch = mean_f64(self.ranks.as_ref(), kl_e / nb.max(1) as f64);
            if cfg.lr_schedule == LrSchedule::Adaptive {
                self.lr = adaptive_lr(self.lr, kl_epoch, cfg.kl_threshold, cfg.lr_min, cfg.lr_max);
            }
        }
        // Every rank's steps (the schedule's budget is the whole run's).
        self.env_steps += (batch * self.ranks.size()) as u64;
        if cfg.lr_schedule == LrSchedule::Linear {
            let frac = 1.0 - (self.env_steps as f64 / self.total_steps.max(1) as f64).min(1.0);
            self.lr = cfg.lr * frac;
        }
        self.sync_model()?;

        let u = updates.max(1) as f64;
        let mut scalars = vec![
            Scalar::new("losses/policy_loss", "1", pg_sum / u),
            Scalar::new("losses/value_loss", "1", v_sum / u),
            Scalar::new("losses/entropy", "nats", ent_sum / u),
            Scalar::new("losses/bounds_loss", "1", b_sum / u),
            Scalar::new("losses/kl", "nats", kl_sum / u),
            Scalar::new("losses/kl_last_epoch", "nats", kl_epoch),
            Scalar::new("losses/approx_kl", "nats", k3_sum / u),
            Scalar::new("losses/clipfrac", "1", cf_sum / u),
            Scalar::new("losses/explained_variance", "1", explained_var),
            Scalar::new("losses/grad_norm", "1", gn_sum / u),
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
        debug_assert_eq!(agent, 0);
        let x = self.norm_obs(obs);
        let mut lp = vec![0.0; n];
        let mut out = vec![0.0; n * self.fused.param_dim];
        self.act_norm(&x, n, deterministic, actions, &mut lp, &mut out, None);
    }

    fn save(&self, dir: &Path) -> zoo_core::error::Result<()> {
        std::fs::create_dir_all(dir).map_err(|e| ZooError::io(dir, e))?;
        let mut arrays: Vec<(String, &[f32])> = Vec::new();
        for (i, p) in self.params.iter().enumerate() {
            arrays.push((format!("param{i}"), p));
        }
        for (i, m) in self.adam_state.m.iter().enumerate() {
            arrays.push((format!("adam_m{i}"), m));
        }
        for (i, v) in self.adam_state.v.iter().enumerate() {
            arrays.push((format!("adam_v{i}"), v));
        }
        // Normaliser statistics stay f64, in a JSON side file, so a resume is exact.
        write_arrays(&dir.join("weights.bin"), &arrays)?;
        write_json(
            &dir.join("normalizers.json"),
            &(&self.obs_rms, &self.value_rms),
        )?;
        if let Some(rms) = &self.slot_rms {
            write_json(&dir.join("slot_normalizer.json"), rms)?;
        }
        write_json(
            &dir.join("state.json"),
            &PpoState {
                format: 1,
                lr: self.lr,
                env_steps: self.env_steps,
                adam_step: self.adam_state.step,
                rng: self.rng.clone(),
                obs_count: self.obs_rms.count,
                value_count: self.value_rms.count,
                hyper: Some(PpoHyper {
                    lr_base: self.cfg.lr,
                    gamma: self.cfg.gamma,
                    gae_lambda: self.cfg.gae_lambda,
                    clip: self.cfg.clip,
                    epochs: self.cfg.epochs,
                    entropy_coef: self.cfg.entropy_coef,
                    kl_threshold: self.cfg.kl_threshold,
                }),
            },
        )
    }

    fn load(&mut self, dir: &Path) -> zoo_core::error::Result<()> {
        let wpath = dir.join("weights.bin");
        let arrays = read_arrays(&wpath)?;
        let n_params = self.params.len();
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
        let params = take("param");
        if params.len() != n_params {
            return Err(ZooError::Checkpoint {
                path: wpath,
                reason: format!(
                    "holds {} parameter tensors, this network has {n_params} (different [ppo] network config? `ppo.network` is `{}` and `ppo.slot_encoder` is {:?} here; checkpoints written before `ppo.network` existed are `separate`)",
                    params.len(),
                    match self.cfg.network {
                        Network::Shared => "shared",
                        Network::Separate => "separate",
                    },
                    self.cfg.slot_encoder
                ),
            });
        }
        if let Some((k, _)) = params
            .iter()
            .zip(&self.params)
            .enumerate()
            .find(|(_, (a, b))| a.len() != b.len())
        {
            return Err(ZooError::Checkpoint {
                path: wpath,
                reason: format!("parameter tensor {k} has another size than this network's"),
            });
        }
        self.params = params;
        let state: PpoState = read_json(&dir.join("state.json"))?;
        let (obs_rms, value_rms): (RunningMeanStd, RunningMeanStd) =
            read_json(&dir.join("normalizers.json"))?;
        if obs_rms.dim() != self.obs_dim {
            return Err(ZooError::Checkpoint {
                path: dir.join("normalizers.json"),
                reason: "observation size differs from the env's".into(),
            });
        }
        self.adam_state = AdamState {
            m: take("adam_m"),
            v: take("adam_v"),
            step: state.adam_step,
        };
        let path = dir.join("slot_normalizer.json");
        if self.slot_rms.is_some() != path.exists() {
            return Err(ZooError::Checkpoint {
                path,
                reason: format!(
                    "a checkpoint of the other slot pooling (`ppo.slot_pool` is `{}` here, and this file is {}): resume with the run's own config",
                    self.cfg.slot_pool.name(),
                    if self.slot_rms.is_some() {
                        "missing"
                    } else {
                        "present"
                    }
                ),
            });
        }
        if let Some(rms) = &mut self.slot_rms {
            let read: RunningMeanStd = read_json(&path)?;
            if read.dim() != rms.dim() {
                return Err(ZooError::Checkpoint {
                    path,
                    reason: format!(
                        "holds statistics of {} slot channels, this env's slots have {}",
                        read.dim(),
                        rms.dim()
                    ),
                });
            }
            *rms = read;
        }
        self.obs_rms = obs_rms;
        self.refresh_obs_norm();
        self.value_rms = value_rms;
        self.lr = state.lr;
        self.env_steps = state.env_steps;
        self.rng = state.rng;
        if let Some(h) = state.hyper {
            self.cfg.lr = h.lr_base;
            self.cfg.gamma = h.gamma;
            self.cfg.gae_lambda = h.gae_lambda;
            self.cfg.clip = h.clip;
            self.cfg.epochs = h.epochs;
            self.cfg.entropy_coef = h.entropy_coef;
            self.cfg.kl_threshold = h.kl_threshold;
        }
        self.sync_model()
    }

    fn hyperparams(&self) -> Vec<(String, f64)> {
        [
            ("lr", self.lr),
            ("gamma", self.cfg.gamma),
            ("gae_lambda", self.cfg.gae_lambda),
            ("clip", self.cfg.clip),
            ("epochs", self.cfg.epochs as f64),
            ("entropy_coef", self.cfg.entropy_coef),
            ("kl_threshold", self.cfg.kl_threshold),
        ]
        .into_iter()
        .map(|(k, v)| (k.to_string(), v))
        .collect()
    }

    fn distribute(&mut self, ranks: Ranks) -> zoo_core::error::Result<()> {
        // Rank 0's parameters and optimiser state on every rank (a resume loaded the same ones
        // everywhere already; a fresh start may have drawn them from another seed).
        for p in self.params.iter_mut() {
            ranks.broadcast_f32(p);
        }
        for m in self
            .adam_state
            .m
            .iter_mut()
            .chain(self.adam_state.v.iter_mut())
        {
            ranks.broadcast_f32(m);
        }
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
        let c = &mut self.cfg;
        match name {
            "lr" => {
                self.lr = value;
                // The schedule's base moves with it, so the next iteration continues from `value`.
                c.lr = c
                    .lr_schedule
                    .base_for(value, self.env_steps, self.total_steps);
            }
            "gamma" => c.gamma = value,
            "gae_lambda" => c.gae_lambda = value,
            "clip" => c.clip = value,
            "epochs" => c.epochs = value.round() as usize,
            "entropy_coef" => c.entropy_coef = value,
            "kl_threshold" => c.kl_threshold = value,
            _ => return Err(unknown_hyperparam("ppo", name, &self.hyperparams())),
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

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng as _, SeedableRng};
    use zoo_core::{AgentSpec, EnvSpec};

    /// The small test config: a loss with every term active, no gradient clipping.
    fn test_cfg(kernel: Kernel) -> PpoConfig {
        PpoConfig {
            hidden: vec![16, 8],
            kernel,
            entropy_coef: 0.01,
            bounds_loss_coef: 0.5,
            bound: 0.1,
            adam_eps: 1.0,
            max_grad_norm: 0.0,
            lr: 1e-2,
            ..PpoConfig::default()
        }
    }

    fn ppo(action: Space, kernel: Kernel) -> Ppo {
        ppo_with(&test_cfg(kernel), action)
    }

    fn ppo_with(cfg: &PpoConfig, action: Space) -> Ppo {
        ppo_on(cfg, "t", AgentSpec::new("a", Space::unbounded(5), action)).unwrap()
    }

    /// PPO with `cfg` on a one-agent spec named `name` whose agent is `agent` (the state is the
    /// agent's observation space).
    fn ppo_on(cfg: &PpoConfig, name: &str, agent: AgentSpec) -> Result<Ppo, ZooError> {
        let spec = EnvSpec {
            name: name.into(),
            state: agent.observation.clone(),
            agents: vec![agent],
            max_episode_steps: 10,
            info: vec![],
            state_slots: None,
        };
        Ppo::new(AlgoContext {
            spec,
            config: table_of(cfg),
            device: Device::default().autodiff(),
            seed: 4,
            num_envs: 1,
            total_steps: 100,
        })
    }

    /// The fused kernel's hand-derived gradients give the same update as burn's autodiff, for
    /// both network layouts (a shared trunk takes both losses' gradients).
    #[test]
    fn fused_and_autodiff_updates_agree() {
        for (action, network) in [
            (Space::uniform_box(3, -1.0, 1.0), Network::Separate),
            (Space::Discrete(4), Network::Separate),
            (Space::uniform_box(3, -1.0, 1.0), Network::Shared),
            (Space::Discrete(4), Network::Shared),
        ] {
            let cfg = |kernel| PpoConfig {
                network,
                ..test_cfg(kernel)
            };
            let (mut a, mut b) = (
                ppo_with(&cfg(Kernel::Fused), action.clone()),
                ppo_with(&cfg(Kernel::Autodiff), action.clone()),
            );
            assert_eq!(a.flat_params(), b.flat_params());
            let batch = random_batch(&mut a, 64, 9);
            let (sa, sb) = (
                a.update_minibatch(&batch, 1).unwrap(),
                b.update_minibatch(&batch, 1).unwrap(),
            );
            for (x, y, what) in [
                (sa.policy_loss, sb.policy_loss, "policy"),
                (sa.value_loss, sb.value_loss, "value"),
                (sa.entropy, sb.entropy, "entropy"),
                (sa.bounds_loss, sb.bounds_loss, "bounds"),
                (sa.kl, sb.kl, "kl"),
                (sa.grad_norm, sb.grad_norm, "grad norm"),
            ] {
                assert!(
                    (x - y).abs() < 1e-4 * (1.0 + y.abs()),
                    "{action:?} {network:?} {what}: {x} vs {y}"
                );
            }
            assert!(sa.clip_fraction > 0.0, "the test batch exercises clipping");
            let before = ppo_with(&cfg(Kernel::Fused), action.clone());
            for (k, ((pa, pb), p0)) in a
                .flat_params()
                .iter()
                .zip(b.flat_params())
                .zip(before.flat_params())
                .enumerate()
            {
                assert_ne!(pa, p0, "{action:?} {network:?}: tensor {k} moved");
                for (x, y) in pa.iter().zip(pb) {
                    assert!(
                        (x - y).abs() < 2e-6,
                        "{action:?} {network:?} tensor {k}: {x} vs {y}"
                    );
                }
            }
        }
    }

    /// A random minibatch of `n` samples acted on by `p`'s current policy, as if from an older
    /// policy: old log-probs, outputs and log-std perturbed so that ratios and the KL differ from
    /// 1 and 0.
    fn random_batch(p: &mut Ppo, n: usize, seed: u64) -> Minibatch {
        let mut rng = Rng::seed_from_u64(seed);
        let obs: Vec<f32> = (0..n * p.obs_dim)
            .map(|_| rng.random_range(-2.0..2.0))
            .collect();
        let mut acts = vec![0.0; n * p.act_dim];
        let mut lp = vec![0.0; n];
        let mut out = vec![0.0; n * p.fused.param_dim];
        p.act_batch(&obs, n, &mut acts, &mut lp, &mut out);
        let mut jitter = |v: &[f32], by: f32| -> Vec<f32> {
            v.iter().map(|x| x + rng.random_range(-by..by)).collect()
        };
        let old_log_std = jitter(p.log_std().unwrap_or(&[]), 0.2);
        Minibatch {
            obs,
            actions: acts,
            old_log_probs: jitter(&lp, 0.4),
            old_outputs: jitter(&out, 0.3),
            old_log_std,
            advantages: jitter(&vec![0.0; n], 1.0),
            returns: jitter(&vec![0.0; n], 1.0),
            old_values: jitter(&vec![0.0; n], 0.3),
        }
    }

    /// PPO on a 12-channel observation declaring 3 entities (2 + 1 channels each, in two
    /// blocks; entity `k` absent when its channel of the second block is `-1 - k`), with a slot
    /// encoder `[6, 4]`.
    fn ppo_slots(network: Network, action: Space) -> Result<Ppo, ZooError> {
        ppo_slots_pooled(network, action, SlotPool::Mean)
    }

    /// [`ppo_slots`] with the encoder averaging as `pool` says.
    fn ppo_slots_pooled(network: Network, action: Space, pool: SlotPool) -> Result<Ppo, ZooError> {
        let slots = zoo_core::ObsSlots {
            count: 3,
            blocks: vec![
                zoo_core::SlotBlock {
                    offset: 2,
                    width: 2,
                },
                zoo_core::SlotBlock {
                    offset: 9,
                    width: 1,
                },
            ],
            absent: Some(zoo_core::SlotAbsence {
                block: 1,
                values: vec![-1.0, -2.0, -3.0],
            }),
        };
        let cfg = PpoConfig {
            network,
            slot_encoder: vec![6, 4],
            slot_pool: pool,
            ..test_cfg(Kernel::Fused)
        };
        let agent = AgentSpec {
            slots: Some(slots),
            ..AgentSpec::new("a", Space::unbounded(12), action)
        };
        ppo_on(&cfg, "t", agent)
    }

    /// The total loss of `batch` at `params` (a step at learning rate 0, which moves nothing).
    fn loss_at(p: &mut Ppo, params: &FlatParams, batch: &Minibatch) -> f64 {
        p.params = params.clone();
        p.lr = 0.0;
        let st = p.update_minibatch(batch, 1).unwrap();
        assert_eq!(&p.params, params, "a step at lr 0 moves nothing");
        let c = &p.cfg;
        st.policy_loss + c.value_loss_weight * st.value_loss - c.entropy_coef * st.entropy
            + c.bounds_loss_coef * st.bounds_loss
    }

    /// With a slot encoder, the fused update's gradient (read back from one Adam step, which with
    /// `adam_eps` 1 is `lr · g / (|g| + 1)` per entry) is the total loss's: the directional
    /// derivative along it, by central differences, is `|g|²`, over every tensor and over the
    /// encoder's alone (whose gradient arrives through the MLPs' input gradients), for both
    /// network layouts.
    #[test]
    fn slot_encoder_gradients_are_the_losss() {
        use zoo_core::nn::gradcheck::{first_step_gradient, squared_norm, step_along};
        for (action, network) in [
            (Space::uniform_box(3, -1.0, 1.0), Network::Shared),
            (Space::uniform_box(3, -1.0, 1.0), Network::Separate),
            (Space::Discrete(4), Network::Shared),
        ] {
            let mut a = ppo_slots(network, action.clone()).unwrap();
            let n_model = a.fused.n_model;
            assert_eq!(
                a.params.len(),
                n_model + 4,
                "the encoder's 4 tensors come last"
            );
            let batch = random_batch(&mut a, 64, 9);
            let theta0 = a.params.clone();
            let lr = a.lr as f32;
            a.update_minibatch(&batch, 1).unwrap();
            let g = first_step_gradient(&theta0, &a.params, lr);
            let mut probe = ppo_slots(network, action.clone()).unwrap();
            for (what, from) in [("all tensors", 0), ("the encoder", n_model)] {
                let tensors = |k: usize| k >= from;
                let norm2 = squared_norm(&g, tensors);
                assert!(norm2 > 1e-8, "{action:?} {network:?} {what}: a gradient");
                let h = 1e-2 / norm2.sqrt();
                let shifted = |sign: f64| step_along(&theta0, &g, sign * h, tensors);
                let up = loss_at(&mut probe, &shifted(1.0), &batch);
                let down = loss_at(&mut probe, &shifted(-1.0), &batch);
                let fd = (up - down) / (2.0 * h);
                assert!(
                    (fd - norm2).abs() < 2e-2 * norm2,
                    "{action:?} {network:?} {what}: directional derivative {fd} vs |g|² {norm2}"
                );
            }
        }
    }

    /// A slot encoder needs an env that declares slots, and the fused kernel; the slot channels
    /// are normalised with pooled statistics, the others with their own.
    #[test]
    fn slot_encoder_errors_and_normalisation() {
        let cfg = PpoConfig {
            slot_encoder: vec![8],
            ..test_cfg(Kernel::Fused)
        };
        let plain = AgentSpec::new("a", Space::unbounded(5), Space::uniform_box(3, -1.0, 1.0));
        let err = ppo_on(&cfg, "plain", plain)
            .err()
            .expect("no slots declared");
        let msg = err.to_string();
        assert!(
            msg.contains("declares none") && msg.contains("`plain`"),
            "{msg}"
        );
        let bad = PpoConfig {
            slot_encoder: vec![8],
            ..test_cfg(Kernel::Autodiff)
        };
        let msg = bad.validate().unwrap_err().to_string();
        assert!(
            msg.contains("ppo.slot_encoder") && msg.contains("fused"),
            "{msg}"
        );
        let no_encoder = PpoConfig {
            slot_pool: SlotPool::Present,
            ..test_cfg(Kernel::Fused)
        };
        let msg = no_encoder.validate().unwrap_err().to_string();
        assert!(
            msg.contains("ppo.slot_pool") && msg.contains("`ppo.slot_encoder` is `[]`"),
            "{msg}"
        );

        let mut p = ppo_slots(Network::Shared, Space::uniform_box(3, -1.0, 1.0)).unwrap();
        let raw: Vec<f32> = (0..40 * 12).map(|i| ((i * 7) % 13) as f32).collect();
        p.obs_rms.update(&raw);
        p.refresh_obs_norm();
        // Channel 2 is entity 0's first channel, 4 entity 1's and 6 entity 2's: one group.
        assert_eq!(p.obs_norm.mean[2], p.obs_norm.mean[4]);
        assert_eq!(p.obs_norm.mean[2], p.obs_norm.mean[6]);
        assert_ne!(p.obs_rms.mean[2], p.obs_rms.mean[4]);
        assert_eq!(
            p.obs_norm.mean[0], p.obs_rms.mean[0],
            "channel 0 is no slot's"
        );
    }

    /// With `slot_pool = "present"` the slots' channels are normalised with the statistics of
    /// the present entities alone, absent entities' channels reach the encoder as zeros, the
    /// statistics survive a checkpoint, and an env without an absence rule is refused by name.
    #[test]
    fn present_pooling_normalises_with_the_present_entities() {
        let mut p = ppo_slots_pooled(
            Network::Shared,
            Space::uniform_box(3, -1.0, 1.0),
            SlotPool::Present,
        )
        .unwrap();
        // 40 rows: entity 1 always absent (channel 10 = -2), entities 0 and 2 present with
        // first channels 100 + i and 200 + i.
        let mut raw = vec![0.5f32; 40 * 12];
        for (i, row) in raw.chunks_exact_mut(12).enumerate() {
            row[2] = 100.0 + i as f32;
            row[4] = -50.0; // entity 1's first channel, at its parked value
            row[6] = 200.0 + i as f32;
            row[10] = -2.0;
        }
        p.update_obs_stats(&raw);
        // Group 0 (channels 2, 4, 6) has the statistics of 100..=139 and 200..=239 together:
        // mean 169.5 (less a hair: the statistics start from a tiny prior count); the parked
        // entity's -50 is not among them.
        for c in [2, 4, 6] {
            assert!(
                (p.obs_norm.mean[c] - 169.5).abs() < 1e-2,
                "{}",
                p.obs_norm.mean[c]
            );
        }
        let x = p.norm_obs(&raw[..12]);
        assert_eq!([x[4], x[5], x[10]], [0.0; 3], "entity 1's channels zeroed");
        assert!(x[2] != 0.0 && x[6] != 0.0);

        let dir = std::env::temp_dir().join(format!("zoo-present-{}", std::process::id()));
        p.save(&dir).unwrap();
        let mut q = ppo_slots_pooled(
            Network::Shared,
            Space::uniform_box(3, -1.0, 1.0),
            SlotPool::Present,
        )
        .unwrap();
        let mut mean = ppo_slots(Network::Shared, Space::uniform_box(3, -1.0, 1.0)).unwrap();
        let msg = mean.load(&dir).unwrap_err().to_string();
        assert!(
            msg.contains("other slot pooling") && msg.contains("`mean` here"),
            "{msg}"
        );
        q.load(&dir).unwrap();
        // Bit for bit (serde_json's `float_roundtrip`: without it, an f64 read back could be one
        // ulp off, as these statistics were, and a resumed run drifted from a straight one).
        let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&q.obs_norm.mean), bits(&p.obs_norm.mean));
        assert_eq!(bits(&q.obs_norm.var), bits(&p.obs_norm.var));
        std::fs::remove_dir_all(&dir).unwrap();

        let cfg = PpoConfig {
            slot_encoder: vec![6, 4],
            slot_pool: SlotPool::Present,
            ..test_cfg(Kernel::Fused)
        };
        let agent = AgentSpec {
            slots: Some(zoo_core::ObsSlots {
                count: 2,
                blocks: vec![zoo_core::SlotBlock {
                    offset: 0,
                    width: 2,
                }],
                absent: None,
            }),
            ..AgentSpec::new("a", Space::unbounded(5), Space::uniform_box(3, -1.0, 1.0))
        };
        let msg = ppo_on(&cfg, "noabsence", agent).err().unwrap().to_string();
        assert!(
            msg.contains("ppo.slot_encoder") && msg.contains("declares when an entity is absent"),
            "{msg}"
        );
    }

    /// The schedule's KL of a minibatch is the analytic KL(current || rollout), worked out here
    /// per sample from the closed forms (or the k3 estimate when so configured).
    #[test]
    fn minibatch_kl_is_the_analytic_kl() {
        for (action, kernel) in [
            (Space::uniform_box(3, -1.0, 1.0), Kernel::Fused),
            (Space::uniform_box(3, -1.0, 1.0), Kernel::Autodiff),
            (Space::Discrete(4), Kernel::Fused),
            (Space::Discrete(4), Kernel::Autodiff),
        ] {
            let mut p = ppo(action.clone(), kernel);
            let n = 16;
            let batch = random_batch(&mut p, n, 5);
            let d = p.fused.param_dim;
            let mut cur = vec![0.0; n * d];
            p.forward_host(&batch.obs, n, &mut cur, None);
            let log_std = p.log_std().map(<[f32]>::to_vec);
            let mut want = 0.0f64;
            for i in 0..n {
                let (c, o) = (
                    &cur[i * d..(i + 1) * d],
                    &batch.old_outputs[i * d..(i + 1) * d],
                );
                want += match &log_std {
                    Some(ls) => (0..d)
                        .map(|j| {
                            let (s0, s1) = (
                                f64::from(ls[j]).exp(),
                                f64::from(batch.old_log_std[j]).exp(),
                            );
                            let dm = f64::from(o[j] - c[j]);
                            (s1 / s0).ln() + (s0 * s0 + dm * dm) / (2.0 * s1 * s1) - 0.5
                        })
                        .sum::<f64>(),
                    None => {
                        let probs = |l: &[f32]| {
                            let z: f64 = l.iter().map(|x| f64::from(*x).exp()).sum();
                            l.iter()
                                .map(|x| f64::from(*x).exp() / z)
                                .collect::<Vec<_>>()
                        };
                        let (pc, po) = (probs(c), probs(o));
                        pc.iter().zip(&po).map(|(a, b)| a * (a / b).ln()).sum()
                    }
                };
            }
            want /= n as f64;
            let st = p.update_minibatch(&batch, 1).unwrap();
            assert!(
                (st.kl - want).abs() < 1e-5 * (1.0 + want),
                "{action:?} {kernel:?}: {} vs {want}",
                st.kl
            );
            assert!(
                (st.kl - st.approx_kl).abs() > 1e-3,
                "the two estimates differ on this batch"
            );
            let mut q = ppo_with(
                &PpoConfig {
                    kl_estimator: KlEstimator::K3,
                    ..test_cfg(kernel)
                },
                action.clone(),
            );
            let batch = random_batch(&mut q, n, 5);
            let st = q.update_minibatch(&batch, 1).unwrap();
            assert_eq!(
                st.kl, st.approx_kl,
                "{action:?} {kernel:?}: k3 when configured"
            );
        }
    }

    /// The value loss enters the total loss with weight `value_loss_weight` (2.0 by default,
    /// MISSION §11), not half of it: one Adam step with lr = eps = 1e4 moves a parameter by its
    /// gradient `g` to a relative 1e-4 (`-lr·g / (|g| + eps)`), so the critic head's bias moves by
    /// `-2.0 · mean(2 (v - R))` with the values computed here before the step.
    #[test]
    fn value_loss_weight_is_the_effective_weight() {
        for (kernel, network) in [
            (Kernel::Fused, Network::Separate),
            (Kernel::Autodiff, Network::Separate),
            (Kernel::Fused, Network::Shared),
            (Kernel::Autodiff, Network::Shared),
        ] {
            let cfg = PpoConfig {
                adam_eps: 1e4,
                lr: 1e4,
                clip_value: false,
                network,
                ..test_cfg(kernel)
            };
            assert_eq!(cfg.value_loss_weight, 2.0, "the default is MISSION's 2.0");
            let mut p = ppo_with(&cfg, Space::uniform_box(3, -1.0, 1.0));
            let n = 32;
            let batch = random_batch(&mut p, n, 3);
            let mut v = vec![0.0; n];
            p.values_norm(&batch.obs, n, &mut v);
            let mean_dv: f64 = v
                .iter()
                .zip(&batch.returns)
                .map(|(v, r)| 2.0 * f64::from(v - r))
                .sum::<f64>()
                / n as f64;
            let want = -2.0 * mean_dv;
            // The value head's bias: the critic's last tensor, or the last output of the shared
            // network's head bias.
            let value_bias = |p: &Ppo| {
                let (params, n_actor) = (p.flat_params(), p.fused.n_actor);
                f64::from(match network {
                    Network::Separate => params.last().unwrap()[0],
                    Network::Shared => *params[n_actor - 1].last().unwrap(),
                })
            };
            let before = value_bias(&p);
            p.update_minibatch(&batch, 1).unwrap();
            let moved = value_bias(&p) - before;
            assert!(
                (moved - want).abs() < 1e-3 * (1.0 + want.abs()),
                "{kernel:?} {network:?}: the value bias moved {moved}, weight 2 gives {want}"
            );
        }
    }

    /// With a shared trunk the value loss moves the trunk; with separate networks it does not
    /// touch the actor. One step with value_loss_weight 0 and 2 from the same start: the first
    /// layer's weight differs between the two only when shared.
    #[test]
    fn value_gradient_reaches_a_shared_trunk_only() {
        for network in [Network::Shared, Network::Separate] {
            let step = |w: f64| {
                let cfg = PpoConfig {
                    network,
                    value_loss_weight: w,
                    ..test_cfg(Kernel::Fused)
                };
                let mut p = ppo_with(&cfg, Space::uniform_box(3, -1.0, 1.0));
                let batch = random_batch(&mut p, 32, 7);
                p.update_minibatch(&batch, 1).unwrap();
                p.flat_params()[0].clone()
            };
            let (w0, w2) = (step(0.0), step(2.0));
            match network {
                Network::Shared => assert_ne!(w0, w2, "the value gradient reaches the trunk"),
                Network::Separate => assert_eq!(w0, w2, "the actor does not see the value loss"),
            }
        }
    }

    /// Parameter counts of the catch task's networks (obs 253, 44 actions, [1024, 512, 256] ELU
    /// D2RL): the shared trunk is the reference's ≈1.1 M, separate networks about twice that.
    #[test]
    fn catch_task_parameter_counts() {
        let trunk = 253 * 1024 + 1024 + (1024 + 253) * 512 + 512 + (512 + 253) * 256 + 256;
        let shared = trunk + 256 * 45 + 45 + 44;
        let separate = (trunk + 256 * 44 + 44 + 44) + (trunk + 256 + 1);
        assert_eq!((trunk, shared, separate), (1_110_528, 1_122_137, 2_232_665));
        for (network, want) in [(Network::Shared, shared), (Network::Separate, separate)] {
            let cfg = PpoConfig {
                network,
                ..PpoConfig::default()
            };
            let p = Ppo::new(AlgoContext {
                spec: EnvSpec {
                    name: "catch-shapes".into(),
                    agents: vec![AgentSpec {
                        name: "catcher".into(),
                        observation: Space::unbounded(253),
                        action: Space::uniform_box(44, -1.0, 1.0),
                        slots: None,
                    }],
                    state: Space::unbounded(253),
                    max_episode_steps: 150,
                    info: vec![],
                    state_slots: None,
                },
                config: table_of(&cfg),
                device: Device::default().autodiff(),
                seed: 0,
                num_envs: 1,
                total_steps: 1,
            })
            .unwrap();
            let n: usize = p.flat_params().iter().map(Vec::len).sum();
            assert_eq!(n, want, "{network:?}");
            let burn = match &p.model {
                PpoModel::Shared(m) => m.num_params(),
                PpoModel::Separate(m) => m.num_params(),
            };
            assert_eq!(burn, want, "{network:?}: the burn module agrees");
        }
    }
}

//! PPO's config, the `[ppo]` section.

use crate::pieces::{KlEstimator, LrSchedule};
use crate::scaffold::{
    AdvantageCfg, Hyper, check_counts, check_layers, check_slot_pool, check_value_loss_weight,
    invalid,
};
use serde::{Deserialize, Serialize};
use zoo_core::ConfigError;
use zoo_core::algo::scaffold::NetShape;
use zoo_core::nn::{Activation, Init, SlotPool};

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
    /// In a run over several processes (DD-PPO, `docs/src/distributed.md`): a rank ends its
    /// rollout early once this fraction of the ranks have finished theirs, and never before a
    /// quarter of `horizon` (habitat-lab's `sync_frac`, whose default is 0.6; DD-PPO's preemption
    /// of stragglers). Every rank then cuts its batch into as many minibatches as a full batch
    /// has. 1 (the default) never preempts: every rank collects `horizon` steps, and a
    /// deterministic run is reproducible bit for bit. No effect in one process.
    #[serde(default = "one")]
    pub sync_frac: f64,
}

fn one() -> f64 {
    1.0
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
            sync_frac: 1.0,
        }
    }
}
impl PpoConfig {
    /// Checks ranges, naming the key at fault.
    pub fn validate(&self) -> Result<(), ConfigError> {
        let bad = |key: &str, reason: &str| Err(invalid("ppo", key, reason));
        check_counts(
            "ppo",
            &[
                ("horizon", self.horizon),
                ("minibatch_size", self.minibatch_size),
                ("epochs", self.epochs),
            ],
        )?;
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
        if !(self.sync_frac > 0.0 && self.sync_frac <= 1.0) {
            return bad("sync_frac", "must lie in (0, 1]");
        }
        check_layers("ppo", "hidden", &self.hidden)?;
        check_layers("ppo", "slot_encoder", &self.slot_encoder)?;
        if !self.slot_encoder.is_empty() && self.kernel != Kernel::Fused {
            return bad(
                "slot_encoder",
                "needs `ppo.kernel = \"fused\"` (the autodiff kernel has no slot encoder)",
            );
        }
        check_slot_pool("ppo", self.slot_pool, &self.slot_encoder)?;
        check_value_loss_weight("ppo", self.value_loss_weight)
    }

    /// The hidden layout of the networks.
    pub(crate) fn shape(&self) -> NetShape {
        NetShape {
            hidden: self.hidden.clone(),
            activation: self.activation,
            d2rl: self.d2rl,
            init: self.init,
        }
    }

    /// The advantages' settings.
    pub(crate) fn advantage(&self) -> AdvantageCfg {
        AdvantageCfg {
            gamma: self.gamma,
            gae_lambda: self.gae_lambda,
            normalize_value: self.normalize_value,
            normalize_advantage: self.normalize_advantage,
        }
    }

    /// The hyperparameters PBT may change (the learning rate: the schedule's base).
    pub(crate) fn hyper(&self) -> Hyper {
        Hyper {
            lr_base: self.lr,
            critic_lr_base: None,
            gamma: self.gamma,
            gae_lambda: self.gae_lambda,
            clip: self.clip,
            epochs: self.epochs,
            critic_epochs: None,
            entropy_coef: self.entropy_coef,
            kl_threshold: self.kl_threshold,
        }
    }

    /// Takes the hyperparameters `h` (from [`PpoConfig::hyper`] or a checkpoint).
    pub(crate) fn set_hyper(&mut self, h: &Hyper) {
        self.lr = h.lr_base;
        self.gamma = h.gamma;
        self.gae_lambda = h.gae_lambda;
        self.clip = h.clip;
        self.epochs = h.epochs;
        self.entropy_coef = h.entropy_coef;
        self.kl_threshold = h.kl_threshold;
    }
}

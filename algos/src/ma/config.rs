//! HAPPO's and MAPPO's config, the `[happo]` and `[mappo]` sections.

use crate::pieces::{KlEstimator, LrSchedule};
use crate::scaffold::{
    AdvantageCfg, Hyper, check_counts, check_layers, check_slot_pool, check_value_loss_weight,
    invalid,
};
use serde::{Deserialize, Serialize};
use zoo_core::ConfigError;
use zoo_core::algo::scaffold::NetShape;
use zoo_core::nn::{Activation, Init, SlotPool};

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
    /// In a run over several processes (DD-PPO): a rank ends its rollout early once this
    /// fraction of the ranks have finished theirs, never before a quarter of `horizon`, as PPO's
    /// `sync_frac` (habitat-lab's, default there 0.6). The ranks then draw their actions and
    /// minibatch shuffles from streams of their own and only HAPPO's agent order from the shared
    /// one. 1 (the default) never preempts. No effect in one process.
    #[serde(default = "one")]
    pub sync_frac: f64,
}

fn one() -> f64 {
    1.0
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
            sync_frac: 1.0,
        }
    }
}

impl MaConfig {
    /// Checks ranges of section `section` (`happo` or `mappo`), naming the key at fault
    /// (parameter sharing is checked against the env by the algorithm).
    pub fn validate(&self, section: &str) -> Result<(), ConfigError> {
        check_counts(
            section,
            &[
                ("horizon", self.horizon),
                ("minibatch_size", self.minibatch_size),
                ("epochs", self.epochs),
                ("critic_epochs", self.critic_epochs),
            ],
        )?;
        if !(self.sync_frac > 0.0 && self.sync_frac <= 1.0) {
            return Err(invalid(section, "sync_frac", "must lie in (0, 1]"));
        }
        check_layers(section, "hidden", &self.hidden)?;
        check_slot_pool(section, self.slot_pool, &self.slot_encoder)?;
        check_value_loss_weight(section, self.value_loss_weight)
    }

    /// The hidden layout of the actors and the critic.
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

    /// The hyperparameters PBT may change (the learning rates: the schedules' bases).
    pub(crate) fn hyper(&self) -> Hyper {
        Hyper {
            lr_base: self.lr,
            critic_lr_base: Some(self.critic_lr),
            gamma: self.gamma,
            gae_lambda: self.gae_lambda,
            clip: self.clip,
            epochs: self.epochs,
            critic_epochs: Some(self.critic_epochs),
            entropy_coef: self.entropy_coef,
            kl_threshold: self.kl_threshold,
        }
    }

    /// Takes the hyperparameters `h` (from [`MaConfig::hyper`] or a checkpoint).
    pub(crate) fn set_hyper(&mut self, h: &Hyper) {
        self.lr = h.lr_base;
        if let Some(v) = h.critic_lr_base {
            self.critic_lr = v;
        }
        self.gamma = h.gamma;
        self.gae_lambda = h.gae_lambda;
        self.clip = h.clip;
        self.epochs = h.epochs;
        if let Some(v) = h.critic_epochs {
            self.critic_epochs = v;
        }
        self.entropy_coef = h.entropy_coef;
        self.kl_threshold = h.kl_threshold;
    }
}

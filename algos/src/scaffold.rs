//! What PPO ([`crate::ppo`]) and HAPPO/MAPPO ([`crate::ma`]) share around their own updates: the
//! input normaliser (with a slot encoder's pooled statistics), the rollout's team quantities and
//! their advantages (GAE on denormalised values, value and advantage normalisation), the
//! hyperparameters PBT may change and their checkpoint record, a network's checkpoint arrays, the
//! slot encoder a config asks for, config checks, and tensor/host conversions. The pieces plugins
//! share too live in [`zoo_core::algo::scaffold`].

use crate::pieces::{LrSchedule, explained_variance};
use serde::{Deserialize, Serialize};
use zoo_core::algo::scaffold::{indexed, named, take_indexed};
use zoo_core::buffer::{gae, normalize_in_place};
use zoo_core::burn::tensor::{Device, Tensor, TensorData};
use zoo_core::dist::{Collective, split_even};
use zoo_core::nn::{Activation, AdamState, FlatParams, RunningMeanStd, SlotEncoder, SlotPool};
use zoo_core::vec_env::EpisodeStats;
use zoo_core::{ConfigError, ObsSlots, VecEnv, ZooError};

/// The running statistics of a network's raw inputs and the ones they are normalised with.
#[derive(Clone, Debug)]
pub(crate) struct InputNorm {
    /// Running mean/std of the raw inputs.
    pub(crate) rms: RunningMeanStd,
    /// What inputs are normalised with: `rms`, with the slot encoder's channel groups pooled
    /// (see [`SlotEncoder::channel_groups`]).
    pub(crate) norm: RunningMeanStd,
    /// The slot encoder's channel groups (empty without one).
    groups: Vec<Vec<usize>>,
    /// With `slot_pool = "present"`: the statistics of the present entities' slot channels
    /// (`slots.width()` channels), which the groups are normalised with.
    pub(crate) slot_rms: Option<RunningMeanStd>,
}

impl InputNorm {
    /// Fresh statistics of `dim` raw channels read by `encoder` (if any).
    pub(crate) fn new(dim: usize, encoder: Option<&SlotEncoder>) -> Self {
        Self {
            rms: RunningMeanStd::new(dim),
            norm: RunningMeanStd::new(dim),
            groups: encoder.map_or_else(Vec::new, SlotEncoder::channel_groups),
            slot_rms: encoder
                .filter(|e| e.pool == SlotPool::Present)
                .map(|e| RunningMeanStd::new(e.slots.width())),
        }
    }

    /// Updates the statistics with the raw inputs `raw` (every rank's, in a distributed run) and
    /// recomputes `norm`.
    pub(crate) fn update(
        &mut self,
        raw: &[f32],
        encoder: Option<&SlotEncoder>,
        ranks: &dyn Collective,
    ) {
        self.rms.update_across(raw, ranks);
        if let (Some(rms), Some(enc)) = (&mut self.slot_rms, encoder) {
            rms.update_across(&enc.present_rows(raw), ranks);
        }
        self.refresh();
    }

    /// Recomputes `norm` from `rms` (and `slot_rms`) after they changed.
    pub(crate) fn refresh(&mut self) {
        self.norm = if self.groups.is_empty() {
            self.rms.clone()
        } else {
            self.rms.pooled(&self.groups)
        };
        if let Some(rms) = &self.slot_rms {
            self.norm.set_groups_from(&self.groups, rms);
        }
    }

    /// `raw` normalised and clamped to ±`clip` (left as it is with `clip` `None`), with absent
    /// entities zeroed for a `present` slot encoder.
    pub(crate) fn normalize(
        &self,
        raw: &[f32],
        clip: Option<f32>,
        encoder: Option<&SlotEncoder>,
    ) -> Vec<f32> {
        let mut x = raw.to_vec();
        if let Some(clip) = clip {
            self.norm.normalize(&mut x, clip);
        }
        if let Some(enc) = encoder {
            enc.zero_absent(raw, &mut x);
        }
        x
    }
}

/// What the advantages are computed with (the config's GAE and normalisation settings).
#[derive(Clone, Copy, Debug)]
pub(crate) struct AdvantageCfg {
    pub(crate) gamma: f64,
    pub(crate) gae_lambda: f64,
    pub(crate) normalize_value: bool,
    pub(crate) normalize_advantage: bool,
}

/// The advantages and value targets of one rollout.
#[derive(Clone, Debug)]
pub(crate) struct Advantages {
    /// GAE advantages (normalised over the batch if configured).
    pub(crate) advantages: Vec<f32>,
    /// Value targets (on the updated value-normaliser's scale if configured).
    pub(crate) returns: Vec<f32>,
    /// The rollout-time values on the same scale as the returns, for value clipping.
    pub(crate) old_values: Vec<f32>,
    /// Explained variance of the returns by the rollout-time values.
    pub(crate) explained_variance: f64,
}

/// A rollout's per-step quantities of the one value stream, `[t][env]`: values (normalised
/// scale while collecting), rewards, episode ends, the values truncated episodes bootstrap from,
/// the values after the last step, and the episodes that finished.
#[derive(Clone, Debug)]
pub(crate) struct Trajectory {
    n: usize,
    pub(crate) values: Vec<f32>,
    pub(crate) rewards: Vec<f32>,
    terminated: Vec<bool>,
    truncated: Vec<bool>,
    pub(crate) final_values: Vec<f32>,
    /// The values of the observations (or states) after the last step, `[env]`.
    pub(crate) last_values: Vec<f32>,
    pub(crate) episodes: Vec<EpisodeStats>,
}

impl Trajectory {
    /// Zeroed buffers for `horizon` steps of `n` envs.
    pub(crate) fn new(n: usize, horizon: usize) -> Self {
        let batch = n * horizon;
        Self {
            n,
            values: vec![0.0; batch],
            rewards: vec![0.0; batch],
            terminated: vec![false; batch],
            truncated: vec![false; batch],
            final_values: vec![0.0; batch],
            last_values: vec![0.0; n],
            episodes: Vec::new(),
        }
    }

    /// Keeps the first `steps` steps (a rollout a straggler preemption ended early).
    pub(crate) fn truncate(&mut self, steps: usize) {
        let len = steps * self.n;
        self.values.truncate(len);
        self.rewards.truncate(len);
        self.terminated.truncate(len);
        self.truncated.truncate(len);
        self.final_values.truncate(len);
    }

    /// The envs whose episode was cut by a time limit at the step just taken.
    pub(crate) fn cut(envs: &VecEnv) -> Vec<usize> {
        (0..envs.len()).filter(|&e| envs.truncated()[e]).collect()
    }

    /// Sets the bootstrap values `v` of the envs `cut` at step `t`.
    pub(crate) fn set_final_values(&mut self, t: usize, cut: &[usize], v: &[f32]) {
        for (k, &e) in cut.iter().enumerate() {
            self.final_values[t * self.n + e] = v[k];
        }
    }

    /// Records the episode ends of step `t` and collects the finished episodes.
    pub(crate) fn end_step(&mut self, t: usize, envs: &mut VecEnv) {
        let n = self.n;
        self.terminated[t * n..(t + 1) * n].copy_from_slice(envs.terminated());
        self.truncated[t * n..(t + 1) * n].copy_from_slice(envs.truncated());
        self.episodes.extend(envs.drain_finished());
    }

    /// GAE with truncation bootstrap on denormalised values, then, as configured, the value normaliser updated with the returns (every rank's)
    /// and the returns and rollout values put on its scale (as rl_games normalises both with the
    /// new statistics), and the advantages normalised.
    pub(crate) fn advantages(
        &mut self,
        cfg: AdvantageCfg,
        value_rms: &mut RunningMeanStd,
        ranks: &dyn Collective,
    ) -> Advantages {
        if cfg.normalize_value {
            for v in [
                &mut self.values,
                &mut self.final_values,
                &mut self.last_values,
            ] {
                v.iter_mut()
                    .for_each(|x| *x = value_rms.denormalize_scalar(*x));
            }
        }
        let batch = self.values.len();
        let mut adv = vec![0.0f32; batch];
        let mut ret = vec![0.0f32; batch];
        gae(
            self.n,
            &self.rewards,
            &self.values,
            &self.terminated,
            &self.truncated,
            &self.final_values,
            &self.last_values,
            cfg.gamma as f32,
            cfg.gae_lambda as f32,
            &mut adv,
            &mut ret,
        );
        let explained_var = explained_variance(&self.values, &ret);
        if cfg.normalize_value {
            value_rms.update_across(&ret, ranks);
            ret.iter_mut()
                .for_each(|r| *r = value_rms.normalize_scalar(*r));
        }
        let old_values: Vec<f32> = if cfg.normalize_value {
            self.values
                .iter()
                .map(|x| value_rms.normalize_scalar(*x))
                .collect()
        } else {
            self.values.clone()
        };
        if cfg.normalize_advantage {
            normalize_in_place(&mut adv);
        }
        Advantages {
            advantages: adv,
            returns: ret,
            old_values,
            explained_variance: explained_var,
        }
    }
}

/// How many minibatches of `minibatch_size` samples `full` samples make (the last one shorter where
/// it does not divide them).
pub(crate) fn minibatch_count(full: usize, minibatch_size: usize) -> usize {
    full.div_ceil(minibatch_size.min(full).max(1))
}

/// An update's minibatches, as index ranges over the `len` samples of a rollout that took `steps`
/// of its `horizon` steps per env: cut every `minibatch_size` samples, or, under DD-PPO's
/// preemption (`preempted`: the ranks' batches may differ), into as many nearly equal parts as a
/// full rollout's samples make, so that every rank takes the same gradient steps.
pub(crate) fn minibatch_ranges(
    len: usize,
    (steps, horizon): (usize, usize),
    minibatch_size: usize,
    preempted: bool,
) -> Vec<std::ops::Range<usize>> {
    if preempted {
        let full = len / steps.max(1) * horizon;
        return split_even(len, minibatch_count(full, minibatch_size));
    }
    let mb = minibatch_size.min(len).max(1);
    (0..len).step_by(mb).map(|s| s..(s + mb).min(len)).collect()
}

/// The remaining fraction of the budget, what the `linear` schedule scales the base rate by.
pub(crate) fn linear_frac(env_steps: u64, total_steps: u64) -> f64 {
    1.0 - (env_steps as f64 / total_steps.max(1) as f64).min(1.0)
}

/// The hyperparameters PBT may change, as saved in a checkpoint's `state.json` (`hyper`; the
/// live learning rates are saved beside it, these are the schedules' bases). The critic's are
/// there only for an algorithm with a critic of its own (HAPPO/MAPPO).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub(crate) struct Hyper {
    pub(crate) lr_base: f64,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub(crate) critic_lr_base: Option<f64>,
    pub(crate) gamma: f64,
    pub(crate) gae_lambda: f64,
    pub(crate) clip: f64,
    pub(crate) epochs: usize,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub(crate) critic_epochs: Option<usize>,
    pub(crate) entropy_coef: f64,
    pub(crate) kl_threshold: f64,
}

impl Hyper {
    /// The list `Algorithm::hyperparams` returns, with the live learning rates `lr` (and
    /// `critic_lr`).
    pub(crate) fn list(&self, lr: f64, critic_lr: Option<f64>) -> Vec<(String, f64)> {
        let mut v = vec![("lr", lr)];
        v.extend(critic_lr.map(|c| ("critic_lr", c)));
        v.extend([
            ("gamma", self.gamma),
            ("gae_lambda", self.gae_lambda),
            ("clip", self.clip),
            ("epochs", self.epochs as f64),
        ]);
        v.extend(self.critic_epochs.map(|c| ("critic_epochs", c as f64)));
        v.extend([
            ("entropy_coef", self.entropy_coef),
            ("kl_threshold", self.kl_threshold),
        ]);
        named(&v)
    }

    /// Sets `name` to `value` (checked already); false for a name it does not have. A learning
    /// rate sets its schedule's base, so the next iteration continues from `value` (the caller
    /// sets the live rate); epoch counts are rounded.
    pub(crate) fn set(
        &mut self,
        name: &str,
        value: f64,
        schedule: LrSchedule,
        env_steps: u64,
        total_steps: u64,
    ) -> bool {
        let base = schedule.base_for(value, env_steps, total_steps);
        match name {
            "lr" => self.lr_base = base,
            "critic_lr" if self.critic_lr_base.is_some() => self.critic_lr_base = Some(base),
            "gamma" => self.gamma = value,
            "gae_lambda" => self.gae_lambda = value,
            "clip" => self.clip = value,
            "epochs" => self.epochs = value.round() as usize,
            "critic_epochs" if self.critic_epochs.is_some() => {
                self.critic_epochs = Some(value.round() as usize);
            }
            "entropy_coef" => self.entropy_coef = value,
            "kl_threshold" => self.kl_threshold = value,
            _ => return false,
        }
        true
    }
}

/// Appends a network's tensors and Adam moments to a checkpoint's arrays, as `{prefix}param{i}`,
/// then `{prefix}adam_m{i}`, then `{prefix}adam_v{i}`.
pub(crate) fn push_net<'a>(
    arrays: &mut Vec<(String, &'a [f32])>,
    prefix: &str,
    params: &'a FlatParams,
    adam: &'a AdamState,
) {
    arrays.extend(indexed(&format!("{prefix}param"), params));
    arrays.extend(indexed(&format!("{prefix}adam_m"), &adam.m));
    arrays.extend(indexed(&format!("{prefix}adam_v"), &adam.v));
}

/// A network's tensors and Adam moments (`m`, `v`) as [`push_net`] wrote them.
pub(crate) fn take_net(
    arrays: &[(String, Vec<f32>)],
    prefix: &str,
) -> (FlatParams, FlatParams, FlatParams) {
    (
        take_indexed(arrays, &format!("{prefix}param")),
        take_indexed(arrays, &format!("{prefix}adam_m")),
        take_indexed(arrays, &format!("{prefix}adam_v")),
    )
}

/// Rank 0's copy of a network's tensors and Adam moments on every rank (in that order: the
/// tensors, then `m`, then `v`), what `Algorithm::distribute` starts with.
pub(crate) fn broadcast_net(ranks: &dyn Collective, params: &mut FlatParams, adam: &mut AdamState) {
    for p in params.iter_mut().chain(&mut adam.m).chain(&mut adam.v) {
        ranks.broadcast_f32(p);
    }
}

/// Whether `loaded` has the tensor count and sizes of `params`.
pub(crate) fn same_shapes(loaded: &FlatParams, params: &FlatParams) -> bool {
    loaded.len() == params.len() && loaded.iter().zip(params).all(|(a, b)| a.len() == b.len())
}

/// The slot encoder a config's `slot_encoder` (hidden sizes, then the embedding; none when
/// empty) and `slot_pool` ask for over the `slots` of a `dim`-channel input. `missing` is the
/// error when the input declares no slots; `invalid` words the encoder's refusal.
pub(crate) fn slot_encoder(
    layers: &[usize],
    slots: Option<&ObsSlots>,
    dim: usize,
    activation: Activation,
    pool: SlotPool,
    missing: impl FnOnce() -> String,
    invalid: impl FnOnce(String) -> String,
) -> Result<Option<SlotEncoder>, ZooError> {
    let Some((&embed, hidden)) = layers.split_last() else {
        return Ok(None);
    };
    let Some(slots) = slots else {
        return Err(ZooError::Incompatible(missing()));
    };
    SlotEncoder::new(slots.clone(), dim, hidden.to_vec(), embed, activation, pool)
        .map(Some)
        .map_err(|reason| ZooError::Incompatible(invalid(reason)))
}

/// The config error for key `section.key`.
pub(crate) fn invalid(section: &str, key: &str, reason: impl Into<String>) -> ConfigError {
    ConfigError::Invalid {
        key: format!("{section}.{key}"),
        reason: reason.into(),
    }
}

/// Checks the counts that must be at least 1 (horizon, minibatch size, epochs).
pub(crate) fn check_counts(section: &str, counts: &[(&str, usize)]) -> Result<(), ConfigError> {
    match counts.iter().find(|(_, v)| *v == 0) {
        Some((key, _)) => Err(invalid(section, key, "must be at least 1")),
        None => Ok(()),
    }
}

/// Checks the layer sizes of `key`.
pub(crate) fn check_layers(section: &str, key: &str, sizes: &[usize]) -> Result<(), ConfigError> {
    if sizes.contains(&0) {
        return Err(invalid(section, key, "layer sizes must be at least 1"));
    }
    Ok(())
}

/// Checks that a `slot_pool` other than `mean` has a slot encoder to pool.
pub(crate) fn check_slot_pool(
    section: &str,
    pool: SlotPool,
    encoder: &[usize],
) -> Result<(), ConfigError> {
    if pool != SlotPool::Mean && encoder.is_empty() {
        return Err(invalid(
            section,
            "slot_pool",
            format!("pools a slot encoder's entities, and `{section}.slot_encoder` is `[]` (none)"),
        ));
    }
    Ok(())
}

/// Checks the value-loss weight.
pub(crate) fn check_value_loss_weight(section: &str, w: f64) -> Result<(), ConfigError> {
    if !(w.is_finite() && w >= 0.0) {
        return Err(invalid(
            section,
            "value_loss_weight",
            "must be a finite number >= 0",
        ));
    }
    Ok(())
}

/// A host vector as a rank-1 tensor on `device`.
pub(crate) fn tensor1(v: Vec<f32>, device: &Device) -> Tensor<1> {
    let n = v.len();
    Tensor::from_data(TensorData::new(v, [n]), device)
}

/// Host rows of `cols` values as a `[rows, cols]` tensor on `device`.
pub(crate) fn tensor2(v: Vec<f32>, cols: usize, device: &Device) -> Tensor<2> {
    let rows = v.len() / cols.max(1);
    Tensor::from_data(TensorData::new(v, [rows, cols]), device)
}

/// A rank-1 tensor's values on the host.
pub(crate) fn host1(t: Tensor<1>) -> Vec<f32> {
    t.into_data().try_to_vec::<f32>().expect("f32 tensor")
}

/// A rank-2 tensor's values on the host, row by row.
pub(crate) fn host2(t: Tensor<2>) -> Vec<f32> {
    t.into_data().try_to_vec::<f32>().expect("f32 tensor")
}

/// The first value of a rank-1 tensor (a loss).
pub(crate) fn scalar(t: Tensor<1>) -> f64 {
    f64::from(host1(t)[0])
}

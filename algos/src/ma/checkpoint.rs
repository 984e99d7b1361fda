//! HAPPO's and MAPPO's checkpoint: every network's parameters and Adam moments in
//! `weights.bin` (`actor0/…`, `actor1/…`, …, `critic/…`), the rest in `state.json`.

use super::{MultiAgentPpo, Net};
use crate::scaffold::{Hyper, push_net, same_shapes, take_net};
use serde::{Deserialize, Serialize};
use std::path::Path;
use zoo_core::ZooError;
use zoo_core::checkpoint::{read_arrays, read_json, write_arrays, write_json};
use zoo_core::nn::{AdamState, RunningMeanStd, SlotPool};
use zoo_core::rng::Rng;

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
    hyper: Option<Hyper>,
}

impl MultiAgentPpo {
    /// Writes the whole training state into `dir` ([`Algorithm::save`](zoo_core::algo::Algorithm::save)).
    pub(super) fn write_checkpoint(&self, dir: &Path) -> zoo_core::error::Result<()> {
        std::fs::create_dir_all(dir).map_err(|e| ZooError::io(dir, e))?;
        let mut arrays: Vec<(String, &[f32])> = Vec::new();
        for (name, net) in self.nets() {
            push_net(&mut arrays, &format!("{name}/"), &net.f.params, &net.f.adam);
        }
        write_arrays(&dir.join("weights.bin"), &arrays)?;
        let slot_rms = |n: &Net| n.input.slot_rms.clone();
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
                actor_rms: self.actors.iter().map(|a| a.input.rms.clone()).collect(),
                state_rms: self.critic.input.rms.clone(),
                value_rms: self.value_rms.clone(),
                slot_rms: (self.cfg.slot_pool == SlotPool::Present).then(|| {
                    (
                        self.actors.iter().map(slot_rms).collect(),
                        slot_rms(&self.critic),
                    )
                }),
                hyper: Some(self.cfg.hyper()),
            },
        )
    }

    /// Restores a state [`MultiAgentPpo::write_checkpoint`] wrote ([`Algorithm::load`](zoo_core::algo::Algorithm::load)).
    pub(super) fn read_checkpoint(&mut self, dir: &Path) -> zoo_core::error::Result<()> {
        let wpath = dir.join("weights.bin");
        let arrays = read_arrays(&wpath)?;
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
        let names: Vec<String> = self.nets().map(|(name, _)| name).collect();
        for (k, name) in names.iter().enumerate() {
            let (params, m, v) = take_net(&arrays, &format!("{name}/"));
            let net = if k < self.actors.len() {
                &mut self.actors[k]
            } else {
                &mut self.critic
            };
            if !same_shapes(&params, &net.f.params) {
                return Err(ZooError::Checkpoint {
                    path: wpath,
                    reason: format!(
                        "`{name}` has other shapes than this run's network (different [{}] config?)",
                        self.variant.section()
                    ),
                });
            }
            net.f.params = params;
            net.f.adam = AdamState { m, v, step: 0 };
        }
        self.restore_state(state, &dir.join("state.json"))
    }

    /// The networks by their checkpoint names: `actor0`, `actor1`, ..., then `critic`.
    fn nets(&self) -> impl Iterator<Item = (String, &Net)> {
        self.actors
            .iter()
            .enumerate()
            .map(|(i, a)| (format!("actor{i}"), a))
            .chain([("critic".to_string(), &self.critic)])
    }

    /// Restores what a checkpoint's `state.json` (at `path`) holds beside the weights: learning
    /// rates, optimiser steps, normalisers, the RNG and the mutable hyperparameters.
    fn restore_state(&mut self, state: SavedState, path: &Path) -> zoo_core::error::Result<()> {
        let (actor_slot_rms, critic_slot_rms) = match state.slot_rms {
            Some((a, c)) if a.len() == self.actors.len() => (a, c),
            _ => (vec![None; self.actors.len()], None),
        };
        let mismatch = |net: &Net, saved: &Option<RunningMeanStd>| {
            net.input.slot_rms.as_ref().map(RunningMeanStd::dim)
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
                path: path.to_path_buf(),
                reason: format!(
                    "its present-entity slot statistics do not match this network's (`slot_pool` is `{}` here: a checkpoint of the other pooling?)",
                    self.cfg.slot_pool.name()
                ),
            });
        }
        for (i, a) in self.actors.iter_mut().enumerate() {
            a.lr = state.actor_lrs[i];
            a.f.adam.step = state.actor_steps[i];
            a.input.rms = state.actor_rms[i].clone();
            a.input.slot_rms.clone_from(&actor_slot_rms[i]);
            a.input.refresh();
        }
        self.critic.lr = state.critic_lr;
        self.critic.f.adam.step = state.critic_step;
        self.critic.input.rms = state.state_rms;
        self.critic.input.slot_rms = critic_slot_rms;
        self.critic.input.refresh();
        self.value_rms = state.value_rms;
        self.env_steps = state.env_steps;
        self.rng = state.rng;
        if let Some(h) = state.hyper {
            self.cfg.set_hyper(&h);
        }
        Ok(())
    }
}

//! PPO's checkpoint: the parameters and Adam moments in `weights.bin`, the observation and
//! value normalisers in `normalizers.json` (and `slot_normalizer.json` with `slot_pool =
//! "present"`), the rest in `state.json`.

use super::{Network, Ppo};
use crate::scaffold::{Hyper, push_net, take_net};
use serde::{Deserialize, Serialize};
use std::path::Path;
use zoo_core::ZooError;
use zoo_core::checkpoint::{read_arrays, read_json, write_arrays, write_json};
use zoo_core::nn::{AdamState, RunningMeanStd};
use zoo_core::rng::Rng;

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
    hyper: Option<Hyper>,
}

impl Ppo {
    /// Writes the whole training state into `dir` ([`Algorithm::save`](zoo_core::algo::Algorithm::save)).
    pub(super) fn write_checkpoint(&self, dir: &Path) -> zoo_core::error::Result<()> {
        std::fs::create_dir_all(dir).map_err(|e| ZooError::io(dir, e))?;
        let mut arrays: Vec<(String, &[f32])> = Vec::new();
        push_net(&mut arrays, "", &self.params, &self.adam_state);
        // Normaliser statistics stay f64, in a JSON side file, so a resume is exact.
        write_arrays(&dir.join("weights.bin"), &arrays)?;
        write_json(
            &dir.join("normalizers.json"),
            &(&self.obs.rms, &self.value_rms),
        )?;
        if let Some(rms) = &self.obs.slot_rms {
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
                obs_count: self.obs.rms.count,
                value_count: self.value_rms.count,
                hyper: Some(self.cfg.hyper()),
            },
        )
    }

    /// Restores a state [`Ppo::write_checkpoint`] wrote ([`Algorithm::load`](zoo_core::algo::Algorithm::load)).
    pub(super) fn read_checkpoint(&mut self, dir: &Path) -> zoo_core::error::Result<()> {
        let wpath = dir.join("weights.bin");
        let arrays = read_arrays(&wpath)?;
        let n_params = self.params.len();
        let (params, m, v) = take_net(&arrays, "");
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
            m,
            v,
            step: state.adam_step,
        };
        self.load_slot_rms(dir)?;
        self.obs.rms = obs_rms;
        self.obs.refresh();
        self.value_rms = value_rms;
        self.lr = state.lr;
        self.env_steps = state.env_steps;
        self.rng = state.rng;
        if let Some(h) = state.hyper {
            self.cfg.set_hyper(&h);
        }
        self.sync_model()
    }

    /// Restores the present-entity statistics of `slot_pool = "present"` from `dir`, refusing a
    /// checkpoint of the other pooling.
    fn load_slot_rms(&mut self, dir: &Path) -> zoo_core::error::Result<()> {
        let path = dir.join("slot_normalizer.json");
        if self.obs.slot_rms.is_some() != path.exists() {
            return Err(ZooError::Checkpoint {
                path,
                reason: format!(
                    "a checkpoint of the other slot pooling (`ppo.slot_pool` is `{}` here, and this file is {}): resume with the run's own config",
                    self.cfg.slot_pool.name(),
                    if self.obs.slot_rms.is_some() {
                        "missing"
                    } else {
                        "present"
                    }
                ),
            });
        }
        if let Some(rms) = &mut self.obs.slot_rms {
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
        Ok(())
    }
}

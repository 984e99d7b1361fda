//! Independent PPO (`ippo`): every agent learns alone, with its own actor and its own critic on its
//! own observation and reward — what the reference code's released trainer really does for the
//! catch task. It is also the proof that an algorithm can be added to zoo without touching its
//! core: this crate uses only `zoo-core`'s public API (networks, fused kernels, losses, GAE,
//! checkpoints) and registers itself with `inventory::submit!`; the `zoo` binary links it with
//! `use zoo_plugin_ippo as _;`.

use rand::seq::SliceRandom;
use serde::{Deserialize, Serialize};
use std::path::Path;
use zoo_core::algo::scaffold::{Means, NetShape, gather, indexed, named, non_finite};
use zoo_core::algo::{
    AlgoContext, Algorithm, IterStats, Scalar, check_hyperparam, unknown_hyperparam,
};
use zoo_core::buffer::{all_finite, gae, normalize_in_place};
use zoo_core::checkpoint::{read_arrays, read_json, write_arrays, write_json};
use zoo_core::config::{from_table, table_of};
use zoo_core::losses::{PolicyLoss, PolicySamples, approx_kl, policy_loss_grads, value_loss_grads};
use zoo_core::nn::fused::FusedNet;
use zoo_core::nn::{
    Activation, Adam, AdamState, FlatParams, Init, RunningMeanStd, params_of, sample_actions,
};
use zoo_core::rng::{Rng, rng_for};
use zoo_core::vec_env::EpisodeStats;
use zoo_core::{AlgoPlugin, VecEnv, ZooError};

/// `[ippo]` hyperparameters (CleanRL-like defaults for small multi-agent problems).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct IppoConfig {
    /// Rollout length per env per iteration.
    pub horizon: usize,
    /// Minibatch size per agent.
    pub minibatch_size: usize,
    /// Epochs per iteration.
    pub epochs: usize,
    /// Adam learning rate of actors and critics.
    pub lr: f64,
    /// Discount.
    pub gamma: f64,
    /// GAE lambda.
    pub gae_lambda: f64,
    /// Ratio clip.
    pub clip: f64,
    /// Entropy bonus weight.
    pub entropy_coef: f64,
    /// Gradient-norm clip per network (0 disables).
    pub max_grad_norm: f64,
    /// Running normalisation of observations.
    pub normalize_obs: bool,
    /// Hidden sizes.
    pub hidden: Vec<usize>,
    /// Hidden activation.
    pub activation: Activation,
}

impl Default for IppoConfig {
    fn default() -> Self {
        Self {
            horizon: 64,
            minibatch_size: 512,
            epochs: 5,
            lr: 5e-4,
            gamma: 0.99,
            gae_lambda: 0.95,
            clip: 0.2,
            entropy_coef: 0.01,
            max_grad_norm: 0.5,
            normalize_obs: true,
            hidden: vec![128, 128],
            activation: Activation::Relu,
        }
    }
}

/// One learner per agent.
struct Learner {
    actor: FusedNet,
    critic: FusedNet,
    rms: RunningMeanStd,
}

/// Independent PPO.
pub struct Ippo {
    cfg: IppoConfig,
    learners: Vec<Learner>,
    adam: Adam,
    rng: Rng,
}

/// One agent's rollout buffers, `[t][env]` (times the size of a sample).
#[derive(Clone, Debug, Default)]
struct AgentRollout {
    /// Normalised observations.
    obs: Vec<f32>,
    /// Raw observations, for the observation statistics.
    raw: Vec<f32>,
    actions: Vec<f32>,
    log_probs: Vec<f32>,
    values: Vec<f32>,
    rewards: Vec<f32>,
    /// The values truncated episodes bootstrap from.
    final_values: Vec<f32>,
}

/// One rollout: every agent's buffers, and the episode ends they share.
struct Rollout {
    agents: Vec<AgentRollout>,
    terminated: Vec<bool>,
    truncated: Vec<bool>,
    episodes: Vec<EpisodeStats>,
}

impl Ippo {
    /// Builds one actor and one critic per agent of `ctx.spec`.
    pub fn new(ctx: AlgoContext) -> Result<Self, ZooError> {
        let cfg: IppoConfig = from_table(&ctx.config, "ippo")?;
        let mut rng = rng_for(ctx.seed, "init", 0);
        let shape = NetShape {
            hidden: cfg.hidden.clone(),
            activation: cfg.activation,
            d2rl: false,
            init: Init::Orthogonal,
        };
        let learners = ctx
            .spec
            .agents
            .iter()
            .map(|a| {
                let od = a.observation.flat_dim();
                let actor = shape.actor(od, &a.action, 0.0).init(&ctx.device, &mut rng);
                let critic = shape.critic(od).init(&ctx.device, &mut rng);
                Learner {
                    actor: FusedNet::new(shape.fused(od, a.action.param_dim()), params_of(&actor)),
                    critic: FusedNet::new(shape.fused(od, 1), params_of(&critic)),
                    rms: RunningMeanStd::new(od),
                }
            })
            .collect();
        Ok(Self {
            adam: Adam {
                max_grad_norm: cfg.max_grad_norm as f32,
                ..Adam::default()
            },
            learners,
            rng: rng_for(ctx.seed, "policy", 0),
            cfg,
        })
    }

    fn norm(&self, agent: usize, raw: &[f32]) -> Vec<f32> {
        let mut x = raw.to_vec();
        if self.cfg.normalize_obs {
            self.learners[agent].rms.normalize(&mut x, 5.0);
        }
        x
    }

    /// The rollout: `horizon` steps of every env, each agent acting with its actor and valued by
    /// its critic on its own observation.
    fn collect_rollout(
        &mut self,
        envs: &mut VecEnv,
        iteration: u64,
    ) -> zoo_core::error::Result<Rollout> {
        let (n, na) = (envs.len(), envs.spec().num_agents());
        let batch = n * self.cfg.horizon;
        let mut r = Rollout {
            agents: vec![
                AgentRollout {
                    final_values: vec![0.0; batch],
                    ..AgentRollout::default()
                };
                na
            ],
            terminated: Vec::with_capacity(batch),
            truncated: Vec::with_capacity(batch),
            episodes: Vec::new(),
        };
        let dims: Vec<usize> = envs
            .spec()
            .agents
            .iter()
            .map(|a| a.action.flat_dim())
            .collect();
        for t in 0..self.cfg.horizon {
            let mut step_acts = Vec::with_capacity(na);
            for (a, ar) in r.agents.iter_mut().enumerate() {
                if !all_finite(envs.obs(a)) {
                    return Err(non_finite(format!("observation of agent {a}"), iteration));
                }
                let x = self.norm(a, envs.obs(a));
                let l = &mut self.learners[a];
                let out = l.actor.forward(&x, n).to_vec();
                let (mut act, mut lp) = (vec![0.0; n * dims[a]], vec![0.0; n]);
                let k = l.actor.mlp.num_tensors();
                sample_actions(
                    &out,
                    l.actor.params.get(k).map(Vec::as_slice),
                    n,
                    false,
                    &mut self.rng,
                    &mut act,
                    &mut lp,
                );
                ar.values.extend_from_slice(l.critic.forward(&x, n));
                ar.raw.extend_from_slice(envs.obs(a));
                ar.obs.extend(x);
                ar.actions.extend_from_slice(&act);
                ar.log_probs.extend(lp);
                step_acts.push(act);
            }
            let refs: Vec<&[f32]> = step_acts.iter().map(Vec::as_slice).collect();
            envs.step(&refs);
            for (a, ar) in r.agents.iter_mut().enumerate() {
                if !all_finite(envs.rewards(a)) {
                    return Err(non_finite(format!("reward of agent {a}"), iteration));
                }
                ar.rewards.extend_from_slice(envs.rewards(a));
                for e in (0..n).filter(|&e| envs.truncated()[e]) {
                    let od = envs.spec().agents[a].observation.flat_dim();
                    let x = self.norm(a, &envs.final_obs(a)[e * od..(e + 1) * od]);
                    ar.final_values[t * n + e] = self.learners[a].critic.forward(&x, 1)[0];
                }
            }
            r.terminated.extend_from_slice(envs.terminated());
            r.truncated.extend_from_slice(envs.truncated());
            r.episodes.extend(envs.drain_finished());
        }
        Ok(r)
    }

    /// Agent `a`'s update: GAE on its own reward and critic (bootstrapping from `last_obs`, the
    /// raw observations after the rollout), then PPO epochs for its actor and critic, then its
    /// observation statistics. Returns the means of (k3 KL, value loss).
    fn update_agent(
        &mut self,
        a: usize,
        r: &Rollout,
        last_obs: &[f32],
        iteration: u64,
    ) -> zoo_core::error::Result<[f64; 2]> {
        let cfg = self.cfg.clone();
        let ar = &r.agents[a];
        let batch = ar.log_probs.len();
        let n = r.terminated.len() / cfg.horizon.max(1);
        let loss = PolicyLoss {
            clip: cfg.clip as f32,
            entropy_coef: cfg.entropy_coef as f32,
            bounds_coef: 0.0,
            bound: 1.0,
        };
        let x = self.norm(a, last_obs);
        let last = self.learners[a].critic.forward(&x, n).to_vec();
        let (mut adv, mut ret) = (vec![0.0; batch], vec![0.0; batch]);
        gae(
            n,
            &ar.rewards,
            &ar.values,
            &r.terminated,
            &r.truncated,
            &ar.final_values,
            &last,
            cfg.gamma as f32,
            cfg.gae_lambda as f32,
            &mut adv,
            &mut ret,
        );
        normalize_in_place(&mut adv);
        let (od, ad) = (ar.obs.len() / batch, ar.actions.len() / batch);
        let mut idx: Vec<usize> = (0..batch).collect();
        let mut means = Means::<2>::default();
        for _ in 0..cfg.epochs {
            idx.shuffle(&mut self.rng);
            for chunk in idx.chunks(cfg.minibatch_size.clamp(1, batch)) {
                let (xo, xa) = (gather(&ar.obs, od, chunk), gather(&ar.actions, ad, chunk));
                let (olp, xadv) = (gather(&ar.log_probs, 1, chunk), gather(&adv, 1, chunk));
                let l = &mut self.learners[a];
                let out = l.actor.forward(&xo, chunk.len()).to_vec();
                let k = l.actor.mlp.num_tensors();
                let samples = PolicySamples {
                    actions: &xa,
                    old_log_probs: &olp,
                    advantages: &xadv,
                    weights: None,
                };
                let g = policy_loss_grads(
                    &out,
                    l.actor.params.get(k).map(Vec::as_slice),
                    l.actor.mlp.d_output,
                    &samples,
                    &loss,
                );
                let d_log_std = (l.actor.params.len() > k).then_some(g.d_log_std.as_slice());
                let (b, lr) = (chunk.len(), cfg.lr as f32);
                if l.actor
                    .step(&self.adam, &xo, b, &g.d_out, d_log_std, lr)
                    .is_none()
                {
                    return Err(non_finite(format!("gradient of actor {a}"), iteration));
                }
                let v = l.critic.forward(&xo, b).to_vec();
                let (old_v, ret_mb) = (gather(&ar.values, 1, chunk), gather(&ret, 1, chunk));
                let (dv, lv) = value_loss_grads(&v, &old_v, &ret_mb, None, 0.5);
                if l.critic.step(&self.adam, &xo, b, &dv, None, lr).is_none() {
                    return Err(non_finite(format!("gradient of critic {a}"), iteration));
                }
                means.add([approx_kl(&g.log_ratios), lv]);
            }
        }
        if cfg.normalize_obs {
            self.learners[a].rms.update(&ar.raw);
        }
        Ok(means.means())
    }
}

impl Algorithm for Ippo {
    fn iterate(&mut self, envs: &mut VecEnv, iteration: u64) -> zoo_core::error::Result<IterStats> {
        // Rollout: per agent [t][env] buffers.
        let r = self.collect_rollout(envs, iteration)?;
        // Per agent: GAE on its own reward and critic, then PPO epochs for actor and critic.
        let mut scalars = Vec::new();
        for a in 0..r.agents.len() {
            let [kl, vl] = self.update_agent(a, &r, envs.obs(a), iteration)?;
            scalars.push(Scalar::new(
                format!("losses/approx_kl/agent{a}"),
                "nats",
                kl,
            ));
            scalars.push(Scalar::new(format!("losses/value_loss/agent{a}"), "1", vl));
        }
        Ok(IterStats {
            env_steps: r.terminated.len() as u64,
            scalars,
            episodes: r.episodes,
        })
    }

    fn act(&mut self, agent: usize, obs: &[f32], deterministic: bool, actions: &mut [f32]) {
        let n = zoo_core::algo::batch_size(obs, self.learners[agent].actor.mlp.d_input);
        let x = self.norm(agent, obs);
        let l = &mut self.learners[agent];
        let out = l.actor.forward(&x, n).to_vec();
        let k = l.actor.mlp.num_tensors();
        let mut lp = vec![0.0; n];
        sample_actions(
            &out,
            l.actor.params.get(k).map(Vec::as_slice),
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
        for (a, l) in self.learners.iter().enumerate() {
            for (net, name) in [(&l.actor, "actor"), (&l.critic, "critic")] {
                for (kind, list) in [("p", &net.params), ("m", &net.adam.m), ("v", &net.adam.v)] {
                    arrays.extend(indexed(&format!("{a}/{name}/{kind}"), list));
                }
            }
        }
        write_arrays(&dir.join("weights.bin"), &arrays)?;
        let steps: Vec<(u64, u64)> = self
            .learners
            .iter()
            .map(|l| (l.actor.adam.step, l.critic.adam.step))
            .collect();
        let rms: Vec<&RunningMeanStd> = self.learners.iter().map(|l| &l.rms).collect();
        write_json(&dir.join("state.json"), &(steps, rms, &self.rng))?;
        // The mutable hyperparameters, beside the state (PBT may have changed them).
        write_json(
            &dir.join("hyper.json"),
            &self.hyperparams().into_iter().collect::<Vec<_>>(),
        )
    }

    fn load(&mut self, dir: &Path) -> zoo_core::error::Result<()> {
        let path = dir.join("weights.bin");
        let arrays = read_arrays(&path)?;
        let (steps, rms, rng): (Vec<(u64, u64)>, Vec<RunningMeanStd>, Rng) =
            read_json(&dir.join("state.json"))?;
        if steps.len() != self.learners.len() {
            return Err(ZooError::Checkpoint {
                path,
                reason: "another number of agents".into(),
            });
        }
        for (a, l) in self.learners.iter_mut().enumerate() {
            for (net, name, step) in [
                (&mut l.actor, "actor", steps[a].0),
                (&mut l.critic, "critic", steps[a].1),
            ] {
                let get = |kind: &str, count: usize| -> Result<FlatParams, ZooError> {
                    (0..count)
                        .map(|i| {
                            let key = format!("{a}/{name}/{kind}{i}");
                            arrays
                                .iter()
                                .find(|(k, _)| *k == key)
                                .map(|(_, v)| v.clone())
                                .ok_or_else(|| ZooError::Checkpoint {
                                    path: path.clone(),
                                    reason: format!("missing `{key}`"),
                                })
                        })
                        .collect()
                };
                let params = get("p", net.params.len())?;
                if params
                    .iter()
                    .zip(&net.params)
                    .any(|(x, y)| x.len() != y.len())
                {
                    return Err(ZooError::Checkpoint {
                        path: path.clone(),
                        reason: format!("agent {a} {name}: other network shapes"),
                    });
                }
                let n_m = if step == 0 { 0 } else { net.params.len() };
                net.adam = AdamState {
                    m: get("m", n_m)?,
                    v: get("v", n_m)?,
                    step,
                };
                net.params = params;
            }
            l.rms = rms[a].clone();
        }
        self.rng = rng;
        let hyper = dir.join("hyper.json");
        if hyper.exists() {
            let hp: Vec<(String, f64)> = read_json(&hyper)?;
            for (k, v) in hp {
                self.set_hyperparam(&k, v)?;
            }
        }
        Ok(())
    }

    fn hyperparams(&self) -> Vec<(String, f64)> {
        let c = &self.cfg;
        named(&[
            ("lr", c.lr),
            ("gamma", c.gamma),
            ("gae_lambda", c.gae_lambda),
            ("clip", c.clip),
            ("epochs", c.epochs as f64),
            ("entropy_coef", c.entropy_coef),
        ])
    }

    fn set_hyperparam(&mut self, name: &str, value: f64) -> zoo_core::error::Result<()> {
        check_hyperparam("ippo", name, value)?;
        let c = &mut self.cfg;
        match name {
            "lr" => c.lr = value,
            "entropy_coef" => c.entropy_coef = value,
            "gamma" => c.gamma = value,
            "gae_lambda" => c.gae_lambda = value,
            "clip" => c.clip = value,
            "epochs" => c.epochs = value.round() as usize,
            _ => return Err(unknown_hyperparam("ippo", name, &self.hyperparams())),
        }
        Ok(())
    }
}

fn default_config() -> toml::Table {
    table_of(&IppoConfig::default())
}

fn build(ctx: AlgoContext) -> zoo_core::error::Result<Box<dyn Algorithm>> {
    Ok(Box::new(Ippo::new(ctx)?))
}

inventory::submit! {
    AlgoPlugin { name: "ippo", about: "independent PPO (plugin): per-agent actors and critics on each agent's own observation", default_config, build, network_memory: None }
}

//! Independent PPO (`ippo`): every agent learns alone, with its own actor and its own critic on its
//! own observation and reward — what the reference code's released trainer really does for the
//! catch task. It is also the proof that an algorithm can be added to zoo without touching its
//! core: this crate uses only `zoo-core`'s public API (networks, fused kernels, losses, GAE,
//! checkpoints) and registers itself with `inventory::submit!`; the `zoo` binary links it with
//! `use zoo_plugin_ippo as _;`.

use rand::seq::SliceRandom;
use serde::{Deserialize, Serialize};
use std::path::Path;
use zoo_core::algo::{
    AlgoContext, Algorithm, IterStats, Scalar, check_hyperparam, unknown_hyperparam,
};
use zoo_core::buffer::{all_finite, gae, normalize_in_place};
use zoo_core::checkpoint::{read_arrays, read_json, write_arrays, write_json};
use zoo_core::config::{from_table, table_of};
use zoo_core::losses::{PolicyLoss, PolicySamples, approx_kl, policy_loss_grads, value_loss_grads};
use zoo_core::nn::fused::{FusedMlp, FusedNet};
use zoo_core::nn::{
    Activation, ActorConfig, Adam, AdamState, CriticConfig, FlatParams, Init, MlpConfig,
    RunningMeanStd, params_of, sample_actions,
};
use zoo_core::rng::{Rng, rng_for};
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

fn mlp(cfg: &IppoConfig, d_input: usize, d_output: usize) -> MlpConfig {
    MlpConfig {
        d_input,
        hidden: cfg.hidden.clone(),
        d_output,
        activation: cfg.activation,
        d2rl: false,
        init: Init::Orthogonal,
        output_gain: 1.0,
    }
}

impl Ippo {
    /// Builds one actor and one critic per agent of `ctx.spec`.
    pub fn new(ctx: AlgoContext) -> Result<Self, ZooError> {
        let cfg: IppoConfig = from_table(&ctx.config, "ippo")?;
        let mut rng = rng_for(ctx.seed, "init", 0);
        let learners = ctx
            .spec
            .agents
            .iter()
            .map(|a| {
                let od = a.observation.flat_dim();
                let actor = ActorConfig {
                    obs_dim: od,
                    action: a.action.clone(),
                    hidden: cfg.hidden.clone(),
                    activation: cfg.activation,
                    d2rl: false,
                    init: Init::Orthogonal,
                    log_std_init: 0.0,
                }
                .init(&ctx.device, &mut rng);
                let critic = CriticConfig {
                    input_dim: od,
                    hidden: cfg.hidden.clone(),
                    activation: cfg.activation,
                    d2rl: false,
                    init: Init::Orthogonal,
                }
                .init(&ctx.device, &mut rng);
                let net = |m: MlpConfig, params| FusedNet::new(FusedMlp::of(&m), params);
                Learner {
                    actor: net(mlp(&cfg, od, a.action.param_dim()), params_of(&actor)),
                    critic: net(mlp(&cfg, od, 1), params_of(&critic)),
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
}

fn gather(src: &[f32], d: usize, idx: &[usize]) -> Vec<f32> {
    idx.iter()
        .flat_map(|&i| src[i * d..(i + 1) * d].iter().copied())
        .collect()
}

impl Algorithm for Ippo {
    fn iterate(&mut self, envs: &mut VecEnv, iteration: u64) -> zoo_core::error::Result<IterStats> {
        let cfg = self.cfg.clone();
        let (n, na) = (envs.len(), envs.spec().num_agents());
        let batch = n * cfg.horizon;
        let nf = |q: String| ZooError::NonFinite {
            quantity: q,
            iteration,
        };
        // Rollout: per agent [t][env] buffers.
        let (mut obs, mut raw, mut acts, mut lps, mut vals, mut rews, mut fin) = (
            vec![vec![]; na],
            vec![vec![]; na],
            vec![vec![]; na],
            vec![vec![]; na],
            vec![vec![]; na],
            vec![vec![]; na],
            vec![vec![0.0; batch]; na],
        );
        let (mut term, mut trunc, mut episodes) = (
            Vec::with_capacity(batch),
            Vec::with_capacity(batch),
            Vec::new(),
        );
        let dims: Vec<usize> = envs
            .spec()
            .agents
            .iter()
            .map(|a| a.action.flat_dim())
            .collect();
        for t in 0..cfg.horizon {
            let mut step_acts = Vec::with_capacity(na);
            for a in 0..na {
                if !all_finite(envs.obs(a)) {
                    return Err(nf(format!("observation of agent {a}")));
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
                vals[a].extend_from_slice(l.critic.forward(&x, n));
                raw[a].extend_from_slice(envs.obs(a));
                obs[a].extend(x);
                acts[a].extend_from_slice(&act);
                lps[a].extend(lp);
                step_acts.push(act);
            }
            let refs: Vec<&[f32]> = step_acts.iter().map(Vec::as_slice).collect();
            envs.step(&refs);
            for a in 0..na {
                if !all_finite(envs.rewards(a)) {
                    return Err(nf(format!("reward of agent {a}")));
                }
                rews[a].extend_from_slice(envs.rewards(a));
                for e in (0..n).filter(|&e| envs.truncated()[e]) {
                    let od = envs.spec().agents[a].observation.flat_dim();
                    let x = self.norm(a, &envs.final_obs(a)[e * od..(e + 1) * od]);
                    fin[a][t * n + e] = self.learners[a].critic.forward(&x, 1)[0];
                }
            }
            term.extend_from_slice(envs.terminated());
            trunc.extend_from_slice(envs.truncated());
            episodes.extend(envs.drain_finished());
        }
        // Per agent: GAE on its own reward and critic, then PPO epochs for actor and critic.
        let mut scalars = Vec::new();
        let loss = PolicyLoss {
            clip: cfg.clip as f32,
            entropy_coef: cfg.entropy_coef as f32,
            bounds_coef: 0.0,
            bound: 1.0,
        };
        for a in 0..na {
            let x = self.norm(a, envs.obs(a));
            let last = self.learners[a].critic.forward(&x, n).to_vec();
            let (mut adv, mut ret) = (vec![0.0; batch], vec![0.0; batch]);
            gae(
                n,
                &rews[a],
                &vals[a],
                &term,
                &trunc,
                &fin[a],
                &last,
                cfg.gamma as f32,
                cfg.gae_lambda as f32,
                &mut adv,
                &mut ret,
            );
            normalize_in_place(&mut adv);
            let (od, ad) = (obs[a].len() / batch, acts[a].len() / batch);
            let mut idx: Vec<usize> = (0..batch).collect();
            let (mut kl, mut vl, mut count) = (0.0, 0.0, 0usize);
            for _ in 0..cfg.epochs {
                idx.shuffle(&mut self.rng);
                for chunk in idx.chunks(cfg.minibatch_size.clamp(1, batch)) {
                    let (xo, xa) = (gather(&obs[a], od, chunk), gather(&acts[a], ad, chunk));
                    let (olp, xadv) = (gather(&lps[a], 1, chunk), gather(&adv, 1, chunk));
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
                    let has_std = l.actor.params.len() > k;
                    if l.actor
                        .step(
                            &self.adam,
                            &xo,
                            chunk.len(),
                            &g.d_out,
                            has_std.then_some(g.d_log_std.as_slice()),
                            cfg.lr as f32,
                        )
                        .is_none()
                    {
                        return Err(nf(format!("gradient of actor {a}")));
                    }
                    let v = l.critic.forward(&xo, chunk.len()).to_vec();
                    let (dv, lv) = value_loss_grads(
                        &v,
                        &gather(&vals[a], 1, chunk),
                        &gather(&ret, 1, chunk),
                        None,
                        0.5,
                    );
                    if l.critic
                        .step(&self.adam, &xo, chunk.len(), &dv, None, cfg.lr as f32)
                        .is_none()
                    {
                        return Err(nf(format!("gradient of critic {a}")));
                    }
                    kl += approx_kl(&g.log_ratios);
                    vl += lv;
                    count += 1;
                }
            }
            if cfg.normalize_obs {
                self.learners[a].rms.update(&raw[a]);
            }
            scalars.push(Scalar::new(
                format!("losses/approx_kl/agent{a}"),
                "nats",
                kl / count.max(1) as f64,
            ));
            scalars.push(Scalar::new(
                format!("losses/value_loss/agent{a}"),
                "1",
                vl / count.max(1) as f64,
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
                    arrays.extend(
                        list.iter()
                            .enumerate()
                            .map(|(i, x)| (format!("{a}/{name}/{kind}{i}"), x.as_slice())),
                    );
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
        [
            ("lr", c.lr),
            ("gamma", c.gamma),
            ("gae_lambda", c.gae_lambda),
            ("clip", c.clip),
            ("epochs", c.epochs as f64),
            ("entropy_coef", c.entropy_coef),
        ]
        .into_iter()
        .map(|(k, v)| (k.to_string(), v))
        .collect()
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

//! Policy heads (diagonal Gaussian with state-independent log-std, categorical) and the value head.

use super::init::{Init, linear_weights};
use super::mlp::{Activation, Mlp, MlpConfig};
use crate::rng::Rng;
use crate::space::Space;
use burn::module::{Module, Param};
use burn::nn::Linear;
use burn::tensor::{Device, Tensor, TensorData, activation};
use rand::Rng as _;
use rand_distr::{Distribution, StandardNormal};
use serde::{Deserialize, Serialize};

const HALF_LN_2PI: f32 = 0.918_938_5;

/// Configuration of an [`Actor`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ActorConfig {
    /// Observation features.
    pub obs_dim: usize,
    /// Action space (Box -> Gaussian, Discrete -> categorical).
    pub action: Space,
    /// Hidden layer sizes.
    pub hidden: Vec<usize>,
    /// Hidden activation.
    pub activation: Activation,
    /// D2RL input concatenation.
    pub d2rl: bool,
    /// Weight initialisation.
    pub init: Init,
    /// Initial log standard deviation of the Gaussian (state-independent).
    pub log_std_init: f32,
}

impl ActorConfig {
    /// Builds the actor on `device`.
    #[must_use]
    pub fn init(&self, device: &Device, rng: &mut Rng) -> Actor {
        let net = MlpConfig {
            d_input: self.obs_dim,
            hidden: self.hidden.clone(),
            d_output: self.action.param_dim(),
            activation: self.activation,
            d2rl: self.d2rl,
            init: self.init,
            output_gain: 0.01,
        }
        .init(device, rng);
        let log_std = match &self.action {
            Space::Box { low, .. } => Some(Param::from_tensor(Tensor::from_data(
                TensorData::new(vec![self.log_std_init; low.len()], [low.len()]),
                device,
            ))),
            Space::Discrete(_) => None,
        };
        Actor { net, log_std }
    }
}

impl ActorConfig {
    /// Builds a shared-trunk actor-critic: the MLP trunk of this config with a linear policy head
    /// and a linear value head on its last hidden layer (rl_games' `A2CBuilder` with
    /// `separate: False`). The two heads are drawn one after the other (policy head gain 0.01,
    /// value head gain 1 under orthogonal init) and stored side by side as one output layer.
    #[must_use]
    pub fn init_shared(&self, device: &Device, rng: &mut Rng) -> ActorCritic {
        let Actor { mut net, log_std } = self.init(device, rng);
        let h_last = self.hidden.last().copied().unwrap_or(self.obs_dim);
        let (w_v, b_v) = linear_weights(self.init, h_last, 1, 1.0, rng);
        // Side by side on the host, so the parameters stay leaves of any autodiff graph.
        let host = |t: Tensor<2>| t.into_data().try_to_vec::<f32>().expect("f32 weights");
        let (pd, w_pi) = (self.action.param_dim(), host(net.head.weight.val()));
        let mut w = Vec::with_capacity(h_last * (pd + 1));
        for r in 0..h_last {
            w.extend_from_slice(&w_pi[r * pd..(r + 1) * pd]);
            w.push(w_v[r]);
        }
        let mut b = net.head.bias.map_or_else(Vec::new, |b| {
            b.val().into_data().try_to_vec::<f32>().expect("f32 bias")
        });
        b.extend(b_v);
        net.head = Linear {
            weight: Param::from_tensor(Tensor::from_data(
                TensorData::new(w, [h_last, pd + 1]),
                device,
            )),
            bias: Some(Param::from_tensor(Tensor::from_data(
                TensorData::new(b, [pd + 1]),
                device,
            ))),
        };
        ActorCritic { net, log_std }
    }
}

/// A policy and a value function on one MLP trunk (see [`ActorConfig::init_shared`]). The output
/// layer holds both linear heads: columns `0..param_dim` are the policy's outputs (Gaussian means
/// or logits), the last column is the value.
#[derive(Module, Debug)]
pub struct ActorCritic {
    /// Trunk and both heads.
    pub net: Mlp,
    /// State-independent log-std of a Gaussian policy; `None` for a categorical policy.
    pub log_std: Option<Param<Tensor<1>>>,
}

impl ActorCritic {
    /// The action distribution and the values `[batch]` for `obs` `[batch, obs_dim]`, from one
    /// pass of the trunk.
    #[must_use]
    pub fn forward(&self, obs: Tensor<2>) -> (ActionDist, Tensor<1>) {
        let y = self.net.forward(obs);
        let [b, w] = y.dims();
        let out = y.clone().slice([0..b, 0..w - 1]);
        let values = y.slice([0..b, w - 1..w]).squeeze_dim::<1>(1);
        let dist = match &self.log_std {
            Some(ls) => ActionDist::Gaussian {
                mean: out,
                log_std: ls.val(),
            },
            None => ActionDist::Categorical {
                log_probs: activation::log_softmax(out, 1),
            },
        };
        (dist, values)
    }
}

/// A stochastic policy network.
#[derive(Module, Debug)]
pub struct Actor {
    /// Mean (or logits) network.
    pub net: Mlp,
    /// State-independent log-std of a Gaussian policy; `None` for a categorical policy.
    pub log_std: Option<Param<Tensor<1>>>,
}

/// The action distribution for a batch of observations.
#[derive(Clone, Debug)]
#[allow(
    clippy::large_enum_variant,
    reason = "short-lived, one per forward pass"
)]
pub enum ActionDist {
    /// Diagonal Gaussian.
    Gaussian {
        /// `[batch, act_dim]`.
        mean: Tensor<2>,
        /// `[act_dim]`.
        log_std: Tensor<1>,
    },
    /// Categorical over `n` choices.
    Categorical {
        /// Normalised log-probabilities `[batch, n]`.
        log_probs: Tensor<2>,
    },
}

impl ActionDist {
    /// Log-probability of each action, `[batch]`. Gaussian actions are `[batch, act_dim]`,
    /// categorical actions `[batch, 1]` holding indices.
    #[must_use]
    pub fn log_prob(&self, actions: Tensor<2>) -> Tensor<1> {
        match self {
            ActionDist::Gaussian { mean, log_std } => {
                let inv_std = log_std.clone().neg().exp().unsqueeze_dim::<2>(0);
                let z = (actions - mean.clone()) * inv_std;
                let d = mean.dims()[1] as f32;
                let quad = z.square().sum_dim(1).squeeze_dim::<1>(1).mul_scalar(-0.5);
                quad - log_std.clone().sum() - d * HALF_LN_2PI
            }
            ActionDist::Categorical { log_probs } => log_probs
                .clone()
                .gather(1, actions.int())
                .squeeze_dim::<1>(1),
        }
    }

    /// Entropy per sample, `[batch]`.
    #[must_use]
    pub fn entropy(&self) -> Tensor<1> {
        match self {
            ActionDist::Gaussian { mean, log_std } => {
                let b = mean.dims()[0];
                let d = mean.dims()[1] as f32;
                let h = log_std.clone().sum() + d * (0.5 + HALF_LN_2PI);
                h.expand([b])
            }
            ActionDist::Categorical { log_probs } => (log_probs.clone().exp() * log_probs.clone())
                .sum_dim(1)
                .squeeze_dim::<1>(1)
                .neg(),
        }
    }

    /// The Gaussian mean (for the bounds loss); `None` for categorical.
    #[must_use]
    pub fn mean(&self) -> Option<&Tensor<2>> {
        match self {
            ActionDist::Gaussian { mean, .. } => Some(mean),
            ActionDist::Categorical { .. } => None,
        }
    }
}

impl Actor {
    /// The action distribution for `obs` `[batch, obs_dim]`.
    #[must_use]
    pub fn dist(&self, obs: Tensor<2>) -> ActionDist {
        let out = self.net.forward(obs);
        match &self.log_std {
            Some(ls) => ActionDist::Gaussian {
                mean: out,
                log_std: ls.val(),
            },
            None => ActionDist::Categorical {
                log_probs: activation::log_softmax(out, 1),
            },
        }
    }

    /// Acts on a host batch: `obs` is `[n][obs_dim]`; writes `actions` `[n][act_flat_dim]` and
    /// their log-probabilities. Deterministic mode takes the mean (or the arg-max). Sampling uses
    /// `rng`, on the host, so it is reproducible on every backend.
    pub fn act_host(
        &self,
        obs: &[f32],
        n: usize,
        deterministic: bool,
        rng: &mut Rng,
        actions: &mut [f32],
        log_probs: &mut [f32],
    ) {
        let device = self.net.head.weight.val().device();
        let obs_dim = obs.len() / n.max(1);
        let x = Tensor::<2>::from_data(TensorData::new(obs.to_vec(), [n, obs_dim]), &device);
        let out = self.net.forward(x).into_data();
        let out = out.as_slice::<f32>().expect("f32 network output");
        let ls = self.log_std.as_ref().map(|ls| {
            ls.val()
                .into_data()
                .try_to_vec::<f32>()
                .expect("f32 log-std")
        });
        sample_actions(
            out,
            ls.as_deref(),
            n,
            deterministic,
            rng,
            actions,
            log_probs,
        );
    }
}

/// Samples actions from network outputs `out` (`[n][param_dim]`: Gaussian means when `log_std` is
/// given, logits otherwise), writing `[n][act_dim]` actions and their log-probabilities.
/// Deterministic mode takes the mean (or the arg-max).
pub fn sample_actions(
    out: &[f32],
    log_std: Option<&[f32]>,
    n: usize,
    deterministic: bool,
    rng: &mut Rng,
    actions: &mut [f32],
    log_probs: &mut [f32],
) {
    match log_std {
        Some(ls) => {
            let d = ls.len();
            let norm: f32 = ls.iter().sum::<f32>() + d as f32 * HALF_LN_2PI;
            let std: Vec<f32> = ls.iter().map(|l| l.exp()).collect();
            for e in 0..n {
                let mut quad = 0.0f32;
                for j in 0..d {
                    let eps: f32 = if deterministic {
                        0.0
                    } else {
                        StandardNormal.sample(rng)
                    };
                    actions[e * d + j] = out[e * d + j] + std[j] * eps;
                    quad += eps * eps;
                }
                log_probs[e] = -0.5 * quad - norm;
            }
        }
        None => {
            let k = out.len() / n.max(1);
            for e in 0..n {
                let logits = &out[e * k..(e + 1) * k];
                let m = logits.iter().cloned().fold(f32::NEG_INFINITY, f32::max);
                let lse = m + logits.iter().map(|l| (l - m).exp()).sum::<f32>().ln();
                let choice = if deterministic {
                    logits
                        .iter()
                        .enumerate()
                        .fold(0, |best, (i, l)| if *l > logits[best] { i } else { best })
                } else {
                    let u: f32 = rng.random();
                    let mut acc = 0.0;
                    let mut c = k - 1;
                    for (i, l) in logits.iter().enumerate() {
                        acc += (l - lse).exp();
                        if u < acc {
                            c = i;
                            break;
                        }
                    }
                    c
                };
                actions[e] = choice as f32;
                log_probs[e] = logits[choice] - lse;
            }
        }
    }
}

/// Configuration of a [`Critic`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CriticConfig {
    /// Input features (observation or global state).
    pub input_dim: usize,
    /// Hidden layer sizes.
    pub hidden: Vec<usize>,
    /// Hidden activation.
    pub activation: Activation,
    /// D2RL input concatenation.
    pub d2rl: bool,
    /// Weight initialisation.
    pub init: Init,
}

impl CriticConfig {
    /// Builds the critic on `device`.
    #[must_use]
    pub fn init(&self, device: &Device, rng: &mut Rng) -> Critic {
        Critic {
            net: MlpConfig {
                d_input: self.input_dim,
                hidden: self.hidden.clone(),
                d_output: 1,
                activation: self.activation,
                d2rl: self.d2rl,
                init: self.init,
                output_gain: 1.0,
            }
            .init(device, rng),
        }
    }
}

/// A state-value network `V(s)`.
#[derive(Module, Debug)]
pub struct Critic {
    /// The network (one output).
    pub net: Mlp,
}

impl Critic {
    /// Values `[batch]` for inputs `[batch, input_dim]`.
    #[must_use]
    pub fn forward(&self, x: Tensor<2>) -> Tensor<1> {
        self.net.forward(x).squeeze_dim::<1>(1)
    }

    /// Values of a host batch `[n][input_dim]`, written to `out`.
    pub fn values_host(&self, x: &[f32], n: usize, out: &mut [f32]) {
        let device = self.net.head.weight.val().device();
        let d = x.len() / n.max(1);
        let v = self
            .forward(Tensor::from_data(
                TensorData::new(x.to_vec(), [n, d]),
                &device,
            ))
            .into_data();
        out.copy_from_slice(v.as_slice::<f32>().expect("f32 values"));
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    fn cfg(action: Space) -> ActorConfig {
        ActorConfig {
            obs_dim: 3,
            action,
            hidden: vec![8],
            activation: Activation::Tanh,
            d2rl: false,
            init: Init::Orthogonal,
            log_std_init: -0.5,
        }
    }

    #[test]
    fn host_log_probs_match_network_log_probs() {
        let device = Device::default();
        for space in [Space::uniform_box(2, -1.0, 1.0), Space::Discrete(3)] {
            let actor = cfg(space.clone()).init(&device, &mut Rng::seed_from_u64(1));
            let obs = vec![0.1, 0.2, 0.3, -0.4, 0.5, -0.6];
            let d = space.flat_dim();
            let mut acts = vec![0.0; 2 * d];
            let mut lp = vec![0.0; 2];
            actor.act_host(
                &obs,
                2,
                false,
                &mut Rng::seed_from_u64(2),
                &mut acts,
                &mut lp,
            );
            let dist = actor.dist(Tensor::from_data(TensorData::new(obs, [2, 3]), &device));
            let lp2 = dist
                .log_prob(Tensor::from_data(TensorData::new(acts, [2, d]), &device))
                .into_data();
            for (a, b) in lp.iter().zip(lp2.as_slice::<f32>().unwrap()) {
                assert!((a - b).abs() < 1e-4, "{space:?}: {a} vs {b}");
            }
        }
    }

    #[test]
    fn gaussian_entropy_closed_form() {
        let device = Device::default();
        let actor = cfg(Space::uniform_box(2, -1.0, 1.0)).init(&device, &mut Rng::seed_from_u64(1));
        let h = actor
            .dist(Tensor::zeros([1, 3], &device))
            .entropy()
            .into_data();
        let want = 2.0 * (0.5 + HALF_LN_2PI) - 1.0;
        assert!((h.as_slice::<f32>().unwrap()[0] - want).abs() < 1e-5);
    }
}

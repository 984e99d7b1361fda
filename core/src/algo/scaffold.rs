//! The scaffolding every on-policy actor-critic algorithm repeats around its own update (zoo's
//! PPO, HAPPO and MAPPO, and plugins such as IPPO): the error for a non-finite quantity, minibatch
//! gathering, running means of an update's statistics, the hyperparameter list, the naming of a
//! network's tensors in a checkpoint, and the hidden layout the actors and critics share.

use crate::error::ZooError;
use crate::nn::fused::FusedMlp;
use crate::nn::{Activation, ActorConfig, CriticConfig, Init, MlpConfig};
use crate::space::Space;

/// The error for a NaN or infinity in `quantity` (e.g. `loss/total`, `gradient of actor 0`) at
/// iteration `iteration`: what [`super::Algorithm::iterate`] returns instead of applying it.
#[must_use]
pub fn non_finite(quantity: impl Into<String>, iteration: u64) -> ZooError {
    ZooError::NonFinite {
        quantity: quantity.into(),
        iteration,
    }
}

/// The rows `idx` of `src` (`[row][d]`), in that order: one minibatch of a rollout buffer.
#[must_use]
pub fn gather(src: &[f32], d: usize, idx: &[usize]) -> Vec<f32> {
    let mut out = Vec::with_capacity(idx.len() * d);
    for &i in idx {
        out.extend_from_slice(&src[i * d..(i + 1) * d]);
    }
    out
}

/// Running means of `N` statistics over an update's minibatch steps (losses, KL, gradient
/// norms): sums in the order the steps came, divided by their count at the end.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Means<const N: usize> {
    sums: [f64; N],
    count: usize,
}

impl<const N: usize> Default for Means<N> {
    fn default() -> Self {
        Self {
            sums: [0.0; N],
            count: 0,
        }
    }
}

impl<const N: usize> Means<N> {
    /// Adds one step's statistics.
    pub fn add(&mut self, values: [f64; N]) {
        for (sum, v) in self.sums.iter_mut().zip(values) {
            *sum += v;
        }
        self.count += 1;
    }

    /// The means so far (the sums, with no step yet).
    #[must_use]
    pub fn means(&self) -> [f64; N] {
        self.sums.map(|s| s / self.count.max(1) as f64)
    }
}

/// The list [`super::Algorithm::hyperparams`] returns, from `(name, value)` pairs.
#[must_use]
pub fn named(values: &[(&str, f64)]) -> Vec<(String, f64)> {
    values.iter().map(|&(k, v)| (k.to_string(), v)).collect()
}

/// A list of tensors as checkpoint arrays named `{prefix}{index}` (e.g. `param0`, `param1`, ...).
pub fn indexed<'a>(
    prefix: &str,
    tensors: &'a [Vec<f32>],
) -> impl Iterator<Item = (String, &'a [f32])> + 'a {
    let prefix = prefix.to_string();
    tensors
        .iter()
        .enumerate()
        .map(move |(i, t)| (format!("{prefix}{i}"), t.as_slice()))
}

/// The checkpoint arrays named `{prefix}{index}`, in index order (what [`indexed`] wrote).
#[must_use]
pub fn take_indexed(arrays: &[(String, Vec<f32>)], prefix: &str) -> Vec<Vec<f32>> {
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
}

/// The hidden layout an algorithm's actors and critics share: what their configs and fused
/// kernels are built from.
#[derive(Clone, Debug, PartialEq)]
pub struct NetShape {
    /// Hidden layer sizes.
    pub hidden: Vec<usize>,
    /// Hidden activation.
    pub activation: Activation,
    /// D2RL input concatenation.
    pub d2rl: bool,
    /// Weight initialisation.
    pub init: Init,
}

impl NetShape {
    /// The MLP from `d_input` to `d_output` channels (output gain 1).
    #[must_use]
    pub fn mlp(&self, d_input: usize, d_output: usize) -> MlpConfig {
        MlpConfig {
            d_input,
            hidden: self.hidden.clone(),
            d_output,
            activation: self.activation,
            d2rl: self.d2rl,
            init: self.init,
            output_gain: 1.0,
        }
    }

    /// The fused kernel of [`NetShape::mlp`].
    #[must_use]
    pub fn fused(&self, d_input: usize, d_output: usize) -> FusedMlp {
        FusedMlp::of(&self.mlp(d_input, d_output))
    }

    /// A policy on `obs_dim` inputs for `action` (Gaussian log-std starting at `log_std_init`).
    #[must_use]
    pub fn actor(&self, obs_dim: usize, action: &Space, log_std_init: f32) -> ActorConfig {
        ActorConfig {
            obs_dim,
            action: action.clone(),
            hidden: self.hidden.clone(),
            activation: self.activation,
            d2rl: self.d2rl,
            init: self.init,
            log_std_init,
        }
    }

    /// A value function on `input_dim` inputs.
    #[must_use]
    pub fn critic(&self, input_dim: usize) -> CriticConfig {
        CriticConfig {
            input_dim,
            hidden: self.hidden.clone(),
            activation: self.activation,
            d2rl: self.d2rl,
            init: self.init,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn indexed_round_trip() {
        let t = vec![vec![1.0], vec![2.0, 3.0]];
        let mut arrays: Vec<(String, Vec<f32>)> =
            indexed("a/p", &t).map(|(k, v)| (k, v.to_vec())).collect();
        arrays.reverse();
        arrays.push(("a/px".into(), vec![9.0]));
        assert_eq!(arrays[0].0, "a/p1");
        assert_eq!(take_indexed(&arrays, "a/p"), t);
    }

    #[test]
    fn means_divide_by_count() {
        let mut m = Means::<2>::default();
        assert_eq!(m.means(), [0.0, 0.0]);
        m.add([1.0, 2.0]);
        m.add([2.0, 4.0]);
        assert_eq!(m.means(), [1.5, 3.0]);
    }
}

//! A multi-layer perceptron with configurable hidden sizes, activation and optional D2RL inputs.
//!
//! Shapes: input `[batch, d_input]`, output `[batch, d_output]`. With `d2rl`, every hidden layer
//! after the first takes `[h_prev, x]` (the previous hidden activations concatenated with the raw
//! input), as in D2RL (Sinha et al., 2020) and rl_games' `d2rl` option; the output layer takes the
//! last hidden layer alone.

use super::init::{Init, linear_weights};
use crate::rng::Rng;
use burn::module::{Module, Param};
use burn::nn::Linear;
use burn::tensor::{Device, Tensor, TensorData, activation};
use serde::{Deserialize, Serialize};

/// Hidden-layer activation.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Activation {
    /// ELU with alpha 1 (rl_games' choice for the catch task).
    #[default]
    Elu,
    /// Hyperbolic tangent (SB3 / CleanRL's default for classic control).
    Tanh,
    /// Rectified linear unit.
    Relu,
}

impl Activation {
    /// Applies the activation.
    #[must_use]
    pub fn apply<const D: usize>(self, x: Tensor<D>) -> Tensor<D> {
        match self {
            Activation::Elu => activation::elu(x, 1.0),
            Activation::Tanh => x.tanh(),
            Activation::Relu => activation::relu(x),
        }
    }

    /// Gain for orthogonal initialisation of layers followed by this activation.
    #[must_use]
    pub fn gain(self) -> f32 {
        match self {
            Activation::Tanh => 5.0 / 3.0,
            Activation::Elu | Activation::Relu => std::f32::consts::SQRT_2,
        }
    }
}

/// Configuration of an [`Mlp`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct MlpConfig {
    /// Input features.
    pub d_input: usize,
    /// Hidden layer sizes (may be empty: a linear map).
    pub hidden: Vec<usize>,
    /// Output features.
    pub d_output: usize,
    /// Hidden activation.
    pub activation: Activation,
    /// Concatenate the raw input into every hidden layer after the first.
    pub d2rl: bool,
    /// Weight initialisation.
    pub init: Init,
    /// Gain of the output layer under orthogonal init (0.01 policy, 1.0 value).
    pub output_gain: f32,
}

impl MlpConfig {
    /// Builds the network on `device`, drawing weights from `rng`.
    #[must_use]
    pub fn init(&self, device: &Device, rng: &mut Rng) -> Mlp {
        let mut layers = Vec::new();
        let mut prev = self.d_input;
        let hidden_gain = if self.init == Init::Orthogonal {
            self.activation.gain()
        } else {
            1.0
        };
        for (i, &h) in self.hidden.iter().enumerate() {
            let d_in = if self.d2rl && i > 0 {
                prev + self.d_input
            } else {
                prev
            };
            layers.push(linear(self.init, d_in, h, hidden_gain, device, rng));
            prev = h;
        }
        let head = linear(
            self.init,
            prev,
            self.d_output,
            self.output_gain,
            device,
            rng,
        );
        Mlp {
            layers,
            head,
            activation: self.activation,
            d2rl: self.d2rl,
        }
    }
}

fn linear(
    init: Init,
    d_in: usize,
    d_out: usize,
    gain: f32,
    device: &Device,
    rng: &mut Rng,
) -> Linear {
    let (w, b) = linear_weights(init, d_in, d_out, gain, rng);
    Linear {
        weight: Param::from_tensor(Tensor::from_data(TensorData::new(w, [d_in, d_out]), device)),
        bias: Some(Param::from_tensor(Tensor::from_data(
            TensorData::new(b, [d_out]),
            device,
        ))),
    }
}

/// A multi-layer perceptron (see the module docs).
#[derive(Module, Debug)]
pub struct Mlp {
    /// Hidden layers.
    pub layers: Vec<Linear>,
    /// Output layer.
    pub head: Linear,
    /// Hidden activation.
    #[module(skip)]
    pub activation: Activation,
    /// D2RL input concatenation.
    #[module(skip)]
    pub d2rl: bool,
}

impl Mlp {
    /// `[batch, d_input] -> [batch, d_output]`.
    #[must_use]
    pub fn forward(&self, x: Tensor<2>) -> Tensor<2> {
        let mut h = x.clone();
        for (i, layer) in self.layers.iter().enumerate() {
            let input = if self.d2rl && i > 0 {
                Tensor::cat(vec![h, x.clone()], 1)
            } else {
                h
            };
            h = self.activation.apply(layer.forward(input));
        }
        self.head.forward(h)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn d2rl_shapes_and_param_count() {
        let device = Device::default();
        let cfg = MlpConfig {
            d_input: 253,
            hidden: vec![1024, 512, 256],
            d_output: 44,
            activation: Activation::Elu,
            d2rl: true,
            init: Init::TorchDefault,
            output_gain: 1.0,
        };
        let mlp = cfg.init(&device, &mut Rng::seed_from_u64(0));
        let y = mlp.forward(Tensor::zeros([3, 253], &device));
        assert_eq!(y.dims(), [3, 44]);
        let expect =
            253 * 1024 + 1024 + (1024 + 253) * 512 + 512 + (512 + 253) * 256 + 256 + 256 * 44 + 44;
        assert_eq!(mlp.num_params(), expect);
    }

    #[test]
    fn same_seed_same_output() {
        let device = Device::default();
        let cfg = MlpConfig {
            d_input: 4,
            hidden: vec![8, 8],
            d_output: 2,
            activation: Activation::Tanh,
            d2rl: false,
            init: Init::Orthogonal,
            output_gain: 1.0,
        };
        let x = Tensor::<2>::from_floats([[0.1, -0.2, 0.3, 0.4]], &device);
        let a = cfg
            .init(&device, &mut Rng::seed_from_u64(7))
            .forward(x.clone())
            .into_data();
        let b = cfg
            .init(&device, &mut Rng::seed_from_u64(7))
            .forward(x)
            .into_data();
        assert_eq!(a, b);
    }
}

//! [`FusedNet`]: one network as an algorithm trains it on the fused passes: the MLP's shape
//! and kernels ([`FusedMlp`], from the private `fused_mlp` module, re-exported here with its
//! [`Workspace`]),
//! an optional slot encoder in front of it ([`super::slots`]), the flat parameters, Adam's state
//! and the reused buffers.
//!
//! The kernels live in their own module so that the slot encoder, which runs its per-slot MLP on
//! them, and this network, which runs an encoder, both depend on the kernels and not on each other.

pub use super::fused_mlp::{FusedMlp, Workspace};

use super::adam::{Adam, AdamState};
use super::params::FlatParams;
use super::slots::{SlotEncoder, SlotWorkspace};

/// A lower bound on the memory of an algorithm's networks and optimiser state, counted from its
/// config and the env's spec before anything is allocated (an algorithm plugin's
/// [`crate::AlgoPlugin::network_memory`]), so that a run whose networks cannot fit is refused
/// instead of being killed while they are built.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct NetworkMemory {
    /// Trainable parameters of every network.
    pub params: u64,
    /// Floats of activations the largest pass keeps for its backward pass.
    pub activations: u64,
    /// The config keys that set the sizes, named in the refusal (e.g. `ppo.hidden`).
    pub keys: String,
}

impl NetworkMemory {
    /// Copies of its parameters that every network trained with Adam holds: the weights, their
    /// gradients and Adam's two moments (a lower bound: an algorithm may hold more).
    pub const COPIES: u64 = 4;

    /// Nothing counted yet; `keys` names the config keys that set the sizes.
    #[must_use]
    pub fn new(keys: impl Into<String>) -> Self {
        Self {
            keys: keys.into(),
            ..Self::default()
        }
    }

    /// Counts one network: the MLP `mlp` behind an optional slot `encoder`, `extra` parameters
    /// beside them (a Gaussian policy's log-std), and passes over `rows` rows (a minibatch, or
    /// one row per env).
    pub fn add(&mut self, mlp: &FusedMlp, encoder: Option<&SlotEncoder>, extra: usize, rows: u64) {
        let enc_params = encoder.map_or(0, |e| e.mlp.num_params());
        self.params = self
            .params
            .saturating_add(mlp.num_params())
            .saturating_add(enc_params)
            .saturating_add(extra as u64);
        let enc_rows = encoder.map_or(0, |e| rows.saturating_mul(e.slots.count as u64));
        let acts = rows
            .saturating_mul(mlp.activations_per_row())
            .saturating_add(
                enc_rows.saturating_mul(encoder.map_or(0, |e| e.mlp.activations_per_row())),
            );
        self.activations = self.activations.max(acts);
    }

    /// The bytes: [`NetworkMemory::COPIES`] of the parameters plus the activations, in `f32`.
    #[must_use]
    pub fn bytes(&self) -> u64 {
        self.params
            .saturating_mul(Self::COPIES)
            .saturating_add(self.activations)
            .saturating_mul(std::mem::size_of::<f32>() as u64)
    }

    /// How the bytes were counted, for a message.
    #[must_use]
    pub fn describe(&self) -> String {
        format!(
            "{} parameters x {} copies (weights, gradients, 2 Adam moments) + {} activation \
             floats, 4 bytes each",
            self.params,
            Self::COPIES,
            self.activations
        )
    }
}

/// An MLP's fused passes together with its flat parameters (MLP tensors, then optionally one more
/// tensor such as a Gaussian policy's log-std, then optionally a slot encoder's tensors), its Adam
/// state and its buffers: what an algorithm trains per network.
#[derive(Clone, Debug)]
pub struct FusedNet {
    /// The network's shape.
    pub mlp: FusedMlp,
    /// MLP tensors in [`super::params_of`] order, then the log-std of a Gaussian actor if any,
    /// then the slot encoder's tensors if any.
    pub params: FlatParams,
    /// Adam's moments and step count.
    pub adam: AdamState,
    /// Pass buffers.
    pub ws: Workspace,
    /// A slot encoder in front of the MLP (see [`FusedNet::with_encoder`]).
    pub encoder: Option<SlotEncoder>,
    ws_enc: SlotWorkspace,
    /// The loss gradient with respect to the encoder's output, reused.
    d_enc: Vec<f32>,
    /// The gradient buffers of [`FusedNet::step`], reused.
    grads: FlatParams,
}

impl FusedNet {
    /// A network of shape `mlp` with parameters `params`, fresh optimiser state.
    #[must_use]
    pub fn new(mlp: FusedMlp, params: FlatParams) -> Self {
        Self {
            mlp,
            params,
            adam: AdamState::default(),
            ws: Workspace::default(),
            encoder: None,
            ws_enc: SlotWorkspace::default(),
            d_enc: Vec::new(),
            grads: FlatParams::default(),
        }
    }

    /// This network with `encoder` in front of its MLP (whose input must be the encoder's
    /// output), the encoder's parameters `params` appended after the others.
    #[must_use]
    pub fn with_encoder(mut self, encoder: SlotEncoder, params: FlatParams) -> Self {
        assert_eq!(
            self.mlp.d_input,
            encoder.d_output(),
            "the MLP reads the encoder's output"
        );
        assert_eq!(
            params.len(),
            encoder.num_tensors(),
            "encoder parameter count"
        );
        self.params.extend(params);
        self.encoder = Some(encoder);
        self
    }

    /// Number of MLP tensors (the index of the log-std, when there is one).
    #[must_use]
    pub fn n_mlp(&self) -> usize {
        self.mlp.num_tensors()
    }

    /// Index of the encoder's first tensor (the number of tensors without one).
    fn enc_start(&self) -> usize {
        self.params.len() - self.encoder.as_ref().map_or(0, SlotEncoder::num_tensors)
    }

    /// Forward pass of `n` rows (through the encoder, when there is one); returns the outputs
    /// `[n][d_output]`.
    pub fn forward(&mut self, x: &[f32], n: usize) -> &[f32] {
        let (k, e) = (self.n_mlp(), self.enc_start());
        let x = match &self.encoder {
            Some(enc) => {
                enc.forward(&self.params[e..], x, n, &mut self.ws_enc);
                &self.ws_enc.y[..n * enc.d_output()]
            }
            None => x,
        };
        self.mlp.forward(&self.params[..k], x, n, &mut self.ws);
        &self.ws.out[..n * self.mlp.d_output]
    }

    /// The extra tensor after the MLP (a Gaussian actor's log-std), if any.
    #[must_use]
    pub fn log_std(&self) -> Option<&[f32]> {
        let k = self.n_mlp();
        (k < self.enc_start()).then(|| self.params[k].as_slice())
    }

    /// Backward from output gradients after [`FusedNet::forward`] on the same `x` (plus the extra
    /// tensor's gradient), then one Adam step at `lr`. Returns the gradient norm, or `None` (and
    /// leaves the parameters as they were) if a gradient is not finite.
    pub fn step(
        &mut self,
        adam: &Adam,
        x: &[f32],
        n: usize,
        d_out: &[f32],
        d_log_std: Option<&[f32]>,
        lr: f32,
    ) -> Option<f32> {
        let (k, e) = (self.n_mlp(), self.enc_start());
        // Every tensor is overwritten (the MLP's and the encoder's by the backward passes, the
        // extra one by its copy, or zeroed when there is no gradient for it), so the reused
        // buffers need sizing only.
        let mut grads = std::mem::take(&mut self.grads);
        grads.resize(self.params.len(), Vec::new());
        for (g, p) in grads.iter_mut().zip(&self.params) {
            g.resize(p.len(), 0.0);
        }
        // The MLP's input is `x`, or the slot encoder's output, whose gradient the encoder's
        // backward pass then takes.
        let (input, d_input) = match &self.encoder {
            None => (x, None),
            Some(enc) => {
                let d = enc.d_output();
                self.d_enc.resize(n * d, 0.0);
                (&self.ws_enc.y[..n * d], Some(&mut self.d_enc[..]))
            }
        };
        self.mlp.backward(
            &self.params[..k],
            input,
            n,
            &mut self.ws,
            d_out,
            &mut grads[..k],
            d_input,
        );
        if let Some(enc) = &self.encoder {
            enc.backward(
                &self.params[e..],
                n,
                &mut self.ws_enc,
                &self.d_enc,
                &mut grads[e..],
            );
        }
        for g in &mut grads[k..e] {
            g.fill(0.0);
        }
        if let Some(d) = d_log_std {
            grads[k].copy_from_slice(d);
        }
        let norm = grads
            .iter()
            .all(|g| g.iter().all(|v| v.is_finite()))
            .then(|| adam.step(&mut self.adam, &mut self.params, &grads, lr));
        self.grads = grads;
        norm
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::nn::mlp::{Activation, MlpConfig};
    use crate::nn::{Init, params_of};
    use crate::rng::Rng;
    use burn::tensor::Device;
    use rand::{Rng as _, SeedableRng};

    /// A [`FusedNet`] with a slot encoder and a log-std: its step's gradient (read back from one
    /// Adam step, `lr · g / (|g| + 1)` per entry with eps 1) is the loss's, by central
    /// differences of the forward pass along it, over every tensor and over the encoder's alone;
    /// the log-std keeps its index and takes the gradient given for it.
    #[test]
    fn a_net_with_a_slot_encoder_steps_along_its_gradient() {
        use crate::env::{ObsSlots, SlotBlock};
        use crate::nn::gradcheck::{first_step_gradient, squared_norm, step_along};
        use crate::nn::slots::SlotPool;
        let slots = ObsSlots {
            count: 4,
            blocks: vec![SlotBlock {
                offset: 1,
                width: 3,
            }],
            absent: None,
        };
        let enc = SlotEncoder::new(slots, 15, vec![6], 5, Activation::Elu, SlotPool::Mean);
        let enc = enc.unwrap();
        let mlp_cfg = MlpConfig {
            d_input: enc.d_output(),
            hidden: vec![7, 6],
            d_output: 3,
            activation: Activation::Elu,
            d2rl: true,
            init: Init::TorchDefault,
            output_gain: 1.0,
        };
        let mut rng = Rng::seed_from_u64(2);
        let mlp = mlp_cfg.init(&Device::default(), &mut rng);
        let mut params = params_of(&mlp);
        params.push(vec![0.1, -0.2, 0.3]);
        let enc_params = enc.init_params(Init::TorchDefault, &mut rng);
        let mut net = FusedNet::new(FusedMlp::of(&mlp_cfg), params).with_encoder(enc, enc_params);
        let k = net.n_mlp();
        assert_eq!(net.log_std(), Some(&[0.1, -0.2, 0.3][..]));
        let n = 20;
        let x: Vec<f32> = (0..n * 15).map(|_| rng.random_range(-1.0..1.0)).collect();
        let w: Vec<f32> = (0..n * 3).map(|_| rng.random_range(-1.0..1.0)).collect();
        let theta0 = net.params.clone();
        let loss = |net: &mut FusedNet, p: &FlatParams| -> f64 {
            net.params = p.clone();
            let out = net.forward(&x, n).to_vec();
            out.iter()
                .zip(&w)
                .map(|(o, w)| f64::from(*o) * f64::from(*w))
                .sum()
        };
        let mut probe = net.clone();
        let adam = Adam {
            eps: 1.0,
            max_grad_norm: 0.0,
            ..Adam::default()
        };
        let lr = 1e-3f32;
        net.forward(&x, n);
        let d_log_std = [0.5f32, -0.25, 0.125];
        net.step(&adam, &x, n, &w, Some(&d_log_std), lr).unwrap();
        let g = first_step_gradient(&theta0, &net.params, lr);
        for (got, want) in g[k].iter().zip(d_log_std) {
            assert!(
                (got - want).abs() < 1e-3 * (1.0 + want.abs()),
                "log-std {got} vs {want}"
            );
        }
        for (what, from) in [("every MLP and encoder tensor", 0), ("the encoder", k + 1)] {
            let moved = |t: usize| t >= from && t != k;
            let norm2 = squared_norm(&g, moved);
            assert!(norm2 > 1e-6, "{what}: a gradient");
            let h = 1e-2 / norm2.sqrt();
            let shifted = |sign: f64| step_along(&theta0, &g, sign * h, moved);
            let fd =
                (loss(&mut probe, &shifted(1.0)) - loss(&mut probe, &shifted(-1.0))) / (2.0 * h);
            assert!(
                (fd - norm2).abs() < 1e-2 * norm2,
                "{what}: directional derivative {fd} vs |g|² {norm2}"
            );
        }
    }
}

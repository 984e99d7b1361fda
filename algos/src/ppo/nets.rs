//! PPO's networks: the burn modules of the autodiff reference path, and the host state of the
//! fused kernels (forward and backward through the shared trunk, or the actor and the critic,
//! behind an optional slot encoder).

use burn::module::Module;
use burn::tensor::{Device, Tensor};
use zoo_core::burn;
use zoo_core::nn::fused::{FusedMlp, Workspace};
use zoo_core::nn::{
    ActionDist, Actor, ActorCritic, Critic, FlatParams, SlotEncoder, SlotWorkspace,
};

/// The trained networks, as burn modules (the autodiff reference path; see [`Network`](super::Network)).
#[derive(Module, Debug)]
pub enum PpoModel {
    /// A policy and a value network on the observation.
    Separate(SeparateNets),
    /// One trunk with a policy head and a value head.
    Shared(ActorCritic),
}

/// A policy and a separate value network.
#[derive(Module, Debug)]
pub struct SeparateNets {
    /// Policy.
    pub actor: Actor,
    /// Value function on the observation.
    pub critic: Critic,
}

impl PpoModel {
    /// The policy's outputs (Gaussian means or logits, `[batch, param_dim]`) and the values
    /// `[batch]` on `obs`.
    pub(super) fn outputs_values(&self, obs: Tensor<2>) -> (Tensor<2>, Tensor<1>) {
        match self {
            PpoModel::Separate(m) => (m.actor.net.forward(obs.clone()), m.critic.forward(obs)),
            PpoModel::Shared(m) => {
                let y = m.net.forward(obs);
                let [b, w] = y.dims();
                (
                    y.clone().slice([0..b, 0..w - 1]),
                    y.slice([0..b, w - 1..w]).squeeze_dim::<1>(1),
                )
            }
        }
    }

    /// The action distribution and the values on `obs`, for the loss.
    pub(super) fn dist_values(&self, obs: Tensor<2>) -> (ActionDist, Tensor<1>) {
        match self {
            PpoModel::Separate(m) => (m.actor.dist(obs.clone()), m.critic.forward(obs)),
            PpoModel::Shared(m) => m.forward(obs),
        }
    }

    /// The device the parameters live on.
    pub(super) fn device(&self) -> Device {
        match self {
            PpoModel::Separate(m) => m.actor.net.head.weight.val().device(),
            PpoModel::Shared(m) => m.net.head.weight.val().device(),
        }
    }
}

/// Host state of the fused kernels: the networks' shapes and their buffers. Parameters, in
/// [`params_of`](zoo_core::nn::params_of) order: the actor MLP (or the shared trunk with both heads, whose last output is
/// the value), then the log-std when Gaussian, then the critic MLP when separate.
#[derive(Clone, Debug)]
pub(super) struct FusedNets {
    /// The actor MLP, or the whole shared network (outputs: the policy's, then the value).
    pub(super) actor: FusedMlp,
    /// The critic MLP (`None` with a shared trunk).
    pub(super) critic: Option<FusedMlp>,
    /// The slot encoder in front of both (`ppo.slot_encoder`); its parameters are the last
    /// tensors, from `n_model`.
    pub(super) encoder: Option<SlotEncoder>,
    /// Number of tensors of the burn model (all but the encoder's).
    pub(super) n_model: usize,
    pub(super) ws_enc: SlotWorkspace,
    pub(super) ws_actor: Workspace,
    pub(super) ws_critic: Workspace,
    /// A minibatch step's buffers, reused: outputs, values, output gradients, parameter gradients.
    pub(super) step: StepBuffers,
    /// Number of actor-MLP tensors; `params[n_actor]` is the log-std when Gaussian.
    pub(super) n_actor: usize,
    /// The policy's outputs per sample (Gaussian means or logits).
    pub(super) param_dim: usize,
}

/// The buffers of one fused minibatch step, kept between steps so that a step allocates nothing.
#[derive(Clone, Debug, Default)]
pub(super) struct StepBuffers {
    pub(super) out: Vec<f32>,
    pub(super) values: Vec<f32>,
    pub(super) d_out: Vec<f32>,
    pub(super) grads: FlatParams,
    /// The loss gradient with respect to the encoder's output, from the actor and the critic.
    pub(super) d_enc: Vec<f32>,
    pub(super) d_enc_critic: Vec<f32>,
}

impl FusedNets {
    /// Moves the buffers out (leaving empty ones) so a step can borrow them beside the parameters.
    pub(super) fn take_buffers(&mut self) -> FusedNets {
        FusedNets {
            actor: self.actor.clone(),
            critic: self.critic.clone(),
            encoder: self.encoder.clone(),
            n_model: self.n_model,
            ws_enc: std::mem::take(&mut self.ws_enc),
            ws_actor: std::mem::take(&mut self.ws_actor),
            ws_critic: std::mem::take(&mut self.ws_critic),
            step: std::mem::take(&mut self.step),
            n_actor: self.n_actor,
            param_dim: self.param_dim,
        }
    }

    /// Forward pass of the policy (and, when `values` is given, the value function) of `n` rows
    /// of `x`: one trunk pass when shared. Writes the policy's outputs `[n][param_dim]` to `out`.
    pub(super) fn forward(
        &mut self,
        params: &FlatParams,
        gaussian: bool,
        x: &[f32],
        n: usize,
        out: &mut [f32],
        values: Option<&mut [f32]>,
    ) {
        let p = self.param_dim;
        let x = match &self.encoder {
            Some(enc) => {
                enc.forward(&params[self.n_model..], x, n, &mut self.ws_enc);
                &self.ws_enc.y[..n * enc.d_output()]
            }
            None => x,
        };
        self.actor
            .forward(&params[..self.n_actor], x, n, &mut self.ws_actor);
        match &self.critic {
            None => {
                let y = &self.ws_actor.out[..n * (p + 1)];
                split_columns(y, p, out, values);
            }
            Some(critic) => {
                out.copy_from_slice(&self.ws_actor.out[..n * p]);
                if let Some(v) = values {
                    let c0 = self.n_actor + usize::from(gaussian);
                    critic.forward(&params[c0..self.n_model], x, n, &mut self.ws_critic);
                    v.copy_from_slice(&self.ws_critic.out[..n]);
                }
            }
        }
    }
}

/// `buf` resized to `len`, as a slice, when `len` is given.
fn sized(buf: &mut Vec<f32>, len: Option<usize>) -> Option<&mut [f32]> {
    len.map(|n| {
        buf.resize(n, 0.0);
        buf.as_mut_slice()
    })
}

/// Splits rows of `p + 1` columns into the first `p` (to `out`) and the last (to `values`).
fn split_columns(y: &[f32], p: usize, out: &mut [f32], values: Option<&mut [f32]>) {
    for (row, o) in y.chunks_exact(p + 1).zip(out.chunks_exact_mut(p.max(1))) {
        o[..p].copy_from_slice(&row[..p]);
    }
    if let Some(v) = values {
        for (row, v) in y.chunks_exact(p + 1).zip(v.iter_mut()) {
            *v = row[p];
        }
    }
}

impl FusedNets {
    /// The backward passes of a minibatch step, after [`FusedNets::forward`] on the same `b`
    /// rows of `obs`, from the loss gradients with respect to the policy's outputs (`d_pol`,
    /// `[b][param_dim]`), the log-std (`d_log_std`, Gaussian) and the values (`d_values`), into
    /// `grads`, one per parameter tensor.
    #[allow(
        clippy::too_many_arguments,
        reason = "one step's inputs and output gradients"
    )]
    pub(super) fn backward(
        &mut self,
        params: &FlatParams,
        gaussian: bool,
        obs: &[f32],
        b: usize,
        d_pol: &[f32],
        d_log_std: &[f32],
        d_values: &[f32],
        grads: &mut FlatParams,
    ) {
        let (n_actor, p, n_model) = (self.n_actor, self.param_dim, self.n_model);
        let c0 = n_actor + usize::from(gaussian);
        // Every tensor's gradient is overwritten below (the MLPs' by their backward passes, the
        // log-std's by its copy), so the reused buffers need sizing, not clearing.
        grads.resize(params.len(), Vec::new());
        for (g, v) in grads.iter_mut().zip(params) {
            g.resize(v.len(), 0.0);
        }
        let sb = &mut self.step;
        let (g_model, g_enc) = grads.split_at_mut(n_model);
        let (g_actor, rest) = g_model.split_at_mut(n_actor);
        if gaussian {
            rest[0].copy_from_slice(d_log_std);
        }
        // The MLPs read the encoder's output when there is one; they then also return the
        // loss gradient with respect to it.
        let d_net = self.encoder.as_ref().map(SlotEncoder::d_output);
        let x_net: &[f32] = match d_net {
            Some(d) => &self.ws_enc.y[..b * d],
            None => obs,
        };
        let d_x_actor = sized(&mut sb.d_enc, d_net.map(|d| b * d));
        let d_x_critic = sized(
            &mut sb.d_enc_critic,
            d_net.filter(|_| self.critic.is_some()).map(|d| b * d),
        );
        match &self.critic {
            // Shared trunk: the policy's and the value's output gradients side by side, one
            // backward pass, so both reach the trunk.
            None => {
                let d_out = &mut sb.d_out;
                d_out.resize(b * (p + 1), 0.0);
                for ((row, d_pol), d_v) in d_out[..b * (p + 1)]
                    .chunks_exact_mut(p + 1)
                    .zip(d_pol.chunks_exact(p))
                    .zip(d_values)
                {
                    row[..p].copy_from_slice(d_pol);
                    row[p] = *d_v;
                }
                self.actor.backward(
                    &params[..n_actor],
                    x_net,
                    b,
                    &mut self.ws_actor,
                    &d_out[..b * (p + 1)],
                    g_actor,
                    d_x_actor,
                );
            }
            Some(critic) => {
                self.actor.backward(
                    &params[..n_actor],
                    x_net,
                    b,
                    &mut self.ws_actor,
                    d_pol,
                    g_actor,
                    d_x_actor,
                );
                let has_critic_dx = d_x_critic.is_some();
                critic.backward(
                    &params[c0..n_model],
                    x_net,
                    b,
                    &mut self.ws_critic,
                    d_values,
                    &mut rest[usize::from(gaussian)..],
                    d_x_critic,
                );
                if has_critic_dx {
                    for (a, c) in sb.d_enc.iter_mut().zip(&sb.d_enc_critic) {
                        *a += c;
                    }
                }
            }
        }
        if let Some(enc) = &self.encoder {
            enc.backward(&params[n_model..], b, &mut self.ws_enc, &sb.d_enc, g_enc);
        }
    }
}

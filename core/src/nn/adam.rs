//! Adam on flat host parameters, with global gradient-norm clipping.
//!
//! One fused loop per parameter vector; the state is plain arrays so checkpoints are exact.
//! Defaults follow PyTorch's `torch.optim.Adam` (betas 0.9 / 0.999, eps 1e-8), which rl_games uses.

use super::params::{FlatParams, global_norm};
use crate::dist::GradSync;
use rayon::prelude::*;

/// Parameters per parallel block of [`Adam::step`].
const ADAM_BLOCK: usize = 16_384;

/// One block of [`Adam::step`]: parameters, gradients, first and second moments.
type AdamBlock<'a> = (((&'a mut [f32], &'a [f32]), &'a mut [f32]), &'a mut [f32]);
use serde::{Deserialize, Serialize};

/// Adam hyperparameters.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Adam {
    /// First-moment decay.
    pub beta1: f32,
    /// Second-moment decay.
    pub beta2: f32,
    /// Denominator epsilon.
    pub eps: f32,
    /// Clip the global gradient norm to this value (`<= 0` disables clipping).
    pub max_grad_norm: f32,
    /// Where the gradients are averaged over the ranks of a distributed run before each step
    /// (none in one process; see [`crate::dist`]).
    #[serde(skip)]
    pub sync: GradSync,
}

impl Default for Adam {
    fn default() -> Self {
        Self {
            beta1: 0.9,
            beta2: 0.999,
            eps: 1e-8,
            max_grad_norm: 0.0,
            sync: GradSync::default(),
        }
    }
}

/// Adam's moment estimates and step count.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct AdamState {
    /// First moments, per parameter vector.
    pub m: FlatParams,
    /// Second moments, per parameter vector.
    pub v: FlatParams,
    /// Steps taken.
    pub step: u64,
}

impl Adam {
    /// Applies one step to `params` with `grads` (averaged over the ranks first, in a
    /// distributed run) at learning rate `lr`; returns the gradient norm before clipping.
    pub fn step(
        &self,
        state: &mut AdamState,
        params: &mut FlatParams,
        grads: &FlatParams,
        lr: f32,
    ) -> f32 {
        let averaged = self.sync.mean(grads);
        let grads = averaged.as_ref().unwrap_or(grads);
        if state.m.len() != params.len() {
            state.m = params.iter().map(|p| vec![0.0; p.len()]).collect();
            state.v = state.m.clone();
            state.step = 0;
        }
        let norm = global_norm(grads);
        let scale = if self.max_grad_norm > 0.0 && norm > self.max_grad_norm {
            self.max_grad_norm / (norm + 1e-6)
        } else {
            1.0
        };
        state.step += 1;
        let t = state.step as i32;
        let bc1 = 1.0 - self.beta1.powi(t);
        let bc2 = 1.0 - self.beta2.powi(t);
        let step_size = lr / bc1;
        let bc2_sqrt = bc2.sqrt();
        let (beta1, beta2, eps) = (self.beta1, self.beta2, self.eps);
        // Elementwise, so the blocks on rayon's pool give the same bits as one loop.
        let update = |(((p, g), m), v): AdamBlock<'_>| {
            for (((p, g), m), v) in p.iter_mut().zip(g).zip(m.iter_mut()).zip(v.iter_mut()) {
                let g = g * scale;
                *m = beta1 * *m + (1.0 - beta1) * g;
                *v = beta2 * *v + (1.0 - beta2) * g * g;
                *p -= step_size * *m / (v.sqrt() / bc2_sqrt + eps);
            }
        };
        for (((p, g), m), v) in params
            .iter_mut()
            .zip(grads)
            .zip(state.m.iter_mut())
            .zip(state.v.iter_mut())
        {
            assert!(
                g.len() == p.len() && m.len() == p.len() && v.len() == p.len(),
                "Adam: a gradient or moment differs in length from its parameter"
            );
            if p.len() <= ADAM_BLOCK {
                update((((p, g), m), v));
            } else {
                p.par_chunks_mut(ADAM_BLOCK)
                    .zip(g.par_chunks(ADAM_BLOCK))
                    .zip(m.par_chunks_mut(ADAM_BLOCK))
                    .zip(v.par_chunks_mut(ADAM_BLOCK))
                    .for_each(update);
            }
        }
        norm
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn first_step_moves_by_lr_and_clipping_scales() {
        let adam = Adam::default();
        let mut st = AdamState::default();
        let mut p = vec![vec![1.0, -1.0]];
        let norm = adam.step(&mut st, &mut p, &vec![vec![3.0, -4.0]], 0.1);
        assert!((norm - 5.0).abs() < 1e-6);
        // Adam's first step is lr * sign(g).
        assert!((p[0][0] - 0.9).abs() < 1e-5 && (p[0][1] + 0.9).abs() < 1e-5);
        let clip = Adam {
            max_grad_norm: 1.0,
            ..Adam::default()
        };
        let mut st2 = AdamState::default();
        let mut q = vec![vec![0.0]];
        clip.step(&mut st2, &mut q, &vec![vec![10.0]], 0.1);
        assert!((q[0][0] + 0.1).abs() < 1e-4, "{}", q[0][0]);
    }
}

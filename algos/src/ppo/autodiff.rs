//! PPO's autodiff kernel (`ppo.kernel = "autodiff"`): the minibatch step of [`Ppo`] with the
//! loss written as burn tensor operations and differentiated by burn, the reference the fused
//! kernel is tested against.

use super::{Minibatch, MinibatchStats, Ppo};
use crate::pieces::{approx_kl, bounds_loss, clip_fraction, clipped_surrogate, value_loss};
use crate::scaffold::{host1, host2, scalar, tensor1, tensor2};
use zoo_core::ZooError;
use zoo_core::algo::scaffold::non_finite;
use zoo_core::buffer::all_finite;
use zoo_core::burn::tensor::Tensor;
use zoo_core::nn::{ActionDist, grads_of, load_params};

impl Ppo {
    /// The autodiff kernel's minibatch step: the loss as burn tensors, its gradient by burn's
    /// autodiff (the reference the fused kernel is tested against).
    pub(super) fn update_minibatch_autodiff(
        &mut self,
        batch: &Minibatch,
        iteration: u64,
    ) -> zoo_core::error::Result<MinibatchStats> {
        let cfg = &self.cfg;
        let clip = cfg.clip as f32;
        let dev = &self.device;
        let obs = tensor2(batch.obs.clone(), self.obs_dim, dev);
        let acts = tensor2(batch.actions.clone(), self.act_dim, dev);
        let old_logp = tensor1(batch.old_log_probs.clone(), dev);
        let advantages = tensor1(batch.advantages.clone(), dev);
        let returns = tensor1(batch.returns.clone(), dev);
        let old_v = tensor1(batch.old_values.clone(), dev);

        // One trunk pass for both when shared: both losses' gradients then reach the trunk.
        let (dist, values) = self.model.dist_values(obs);
        let logp = dist.log_prob(acts);
        let log_ratio = logp - old_logp;
        let ratio = log_ratio.clone().exp();
        let pg_loss = clipped_surrogate(ratio, advantages, clip).mean();
        let v_loss = value_loss(values, old_v, returns, cfg.clip_value.then_some(clip)).mean();
        let entropy = dist.entropy().mean();
        let b_loss = match (dist.mean(), self.discrete) {
            (Some(m), false) if cfg.bounds_loss_coef != 0.0 => {
                bounds_loss(m.clone(), cfg.bound as f32).mean()
            }
            _ => Tensor::<1>::zeros([1], dev),
        };
        let loss = pg_loss.clone() + v_loss.clone().mul_scalar(cfg.value_loss_weight)
            - entropy.clone().mul_scalar(cfg.entropy_coef)
            + b_loss.clone().mul_scalar(cfg.bounds_loss_coef);
        if !scalar(loss.clone().detach()).is_finite() {
            return Err(non_finite("loss/total", iteration));
        }
        let out_host = host2(
            match &dist {
                ActionDist::Gaussian { mean, .. } => mean.clone(),
                ActionDist::Categorical { log_probs } => log_probs.clone(),
            }
            .detach()
            .inner(),
        );
        let kl = batch.kl(
            cfg.kl_estimator,
            &out_host,
            (!self.discrete).then(|| self.params[self.fused.n_actor].as_slice()),
            &host1(log_ratio.clone().detach().inner()),
        );
        let grads = loss.backward();
        let g = grads_of(&self.model, &grads);
        if !g.iter().all(|v| all_finite(v)) {
            return Err(non_finite("gradient", iteration));
        }
        let grad_norm = self
            .adam
            .step(&mut self.adam_state, &mut self.params, &g, self.lr as f32);
        let model = std::mem::replace(&mut self.model, self.infer.clone());
        self.model = load_params(model, &self.params).map_err(ZooError::Other)?;
        let lr_host = host1(log_ratio.detach().inner());
        Ok(MinibatchStats {
            policy_loss: scalar(pg_loss.detach()),
            value_loss: scalar(v_loss.detach()),
            entropy: scalar(entropy.detach()),
            bounds_loss: scalar(b_loss.detach()),
            kl,
            approx_kl: approx_kl(&lr_host),
            clip_fraction: clip_fraction(&lr_host, clip),
            grad_norm: f64::from(grad_norm),
        })
    }
}

//! Shared PPO pieces: clipped surrogate, clipped value loss, bounds loss, adaptive-KL learning rate.
//!
//! The losses follow rl_games (`common_losses.py`, `a2c_continuous.py`), which the reference
//! implementation of the catch task trains with; the adaptive schedule is rl_games'
//! `AdaptiveScheduler` (MISSION.md §11).

use burn::tensor::{Tensor, activation};
use serde::{Deserialize, Serialize};
use zoo_core::burn;

/// The clipped surrogate objective as a loss, per sample `[batch]`:
/// `max(-A·r, -A·clip(r, 1-ε, 1+ε))`.
#[must_use]
pub fn clipped_surrogate(ratio: Tensor<1>, advantages: Tensor<1>, clip: f32) -> Tensor<1> {
    let unclipped = advantages.clone().neg() * ratio.clone();
    let clipped = advantages.neg() * ratio.clamp(1.0 - clip, 1.0 + clip);
    unclipped.max_pair(clipped)
}

/// The value loss per sample, `[batch]`: `(v - R)²`, or with clipping
/// `max((v - R)², (v_old + clip(v - v_old, -ε, ε) - R)²)`.
#[must_use]
pub fn value_loss(
    values: Tensor<1>,
    old_values: Tensor<1>,
    returns: Tensor<1>,
    clip: Option<f32>,
) -> Tensor<1> {
    let plain = (values.clone() - returns.clone()).square();
    match clip {
        None => plain,
        Some(c) => {
            let clipped = old_values.clone() + (values - old_values).clamp(-c, c);
            plain.max_pair((clipped - returns).square())
        }
    }
}

/// rl_games' bounds loss on a Gaussian mean `[batch, dim]`: the squared excess beyond `±bound`,
/// summed over dims, per sample `[batch]`.
#[must_use]
pub fn bounds_loss(mean: Tensor<2>, bound: f32) -> Tensor<1> {
    let high = activation::relu(mean.clone().sub_scalar(bound)).square();
    let low = activation::relu(mean.neg().sub_scalar(bound)).square();
    (high + low).sum_dim(1).squeeze_dim::<1>(1)
}

/// How the learning rate evolves.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum LrSchedule {
    /// rl_games' adaptive-KL rule (see [`adaptive_lr`]).
    Adaptive,
    /// Linear decay to 0 over the run's env-step budget (SB3's `lin_` schedules).
    Linear,
    /// Fixed.
    Constant,
}

/// rl_games' adaptive-KL step: divide by 1.5 if `kl > 2·threshold`, multiply by 1.5 if
/// `kl < threshold / 2`, clamped to `[min, max]`.
#[must_use]
pub fn adaptive_lr(lr: f64, kl: f64, threshold: f64, min: f64, max: f64) -> f64 {
    let lr = if kl > 2.0 * threshold {
        lr / 1.5
    } else if kl < 0.5 * threshold {
        lr * 1.5
    } else {
        lr
    };
    lr.clamp(min, max)
}

/// The k3 estimator of KL(old || new) from log-ratios `log(π_new/π_old)`: mean of `(r - 1) - log r`
/// (Schulman; CleanRL's `approx_kl`). Non-negative for every sample.
#[must_use]
pub fn approx_kl(log_ratios: &[f32]) -> f64 {
    if log_ratios.is_empty() {
        return 0.0;
    }
    log_ratios
        .iter()
        .map(|l| f64::from(*l).exp_m1() - f64::from(*l))
        .sum::<f64>()
        / log_ratios.len() as f64
}

/// Fraction of samples whose ratio lies outside `[1-ε, 1+ε]`.
#[must_use]
pub fn clip_fraction(log_ratios: &[f32], clip: f32) -> f64 {
    if log_ratios.is_empty() {
        return 0.0;
    }
    log_ratios
        .iter()
        .filter(|l| (l.exp() - 1.0).abs() > clip)
        .count() as f64
        / log_ratios.len() as f64
}

/// Explained variance `1 - Var(R - V) / Var(R)` (NaN when `Var(R) = 0`).
#[must_use]
pub fn explained_variance(values: &[f32], returns: &[f32]) -> f64 {
    let n = returns.len() as f64;
    let mean = |x: &mut dyn Iterator<Item = f64>| x.sum::<f64>() / n;
    let mr = mean(&mut returns.iter().map(|r| f64::from(*r)));
    let vr = mean(&mut returns.iter().map(|r| (f64::from(*r) - mr).powi(2)));
    let diff: Vec<f64> = returns
        .iter()
        .zip(values)
        .map(|(r, v)| f64::from(*r) - f64::from(*v))
        .collect();
    let md = diff.iter().sum::<f64>() / n;
    let vd = diff.iter().map(|d| (d - md).powi(2)).sum::<f64>() / n;
    if vr == 0.0 { f64::NAN } else { 1.0 - vd / vr }
}

#[cfg(test)]
mod tests {
    use super::*;
    use burn::tensor::{Device, TensorData};

    fn t(v: &[f32]) -> Tensor<1> {
        Tensor::from_data(TensorData::new(v.to_vec(), [v.len()]), &Device::flex())
    }

    fn host(x: Tensor<1>) -> Vec<f32> {
        x.into_data().try_to_vec::<f32>().unwrap()
    }

    #[test]
    fn surrogate_clips_only_in_the_improving_direction() {
        // A > 0: ratio 1.5 is clipped to 1.2 -> loss -1.2; ratio 0.5 keeps -0.5 (pessimistic max).
        // A < 0: ratio 1.5 keeps 1.5; ratio 0.5 is clipped to 0.8 -> 0.8.
        let l = host(clipped_surrogate(
            t(&[1.5, 0.5, 1.5, 0.5]),
            t(&[1.0, 1.0, -1.0, -1.0]),
            0.2,
        ));
        let want = [-1.2, -0.5, 1.5, 0.8];
        for (a, b) in l.iter().zip(want) {
            assert!((a - b).abs() < 1e-6, "{l:?}");
        }
    }

    #[test]
    fn value_clipping_takes_the_pessimistic_loss() {
        // v moved from 0 to 1 with return 1: unclipped loss 0, clipped (0.2 - 1)^2 = 0.64.
        let l = host(value_loss(t(&[1.0]), t(&[0.0]), t(&[1.0]), Some(0.2)));
        assert!((l[0] - 0.64).abs() < 1e-6);
        let l = host(value_loss(t(&[1.0]), t(&[0.0]), t(&[1.0]), None));
        assert_eq!(l[0], 0.0);
    }

    #[test]
    fn bounds_loss_penalises_only_beyond_the_bound() {
        let m = Tensor::<2>::from_data(
            TensorData::new(vec![1.0, 1.6, -2.1, 0.0], [2, 2]),
            &Device::flex(),
        );
        let l = host(bounds_loss(m, 1.1));
        assert!(
            (l[0] - 0.25).abs() < 1e-5 && (l[1] - 1.0).abs() < 1e-5,
            "{l:?}"
        );
    }

    #[test]
    fn kl_schedule_steps() {
        let th = 0.008;
        assert!((adaptive_lr(1e-3, 0.02, th, 1e-6, 1e-2) - 1e-3 / 1.5).abs() < 1e-12);
        assert!((adaptive_lr(1e-3, 0.001, th, 1e-6, 1e-2) - 1.5e-3).abs() < 1e-12);
        assert_eq!(adaptive_lr(1e-3, 0.008, th, 1e-6, 1e-2), 1e-3);
        assert_eq!(adaptive_lr(9e-3, 0.0, th, 1e-6, 1e-2), 1e-2);
        assert_eq!(adaptive_lr(1.2e-6, 1.0, th, 1e-6, 1e-2), 1e-6);
    }

    #[test]
    fn kl_and_clipfrac() {
        assert_eq!(approx_kl(&[0.0, 0.0]), 0.0);
        assert!(approx_kl(&[0.1, -0.1]) > 0.0);
        assert_eq!(clip_fraction(&[0.0, 0.5, -0.5, 0.1], 0.2), 0.5);
        assert!((explained_variance(&[1.0, 2.0, 3.0], &[1.0, 2.0, 3.0]) - 1.0).abs() < 1e-12);
    }
}

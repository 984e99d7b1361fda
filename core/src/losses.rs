//! Shared PPO pieces: clipped surrogate, clipped value loss, bounds loss, adaptive-KL learning rate.
//!
//! The losses follow rl_games (`common_losses.py`, `a2c_continuous.py`), which the reference
//! implementation of the catch task trains with; the adaptive schedule is rl_games'
//! `AdaptiveScheduler` (MISSION.md §11).

use burn::tensor::{Tensor, activation};
use serde::{Deserialize, Serialize};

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

impl LrSchedule {
    /// The schedule's base rate that makes the live rate equal `live` after `env_steps` of a
    /// `total_steps` budget (a linear decay divides by the fraction left; the others are the
    /// live rate itself). Used when a learning rate is set mid-run (PBT).
    #[must_use]
    pub fn base_for(self, live: f64, env_steps: u64, total_steps: u64) -> f64 {
        let left = 1.0 - (env_steps as f64 / total_steps.max(1) as f64).min(1.0);
        if self == LrSchedule::Linear && left > 0.0 {
            live / left
        } else {
            live
        }
    }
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

/// Which KL between the rollout policy and the current one the adaptive-KL schedule steps on.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum KlEstimator {
    /// The exact KL(current || rollout) per sample from the two policies' outputs, batch mean
    /// ([`policy_kl`]): what rl_games' schedule uses.
    Analytic,
    /// The k3 sample estimator of KL(rollout || current) from log-ratios ([`approx_kl`], CleanRL).
    K3,
}

/// KL(p0 || p1) of two diagonal Gaussians from their means and log-stds, summed over dims:
/// `Σ_j log(σ1/σ0) + (σ0² + (μ1 - μ0)²) / (2 σ1²) - 1/2`.
#[must_use]
pub fn gaussian_kl(mu0: &[f32], log_std0: &[f32], mu1: &[f32], log_std1: &[f32]) -> f64 {
    let mut kl = 0.0;
    for j in 0..mu0.len() {
        let (l0, l1) = (f64::from(log_std0[j]), f64::from(log_std1[j]));
        let d = f64::from(mu1[j]) - f64::from(mu0[j]);
        kl += l1 - l0 + ((2.0 * l0).exp() + d * d) / (2.0 * (2.0 * l1).exp()) - 0.5;
    }
    kl
}

/// KL(p0 || p1) of two categoricals from their logits (or log-probabilities):
/// `Σ_k p0_k (log p0_k - log p1_k)`.
#[must_use]
pub fn categorical_kl(logits0: &[f32], logits1: &[f32]) -> f64 {
    let lse = |l: &[f32]| {
        let m = l
            .iter()
            .fold(f64::NEG_INFINITY, |a, &b| a.max(f64::from(b)));
        m + l
            .iter()
            .map(|&x| (f64::from(x) - m).exp())
            .sum::<f64>()
            .ln()
    };
    let (z0, z1) = (lse(logits0), lse(logits1));
    logits0
        .iter()
        .zip(logits1)
        .map(|(&a, &b)| {
            let lp0 = f64::from(a) - z0;
            lp0.exp() * (lp0 - (f64::from(b) - z1))
        })
        .sum()
}

/// Batch mean of the exact KL(current || rollout) between two policies given by their outputs
/// `[n][p]` (Gaussian means with state-independent log-stds when given, else categorical logits).
/// The order is rl_games': its adaptive schedule steps on
/// `policy_kl(mu, sigma, old_mu, old_sigma)` (`torch_ext.py`, called in `a2c_continuous.py`),
/// which is `KL(p0 || p1)` with `p0` the current policy.
#[must_use]
pub fn policy_kl(
    current: &[f32],
    current_log_std: Option<&[f32]>,
    rollout: &[f32],
    rollout_log_std: Option<&[f32]>,
    p: usize,
) -> f64 {
    let n = current.len() / p.max(1);
    if n == 0 {
        return 0.0;
    }
    let rows = current.chunks_exact(p).zip(rollout.chunks_exact(p));
    let sum: f64 = match (current_log_std, rollout_log_std) {
        (Some(l0), Some(l1)) => {
            // The log-stds are state-independent, so their terms of `gaussian_kl` are formed once
            // (per action dimension: the constant part, and the weight of the squared mean gap).
            let terms: Vec<(f64, f64)> = l0
                .iter()
                .zip(l1)
                .map(|(&a, &b)| {
                    let (a, b) = (f64::from(a), f64::from(b));
                    let inv = 1.0 / (2.0 * (2.0 * b).exp());
                    (b - a + (2.0 * a).exp() * inv - 0.5, inv)
                })
                .collect();
            rows.map(|(m0, m1)| {
                m0.iter()
                    .zip(m1)
                    .zip(&terms)
                    .map(|((&a, &b), &(c, inv))| {
                        let d = f64::from(b) - f64::from(a);
                        c + d * d * inv
                    })
                    .sum::<f64>()
            })
            .sum()
        }
        _ => rows.map(|(a, b)| categorical_kl(a, b)).sum(),
    };
    sum / n as f64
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
        Tensor::from_data(TensorData::new(v.to_vec(), [v.len()]), &Device::default())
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
            &Device::default(),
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

    /// The closed forms against numbers worked out by hand.
    #[test]
    fn analytic_kl_by_hand() {
        // N(0, 1) vs N(1, 2²): KL(p0||p1) = ln 2 + (1 + 1)/(2·4) - 1/2 = 0.443147;
        // KL(p1||p0) = ln(1/2) + (4 + 1)/2 - 1/2 = 1.306853.
        let ln2 = std::f32::consts::LN_2;
        let k01 = gaussian_kl(&[0.0], &[0.0], &[1.0], &[ln2]);
        let k10 = gaussian_kl(&[1.0], &[ln2], &[0.0], &[0.0]);
        assert!((k01 - 0.443_147).abs() < 1e-6, "{k01}");
        assert!((k10 - 1.306_853).abs() < 1e-6, "{k10}");
        // Dims add: the second dim, N(2, 1) vs N(1.5, 1), adds 0.5²/2 = 0.125.
        let k = gaussian_kl(&[0.0, 2.0], &[0.0, 0.0], &[1.0, 1.5], &[ln2, 0.0]);
        assert!((k - 0.568_147).abs() < 1e-6, "{k}");
        assert_eq!(gaussian_kl(&[0.3], &[-0.2], &[0.3], &[-0.2]), 0.0);
        // (1/2, 1/2) vs (1/4, 3/4): 0.5 ln 2 + 0.5 ln(2/3) = 0.143841; logits up to a constant.
        let k = categorical_kl(&[0.0, 0.0], &[0.25f32.ln() + 3.0, 0.75f32.ln() + 3.0]);
        assert!((k - 0.143_841).abs() < 1e-6, "{k}");
        // The batch mean, current policy first, log-stds 0 and ln 2 for every row: the row
        // N(0, 1) vs N(1, 2²) gives 0.443147, the row N(0.3, 1) vs N(0.3, 2²) gives
        // ln 2 + 1/8 - 1/2 = 0.318147; mean 0.380647.
        let kl = policy_kl(&[0.0, 0.3], Some(&[0.0]), &[1.0, 0.3], Some(&[ln2]), 1);
        assert!((kl - 0.380_647).abs() < 1e-6, "{kl}");
        let kl = policy_kl(&[0.0, 0.0], None, &[0.25f32.ln(), 0.75f32.ln()], None, 2);
        assert!((kl - 0.143_841).abs() < 1e-6, "{kl}");
    }

    #[test]
    fn kl_and_clipfrac() {
        assert_eq!(approx_kl(&[0.0, 0.0]), 0.0);
        assert!(approx_kl(&[0.1, -0.1]) > 0.0);
        assert_eq!(clip_fraction(&[0.0, 0.5, -0.5, 0.1], 0.2), 0.5);
        assert!((explained_variance(&[1.0, 2.0, 3.0], &[1.0, 2.0, 3.0]) - 1.0).abs() < 1e-12);
    }
}

/// The settings of the policy part of a PPO-family loss.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PolicyLoss {
    /// Ratio clip epsilon.
    pub clip: f32,
    /// Entropy bonus weight.
    pub entropy_coef: f32,
    /// Bounds-loss weight on Gaussian means beyond `±bound`.
    pub bounds_coef: f32,
    /// Bound of the bounds loss.
    pub bound: f32,
}

/// One minibatch for the policy loss, host buffers `[sample][dim]`.
#[derive(Clone, Copy, Debug)]
pub struct PolicySamples<'a> {
    /// Actions taken (indices stored as `f32` for categorical policies).
    pub actions: &'a [f32],
    /// Their log-probabilities under the rollout policy.
    pub old_log_probs: &'a [f32],
    /// Advantages.
    pub advantages: &'a [f32],
    /// Per-sample weights of the surrogate (HAPPO's factor `M`); `None` means 1.
    pub weights: Option<&'a [f32]>,
}

/// The policy loss's value and its gradients with respect to the network outputs.
#[derive(Clone, Debug, Default)]
pub struct PolicyGrads {
    /// dL/d(outputs) `[sample][param_dim]` (Gaussian means or logits), averaged over the batch.
    pub d_out: Vec<f32>,
    /// dL/d(log-std) `[act_dim]` (empty for categorical policies).
    pub d_log_std: Vec<f32>,
    /// `log(π_new / π_old)` per sample.
    pub log_ratios: Vec<f32>,
    /// Clipped surrogate loss (weighted), batch mean.
    pub policy_loss: f64,
    /// Mean entropy, nats.
    pub entropy: f64,
    /// Bounds loss, batch mean.
    pub bounds_loss: f64,
}

/// Log-probabilities of `actions` under outputs `out` (`[n][p]`): a diagonal Gaussian with
/// `log_std` when given, else a categorical over logits. Also returns each sample's entropy.
fn log_prob_entropy(
    mu: &[f32],
    log_std: Option<(&[f32], &[f32], f32)>,
    action: &[f32],
    probs: &mut [f32],
) -> (f32, f32) {
    match log_std {
        Some((_, inv_var, norm)) => {
            let quad: f32 = mu
                .iter()
                .zip(action)
                .zip(inv_var)
                .map(|((m, a), iv)| (a - m) * (a - m) * iv)
                .sum();
            (-0.5 * quad - norm, norm + 0.5 * mu.len() as f32)
        }
        None => {
            let m = mu.iter().cloned().fold(f32::NEG_INFINITY, f32::max);
            let lse = m + mu.iter().map(|l| (l - m).exp()).sum::<f32>().ln();
            let mut h = 0.0;
            for (p, l) in probs.iter_mut().zip(mu) {
                *p = (l - lse).exp();
                h -= *p * (l - lse);
            }
            (mu[action[0] as usize] - lse, h)
        }
    }
}

fn gaussian_consts(log_std: &[f32]) -> (Vec<f32>, f32) {
    let inv_var = log_std.iter().map(|l| (-2.0 * l).exp()).collect();
    (
        inv_var,
        log_std.iter().sum::<f32>() + log_std.len() as f32 * 0.918_938_5,
    )
}

/// Log-probabilities of `actions` (`[n][act_dim]`) under outputs `out` (`[n][p]`).
#[must_use]
pub fn log_probs(out: &[f32], log_std: Option<&[f32]>, p: usize, actions: &[f32]) -> Vec<f32> {
    let n = out.len() / p.max(1);
    let ad = actions.len() / n.max(1);
    let consts = log_std.map(gaussian_consts);
    let mut probs = vec![0.0; p];
    (0..n)
        .map(|i| {
            let g = consts
                .as_ref()
                .zip(log_std)
                .map(|((iv, norm), ls)| (ls, iv.as_slice(), *norm));
            log_prob_entropy(
                &out[i * p..(i + 1) * p],
                g,
                &actions[i * ad..(i + 1) * ad],
                &mut probs,
            )
            .0
        })
        .collect()
}

/// The (weighted) clipped surrogate with entropy bonus and bounds loss, and its gradient, by hand:
/// per sample `w · max(-A r, -A clip(r))` (the clipped branch, where it is the larger, is flat in
/// `r`), `d r / d log π = r`, then the Gaussian or categorical log-probability's derivatives.
#[must_use]
pub fn policy_loss_grads(
    out: &[f32],
    log_std: Option<&[f32]>,
    p: usize,
    s: &PolicySamples<'_>,
    cfg: &PolicyLoss,
) -> PolicyGrads {
    let n = s.old_log_probs.len();
    let ad = s.actions.len() / n.max(1);
    let inv_b = 1.0 / n.max(1) as f32;
    let consts = log_std.map(gaussian_consts);
    let mut g = PolicyGrads {
        d_out: vec![0.0; n * p],
        d_log_std: vec![0.0; log_std.map_or(0, <[f32]>::len)],
        log_ratios: vec![0.0; n],
        ..PolicyGrads::default()
    };
    let mut probs = vec![0.0f32; p];
    let (clip, ec, bc, bound) = (cfg.clip, cfg.entropy_coef, cfg.bounds_coef, cfg.bound);
    for i in 0..n {
        let mu = &out[i * p..(i + 1) * p];
        let a = &s.actions[i * ad..(i + 1) * ad];
        let gauss = consts
            .as_ref()
            .zip(log_std)
            .map(|((iv, norm), ls)| (ls, iv.as_slice(), *norm));
        let (lp, entropy) = log_prob_entropy(mu, gauss, a, &mut probs);
        let log_ratio = lp - s.old_log_probs[i];
        g.log_ratios[i] = log_ratio;
        let ratio = log_ratio.exp();
        let (adv, w) = (s.advantages[i], s.weights.map_or(1.0, |w| w[i]));
        let unclipped = -adv * ratio;
        let clipped = -adv * ratio.clamp(1.0 - clip, 1.0 + clip);
        g.policy_loss += f64::from(w * unclipped.max(clipped));
        let g_lp = if clipped > unclipped {
            0.0
        } else {
            -w * adv * ratio * inv_b
        };
        g.entropy += f64::from(entropy);
        let dmu = &mut g.d_out[i * p..(i + 1) * p];
        match &consts {
            Some((inv_var, _)) => {
                for j in 0..p {
                    let diff = a[j] - mu[j];
                    dmu[j] = g_lp * diff * inv_var[j];
                    g.d_log_std[j] += g_lp * (diff * diff * inv_var[j] - 1.0);
                    if bc != 0.0 {
                        let hi = (mu[j] - bound).max(0.0);
                        let lo = (-mu[j] - bound).max(0.0);
                        g.bounds_loss += f64::from(hi * hi + lo * lo);
                        dmu[j] += bc * inv_b * 2.0 * (hi - lo);
                    }
                }
            }
            None => {
                let act = a[0] as usize;
                for k in 0..p {
                    // Policy term, plus -ec · dH/dlogit_k with dH/dlogit_k = -p_k (log p_k + H).
                    let lpk = probs[k].max(1e-38).ln();
                    dmu[k] = g_lp * (f32::from(k == act) - probs[k])
                        + ec * inv_b * probs[k] * (lpk + entropy);
                }
            }
        }
    }
    // Entropy of a state-independent Gaussian: d(mean H)/d log_std_j = 1.
    g.d_log_std.iter_mut().for_each(|d| *d -= ec);
    let nf = n.max(1) as f64;
    g.policy_loss /= nf;
    g.entropy /= nf;
    g.bounds_loss /= nf;
    g
}

/// The (optionally clipped) value loss, batch mean of `(v - R)²` or
/// `max((v - R)², (v_old + clip(v - v_old, ±ε) - R)²)`, and `coef · dL/dv` per sample.
#[must_use]
pub fn value_loss_grads(
    values: &[f32],
    old: &[f32],
    returns: &[f32],
    clip: Option<f32>,
    coef: f32,
) -> (Vec<f32>, f64) {
    let n = values.len();
    let inv_b = 1.0 / n.max(1) as f32;
    let mut d = vec![0.0; n];
    let mut loss = 0.0f64;
    for i in 0..n {
        let (v, o, r) = (values[i], old[i], returns[i]);
        let plain = (v - r).powi(2);
        let (l, dv) = match clip {
            Some(c) => {
                let delta = v - o;
                let vclip = o + delta.clamp(-c, c);
                let clipped = (vclip - r).powi(2);
                if clipped > plain {
                    (
                        clipped,
                        if delta.abs() < c {
                            2.0 * (vclip - r)
                        } else {
                            0.0
                        },
                    )
                } else {
                    (plain, 2.0 * (v - r))
                }
            }
            None => (plain, 2.0 * (v - r)),
        };
        loss += f64::from(l);
        d[i] = coef * dv * inv_b;
    }
    (d, loss / n.max(1) as f64)
}

//! Rollout storage helpers and generalised advantage estimation (GAE).
//!
//! Buffers are laid out `[t][env]` (time-major). `terminated` and `truncated` stay separate all the
//! way into GAE: a terminated step has no next value; a truncated step bootstraps from the value of
//! the observation the episode was cut on (`final_values`), and both stop the advantage trace.

/// Computes GAE advantages and returns (`returns = advantages + values`).
///
/// All slices are `[horizon][n_envs]`. `values[t]` is `V(s_t)`; `final_values[t]` is the value of the
/// observation the episode ended on, read only where `truncated[t]`; `last_values` (`[n_envs]`) is
/// `V(s_T)` for the observation after the last step.
#[allow(
    clippy::too_many_arguments,
    reason = "GAE's inputs are all distinct buffers"
)]
pub fn gae(
    n_envs: usize,
    rewards: &[f32],
    values: &[f32],
    terminated: &[bool],
    truncated: &[bool],
    final_values: &[f32],
    last_values: &[f32],
    gamma: f32,
    lambda: f32,
    advantages: &mut [f32],
    returns: &mut [f32],
) {
    let horizon = rewards.len() / n_envs;
    #[allow(clippy::needless_range_loop, reason = "e indexes a [t][env] layout")]
    for e in 0..n_envs {
        let mut carry = 0.0f32;
        for t in (0..horizon).rev() {
            let i = t * n_envs + e;
            let next_value = if terminated[i] {
                0.0
            } else if truncated[i] {
                final_values[i]
            } else if t + 1 < horizon {
                values[i + n_envs]
            } else {
                last_values[e]
            };
            let delta = rewards[i] + gamma * next_value - values[i];
            let cont = if terminated[i] || truncated[i] {
                0.0
            } else {
                1.0
            };
            carry = delta + gamma * lambda * cont * carry;
            advantages[i] = carry;
            returns[i] = carry + values[i];
        }
    }
}

/// Normalises `x` in place to mean 0 and standard deviation 1 (unbiased std, plus 1e-8).
pub fn normalize_in_place(x: &mut [f32]) {
    let n = x.len();
    if n < 2 {
        return;
    }
    let mean = x.iter().map(|v| f64::from(*v)).sum::<f64>() / n as f64;
    let var = x
        .iter()
        .map(|v| (f64::from(*v) - mean).powi(2))
        .sum::<f64>()
        / (n - 1) as f64;
    let inv = 1.0 / (var.sqrt() + 1e-8);
    for v in x.iter_mut() {
        *v = ((f64::from(*v) - mean) * inv) as f32;
    }
}

/// Whether every value is finite.
#[must_use]
pub fn all_finite(x: &[f32]) -> bool {
    x.iter().all(|v| v.is_finite())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// One env, four steps: an episode truncated at t = 1, then a terminal at t = 3.
    #[test]
    fn gae_by_hand_with_truncation_and_termination() {
        let (g, l) = (0.9f32, 0.5f32);
        let r = [1.0, 2.0, 3.0, 4.0];
        let v = [0.5, 1.0, 1.5, 2.0];
        let term = [false, false, false, true];
        let trunc = [false, true, false, false];
        let fin = [0.0, 10.0, 0.0, 0.0];
        let last = [100.0];
        let (mut adv, mut ret) = ([0.0; 4], [0.0; 4]);
        gae(
            1, &r, &v, &term, &trunc, &fin, &last, g, l, &mut adv, &mut ret,
        );
        // t = 3: terminal, no bootstrap: delta = 4 - 2 = 2.
        let a3 = 2.0;
        // t = 2: delta = 3 + 0.9 * 2.0 - 1.5 = 3.3; trace continues: 3.3 + 0.45 * 2 = 4.2.
        let a2 = 3.3 + 0.45 * a3;
        // t = 1: truncated, bootstrap from the final obs' value 10: 2 + 9 - 1 = 10; trace stops.
        let a1 = 10.0;
        // t = 0: delta = 1 + 0.9 * 1.0 - 0.5 = 1.4; plus 0.45 * a1.
        let a0 = 1.4 + 0.45 * a1;
        for (got, want) in adv.iter().zip([a0, a1, a2, a3]) {
            assert!((got - want).abs() < 1e-5, "{adv:?}");
        }
        for i in 0..4 {
            assert!((ret[i] - (adv[i] + v[i])).abs() < 1e-6);
        }
    }

    #[test]
    fn gae_bootstraps_from_last_values_and_keeps_envs_apart() {
        // Two envs, one step each, laid out [t][env].
        let (mut adv, mut ret) = ([0.0; 2], [0.0; 2]);
        gae(
            2,
            &[1.0, 1.0],
            &[0.0, 0.0],
            &[false, true],
            &[false, false],
            &[0.0, 0.0],
            &[5.0, 5.0],
            0.5,
            1.0,
            &mut adv,
            &mut ret,
        );
        assert_eq!(adv, [3.5, 1.0]);
    }

    #[test]
    fn normalization() {
        let mut x = [1.0, 2.0, 3.0, 4.0];
        normalize_in_place(&mut x);
        assert!(x.iter().sum::<f32>().abs() < 1e-6);
        let var = x.iter().map(|v| v * v).sum::<f32>() / 3.0;
        assert!((var - 1.0).abs() < 1e-5);
    }
}

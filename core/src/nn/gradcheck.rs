//! Gradient checks for hand-derived backward passes: read the gradient back from one optimiser
//! step, then compare the loss's central difference along it with its squared norm.

use super::params::FlatParams;

/// The gradient that the first [`Adam::step`] from a fresh state took, read back from the
/// parameters before and after it, when that step ran with `eps = 1` and no gradient clipping:
/// each entry then moved by `lr · g / (|g| + 1)`, which this inverts. For checking hand-derived
/// backward passes against finite differences of the forward pass.
#[must_use]
pub fn first_step_gradient(before: &FlatParams, after: &FlatParams, lr: f32) -> FlatParams {
    after
        .iter()
        .zip(before)
        .map(|(t1, t0)| {
            t1.iter()
                .zip(t0)
                .map(|(x1, x0)| {
                    let r = (x0 - x1) / lr;
                    r / (1.0 - r.abs())
                })
                .collect()
        })
        .collect()
}

/// `params + by · direction` on the tensors `tensors` selects (by index), the others unchanged.
#[must_use]
pub fn step_along(
    params: &FlatParams,
    direction: &FlatParams,
    by: f64,
    tensors: impl Fn(usize) -> bool,
) -> FlatParams {
    params
        .iter()
        .zip(direction)
        .enumerate()
        .map(|(k, (p, d))| {
            if tensors(k) {
                p.iter().zip(d).map(|(x, v)| x + by as f32 * v).collect()
            } else {
                p.clone()
            }
        })
        .collect()
}

/// The squared L2 norm of the tensors of `g` that `tensors` selects (by index).
#[must_use]
pub fn squared_norm(g: &FlatParams, tensors: impl Fn(usize) -> bool) -> f64 {
    g.iter()
        .enumerate()
        .filter(|(k, _)| tensors(*k))
        .flat_map(|(_, v)| v)
        .map(|v| f64::from(*v).powi(2))
        .sum()
}

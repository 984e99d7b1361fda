//! Weight initialisation from zoo's own generators.

use crate::rng::Rng;
use rand::Rng as _;
use rand_distr::{Distribution, StandardNormal};
use serde::{Deserialize, Serialize};

/// How a linear layer's weights are initialised (biases start at zero for `Orthogonal`).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Init {
    /// Orthogonal rows/columns scaled by `gain` (CleanRL / SB3 style: sqrt(2) hidden, 0.01 policy
    /// head, 1.0 value head).
    Orthogonal,
    /// PyTorch's `nn.Linear` default: weight and bias ~ U(-1/sqrt(fan_in), 1/sqrt(fan_in))
    /// (what rl_games uses with `initializer: default`).
    TorchDefault,
}

/// A `[d_in, d_out]` weight matrix (row-major) and a bias of `d_out`.
pub(crate) fn linear_weights(
    init: Init,
    d_in: usize,
    d_out: usize,
    gain: f32,
    rng: &mut Rng,
) -> (Vec<f32>, Vec<f32>) {
    match init {
        Init::TorchDefault => {
            let k = 1.0 / (d_in as f32).sqrt();
            let w = (0..d_in * d_out).map(|_| rng.random_range(-k..k)).collect();
            let b = (0..d_out).map(|_| rng.random_range(-k..k)).collect();
            (w, b)
        }
        Init::Orthogonal => (orthogonal(d_in, d_out, gain, rng), vec![0.0; d_out]),
    }
}

/// A `rows x cols` matrix (row-major) with orthonormal rows or columns (whichever are fewer),
/// scaled by `gain`: modified Gram-Schmidt on a Gaussian matrix.
pub(crate) fn orthogonal(rows: usize, cols: usize, gain: f32, rng: &mut Rng) -> Vec<f32> {
    // Orthonormalise the `k = min(rows, cols)` vectors of length `n = max(rows, cols)`.
    let (k, n) = if rows < cols {
        (rows, cols)
    } else {
        (cols, rows)
    };
    let mut v: Vec<Vec<f64>> = (0..k)
        .map(|_| (0..n).map(|_| StandardNormal.sample(rng)).collect())
        .collect();
    for i in 0..k {
        for j in 0..i {
            let dot: f64 = v[i].iter().zip(&v[j]).map(|(a, b)| a * b).sum();
            let (head, tail) = v.split_at_mut(i);
            for (a, b) in tail[0].iter_mut().zip(&head[j]) {
                *a -= dot * b;
            }
        }
        let norm = v[i].iter().map(|a| a * a).sum::<f64>().sqrt().max(1e-12);
        v[i].iter_mut().for_each(|a| *a /= norm);
    }
    let mut out = vec![0.0f32; rows * cols];
    for r in 0..rows {
        for c in 0..cols {
            let x = if rows < cols { v[r][c] } else { v[c][r] };
            out[r * cols + c] = gain * x as f32;
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn orthogonal_columns_are_orthonormal() {
        let mut rng = Rng::seed_from_u64(0);
        let (r, c) = (16, 5);
        let m = orthogonal(r, c, 1.0, &mut rng);
        for a in 0..c {
            for b in 0..c {
                let dot: f32 = (0..r).map(|i| m[i * c + a] * m[i * c + b]).sum();
                let want = if a == b { 1.0 } else { 0.0 };
                assert!((dot - want).abs() < 1e-5, "({a},{b}) {dot}");
            }
        }
    }
}

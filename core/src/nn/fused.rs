//! A fused MLP forward and backward pass on host memory, on BLAS `sgemm`.
//!
//! burn's autodiff path ([`super::Mlp::forward`] + `backward()`) is the general, reference
//! implementation. This module computes exactly the same function and gradients for the MLPs zoo's
//! policies use, without an autodiff graph: one `sgemm` per matrix product (the system OpenBLAS
//! that the default backend links), bias + activation fused into one parallel pass, D2RL inputs
//! handled by splitting the weight instead of concatenating activations, and no gradient for the
//! network input. It reads and writes the parameters in the flat layout of
//! [`super::params_of`] for an [`super::Mlp`]: `[W0, b0, W1, b1, ..., W_head, b_head]`, each
//! weight row-major `[d_in, d_out]` (burn's `Linear` layout, `y = x W + b`). The tests check it
//! against burn's autodiff.

use super::adam::{Adam, AdamState};
use super::mlp::{Activation, MlpConfig};
use super::params::FlatParams;
use rayon::prelude::*;
use std::ffi::c_int;

const ROW_MAJOR: c_int = 101;
const NO_TRANS: c_int = 111;
const TRANS: c_int = 112;

unsafe extern "C" {
    fn cblas_sgemm(
        layout: c_int,
        trans_a: c_int,
        trans_b: c_int,
        m: c_int,
        n: c_int,
        k: c_int,
        alpha: f32,
        a: *const f32,
        lda: c_int,
        b: *const f32,
        ldb: c_int,
        beta: f32,
        c: *mut f32,
        ldc: c_int,
    );
}

/// Rows (or columns) of `C` per parallel block of [`gemm`]. Fixed, so the blocks, and with them
/// every bit of the result, do not depend on the thread count.
const GEMM_BLOCK: usize = 64;

/// One single-threaded `C = op(A) · op(B) + beta · C` on raw row-major operands with explicit
/// leading dimensions.
///
/// # Safety
/// `a`, `b` and `c` must address `op(A)` (`m x k`), `op(B)` (`k x n`) and `C` (`m x n`) with the
/// leading dimensions given, and no other thread may write what `c` addresses.
#[allow(clippy::too_many_arguments, reason = "the BLAS signature")]
unsafe fn sgemm_raw(
    ta: bool,
    tb: bool,
    (m, n, k): (usize, usize, usize),
    (a, lda): (*const f32, usize),
    (b, ldb): (*const f32, usize),
    beta: f32,
    (c, ldc): (*mut f32, usize),
) {
    // SAFETY: the caller's contract.
    unsafe {
        cblas_sgemm(
            ROW_MAJOR,
            if ta { TRANS } else { NO_TRANS },
            if tb { TRANS } else { NO_TRANS },
            m as c_int,
            n as c_int,
            k as c_int,
            1.0,
            a,
            lda as c_int,
            b,
            ldb as c_int,
            beta,
            c,
            ldc as c_int,
        );
    }
}

/// A raw pointer that may cross to rayon's threads (each block writes a disjoint part of `C`).
#[derive(Clone, Copy)]
struct SendPtr<T>(T);
// SAFETY: only used for disjoint blocks of one output matrix, read-only inputs.
unsafe impl<T> Send for SendPtr<T> {}
// SAFETY: as above.
unsafe impl<T> Sync for SendPtr<T> {}

/// `C = op(A) · op(B) + beta · C`, all row-major; `op(A)` is `m x k`, `op(B)` is `k x n`.
///
/// `C` is cut into blocks of [`GEMM_BLOCK`] rows (or columns, when it has more columns than rows)
/// and each block is one single-threaded `sgemm` on rayon's pool: the parallelism is rayon's, whose
/// idle workers sleep, rather than OpenBLAS's, whose workers spin after each call and so take a
/// core from the env steps that follow (the CLI runs OpenBLAS on one thread). Every element of `C`
/// is still one dot product over the whole `k`, so the blocking does not change the result.
#[allow(clippy::too_many_arguments, reason = "the BLAS signature")]
fn gemm(
    ta: bool,
    tb: bool,
    m: usize,
    n: usize,
    k: usize,
    a: &[f32],
    b: &[f32],
    beta: f32,
    c: &mut [f32],
) {
    let lda = if ta { m } else { k };
    let ldb = if tb { k } else { n };
    assert!(
        a.len() >= m * k && b.len() >= k * n && c.len() >= m * n,
        "gemm operand too small"
    );
    if m == 0 || n == 0 {
        return;
    }
    let (pa, pb, pc) = (
        SendPtr(a.as_ptr()),
        SendPtr(b.as_ptr()),
        SendPtr(c.as_mut_ptr()),
    );
    let by_rows = m >= n;
    let len = if by_rows { m } else { n };
    let blocks = len.div_ceil(GEMM_BLOCK);
    let block = |j: usize| {
        let (lo, hi) = (j * GEMM_BLOCK, ((j + 1) * GEMM_BLOCK).min(len));
        let (pa, pb, pc) = (pa, pb, pc);
        // SAFETY: the slices hold at least the m*k, k*n and m*n elements BLAS reads and writes
        // (checked above); block `j` offsets into them by whole rows or columns of op(A), op(B)
        // and C, within bounds, and the blocks of C are disjoint.
        unsafe {
            if by_rows {
                // Rows lo..hi of op(A): rows of A, or columns of A when transposed.
                let a0 = if ta { pa.0.add(lo) } else { pa.0.add(lo * lda) };
                sgemm_raw(
                    ta,
                    tb,
                    (hi - lo, n, k),
                    (a0, lda),
                    (pb.0, ldb),
                    beta,
                    (pc.0.add(lo * n), n),
                );
            } else {
                // Columns lo..hi of op(B): columns of B, or rows of B when transposed.
                let b0 = if tb { pb.0.add(lo * ldb) } else { pb.0.add(lo) };
                sgemm_raw(
                    ta,
                    tb,
                    (m, hi - lo, k),
                    (pa.0, lda),
                    (b0, ldb),
                    beta,
                    (pc.0.add(lo), n),
                );
            }
        }
    };
    if blocks == 1 {
        block(0);
    } else {
        (0..blocks).into_par_iter().for_each(block);
    }
}

/// `exp(x)` for `x <= 0` to about 2 ulp, branch-free so loops over it vectorise (Cody-Waite range
/// reduction `x = k ln2 + r`, degree-6 polynomial for `exp(r)`, `2^k` from the exponent bits).
#[inline]
fn exp_nonpositive(x: f32) -> f32 {
    // Round to nearest by the 1.5·2^23 shift, which (unlike `f32::round` without SSE4.1) is
    // plain adds and so vectorises.
    const SHIFT: f32 = 12_582_912.0;
    let x = x.max(-87.0);
    let k = (x * std::f32::consts::LOG2_E + SHIFT) - SHIFT;
    let r = x - k * 0.693_145_75 - k * 1.428_606_8e-6;
    let p = 1.0
        + r * (1.0
            + r * (0.5
                + r * (0.166_666_67
                    + r * (0.041_666_668 + r * (0.008_333_334 + r * 0.001_388_889)))));
    p * f32::from_bits(((k as i32 + 127) as u32) << 23)
}

/// Rows per parallel task in elementwise passes.
const ROWS_PER_TASK: usize = 256;

/// The shape of an MLP as the fused kernels see it.
#[derive(Clone, Debug, PartialEq)]
pub struct FusedMlp {
    /// Input features.
    pub d_input: usize,
    /// Hidden sizes.
    pub hidden: Vec<usize>,
    /// Output features.
    pub d_output: usize,
    /// Hidden activation.
    pub activation: Activation,
    /// D2RL input concatenation.
    pub d2rl: bool,
}

/// Reusable buffers of one MLP's passes (grown on demand, never shrunk).
#[derive(Clone, Debug, Default)]
pub struct Workspace {
    /// Post-activation outputs of each hidden layer, `[batch, h_i]`.
    pub hidden: Vec<Vec<f32>>,
    /// Network output, `[batch, d_output]`.
    pub out: Vec<f32>,
    grad_a: Vec<f32>,
    grad_b: Vec<f32>,
}

fn ensure(v: &mut Vec<f32>, n: usize) {
    if v.len() < n {
        v.resize(n, 0.0);
    }
}

impl FusedMlp {
    /// The fused view of an MLP config.
    #[must_use]
    pub fn of(cfg: &MlpConfig) -> Self {
        Self {
            d_input: cfg.d_input,
            hidden: cfg.hidden.clone(),
            d_output: cfg.d_output,
            activation: cfg.activation,
            d2rl: cfg.d2rl,
        }
    }

    /// Number of parameter tensors (`2 · (layers + 1)`).
    #[must_use]
    pub fn num_tensors(&self) -> usize {
        2 * (self.hidden.len() + 1)
    }

    /// Rows of hidden layer `i`'s weight that multiply the previous layer (the rest, with D2RL,
    /// multiply the raw input).
    fn prev_dim(&self, i: usize) -> usize {
        if i == 0 {
            self.d_input
        } else {
            self.hidden[i - 1]
        }
    }

    /// Forward pass of `batch` rows of `x`; the output is `ws.out[..batch * d_output]`.
    pub fn forward(&self, params: &[Vec<f32>], x: &[f32], batch: usize, ws: &mut Workspace) {
        assert_eq!(params.len(), self.num_tensors(), "parameter count");
        assert_eq!(x.len(), batch * self.d_input, "input size");
        ws.hidden.resize(self.hidden.len(), Vec::new());
        for (i, &h) in self.hidden.iter().enumerate() {
            let (w, b) = (&params[2 * i], &params[2 * i + 1]);
            let pd = self.prev_dim(i);
            let mut buf = std::mem::take(&mut ws.hidden[i]);
            ensure(&mut buf, batch * h);
            let z = &mut buf[..batch * h];
            {
                let input: &[f32] = if i == 0 {
                    x
                } else {
                    &ws.hidden[i - 1][..batch * pd]
                };
                gemm(false, false, batch, h, pd, input, &w[..pd * h], 0.0, z);
            }
            if self.d2rl && i > 0 {
                gemm(
                    false,
                    false,
                    batch,
                    h,
                    self.d_input,
                    x,
                    &w[pd * h..],
                    1.0,
                    z,
                );
            }
            let act = self.activation;
            z.par_chunks_mut(h * ROWS_PER_TASK).for_each(|rows| {
                for row in rows.chunks_exact_mut(h) {
                    bias_activate(act, row, b);
                }
            });
            ws.hidden[i] = buf;
        }
        let l = self.hidden.len();
        let (w, b) = (&params[2 * l], &params[2 * l + 1]);
        let pd = self.prev_dim(l);
        ensure(&mut ws.out, batch * self.d_output);
        let input: &[f32] = if l == 0 {
            x
        } else {
            &ws.hidden[l - 1][..batch * pd]
        };
        let out = &mut ws.out[..batch * self.d_output];
        gemm(false, false, batch, self.d_output, pd, input, w, 0.0, out);
        let d = self.d_output;
        out.par_chunks_mut(d * ROWS_PER_TASK).for_each(|rows| {
            for row in rows.chunks_exact_mut(d) {
                for (v, bias) in row.iter_mut().zip(b) {
                    *v += bias;
                }
            }
        });
    }

    /// Backward pass after [`FusedMlp::forward`] on the same `x`: `d_out` is the loss gradient
    /// with respect to the output `[batch, d_output]`; writes every parameter's gradient into
    /// `grads` (same layout as `params`), overwriting it.
    pub fn backward(
        &self,
        params: &[Vec<f32>],
        x: &[f32],
        batch: usize,
        ws: &mut Workspace,
        d_out: &[f32],
        grads: &mut [Vec<f32>],
    ) {
        let l = self.hidden.len();
        for (g, p) in grads.iter_mut().zip(params) {
            g.resize(p.len(), 0.0);
        }
        // `cur` holds dL/dz of the layer being processed.
        let mut cur = std::mem::take(&mut ws.grad_a);
        let mut next = std::mem::take(&mut ws.grad_b);
        ensure(&mut cur, batch * self.d_output);
        cur[..batch * self.d_output].copy_from_slice(d_out);
        let mut d_cur = self.d_output;
        for layer in (0..=l).rev() {
            let pd = self.prev_dim(layer);
            let input: &[f32] = if layer == 0 {
                x
            } else {
                &ws.hidden[layer - 1][..batch * pd]
            };
            let dz = &cur[..batch * d_cur];
            let (gw, rest) = grads[2 * layer..].split_at_mut(1);
            let gw = &mut gw[0];
            let gb = &mut rest[0];
            gemm(
                true,
                false,
                pd,
                d_cur,
                batch,
                input,
                dz,
                0.0,
                &mut gw[..pd * d_cur],
            );
            if self.d2rl && layer > 0 && layer < l {
                gemm(
                    true,
                    false,
                    self.d_input,
                    d_cur,
                    batch,
                    x,
                    dz,
                    0.0,
                    &mut gw[pd * d_cur..],
                );
            }
            column_sums(dz, d_cur, gb);
            if layer == 0 {
                break;
            }
            // dL/dh_{layer-1} = dz · W_prev^T, then through the activation.
            let w = &params[2 * layer];
            ensure(&mut next, batch * pd);
            gemm(
                false,
                true,
                batch,
                pd,
                d_cur,
                dz,
                &w[..pd * d_cur],
                0.0,
                &mut next[..batch * pd],
            );
            let act = self.activation;
            let h = &ws.hidden[layer - 1][..batch * pd];
            next[..batch * pd]
                .par_chunks_mut(pd * ROWS_PER_TASK)
                .zip(h.par_chunks(pd * ROWS_PER_TASK))
                .for_each(|(g, h)| scale_by_activation_grad(act, g, h));
            std::mem::swap(&mut cur, &mut next);
            d_cur = pd;
        }
        ws.grad_a = cur;
        ws.grad_b = next;
    }
}

/// An MLP's fused passes together with its flat parameters (MLP tensors, then optionally one more
/// tensor such as a Gaussian policy's log-std), its Adam state and its buffers: what an algorithm
/// trains per network.
#[derive(Clone, Debug)]
pub struct FusedNet {
    /// The network's shape.
    pub mlp: FusedMlp,
    /// MLP tensors in [`super::params_of`] order, then the log-std of a Gaussian actor if any.
    pub params: FlatParams,
    /// Adam's moments and step count.
    pub adam: AdamState,
    /// Pass buffers.
    pub ws: Workspace,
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
        }
    }

    /// Number of MLP tensors (the index of the log-std, when there is one).
    #[must_use]
    pub fn n_mlp(&self) -> usize {
        self.mlp.num_tensors()
    }

    /// Forward pass of `n` rows; returns the outputs `[n][d_output]`.
    pub fn forward(&mut self, x: &[f32], n: usize) -> &[f32] {
        let k = self.n_mlp();
        self.mlp.forward(&self.params[..k], x, n, &mut self.ws);
        &self.ws.out[..n * self.mlp.d_output]
    }

    /// The extra tensor after the MLP (a Gaussian actor's log-std), if any.
    #[must_use]
    pub fn log_std(&self) -> Option<&[f32]> {
        self.params.get(self.n_mlp()).map(Vec::as_slice)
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
        let k = self.n_mlp();
        let mut grads: FlatParams = self.params.iter().map(|p| vec![0.0; p.len()]).collect();
        self.mlp.backward(
            &self.params[..k],
            x,
            n,
            &mut self.ws,
            d_out,
            &mut grads[..k],
        );
        if let Some(d) = d_log_std {
            grads[k].copy_from_slice(d);
        }
        if !grads.iter().all(|g| g.iter().all(|v| v.is_finite())) {
            return None;
        }
        Some(adam.step(&mut self.adam, &mut self.params, &grads, lr))
    }
}

/// Column sums of a row-major `[rows, cols]` matrix, in a fixed order (deterministic).
fn column_sums(m: &[f32], cols: usize, out: &mut [f32]) {
    out[..cols].fill(0.0);
    let parts: Vec<Vec<f32>> = m
        .par_chunks(cols * 1024)
        .map(|rows| {
            let mut acc = vec![0.0f32; cols];
            for row in rows.chunks_exact(cols) {
                for (a, v) in acc.iter_mut().zip(row) {
                    *a += v;
                }
            }
            acc
        })
        .collect();
    for p in parts {
        for (o, v) in out.iter_mut().zip(p) {
            *o += v;
        }
    }
}

/// `row[j] = act(row[j] + bias[j])`: one loop per activation, branch-free, so each vectorises.
fn bias_activate(act: Activation, row: &mut [f32], bias: &[f32]) {
    match act {
        Activation::Elu => {
            for (v, b) in row.iter_mut().zip(bias) {
                let z = *v + b;
                let neg = exp_nonpositive(z.min(0.0)) - 1.0;
                *v = if z > 0.0 { z } else { neg };
            }
        }
        Activation::Tanh => row
            .iter_mut()
            .zip(bias)
            .for_each(|(v, b)| *v = (*v + b).tanh()),
        Activation::Relu => row
            .iter_mut()
            .zip(bias)
            .for_each(|(v, b)| *v = (*v + b).max(0.0)),
    }
}

/// `g[j] *= act'` expressed through the activation's output `h[j]`, one loop per activation.
fn scale_by_activation_grad(act: Activation, g: &mut [f32], h: &[f32]) {
    match act {
        // ELU: 1 for h > 0, else exp(z) = h + 1.
        Activation::Elu => g
            .iter_mut()
            .zip(h)
            .for_each(|(g, h)| *g *= if *h > 0.0 { 1.0 } else { *h + 1.0 }),
        Activation::Tanh => g.iter_mut().zip(h).for_each(|(g, h)| *g *= 1.0 - h * h),
        Activation::Relu => g
            .iter_mut()
            .zip(h)
            .for_each(|(g, h)| *g *= f32::from(*h > 0.0)),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::nn::{Init, grads_of, params_of};
    use crate::rng::Rng;
    use burn::tensor::{Device, Tensor, TensorData};
    use rand::{Rng as _, SeedableRng};

    #[test]
    fn fast_exp_is_accurate() {
        for i in 0..2000 {
            let x = -(i as f32) * 0.01;
            let (a, b) = (exp_nonpositive(x), x.exp());
            assert!(
                (a - b).abs() <= 3e-7 * b.max(1e-30) + 1e-38,
                "{x}: {a} vs {b}"
            );
        }
    }

    /// The blocked product equals a plain triple loop (to f32 rounding of a length-k dot product)
    /// for every transpose combination, for row and column blocking and ragged last blocks, and
    /// keeps `beta` (accumulate or overwrite).
    #[test]
    fn blocked_gemm_is_the_matrix_product() {
        let mut rng = Rng::seed_from_u64(3);
        // (m, n, k): rows blocked (m >= n, 2 blocks + a ragged one), columns blocked, one block.
        for (m, n, k) in [(150, 7, 33), (5, 200, 19), (64, 64, 8), (1, 1, 1)] {
            for (ta, tb) in [(false, false), (true, false), (false, true), (true, true)] {
                for beta in [0.0f32, 1.0] {
                    let a: Vec<f32> = (0..m * k).map(|_| rng.random_range(-1.0..1.0)).collect();
                    let b: Vec<f32> = (0..k * n).map(|_| rng.random_range(-1.0..1.0)).collect();
                    let c0: Vec<f32> = (0..m * n).map(|_| rng.random_range(-1.0..1.0)).collect();
                    let mut c = c0.clone();
                    gemm(ta, tb, m, n, k, &a, &b, beta, &mut c);
                    let at = |i: usize, l: usize| if ta { a[l * m + i] } else { a[i * k + l] };
                    let bt = |l: usize, j: usize| if tb { b[j * k + l] } else { b[l * n + j] };
                    for i in 0..m {
                        for j in 0..n {
                            let dot: f64 = (0..k)
                                .map(|l| f64::from(at(i, l)) * f64::from(bt(l, j)))
                                .sum();
                            let want = dot + f64::from(beta * c0[i * n + j]);
                            let got = f64::from(c[i * n + j]);
                            assert!(
                                (got - want).abs() <= 1e-5 * (k as f64 + 1.0),
                                "m{m} n{n} k{k} ta{ta} tb{tb} beta{beta} ({i},{j}): {got} vs {want}"
                            );
                        }
                    }
                }
            }
        }
    }

    /// The fused forward and gradients equal burn's autodiff on the same parameters.
    #[test]
    fn matches_burn_autodiff() {
        check(Activation::Elu, true);
        check(Activation::Tanh, false);
        check(Activation::Relu, true);
    }

    fn check(activation: Activation, d2rl: bool) {
        let device = Device::default().autodiff();
        let cfg = MlpConfig {
            d_input: 5,
            hidden: vec![7, 6, 4],
            d_output: 3,
            activation,
            d2rl,
            init: Init::TorchDefault,
            output_gain: 1.0,
        };
        let mut rng = Rng::seed_from_u64(11);
        let mlp = cfg.init(&device, &mut rng);
        let batch = 9;
        let x: Vec<f32> = (0..batch * 5)
            .map(|_| rng.random_range(-2.0..2.0))
            .collect();
        let w: Vec<f32> = (0..batch * 3)
            .map(|_| rng.random_range(-1.0..1.0))
            .collect();
        // Loss = sum(out * w): dL/dout = w.
        let xt = Tensor::<2>::from_data(TensorData::new(x.clone(), [batch, 5]), &device);
        let wt = Tensor::<2>::from_data(TensorData::new(w.clone(), [batch, 3]), &device);
        let out = mlp.forward(xt);
        let out_host = out.clone().inner().into_data().try_to_vec::<f32>().unwrap();
        let grads = (out * wt).sum().backward();
        let burn_grads = grads_of(&mlp, &grads);
        let params = params_of(&mlp);
        let fused = FusedMlp::of(&cfg);
        let mut ws = Workspace::default();
        fused.forward(&params, &x, batch, &mut ws);
        for (a, b) in ws.out[..batch * 3].iter().zip(&out_host) {
            assert!((a - b).abs() < 1e-5, "{activation:?} forward {a} vs {b}");
        }
        let mut g = vec![Vec::new(); params.len()];
        fused.backward(&params, &x, batch, &mut ws, &w, &mut g);
        for (k, (a, b)) in g.iter().zip(&burn_grads).enumerate() {
            assert_eq!(a.len(), b.len());
            for (x, y) in a.iter().zip(b) {
                assert!(
                    (x - y).abs() < 1e-4 * (1.0 + y.abs()),
                    "{activation:?} d2rl={d2rl} tensor {k}: {x} vs {y}"
                );
            }
        }
    }
}

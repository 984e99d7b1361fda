//! A fused MLP forward and backward pass on host memory, on BLAS `sgemm`.
//!
//! burn's autodiff path ([`super::Mlp::forward`] + `backward()`) is the general, reference
//! implementation. This module computes exactly the same function and gradients for the MLPs zoo's
//! policies use, without an autodiff graph: one `sgemm` per matrix product (the system OpenBLAS
//! that the default backend links), bias + activation fused into one pass, D2RL inputs handled by
//! splitting the weight instead of concatenating activations, and no gradient for the network
//! input. A batch is cut into chunks of rows that each run the whole pass on one rayon task (data
//! parallelism, one fork-join per pass); the backward pass adds the chunks' gradient shares in a
//! fixed order. It reads and writes the parameters in the flat layout of
//! [`super::params_of`] for an [`super::Mlp`]: `[W0, b0, W1, b1, ..., W_head, b_head]`, each
//! weight row-major `[d_in, d_out]` (burn's `Linear` layout, `y = x W + b`). The tests check it
//! against burn's autodiff.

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

/// Rows per chunk that [`chunking`] aims for: one `sgemm` on 256 rows keeps OpenBLAS's packing of
/// the shared operand small beside the product (measured on this project's shapes: 131 GFLOPS on
/// one core for 256-row products against 116 for 64-row blocks).
const CHUNK_ROWS: usize = 256;

/// Most chunks one pass splits a batch into: each chunk keeps a partial gradient of every
/// parameter, so this bounds the memory a large minibatch needs (8 partial copies).
const MAX_CHUNKS: usize = 8;

/// How a pass over `batch` rows is split: `(chunks, rows per chunk)`, a function of `batch` only,
/// so the split, and with it every bit of the result, does not depend on the thread count.
fn chunking(batch: usize) -> (usize, usize) {
    let chunks = batch.div_ceil(CHUNK_ROWS).clamp(1, MAX_CHUNKS);
    let rows = batch.div_ceil(chunks).max(1);
    (batch.div_ceil(rows).max(1), rows)
}

/// One single-threaded `C = op(A) · op(B) + beta · C`, all row-major; `op(A)` is `m x k`,
/// `op(B)` is `k x n`. Single-threaded on purpose: the passes run one chunk of rows per rayon task
/// (whose idle workers sleep), not on OpenBLAS's workers, which spin after each call and so take a
/// core from the env steps that follow (the CLI runs OpenBLAS on one thread).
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
    let to_int = |v: usize| c_int::try_from(v).expect("gemm dimension fits a C int");
    // SAFETY: the slices hold at least the m*k, k*n and m*n elements that BLAS reads and writes
    // with these leading dimensions (checked above), and `c` is borrowed exclusively.
    unsafe {
        cblas_sgemm(
            ROW_MAJOR,
            if ta { TRANS } else { NO_TRANS },
            if tb { TRANS } else { NO_TRANS },
            to_int(m),
            to_int(n),
            to_int(k),
            1.0,
            a.as_ptr(),
            to_int(lda),
            b.as_ptr(),
            to_int(ldb),
            beta,
            c.as_mut_ptr(),
            to_int(n),
        );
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
    let t = x * std::f32::consts::LOG2_E + SHIFT;
    let k = t - SHIFT;
    let r = x - k * 0.693_145_75 - k * 1.428_606_8e-6;
    let p = 1.0
        + r * (1.0
            + r * (0.5
                + r * (0.166_666_67
                    + r * (0.041_666_668 + r * (0.008_333_334 + r * 0.001_388_889)))));
    // `k` (an integer in [-126, 0]) read from `t`'s low mantissa bits, which hold SHIFT's plus
    // `k`: integer adds and a shift that vectorise, where `k as i32` (a saturating conversion)
    // does not.
    let k_bits = t.to_bits().wrapping_sub(SHIFT.to_bits());
    p * f32::from_bits(k_bits.wrapping_add(127) << 23)
}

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
    /// Network output of the last forward pass, `[batch, d_output]`.
    pub out: Vec<f32>,
    /// Per chunk of rows: its hidden activations and gradient scratch.
    chunks: Vec<ChunkScratch>,
    /// Per chunk beyond the first: its partial parameter gradients (the first chunk writes into
    /// the caller's gradients, which the others are then added to).
    partial: Vec<FlatParams>,
}

/// One chunk's buffers.
#[derive(Clone, Debug, Default)]
struct ChunkScratch {
    /// Post-activation outputs of each hidden layer, `[rows, h_i]`.
    hidden: Vec<Vec<f32>>,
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

    /// Number of parameters (weights and biases of every layer, D2RL inputs included), counted
    /// from the shape without allocating anything; saturates at `u64::MAX`.
    #[must_use]
    pub fn num_params(&self) -> u64 {
        let dims = |a: usize| a as u64;
        let mut n = 0u64;
        let mut prev = dims(self.d_input);
        for (i, &h) in self
            .hidden
            .iter()
            .chain(std::iter::once(&self.d_output))
            .enumerate()
        {
            let extra = if self.d2rl && i > 0 && i < self.hidden.len() {
                dims(self.d_input)
            } else {
                0
            };
            let d_in = prev.saturating_add(extra);
            n = n.saturating_add(d_in.saturating_add(1).saturating_mul(dims(h)));
            prev = dims(h);
        }
        n
    }

    /// Floats a pass over one row keeps for the backward pass: every layer's output.
    #[must_use]
    pub fn activations_per_row(&self) -> u64 {
        self.hidden
            .iter()
            .fold(self.d_output as u64, |a, &h| a.saturating_add(h as u64))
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
    ///
    /// The rows are cut into chunks ([`chunking`]), and each chunk runs the whole network on one
    /// rayon task: one fork-join per pass instead of one per matrix product.
    pub fn forward(&self, params: &[Vec<f32>], x: &[f32], batch: usize, ws: &mut Workspace) {
        assert_eq!(params.len(), self.num_tensors(), "parameter count");
        assert_eq!(x.len(), batch * self.d_input, "input size");
        let (chunks, rows) = chunking(batch);
        if ws.chunks.len() < chunks {
            ws.chunks.resize_with(chunks, ChunkScratch::default);
        }
        ensure(&mut ws.out, batch * self.d_output);
        let out = &mut ws.out[..batch * self.d_output];
        let (di, d) = (self.d_input, self.d_output);
        if chunks == 1 {
            self.forward_chunk(params, x, batch, &mut ws.chunks[0], out);
            return;
        }
        ws.chunks[..chunks]
            .par_iter_mut()
            .zip(x.par_chunks(rows * di))
            .zip(out.par_chunks_mut(rows * d))
            .for_each(|((scratch, xc), oc)| {
                self.forward_chunk(params, xc, xc.len() / di, scratch, oc);
            });
    }

    /// The forward pass of one chunk of `n` rows, on the calling thread.
    fn forward_chunk(
        &self,
        params: &[Vec<f32>],
        x: &[f32],
        n: usize,
        scratch: &mut ChunkScratch,
        out: &mut [f32],
    ) {
        scratch.hidden.resize(self.hidden.len(), Vec::new());
        for (i, &h) in self.hidden.iter().enumerate() {
            let (w, b) = (&params[2 * i], &params[2 * i + 1]);
            let pd = self.prev_dim(i);
            let (before, rest) = scratch.hidden.split_at_mut(i);
            let buf = &mut rest[0];
            ensure(buf, n * h);
            let z = &mut buf[..n * h];
            let input: &[f32] = if i == 0 { x } else { &before[i - 1][..n * pd] };
            gemm(false, false, n, h, pd, input, &w[..pd * h], 0.0, z);
            if self.d2rl && i > 0 {
                gemm(false, false, n, h, self.d_input, x, &w[pd * h..], 1.0, z);
            }
            for row in z.chunks_exact_mut(h) {
                bias_activate(self.activation, row, b);
            }
        }
        let l = self.hidden.len();
        let (w, b) = (&params[2 * l], &params[2 * l + 1]);
        let pd = self.prev_dim(l);
        let input: &[f32] = if l == 0 {
            x
        } else {
            &scratch.hidden[l - 1][..n * pd]
        };
        let d = self.d_output;
        gemm(false, false, n, d, pd, input, w, 0.0, &mut out[..n * d]);
        for row in out[..n * d].chunks_exact_mut(d) {
            for (v, bias) in row.iter_mut().zip(b) {
                *v += bias;
            }
        }
    }

    /// Backward pass after [`FusedMlp::forward`] on the same `x`: `d_out` is the loss gradient
    /// with respect to the output `[batch, d_output]`; writes every parameter's gradient into
    /// `grads` (same layout as `params`), overwriting it. When `d_x` is given (`[batch,
    /// d_input]`), the loss gradient with respect to the input is written (not added) there: for a
    /// network whose input is another module's output (the slot encoder's, for one).
    ///
    /// Each chunk of the forward pass computes its rows' share of every gradient on one rayon
    /// task; the shares are then added in chunk order (a fixed order, so deterministic).
    #[allow(
        clippy::too_many_arguments,
        reason = "the pass's operands and the optional input gradient"
    )]
    pub fn backward(
        &self,
        params: &[Vec<f32>],
        x: &[f32],
        batch: usize,
        ws: &mut Workspace,
        d_out: &[f32],
        grads: &mut [Vec<f32>],
        d_x: Option<&mut [f32]>,
    ) {
        assert_eq!(d_out.len(), batch * self.d_output, "output gradient size");
        if let Some(dx) = &d_x {
            assert_eq!(dx.len(), batch * self.d_input, "input gradient size");
        }
        for (g, p) in grads.iter_mut().zip(params) {
            g.resize(p.len(), 0.0);
        }
        let (chunks, rows) = chunking(batch);
        assert!(
            ws.chunks.len() >= chunks,
            "backward without a forward pass of this batch"
        );
        let (di, d) = (self.d_input, self.d_output);
        if chunks == 1 {
            self.backward_chunk(params, x, batch, &mut ws.chunks[0], d_out, grads, d_x);
            return;
        }
        if ws.partial.len() < chunks - 1 {
            ws.partial.resize_with(chunks - 1, FlatParams::default);
        }
        for part in &mut ws.partial[..chunks - 1] {
            part.resize(grads.len(), Vec::new());
            for (g, p) in part.iter_mut().zip(params) {
                g.resize(p.len(), 0.0);
            }
        }
        let (first_scratch, other_scratch) = ws.chunks[..chunks].split_at_mut(1);
        let (first_x, other_x) = x.split_at(rows * di);
        let (first_d, other_d) = d_out.split_at(rows * d);
        let first = &mut first_scratch[0];
        let partial = &mut ws.partial[..chunks - 1];
        // The input gradient's rows split like the input's (empty slices when not asked for).
        let mut no_dx: [f32; 0] = [];
        let (want_dx, dx_all) = match d_x {
            Some(dx) => (true, dx),
            None => (false, &mut no_dx[..]),
        };
        let dx_rows = if want_dx { rows * di } else { 0 };
        let (first_dx, other_dx) = dx_all.split_at_mut(dx_rows);
        rayon::join(
            || {
                let dx = want_dx.then_some(first_dx);
                self.backward_chunk(params, first_x, rows, first, first_d, grads, dx);
            },
            || {
                let mut other_dx: Vec<Option<&mut [f32]>> = if want_dx {
                    other_dx.chunks_mut(dx_rows).map(Some).collect()
                } else {
                    (1..chunks).map(|_| None).collect()
                };
                other_scratch
                    .par_iter_mut()
                    .zip(partial.par_iter_mut())
                    .zip(other_x.par_chunks(rows * di))
                    .zip(other_d.par_chunks(rows * d))
                    .zip(other_dx.par_iter_mut())
                    .for_each(|((((scratch, part), xc), dc), dx)| {
                        let n = xc.len() / di;
                        self.backward_chunk(params, xc, n, scratch, dc, part, dx.take());
                    });
            },
        );
        // Chunk order: the first chunk's share, then each other chunk's in turn.
        for part in partial.iter() {
            for (g, p) in grads.iter_mut().zip(part) {
                for (a, v) in g.iter_mut().zip(p) {
                    *a += v;
                }
            }
        }
    }

    /// The backward pass of one chunk of `n` rows, on the calling thread: this chunk's share of
    /// every gradient, written (not added) into `grads`.
    #[allow(
        clippy::too_many_arguments,
        reason = "backward's operands and the input gradient"
    )]
    fn backward_chunk(
        &self,
        params: &[Vec<f32>],
        x: &[f32],
        n: usize,
        scratch: &mut ChunkScratch,
        d_out: &[f32],
        grads: &mut [Vec<f32>],
        mut d_x: Option<&mut [f32]>,
    ) {
        let l = self.hidden.len();
        let di = self.d_input;
        if let Some(dx) = d_x.as_deref_mut() {
            dx[..n * di].fill(0.0);
        }
        // `cur` holds dL/dz of the layer being processed.
        let mut cur = std::mem::take(&mut scratch.grad_a);
        let mut next = std::mem::take(&mut scratch.grad_b);
        ensure(&mut cur, n * self.d_output);
        cur[..n * self.d_output].copy_from_slice(d_out);
        let mut d_cur = self.d_output;
        for layer in (0..=l).rev() {
            let pd = self.prev_dim(layer);
            let input: &[f32] = if layer == 0 {
                x
            } else {
                &scratch.hidden[layer - 1][..n * pd]
            };
            let dz = &cur[..n * d_cur];
            let (gw, rest) = grads[2 * layer..].split_at_mut(1);
            let gw = &mut gw[0];
            let gb = &mut rest[0];
            gemm(
                true,
                false,
                pd,
                d_cur,
                n,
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
                    n,
                    x,
                    dz,
                    0.0,
                    &mut gw[pd * d_cur..],
                );
            }
            column_sums(dz, d_cur, gb);
            if let Some(dx) = d_x.as_deref_mut() {
                // The input's share: through the first layer, and with D2RL through the input
                // rows of every hidden layer after it.
                let w = &params[2 * layer];
                let w_x = if layer == 0 {
                    Some(&w[..di * d_cur])
                } else if self.d2rl && layer < l {
                    Some(&w[pd * d_cur..])
                } else {
                    None
                };
                if let Some(w_x) = w_x {
                    gemm(false, true, n, di, d_cur, dz, w_x, 1.0, &mut dx[..n * di]);
                }
            }
            if layer == 0 {
                break;
            }
            // dL/dh_{layer-1} = dz · W_prev^T, then through the activation.
            let w = &params[2 * layer];
            ensure(&mut next, n * pd);
            gemm(
                false,
                true,
                n,
                pd,
                d_cur,
                dz,
                &w[..pd * d_cur],
                0.0,
                &mut next[..n * pd],
            );
            let h = &scratch.hidden[layer - 1][..n * pd];
            scale_by_activation_grad(self.activation, &mut next[..n * pd], h);
            std::mem::swap(&mut cur, &mut next);
            d_cur = pd;
        }
        scratch.grad_a = cur;
        scratch.grad_b = next;
    }
}

/// Column sums of a row-major `[rows, cols]` matrix, rows in order (deterministic).
fn column_sums(m: &[f32], cols: usize, out: &mut [f32]) {
    let out = &mut out[..cols];
    out.fill(0.0);
    for row in m.chunks_exact(cols) {
        for (a, v) in out.iter_mut().zip(row) {
            *a += v;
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

    /// The product equals a plain triple loop (to f32 rounding of a length-k dot product) for
    /// every transpose combination and shape kind, and keeps `beta` (accumulate or overwrite).
    #[test]
    fn gemm_is_the_matrix_product() {
        let mut rng = Rng::seed_from_u64(3);
        // (m, n, k): tall, wide, square, scalar.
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
        check(Activation::Elu, true, 9);
        check(Activation::Tanh, false, 9);
        check(Activation::Relu, true, 9);
        // Several chunks of rows, the last one shorter (600 rows: 3 chunks of 200).
        assert_eq!(chunking(600), (3, 200));
        check(Activation::Elu, true, 600);
        // More rows than MAX_CHUNKS chunks of CHUNK_ROWS: 8 chunks of 361, the last of 354.
        assert_eq!(chunking(2881), (8, 361));
        check(Activation::Tanh, true, 2881);
    }

    /// The split depends on the batch only, covers it, and never makes an empty chunk.
    #[test]
    fn chunking_covers_the_batch() {
        for batch in 1..5000 {
            let (chunks, rows) = chunking(batch);
            assert!(
                (1..=MAX_CHUNKS).contains(&chunks),
                "{batch}: {chunks} chunks"
            );
            assert!(
                chunks * rows >= batch && (chunks - 1) * rows < batch,
                "{batch}"
            );
        }
        assert_eq!(chunking(64), (1, 64));
        assert_eq!(chunking(512), (2, 256));
    }

    /// The parameter count from the shape equals the parameters an MLP of that shape holds, with
    /// and without D2RL, and a shape too large to build saturates instead of overflowing.
    #[test]
    fn num_params_counts_what_an_mlp_holds() {
        for d2rl in [false, true] {
            for hidden in [vec![], vec![7], vec![7, 6, 4]] {
                let cfg = MlpConfig {
                    d_input: 5,
                    hidden,
                    d_output: 3,
                    activation: Activation::Elu,
                    d2rl,
                    init: Init::TorchDefault,
                    output_gain: 1.0,
                };
                let mlp = cfg.init(&Device::default(), &mut Rng::seed_from_u64(1));
                let held: usize = params_of(&mlp).iter().map(Vec::len).sum();
                assert_eq!(FusedMlp::of(&cfg).num_params(), held as u64, "{cfg:?}");
            }
        }
        let huge = FusedMlp {
            d_input: 4,
            hidden: vec![100_000_000, 100_000_000],
            d_output: 2,
            activation: Activation::Elu,
            d2rl: true,
        };
        assert!(huge.num_params() > 10_000_000_000_000_000);
        let beyond = FusedMlp {
            hidden: vec![usize::MAX, usize::MAX],
            ..huge
        };
        assert_eq!(beyond.num_params(), u64::MAX);
    }

    fn check(activation: Activation, d2rl: bool, batch: usize) {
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
        let x: Vec<f32> = (0..batch * 5)
            .map(|_| rng.random_range(-2.0..2.0))
            .collect();
        let w: Vec<f32> = (0..batch * 3)
            .map(|_| rng.random_range(-1.0..1.0))
            .collect();
        // Loss = sum(out * w): dL/dout = w.
        let xt =
            Tensor::<2>::from_data(TensorData::new(x.clone(), [batch, 5]), &device).require_grad();
        let wt = Tensor::<2>::from_data(TensorData::new(w.clone(), [batch, 3]), &device);
        let out = mlp.forward(xt.clone());
        let out_host = out.clone().inner().into_data().try_to_vec::<f32>().unwrap();
        let grads = (out * wt).sum().backward();
        let burn_grads = grads_of(&mlp, &grads);
        let burn_dx = xt
            .grad(&grads)
            .expect("the input's gradient")
            .into_data()
            .try_to_vec::<f32>()
            .unwrap();
        let params = params_of(&mlp);
        let fused = FusedMlp::of(&cfg);
        let mut ws = Workspace::default();
        fused.forward(&params, &x, batch, &mut ws);
        for (a, b) in ws.out[..batch * 3].iter().zip(&out_host) {
            assert!((a - b).abs() < 1e-5, "{activation:?} forward {a} vs {b}");
        }
        let mut g = vec![Vec::new(); params.len()];
        fused.backward(&params, &x, batch, &mut ws, &w, &mut g, None);
        for (k, (a, b)) in g.iter().zip(&burn_grads).enumerate() {
            assert_eq!(a.len(), b.len());
            for (x, y) in a.iter().zip(b) {
                assert!(
                    (x - y).abs() < 1e-4 * (1.0 + y.abs()),
                    "{activation:?} d2rl={d2rl} tensor {k}: {x} vs {y}"
                );
            }
        }
        // With the input's gradient asked for: the same parameter gradients, and burn's dL/dx.
        let mut g2 = vec![Vec::new(); params.len()];
        let mut dx = vec![f32::NAN; batch * 5];
        fused.backward(&params, &x, batch, &mut ws, &w, &mut g2, Some(&mut dx));
        assert_eq!(
            g, g2,
            "{activation:?} d2rl={d2rl}: the input gradient changes nothing else"
        );
        for (a, b) in dx.iter().zip(&burn_dx) {
            assert!(
                (a - b).abs() < 1e-4 * (1.0 + b.abs()),
                "{activation:?} d2rl={d2rl} input gradient: {a} vs {b}"
            );
        }
    }
}

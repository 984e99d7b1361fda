//! A slot encoder (Deep Sets, Zaheer et al. 2017, "Deep Sets", NeurIPS): one small MLP applied to
//! every entity an observation declares ([`ObsSlots`]), its outputs averaged over the entities,
//! and the observation's other channels passed through beside that average.
//!
//! A plain MLP gives every entity its own input weights, so what it learns about one entity (an
//! object's position relative to a hand, say) is learned again for each of the others. Here the
//! weights are shared: entity `k`'s input is its channels followed by a one-hot of `k`, so one
//! physical quantity is read the same way in every slot, while the first layer can still tell the
//! entities apart (the one-hot acts as a per-slot bias). The observation itself is unchanged: this
//! is a network, not an env option.
//!
//! With [`SlotPool::Present`] the average is over the entities the observation shows present
//! ([`ObsSlots::absent`]): the catch task parks its 14 unthrown objects at fixed poses, and an
//! average over all 15 slots would carry the thrown object's features at 1/15 of their size
//! beside 14 rows of parked objects (which move only with the hands). The observation's
//! normaliser then zeroes an absent entity's channels ([`SlotEncoder::zero_absent`]), the encoder
//! runs its MLP on the present entities' rows only (a row whose channels are all zero is left
//! out: on the catch task one row in 15), and the slots' statistics are those of the present
//! entities ([`SlotEncoder::present_rows`]).
//!
//! The passes run on the fused kernels ([`FusedMlp`]), with the entity rows of every sample as
//! one batch. The encoder's output `[n, d_output]` is `[the channels outside every slot, in order;
//! the mean of the entity MLP's outputs]`, and it is meant to feed a network whose backward pass
//! returns its input gradient (the `d_x` of [`FusedMlp::backward`]).

use super::fused_mlp::{FusedMlp, Workspace};
use super::init::{Init, linear_weights};
use super::mlp::Activation;
use super::normalizer::RunningMeanStd;
use super::params::FlatParams;
use crate::env::ObsSlots;
use crate::rng::Rng;
use serde::{Deserialize, Serialize};

/// What a slot encoder averages its entity embeddings over.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SlotPool {
    /// Every slot, present or not (Deep Sets' mean).
    #[default]
    Mean,
    /// The slots whose channels are not all zero: the entities the observation shows present,
    /// once [`SlotEncoder::zero_absent`] has zeroed the others (zeros when none is). Needs an
    /// env that declares when an entity is absent ([`ObsSlots::absent`]).
    Present,
}

impl SlotPool {
    /// The name a config gives it (`mean`, `present`).
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            Self::Mean => "mean",
            Self::Present => "present",
        }
    }
}

/// The shape of a slot encoder (see the module docs).
#[derive(Clone, Debug, PartialEq)]
pub struct SlotEncoder {
    /// The entities it reads.
    pub slots: ObsSlots,
    /// Channels of the whole observation.
    pub d_obs: usize,
    /// The entity MLP: `slots.width() + slots.count` inputs (channels, then the one-hot).
    pub mlp: FusedMlp,
    /// What the embeddings are averaged over.
    pub pool: SlotPool,
    /// Observation channels of entity `k`'s inputs: `gather[k * width + j]`.
    gather: Vec<usize>,
    /// Channels outside every slot, in order.
    rest: Vec<usize>,
}

/// Reusable buffers of a slot encoder's passes.
#[derive(Clone, Debug, Default)]
pub struct SlotWorkspace {
    /// The encoder's output of the last forward pass, `[n, d_output]`.
    pub y: Vec<f32>,
    /// The entity rows of the last forward pass, `[rows, width + count]`: every entity of each
    /// sample in turn (under [`SlotPool::Present`], only the entities present).
    rows: Vec<f32>,
    /// The entity MLP's output gradient, `[rows, d_embed]`.
    d_rows: Vec<f32>,
    /// Each entity row's weight in its sample's average, `[rows]` (1 under [`SlotPool::Mean`],
    /// whose `1 / count` is applied after the sum).
    weights: Vec<f32>,
    /// Sample `i`'s entity rows are `starts[i]..starts[i + 1]`, `[n + 1]`.
    starts: Vec<usize>,
    mlp: Workspace,
}

impl SlotEncoder {
    /// An encoder of `slots` in an observation of `d_obs` channels: an entity MLP with hidden
    /// sizes `hidden` and `d_embed` outputs, averaged as `pool` says. Fails, naming why, when
    /// the slots do not fit the observation, a size is zero, or `pool` is
    /// [`SlotPool::Present`] and the slots have no absence rule.
    pub fn new(
        slots: ObsSlots,
        d_obs: usize,
        hidden: Vec<usize>,
        d_embed: usize,
        activation: Activation,
        pool: SlotPool,
    ) -> Result<Self, String> {
        slots.check(d_obs)?;
        if d_embed == 0 || hidden.contains(&0) {
            return Err("slot encoder layer sizes must be at least 1".into());
        }
        if pool == SlotPool::Present && slots.absent.is_none() {
            return Err(
                "pooling over the present entities needs an env that declares when an entity is absent (`ObsSlots::absent`), and this one does not".into(),
            );
        }
        let gather: Vec<usize> = (0..slots.count).flat_map(|k| slots.channels(k)).collect();
        let mut in_slot = vec![false; d_obs];
        for &c in &gather {
            in_slot[c] = true;
        }
        let rest = (0..d_obs).filter(|&c| !in_slot[c]).collect();
        let mlp = FusedMlp {
            d_input: slots.width() + slots.count,
            hidden,
            d_output: d_embed,
            activation,
            d2rl: false,
        };
        Ok(Self {
            slots,
            d_obs,
            mlp,
            pool,
            gather,
            rest,
        })
    }

    /// With [`SlotPool::Present`], sets the channels of every entity absent in the raw
    /// observations `raw` to zero in `x` (the same rows, normalised); without, does nothing.
    pub fn zero_absent(&self, raw: &[f32], x: &mut [f32]) {
        if self.pool != SlotPool::Present {
            return;
        }
        let w = self.slots.width();
        for (obs, row) in raw
            .chunks_exact(self.d_obs)
            .zip(x.chunks_exact_mut(self.d_obs))
        {
            for k in (0..self.slots.count).filter(|&k| !self.slots.present(obs, k)) {
                for &c in &self.gather[k * w..(k + 1) * w] {
                    row[c] = 0.0;
                }
            }
        }
    }

    /// The channels of every present entity of the raw observations `raw`, one row of
    /// `slots.width()` values each (for the slots' normalising statistics under
    /// [`SlotPool::Present`]).
    #[must_use]
    pub fn present_rows(&self, raw: &[f32]) -> Vec<f32> {
        let w = self.slots.width();
        let mut out = Vec::new();
        for obs in raw.chunks_exact(self.d_obs) {
            for k in (0..self.slots.count).filter(|&k| self.slots.present(obs, k)) {
                out.extend(self.gather[k * w..(k + 1) * w].iter().map(|&c| obs[c]));
            }
        }
        out
    }

    /// Output features: the channels outside the slots, then the pooled embedding.
    #[must_use]
    pub fn d_output(&self) -> usize {
        self.rest.len() + self.mlp.d_output
    }

    /// Number of parameter tensors.
    #[must_use]
    pub fn num_tensors(&self) -> usize {
        self.mlp.num_tensors()
    }

    /// Fresh parameters, `[W0, b0, ..., W_out, b_out]` (each weight `[d_in, d_out]`): hidden
    /// layers at the activation's gain under orthogonal init, the output layer at gain 1.
    #[must_use]
    pub fn init_params(&self, init: Init, rng: &mut Rng) -> FlatParams {
        let hidden_gain = if init == Init::Orthogonal {
            self.mlp.activation.gain()
        } else {
            1.0
        };
        let mut params = Vec::new();
        let mut prev = self.mlp.d_input;
        for &h in &self.mlp.hidden {
            let (w, b) = linear_weights(init, prev, h, hidden_gain, rng);
            params.extend([w, b]);
            prev = h;
        }
        let (w, b) = linear_weights(init, prev, self.mlp.d_output, 1.0, rng);
        params.extend([w, b]);
        params
    }

    /// Groups of observation channels that hold the same quantity of different entities (the
    /// `j`-th channel of every slot), for normalising them with shared statistics
    /// ([`RunningMeanStd::pooled`]): shared weights then see one physical value as one input in
    /// every slot.
    #[must_use]
    pub fn channel_groups(&self) -> Vec<Vec<usize>> {
        let w = self.slots.width();
        (0..w)
            .map(|j| {
                (0..self.slots.count)
                    .map(|k| self.gather[k * w + j])
                    .collect()
            })
            .collect()
    }

    /// Forward pass of `n` observation rows `x` (`[n, d_obs]`); the output is
    /// `ws.y[..n * d_output]`.
    ///
    /// Under [`SlotPool::Mean`] the entity MLP runs on all `n · count` entity rows; under
    /// [`SlotPool::Present`] only on the rows of the entities present (a channel not zero), the
    /// others having weight zero in the average: on the catch task one row in 15.
    pub fn forward(&self, params: &[Vec<f32>], x: &[f32], n: usize, ws: &mut SlotWorkspace) {
        assert_eq!(x.len(), n * self.d_obs, "slot encoder input size");
        let (count, w) = (self.slots.count, self.slots.width());
        let d_in = w + count;
        let present = self.pool == SlotPool::Present;
        ws.rows.clear();
        ws.weights.clear();
        ws.starts.clear();
        for obs in x.chunks_exact(self.d_obs) {
            ws.starts.push(ws.weights.len());
            for k in 0..count {
                let channels = &self.gather[k * w..(k + 1) * w];
                if present && channels.iter().all(|&c| obs[c] == 0.0) {
                    continue;
                }
                let at = ws.rows.len();
                ws.rows.extend(channels.iter().map(|&c| obs[c]));
                ws.rows.resize(at + d_in, 0.0);
                ws.rows[at + w + k] = 1.0;
                ws.weights.push(1.0);
            }
        }
        ws.starts.push(ws.weights.len());
        // Each row's weight in its sample's average: the mean's 1/count is applied after the
        // sum (below); a present entity's is 1/(entities present in its sample).
        if present {
            for i in 0..n {
                let (a, b) = (ws.starts[i], ws.starts[i + 1]);
                let share = 1.0 / (b - a).max(1) as f32;
                ws.weights[a..b].fill(share);
            }
        }
        let rows = ws.weights.len();
        if rows > 0 {
            self.mlp.forward(params, &ws.rows, rows, &mut ws.mlp);
        }
        let (e, d_out, n_rest) = (self.mlp.d_output, self.d_output(), self.rest.len());
        ws.y.resize(n * d_out, 0.0);
        for (i, (y, obs)) in
            ws.y.chunks_exact_mut(d_out)
                .zip(x.chunks_exact(self.d_obs))
                .enumerate()
        {
            for (v, &c) in y[..n_rest].iter_mut().zip(&self.rest) {
                *v = obs[c];
            }
            let pooled = &mut y[n_rest..];
            pooled.fill(0.0);
            let (a, b) = (ws.starts[i], ws.starts[i + 1]);
            let embs = ws.mlp.out[a * e..b * e].chunks_exact(e);
            if present {
                for (emb, &wk) in embs.zip(&ws.weights[a..b]) {
                    for (p, v) in pooled.iter_mut().zip(emb) {
                        *p += wk * v;
                    }
                }
            } else {
                for emb in embs {
                    for (p, v) in pooled.iter_mut().zip(emb) {
                        *p += v;
                    }
                }
                pooled.iter_mut().for_each(|p| *p *= 1.0 / count as f32);
            }
        }
    }

    /// Backward pass after [`SlotEncoder::forward`] of the same `n` rows: `d_y` is the loss
    /// gradient with respect to the output (`[n, d_output]`); writes the parameters' gradients
    /// into `grads` (overwriting them). The pass-through channels carry no parameters, and the
    /// observation gets no gradient.
    pub fn backward(
        &self,
        params: &[Vec<f32>],
        n: usize,
        ws: &mut SlotWorkspace,
        d_y: &[f32],
        grads: &mut [Vec<f32>],
    ) {
        let (count, e, d_out) = (self.slots.count, self.mlp.d_output, self.d_output());
        assert_eq!(d_y.len(), n * d_out, "slot encoder output gradient size");
        assert_eq!(
            ws.starts.len(),
            n + 1,
            "backward after a forward pass of the same rows"
        );
        let n_rest = self.rest.len();
        let rows = ws.weights.len();
        if rows == 0 {
            // No entity in any sample: the parameters do not reach the output.
            for (g, p) in grads.iter_mut().zip(params) {
                g.clear();
                g.resize(p.len(), 0.0);
            }
            return;
        }
        let mean = 1.0 / count as f32;
        ws.d_rows.resize(rows * e, 0.0);
        for (i, dy) in d_y.chunks_exact(d_out).enumerate() {
            let (a, b) = (ws.starts[i], ws.starts[i + 1]);
            let d_rows = ws.d_rows[a * e..b * e].chunks_exact_mut(e);
            for (d, &wk) in d_rows.zip(&ws.weights[a..b]) {
                let wk = if self.pool == SlotPool::Present {
                    wk
                } else {
                    mean
                };
                for (a, g) in d.iter_mut().zip(&dy[n_rest..]) {
                    *a = g * wk;
                }
            }
        }
        let d_in = self.mlp.d_input;
        self.mlp.backward(
            params,
            &ws.rows[..rows * d_in],
            rows,
            &mut ws.mlp,
            &ws.d_rows[..rows * e],
            grads,
            None,
        );
    }
}

impl RunningMeanStd {
    /// Sets every channel of group `j` to the mean and variance of channel `j` of `stats` (the
    /// present entities' statistics under [`SlotPool::Present`]).
    pub fn set_groups_from(&mut self, groups: &[Vec<usize>], stats: &RunningMeanStd) {
        for (j, group) in groups.iter().enumerate() {
            for &c in group {
                self.mean[c] = stats.mean[j];
                self.var[c] = stats.var[j];
            }
        }
    }

    /// These statistics with each group of channels sharing one mean and variance: those of all
    /// the group's samples together (the members' means averaged, their variances averaged with
    /// the spread of their means added). Channels in no group keep their own.
    #[must_use]
    pub fn pooled(&self, groups: &[Vec<usize>]) -> RunningMeanStd {
        let mut out = self.clone();
        for g in groups.iter().filter(|g| !g.is_empty()) {
            let k = g.len() as f64;
            let mean = g.iter().map(|&c| self.mean[c]).sum::<f64>() / k;
            let var = g
                .iter()
                .map(|&c| self.var[c] + (self.mean[c] - mean).powi(2))
                .sum::<f64>()
                / k;
            for &c in g {
                out.mean[c] = mean;
                out.var[c] = var;
            }
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::env::{SlotAbsence, SlotBlock};
    use rand::{Rng as _, SeedableRng};

    /// 3 entities of 2 + 1 channels in a 12-channel observation: block A at 2 (width 2, so
    /// channels 2..8), block B at 9 (width 1, channels 9..12); channels 0, 1 and 8 outside.
    fn layout() -> ObsSlots {
        ObsSlots {
            count: 3,
            blocks: vec![
                SlotBlock {
                    offset: 2,
                    width: 2,
                },
                SlotBlock {
                    offset: 9,
                    width: 1,
                },
            ],
            absent: None,
        }
    }

    /// [`layout`] with an absence rule on block B: entity `k` is absent when its channel there
    /// holds `10 + k`.
    fn layout_with_absence() -> ObsSlots {
        ObsSlots {
            absent: Some(SlotAbsence {
                block: 1,
                values: vec![10.0, 11.0, 12.0],
            }),
            ..layout()
        }
    }

    /// The encoder in f64, written plainly: for each row, each entity's MLP (tanh), averaged
    /// over every entity ([`SlotPool::Mean`]) or over those with a non-zero channel.
    fn reference(enc: &SlotEncoder, params: &[Vec<f32>], x: &[f64]) -> Vec<f64> {
        let (count, w) = (enc.slots.count, enc.slots.width());
        let mut y = Vec::new();
        for obs in x.chunks_exact(enc.d_obs) {
            y.extend(enc.rest.iter().map(|&c| obs[c]));
            let mut pooled = vec![0.0; enc.mlp.d_output];
            let pooled_over: Vec<usize> = (0..count)
                .filter(|&k| {
                    enc.pool == SlotPool::Mean || enc.slots.channels(k).any(|c| obs[c] != 0.0)
                })
                .collect();
            for &k in &pooled_over {
                let mut h: Vec<f64> = enc.slots.channels(k).map(|c| obs[c]).collect();
                h.extend((0..count).map(|j| f64::from(u8::from(j == k))));
                let layers = enc.mlp.hidden.len() + 1;
                for l in 0..layers {
                    let (wt, b) = (&params[2 * l], &params[2 * l + 1]);
                    let d_out = b.len();
                    let mut z: Vec<f64> = b.iter().map(|v| f64::from(*v)).collect();
                    for (i, hi) in h.iter().enumerate() {
                        for (o, zo) in z.iter_mut().enumerate() {
                            *zo += hi * f64::from(wt[i * d_out + o]);
                        }
                    }
                    h = if l + 1 < layers {
                        z.iter().map(|v| v.tanh()).collect()
                    } else {
                        z
                    };
                }
                for (p, v) in pooled.iter_mut().zip(&h) {
                    *p += v / pooled_over.len() as f64;
                }
            }
            assert_eq!(w + count, enc.mlp.d_input);
            y.extend(pooled);
        }
        y
    }

    /// The forward pass equals the plain f64 encoder, and the parameter gradients equal central
    /// finite differences of it (loss = Σ y · r for a random r).
    #[test]
    fn forward_and_gradients_match_a_plain_encoder() {
        let enc = SlotEncoder::new(layout(), 12, vec![5], 4, Activation::Tanh, SlotPool::Mean);
        check_against_reference(&enc.unwrap(), &[]);
    }

    /// A [`SlotPool::Present`] encoder of [`layout_with_absence`]: one hidden layer of 5, 4 outputs.
    fn present_encoder() -> SlotEncoder {
        SlotEncoder::new(
            layout_with_absence(),
            12,
            vec![5],
            4,
            Activation::Tanh,
            SlotPool::Present,
        )
        .unwrap()
    }

    /// With [`SlotPool::Present`] the average is over the entities with a non-zero channel, in
    /// the forward pass and the gradients: rows with one, two and no entity zeroed (a row with
    /// every entity zeroed pools to zeros).
    #[test]
    fn present_pooling_matches_a_plain_encoder() {
        let enc = present_encoder();
        check_against_reference(&enc, &[(0, 1), (2, 0), (2, 2), (4, 0), (4, 1), (4, 2)]);
    }

    /// Under [`SlotPool::Present`] the entity MLP runs on the present entities' rows only, and a
    /// batch with no entity present pools to zeros with zero parameter gradients.
    #[test]
    fn present_pooling_runs_the_present_rows_only() {
        let enc = present_encoder();
        let mut rng = Rng::seed_from_u64(9);
        let params = enc.init_params(Init::TorchDefault, &mut rng);
        let mut x: Vec<f32> = (0..4 * 12).map(|_| rng.random_range(0.5..1.5)).collect();
        // Row 1 without entity 0, row 3 without any entity.
        for (i, k) in [(1, 0), (3, 0), (3, 1), (3, 2)] {
            for c in enc.slots.channels(k) {
                x[i * 12 + c] = 0.0;
            }
        }
        let mut ws = SlotWorkspace::default();
        enc.forward(&params, &x, 4, &mut ws);
        assert_eq!(ws.weights.len(), 3 + 2 + 3, "entity rows");
        assert_eq!(ws.starts, vec![0, 3, 5, 8, 8]);
        assert!(ws.y[3 * 7 + 3..4 * 7].iter().all(|&v| v == 0.0));

        let none = vec![0.0f32; 2 * 12];
        enc.forward(&params, &none, 2, &mut ws);
        assert!(ws.weights.is_empty());
        assert!(ws.y[..2 * 7].iter().all(|&v| v == 0.0));
        let mut grads = vec![vec![1.0f32; 3]; params.len()];
        enc.backward(&params, 2, &mut ws, &[1.0; 2 * 7], &mut grads);
        for (g, p) in grads.iter().zip(&params) {
            assert_eq!(g.len(), p.len());
            assert!(g.iter().all(|&v| v == 0.0));
        }
    }

    /// Checks `enc`'s forward pass and parameter gradients on 7 random rows against
    /// [`reference`], with entity `k` of row `i` zeroed for each `(i, k)` of `zeroed`.
    fn check_against_reference(enc: &SlotEncoder, zeroed: &[(usize, usize)]) {
        assert_eq!(enc.rest, vec![0, 1, 8]);
        assert_eq!(enc.d_output(), 3 + 4);
        let mut rng = Rng::seed_from_u64(5);
        let params = enc.init_params(Init::TorchDefault, &mut rng);
        let n = 7;
        let mut x: Vec<f32> = (0..n * 12).map(|_| rng.random_range(-1.5..1.5)).collect();
        for &(i, k) in zeroed {
            for c in enc.slots.channels(k) {
                x[i * 12 + c] = 0.0;
            }
        }
        let r: Vec<f32> = (0..n * 7).map(|_| rng.random_range(-1.0..1.0)).collect();
        let x64: Vec<f64> = x.iter().map(|v| f64::from(*v)).collect();
        let mut ws = SlotWorkspace::default();
        enc.forward(&params, &x, n, &mut ws);
        let want = reference(enc, &params, &x64);
        for (a, b) in ws.y[..n * 7].iter().zip(&want) {
            assert!((f64::from(*a) - b).abs() < 1e-5, "forward {a} vs {b}");
        }
        for i in 0..n {
            if zeroed.iter().filter(|z| z.0 == i).count() == enc.slots.count {
                assert!(
                    ws.y[i * 7 + 3..(i + 1) * 7].iter().all(|&v| v == 0.0),
                    "row {i}"
                );
            }
        }
        let mut grads = vec![Vec::new(); params.len()];
        enc.backward(&params, n, &mut ws, &r, &mut grads);
        let loss = |p: &[Vec<f32>]| -> f64 {
            reference(enc, p, &x64)
                .iter()
                .zip(&r)
                .map(|(y, r)| y * f64::from(*r))
                .sum()
        };
        for (t, g) in grads.iter().enumerate() {
            assert_eq!(g.len(), params[t].len());
            for (i, gi) in g.iter().enumerate() {
                let h = 1e-3f32;
                let mut p = params.clone();
                p[t][i] += h;
                let up = loss(&p);
                p[t][i] -= 2.0 * h;
                let down = loss(&p);
                let fd = (up - down) / (2.0 * f64::from(h));
                assert!(
                    (f64::from(*gi) - fd).abs() < 2e-3 * (1.0 + fd.abs()),
                    "tensor {t}[{i}]: {gi} vs {fd}"
                );
            }
        }
    }

    /// The channels outside the slots are copied through, and moving one entity's channel moves
    /// the pooled part of the output only.
    #[test]
    fn pass_through_channels_are_copied() {
        let enc =
            SlotEncoder::new(layout(), 12, vec![3], 2, Activation::Elu, SlotPool::Mean).unwrap();
        let mut rng = Rng::seed_from_u64(1);
        let params = enc.init_params(Init::Orthogonal, &mut rng);
        let x: Vec<f32> = (0..12).map(|i| i as f32 * 0.1).collect();
        let mut ws = SlotWorkspace::default();
        enc.forward(&params, &x, 1, &mut ws);
        assert_eq!(&ws.y[..3], &[0.0, 0.1, 0.8]);
        let before = ws.y[3..5].to_vec();
        let mut x2 = x.clone();
        x2[4] += 1.0; // entity 1's first channel
        enc.forward(&params, &x2, 1, &mut ws);
        assert_eq!(&ws.y[..3], &[0.0, 0.1, 0.8]);
        assert_ne!(&ws.y[3..5], &before[..]);
    }

    /// Bad layouts are refused with a reason.
    #[test]
    fn bad_layouts_are_refused() {
        let new = |slots, d_obs, hidden, pool| {
            SlotEncoder::new(slots, d_obs, hidden, 2, Activation::Elu, pool).unwrap_err()
        };
        let e = new(layout(), 10, vec![3], SlotPool::Mean);
        assert!(e.contains("beyond the observation's 10"), "{e}");
        let mut overlap = layout();
        overlap.blocks[1].offset = 3;
        let e = new(overlap, 12, vec![3], SlotPool::Mean);
        assert!(e.contains("two slots"), "{e}");
        let e = new(layout(), 12, vec![0], SlotPool::Mean);
        assert!(e.contains("at least 1"), "{e}");
        let e = new(layout(), 12, vec![3], SlotPool::Present);
        assert!(e.contains("declares when an entity is absent"), "{e}");
        let mut wrong = layout_with_absence();
        wrong.absent.as_mut().unwrap().values.pop();
        let e = new(wrong, 12, vec![3], SlotPool::Present);
        assert!(e.contains("holds 2 values") && e.contains("need 3"), "{e}");
        let mut wrong = layout_with_absence();
        wrong.absent.as_mut().unwrap().block = 2;
        let e = new(wrong, 12, vec![3], SlotPool::Present);
        assert!(e.contains("reads block 2") && e.contains("2 blocks"), "{e}");
    }

    /// Absent entities (block B's channel at `10 + k`) are zeroed in the normalised rows and
    /// left out of the statistics' rows; present ones are kept, in order.
    #[test]
    fn absent_entities_are_zeroed_and_left_out_of_the_statistics() {
        let enc = SlotEncoder::new(
            layout_with_absence(),
            12,
            vec![3],
            2,
            Activation::Elu,
            SlotPool::Present,
        )
        .unwrap();
        // Row 0: entity 1 absent (channel 10 = 11); row 1: entities 0 and 2 absent.
        let mut raw: Vec<f32> = (0..24).map(|i| i as f32 * 0.5).collect();
        raw[10] = 11.0;
        raw[12 + 9] = 10.0;
        raw[12 + 10] = 0.25; // 11.0 otherwise: entity 1 present
        raw[12 + 11] = 12.0;
        assert!(enc.slots.present(&raw[..12], 0) && !enc.slots.present(&raw[..12], 1));
        let mut x = vec![1.0f32; 24];
        enc.zero_absent(&raw, &mut x);
        let zeroed: Vec<usize> = (0..24).filter(|&i| x[i] == 0.0).collect();
        // Entity 1 of row 0 is channels 4, 5 and 10; entities 0 and 2 of row 1 are channels
        // 2, 3, 9 and 6, 7, 11 of that row.
        assert_eq!(zeroed, vec![4, 5, 10, 14, 15, 18, 19, 21, 23]);
        let rows = enc.present_rows(&raw);
        assert_eq!(
            rows,
            vec![
                raw[2],
                raw[3],
                raw[9],
                raw[6],
                raw[7],
                raw[11], // row 0: entities 0 and 2
                raw[12 + 4],
                raw[12 + 5],
                raw[12 + 10] // row 1: entity 1
            ]
        );
        // Mean pooling zeroes nothing.
        let mean = SlotEncoder {
            pool: SlotPool::Mean,
            ..enc
        };
        let mut x = vec![1.0f32; 24];
        mean.zero_absent(&raw, &mut x);
        assert!(x.iter().all(|&v| v == 1.0));
    }

    /// Pooled statistics are those of the group's samples taken together.
    #[test]
    fn pooled_statistics_are_the_groups_together() {
        let mut rms = RunningMeanStd::new(3);
        // Channel 0 ~ {0, 2}, channel 1 ~ {10, 14}, channel 2 ~ {5, 5}.
        rms.update(&[0.0, 10.0, 5.0, 2.0, 14.0, 5.0]);
        let p = rms.pooled(&[vec![0, 1]]);
        // Together: {0, 2, 10, 14}: mean 6.5, population variance 32.75.
        for c in [0, 1] {
            assert!((p.mean[c] - 6.5).abs() < 1e-3, "{}", p.mean[c]);
            assert!((p.var[c] - 32.75).abs() < 1e-2, "{}", p.var[c]);
        }
        assert_eq!(p.mean[2], rms.mean[2]);
        assert_eq!(p.var[2], rms.var[2]);
    }
}

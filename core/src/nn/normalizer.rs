//! Running mean and variance (Chan et al.'s parallel update), for observation and value
//! normalisation.

use serde::{Deserialize, Serialize};

/// Per-dimension running mean and variance over every sample seen.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RunningMeanStd {
    /// Mean per dimension.
    pub mean: Vec<f64>,
    /// Population variance per dimension.
    pub var: Vec<f64>,
    /// Number of samples seen (starts at a tiny epsilon, as in SB3 / rl_games).
    pub count: f64,
}

impl RunningMeanStd {
    /// Fresh statistics (mean 0, variance 1) for `dim` dimensions.
    #[must_use]
    pub fn new(dim: usize) -> Self {
        Self {
            mean: vec![0.0; dim],
            var: vec![1.0; dim],
            count: 1e-4,
        }
    }

    /// Number of dimensions.
    #[must_use]
    pub fn dim(&self) -> usize {
        self.mean.len()
    }

    /// Folds in a batch `[n][dim]`.
    pub fn update(&mut self, batch: &[f32]) {
        if let Some(m) = self.moments(batch) {
            self.merge(&m);
        }
    }

    /// The population moments of a batch `[n][dim]` (`None` if it is empty).
    fn moments(&self, batch: &[f32]) -> Option<RunningMeanStd> {
        let d = self.dim();
        let n = batch.len() / d.max(1);
        if n == 0 {
            return None;
        }
        let mut mean = vec![0.0f64; d];
        for row in batch.chunks_exact(d) {
            for (m, x) in mean.iter_mut().zip(row) {
                *m += f64::from(*x);
            }
        }
        mean.iter_mut().for_each(|m| *m /= n as f64);
        let mut var = vec![0.0f64; d];
        for row in batch.chunks_exact(d) {
            for ((v, m), x) in var.iter_mut().zip(&mean).zip(row) {
                let dx = f64::from(*x) - m;
                *v += dx * dx;
            }
        }
        var.iter_mut().for_each(|v| *v /= n as f64);
        Some(RunningMeanStd {
            mean,
            var,
            count: n as f64,
        })
    }

    /// Folds in every rank's batch `[n][dim]` of a distributed run: each rank's batch moments
    /// are gathered and merged in rank order (the parallel mean/variance of Chan et al.), so every
    /// rank ends with the same statistics, those of the ranks' batches together. In one process
    /// this is [`Self::update`].
    pub fn update_across(&mut self, batch: &[f32], ranks: &dyn crate::dist::Collective) {
        if ranks.size() == 1 {
            self.update(batch);
            return;
        }
        let d = self.dim();
        let mine = self.moments(batch).unwrap_or(RunningMeanStd {
            mean: vec![0.0; d],
            var: vec![0.0; d],
            count: 0.0,
        });
        let mut packed = Vec::with_capacity(1 + 2 * d);
        packed.push(mine.count);
        packed.extend_from_slice(&mine.mean);
        packed.extend_from_slice(&mine.var);
        for r in ranks.all_gather_f64(&packed).chunks_exact(1 + 2 * d) {
            if r[0] > 0.0 {
                self.merge(&RunningMeanStd {
                    count: r[0],
                    mean: r[1..=d].to_vec(),
                    var: r[1 + d..].to_vec(),
                });
            }
        }
    }

    /// Merges another set of statistics into this one (exact for population moments).
    pub fn merge(&mut self, other: &RunningMeanStd) {
        let total = self.count + other.count;
        for i in 0..self.dim() {
            let delta = other.mean[i] - self.mean[i];
            let m2 = self.var[i] * self.count
                + other.var[i] * other.count
                + delta * delta * self.count * other.count / total;
            self.mean[i] += delta * other.count / total;
            self.var[i] = m2 / total;
        }
        self.count = total;
    }

    /// Normalises `x` (`[n][dim]`) in place: `(x - mean) / sqrt(var + 1e-8)`, clamped to `±clip`.
    pub fn normalize(&self, x: &mut [f32], clip: f32) {
        let d = self.dim();
        let scale: Vec<f32> = self
            .var
            .iter()
            .map(|v| (1.0 / (v + 1e-8).sqrt()) as f32)
            .collect();
        let mean: Vec<f32> = self.mean.iter().map(|m| *m as f32).collect();
        for row in x.chunks_exact_mut(d) {
            for ((v, m), s) in row.iter_mut().zip(&mean).zip(&scale) {
                *v = ((*v - m) * s).clamp(-clip, clip);
            }
        }
    }

    /// Scalar statistics only: normalises one value (dimension 0), unclipped.
    #[must_use]
    pub fn normalize_scalar(&self, x: f32) -> f32 {
        ((f64::from(x) - self.mean[0]) / (self.var[0] + 1e-8).sqrt()) as f32
    }

    /// Inverse of [`RunningMeanStd::normalize_scalar`].
    #[must_use]
    pub fn denormalize_scalar(&self, x: f32) -> f32 {
        (f64::from(x) * (self.var[0] + 1e-8).sqrt() + self.mean[0]) as f32
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Rank 0 of two in one test: rank 1's batch is `other`.
    struct TwoRanks(Vec<f64>);
    impl crate::dist::Collective for TwoRanks {
        fn rank(&self) -> usize {
            0
        }
        fn size(&self) -> usize {
            2
        }
        fn sum_f32(&self, _: &mut [f32]) {}
        fn sum_f64(&self, _: &mut [f64]) {}
        fn all_gather_f64(&self, mine: &[f64]) -> Vec<f64> {
            [mine, &self.0].concat()
        }
        fn broadcast_f32(&self, _: &mut [f32]) {}
        fn gather_bytes(&self, _: &[u8]) -> Vec<Vec<u8>> {
            Vec::new()
        }
    }

    #[test]
    fn statistics_merged_across_ranks_equal_those_of_both_batches() {
        let a: Vec<f32> = (0..30).map(|i| (i as f32 * 0.7).sin() * 2.0).collect();
        let b: Vec<f32> = (0..50).map(|i| (i as f32 * 0.3).cos() + 4.0).collect();
        let other = RunningMeanStd::new(2).moments(&b).unwrap();
        let packed = [vec![other.count], other.mean, other.var].concat();
        let mut across = RunningMeanStd::new(2);
        across.update_across(&a, &TwoRanks(packed));
        let mut whole = RunningMeanStd::new(2);
        whole.update(&[a, b].concat());
        assert_eq!(across.count, whole.count);
        for i in 0..2 {
            assert!((across.mean[i] - whole.mean[i]).abs() < 1e-12);
            assert!((across.var[i] - whole.var[i]).abs() < 1e-12);
        }
        // In one process it is `update`.
        let (mut one, mut plain) = (RunningMeanStd::new(1), RunningMeanStd::new(1));
        one.update_across(&[1.0, 2.0, 4.0], &crate::dist::Alone);
        plain.update(&[1.0, 2.0, 4.0]);
        assert_eq!(
            (one.mean, one.var, one.count),
            (plain.mean, plain.var, plain.count)
        );
    }

    #[test]
    fn merged_batches_equal_one_big_batch() {
        let a: Vec<f32> = (0..40)
            .map(|i| (i as f32 * 0.37).sin() * 3.0 + 1.0)
            .collect();
        let b: Vec<f32> = (0..60)
            .map(|i| (i as f32 * 0.11).cos() * 0.5 - 2.0)
            .collect();
        let mut split = RunningMeanStd::new(2);
        split.update(&a);
        split.update(&b);
        let mut whole = RunningMeanStd::new(2);
        whole.update(&[a.clone(), b.clone()].concat());
        for i in 0..2 {
            assert!((split.mean[i] - whole.mean[i]).abs() < 1e-9);
            assert!((split.var[i] - whole.var[i]).abs() < 1e-9);
        }
        // And against a direct computation (ignoring the epsilon prior).
        let col: Vec<f64> = a
            .iter()
            .chain(&b)
            .step_by(2)
            .map(|x| f64::from(*x))
            .collect();
        let m = col.iter().sum::<f64>() / col.len() as f64;
        let v = col.iter().map(|x| (x - m).powi(2)).sum::<f64>() / col.len() as f64;
        assert!((whole.mean[0] - m).abs() < 1e-4 && (whole.var[0] - v).abs() < 1e-3);
    }

    #[test]
    fn normalize_clamps() {
        let mut s = RunningMeanStd::new(1);
        s.update(&[0.0, 2.0]);
        let mut x = vec![1.0, 100.0, -100.0];
        s.normalize(&mut x, 5.0);
        assert!(x[0].abs() < 1e-3 && x[1] == 5.0 && x[2] == -5.0);
        assert!((s.denormalize_scalar(s.normalize_scalar(3.0)) - 3.0).abs() < 1e-5);
    }
}

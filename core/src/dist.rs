//! One training run over several processes (DD-PPO, Wijmans et al. 2020): the collectives the
//! trainer and the algorithms need, as a small trait object passed down like the device, so that
//! zoo-core and the algorithms name no MPI type. The `zoo` binary's `mpi` feature implements it
//! on MPI (`src/mpi.rs`); a run in one process uses [`Alone`], and every collective is then the
//! identity.
//!
//! Every rank steps its own envs with its own seeds; the gradients of each minibatch step are
//! averaged over the ranks as one flat vector ([`GradSync`], inside [`crate::nn::adam::Adam`]), the
//! normaliser statistics merged exactly ([`crate::nn::normalizer::RunningMeanStd::update_across`]),
//! so every rank holds the same parameters, bit for bit.

use std::fmt;
use std::sync::Arc;

/// The processes of one run and the collectives over them. Every rank must call the same
/// collectives in the same order with buffers of the same lengths; each leaves every rank with
/// the same bits.
pub trait Collective: Send + Sync {
    /// This process's rank, `0..size()`.
    fn rank(&self) -> usize;
    /// Number of processes.
    fn size(&self) -> usize;
    /// Sums `buf` elementwise over the ranks, in place.
    fn sum_f32(&self, buf: &mut [f32]);
    /// Sums `buf` elementwise over the ranks, in place.
    fn sum_f64(&self, buf: &mut [f64]);
    /// Every rank's `mine` (the same length on each), concatenated in rank order, on every rank.
    fn all_gather_f64(&self, mine: &[f64]) -> Vec<f64>;
    /// Rank 0's `buf` on every rank (the others' contents are replaced).
    fn broadcast_f32(&self, buf: &mut [f32]);
    /// Every rank's bytes, in rank order, at rank 0; the other ranks get an empty list.
    fn gather_bytes(&self, mine: &[u8]) -> Vec<Vec<u8>>;
}

/// A run in one process: every collective is the identity.
#[derive(Clone, Copy, Debug, Default)]
pub struct Alone;

impl Collective for Alone {
    fn rank(&self) -> usize {
        0
    }
    fn size(&self) -> usize {
        1
    }
    fn sum_f32(&self, _buf: &mut [f32]) {}
    fn sum_f64(&self, _buf: &mut [f64]) {}
    fn all_gather_f64(&self, mine: &[f64]) -> Vec<f64> {
        mine.to_vec()
    }
    fn broadcast_f32(&self, _buf: &mut [f32]) {}
    fn gather_bytes(&self, mine: &[u8]) -> Vec<Vec<u8>> {
        vec![mine.to_vec()]
    }
}

/// The ranks of a run, shared by the trainer and its algorithm.
pub type Ranks = Arc<dyn Collective>;

/// The mean over the ranks of `x` (`x` itself in one process).
#[must_use]
pub fn mean_f64(c: &dyn Collective, x: f64) -> f64 {
    if c.size() == 1 {
        return x;
    }
    let mut b = [x];
    c.sum_f64(&mut b);
    b[0] / c.size() as f64
}

/// Where an optimiser averages its gradients over the ranks before its step: none (one process)
/// or a [`Collective`]. Not part of a config or a checkpoint: equal to any other, skipped by serde.
#[derive(Clone, Default)]
pub struct GradSync(Option<Ranks>);

impl GradSync {
    /// Averages over `ranks` (one process: nothing).
    #[must_use]
    pub fn over(ranks: Ranks) -> Self {
        Self((ranks.size() > 1).then_some(ranks))
    }

    /// The gradients averaged over the ranks, packed into one flat vector for a single
    /// all-reduce and unpacked again; `None` in one process (use `grads` as they are).
    #[must_use]
    pub fn mean(&self, grads: &[Vec<f32>]) -> Option<Vec<Vec<f32>>> {
        let c = self.0.as_ref()?;
        let mut flat: Vec<f32> = Vec::with_capacity(grads.iter().map(Vec::len).sum());
        for g in grads {
            flat.extend_from_slice(g);
        }
        c.sum_f32(&mut flat);
        let inv = 1.0 / c.size() as f32;
        let mut out = Vec::with_capacity(grads.len());
        let mut at = 0;
        for g in grads {
            out.push(flat[at..at + g.len()].iter().map(|x| x * inv).collect());
            at += g.len();
        }
        Some(out)
    }
}

impl fmt::Debug for GradSync {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match &self.0 {
            None => write!(f, "GradSync(one process)"),
            Some(c) => write!(f, "GradSync({} ranks)", c.size()),
        }
    }
}

impl PartialEq for GradSync {
    fn eq(&self, _other: &Self) -> bool {
        true
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::Mutex;

    /// Two "ranks" in one test: rank 1's contributions are fixed numbers.
    struct Two(Mutex<Vec<f32>>);
    impl Collective for Two {
        fn rank(&self) -> usize {
            0
        }
        fn size(&self) -> usize {
            2
        }
        fn sum_f32(&self, buf: &mut [f32]) {
            let other = self.0.lock().unwrap();
            buf.iter_mut().zip(other.iter()).for_each(|(a, b)| *a += b);
        }
        fn sum_f64(&self, buf: &mut [f64]) {
            buf.iter_mut().for_each(|a| *a *= 2.0);
        }
        fn all_gather_f64(&self, mine: &[f64]) -> Vec<f64> {
            [mine, mine].concat()
        }
        fn broadcast_f32(&self, _buf: &mut [f32]) {}
        fn gather_bytes(&self, mine: &[u8]) -> Vec<Vec<u8>> {
            vec![mine.to_vec(), mine.to_vec()]
        }
    }

    #[test]
    fn gradients_are_averaged_as_one_flat_vector() {
        assert!(GradSync::default().mean(&[vec![1.0]]).is_none());
        assert!(GradSync::over(Arc::new(Alone)).mean(&[vec![1.0]]).is_none());
        let s = GradSync::over(Arc::new(Two(Mutex::new(vec![3.0, 5.0, 7.0]))));
        let m = s.mean(&[vec![1.0, 1.0], vec![-1.0]]).unwrap();
        assert_eq!(m, vec![vec![2.0, 3.0], vec![3.0]]);
        assert_eq!(mean_f64(&Alone, 4.0), 4.0);
    }
}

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

    /// Tells the other ranks, without waiting for them, that this rank finished the rollout of
    /// `iteration` (DD-PPO's preemption of stragglers, [`Preemption`]). One process: nothing.
    fn announce_finished(&self, iteration: u64) {
        let _ = iteration;
    }

    /// How many other ranks have said so far that they finished the rollout of `iteration`
    /// ([`Collective::announce_finished`]), without waiting. One process: 0.
    fn finished(&self, iteration: u64) -> usize {
        let _ = iteration;
        0
    }
}

/// DD-PPO's preemption of stragglers (Wijmans et al. 2020; habitat-lab's `sync_frac`): in a run
/// over several processes, a rank ends its rollout early once at least `sync_frac` of the ranks
/// have finished theirs, but never before a quarter of its steps (habitat-lab's
/// `SHORT_ROLLOUT_THRESHOLD`). Every minibatch step waits for the slowest rank, so without it the
/// ranks go at the pace of the slowest one; with it, a rank whose envs step slowly (contact-rich
/// states, a loaded node) contributes a shorter rollout instead. `sync_frac = 1` never preempts.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Preemption {
    /// The fraction of the ranks whose finished rollouts end the others' (habitat-lab: 0.6).
    pub sync_frac: f64,
}

impl Preemption {
    /// Whether a rank of `ranks` preempts at all: several processes and `sync_frac < 1`.
    #[must_use]
    pub fn active(&self, ranks: &dyn Collective) -> bool {
        ranks.size() > 1 && self.sync_frac < 1.0
    }

    /// Whether this rank ends the rollout of `iteration` before its step `t` of `horizon`: at
    /// least `min_steps` (and a quarter of `horizon`) taken, and `sync_frac` of the ranks done.
    #[must_use]
    pub fn stop(
        &self,
        ranks: &dyn Collective,
        iteration: u64,
        t: usize,
        horizon: usize,
        min_steps: usize,
    ) -> bool {
        self.active(ranks)
            && t >= horizon.div_ceil(4).max(min_steps).max(1)
            && ranks.finished(iteration) as f64 >= self.sync_frac * ranks.size() as f64
    }
}

impl Preemption {
    /// The env steps one iteration took over every rank of `ranks`, this rank's being `batch`:
    /// `batch` times the ranks, or under preemption (when ranks' batches differ) their sum.
    #[must_use]
    pub fn steps_over_ranks(&self, ranks: &dyn Collective, batch: usize) -> u64 {
        if !self.active(ranks) {
            return (batch * ranks.size()) as u64;
        }
        let mut all = [batch as f64];
        ranks.sum_f64(&mut all);
        all[0] as u64
    }
}

/// `0..len` cut into `k` consecutive ranges of nearly equal length (the first `len % k` one
/// longer), for a minibatch count that agrees across ranks whose batches differ in size.
#[must_use]
pub fn split_even(len: usize, k: usize) -> Vec<std::ops::Range<usize>> {
    let k = k.max(1);
    (0..k).map(|i| i * len / k..(i + 1) * len / k).collect()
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
    fn split_even_cuts_every_sample_into_k_ranges() {
        for (len, k) in [(10, 4), (12, 4), (3, 1), (1000, 7)] {
            let parts = split_even(len, k);
            assert_eq!(parts.len(), k);
            assert_eq!(parts[0].start, 0);
            assert_eq!(parts[k - 1].end, len);
            for w in parts.windows(2) {
                assert_eq!(w[0].end, w[1].start);
            }
            let (lo, hi) = (len / k, len.div_ceil(k));
            assert!(
                parts.iter().all(|r| (lo..=hi).contains(&r.len())),
                "{parts:?}"
            );
        }
    }

    /// Two ranks, the other one's finished rollouts counted by hand.
    struct Pair(std::sync::atomic::AtomicUsize);
    impl Collective for Pair {
        fn rank(&self) -> usize {
            0
        }
        fn size(&self) -> usize {
            2
        }
        fn sum_f32(&self, _: &mut [f32]) {}
        fn sum_f64(&self, _: &mut [f64]) {}
        fn all_gather_f64(&self, mine: &[f64]) -> Vec<f64> {
            mine.to_vec()
        }
        fn broadcast_f32(&self, _: &mut [f32]) {}
        fn gather_bytes(&self, _: &[u8]) -> Vec<Vec<u8>> {
            Vec::new()
        }
        fn finished(&self, _: u64) -> usize {
            self.0.load(std::sync::atomic::Ordering::Relaxed)
        }
    }

    #[test]
    fn preemption_waits_for_a_quarter_of_the_steps_and_sync_frac_of_the_ranks() {
        let two = Pair(std::sync::atomic::AtomicUsize::new(0));
        let p = Preemption { sync_frac: 0.5 };
        assert!(p.active(&two) && !p.active(&Alone));
        assert!(!Preemption { sync_frac: 1.0 }.active(&two));
        // Nobody else done: never.
        assert!(!p.stop(&two, 1, 31, 32, 0));
        two.0.store(1, std::sync::atomic::Ordering::Relaxed);
        // One of two done (0.5): from step 8 of 32 on, or later when min_steps says so.
        assert!(!p.stop(&two, 1, 7, 32, 0));
        assert!(p.stop(&two, 1, 8, 32, 0));
        assert!(!p.stop(&two, 1, 8, 32, 9));
        // sync_frac 0.6 of two ranks needs 1.2 ranks: one is not enough.
        assert!(!Preemption { sync_frac: 0.6 }.stop(&two, 1, 31, 32, 0));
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

//! The MPI world as zoo's [`Collective`] (cargo feature `mpi`): rsmpi on the system's MPI library,
//! initialised once here at the binary's edge (as rsmpi's examples do) and passed down to the
//! trainer and the algorithm like the device (see [`zoo_core::dist`]).
//!
//! Every sum is a reduction to rank 0 followed by a broadcast of rank 0's result, so every rank
//! holds the same bits whatever order the MPI library adds in (`MPI_Allreduce` promises the same
//! value on every rank only as advice to implementors). MPI is initialised as
//! `MPI_THREAD_SERIALIZED`, and a mutex serialises zoo's calls.

use mpi::collective::SystemOperation;
use mpi::environment::Universe;
use mpi::topology::SimpleCommunicator;
use mpi::traits::{Communicator, CommunicatorCollectives, Destination, Root, Source};
use std::collections::BTreeMap;
use std::sync::{Arc, Mutex};
use zoo_core::ZooError;
use zoo_core::dist::{Collective, Ranks};

/// The tag of [`Collective::gather_bytes`]'s messages.
const TAG_GATHER: i32 = 1;
/// The tag of [`Collective::announce_finished`]'s messages (one `u64`, the iteration).
const TAG_FINISHED: i32 = 2;

/// The MPI world of this process.
struct World {
    /// Serialises every MPI call (MPI runs as `MPI_THREAD_SERIALIZED`); holds the other ranks'
    /// finished rollouts received so far, by iteration.
    lock: Mutex<BTreeMap<u64, usize>>,
    world: SimpleCommunicator,
    rank: usize,
    size: usize,
    /// Kept for the life of the run: dropping it finalises MPI.
    _universe: Universe,
}

// SAFETY: the communicator is an MPI handle; MPI was initialised with MPI_THREAD_SERIALIZED,
// which allows calls from any thread as long as no two run at once, and every method below
// takes `lock` before it calls MPI.
unsafe impl Send for World {}
// SAFETY: as for `Send`: every use of the handle is serialised by `lock`.
unsafe impl Sync for World {}

impl World {
    fn root(&self) -> mpi::topology::Process<'_> {
        self.world.process_at_rank(0)
    }

    /// Sums `buf` at rank 0 and gives its result to every rank.
    fn sum<T>(&self, buf: &mut [T])
    where
        T: mpi::datatype::Equivalence + Copy + Default,
    {
        let _g = self.lock.lock().unwrap_or_else(|e| e.into_inner());
        let root = self.root();
        if self.rank == 0 {
            let mut out = vec![T::default(); buf.len()];
            root.reduce_into_root(&buf[..], &mut out[..], SystemOperation::sum());
            buf.copy_from_slice(&out);
        } else {
            root.reduce_into(&buf[..], SystemOperation::sum());
        }
        root.broadcast_into(buf);
    }
}

impl Collective for World {
    fn rank(&self) -> usize {
        self.rank
    }
    fn size(&self) -> usize {
        self.size
    }
    fn sum_f32(&self, buf: &mut [f32]) {
        self.sum(buf);
    }
    fn sum_f64(&self, buf: &mut [f64]) {
        self.sum(buf);
    }
    fn all_gather_f64(&self, mine: &[f64]) -> Vec<f64> {
        let _g = self.lock.lock().unwrap_or_else(|e| e.into_inner());
        let mut out = vec![0.0; mine.len() * self.size];
        self.world.all_gather_into(mine, &mut out[..]);
        out
    }
    fn broadcast_f32(&self, buf: &mut [f32]) {
        let _g = self.lock.lock().unwrap_or_else(|e| e.into_inner());
        self.root().broadcast_into(buf);
    }
    fn gather_bytes(&self, mine: &[u8]) -> Vec<Vec<u8>> {
        let _g = self.lock.lock().unwrap_or_else(|e| e.into_inner());
        if self.rank != 0 {
            self.root().send_with_tag(mine, TAG_GATHER);
            return Vec::new();
        }
        let mut all = vec![mine.to_vec()];
        for r in 1..self.size {
            let (bytes, _) = self
                .world
                .process_at_rank(r as i32)
                .receive_vec_with_tag::<u8>(TAG_GATHER);
            all.push(bytes);
        }
        all
    }
    fn announce_finished(&self, iteration: u64) {
        let _g = self.lock.lock().unwrap_or_else(|e| e.into_inner());
        // One u64 per other rank: below every MPI library's eager limit, so the send returns
        // without waiting for a matching receive.
        for r in (0..self.size).filter(|&r| r != self.rank) {
            self.world
                .process_at_rank(r as i32)
                .send_with_tag(&iteration, TAG_FINISHED);
        }
    }
    fn finished(&self, iteration: u64) -> usize {
        let mut counts = self.lock.lock().unwrap_or_else(|e| e.into_inner());
        while let Some((msg, _)) = self
            .world
            .any_process()
            .immediate_matched_probe_with_tag(TAG_FINISHED)
        {
            let (it, _) = msg.matched_receive::<u64>();
            *counts.entry(it).or_default() += 1;
        }
        // Announcements of earlier iterations (from ranks that finished after this one's last
        // look) are done with.
        counts.retain(|&it, _| it >= iteration);
        counts.get(&iteration).copied().unwrap_or(0)
    }
}

/// Initialises MPI and returns its world (this process's rank among them).
///
/// # Errors
/// MPI was initialised already, or cannot give the thread level zoo needs.
pub fn world() -> Result<Ranks, ZooError> {
    let (universe, level) = mpi::initialize_with_threading(mpi::Threading::Serialized)
        .ok_or_else(|| ZooError::Other("MPI is initialised already".into()))?;
    if matches!(level, mpi::Threading::Single | mpi::Threading::Funneled) {
        return Err(ZooError::Other(format!(
            "the MPI library gives thread level {level:?}; zoo needs Serialized"
        )));
    }
    let world = universe.world();
    let (rank, size) = (world.rank() as usize, world.size() as usize);
    Ok(Arc::new(World {
        lock: Mutex::new(BTreeMap::new()),
        world,
        rank,
        size,
        _universe: universe,
    }))
}

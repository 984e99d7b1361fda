//! The tensor backend, chosen once here at the edge and passed down as a [`Device`].
//!
//! `ndarray` (burn-ndarray with the system OpenBLAS) is the default: it measured fastest on the
//! 2-core machine zoo is developed on (see README, "Benchmarks"); `flex` (burn's pure-Rust CPU
//! backend) is the alternative, compiled in only with the binary's cargo feature `flex`
//! (`cargo build --release --features flex`).

use clap::ValueEnum;
use zoo_core::burn::tensor::Device;

/// A CPU tensor backend.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, ValueEnum)]
pub enum Backend {
    /// burn-ndarray + OpenBLAS.
    #[default]
    Ndarray,
    /// burn-flex (pure Rust; with the cargo feature `flex`).
    #[cfg(feature = "flex")]
    Flex,
}

impl Backend {
    /// The training device (autodiff enabled) of this backend.
    #[must_use]
    pub fn device(self) -> Device {
        match self {
            #[allow(
                deprecated,
                reason = "burn-ndarray + OpenBLAS measured fastest here; see README"
            )]
            Backend::Ndarray => Device::ndarray().autodiff(),
            #[cfg(feature = "flex")]
            Backend::Flex => Device::flex().autodiff(),
        }
    }
}

unsafe extern "C" {
    fn openblas_set_num_threads(num_threads: std::ffi::c_int);
}

/// Sets the number of worker threads (rayon's pool) for env stepping and zoo's fused network
/// kernels, which split each matrix product into blocks on that pool. `0` means one per core.
/// OpenBLAS itself runs on the calling thread: its own workers spin after every call, and so took
/// a core from the env steps between inference calls (measured: training 0.69x the env-only rate
/// on 2 threads with OpenBLAS threading, see README "Training throughput"). burn's ndarray
/// backend (the `autodiff` kernel) is therefore single-threaded in its matrix products. Call
/// once, before any parallel work.
pub fn set_threads(threads: usize) {
    let n = if threads == 0 {
        std::thread::available_parallelism().map_or(1, |n| n.get())
    } else {
        threads
    };
    // A second call (tests running several commands in one process) keeps the first pool.
    let _ = rayon::ThreadPoolBuilder::new()
        .num_threads(n)
        .build_global();
    // SAFETY: plain setter of OpenBLAS's thread count, no pointers involved.
    unsafe { openblas_set_num_threads(1) };
}

/// Whether this process was started by an MPI launcher (`mpirun`, `srun --mpi=pmix`), and as
/// how many processes if the launcher says: OpenMPI's `OMPI_COMM_WORLD_SIZE`, PMIx's `PMIX_RANK`,
/// PMI's `PMI_SIZE`.
#[must_use]
pub fn mpi_launched() -> Option<Option<usize>> {
    let size = |v: &str| std::env::var(v).ok().and_then(|s| s.parse::<usize>().ok());
    if let Some(n) = size("OMPI_COMM_WORLD_SIZE").or_else(|| size("PMI_SIZE")) {
        return Some(Some(n));
    }
    std::env::var_os("PMIX_RANK").map(|_| None)
}

/// The processes of this training run, chosen once here at the edge like the device: the MPI
/// world when an MPI launcher started this process (cargo feature `mpi`, [`crate::mpi`]), else
/// this process alone. A build without the feature started as several MPI processes refuses
/// (each would train the same run on its own).
pub fn ranks() -> Result<zoo_core::dist::Ranks, zoo_core::ZooError> {
    #[cfg(feature = "mpi")]
    if mpi_launched().is_some() {
        return crate::mpi::world();
    }
    #[cfg(not(feature = "mpi"))]
    if let Some(Some(n)) = mpi_launched()
        && n > 1
    {
        return Err(zoo_core::ZooError::Config(zoo_core::ConfigError::Invalid {
            key: "mpirun".into(),
            reason: format!(
                "started as {n} MPI processes, but this zoo was built without the cargo feature \
                 `mpi` (cargo build --release --features mpi; docs/src/distributed.md)"
            ),
        }));
    }
    Ok(std::sync::Arc::new(zoo_core::dist::Alone))
}

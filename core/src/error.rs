//! The error type of zoo's library crates.

use crate::config::ConfigError;
use std::path::PathBuf;

/// Everything that can go wrong in zoo, each naming what is wrong and where.
#[derive(Debug, thiserror::Error)]
pub enum ZooError {
    /// A bad configuration value or key.
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// No env of that name is registered.
    #[error("unknown env `{name}`; registered envs: {}", known.join(", "))]
    UnknownEnv {
        /// The name asked for.
        name: String,
        /// Registered names.
        known: Vec<String>,
    },
    /// No algorithm of that name is registered.
    #[error("unknown algorithm `{name}`; registered algorithms: {}", known.join(", "))]
    UnknownAlgo {
        /// The name asked for.
        name: String,
        /// Registered names.
        known: Vec<String>,
    },
    /// Two plugins registered the same name.
    #[error("two {kind} plugins are registered as `{name}`: plugin names must be unique")]
    DuplicatePlugin {
        /// `env`, `algorithm` or `reward term`.
        kind: &'static str,
        /// The duplicated name.
        name: String,
    },
    /// The algorithm cannot drive this env (e.g. a single-agent algorithm on a multi-agent env).
    #[error("{0}")]
    Incompatible(String),
    /// A file could not be read or written.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// A checkpoint or run directory is missing or malformed.
    #[error("checkpoint {path}: {reason}")]
    Checkpoint {
        /// The file or folder.
        path: PathBuf,
        /// What is wrong.
        reason: String,
    },
    /// Another process (or another lock in this one) holds the directory's [`crate::lock::DirLock`].
    #[error(
        "{path} is in use by another zoo process ({}); one writer per directory: wait for it to finish or stop it",
        holder.map_or_else(|| "pid unknown".to_string(), |p| format!("pid {p}"))
    )]
    Busy {
        /// The locked directory.
        path: PathBuf,
        /// The holder's pid, as it wrote it into the lock file.
        holder: Option<u32>,
    },
    /// A NaN or infinity appeared in training.
    #[error(
        "non-finite value (NaN or infinity) in {quantity} at iteration {iteration}; training stopped, the last good checkpoint is kept"
    )]
    NonFinite {
        /// The quantity, e.g. `observation of agent 0` or `loss/policy`.
        quantity: String,
        /// Training iteration.
        iteration: u64,
    },
    /// Training stopped on request ([`crate::run::request_stop`], e.g. on SIGTERM) at the end of
    /// an iteration, after writing a checkpoint: the run is resumable, not broken.
    #[error(
        "stopped at the end of iteration {iteration} ({env_steps} env steps) on request; checkpoint {} written: `--resume {}` continues the run (a PBT member: its own command line)",
        checkpoint.display(),
        run_dir.display()
    )]
    Stopped {
        /// The last iteration done.
        iteration: u64,
        /// Env steps done.
        env_steps: u64,
        /// The checkpoint folder written at the stop.
        checkpoint: PathBuf,
        /// The run directory.
        run_dir: PathBuf,
    },
    /// An environment failed to build or step.
    #[error("env: {0}")]
    Env(String),
    /// Anything else.
    #[error("{0}")]
    Other(String),
}

impl ZooError {
    /// Whether the error is the user's input (config, names, files): the CLI exits with code 2.
    #[must_use]
    pub fn is_input_error(&self) -> bool {
        matches!(
            self,
            ZooError::Config(_)
                | ZooError::UnknownEnv { .. }
                | ZooError::UnknownAlgo { .. }
                | ZooError::Incompatible(_)
                | ZooError::Checkpoint { .. }
                | ZooError::Busy { .. }
        )
    }

    /// An I/O error on `path`.
    pub fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        ZooError::Io {
            path: path.into(),
            source,
        }
    }
}

/// Result with [`ZooError`].
pub type Result<T, E = ZooError> = std::result::Result<T, E>;

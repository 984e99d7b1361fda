//! The `zoo` binary's library: the command line ([`cli`], parsing and dispatch only), the run
//! helpers the subcommands share ([`run`]), the backend choice and the built-in presets.
//! It links every plugin crate, so their registrations are present.

pub mod backend;
pub mod bench;
pub mod cli;
pub mod experiment;
pub mod memory;
#[cfg(feature = "mpi")]
pub mod mpi;
pub mod pbt;
pub mod plot;
pub mod presets;
pub mod replay;
pub mod run;
pub mod signals;

// Link the plugin crates: inventory drops registrations of crates that are never named.
use zoo_algos as _;
use zoo_envs as _;
use zoo_plugin_ippo as _;
use zoo_plugin_object_spin_penalty as _;
use zoo_plugin_point_goal as _;

//! Networks on burn: an MLP with optional D2RL inputs, policy heads, a value head, running
//! normalisers, and the flat parameter/optimiser plumbing the algorithms share.
//!
//! Parameters are initialised from zoo's own seeded generators (not burn's global RNG), so a run is
//! reproducible from its seed on any backend. The backend is whatever [`burn::tensor::Device`] the
//! caller passes in: the CLI chooses it once.

mod adam;
pub mod fused;
mod fused_mlp;
pub mod gradcheck;
mod heads;
mod init;
mod mlp;
mod normalizer;
mod params;
pub mod slots;

pub use adam::{Adam, AdamState};
pub use heads::{
    ActionDist, Actor, ActorConfig, ActorCritic, Critic, CriticConfig, sample_actions,
};
pub use init::Init;
pub use mlp::{Activation, Mlp, MlpConfig};
pub use normalizer::RunningMeanStd;
pub use params::{FlatParams, global_norm, grads_of, load_params, params_of};
pub use slots::{SlotEncoder, SlotPool, SlotWorkspace};

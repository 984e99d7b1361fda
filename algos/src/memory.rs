//! What PPO's and HAPPO/MAPPO's networks and optimiser state will take, counted from the config
//! and the env's spec before they are built (each plugin's `network_memory`): the parameters of
//! every actor, critic and slot encoder, and the activations of a minibatch pass. The `zoo`
//! binary's memory check refuses a run whose networks cannot fit (`--set
//! 'ppo.hidden=[100000000, 100000000]'` was killed by the kernel while they were allocated).
//!
//! Only shapes are computed here; a config or env the algorithm would refuse is left for its
//! `build` to refuse with its own message (then nothing is counted for what cannot be built).

use crate::ma::MaConfig;
use crate::ppo::{Network, PpoConfig};
use zoo_core::algo::AlgoContext;
use zoo_core::config::from_table;
use zoo_core::env::ObsSlots;
use zoo_core::nn::fused::{FusedMlp, NetworkMemory};
use zoo_core::nn::{Activation, SlotEncoder, SlotPool};
use zoo_core::{Space, ZooError};

/// The MLP of `hidden` layers from `d_input` to `d_output` features.
fn mlp(d_input: usize, hidden: &[usize], d_output: usize, act: Activation, d2rl: bool) -> FusedMlp {
    FusedMlp {
        d_input,
        hidden: hidden.to_vec(),
        d_output,
        activation: act,
        d2rl,
    }
}

/// The slot encoder `layers` (hidden sizes then the embedding) would build over `slots` of an
/// input of `d_obs` channels; `None` where there is none or it cannot be built.
fn encoder(
    layers: &[usize],
    slots: Option<&ObsSlots>,
    d_obs: usize,
    act: Activation,
    pool: SlotPool,
) -> Option<SlotEncoder> {
    let (&embed, hidden) = layers.split_last()?;
    SlotEncoder::new(slots?.clone(), d_obs, hidden.to_vec(), embed, act, pool).ok()
}

/// The keys that size the networks of algorithm `section`: its `hidden`, and its `slot_encoder`
/// when it has one.
fn keys(section: &str, slot_encoder: &[usize]) -> String {
    if slot_encoder.is_empty() {
        format!("{section}.hidden")
    } else {
        format!("{section}.hidden` / `{section}.slot_encoder")
    }
}

/// Extra parameters beside a policy MLP: a Gaussian policy's log-std.
fn log_std(action: &Space) -> usize {
    match action {
        Space::Box { .. } => action.flat_dim(),
        Space::Discrete(_) => 0,
    }
}

/// Rows of a minibatch pass (the minibatch, capped at the batch). The rollout's pass over one
/// row per env is counted with the envs (the memory check's per-env share, which names
/// `train.num_envs`), not here.
fn rows(minibatch: usize, horizon: usize, num_envs: usize) -> u64 {
    let batch = (horizon as u64).saturating_mul(num_envs as u64);
    (minibatch as u64).min(batch)
}

/// PPO's networks: the shared trunk (policy and value outputs) or an actor and a critic, behind
/// one slot encoder.
pub(crate) fn ppo(ctx: &AlgoContext) -> Result<NetworkMemory, ZooError> {
    let cfg: PpoConfig = from_table(&ctx.config, "ppo")?;
    let mut m = NetworkMemory::new(keys("ppo", &cfg.slot_encoder));
    let Some(agent) = ctx.spec.agents.first() else {
        return Ok(m);
    };
    let obs = agent.observation.flat_dim();
    let (act, d2rl) = (cfg.activation, cfg.d2rl);
    let enc = encoder(
        &cfg.slot_encoder,
        agent.slots.as_ref(),
        obs,
        act,
        cfg.slot_pool,
    );
    let d_in = enc.as_ref().map_or(obs, SlotEncoder::d_output);
    let p = agent.action.param_dim();
    let n = rows(cfg.minibatch_size, cfg.horizon, ctx.num_envs);
    let extra = log_std(&agent.action);
    match cfg.network {
        Network::Shared => m.add(
            &mlp(d_in, &cfg.hidden, p + 1, act, d2rl),
            enc.as_ref(),
            extra,
            n,
        ),
        Network::Separate => {
            m.add(
                &mlp(d_in, &cfg.hidden, p, act, d2rl),
                enc.as_ref(),
                extra,
                n,
            );
            m.add(&mlp(d_in, &cfg.hidden, 1, act, d2rl), None, 0, n);
        }
    }
    Ok(m)
}

/// HAPPO's and MAPPO's networks (`section` names which): an actor per agent (one when MAPPO
/// shares it) and the centralised critic on the state, each behind its own slot encoder.
pub(crate) fn ma(ctx: &AlgoContext, section: &str) -> Result<NetworkMemory, ZooError> {
    let cfg: MaConfig = from_table(&ctx.config, section)?;
    let mut m = NetworkMemory::new(keys(section, &cfg.slot_encoder));
    let (act, d2rl, pool) = (cfg.activation, cfg.d2rl, cfg.slot_pool);
    let n = rows(cfg.minibatch_size, cfg.horizon, ctx.num_envs);
    let actors = if cfg.share_params {
        1
    } else {
        ctx.spec.num_agents()
    };
    for agent in ctx.spec.agents.iter().take(actors) {
        let obs = agent.observation.flat_dim();
        let enc = encoder(&cfg.slot_encoder, agent.slots.as_ref(), obs, act, pool);
        let d_in = enc.as_ref().map_or(obs, SlotEncoder::d_output);
        let policy = mlp(d_in, &cfg.hidden, agent.action.param_dim(), act, d2rl);
        m.add(&policy, enc.as_ref(), log_std(&agent.action), n);
    }
    let state = ctx.spec.state.flat_dim();
    let enc = encoder(
        &cfg.slot_encoder,
        ctx.spec.state_slots.as_ref(),
        state,
        act,
        pool,
    );
    let d_in = enc.as_ref().map_or(state, SlotEncoder::d_output);
    m.add(&mlp(d_in, &cfg.hidden, 1, act, d2rl), enc.as_ref(), 0, n);
    Ok(m)
}

pub(crate) fn happo(ctx: &AlgoContext) -> zoo_core::error::Result<NetworkMemory> {
    ma(ctx, "happo")
}

pub(crate) fn mappo(ctx: &AlgoContext) -> zoo_core::error::Result<NetworkMemory> {
    ma(ctx, "mappo")
}

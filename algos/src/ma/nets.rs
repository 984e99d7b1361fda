//! HAPPO's and MAPPO's networks: an actor per agent (or one shared) and the centralised critic,
//! each a fused MLP behind an optional slot encoder, with its learning rate and input normaliser.

use super::MaConfig;
use crate::scaffold::{InputNorm, slot_encoder};
use zoo_core::algo::AlgoContext;
use zoo_core::dist::Collective;
use zoo_core::nn::fused::{FusedMlp, FusedNet};
use zoo_core::nn::{FlatParams, Init, SlotEncoder, params_of};
use zoo_core::rng::Rng;
use zoo_core::{ObsSlots, ZooError};

/// A network with its learning rate and input normaliser.
#[derive(Clone, Debug)]
pub(super) struct Net {
    /// Shape, flat parameters (MLP tensors, then the log-std for a Gaussian actor), Adam, buffers.
    pub(super) f: FusedNet,
    pub(super) lr: f64,
    /// The input statistics, with the slot encoder's channel groups pooled.
    pub(super) input: InputNorm,
}

impl Net {
    /// A network reading `d_raw` channels: `mlp` with `params`, behind `encoder` if given (its
    /// parameters drawn from `rng`).
    fn new(
        mlp: FusedMlp,
        params: FlatParams,
        encoder: Option<SlotEncoder>,
        init: Init,
        rng: &mut Rng,
        lr: f64,
        d_raw: usize,
    ) -> Self {
        let input = InputNorm::new(d_raw, encoder.as_ref());
        let mut f = FusedNet::new(mlp, params);
        if let Some(enc) = encoder {
            let p = enc.init_params(init, rng);
            f = f.with_encoder(enc, p);
        }
        Self { f, lr, input }
    }

    /// Updates the input statistics with the raw inputs `raw` (every rank's, in a distributed
    /// run) and recomputes the normalising ones.
    pub(super) fn update_stats(&mut self, raw: &[f32], ranks: &dyn Collective) {
        self.input.update(raw, self.f.encoder.as_ref(), ranks);
    }

    pub(super) fn forward(&mut self, x: &[f32], n: usize) -> &[f32] {
        self.f.forward(x, n)
    }

    pub(super) fn log_std(&self) -> Option<&[f32]> {
        self.f.log_std()
    }

    /// The slot encoder `{section}.slot_encoder` asks for over `what` (`dim` channels, `slots`).
    fn encoder(
        cfg: &MaConfig,
        section: &str,
        env: &str,
        what: &str,
        slots: Option<&ObsSlots>,
        dim: usize,
    ) -> Result<Option<SlotEncoder>, ZooError> {
        slot_encoder(
            &cfg.slot_encoder,
            slots,
            dim,
            cfg.activation,
            cfg.slot_pool,
            || {
                format!(
                    "`{section}.slot_encoder` reads the entities an env declares, and env `{env}` declares none in {what}; leave `{section}.slot_encoder = []`"
                )
            },
            |reason| format!("`{section}.slot_encoder` on env `{env}`, {what}: {reason}"),
        )
    }

    /// Agent `a`'s actor, drawn from `rng`.
    pub(super) fn actor(
        cfg: &MaConfig,
        section: &str,
        ctx: &AlgoContext,
        a: usize,
        rng: &mut Rng,
    ) -> Result<Net, ZooError> {
        let agent = &ctx.spec.agents[a];
        let od = agent.observation.flat_dim();
        let what = format!("agent `{}`'s observation", agent.name);
        let enc = Self::encoder(
            cfg,
            section,
            &ctx.spec.name,
            &what,
            agent.slots.as_ref(),
            od,
        )?;
        let d_in = enc.as_ref().map_or(od, SlotEncoder::d_output);
        let shape = cfg.shape();
        let actor = shape
            .actor(d_in, &agent.action, cfg.log_std_init as f32)
            .init(&ctx.device, rng);
        Ok(Self::new(
            shape.fused(d_in, agent.action.param_dim()),
            params_of(&actor),
            enc,
            cfg.init,
            rng,
            cfg.lr,
            od,
        ))
    }

    /// The centralised critic on the global state, drawn from `rng`.
    pub(super) fn critic(
        cfg: &MaConfig,
        section: &str,
        ctx: &AlgoContext,
        rng: &mut Rng,
    ) -> Result<Net, ZooError> {
        let sd = ctx.spec.state.flat_dim();
        let slots = ctx.spec.state_slots.as_ref();
        let enc = Self::encoder(cfg, section, &ctx.spec.name, "the state", slots, sd)?;
        let d_in = enc.as_ref().map_or(sd, SlotEncoder::d_output);
        let shape = cfg.shape();
        let critic = shape.critic(d_in).init(&ctx.device, rng);
        Ok(Self::new(
            shape.fused(d_in, 1),
            params_of(&critic),
            enc,
            cfg.init,
            rng,
            cfg.critic_lr,
            sd,
        ))
    }
}

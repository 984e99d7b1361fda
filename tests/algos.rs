//! Algorithm-level tests through the public API: HAPPO / MAPPO semantics and state round trips.

use zoo as _;
use zoo_algos::ma::{MaConfig, MultiAgentPpo, Variant};
use zoo_algos::pieces::{KlEstimator, adaptive_lr};
use zoo_algos::ppo::{Network, Ppo, PpoConfig};
use zoo_core::algo::{AlgoContext, Algorithm};
use zoo_core::burn::tensor::Device;
use zoo_core::config::table_of;
use zoo_core::env::Done;
use zoo_core::nn::SlotPool;
use zoo_core::{
    AgentSpec, EnvOut, EnvSpec, MultiAgentEnv, ObsSlots, Registry, SlotAbsence, SlotBlock, Space,
    VecEnv,
};
use zoo_plugin_ippo::{Ippo, IppoConfig};

/// Two heterogeneous agents: `mover` (obs 3, Box(2) action) and `chooser` (obs 2, Discrete(3)).
struct Toy {
    spec: EnvSpec,
    pos: [f32; 2],
    t: usize,
}

impl Toy {
    fn boxed() -> Box<dyn MultiAgentEnv> {
        let spec = EnvSpec {
            name: "toy".into(),
            agents: vec![
                AgentSpec {
                    name: "mover".into(),
                    observation: Space::unbounded(3),
                    action: Space::uniform_box(2, -1.0, 1.0),
                    slots: None,
                },
                AgentSpec {
                    name: "chooser".into(),
                    observation: Space::unbounded(2),
                    action: Space::Discrete(3),
                    slots: None,
                },
            ],
            state: Space::unbounded(5),
            max_episode_steps: 10,
            info: vec![],
            state_slots: None,
        };
        Box::new(Toy {
            spec,
            pos: [0.0; 2],
            t: 0,
        })
    }

    fn write(&self, out: &mut EnvOut<'_>) {
        let o = [
            self.pos[0],
            self.pos[1],
            self.t as f32 / 10.0,
            self.pos[0] - self.pos[1],
            1.0,
        ];
        out.obs.copy_from_slice(&o);
        out.state.copy_from_slice(&o);
    }
}

impl MultiAgentEnv for Toy {
    fn spec(&self) -> &EnvSpec {
        &self.spec
    }
    fn reset(&mut self, seed: Option<u64>, mut out: EnvOut<'_>) {
        let s = seed.unwrap_or(7) as f32;
        self.pos = [(s * 0.37).sin(), (s * 0.11).cos()];
        self.t = 0;
        self.write(&mut out);
        out.rewards.fill(0.0);
    }
    fn step(&mut self, a: &[f32], mut out: EnvOut<'_>) -> Done {
        self.pos[0] += 0.1 * a[0].clamp(-1.0, 1.0);
        self.pos[1] += 0.1 * a[1].clamp(-1.0, 1.0);
        self.t += 1;
        let r = -(self.pos[0].abs() + self.pos[1].abs()) + if a[2] == 1.0 { 0.1 } else { 0.0 };
        out.rewards.fill(r);
        self.write(&mut out);
        Done {
            terminated: false,
            truncated: self.t >= 10,
        }
    }
}

fn small() -> MaConfig {
    MaConfig {
        hidden: vec![16, 16],
        horizon: 16,
        minibatch_size: 32,
        epochs: 3,
        critic_epochs: 2,
        entropy_coef: 0.01,
        ..MaConfig::default()
    }
}

fn ma(
    variant: Variant,
    cfg: &MaConfig,
    spec: EnvSpec,
) -> Result<MultiAgentPpo, zoo_core::ZooError> {
    MultiAgentPpo::new(
        variant,
        AlgoContext {
            spec,
            config: table_of(cfg),
            device: Device::default().autodiff(),
            seed: 5,
            num_envs: 4,
            total_steps: 1000,
        },
    )
}

fn toy_envs() -> VecEnv {
    let mut v = VecEnv::new((0..4).map(|_| Toy::boxed()).collect(), false);
    v.reset(3);
    v
}

#[test]
fn mappo_parameter_sharing_is_refused_for_different_spaces() {
    let cfg = MaConfig {
        share_params: true,
        ..small()
    };
    let err = ma(Variant::Mappo, &cfg, toy_envs().spec().clone())
        .err()
        .expect("refused")
        .to_string();
    assert!(
        err.contains("mappo.share_params") && err.contains("mover") && err.contains("chooser"),
        "{err}"
    );
    let err = ma(Variant::Happo, &cfg, toy_envs().spec().clone())
        .err()
        .expect("refused")
        .to_string();
    assert!(err.contains("happo.share_params"), "{err}");
}

/// Save after one iteration, load into a fresh algorithm, continue: the same parameters as two
/// iterations straight.
#[test]
fn save_and_load_continue_exactly() {
    for variant in [Variant::Happo, Variant::Mappo] {
        let dir = tempfile::tempdir().unwrap();
        let (mut envs_a, mut envs_b) = (toy_envs(), toy_envs());
        let mut a = ma(variant, &small(), envs_a.spec().clone()).unwrap();
        a.iterate(&mut envs_a, 1).unwrap();
        a.iterate(&mut envs_a, 2).unwrap();
        let mut b = ma(variant, &small(), envs_b.spec().clone()).unwrap();
        let stats = b.iterate(&mut envs_b, 1).unwrap();
        if variant == Variant::Happo {
            let m0 = stats
                .scalars
                .iter()
                .filter(|s| s.name.starts_with("happo/factor_mean/") && !s.name.ends_with("final"));
            let first = stats
                .scalars
                .iter()
                .find(|s| s.name.starts_with("happo/order/") && s.value == 0.0)
                .unwrap();
            let agent = first.name.trim_start_matches("happo/order/");
            let m_first = m0.clone().find(|s| s.name.ends_with(agent)).unwrap();
            assert_eq!(
                m_first.value, 1.0,
                "the first agent in the order is weighted by M = 1"
            );
            assert!(m0.count() == 2);
        }
        b.save(dir.path()).unwrap();
        let mut c = ma(variant, &small(), envs_b.spec().clone()).unwrap();
        c.load(dir.path()).unwrap();
        c.iterate(&mut envs_b, 2).unwrap();
        for agent in 0..2 {
            assert_eq!(
                a.actor_params(agent),
                c.actor_params(agent),
                "{variant:?} actor {agent}"
            );
        }
        assert_eq!(a.critic_params(), c.critic_params(), "{variant:?} critic");
    }
}

/// The toy's spec with slots declared: the mover's two positions (entities of one channel, its
/// time channel outside), the chooser's two channels, and the state's first four channels.
fn toy_spec_with_slots(state: bool) -> EnvSpec {
    let slots = |count| {
        Some(ObsSlots {
            count,
            blocks: vec![SlotBlock {
                offset: 0,
                width: 1,
            }],
            absent: None,
        })
    };
    let mut spec = toy_envs().spec().clone();
    spec.agents[0].slots = slots(2);
    spec.agents[1].slots = slots(2);
    spec.state_slots = if state { slots(4) } else { None };
    spec
}

/// HAPPO and MAPPO with a slot encoder in front of every network, pooling over every slot or
/// over the present entities (an absence rule the toy's positions never meet, so the same
/// entities, through the present-entity statistics): they train (the encoders' weights move), a
/// checkpoint continues exactly, and a state without declared slots is refused by name.
#[test]
fn slot_encoders_train_and_round_trip() {
    for (variant, pool) in [
        (Variant::Happo, SlotPool::Mean),
        (Variant::Mappo, SlotPool::Mean),
        (Variant::Happo, SlotPool::Present),
        (Variant::Mappo, SlotPool::Present),
    ] {
        let cfg = MaConfig {
            slot_encoder: vec![8, 4],
            slot_pool: pool,
            ..small()
        };
        let dir = tempfile::tempdir().unwrap();
        let mut spec = toy_spec_with_slots(true);
        if pool == SlotPool::Present {
            let absent = |count: usize| {
                Some(SlotAbsence {
                    block: 0,
                    values: vec![99.0; count],
                })
            };
            spec.agents[0].slots.as_mut().unwrap().absent = absent(2);
            spec.agents[1].slots.as_mut().unwrap().absent = absent(2);
            spec.state_slots.as_mut().unwrap().absent = absent(4);
        }
        let (mut envs_a, mut envs_b) = (toy_envs(), toy_envs());
        let mut a = ma(variant, &cfg, spec.clone()).unwrap();
        let before = (a.actor_params(0).clone(), a.critic_params().clone());
        // A slot encoder's 4 tensors after the mover's MLP (3 layers) and its log-std.
        assert_eq!(before.0.len(), 6 + 1 + 4);
        assert_eq!(before.1.len(), 6 + 4);
        a.iterate(&mut envs_a, 1).unwrap();
        for (k, (p, p0)) in a.actor_params(0).iter().zip(&before.0).enumerate() {
            assert_ne!(p, p0, "{variant:?}: actor tensor {k} moved");
        }
        for (k, (p, p0)) in a.critic_params().iter().zip(&before.1).enumerate() {
            assert_ne!(p, p0, "{variant:?}: critic tensor {k} moved");
        }
        a.iterate(&mut envs_a, 2).unwrap();
        let mut b = ma(variant, &cfg, spec.clone()).unwrap();
        b.iterate(&mut envs_b, 1).unwrap();
        b.save(dir.path()).unwrap();
        let mut c = ma(variant, &cfg, spec.clone()).unwrap();
        c.load(dir.path()).unwrap();
        c.iterate(&mut envs_b, 2).unwrap();
        for agent in 0..2 {
            assert_eq!(a.actor_params(agent), c.actor_params(agent), "{variant:?}");
        }
        assert_eq!(a.critic_params(), c.critic_params(), "{variant:?} critic");
        if pool == SlotPool::Present {
            // A mean-pooling network refuses the present-pooling checkpoint by name.
            let mean = MaConfig {
                slot_pool: SlotPool::Mean,
                ..cfg.clone()
            };
            let mut d = ma(variant, &mean, spec.clone()).unwrap();
            let err = d.load(dir.path()).unwrap_err().to_string();
            assert!(err.contains("`slot_pool` is `mean` here"), "{err}");
        }
    }
    let cfg = MaConfig {
        slot_encoder: vec![8, 4],
        ..small()
    };
    let err = ma(Variant::Happo, &cfg, toy_spec_with_slots(false))
        .err()
        .expect("refused")
        .to_string();
    assert!(
        err.contains("happo.slot_encoder") && err.contains("the state") && err.contains("`toy`"),
        "{err}"
    );
}

/// With a single agent, HAPPO's actor update is exactly PPO's (same seed, same rollout, no
/// global gradient clipping, which PPO applies to actor and critic jointly).
#[test]
fn happo_with_one_agent_is_ppo() {
    let registry = Registry::collect().unwrap();
    let plugin = registry.env("pendulum").unwrap();
    let cfg_env = (plugin.default_config)(&registry);
    let envs = || {
        let mut v = VecEnv::new(
            (0..4)
                .map(|_| (plugin.build)(&cfg_env, &registry).unwrap())
                .collect(),
            false,
        );
        v.reset(11);
        v
    };
    let ppo_cfg = PpoConfig {
        network: Network::Separate,
        hidden: vec![32, 32],
        horizon: 64,
        minibatch_size: 64,
        epochs: 4,
        max_grad_norm: 0.0,
        ..PpoConfig::default()
    };
    let ma_cfg = MaConfig {
        hidden: vec![32, 32],
        horizon: 64,
        minibatch_size: 64,
        epochs: 4,
        max_grad_norm: 0.0,
        entropy_coef: ppo_cfg.entropy_coef,
        ..MaConfig::default()
    };
    let (mut ea, mut eb) = (envs(), envs());
    let ctx = |config| AlgoContext {
        spec: ea.spec().clone(),
        config,
        device: Device::default().autodiff(),
        seed: 21,
        num_envs: 4,
        total_steps: 10_000,
    };
    let mut ppo = Ppo::new(ctx(table_of(&ppo_cfg))).unwrap();
    let mut happo = MultiAgentPpo::new(Variant::Happo, ctx(table_of(&ma_cfg))).unwrap();
    let before = happo.actor_params(0).clone();
    ppo.iterate(&mut ea, 1).unwrap();
    happo.iterate(&mut eb, 1).unwrap();
    let n_actor = happo.actor_params(0).len();
    assert_ne!(&before, happo.actor_params(0), "the update moved the actor");
    for (k, (p, h)) in ppo.flat_params()[..n_actor]
        .iter()
        .zip(happo.actor_params(0))
        .enumerate()
    {
        for (x, y) in p.iter().zip(h) {
            assert!(
                (x - y).abs() <= 1e-6 * (1.0 + x.abs()),
                "tensor {k}: ppo {x} vs happo {y}"
            );
        }
    }
}

/// The ippo plugin trains through the public API and its checkpoints continue exactly.
#[test]
fn ippo_plugin_iterates_and_round_trips() {
    let cfg = IppoConfig {
        horizon: 16,
        minibatch_size: 32,
        hidden: vec![16],
        ..IppoConfig::default()
    };
    let ctx = |spec| AlgoContext {
        spec,
        config: table_of(&cfg),
        device: Device::default().autodiff(),
        seed: 2,
        num_envs: 4,
        total_steps: 1000,
    };
    let (mut ea, mut eb) = (toy_envs(), toy_envs());
    let mut a = Ippo::new(ctx(ea.spec().clone())).unwrap();
    let mut b = Ippo::new(ctx(eb.spec().clone())).unwrap();
    a.iterate(&mut ea, 1).unwrap();
    let s2 = a.iterate(&mut ea, 2).unwrap();
    assert!(s2.scalars.iter().all(|s| s.value.is_finite()));
    b.iterate(&mut eb, 1).unwrap();
    let dir = tempfile::tempdir().unwrap();
    b.save(dir.path()).unwrap();
    let mut c = Ippo::new(ctx(eb.spec().clone())).unwrap();
    c.load(dir.path()).unwrap();
    let s2c = c.iterate(&mut eb, 2).unwrap();
    assert_eq!(s2.scalars, s2c.scalars, "a resumed ippo continues exactly");
}

/// PPO's adaptive schedule steps on the configured KL. One iteration on Pendulum, one epoch of
/// four minibatches; its KLs do not depend on the threshold (which acts after the epoch), so a
/// first run gives the analytic KL and the k3 estimate, and a threshold with `threshold / 2`
/// between them makes the rule step differently on each: the learning rate then follows the
/// analytic KL by default and k3 with `kl_estimator = "k3"`.
#[test]
fn ppo_schedule_steps_on_the_configured_kl() {
    let registry = Registry::collect().unwrap();
    let plugin = registry.env("pendulum").unwrap();
    let cfg_env = (plugin.default_config)(&registry);
    let run = |kl_estimator: KlEstimator, kl_threshold: f64| {
        let mut envs = VecEnv::new(
            (0..4)
                .map(|_| (plugin.build)(&cfg_env, &registry).unwrap())
                .collect(),
            false,
        );
        envs.reset(2);
        let cfg = PpoConfig {
            hidden: vec![16, 16],
            horizon: 64,
            minibatch_size: 64,
            epochs: 1,
            lr: 3e-3,
            kl_threshold,
            kl_estimator,
            ..PpoConfig::default()
        };
        let mut ppo = Ppo::new(AlgoContext {
            spec: envs.spec().clone(),
            config: table_of(&cfg),
            device: Device::default().autodiff(),
            seed: 8,
            num_envs: 4,
            total_steps: 10_000,
        })
        .unwrap();
        let stats = ppo.iterate(&mut envs, 1).unwrap();
        let get = |name: &str| {
            stats
                .scalars
                .iter()
                .find(|s| s.name == name)
                .unwrap_or_else(|| panic!("no scalar {name}"))
                .value
        };
        (
            get("losses/kl_last_epoch"),
            get("losses/approx_kl"),
            get("charts/learning_rate"),
        )
    };
    let (kl, k3, _) = run(KlEstimator::Analytic, 0.008);
    assert!(
        kl > 0.0 && k3 > 0.0 && (kl - k3).abs() > 0.05 * kl.max(k3),
        "the estimates differ: analytic {kl}, k3 {k3}"
    );
    let th = kl + k3;
    let rule = |kl: f64| adaptive_lr(3e-3, kl, th, 1e-6, 1e-2);
    assert_ne!(rule(kl), rule(k3), "the threshold separates the two");
    let (kl_a, _, lr_a) = run(KlEstimator::Analytic, th);
    let (_, k3_k, lr_k) = run(KlEstimator::K3, th);
    assert_eq!(
        (kl_a, k3_k),
        (kl, k3),
        "the threshold does not change the epoch"
    );
    assert_eq!(lr_a, rule(kl), "analytic KL {kl}, threshold {th}");
    assert_eq!(lr_k, rule(k3), "k3 KL {k3}, threshold {th}");
}

/// HAPPO draws a fresh agent order every iteration (from the run's seed, so a rerun repeats it);
/// `fixed_order` keeps the roster's.
#[test]
fn happo_order_changes_between_iterations_and_repeats_with_the_seed() {
    let orders = |seed: u64, cfg: &MaConfig| -> Vec<u32> {
        let mut envs = toy_envs();
        let mut h = MultiAgentPpo::new(
            Variant::Happo,
            AlgoContext {
                spec: envs.spec().clone(),
                config: table_of(cfg),
                device: Device::default().autodiff(),
                seed,
                num_envs: 4,
                total_steps: 10_000,
            },
        )
        .unwrap();
        (1..=10)
            .map(|it| {
                let stats = h.iterate(&mut envs, it).unwrap();
                // The position of `mover` in this iteration's order (0 first, 1 second).
                stats
                    .scalars
                    .iter()
                    .find(|s| s.name == "happo/order/mover")
                    .unwrap()
                    .value as u32
            })
            .collect()
    };
    let cfg = MaConfig {
        epochs: 1,
        critic_epochs: 1,
        ..small()
    };
    let a = orders(5, &cfg);
    assert!(
        a.contains(&0) && a.contains(&1),
        "the order changes between iterations: {a:?}"
    );
    assert_eq!(orders(5, &cfg), a, "the same seed repeats the orders");
    let b = orders(6, &cfg);
    assert!(b.contains(&0) && b.contains(&1), "{b:?}");
    let fixed = MaConfig {
        fixed_order: true,
        ..cfg
    };
    assert_eq!(
        orders(5, &fixed),
        vec![0; 10],
        "fixed_order: the roster's order"
    );
}

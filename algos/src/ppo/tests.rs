use super::*;
use rand::{Rng as _, SeedableRng};
use zoo_core::nn::SlotPool;
use zoo_core::{AgentSpec, EnvSpec};

/// The small test config: a loss with every term active, no gradient clipping.
fn test_cfg(kernel: Kernel) -> PpoConfig {
    PpoConfig {
        hidden: vec![16, 8],
        kernel,
        entropy_coef: 0.01,
        bounds_loss_coef: 0.5,
        bound: 0.1,
        adam_eps: 1.0,
        max_grad_norm: 0.0,
        lr: 1e-2,
        ..PpoConfig::default()
    }
}

fn ppo(action: Space, kernel: Kernel) -> Ppo {
    ppo_with(&test_cfg(kernel), action)
}

fn ppo_with(cfg: &PpoConfig, action: Space) -> Ppo {
    ppo_on(cfg, "t", AgentSpec::new("a", Space::unbounded(5), action)).unwrap()
}

/// PPO with `cfg` on a one-agent spec named `name` whose agent is `agent` (the state is the
/// agent's observation space).
fn ppo_on(cfg: &PpoConfig, name: &str, agent: AgentSpec) -> Result<Ppo, ZooError> {
    let spec = EnvSpec {
        name: name.into(),
        state: agent.observation.clone(),
        agents: vec![agent],
        max_episode_steps: 10,
        info: vec![],
        state_slots: None,
    };
    Ppo::new(AlgoContext {
        spec,
        config: table_of(cfg),
        device: Device::default().autodiff(),
        seed: 4,
        num_envs: 1,
        total_steps: 100,
    })
}

/// The fused kernel's hand-derived gradients give the same update as burn's autodiff, for
/// both network layouts (a shared trunk takes both losses' gradients).
#[test]
fn fused_and_autodiff_updates_agree() {
    for (action, network) in [
        (Space::uniform_box(3, -1.0, 1.0), Network::Separate),
        (Space::Discrete(4), Network::Separate),
        (Space::uniform_box(3, -1.0, 1.0), Network::Shared),
        (Space::Discrete(4), Network::Shared),
    ] {
        let cfg = |kernel| PpoConfig {
            network,
            ..test_cfg(kernel)
        };
        let (mut a, mut b) = (
            ppo_with(&cfg(Kernel::Fused), action.clone()),
            ppo_with(&cfg(Kernel::Autodiff), action.clone()),
        );
        assert_eq!(a.flat_params(), b.flat_params());
        let batch = random_batch(&mut a, 64, 9);
        let (sa, sb) = (
            a.update_minibatch(&batch, 1).unwrap(),
            b.update_minibatch(&batch, 1).unwrap(),
        );
        for (x, y, what) in [
            (sa.policy_loss, sb.policy_loss, "policy"),
            (sa.value_loss, sb.value_loss, "value"),
            (sa.entropy, sb.entropy, "entropy"),
            (sa.bounds_loss, sb.bounds_loss, "bounds"),
            (sa.kl, sb.kl, "kl"),
            (sa.grad_norm, sb.grad_norm, "grad norm"),
        ] {
            assert!(
                (x - y).abs() < 1e-4 * (1.0 + y.abs()),
                "{action:?} {network:?} {what}: {x} vs {y}"
            );
        }
        assert!(sa.clip_fraction > 0.0, "the test batch exercises clipping");
        let before = ppo_with(&cfg(Kernel::Fused), action.clone());
        for (k, ((pa, pb), p0)) in a
            .flat_params()
            .iter()
            .zip(b.flat_params())
            .zip(before.flat_params())
            .enumerate()
        {
            assert_ne!(pa, p0, "{action:?} {network:?}: tensor {k} moved");
            for (x, y) in pa.iter().zip(pb) {
                assert!(
                    (x - y).abs() < 2e-6,
                    "{action:?} {network:?} tensor {k}: {x} vs {y}"
                );
            }
        }
    }
}

/// A random minibatch of `n` samples acted on by `p`'s current policy, as if from an older
/// policy: old log-probs, outputs and log-std perturbed so that ratios and the KL differ from
/// 1 and 0.
fn random_batch(p: &mut Ppo, n: usize, seed: u64) -> Minibatch {
    let mut rng = Rng::seed_from_u64(seed);
    let obs: Vec<f32> = (0..n * p.obs_dim)
        .map(|_| rng.random_range(-2.0..2.0))
        .collect();
    let mut acts = vec![0.0; n * p.act_dim];
    let mut lp = vec![0.0; n];
    let mut out = vec![0.0; n * p.fused.param_dim];
    p.act_batch(&obs, n, &mut acts, &mut lp, &mut out);
    let mut jitter = |v: &[f32], by: f32| -> Vec<f32> {
        v.iter().map(|x| x + rng.random_range(-by..by)).collect()
    };
    let old_log_std = jitter(p.log_std().unwrap_or(&[]), 0.2);
    Minibatch {
        obs,
        actions: acts,
        old_log_probs: jitter(&lp, 0.4),
        old_outputs: jitter(&out, 0.3),
        old_log_std,
        advantages: jitter(&vec![0.0; n], 1.0),
        returns: jitter(&vec![0.0; n], 1.0),
        old_values: jitter(&vec![0.0; n], 0.3),
    }
}

/// PPO on a 12-channel observation declaring 3 entities (2 + 1 channels each, in two
/// blocks; entity `k` absent when its channel of the second block is `-1 - k`), with a slot
/// encoder `[6, 4]`.
fn ppo_slots(network: Network, action: Space) -> Result<Ppo, ZooError> {
    ppo_slots_pooled(network, action, SlotPool::Mean)
}

/// [`ppo_slots`] with the encoder averaging as `pool` says.
fn ppo_slots_pooled(network: Network, action: Space, pool: SlotPool) -> Result<Ppo, ZooError> {
    let slots = zoo_core::ObsSlots {
        count: 3,
        blocks: vec![
            zoo_core::SlotBlock {
                offset: 2,
                width: 2,
            },
            zoo_core::SlotBlock {
                offset: 9,
                width: 1,
            },
        ],
        absent: Some(zoo_core::SlotAbsence {
            block: 1,
            values: vec![-1.0, -2.0, -3.0],
        }),
    };
    let cfg = PpoConfig {
        network,
        slot_encoder: vec![6, 4],
        slot_pool: pool,
        ..test_cfg(Kernel::Fused)
    };
    let agent = AgentSpec {
        slots: Some(slots),
        ..AgentSpec::new("a", Space::unbounded(12), action)
    };
    ppo_on(&cfg, "t", agent)
}

/// The total loss of `batch` at `params` (a step at learning rate 0, which moves nothing).
fn loss_at(p: &mut Ppo, params: &FlatParams, batch: &Minibatch) -> f64 {
    p.params = params.clone();
    p.lr = 0.0;
    let st = p.update_minibatch(batch, 1).unwrap();
    assert_eq!(&p.params, params, "a step at lr 0 moves nothing");
    let c = &p.cfg;
    st.policy_loss + c.value_loss_weight * st.value_loss - c.entropy_coef * st.entropy
        + c.bounds_loss_coef * st.bounds_loss
}

/// With a slot encoder, the fused update's gradient (read back from one Adam step, which with
/// `adam_eps` 1 is `lr · g / (|g| + 1)` per entry) is the total loss's: the directional
/// derivative along it, by central differences, is `|g|²`, over every tensor and over the
/// encoder's alone (whose gradient arrives through the MLPs' input gradients), for both
/// network layouts.
#[test]
fn slot_encoder_gradients_are_the_losss() {
    use zoo_core::nn::gradcheck::{first_step_gradient, squared_norm, step_along};
    for (action, network) in [
        (Space::uniform_box(3, -1.0, 1.0), Network::Shared),
        (Space::uniform_box(3, -1.0, 1.0), Network::Separate),
        (Space::Discrete(4), Network::Shared),
    ] {
        let mut a = ppo_slots(network, action.clone()).unwrap();
        let n_model = a.fused.n_model;
        assert_eq!(
            a.params.len(),
            n_model + 4,
            "the encoder's 4 tensors come last"
        );
        let batch = random_batch(&mut a, 64, 9);
        let theta0 = a.params.clone();
        let lr = a.lr as f32;
        a.update_minibatch(&batch, 1).unwrap();
        let g = first_step_gradient(&theta0, &a.params, lr);
        let mut probe = ppo_slots(network, action.clone()).unwrap();
        for (what, from) in [("all tensors", 0), ("the encoder", n_model)] {
            let tensors = |k: usize| k >= from;
            let norm2 = squared_norm(&g, tensors);
            assert!(norm2 > 1e-8, "{action:?} {network:?} {what}: a gradient");
            let h = 1e-2 / norm2.sqrt();
            let shifted = |sign: f64| step_along(&theta0, &g, sign * h, tensors);
            let up = loss_at(&mut probe, &shifted(1.0), &batch);
            let down = loss_at(&mut probe, &shifted(-1.0), &batch);
            let fd = (up - down) / (2.0 * h);
            assert!(
                (fd - norm2).abs() < 2e-2 * norm2,
                "{action:?} {network:?} {what}: directional derivative {fd} vs |g|² {norm2}"
            );
        }
    }
}

/// A slot encoder needs an env that declares slots, and the fused kernel; the slot channels
/// are normalised with pooled statistics, the others with their own.
#[test]
fn slot_encoder_errors_and_normalisation() {
    let cfg = PpoConfig {
        slot_encoder: vec![8],
        ..test_cfg(Kernel::Fused)
    };
    let plain = AgentSpec::new("a", Space::unbounded(5), Space::uniform_box(3, -1.0, 1.0));
    let err = ppo_on(&cfg, "plain", plain)
        .err()
        .expect("no slots declared");
    let msg = err.to_string();
    assert!(
        msg.contains("declares none") && msg.contains("`plain`"),
        "{msg}"
    );
    let bad = PpoConfig {
        slot_encoder: vec![8],
        ..test_cfg(Kernel::Autodiff)
    };
    let msg = bad.validate().unwrap_err().to_string();
    assert!(
        msg.contains("ppo.slot_encoder") && msg.contains("fused"),
        "{msg}"
    );
    let no_encoder = PpoConfig {
        slot_pool: SlotPool::Present,
        ..test_cfg(Kernel::Fused)
    };
    let msg = no_encoder.validate().unwrap_err().to_string();
    assert!(
        msg.contains("ppo.slot_pool") && msg.contains("`ppo.slot_encoder` is `[]`"),
        "{msg}"
    );

    let mut p = ppo_slots(Network::Shared, Space::uniform_box(3, -1.0, 1.0)).unwrap();
    let raw: Vec<f32> = (0..40 * 12).map(|i| ((i * 7) % 13) as f32).collect();
    p.obs.rms.update(&raw);
    p.obs.refresh();
    // Channel 2 is entity 0's first channel, 4 entity 1's and 6 entity 2's: one group.
    assert_eq!(p.obs.norm.mean[2], p.obs.norm.mean[4]);
    assert_eq!(p.obs.norm.mean[2], p.obs.norm.mean[6]);
    assert_ne!(p.obs.rms.mean[2], p.obs.rms.mean[4]);
    assert_eq!(
        p.obs.norm.mean[0], p.obs.rms.mean[0],
        "channel 0 is no slot's"
    );
}

/// With `slot_pool = "present"` the slots' channels are normalised with the statistics of
/// the present entities alone, absent entities' channels reach the encoder as zeros, the
/// statistics survive a checkpoint, and an env without an absence rule is refused by name.
#[test]
fn present_pooling_normalises_with_the_present_entities() {
    let mut p = ppo_slots_pooled(
        Network::Shared,
        Space::uniform_box(3, -1.0, 1.0),
        SlotPool::Present,
    )
    .unwrap();
    // 40 rows: entity 1 always absent (channel 10 = -2), entities 0 and 2 present with
    // first channels 100 + i and 200 + i.
    let mut raw = vec![0.5f32; 40 * 12];
    for (i, row) in raw.chunks_exact_mut(12).enumerate() {
        row[2] = 100.0 + i as f32;
        row[4] = -50.0; // entity 1's first channel, at its parked value
        row[6] = 200.0 + i as f32;
        row[10] = -2.0;
    }
    p.update_obs_stats(&raw);
    // Group 0 (channels 2, 4, 6) has the statistics of 100..=139 and 200..=239 together:
    // mean 169.5 (less a hair: the statistics start from a tiny prior count); the parked
    // entity's -50 is not among them.
    for c in [2, 4, 6] {
        assert!(
            (p.obs.norm.mean[c] - 169.5).abs() < 1e-2,
            "{}",
            p.obs.norm.mean[c]
        );
    }
    let x = p.norm_obs(&raw[..12]);
    assert_eq!([x[4], x[5], x[10]], [0.0; 3], "entity 1's channels zeroed");
    assert!(x[2] != 0.0 && x[6] != 0.0);

    let dir = std::env::temp_dir().join(format!("zoo-present-{}", std::process::id()));
    p.save(&dir).unwrap();
    let mut q = ppo_slots_pooled(
        Network::Shared,
        Space::uniform_box(3, -1.0, 1.0),
        SlotPool::Present,
    )
    .unwrap();
    let mut mean = ppo_slots(Network::Shared, Space::uniform_box(3, -1.0, 1.0)).unwrap();
    let msg = mean.load(&dir).unwrap_err().to_string();
    assert!(
        msg.contains("other slot pooling") && msg.contains("`mean` here"),
        "{msg}"
    );
    q.load(&dir).unwrap();
    // Bit for bit (serde_json's `float_roundtrip`: without it, an f64 read back could be one
    // ulp off, as these statistics were, and a resumed run drifted from a straight one).
    let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    assert_eq!(bits(&q.obs.norm.mean), bits(&p.obs.norm.mean));
    assert_eq!(bits(&q.obs.norm.var), bits(&p.obs.norm.var));
    std::fs::remove_dir_all(&dir).unwrap();

    let cfg = PpoConfig {
        slot_encoder: vec![6, 4],
        slot_pool: SlotPool::Present,
        ..test_cfg(Kernel::Fused)
    };
    let agent = AgentSpec {
        slots: Some(zoo_core::ObsSlots {
            count: 2,
            blocks: vec![zoo_core::SlotBlock {
                offset: 0,
                width: 2,
            }],
            absent: None,
        }),
        ..AgentSpec::new("a", Space::unbounded(5), Space::uniform_box(3, -1.0, 1.0))
    };
    let msg = ppo_on(&cfg, "noabsence", agent).err().unwrap().to_string();
    assert!(
        msg.contains("ppo.slot_encoder") && msg.contains("declares when an entity is absent"),
        "{msg}"
    );
}

/// The schedule's KL of a minibatch is the analytic KL(current || rollout), worked out here
/// per sample from the closed forms (or the k3 estimate when so configured).
#[test]
fn minibatch_kl_is_the_analytic_kl() {
    for (action, kernel) in [
        (Space::uniform_box(3, -1.0, 1.0), Kernel::Fused),
        (Space::uniform_box(3, -1.0, 1.0), Kernel::Autodiff),
        (Space::Discrete(4), Kernel::Fused),
        (Space::Discrete(4), Kernel::Autodiff),
    ] {
        let mut p = ppo(action.clone(), kernel);
        let n = 16;
        let batch = random_batch(&mut p, n, 5);
        let d = p.fused.param_dim;
        let mut cur = vec![0.0; n * d];
        p.forward_host(&batch.obs, n, &mut cur, None);
        let log_std = p.log_std().map(<[f32]>::to_vec);
        let mut want = 0.0f64;
        for i in 0..n {
            let (c, o) = (
                &cur[i * d..(i + 1) * d],
                &batch.old_outputs[i * d..(i + 1) * d],
            );
            want += match &log_std {
                Some(ls) => (0..d)
                    .map(|j| {
                        let (s0, s1) = (
                            f64::from(ls[j]).exp(),
                            f64::from(batch.old_log_std[j]).exp(),
                        );
                        let dm = f64::from(o[j] - c[j]);
                        (s1 / s0).ln() + (s0 * s0 + dm * dm) / (2.0 * s1 * s1) - 0.5
                    })
                    .sum::<f64>(),
                None => {
                    let probs = |l: &[f32]| {
                        let z: f64 = l.iter().map(|x| f64::from(*x).exp()).sum();
                        l.iter()
                            .map(|x| f64::from(*x).exp() / z)
                            .collect::<Vec<_>>()
                    };
                    let (pc, po) = (probs(c), probs(o));
                    pc.iter().zip(&po).map(|(a, b)| a * (a / b).ln()).sum()
                }
            };
        }
        want /= n as f64;
        let st = p.update_minibatch(&batch, 1).unwrap();
        assert!(
            (st.kl - want).abs() < 1e-5 * (1.0 + want),
            "{action:?} {kernel:?}: {} vs {want}",
            st.kl
        );
        assert!(
            (st.kl - st.approx_kl).abs() > 1e-3,
            "the two estimates differ on this batch"
        );
        let mut q = ppo_with(
            &PpoConfig {
                kl_estimator: KlEstimator::K3,
                ..test_cfg(kernel)
            },
            action.clone(),
        );
        let batch = random_batch(&mut q, n, 5);
        let st = q.update_minibatch(&batch, 1).unwrap();
        assert_eq!(
            st.kl, st.approx_kl,
            "{action:?} {kernel:?}: k3 when configured"
        );
    }
}

/// The value loss enters the total loss with weight `value_loss_weight` (2.0 by default,
/// MISSION §11), not half of it: one Adam step with lr = eps = 1e4 moves a parameter by its
/// gradient `g` to a relative 1e-4 (`-lr·g / (|g| + eps)`), so the critic head's bias moves by
/// `-2.0 · mean(2 (v - R))` with the values computed here before the step.
#[test]
fn value_loss_weight_is_the_effective_weight() {
    for (kernel, network) in [
        (Kernel::Fused, Network::Separate),
        (Kernel::Autodiff, Network::Separate),
        (Kernel::Fused, Network::Shared),
        (Kernel::Autodiff, Network::Shared),
    ] {
        let cfg = PpoConfig {
            adam_eps: 1e4,
            lr: 1e4,
            clip_value: false,
            network,
            ..test_cfg(kernel)
        };
        assert_eq!(cfg.value_loss_weight, 2.0, "the default is MISSION's 2.0");
        let mut p = ppo_with(&cfg, Space::uniform_box(3, -1.0, 1.0));
        let n = 32;
        let batch = random_batch(&mut p, n, 3);
        let mut v = vec![0.0; n];
        p.values_norm(&batch.obs, n, &mut v);
        let mean_dv: f64 = v
            .iter()
            .zip(&batch.returns)
            .map(|(v, r)| 2.0 * f64::from(v - r))
            .sum::<f64>()
            / n as f64;
        let want = -2.0 * mean_dv;
        // The value head's bias: the critic's last tensor, or the last output of the shared
        // network's head bias.
        let value_bias = |p: &Ppo| {
            let (params, n_actor) = (p.flat_params(), p.fused.n_actor);
            f64::from(match network {
                Network::Separate => params.last().unwrap()[0],
                Network::Shared => *params[n_actor - 1].last().unwrap(),
            })
        };
        let before = value_bias(&p);
        p.update_minibatch(&batch, 1).unwrap();
        let moved = value_bias(&p) - before;
        assert!(
            (moved - want).abs() < 1e-3 * (1.0 + want.abs()),
            "{kernel:?} {network:?}: the value bias moved {moved}, weight 2 gives {want}"
        );
    }
}

/// With a shared trunk the value loss moves the trunk; with separate networks it does not
/// touch the actor. One step with value_loss_weight 0 and 2 from the same start: the first
/// layer's weight differs between the two only when shared.
#[test]
fn value_gradient_reaches_a_shared_trunk_only() {
    for network in [Network::Shared, Network::Separate] {
        let step = |w: f64| {
            let cfg = PpoConfig {
                network,
                value_loss_weight: w,
                ..test_cfg(Kernel::Fused)
            };
            let mut p = ppo_with(&cfg, Space::uniform_box(3, -1.0, 1.0));
            let batch = random_batch(&mut p, 32, 7);
            p.update_minibatch(&batch, 1).unwrap();
            p.flat_params()[0].clone()
        };
        let (w0, w2) = (step(0.0), step(2.0));
        match network {
            Network::Shared => assert_ne!(w0, w2, "the value gradient reaches the trunk"),
            Network::Separate => assert_eq!(w0, w2, "the actor does not see the value loss"),
        }
    }
}

/// Parameter counts of the catch task's networks (obs 253, 44 actions, [1024, 512, 256] ELU
/// D2RL): the shared trunk is the reference's ≈1.1 M, separate networks about twice that.
#[test]
fn catch_task_parameter_counts() {
    let trunk = 253 * 1024 + 1024 + (1024 + 253) * 512 + 512 + (512 + 253) * 256 + 256;
    let shared = trunk + 256 * 45 + 45 + 44;
    let separate = (trunk + 256 * 44 + 44 + 44) + (trunk + 256 + 1);
    assert_eq!((trunk, shared, separate), (1_110_528, 1_122_137, 2_232_665));
    for (network, want) in [(Network::Shared, shared), (Network::Separate, separate)] {
        let cfg = PpoConfig {
            network,
            ..PpoConfig::default()
        };
        let p = Ppo::new(AlgoContext {
            spec: EnvSpec {
                name: "catch-shapes".into(),
                agents: vec![AgentSpec {
                    name: "catcher".into(),
                    observation: Space::unbounded(253),
                    action: Space::uniform_box(44, -1.0, 1.0),
                    slots: None,
                }],
                state: Space::unbounded(253),
                max_episode_steps: 150,
                info: vec![],
                state_slots: None,
            },
            config: table_of(&cfg),
            device: Device::default().autodiff(),
            seed: 0,
            num_envs: 1,
            total_steps: 1,
        })
        .unwrap();
        let n: usize = p.flat_params().iter().map(Vec::len).sum();
        assert_eq!(n, want, "{network:?}");
        let burn = match &p.model {
            PpoModel::Shared(m) => m.num_params(),
            PpoModel::Separate(m) => m.num_params(),
        };
        assert_eq!(burn, want, "{network:?}: the burn module agrees");
    }
}

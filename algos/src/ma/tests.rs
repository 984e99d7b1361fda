use super::*;
use zoo_core::nn::ActorConfig;

/// Three agents, two samples, order [2, 0, 1]: agent 2 sees M = 1, agent 0 sees agent 2's
/// ratio, agent 1 sees the product of agents 2 and 0's ratios.
#[test]
fn factor_by_hand() {
    let old = [[0.0f32, 0.0]; 3];
    let new = [[0.1f32, -0.2], [0.5, 0.3], [-0.4, 0.2]];
    let mut f = Factor::new(2);
    assert_eq!(
        f.m,
        vec![1.0, 1.0],
        "the first agent in the order gets M = 1"
    );
    f.absorb(&new[2], &old[2]);
    let want0 = [(-0.4f32).exp(), 0.2f32.exp()];
    for (a, b) in f.m.iter().zip(want0) {
        assert!((a - b).abs() < 1e-6);
    }
    f.absorb(&new[0], &old[0]);
    let want1 = [(-0.4f32 + 0.1).exp(), (0.2f32 - 0.2).exp()];
    for (a, b) in f.m.iter().zip(want1) {
        assert!((a - b).abs() < 1e-6, "{:?}", f.m);
    }
    let (mean, std) = f.stats();
    assert!((mean - f64::from(want1[0] + want1[1]) / 2.0).abs() < 1e-6 && std > 0.0);
}

use rand::{Rng as _, SeedableRng};
use zoo_core::burn::tensor::{Device, Tensor, TensorData};
use zoo_core::config::table_of;
use zoo_core::nn::load_params;
use zoo_core::{AgentSpec, EnvSpec, Space};

/// Two heterogeneous agents: `mover` (obs 3, Box(2)) and `chooser` (obs 2, Discrete(3)).
fn two_agents() -> EnvSpec {
    EnvSpec {
        name: "two".into(),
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
        state: Space::unbounded(4),
        max_episode_steps: 10,
        info: vec![],
        state_slots: None,
    }
}

fn happo(spec: EnvSpec, seed: u64) -> MultiAgentPpo {
    let cfg = MaConfig {
        hidden: vec![8],
        minibatch_size: 16,
        epochs: 3,
        lr: 1e-2,
        ..MaConfig::default()
    };
    MultiAgentPpo::new(
        Variant::Happo,
        AlgoContext {
            spec,
            config: table_of(&cfg),
            device: Device::default().autodiff(),
            seed,
            num_envs: 1,
            total_steps: 1000,
        },
    )
    .unwrap()
}

/// A rollout buffer made by hand: random normalised observations, actions sampled from the
/// agent's current actor, with their log-probabilities and the actor's outputs.
fn hand_buffer(h: &mut MultiAgentPpo, agent: usize, n: usize, rng: &mut Rng) -> AgentBuf {
    let od = h.spec.agents[agent].observation.flat_dim();
    let ad = h.spec.agents[agent].action.flat_dim();
    let obs: Vec<f32> = (0..n * od).map(|_| rng.random_range(-1.5..1.5)).collect();
    let actor = &mut h.actors[agent];
    let out = actor.forward(&obs, n).to_vec();
    let log_std = actor.log_std().map(<[f32]>::to_vec);
    let (mut actions, mut log_probs) = (vec![0.0; n * ad], vec![0.0; n]);
    sample_actions(
        &out,
        log_std.as_deref(),
        n,
        false,
        rng,
        &mut actions,
        &mut log_probs,
    );
    AgentBuf {
        obs,
        actions,
        log_probs,
        outputs: out,
        log_std: log_std.unwrap_or_default(),
        ..AgentBuf::default()
    }
}

/// Log-probabilities of `b`'s actions under `agent`'s actor now, through burn's `Actor` (not
/// the fused kernel or the loss code HAPPO itself uses).
fn burn_log_probs(h: &MultiAgentPpo, agent: usize, b: &AgentBuf) -> Vec<f32> {
    let device = Device::default();
    let spec = &h.spec.agents[agent];
    let actor = ActorConfig {
        obs_dim: spec.observation.flat_dim(),
        action: spec.action.clone(),
        hidden: h.cfg.hidden.clone(),
        activation: h.cfg.activation,
        d2rl: h.cfg.d2rl,
        init: h.cfg.init,
        log_std_init: 0.0,
    }
    .init(&device, &mut Rng::seed_from_u64(0));
    let actor = load_params(actor, h.actor_params(agent)).unwrap();
    let n = b.log_probs.len();
    let (od, ad) = (b.obs.len() / n, b.actions.len() / n);
    let dist = actor.dist(Tensor::from_data(
        TensorData::new(b.obs.clone(), [n, od]),
        &device,
    ));
    dist.log_prob(Tensor::from_data(
        TensorData::new(b.actions.clone(), [n, ad]),
        &device,
    ))
    .into_data()
    .try_to_vec::<f32>()
    .unwrap()
}

/// Inside HAPPO's actor phase with two agents: the first agent in the order is updated with
/// M = 1, the second with M = the first agent's new/old probability ratio per sample, the
/// new probabilities computed here from the first agent's updated parameters.
#[test]
fn second_agent_is_weighted_by_the_first_agents_ratio() {
    for seed in [1, 2] {
        let mut h = happo(two_agents(), seed);
        let n = 48;
        let mut rng = Rng::seed_from_u64(seed + 10);
        let bufs: Vec<AgentBuf> = (0..2)
            .map(|a| hand_buffer(&mut h, a, n, &mut rng))
            .collect();
        let adv: Vec<f32> = (0..n).map(|_| rng.random_range(-1.0..1.0)).collect();
        let used = h.happo_actors(&bufs, &adv, 1, &mut Vec::new()).unwrap();
        let [(first, m1), (second, m2)] = used.as_slice() else {
            panic!("two agents updated, got {}", used.len());
        };
        assert_ne!(first, second);
        assert!(m1.m.iter().all(|&m| m == 1.0), "the first agent sees M = 1");
        let new_lp = burn_log_probs(&h, *first, &bufs[*first]);
        let mut moved = 0.0f32;
        for (i, (m, (new, old))) in
            m2.m.iter()
                .zip(new_lp.iter().zip(&bufs[*first].log_probs))
                .enumerate()
        {
            let ratio = (new - old).exp();
            assert!(
                (m - ratio).abs() < 1e-4 * ratio,
                "seed {seed}, sample {i}: M {m} vs ratio {ratio}"
            );
            moved = moved.max((ratio - 1.0).abs());
        }
        assert!(moved > 1e-3, "the first agent's update changed its policy");
    }
}

/// The weighted surrogate's value and gradient are M × the unweighted ones, sample by sample,
/// on a hand-made batch of a 2-D Gaussian policy (entropy and bounds terms off; samples 1 and
/// 3 have ratios past the clip in the direction that flattens the loss).
#[test]
#[allow(
    clippy::needless_range_loop,
    reason = "samples and dims indexed together, as in the formulas"
)]
fn weighted_surrogate_is_m_times_the_unweighted() {
    let out = [0.1f32, -0.2, 0.5, 0.3, -0.4, 0.0, 0.2, 0.2];
    let log_std = [-0.3f32, 0.1];
    let actions = [0.3f32, -0.1, 0.2, 0.9, -0.6, 0.4, 0.0, -0.3];
    let lp = log_probs(&out, Some(&log_std), 2, &actions);
    // log-ratios 0.05, 0.4 (A > 0: clipped), -0.1, -0.5 (A < 0: clipped).
    let old: Vec<f32> = lp
        .iter()
        .zip([0.05f32, 0.4, -0.1, -0.5])
        .map(|(l, r)| l - r)
        .collect();
    let adv = [1.0f32, 0.7, -0.8, -1.2];
    let m = [1.3f32, 0.6, 2.0, 0.9];
    let cfg = PolicyLoss {
        clip: 0.2,
        entropy_coef: 0.0,
        bounds_coef: 0.0,
        bound: 1.1,
    };
    let grads = |weights: Option<&[f32]>, idx: &[usize]| {
        let pick = |v: &[f32], d: usize| gather(v, d, idx);
        let (o, a, ol, ad) = (
            pick(&out, 2),
            pick(&actions, 2),
            pick(&old, 1),
            pick(&adv, 1),
        );
        let w = weights.map(|w| pick(w, 1));
        policy_loss_grads(
            &o,
            Some(&log_std),
            2,
            &PolicySamples {
                actions: &a,
                old_log_probs: &ol,
                advantages: &ad,
                weights: w.as_deref(),
            },
            &cfg,
        )
    };
    let all = [0, 1, 2, 3];
    let (plain, weighted) = (grads(None, &all), grads(Some(&m), &all));
    for i in 0..4 {
        for j in 0..2 {
            let (w, u) = (weighted.d_out[i * 2 + j], plain.d_out[i * 2 + j]);
            assert!(
                (w - m[i] * u).abs() < 1e-6,
                "sample {i} dim {j}: {w} vs {}",
                m[i] * u
            );
        }
    }
    for i in [1, 3] {
        assert_eq!(
            plain.d_out[i * 2..i * 2 + 2],
            [0.0, 0.0],
            "sample {i} is clipped"
        );
    }
    // Loss and log-std gradient: the batch mean of M_i × each sample's own (1-sample batches).
    let (mut loss, mut d_ls) = (0.0f64, [0.0f32; 2]);
    for i in 0..4 {
        let one = grads(None, &[i]);
        loss += f64::from(m[i]) * one.policy_loss / 4.0;
        for j in 0..2 {
            d_ls[j] += m[i] * one.d_log_std[j] / 4.0;
        }
    }
    assert!(
        (weighted.policy_loss - loss).abs() < 1e-6,
        "{} vs {loss}",
        weighted.policy_loss
    );
    for j in 0..2 {
        assert!(
            (weighted.d_log_std[j] - d_ls[j]).abs() < 1e-6,
            "log-std {j}: {} vs {}",
            weighted.d_log_std[j],
            d_ls[j]
        );
    }
    assert!(
        plain
            .d_log_std
            .iter()
            .zip(&d_ls)
            .any(|(a, b)| (a - b).abs() > 1e-3)
    );
}

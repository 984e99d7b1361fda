//! Network benchmarks: the numbers the catch training lives or dies by.
//!
//! - `mlp_train_step/plain_b4096/{fused,autodiff}`: one fwd+bwd+Adam step of a plain
//!   256-1024-512-256-44 ELU MLP on an MSE loss, batch 4096, with zoo's fused kernel and with burn's
//!   autodiff — the step of `shared/bench/torch/torch_mlp.py 2 4096 0` (PyTorch).
//! - `mlp_train_step/d2rl_b16384/fused`: the reference actor (253 -> [1024, 512, 256] ELU D2RL -> 44)
//!   at minibatch 16384 — `torch_mlp.py 2 16384 1`.
//! - `ppo_update/mb16384`: one PPO minibatch step (actor + critic, loss, backward, Adam) of
//!   separate networks (253 -> [1024, 512, 256] ELU D2RL -> 44, and the same critic), minibatch
//!   16384; `ppo_update/mb16384_shared`: the same with the reference's shared trunk (one trunk, a
//!   44-mean head and a value head: `ppo.network = "shared"`, the default).
//! - `policy_forward/b4096`: acting on 4096 observations (253) with the reference actor (forward +
//!   Gaussian sampling), what one rollout step of 4096 envs costs.
//!
//! - `ma_iteration/{happo,mappo}`: one iteration of HAPPO and of MAPPO on the same batch (16 envs x
//!   256 steps of a trivial two-agent env with the catch task's spaces, 253 -> 44 and 254 -> 6, state
//!   254; [256, 256] ELU nets, 5 epochs, minibatch 4096): the update throughput of the two.
//!
//! Threads: `ZOO_BENCH_THREADS` (default 2). Backend: `ZOO_BENCH_BACKEND` = `ndarray` (default) or
//! `flex` (with `--features flex`).

use criterion::measurement::WallTime;
use criterion::{BenchmarkGroup, Criterion, Throughput, criterion_main};
use rand::{Rng as _, SeedableRng};
use std::hint::black_box;
use zoo::backend::{Backend, set_threads};
use zoo_algos::ma::{MaConfig, MultiAgentPpo, Variant};
use zoo_algos::ppo::{Minibatch, Network, Ppo, PpoConfig};
use zoo_core::algo::AlgoContext;
use zoo_core::algo::Algorithm;
use zoo_core::burn::tensor::{Device, Tensor, TensorData};
use zoo_core::config::table_of;
use zoo_core::nn::fused::{FusedMlp, Workspace};
use zoo_core::nn::{
    Activation, Adam, AdamState, Init, MlpConfig, grads_of, load_params, params_of,
};
use zoo_core::rng::Rng;
use zoo_core::{AgentSpec, EnvSpec, Space};

fn setup() -> Device {
    let threads = std::env::var("ZOO_BENCH_THREADS")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(2);
    set_threads(threads);
    match std::env::var("ZOO_BENCH_BACKEND").as_deref() {
        #[cfg(feature = "flex")]
        Ok("flex") => Backend::Flex.device(),
        _ => Backend::Ndarray.device(),
    }
}

fn random(n: usize, rng: &mut Rng) -> Vec<f32> {
    (0..n).map(|_| rng.random_range(-1.0..1.0)).collect()
}

fn reference_ppo(device: &Device, network: Network) -> Ppo {
    bench_ppo(
        device,
        PpoConfig {
            network,
            ..PpoConfig::default()
        },
    )
}

/// The catch task's catcher: 253 observations, 44 actions in [-1, 1].
fn catcher_agent() -> AgentSpec {
    AgentSpec {
        name: "catcher".into(),
        observation: Space::unbounded(253),
        action: Space::uniform_box(44, -1.0, 1.0),
        slots: None,
    }
}

/// PPO on the catch task's single-agent spaces with the configuration `cfg`.
fn bench_ppo(device: &Device, cfg: PpoConfig) -> Ppo {
    let spec = EnvSpec {
        name: "bench".into(),
        agents: vec![catcher_agent()],
        state: Space::unbounded(253),
        max_episode_steps: 150,
        info: vec![],
        state_slots: None,
    };
    Ppo::new(AlgoContext {
        spec,
        config: table_of(&cfg),
        device: device.clone(),
        seed: 0,
        num_envs: 4096,
        total_steps: 1 << 40,
    })
    .expect("reference PPO")
}

/// A trivial env with the catch task's spaces, so a multi-agent iteration is all update.
struct Shapes {
    spec: EnvSpec,
    t: usize,
}

impl zoo_core::MultiAgentEnv for Shapes {
    fn spec(&self) -> &EnvSpec {
        &self.spec
    }
    fn reset(&mut self, _seed: Option<u64>, out: zoo_core::EnvOut<'_>) {
        out.obs.fill(0.1);
        out.state.fill(0.1);
    }
    fn step(&mut self, a: &[f32], out: zoo_core::EnvOut<'_>) -> zoo_core::env::Done {
        self.t += 1;
        let r = -a.iter().map(|x| x * x).sum::<f32>() / a.len() as f32;
        out.obs
            .iter_mut()
            .enumerate()
            .for_each(|(i, o)| *o = ((self.t + i) % 7) as f32 * 0.1);
        out.state
            .iter_mut()
            .enumerate()
            .for_each(|(i, o)| *o = ((self.t + i) % 5) as f32 * 0.1);
        out.rewards.fill(r);
        zoo_core::env::Done {
            terminated: false,
            truncated: self.t.is_multiple_of(150),
        }
    }
}

fn shapes_spec() -> EnvSpec {
    EnvSpec {
        name: "shapes".into(),
        agents: vec![
            catcher_agent(),
            AgentSpec {
                name: "thrower".into(),
                observation: Space::unbounded(254),
                action: Space::uniform_box(6, -1.0, 1.0),
                slots: None,
            },
        ],
        state: Space::unbounded(254),
        max_episode_steps: 150,
        info: vec![],
        state_slots: None,
    }
}

/// The groups in order, one random stream through them (so each group's inputs are what they
/// were when all were one function).
fn benches(c: &mut Criterion) {
    let device = setup();
    let mut rng = Rng::seed_from_u64(0);
    mlp_train_step(c, &device, &mut rng);
    ppo_update(c, &device, &mut rng);
    policy_forward(c, &device, &mut rng);
    ma_iteration(c, &device);
}

/// One network and batch of `mlp_train_step`.
struct MlpCase<'a> {
    /// `plain_b4096` or `d2rl_b16384`.
    name: &'a str,
    /// The network.
    cfg: MlpConfig,
    /// Rows in the batch.
    b: usize,
    /// Inputs, `b` x `cfg.d_input`.
    x: Vec<f32>,
    /// Targets, `b` x 44.
    y: Vec<f32>,
    /// Where the networks live.
    device: &'a Device,
}

/// `mlp_train_step`: MLP train steps (MSE loss, fwd + bwd + Adam), the PyTorch anchor's
/// networks, with the fused kernel and (the plain one) burn's autodiff.
fn mlp_train_step(c: &mut Criterion, device: &Device, rng: &mut Rng) {
    let mut g = c.benchmark_group("mlp_train_step");
    g.sample_size(10);
    for (name, d_in, d2rl, b) in [
        ("plain_b4096", 256, false, 4096),
        ("d2rl_b16384", 253, true, 16384),
    ] {
        let cfg = MlpConfig {
            d_input: d_in,
            hidden: vec![1024, 512, 256],
            d_output: 44,
            activation: Activation::Elu,
            d2rl,
            init: Init::TorchDefault,
            output_gain: 1.0,
        };
        let x = random(b * d_in, rng);
        let y = random(b * 44, rng);
        let case = MlpCase {
            name,
            cfg,
            b,
            x,
            y,
            device,
        };
        g.throughput(Throughput::Elements(b as u64));
        mlp_fused(&mut g, &case, rng);
        if !d2rl {
            mlp_autodiff(&mut g, &case, rng);
        }
    }
    g.finish();
}

/// `NAME/fused`: one train step with zoo's fused kernel (PPO's default).
fn mlp_fused(g: &mut BenchmarkGroup<'_, WallTime>, m: &MlpCase<'_>, rng: &mut Rng) {
    let (cfg, b, x, y) = (&m.cfg, m.b, &m.x, &m.y);
    let adam = Adam::default();
    let fused = FusedMlp::of(cfg);
    let mut params = params_of(&cfg.init(m.device, rng));
    let mut grads = vec![Vec::new(); params.len()];
    let mut ws = Workspace::default();
    let mut state = AdamState::default();
    let mut d_out = vec![0.0f32; b * 44];
    g.bench_function(format!("{}/fused", m.name), |bench| {
        bench.iter(|| {
            fused.forward(&params, x, b, &mut ws);
            let scale = 2.0 / (b * 44) as f32;
            for ((d, o), t) in d_out.iter_mut().zip(&ws.out).zip(y) {
                *d = scale * (o - t);
            }
            fused.backward(&params, x, b, &mut ws, &d_out, &mut grads, None);
            adam.step(&mut state, &mut params, &grads, 1e-3);
        });
    });
}

/// `NAME/autodiff`: one train step with burn's autodiff on the chosen backend (the reference
/// path).
fn mlp_autodiff(g: &mut BenchmarkGroup<'_, WallTime>, m: &MlpCase<'_>, rng: &mut Rng) {
    let (cfg, b, device) = (&m.cfg, m.b, m.device);
    let adam = Adam::default();
    let mut mlp = cfg.init(device, rng);
    let xt = Tensor::<2>::from_data(TensorData::new(m.x.clone(), [b, cfg.d_input]), device);
    let yt = Tensor::<2>::from_data(TensorData::new(m.y.clone(), [b, 44]), device);
    let mut state = AdamState::default();
    let mut params = params_of(&mlp);
    g.bench_function(format!("{}/autodiff", m.name), |bench| {
        bench.iter(|| {
            let loss = (mlp.forward(xt.clone()) - yt.clone()).square().mean();
            let grads = loss.backward();
            let gr = grads_of(&mlp, &grads);
            adam.step(&mut state, &mut params, &gr, 1e-3);
            let m = std::mem::replace(
                &mut mlp,
                cfg.init(&device.clone().inner(), &mut Rng::seed_from_u64(0)),
            );
            mlp = load_params(m, &params).expect("same shapes");
        });
    });
}

/// `ppo_update`: a PPO minibatch step on the reference networks (separate and shared), and on
/// the CPU recipe's (README "Training throughput"; `assets/experiments/cpu.toml`: one shared
/// [256, 128] D2RL trunk, orthogonal init, minibatch 512).
fn ppo_update(c: &mut Criterion, device: &Device, rng: &mut Rng) {
    let cpu_recipe = PpoConfig {
        network: Network::Shared,
        hidden: vec![256, 128],
        init: Init::Orthogonal,
        minibatch_size: 512,
        ..PpoConfig::default()
    };
    for (name, cfg, mb) in [
        (
            "mb16384",
            PpoConfig {
                network: Network::Separate,
                ..PpoConfig::default()
            },
            16384,
        ),
        (
            "mb16384_shared",
            PpoConfig {
                network: Network::Shared,
                ..PpoConfig::default()
            },
            16384,
        ),
        ("cpu_recipe_mb512", cpu_recipe, 512),
    ] {
        let mut ppo = bench_ppo(device, cfg);
        let batch = Minibatch {
            obs: random(mb * 253, rng),
            actions: random(mb * 44, rng),
            old_log_probs: vec![-60.0; mb],
            advantages: random(mb, rng),
            returns: random(mb, rng),
            old_values: random(mb, rng),
            old_outputs: random(mb * 44, rng),
            old_log_std: vec![0.0; 44],
        };
        let _ = ppo.flat_params();
        let mut g = c.benchmark_group("ppo_update");
        g.sample_size(10)
            .throughput(Throughput::Elements(mb as u64));
        g.bench_function(name, |bench| {
            bench.iter(|| black_box(ppo.update_minibatch(&batch, 0).expect("finite")));
        });
        g.finish();
    }
}

/// `policy_forward`: policy forward + sampling for 4096 envs.
fn policy_forward(c: &mut Criterion, device: &Device, rng: &mut Rng) {
    let n = 4096;
    let mut ppo = reference_ppo(device, Network::Separate);
    let obs = random(n * 253, rng);
    let (mut acts, mut lp, mut out) = (vec![0.0; n * 44], vec![0.0; n], vec![0.0; n * 44]);
    let mut g = c.benchmark_group("policy_forward");
    g.sample_size(20).throughput(Throughput::Elements(n as u64));
    g.bench_function("b4096", |bench| {
        bench.iter(|| ppo.act_batch(black_box(&obs), n, &mut acts, &mut lp, &mut out))
    });
    g.finish();
}

/// `ma_iteration`: HAPPO vs MAPPO, one iteration each on the same batch.
fn ma_iteration(c: &mut Criterion, device: &Device) {
    let mut g = c.benchmark_group("ma_iteration");
    g.sample_size(10).throughput(Throughput::Elements(16 * 256));
    for (name, variant) in [("happo", Variant::Happo), ("mappo", Variant::Mappo)] {
        let cfg = MaConfig {
            hidden: vec![256, 256],
            horizon: 256,
            minibatch_size: 4096,
            ..MaConfig::default()
        };
        let ctx = AlgoContext {
            spec: shapes_spec(),
            config: table_of(&cfg),
            device: device.clone(),
            seed: 0,
            num_envs: 16,
            total_steps: 1 << 40,
        };
        let mut algo = MultiAgentPpo::new(variant, ctx).expect("builds");
        let envs: Vec<Box<dyn zoo_core::MultiAgentEnv>> = (0..16)
            .map(|_| {
                Box::new(Shapes {
                    spec: shapes_spec(),
                    t: 0,
                }) as Box<dyn zoo_core::MultiAgentEnv>
            })
            .collect();
        let mut venv = zoo_core::VecEnv::new(envs, false);
        venv.reset(0);
        let mut it = 0;
        g.bench_function(name, |bench| {
            bench.iter(|| {
                it += 1;
                black_box(algo.iterate(&mut venv, it).expect("finite"))
            });
        });
    }
    g.finish();
}

// The macro generates an undocumented function.
#[allow(missing_docs, reason = "generated by criterion_group!")]
mod group {
    use super::benches;
    criterion::criterion_group!(nn, benches);
}
use group::nn;
criterion_main!(nn);

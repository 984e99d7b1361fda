//! Network benchmarks: the numbers the catch training lives or dies by.
//!
//! - `mlp_train_step/b4096`: one fwd+bwd+Adam step of a plain 256-1024-512-256-44 ELU MLP on an MSE
//!   loss, batch 4096 — the same step as `shared/bench/torch/torch_mlp.py 2 4096 0` (PyTorch).
//! - `ppo_update/mb16384`: one PPO minibatch step (actor + critic, loss, backward, Adam) of the
//!   reference networks (253 -> [1024, 512, 256] ELU D2RL -> 44, and the same critic), minibatch 16384.
//! - `policy_forward/b4096`: acting on 4096 observations (253) with the reference actor (forward +
//!   Gaussian sampling), what one rollout step of 4096 envs costs.
//!
//! Threads: `ZOO_BENCH_THREADS` (default 2). Backend: `ZOO_BENCH_BACKEND` = `ndarray` (default) or `flex`.

use criterion::{Criterion, Throughput, criterion_main};
use rand::{Rng as _, SeedableRng};
use std::hint::black_box;
use zoo::backend::{Backend, set_threads};
use zoo_algos::ppo::{Minibatch, Ppo, PpoConfig};
use zoo_core::algo::AlgoContext;
use zoo_core::burn::tensor::{Device, Tensor, TensorData};
use zoo_core::config::table_of;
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
        Ok("flex") => Backend::Flex.device(),
        _ => Backend::Ndarray.device(),
    }
}

fn random(n: usize, rng: &mut Rng) -> Vec<f32> {
    (0..n).map(|_| rng.random_range(-1.0..1.0)).collect()
}

fn reference_ppo(device: &Device) -> Ppo {
    let spec = EnvSpec {
        name: "bench".into(),
        agents: vec![AgentSpec {
            name: "catcher".into(),
            observation: Space::unbounded(253),
            action: Space::uniform_box(44, -1.0, 1.0),
        }],
        state: Space::unbounded(253),
        max_episode_steps: 150,
        info: vec![],
    };
    Ppo::new(AlgoContext {
        spec,
        config: table_of(&PpoConfig::default()),
        device: device.clone(),
        seed: 0,
        num_envs: 4096,
        total_steps: 1 << 40,
    })
    .expect("reference PPO")
}

fn benches(c: &mut Criterion) {
    let device = setup();
    let mut rng = Rng::seed_from_u64(0);

    // Plain MLP train step, batch 4096 (the PyTorch anchor's network).
    {
        let b = 4096;
        let cfg = MlpConfig {
            d_input: 256,
            hidden: vec![1024, 512, 256],
            d_output: 44,
            activation: Activation::Elu,
            d2rl: false,
            init: Init::TorchDefault,
            output_gain: 1.0,
        };
        let mut mlp = cfg.init(&device, &mut rng);
        let x = Tensor::<2>::from_data(
            TensorData::new(random(b * 256, &mut rng), [b, 256]),
            &device,
        );
        let y = Tensor::<2>::from_data(TensorData::new(random(b * 44, &mut rng), [b, 44]), &device);
        let adam = Adam::default();
        let mut state = AdamState::default();
        let mut params = params_of(&mlp);
        let mut g = c.benchmark_group("mlp_train_step");
        g.sample_size(10).throughput(Throughput::Elements(b as u64));
        g.bench_function("b4096", |bench| {
            bench.iter(|| {
                let loss = (mlp.forward(x.clone()) - y.clone()).square().mean();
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
        g.finish();
    }

    // PPO minibatch step on the reference networks.
    {
        let mb = 16384;
        let mut ppo = reference_ppo(&device);
        let batch = Minibatch {
            obs: random(mb * 253, &mut rng),
            actions: random(mb * 44, &mut rng),
            old_log_probs: vec![-60.0; mb],
            advantages: random(mb, &mut rng),
            returns: random(mb, &mut rng),
            old_values: random(mb, &mut rng),
        };
        let _ = ppo.flat_params();
        let mut g = c.benchmark_group("ppo_update");
        g.sample_size(10)
            .throughput(Throughput::Elements(mb as u64));
        g.bench_function("mb16384", |bench| {
            bench.iter(|| black_box(ppo.update_minibatch(&batch, 0).expect("finite")));
        });
        g.finish();
    }

    // Policy forward + sampling for 4096 envs.
    {
        let n = 4096;
        let mut ppo = reference_ppo(&device);
        let obs = random(n * 253, &mut rng);
        let (mut acts, mut lp) = (vec![0.0; n * 44], vec![0.0; n]);
        let mut g = c.benchmark_group("policy_forward");
        g.sample_size(20).throughput(Throughput::Elements(n as u64));
        g.bench_function("b4096", |bench| {
            bench.iter(|| ppo.act_batch(black_box(&obs), n, &mut acts, &mut lp))
        });
        g.finish();
    }
}

// The macro generates an undocumented function.
#[allow(missing_docs, reason = "generated by criterion_group!")]
mod group {
    use super::benches;
    criterion::criterion_group!(nn, benches);
}
use group::nn;
criterion_main!(nn);

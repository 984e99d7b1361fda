//! Env step throughput (tracker issue 3): one `bimanual-catch` env with random actions and resets,
//! and a VecEnv of 64 envs stepped over all cores. Each env step is 1/60 s of physics (2 solver
//! substeps of the full two-arm, two-hand scene with the active object), observations and rewards.
//!
//! `cargo bench --bench env_step`; throughput is reported in env steps per second.

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use std::hint::black_box;
use zoo_core::{MultiAgentEnv, Registry, VecEnv};
use zoo_envs::bench::{run_single, run_vec};

fn envs(registry: &Registry, n: usize) -> Vec<Box<dyn MultiAgentEnv>> {
    let p = registry.env("bimanual-catch").expect("registered");
    let table = (p.default_config)(registry);
    (0..n)
        .map(|_| (p.build)(&table, registry).expect("builds"))
        .collect()
}

fn env_step(c: &mut Criterion) {
    let registry = Registry::collect().expect("registry");
    let mut g = c.benchmark_group("env_step");
    g.sample_size(10);
    let mut one = envs(&registry, 1).pop().expect("one env");
    const STEPS: u64 = 300;
    g.throughput(Throughput::Elements(STEPS));
    g.bench_function("bimanual-catch/1-env", |b| {
        b.iter(|| black_box(run_single(one.as_mut(), STEPS, 1)))
    });
    let mut venv = VecEnv::new(envs(&registry, 64), true);
    const VSTEPS: u64 = 20;
    g.throughput(Throughput::Elements(VSTEPS * 64));
    g.bench_function("bimanual-catch/64-env-vec", |b| {
        b.iter(|| black_box(run_vec(&mut venv, VSTEPS, 1)))
    });
    g.finish();
}

criterion_group!(benches, env_step);
criterion_main!(benches);

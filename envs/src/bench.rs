//! Throughput helpers for any registered env: random actions, automatic resets.
//!
//! `zoo bench --env NAME` and the criterion `env_step` bench call [`bench_env`].

use rand::{Rng as _, SeedableRng};
use std::time::Instant;
use zoo_core::env::{Done, EnvOut};
use zoo_core::rng::Rng;
use zoo_core::{MultiAgentEnv, Registry, Space, VecEnv, ZooError};

/// What a throughput run measured.
#[derive(Clone, Debug, PartialEq)]
pub struct BenchResult {
    /// Number of envs stepped together.
    pub num_envs: usize,
    /// Env steps taken (summed over envs).
    pub env_steps: u64,
    /// Wall-clock seconds.
    pub seconds: f64,
    /// CPU seconds of the whole process over the run (all threads; Linux only, else `None`).
    pub cpu_seconds: Option<f64>,
    /// Episodes finished.
    pub episodes: u64,
    /// Of which terminated (rather than truncated).
    pub terminated: u64,
}

impl BenchResult {
    /// Env steps per second (all envs together).
    #[must_use]
    pub fn steps_per_sec(&self) -> f64 {
        self.env_steps as f64 / self.seconds.max(1e-12)
    }

    /// Env steps per CPU second: the throughput per core, robust to other load on the machine.
    #[must_use]
    pub fn steps_per_cpu_sec(&self) -> Option<f64> {
        self.cpu_seconds
            .map(|c| self.env_steps as f64 / c.max(1e-12))
    }
}

/// CPU time (user + system) of this process so far, s, from `/proc/self/stat` (Linux).
#[must_use]
pub fn process_cpu_seconds() -> Option<f64> {
    let stat = std::fs::read_to_string("/proc/self/stat").ok()?;
    // Fields after the command name (which is in parentheses and may hold spaces).
    let rest = &stat[stat.rfind(')')? + 2..];
    let f: Vec<&str> = rest.split_whitespace().collect();
    let ticks: f64 = f.get(11)?.parse::<f64>().ok()? + f.get(12)?.parse::<f64>().ok()?;
    Some(ticks / 100.0)
}

fn cpu_since(start: Option<f64>) -> Option<f64> {
    Some(process_cpu_seconds()? - start?)
}

fn random_actions(spaces: &[Space], rng: &mut Rng, out: &mut [f32]) {
    let mut i = 0;
    for s in spaces {
        match s {
            Space::Box { low, high } => {
                for (l, h) in low.iter().zip(high) {
                    out[i] = if l.is_finite() && h.is_finite() {
                        rng.random_range(*l..=*h)
                    } else {
                        rng.random_range(-1.0..=1.0)
                    };
                    i += 1;
                }
            }
            Space::Discrete(n) => {
                out[i] = rng.random_range(0..*n) as f32;
                i += 1;
            }
        }
    }
}

/// Steps one env `steps` times with uniform random actions, resetting finished episodes.
pub fn run_single(env: &mut dyn MultiAgentEnv, steps: u64, seed: u64) -> BenchResult {
    let spec = env.spec().clone();
    let spaces: Vec<Space> = spec.agents.iter().map(|a| a.action.clone()).collect();
    let (mut obs, mut state) = (
        vec![0.0; spec.total_obs_dim()],
        vec![0.0; spec.state.flat_dim()],
    );
    let (mut rew, mut info) = (vec![0.0; spec.num_agents()], vec![0.0; spec.info.len()]);
    let mut act = vec![0.0; spec.total_act_dim()];
    let mut rng = Rng::seed_from_u64(seed ^ 0x5eed);
    env.reset(
        Some(seed),
        EnvOut {
            obs: &mut obs,
            state: &mut state,
            rewards: &mut rew,
            info: &mut info,
        },
    );
    let (mut episodes, mut terminated) = (0, 0);
    let (t0, c0) = (Instant::now(), process_cpu_seconds());
    for _ in 0..steps {
        random_actions(&spaces, &mut rng, &mut act);
        let d: Done = env.step(
            &act,
            EnvOut {
                obs: &mut obs,
                state: &mut state,
                rewards: &mut rew,
                info: &mut info,
            },
        );
        if d.any() {
            episodes += 1;
            terminated += u64::from(d.terminated);
            env.reset(
                None,
                EnvOut {
                    obs: &mut obs,
                    state: &mut state,
                    rewards: &mut rew,
                    info: &mut info,
                },
            );
        }
    }
    BenchResult {
        num_envs: 1,
        env_steps: steps,
        seconds: t0.elapsed().as_secs_f64(),
        cpu_seconds: cpu_since(c0),
        episodes,
        terminated,
    }
}

/// Steps a [`VecEnv`] `steps` times (each a step of every env) with uniform random actions.
pub fn run_vec(venv: &mut VecEnv, steps: u64, seed: u64) -> BenchResult {
    let spec = venv.spec().clone();
    let n = venv.len();
    let mut rng = Rng::seed_from_u64(seed ^ 0x5eed);
    let mut acts: Vec<Vec<f32>> = spec
        .agents
        .iter()
        .map(|a| vec![0.0; n * a.action.flat_dim()])
        .collect();
    venv.reset(seed);
    let (mut episodes, mut terminated) = (0, 0);
    let (t0, c0) = (Instant::now(), process_cpu_seconds());
    for _ in 0..steps {
        for (a, buf) in spec.agents.iter().zip(acts.iter_mut()) {
            let d = a.action.flat_dim();
            for e in 0..n {
                random_actions(
                    std::slice::from_ref(&a.action),
                    &mut rng,
                    &mut buf[e * d..(e + 1) * d],
                );
            }
        }
        let refs: Vec<&[f32]> = acts.iter().map(Vec::as_slice).collect();
        venv.step(&refs);
        for s in venv.drain_finished() {
            episodes += 1;
            terminated += u64::from(!s.truncated);
        }
    }
    BenchResult {
        num_envs: n,
        env_steps: steps * n as u64,
        seconds: t0.elapsed().as_secs_f64(),
        cpu_seconds: cpu_since(c0),
        episodes,
        terminated,
    }
}

/// Builds `num_envs` envs `name` from the registry (defaults overlaid with `env_table`, if given)
/// and measures `steps` steps: one env stepped directly when `num_envs == 1`, else a parallel
/// [`VecEnv`] (rayon over the available cores).
pub fn bench_env(
    registry: &Registry,
    name: &str,
    env_table: Option<&toml::Table>,
    num_envs: usize,
    steps: u64,
    seed: u64,
) -> Result<BenchResult, ZooError> {
    let plugin = registry.env(name)?;
    let mut table = (plugin.default_config)(registry);
    if let Some(t) = env_table {
        zoo_core::config::merge_checked(&mut table, t.clone(), "env")?;
    }
    if num_envs <= 1 {
        let mut env = (plugin.build)(&table, registry)?;
        return Ok(run_single(env.as_mut(), steps, seed));
    }
    let envs = (0..num_envs)
        .map(|_| (plugin.build)(&table, registry))
        .collect::<Result<Vec<_>, _>>()?;
    let mut venv = VecEnv::new(envs, true);
    Ok(run_vec(&mut venv, steps, seed))
}

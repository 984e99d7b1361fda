//! The memory a run needs, estimated before anything large is allocated, against what the
//! machine has: a run that cannot fit is refused (exit code 2, naming the key) instead of being
//! killed by the kernel part-way through allocating.
//!
//! The estimate is a lower bound, so it never refuses a run that would fit:
//! `networks + num_envs × (env + horizon × rollout step)`, where
//! - `env` is the memory one env and its [`zoo_core::VecEnv`] buffers hold after a reset and a
//!   step, *measured* by building one after a first one ([`Counting`], the `zoo` binary's
//!   allocator, counts the bytes; without it, the env's buffer sizes from its spec);
//! - a rollout step is what an on-policy rollout stores per env and step: per agent the
//!   observation, the action, the policy's mean and scale, and 8 scalars (log-probability, value,
//!   reward, advantage, return, done flags), plus the global state and 4 scalars of the
//!   centralised critic; `horizon` is the algorithm's `horizon` key (1 if it has none);
//! - `networks` is the memory the algorithm holds once built (weights, optimiser moments,
//!   normalisers), measured the same way, and at least what the algorithm plugin counts from its
//!   config before building anything ([`zoo_core::AlgoPlugin::network_memory`]: parameters x 4
//!   copies for weights, gradients and Adam's moments, plus a minibatch pass's activations);
//!   networks that alone exceed the memory are refused before they are allocated, naming the
//!   algorithm's size keys (`ppo.hidden`, ...).
//!
//! What the machine has is `MemAvailable` of `/proc/meminfo`, or less when the process's cgroup
//! (v2) allows less (`memory.max - memory.current`); where neither can be read, nothing is checked.

use mimalloc::MiMalloc;
use std::alloc::{GlobalAlloc, Layout};
use std::sync::Mutex;
use std::sync::atomic::{AtomicBool, AtomicI64, Ordering};
use zoo_core::burn::tensor::Device;
use zoo_core::run::{TrainSettings, algo_context, build_algo, build_envs};
use zoo_core::{Config, ConfigError, Registry, VecEnv, ZooError};

static MEASURING: AtomicBool = AtomicBool::new(false);
static LIVE: AtomicI64 = AtomicI64::new(0);
static WINDOW: Mutex<()> = Mutex::new(());

/// mimalloc, counting the bytes allocated and freed while [`measure`] runs (a relaxed flag test
/// otherwise). The `zoo` binary installs it as its global allocator. mimalloc rather than the
/// system's malloc: rapier's narrow phase allocates and frees per contact pair, and in a trained
/// policy's contact-rich states glibc's malloc and free were ~6 % of a training run's profile
/// (mimalloc: +2-5 % env steps/s, the same trajectories).
pub struct Counting;

// SAFETY: every call is forwarded unchanged to `MiMalloc`; the counters have no effect on memory.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        // SAFETY: forwarded with the caller's guarantees.
        let p = unsafe { MiMalloc.alloc(layout) };
        if !p.is_null() && MEASURING.load(Ordering::Relaxed) {
            LIVE.fetch_add(layout.size() as i64, Ordering::Relaxed);
        }
        p
    }

    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        // SAFETY: forwarded with the caller's guarantees.
        let p = unsafe { MiMalloc.alloc_zeroed(layout) };
        if !p.is_null() && MEASURING.load(Ordering::Relaxed) {
            LIVE.fetch_add(layout.size() as i64, Ordering::Relaxed);
        }
        p
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        if MEASURING.load(Ordering::Relaxed) {
            LIVE.fetch_sub(layout.size() as i64, Ordering::Relaxed);
        }
        // SAFETY: forwarded with the caller's guarantees.
        unsafe { MiMalloc.dealloc(ptr, layout) }
    }

    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        // SAFETY: forwarded with the caller's guarantees.
        let p = unsafe { MiMalloc.realloc(ptr, layout, new_size) };
        if !p.is_null() && MEASURING.load(Ordering::Relaxed) {
            LIVE.fetch_add(new_size as i64 - layout.size() as i64, Ordering::Relaxed);
        }
        p
    }
}

/// Runs `f` and returns what it returns with the net bytes it left allocated, or `None` when
/// [`Counting`] is not the global allocator (e.g. in a test binary).
pub fn measure<R>(f: impl FnOnce() -> R) -> (R, Option<u64>) {
    let _one_window = WINDOW
        .lock()
        .unwrap_or_else(std::sync::PoisonError::into_inner);
    LIVE.store(0, Ordering::Relaxed);
    MEASURING.store(true, Ordering::SeqCst);
    let probe = std::hint::black_box(vec![0u8; 4096]);
    let counting = LIVE.load(Ordering::Relaxed) >= 4096;
    drop(probe);
    let r = f();
    MEASURING.store(false, Ordering::SeqCst);
    let live = LIVE.load(Ordering::Relaxed).max(0) as u64;
    (r, counting.then_some(live))
}

/// The estimated memory of one run (see the module documentation).
#[derive(Clone, Debug, PartialEq)]
pub struct Estimate {
    /// Parallel envs (`train.num_envs`, or the evaluation's).
    pub num_envs: usize,
    /// One env with its buffers, bytes.
    pub env_bytes: u64,
    /// Whether `env_bytes` and `network_bytes` were measured (else from the spec, and 0).
    pub measured: bool,
    /// Rollout length per env (the algorithm's `horizon` key).
    pub horizon: usize,
    /// The key `horizon` came from, if any.
    pub horizon_key: Option<String>,
    /// One env's rollout storage for one step, bytes.
    pub step_bytes: u64,
    /// The built algorithm (networks, optimiser, normalisers), bytes.
    pub network_bytes: u64,
}

impl Estimate {
    /// Bytes one env adds: its state and buffers plus its rollout storage.
    #[must_use]
    pub fn per_env(&self) -> u64 {
        self.env_bytes
            .saturating_add(self.step_bytes.saturating_mul(self.horizon as u64))
    }

    /// The whole run, bytes.
    #[must_use]
    pub fn total(&self) -> u64 {
        self.network_bytes
            .saturating_add(self.per_env().saturating_mul(self.num_envs as u64))
    }

    /// Refuses the run when it needs more than `available` bytes (`source` says where that number
    /// came from): an error naming `key` (the number of envs), what the run would take and the
    /// largest value that fits.
    pub fn check(&self, key: &str, available: u64, source: &str) -> Result<(), ZooError> {
        if self.total() <= available {
            return Ok(());
        }
        let mut parts = vec![format!(
            "{} env state and buffers{}",
            bytes(self.env_bytes),
            if self.measured { "" } else { " (lower bound)" }
        )];
        if self.horizon > 0 && self.step_bytes > 0 {
            let per = match &self.horizon_key {
                Some(k) => format!("{k} = {}", self.horizon),
                None => format!("{} step", self.horizon),
            };
            parts.push(format!(
                "{} rollout storage for {per}",
                bytes(self.step_bytes.saturating_mul(self.horizon as u64))
            ));
        }
        let networks = if self.network_bytes > 0 {
            format!("; {} networks and optimiser", bytes(self.network_bytes))
        } else {
            String::new()
        };
        let fits = available.saturating_sub(self.network_bytes) / self.per_env().max(1);
        Err(ZooError::Config(ConfigError::Invalid {
            key: key.into(),
            reason: format!(
                "{} envs would need at least {} of memory ({} per env: {}{networks}), but this \
                 machine has {} available ({source}); at most {fits} envs fit",
                self.num_envs,
                bytes(self.total()),
                bytes(self.per_env()),
                parts.join(" + "),
                bytes(available),
            ),
        }))
    }
}

/// `n` bytes for people: `512 B`, `1.5 KiB`, `9.3 TiB`.
#[must_use]
pub fn bytes(n: u64) -> String {
    let units = ["B", "KiB", "MiB", "GiB", "TiB", "PiB", "EiB"];
    let mut v = n as f64;
    let mut u = 0;
    while v >= 1024.0 && u + 1 < units.len() {
        v /= 1024.0;
        u += 1;
    }
    if u == 0 {
        format!("{n} B")
    } else {
        format!("{v:.1} {}", units[u])
    }
}

/// The memory one env built by `build` (a [`VecEnv`] of one) holds after a reset and a step,
/// bytes, and whether it was measured; also returns a first env built by `build`.
fn env_bytes(
    build: &dyn Fn() -> Result<VecEnv, ZooError>,
    seed: u64,
) -> Result<(VecEnv, u64, bool), ZooError> {
    // A first env fills whatever the env plugin caches for all its envs (assets, meshes), so that
    // the measured second one counts only what each env holds.
    let first = build()?;
    let (second, measured) = measure(|| -> Result<_, ZooError> {
        let mut envs = build()?;
        envs.reset(seed);
        let actions: Vec<Vec<f32>> = envs
            .spec()
            .agents
            .iter()
            .map(|a| vec![0.0; a.action.flat_dim()])
            .collect();
        let refs: Vec<&[f32]> = actions.iter().map(Vec::as_slice).collect();
        envs.step(&refs);
        Ok(envs)
    });
    drop(second?);
    let spec = first.spec();
    let f = std::mem::size_of::<f32>() as u64;
    let (obs, act) = (spec.total_obs_dim() as u64, spec.total_act_dim() as u64);
    let (state, info) = (spec.state.flat_dim() as u64, spec.info.len() as u64);
    let from_spec = f * (4 * obs + 4 * state + act + 3 * spec.num_agents() as u64 + 2 * info);
    Ok((
        first,
        measured.map_or(from_spec, |m| m.max(from_spec)),
        measured.is_some(),
    ))
}

/// Estimates the memory of training `config` with `num_envs` envs (building two envs and the
/// algorithm once, which also checks that they build).
pub fn estimate(
    registry: &Registry,
    device: &Device,
    config: &Config,
    num_envs: usize,
) -> Result<Estimate, ZooError> {
    let settings: TrainSettings = config.typed("train")?;
    let (envs, env_bytes, measured) =
        env_bytes(&|| build_envs(registry, config, 1, false), settings.seed)?;
    let counted = networks_fit(registry, config, device, &envs, num_envs, available())?;
    let (algo, network_bytes) = measure(|| build_algo(registry, config, device, &envs));
    drop(algo?);
    let spec = envs.spec();
    let f = std::mem::size_of::<f32>() as u64;
    let step_bytes = f
        * (spec.total_obs_dim() as u64
            + 3 * spec.total_act_dim() as u64
            + 8 * spec.num_agents() as u64
            + spec.state.flat_dim() as u64
            + 4);
    let algo_name = settings.algo.as_str();
    let horizon = config
        .section(algo_name)
        .ok()
        .and_then(|t| t.get("horizon"))
        .and_then(toml::Value::as_integer)
        .filter(|h| *h > 0);
    Ok(Estimate {
        num_envs,
        env_bytes,
        measured,
        horizon: horizon.map_or(1, |h| h as usize),
        horizon_key: horizon.map(|_| format!("{algo_name}.horizon")),
        step_bytes,
        network_bytes: network_bytes.unwrap_or(0).max(counted),
    })
}

/// The algorithm plugin's count of its networks' memory for `num_envs` envs like `envs`, bytes
/// (0 where the plugin does not count it), refused when it alone exceeds `room` (what the
/// machine has, and where that number comes from): before anything of the networks is built.
fn networks_fit(
    registry: &Registry,
    config: &Config,
    device: &Device,
    envs: &VecEnv,
    num_envs: usize,
    room: Option<(u64, String)>,
) -> Result<u64, ZooError> {
    let (plugin, mut ctx) = algo_context(registry, config, device, envs)?;
    let Some(count) = plugin.network_memory else {
        return Ok(0);
    };
    ctx.num_envs = num_envs;
    let need = count(&ctx)?;
    match room {
        Some((available, source)) if need.bytes() > available => {
            Err(ZooError::Config(ConfigError::Invalid {
                key: need.keys.clone(),
                reason: format!(
                    "the {} networks and optimiser state would need at least {} ({}), but this \
                     machine has {} available ({source}); choose smaller layers",
                    plugin.name,
                    bytes(need.bytes()),
                    need.describe(),
                    bytes(available),
                ),
            }))
        }
        _ => Ok(need.bytes()),
    }
}

/// What this process may still allocate, bytes, and where the number comes from; `None` where
/// nothing can be read (then nothing is checked).
#[must_use]
pub fn available() -> Option<(u64, String)> {
    let meminfo = std::fs::read_to_string("/proc/meminfo")
        .ok()
        .and_then(|t| mem_available(&t))
        .map(|b| (b, "MemAvailable in /proc/meminfo".to_string()));
    let cgroup = cgroup_room().map(|b| (b, "the cgroup's memory.max - memory.current".to_string()));
    match (meminfo, cgroup) {
        (Some(m), Some(c)) => Some(if c.0 < m.0 { c } else { m }),
        (m, c) => m.or(c),
    }
}

/// `MemAvailable` of a `/proc/meminfo` text, bytes.
#[must_use]
pub fn mem_available(meminfo: &str) -> Option<u64> {
    let line = meminfo.lines().find(|l| l.starts_with("MemAvailable:"))?;
    let mut parts = line.split_whitespace().skip(1);
    let value: u64 = parts.next()?.parse().ok()?;
    let scale = match parts.next() {
        Some("kB") => 1024,
        None => 1,
        Some(_) => return None,
    };
    value.checked_mul(scale)
}

/// Room left under this process's cgroup v2 memory limit, if it has one.
fn cgroup_room() -> Option<u64> {
    let cgroup = std::fs::read_to_string("/proc/self/cgroup").ok()?;
    let rel = cgroup.lines().find_map(|l| l.strip_prefix("0::"))?.trim();
    let dir = std::path::Path::new("/sys/fs/cgroup").join(rel.trim_start_matches('/'));
    let read = |name: &str| -> Option<u64> {
        std::fs::read_to_string(dir.join(name))
            .ok()?
            .trim()
            .parse()
            .ok()
    };
    let max = read("memory.max")?; // "max" (no limit) does not parse
    let current = read("memory.current")?;
    Some(max.saturating_sub(current))
}

/// Checks the [`Estimate`] that `estimate` makes against the available memory (`key` names the
/// number of envs in the error); where that is unknown, nothing is estimated or checked.
fn check_with(
    key: &str,
    estimate: impl FnOnce() -> Result<Estimate, ZooError>,
) -> Result<(), ZooError> {
    let Some((available, source)) = available() else {
        return Ok(());
    };
    estimate()?.check(key, available, &source)
}

/// What [`check`] checks a config's memory for.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Purpose {
    /// Training: the envs, the networks and optimiser state, and a rollout's storage.
    Training,
    /// Evaluating the config's algorithm: no rollout storage.
    Evaluation,
}

/// Refuses to train or evaluate (`purpose`) `config` with `num_envs` envs where that cannot fit in
/// memory (`key` names the number of envs in the error). Nothing is checked where the available
/// memory is unknown.
pub fn check(
    registry: &Registry,
    device: &Device,
    config: &Config,
    num_envs: usize,
    key: &str,
    purpose: Purpose,
) -> Result<(), ZooError> {
    check_with(key, || {
        let mut e = estimate(registry, device, config, num_envs)?;
        if purpose == Purpose::Evaluation {
            e.horizon = 0;
        }
        Ok(e)
    })
}

/// [`check`] for `num_envs` envs of plugin `env` with its default config and no algorithm
/// (`zoo bench`).
pub fn check_envs(
    registry: &Registry,
    env: &str,
    num_envs: usize,
    key: &str,
) -> Result<(), ZooError> {
    check_with(key, || {
        let plugin = registry.env(env)?;
        let table = (plugin.default_config)(registry);
        let build = || Ok(VecEnv::new(vec![(plugin.build)(&table, registry)?], false));
        let (_, env_bytes, measured) = env_bytes(&build, 1)?;
        Ok(Estimate {
            num_envs,
            env_bytes,
            measured,
            horizon: 0,
            horizon_key: None,
            step_bytes: 0,
            network_bytes: 0,
        })
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn est(num_envs: usize) -> Estimate {
        Estimate {
            num_envs,
            env_bytes: 1000,
            measured: true,
            horizon: 32,
            horizon_key: Some("ppo.horizon".into()),
            step_bytes: 100,
            network_bytes: 5000,
        }
    }

    #[test]
    fn the_total_is_networks_plus_envs_times_env_and_rollout() {
        assert_eq!(est(10).per_env(), 1000 + 32 * 100);
        assert_eq!(est(10).total(), 5000 + 10 * 4200);
        assert_eq!(est(usize::MAX).total(), u64::MAX, "saturates");
    }

    #[test]
    fn a_run_that_does_not_fit_is_refused_naming_the_key_the_need_and_the_room() {
        let available = 5000 + 4200 * 7 + 10;
        assert!(est(7).check("train.num_envs", available, "test").is_ok());
        let err = est(8)
            .check("train.num_envs", available, "MemAvailable")
            .unwrap_err();
        assert!(err.is_input_error());
        let msg = err.to_string();
        for part in [
            "train.num_envs",
            "8 envs",
            &bytes(5000 + 8 * 4200),
            "ppo.horizon = 32",
            &bytes(available),
            "MemAvailable",
            "at most 7 envs",
        ] {
            assert!(msg.contains(part), "{part:?} missing from {msg}");
        }
    }

    #[test]
    fn meminfo_is_parsed_in_kib_and_bad_text_gives_none() {
        let text = "MemTotal:       24000000 kB\nMemFree:  100 kB\nMemAvailable:   21000000 kB\n";
        assert_eq!(mem_available(text), Some(21_000_000 * 1024));
        assert_eq!(mem_available("MemTotal: 5 kB\n"), None);
        assert_eq!(mem_available("MemAvailable: lots kB\n"), None);
    }

    #[test]
    fn bytes_are_printed_in_binary_units() {
        assert_eq!(bytes(512), "512 B");
        assert_eq!(bytes(1536), "1.5 KiB");
        assert_eq!(bytes(3 << 30), "3.0 GiB");
    }
}

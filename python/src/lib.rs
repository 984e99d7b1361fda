//! `zoo._zoo`: the Rust half of the `zoo` Python package.
//!
//! Two classes over zoo's own types, which the Python half (`python/zoo/`) wraps as Gymnasium and
//! PettingZoo environments:
//! - [`Env`]: one registered env ([`MultiAgentEnv`]) with its buffers;
//! - [`VecEnv`]: zoo's [`zoo_core::VecEnv`] in [`Autoreset::NextStep`] mode, stepped on rayon's
//!   threads with the GIL released.
//!
//! Envs are built as the CLI builds them: the plugin's default `[env]` section from the
//! [`Registry`], overlaid with the keyword overrides through [`merge_checked`] (the check behind
//! `--set env.KEY=VALUE`), so a bad key or type raises `ValueError` with the CLI's message.
//! Arrays travel through the buffer protocol: actions are read from float32 buffers, results are
//! written into NumPy arrays the caller owns (one copy from the env's buffers, no allocation).

use pyo3::buffer::{Element, PyBuffer};
use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyFloat, PyInt, PyList, PyString, PyTuple};
use std::sync::Mutex;
use toml::{Table, Value};
use zoo_core::config::merge_checked;
use zoo_core::env::{Done, EnvOut};
use zoo_core::{Autoreset, EnvSpec, MultiAgentEnv, Registry, Space, ZooError};

// The CLI's library links every plugin crate; naming it here keeps their registrations.
use zoo as _;

/// A zoo error as a Python exception: user input (names, config) is a `ValueError`, the rest a
/// `RuntimeError` — the CLI's exit codes 2 and 1.
fn py_err(e: ZooError) -> PyErr {
    if e.is_input_error() {
        PyValueError::new_err(e.to_string())
    } else {
        PyRuntimeError::new_err(e.to_string())
    }
}

fn registry() -> PyResult<Registry> {
    Registry::collect().map_err(py_err)
}

/// A Python override value as TOML: bool, int, float, str, list/tuple and dict (nested tables).
fn to_toml(key: &str, v: &Bound<'_, PyAny>) -> PyResult<Value> {
    if v.is_instance_of::<PyBool>() {
        return Ok(Value::Boolean(v.extract()?));
    }
    if v.is_instance_of::<PyInt>() {
        return Ok(Value::Integer(v.extract().map_err(|_| {
            PyValueError::new_err(format!(
                "config key `{key}`: integer {v} does not fit in 64 bits"
            ))
        })?));
    }
    if v.is_instance_of::<PyFloat>() {
        return Ok(Value::Float(v.extract()?));
    }
    if v.is_instance_of::<PyString>() {
        return Ok(Value::String(v.extract()?));
    }
    if v.is_instance_of::<PyList>() || v.is_instance_of::<PyTuple>() {
        let items = v
            .try_iter()?
            .enumerate()
            .map(|(i, item)| to_toml(&format!("{key}[{i}]"), &item?))
            .collect::<PyResult<Vec<_>>>()?;
        return Ok(Value::Array(items));
    }
    if let Ok(d) = v.cast::<PyDict>() {
        return Ok(Value::Table(to_table(key, d)?));
    }
    Err(PyValueError::new_err(format!(
        "config key `{key}`: a {} cannot be a config value (use bool, int, float, str, list or dict)",
        v.get_type().name()?
    )))
}

fn to_table(prefix: &str, d: &Bound<'_, PyDict>) -> PyResult<Table> {
    let mut t = Table::new();
    for (k, v) in d.iter() {
        let k: String = k.extract()?;
        let full = format!("{prefix}.{k}");
        t.insert(k, to_toml(&full, &v)?);
    }
    Ok(t)
}

/// Builds `n` envs `name` with `overrides` (keys of the `[env]` section) over the defaults.
fn build_envs(
    name: &str,
    overrides: Option<&Bound<'_, PyDict>>,
    n: usize,
) -> PyResult<Vec<Box<dyn MultiAgentEnv>>> {
    let registry = registry()?;
    let plugin = registry.env(name).map_err(py_err)?;
    let mut table = (plugin.default_config)(&registry);
    if let Some(d) = overrides {
        merge_checked(&mut table, to_table("env", d)?, "env")
            .map_err(|e| py_err(ZooError::Config(e)))?;
    }
    (0..n)
        .map(|_| (plugin.build)(&table, &registry).map_err(py_err))
        .collect()
}

fn space_to_py<'py>(py: Python<'py>, s: &Space) -> PyResult<Bound<'py, PyAny>> {
    Ok(match s {
        Space::Box { low, high } => ("box", low.clone(), high.clone())
            .into_pyobject(py)?
            .into_any(),
        Space::Discrete(n) => ("discrete", *n).into_pyobject(py)?.into_any(),
    })
}

/// The spec as a dict: `name`, `agents` (each `name`, `observation`, `action`), `state`,
/// `max_episode_steps`, `info` (names). A space is `("box", low, high)` or `("discrete", n)`.
fn spec_to_py<'py>(py: Python<'py>, spec: &EnvSpec) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("name", &spec.name)?;
    let agents = PyList::empty(py);
    for a in &spec.agents {
        let ad = PyDict::new(py);
        ad.set_item("name", &a.name)?;
        ad.set_item("observation", space_to_py(py, &a.observation)?)?;
        ad.set_item("action", space_to_py(py, &a.action)?)?;
        agents.append(ad)?;
    }
    d.set_item("agents", agents)?;
    d.set_item("state", space_to_py(py, &spec.state)?)?;
    d.set_item("max_episode_steps", spec.max_episode_steps)?;
    let info: Vec<&str> = spec.info.iter().map(|i| i.name.as_str()).collect();
    d.set_item("info", info)?;
    Ok(d)
}

/// A C-contiguous buffer of `T` holding exactly `len` items, or a `ValueError` naming `what`.
fn buffer<T: Element>(obj: &Bound<'_, PyAny>, what: &str, len: usize) -> PyResult<PyBuffer<T>> {
    let b = PyBuffer::<T>::get(obj).map_err(|e| PyValueError::new_err(format!("{what}: {e}")))?;
    if !b.is_c_contiguous() || b.item_count() != len {
        return Err(PyValueError::new_err(format!(
            "{what}: expected a C-contiguous array of {len} items, got {} items",
            b.item_count()
        )));
    }
    Ok(b)
}

fn write<T: Element + Copy>(
    py: Python<'_>,
    obj: &Bound<'_, PyAny>,
    what: &str,
    src: &[T],
) -> PyResult<()> {
    buffer::<T>(obj, what, src.len())?.copy_from_slice(py, src)
}

/// One env and the buffers it writes.
struct EnvCore {
    env: Box<dyn MultiAgentEnv>,
    obs: Vec<f32>,
    state: Vec<f32>,
    rewards: Vec<f32>,
    info: Vec<f32>,
}

/// One zoo env (`zoo._zoo.Env(name, overrides)`): reset, step, render, with its spec.
#[pyclass(module = "zoo._zoo")]
pub struct Env {
    spec: EnvSpec,
    core: Mutex<EnvCore>,
}

/// The value behind `m`, poisoned or not (a panic in an env leaves its buffers usable).
fn unpoisoned<T>(m: &mut Mutex<T>) -> &mut T {
    m.get_mut().unwrap_or_else(|p| p.into_inner())
}

impl EnvCore {
    /// The env and its buffers as the [`EnvOut`] it writes.
    fn split(&mut self) -> (&mut dyn MultiAgentEnv, EnvOut<'_>) {
        let EnvCore {
            env,
            obs,
            state,
            rewards,
            info,
        } = self;
        (
            env.as_mut(),
            EnvOut {
                obs,
                state,
                rewards,
                info,
            },
        )
    }
}

impl Env {
    fn core(&mut self) -> &mut EnvCore {
        unpoisoned(&mut self.core)
    }

    /// Copies the observation, state and info buffers into the caller's arrays.
    fn write_out(
        &mut self,
        py: Python<'_>,
        obs: &Bound<'_, PyAny>,
        state: &Bound<'_, PyAny>,
        info: &Bound<'_, PyAny>,
    ) -> PyResult<()> {
        let c = self.core();
        write(py, obs, "observation buffer", &c.obs)?;
        write(py, state, "state buffer", &c.state)?;
        write(py, info, "info buffer", &c.info)
    }
}

#[pymethods]
impl Env {
    /// Builds env `name` with `overrides` (a dict of `[env]` keys) over its defaults.
    #[new]
    #[pyo3(signature = (name, overrides=None))]
    fn new(name: &str, overrides: Option<&Bound<'_, PyDict>>) -> PyResult<Self> {
        let env = build_envs(name, overrides, 1)?
            .pop()
            .expect("one env was built");
        let spec = env.spec().clone();
        Ok(Self {
            core: Mutex::new(EnvCore {
                obs: vec![0.0; spec.total_obs_dim()],
                state: vec![0.0; spec.state.flat_dim()],
                rewards: vec![0.0; spec.num_agents()],
                info: vec![0.0; spec.info.len()],
                env,
            }),
            spec,
        })
    }

    /// The env's spec as a dict (see the module docs of `zoo._zoo`).
    fn spec<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        spec_to_py(py, &self.spec)
    }

    /// Starts an episode (`seed=None` continues the env's generator) and writes the first
    /// observation (all agents, concatenated), the state and the info scalars into the arrays.
    #[pyo3(signature = (seed, obs, state, info))]
    fn reset(
        &mut self,
        py: Python<'_>,
        seed: Option<u64>,
        obs: &Bound<'_, PyAny>,
        state: &Bound<'_, PyAny>,
        info: &Bound<'_, PyAny>,
    ) -> PyResult<()> {
        let (env, out) = self.core().split();
        py.detach(|| env.reset(seed, out));
        self.write_out(py, obs, state, info)
    }

    /// Steps with `actions` (a float32 buffer: all agents' actions concatenated, discrete ones as
    /// indices), writes the results into the arrays and returns `(terminated, truncated)`.
    fn step(
        &mut self,
        py: Python<'_>,
        actions: &Bound<'_, PyAny>,
        obs: &Bound<'_, PyAny>,
        state: &Bound<'_, PyAny>,
        rewards: &Bound<'_, PyAny>,
        info: &Bound<'_, PyAny>,
    ) -> PyResult<(bool, bool)> {
        let acts: Vec<f32> =
            buffer::<f32>(actions, "actions", self.spec.total_act_dim())?.to_vec(py)?;
        let (env, out) = self.core().split();
        let done: Done = py.detach(|| env.step(&acts, out));
        let c = self.core();
        write(py, rewards, "reward buffer", &c.rewards)?;
        self.write_out(py, obs, state, info)?;
        Ok((done.terminated, done.truncated && !done.terminated))
    }

    /// The current scene as `(height, width, rgb bytes)`, or `None` if the env cannot draw itself.
    fn render<'py>(&mut self, py: Python<'py>) -> PyResult<Option<(u32, u32, Bound<'py, PyAny>)>> {
        let env = &mut self.core().env;
        let image = py.detach(move || env.render_rgb());
        Ok(match image {
            Some(img) => Some((
                img.height,
                img.width,
                pyo3::types::PyBytes::new(py, &img.rgb).into_any(),
            )),
            None => None,
        })
    }
}

/// zoo's VecEnv (`zoo._zoo.VecEnv(name, num_envs, overrides)`) with Gymnasium's next-step autoreset.
#[pyclass(module = "zoo._zoo")]
pub struct VecEnv {
    spec: EnvSpec,
    venv: Mutex<zoo_core::VecEnv>,
    info: Vec<f32>,
}

impl VecEnv {
    fn venv(&mut self) -> &mut zoo_core::VecEnv {
        unpoisoned(&mut self.venv)
    }

    /// Copies agent 0's observations (`[env][dim]`) and the info scalars (`[env][info]`) out.
    fn write_obs_info(
        &mut self,
        py: Python<'_>,
        obs: &Bound<'_, PyAny>,
        info: &Bound<'_, PyAny>,
    ) -> PyResult<()> {
        let ni = self.spec.info.len();
        let mut flat = std::mem::take(&mut self.info);
        {
            let v = self.venv();
            write(py, obs, "observation buffer", v.obs(0))?;
            for e in 0..v.len() {
                flat[e * ni..(e + 1) * ni].copy_from_slice(v.info(e));
            }
        }
        self.info = flat;
        write(py, info, "info buffer", &self.info)
    }
}

#[pymethods]
impl VecEnv {
    /// `num_envs` envs `name` (one agent) with `overrides` over the defaults, stepped in parallel.
    #[new]
    #[pyo3(signature = (name, num_envs, overrides=None))]
    fn new(name: &str, num_envs: usize, overrides: Option<&Bound<'_, PyDict>>) -> PyResult<Self> {
        if num_envs == 0 {
            return Err(PyValueError::new_err("num_envs must be at least 1"));
        }
        let envs = build_envs(name, overrides, num_envs)?;
        let spec = envs[0].spec().clone();
        if spec.num_agents() != 1 {
            return Err(PyValueError::new_err(format!(
                "make_vec needs a one-agent env; `{name}` has {} agents ({}): use zoo.make for a PettingZoo ParallelEnv",
                spec.num_agents(),
                spec.agents
                    .iter()
                    .map(|a| a.name.as_str())
                    .collect::<Vec<_>>()
                    .join(", ")
            )));
        }
        let venv = zoo_core::VecEnv::new(envs, true).with_autoreset(Autoreset::NextStep);
        Ok(Self {
            info: vec![0.0; num_envs * spec.info.len()],
            spec,
            venv: Mutex::new(venv),
        })
    }

    /// The envs' spec as a dict.
    fn spec<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        spec_to_py(py, &self.spec)
    }

    /// Number of envs.
    fn num_envs(&mut self) -> usize {
        self.venv().len()
    }

    /// Resets every env, env `i` seeded with `derive_seed(seed, "env", i)` (as zoo's trainer), and
    /// writes the observations `[env][dim]` and info scalars `[env][info]` into the arrays.
    fn reset(
        &mut self,
        py: Python<'_>,
        seed: u64,
        obs: &Bound<'_, PyAny>,
        info: &Bound<'_, PyAny>,
    ) -> PyResult<()> {
        let v = self.venv();
        py.detach(|| v.reset(seed));
        self.write_obs_info(py, obs, info)
    }

    /// Steps every env with `actions` (float32 `[env][act_dim]`) on rayon's threads without the
    /// GIL, and writes observations, rewards, terminated/truncated flags (uint8 buffers, e.g. NumPy
    /// bool arrays viewed as uint8) and info scalars.
    #[allow(
        clippy::too_many_arguments,
        reason = "one output array per Gymnasium step result"
    )]
    fn step(
        &mut self,
        py: Python<'_>,
        actions: &Bound<'_, PyAny>,
        obs: &Bound<'_, PyAny>,
        rewards: &Bound<'_, PyAny>,
        terminated: &Bound<'_, PyAny>,
        truncated: &Bound<'_, PyAny>,
        info: &Bound<'_, PyAny>,
    ) -> PyResult<()> {
        let n = self.venv().len();
        let acts: Vec<f32> =
            buffer::<f32>(actions, "actions", n * self.spec.total_act_dim())?.to_vec(py)?;
        let v = self.venv();
        py.detach(|| {
            v.step(&[&acts]);
            // Finished-episode stats are not reported through Gymnasium's API.
            v.drain_finished();
        });
        let v = self.venv();
        write(py, rewards, "reward buffer", v.rewards(0))?;
        let flags = |f: &[bool]| f.iter().map(|&b| u8::from(b)).collect::<Vec<u8>>();
        write(py, terminated, "terminated buffer", &flags(v.terminated()))?;
        write(py, truncated, "truncated buffer", &flags(v.truncated()))?;
        self.write_obs_info(py, obs, info)
    }
}

/// `derive_seed(root, stream, index)`: the seed zoo gives sub-stream `stream`, index `index` of a
/// root seed (env `i` of a VecEnv reset with `root` gets `derive_seed(root, "env", i)`).
#[pyfunction]
fn derive_seed(root: u64, stream: &str, index: u64) -> u64 {
    zoo_core::rng::derive_seed(root, stream, index)
}

/// The registered envs as `(name, about)` pairs, sorted by name (as `zoo list`).
#[pyfunction]
fn env_names() -> PyResult<Vec<(String, String)>> {
    Ok(registry()?
        .envs()
        .iter()
        .map(|p| (p.name.to_string(), p.about.to_string()))
        .collect())
}

/// The Rust half of the `zoo` package.
#[pymodule]
#[pyo3(name = "_zoo")]
fn zoo_module(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<Env>()?;
    m.add_class::<VecEnv>()?;
    m.add_function(wrap_pyfunction!(derive_seed, m)?)?;
    m.add_function(wrap_pyfunction!(env_names, m)?)?;
    Ok(())
}

//! Many environments stepped in parallel with automatic reset.
//!
//! [`VecEnv`] owns `N` envs and every buffer they write. After [`VecEnv::step`], each agent's
//! observations are one flat `[env][dim]` slice ([`VecEnv::obs`]); rewards, `terminated` and
//! `truncated` are per env. By default an env whose episode ended is reset at once
//! ([`Autoreset::SameStep`], as SB3): its observation is then the first of the next episode, and the
//! observation the episode ended on is kept in [`VecEnv::final_obs`] / [`VecEnv::final_state`] for
//! bootstrapping a truncated episode. [`Autoreset::NextStep`] (Gymnasium 1.x's default) resets it in
//! its next step instead. Env `i` is first seeded with `derive_seed(root, "env", i)`; later resets
//! continue its own generator, so a run is reproducible from its root seed.

use crate::env::{Done, EnvBuffers, EnvOut, EnvSpec, MultiAgentEnv, Reduce};
use crate::rng::derive_seed;
use rayon::prelude::*;
use std::time::Instant;

/// When a [`VecEnv`] resets an env whose episode ended: Gymnasium's autoreset modes
/// (`gymnasium/vector/vector_env.py`, `AutoresetMode`), of which zoo implements two.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Autoreset {
    /// In the step that ended the episode: that step's observation is the next episode's first
    /// and the final one is kept in [`VecEnv::final_obs`] (Gymnasium's `SAME_STEP`, SB3's scheme).
    #[default]
    SameStep,
    /// In the env's next step: the step that ended the episode reports the final observation; the
    /// env's next step ignores its action, resets the env (continuing its generator) and reports
    /// the first observation, zero reward and neither flag (Gymnasium 1.x's default `NEXT_STEP`).
    NextStep,
}

/// Summary of one finished episode.
#[derive(Clone, Debug, PartialEq)]
pub struct EpisodeStats {
    /// Index of the env it ran in.
    pub env: usize,
    /// Undiscounted return per agent.
    pub returns: Vec<f32>,
    /// Length in steps.
    pub length: usize,
    /// Each info scalar reduced over the episode as its [`crate::env::InfoSpec`] says.
    pub info: Vec<f32>,
    /// Whether it ended by truncation (rather than termination).
    pub truncated: bool,
}

#[derive(Clone, Default)]
struct Slot {
    bufs: EnvBuffers,
    final_obs: Vec<f32>,
    final_state: Vec<f32>,
    done: Done,
    // Episode accumulators.
    ep_return: Vec<f32>,
    ep_len: usize,
    ep_info: Vec<f32>,
    finished: Option<EpisodeStats>,
}

/// `N` envs of one kind, stepped in parallel, with their buffers.
pub struct VecEnv {
    spec: EnvSpec,
    envs: Vec<Box<dyn MultiAgentEnv>>,
    slots: Vec<Slot>,
    obs_off: Vec<usize>,
    act_off: Vec<usize>,
    obs: Vec<Vec<f32>>,
    final_obs: Vec<Vec<f32>>,
    state: Vec<f32>,
    final_state: Vec<f32>,
    rewards: Vec<Vec<f32>>,
    terminated: Vec<bool>,
    truncated: Vec<bool>,
    actions: Vec<f32>,
    finished: Vec<EpisodeStats>,
    parallel: bool,
    autoreset: Autoreset,
    step_seconds: f64,
}

impl VecEnv {
    /// Wraps `envs` (all of the same spec). `parallel = false` steps them on the calling thread.
    ///
    /// # Panics
    /// If `envs` is empty or the envs' specs differ.
    #[must_use]
    pub fn new(envs: Vec<Box<dyn MultiAgentEnv>>, parallel: bool) -> Self {
        assert!(!envs.is_empty(), "a VecEnv needs at least one env");
        let spec = envs[0].spec().clone();
        assert!(
            envs.iter().all(|e| *e.spec() == spec),
            "all envs of a VecEnv must share one spec"
        );
        let n = envs.len();
        let na = spec.num_agents();
        let slot = Slot {
            bufs: EnvBuffers::new(&spec),
            final_obs: vec![0.0; spec.total_obs_dim()],
            final_state: vec![0.0; spec.state.flat_dim()],
            done: Done::default(),
            ep_return: vec![0.0; na],
            ep_len: 0,
            ep_info: vec![0.0; spec.info.len()],
            finished: None,
        };
        let obs: Vec<Vec<f32>> = spec
            .agents
            .iter()
            .map(|a| vec![0.0; n * a.observation.flat_dim()])
            .collect();
        Self {
            obs_off: spec.obs_offsets(),
            act_off: spec.act_offsets(),
            final_obs: obs.clone(),
            obs,
            state: vec![0.0; n * spec.state.flat_dim()],
            final_state: vec![0.0; n * spec.state.flat_dim()],
            rewards: vec![vec![0.0; n]; na],
            terminated: vec![false; n],
            truncated: vec![false; n],
            actions: vec![0.0; n * spec.total_act_dim()],
            slots: vec![slot; n],
            envs,
            spec,
            finished: Vec::new(),
            parallel,
            autoreset: Autoreset::SameStep,
            step_seconds: 0.0,
        }
    }

    /// The same VecEnv resetting finished envs as `mode` says (default [`Autoreset::SameStep`]).
    /// [`VecEnv::save_state`] does not record a next-step reset still pending.
    #[must_use]
    pub fn with_autoreset(mut self, mode: Autoreset) -> Self {
        self.autoreset = mode;
        self
    }

    /// When finished envs are reset.
    #[must_use]
    pub fn autoreset(&self) -> Autoreset {
        self.autoreset
    }

    /// Wall-clock seconds spent in [`VecEnv::step`] since this VecEnv was made (stepping,
    /// resetting and gathering the outputs): with the run's wall time it splits training into
    /// env time and the rest (inference, the update, logging).
    #[must_use]
    pub fn step_seconds(&self) -> f64 {
        self.step_seconds
    }

    /// The envs' spec.
    #[must_use]
    pub fn spec(&self) -> &EnvSpec {
        &self.spec
    }

    /// Number of envs.
    #[must_use]
    pub fn len(&self) -> usize {
        self.envs.len()
    }

    /// Always false (a VecEnv has at least one env).
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.envs.is_empty()
    }

    /// Resets every env, seeding env `i` from `derive_seed(root_seed, "env", i)`.
    pub fn reset(&mut self, root_seed: u64) {
        for (i, (env, slot)) in self.envs.iter_mut().zip(self.slots.iter_mut()).enumerate() {
            env.reset(
                Some(derive_seed(root_seed, "env", i as u64)),
                slot.bufs.out(),
            );
            slot.ep_return.iter_mut().for_each(|v| *v = 0.0);
            slot.ep_info.iter_mut().for_each(|v| *v = 0.0);
            slot.ep_len = 0;
            slot.done = Done::default();
        }
        self.gather();
    }

    /// Steps every env with per-agent actions, each `[env][act_dim]`; resets finished envs (in this
    /// step or, with [`Autoreset::NextStep`], in the next one, which ignores their actions).
    ///
    /// # Panics
    /// If the number of agents or an action buffer's length is wrong.
    pub fn step(&mut self, actions: &[&[f32]]) {
        let t0 = Instant::now();
        let n = self.len();
        assert_eq!(
            actions.len(),
            self.spec.num_agents(),
            "one action buffer per agent"
        );
        let total = self.spec.total_act_dim();
        for (a, acts) in actions.iter().enumerate() {
            let d = self.act_off[a + 1] - self.act_off[a];
            assert_eq!(acts.len(), n * d, "agent {a}: expected {n} x {d} actions");
            for e in 0..n {
                self.actions[e * total + self.act_off[a]..e * total + self.act_off[a + 1]]
                    .copy_from_slice(&acts[e * d..(e + 1) * d]);
            }
        }
        let info_spec = &self.spec.info;
        let next_step = self.autoreset == Autoreset::NextStep;
        let work = |((env, slot), act): ((&mut Box<dyn MultiAgentEnv>, &mut Slot), &[f32])| {
            if next_step && slot.done.any() {
                // The episode ended in the previous step: this step is the reset.
                env.reset(None, slot.bufs.out());
                slot.bufs.rewards.iter_mut().for_each(|r| *r = 0.0);
                slot.done = Done::default();
                return;
            }
            let done = env.step(act, slot.bufs.out());
            slot.done = done;
            slot.ep_len += 1;
            for (r, acc) in slot.bufs.rewards.iter().zip(slot.ep_return.iter_mut()) {
                *acc += *r;
            }
            for ((v, acc), spec) in slot
                .bufs
                .info
                .iter()
                .zip(slot.ep_info.iter_mut())
                .zip(info_spec)
            {
                match spec.reduce {
                    Reduce::Sum | Reduce::Mean => *acc += *v,
                    Reduce::Last => *acc = *v,
                }
            }
            if done.any() {
                slot.final_obs.copy_from_slice(&slot.bufs.obs);
                slot.final_state.copy_from_slice(&slot.bufs.state);
                let len = slot.ep_len;
                let info = slot
                    .ep_info
                    .iter()
                    .zip(info_spec)
                    .map(|(v, s)| {
                        if s.reduce == Reduce::Mean {
                            v / len as f32
                        } else {
                            *v
                        }
                    })
                    .collect();
                slot.finished = Some(EpisodeStats {
                    env: 0,
                    returns: slot.ep_return.clone(),
                    length: len,
                    info,
                    truncated: done.truncated && !done.terminated,
                });
                slot.ep_return.iter_mut().for_each(|v| *v = 0.0);
                slot.ep_info.iter_mut().for_each(|v| *v = 0.0);
                slot.ep_len = 0;
                if next_step {
                    return;
                }
                // Keep the step's rewards: the reset must not overwrite them.
                let rewards = std::mem::take(&mut slot.bufs.rewards);
                let info = std::mem::take(&mut slot.bufs.info);
                let mut scratch_r = vec![0.0; rewards.len()];
                let mut scratch_i = vec![0.0; info.len()];
                env.reset(
                    None,
                    EnvOut {
                        obs: &mut slot.bufs.obs,
                        state: &mut slot.bufs.state,
                        rewards: &mut scratch_r,
                        info: &mut scratch_i,
                    },
                );
                slot.bufs.rewards = rewards;
                slot.bufs.info = info;
            }
        };
        if self.parallel && n > 1 {
            self.envs
                .par_iter_mut()
                .zip(self.slots.par_iter_mut())
                .zip(self.actions.par_chunks(total.max(1)))
                .for_each(work);
        } else {
            self.envs
                .iter_mut()
                .zip(self.slots.iter_mut())
                .zip(self.actions.chunks(total.max(1)))
                .for_each(work);
        }
        self.gather();
        self.step_seconds += t0.elapsed().as_secs_f64();
    }

    fn gather(&mut self) {
        let sd = self.spec.state.flat_dim();
        for (e, slot) in self.slots.iter_mut().enumerate() {
            for a in 0..self.spec.num_agents() {
                let (lo, hi) = (self.obs_off[a], self.obs_off[a + 1]);
                let d = hi - lo;
                self.obs[a][e * d..(e + 1) * d].copy_from_slice(&slot.bufs.obs[lo..hi]);
                self.rewards[a][e] = slot.bufs.rewards[a];
                if slot.done.any() {
                    self.final_obs[a][e * d..(e + 1) * d].copy_from_slice(&slot.final_obs[lo..hi]);
                }
            }
            self.state[e * sd..(e + 1) * sd].copy_from_slice(&slot.bufs.state);
            if slot.done.any() {
                self.final_state[e * sd..(e + 1) * sd].copy_from_slice(&slot.final_state);
            }
            self.terminated[e] = slot.done.terminated;
            self.truncated[e] = slot.done.truncated && !slot.done.terminated;
            if let Some(mut stats) = slot.finished.take() {
                stats.env = e;
                self.finished.push(stats);
            }
        }
    }

    /// Agent `agent`'s current observations, `[env][dim]`.
    #[must_use]
    pub fn obs(&self, agent: usize) -> &[f32] {
        &self.obs[agent]
    }

    /// The observations finished episodes ended on, `[env][dim]`; valid where `terminated` or
    /// `truncated` is set after the last step.
    #[must_use]
    pub fn final_obs(&self, agent: usize) -> &[f32] {
        &self.final_obs[agent]
    }

    /// Current global states, `[env][state_dim]`.
    #[must_use]
    pub fn state(&self) -> &[f32] {
        &self.state
    }

    /// Global states finished episodes ended on (as [`VecEnv::final_obs`]).
    #[must_use]
    pub fn final_state(&self) -> &[f32] {
        &self.final_state
    }

    /// Agent `agent`'s rewards of the last step, one per env.
    #[must_use]
    pub fn rewards(&self, agent: usize) -> &[f32] {
        &self.rewards[agent]
    }

    /// Per env: the last step reached a terminal state.
    #[must_use]
    pub fn terminated(&self) -> &[bool] {
        &self.terminated
    }

    /// Per env: the last step was truncated (and not terminated).
    #[must_use]
    pub fn truncated(&self) -> &[bool] {
        &self.truncated
    }

    /// The last step's info scalars of env `env`.
    #[must_use]
    pub fn info(&self, env: usize) -> &[f32] {
        &self.slots[env].bufs.info
    }

    /// Takes the stats of the episodes finished since the last call.
    pub fn drain_finished(&mut self) -> Vec<EpisodeStats> {
        std::mem::take(&mut self.finished)
    }

    /// Tells every env the training iteration.
    pub fn set_training_iteration(&mut self, iteration: u64) {
        for e in &mut self.envs {
            e.set_training_iteration(iteration);
        }
    }

    /// The whole state of every env and of the episode accumulators, if every env supports it.
    #[must_use]
    pub fn save_state(&self) -> Option<Vec<u8>> {
        let mut out = Vec::new();
        for (env, slot) in self.envs.iter().zip(&self.slots) {
            let bytes = env.save_state()?;
            out.extend_from_slice(&(bytes.len() as u64).to_le_bytes());
            out.extend_from_slice(&bytes);
            for v in slot
                .bufs
                .obs
                .iter()
                .chain(&slot.bufs.state)
                .chain(&slot.ep_return)
                .chain(&slot.ep_info)
            {
                out.extend_from_slice(&v.to_le_bytes());
            }
            out.extend_from_slice(&(slot.ep_len as u64).to_le_bytes());
        }
        Some(out)
    }

    /// Restores a state written by [`VecEnv::save_state`].
    ///
    /// A state written when the env reported fewer info scalars (a binary from before scalars were
    /// appended to its list) still loads: the saved episode accumulators fill the first entries
    /// and the appended ones start the running episode at zero.
    pub fn load_state(&mut self, bytes: &[u8]) -> Result<(), String> {
        let n_info = self.slots.first().map_or(0, |s| s.ep_info.len());
        let saved_info = (0..=n_info)
            .rev()
            .find(|&k| self.state_layout_fits(bytes, k))
            .ok_or_else(|| {
                let what = if self.state_layout_fits_prefix(bytes, n_info) {
                    "has trailing bytes"
                } else {
                    "is truncated"
                };
                format!(
                    "env state {what}: it does not fit {} envs with {} info values each or fewer \
                     (a checkpoint of a different number of envs, or of an env with other \
                     observations or more info values?)",
                    self.slots.len(),
                    n_info
                )
            })?;
        let mut pos = 0usize;
        let mut take = |n: usize| -> Result<&[u8], String> {
            let s = bytes.get(pos..pos + n).ok_or("env state is truncated")?;
            pos += n;
            Ok(s)
        };
        for (env, slot) in self.envs.iter_mut().zip(self.slots.iter_mut()) {
            let len = u64::from_le_bytes(take(8)?.try_into().expect("8 bytes")) as usize;
            env.load_state(take(len)?)?;
            for v in slot
                .bufs
                .obs
                .iter_mut()
                .chain(slot.bufs.state.iter_mut())
                .chain(slot.ep_return.iter_mut())
                .chain(slot.ep_info[..saved_info].iter_mut())
            {
                *v = f32::from_le_bytes(take(4)?.try_into().expect("4 bytes"));
            }
            slot.ep_info[saved_info..].fill(0.0);
            slot.ep_len = u64::from_le_bytes(take(8)?.try_into().expect("8 bytes")) as usize;
            slot.done = Done::default();
        }
        self.gather();
        Ok(())
    }

    /// The end of the last env's record in `bytes` if every env saved `info` episode
    /// accumulators, or `None` where a record runs past the end.
    fn state_layout_end(&self, bytes: &[u8], info: usize) -> Option<usize> {
        let mut pos = 0usize;
        for slot in &self.slots {
            let len = u64::from_le_bytes(bytes.get(pos..pos + 8)?.try_into().ok()?) as usize;
            let floats = slot.bufs.obs.len() + slot.bufs.state.len() + slot.ep_return.len() + info;
            pos = pos.checked_add(len)?.checked_add(16 + 4 * floats)?;
            if pos > bytes.len() {
                return None;
            }
        }
        Some(pos)
    }

    /// Whether `bytes` is exactly one record per env with `info` episode accumulators each.
    fn state_layout_fits(&self, bytes: &[u8], info: usize) -> bool {
        self.state_layout_end(bytes, info) == Some(bytes.len())
    }

    /// Whether `bytes` starts with one full record per env (with `info` accumulators each).
    fn state_layout_fits_prefix(&self, bytes: &[u8], info: usize) -> bool {
        self.state_layout_end(bytes, info).is_some()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::env::{AgentSpec, InfoSpec};
    use crate::space::Space;

    /// Obs = [seed-derived offset + step count]; truncates after 3 steps, terminates on action 1.
    struct Counter {
        spec: EnvSpec,
        base: f32,
        t: usize,
    }

    impl MultiAgentEnv for Counter {
        fn spec(&self) -> &EnvSpec {
            &self.spec
        }
        fn reset(&mut self, seed: Option<u64>, out: EnvOut<'_>) {
            if let Some(s) = seed {
                self.base = (s % 1000) as f32;
            }
            self.t = 0;
            out.obs[0] = self.base;
            out.state[0] = self.base;
        }
        fn step(&mut self, actions: &[f32], out: EnvOut<'_>) -> Done {
            self.t += 1;
            out.obs[0] = self.base + self.t as f32;
            out.state[0] = out.obs[0];
            out.rewards[0] = 1.0;
            out.info[0] = self.t as f32;
            Done {
                terminated: actions[0] == 1.0,
                truncated: self.t >= 3,
            }
        }
        fn save_state(&self) -> Option<Vec<u8>> {
            let mut v = self.base.to_le_bytes().to_vec();
            v.extend_from_slice(&(self.t as u64).to_le_bytes());
            Some(v)
        }
        fn load_state(&mut self, b: &[u8]) -> Result<(), String> {
            if b.len() != 12 {
                return Err("bad counter state".into());
            }
            self.base = f32::from_le_bytes(b[..4].try_into().expect("4 bytes"));
            self.t = u64::from_le_bytes(b[4..].try_into().expect("8 bytes")) as usize;
            Ok(())
        }
    }

    fn venv(n: usize, parallel: bool) -> VecEnv {
        venv_with_info(n, parallel, &["t"])
    }

    /// `n` counters reporting the info scalars `names` (the first is the step count).
    fn venv_with_info(n: usize, parallel: bool, names: &[&str]) -> VecEnv {
        let spec = EnvSpec {
            name: "counter".into(),
            agents: vec![AgentSpec {
                name: "a".into(),
                observation: Space::unbounded(1),
                action: Space::Discrete(2),
                slots: None,
            }],
            state: Space::unbounded(1),
            max_episode_steps: 3,
            info: names
                .iter()
                .map(|n| InfoSpec::new(*n, Reduce::Last, "steps"))
                .collect(),
            state_slots: None,
        };
        let envs: Vec<Box<dyn MultiAgentEnv>> = (0..n)
            .map(|_| {
                Box::new(Counter {
                    spec: spec.clone(),
                    base: 0.0,
                    t: 0,
                }) as Box<dyn MultiAgentEnv>
            })
            .collect();
        VecEnv::new(envs, parallel)
    }

    #[test]
    fn state_with_fewer_info_scalars_loads_and_starts_the_new_ones_at_zero() {
        let mut old = venv_with_info(2, false, &["t"]);
        old.reset(7);
        old.step(&[&[0.0, 0.0]]);
        let bytes = old.save_state().expect("counters save their state");
        // The same envs with one more info scalar appended (a newer binary).
        let mut new = venv_with_info(2, false, &["t", "extra"]);
        new.load_state(&bytes)
            .expect("an appended info scalar still loads");
        assert_eq!(new.slots[0].ep_info, vec![1.0, 0.0]);
        assert_eq!(new.slots[1].ep_len, 1);
        assert_eq!(new.slots[1].bufs.obs, old.slots[1].bufs.obs);
        // Fewer envs, or a cut buffer, are still errors.
        let mut fewer = venv_with_info(1, false, &["t"]);
        let e = fewer.load_state(&bytes).unwrap_err();
        assert!(e.contains("trailing bytes"), "{e}");
        let e = new.load_state(&bytes[..bytes.len() - 3]).unwrap_err();
        assert!(e.contains("truncated"), "{e}");
    }

    #[test]
    fn autoreset_keeps_the_final_observation_and_flags() {
        let mut v = venv(2, false);
        v.reset(9);
        let base: Vec<f32> = v.obs(0).to_vec();
        assert_ne!(base[0], base[1], "envs get different derived seeds");
        v.step(&[&[0.0, 1.0]]);
        // Env 1 terminated: its observation is the reset one, the final one is kept.
        assert_eq!(v.terminated(), &[false, true]);
        assert_eq!(v.obs(0)[1], base[1]);
        assert_eq!(v.final_obs(0)[1], base[1] + 1.0);
        assert_eq!(
            v.rewards(0),
            &[1.0, 1.0],
            "the reset does not overwrite the step's reward"
        );
        v.step(&[&[0.0, 0.0]]);
        v.step(&[&[0.0, 0.0]]);
        assert_eq!(v.truncated(), &[true, false]);
        assert_eq!(v.final_obs(0)[0], base[0] + 3.0);
        let eps = v.drain_finished();
        assert_eq!(eps.len(), 2);
        assert_eq!((eps[0].env, eps[0].length, eps[0].truncated), (1, 1, false));
        assert_eq!(
            (eps[1].env, eps[1].length, eps[1].truncated, eps[1].info[0]),
            (0, 3, true, 3.0)
        );
        assert_eq!(eps[1].returns, vec![3.0]);
    }

    #[test]
    fn next_step_autoreset_reports_the_final_observation_then_resets() {
        let (mut same, mut next) = (
            venv(2, false),
            venv(2, false).with_autoreset(Autoreset::NextStep),
        );
        assert_eq!(next.autoreset(), Autoreset::NextStep);
        same.reset(9);
        next.reset(9);
        let base: Vec<f32> = next.obs(0).to_vec();
        same.step(&[&[0.0, 1.0]]);
        next.step(&[&[0.0, 1.0]]);
        // Env 1 terminated: the step reports the observation it ended on.
        assert_eq!(next.terminated(), &[false, true]);
        assert_eq!(next.obs(0), &[base[0] + 1.0, base[1] + 1.0]);
        assert_eq!(next.final_obs(0)[1], base[1] + 1.0);
        assert_eq!(next.rewards(0), &[1.0, 1.0]);
        // Its next step resets it (the action 1 is ignored): first observation, no reward, no flag.
        next.step(&[&[0.0, 1.0]]);
        assert_eq!(next.terminated(), &[false, false]);
        assert_eq!(next.truncated(), &[false, false]);
        assert_eq!(next.obs(0), &[base[0] + 2.0, base[1]]);
        assert_eq!(next.rewards(0), &[1.0, 0.0]);
        // The same episodes as same-step autoreset, once the reset step is left out.
        same.step(&[&[0.0, 0.0]]);
        next.step(&[&[0.0, 0.0]]);
        assert_eq!(next.truncated(), &[true, false]);
        assert_eq!(next.obs(0), &[base[0] + 3.0, base[1] + 1.0]);
        assert_eq!(same.obs(0)[1], next.obs(0)[1]);
        let eps = next.drain_finished();
        assert_eq!(eps.len(), 2);
        assert_eq!((eps[0].env, eps[0].length), (1, 1));
        assert_eq!((eps[1].env, eps[1].length, eps[1].truncated), (0, 3, true));
    }

    #[test]
    fn parallel_and_sequential_agree() {
        let (mut a, mut b) = (venv(8, true), venv(8, false));
        a.reset(3);
        b.reset(3);
        for k in 0..10 {
            let acts: Vec<f32> = (0..8).map(|e| f32::from((e + k) % 5 == 0)).collect();
            a.step(&[&acts]);
            b.step(&[&acts]);
            assert_eq!(a.obs(0), b.obs(0));
            assert_eq!(a.terminated(), b.terminated());
        }
    }
}

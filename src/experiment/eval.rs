//! The paper's evaluation protocol (MISSION §12) for bimanual-catch runs: uniform throws at given
//! noise scales, deterministic actions, alpha ignored; each episode scored by the sum of its
//! `r_catch` (the catcher's reward, once — the reference doubles it for multi-agent runs, zoo does
//! not), with success, object and length recorded.
//!
//! For `eval/ns{X}.csv` and `eval.json` see [`evaluate_noise_scales`].

use super::stats::Describe;
use rand::Rng;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::Instant;
use zoo_core::checkpoint::{write_atomic, write_json};
use zoo_core::run::build_envs;
use zoo_core::{Algorithm, Config, ConfigError, Registry, Space, ZooError};

/// Something that acts in an env: a trained algorithm (deterministic), or a reference policy.
pub trait Policy {
    /// Writes `[n][act_dim]` actions for agent `agent` given `[n][obs_dim]` observations.
    fn act(&mut self, agent: usize, obs: &[f32], actions: &mut [f32]);
}

/// A trained algorithm acting deterministically (the mean action).
pub struct Deterministic<'a>(pub &'a mut dyn Algorithm);

impl Policy for Deterministic<'_> {
    fn act(&mut self, agent: usize, obs: &[f32], actions: &mut [f32]) {
        self.0.act(agent, obs, true, actions);
    }
}

/// A trained algorithm sampling its actions as in training (`zoo eval --stochastic`, a
/// diagnostic: the paper's protocol takes the mean). The samples come from the algorithm's own
/// generator.
pub struct Sampled<'a>(pub &'a mut dyn Algorithm);

impl Policy for Sampled<'_> {
    fn act(&mut self, agent: usize, obs: &[f32], actions: &mut [f32]) {
        self.0.act(agent, obs, false, actions);
    }
}

/// The `still` reference: every action 0 (zero torques on the catch env).
pub struct Still;

impl Policy for Still {
    fn act(&mut self, _agent: usize, _obs: &[f32], actions: &mut [f32]) {
        actions.fill(0.0);
    }
}

/// The `random` reference: actions uniform in each agent's action box (or uniform choices).
pub struct Uniform {
    spaces: Vec<Space>,
    rng: zoo_core::rng::Rng,
}

impl Uniform {
    /// Uniform random actions over `spaces` (one per agent), seeded.
    #[must_use]
    pub fn new(spaces: Vec<Space>, seed: u64) -> Self {
        Self {
            spaces,
            rng: zoo_core::rng::rng_for(seed, "uniform-policy", 0),
        }
    }

    /// Uniform random actions over the action spaces of the env that `config` builds, seeded
    /// (the `random` reference of `zoo compare` and `zoo eval --reference`).
    pub fn for_config(registry: &Registry, config: &Config, seed: u64) -> Result<Self, ZooError> {
        let envs = build_envs(registry, config, 1, false)?;
        let spaces = envs
            .spec()
            .agents
            .iter()
            .map(|a| a.action.clone())
            .collect();
        Ok(Self::new(spaces, seed))
    }
}

impl Policy for Uniform {
    fn act(&mut self, agent: usize, _obs: &[f32], actions: &mut [f32]) {
        match &self.spaces[agent] {
            Space::Box { low, high } => {
                for (i, a) in actions.iter_mut().enumerate() {
                    let (l, h) = (low[i % low.len()], high[i % high.len()]);
                    let (l, h) = (l.max(-1.0e3), h.min(1.0e3));
                    *a = l + (h - l) * self.rng.random::<f32>();
                }
            }
            Space::Discrete(k) => {
                for a in actions.iter_mut() {
                    *a = self.rng.random_range(0..*k) as f32;
                }
            }
        }
    }
}

/// One evaluated episode.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct EpisodeRecord {
    /// Index of the episode in the evaluation (ordered by the env that ran it, then time).
    pub episode: usize,
    /// Sum over the episode of r_catch (the catcher's reward; agent 0's return when the env logs
    /// no `r_catch`).
    pub catch_reward: f64,
    /// 1 if the episode reached the time limit with the object held up, else 0.
    pub success: f64,
    /// The object's slot (MISSION §6 order), or -1 when the env has no objects.
    pub object_id: i64,
    /// Length in steps.
    pub length: usize,
}

/// The CSV header of `eval/ns{X}.csv`.
pub const CSV_HEADER: &str = "episode,catch_reward,success,object_id,length";

/// Summary of one noise scale.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct NoiseScaleReport {
    /// The noise scale ns of the uniform throws.
    pub noise_scale: f64,
    /// The per-episode catcher reward (sum of r_catch), described.
    pub catch_reward: Describe,
    /// Fraction of successful episodes.
    pub success_rate: f64,
    /// Mean episode length, steps.
    pub length_mean: f64,
    /// Mean catcher reward per object name (objects that were thrown at least once).
    pub per_object_mean: BTreeMap<String, f64>,
    /// Episodes per object name.
    pub per_object_episodes: BTreeMap<String, usize>,
    /// Fraction of successful episodes per object name (absent from evaluations written before
    /// it was recorded).
    #[serde(default)]
    pub per_object_success: BTreeMap<String, f64>,
    /// The CSV with every episode, relative to the run directory.
    pub csv: String,
}

/// What `eval.json` holds after a noise-scale evaluation.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct NoiseEval {
    /// What the score is.
    pub metric: String,
    /// Episodes per noise scale.
    pub episodes: usize,
    /// Seed of the evaluation envs (the same throws for every policy).
    pub seed: u64,
    /// Parallel envs used.
    pub num_envs: usize,
    /// Wall time of the whole evaluation, seconds.
    pub wall_s: f64,
    /// One entry per noise scale, in the order asked.
    pub noise_scales: Vec<NoiseScaleReport>,
}

/// `config` with uniform throws at noise scale `ns` (errors if the env has no noise scale).
pub fn uniform_throws(config: &Config, ns: f64) -> Result<Config, ZooError> {
    let env = config.section("env")?;
    if !env.contains_key("noise_scale") || !env.contains_key("throw") {
        let name = config
            .section("train")
            .ok()
            .and_then(|t| t.get("env"))
            .and_then(|v| v.as_str().map(str::to_string))
            .unwrap_or_default();
        return Err(ZooError::Config(ConfigError::Invalid {
            key: "--noise-scales".into(),
            reason: format!(
                "env `{name}` has no throws to scale (no env.noise_scale / env.throw); \
                 noise scales apply to bimanual-catch and bimanual-catch-sa"
            ),
        }));
    }
    if !ns.is_finite() || ns < 0.0 {
        return Err(ZooError::Config(ConfigError::Invalid {
            key: "--noise-scales".into(),
            reason: format!("a noise scale must be a finite number >= 0, got {ns}"),
        }));
    }
    let mut c = config.clone();
    c.set("env.throw=\"uniform\"")?;
    c.set(&format!("env.noise_scale={ns:?}"))?;
    Ok(c)
}

/// Runs `episodes` episodes of `policy` on `num_envs` envs built from `config`, seeded by `seed`.
///
/// Env `i` runs its own quota of episodes (so short episodes are not favoured) and the episodes
/// are returned in env order, so two policies evaluated with the same seed meet the same throws.
pub fn run_episodes(
    registry: &Registry,
    config: &Config,
    policy: &mut dyn Policy,
    episodes: usize,
    num_envs: usize,
    seed: u64,
    progress: &mut dyn FnMut(usize),
) -> Result<Vec<EpisodeRecord>, ZooError> {
    let n = num_envs.clamp(1, episodes.max(1));
    let mut envs = build_envs(registry, config, n, true)?;
    envs.reset(seed);
    let spec = envs.spec().clone();
    let find = |name: &str| spec.info.iter().position(|i| i.name == name);
    let (r_catch, success, object) = (find("r_catch"), find("success"), find("object_id"));
    let quota: Vec<usize> = (0..n)
        .map(|i| episodes / n + usize::from(i < episodes % n))
        .collect();
    let mut per_env: Vec<Vec<EpisodeRecord>> = vec![Vec::new(); n];
    let mut actions: Vec<Vec<f32>> = spec
        .agents
        .iter()
        .map(|a| vec![0.0; n * a.action.flat_dim()])
        .collect();
    let mut done = 0;
    while per_env.iter().zip(&quota).any(|(d, q)| d.len() < *q) {
        for (a, buf) in actions.iter_mut().enumerate() {
            policy.act(a, envs.obs(a), buf);
        }
        let refs: Vec<&[f32]> = actions.iter().map(Vec::as_slice).collect();
        envs.step(&refs);
        for ep in envs.drain_finished() {
            if per_env[ep.env].len() < quota[ep.env] {
                let get = |i: Option<usize>| i.map(|i| f64::from(ep.info[i]));
                per_env[ep.env].push(EpisodeRecord {
                    episode: 0,
                    catch_reward: get(r_catch).unwrap_or(f64::from(ep.returns[0])),
                    success: get(success).unwrap_or(f64::NAN),
                    object_id: get(object).map_or(-1, |v| v.round() as i64),
                    length: ep.length,
                });
                done += 1;
                progress(done);
            }
        }
    }
    let mut all: Vec<EpisodeRecord> = per_env.into_iter().flatten().collect();
    for (i, r) in all.iter_mut().enumerate() {
        r.episode = i;
    }
    Ok(all)
}

/// The CSV text of `records`.
#[must_use]
pub fn to_csv(records: &[EpisodeRecord]) -> String {
    let mut s = format!("{CSV_HEADER}\n");
    for r in records {
        s.push_str(&format!(
            "{},{},{},{},{}\n",
            r.episode, r.catch_reward, r.success, r.object_id, r.length
        ));
    }
    s
}

/// Reads an `eval/ns{X}.csv` file.
pub fn read_csv(path: &Path) -> Result<Vec<EpisodeRecord>, ZooError> {
    let text = std::fs::read_to_string(path).map_err(|e| ZooError::Checkpoint {
        path: path.into(),
        reason: e.to_string(),
    })?;
    let bad = |line: usize, why: &str| ZooError::Checkpoint {
        path: path.into(),
        reason: format!("line {line}: {why}"),
    };
    let mut lines = text.lines();
    if lines.next() != Some(CSV_HEADER) {
        return Err(bad(1, &format!("expected the header `{CSV_HEADER}`")));
    }
    lines
        .enumerate()
        .map(|(i, l)| {
            let f: Vec<&str> = l.split(',').collect();
            if f.len() != 5 {
                return Err(bad(i + 2, "expected 5 fields"));
            }
            let num = |s: &str| s.parse::<f64>().map_err(|_| bad(i + 2, "not a number"));
            Ok(EpisodeRecord {
                episode: num(f[0])? as usize,
                catch_reward: num(f[1])?,
                success: num(f[2])?,
                object_id: num(f[3])? as i64,
                length: num(f[4])? as usize,
            })
        })
        .collect()
}

/// Object name of slot `id` for the catch env (`object{id}` beyond the known slots).
#[must_use]
pub fn object_name(id: i64) -> String {
    usize::try_from(id)
        .ok()
        .and_then(|i| zoo_envs::bimanual_catch::config::OBJECT_NAMES.get(i))
        .map_or_else(|| format!("object{id}"), |s| (*s).to_string())
}

/// Summarises one noise scale's episodes.
#[must_use]
pub fn summarize(noise_scale: f64, records: &[EpisodeRecord], csv: String) -> NoiseScaleReport {
    let rewards: Vec<f64> = records.iter().map(|r| r.catch_reward).collect();
    let k = records.len().max(1) as f64;
    // Per object: (catcher reward, success) of each of its episodes.
    let mut by_object: BTreeMap<String, Vec<(f64, f64)>> = BTreeMap::new();
    for r in records.iter().filter(|r| r.object_id >= 0) {
        by_object
            .entry(object_name(r.object_id))
            .or_default()
            .push((r.catch_reward, r.success));
    }
    let per_object = |f: fn(&(f64, f64)) -> f64| -> BTreeMap<String, f64> {
        by_object
            .iter()
            .map(|(o, v)| (o.clone(), v.iter().map(f).sum::<f64>() / v.len() as f64))
            .collect()
    };
    NoiseScaleReport {
        noise_scale,
        catch_reward: Describe::of(&rewards),
        success_rate: records.iter().map(|r| r.success).sum::<f64>() / k,
        length_mean: records.iter().map(|r| r.length as f64).sum::<f64>() / k,
        per_object_mean: per_object(|e| e.0),
        per_object_episodes: by_object
            .iter()
            .map(|(o, v)| (o.clone(), v.len()))
            .collect(),
        per_object_success: per_object(|e| e.1),
        csv,
    }
}

/// The file name of a noise scale's CSV (`ns1.0.csv`, `ns1.2.csv`).
#[must_use]
pub fn csv_name(ns: f64) -> String {
    format!("ns{ns:?}.csv")
}

/// Evaluates `policy` (built for the env of `config`) at each noise scale and writes
/// `<dir>/eval/ns{X}.csv` and `<dir>/eval.json` (atomically); returns what `eval.json` holds.
#[allow(clippy::too_many_arguments)]
pub fn evaluate_noise_scales(
    registry: &Registry,
    config: &Config,
    policy: &mut dyn Policy,
    episodes: usize,
    noise_scales: &[f64],
    seed: u64,
    num_envs: usize,
    dir: &Path,
    progress: &mut dyn FnMut(f64, usize, usize),
) -> Result<NoiseEval, ZooError> {
    if episodes == 0 {
        return Err(ZooError::Config(ConfigError::Invalid {
            key: "--episodes".into(),
            reason: "must be at least 1".into(),
        }));
    }
    let start = Instant::now();
    let eval_dir: PathBuf = dir.join("eval");
    std::fs::create_dir_all(&eval_dir).map_err(|e| ZooError::io(&eval_dir, e))?;
    let mut reports = Vec::new();
    for &ns in noise_scales {
        let cfg = uniform_throws(config, ns)?;
        let records = run_episodes(registry, &cfg, policy, episodes, num_envs, seed, &mut |d| {
            progress(ns, d, episodes);
        })?;
        let name = csv_name(ns);
        write_atomic(&eval_dir.join(&name), to_csv(&records).as_bytes())?;
        reports.push(summarize(ns, &records, format!("eval/{name}")));
    }
    let out = NoiseEval {
        metric: "sum of r_catch per episode (catcher reward, counted once)".into(),
        episodes,
        seed,
        num_envs: num_envs.clamp(1, episodes),
        wall_s: start.elapsed().as_secs_f64(),
        noise_scales: reports,
    };
    write_json(&dir.join("eval.json"), &out)?;
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn episode(episode: usize, catch_reward: f64, success: f64, object_id: i64) -> EpisodeRecord {
        EpisodeRecord {
            episode,
            catch_reward,
            success,
            object_id,
            length: 10,
        }
    }

    #[test]
    fn summaries_hold_each_objects_mean_and_success() {
        // Slot 0 is the gymball, slot 14 the brick (MISSION §6 order).
        let records = [
            episode(0, 2.0, 1.0, 14),
            episode(1, 4.0, 0.0, 14),
            episode(2, -1.0, 0.0, 0),
            episode(3, 6.0, 1.0, 14),
        ];
        let r = summarize(1.0, &records, "eval/ns1.0.csv".into());
        assert_eq!(r.success_rate, 0.5);
        assert_eq!(r.per_object_episodes["brick"], 3);
        assert_eq!(r.per_object_mean["brick"], 4.0);
        assert_eq!(r.per_object_success["brick"], 2.0 / 3.0);
        assert_eq!(r.per_object_success["gymball"], 0.0);
        assert_eq!(r.per_object_success.len(), 2);
    }

    #[test]
    fn reports_written_before_per_object_success_still_load() {
        let mut json = serde_json::to_value(summarize(
            1.0,
            &[episode(0, 1.0, 1.0, 14)],
            "eval/ns1.0.csv".into(),
        ))
        .unwrap();
        json.as_object_mut().unwrap().remove("per_object_success");
        let r: NoiseScaleReport = serde_json::from_value(json).unwrap();
        assert!(r.per_object_success.is_empty());
        assert_eq!(r.per_object_mean["brick"], 1.0);
    }
}

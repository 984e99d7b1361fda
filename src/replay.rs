//! `zoo replay`: one bimanual-catch episode rendered from a fixed camera, as an animated GIF or a
//! single PNG frame — random actions, or a trained policy from a run directory.

use rand::{Rng as _, SeedableRng};
use std::path::{Path, PathBuf};
use zoo_core::burn::tensor::Device;
use zoo_core::config::from_table;
use zoo_core::env::EnvOut;
use zoo_core::rng::Rng;
use zoo_core::run::TrainSettings;
use zoo_core::{MultiAgentEnv, Registry, ZooError};
use zoo_envs::bimanual_catch::{BimanualCatch, CatchConfig, NAME, NAME_SA};
use zoo_envs::render::{Camera, Image, render, write_gif, write_png};

/// What to replay and where to write it.
pub struct ReplayArgs {
    /// `bimanual-catch` or `bimanual-catch-sa` (ignored with `run`, whose config names the env).
    pub env: String,
    /// A run directory whose latest checkpoint acts (deterministically); random actions if `None`.
    pub run: Option<PathBuf>,
    /// Output file: `.gif` for the episode, `.png` with `frame`.
    pub out: PathBuf,
    /// Write only this frame (0 = after reset) as a PNG.
    pub frame: Option<usize>,
    /// Seed of the episode.
    pub seed: u64,
}

/// Renders the episode.
pub fn replay(registry: &Registry, device: &Device, args: &ReplayArgs) -> Result<(), ZooError> {
    let (env_name, env_table, mut policy) = match &args.run {
        Some(dir) => {
            let config = crate::run::read_run_config(dir)?;
            let settings: TrainSettings = config.typed("train")?;
            let algo = crate::run::load_policy(registry, device, dir, &config)?;
            (settings.env, config.section("env")?.clone(), Some(algo))
        }
        None => {
            let plugin = registry.env(&args.env)?;
            (args.env.clone(), (plugin.default_config)(registry), None)
        }
    };
    if env_name != NAME && env_name != NAME_SA {
        return Err(ZooError::Incompatible(format!(
            "zoo replay renders `{NAME}` and `{NAME_SA}`; got `{env_name}`"
        )));
    }
    let cfg: CatchConfig = from_table(&env_table, "env")?;
    let mut env = BimanualCatch::new(&cfg, env_name == NAME, registry)?;
    let spec = env.spec().clone();
    let (obs_off, act_off) = (spec.obs_offsets(), spec.act_offsets());
    let mut obs = vec![0.0; spec.total_obs_dim()];
    let mut state = vec![0.0; spec.state.flat_dim()];
    let mut rewards = vec![0.0; spec.num_agents()];
    let mut info = vec![0.0; spec.info.len()];
    let mut actions = vec![0.0; spec.total_act_dim()];
    let mut rng = Rng::seed_from_u64(args.seed);
    let camera = Camera::bimanual_default();
    env.reset(
        Some(args.seed),
        EnvOut {
            obs: &mut obs,
            state: &mut state,
            rewards: &mut rewards,
            info: &mut info,
        },
    );
    let mut frames: Vec<Image> = vec![render(&env.scene_primitives(), &camera)];
    for step in 0..spec.max_episode_steps {
        if args.frame.is_some_and(|k| k < frames.len()) {
            break;
        }
        for a in 0..spec.num_agents() {
            let acts = &mut actions[act_off[a]..act_off[a + 1]];
            match policy.as_mut() {
                Some(p) => p.act(a, &obs[obs_off[a]..obs_off[a + 1]], 1, true, acts),
                None => acts
                    .iter_mut()
                    .for_each(|v| *v = rng.random_range(-1.0..1.0)),
            }
        }
        let done = env.step(
            &actions,
            EnvOut {
                obs: &mut obs,
                state: &mut state,
                rewards: &mut rewards,
                info: &mut info,
            },
        );
        frames.push(render(&env.scene_primitives(), &camera));
        if done.any() {
            eprintln!(
                "episode ended after {} steps ({})",
                step + 1,
                if done.terminated {
                    "terminated"
                } else {
                    "truncated"
                }
            );
            break;
        }
    }
    let io = |e: std::io::Error| ZooError::io(&args.out, e);
    if let Some(parent) = args.out.parent().filter(|p| !p.as_os_str().is_empty()) {
        std::fs::create_dir_all(parent).map_err(|e| ZooError::io(parent, e))?;
    }
    match args.frame {
        Some(k) => {
            let img = frames.get(k).ok_or_else(|| {
                ZooError::Incompatible(format!(
                    "--frame {k}: the episode has {} frames",
                    frames.len()
                ))
            })?;
            write_png(&args.out, img).map_err(io)?;
        }
        None => write_gif(&args.out, &frames, 4).map_err(io)?,
    }
    println!(
        "wrote {} ({} frame(s))",
        args.out.display(),
        if args.frame.is_some() {
            1
        } else {
            frames.len()
        }
    );
    Ok(())
}

/// Whether `path` names a PNG.
#[must_use]
pub fn is_png(path: &Path) -> bool {
    path.extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("png"))
}

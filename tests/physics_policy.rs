//! A trained catcher's episodes under today's default physics: no bad step (issue 33's condition
//! for a physics default, beside the 10,000 random-action episodes of the env's own tests).
//!
//! `ZOO_RUN=DIR cargo test --release --test physics_policy -- --ignored --nocapture` runs
//! `ZOO_EPISODES` (default 1,000) episodes of the run's latest checkpoint, deterministic actions,
//! uniform throws, with the run's env config but the physics of `CatchConfig::default()` (the
//! run's own physics with `ZOO_RUN_PHYSICS=1`). A bad step is the env tests' one: a non-finite
//! observation, a joint faster than its velocity limit, or the object faster than 50 m/s.

use std::path::PathBuf;
use zoo::backend::Backend;
use zoo_core::config::from_table;
use zoo_core::env::EnvOut;
use zoo_core::{MultiAgentEnv, Registry};
use zoo_envs::bimanual_catch::{BimanualCatch, CatchConfig, NAME};

#[test]
#[ignore = "long, needs a trained run: ZOO_RUN=DIR"]
fn a_trained_policy_makes_no_bad_step() {
    let dir = PathBuf::from(std::env::var("ZOO_RUN").expect("ZOO_RUN=DIR, a bimanual-catch run"));
    let episodes: u64 = std::env::var("ZOO_EPISODES")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(1000);
    let registry = Registry::collect().unwrap();
    let device = Backend::default().device();
    let mut table: toml::Table = std::fs::read_to_string(dir.join("config.toml"))
        .unwrap()
        .parse()
        .unwrap();
    if std::env::var("ZOO_RUN_PHYSICS").is_err() {
        // The whole section, keys the run predates included (a run's config refuses `--set` of
        // a key it does not hold).
        let physics = toml::Table::try_from(CatchConfig::default().physics).unwrap();
        table["env"]
            .as_table_mut()
            .unwrap()
            .insert("physics".into(), physics.into());
    }
    let config = zoo_core::config::Config::new(table);
    let settings: zoo_core::run::TrainSettings = config.typed("train").unwrap();
    let cfg: CatchConfig = from_table(config.section("env").unwrap(), "env").unwrap();
    eprintln!("physics: {:?}", cfg.physics);
    let mut policy = zoo::run::load_policy(&registry, &device, &dir, &config).unwrap();
    let mut env = BimanualCatch::new(&cfg, settings.env == NAME, &registry).unwrap();
    let spec = env.spec().clone();
    let (obs_off, act_off) = (spec.obs_offsets(), spec.act_offsets());
    let mut obs = vec![0.0; spec.total_obs_dim()];
    let mut state = vec![0.0; spec.state.flat_dim()];
    let mut rewards = vec![0.0; spec.num_agents()];
    let mut info = vec![0.0; spec.info.len()];
    let mut actions = vec![0.0; spec.total_act_dim()];
    let vmax = env.sim().velocity_limits();
    let (mut bad, mut steps, mut succeeded, mut finger_steps) = (0u64, 0u64, 0u64, 0u64);
    for episode in 0..episodes {
        env.reset(
            Some(12345 + episode),
            EnvOut {
                obs: &mut obs,
                state: &mut state,
                rewards: &mut rewards,
                info: &mut info,
            },
        );
        loop {
            for a in 0..spec.num_agents() {
                policy.act(
                    a,
                    &obs[obs_off[a]..obs_off[a + 1]],
                    true,
                    &mut actions[act_off[a]..act_off[a + 1]],
                );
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
            steps += 1;
            let s = env.scene();
            let o = env.object_id();
            finger_steps += u64::from(s.tip_object_contacts.iter().any(|&n| n > 0));
            let speed = s.obj_linvel[o].iter().map(|v| v * v).sum::<f32>().sqrt();
            let finite = obs.iter().all(|v| v.is_finite());
            let within =
                s.qd.iter()
                    .zip(&vmax)
                    .all(|(v, m)| v.abs() <= m * (1.0 + 1e-5));
            if !(finite && within && speed < 50.0) {
                bad += 1;
                eprintln!(
                    "episode {episode}: bad step (object {o}, finite {finite}, within limits {within}, {speed:.1} m/s)"
                );
            }
            if done.any() {
                succeeded += u64::from(done.truncated && !done.terminated);
                break;
            }
        }
    }
    eprintln!(
        "{episodes} episodes, {steps} steps: {bad} bad steps; {succeeded} reached the time limit; {finger_steps} steps with a fingertip on the object"
    );
    assert_eq!(bad, 0, "{bad} bad steps in {episodes} episodes");
}

//! The env: episodes, actions, throws, termination and rewards over [`CatchSim`].

use super::config::CatchConfig;
use super::objects::{ObjectDesc, load_objects, parse_objects};
use super::obs::{catcher_dim, object_slots, write_catcher};
use super::reward::{CatchCtx, catcher_terms, thrower_terms};
use super::sim::{CATCHER_DOFS, CatchSim, ROBOT_DOFS, SceneSpec, SceneState, TABLE_TOP};
use super::throw::{self, Throw};
use crate::render::{Camera, Primitive, render};
use rand::{Rng as _, SeedableRng};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use zoo_core::env::Done;
use zoo_core::rng::Rng;
use zoo_core::{
    AgentSpec, ConfigError, EnvOut, EnvSpec, InfoSpec, MultiAgentEnv, Reduce, Registry, RewardSet,
    RgbImage, Space, ZooError,
};

/// Name of the two-agent env.
pub const NAME: &str = "bimanual-catch";
/// Name of the single-agent env.
pub const NAME_SA: &str = "bimanual-catch-sa";
/// The goal point g = midpoint of the bases + (0.3, 0, 0.4), m.
pub const GOAL: [f32; 3] = [-0.0375, 0.0, 1.437];
/// Default arm pose, deg (shoulder_pan..wrist_3), left then right.
pub const DEFAULT_ARMS_DEG: [[f32; 6]; 2] = [
    [30.0, -90.0, 110.0, -40.0, 90.0, 90.0],
    [-30.0, -90.0, -110.0, -160.0, -90.0, -90.0],
];
/// Reset noise on every joint, rad: U(−0.02, 0.02).
pub const RESET_NOISE: f32 = 0.02;

const LEFT_URDF: &str = include_str!("../../../assets/urdf/ur3_allegro_left.urdf");
const RIGHT_URDF: &str = include_str!("../../../assets/urdf/ur3_allegro_right.urdf");
const OBJECTS: &str = include_str!("../../../assets/objects.toml");

fn builtin(rel: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../assets")
        .join(rel)
}

fn read_or_builtin(
    configured: &str,
    text: &'static str,
    rel: &str,
) -> Result<(String, PathBuf), ZooError> {
    if configured.is_empty() {
        return Ok((text.to_string(), builtin(rel)));
    }
    let p = PathBuf::from(configured);
    let t = std::fs::read_to_string(&p)
        .map_err(|e| ZooError::Env(format!("{}: cannot read: {e}", p.display())))?;
    Ok((t, p))
}

/// The bimanual catch env (both registered variants).
pub struct BimanualCatch {
    spec: EnvSpec,
    cfg: CatchConfig,
    multi_agent: bool,
    sim: CatchSim,
    objects: Vec<ObjectDesc>,
    enabled: Vec<usize>,
    catcher_rewards: RewardSet<CatchCtx>,
    thrower_rewards: Option<RewardSet<CatchCtx>>,
    rng: Rng,
    scene: SceneState,
    efforts: [f32; CATCHER_DOFS],
    default_q: [f32; CATCHER_DOFS],
    catcher_dim: usize,
    ep: Episode,
    alpha: f32,
    tau: [f32; CATCHER_DOFS],
    ctx: CatchCtx,
}

/// Per-episode bookkeeping (saved with the state).
#[derive(Clone, Debug, Serialize, Deserialize)]
struct Episode {
    steps: usize,
    object: usize,
    /// The throw waiting for the first step, and whether the thrower's action is added to it.
    pending: Option<(PendingThrow, bool)>,
    thrown_once: bool,
    iteration: u64,
}

#[derive(Clone, Copy, Debug, Serialize, Deserialize)]
struct PendingThrow {
    linvel: [f32; 3],
    angvel: [f32; 3],
}

#[derive(Serialize, Deserialize)]
struct Saved {
    rng: Rng,
    ep: Episode,
    physics: Vec<u8>,
}

/// The slots of the objects `env.objects` names, in their order (each slot once).
fn enabled_slots(cfg: &CatchConfig, objects: &[ObjectDesc]) -> Result<Vec<usize>, ZooError> {
    let mut enabled = Vec::new();
    for name in &cfg.objects {
        let Some(o) = objects.iter().find(|o| &o.name == name) else {
            return Err(ConfigError::Invalid {
                key: "env.objects".into(),
                reason: format!(
                    "unknown object `{name}`; objects: {}",
                    objects
                        .iter()
                        .map(|o| o.name.as_str())
                        .collect::<Vec<_>>()
                        .join(", ")
                ),
            }
            .into());
        };
        if !enabled.contains(&o.slot) {
            enabled.push(o.slot);
        }
    }
    Ok(enabled)
}

/// The physics: the two arms of the configured (or built-in) URDFs and every object.
fn build_sim(cfg: &CatchConfig, objects: &[ObjectDesc]) -> Result<CatchSim, ZooError> {
    let (left, left_path) =
        read_or_builtin(&cfg.urdf_left, LEFT_URDF, "urdf/ur3_allegro_left.urdf")?;
    let (right, right_path) =
        read_or_builtin(&cfg.urdf_right, RIGHT_URDF, "urdf/ur3_allegro_right.urdf")?;
    CatchSim::new(&SceneSpec {
        left_urdf: (&left, &left_path),
        right_urdf: (&right, &right_path),
        objects,
        realistic_masses: cfg.masses == "realistic",
        physics: cfg.physics.clone(),
    })
}

/// The catcher's reward terms (built-in, then the plugins' of the env and, single-agent, of
/// `bimanual-catch-sa`) and, multi-agent, the thrower's, weighted by the config.
fn reward_sets(
    cfg: &CatchConfig,
    multi_agent: bool,
    registry: &Registry,
) -> Result<(RewardSet<CatchCtx>, Option<RewardSet<CatchCtx>>), ZooError> {
    let mut terms = catcher_terms();
    terms.extend(registry.reward_terms::<CatchCtx>(NAME)?);
    if !multi_agent {
        terms.extend(registry.reward_terms::<CatchCtx>(NAME_SA)?);
    }
    let catcher_rewards = RewardSet::from_weights(terms, &cfg.rewards, "env.rewards")?;
    let thrower_rewards = if multi_agent {
        Some(RewardSet::from_weights(
            thrower_terms(),
            &cfg.thrower_rewards,
            "env.thrower_rewards",
        )?)
    } else {
        None
    };
    Ok((catcher_rewards, thrower_rewards))
}

/// The env's spec: the catcher (observation of `cdim`) and, multi-agent, the thrower (the
/// catcher's observation and alpha), the state, the limits and the `info` scalars.
fn env_spec(cfg: &CatchConfig, multi_agent: bool, cdim: usize, info: Vec<InfoSpec>) -> EnvSpec {
    let mut agents = vec![AgentSpec {
        name: "catcher".into(),
        observation: Space::unbounded(cdim),
        action: Space::uniform_box(CATCHER_DOFS, -1.0, 1.0),
        slots: Some(object_slots(cfg.obs_velocities)),
    }];
    if multi_agent {
        agents.push(AgentSpec {
            name: "thrower".into(),
            observation: Space::unbounded(cdim + 1),
            action: Space::uniform_box(6, -1.0, 1.0),
            slots: Some(object_slots(cfg.obs_velocities)),
        });
    }
    EnvSpec {
        name: if multi_agent { NAME } else { NAME_SA }.into(),
        state: Space::unbounded(if multi_agent { cdim + 1 } else { cdim }),
        agents,
        max_episode_steps: cfg.max_episode_steps,
        info,
        // The state is the thrower's observation (or the catcher's): the same object slots.
        state_slots: Some(object_slots(cfg.obs_velocities)),
    }
}

/// The `info` scalars: every reward term's sum, the two agents' rewards and alpha (multi-agent),
/// success, the object and the fingertip contacts.
fn info_specs(
    catcher_rewards: &RewardSet<CatchCtx>,
    thrower_rewards: Option<&RewardSet<CatchCtx>>,
) -> Vec<InfoSpec> {
    let mut info: Vec<InfoSpec> = catcher_rewards
        .names()
        .map(|n| InfoSpec::new(format!("reward/{n}"), Reduce::Sum, "reward"))
        .collect();
    if let Some(t) = thrower_rewards {
        info.extend(
            t.names()
                .map(|n| InfoSpec::new(format!("reward/{n}"), Reduce::Sum, "reward")),
        );
        info.push(InfoSpec::new("r_catch", Reduce::Sum, "reward"));
        info.push(InfoSpec::new("r_throw", Reduce::Sum, "reward"));
        info.push(InfoSpec::new("alpha", Reduce::Last, "1"));
    }
    info.push(InfoSpec::new("success", Reduce::Last, "1"));
    info.push(InfoSpec::new("object_id", Reduce::Last, "1"));
    // Fingertip contact split by partner (diagnostics, not rewards): the fraction of the
    // eight fingertips touching anything (what `finger_contact` pays for) and touching the
    // thrown object, each a mean over the episode's steps.
    info.push(InfoSpec::new("contact/tips_any", Reduce::Mean, "1"));
    info.push(InfoSpec::new("contact/tips_object", Reduce::Mean, "1"));
    info
}

/// The default pose in catcher joint order, rad: the arms at [`DEFAULT_ARMS_DEG`], the hands'
/// joints at 0, each clamped to its joint's limits.
fn default_pose_of(sim: &CatchSim) -> [f32; CATCHER_DOFS] {
    let mut default_q = [0.0f32; CATCHER_DOFS];
    for side in 0..2 {
        for k in 0..6 {
            default_q[side * ROBOT_DOFS + k] = DEFAULT_ARMS_DEG[side][k].to_radians();
        }
    }
    let (lo, hi) = sim.position_limits();
    for i in 0..CATCHER_DOFS {
        default_q[i] = default_q[i].clamp(lo[i], hi[i]);
    }
    default_q
}

/// The reward terms' context before the first step: nothing moving, nothing touching.
fn initial_ctx() -> CatchCtx {
    CatchCtx {
        object_id: 0,
        object_pos: [0.0; 3],
        object_quat: [0.0, 0.0, 0.0, 1.0],
        object_linvel: [0.0; 3],
        object_angvel: [0.0; 3],
        left_grip: [0.0; 3],
        right_grip: [0.0; 3],
        goal: GOAL,
        tip_contacts: [0; 2],
        arm_contacts: [0; 2],
        joint_velocities: [0.0; CATCHER_DOFS],
        catcher_action: [0.0; CATCHER_DOFS],
        thrower_action: [0.0; 6],
        throwing_step: false,
    }
}

impl BimanualCatch {
    /// Builds the two-agent (`multi_agent = true`, `bimanual-catch`) or single-agent
    /// (`bimanual-catch-sa`) env from its config.
    pub fn new(
        cfg: &CatchConfig,
        multi_agent: bool,
        registry: &Registry,
    ) -> Result<Self, ZooError> {
        cfg.validate()?;
        let (obj_text, obj_path) = read_or_builtin(&cfg.objects_file, OBJECTS, "objects.toml")?;
        let objects = parse_objects(&obj_text, &obj_path)?;
        let enabled = enabled_slots(cfg, &objects)?;
        let sim = build_sim(cfg, &objects)?;
        let (catcher_rewards, thrower_rewards) = reward_sets(cfg, multi_agent, registry)?;
        let cdim = catcher_dim(cfg.obs_velocities, cfg.obs_active_object);
        let spec = env_spec(
            cfg,
            multi_agent,
            cdim,
            info_specs(&catcher_rewards, thrower_rewards.as_ref()),
        );
        let default_q = default_pose_of(&sim);
        let efforts = sim.efforts();
        let mut env = Self {
            spec,
            alpha: cfg.alpha_at(0),
            cfg: cfg.clone(),
            multi_agent,
            sim,
            objects,
            enabled,
            catcher_rewards,
            thrower_rewards,
            rng: Rng::seed_from_u64(0),
            scene: SceneState::default(),
            efforts,
            default_q,
            catcher_dim: cdim,
            ep: Episode {
                steps: 0,
                object: 0,
                pending: None,
                thrown_once: false,
                iteration: 0,
            },
            tau: [0.0; CATCHER_DOFS],
            ctx: initial_ctx(),
        };
        env.start_episode();
        Ok(env)
    }

    /// The default pose (catcher joint order), rad.
    #[must_use]
    pub fn default_pose(&self) -> [f32; CATCHER_DOFS] {
        self.default_q
    }

    /// The scene as read after the last reset or step.
    #[must_use]
    pub fn scene(&self) -> &SceneState {
        &self.scene
    }

    /// The physics of the env (for tests and tools).
    #[must_use]
    pub fn sim(&self) -> &CatchSim {
        &self.sim
    }

    /// Mutable physics (for tests and tools); call [`BimanualCatch::refresh`] after changing it.
    pub fn sim_mut(&mut self) -> &mut CatchSim {
        &mut self.sim
    }

    /// Re-reads the scene from the physics.
    pub fn refresh(&mut self) {
        self.sim.read(&mut self.scene);
    }

    /// The enabled object descriptions.
    #[must_use]
    pub fn objects(&self) -> &[ObjectDesc] {
        &self.objects
    }

    /// The current alpha.
    #[must_use]
    pub fn alpha(&self) -> f32 {
        self.alpha
    }

    /// The object in play this episode (its slot).
    #[must_use]
    pub fn object_id(&self) -> usize {
        self.ep.object
    }

    /// The current scene as render primitives with world poses (see [`CatchSim::primitives`]).
    #[must_use]
    pub fn scene_primitives(&self) -> Vec<Primitive> {
        self.sim.primitives()
    }

    /// Makes `slot` this episode's object and drops the pending throw (tests and tools that place
    /// the object themselves with [`CatchSim::activate_object`]).
    pub fn force_episode_object(&mut self, slot: usize) {
        self.ep.object = slot;
        self.ep.pending = None;
        self.ep.steps = 0;
        self.sim.read(&mut self.scene);
    }

    /// Height above the table top below which object `slot` counts as dropped, m.
    #[must_use]
    pub fn failure_height(&self, slot: usize) -> f32 {
        self.objects[slot].size / 2.0 + 0.01
    }

    fn start_episode(&mut self) {
        let mut q = self.default_q;
        for v in &mut q {
            *v += self.rng.random_range(-RESET_NOISE..RESET_NOISE);
        }
        self.sim.reset(&q);
        let object = self.enabled[self.rng.random_range(0..self.enabled.len())];
        let min_z = f64::from(TABLE_TOP + self.failure_height(object));
        let adversarial =
            self.multi_agent && self.cfg.throw == "adversarial" && self.ep.thrown_once;
        let t: Throw = if adversarial {
            throw::adversarial_base(&mut self.rng, min_z)
        } else {
            throw::uniform(&mut self.rng, self.cfg.noise_scale, min_z)
        };
        self.sim
            .activate_object(object, t.pos, t.quat, [0.0; 3], [0.0; 3]);
        self.ep.pending = Some((
            PendingThrow {
                linvel: t.linvel,
                angvel: t.angvel,
            },
            adversarial,
        ));
        self.ep.thrown_once = true;
        self.ep.object = object;
        self.ep.steps = 0;
        self.sim.read(&mut self.scene);
    }

    fn write_obs(&self, out: &mut EnvOut<'_>, first: bool) {
        let c = self.catcher_dim;
        let active = self.cfg.obs_active_object.then_some(self.ep.object);
        write_catcher(
            &self.scene,
            self.cfg.obs_velocities,
            active,
            &mut out.obs[..c],
        );
        if self.multi_agent {
            let (catcher, thrower) = out.obs.split_at_mut(c);
            thrower[..c].copy_from_slice(catcher);
            thrower[c] = if first { 1.0 } else { 0.0 };
            out.state.copy_from_slice(&thrower[..c + 1]);
        } else {
            out.state.copy_from_slice(&out.obs[..c]);
        }
        for v in out.obs.iter_mut().chain(out.state.iter_mut()) {
            if !v.is_finite() {
                *v = 0.0;
            }
        }
    }
}

fn clamp_action(a: f32) -> f32 {
    if a.is_nan() { 0.0 } else { a.clamp(-1.0, 1.0) }
}

impl MultiAgentEnv for BimanualCatch {
    fn spec(&self) -> &EnvSpec {
        &self.spec
    }

    /// The scene from `zoo replay`'s camera ([`Camera::bimanual_default`], 480 x 360).
    fn render_rgb(&self) -> Option<RgbImage> {
        let image = render(&self.scene_primitives(), &Camera::bimanual_default());
        Some(RgbImage {
            width: image.width,
            height: image.height,
            rgb: image.rgb,
        })
    }

    fn reset(&mut self, seed: Option<u64>, mut out: EnvOut<'_>) {
        if let Some(s) = seed {
            self.rng = Rng::seed_from_u64(s);
            self.ep.thrown_once = false;
        }
        self.start_episode();
        self.write_obs(&mut out, true);
        out.rewards.fill(0.0);
        out.info.fill(0.0);
    }

    fn step(&mut self, actions: &[f32], mut out: EnvOut<'_>) -> Done {
        for (c, a) in self
            .ctx
            .catcher_action
            .iter_mut()
            .zip(&actions[..CATCHER_DOFS])
        {
            *c = clamp_action(*a);
        }
        self.ctx.thrower_action = [0.0; 6];
        if self.multi_agent {
            for (c, a) in self
                .ctx
                .thrower_action
                .iter_mut()
                .zip(&actions[CATCHER_DOFS..CATCHER_DOFS + 6])
            {
                *c = clamp_action(*a);
            }
        }
        self.ctx.throwing_step = false;
        if let Some((p, adversarial)) = self.ep.pending.take() {
            let mut t = Throw {
                pos: [0.0; 3],
                quat: [0.0, 0.0, 0.0, 1.0],
                linvel: p.linvel,
                angvel: p.angvel,
            };
            if adversarial {
                t = throw::add_thrower_action(t, &self.ctx.thrower_action);
            }
            self.sim.set_object_velocity(t.linvel, t.angvel);
            self.ctx.throwing_step = true;
        }
        // Torques: arms action x effort; fingers the raw action in N·m, clamped to the effort limit.
        for side in 0..2 {
            for k in 0..ROBOT_DOFS {
                let i = side * ROBOT_DOFS + k;
                let a = self.ctx.catcher_action[i];
                self.tau[i] = if k < 6 {
                    a * self.efforts[i]
                } else {
                    a.clamp(-self.efforts[i], self.efforts[i])
                };
            }
        }
        self.sim.step(&self.tau);
        self.sim.read(&mut self.scene);
        self.ep.steps += 1;

        let s = &self.scene;
        let o = self.ep.object;
        let ctx = &mut self.ctx;
        ctx.object_id = o;
        ctx.object_pos = s.obj_pos[o];
        ctx.object_quat = s.obj_quat[o];
        ctx.object_linvel = s.obj_linvel[o];
        ctx.object_angvel = s.obj_angvel[o];
        ctx.left_grip = s.grip_pos[0];
        ctx.right_grip = s.grip_pos[1];
        ctx.tip_contacts = s.tip_contacts;
        ctx.arm_contacts = s.arm_contacts;
        ctx.joint_velocities = s.qd;

        let r_catch = self.catcher_rewards.evaluate(&self.ctx);
        let nc = self.catcher_rewards.len();
        out.info[..nc].copy_from_slice(self.catcher_rewards.values());
        let mut k = nc;
        if let Some(t) = &mut self.thrower_rewards {
            let r_throw = t.evaluate(&self.ctx);
            let nt = t.len();
            out.info[k..k + nt].copy_from_slice(t.values());
            k += nt;
            let total = self.alpha * r_catch + (1.0 - self.alpha) * r_throw;
            out.rewards.fill(total);
            out.info[k] = r_catch;
            out.info[k + 1] = r_throw;
            out.info[k + 2] = self.alpha;
            k += 3;
        } else {
            out.rewards[0] = r_catch;
        }

        let height = self.scene.obj_pos[o][2] - TABLE_TOP;
        let finite = self
            .scene
            .q
            .iter()
            .chain(&self.scene.qd)
            .chain(&self.scene.obj_pos[o])
            .all(|v| v.is_finite());
        // A NaN height counts as dropped.
        let dropped = height.is_nan() || height < self.failure_height(o);
        let too_high = self.multi_agent && f64::from(height) > self.cfg.max_height;
        let terminated = dropped || too_high || !finite || self.sim.is_unstable();
        let truncated = self.ep.steps >= self.spec.max_episode_steps;
        out.info[k] = if truncated && !terminated { 1.0 } else { 0.0 };
        out.info[k + 1] = o as f32;
        let tips = |t: [u32; 2]| (t[0] + t[1]) as f32 / 8.0;
        out.info[k + 2] = tips(self.scene.tip_contacts);
        out.info[k + 3] = tips(self.scene.tip_object_contacts);
        if !r_catch.is_finite() {
            out.rewards.fill(0.0);
        }
        self.write_obs(&mut out, false);
        Done {
            terminated,
            truncated,
        }
    }

    fn set_training_iteration(&mut self, iteration: u64) {
        self.ep.iteration = iteration;
        self.alpha = self.cfg.alpha_at(iteration);
    }

    fn save_state(&self) -> Option<Vec<u8>> {
        let physics = self.sim.save().ok()?;
        bincode::serialize(&Saved {
            rng: self.rng.clone(),
            ep: self.ep.clone(),
            physics,
        })
        .ok()
    }

    fn load_state(&mut self, bytes: &[u8]) -> Result<(), String> {
        let s: Saved =
            bincode::deserialize(bytes).map_err(|e| format!("bad bimanual-catch state: {e}"))?;
        self.sim.load(&s.physics)?;
        self.rng = s.rng;
        self.ep = s.ep;
        self.alpha = self.cfg.alpha_at(self.ep.iteration);
        self.sim.read(&mut self.scene);
        Ok(())
    }
}

/// Loads the objects file of a config (the built-in one when `objects_file` is empty).
pub fn objects_of(cfg: &CatchConfig) -> Result<Vec<ObjectDesc>, ZooError> {
    if cfg.objects_file.is_empty() {
        parse_objects(OBJECTS, &builtin("objects.toml"))
    } else {
        load_objects(Path::new(&cfg.objects_file))
    }
}
